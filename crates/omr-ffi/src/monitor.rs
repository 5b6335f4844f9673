//! The wheel-failure monitor (omr-core's `WheelMonitor<T, 4>`): its opaque storage, its
//! configuration and verdict as plain C structs, and the generic bodies of the
//! `omr_monitor4_*` functions (written out per scalar in `instances.rs`).

use core::ffi::{CStr, c_char};
use core::mem::{MaybeUninit, align_of, size_of};

use omr_core::nalgebra::{Matrix3, SVector};
use omr_core::{MonitorConfig, MonitorError, Real, Verdict, WheelLayout, WheelMonitor};

use crate::persist::persist_error;
use crate::raw::{as_mut, as_ref};
use crate::status::{c_field, omr_status, set_field};
use crate::{a3, v3};

/// Bytes of an `omr_monitor4_f32` (a four-wheel failure monitor, `float`). Units: bytes.
pub const OMR_MONITOR4_F32_SIZE: usize = 344;
/// Alignment of an `omr_monitor4_f32`. Units: bytes.
pub const OMR_MONITOR4_F32_ALIGN: usize = 4;
/// Bytes of a saved `omr_monitor4_f32` state (`omr_monitor4_f32_save`). Units: bytes.
pub const OMR_MONITOR4_F32_STATE_BYTES: usize = 142;
/// Bytes of an `omr_monitor4_f64` (a four-wheel failure monitor, `double`). Units: bytes.
pub const OMR_MONITOR4_F64_SIZE: usize = 680;
/// Alignment of an `omr_monitor4_f64`. Units: bytes.
pub const OMR_MONITOR4_F64_ALIGN: usize = 8;
/// Bytes of a saved `omr_monitor4_f64` state (`omr_monitor4_f64_save`). Units: bytes.
pub const OMR_MONITOR4_F64_STATE_BYTES: usize = 258;

/// Storage for a four-wheel failure monitor with `float` scalars (omr-core's
/// `WheelMonitor<f32, 4>`). A complete type: declare it `static`, on the stack or in a
/// linker section, then `omr_monitor4_f32_init` it. Its bytes are not an API. Size
/// `OMR_MONITOR4_F32_SIZE`, alignment `OMR_MONITOR4_F32_ALIGN`.
#[repr(C)]
pub struct omr_monitor4_f32 {
    /// Opaque: the Rust value's bytes, not an API (4-byte words: the alignment of `float`).
    _opaque: [u32; 86],
}

/// Storage for a four-wheel failure monitor with `double` scalars (omr-core's
/// `WheelMonitor<f64, 4>`). Size `OMR_MONITOR4_F64_SIZE`, alignment
/// `OMR_MONITOR4_F64_ALIGN`; see `omr_monitor4_f32`.
#[repr(C)]
pub struct omr_monitor4_f64 {
    /// Opaque: the Rust value's bytes, not an API (8-byte words for the alignment).
    _opaque: [u64; 85],
}

impl core::fmt::Debug for omr_monitor4_f32 {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str("omr_monitor4_f32")
    }
}

impl core::fmt::Debug for omr_monitor4_f64 {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str("omr_monitor4_f64")
    }
}

// The monitor has no `usize` field: its size and alignment are the same on every target
// whose `float` / `double` alignment is 4 / 8; where `double` is less aligned (i686) the
// storage is over-aligned, which is fine.
const _: () = {
    assert!(size_of::<omr_monitor4_f32>() == OMR_MONITOR4_F32_SIZE);
    assert!(align_of::<omr_monitor4_f32>() == OMR_MONITOR4_F32_ALIGN);
    assert!(size_of::<WheelMonitor<f32, 4>>() == OMR_MONITOR4_F32_SIZE);
    assert!(align_of::<WheelMonitor<f32, 4>>() == OMR_MONITOR4_F32_ALIGN);
    assert!(size_of::<omr_monitor4_f64>() == OMR_MONITOR4_F64_SIZE);
    assert!(align_of::<omr_monitor4_f64>() == OMR_MONITOR4_F64_ALIGN);
    assert!(size_of::<WheelMonitor<f64, 4>>() == OMR_MONITOR4_F64_SIZE);
    assert!(align_of::<WheelMonitor<f64, 4>>() <= OMR_MONITOR4_F64_ALIGN);
    assert!(OMR_MONITOR4_F32_STATE_BYTES == WheelMonitor::<f32, 4>::STATE_BYTES);
    assert!(OMR_MONITOR4_F64_STATE_BYTES == WheelMonitor::<f64, 4>::STATE_BYTES);
};

