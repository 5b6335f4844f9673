//! What the calls return: `omr_status` for the calls that can refuse, the `omr_faults`
//! bits of a step (omr-core's `Faults`, plus the C ABI's bad-pointer bit), and the field
//! names a refusal reports.

use core::ffi::{CStr, c_char};
use core::ptr;

use omr_core::Faults;

/// What a call that can refuse returned. `OMR_OK` (0) is success; every other value names
/// one kind of refusal, after which nothing was changed.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum omr_status {
    /// Success.
    OMR_OK = 0,
    /// A pointer argument is `NULL` or not aligned for its type (or a length exceeds
    /// `PTRDIFF_MAX`). Nothing was read or written.
    OMR_BAD_POINTER = 1,
    /// A config field is NaN or infinite (`field` names it).
    OMR_CONFIG_NOT_FINITE = 2,
    /// A config field is negative (`field` names it).
    OMR_CONFIG_NEGATIVE = 3,
    /// A config field must be strictly positive and is zero (`field` names it).
    OMR_CONFIG_NOT_POSITIVE = 4,
    /// A config field is finite and of the right sign but outside the usable range: a
    /// width whose `1 / (2 sigma^2)` is not a finite positive number, `w_max` below
    /// machine epsilon, a threshold above 1, a monitor's `baseline_time` not above its
    /// `observer_time` (`field` names it).
    OMR_CONFIG_OUT_OF_RANGE = 5,
    /// An enable flag is neither 0 nor 1, or `dt_policy` is neither `OMR_DT_CLAMP` nor
    /// `OMR_DT_REFUSE` (`field` names it).
    OMR_CONFIG_BAD_FLAG = 6,
    /// A wheel parameter is NaN or infinite (`field` names it).
    OMR_WHEELS_NOT_FINITE = 7,
    /// A wheel parameter that must be positive is zero or negative (`field` names it).
    OMR_WHEELS_NOT_POSITIVE = 8,
    /// The wheels cannot produce every body wrench (`B B^T` is singular).
    OMR_WHEELS_SINGULAR = 9,
    /// `save`: the buffer is shorter than the instantiation's `..._STATE_BYTES`.
    OMR_STATE_BUFFER_TOO_SMALL = 10,
    /// `load`: the buffer does not start with the magic (`"OMRS"` for a controller's state,
    /// `"OMRW"` for a monitor's).
    OMR_STATE_BAD_MAGIC = 11,
    /// `load`: a format version this library does not read.
    OMR_STATE_UNSUPPORTED_VERSION = 12,
    /// `load`: the state was saved from another scalar type, neuron count or wheel count.
    OMR_STATE_WRONG_SHAPE = 13,
    /// `load`: the length is not exactly `..._STATE_BYTES` (truncated or trailing bytes).
    OMR_STATE_BAD_LENGTH = 14,
    /// `load`: the CRC-32 does not match: the buffer is corrupt.
    OMR_STATE_BAD_CRC = 15,
    /// `load`: the CRC matches but the contents are not a valid state for this controller
    /// (non-finite values, bad widths, weights above `w_max`, a broken neuron pool,
    /// sleeping neurons without dormancy; for a monitor, non-finite values, negative times,
    /// flags other than 0 or 1, non-zero reserved bytes).
    OMR_STATE_INVALID = 16,
    /// A refusal this version of the C ABI has no dedicated value for (a newer omr-core
    /// error kind).
    OMR_OTHER = 17,
    /// A gain (`kd`, `lam`, `pd.kp`, `pd.kv`) is above 1e9 (omr-core's `GAIN_MAX`) on some axis
    /// (`field` names it).
    OMR_CONFIG_TOO_LARGE = 18,
    /// `dormancy.min_width` is above `dormancy.max_width` (`field` names `min_width`).
    OMR_CONFIG_ABOVE_OTHER = 19,
}

/// Bit flags of one step: the bits of omr-core's `Faults`, plus
/// `OMR_FAULT_BAD_POINTER`. Any of `OMR_FAULT_INPUT_NOT_FINITE`,
/// `OMR_FAULT_DT_NOT_FINITE`, `OMR_FAULT_DT_NOT_POSITIVE`, `OMR_FAULT_OUT_OF_RANGE` and
/// `OMR_FAULT_BAD_POINTER` comes with `OMR_FAULT_REJECTED`.
pub type omr_faults = u32;

