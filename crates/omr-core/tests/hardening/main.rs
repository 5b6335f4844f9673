//! Issue 13 hardening of omr-core, one test binary (to be folded into tests/it/ at merge):
//! configuration bounds and messages (`config_bounds`), fits that never return a
//! non-finite network and can be stopped (`fit_overflow`).

mod config_bounds;
mod fit_overflow;
