//! The C functions of each instantiation (`f32` K = 25, `f32` K = 100, `f64` K = 25; the
//! four-wheel monitor in `f32` and `f64`).
//! Written out (cbindgen does not expand macros); each forwards to the generic body with
//! the storage cast to the Rust type, which the asserts in `handle.rs` show fits and is
//! aligned.

use core::ffi::{c_char, c_void};

use crate::config::omr_config;
use crate::handle::{init, omr_f32k25, omr_f32k100, omr_f64k25, omr_wheels4_f32, omr_wheels4_f64};
use crate::monitor::{self, omr_monitor_config, omr_monitor4_f32, omr_monitor4_f64, omr_verdict4};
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

/// Validates `cfg` and writes a new four-wheel failure monitor for the wheels of `layout`
/// (all four, whatever is unavailable) into `m` (uninitialised storage is fine; an
/// initialised monitor is replaced). Returns `OMR_OK`, or a refusal with `m` untouched and,
/// for a config field, `*field` naming it (such as `"baseline_time"`; `field` may be
/// `NULL`): `OMR_CONFIG_NOT_FINITE`, `_NEGATIVE`, `_NOT_POSITIVE`, `_OUT_OF_RANGE`.
///
/// # Safety
/// `m`, `cfg`, `field`: null, or valid for their types; `layout` null or made by a
/// `omr_wheels4_f32_*` function.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn omr_monitor4_f32_init(
    m: *mut omr_monitor4_f32,
    cfg: *const omr_monitor_config<f32>,
    layout: *const omr_wheels4_f32,
    field: *mut *const c_char,
) -> omr_status {
    // SAFETY: forwarded contract; the storages hold a `WheelMonitor<f32, 4>` and a
    // `WheelLayout<f32, 4>`.
    unsafe { monitor::init::<f32>(m.cast(), cfg, layout.cast(), field) }
}

/// One period of `dt` seconds that ended with the measured body velocity `v[0..3]`
/// (`[vx, vy, omega]`, body frame: m/s, m/s, rad/s) and encoder speeds `w[0..4]` (rad/s),
/// during which the wheels were commanded `torques[0..4]` (N m: what was sent, the probe
/// included). Writes the verdict to `*out` and returns `OMR_OK`. Non-finite values count
/// as `omr_monitor4_f32_skip`; a non-finite `dt` or `dt <= 0` changes nothing (the verdict
/// then says `settling`). A null or misaligned pointer: `OMR_BAD_POINTER`, nothing read or
/// written.
///
/// # Safety
/// `m` null or initialised by `omr_monitor4_f32_init`; `v`, `w`, `torques` null or valid
/// for reading 3, 4, 4 floats; `out` null or valid.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn omr_monitor4_f32_update(
    m: *mut omr_monitor4_f32,
    v: *const f32,
    w: *const f32,
    torques: *const f32,
    dt: f32,
    out: *mut omr_verdict4<f32>,
) -> omr_status {
    // SAFETY: forwarded contract.
    unsafe { monitor::update::<f32>(m.cast(), v, w, torques, dt, out) }
}

/// The wheel torques to send (N m) for an allocation's `torques[0..4]` (N m, allocated with
/// `layout`): `torques` plus the monitor's null-space probe, a pattern of rim forces the
/// body does not feel that commands every wheel at least `probe` times its disturbance
/// bound, within 90 % of the torque limit. Written to `out[0..4]` (`out` may be
/// `torques`); `torques` unchanged when the probe rests (off, a wheel failed or
/// unavailable in `layout`, after a slip or a drive-wide anomaly, a torque not finite or
/// beyond 90 % of the limit). Send the result to the motors and to the next
/// `omr_monitor4_f32_update`.
///
/// # Safety
/// `m` null or initialised; `layout` null or made by a `omr_wheels4_f32_*` function;
/// `torques`, `out` null or valid for 4 floats.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn omr_monitor4_f32_probe(
    m: *const omr_monitor4_f32,
    layout: *const omr_wheels4_f32,
    torques: *const f32,
    out: *mut f32,
) -> omr_status {
    // SAFETY: forwarded contract.
    unsafe { monitor::probe::<f32>(m.cast(), layout.cast(), torques, out) }
}

