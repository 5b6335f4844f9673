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
use crate::interrupt::Stoppable;
use pyo3::sync::PyOnceLock;

/// Magic of `Simulator.to_bytes` (version 1 of the envelope; the snapshot has its own).
const SIM_MAGIC: &[u8] = b"OMRSIM1";
/// Magic of `Robot.to_bytes` (the robot's TOML text in [`blob::seal_versioned`]'s envelope).
const ROBOT_MAGIC: &[u8] = b"OMRROBOT";
/// Magic of `Scenario.to_bytes` (the scenario's TOML text, same envelope).
const SCENARIO_MAGIC: &[u8] = b"OMRSCENE";

/// The TOML text inside a [`blob::seal_versioned`] blob (`ValueError` naming `data`).
fn unseal_text<'a>(magic: &[u8], data: &'a [u8], what: &str) -> PyResult<&'a str> {
    let body = blob::unseal_versioned(magic, data, what).map_err(|e| value_error("data", e))?;
    std::str::from_utf8(body).map_err(|e| value_error("data", format!("not UTF-8 text: {e}")))
}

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

/// A refusal of a scenario given as a dict: named by the field's path in the dict
/// (`duration`, `reference.radius`), not by a line of the TOML text made from it, which the
/// user never saw; a value of the wrong kind (serde's `invalid type: ...`) is a `TypeError`.
fn dict_error(arg: &str, e: ScenarioError) -> PyErr {
    match e {
        ScenarioError::Parse { field, message, .. } if !field.is_empty() => {
            if message.starts_with("invalid type:") {
                crate::convert::type_error(&field, message)
            } else {
                value_error(&field, message)
            }
        }
        ScenarioError::Invalid { field, reason, .. } => value_error(&field, reason),
        ScenarioError::Parse { message, .. } => {
            // A missing or unknown top-level key is named by itself (`duration: missing
            // field ...`, `colour: unknown field ...`).
            match message.strip_prefix("missing field `").and_then(|m| m.split('`').next()) {
                Some(key) => value_error(key, format!("{message} (required)")),
                None => match unknown_key(&message) {
                    Some(key) => value_error(key, &message),
                    None => value_error(arg, message),
                },
            }
        }
        e => scenario_error(arg, e),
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
        Self::from_text(&text).map_err(|(field, msg)| match field {
            Some(f) => value_error("text", format!("field `{f}`: {msg}")),
            None => value_error("text", msg),
        })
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
        let [x, y] = self.inner.footprint;
        (x, y)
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

    /// This robot as bytes: its TOML text in a versioned, CRC-checked envelope (what
    /// pickling uses). `Robot.from_bytes` rebuilds it.
    fn to_bytes<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyBytes>> {
        Ok(PyBytes::new(py, &blob::seal_versioned(ROBOT_MAGIC, self.to_toml()?.as_bytes())))
    }

    /// Rebuilds a robot from `to_bytes()`; corrupted, truncated or foreign data raises
    /// `ValueError` naming `data`.
    #[staticmethod]
    fn from_bytes(#[pyo3(from_py_with = crate::convert::arg::data)] data: Vec<u8>) -> PyResult<Self> {
        let text = unseal_text(ROBOT_MAGIC, &data, "omr robot")?;
        Self::from_text(text).map_err(|(_, e)| value_error("data", format!("stored robot refused: {e}")))
    }

    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<(Bound<'py, PyAny>, (Bound<'py, PyBytes>,))> {
        let f = slf.get_type().getattr("from_bytes")?;
        Ok((f, (slf.get().to_bytes(slf.py())?,)))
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
    /// A robot from keyword values: refusals name the field (`mass`, `wheel.radius`).
    /// A value of the wrong kind (serde's `invalid type: ...` refusal: a str or a list where a
    /// number goes, a bool for a float) is a `TypeError`, every other refusal a `ValueError`.
    fn from_table(table: toml::Table) -> PyResult<Self> {
        let text = toml::to_string(&table).map_err(|e| value_error("robot", e))?;
        Self::from_text(&text).map_err(|(field, msg)| {
            let field = field.as_deref().unwrap_or("robot");
            if msg.starts_with("invalid type:") {
                crate::convert::type_error(field, msg)
            } else {
                value_error(field, msg)
            }
        })
    }

    /// A robot from TOML text, or the field at fault (when it can be told) and why.
    fn from_text(text: &str) -> Result<Self, (Option<String>, String)> {
        let inner: omr_sim::Robot = toml::from_str(text).map_err(|e| {
            let mut field = e.span().map(|s| field_at(text, s.start));
            // An unknown key is reported at its table: name the key itself (`wheels.colour`).
            if let (Some(f), Some(key)) = (&mut field, unknown_key(e.message()))
                && f != key
                && !f.ends_with(&format!(".{key}"))
            {
                *f = if f.is_empty() { key.to_string() } else { format!("{f}.{key}") };
            }
            // Inside a tagged table (`wheels`, `payload.mount`) serde reports a wrong kind on
            // the table: name the one key of it holding a value of that kind.
            if let Some(f) = &mut field
                && let Ok(given) = toml::from_str::<toml::Value>(text)
                && let Some(key) = wrong_kind_key(&given, f, e.message())
            {
                *f = format!("{f}.{key}");
            }
            (field, e.message().to_string())
        })?;
        // serde fills a fixed-length array from the first entries and ignores the rest: a
        // longer array in the input is refused, naming it (the robot written back has every
        // array at its own length, so a longer one in the input was cut).
        if let (Ok(given), Ok(parsed)) = (toml::from_str::<toml::Value>(text), toml::Value::try_from(&inner)) {
            longer_array("", &given, &parsed).map_or(Ok(()), Err)?;
        }
        inner.validate().map_err(|e| match &e {
            SimError::InvalidParameter { field, .. } => (Some(field.clone()), e.to_string()),
            _ => (None, e.to_string()),
        })?;
        Ok(Self { inner })
    }
}

/// For serde's "invalid type: KIND ..." refusal reported on the table at dotted path
/// `table` of `given`: the only key of that table whose value is of that KIND (for a string,
/// that very string), or `None` when it cannot be told.
fn wrong_kind_key<'a>(given: &'a toml::Value, table: &str, msg: &str) -> Option<&'a str> {
    let rest = msg.strip_prefix("invalid type: ")?;
    let kind = ["string", "integer", "floating point", "boolean", "sequence", "map"]
        .into_iter()
        .find(|k| rest.starts_with(k))?;
    let t = table.split('.').try_fold(given, |v, k| v.get(k))?.as_table()?;
    let matches = |v: &toml::Value| match v {
        toml::Value::String(s) => kind == "string" && rest.starts_with(&format!("string {s:?}")),
        toml::Value::Integer(_) => kind == "integer",
        toml::Value::Float(_) => kind == "floating point",
        toml::Value::Boolean(_) => kind == "boolean",
        toml::Value::Array(_) => kind == "sequence",
        toml::Value::Table(_) => kind == "map",
        toml::Value::Datetime(_) => false,
    };
    let mut found = t.iter().filter(|(_, v)| matches(v)).map(|(k, _)| k.as_str());
    match (found.next(), found.next()) {
        (Some(k), None) => Some(k),
        _ => None,
    }
}

