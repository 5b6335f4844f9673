//! C ABI for omr-core: fixed instantiations (`f32` K = 25, `f32` K = 100, `f64` K = 25),
//! caller-owned storage, no allocation, no unwinding across the boundary.
//!
//! The C header is `include/omr.h`, generated from this file by cbindgen (the test
//! `tests/it/header.rs` fails when it would change; `OMR_BLESS=1 cargo test -p omr-ffi --test
//! it header` rewrites it). See `README.md` for the surface, the build for a microcontroller
//! and the memory figures.
//!
//! # Conventions of every function
//!
//! - **Total.** A null or misaligned pointer is refused with [`omr_status::OMR_BAD_POINTER`]
//!   (or, for the step functions, [`OMR_FAULT_BAD_POINTER`] with [`OMR_FAULT_REJECTED`]) and
//!   never dereferenced; a refused call changes nothing. A pointer that is non-null and
//!   aligned but does not point to what the type says (freed memory, a buffer shorter than
//!   `len`, controller storage never passed to `init`) is the caller's error and undefined,
//!   as everywhere in C.
//! - **Field names.** A refused config or wheel layout names its field through the
//!   out-parameter `const char **field` (may be `NULL` when the caller does not want it):
//!   a static NUL-terminated string such as `"pd.kp"`, written as the field is spelled in
//!   C. It is set to `NULL` when the call succeeds or was refused for another reason. No
//!   global state: every function may be called from any thread on distinct controllers.
//! - **No allocation, no panic, no unwinding.** The functions are `extern "C"`; the
//!   staticlib is built with `panic = "abort"` (the workspace's `ffi` profile), and the
//!   panic handler halts. With the `link-check` feature the handler calls a symbol that
//!   nothing defines instead, so a C program only links if no panic path survived.
//!
//! The generic `#[repr(C)]` structs below are instantiated by the functions' signatures;
//! cbindgen names each instantiation after its scalar (`omr_config<f32>` is
//! `omr_config_f32` in C).

#![no_std]
// Host test builds (cargo's dev, test and release profiles unwind) link `std` for its panic
// runtime: a `no_std` staticlib cannot be built with `panic = "unwind"`, and std's panic
// handler then stands in for the one at the end of this file. The `ffi` profile and every
// embedded target abort on panic and link no `std`.
#![allow(non_camel_case_types)]
#![warn(missing_docs)]

#[cfg(panic = "unwind")]
extern crate std;

use core::ffi::{CStr, c_char};
use core::mem::{align_of, size_of};
use core::ptr;

use omr_core::nalgebra::{SVector, Vector3};
use omr_core::wheels::Allocation;
use omr_core::{
    Config, ConfigError, Controller, Divergence, Dormancy, DtPolicy, Faults, INPUTS, Input, Output, PdAssist,
    PersistError, Real, WheelError, WheelLayout,
};

// ---------------------------------------------------------------------------------------
// Status, faults and enumerations
// ---------------------------------------------------------------------------------------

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
    /// machine epsilon, a threshold above 1 (`field` names it).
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
    /// `load`: the buffer does not start with the magic `"OMRS"`.
    OMR_STATE_BAD_MAGIC = 11,
    /// `load`: a format version this library does not read.
    OMR_STATE_UNSUPPORTED_VERSION = 12,
    /// `load`: the state was saved from another scalar type or neuron count.
    OMR_STATE_WRONG_SHAPE = 13,
    /// `load`: the length is not exactly `..._STATE_BYTES` (truncated or trailing bytes).
    OMR_STATE_BAD_LENGTH = 14,
    /// `load`: the CRC-32 does not match: the buffer is corrupt.
    OMR_STATE_BAD_CRC = 15,
    /// `load`: the CRC matches but the contents are not a valid state for this controller
    /// (non-finite values, bad widths, weights above `w_max`, a broken neuron pool,
    /// sleeping neurons without dormancy).
    OMR_STATE_INVALID = 16,
    /// A refusal this version of the C ABI has no dedicated value for (a newer omr-core
    /// error kind).
    OMR_OTHER = 17,
}

