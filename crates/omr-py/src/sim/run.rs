//! `omr.simulate` (omr-sim's runner, the whole run in Rust without the GIL, interruptible,
//! optionally logged) and its result `omr.Run`.

use numpy::PyArray1;
use omr_sim::controllers::{Command, Controller as SimController};
use omr_sim::{LogOptions, McapLogger, Measurement, ReferenceSample, RunError, RunOptions, Scenario as SimScenario};
use pyo3::exceptions::PyOSError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyString};
use std::path::{Path, PathBuf};

use crate::controller::Controller;
use crate::convert::data::from_toml;
use crate::convert::{positive, value_error};
use crate::core::AnyController;
use crate::error::OmrError;
use crate::interrupt::Stoppable;
use crate::sim::common::{scenario_error, toml_of};
use crate::sim::scenario::parse_scenario;

/// One finished run: time series sampled at `sample_rate` (numpy arrays, first sample at
/// t = 0) and the metrics dict (omr-sim's `Metrics`).
#[pyclass(module = "omr._omr", frozen)]
#[derive(Debug)]
pub(crate) struct Run {
    /// Sample times, (N,) s.
    #[pyo3(get)]
    t: Py<PyAny>,
    /// True pose, (N, 3), world frame.
    #[pyo3(get)]
    q: Py<PyAny>,
    /// Reference pose, (N, 3).
    #[pyo3(get)]
    q_d: Py<PyAny>,
    /// Commanded wrench, (N, 3), body frame.
    #[pyo3(get)]
    tau: Py<PyAny>,
    /// ||W||_F after each sampled control step, (N,).
    #[pyo3(get)]
    w_norm: Py<PyAny>,
    /// ||s|| of the true state, (N,).
    #[pyo3(get)]
    s_norm: Py<PyAny>,
    /// The injected disturbance wrench, (N, 3).
    #[pyo3(get)]
    disturbance: Py<PyAny>,
    /// Metrics over every physics step (dict).
    #[pyo3(get)]
    metrics: Py<PyAny>,
    /// Scenario name.
    #[pyo3(get)]
    scenario: String,
    /// Controller name.
    #[pyo3(get)]
    controller: String,
    /// Seed of disturbances and noise.
    #[pyo3(get)]
    seed: u64,
    /// Physics step, s.
    #[pyo3(get)]
    dt: f64,
    /// Control period, s.
    #[pyo3(get)]
    control_dt: f64,
    /// Simulated time, s.
    #[pyo3(get)]
    duration: f64,
}

fn rows3<'py>(py: Python<'py>, v: &[[f64; 3]]) -> PyResult<Py<PyAny>> {
    let flat: Vec<f64> = v.iter().flatten().copied().collect();
    use numpy::PyArrayMethods;
    Ok(PyArray1::from_vec(py, flat).reshape([v.len(), 3])?.into_any().unbind())
}

impl Run {
    pub(crate) fn from_run(py: Python<'_>, r: omr_sim::Run) -> PyResult<Self> {
        let s = &r.series;
        Ok(Self {
            t: PyArray1::from_slice(py, &s.t).into_any().unbind(),
            q: rows3(py, &s.q)?,
            q_d: rows3(py, &s.q_d)?,
            tau: rows3(py, &s.tau)?,
            w_norm: PyArray1::from_slice(py, &s.w_norm).into_any().unbind(),
            s_norm: PyArray1::from_slice(py, &s.s_norm).into_any().unbind(),
            disturbance: rows3(py, &s.disturbance)?,
            metrics: from_toml(py, &toml_of(&r.metrics)?)?.unbind(),
            scenario: r.scenario,
            controller: r.controller,
            seed: r.seed,
            dt: r.dt,
            control_dt: r.control_dt,
            duration: r.duration,
        })
    }
}

/// The series of a `Run`: name and number of columns (0: a (N,) array).
const SERIES: [(&str, usize); 7] =
    [("t", 0), ("q", 3), ("q_d", 3), ("tau", 3), ("w_norm", 0), ("s_norm", 0), ("disturbance", 3)];

