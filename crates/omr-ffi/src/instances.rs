//! The C functions of each instantiation (`f32` K = 25, `f32` K = 100, `f64` K = 25).
//! Written out (cbindgen does not expand macros); each forwards to the generic body with
//! the storage cast to the Rust type, which the asserts in `handle.rs` show fits and is
//! aligned.

use core::ffi::{c_char, c_void};

use crate::config::omr_config;
use crate::handle::{init, omr_f32k25, omr_f32k100, omr_f64k25, omr_wheels4_f32, omr_wheels4_f64};
use crate::persist::{load, reset, save};
use crate::status::{omr_faults, omr_status};
use crate::step::{omr_input, omr_model_fn, omr_output, step, step_model, step_wheels};
use crate::wheels::omr_allocation4;

/// Validates `cfg` and writes a new controller into `ctrl` (uninitialised storage is
/// fine; an initialised controller is replaced). Returns `OMR_OK`, or a refusal with
/// `ctrl` untouched and, for a config field, `*field` naming it (`field` may be `NULL`).
///
/// # Safety
/// `ctrl`, `cfg`, `field`: null, or valid for their types.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn omr_f32k25_init(
    ctrl: *mut omr_f32k25,
    cfg: *const omr_config<f32>,
    field: *mut *const c_char,
) -> omr_status {
    // SAFETY: forwarded contract; the storage holds a `Controller<f32, 25>`.
    unsafe { init::<f32, 25>(ctrl.cast(), cfg, field) }
}

/// One control step over `dt` seconds (`dt > 0`, finite; above `dt_max` clamped or
/// refused): writes every term to `*out` and returns its `faults`. A refused step writes a
/// zero wrench and leaves the controller unchanged bit for bit.
///
/// # Safety
/// `ctrl` null or initialised by `omr_f32k25_init`; `in`, `out` null or valid.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn omr_f32k25_step(
    ctrl: *mut omr_f32k25,
    input: *const omr_input<f32>,
    dt: f32,
    out: *mut omr_output<f32>,
) -> omr_faults {
    // SAFETY: forwarded contract.
    unsafe { step::<f32, 25>(ctrl.cast(), input, dt, out) }
}

/// A step over `dt` seconds followed by the allocation of its wrench to the wheels of
/// `wheels` (minimum-norm torques scaled as a whole to the torque limit; a saturated
/// allocation holds the next step's learning term that would push further into it).
/// Writes `*out` and `*alloc`, returns the faults. A refused step allocates zero torques.
///
/// # Safety
/// `ctrl` null or initialised; `wheels` null or made by a `omr_wheels4_f32_*` function;
/// `in`, `out`, `alloc` null or valid.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn omr_f32k25_step_wheels(
    ctrl: *mut omr_f32k25,
    input: *const omr_input<f32>,
    dt: f32,
    wheels: *const omr_wheels4_f32,
    out: *mut omr_output<f32>,
    alloc: *mut omr_allocation4<f32>,
) -> omr_faults {
    // SAFETY: forwarded contract; the layout storage holds a `WheelLayout<f32, 4>`.
    unsafe { step_wheels::<f32, 25>(ctrl.cast(), input, dt, wheels.cast(), out, alloc) }
}

/// `omr_f32k25_step_wheels` with a known model wrench added: `model(tracking, user,
/// out)` is called once with this step's steps 1-5 (`omr_tracking_f32`) and writes the
/// wrench `[Fx, Fy, Mz]` (N, N, N m, body frame) that is added to the law's before the
/// allocation (`out->model`; the anti-windup judges the sum). The network does not learn
/// it: give the part of the plant it cannot represent, such as the wheels' Coulomb rolling
/// resistance at `v_r`. A non-finite model wrench (or one not written) refuses the step
/// with `OMR_FAULT_INPUT_NOT_FINITE`, one beyond the safe range with
/// `OMR_FAULT_OUT_OF_RANGE`, state unchanged; `model` is not called when the input is not
/// finite. A null `model` is a bad pointer.
///
/// # Safety
/// As `omr_f32k25_step_wheels`; `model` null or a function that writes three floats to
/// `out`, does not unwind and does not use the controller.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn omr_f32k25_step_model(
    ctrl: *mut omr_f32k25,
    input: *const omr_input<f32>,
    dt: f32,
    wheels: *const omr_wheels4_f32,
    model: omr_model_fn<f32>,
    user: *mut c_void,
    out: *mut omr_output<f32>,
    alloc: *mut omr_allocation4<f32>,
) -> omr_faults {
    // SAFETY: forwarded contract; the layout storage holds a `WheelLayout<f32, 4>`.
    unsafe { step_model::<f32, 25>(ctrl.cast(), input, dt, wheels.cast(), model, user, out, alloc) }
}

