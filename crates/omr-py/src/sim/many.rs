//! `omr.simulate_many`: a list of runs (scenario, controller, seed, overrides), every job
//! checked with the GIL held before any runs, then all of them run on a rayon pool without
//! the GIL, each exactly as `omr.simulate` runs it (the same [`omr_sim::Simulation`] steps,
//! so a job's `Run` is bit-identical to `simulate`'s of the same job).
//!
//! Ctrl-C: the worker threads cannot see signals (Python handles them on its main thread
//! only), so the calling thread waits for the pool and polls the signal handlers every
//! [`crate::interrupt::PERIOD`] meanwhile, as `simulate`'s loop does; a pending
//! `KeyboardInterrupt` sets a flag that every running job checks every 64 physics steps
//! (and that jobs not yet started see at once), and is raised once the pool has stopped.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{self, RecvTimeoutError};

use omr_sim::controllers::Controller as SimController;
use omr_sim::overrides::Override;
use omr_sim::{RunOptions, Scenario as SimScenario, ScenarioError, SimError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList, PyString, PyTuple};
use rayon::prelude::*;

use crate::controller::Controller;
use crate::convert::arg::Arg;
use crate::convert::data::to_toml;
use crate::convert::{positive, type_error, type_name, value_error};
use crate::core::AnyController;
use crate::error::OmrError;
use crate::sim::common::scenario_error;
use crate::sim::run::{Adapter, Run, STEPS_PER_CHECK};
use crate::sim::scenario::{Scenario, parse_scenario};

/// The fields of a job, in the order of a tuple job.
const FIELDS: [&str; 4] = ["scenario", "controller", "seed", "overrides"];

/// Stack of a worker thread: as much as the main thread's usual 8 MiB (the runs take far
/// less; rayon's default is 2 MiB).
const WORKER_STACK: usize = 8 << 20;

/// A job's controller, as the user gave it.
enum Ctl<'py> {
    Named(String),
    Object(Bound<'py, Controller>),
}

/// One job, checked.
struct Job<'py> {
    scenario: SimScenario,
    controller: Ctl<'py>,
    seed: Option<u64>,
}

/// A job's controller, ready to run without the GIL.
enum Work<'a> {
    Named(Box<dyn SimController>),
    Object(&'a mut dyn AnyController),
}

/// Why a job did not finish.
enum Failure {
    Run(ScenarioError),
    Cancelled,
}

