//! Errors of the simulator.

use omr_core::WheelError;

/// Why the simulator refused a request.
///
/// Every refusal leaves the plant exactly as it was before the call.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum SimError {
    /// A parameter (robot, options, disturbance, event) is out of its domain.
    #[error("invalid parameter `{field}`: {reason}")]
    InvalidParameter {
        /// Path of the parameter, e.g. `payload.mass` or `disturbances[1].bound`.
        field: String,
        /// What is wrong with it; for a value outside the range the plant is tested
        /// physically sane in ([`crate::robot::limits`]), the value and that range.
        reason: String,
    },
    /// An input value is NaN or infinite.
    #[error("{what}[{index}] is not finite")]
    NonFinite {
        /// Which input (`wheel torque`, `wrench`, `q`, `v`).
        what: &'static str,
        /// Index of the offending component.
        index: usize,
    },
    /// A finite input whose magnitude no physical robot could produce.
    #[error("{what}[{index}] = {value} is out of range (|value| <= {limit})")]
    OutOfRange {
        /// Which input.
        what: &'static str,
        /// Index of the offending component.
        index: usize,
        /// The value.
        value: f64,
        /// The largest accepted magnitude.
        limit: f64,
    },
    /// The slice of wheel torques has the wrong length.
    #[error("expected {expected} wheel torques, got {got}")]
    WrongLength {
        /// Number of wheels of the robot.
        expected: usize,
        /// Length given.
        got: usize,
    },
    /// A wheel index beyond the robot's wheels.
    #[error("wheel {index} does not exist (the robot has {wheels})")]
    NoSuchWheel {
        /// Index given.
        index: usize,
        /// Number of wheels.
        wheels: usize,
    },
    /// omr-core refused the wheel layout.
    #[error("wheel layout refused: {0}")]
    Layout(#[from] WheelError),
    /// The physics produced a non-finite state (cannot happen with validated inputs; kept as
    /// a guard). The plant refuses to step until [`crate::Plant::reset`].
    #[error("the simulation diverged at t = {t} s; reset the plant")]
    Diverged {
        /// Simulated time of the failed step.
        t: f64,
    },
    /// [`crate::Plant::from_snapshot`] refused the bytes (not a snapshot of this version,
    /// truncated, or inconsistent).
    #[error("plant snapshot refused: {reason}")]
    Snapshot {
        /// What is wrong with the bytes.
        reason: String,
        /// The decoder's own error, when the bytes did not decode.
        #[source]
        source: Option<DecodeError>,
    },
}

/// The CBOR decoder's error under a refused snapshot ([`SimError::Snapshot`]), shared so
/// that [`SimError`] stays `Clone`; two are equal when they say the same.
#[derive(Clone, Debug)]
pub struct DecodeError(std::sync::Arc<ciborium::de::Error<std::io::Error>>);

impl DecodeError {
    pub(crate) fn new(e: ciborium::de::Error<std::io::Error>) -> Self {
        Self(std::sync::Arc::new(e))
    }
}

impl core::fmt::Display for DecodeError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        self.0.fmt(f)
    }
}

impl std::error::Error for DecodeError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        Some(&*self.0)
    }
}

impl PartialEq for DecodeError {
    fn eq(&self, other: &Self) -> bool {
        self.to_string() == other.to_string()
    }
}

impl SimError {
    pub(crate) fn param(field: impl Into<String>, reason: impl Into<String>) -> Self {
        Self::InvalidParameter { field: field.into(), reason: reason.into() }
    }
}

/// Checks that `x` is finite and `> 0`.
pub(crate) fn positive(field: &str, x: f64) -> Result<(), SimError> {
    if !x.is_finite() {
        Err(SimError::param(field, "must be finite"))
    } else if x <= 0.0 {
        Err(SimError::param(field, "must be positive"))
    } else {
        Ok(())
    }
}

/// Checks that `x` is finite and `>= 0`.
pub(crate) fn non_negative(field: &str, x: f64) -> Result<(), SimError> {
    if !x.is_finite() {
        Err(SimError::param(field, "must be finite"))
    } else if x < 0.0 {
        Err(SimError::param(field, "must not be negative"))
    } else {
        Ok(())
    }
}

/// Checks that `x` is finite and within `range` (inclusive), `unit` for the message.
pub(crate) fn within(field: &str, x: f64, range: (f64, f64), unit: &'static str) -> Result<(), SimError> {
    if !x.is_finite() {
        Err(SimError::param(field, "must be finite"))
    } else if !(range.0..=range.1).contains(&x) {
        let (lo, hi) = range;
        let unit = if unit.is_empty() { String::new() } else { format!(" {unit}") };
        Err(SimError::param(field, format!("{x} is outside {lo} to {hi}{unit}, the range the plant is tested sane in")))
    } else {
        Ok(())
    }
}

/// Checks that `x` is finite.
pub(crate) fn finite(field: &str, x: f64) -> Result<(), SimError> {
    if x.is_finite() { Ok(()) } else { Err(SimError::param(field, "must be finite")) }
}
