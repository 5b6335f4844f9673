//! The wheel-failure monitor through the C ABI (`omr_monitor4_f32_*` / `_f64_*`) against
//! omr-core's `WheelMonitor<T, 4>` driven directly with the same inputs: a closed loop of
//! a rigid-body plant (four mecanum wheels, the same torque on every wheel plus the probe, a
//! random bounded disturbance held 50 ms, wheel 1 dead from 2 s, as in omr-core's
//! `tests/it/monitor.rs`) gives the same verdicts, probe torques and saved bytes bit for
//! bit, and finds the dead wheel within 100 ms (then stops commanding it); reset, clear and skip are omr-core's; null
//! pointers, refused config fields (named) and corrupt saved states are refused and change
//! nothing. `f32` and `f64`.

use std::ffi::{CStr, c_char};
use std::mem::MaybeUninit;
use std::ptr;

use omr_core::nalgebra::{Matrix3, SVector, Vector3};
use omr_core::{MonitorConfig, Real, Verdict, WheelLayout, WheelMonitor};
use omr_ffi::*;

const MASS: f64 = 90.0;
const INERTIA: f64 = 7.0;
const J: f64 = 0.01;
const RADIUS: f64 = 0.0762;
/// Per wheel, rim force 8 N.
const TORQUE: f64 = 8.0 * RADIUS;
const TORQUE_MAX: f64 = 7.0;
const DT: f64 = 0.001;
/// Periods of the closed loop, and the one from which wheel 1 delivers nothing.
const PERIODS: usize = 3000;
const DEAD_FROM: usize = 2000;
const DEAD_WHEEL: usize = 1;

/// One scalar type's monitor functions (f32 or f64).
trait Abi: Real {
    type Mon;
    type Wheels;
    const STATE_BYTES: usize;
    const SIZE: usize;
    const CONFIG_NEW: extern "C" fn(Self, Self) -> omr_monitor_config<Self>;
    const MECANUM: unsafe extern "C" fn(Self, Self, Self, Self, *mut Self::Wheels, *mut *const c_char) -> omr_status;
    const INIT: unsafe extern "C" fn(
        *mut Self::Mon,
        *const omr_monitor_config<Self>,
        *const Self::Wheels,
        *mut *const c_char,
    ) -> omr_status;
    const UPDATE: unsafe extern "C" fn(
        *mut Self::Mon,
        *const Self,
        *const Self,
        *const Self,
        Self,
        *mut omr_verdict4<Self>,
    ) -> omr_status;
    const PROBE: unsafe extern "C" fn(*const Self::Mon, *const Self::Wheels, *const Self, *mut Self) -> omr_status;
    const RESET: unsafe extern "C" fn(*mut Self::Mon) -> omr_status;
    const SKIP: unsafe extern "C" fn(*mut Self::Mon) -> omr_status;
    const CLEAR: unsafe extern "C" fn(*mut Self::Mon, u32) -> omr_status;
    const FAILED: unsafe extern "C" fn(*const Self::Mon, *mut u8) -> omr_status;
    const SAVE: unsafe extern "C" fn(*const Self::Mon, *mut u8, usize, *mut usize) -> omr_status;
    const LOAD: unsafe extern "C" fn(*mut Self::Mon, *const u8, usize) -> omr_status;
}

macro_rules! abi {
    ($t:ty, $mon:ty, $wheels:ty, $bytes:expr, $size:expr, $new:ident, $mecanum:ident, $init:ident, $update:ident,
     $probe:ident, $reset:ident, $skip:ident, $clear:ident, $failed:ident, $save:ident, $load:ident) => {
        impl Abi for $t {
            type Mon = $mon;
            type Wheels = $wheels;
            const STATE_BYTES: usize = $bytes;
            const SIZE: usize = $size;
            const CONFIG_NEW: extern "C" fn(Self, Self) -> omr_monitor_config<Self> = $new;
            const MECANUM: unsafe extern "C" fn(
                Self,
                Self,
                Self,
                Self,
                *mut Self::Wheels,
                *mut *const c_char,
            ) -> omr_status = $mecanum;
            const INIT: unsafe extern "C" fn(
                *mut Self::Mon,
                *const omr_monitor_config<Self>,
                *const Self::Wheels,
                *mut *const c_char,
            ) -> omr_status = $init;
            const UPDATE: unsafe extern "C" fn(
                *mut Self::Mon,
                *const Self,
                *const Self,
                *const Self,
                Self,
                *mut omr_verdict4<Self>,
            ) -> omr_status = $update;
            const PROBE: unsafe extern "C" fn(
                *const Self::Mon,
                *const Self::Wheels,
                *const Self,
                *mut Self,
            ) -> omr_status = $probe;
            const RESET: unsafe extern "C" fn(*mut Self::Mon) -> omr_status = $reset;
            const SKIP: unsafe extern "C" fn(*mut Self::Mon) -> omr_status = $skip;
            const CLEAR: unsafe extern "C" fn(*mut Self::Mon, u32) -> omr_status = $clear;
            const FAILED: unsafe extern "C" fn(*const Self::Mon, *mut u8) -> omr_status = $failed;
            const SAVE: unsafe extern "C" fn(*const Self::Mon, *mut u8, usize, *mut usize) -> omr_status = $save;
            const LOAD: unsafe extern "C" fn(*mut Self::Mon, *const u8, usize) -> omr_status = $load;
        }
    };
}