/// Bit flags of one step: the bits of omr-core's `Faults`, plus
/// [`OMR_FAULT_BAD_POINTER`]. Any of `OMR_FAULT_INPUT_NOT_FINITE`,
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

/// `dt_policy`: a `dt` above `dt_max` runs as `dt_max` (flagged `OMR_FAULT_DT_ABOVE_MAX`).
pub const OMR_DT_CLAMP: u32 = 0;
/// `dt_policy`: a `dt` above `dt_max` is refused (zero wrench, state unchanged).
pub const OMR_DT_REFUSE: u32 = 1;

/// Entries of the network input `X = [dv_r, v_r, v, q]` (the length of `input_scale`).
pub const OMR_INPUTS: usize = 12;

const _: () = assert!(OMR_INPUTS == INPUTS);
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

// ---------------------------------------------------------------------------------------
// Plain data: config, input, output, allocation
// ---------------------------------------------------------------------------------------

/// The parallel PD assist of the learning stage: `tau += beta(t) J^T (kp e + kv de)`,
/// `beta` fading from 1 to 0 over the first `fade` seconds of operation.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct omr_pd<T> {
    /// Proportional gain on `e`, per axis `[x, y, phi]`. Units: N/m, N/m, N m/rad.
    /// Default `[400, 400, 200]`. Finite, `>= 0`.
    pub kp: [T; 3],
    /// Derivative gain on `de`, per axis. Units: N/(m/s), N/(m/s), N m/(rad/s).
    /// Default `[100, 100, 50]`. Finite, `>= 0`.
    pub kv: [T; 3],
    /// Fade-out time. Units: s. Default `10`. Finite, `> 0`.
    pub fade: T,
}

/// The divergence monitor: when `||s||` stays above `s_bound` for `window` seconds, the
/// online network is reset to the prior.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct omr_divergence<T> {
    /// Threshold on `||s||`. Units: m/s (mixed with rad/s for the heading). Default `1`.
    /// Finite, `> 0`.
    pub s_bound: T,
    /// How long `||s||` must stay above the threshold. Units: s. Default `0.5`.
    /// Finite, `> 0`.
    pub window: T,
}

/// Dormant neurons (omr-core's `Dormancy`: the rules are documented there).
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct omr_dormancy<T> {
    /// Activation below which an awake neuron counts as far. Unitless, in `[0, 1)`.
    /// Default `0.35`.
    pub activation_threshold: T,
    /// Seconds a neuron must stay far before it sleeps. Units: s. Default `0.5`.
    /// Finite, `>= 0`.
    pub sleep_after: T,
    /// Sleeping neurons tested for waking per step. Unitless count. Default `4`.
    pub wake_checks: u32,
    /// Largest awake activation below which the input counts as novel. Unitless, in
    /// `[0, 1]`. Default `0.96`; 0 disables placing neurons.
    pub novelty_threshold: T,
    /// Smallest `||s||` at which novelty places a neuron. Units: m/s. Default `0.01`.
    pub s_floor: T,
    /// A placed neuron's width is `width_factor` times the distance to the nearest
    /// centre. Unitless. Default `3`. `> 0`.
    pub width_factor: T,
    /// Smallest width of a placed neuron. Units: scaled input units. Default `0.3`. `> 0`.
    pub min_width: T,
    /// Largest width of a placed neuron. Units: scaled input units. Default `3`.
    /// `>= min_width`.
    pub max_width: T,
}