/// What the wheel-failure monitor knows of the robot, and its thresholds (omr-core's
/// `MonitorConfig`). Start from `omr_monitor_config_f32_new(mass, inertia)` /
/// `omr_monitor_config_f64_new` (every other field at its default) and change fields;
/// `omr_monitor4_*_init` validates it.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct omr_monitor_config<T> {
    /// Mass moving with the chassis, wheels included (not their spin). Units: kg.
    /// No default. Finite, `> 0`.
    pub mass: T,
    /// Yaw inertia about the chassis origin, the wheels' spin excluded. Units: kg m^2.
    /// No default. Finite, `> 0`.
    pub inertia: T,
    /// One wheel's spin inertia `J`. Units: kg m^2. Default `0` (not modelled). Finite,
    /// `>= 0`.
    pub wheel_inertia: T,
    /// Viscous loss matrix `D` (body frame), row-major (`viscous[3 * i + j]` is `D[i][j]`):
    /// the wrench `D v` the drive supplies against viscous losses. Units: N s/m (rows
    /// `Fx`, `Fy` against `vx`, `vy`), N m s/rad (against `omega`), mixed off the diagonal.
    /// Default zero. Finite.
    pub viscous: [T; 9],
    /// Rolling resistance per wheel, a rim force along the wheel's drive direction against
    /// its rolling. Units: N. Default `0`. Finite, `>= 0`.
    pub rolling_resistance: T,
    /// Rim speed over which the rolling resistance changes sign (`tanh(b_k . v / v_s)`).
    /// Units: m/s. Default `0.01`. Finite, `> 0`.
    pub rolling_speed: T,
    /// Bound on the unmodelled wrench's fast part, per axis `[Fx, Fy, Mz]` (a box).
    /// Units: N, N, N m. Default `[3, 3, 2]`. Finite, `>= 0`.
    pub disturbance: [T; 3],
    /// How long the disturbance holds one value before changing to an independent one
    /// (its correlation time). Units: s. Default `0.05`. Finite, `> 0`.
    pub disturbance_hold: T,
    /// Time constant of the observer's low-pass. Units: s. Default `0.005`. Finite, `> 0`.
    pub observer_time: T,
    /// Time constant of the baseline. Units: s. Default `0.5`. Finite, above
    /// `observer_time`.
    pub baseline_time: T,
    /// Relative uncertainty of the model's parameters (mass, inertia, losses). Unitless.
    /// Default `0.3`. Finite, `>= 0`.
    pub model_tolerance: T,
    /// Evidence a wheel needs to be declared failed: the time it has been the candidate,
    /// less the time it has not. Units: s. Default `0.05`. Finite, `>= 0`.
    pub persistence: T,
    /// Largest difference between a wheel's encoder speed and the speed the body's
    /// velocity gives it before the wheel counts as slipping. Units: rad/s. Default `0.5`.
    /// Finite, `> 0`.
    pub slip_speed: T,
    /// Strength of the null-space probe (`omr_monitor4_*_probe`): every wheel is commanded
    /// at least this many times its disturbance bound. Unitless. Default `2.5`; `0` turns
    /// the probe off. Finite, `>= 0`.
    pub probe: T,
}

impl<T: Real> omr_monitor_config<T> {
    /// The C view of an omr-core monitor config.
    pub fn from_config(c: &MonitorConfig<T>) -> Self {
        let rows: [[T; 3]; 3] = c.viscous.transpose().into();
        let [[d00, d01, d02], [d10, d11, d12], [d20, d21, d22]] = rows;
        Self {
            mass: c.mass,
            inertia: c.inertia,
            wheel_inertia: c.wheel_inertia,
            viscous: [d00, d01, d02, d10, d11, d12, d20, d21, d22],
            rolling_resistance: c.rolling_resistance,
            rolling_speed: c.rolling_speed,
            disturbance: a3(c.disturbance),
            disturbance_hold: c.disturbance_hold,
            observer_time: c.observer_time,
            baseline_time: c.baseline_time,
            model_tolerance: c.model_tolerance,
            persistence: c.persistence,
            slip_speed: c.slip_speed,
            probe: c.probe,
        }
    }