/// The step was refused: zero wrench, controller state unchanged bit for bit.
pub const OMR_FAULT_REJECTED: omr_faults = 1;
/// Some entry of the input is NaN or infinite.
pub const OMR_FAULT_INPUT_NOT_FINITE: omr_faults = 2;
/// `dt` is NaN or infinite.
pub const OMR_FAULT_DT_NOT_FINITE: omr_faults = 4;
/// `dt <= 0`.
pub const OMR_FAULT_DT_NOT_POSITIVE: omr_faults = 8;
/// `dt > dt_max`: clamped to `dt_max` (`OMR_DT_CLAMP`) or refused (`OMR_DT_REFUSE`).
pub const OMR_FAULT_DT_ABOVE_MAX: omr_faults = 16;
/// The input is finite but so large that an intermediate would overflow.
pub const OMR_FAULT_OUT_OF_RANGE: omr_faults = 32;
/// The wrench was computed, but the weight update was skipped because it could have
/// overflowed.
pub const OMR_FAULT_ADAPTATION_HELD: omr_faults = 64;
/// `||W||_F` exceeded `w_max` after the update and was scaled back. Informational.
pub const OMR_FAULT_WEIGHT_BOUND: omr_faults = 128;
/// The divergence monitor reset the online network to the prior at the end of this
/// step. Informational.
pub const OMR_FAULT_PRIOR_RESET: omr_faults = 256;
/// `step_wheels`: the wheel allocation saturated and was scaled down. Informational.
pub const OMR_FAULT_SATURATED: omr_faults = 512;
/// The learning term of at least one output was held because the previous step's wheels
/// saturated in the direction it would push (anti-windup).
pub const OMR_FAULT_ANTI_WINDUP: omr_faults = 1024;
/// The C ABI's own: a pointer argument of the step was `NULL` or misaligned; nothing was
/// read, written or stepped (comes with `OMR_FAULT_REJECTED`).
pub const OMR_FAULT_BAD_POINTER: omr_faults = 32768;

const _: () = {
    assert!(OMR_FAULT_REJECTED == Faults::REJECTED.bits() as u32);
    assert!(OMR_FAULT_INPUT_NOT_FINITE == Faults::INPUT_NOT_FINITE.bits() as u32);
    assert!(OMR_FAULT_DT_NOT_FINITE == Faults::DT_NOT_FINITE.bits() as u32);
    assert!(OMR_FAULT_DT_NOT_POSITIVE == Faults::DT_NOT_POSITIVE.bits() as u32);
    assert!(OMR_FAULT_DT_ABOVE_MAX == Faults::DT_ABOVE_MAX.bits() as u32);
    assert!(OMR_FAULT_OUT_OF_RANGE == Faults::OUT_OF_RANGE.bits() as u32);
    assert!(OMR_FAULT_ADAPTATION_HELD == Faults::ADAPTATION_HELD.bits() as u32);
    assert!(OMR_FAULT_WEIGHT_BOUND == Faults::WEIGHT_BOUND.bits() as u32);
    assert!(OMR_FAULT_PRIOR_RESET == Faults::PRIOR_RESET.bits() as u32);
    assert!(OMR_FAULT_SATURATED == Faults::SATURATED.bits() as u32);
    assert!(OMR_FAULT_ANTI_WINDUP == Faults::ANTI_WINDUP.bits() as u32);
    // The C ABI's own bit is outside every omr-core bit.
    assert!(OMR_FAULT_BAD_POINTER & Faults::all().bits() as u32 == 0);
};

/// Every field name a refusal can report, NUL-terminated for C (the names omr-core's
/// `ConfigError`, `WheelError` and `MonitorError` use, and the C ABI's own flags).
const FIELDS: &[&CStr] = &[
    c"kd",
    c"lam",
    c"gamma",
    c"zeta",
    c"eps_n",
    c"d_b",
    c"boundary_layer",
    c"w_max",
    c"input_scale",
    c"width",
    c"center_range",
    c"seed",
    c"dt_max",
    c"dt_policy",
    c"leak_to_prior",
    c"pd_enabled",
    c"divergence_enabled",
    c"dormancy_enabled",
    c"pd.kp",
    c"pd.kv",
    c"pd.fade",
    c"divergence.s_bound",
    c"divergence.window",
    c"dormancy.activation_threshold",
    c"dormancy.sleep_after",
    c"dormancy.wake_checks",
    c"dormancy.novelty_threshold",
    c"dormancy.s_floor",
    c"dormancy.width_factor",
    c"dormancy.min_width",
    c"dormancy.max_width",
    c"lx",
    c"ly",
    c"radius",
    c"torque_max",
    c"distance",
    c"angles",
    c"positions",
    c"drive",
    c"mass",
    c"inertia",
    c"wheel_inertia",
    c"viscous",
    c"rolling_resistance",
    c"rolling_speed",
    c"disturbance",
    c"disturbance_hold",
    c"observer_time",
    c"baseline_time",
    c"model_tolerance",
    c"persistence",
    c"slip_speed",
    c"probe",
];

/// The C string for a field name omr-core reported; `"unknown"` for a name this table
/// does not have yet (a newer omr-core field).
pub(crate) fn c_field(name: &str) -> &'static CStr {
    FIELDS.iter().copied().find(|f| same_bytes(f.to_bytes(), name.as_bytes())).unwrap_or(c"unknown")
}

/// `a == b`, written as a loop: slice equality compiles to a call to `bcmp`, which the
/// staticlib would then need from the C library (it needs only `memcpy`, `memmove` and
/// `memset`; `tests/it/c_program.rs` links it without anything else).
fn same_bytes(a: &[u8], b: &[u8]) -> bool {
    a.len() == b.len() && a.iter().zip(b).all(|(x, y)| x == y)
}

/// Writes `value` through the optional out-parameter `field`.
///
/// # Safety
/// `field` is null or valid for one pointer write.
pub(crate) unsafe fn set_field(field: *mut *const c_char, value: Option<&'static CStr>) {
    if !field.is_null() && field.is_aligned() {
        // SAFETY: non-null and aligned; the caller vouches for the rest.
        unsafe { field.write(value.map_or(ptr::null(), CStr::as_ptr)) };
    }
}