#[pymethods]
impl Run {
    /// Rebuilds a `Run` from its pickled state (what `__reduce__` gives): the arrays are
    /// checked (float64, (N,) or (N, 3), one N) and copied, so the `Run` owns its data.
    #[staticmethod]
    fn _from_state(state: &Bound<'_, PyDict>) -> PyResult<Self> {
        let py = state.py();
        let item = |k: &str| -> PyResult<Bound<'_, PyAny>> {
            state.get_item(k)?.ok_or_else(|| value_error("state", format!("missing {k:?}")))
        };
        let mut arrays = Vec::with_capacity(SERIES.len());
        let mut n = None;
        for (k, cols) in SERIES {
            let (data, shape) = crate::convert::array(&item(k)?, k)?;
            let rows = shape.first().copied().unwrap_or(0);
            let want: &[usize] = if cols == 0 { &[rows] } else { &[rows, cols] };
            if shape != want || n.is_some_and(|n| n != rows) {
                let expected = if cols == 0 { "(N,)".to_string() } else { format!("(N, {cols})") };
                return Err(value_error(
                    k,
                    format!("expected shape {expected} with the N of `t`, got {}", crate::convert::fmt_shape(&shape)),
                ));
            }
            n = Some(rows);
            let a = PyArray1::from_vec(py, data);
            arrays.push(if cols == 0 {
                a.into_any().unbind()
            } else {
                numpy::PyArrayMethods::reshape(&a, [rows, cols])?.into_any().unbind()
            });
        }
        let metrics = item("metrics")?;
        if metrics.cast::<PyDict>().is_err() {
            return Err(crate::convert::type_error("metrics", "expected a dict"));
        }
        let text = |k: &str| item(k)?.extract::<String>().map_err(|_| crate::convert::type_error(k, "expected a str"));
        let num = |k: &str| item(k)?.extract::<f64>().map_err(|_| crate::convert::type_error(k, "expected a float"));
        let mut a = arrays.into_iter();
        let mut next = || a.next().ok_or_else(|| OmrError::new_err("series missing"));
        Ok(Self {
            t: next()?,
            q: next()?,
            q_d: next()?,
            tau: next()?,
            w_norm: next()?,
            s_norm: next()?,
            disturbance: next()?,
            metrics: metrics.call_method0("copy")?.unbind(),
            scenario: text("scenario")?,
            controller: text("controller")?,
            seed: item("seed")?
                .extract::<u64>()
                .map_err(|_| crate::convert::type_error("seed", "expected a non-negative int"))?,
            dt: num("dt")?,
            control_dt: num("control_dt")?,
            duration: num("duration")?,
        })
    }

    /// Pickles as `Run._from_state({field: value})` (numpy pickles the arrays exactly).
    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<(Bound<'py, PyAny>, (Bound<'py, PyDict>,))> {
        let py = slf.py();
        let r = slf.get();
        let d = PyDict::new(py);
        for (k, v) in [
            ("t", &r.t),
            ("q", &r.q),
            ("q_d", &r.q_d),
            ("tau", &r.tau),
            ("w_norm", &r.w_norm),
            ("s_norm", &r.s_norm),
            ("disturbance", &r.disturbance),
            ("metrics", &r.metrics),
        ] {
            d.set_item(k, v.bind(py))?;
        }
        d.set_item("scenario", &r.scenario)?;
        d.set_item("controller", &r.controller)?;
        d.set_item("seed", r.seed)?;
        d.set_item("dt", r.dt)?;
        d.set_item("control_dt", r.control_dt)?;
        d.set_item("duration", r.duration)?;
        Ok((slf.get_type().getattr("_from_state")?, (d,)))
    }

    fn __repr__(&self) -> String {
        format!(
            "Run(scenario={:?}, controller={:?}, seed={}, duration={})",
            self.scenario, self.controller, self.seed, self.duration
        )
    }
}