abi!(
    f32,
    omr_monitor4_f32,
    omr_wheels4_f32,
    OMR_MONITOR4_F32_STATE_BYTES,
    OMR_MONITOR4_F32_SIZE,
    omr_monitor_config_f32_new,
    omr_wheels4_f32_mecanum,
    omr_monitor4_f32_init,
    omr_monitor4_f32_update,
    omr_monitor4_f32_probe,
    omr_monitor4_f32_reset,
    omr_monitor4_f32_skip,
    omr_monitor4_f32_clear,
    omr_monitor4_f32_failed,
    omr_monitor4_f32_save,
    omr_monitor4_f32_load
);
abi!(
    f64,
    omr_monitor4_f64,
    omr_wheels4_f64,
    OMR_MONITOR4_F64_STATE_BYTES,
    OMR_MONITOR4_F64_SIZE,
    omr_monitor_config_f64_new,
    omr_wheels4_f64_mecanum,
    omr_monitor4_f64_init,
    omr_monitor4_f64_update,
    omr_monitor4_f64_probe,
    omr_monitor4_f64_reset,
    omr_monitor4_f64_skip,
    omr_monitor4_f64_clear,
    omr_monitor4_f64_failed,
    omr_monitor4_f64_save,
    omr_monitor4_f64_load
);

/// xorshift64*: a uniform in `[-1, 1)`.
fn uniform(state: &mut u64) -> f64 {
    *state ^= *state >> 12;
    *state ^= *state << 25;
    *state ^= *state >> 27;
    let x = state.wrapping_mul(0x2545_f491_4f6c_dd1d);
    (x >> 11) as f64 / (1u64 << 52) as f64 - 1.0
}

fn bytes_of<U>(x: &U) -> Vec<u8> {
    // SAFETY: reading the bytes of a live value (the storage is plain integer words).
    unsafe { std::slice::from_raw_parts(ptr::from_ref(x).cast::<u8>(), size_of::<U>()) }.to_vec()
}

fn field_str(p: *const c_char) -> Option<String> {
    // SAFETY: the ABI returns null or static NUL-terminated strings.
    (!p.is_null()).then(|| unsafe { CStr::from_ptr(p) }.to_str().expect("ASCII field name").to_owned())
}

/// The bits of each scalar (through `f64`, which every `f32` converts to exactly).
fn bits<T: Real>(x: &[T]) -> Vec<u64> {
    x.iter().map(|v| v.to_f64().to_bits()).collect()
}

/// The ABI's four mecanum wheels and omr-core's same layout.
fn layouts<T: Abi>() -> (Box<T::Wheels>, WheelLayout<T, 4>) {
    let (lx, ly, r, tm) = (T::of(0.25), T::of(0.22), T::of(RADIUS), T::of(TORQUE_MAX));
    let mut w: Box<MaybeUninit<T::Wheels>> = Box::new_uninit();
    // SAFETY: valid storage; `field` may be null.
    let s = unsafe { T::MECANUM(lx, ly, r, tm, w.as_mut_ptr(), ptr::null_mut()) };
    assert_eq!(s, omr_status::OMR_OK);
    // SAFETY: the layout function returned OMR_OK, so the storage holds a layout.
    (unsafe { w.assume_init() }, WheelLayout::mecanum(lx, ly, r, tm).expect("layout"))
}

/// The closed loop's config, as the C struct and as omr-core's.
fn configs<T: Abi>() -> (omr_monitor_config<T>, MonitorConfig<T>) {
    let mut c = T::CONFIG_NEW(T::of(MASS), T::of(INERTIA));
    c.wheel_inertia = T::of(J);
    c.viscous = [100.0, 0.0, 0.0, 0.0, 100.0, 0.0, 0.0, 0.0, 10.0].map(T::of);
    // The plant below is the monitor's model exactly: no parameter tolerance.
    c.model_tolerance = T::zero();
    let mut r = MonitorConfig::<T>::new(T::of(MASS), T::of(INERTIA));
    r.wheel_inertia = T::of(J);
    r.viscous = Matrix3::from_diagonal(&Vector3::new(100.0, 100.0, 10.0)).map(T::of);
    r.model_tolerance = T::zero();
    (c, r)
}

/// A boxed monitor initialised through the ABI.
fn monitor<T: Abi>(cfg: &omr_monitor_config<T>, wheels: &T::Wheels) -> Box<T::Mon> {
    let mut m: Box<MaybeUninit<T::Mon>> = Box::new_uninit();
    let mut field = c"sentinel".as_ptr();
    // SAFETY: valid pointers.
    let s = unsafe { T::INIT(m.as_mut_ptr(), cfg, wheels, &mut field) };
    assert_eq!(s, omr_status::OMR_OK);
    assert!(field.is_null(), "a successful init clears `field`");
    // SAFETY: init returned OMR_OK.
    unsafe { m.assume_init() }
}

