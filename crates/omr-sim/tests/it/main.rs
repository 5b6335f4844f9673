//! omr-sim's integration tests in one binary, a module per behaviour: one link of rapier
//! instead of one per file. Kept apart: `allocations.rs` (its counting `#[global_allocator]`
//! is process-wide) and `regression_snapshot_panic.rs` (it swaps the process's panic hook).
//! The studies' and the command line's tests are omr-lab's (`crates/omr-lab/tests/it/`).

mod common;

mod bad_input;
mod closed_loop;
mod coasting;
mod controllers;
mod derate_and_ground;
mod determinism;
mod disturbances;
mod energy;
mod fault_scenarios;
mod faults;
mod ideal_wheels;
mod mcap_log;
mod mcap_writer_thread;
mod metrics;
mod motor;
mod normal_loads;
mod output_files;
mod overrides;
mod physical_sanity;
mod presets;
mod quiet_panic;
mod recover;
mod regression_wheel_fault_windup;
mod run_determinism;
mod scenario_errors;
mod scenario_hardening;
mod scenarios;
mod sensors;
mod slip;
mod snapshot;
mod timing_faults;
mod wheel_fault_report;
