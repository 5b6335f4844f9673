//! One control step: the input and output structs and the generic bodies of
//! `omr_*_step`, `omr_*_step_wheels` and `omr_*_step_model`.

use core::ffi::c_void;

use omr_core::nalgebra::Vector3;
use omr_core::{Controller, Input, Output, Real, Tracking, WheelLayout};

use crate::raw::{as_mut, as_ref};
use crate::status::{OMR_FAULT_BAD_POINTER, OMR_FAULT_REJECTED, omr_faults};
use crate::wheels::omr_allocation4;
use crate::{a3, v3};

/// What the controller measures and is asked to follow at one instant.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct omr_input<T> {
    /// Measured pose `[x, y, phi]`, world frame. Units: m, m, rad.
    pub q: [T; 3],
    /// Measured velocity `[vx, vy, w]`, body frame. Units: m/s, m/s, rad/s.
    pub v: [T; 3],
    /// Desired pose, world frame. Units: m, m, rad.
    pub q_d: [T; 3],
    /// Desired velocity, world frame. Units: m/s, m/s, rad/s.
    pub dq_d: [T; 3],
    /// Desired acceleration, world frame. Units: m/s^2, m/s^2, rad/s^2.
    pub ddq_d: [T; 3],
}

/// Everything one step computed, term by term. `tau = network + feedback + robust + pd +
/// model`.
/// On a refused step every array is zero, `w_norm` is the unchanged weight norm and
/// `faults` says why.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct omr_output<T> {
    /// Commanded body wrench `[Fx, Fy, Mz]`. Units: N, N, N m.
    pub tau: [T; 3],
    /// Network term `W^T phi` (eq. 18), weights before this step's update. Units: N, N, N m.
    pub network: [T; 3],
    /// Feedback term `J^T Kd s` (eq. 17). Units: N, N, N m.
    pub feedback: [T; 3],
    /// Robust term `alpha` (eq. 23, with the boundary layer). Units: N, N, N m.
    pub robust: [T; 3],
    /// Parallel PD assist term; zero when off or faded. Units: N, N, N m.
    pub pd: [T; 3],
    /// The caller's model wrench (`omr_*_step_model`); zero from the other steps. Units:
    /// N, N, N m.
    pub model: [T; 3],
    /// Tracking error `e = q_d - q`, heading wrapped to (-pi, pi], world frame.
    /// Units: m, m, rad.
    pub e: [T; 3],
    /// Velocity error `de = dq_d - J v`, world frame. Units: m/s, m/s, rad/s.
    pub de: [T; 3],
    /// Filtered error `s = de + lambda e` (eq. 7), world frame. Units: m/s, m/s, rad/s.
    pub s: [T; 3],
    /// Filtered error in the body frame, `s_b = J^T s`. Units: m/s, m/s, rad/s.
    pub s_b: [T; 3],
    /// `||W||_F` after this step. Units: N.
    pub w_norm: T,
    /// The `dt` the update used (after clamping), 0 when nothing was updated. Units: s.
    pub dt_used: T,
    /// Awake neurons after this step (K without dormancy). Unitless count.
    pub awake: u32,
    /// What went wrong or was limited in this step (`OMR_FAULT_*` bits); also the
    /// step function's return value.
    pub faults: omr_faults,
}

impl<T: Real> omr_input<T> {
    /// The omr-core input.
    pub fn to_input(&self) -> Input<T> {
        Input { q: v3(self.q), v: v3(self.v), q_d: v3(self.q_d), dq_d: v3(self.dq_d), ddq_d: v3(self.ddq_d) }
    }
}

impl<T: Real> omr_output<T> {
    /// The C view of an omr-core output.
    pub fn from_output(o: &Output<T>) -> Self {
        Self {
            tau: a3(o.tau),
            network: a3(o.network),
            feedback: a3(o.feedback),
            robust: a3(o.robust),
            pd: a3(o.pd),
            model: a3(o.model),
            e: a3(o.e),
            de: a3(o.de),
            s: a3(o.s),
            s_b: a3(o.s_b),
            w_norm: o.w_norm,
            dt_used: o.dt_used,
            awake: u32::try_from(o.awake).unwrap_or(u32::MAX),
            faults: u32::from(o.faults.bits()),
        }
    }

    /// What a step refused for a bad pointer writes (when `out` itself is usable).
    fn bad_pointer() -> Self {
        let z = [T::zero(); 3];
        Self {
            tau: z,
            network: z,
            feedback: z,
            robust: z,
            pd: z,
            model: z,
            e: z,
            de: z,
            s: z,
            s_b: z,
            w_norm: T::zero(),
            dt_used: T::zero(),
            awake: 0,
            faults: OMR_FAULT_REJECTED | OMR_FAULT_BAD_POINTER,
        }
    }
}