fn save<T: Abi>(m: &T::Mon) -> Vec<u8> {
    let mut buf = vec![0u8; T::STATE_BYTES];
    let mut n = 0usize;
    // SAFETY: valid pointers, `buf` of `len` bytes.
    let s = unsafe { T::SAVE(m, buf.as_mut_ptr(), buf.len(), &mut n) };
    assert_eq!((s, n), (omr_status::OMR_OK, T::STATE_BYTES));
    buf
}

fn failed<T: Abi>(m: &T::Mon) -> [u8; 4] {
    let mut out = [9u8; 4];
    // SAFETY: valid pointers.
    assert_eq!(unsafe { T::FAILED(m, out.as_mut_ptr()) }, omr_status::OMR_OK);
    out
}

/// The ABI's verdict against omr-core's, bit for bit.
fn assert_same_verdict<T: Real>(c: &omr_verdict4<T>, r: &Verdict<T, 4>, at: usize) {
    assert_eq!(c.failed, r.failed.map(u8::from), "failed, period {at}");
    assert_eq!(c.suspect, r.suspect.map(u8::from), "suspect, period {at}");
    assert_eq!(c.newly_failed, r.newly_failed.map_or(-1, |k| i32::try_from(k).unwrap()), "newly_failed, period {at}");
    assert_eq!(bits(&c.deficit), bits(&r.deficit), "deficit, period {at}");
    assert_eq!(bits(&c.commanded), bits(&r.commanded), "commanded, period {at}");
    assert_eq!(bits(&c.delta), bits(r.delta.as_slice()), "delta, period {at}");
    let flags = [r.slipping, r.saturated, r.shared, r.settling].map(u8::from);
    assert_eq!([c.slipping, c.saturated, c.shared, c.settling], flags, "flags, period {at}");
}

/// What the closed loop left: the ABI's monitor, omr-core's, the ABI's layout, when the dead
/// wheel was found (s after it died) and in how many periods the probe was active.
struct Run<T: Abi> {
    abi: Box<T::Mon>,
    core: WheelMonitor<T, 4>,
    wheels: Box<T::Wheels>,
    found_after: f64,
    probed: usize,
}

/// [`PERIODS`] periods of the plant, both monitors told the same, every output compared.
fn closed_loop<T: Abi>(seed: u64) -> Run<T> {
    let (wheels, lt) = layouts::<T>();
    let (c_cfg, cfg) = configs::<T>();
    assert_eq!(c_cfg.to_config(), cfg, "the C config is omr-core's");
    let mut m = monitor::<T>(&c_cfg, &wheels);
    let mut core = WheelMonitor::new(cfg, &lt).expect("valid config");
    let layout = WheelLayout::<f64, 4>::mecanum(0.25, 0.22, RADIUS, TORQUE_MAX).unwrap();
    let b = *layout.matrix();
    let viscous = Matrix3::from_diagonal(&Vector3::new(100.0, 100.0, 10.0));
    let m_eff =
        Matrix3::from_diagonal(&Vector3::new(MASS, MASS, INERTIA)) + b * b.transpose() * (J / (RADIUS * RADIUS));
    let m_inv = m_eff.try_inverse().unwrap();
    let (mut v, mut d) = (Vector3::<f64>::zeros(), Vector3::<f64>::zeros());
    let mut rng = seed.max(1);
    let mut asked = [T::of(TORQUE); 4];
    let mut declared = Vec::new();
    let mut probed = 0;
    for k in 0..PERIODS {
        if k % 50 == 0 {
            d = Vector3::new(3.0 * uniform(&mut rng), 3.0 * uniform(&mut rng), 2.0 * uniform(&mut rng));
        }
        let mut sent = [T::of(f64::NAN); 4];
        // SAFETY: valid pointers.
        let s = unsafe { T::PROBE(&*m, &*wheels, asked.as_ptr(), sent.as_mut_ptr()) };
        assert_eq!(s, omr_status::OMR_OK);
        let want = core.probe(&lt, &SVector::from(asked));
        assert_eq!(bits(&sent), bits(want.as_slice()), "probe torques, period {k}");
        probed += usize::from(bits(&sent) != bits(&asked));
        if k == DEAD_FROM - 1 {
            assert!(probed > 0, "the probe was active before the failure");
        }
        let mut delivered = SVector::<f64, 4>::from(sent.map(|x| x.to_f64()));
        if k >= DEAD_FROM {
            delivered[DEAD_WHEEL] = 0.0;
        }
        let coriolis = Vector3::new(-MASS * v[2] * v[1], MASS * v[2] * v[0], 0.0);
        let dv = m_inv * (b * delivered / RADIUS - coriolis - viscous * v + d);
        v += dv * DT;
        let w = b.transpose() * v / RADIUS;
        let (vt, wt) = (v.map(T::of), w.map(T::of));
        let mut out = MaybeUninit::<omr_verdict4<T>>::uninit();
        let (va, wa): ([T; 3], [T; 4]) = (vt.into(), wt.into());
        // SAFETY: valid pointers.
        let s = unsafe { T::UPDATE(&mut *m, va.as_ptr(), wa.as_ptr(), sent.as_ptr(), T::of(DT), out.as_mut_ptr()) };
        assert_eq!(s, omr_status::OMR_OK);
        // SAFETY: update returned OMR_OK, so it wrote the verdict.
        let out = unsafe { out.assume_init() };
        let want = core.update(&vt, &wt, &SVector::from(sent), T::of(DT));
        assert_same_verdict(&out, &want, k);
        if let Some(w) = want.newly_failed {
            declared.push((k, w));
            // The caller stops commanding a wheel declared failed. (Left in the allocation,
            // its missing force stays in the residual with the probe at rest, and omr-core
            // declares a second wheel, wheel 2, some 60 ms later: at 2.110 s (f64) and 2.112 s
            // (f32) on seed 1.)
            if let Some(a) = asked.get_mut(w) {
                *a = T::zero();
            }
        }
        if k % 100 == 99 {
            let mut buf = vec![0u8; T::STATE_BYTES];
            assert_eq!(core.save(&mut buf), Ok(T::STATE_BYTES));
            assert_eq!(save::<T>(&m), buf, "saved bytes, period {k}");
        }
    }
    let [(k, wheel)] = declared[..] else { panic!("one wheel declared, not {declared:?}") };
    assert_eq!(wheel, DEAD_WHEEL, "the right wheel");
    assert!(k >= DEAD_FROM, "a false alarm at period {k}");
    let found_after = (k + 1 - DEAD_FROM) as f64 * DT;
    assert!(found_after <= 0.1, "found {found_after:.3} s after it died");
    assert_eq!(failed::<T>(&m), [0, 1, 0, 0]);
    Run { abi: m, core, wheels, found_after, probed }
}