/// Back to the state `omr_monitor4_f32_init` made: no wheel failed, the observer
/// restarting; the config is kept.
///
/// # Safety
/// `m` null or initialised.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn omr_monitor4_f32_reset(m: *mut omr_monitor4_f32) -> omr_status {
    // SAFETY: forwarded contract.
    unsafe { monitor::with::<f32>(m.cast(), |mon| mon.reset()) }
}

/// A period without a usable measurement: the observer restarts at the next update
/// (decisions resume once it has settled, three `observer_time`s).
///
/// # Safety
/// `m` null or initialised.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn omr_monitor4_f32_skip(m: *mut omr_monitor4_f32) -> omr_status {
    // SAFETY: forwarded contract.
    unsafe { monitor::with::<f32>(m.cast(), |mon| mon.skip()) }
}

/// Withdraws the verdict on `wheel` (0 to 3, repaired); an index above 3 is ignored
/// (`OMR_OK`, nothing changed).
///
/// # Safety
/// `m` null or initialised.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn omr_monitor4_f32_clear(m: *mut omr_monitor4_f32, wheel: u32) -> omr_status {
    let wheel = usize::try_from(wheel).unwrap_or(usize::MAX);
    // SAFETY: forwarded contract.
    unsafe { monitor::with::<f32>(m.cast(), |mon| mon.clear(wheel)) }
}

/// Writes the wheels declared failed to `out[0..4]` (0 or 1 each, the layout's order).
///
/// # Safety
/// `m` null or initialised; `out` null or valid for 4 bytes.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn omr_monitor4_f32_failed(m: *const omr_monitor4_f32, out: *mut u8) -> omr_status {
    // SAFETY: forwarded contract.
    unsafe { monitor::failed::<f32>(m.cast(), out) }
}

/// Writes the monitor's state (not its config) to `buf[0 .. OMR_MONITOR4_F32_STATE_BYTES]`
/// (the rest of `buf` is left as it was) and `*written = OMR_MONITOR4_F32_STATE_BYTES`
/// (`written` may be `NULL`). `len` is the buffer's length in bytes; shorter than the
/// state: `OMR_STATE_BUFFER_TOO_SMALL`, nothing written. Magic `"OMRW"`, CRC-32 protected;
/// saved beside the controller's state, it resumes the monitor exactly, a wheel found
/// failed included.
///
/// # Safety
/// `m` null or initialised; `buf` null or valid for `len` bytes; `written` null or valid.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn omr_monitor4_f32_save(
    m: *const omr_monitor4_f32,
    buf: *mut u8,
    len: usize,
    written: *mut usize,
) -> omr_status {
    // SAFETY: forwarded contract.
    unsafe { monitor::save::<f32>(m.cast(), buf, len, written) }
}

/// Replaces the monitor's state with one `omr_monitor4_f32_save` wrote: `len` must be
/// exactly `OMR_MONITOR4_F32_STATE_BYTES`. Refused (`OMR_STATE_*`) with the monitor
/// unchanged bit for bit when the bytes are not a valid state for it (magic, version,
/// scalar type, wheel count, length, CRC, contents).
///
/// # Safety
/// `m` null or initialised; `buf` null or valid for `len` bytes.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn omr_monitor4_f32_load(m: *mut omr_monitor4_f32, buf: *const u8, len: usize) -> omr_status {
    // SAFETY: forwarded contract.
    unsafe { monitor::load::<f32>(m.cast(), buf, len) }
}