/// Writes the adapted state to `buf[0 .. OMR_F32K25_STATE_BYTES]` (the rest of `buf` is
/// left as it was) and `*written = OMR_F32K25_STATE_BYTES` (`written` may be `NULL`).
/// `len` is the buffer's length in bytes; shorter than the state: refused, nothing written.
///
/// # Safety
/// `ctrl` null or initialised; `buf` null or valid for `len` bytes; `written` null or valid.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn omr_f32k25_save(
    ctrl: *const omr_f32k25,
    buf: *mut u8,
    len: usize,
    written: *mut usize,
) -> omr_status {
    // SAFETY: forwarded contract.
    unsafe { save::<f32, 25>(ctrl.cast(), buf, len, written) }
}

/// Replaces the adapted state with one `omr_f32k25_save` wrote: `len` must be exactly
/// `OMR_F32K25_STATE_BYTES`. Refused (`OMR_STATE_*`) with the controller unchanged bit for
/// bit when the bytes are not a valid state for it (CRC, shape, contents).
///
/// # Safety
/// `ctrl` null or initialised; `buf` null or valid for `len` bytes.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn omr_f32k25_load(ctrl: *mut omr_f32k25, buf: *const u8, len: usize) -> omr_status {
    // SAFETY: forwarded contract.
    unsafe { load::<f32, 25>(ctrl.cast(), buf, len) }
}

/// Back to the state `omr_f32k25_init` made (weights, neuron pool, clocks, anti-windup
/// memory); the config is kept. The next steps are bit-identical to a fresh controller's.
///
/// # Safety
/// `ctrl` null or initialised.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn omr_f32k25_reset(ctrl: *mut omr_f32k25) -> omr_status {
    // SAFETY: forwarded contract.
    unsafe { reset::<f32, 25>(ctrl.cast()) }
}

/// See `omr_f32k25_init` (100 neurons).
///
/// # Safety
/// As `omr_f32k25_init`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn omr_f32k100_init(
    ctrl: *mut omr_f32k100,
    cfg: *const omr_config<f32>,
    field: *mut *const c_char,
) -> omr_status {
    // SAFETY: forwarded contract; the storage holds a `Controller<f32, 100>`.
    unsafe { init::<f32, 100>(ctrl.cast(), cfg, field) }
}

/// See `omr_f32k25_step` (100 neurons).
///
/// # Safety
/// As `omr_f32k25_step`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn omr_f32k100_step(
    ctrl: *mut omr_f32k100,
    input: *const omr_input<f32>,
    dt: f32,
    out: *mut omr_output<f32>,
) -> omr_faults {
    // SAFETY: forwarded contract.
    unsafe { step::<f32, 100>(ctrl.cast(), input, dt, out) }
}

/// See `omr_f32k25_step_wheels` (100 neurons).
///
/// # Safety
/// As `omr_f32k25_step_wheels`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn omr_f32k100_step_wheels(
    ctrl: *mut omr_f32k100,
    input: *const omr_input<f32>,
    dt: f32,
    wheels: *const omr_wheels4_f32,
    out: *mut omr_output<f32>,
    alloc: *mut omr_allocation4<f32>,
) -> omr_faults {
    // SAFETY: forwarded contract.
    unsafe { step_wheels::<f32, 100>(ctrl.cast(), input, dt, wheels.cast(), out, alloc) }
}

/// See `omr_f32k25_step_model` (100 neurons).
///
/// # Safety
/// As `omr_f32k25_step_model`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn omr_f32k100_step_model(
    ctrl: *mut omr_f32k100,
    input: *const omr_input<f32>,
    dt: f32,
    wheels: *const omr_wheels4_f32,
    model: omr_model_fn<f32>,
    user: *mut c_void,
    out: *mut omr_output<f32>,
    alloc: *mut omr_allocation4<f32>,
) -> omr_faults {
    // SAFETY: forwarded contract; the layout storage holds a `WheelLayout<f32, 4>`.
    unsafe { step_model::<f32, 100>(ctrl.cast(), input, dt, wheels.cast(), model, user, out, alloc) }
}