fn closed_loop_is_omr_core_s<T: Abi>(name: &str) {
    for seed in 1..=3 {
        let r = closed_loop::<T>(seed);
        println!(
            "{name} seed {seed}: dead wheel {DEAD_WHEEL} found {:.0} ms after it died; probe active in {} of {PERIODS} periods",
            r.found_after * 1e3,
            r.probed
        );
    }
}

#[test]
fn monitor_closed_loop_through_the_abi_is_omr_core_s_f32() {
    closed_loop_is_omr_core_s::<f32>("f32");
}

#[test]
fn monitor_closed_loop_through_the_abi_is_omr_core_s_f64() {
    closed_loop_is_omr_core_s::<f64>("f64");
}

/// Reset, clear (an index above 3 ignored), skip and the failed flags through the ABI are
/// omr-core's, judged by the saved bytes.
fn reset_clear_skip_are_omr_core_s<T: Abi>() {
    let Run { mut abi, mut core, .. } = closed_loop::<T>(4);
    let core_bytes = |c: &WheelMonitor<T, 4>| {
        let mut buf = vec![0u8; T::STATE_BYTES];
        c.save(&mut buf).unwrap();
        buf
    };
    // SAFETY: `abi` is an initialised monitor.
    unsafe {
        assert_eq!(T::CLEAR(&mut *abi, 9), omr_status::OMR_OK);
        assert_eq!(T::CLEAR(&mut *abi, u32::MAX), omr_status::OMR_OK);
        assert_eq!(failed::<T>(&abi), [0, 1, 0, 0], "an out-of-range wheel is ignored");
        assert_eq!(T::CLEAR(&mut *abi, 1), omr_status::OMR_OK);
    }
    core.clear(1);
    assert_eq!(failed::<T>(&abi), [0; 4]);
    assert_eq!(save::<T>(&abi), core_bytes(&core));
    // SAFETY: as above.
    assert_eq!(unsafe { T::SKIP(&mut *abi) }, omr_status::OMR_OK);
    core.skip();
    assert_eq!(save::<T>(&abi), core_bytes(&core));
    // SAFETY: as above.
    assert_eq!(unsafe { T::RESET(&mut *abi) }, omr_status::OMR_OK);
    core.reset();
    assert_eq!(save::<T>(&abi), core_bytes(&core));
}

#[test]
fn monitor_reset_clear_skip_are_omr_core_s() {
    reset_clear_skip_are_omr_core_s::<f32>();
    reset_clear_skip_are_omr_core_s::<f64>();
}

