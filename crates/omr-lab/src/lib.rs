#![doc = include_str!("../README.md")]
#![warn(missing_docs)]

pub mod campaign;
pub mod compare;
pub mod plots;
pub mod report;

pub use campaign::{Perturbation, Recovery, recovery, run_perturbed, trend};
