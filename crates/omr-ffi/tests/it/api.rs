//! The C ABI called from Rust: refusals (null and misaligned pointers, every config field
//! kind, flags, wheels, state buffers) change nothing and name what was wrong; a step
//! through the ABI is omr-core's step; the config struct carries every field.

use std::ffi::CStr;
use std::mem::MaybeUninit;
use std::ptr;

use omr_core::nalgebra::Vector3;
use omr_core::{Config, Controller, Dormancy, Input, PdAssist, WheelLayout};
use omr_ffi::*;

fn paper32() -> omr_config<f32> {
    omr_config_f32_paper()
}

/// A boxed, initialised f32 K = 25 controller (boxed: the storage is 4 kB).
fn ctrl32(cfg: &omr_config<f32>) -> Box<omr_f32k25> {
    let mut b: Box<MaybeUninit<omr_f32k25>> = Box::new_uninit();
    let mut field = ptr::null();
    // SAFETY: valid pointers to storage, config and field.
    let s = unsafe { omr_f32k25_init(b.as_mut_ptr(), cfg, &mut field) };
    assert_eq!(s, omr_status::OMR_OK);
    assert!(field.is_null());
    // SAFETY: init returned OMR_OK, so the storage holds a controller.
    unsafe { b.assume_init() }
}

fn bytes_of<U>(x: &U) -> Vec<u8> {
    // SAFETY: reading the bytes of a live value (the storage is plain u64 words).
    unsafe { std::slice::from_raw_parts(ptr::from_ref(x).cast::<u8>(), size_of::<U>()) }.to_vec()
}

fn field_str(p: *const std::ffi::c_char) -> String {
    assert!(!p.is_null(), "no field name");
    // SAFETY: the ABI returns static NUL-terminated strings.
    unsafe { CStr::from_ptr(p) }.to_str().expect("ASCII field name").to_owned()
}

/// Init with `cfg` into fresh storage; returns the status and the field name.
fn refusal(cfg: &omr_config<f32>) -> (omr_status, Option<String>) {
    let mut b: Box<MaybeUninit<omr_f32k25>> = Box::new_uninit();
    // A canary: a refused init must not write the storage.
    // SAFETY: the storage is writable.
    unsafe { ptr::write_bytes(b.as_mut_ptr().cast::<u8>(), 0xa5, size_of::<omr_f32k25>()) };
    let mut field = c"sentinel".as_ptr();
    // SAFETY: valid pointers.
    let s = unsafe { omr_f32k25_init(b.as_mut_ptr(), cfg, &mut field) };
    if s != omr_status::OMR_OK {
        // SAFETY: fully written with the canary above.
        let bytes = unsafe { std::slice::from_raw_parts(b.as_ptr().cast::<u8>(), size_of::<omr_f32k25>()) };
        assert!(bytes.iter().all(|&x| x == 0xa5), "a refused init wrote the storage");
    }
    (s, (!field.is_null()).then(|| field_str(field)))
}