/// An `omr.Controller` inside omr-sim's runner.
#[derive(Debug)]
pub(crate) struct Adapter<'a> {
    pub(crate) core: &'a mut dyn AnyController,
}

impl SimController for Adapter<'_> {
    fn name(&self) -> &'static str {
        "python"
    }
    fn reset(&mut self) {
        self.core.reset();
    }
    fn step(&mut self, meas: &Measurement, reference: &ReferenceSample, dt: f64) -> Command {
        self.core.sim_step(meas, reference, dt)
    }
    fn neurons(&self) -> usize {
        self.core.neurons()
    }
}

/// Runs a scenario start to end in Rust, without the GIL, and returns the `Run`.
///
/// `scenario`: a built-in name, TOML text, a dict or an `omr.Scenario`. `controller`: a
/// built-in name ("rbf", "rbf-paper", "pd", "ct") or an `omr.Controller`, which is reset
/// first and adapts during the run (it holds the learned weights afterwards). `seed`:
/// disturbances and sensor noise (default: the scenario's). `log`: a path for an MCAP log.
/// `duration` shortens the run; `sample_rate` (Hz) sets the series' rate. Ctrl-C (on the
/// main thread) stops a run within about 10 ms with `KeyboardInterrupt` (a log is then
/// not written).
#[pyfunction]
#[pyo3(signature = (scenario, controller=None, seed=None, log=None, *, duration=None, sample_rate=100.0))]
pub(crate) fn simulate(
    py: Python<'_>,
    scenario: &Bound<'_, PyAny>,
    controller: Option<&Bound<'_, PyAny>>,
    #[pyo3(from_py_with = crate::convert::arg::opt_seed)] seed: Option<u64>,
    log: Option<&Bound<'_, PyAny>>,
    #[pyo3(from_py_with = crate::convert::arg::duration)] duration: Option<f64>,
    #[pyo3(from_py_with = crate::convert::arg::sample_rate)] sample_rate: f64,
) -> PyResult<Run> {
    let sc = parse_scenario(scenario, "scenario")?;
    if let Some(d) = duration {
        positive(d, "duration")?;
    }
    if !(sample_rate.is_finite() && sample_rate >= 0.0) {
        return Err(value_error("sample_rate", format!("must be finite and >= 0, got {sample_rate}")));
    }
    let log = match log {
        Some(l) if !l.is_none() => Some(log_path(l)?),
        _ => None,
    };
    let opts = RunOptions { seed, sample_rate, duration };
    let run = match controller {
        None => run_named(py, &sc, "rbf", &opts, log.as_deref()),
        Some(c) => {
            if let Ok(name) = c.cast::<PyString>() {
                let name = name.to_cow()?.into_owned();
                run_named(py, &sc, &name, &opts, log.as_deref())
            } else if let Ok(ctrl) = c.cast::<Controller>() {
                let mut guard = crate::busy::write(ctrl)?;
                let core: &mut dyn AnyController = guard.core.as_mut();
                py.detach(|| run_any(&sc, &mut Adapter { core }, &opts, log.as_deref()))
            } else {
                return Err(crate::convert::type_error(
                    "controller",
                    "expected a controller name or an omr.Controller",
                ));
            }
        }
    };
    Run::from_run(py, run?)
}

/// `log=`: a `str` or `os.PathLike` (`TypeError` naming `log` otherwise).
fn log_path(l: &Bound<'_, PyAny>) -> PyResult<PathBuf> {
    l.extract::<PathBuf>().map_err(|_| {
        crate::convert::type_error(
            "log",
            format!(
                "expected a path (str or os.PathLike), got {}",
                l.get_type().name().map(|n| n.to_string()).unwrap_or_default()
            ),
        )
    })
}

