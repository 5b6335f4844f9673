//! Issue 13 (hardening), what a hostile probe of the CLI, the scenario files, the outputs
//! and the logs got through; one test binary (each `tests/*.rs` links rapier), a module
//! per item group:
//!
//! - [`cli_hardening`]: the `omr-sim` binary (names, arrays, flags, special-file outputs,
//!   Ctrl-C, `recover`), exit codes and messages;
//! - [`scenario_hardening`]: the scenario parser (names, fixed-length arrays, step bound);
//! - [`output_files`]: the output rule of `omr_sim::output` (links, FIFOs, partial files);
//! - [`recover`]: `omr_sim::recover` against the uncut log's own chunk index;
//! - [`quiet_panic`]: caught rapier panics print nothing, other panics still do.

#[path = "../common/mod.rs"]
mod common;

mod cli_hardening;
mod output_files;
mod quiet_panic;
mod recover;
mod scenario_hardening;