#[test]
fn every_refused_config_field_is_named_with_its_kind() {
    use omr_status::*;
    type Case = (&'static str, omr_status, fn(&mut omr_config<f32>));
    let cases: &[Case] = &[
        ("kd", OMR_CONFIG_NEGATIVE, |c| c.kd[1] = -1.0),
        ("lam", OMR_CONFIG_NOT_FINITE, |c| c.lam[0] = f32::NAN),
        ("gamma", OMR_CONFIG_NOT_FINITE, |c| c.gamma[2] = f32::INFINITY),
        ("zeta", OMR_CONFIG_NEGATIVE, |c| c.zeta = -0.1),
        ("eps_n", OMR_CONFIG_NOT_FINITE, |c| c.eps_n = f32::NAN),
        ("d_b", OMR_CONFIG_NOT_FINITE, |c| (c.eps_n, c.d_b) = (f32::MAX, f32::MAX)),
        ("boundary_layer", OMR_CONFIG_NEGATIVE, |c| c.boundary_layer = -1.0),
        ("w_max", OMR_CONFIG_NOT_POSITIVE, |c| c.w_max = 0.0),
        ("w_max", OMR_CONFIG_OUT_OF_RANGE, |c| c.w_max = f32::EPSILON / 2.0),
        ("input_scale", OMR_CONFIG_NEGATIVE, |c| c.input_scale[11] = -1.0),
        ("width", OMR_CONFIG_NOT_POSITIVE, |c| c.width = 0.0),
        ("center_range", OMR_CONFIG_NEGATIVE, |c| c.center_range = -1.0),
        ("dt_max", OMR_CONFIG_NOT_POSITIVE, |c| c.dt_max = 0.0),
        ("dt_policy", OMR_CONFIG_BAD_FLAG, |c| c.dt_policy = 2),
        ("leak_to_prior", OMR_CONFIG_BAD_FLAG, |c| c.leak_to_prior = 2),
        ("pd_enabled", OMR_CONFIG_BAD_FLAG, |c| c.pd_enabled = 7),
        ("divergence_enabled", OMR_CONFIG_BAD_FLAG, |c| c.divergence_enabled = 255),
        ("dormancy_enabled", OMR_CONFIG_BAD_FLAG, |c| c.dormancy_enabled = 2),
        ("pd.kp", OMR_CONFIG_NEGATIVE, |c| (c.pd_enabled, c.pd.kp[0]) = (1, -1.0)),
        ("pd.kv", OMR_CONFIG_NOT_FINITE, |c| (c.pd_enabled, c.pd.kv[2]) = (1, f32::NAN)),
        ("pd.fade", OMR_CONFIG_NOT_POSITIVE, |c| (c.pd_enabled, c.pd.fade) = (1, 0.0)),
        ("divergence.s_bound", OMR_CONFIG_NOT_POSITIVE, |c| (c.divergence_enabled, c.divergence.s_bound) = (1, 0.0)),
        ("divergence.window", OMR_CONFIG_NEGATIVE, |c| (c.divergence_enabled, c.divergence.window) = (1, -1.0)),
        ("dormancy.activation_threshold", OMR_CONFIG_OUT_OF_RANGE, |c| {
            (c.dormancy_enabled, c.dormancy.activation_threshold) = (1, 1.0)
        }),
        ("dormancy.novelty_threshold", OMR_CONFIG_OUT_OF_RANGE, |c| {
            (c.dormancy_enabled, c.dormancy.novelty_threshold) = (1, 1.5)
        }),
        ("dormancy.sleep_after", OMR_CONFIG_NEGATIVE, |c| (c.dormancy_enabled, c.dormancy.sleep_after) = (1, -1.0)),
        ("dormancy.s_floor", OMR_CONFIG_NOT_FINITE, |c| (c.dormancy_enabled, c.dormancy.s_floor) = (1, f32::NAN)),
        ("dormancy.width_factor", OMR_CONFIG_NOT_POSITIVE, |c| {
            (c.dormancy_enabled, c.dormancy.width_factor) = (1, 0.0)
        }),
        ("dormancy.min_width", OMR_CONFIG_NOT_POSITIVE, |c| (c.dormancy_enabled, c.dormancy.min_width) = (1, 0.0)),
        ("dormancy.min_width", OMR_CONFIG_ABOVE_OTHER, |c| {
            (c.dormancy_enabled, c.dormancy.min_width, c.dormancy.max_width) = (1, 2.0, 1.0)
        }),
        ("kd", OMR_CONFIG_TOO_LARGE, |c| c.kd[0] = 1e10),
        ("lam", OMR_CONFIG_TOO_LARGE, |c| c.lam[2] = f32::MAX),
        ("pd.kv", OMR_CONFIG_TOO_LARGE, |c| (c.pd_enabled, c.pd.kv[1]) = (1, 2e9)),
    ];
    for (field, status, break_it) in cases {
        let mut cfg = paper32();
        break_it(&mut cfg);
        assert_eq!(refusal(&cfg), (*status, Some((*field).to_owned())), "breaking {field}");
    }
    // An option's fields are not read while it is off.
    let mut cfg = paper32();
    cfg.pd.fade = f32::NAN;
    cfg.dormancy.min_width = -1.0;
    cfg.divergence.window = 0.0;
    assert_eq!(refusal(&cfg), (OMR_OK, None));
}

#[test]
fn null_and_misaligned_pointers_are_refused_and_change_nothing() {
    use omr_status::*;
    let cfg = paper32();
    let mut field = c"sentinel".as_ptr();
    // SAFETY: null pointers are the point of the test; the others are valid.
    unsafe {
        assert_eq!(omr_f32k25_init(ptr::null_mut(), &cfg, &mut field), OMR_BAD_POINTER);
        assert!(field.is_null(), "a bad-pointer refusal names no field");
        assert_eq!(omr_f32k25_init(ptr::null_mut(), ptr::null(), ptr::null_mut()), OMR_BAD_POINTER);
    }
    let mut ctrl = ctrl32(&cfg);
    let before = bytes_of(&*ctrl);
    let input = omr_input { q: [0.1; 3], v: [0.0; 3], q_d: [0.0; 3], dq_d: [0.0; 3], ddq_d: [0.0; 3] };
    let mut out = MaybeUninit::<omr_output<f32>>::uninit();
    // Misaligned storage: one byte into an 8-aligned buffer.
    let mut raw = vec![0u64; OMR_F32K25_SIZE / 8 + 1];
    let misaligned = raw.as_mut_ptr().cast::<u8>().wrapping_add(1).cast::<omr_f32k25>();
    // SAFETY: every pointer is null, misaligned (refused before use) or valid.
    unsafe {
        assert_eq!(omr_f32k25_init(misaligned, &cfg, ptr::null_mut()), OMR_BAD_POINTER);
        let f = omr_f32k25_step(&mut *ctrl, ptr::null(), 0.001, out.as_mut_ptr());
        assert_eq!(f, OMR_FAULT_REJECTED | OMR_FAULT_BAD_POINTER);
        let o = out.assume_init();
        assert_eq!((o.tau, o.faults, o.awake), ([0.0; 3], f, 0));
        assert_eq!(omr_f32k25_step(misaligned, &input, 0.001, out.as_mut_ptr()), f);
        assert_eq!(omr_f32k25_step(&mut *ctrl, &input, 0.001, ptr::null_mut()), f);
        let mut wheels = MaybeUninit::<omr_wheels4_f32>::uninit();
        assert_eq!(omr_wheels4_f32_mecanum(0.2, 0.15, 0.05, 30.0, wheels.as_mut_ptr(), ptr::null_mut()), OMR_OK);
        let mut alloc = MaybeUninit::<omr_allocation4<f32>>::uninit();
        let f = omr_f32k25_step_wheels(&mut *ctrl, &input, 0.001, ptr::null(), out.as_mut_ptr(), alloc.as_mut_ptr());
        assert_eq!(f, OMR_FAULT_REJECTED | OMR_FAULT_BAD_POINTER);
        assert_eq!(alloc.assume_init().torques, [0.0; 4]);
        let mut buf = vec![0u8; OMR_F32K25_STATE_BYTES];
        let mut n = 77usize;
        assert_eq!(omr_f32k25_save(ptr::null(), buf.as_mut_ptr(), buf.len(), &mut n), OMR_BAD_POINTER);
        assert_eq!(omr_f32k25_save(&*ctrl, ptr::null_mut(), buf.len(), &mut n), OMR_BAD_POINTER);
        assert_eq!(n, 77, "a refused save writes no length");
        assert_eq!(omr_f32k25_load(&mut *ctrl, ptr::null(), buf.len()), OMR_BAD_POINTER);
        assert_eq!(omr_f32k25_load(ptr::null_mut(), buf.as_ptr(), buf.len()), OMR_BAD_POINTER);
        assert_eq!(omr_f32k25_reset(ptr::null_mut()), OMR_BAD_POINTER);
        assert_eq!(omr_f32k25_reset(misaligned), OMR_BAD_POINTER);
        // Too short a buffer, a wrong length: refused, state kept.
        assert_eq!(omr_f32k25_save(&*ctrl, buf.as_mut_ptr(), buf.len() - 1, &mut n), OMR_STATE_BUFFER_TOO_SMALL);
        assert_eq!(omr_f32k25_save(&*ctrl, buf.as_mut_ptr(), buf.len(), ptr::null_mut()), OMR_OK);
        assert_eq!(omr_f32k25_load(&mut *ctrl, buf.as_ptr(), buf.len() - 1), OMR_STATE_BAD_LENGTH);
        buf[0] = b'X';
        assert_eq!(omr_f32k25_load(&mut *ctrl, buf.as_ptr(), buf.len()), OMR_STATE_BAD_MAGIC);
    }
    assert_eq!(bytes_of(&*ctrl), before, "a refused call changed the controller");
    // A state of another instantiation is refused as the wrong shape.
    let mut c64: Box<MaybeUninit<omr_f64k25>> = Box::new_uninit();
    let cfg64 = omr_config_f64_paper();
    let mut state64 = vec![0u8; OMR_F64K25_STATE_BYTES];
    // SAFETY: valid pointers.
    unsafe {
        assert_eq!(omr_f64k25_init(c64.as_mut_ptr(), &cfg64, ptr::null_mut()), OMR_OK);
        let mut n = 0;
        assert_eq!(omr_f64k25_save(c64.as_ptr(), state64.as_mut_ptr(), state64.len(), &mut n), OMR_OK);
        assert_eq!(n, OMR_F64K25_STATE_BYTES);
        assert_eq!(omr_f32k25_load(&mut *ctrl, state64.as_ptr(), state64.len()), OMR_STATE_WRONG_SHAPE);
    }
    assert_eq!(bytes_of(&*ctrl), before);
}

#[test]
fn wheel_refusals_name_the_parameter() {
    use omr_status::*;
    let mut w = MaybeUninit::<omr_wheels4_f32>::uninit();
    let mut field = ptr::null();
    let mut mecanum = |lx, ly, r, t, field: &mut *const std::ffi::c_char| {
        // SAFETY: valid pointers.
        unsafe { omr_wheels4_f32_mecanum(lx, ly, r, t, w.as_mut_ptr(), field) }
    };
    assert_eq!(mecanum(f32::NAN, 0.1, 0.05, 1.0, &mut field), OMR_WHEELS_NOT_FINITE);
    assert_eq!(field_str(field), "lx");
    assert_eq!(mecanum(0.2, -0.1, 0.05, 1.0, &mut field), OMR_WHEELS_NOT_POSITIVE);
    assert_eq!(field_str(field), "ly");
    assert_eq!(mecanum(0.2, 0.1, 0.0, 1.0, &mut field), OMR_WHEELS_NOT_POSITIVE);
    assert_eq!(field_str(field), "radius");
    assert_eq!(mecanum(0.2, 0.1, 0.05, -1.0, &mut field), OMR_WHEELS_NOT_POSITIVE);
    assert_eq!(field_str(field), "torque_max");
    assert_eq!(mecanum(0.2, 0.1, 0.05, f32::INFINITY, &mut field), OMR_OK);
    assert!(field.is_null());
    let angles = [0.0f32, 0.0, 0.0, 0.0];
    // SAFETY: valid pointers, and a null `angles` (refused).
    unsafe {
        assert_eq!(
            omr_wheels4_f32_omni(angles.as_ptr(), 0.2, 0.05, 1.0, w.as_mut_ptr(), &mut field),
            OMR_WHEELS_SINGULAR
        );
        assert!(field.is_null(), "a singular layout names no parameter");
        let bad = [0.0f32, f32::NAN, 1.0, 2.0];
        assert_eq!(
            omr_wheels4_f32_omni(bad.as_ptr(), 0.2, 0.05, 1.0, w.as_mut_ptr(), &mut field),
            OMR_WHEELS_NOT_FINITE
        );
        assert_eq!(field_str(field), "angles");
        assert_eq!(omr_wheels4_f32_omni(ptr::null(), 0.2, 0.05, 1.0, w.as_mut_ptr(), &mut field), OMR_BAD_POINTER);
        assert_eq!(omr_wheels4_f32_omni(angles.as_ptr(), 0.2, 0.05, 1.0, ptr::null_mut(), &mut field), OMR_BAD_POINTER);
    }
}

/// A step through the ABI is omr-core's step (every term), and a wheel step allocates as
/// omr-core's layout does, for the mecanum and the omni layout.
#[test]
fn steps_through_the_abi_are_omr_core_s() {
    let mut cfg = Config::<f64>::paper();
    cfg.pd = Some(PdAssist::default());
    cfg.dormancy = Some(Dormancy::default());
    let c_cfg = omr_config::from_config(&cfg);
    assert_eq!(c_cfg.to_config().expect("round trip"), cfg, "the C config carries every field");
    let mut core = Controller::<f64, 25>::new(cfg).expect("valid");
    let mut storage: Box<MaybeUninit<omr_f64k25>> = Box::new_uninit();
    // SAFETY: valid pointers.
    assert_eq!(unsafe { omr_f64k25_init(storage.as_mut_ptr(), &c_cfg, ptr::null_mut()) }, omr_status::OMR_OK);
    // SAFETY: initialised above.
    let mut ffi = unsafe { storage.assume_init() };

    let angles = [0.3f64, 0.3 + 1.5, 0.3 + 3.2, 0.3 + 4.6];
    let core_omni = WheelLayout::<f64, 4>::omni(angles, 0.25, 0.05, 2.0).expect("valid omni");
    let core_mec = WheelLayout::<f64, 4>::mecanum(0.2, 0.15, 0.05, 2.0).expect("valid mecanum");
    let mut omni = MaybeUninit::<omr_wheels4_f64>::uninit();
    let mut mec = MaybeUninit::<omr_wheels4_f64>::uninit();
    // SAFETY: valid pointers.
    unsafe {
        assert_eq!(
            omr_wheels4_f64_omni(angles.as_ptr(), 0.25, 0.05, 2.0, omni.as_mut_ptr(), ptr::null_mut()),
            omr_status::OMR_OK
        );
        assert_eq!(
            omr_wheels4_f64_mecanum(0.2, 0.15, 0.05, 2.0, mec.as_mut_ptr(), ptr::null_mut()),
            omr_status::OMR_OK
        );
    }
    let mut saturated = 0;
    for k in 0..400 {
        let t = k as f64 * 0.002;
        let input = Input {
            q: Vector3::new(0.3 * t, -0.1, 0.2),
            v: Vector3::new(0.1, 0.0, -0.05),
            q_d: Vector3::new(0.5, 0.2 * t, 0.0),
            dq_d: Vector3::new(0.0, 0.2, 0.0),
            ddq_d: Vector3::zeros(),
        };
        let c_in = omr_input {
            q: input.q.into(),
            v: input.v.into(),
            q_d: input.q_d.into(),
            dq_d: input.dq_d.into(),
            ddq_d: [0.0; 3],
        };
        let (layout, c_layout) = if k % 2 == 0 { (&core_omni, omni.as_ptr()) } else { (&core_mec, mec.as_ptr()) };
        let (o, a) = core.step_with_wheels(&input, 0.002, layout);
        let mut c_out = MaybeUninit::uninit();
        let mut c_alloc = MaybeUninit::uninit();
        // SAFETY: valid pointers; the layouts were made by the layout functions.
        let f = unsafe {
            omr_f64k25_step_wheels(&mut *ffi, &c_in, 0.002, c_layout, c_out.as_mut_ptr(), c_alloc.as_mut_ptr())
        };
        // SAFETY: written by the step.
        let (c_out, c_alloc) = unsafe { (c_out.assume_init(), c_alloc.assume_init()) };
        assert_eq!(c_out, omr_output::from_output(&o), "step {k}");
        assert_eq!(f, u32::from(o.faults.bits()));
        assert_eq!(c_alloc.torques, <[f64; 4]>::from(a.torques), "step {k}");
        assert_eq!((c_alloc.wrench, c_alloc.scale), (<[f64; 3]>::from(a.wrench), a.scale));
        saturated += usize::from(f & OMR_FAULT_SATURATED != 0);
    }
    assert!(saturated > 0, "the 2 N m limit never saturated: the anti-windup path went untested");
}

/// A C-style model: the gain `*user` times `v_r` plus a constant along x; `user` null
/// writes NaN, and a null-terminated user writing nothing is covered by `silent`.
unsafe extern "C" fn viscous(tr: *const omr_tracking<f32>, user: *mut std::ffi::c_void, out: *mut f32) {
    // SAFETY: the step passes a valid tracking and a 3-float `out`; `user` is ours.
    unsafe {
        let g = if user.is_null() { f32::NAN } else { *(user as *const f32) };
        for i in 0..3 {
            *out.add(i) = g * (*tr).v_r[i] + if i == 0 { 1.5 } else { 0.0 };
        }
    }
}

unsafe extern "C" fn silent(_: *const omr_tracking<f32>, _: *mut std::ffi::c_void, _: *mut f32) {}

#[test]
fn step_model_through_the_abi_is_omr_core_s_and_refuses_bad_models() {
    let cfg = paper32();
    let mut core = Controller::<f32, 25>::new(cfg.to_config().unwrap()).unwrap();
    let mut ffi = ctrl32(&cfg);
    let core_mec = WheelLayout::<f32, 4>::mecanum(0.2, 0.15, 0.05, 30.0).unwrap();
    let mut mec = MaybeUninit::<omr_wheels4_f32>::uninit();
    // SAFETY: valid pointers.
    unsafe {
        assert_eq!(
            omr_wheels4_f32_mecanum(0.2, 0.15, 0.05, 30.0, mec.as_mut_ptr(), ptr::null_mut()),
            omr_status::OMR_OK
        )
    };
    let mut gain = 3.0f32;
    // Used only through `user` from here on.
    let user = (&mut gain as *mut f32).cast::<std::ffi::c_void>();
    let step = |ffi: &mut omr_f32k25, c_in: &omr_input<f32>, model: omr_model_fn<f32>, user| {
        let mut out = MaybeUninit::uninit();
        let mut alloc = MaybeUninit::uninit();
        // SAFETY: valid pointers; the layout was made by its function.
        let f = unsafe {
            omr_f32k25_step_model(ffi, c_in, 0.001, mec.as_ptr(), model, user, out.as_mut_ptr(), alloc.as_mut_ptr())
        };
        // SAFETY: written by the step.
        (f, unsafe { out.assume_init() }, unsafe { alloc.assume_init() })
    };
    for k in 0..200 {
        let t = k as f32 * 0.001;
        let input = Input {
            q: Vector3::new(0.1 * t, -0.1, 0.2),
            v: Vector3::new(0.1, 0.02, -0.05),
            q_d: Vector3::new(0.3, 0.2 * t, 0.1),
            dq_d: Vector3::new(0.0, 0.2, 0.0),
            ddq_d: Vector3::zeros(),
        };
        let c_in = omr_input {
            q: input.q.into(),
            v: input.v.into(),
            q_d: input.q_d.into(),
            dq_d: input.dq_d.into(),
            ddq_d: [0.0; 3],
        };
        let (o, a) = core.step_with_model(&input, 0.001, &core_mec, |tr| tr.v_r * 3.0 + Vector3::new(1.5, 0.0, 0.0));
        let (f, c_out, c_alloc) = step(&mut ffi, &c_in, Some(viscous), user);
        assert_eq!(c_out, omr_output::from_output(&o), "step {k}");
        assert_eq!(f, u32::from(o.faults.bits()));
        assert_eq!(c_alloc.torques, <[f32; 4]>::from(a.torques), "step {k}");
        assert!(c_out.model[0] != 0.0 && c_out.model != [0.0; 3]);
    }
    // Refusals: state unchanged (the saved bytes), zero torques.
    let c_in = omr_input { q: [0.0; 3], v: [0.1, 0.0, 0.0], q_d: [0.1; 3], dq_d: [0.0; 3], ddq_d: [0.0; 3] };
    let before = bytes_of(&*ffi);
    for (model, user, fault) in [
        (Some(viscous as unsafe extern "C" fn(_, _, _)), ptr::null_mut(), OMR_FAULT_INPUT_NOT_FINITE),
        (Some(silent as unsafe extern "C" fn(_, _, _)), user, OMR_FAULT_INPUT_NOT_FINITE),
        (None, user, OMR_FAULT_BAD_POINTER),
    ] {
        let (f, c_out, c_alloc) = step(&mut ffi, &c_in, model, user);
        assert!(f & fault != 0 && f & OMR_FAULT_REJECTED != 0, "{f:#x}");
        assert_eq!((c_out.tau, c_alloc.torques), ([0.0; 3], [0.0; 4]));
        assert_eq!(bytes_of(&*ffi), before, "a refused step changed the controller");
    }
    // SAFETY: `user` points at `gain`, alive and not otherwise borrowed.
    unsafe { *user.cast::<f32>() = 1e30 };
    let (f, _, _) = step(&mut ffi, &c_in, Some(viscous), user);
    assert!(f & OMR_FAULT_OUT_OF_RANGE != 0, "{f:#x}");
    assert_eq!(bytes_of(&*ffi), before);
}

#[test]
fn version_is_the_crate_s() {
    // SAFETY: a static NUL-terminated string.
    let v = unsafe { CStr::from_ptr(omr_version()) };
    assert_eq!(v.to_str().expect("ASCII"), env!("CARGO_PKG_VERSION"));
}

/// The C config against omr-core's own list of fields (`Config::try_for_each_field_mut`):
/// a config with a distinct value in every field crosses `from_config` / `to_config`
/// unchanged, and NaN in any real makes `init` name that field's path.
#[test]
fn the_c_config_carries_every_field_of_omr_cores_list() {
    use omr_core::FieldValue;
    let mut c = Config::<f32>::improved();
    let mut x = 0.0f32;
    c.try_for_each_field_mut::<()>(|_, v| {
        match v {
            FieldValue::Reals(r) => r.iter_mut().for_each(|e| {
                x += 0.25;
                *e = x;
            }),
            FieldValue::Seed(s) => *s = 0x0123_4567_89ab_cdef,
            FieldValue::Count(n) => *n = 9,
            FieldValue::Flag(b) => *b = !*b,
            FieldValue::Policy(p) => *p = omr_core::DtPolicy::Refuse,
            FieldValue::Present(_) => {}
        }
        Ok(())
    })
    .unwrap();
    assert_eq!(omr_config::from_config(&c).to_config(), Ok(c));
    for off in [Config::<f32>::paper(), Config { pd: None, ..c }, Config { dormancy: None, ..c }] {
        assert_eq!(omr_config::from_config(&off).to_config(), Ok(off));
    }

    let mut paths = Vec::new();
    Config::<f32>::improved().for_each_field(|p, v| {
        if let FieldValue::Reals(r) = v {
            paths.push((p, r.len()));
        }
    });
    for (path, n) in paths {
        for k in 0..n {
            let mut c = Config::<f32>::improved();
            c.try_for_each_field_mut::<()>(|p, v| {
                if let (true, FieldValue::Reals(r)) = (p == path, v) {
                    r[k] = f32::NAN;
                }
                Ok(())
            })
            .unwrap();
            let got = refusal(&omr_config::from_config(&c));
            assert_eq!(got, (omr_status::OMR_CONFIG_NOT_FINITE, Some(path.to_owned())), "{path}[{k}]");
        }
    }
}