/// Everything that parameterizes a controller (omr-core's `Config`). Three-entry arrays
/// are diagonals of gain matrices in the order `[x, y, phi]` (or `[Fx, Fy, Mz]`).
/// Start from `omr_config_f32_paper()` / `omr_config_f64_paper()` and change fields.
///
/// The options (`pd`, `divergence`, `dormancy`) are an enable flag (0 off, 1 on; any
/// other value is refused with `OMR_CONFIG_BAD_FLAG`) plus their fields, which are read
/// only when the flag is 1. The paper config has every option off and their fields at
/// omr-core's defaults, so setting a flag to 1 enables an option with its defaults.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct omr_config<T> {
    /// Feedback gain `Kd` (eq. 17). Units: N/(m/s), N/(m/s), N m/(rad/s).
    /// Default `[200, 200, 100]`. Finite, `>= 0`.
    pub kd: [T; 3],
    /// Filtered-error slope `lambda` (eq. 7). Units: 1/s. Default `[0.5, 0.5, 0.5]`.
    /// Finite, `>= 0`.
    pub lam: [T; 3],
    /// Adaptation gain `Gamma` (eq. 19), per network output. Units: (N per unit of `s_b`)
    /// per second. Default `[200, 200, 100]`. Finite, `>= 0`; 0 freezes that output.
    pub gamma: [T; 3],
    /// e-modification leakage `zeta` (eq. 19). Unitless (per unit of `||s||`).
    /// Default `0.01`. Finite, `>= 0`.
    pub zeta: T,
    /// Bound `eps_N` on the approximation error, used by the robust term. Units: N.
    /// Default `0.5`. Finite, `>= 0`.
    pub eps_n: T,
    /// Bound `d_B` on the disturbance, used by the robust term. Units: N. Default `5`.
    /// Finite, `>= 0`, and `eps_n + d_b` finite.
    pub d_b: T,
    /// Boundary layer `delta` of the robust term. Units: m/s. Default `0.05`; 0 is the
    /// paper's discontinuous term. Finite, `>= 0`.
    pub boundary_layer: T,
    /// Bound `W_max` on `||W||_F`, enforced after every update. Units: N.
    /// Default `+inf` (no bound). At least machine epsilon; `+inf` allowed, NaN not.
    pub w_max: T,
    /// Element-wise scale of the network input `X = [dv_r, v_r, v, q]`. Unitless.
    /// Default all `1`. Finite, `>= 0`; 0 removes that input.
    pub input_scale: [T; OMR_INPUTS],
    /// Initial width `sigma` of every neuron. Units: scaled input units. Default `1`.
    /// Finite, `> 0`.
    pub width: T,
    /// Initial centres are uniform in `[-centre_range, centre_range]` per scaled input
    /// coordinate. Units: scaled input units. Default `1`. Finite, `>= 0`.
    pub centre_range: T,
    /// Seed of the generator that places the initial centres. Unitless. Default `0`.
    /// Any value.
    pub seed: u64,
    /// Largest `dt` a step accepts unchanged. Units: s. Default `0.05`. Finite, `> 0`.
    pub dt_max: T,
    /// What a step does with `dt > dt_max`: `OMR_DT_CLAMP` (0, default) or
    /// `OMR_DT_REFUSE` (1).
    pub dt_policy: u32,
    /// Leak the online weights toward the prior's instead of toward zero: 0 (default) or 1.
    pub leak_to_prior: u8,
    /// Parallel PD assist (`pd`): 0 off (default) or 1 on.
    pub pd_enabled: u8,
    /// Divergence monitor (`divergence`): 0 off (default) or 1 on.
    pub divergence_enabled: u8,
    /// Dormant neurons (`dormancy`): 0 off (default) or 1 on.
    pub dormancy_enabled: u8,
    /// The PD assist's gains, read when `pd_enabled` is 1.
    pub pd: omr_pd<T>,
    /// The divergence monitor's settings, read when `divergence_enabled` is 1.
    pub divergence: omr_divergence<T>,
    /// The dormancy settings, read when `dormancy_enabled` is 1.
    pub dormancy: omr_dormancy<T>,
}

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

/// Everything one step computed, term by term. `tau = network + feedback + robust + pd`.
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

// ---------------------------------------------------------------------------------------
// Opaque storage
// ---------------------------------------------------------------------------------------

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
    _opaque: [u64; 554],
}

/// Storage for a controller with `float` scalars and 100 neurons. Size
/// `OMR_F32K100_SIZE`, alignment `OMR_F32K100_ALIGN`; see `omr_f32k25`.
#[repr(C)]
pub struct omr_f32k100 {
    _opaque: [u64; 2101],
}