/// # Safety
/// Each pointer null, or valid for its type (`ctrl` initialised by `init`).
pub(crate) unsafe fn step<T: Real, const K: usize>(
    ctrl: *mut Controller<T, K>,
    input: *const omr_input<T>,
    dt: T,
    out: *mut omr_output<T>,
) -> omr_faults {
    // SAFETY: forwarded contract.
    let (c, i, o) = unsafe { (as_mut(ctrl), as_ref(input), as_mut(out)) };
    match (c, i, o) {
        (Some(c), Some(i), Some(o)) => {
            *o = omr_output::from_output(&c.step(&i.to_input(), dt));
            o.faults
        }
        (_, _, o) => {
            if let Some(o) = o {
                *o = omr_output::bad_pointer();
            }
            OMR_FAULT_REJECTED | OMR_FAULT_BAD_POINTER
        }
    }
}

/// # Safety
/// Each pointer null, or valid for its type (`ctrl` initialised by `init`, `wheels` by a
/// layout function).
pub(crate) unsafe fn step_wheels<T: Real, const K: usize>(
    ctrl: *mut Controller<T, K>,
    input: *const omr_input<T>,
    dt: T,
    wheels: *const WheelLayout<T, 4>,
    out: *mut omr_output<T>,
    alloc: *mut omr_allocation4<T>,
) -> omr_faults {
    // SAFETY: forwarded contract.
    let (c, i, w, o, a) = unsafe { (as_mut(ctrl), as_ref(input), as_ref(wheels), as_mut(out), as_mut(alloc)) };
    match (c, i, w, o, a) {
        (Some(c), Some(i), Some(w), Some(o), Some(a)) => {
            let (out, alloc) = c.step_with_wheels(&i.to_input(), dt, w);
            *o = omr_output::from_output(&out);
            *a = omr_allocation4::from_allocation(&alloc);
            o.faults
        }
        (_, _, _, o, a) => {
            if let Some(o) = o {
                *o = omr_output::bad_pointer();
            }
            if let Some(a) = a {
                *a = omr_allocation4::zero();
            }
            OMR_FAULT_REJECTED | OMR_FAULT_BAD_POINTER
        }
    }
}

/// Steps 1-5 of the law for this step, what a model wrench may depend on
/// (`omr_*_step_model`).
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct omr_tracking<T> {
    /// Tracking error `e = q_d - q`, world frame. Units: m, m, rad.
    pub e: [T; 3],
    /// Velocity error `de`, world frame. Units: m/s, m/s, rad/s.
    pub de: [T; 3],
    /// Filtered error `s = de + lambda e`, world frame. Units: m/s, m/s, rad/s.
    pub s: [T; 3],
    /// Virtual reference velocity `v_r`, body frame. Units: m/s, m/s, rad/s.
    pub v_r: [T; 3],
    /// Its derivative `dv_r`, body frame. Units: m/s^2, m/s^2, rad/s^2.
    pub dv_r: [T; 3],
}

/// The caller's model: writes the model wrench `[Fx, Fy, Mz]` (N, N, N m, body frame) for
/// this step's tracking quantities into `out[0..3]`. `user` is the pointer the step was
/// given. It must not unwind (C code cannot) and must not call back into the controller.
pub type omr_model_fn<T> =
    Option<unsafe extern "C" fn(tracking: *const omr_tracking<T>, user: *mut c_void, out: *mut T)>;

/// # Safety
/// Each pointer null, or valid for its type (`ctrl` initialised, `wheels` a layout);
/// `model` null or a function that honours [`omr_model_fn`]'s contract for `user`.
pub(crate) unsafe fn step_model<T: Real, const K: usize>(
    ctrl: *mut Controller<T, K>,
    input: *const omr_input<T>,
    dt: T,
    wheels: *const WheelLayout<T, 4>,
    model: omr_model_fn<T>,
    user: *mut c_void,
    out: *mut omr_output<T>,
    alloc: *mut omr_allocation4<T>,
) -> omr_faults {
    // SAFETY: forwarded contract.
    let (c, i, w, o, a) = unsafe { (as_mut(ctrl), as_ref(input), as_ref(wheels), as_mut(out), as_mut(alloc)) };
    match (c, i, w, model, o, a) {
        (Some(c), Some(i), Some(w), Some(f), Some(o), Some(a)) => {
            let m = |tr: &Tracking<T>| {
                let t = omr_tracking { e: a3(tr.e), de: a3(tr.de), s: a3(tr.s), v_r: a3(tr.v_r), dv_r: a3(tr.dv_r) };
                // NaN until written: a function that writes nothing is refused, not read as 0.
                let mut m = [T::of(f64::NAN); 3];
                // SAFETY: `t` and `m` live across the call; `f` and `user` are the caller's.
                unsafe { f(&t, user, m.as_mut_ptr()) };
                Vector3::new(m[0], m[1], m[2])
            };
            let (out, alloc) = c.step_with_model(&i.to_input(), dt, w, m);
            *o = omr_output::from_output(&out);
            *a = omr_allocation4::from_allocation(&alloc);
            o.faults
        }
        (_, _, _, _, o, a) => {
            if let Some(o) = o {
                *o = omr_output::bad_pointer();
            }
            if let Some(a) = a {
                *a = omr_allocation4::zero();
            }
            OMR_FAULT_REJECTED | OMR_FAULT_BAD_POINTER
        }
    }
}
