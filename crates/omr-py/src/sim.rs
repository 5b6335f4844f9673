//! `omr.Robot`, `omr.Simulator`, `omr.Scenario`, `omr.Run`, `omr.simulate` and
//! `omr.scenarios`: omr-sim's plant, scenarios and runner, the whole run in Rust.

use numpy::PyArray1;
use omr_core::nalgebra::Vector3;
use omr_sim::controllers::{Command, Controller as SimController};
use omr_sim::{
    LogOptions, McapLogger, Measurement, Plant, PlantOptions, ReferenceSample, RunError, RunOptions,
    Scenario as SimScenario, ScenarioError, SimError,
};
use pyo3::exceptions::PyOSError;
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict, PyString, PyTuple};
use std::path::{Path, PathBuf};

use crate::OmrError;
use crate::blob;
use crate::controller::Controller;
use crate::convert::{from_toml, positive, to_toml, value_error, vec3};
use crate::core::AnyController;
use crate::fastcall::{FastMethod, Signature};
use pyo3::sync::PyOnceLock;

/// Magic of `Simulator.to_bytes` (version 1 of the envelope; the snapshot has its own).
const SIM_MAGIC: &[u8] = b"OMRSIM1";

fn toml_of<T: serde::Serialize>(x: &T) -> PyResult<toml::Value> {
    toml::Value::try_from(x).map_err(|e| OmrError::new_err(format!("serialization failed: {e}")))
}

/// A simulator error: `ValueError` naming the field for bad values, `OmrError` otherwise.
fn sim_error(e: SimError) -> PyErr {
    match &e {
        SimError::InvalidParameter { field, .. } => value_error(field, &e),
        SimError::NonFinite { what, .. } | SimError::OutOfRange { what, .. } => value_error(what, &e),
        _ => OmrError::new_err(e.to_string()),
    }
}

fn scenario_error(arg: &str, e: ScenarioError) -> PyErr {
    match e {
        ScenarioError::Sim(SimError::Diverged { .. }) => OmrError::new_err(e.to_string()),
        ScenarioError::UnknownController(_) => value_error("controller", e),
        _ => value_error(arg, e),
    }
}

/// A planar omni-directional robot (omr-sim's `Robot`): chassis, wheels, motors, ground.
/// Keyword-only; anything left out is the `walker` preset's value. `wheels`, `wheel`,
/// `motor`, `ground` and `payload` are dicts in the shape of the scenario file's `[robot]`
/// table (e.g. `wheels={"kind": "mecanum", "lx": 0.25, "ly": 0.22}`). A bad value raises
/// `ValueError` naming the field.
#[pyclass(module = "omr._omr", frozen, eq, from_py_object)]
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Robot {
    pub(crate) inner: omr_sim::Robot,
}

#[pymethods]
impl Robot {
    #[new]
    #[pyo3(signature = (*, name=None, mass=None, inertia=None, footprint=None, wheels=None, wheel=None, motor=None, ground=None, payload=None))]
    fn new(
        name: Option<&Bound<'_, PyAny>>,
        mass: Option<&Bound<'_, PyAny>>,
        inertia: Option<&Bound<'_, PyAny>>,
        footprint: Option<&Bound<'_, PyAny>>,
        wheels: Option<&Bound<'_, PyAny>>,
        wheel: Option<&Bound<'_, PyAny>>,
        motor: Option<&Bound<'_, PyAny>>,
        ground: Option<&Bound<'_, PyAny>>,
        payload: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        let mut table = match toml_of(&omr_sim::Robot::walker())? {
            toml::Value::Table(t) => t,
            _ => return Err(OmrError::new_err("robot did not serialize to a table")),
        };
        if name.is_none() {
            table.insert("name".into(), toml::Value::String("custom".into()));
        }
        for (key, v) in [
            ("name", name),
            ("mass", mass),
            ("inertia", inertia),
            ("footprint", footprint),
            ("wheels", wheels),
            ("wheel", wheel),
            ("motor", motor),
            ("ground", ground),
            ("payload", payload),
        ] {
            if let Some(v) = v {
                table.insert(key.into(), to_toml(v, key)?);
            }
        }
        Self::from_table(table)
    }

