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

use pyo3::prelude::*;

mod blob;
mod busy;
mod controller;
mod convert;
mod core;
mod fastcall;
mod interrupt;
mod sim;

pyo3::create_exception!(
    omr,
    OmrError,
    pyo3::exceptions::PyException,
    "Base class of omr's errors other than ValueError and TypeError (a simulation that diverged, a fit that failed)."
);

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
    let ctrl = py.get_type::<controller::Controller>();
    fastcall::install::<controller::Step>(&ctrl, "step", controller::STEP_DOC)?;
    controller::install_bench_methods(&ctrl)?;
    m.add_class::<controller::PdAssist>()?;
    m.add_class::<controller::Dormancy>()?;
    m.add_class::<controller::Network>()?;
    m.add_class::<sim::Robot>()?;
    m.add_class::<sim::Simulator>()?;
    fastcall::install::<sim::SimStep>(&py.get_type::<sim::Simulator>(), "step", sim::SIM_STEP_DOC)?;
    m.add_class::<sim::Scenario>()?;
    m.add_class::<sim::Run>()?;
    m.add_function(wrap_pyfunction!(controller::fit, m)?)?;
    m.add_function(wrap_pyfunction!(controller::_rebuild, m)?)?;
    m.add_function(wrap_pyfunction!(controller::_bench_step, m)?)?;
    m.add_function(wrap_pyfunction!(controller::_bench_step_each, m)?)?;
    m.add_function(wrap_pyfunction!(controller::_bench_timer, m)?)?;
    m.add_function(wrap_pyfunction!(sim::simulate, m)?)?;
    m.add_function(wrap_pyfunction!(sim::_bench_run, m)?)?;
    m.add_function(wrap_pyfunction!(sim::scenarios, m)?)?;
    Ok(())
}