/// See `omr_monitor4_f32_init` (`double` scalars, a `omr_wheels4_f64_*` layout).
///
/// # Safety
/// As `omr_monitor4_f32_init`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn omr_monitor4_f64_init(
    m: *mut omr_monitor4_f64,
    cfg: *const omr_monitor_config<f64>,
    layout: *const omr_wheels4_f64,
    field: *mut *const c_char,
) -> omr_status {
    // SAFETY: forwarded contract; the storages hold a `WheelMonitor<f64, 4>` and a
    // `WheelLayout<f64, 4>`.
    unsafe { monitor::init::<f64>(m.cast(), cfg, layout.cast(), field) }
}

/// See `omr_monitor4_f32_update` (`double` scalars: `v` in m/s, m/s, rad/s, `w` in rad/s,
/// `torques` in N m, `dt` in s).
///
/// # Safety
/// As `omr_monitor4_f32_update`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn omr_monitor4_f64_update(
    m: *mut omr_monitor4_f64,
    v: *const f64,
    w: *const f64,
    torques: *const f64,
    dt: f64,
    out: *mut omr_verdict4<f64>,
) -> omr_status {
    // SAFETY: forwarded contract.
    unsafe { monitor::update::<f64>(m.cast(), v, w, torques, dt, out) }
}

/// See `omr_monitor4_f32_probe` (`double` scalars, N m).
///
/// # Safety
/// As `omr_monitor4_f32_probe`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn omr_monitor4_f64_probe(
    m: *const omr_monitor4_f64,
    layout: *const omr_wheels4_f64,
    torques: *const f64,
    out: *mut f64,
) -> omr_status {
    // SAFETY: forwarded contract.
    unsafe { monitor::probe::<f64>(m.cast(), layout.cast(), torques, out) }
}

/// See `omr_monitor4_f32_reset` (`double` scalars).
///
/// # Safety
/// As `omr_monitor4_f32_reset`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn omr_monitor4_f64_reset(m: *mut omr_monitor4_f64) -> omr_status {
    // SAFETY: forwarded contract.
    unsafe { monitor::with::<f64>(m.cast(), |mon| mon.reset()) }
}

/// See `omr_monitor4_f32_skip` (`double` scalars).
///
/// # Safety
/// As `omr_monitor4_f32_skip`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn omr_monitor4_f64_skip(m: *mut omr_monitor4_f64) -> omr_status {
    // SAFETY: forwarded contract.
    unsafe { monitor::with::<f64>(m.cast(), |mon| mon.skip()) }
}

/// See `omr_monitor4_f32_clear` (`double` scalars).
///
/// # Safety
/// As `omr_monitor4_f32_clear`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn omr_monitor4_f64_clear(m: *mut omr_monitor4_f64, wheel: u32) -> omr_status {
    let wheel = usize::try_from(wheel).unwrap_or(usize::MAX);
    // SAFETY: forwarded contract.
    unsafe { monitor::with::<f64>(m.cast(), |mon| mon.clear(wheel)) }
}

/// See `omr_monitor4_f32_failed` (`double` scalars).
///
/// # Safety
/// As `omr_monitor4_f32_failed`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn omr_monitor4_f64_failed(m: *const omr_monitor4_f64, out: *mut u8) -> omr_status {
    // SAFETY: forwarded contract.
    unsafe { monitor::failed::<f64>(m.cast(), out) }
}

/// See `omr_monitor4_f32_save` (`OMR_MONITOR4_F64_STATE_BYTES`).
///
/// # Safety
/// As `omr_monitor4_f32_save`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn omr_monitor4_f64_save(
    m: *const omr_monitor4_f64,
    buf: *mut u8,
    len: usize,
    written: *mut usize,
) -> omr_status {
    // SAFETY: forwarded contract.
    unsafe { monitor::save::<f64>(m.cast(), buf, len, written) }
}

/// See `omr_monitor4_f32_load` (`OMR_MONITOR4_F64_STATE_BYTES`).
///
/// # Safety
/// As `omr_monitor4_f32_load`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn omr_monitor4_f64_load(m: *mut omr_monitor4_f64, buf: *const u8, len: usize) -> omr_status {
    // SAFETY: forwarded contract.
    unsafe { monitor::load::<f64>(m.cast(), buf, len) }
}