/// The first array of `given` (at its dotted path) that is longer than the same array in
/// `parsed`, the value serde made of it, with the refusal's field and message.
fn longer_array(path: &str, given: &toml::Value, parsed: &toml::Value) -> Option<(Option<String>, String)> {
    let join =
        |k: &dyn std::fmt::Display, sep: &str| if path.is_empty() { k.to_string() } else { format!("{path}{sep}{k}") };
    match (given, parsed) {
        (toml::Value::Table(g), toml::Value::Table(p)) => {
            g.iter().find_map(|(k, v)| p.get(k).and_then(|pv| longer_array(&join(k, "."), v, pv)))
        }
        (toml::Value::Array(g), toml::Value::Array(p)) if g.len() > p.len() => {
            Some((Some(path.to_string()), format!("{} values given, expected exactly {}", g.len(), p.len())))
        }
        (toml::Value::Array(g), toml::Value::Array(p)) => {
            g.iter().zip(p).enumerate().find_map(|(i, (gv, pv))| longer_array(&format!("{path}[{i}]"), gv, pv))
        }
        _ => None,
    }
}

/// The dotted path of the TOML key on the line holding byte `at` of `text` (`wheel.radius`
/// for `radius = ...` under `[wheel]`; `wheels` for the header line `[wheels]` itself), as
/// the user wrote it in a dict.
fn field_at(text: &str, at: usize) -> String {
    let before = text.get(..at).unwrap_or(text);
    let line_start = before.rfind('\n').map_or(0, |i| i + 1);
    let line = text.get(line_start..).and_then(|l| l.lines().next()).unwrap_or("").trim();
    let header = |l: &str| l.strip_prefix('[').map(|h| h.trim_matches(|c| c == '[' || c == ']').trim().to_string());
    if let Some(table) = header(line) {
        return table;
    }
    let key = line.split_once('=').map_or(line, |(k, _)| k).trim().trim_matches('"');
    match before.get(..line_start).unwrap_or("").lines().rev().find_map(|l| header(l.trim())) {
        Some(table) => format!("{table}.{key}"),
        None => key.to_string(),
    }
}