    /// The omr-core monitor config this C config describes (validated by
    /// `WheelMonitor::new`).
    pub fn to_config(&self) -> MonitorConfig<T> {
        let [d00, d01, d02, d10, d11, d12, d20, d21, d22] = self.viscous;
        MonitorConfig {
            mass: self.mass,
            inertia: self.inertia,
            wheel_inertia: self.wheel_inertia,
            viscous: Matrix3::new(d00, d01, d02, d10, d11, d12, d20, d21, d22),
            rolling_resistance: self.rolling_resistance,
            rolling_speed: self.rolling_speed,
            disturbance: v3(self.disturbance),
            disturbance_hold: self.disturbance_hold,
            observer_time: self.observer_time,
            baseline_time: self.baseline_time,
            model_tolerance: self.model_tolerance,
            persistence: self.persistence,
            slip_speed: self.slip_speed,
            probe: self.probe,
        }
    }
}

/// What one `omr_monitor4_*_update` saw and decided (omr-core's `Verdict`). Flags are
/// `uint8_t` 0 or 1; wheels are in the layout's order.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct omr_verdict4<T> {
    /// Wheels declared failed (latched until `reset` or `clear`), this period included:
    /// 0 or 1 each.
    pub failed: [u8; 4],
    /// Wheels suspect in this period: 0 or 1 each.
    pub suspect: [u8; 4],
    /// The wheel declared failed in this period (0 to 3), or -1 when none was.
    pub newly_failed: i32,
    /// Missing rim force fitted per wheel, `phi_k` (positive: less than commanded along the
    /// commanded direction, for a positive command). Units: N.
    pub deficit: [T; 4],
    /// The commanded rim forces `f_k = t_k / r` of the period. Units: N.
    pub commanded: [T; 4],
    /// `delta = residual - baseline`, the unexplained wrench the test looks at.
    /// Units: N, N, N m.
    pub delta: [T; 3],
    /// Some wheel slipped: decisions were held. 0 or 1.
    pub slipping: u8,
    /// Some commanded torque was at the layout's limit: decisions were held. 0 or 1.
    pub saturated: u8,
    /// An anomaly shared by the whole drive is in progress: decisions were held. 0 or 1.
    pub shared: u8,
    /// The observer is (re)starting or settling: no decision was made. 0 or 1.
    pub settling: u8,
}

impl<T: Real> omr_verdict4<T> {
    /// The C view of an omr-core four-wheel verdict.
    pub fn from_verdict(v: &Verdict<T, 4>) -> Self {
        Self {
            failed: v.failed.map(u8::from),
            suspect: v.suspect.map(u8::from),
            newly_failed: v.newly_failed.and_then(|k| i32::try_from(k).ok()).unwrap_or(-1),
            deficit: v.deficit,
            commanded: v.commanded,
            delta: a3(v.delta),
            slipping: u8::from(v.slipping),
            saturated: u8::from(v.saturated),
            shared: u8::from(v.shared),
            settling: u8::from(v.settling),
        }
    }
}

/// The status and field name of a refused monitor config.
pub(crate) fn monitor_error(e: MonitorError) -> (omr_status, &'static CStr) {
    let status = match e {
        MonitorError::NotFinite { .. } => omr_status::OMR_CONFIG_NOT_FINITE,
        MonitorError::Negative { .. } => omr_status::OMR_CONFIG_NEGATIVE,
        MonitorError::NotPositive { .. } => omr_status::OMR_CONFIG_NOT_POSITIVE,
        MonitorError::OutOfRange { .. } => omr_status::OMR_CONFIG_OUT_OF_RANGE,
        _ => omr_status::OMR_OTHER,
    };
    (status, c_field(e.field()))
}