    /// A preset by name (`omr.Robot.presets()`; "paper" is "walker").
    #[staticmethod]
    fn preset(#[pyo3(from_py_with = crate::convert::arg::name)] name: String) -> PyResult<Self> {
        omr_sim::Robot::preset(&name).map(|inner| Self { inner }).ok_or_else(|| {
            value_error("name", format!("unknown preset {name:?}; choose one of {}", omr_sim::PRESETS.join(", ")))
        })
    }

    /// The preset names.
    #[staticmethod]
    fn presets() -> Vec<&'static str> {
        omr_sim::PRESETS.to_vec()
    }

    /// A robot from a TOML table (the scenario file's `[robot]` shape, as `to_toml` writes).
    #[staticmethod]
    fn from_toml(#[pyo3(from_py_with = crate::convert::arg::text)] text: String) -> PyResult<Self> {
        let table: toml::Table = toml::from_str(&text).map_err(|e| value_error("text", e.message()))?;
        Self::from_table(table)
    }

    /// This robot as TOML text.
    fn to_toml(&self) -> PyResult<String> {
        toml::to_string(&self.inner).map_err(|e| OmrError::new_err(e.to_string()))
    }

    /// Every parameter as nested dicts (the constructor's keywords).
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        from_toml(py, &toml_of(&self.inner)?)
    }

    /// Name, for logs.
    #[getter]
    fn name(&self) -> &str {
        &self.inner.name
    }

    /// Chassis mass, kg.
    #[getter]
    fn mass(&self) -> f64 {
        self.inner.mass
    }

    /// Chassis yaw inertia, kg m^2.
    #[getter]
    fn inertia(&self) -> f64 {
        self.inner.inertia
    }

    /// Half length and half width of the footprint, m.
    #[getter]
    fn footprint(&self) -> (f64, f64) {
        (self.inner.footprint[0], self.inner.footprint[1])
    }

    /// Wheel radius, m.
    #[getter]
    fn wheel_radius(&self) -> f64 {
        self.inner.wheel.radius
    }

    /// Wheel inertia about the axle, kg m^2.
    #[getter]
    fn wheel_inertia(&self) -> f64 {
        self.inner.wheel.inertia
    }

    /// Number of wheels.
    #[getter]
    fn wheel_count(&self) -> usize {
        self.inner.wheel_count()
    }

    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<(Bound<'py, PyAny>, (String,))> {
        let f = slf.get_type().getattr("from_toml")?;
        Ok((f, (slf.get().to_toml()?,)))
    }

    fn __repr__(&self) -> String {
        format!(
            "Robot(name={:?}, mass={:?}, inertia={:?}, wheels={})",
            self.inner.name,
            self.inner.mass,
            self.inner.inertia,
            self.inner.wheel_count()
        )
    }
}

impl Robot {
    fn from_table(table: toml::Table) -> PyResult<Self> {
        let inner: omr_sim::Robot =
            toml::Value::Table(table).try_into().map_err(|e: toml::de::Error| value_error("robot", e.message()))?;
        inner.validate().map_err(sim_error)?;
        Ok(Self { inner })
    }
}

fn arr3<'py>(py: Python<'py>, v: &Vector3<f64>) -> Bound<'py, PyArray1<f64>> {
    PyArray1::from_slice(py, v.as_slice())
}

/// The rapier2d plant stepped from Python: `Simulator(robot, dt=0.001, friction=True,
/// seed=0)`. `friction=False` means ideal wheels (no losses, no traction limit). `step(tau)`
/// applies a body wrench for one `dt` through the wheel allocation.
#[pyclass(module = "omr._omr")]
#[derive(Debug)]
pub(crate) struct Simulator {
    plant: Plant,
}