/// `colour` of serde's "unknown field `colour`, expected ..." refusal.
fn unknown_key(msg: &str) -> Option<&str> {
    msg.strip_prefix("unknown field `")?.split('`').next()
}

/// Two 3-vectors (`Simulator.measurement`'s `(q, v)`).
type Pair<'py> = (Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<f64>>);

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

impl crate::busy::Busy for Simulator {}

/// `robot=`: an `omr.Robot` (`TypeError` naming `robot` otherwise).
fn robot_arg(o: &Bound<'_, PyAny>) -> PyResult<omr_sim::Robot> {
    o.cast::<Robot>().map(|r| r.get().inner.clone()).map_err(|_| {
        crate::convert::type_error(
            "robot",
            format!("expected an omr.Robot (e.g. omr.Robot.preset(\"walker\")), got {}", crate::convert::type_name(o)),
        )
    })
}

#[pymethods]
impl Simulator {
    #[new]
    #[pyo3(signature = (robot, dt=0.001, friction=true, seed=0))]
    fn new(
        #[pyo3(from_py_with = robot_arg)] robot: omr_sim::Robot,
        #[pyo3(from_py_with = crate::convert::arg::dt)] dt: f64,
        #[pyo3(from_py_with = crate::convert::arg::friction)] friction: bool,
        #[pyo3(from_py_with = crate::convert::arg::seed)] seed: u64,
    ) -> PyResult<Self> {
        positive(dt, "dt")?;
        let opts = PlantOptions { dt, friction, seed, ..PlantOptions::default() };
        Ok(Self { plant: Plant::new(robot, opts).map_err(sim_error)? })
    }

    /// Puts the robot at pose `q` (world) with body velocity `v`, time back to 0, every
    /// random stream re-seeded. Bad values raise `ValueError` and change nothing.
    #[pyo3(signature = (q=None, v=None))]
    fn reset(slf: &Bound<'_, Self>, q: Option<&Bound<'_, PyAny>>, v: Option<&Bound<'_, PyAny>>) -> PyResult<()> {
        let q = q.filter(|o| !o.is_none()).map(|o| vec3(o, "q")).transpose()?.unwrap_or([0.0; 3]);
        let v = v.filter(|o| !o.is_none()).map(|o| vec3(o, "v")).transpose()?.unwrap_or([0.0; 3]);
        // omr-sim names `q` or `v` itself.
        crate::busy::write(slf)?.plant.reset(&Vector3::from(q), &Vector3::from(v)).map_err(sim_error)
    }