/// Storage for a controller with `double` scalars and 25 neurons. Size
/// `OMR_F64K25_SIZE`, alignment `OMR_F64K25_ALIGN`; see `omr_f32k25`.
#[repr(C)]
pub struct omr_f64k25 {
    _opaque: [u64; 1071],
}

/// Storage for a four-wheel layout with `float` scalars, made by
/// `omr_wheels4_f32_mecanum` or `omr_wheels4_f32_omni`. Size `OMR_WHEELS4_F32_SIZE`.
#[repr(C)]
pub struct omr_wheels4_f32 {
    _opaque: [u64; 26],
}

/// Storage for a four-wheel layout with `double` scalars, made by
/// `omr_wheels4_f64_mecanum` or `omr_wheels4_f64_omni`. Size `OMR_WHEELS4_F64_SIZE`.
#[repr(C)]
pub struct omr_wheels4_f64 {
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

// ---------------------------------------------------------------------------------------
// Conversions
// ---------------------------------------------------------------------------------------

/// Every field name a refusal can report, NUL-terminated for C (the names omr-core's
/// `ConfigError` and `WheelError` use, and the C ABI's own flags).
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
    c"centre_range",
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
];

/// The C string for a field name omr-core reported; `"unknown"` for a name this table
/// does not have yet (a newer omr-core field).
fn c_field(name: &str) -> &'static CStr {
    FIELDS.iter().copied().find(|f| f.to_bytes() == name.as_bytes()).unwrap_or(c"unknown")
}

/// Writes `value` through the optional out-parameter `field`.
///
/// # Safety
/// `field` is null or valid for one pointer write.
unsafe fn set_field(field: *mut *const c_char, value: Option<&'static CStr>) {
    if !field.is_null() && field.is_aligned() {
        // SAFETY: non-null and aligned; the caller vouches for the rest.
        unsafe { field.write(value.map_or(ptr::null(), CStr::as_ptr)) };
    }
}

fn flag(field: &'static CStr, x: u8) -> Result<bool, (omr_status, &'static CStr)> {
    match x {
        0 => Ok(false),
        1 => Ok(true),
        _ => Err((omr_status::OMR_CONFIG_BAD_FLAG, field)),
    }
}

fn config_error(e: ConfigError) -> (omr_status, &'static CStr) {
    let status = match e {
        ConfigError::NotFinite { .. } => omr_status::OMR_CONFIG_NOT_FINITE,
        ConfigError::Negative { .. } => omr_status::OMR_CONFIG_NEGATIVE,
        ConfigError::NotPositive { .. } => omr_status::OMR_CONFIG_NOT_POSITIVE,
        ConfigError::OutOfRange { .. } => omr_status::OMR_CONFIG_OUT_OF_RANGE,
        _ => omr_status::OMR_OTHER,
    };
    (status, c_field(e.field()))
}

fn wheel_error(e: WheelError) -> (omr_status, Option<&'static CStr>) {
    match e {
        WheelError::NotFinite { field } => (omr_status::OMR_WHEELS_NOT_FINITE, Some(c_field(field))),
        WheelError::NotPositive { field } => (omr_status::OMR_WHEELS_NOT_POSITIVE, Some(c_field(field))),
        WheelError::Singular => (omr_status::OMR_WHEELS_SINGULAR, None),
        _ => (omr_status::OMR_OTHER, None),
    }
}

fn persist_error(e: PersistError) -> omr_status {
    match e {
        PersistError::BufferTooSmall { .. } => omr_status::OMR_STATE_BUFFER_TOO_SMALL,
        PersistError::BadMagic => omr_status::OMR_STATE_BAD_MAGIC,
        PersistError::UnsupportedVersion { .. } => omr_status::OMR_STATE_UNSUPPORTED_VERSION,
        PersistError::ScalarMismatch { .. } | PersistError::SizeMismatch { .. } => omr_status::OMR_STATE_WRONG_SHAPE,
        PersistError::Truncated { .. } | PersistError::TrailingBytes { .. } => omr_status::OMR_STATE_BAD_LENGTH,
        PersistError::BadCrc { .. } => omr_status::OMR_STATE_BAD_CRC,
        PersistError::BadReserved { .. }
        | PersistError::NotFinite { .. }
        | PersistError::Negative { .. }
        | PersistError::BadWidth { .. }
        | PersistError::AboveWeightBound { .. }
        | PersistError::Inconsistent { .. }
        | PersistError::NotAPermutation { .. }
        | PersistError::OutOfRange { .. }
        | PersistError::BadFlag { .. }
        | PersistError::SleepingWithoutDormancy { .. } => omr_status::OMR_STATE_INVALID,
        _ => omr_status::OMR_OTHER,
    }
}