/// Every single-byte flip of a saved state (a wheel found failed in it) is refused with a
/// `OMR_STATE_*` status and leaves the monitor's bytes as they were; a good state resumes
/// it; wrong lengths, a foreign scalar type and a too-small save buffer are refused.
fn corrupt_states_are_refused<T: Abi>() {
    let run = closed_loop::<T>(5);
    let good = save::<T>(&run.abi);
    let (c_cfg, _) = configs::<T>();
    let mut fresh = monitor::<T>(&c_cfg, &run.wheels);
    let before = bytes_of(&*fresh);
    for i in 0..good.len() {
        for flip in [0x01u8, 0x40, 0x80] {
            let mut bad = good.clone();
            bad[i] ^= flip;
            // SAFETY: valid pointers, `bad` of `len` bytes.
            let s = unsafe { T::LOAD(&mut *fresh, bad.as_ptr(), bad.len()) };
            use omr_status::*;
            assert!(
                matches!(
                    s,
                    OMR_STATE_BAD_MAGIC
                        | OMR_STATE_UNSUPPORTED_VERSION
                        | OMR_STATE_WRONG_SHAPE
                        | OMR_STATE_BAD_LENGTH
                        | OMR_STATE_BAD_CRC
                        | OMR_STATE_INVALID
                ),
                "byte {i} ^ {flip:#x}: {s:?}"
            );
            assert_eq!(bytes_of(&*fresh), before, "byte {i} ^ {flip:#x} changed the monitor");
        }
    }
    // SAFETY: valid pointers; the lengths are within `good`.
    unsafe {
        assert_eq!(T::LOAD(&mut *fresh, good.as_ptr(), good.len() - 1), omr_status::OMR_STATE_BAD_LENGTH);
        let mut longer = good.clone();
        longer.push(0);
        assert_eq!(T::LOAD(&mut *fresh, longer.as_ptr(), longer.len()), omr_status::OMR_STATE_BAD_LENGTH);
        assert_eq!(T::LOAD(&mut *fresh, good.as_ptr(), 3), omr_status::OMR_STATE_BAD_MAGIC);
        let mut small = vec![0u8; T::STATE_BYTES - 1];
        let mut n = 77usize;
        assert_eq!(T::SAVE(&*fresh, small.as_mut_ptr(), small.len(), &mut n), omr_status::OMR_STATE_BUFFER_TOO_SMALL);
        assert!(small.iter().all(|&b| b == 0) && n == 77, "a refused save writes nothing");
    }
    assert_eq!(bytes_of(&*fresh), before);
    // The good state resumes the monitor: the wheel found failed included.
    // SAFETY: valid pointers.
    assert_eq!(unsafe { T::LOAD(&mut *fresh, good.as_ptr(), good.len()) }, omr_status::OMR_OK);
    assert_eq!(failed::<T>(&fresh), [0, 1, 0, 0]);
    assert_eq!(save::<T>(&fresh), good);
}

#[test]
fn monitor_corrupt_states_are_refused_and_change_nothing() {
    corrupt_states_are_refused::<f32>();
    corrupt_states_are_refused::<f64>();
    // A state of the other scalar type.
    let a = closed_loop::<f32>(6);
    let b = closed_loop::<f64>(6);
    let (s32, s64) = (save::<f32>(&a.abi), save::<f64>(&b.abi));
    let (mut m32, mut m64) = (a.abi, b.abi);
    let (before32, before64) = (bytes_of(&*m32), bytes_of(&*m64));
    // SAFETY: valid pointers and lengths.
    unsafe {
        assert_eq!(omr_monitor4_f64_load(&mut *m64, s32.as_ptr(), s32.len()), omr_status::OMR_STATE_WRONG_SHAPE);
        assert_eq!(omr_monitor4_f32_load(&mut *m32, s64.as_ptr(), s64.len()), omr_status::OMR_STATE_WRONG_SHAPE);
    }
    assert_eq!((bytes_of(&*m32), bytes_of(&*m64)), (before32, before64));
}

/// Init into canary-filled storage; the status, the field name, and whether the storage
/// was written.
fn init_refusal<T: Abi>(cfg: &omr_monitor_config<T>, wheels: &T::Wheels) -> (omr_status, Option<String>, bool) {
    let mut m: Box<MaybeUninit<T::Mon>> = Box::new_uninit();
    // SAFETY: the storage is writable.
    unsafe { ptr::write_bytes(m.as_mut_ptr().cast::<u8>(), 0xa5, T::SIZE) };
    let mut field = c"sentinel".as_ptr();
    // SAFETY: valid pointers.
    let s = unsafe { T::INIT(m.as_mut_ptr(), cfg, wheels, &mut field) };
    // SAFETY: fully written with the canary above (and perhaps by init).
    let bytes = unsafe { std::slice::from_raw_parts(m.as_ptr().cast::<u8>(), T::SIZE) };
    (s, field_str(field), bytes.iter().any(|&b| b != 0xa5))
}