/// # Safety
/// `m`: null, or valid for writing a `WheelMonitor<T, 4>` (its old contents are
/// overwritten without being read); `cfg`, `layout`: null or valid (`layout` made by a
/// layout function); `field`: null or valid for one pointer write.
pub(crate) unsafe fn init<T: Real>(
    m: *mut WheelMonitor<T, 4>,
    cfg: *const omr_monitor_config<T>,
    layout: *const WheelLayout<T, 4>,
    field: *mut *const c_char,
) -> omr_status {
    // SAFETY: forwarded contract.
    unsafe { set_field(field, None) };
    // SAFETY: forwarded contract.
    let (Some(cfg), Some(layout)) = (unsafe { as_ref(cfg) }, unsafe { as_ref(layout) }) else {
        return omr_status::OMR_BAD_POINTER;
    };
    if m.is_null() || !m.is_aligned() {
        return omr_status::OMR_BAD_POINTER;
    }
    match WheelMonitor::new(cfg.to_config(), layout) {
        Ok(mon) => {
            // SAFETY: `m` is non-null, aligned and valid for writing a `WheelMonitor<T, 4>`
            // (the caller's contract); `MaybeUninit` says the storage may be uninitialised
            // (it is written, not read). omr-core builds the monitor by value (it has no
            // `init_in`): it is moved into the storage, a copy of a few hundred bytes.
            unsafe { (*m.cast::<MaybeUninit<WheelMonitor<T, 4>>>()).write(mon) };
            omr_status::OMR_OK
        }
        Err(e) => {
            let (status, name) = monitor_error(e);
            // SAFETY: forwarded contract.
            unsafe { set_field(field, Some(name)) };
            status
        }
    }
}

/// `p` read as `N` scalars, if it is non-null and aligned.
///
/// # Safety
/// `p` null or valid for reading `N` values.
unsafe fn read<T: Copy, const N: usize>(p: *const T) -> Option<[T; N]> {
    // SAFETY: forwarded contract.
    unsafe { as_ref(p.cast::<[T; N]>()) }.copied()
}

/// # Safety
/// `m` null or initialised by `init`; `v`, `w`, `torques` null or valid for 3, 4, 4
/// reads; `out` null or valid for a write.
pub(crate) unsafe fn update<T: Real>(
    m: *mut WheelMonitor<T, 4>,
    v: *const T,
    w: *const T,
    torques: *const T,
    dt: T,
    out: *mut omr_verdict4<T>,
) -> omr_status {
    // SAFETY: forwarded contract.
    let (v, w, t) = unsafe { (read::<T, 3>(v), read::<T, 4>(w), read::<T, 4>(torques)) };
    // SAFETY: forwarded contract.
    let (mon, o) = unsafe { (as_mut(m), as_mut(out)) };
    match (mon, v, w, t, o) {
        (Some(mon), Some(v), Some(w), Some(t), Some(o)) => {
            let verdict = mon.update(&v3(v), &SVector::from(w), &SVector::from(t), dt);
            *o = omr_verdict4::from_verdict(&verdict);
            omr_status::OMR_OK
        }
        _ => omr_status::OMR_BAD_POINTER,
    }
}

/// # Safety
/// `m` null or initialised; `layout` null or a layout; `torques` null or valid for 4
/// reads; `out` null or valid for 4 writes (it may be `torques`).
pub(crate) unsafe fn probe<T: Real>(
    m: *const WheelMonitor<T, 4>,
    layout: *const WheelLayout<T, 4>,
    torques: *const T,
    out: *mut T,
) -> omr_status {
    // SAFETY: forwarded contract; `torques` is copied before `out` is borrowed, so they may
    // be the same array.
    let (mon, l, t) = unsafe { (as_ref(m), as_ref(layout), read::<T, 4>(torques)) };
    let (Some(mon), Some(l), Some(t)) = (mon, l, t) else { return omr_status::OMR_BAD_POINTER };
    // SAFETY: forwarded contract.
    let Some(o) = (unsafe { as_mut(out.cast::<[T; 4]>()) }) else { return omr_status::OMR_BAD_POINTER };
    *o = mon.probe(l, &SVector::from(t)).into();
    omr_status::OMR_OK
}

