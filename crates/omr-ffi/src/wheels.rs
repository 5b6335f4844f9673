//! Four-wheel layouts (mecanum, omni) and the allocation of a step's wrench to them.

use core::ffi::{CStr, c_char};
use core::ptr;

use omr_core::wheels::Allocation;
use omr_core::{Real, WheelError, WheelLayout};

use crate::a3;
use crate::handle::{omr_wheels4_f32, omr_wheels4_f64};
use crate::raw::as_ref;
use crate::status::{c_field, omr_status, set_field};

/// The wheel torques of one `step_wheels`, after saturation.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct omr_allocation4<T> {
    /// Wheel torques, in the layout's wheel order, each within `[-torque_max, torque_max]`.
    /// Units: N m.
    pub torques: [T; 4],
    /// The body wrench those torques produce: `scale` times the commanded `tau`.
    /// Units: N, N, N m.
    pub wrench: [T; 3],
    /// Factor in `(0, 1]` applied to the whole wheel vector; 1 means no saturation.
    /// Unitless.
    pub scale: T,
}

impl<T: Real> omr_allocation4<T> {
    /// The C view of an omr-core four-wheel allocation.
    pub fn from_allocation(a: &Allocation<T, 4>) -> Self {
        Self { torques: a.torques.into(), wrench: a3(a.wrench), scale: a.scale }
    }

    pub(crate) fn zero() -> Self {
        Self { torques: [T::zero(); 4], wrench: [T::zero(); 3], scale: T::one() }
    }
}

pub(crate) fn wheel_error(e: WheelError) -> (omr_status, Option<&'static CStr>) {
    match e {
        WheelError::NotFinite { field } => (omr_status::OMR_WHEELS_NOT_FINITE, Some(c_field(field))),
        WheelError::NotPositive { field } => (omr_status::OMR_WHEELS_NOT_POSITIVE, Some(c_field(field))),
        WheelError::Singular => (omr_status::OMR_WHEELS_SINGULAR, None),
        _ => (omr_status::OMR_OTHER, None),
    }
}

/// # Safety
/// `layout` null or valid for writing a `WheelLayout<T, 4>`; `field` null or valid.
pub(crate) unsafe fn wheels_out<T: Real>(
    made: Result<WheelLayout<T, 4>, WheelError>,
    layout: *mut WheelLayout<T, 4>,
    field: *mut *const c_char,
) -> omr_status {
    // SAFETY: forwarded contract.
    unsafe { set_field(field, None) };
    if layout.is_null() || !layout.is_aligned() {
        return omr_status::OMR_BAD_POINTER;
    }
    match made {
        Ok(w) => {
            // SAFETY: non-null, aligned, valid for a write; possibly uninitialised storage.
            unsafe { ptr::write(layout, w) };
            omr_status::OMR_OK
        }
        Err(e) => {
            let (status, name) = wheel_error(e);
            // SAFETY: forwarded contract.
            unsafe { set_field(field, name) };
            status
        }
    }
}

/// # Safety
/// `angles` null or valid for reading 4 values.
pub(crate) unsafe fn angles4<T: Real>(angles: *const T) -> Option<[T; 4]> {
    // SAFETY: forwarded contract.
    unsafe { as_ref(angles.cast::<[T; 4]>()) }.copied()
}

/// Four mecanum wheels (rollers at 45 degrees, "X" seen from above), in the order
/// front-left, front-right, rear-left, rear-right: `lx` half the wheelbase (m), `ly` half
/// the track (m), `radius` the wheel radius (m), `torque_max` the per-wheel torque limit
/// (N m; `INFINITY` for none). Writes the layout into `*layout` (uninitialised storage is
/// fine), or refuses naming the parameter in `*field` (`field` may be `NULL`).
///
/// # Safety
/// `layout`, `field`: null, or valid for their types.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn omr_wheels4_f32_mecanum(
    lx: f32,
    ly: f32,
    radius: f32,
    torque_max: f32,
    layout: *mut omr_wheels4_f32,
    field: *mut *const c_char,
) -> omr_status {
    // SAFETY: forwarded contract; the storage holds a `WheelLayout<f32, 4>`.
    unsafe { wheels_out(WheelLayout::mecanum(lx, ly, radius, torque_max), layout.cast(), field) }
}

/// Four omni wheels at mounting angles `angles[0..4]` (rad, counter-clockwise from the
/// body's `x` axis), each at `distance` (m) from the center, drive direction tangent to
/// the circle; `radius` (m), `torque_max` (N m; `INFINITY` for none). Writes `*layout` or
/// refuses naming the parameter in `*field` (`field` may be `NULL`).
///
/// # Safety
/// `angles` null or valid for reading 4 floats; `layout`, `field` null or valid.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn omr_wheels4_f32_omni(
    angles: *const f32,
    distance: f32,
    radius: f32,
    torque_max: f32,
    layout: *mut omr_wheels4_f32,
    field: *mut *const c_char,
) -> omr_status {
    // SAFETY: forwarded contract.
    let Some(a) = (unsafe { angles4(angles) }) else {
        // SAFETY: forwarded contract.
        unsafe { set_field(field, None) };
        return omr_status::OMR_BAD_POINTER;
    };
    // SAFETY: forwarded contract; the storage holds a `WheelLayout<f32, 4>`.
    unsafe { wheels_out(WheelLayout::omni(a, distance, radius, torque_max), layout.cast(), field) }
}

/// See `omr_wheels4_f32_mecanum` (`double` scalars).
///
/// # Safety
/// As `omr_wheels4_f32_mecanum`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn omr_wheels4_f64_mecanum(
    lx: f64,
    ly: f64,
    radius: f64,
    torque_max: f64,
    layout: *mut omr_wheels4_f64,
    field: *mut *const c_char,
) -> omr_status {
    // SAFETY: forwarded contract; the storage holds a `WheelLayout<f64, 4>`.
    unsafe { wheels_out(WheelLayout::mecanum(lx, ly, radius, torque_max), layout.cast(), field) }
}

/// See `omr_wheels4_f32_omni` (`double` scalars; `angles` points to 4 doubles).
///
/// # Safety
/// As `omr_wheels4_f32_omni`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn omr_wheels4_f64_omni(
    angles: *const f64,
    distance: f64,
    radius: f64,
    torque_max: f64,
    layout: *mut omr_wheels4_f64,
    field: *mut *const c_char,
) -> omr_status {
    // SAFETY: forwarded contract.
    let Some(a) = (unsafe { angles4(angles) }) else {
        // SAFETY: forwarded contract.
        unsafe { set_field(field, None) };
        return omr_status::OMR_BAD_POINTER;
    };
    // SAFETY: forwarded contract; the storage holds a `WheelLayout<f64, 4>`.
    unsafe { wheels_out(WheelLayout::omni(a, distance, radius, torque_max), layout.cast(), field) }
}
