//! The opaque storage of controllers and wheel layouts (complete C types of the Rust
//! types' size and alignment) and the generic body of `omr_*_init`.

use core::ffi::c_char;
use core::mem::{MaybeUninit, align_of, size_of};

use omr_core::{Controller, Real, WheelLayout};

use crate::config::{config_error, omr_config};
use crate::raw::as_ref;
use crate::status::{omr_status, set_field};

// The storage is an array of `u64` (its length a literal: cbindgen makes an incomplete type
// of an array whose length is an expression), so C gets its alignment with no compiler extension
// (`uint64_t` is 8-aligned on every target omr supports, as Rust's `u64` is). The sizes are
// those of the 64-bit targets; on 32-bit targets the Rust types are smaller (`usize`
// fields) and the storage is a little larger than needed: the asserts below check that it
// fits everywhere and that it is exact on 64-bit targets.
macro_rules! check_storage {
    ($storage:ty, $rust:ty, $size:expr, $align:expr, $exact:expr) => {
        const _: () = {
            assert!(size_of::<$storage>() == $size);
            assert!(align_of::<$storage>() == $align);
            assert!(size_of::<$rust>() <= $size);
            assert!(align_of::<$rust>() <= $align);
            if $exact && cfg!(target_pointer_width = "64") {
                assert!(size_of::<$rust>() == $size);
                assert!(align_of::<$rust>() == $align);
            }
        };
    };
}

/// Bytes of an `omr_f32k25` (a controller, `float`, 25 neurons). Units: bytes.
pub const OMR_F32K25_SIZE: usize = 4432;
/// Alignment of an `omr_f32k25`. Units: bytes.
pub const OMR_F32K25_ALIGN: usize = 8;
/// Bytes of a saved `omr_f32k25` state (`omr_f32k25_save`). Units: bytes.
pub const OMR_F32K25_STATE_BYTES: usize = 3782;
/// Bytes of an `omr_f32k100` (a controller, `float`, 100 neurons). Units: bytes.
pub const OMR_F32K100_SIZE: usize = 16808;
/// Alignment of an `omr_f32k100`. Units: bytes.
pub const OMR_F32K100_ALIGN: usize = 8;
/// Bytes of a saved `omr_f32k100` state (`omr_f32k100_save`). Units: bytes.
pub const OMR_F32K100_STATE_BYTES: usize = 14957;
/// Bytes of an `omr_f64k25` (a controller, `double`, 25 neurons). Units: bytes.
pub const OMR_F64K25_SIZE: usize = 8568;
/// Alignment of an `omr_f64k25`. Units: bytes.
pub const OMR_F64K25_ALIGN: usize = 8;
/// Bytes of a saved `omr_f64k25` state (`omr_f64k25_save`). Units: bytes.
pub const OMR_F64K25_STATE_BYTES: usize = 7410;
/// Bytes of an `omr_wheels4_f32` (a four-wheel layout, `float`). Units: bytes.
pub const OMR_WHEELS4_F32_SIZE: usize = 208;
/// Bytes of an `omr_wheels4_f64` (a four-wheel layout, `double`). Units: bytes.
pub const OMR_WHEELS4_F64_SIZE: usize = 416;

/// Storage for a controller with `float` scalars and 25 neurons (the paper's size).
/// A complete type: declare it `static`, on the stack, or in a linker section, then
/// `omr_f32k25_init` it. Its bytes are not an API. Size `OMR_F32K25_SIZE`, alignment
/// `OMR_F32K25_ALIGN`.
#[repr(C)]
pub struct omr_f32k25 {
    /// Opaque: the Rust value's bytes, not an API (8-byte words for the alignment).
    _opaque: [u64; 554],
}

/// Storage for a controller with `float` scalars and 100 neurons. Size
/// `OMR_F32K100_SIZE`, alignment `OMR_F32K100_ALIGN`; see `omr_f32k25`.
#[repr(C)]
pub struct omr_f32k100 {
    /// Opaque: the Rust value's bytes, not an API (8-byte words for the alignment).
    _opaque: [u64; 2101],
}

