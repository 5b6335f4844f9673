//! Benchmark helpers, not API, compiled only with the `bench` cargo feature (the shipped
//! wheel has none of them): `Controller._noop`, `_noop_sig`, `_step_pyo3` (pyo3-generated
//! methods), `_noop_fast`, `_read_fast`, `_read_dt_fast`, `_timed_step` (fastcall methods),
//! and the functions `_bench_step`, `_bench_step_each`, `_bench_timer`, `_bench_run`.
//! `benchmarks/step_overhead.py` uses them; build with
//! `maturin develop --release --features bench`.

use numpy::PyArray1;
use omr_sim::{RunOptions, Scenario as SimScenario};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyModule, PyTuple, PyType};

use crate::controller::Controller;
use crate::convert::{positive, value_error};
use crate::fastcall::{self, FastMethod, Signature};
use crate::fit::MAX_ITERATIONS;
use crate::sim::common::scenario_error;
use crate::step::{STEP_SIGNATURE, step_args, step_input, step_params};

/// The count `n` of the Rust-loop helpers, named in a wrong type's error (like the
/// extractors of `src/convert/arg.rs`).
fn n_arg(o: &Bound<'_, PyAny>) -> PyResult<usize> {
    <usize as crate::convert::arg::Arg>::read(o, "n")
}

/// The wrench as `out` (filled) or a new (3,) array.
#[inline]
fn give<'py>(py: Python<'py>, out: Option<crate::convert::Out3<'py>>, tau: &[f64; 3]) -> Bound<'py, PyAny> {
    match out {
        Some(out) => out.write(tau),
        None => PyArray1::from_slice(py, tau).into_any(),
    }
}

/// Benchmark helpers, not API: `step` through the fastcall path cut short after stage
/// `STAGE`; each stage adds to the one before: 0 `_noop_fast` (arguments bound, controller
/// borrowed, returns `None`), 1 `_read_fast` (+ the five vectors read and checked), 2
/// `_read_dt_fast` (+ `dt` and `out` checked, zeros written to `out` and `out` returned as
/// `step` returns it); `step` itself adds the control step. The differences decompose the
/// cost of a call (benchmarks/step_overhead.py).
pub(crate) struct Partial<const STAGE: u8>;

impl<const STAGE: u8> FastMethod for Partial<STAGE> {
    fn signature() -> &'static Signature {
        &STEP_SIGNATURE
    }
    fn call<'py>(slf: &Bound<'py, PyAny>, a: &fastcall::Args<'_, 'py>) -> PyResult<Bound<'py, PyAny>> {
        let (vectors, dt, out) = step_params(a)?;
        let _c = crate::busy::write(slf.cast::<Controller>()?)?;
        let py = slf.py();
        Ok(match STAGE {
            0 => py.None().into_bound(py),
            1 => {
                std::hint::black_box(&step_input(vectors)?);
                py.None().into_bound(py)
            }
            _ => {
                let (input, dt, out) = step_args(vectors, dt, out)?;
                std::hint::black_box((&input, dt));
                give(py, out, &[0.0; 3])
            }
        })
    }
}

/// The benchmark-only fastcall methods of `Controller` (name, implementation), installed
/// with `step`'s text signature.
pub(crate) fn install_bench_methods(class: &Bound<'_, PyType>) -> PyResult<()> {
    type Install = fn(&Bound<'_, PyType>, &'static str, &str) -> PyResult<()>;
    let methods: [(&'static str, Install); 4] = [
        ("_noop_fast", fastcall::install::<Partial<0>>),
        ("_read_fast", fastcall::install::<Partial<1>>),
        ("_read_dt_fast", fastcall::install::<Partial<2>>),
        ("_timed_step", fastcall::install::<TimedStep>),
    ];
    for (name, install) in methods {
        install(
            class,
            name,
            &format!("{name}($self, q, v, q_d, dq_d, ddq_d, dt, out=None)\n--\n\nBenchmark helper, not API."),
        )?;
    }
    Ok(())
}

/// Benchmark helper, not API (`Controller._timed_step`): `step` through the fastcall path
/// with the core's step alone timed (`Instant` around it), the nanoseconds added to a
/// counter `_bench_timer()` returns; compared with `_bench_step_each` (the same timing in
/// a Rust loop) it shows whether the step itself runs slower between Python bytecodes.
pub(crate) struct TimedStep;

static TIMED_NS: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);