fn refused_fields_are_named<T: Abi>() {
    use omr_status::*;
    let (wheels, _) = layouts::<T>();
    let base = T::CONFIG_NEW(T::of(MASS), T::of(INERTIA));
    type Edit<U> = fn(&mut omr_monitor_config<U>, U);
    // Every field, NaN.
    let nan = T::of(f64::NAN);
    let mut cases: Vec<(&str, Edit<T>)> = vec![
        ("mass", |c, x| c.mass = x),
        ("inertia", |c, x| c.inertia = x),
        ("wheel_inertia", |c, x| c.wheel_inertia = x),
        ("rolling_resistance", |c, x| c.rolling_resistance = x),
        ("rolling_speed", |c, x| c.rolling_speed = x),
        ("disturbance_hold", |c, x| c.disturbance_hold = x),
        ("observer_time", |c, x| c.observer_time = x),
        ("baseline_time", |c, x| c.baseline_time = x),
        ("model_tolerance", |c, x| c.model_tolerance = x),
        ("persistence", |c, x| c.persistence = x),
        ("slip_speed", |c, x| c.slip_speed = x),
        ("probe", |c, x| c.probe = x),
    ];
    let viscous: [Edit<T>; 9] = [
        |c, x| c.viscous[0] = x,
        |c, x| c.viscous[1] = x,
        |c, x| c.viscous[2] = x,
        |c, x| c.viscous[3] = x,
        |c, x| c.viscous[4] = x,
        |c, x| c.viscous[5] = x,
        |c, x| c.viscous[6] = x,
        |c, x| c.viscous[7] = x,
        |c, x| c.viscous[8] = x,
    ];
    cases.extend(viscous.map(|e| ("viscous", e)));
    let disturbance: [Edit<T>; 3] =
        [|c, x| c.disturbance[0] = x, |c, x| c.disturbance[1] = x, |c, x| c.disturbance[2] = x];
    cases.extend(disturbance.map(|e| ("disturbance", e)));
    assert_eq!(cases.len(), 24, "every scalar of the config");
    for (field, edit) in &cases {
        let mut c = base;
        edit(&mut c, nan);
        assert_eq!(
            init_refusal::<T>(&c, &wheels),
            (OMR_CONFIG_NOT_FINITE, Some((*field).to_owned()), false),
            "{field}"
        );
        edit(&mut c, T::of(f64::INFINITY));
        assert_eq!(init_refusal::<T>(&c, &wheels).0, OMR_CONFIG_NOT_FINITE, "{field} = inf");
    }
    // The other kinds.
    type Break<U> = fn(&mut omr_monitor_config<U>);
    let kinds: [(&str, omr_status, Break<T>); 5] = [
        ("mass", OMR_CONFIG_NOT_POSITIVE, |c| c.mass = T::zero()),
        ("wheel_inertia", OMR_CONFIG_NEGATIVE, |c| c.wheel_inertia = T::of(-1.0)),
        ("disturbance", OMR_CONFIG_NEGATIVE, |c| c.disturbance[2] = T::of(-0.5)),
        ("baseline_time", OMR_CONFIG_OUT_OF_RANGE, |c| c.baseline_time = c.observer_time),
        ("slip_speed", OMR_CONFIG_NEGATIVE, |c| c.slip_speed = T::of(-1.0)),
    ];
    for (field, status, edit) in kinds {
        let mut c = base;
        edit(&mut c);
        assert_eq!(init_refusal::<T>(&c, &wheels), (status, Some(field.to_owned()), false), "{field}");
    }
    // The defaults are accepted, and written.
    assert_eq!(init_refusal::<T>(&base, &wheels), (OMR_OK, None, true));
}

#[test]
fn monitor_refused_config_fields_are_named() {
    refused_fields_are_named::<f32>();
    refused_fields_are_named::<f64>();
}

/// The C config carries every field of omr-core's: the defaults of `_new` are
/// `MonitorConfig::new`'s, and a config with a distinct value in every field crosses
/// `from_config` / `to_config` unchanged, `viscous` row-major.
#[test]
fn monitor_config_carries_every_field() {
    assert_eq!(omr_monitor_config_f32_new(90.0, 7.0).to_config(), MonitorConfig::<f32>::new(90.0, 7.0));
    assert_eq!(omr_monitor_config_f64_new(90.0, 7.0).to_config(), MonitorConfig::<f64>::new(90.0, 7.0));
    let mut c = MonitorConfig::<f64>::new(1.0, 2.0);
    c.wheel_inertia = 3.0;
    c.viscous = Matrix3::new(4.0, 5.0, 6.0, 7.0, 8.0, 9.0, 10.0, 11.0, 12.0);
    c.rolling_resistance = 13.0;
    c.rolling_speed = 14.0;
    c.disturbance = Vector3::new(15.0, 16.0, 17.0);
    c.disturbance_hold = 18.0;
    c.observer_time = 19.0;
    c.baseline_time = 20.0;
    c.model_tolerance = 21.0;
    c.persistence = 22.0;
    c.slip_speed = 23.0;
    c.probe = 24.0;
    let cc = omr_monitor_config::from_config(&c);
    assert_eq!(cc.viscous, [4.0, 5.0, 6.0, 7.0, 8.0, 9.0, 10.0, 11.0, 12.0], "row-major");
    assert_eq!(cc.to_config(), c);
    let mut all = vec![cc.mass, cc.inertia, cc.wheel_inertia];
    all.extend(cc.viscous);
    all.extend([cc.rolling_resistance, cc.rolling_speed]);
    all.extend(cc.disturbance);
    all.extend([cc.disturbance_hold, cc.observer_time, cc.baseline_time, cc.model_tolerance]);
    all.extend([cc.persistence, cc.slip_speed, cc.probe]);
    assert_eq!(all, (1..=24).map(f64::from).collect::<Vec<_>>());
    assert_eq!(size_of::<omr_monitor_config<f64>>(), 24 * 8, "no field besides these");
}