    /// Pose [x, y, phi], world frame (m, m, rad).
    #[getter]
    fn q<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        Ok(arr3(slf.py(), &crate::busy::read(slf)?.plant.state().q))
    }

    /// Velocity [vx, vy, w], body frame (m/s, m/s, rad/s).
    #[getter]
    fn v<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        Ok(arr3(slf.py(), &crate::busy::read(slf)?.plant.state().v))
    }

    /// Time, s.
    #[getter]
    fn t(slf: &Bound<'_, Self>) -> PyResult<f64> {
        Ok(crate::busy::read(slf)?.plant.state().t)
    }

    /// Physics step, s.
    #[getter]
    fn dt(slf: &Bound<'_, Self>) -> PyResult<f64> {
        Ok(crate::busy::read(slf)?.plant.dt())
    }

    /// What the sensors deliver now: `(q, v)` (with a scenario's noise, delay and
    /// faults; equal to `(q, v)` for a plain `Simulator`).
    #[getter]
    fn measurement<'py>(slf: &Bound<'py, Self>) -> PyResult<Pair<'py>> {
        let py = slf.py();
        let s = crate::busy::read(slf)?;
        let m = s.plant.measure();
        Ok((arr3(py, &m.q), arr3(py, &m.v)))
    }

    /// Kinetic energy of chassis, payload and wheels, J.
    #[getter]
    fn kinetic_energy(slf: &Bound<'_, Self>) -> PyResult<f64> {
        Ok(crate::busy::read(slf)?.plant.kinetic_energy())
    }

    /// The whole simulator (robot, options, rapier's world, wheel, sensor and disturbance
    /// state, random streams) as bytes: omr-sim's plant snapshot in a CRC-checked envelope.
    /// `Simulator.from_bytes` gives a simulator that continues bit for bit; pickling and
    /// `copy` use it.
    fn to_bytes<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyBytes>> {
        Ok(PyBytes::new(slf.py(), &blob::seal(SIM_MAGIC, &crate::busy::read(slf)?.plant.snapshot())))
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
        Ok((f, (Self::to_bytes(slf)?,)))
    }

    /// `copy.copy` / `copy.deepcopy`: through the snapshot, like pickling.
    fn __copy__(slf: &Bound<'_, Self>) -> PyResult<Self> {
        let s = crate::busy::read(slf)?;
        let plant =
            Plant::from_snapshot(&s.plant.snapshot()).map_err(|e| OmrError::new_err(format!("copy failed: {e}")))?;
        Ok(Self { plant })
    }

    fn __deepcopy__(slf: &Bound<'_, Self>, _memo: &Bound<'_, PyAny>) -> PyResult<Self> {
        Self::__copy__(slf)
    }

    /// Never refused: a busy simulator shows as such.
    fn __repr__(slf: &Bound<'_, Self>) -> String {
        match crate::busy::read(slf) {
            Ok(s) => {
                format!("Simulator(robot={:?}, dt={}, t={})", s.plant.robot().name, s.plant.dt(), s.plant.state().t)
            }
            Err(_) => "<omr.Simulator, in use by another call>".into(),
        }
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
        return SimScenario::from_toml(&text).map_err(|e| dict_error(arg, e));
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

    /// This scenario as bytes: its TOML text in a versioned, CRC-checked envelope (what
    /// pickling uses). `Scenario.from_bytes` rebuilds it.
    fn to_bytes<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyBytes>> {
        Ok(PyBytes::new(py, &blob::seal_versioned(SCENARIO_MAGIC, self.to_toml()?.as_bytes())))
    }

    /// Rebuilds a scenario from `to_bytes()`; corrupted, truncated or foreign data raises
    /// `ValueError` naming `data`.
    #[staticmethod]
    fn from_bytes(#[pyo3(from_py_with = crate::convert::arg::data)] data: Vec<u8>) -> PyResult<Self> {
        let text = unseal_text(SCENARIO_MAGIC, &data, "omr scenario")?;
        let inner =
            SimScenario::from_toml(text).map_err(|e| value_error("data", format!("stored scenario refused: {e}")))?;
        Ok(Self { inner })
    }

    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<(Bound<'py, PyAny>, (Bound<'py, PyBytes>,))> {
        let f = slf.get_type().getattr("from_bytes")?;
        Ok((f, (slf.get().to_bytes(slf.py())?,)))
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
const STEPS_PER_CHECK: u32 = 64;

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
        RunError::Output { path: p, reason } => {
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
    /// `tau` converted first (its `__array__` may use this simulator), then one step; every
    /// refusal of the wrench names `tau`, the argument the user wrote.
    fn step(slf: &Bound<'_, Self>, tau: &Bound<'_, PyAny>) -> PyResult<()> {
        let tau = vec3(tau, "tau")?;
        crate::busy::write(slf)?.plant.step_wrench(&Vector3::from(tau)).map_err(|e| match e {
            SimError::OutOfRange { index, value, limit, .. } => value_error(
                "tau",
                format!("entry [{index}] = {value:e} is out of range: each component must satisfy |tau| <= {limit:e}; state unchanged"),
            ),
            SimError::NonFinite { index, .. } => value_error("tau", format!("entry [{index}] is not finite")),
            other => sim_error(other),
        })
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
        let Some(Some(tau)) = a.first() else {
            // `Signature::bind` has refused a call without it.
            return Err(pyo3::exceptions::PyTypeError::new_err("Simulator.step(): missing tau"));
        };
        Simulator::step(slf.cast::<Simulator>()?, tau)?;
        Ok(slf.py().None().into_bound(slf.py()))
    }
}