/// The fields of job `i` (a tuple or list of 1 to 4 entries, or a dict with those keys).
fn fields<'py>(job: &Bound<'py, PyAny>, i: usize) -> PyResult<[Option<Bound<'py, PyAny>>; 4]> {
    let mut out: [Option<Bound<'py, PyAny>>; 4] = [None, None, None, None];
    if let Ok(d) = job.cast::<PyDict>() {
        for (k, v) in d.iter() {
            let key = k.cast::<PyString>().map_err(|_| {
                type_error(&format!("jobs[{i}]"), format!("a dict job's keys are str, got {}", type_name(&k)))
            })?;
            let key = key.to_cow()?;
            let Some(slot) = FIELDS.iter().position(|f| *f == key) else {
                return Err(value_error(
                    &format!("jobs[{i}].{key}"),
                    format!("unknown field (a job has {})", FIELDS.join(", ")),
                ));
            };
            if let Some(s) = out.get_mut(slot) {
                *s = Some(v);
            }
        }
    } else if job.cast::<PyTuple>().is_ok() || job.cast::<PyList>().is_ok() {
        let n = job.len()?;
        if !(1..=FIELDS.len()).contains(&n) {
            return Err(value_error(
                &format!("jobs[{i}]"),
                format!("expected 1 to 4 entries (scenario, controller, seed, overrides), got {n}"),
            ));
        }
        for (slot, v) in out.iter_mut().zip(job.try_iter()?) {
            *slot = Some(v?);
        }
    } else {
        return Err(type_error(
            &format!("jobs[{i}]"),
            format!("expected a tuple (scenario, controller, seed, overrides) or a dict, got {}", type_name(job)),
        ));
    }
    // `None` means "the default" for every field but the scenario.
    for slot in out.iter_mut().skip(1) {
        if slot.as_ref().is_some_and(|v| v.is_none()) {
            *slot = None;
        }
    }
    Ok(out)
}

/// The overrides of job `i`: a dict `{"controller.kd": [300, 300, 150]}` or a sequence of
/// `"key=value"` strings (the command line's `--set`).
fn overrides(o: &Bound<'_, PyAny>, arg: &str) -> PyResult<Vec<Override>> {
    if let Ok(d) = o.cast::<PyDict>() {
        let mut out = Vec::with_capacity(d.len());
        for (k, v) in d.iter() {
            let key = k
                .cast::<PyString>()
                .map_err(|_| type_error(arg, format!("keys must be str, got {}", type_name(&k))))?
                .to_cow()?
                .into_owned();
            // The key by the command line's rule (dotted names).
            let name = format!("{arg}[{key:?}]");
            if key.contains('=') {
                return Err(value_error(&name, "a key is dotted names, without `=` (the value is the dict's)"));
            }
            Override::parse(&format!("{key}=0")).map_err(|e| value_error(&name, e))?;
            let value = to_toml(&v, &name)?;
            out.push(Override { key, value });
        }
        return Ok(out);
    }
    if o.is_instance_of::<PyString>() {
        return Err(type_error(arg, "expected a dict or a list of \"key=value\" strings, got a single str"));
    }
    let items = o.try_iter().map_err(|_| {
        type_error(arg, format!("expected a dict or a list of \"key=value\" strings, got {}", type_name(o)))
    })?;
    items
        .enumerate()
        .map(|(k, item)| {
            let name = format!("{arg}[{k}]");
            let text = String::read(&item?, &name)?;
            Override::parse(&text).map_err(|e| value_error(&name, e))
        })
        .collect()
}

/// The TOML text a scenario argument stands for (what the overrides apply to).
fn scenario_text(obj: &Bound<'_, PyAny>, parsed: &SimScenario) -> PyResult<String> {
    if let Ok(s) = obj.cast::<PyString>() {
        let s = s.to_cow()?;
        if let Some(text) = omr_sim::scenario::builtin_source(&s) {
            return Ok(text.to_owned());
        }
        return Ok(s.into_owned());
    }
    if obj.cast::<Scenario>().is_err() && obj.cast::<PyDict>().is_ok() {
        let v = to_toml(obj, "")?;
        return toml::to_string(&v).map_err(|e| OmrError::new_err(e.to_string()));
    }
    parsed.to_toml().map_err(|e| OmrError::new_err(e.to_string()))
}

/// Job `i`, checked: its scenario parsed (overrides applied), its seed read, its
/// controller a known name or an `omr.Controller`.
fn parse_job<'py>(job: &Bound<'py, PyAny>, i: usize) -> PyResult<Job<'py>> {
    let [scenario, controller, seed, sets] = fields(job, i)?;
    let Some(scenario) = scenario else {
        return Err(value_error(&format!("jobs[{i}].scenario"), "missing (required)"));
    };
    let arg = format!("jobs[{i}].scenario");
    let mut sc = parse_scenario(&scenario, &arg).map_err(|e| prefixed(job.py(), e, &arg))?;
    if let Some(sets) = sets {
        let sets = overrides(&sets, &format!("jobs[{i}].overrides"))?;
        if !sets.is_empty() {
            let text = scenario_text(&scenario, &sc)?;
            sc = SimScenario::from_toml_with(&text, &sets)
                .map_err(|e| value_error(&format!("jobs[{i}].overrides"), e))?;
        }
    }
    let seed = seed.map(|s| u64::read(&s, &format!("jobs[{i}].seed"))).transpose()?;
    let controller = match controller {
        None => Ctl::Named("rbf".to_owned()),
        Some(c) => {
            if let Ok(name) = c.cast::<PyString>() {
                Ctl::Named(name.to_cow()?.into_owned())
            } else if let Ok(ctrl) = c.cast::<Controller>() {
                Ctl::Object(ctrl.clone())
            } else {
                return Err(type_error(
                    &format!("jobs[{i}].controller"),
                    format!("expected a controller name or an omr.Controller, got {}", type_name(&c)),
                ));
            }
        }
    };
    Ok(Job { scenario: sc, controller, seed })
}

/// An error about a field inside job `i`'s scenario (a dict's `duration: ...`) named from
/// the job (`jobs[i].scenario.duration: ...`); one naming the scenario already is kept.
fn prefixed(py: Python<'_>, e: PyErr, arg: &str) -> PyErr {
    let msg = e.value(py).to_string();
    if msg.starts_with(arg) {
        return e;
    }
    let msg = format!("{arg}.{msg}");
    if e.is_instance_of::<pyo3::exceptions::PyTypeError>(py) {
        pyo3::exceptions::PyTypeError::new_err(msg)
    } else if e.is_instance_of::<pyo3::exceptions::PyValueError>(py) {
        pyo3::exceptions::PyValueError::new_err(msg)
    } else {
        e
    }
}