fn null_pointers_are_refused<T: Abi>() {
    use omr_status::*;
    let (wheels, _) = layouts::<T>();
    let cfg = T::CONFIG_NEW(T::of(MASS), T::of(INERTIA));
    let mut m = monitor::<T>(&cfg, &wheels);
    // Feed a few periods so that the state is not the initial one.
    let (v, w, t) = ([T::of(0.1), T::zero(), T::zero()], [T::of(1.0); 4], [T::of(0.2); 4]);
    for _ in 0..20 {
        let mut out = MaybeUninit::<omr_verdict4<T>>::uninit();
        // SAFETY: valid pointers.
        let s = unsafe { T::UPDATE(&mut *m, v.as_ptr(), w.as_ptr(), t.as_ptr(), T::of(DT), out.as_mut_ptr()) };
        assert_eq!(s, OMR_OK);
    }
    let before = bytes_of(&*m);
    let mp: *mut T::Mon = &mut *m;
    let wp: *const T::Wheels = &*wheels;
    let mut field = c"sentinel".as_ptr();
    let mut raw = vec![0u64; T::SIZE / 8 + 2];
    let misaligned = raw.as_mut_ptr().cast::<u8>().wrapping_add(1).cast::<T::Mon>();
    let nul = ptr::null::<T>();
    // SAFETY: every pointer is null or misaligned (refused before use) or valid.
    unsafe {
        assert_eq!(T::INIT(ptr::null_mut(), &cfg, wp, &mut field), OMR_BAD_POINTER);
        assert!(field.is_null(), "a bad-pointer refusal names no field");
        assert_eq!(T::INIT(mp, ptr::null(), wp, &mut field), OMR_BAD_POINTER);
        assert_eq!(T::INIT(mp, &cfg, ptr::null(), &mut field), OMR_BAD_POINTER);
        assert_eq!(T::INIT(misaligned, &cfg, wp, ptr::null_mut()), OMR_BAD_POINTER);
        assert!(raw.iter().all(|&x| x == 0), "misaligned storage was not written");
        let mut out = MaybeUninit::<omr_verdict4<T>>::uninit();
        ptr::write_bytes(out.as_mut_ptr().cast::<u8>(), 0x5a, size_of::<omr_verdict4<T>>());
        let canary = bytes_of(&out);
        let o = out.as_mut_ptr();
        let dt = T::of(DT);
        assert_eq!(T::UPDATE(ptr::null_mut(), v.as_ptr(), w.as_ptr(), t.as_ptr(), dt, o), OMR_BAD_POINTER);
        assert_eq!(T::UPDATE(misaligned, v.as_ptr(), w.as_ptr(), t.as_ptr(), dt, o), OMR_BAD_POINTER);
        assert_eq!(T::UPDATE(mp, nul, w.as_ptr(), t.as_ptr(), dt, o), OMR_BAD_POINTER);
        assert_eq!(T::UPDATE(mp, v.as_ptr(), nul, t.as_ptr(), dt, o), OMR_BAD_POINTER);
        assert_eq!(T::UPDATE(mp, v.as_ptr(), w.as_ptr(), nul, dt, o), OMR_BAD_POINTER);
        assert_eq!(T::UPDATE(mp, v.as_ptr(), w.as_ptr(), t.as_ptr(), dt, ptr::null_mut()), OMR_BAD_POINTER);
        assert_eq!(bytes_of(&out), canary, "a refused update writes no verdict");
        let mut p = [T::of(7.0); 4];
        assert_eq!(T::PROBE(ptr::null(), wp, t.as_ptr(), p.as_mut_ptr()), OMR_BAD_POINTER);
        assert_eq!(T::PROBE(mp, ptr::null(), t.as_ptr(), p.as_mut_ptr()), OMR_BAD_POINTER);
        assert_eq!(T::PROBE(mp, wp, nul, p.as_mut_ptr()), OMR_BAD_POINTER);
        assert_eq!(T::PROBE(mp, wp, t.as_ptr(), ptr::null_mut()), OMR_BAD_POINTER);
        assert_eq!(bits(&p), bits(&[T::of(7.0); 4]), "a refused probe writes nothing");
        assert_eq!(T::RESET(ptr::null_mut()), OMR_BAD_POINTER);
        assert_eq!(T::SKIP(ptr::null_mut()), OMR_BAD_POINTER);
        assert_eq!(T::SKIP(misaligned), OMR_BAD_POINTER);
        assert_eq!(T::CLEAR(ptr::null_mut(), 0), OMR_BAD_POINTER);
        let mut f = [9u8; 4];
        assert_eq!(T::FAILED(ptr::null(), f.as_mut_ptr()), OMR_BAD_POINTER);
        assert_eq!(T::FAILED(mp, ptr::null_mut()), OMR_BAD_POINTER);
        assert_eq!(f, [9; 4]);
        let mut buf = vec![0u8; T::STATE_BYTES];
        let mut n = 5usize;
        assert_eq!(T::SAVE(ptr::null(), buf.as_mut_ptr(), buf.len(), &mut n), OMR_BAD_POINTER);
        assert_eq!(T::SAVE(mp, ptr::null_mut(), buf.len(), &mut n), OMR_BAD_POINTER);
        assert_eq!(T::SAVE(mp, buf.as_mut_ptr(), usize::MAX, &mut n), OMR_BAD_POINTER);
        assert_eq!(n, 5);
        assert_eq!(T::SAVE(mp, buf.as_mut_ptr(), buf.len(), ptr::null_mut()), OMR_OK, "`written` may be NULL");
        assert_eq!(T::LOAD(ptr::null_mut(), buf.as_ptr(), buf.len()), OMR_BAD_POINTER);
        assert_eq!(T::LOAD(mp, ptr::null(), buf.len()), OMR_BAD_POINTER);
        assert_eq!(T::LOAD(mp, buf.as_ptr(), usize::MAX), OMR_BAD_POINTER);
    }
    assert_eq!(bytes_of(&*m), before, "no refused call changed the monitor");
    // The probe may write over its input.
    let (_, lt) = layouts::<T>();
    let mut io = [T::of(0.3), T::of(0.1), T::of(-0.2), T::of(0.05)];
    let copy = io;
    // SAFETY: `io` is valid for reading and writing 4 scalars.
    assert_eq!(unsafe { T::PROBE(&*m, &*wheels, io.as_ptr(), io.as_mut_ptr()) }, OMR_OK);
    let mut core = WheelMonitor::new(cfg.to_config(), &lt).unwrap();
    let state = save::<T>(&m);
    core.load(&state).unwrap();
    assert_eq!(bits(&io), bits(core.probe(&lt, &SVector::from(copy)).as_slice()));
}

