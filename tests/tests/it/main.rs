//! The workspace-level integration tests in one binary, a module per behaviour: closed loops
//! across crates, the README's claims, the firmware link check.

mod closed_loop;
mod drift_soak;
mod firmware;
mod module_cycles;
mod pretrained;
mod readme;
mod regression_prior_dormancy;