/// Storage for a controller with `double` scalars and 25 neurons. Size
/// `OMR_F64K25_SIZE`, alignment `OMR_F64K25_ALIGN`; see `omr_f32k25`.
#[repr(C)]
pub struct omr_f64k25 {
    /// Opaque: the Rust value's bytes, not an API (8-byte words for the alignment).
    _opaque: [u64; 1071],
}

/// Storage for a four-wheel layout with `float` scalars, made by
/// `omr_wheels4_f32_mecanum` or `omr_wheels4_f32_omni`. Size `OMR_WHEELS4_F32_SIZE`.
#[repr(C)]
pub struct omr_wheels4_f32 {
    /// Opaque: the Rust value's bytes, not an API (8-byte words for the alignment).
    _opaque: [u64; 26],
}

/// Storage for a four-wheel layout with `double` scalars, made by
/// `omr_wheels4_f64_mecanum` or `omr_wheels4_f64_omni`. Size `OMR_WHEELS4_F64_SIZE`.
#[repr(C)]
pub struct omr_wheels4_f64 {
    /// Opaque: the Rust value's bytes, not an API (8-byte words for the alignment).
    _opaque: [u64; 52],
}

macro_rules! opaque_debug {
    ($($t:ty),*) => {$(
        impl core::fmt::Debug for $t {
            fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
                f.write_str(stringify!($t))
            }
        }
    )*};
}
opaque_debug!(omr_f32k25, omr_f32k100, omr_f64k25, omr_wheels4_f32, omr_wheels4_f64);

check_storage!(omr_f32k25, Controller<f32, 25>, OMR_F32K25_SIZE, OMR_F32K25_ALIGN, true);
check_storage!(omr_f32k100, Controller<f32, 100>, OMR_F32K100_SIZE, OMR_F32K100_ALIGN, true);
check_storage!(omr_f64k25, Controller<f64, 25>, OMR_F64K25_SIZE, OMR_F64K25_ALIGN, true);
check_storage!(omr_wheels4_f32, WheelLayout<f32, 4>, OMR_WHEELS4_F32_SIZE, 8, false);
check_storage!(omr_wheels4_f64, WheelLayout<f64, 4>, OMR_WHEELS4_F64_SIZE, 8, false);
const _: () = {
    assert!(OMR_F32K25_STATE_BYTES == Controller::<f32, 25>::STATE_BYTES);
    assert!(OMR_F32K100_STATE_BYTES == Controller::<f32, 100>::STATE_BYTES);
    assert!(OMR_F64K25_STATE_BYTES == Controller::<f64, 25>::STATE_BYTES);
};

/// # Safety
/// `ctrl`: null, or valid for writing a `Controller<T, K>` (its old contents are
/// overwritten without being read or dropped); `cfg`: null or a valid config; `field`: null
/// or valid for one pointer write.
pub(crate) unsafe fn init<T: Real, const K: usize>(
    ctrl: *mut Controller<T, K>,
    cfg: *const omr_config<T>,
    field: *mut *const c_char,
) -> omr_status {
    // SAFETY: forwarded contract.
    unsafe { set_field(field, None) };
    // SAFETY: forwarded contract.
    let Some(cfg) = (unsafe { as_ref(cfg) }) else { return omr_status::OMR_BAD_POINTER };
    if ctrl.is_null() || !ctrl.is_aligned() {
        return omr_status::OMR_BAD_POINTER;
    }
    // SAFETY: `ctrl` is non-null, aligned, and valid for writing a `Controller<T, K>` (the
    // caller's contract); `MaybeUninit<Controller<T, K>>` has its layout, and says that the
    // storage may be uninitialised: `init_in` writes it without reading it, in place (no
    // copy of the controller on the stack), and only once the config is accepted.
    let slot = unsafe { &mut *ctrl.cast::<MaybeUninit<Controller<T, K>>>() };
    let built = cfg.to_config().and_then(|c| Controller::<T, K>::init_in(slot, c).map(|_| ()).map_err(config_error));
    match built {
        Ok(()) => omr_status::OMR_OK,
        Err((status, name)) => {
            // SAFETY: forwarded contract.
            unsafe { set_field(field, Some(name)) };
            status
        }
    }
}
