//! omr-core's integration tests in one binary, a module per behaviour (the layout cargo and
//! rust-analyzer use): one link instead of one per file. `no_alloc.rs` stays its own binary:
//! its counting `#[global_allocator]` is process-wide.

mod common;

mod config_fields;
mod contract;
mod documented_defaults;
mod dormancy;
mod faults;
mod fit;
mod fuzz_props;
mod model_term;
mod monitor;
mod monitor_probe;
mod pd_assist;
mod persistence;
mod persistence_resume;
mod persistence_v2;
mod prior;
mod properties;
mod regression_clock_overflow;
mod regression_config_bounds;
mod regression_f32_clock;
mod regression_fit_overflow;
mod regression_leak_overflow;
mod regression_overflow;
mod regression_reset_dormancy;
mod regression_weight_bound_rounding;
mod saturation;
mod zero_and_robust;