/// A job that failed while running, as `simulate` would raise it, naming the job.
fn run_error(i: usize, e: ScenarioError) -> PyErr {
    match e {
        ScenarioError::Sim(SimError::Diverged { .. }) => OmrError::new_err(format!("jobs[{i}]: {e}")),
        e => scenario_error(&format!("jobs[{i}].scenario"), e),
    }
}

/// One job, run as `simulate` runs it ([`crate::sim::run`]'s loop), stopping early when
/// `cancel` is set.
fn run_one(sc: &SimScenario, work: Work<'_>, opts: &RunOptions, cancel: &AtomicBool) -> Result<omr_sim::Run, Failure> {
    if cancel.load(Ordering::Relaxed) {
        return Err(Failure::Cancelled);
    }
    let mut named;
    let mut adapter;
    let ctrl: &mut dyn SimController = match work {
        Work::Named(c) => {
            named = c;
            named.as_mut()
        }
        Work::Object(core) => {
            adapter = Adapter { core };
            &mut adapter
        }
    };
    let mut sim = omr_sim::Simulation::new(sc, ctrl, opts).map_err(Failure::Run)?;
    while !sim.done() {
        for _ in 0..STEPS_PER_CHECK {
            sim.step().map_err(Failure::Run)?;
        }
        if cancel.load(Ordering::Relaxed) {
            return Err(Failure::Cancelled);
        }
    }
    sim.finish().map_err(Failure::Run)
}