#[test]
fn monitor_null_and_misaligned_pointers_are_refused_and_change_nothing() {
    null_pointers_are_refused::<f32>();
    null_pointers_are_refused::<f64>();
}

/// `tests/c/monitor_use.c` (every monitor function, `float` and `double`) compiled as C99
/// and linked hosted against `lib`, plus `extra` sources.
#[cfg(all(target_arch = "x86_64", target_os = "linux"))]
fn monitor_program(lib: &std::path::Path, name: &str, extra: &[std::path::PathBuf]) -> std::process::Output {
    let c = crate::crate_dir().join("tests").join("c");
    let exe = crate::scratch(name).join("monitor_use");
    let out = std::process::Command::new("cc")
        .args(["-std=c99", "-O2"])
        .args(crate::STRICT)
        .arg("-I")
        .arg(crate::crate_dir().join("include"))
        .arg(c.join("monitor_use.c"))
        .args(extra)
        .arg(lib)
        .arg("-o")
        .arg(&exe)
        .output()
        .expect("run cc");
    if !out.status.success() {
        return out;
    }
    std::process::Command::new(&exe).output().expect("run monitor_use")
}

/// The C program links the release staticlib and runs without an unexpected status; linked
/// against the link-check staticlib, no surviving panic site is omr-ffi's own (the list,
/// omr-core's, is printed: `--nocapture`).
#[cfg(all(target_arch = "x86_64", target_os = "linux"))]
#[test]
fn monitor_c_program_links_runs_and_has_no_panic_site_of_omr_ffi() {
    use crate::c_program::{PANIC_SYMBOL, in_omr_ffi};
    use crate::{Lib, staticlib};
    let out = monitor_program(staticlib(Lib::Release), "monitor_c", &[]);
    assert!(
        out.status.success(),
        "monitor_use (release staticlib) failed ({}):\n{}",
        out.status,
        String::from_utf8_lossy(&out.stderr)
    );
    let out = monitor_program(staticlib(Lib::LinkCheck), "monitor_c_link_check", &[]);
    if out.status.success() {
        println!("monitor_use links against the link-check staticlib: no panic path survives");
        return;
    }
    let stub = crate::crate_dir().join("tests").join("c").join("panic_stub.c");
    let diag = crate::scratch("monitor_c_diagnose").join("monitor_use");
    let link = std::process::Command::new("cc")
        .args(["-std=c99", "-O2"])
        .arg("-I")
        .arg(crate::crate_dir().join("include"))
        .arg(crate::crate_dir().join("tests").join("c").join("monitor_use.c"))
        .arg(&stub)
        .arg(staticlib(Lib::LinkCheck))
        .arg("-o")
        .arg(&diag)
        .output()
        .expect("run cc");
    assert!(link.status.success(), "the diagnosis link failed:\n{}", String::from_utf8_lossy(&link.stderr));
    let sites = omr_testkit::panic_sites::panic_sites(&diag, PANIC_SYMBOL);
    println!("monitor_use against the link-check staticlib: {} panic site(s) survive:", sites.len());
    for s in &sites {
        println!("  {s}");
    }
    assert!(!sites.is_empty() && !sites[0].starts_with('('), "the diagnosis failed: {sites:?}");
    let own: Vec<&String> = sites.iter().filter(|s| in_omr_ffi(s)).collect();
    assert!(own.is_empty(), "panic sites in omr-ffi's own code:\n{own:#?}");
}