impl FastMethod for TimedStep {
    fn signature() -> &'static Signature {
        &STEP_SIGNATURE
    }
    fn call<'py>(slf: &Bound<'py, PyAny>, a: &fastcall::Args<'_, 'py>) -> PyResult<Bound<'py, PyAny>> {
        let (vectors, dt, out) = step_params(a)?;
        let (input, dt, out) = step_args(vectors, dt, out)?;
        let mut c = crate::busy::write(slf.cast::<Controller>()?)?;
        let start = std::time::Instant::now();
        let tau = c.checked_step(&input, dt)?;
        TIMED_NS.fetch_add(start.elapsed().as_nanos() as u64, std::sync::atomic::Ordering::Relaxed);
        Ok(give(slf.py(), out, &tau))
    }
}

/// Benchmark helper, not API: the nanoseconds `Controller._timed_step` has counted since the
/// last call (and resets the counter).
#[pyfunction]
pub(crate) fn _bench_timer() -> u64 {
    TIMED_NS.swap(0, std::sync::atomic::Ordering::Relaxed)
}

/// Benchmark helper, not API: like `_bench_step`, but each step timed alone as
/// `Controller._timed_step` times it; returns the sum in nanoseconds.
#[pyfunction]
pub(crate) fn _bench_step_each(
    ctrl: &Bound<'_, Controller>,
    q: &Bound<'_, PyAny>,
    v: &Bound<'_, PyAny>,
    q_d: &Bound<'_, PyAny>,
    dq_d: &Bound<'_, PyAny>,
    ddq_d: &Bound<'_, PyAny>,
    dt: &Bound<'_, PyAny>,
    #[pyo3(from_py_with = n_arg)] n: usize,
) -> PyResult<u64> {
    let n = bench_count(n)?;
    let (input, dt, _) = step_args([q, v, q_d, dq_d, ddq_d], dt, None)?;
    let mut c = crate::busy::write(ctrl)?;
    let mut total = 0u64;
    for _ in 0..n {
        let start = std::time::Instant::now();
        std::hint::black_box(c.checked_step(std::hint::black_box(&input), dt)?);
        total += start.elapsed().as_nanos() as u64;
    }
    Ok(total)
}

/// The step count of the benchmark helpers, which hold the GIL (Ctrl-C waits for them):
/// at most [`MAX_ITERATIONS`] (about a second of steps), else `ValueError` naming `n`.
fn bench_count(n: usize) -> PyResult<usize> {
    if n > MAX_ITERATIONS {
        return Err(value_error("n", format!("{n} is above the limit of {MAX_ITERATIONS}")));
    }
    Ok(n)
}

/// The pyo3-generated benchmark methods of `Controller` (a second `#[pymethods]` block:
/// the `bench` feature turns on pyo3's `multiple-pymethods`).
#[pymethods]
impl Controller {
    /// Benchmark helper, not API: a method that takes whatever it is given and does nothing,
    /// called like `step` (six arguments, `out=`): the floor of a pyo3-generated call with
    /// this build (abi3-py39: the arguments arrive as a tuple and a dict) and the `&mut self`
    /// borrow.
    #[pyo3(signature = (*_args, **_kwargs))]
    fn _noop(slf: &Bound<'_, Self>, _args: &Bound<'_, PyTuple>, _kwargs: Option<&Bound<'_, PyDict>>) -> PyResult<()> {
        crate::busy::write(slf).map(drop)
    }

