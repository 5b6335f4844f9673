//! `omr.Scenario` (omr-sim's scenario from a built-in name, TOML text or a dict) and
//! `omr.scenarios`.

use omr_sim::{Plant, ReferenceSample, Scenario as SimScenario};
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict, PyString, PyTuple};

use crate::convert::data::to_toml;
use crate::convert::value_error;
use crate::error::OmrError;
use crate::persist::{self, SCENARIO_MAGIC, unseal_text};
use crate::sim::common::{arr3, dict_error, scenario_error, sim_error};
use crate::sim::robot::Robot;
use crate::sim::simulator::Simulator;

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
        Ok(PyBytes::new(py, &persist::seal_versioned(SCENARIO_MAGIC, self.to_toml()?.as_bytes())))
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