/// See `omr_f32k25_save` (`OMR_F32K100_STATE_BYTES`).
///
/// # Safety
/// As `omr_f32k25_save`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn omr_f32k100_save(
    ctrl: *const omr_f32k100,
    buf: *mut u8,
    len: usize,
    written: *mut usize,
) -> omr_status {
    // SAFETY: forwarded contract.
    unsafe { save::<f32, 100>(ctrl.cast(), buf, len, written) }
}

/// See `omr_f32k25_load` (`OMR_F32K100_STATE_BYTES`).
///
/// # Safety
/// As `omr_f32k25_load`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn omr_f32k100_load(ctrl: *mut omr_f32k100, buf: *const u8, len: usize) -> omr_status {
    // SAFETY: forwarded contract.
    unsafe { load::<f32, 100>(ctrl.cast(), buf, len) }
}

/// See `omr_f32k25_reset`.
///
/// # Safety
/// As `omr_f32k25_reset`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn omr_f32k100_reset(ctrl: *mut omr_f32k100) -> omr_status {
    // SAFETY: forwarded contract.
    unsafe { reset::<f32, 100>(ctrl.cast()) }
}

/// See `omr_f32k25_init` (`double` scalars, 25 neurons).
///
/// # Safety
/// As `omr_f32k25_init`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn omr_f64k25_init(
    ctrl: *mut omr_f64k25,
    cfg: *const omr_config<f64>,
    field: *mut *const c_char,
) -> omr_status {
    // SAFETY: forwarded contract; the storage holds a `Controller<f64, 25>`.
    unsafe { init::<f64, 25>(ctrl.cast(), cfg, field) }
}

/// See `omr_f32k25_step` (`double` scalars; `dt` in s).
///
/// # Safety
/// As `omr_f32k25_step`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn omr_f64k25_step(
    ctrl: *mut omr_f64k25,
    input: *const omr_input<f64>,
    dt: f64,
    out: *mut omr_output<f64>,
) -> omr_faults {
    // SAFETY: forwarded contract.
    unsafe { step::<f64, 25>(ctrl.cast(), input, dt, out) }
}

/// See `omr_f32k25_step_wheels` (`double` scalars).
///
/// # Safety
/// As `omr_f32k25_step_wheels`, with a `omr_wheels4_f64_*` layout.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn omr_f64k25_step_wheels(
    ctrl: *mut omr_f64k25,
    input: *const omr_input<f64>,
    dt: f64,
    wheels: *const omr_wheels4_f64,
    out: *mut omr_output<f64>,
    alloc: *mut omr_allocation4<f64>,
) -> omr_faults {
    // SAFETY: forwarded contract; the layout storage holds a `WheelLayout<f64, 4>`.
    unsafe { step_wheels::<f64, 25>(ctrl.cast(), input, dt, wheels.cast(), out, alloc) }
}

/// See `omr_f32k25_step_model` (f64).
///
/// # Safety
/// As `omr_f32k25_step_model`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn omr_f64k25_step_model(
    ctrl: *mut omr_f64k25,
    input: *const omr_input<f64>,
    dt: f64,
    wheels: *const omr_wheels4_f64,
    model: omr_model_fn<f64>,
    user: *mut c_void,
    out: *mut omr_output<f64>,
    alloc: *mut omr_allocation4<f64>,
) -> omr_faults {
    // SAFETY: forwarded contract; the layout storage holds a `WheelLayout<f64, 4>`.
    unsafe { step_model::<f64, 25>(ctrl.cast(), input, dt, wheels.cast(), model, user, out, alloc) }
}

/// See `omr_f32k25_save` (`OMR_F64K25_STATE_BYTES`).
///
/// # Safety
/// As `omr_f32k25_save`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn omr_f64k25_save(
    ctrl: *const omr_f64k25,
    buf: *mut u8,
    len: usize,
    written: *mut usize,
) -> omr_status {
    // SAFETY: forwarded contract.
    unsafe { save::<f64, 25>(ctrl.cast(), buf, len, written) }
}

/// See `omr_f32k25_load` (`OMR_F64K25_STATE_BYTES`).
///
/// # Safety
/// As `omr_f32k25_load`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn omr_f64k25_load(ctrl: *mut omr_f64k25, buf: *const u8, len: usize) -> omr_status {
    // SAFETY: forwarded contract.
    unsafe { load::<f64, 25>(ctrl.cast(), buf, len) }
}

/// See `omr_f32k25_reset`.
///
/// # Safety
/// As `omr_f32k25_reset`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn omr_f64k25_reset(ctrl: *mut omr_f64k25) -> omr_status {
    // SAFETY: forwarded contract.
    unsafe { reset::<f64, 25>(ctrl.cast()) }
}