    /// Benchmark helper, not API: `step`'s signature generated by pyo3 (a tuple per call),
    /// doing nothing: the floor of the pyo3-generated method, beside `_noop_fast` (the
    /// fastcall one, [`Partial`]) in benchmarks/step_overhead.py.
    #[pyo3(signature = (q, v, q_d, dq_d, ddq_d, dt, out=None))]
    fn _noop_sig(
        slf: &Bound<'_, Self>,
        q: &Bound<'_, PyAny>,
        v: &Bound<'_, PyAny>,
        q_d: &Bound<'_, PyAny>,
        dq_d: &Bound<'_, PyAny>,
        ddq_d: &Bound<'_, PyAny>,
        dt: &Bound<'_, PyAny>,
        out: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<()> {
        let _ = (q, v, q_d, dq_d, ddq_d, dt, out);
        crate::busy::write(slf).map(drop)
    }

    /// Benchmark helper, not API: the whole `step` through a pyo3-generated method (what
    /// `step` was before the fastcall path), for an interleaved before/after comparison.
    #[pyo3(signature = (q, v, q_d, dq_d, ddq_d, dt, out=None))]
    fn _step_pyo3<'py>(
        slf: &Bound<'py, Self>,
        q: &Bound<'py, PyAny>,
        v: &Bound<'py, PyAny>,
        q_d: &Bound<'py, PyAny>,
        dq_d: &Bound<'py, PyAny>,
        ddq_d: &Bound<'py, PyAny>,
        dt: &Bound<'py, PyAny>,
        out: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyAny>> {
        Self::step(slf, [q, v, q_d, dq_d, ddq_d], dt, out)
    }
}

/// Benchmark helper, not API: `n` steps of `ctrl`'s Rust controller on one input with no
/// Python in the loop (the same trait call `Controller.step` makes); returns the seconds.
#[pyfunction]
pub(crate) fn _bench_step(
    ctrl: &Bound<'_, Controller>,
    q: &Bound<'_, PyAny>,
    v: &Bound<'_, PyAny>,
    q_d: &Bound<'_, PyAny>,
    dq_d: &Bound<'_, PyAny>,
    ddq_d: &Bound<'_, PyAny>,
    #[pyo3(from_py_with = crate::convert::arg::dt)] dt: f64,
    #[pyo3(from_py_with = n_arg)] n: usize,
) -> PyResult<f64> {
    let n = bench_count(n)?;
    let input = step_input([q, v, q_d, dq_d, ddq_d])?;
    positive(dt, "dt")?;
    let mut c = crate::busy::write(ctrl)?;
    let start = std::time::Instant::now();
    for _ in 0..n {
        std::hint::black_box(c.core.step(std::hint::black_box(&input), dt));
    }
    Ok(start.elapsed().as_secs_f64())
}

/// Benchmark helper, not API: seconds of `simulate(name, controller, seed)`'s Rust part
/// alone (the built-in scenario parsed, the controller built, omr-sim's run), without the
/// GIL and without making the `Run`'s Python objects.
#[pyfunction]
pub(crate) fn _bench_run(
    py: Python<'_>,
    #[pyo3(from_py_with = crate::convert::arg::name)] name: String,
    #[pyo3(from_py_with = crate::convert::arg::name)] controller: String,
    #[pyo3(from_py_with = crate::convert::arg::seed)] seed: u64,
) -> PyResult<f64> {
    py.detach(|| {
        let start = std::time::Instant::now();
        let sc = SimScenario::builtin(&name).map_err(|e| scenario_error("name", e))?;
        let opts = RunOptions { seed: Some(seed), ..RunOptions::default() };
        let run = omr_sim::run(&sc, &controller, &opts).map_err(|e| scenario_error("scenario", e))?;
        std::hint::black_box(run);
        Ok(start.elapsed().as_secs_f64())
    })
}

/// Adds the benchmark helpers to the native module (the pyo3-generated methods come with
/// the class, through their `#[pymethods]` block above).
pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    install_bench_methods(&m.py().get_type::<Controller>())?;
    m.add_function(wrap_pyfunction!(_bench_step, m)?)?;
    m.add_function(wrap_pyfunction!(_bench_step_each, m)?)?;
    m.add_function(wrap_pyfunction!(_bench_timer, m)?)?;
    m.add_function(wrap_pyfunction!(_bench_run, m)?)?;
    Ok(())
}