#[pymethods]
impl Simulator {
    #[new]
    #[pyo3(signature = (robot, dt=0.001, friction=true, seed=0))]
    fn new(
        robot: PyRef<'_, Robot>,
        #[pyo3(from_py_with = crate::convert::arg::dt)] dt: f64,
        #[pyo3(from_py_with = crate::convert::arg::friction)] friction: bool,
        #[pyo3(from_py_with = crate::convert::arg::seed)] seed: u64,
    ) -> PyResult<Self> {
        positive(dt, "dt")?;
        let opts = PlantOptions { dt, friction, seed, ..PlantOptions::default() };
        Ok(Self { plant: Plant::new(robot.inner.clone(), opts).map_err(sim_error)? })
    }

    /// Puts the robot at pose `q` (world) with body velocity `v`, time back to 0, every
    /// random stream re-seeded. Bad values raise `ValueError` and change nothing.
    #[pyo3(signature = (q=None, v=None))]
    fn reset(&mut self, q: Option<&Bound<'_, PyAny>>, v: Option<&Bound<'_, PyAny>>) -> PyResult<()> {
        let q = q.map(|o| vec3(o, "q")).transpose()?.unwrap_or([0.0; 3]);
        let v = v.map(|o| vec3(o, "v")).transpose()?.unwrap_or([0.0; 3]);
        self.plant.reset(&Vector3::from(q), &Vector3::from(v)).map_err(sim_error)
    }

    /// Pose [x, y, phi], world frame (m, m, rad).
    #[getter]
    fn q<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        arr3(py, &self.plant.state().q)
    }

    /// Velocity [vx, vy, w], body frame (m/s, m/s, rad/s).
    #[getter]
    fn v<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        arr3(py, &self.plant.state().v)
    }

    /// Time, s.
    #[getter]
    fn t(&self) -> f64 {
        self.plant.state().t
    }

    /// Physics step, s.
    #[getter]
    fn dt(&self) -> f64 {
        self.plant.dt()
    }

    /// What the sensors deliver now: `(q, v)` (with a scenario's noise, delay and
    /// faults; equal to `(q, v)` for a plain `Simulator`).
    #[getter]
    fn measurement<'py>(&self, py: Python<'py>) -> (Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<f64>>) {
        let m = self.plant.measure();
        (arr3(py, &m.q), arr3(py, &m.v))
    }

    /// Kinetic energy of chassis, payload and wheels, J.
    #[getter]
    fn kinetic_energy(&self) -> f64 {
        self.plant.kinetic_energy()
    }

    /// The whole simulator (robot, options, rapier's world, wheel, sensor and disturbance
    /// state, random streams) as bytes: omr-sim's plant snapshot in a CRC-checked envelope.
    /// `Simulator.from_bytes` gives a simulator that continues bit for bit; pickling and
    /// `copy` use it.
    fn to_bytes<'py>(&self, py: Python<'py>) -> Bound<'py, PyBytes> {
        PyBytes::new(py, &blob::seal(SIM_MAGIC, &self.plant.snapshot()))
    }

    /// Rebuilds a simulator from `to_bytes()`; corrupted or foreign data raises
    /// `ValueError` naming `data`.
    #[staticmethod]
    fn from_bytes(#[pyo3(from_py_with = crate::convert::arg::data)] data: Vec<u8>) -> PyResult<Self> {
        let body = blob::unseal(SIM_MAGIC, &data, "omr simulator").map_err(|e| value_error("data", e))?;
        Ok(Self { plant: Plant::from_snapshot(body).map_err(|e| value_error("data", e))? })
    }

    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<(Bound<'py, PyAny>, (Bound<'py, PyBytes>,))> {
        let f = slf.get_type().getattr("from_bytes")?;
        Ok((f, (slf.borrow().to_bytes(slf.py()),)))
    }

    fn __repr__(&self) -> String {
        format!("Simulator(robot={:?}, dt={}, t={})", self.plant.robot().name, self.plant.dt(), self.plant.state().t)
    }
}