fn v3<T: Real>(a: [T; 3]) -> Vector3<T> {
    Vector3::from(a)
}

fn a3<T: Real>(v: Vector3<T>) -> [T; 3] {
    v.into()
}

impl<T: Real> omr_config<T> {
    /// The C view of an omr-core config: options that are off carry omr-core's defaults.
    pub fn from_config(c: &Config<T>) -> Self {
        let pd = c.pd.unwrap_or_default();
        let dv = c.divergence.unwrap_or_default();
        let dm = c.dormancy.unwrap_or_default();
        Self {
            kd: a3(c.kd),
            lam: a3(c.lam),
            gamma: a3(c.gamma),
            zeta: c.zeta,
            eps_n: c.eps_n,
            d_b: c.d_b,
            boundary_layer: c.boundary_layer,
            w_max: c.w_max,
            input_scale: c.input_scale.into(),
            width: c.width,
            centre_range: c.centre_range,
            seed: c.seed,
            dt_max: c.dt_max,
            dt_policy: match c.dt_policy {
                DtPolicy::Refuse => OMR_DT_REFUSE,
                _ => OMR_DT_CLAMP,
            },
            leak_to_prior: u8::from(c.leak_to_prior),
            pd_enabled: u8::from(c.pd.is_some()),
            divergence_enabled: u8::from(c.divergence.is_some()),
            dormancy_enabled: u8::from(c.dormancy.is_some()),
            pd: omr_pd { kp: a3(pd.kp), kv: a3(pd.kv), fade: pd.fade },
            divergence: omr_divergence { s_bound: dv.s_bound, window: dv.window },
            dormancy: omr_dormancy {
                activation_threshold: dm.activation_threshold,
                sleep_after: dm.sleep_after,
                wake_checks: u32::try_from(dm.wake_checks).unwrap_or(u32::MAX),
                novelty_threshold: dm.novelty_threshold,
                s_floor: dm.s_floor,
                width_factor: dm.width_factor,
                min_width: dm.min_width,
                max_width: dm.max_width,
            },
        }
    }

    /// The omr-core config this C config describes, refusing a flag or `dt_policy` that
    /// is out of its range with the field's name. The numbers are validated by
    /// `Controller::new`.
    pub fn to_config(&self) -> Result<Config<T>, (omr_status, &'static CStr)> {
        let dt_policy = match self.dt_policy {
            OMR_DT_CLAMP => DtPolicy::Clamp,
            OMR_DT_REFUSE => DtPolicy::Refuse,
            _ => return Err((omr_status::OMR_CONFIG_BAD_FLAG, c"dt_policy")),
        };
        let leak_to_prior = flag(c"leak_to_prior", self.leak_to_prior)?;
        let pd = flag(c"pd_enabled", self.pd_enabled)?.then_some(PdAssist {
            kp: v3(self.pd.kp),
            kv: v3(self.pd.kv),
            fade: self.pd.fade,
        });
        let divergence = flag(c"divergence_enabled", self.divergence_enabled)?
            .then_some(Divergence { s_bound: self.divergence.s_bound, window: self.divergence.window });
        let d = &self.dormancy;
        let dormancy = flag(c"dormancy_enabled", self.dormancy_enabled)?.then_some(Dormancy {
            activation_threshold: d.activation_threshold,
            sleep_after: d.sleep_after,
            // u32 always fits the usize of the targets omr supports (at least 32 bits).
            wake_checks: usize::try_from(d.wake_checks).unwrap_or(usize::MAX),
            novelty_threshold: d.novelty_threshold,
            s_floor: d.s_floor,
            width_factor: d.width_factor,
            min_width: d.min_width,
            max_width: d.max_width,
        });
        Ok(Config {
            kd: v3(self.kd),
            lam: v3(self.lam),
            gamma: v3(self.gamma),
            zeta: self.zeta,
            eps_n: self.eps_n,
            d_b: self.d_b,
            boundary_layer: self.boundary_layer,
            w_max: self.w_max,
            input_scale: SVector::from(self.input_scale),
            width: self.width,
            centre_range: self.centre_range,
            seed: self.seed,
            dt_max: self.dt_max,
            dt_policy,
            leak_to_prior,
            pd,
            divergence,
            dormancy,
        })
    }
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

impl<T: Real> omr_allocation4<T> {
    /// The C view of an omr-core four-wheel allocation.
    pub fn from_allocation(a: &Allocation<T, 4>) -> Self {
        Self { torques: a.torques.into(), wrench: a3(a.wrench), scale: a.scale }
    }

