//! Why a controller could not be built.

use super::names::CONTROLLERS;
use crate::error::SimError;

/// Why a controller could not be built. A scenario turns it into its own error
/// ([`crate::BuildError`], with the line of the field in the file when it has one).
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum BuildError {
    /// No controller has this name.
    #[error("unknown controller `{0}` (known: {list})", list = CONTROLLERS.join(", "))]
    UnknownController(String),
    /// A setting is out of its domain.
    #[error("invalid `{field}`: {reason}")]
    Invalid {
        /// Path of the setting, e.g. `controller.kd` (`controller` for the whole of it).
        field: String,
        /// What is wrong with it.
        reason: String,
    },
    /// The robot's nominal model was refused.
    #[error(transparent)]
    Sim(#[from] SimError),
}

impl BuildError {
    /// A setting out of its domain, named by its path.
    pub fn invalid(field: impl Into<String>, reason: impl Into<String>) -> Self {
        Self::Invalid { field: field.into(), reason: reason.into() }
    }
}