/// # Safety
/// `m` null or initialised.
pub(crate) unsafe fn with<T: Real>(m: *mut WheelMonitor<T, 4>, f: impl FnOnce(&mut WheelMonitor<T, 4>)) -> omr_status {
    // SAFETY: forwarded contract.
    match unsafe { as_mut(m) } {
        Some(mon) => {
            f(mon);
            omr_status::OMR_OK
        }
        None => omr_status::OMR_BAD_POINTER,
    }
}

/// # Safety
/// `m` null or initialised; `out` null or valid for 4 writes.
pub(crate) unsafe fn failed<T: Real>(m: *const WheelMonitor<T, 4>, out: *mut u8) -> omr_status {
    // SAFETY: forwarded contract.
    match unsafe { (as_ref(m), as_mut(out.cast::<[u8; 4]>())) } {
        (Some(mon), Some(o)) => {
            *o = mon.failed().map(u8::from);
            omr_status::OMR_OK
        }
        _ => omr_status::OMR_BAD_POINTER,
    }
}

/// # Safety
/// `m` null or initialised; `buf` null or valid for `len` byte writes, not overlapping
/// `m`; `written` null or valid for one write.
pub(crate) unsafe fn save<T: Real>(
    m: *const WheelMonitor<T, 4>,
    buf: *mut u8,
    len: usize,
    written: *mut usize,
) -> omr_status {
    // SAFETY: forwarded contract.
    let Some(mon) = (unsafe { as_ref(m) }) else { return omr_status::OMR_BAD_POINTER };
    if buf.is_null() || len > isize::MAX as usize {
        return omr_status::OMR_BAD_POINTER;
    }
    // SAFETY: `buf` is non-null and valid for `len` bytes, and `len` fits `isize`.
    let bytes = unsafe { core::slice::from_raw_parts_mut(buf, len) };
    match mon.save(bytes) {
        Ok(n) => {
            // SAFETY: forwarded contract.
            if let Some(w) = unsafe { as_mut(written) } {
                *w = n;
            }
            omr_status::OMR_OK
        }
        Err(e) => persist_error(e),
    }
}

/// # Safety
/// `m` null or initialised; `buf` null or valid for `len` byte reads, not overlapping `m`.
pub(crate) unsafe fn load<T: Real>(m: *mut WheelMonitor<T, 4>, buf: *const u8, len: usize) -> omr_status {
    // SAFETY: forwarded contract.
    let Some(mon) = (unsafe { as_mut(m) }) else { return omr_status::OMR_BAD_POINTER };
    if buf.is_null() || len > isize::MAX as usize {
        return omr_status::OMR_BAD_POINTER;
    }
    // SAFETY: `buf` is non-null and valid for `len` bytes, and `len` fits `isize`.
    let bytes = unsafe { core::slice::from_raw_parts(buf, len) };
    match mon.load(bytes) {
        Ok(()) => omr_status::OMR_OK,
        Err(e) => persist_error(e),
    }
}

/// The defaults of omr-core's `MonitorConfig::new` for `float` scalars: the robot's `mass`
/// (kg, wheels included but not their spin) and yaw `inertia` (kg m^2), every other field
/// at its default (`viscous` zero, `disturbance` `[3, 3, 2]`, `observer_time` 0.005 s,
/// `baseline_time` 0.5 s, `persistence` 0.05 s, `probe` 2.5, ...). Not validated here:
/// `omr_monitor4_f32_init` does.
#[unsafe(no_mangle)]
pub extern "C" fn omr_monitor_config_f32_new(mass: f32, inertia: f32) -> omr_monitor_config<f32> {
    omr_monitor_config::from_config(&MonitorConfig::new(mass, inertia))
}

/// See `omr_monitor_config_f32_new` (`double` scalars; `mass` in kg, `inertia` in kg m^2).
#[unsafe(no_mangle)]
pub extern "C" fn omr_monitor_config_f64_new(mass: f64, inertia: f64) -> omr_monitor_config<f64> {
    omr_monitor_config::from_config(&MonitorConfig::new(mass, inertia))
}