/// A scenario (omr-sim's TOML format): a built-in name (`omr.scenarios()`), TOML text, or
/// a dict of the same shape. Bad input raises `ValueError` naming the field (and the line
/// and column for TOML text).
#[pyclass(module = "omr._omr", frozen)]
#[derive(Clone, Debug)]
pub(crate) struct Scenario {
    pub(crate) inner: SimScenario,
}

pub(crate) fn parse_scenario(obj: &Bound<'_, PyAny>, arg: &str) -> PyResult<SimScenario> {
    if let Ok(s) = obj.cast::<Scenario>() {
        return Ok(s.get().inner.clone());
    }
    if let Ok(s) = obj.cast::<PyString>() {
        let s = s.to_cow()?;
        let s: &str = &s;
        if omr_sim::BUILTIN.contains(&s) {
            return SimScenario::builtin(s).map_err(|e| scenario_error(arg, e));
        }
        if !s.contains('=') {
            return Err(value_error(
                arg,
                format!("unknown scenario {s:?} (built-in: {})", omr_sim::BUILTIN.join(", ")),
            ));
        }
        return SimScenario::from_toml(s).map_err(|e| scenario_error(arg, e));
    }
    if obj.cast::<PyDict>().is_ok() {
        let v = to_toml(obj, "")?;
        let text = toml::to_string(&v).map_err(|e| value_error(arg, e))?;
        return SimScenario::from_toml(&text).map_err(|e| scenario_error(arg, e));
    }
    Err(crate::convert::type_error(arg, "expected a scenario name, TOML text, a dict or omr.Scenario"))
}

#[pymethods]
impl Scenario {
    #[new]
    fn new(source: &Bound<'_, PyAny>) -> PyResult<Self> {
        Ok(Self { inner: parse_scenario(source, "source")? })
    }

    /// Name.
    #[getter]
    fn name(&self) -> &str {
        &self.inner.name
    }

    /// Description.
    #[getter]
    fn description(&self) -> &str {
        &self.inner.description
    }

    /// Length of the run, s.
    #[getter]
    fn duration(&self) -> f64 {
        self.inner.duration
    }

    /// Physics step, s.
    #[getter]
    fn dt(&self) -> f64 {
        self.inner.dt
    }

    /// Physics steps per control step (zero-order hold in between).
    #[getter]
    fn control_ratio(&self) -> usize {
        self.inner.control_ratio()
    }

    /// Control period, s (`control_ratio * dt`).
    #[getter]
    fn control_dt(&self) -> f64 {
        self.inner.control_ratio() as f64 * self.inner.dt
    }

    /// Wheel-ground model on (false: ideal wheels).
    #[getter]
    fn friction(&self) -> bool {
        self.inner.friction
    }

    /// Default seed of disturbances and sensor noise.
    #[getter]
    fn seed(&self) -> u64 {
        self.inner.seed
    }

    /// The robot (with the scenario's payload).
    #[getter]
    fn robot(&self) -> Robot {
        Robot { inner: self.inner.robot() }
    }

    /// The reference at time `t`: `(q_d, dq_d, ddq_d)`, world frame.
    fn reference<'py>(
        &self,
        py: Python<'py>,
        #[pyo3(from_py_with = crate::convert::arg::t)] t: f64,
    ) -> PyResult<Bound<'py, PyTuple>> {
        if !t.is_finite() {
            return Err(value_error("t", "must be finite"));
        }
        let r: ReferenceSample = self.inner.reference.at(t);
        PyTuple::new(py, [arr3(py, &r.q), arr3(py, &r.dq), arr3(py, &r.ddq)])
    }

    /// A `Simulator` set up as `simulate` runs this scenario: its plant options
    /// (disturbances, sensors, events, walls) with `seed` (default: the scenario's), at the
    /// start state.
    #[pyo3(signature = (seed=None))]
    fn simulator(
        &self,
        #[pyo3(from_py_with = crate::convert::arg::opt_seed)] seed: Option<u64>,
    ) -> PyResult<Simulator> {
        let sc = &self.inner;
        let mut plant = Plant::new(sc.robot(), sc.plant_options(seed.unwrap_or(sc.seed))).map_err(sim_error)?;
        let (q0, v0) = sc.initial_state();
        plant.reset(&q0, &v0).map_err(sim_error)?;
        Ok(Simulator { plant })
    }

    /// The scenario as TOML text.
    fn to_toml(&self) -> PyResult<String> {
        toml::to_string(&self.inner).map_err(|e| OmrError::new_err(e.to_string()))
    }

    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<(Bound<'py, PyAny>, (String,))> {
        Ok((slf.get_type().into_any(), (slf.get().to_toml()?,)))
    }

    fn __repr__(&self) -> String {
        format!("Scenario({:?})", self.inner.name)
    }
}

