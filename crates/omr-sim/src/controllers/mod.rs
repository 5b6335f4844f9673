//! Controllers behind one trait, so that every one is compared on equal terms: the same
//! measurement, reference, control period and wrench-to-wheel allocation (omr-core's
//! [`WheelLayout::allocate`](omr_core::WheelLayout::allocate), through
//! [`Plant::step_wrench`](crate::Plant::step_wrench)).
//!
//! | name | what |
//! |---|---|
//! | `rbf` | the improved RBF controller (default): `Config::improved()`, 25 neurons, prior from the offline fit ([`rbf`]) |
//! | `rbf-paper` | the paper's plain law: `Config::paper()`, fixed neurons, no pre-training, no PD assist ([`rbf_paper`]) |
//! | `pd` | the same `J^T Kd s` feedback, same `Kd` and `lambda`, no network ([`pd`]) |
//! | `ct` | computed torque with the true nominal model: the oracle bound ([`ct`]) |
//!
//! Adding a controller is one file here plus one line in [`build`] and [`CONTROLLERS`].
//!
//! Every controller refuses a non-finite measurement the way omr-core does: zero wrench,
//! state unchanged, [`Terms::rejected`] set.

mod common;
pub mod ct;
mod error;
pub mod monitor;
mod names;
pub mod pd;
pub mod rbf;
pub mod rbf_paper;
mod settings;

pub(crate) use common::tracking_unchecked;
pub use common::{Command, Context, Controller, Terms, core_input};
pub use error::BuildError;
pub use names::CONTROLLERS;
pub use settings::{ControllerSettings, configure};

/// Builds the controller called `name` (see [`CONTROLLERS`]).
pub fn build(name: &str, ctx: &Context<'_>) -> Result<Box<dyn Controller>, BuildError> {
    Ok(match name {
        "rbf" => Box::new(rbf::Rbf::new(ctx)?),
        "rbf-paper" => Box::new(rbf_paper::RbfPaper::new(ctx)?),
        "pd" => Box::new(pd::Pd::new(ctx)?),
        "ct" => Box::new(ct::ComputedTorque::new(ctx)?),
        _ => return Err(BuildError::UnknownController(name.to_string())),
    })
}