    fn zero() -> Self {
        Self { torques: [T::zero(); 4], wrench: [T::zero(); 3], scale: T::one() }
    }
}

// ---------------------------------------------------------------------------------------
// The generic bodies of the C functions
// ---------------------------------------------------------------------------------------

/// `p` as a shared reference, if it is non-null and aligned.
///
/// # Safety
/// A non-null aligned `p` points to a valid `U` that nothing mutates during `'a`.
unsafe fn as_ref<'a, U>(p: *const U) -> Option<&'a U> {
    // SAFETY: null and misaligned pointers are excluded; the caller vouches for the rest.
    if p.is_aligned() { unsafe { p.as_ref() } } else { None }
}

/// `p` as an exclusive reference, if it is non-null and aligned.
///
/// # Safety
/// A non-null aligned `p` points to a valid `U` that nothing else accesses during `'a`.
unsafe fn as_mut<'a, U>(p: *mut U) -> Option<&'a mut U> {
    // SAFETY: as `as_ref`.
    if p.is_aligned() { unsafe { p.as_mut() } } else { None }
}

/// # Safety
/// `ctrl`: null, or valid for writing a `Controller<T, K>` (its old contents are
/// overwritten without being read or dropped); `cfg`: null or a valid config; `field`: null
/// or valid for one pointer write.
unsafe fn init<T: Real, const K: usize>(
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
    let built = cfg.to_config().and_then(|c| Controller::<T, K>::new(c).map_err(config_error));
    match built {
        Ok(c) => {
            // SAFETY: `ctrl` is non-null, aligned, and valid for a write (the caller's
            // contract); the storage may be uninitialised, so write without reading it.
            unsafe { ptr::write(ctrl, c) };
            omr_status::OMR_OK
        }
        Err((status, name)) => {
            // SAFETY: forwarded contract.
            unsafe { set_field(field, Some(name)) };
            status
        }
    }
}

/// # Safety
/// Each pointer null, or valid for its type (`ctrl` initialised by `init`).
unsafe fn step<T: Real, const K: usize>(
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
unsafe fn step_wheels<T: Real, const K: usize>(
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

/// # Safety
/// `ctrl` null or initialised; `buf` null or valid for `len` byte writes, not overlapping
/// `ctrl`; `written` null or valid for one write.
unsafe fn save<T: Real, const K: usize>(
    ctrl: *const Controller<T, K>,
    buf: *mut u8,
    len: usize,
    written: *mut usize,
) -> omr_status {
    // SAFETY: forwarded contract.
    let Some(c) = (unsafe { as_ref(ctrl) }) else { return omr_status::OMR_BAD_POINTER };
    if buf.is_null() || len > isize::MAX as usize {
        return omr_status::OMR_BAD_POINTER;
    }
    // SAFETY: `buf` is non-null and valid for `len` bytes (the caller's contract), and
    // `len` fits `isize`.
    let bytes = unsafe { core::slice::from_raw_parts_mut(buf, len) };
    match c.save(bytes) {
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
/// `ctrl` null or initialised; `buf` null or valid for `len` byte reads, not overlapping
/// `ctrl`.
unsafe fn load<T: Real, const K: usize>(ctrl: *mut Controller<T, K>, buf: *const u8, len: usize) -> omr_status {
    // SAFETY: forwarded contract.
    let Some(c) = (unsafe { as_mut(ctrl) }) else { return omr_status::OMR_BAD_POINTER };
    if buf.is_null() || len > isize::MAX as usize {
        return omr_status::OMR_BAD_POINTER;
    }
    // SAFETY: `buf` is non-null and valid for `len` bytes, and `len` fits `isize`.
    let bytes = unsafe { core::slice::from_raw_parts(buf, len) };
    match c.load(bytes) {
        Ok(()) => omr_status::OMR_OK,
        Err(e) => persist_error(e),
    }
}

/// # Safety
/// `ctrl` null or initialised.
unsafe fn reset<T: Real, const K: usize>(ctrl: *mut Controller<T, K>) -> omr_status {
    // SAFETY: forwarded contract.
    match unsafe { as_mut(ctrl) } {
        Some(c) => {
            c.reset();
            omr_status::OMR_OK
        }
        None => omr_status::OMR_BAD_POINTER,
    }
}

/// # Safety
/// `layout` null or valid for writing a `WheelLayout<T, 4>`; `field` null or valid.
unsafe fn wheels_out<T: Real>(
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
unsafe fn angles4<T: Real>(angles: *const T) -> Option<[T; 4]> {
    // SAFETY: forwarded contract.
    unsafe { as_ref(angles.cast::<[T; 4]>()) }.copied()
}

// ---------------------------------------------------------------------------------------
// The C functions. Written out per instantiation (cbindgen does not expand macros); each
// forwards to the generic body above with the storage cast to the Rust type, which the
// `check_storage!` asserts show fits and is aligned.
// ---------------------------------------------------------------------------------------

/// The library's version, `"MAJOR.MINOR.PATCH"`: a static NUL-terminated string.
#[unsafe(no_mangle)]
pub extern "C" fn omr_version() -> *const c_char {
    const V: &CStr = match CStr::from_bytes_with_nul(concat!(env!("CARGO_PKG_VERSION"), "\0").as_bytes()) {
        Ok(v) => v,
        Err(_) => c"unknown",
    };
    V.as_ptr()
}

/// The paper's config with `float` scalars (omr-core's `Config::paper()`): `Kd = [200,
/// 200, 100]`, `lambda = 0.5`, `Gamma = [200, 200, 100]`, widths 1, every option off
/// (their fields at the defaults). Use it with 25 neurons (`omr_f32k25`).
#[unsafe(no_mangle)]
pub extern "C" fn omr_config_f32_paper() -> omr_config<f32> {
    omr_config::from_config(&Config::paper())
}

/// The paper's config with `double` scalars; see `omr_config_f32_paper`.
#[unsafe(no_mangle)]
pub extern "C" fn omr_config_f64_paper() -> omr_config<f64> {
    omr_config::from_config(&Config::paper())
}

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
/// body's `x` axis), each at `distance` (m) from the centre, drive direction tangent to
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

// ---------------------------------------------------------------------------------------
// Panics
// ---------------------------------------------------------------------------------------

/// No panic is meant to be reachable (omr-core's entry points are written not to panic).
/// Should one be, the staticlib halts here (a watchdog resets the board), as
/// `panic-halt` does. With the `link-check` feature it calls a symbol nothing defines
/// instead, so that the C link fails if any panic path survived the optimizer.
#[cfg(panic = "abort")]
#[panic_handler]
fn panic(_: &core::panic::PanicInfo<'_>) -> ! {
    #[cfg(feature = "link-check")]
    {
        unsafe extern "C" {
            /// Deliberately undefined: see the `link-check` feature.
            fn omr_link_check_no_panic_path() -> !;
        }
        // SAFETY: never runs; a program that could reach it does not link.
        unsafe { omr_link_check_no_panic_path() }
    }
    #[cfg(not(feature = "link-check"))]
    loop {
        core::hint::spin_loop();
    }
}