/// Runs many scenarios in parallel in Rust (a rayon pool, without the GIL) and returns
/// their `Run`s in the order of `jobs`.
///
/// Each job is `(scenario, controller, seed, overrides)` (a tuple or list of the first 1
/// to 4 of them) or a dict with those keys; only `scenario` is required. `scenario`:
/// anything `simulate` takes (a built-in name, TOML text, a dict, an `omr.Scenario`).
/// `controller`: a built-in name (default "rbf") or an `omr.Controller`, which is reset
/// and adapts in place as in `simulate` (one `Controller` object in two jobs is refused:
/// pass a copy). `seed`: default the scenario's. `overrides`: a dict `{"controller.kd":
/// [300, 300, 150]}` or a list of `"key=value"` strings, applied to the scenario as
/// `omr-sim run --set` applies them. `duration` and `sample_rate` apply to every job as in
/// `simulate`. `workers`: threads (default: all cores; 1 runs the jobs one after another).
///
/// Job `i`'s `Run` is bit-identical to `simulate` of the same job. Every job is checked
/// before any runs: a bad one raises `TypeError` / `ValueError` naming it
/// (`jobs[3].seed: ...`, `jobs[0].overrides[1]: ...`) and nothing runs. A job that fails
/// while running (the plant refuses a step, the run diverges) does not stop the others:
/// once all have finished, the error of the first failed job is raised (`OmrError` or
/// `ValueError` as `simulate` would raise it, its message starting `jobs[i]`, and naming
/// the other failed jobs), and no `Run` is returned. Ctrl-C (on the main thread) stops
/// every job within about 10 ms of work and raises `KeyboardInterrupt`.
#[pyfunction]
#[pyo3(signature = (jobs, workers=None, *, duration=None, sample_rate=100.0))]
pub(crate) fn simulate_many(
    py: Python<'_>,
    jobs: &Bound<'_, PyAny>,
    workers: Option<&Bound<'_, PyAny>>,
    #[pyo3(from_py_with = crate::convert::arg::duration)] duration: Option<f64>,
    #[pyo3(from_py_with = crate::convert::arg::sample_rate)] sample_rate: f64,
) -> PyResult<Vec<Run>> {
    if let Some(d) = duration {
        positive(d, "duration")?;
    }
    if !(sample_rate.is_finite() && sample_rate >= 0.0) {
        return Err(value_error("sample_rate", format!("must be finite and >= 0, got {sample_rate}")));
    }
    let workers = match workers {
        Some(w) if !w.is_none() => {
            let n = usize::read(w, "workers")?;
            if n == 0 {
                return Err(value_error("workers", "must be >= 1 (None: all cores)"));
            }
            Some(n)
        }
        _ => None,
    };
    if jobs.is_instance_of::<PyString>() || jobs.cast::<PyDict>().is_ok() {
        return Err(type_error("jobs", format!("expected a list of jobs, got {}", type_name(jobs))));
    }
    let items =
        jobs.try_iter().map_err(|_| type_error("jobs", format!("expected a list of jobs, got {}", type_name(jobs))))?;
    let mut parsed = Vec::new();
    for (i, job) in items.enumerate() {
        parsed.push(parse_job(&job?, i)?);
    }
    // Built-in controllers made now (an unknown name is refused before anything runs);
    // every `omr.Controller` borrowed for the whole call, each in one job only.
    let mut named = Vec::with_capacity(parsed.len());
    let mut objects: Vec<(usize, Bound<'_, Controller>)> = Vec::new();
    for (i, job) in parsed.iter().enumerate() {
        match &job.controller {
            Ctl::Named(name) => {
                let c = omr_sim::build_controller(&job.scenario, name).map_err(|e| match e {
                    ScenarioError::UnknownController(_) => value_error(&format!("jobs[{i}].controller"), e),
                    e => scenario_error(&format!("jobs[{i}].scenario"), e),
                })?;
                named.push(Some(c));
            }
            Ctl::Object(c) => {
                if let Some((j, _)) = objects.iter().find(|(_, o)| o.is(c)) {
                    return Err(value_error(
                        &format!("jobs[{i}].controller"),
                        format!("the same omr.Controller as jobs[{j}] (it adapts in place): pass a copy (copy.copy)"),
                    ));
                }
                objects.push((i, c.clone()));
                named.push(None);
            }
        }
    }
    let mut guards = Vec::with_capacity(objects.len());
    for (_, c) in &objects {
        guards.push(crate::busy::write(c)?);
    }
    let mut cores = guards.iter_mut().map(|g| g.core.as_mut());
    let mut work = Vec::with_capacity(parsed.len());
    for (job, c) in parsed.iter().zip(named) {
        let w = match c {
            Some(c) => Work::Named(c),
            None => Work::Object(cores.next().ok_or_else(|| OmrError::new_err("controller missing"))?),
        };
        work.push((&job.scenario, RunOptions { seed: job.seed, sample_rate, duration }, w));
    }
    // All cores by default, never more threads than jobs.
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let threads = workers.unwrap_or(cores).min(work.len()).max(1);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .stack_size(WORKER_STACK)
        .thread_name(|i| format!("omr-simulate-many-{i}"))
        .build()
        .map_err(|e| OmrError::new_err(format!("cannot start the worker threads: {e}")))?;
    let cancel = AtomicBool::new(false);
    let (outcomes, interrupt) = py.detach(|| {
        let (cancel, pool) = (&cancel, &pool);
        std::thread::scope(|s| {
            let (tx, rx) = mpsc::channel::<()>();
            let handle = s.spawn(move || {
                let out: Vec<Result<omr_sim::Run, Failure>> = pool.install(|| {
                    work.into_par_iter().with_max_len(1).map(|(sc, opts, w)| run_one(sc, w, &opts, cancel)).collect()
                });
                let _ = tx.send(());
                out
            });
            let mut interrupt = None;
            loop {
                match rx.recv_timeout(crate::interrupt::PERIOD) {
                    Ok(()) | Err(RecvTimeoutError::Disconnected) => break,
                    Err(RecvTimeoutError::Timeout) => {}
                }
                if interrupt.is_none()
                    && let Err(e) = Python::attach(|py| py.check_signals())
                {
                    interrupt = Some(e);
                    cancel.store(true, Ordering::Relaxed);
                }
            }
            (handle.join(), interrupt)
        })
    });
    drop(guards);
    if let Some(e) = interrupt {
        return Err(e);
    }
    let outcomes = outcomes.map_err(|_| OmrError::new_err("a worker thread of simulate_many failed"))?;
    let failed: Vec<usize> =
        outcomes.iter().enumerate().filter(|(_, r)| matches!(r, Err(Failure::Run(_)))).map(|(i, _)| i).collect();
    let mut runs = Vec::with_capacity(outcomes.len());
    for (i, r) in outcomes.into_iter().enumerate() {
        match r {
            Ok(run) => runs.push(Run::from_run(py, run)?),
            Err(Failure::Run(e)) => {
                let err = run_error(i, e);
                let others: Vec<String> = failed.iter().skip(1).map(|j| format!("jobs[{j}]")).collect();
                if others.is_empty() {
                    return Err(err);
                }
                let msg = format!("{} (also failed: {})", err.value(py), others.join(", "));
                return Err(if err.is_instance_of::<pyo3::exceptions::PyValueError>(py) {
                    pyo3::exceptions::PyValueError::new_err(msg)
                } else {
                    OmrError::new_err(msg)
                });
            }
            Err(Failure::Cancelled) => return Err(OmrError::new_err(format!("jobs[{i}]: cancelled"))),
        }
    }
    Ok(runs)
}