/// The built-in scenario names.
#[pyfunction]
pub(crate) fn scenarios() -> Vec<&'static str> {
    omr_sim::BUILTIN.to_vec()
}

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
    fn from_run(py: Python<'_>, r: omr_sim::Run) -> PyResult<Self> {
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
struct Adapter<'a> {
    core: &'a mut dyn AnyController,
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
/// `duration` shortens the run; `sample_rate` (Hz) sets the series' rate.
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
                let mut guard = ctrl.try_borrow_mut().map_err(|e| value_error("controller", e))?;
                let core: &mut dyn AnyController = guard.core.as_mut();
                py.detach(|| run_logged(&sc, &mut Adapter { core }, &opts, log.as_deref()))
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
        run_logged(sc, ctrl.as_mut(), opts, log)
    })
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
        RunError::Output { path: p, reason } => {
            PyOSError::new_err(format!("log: cannot write `{}`: {reason}", p.display()))
        }
        RunError::Scenario(e) => scenario_error("scenario", e),
        other => OmrError::new_err(other.to_string()),
    };
    let out = omr_sim::output::AtomicFile::create(path, "log").map_err(|e| os_error(e.into()))?;
    let result = out
        .try_clone()
        .map_err(RunError::from)
        .and_then(|file| McapLogger::with_writer(std::io::BufWriter::new(file), path, &LogOptions::default()))
        .and_then(|mut logger| omr_sim::run_observed_with(sc, ctrl, opts, &mut logger))
        .and_then(|run| out.commit().map(|_| run).map_err(RunError::from));
    // On an error `out` has gone (dropped or failed to commit): nothing half-written stays.
    result.map_err(os_error)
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

/// `Simulator.step`'s docstring, text signature first (see [`crate::controller::STEP_DOC`]).
pub(crate) const SIM_STEP_DOC: &str = "step($self, tau)\n--\n\n\
One physics step with the body wrench `tau` = [Fx, Fy, Mz] (N, N, N m, body frame); a
wrong shape or a non-finite value raises `ValueError` naming `tau` and changes nothing.";

impl Simulator {
    fn step(&mut self, tau: &Bound<'_, PyAny>) -> PyResult<()> {
        let tau = vec3(tau, "tau")?;
        self.plant.step_wrench(&Vector3::from(tau)).map_err(sim_error)
    }
}

static SIM_STEP_SIGNATURE: Signature =
    Signature { qualname: "Simulator.step", params: &["tau"], required: 1, interned: PyOnceLock::new() };

/// `Simulator.step` with the fastcall convention (see [`crate::fastcall`]).
pub(crate) struct SimStep;

impl FastMethod for SimStep {
    fn signature() -> &'static Signature {
        &SIM_STEP_SIGNATURE
    }
    fn call<'py>(slf: &Bound<'py, PyAny>, a: &crate::fastcall::Args<'_, 'py>) -> PyResult<Bound<'py, PyAny>> {
        let Some(tau) = &a[0] else {
            // `Signature::bind` has refused a call without it.
            return Err(pyo3::exceptions::PyTypeError::new_err("Simulator.step(): missing tau"));
        };
        slf.cast::<Simulator>()?.try_borrow_mut()?.step(tau)?;
        Ok(slf.py().None().into_bound(slf.py()))
    }
}
