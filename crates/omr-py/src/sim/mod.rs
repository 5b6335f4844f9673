//! The simulator's classes: omr-sim's plant, scenarios and runner, the whole run in Rust.
//! One room each: `robot` (`omr.Robot`), `simulator` (`omr.Simulator`), `scenario`
//! (`omr.Scenario`, `omr.scenarios`), `run` (`omr.simulate`, `omr.Run`), `many`
//! (`omr.simulate_many`, runs in parallel), `env` (`omr.EnvCore`, the engine of
//! the Gymnasium environments of `omr.envs`); `common` holds the
//! error mapping and the small conversions they share.

pub(crate) mod common;
pub(crate) mod env;
pub(crate) mod many;
pub(crate) mod robot;
pub(crate) mod run;
pub(crate) mod scenario;
pub(crate) mod simulator;
