//! Python bindings of omr: the package `omr`, native module `omr._omr` (built by maturin,
//! `pip install ./crates/omr-py`). The Python API is documented in the package's stubs
//! (`python/omr/_omr.pyi`) and README; this crate is only glue: omr-core computes every
//! control step and fit, omr-sim every simulation.
//!
//! Errors: `ValueError` / `TypeError` whose message starts with the argument's name,
//! `omr.BusyError` (a `RuntimeError`) for an object in use by another call
//! (`src/busy.rs`), `KeyboardInterrupt` when Ctrl-C stops long native work, and [`OmrError`]
//! (`omr.OmrError`) for the rest. No code path here panics: `tests/test_no_panic.py` scans
//! these sources for `borrow()`, `unwrap()`, `expect(`, `panic!` and the like outside an
//! allow-list with reasons. The trampoline of the two hand-made fastcall methods
//! (`Controller.step`, `Simulator.step`, see `src/fastcall.rs`) still catches a panic,
//! because one must not unwind into C, but nothing reaches it.

// The `bench` feature turns on pyo3's `multiple-pymethods` (bench.rs has a second
// `#[pymethods]` block for `Controller`), whose registration through `inventory` 0.3.26
// expands a `cfg(target_os = "qnx")` that rustc 1.95 no longer knows: in every
// `#[pymethods]` block of the crate, so allowed here, for that build only.
#![cfg_attr(feature = "bench", allow(unexpected_cfgs))]

use pyo3::prelude::*;

#[cfg(feature = "bench")]
mod bench;
mod busy;
mod config;
mod controller;
mod convert;
mod core;
mod error;
mod fastcall;
mod fit;
mod interrupt;
mod persist;
mod results;
mod sim;
mod step;

pub use error::OmrError;

/// The native module `omr._omr`; `omr` re-exports everything public.
#[pymodule]
fn _omr(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add("OmrError", py.get_type::<OmrError>())?;
    m.add("BusyError", py.get_type::<busy::BusyError>())?;
    m.add("NEURONS", core::NEURONS.to_vec())?;
    m.add_class::<controller::Controller>()?;
    // The hot methods, with the fastcall convention pyo3 does not use for abi3-py39.
    fastcall::install::<step::Step>(&py.get_type::<controller::Controller>(), "step", step::STEP_DOC)?;
    m.add_class::<config::PdAssist>()?;
    m.add_class::<config::Dormancy>()?;
    m.add_class::<fit::Network>()?;
    m.add_class::<sim::robot::Robot>()?;
    m.add_class::<sim::simulator::Simulator>()?;
    fastcall::install::<sim::simulator::SimStep>(
        &py.get_type::<sim::simulator::Simulator>(),
        "step",
        sim::simulator::SIM_STEP_DOC,
    )?;
    m.add_class::<sim::scenario::Scenario>()?;
    m.add_class::<sim::run::Run>()?;
    m.add_class::<sim::env::EnvCore>()?;
    m.add_function(wrap_pyfunction!(fit::fit, m)?)?;
    m.add_function(wrap_pyfunction!(config::_rebuild, m)?)?;
    m.add_function(wrap_pyfunction!(sim::run::simulate, m)?)?;
    m.add_function(wrap_pyfunction!(sim::many::simulate_many, m)?)?;
    m.add_function(wrap_pyfunction!(sim::scenario::scenarios, m)?)?;
    #[cfg(feature = "bench")]
    bench::register(m)?;
    Ok(())
}
