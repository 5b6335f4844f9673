//! omr-lab's integration tests in one binary, a module per behaviour: the `omr-sim` command
//! line (run, compare, report, recover, list, show; its exit codes, outputs and Ctrl-C), the
//! plots, and the studies (fault campaign, Monte Carlo).

// The log readers and scratch directories omr-sim's own tests use: one copy, theirs.
#[path = "../../../omr-sim/tests/it/common/mod.rs"]
mod common;

mod cli;
mod cli_hardening;
mod fault_campaign;
mod learning_vs_model;
mod mcap_killed;
mod monte_carlo;
mod plots;
mod report;
mod wheel_monitor;