/// A built-in controller by name, without the GIL (an unknown name: `ValueError` naming
/// `controller`).
fn run_named(
    py: Python<'_>,
    sc: &SimScenario,
    name: &str,
    opts: &RunOptions,
    log: Option<&Path>,
) -> PyResult<omr_sim::Run> {
    py.detach(|| {
        let mut ctrl = omr_sim::build_controller(sc, name).map_err(|e| scenario_error("scenario", e))?;
        run_any(sc, ctrl.as_mut(), opts, log)
    })
}

/// A run, logged ([`run_logged`]) or not ([`run_interruptible`]).
fn run_any(
    sc: &SimScenario,
    ctrl: &mut dyn SimController,
    opts: &RunOptions,
    log: Option<&Path>,
) -> PyResult<omr_sim::Run> {
    match log {
        Some(_) => run_logged(sc, ctrl, opts, log),
        None => run_interruptible(sc, ctrl, opts),
    }
}

/// Physics steps between two looks at the clock in [`run_interruptible`] (a few µs of
/// work; the signal check itself happens at most every [`crate::interrupt::PERIOD`]).
pub(crate) const STEPS_PER_CHECK: u32 = 64;

/// omr-sim's runner loop (the same [`omr_sim::Simulation`] steps `run_with` takes, so the
/// run is bit-identical), checking for Ctrl-C about every 10 ms of work: a pending
/// `KeyboardInterrupt` (or whatever the signal handler raised) ends the run and is raised.
fn run_interruptible(sc: &SimScenario, ctrl: &mut dyn SimController, opts: &RunOptions) -> PyResult<omr_sim::Run> {
    let mut sim = omr_sim::Simulation::new(sc, ctrl, opts).map_err(|e| scenario_error("scenario", e))?;
    let mut check = crate::interrupt::Interrupt::new();
    while !sim.done() {
        for _ in 0..STEPS_PER_CHECK {
            sim.step().map_err(|e| scenario_error("scenario", e))?;
        }
        check.poll()?;
    }
    sim.finish().map_err(|e| scenario_error("scenario", e))
}

/// The run, with the MCAP log at `log` when given, by omr-sim's output rule
/// ([`omr_sim::output`]): a new name is created; an existing regular file is replaced
/// atomically (the log is written to `.NAME.partial-PID` beside it and renamed onto it
/// only when the run has finished, so a run that fails leaves `log` as it was and no
/// partial file behind); a symbolic link is written through to its target and stays a
/// link; a directory, FIFO, socket or device raises `OSError` naming `log` before anything
/// is opened, as does a directory that is missing or not writable. A process killed
/// outright leaves its `.NAME.partial-PID`, removed by the next successful write of the
/// same log (once that PID has ended).
fn run_logged(
    sc: &SimScenario,
    ctrl: &mut dyn SimController,
    opts: &RunOptions,
    log: Option<&Path>,
) -> PyResult<omr_sim::Run> {
    let Some(path) = log else {
        return omr_sim::run_with(sc, ctrl, opts).map_err(|e| scenario_error("scenario", e));
    };
    let os_error = |e: RunError| match e {
        RunError::Output { path: p, reason, .. } => {
            PyOSError::new_err(format!("log: cannot write `{}`: {reason}", p.display()))
        }
        RunError::Scenario(e) => scenario_error("scenario", e),
        other => OmrError::new_err(other.to_string()),
    };
    let out = omr_sim::output::AtomicFile::create(path, "log").map_err(|e| os_error(e.into()))?;
    // Ctrl-C between steps ends the run like a failed write (the partial log goes).
    let mut interrupted = None;
    let result = out
        .try_clone()
        .map_err(RunError::from)
        .and_then(|file| McapLogger::with_writer(std::io::BufWriter::new(file), path, &LogOptions::default()))
        .and_then(|logger| omr_sim::run_observed_with(sc, ctrl, opts, &mut Stoppable::new(logger, &mut interrupted)))
        .and_then(|run| out.commit().map(|_| run).map_err(RunError::from));
    // On an error `out` has gone (dropped or failed to commit): nothing half-written stays.
    if let Some(e) = interrupted {
        return Err(e);
    }
    result.map_err(os_error)
}
