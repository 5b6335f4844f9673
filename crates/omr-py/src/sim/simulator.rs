//! `omr.Simulator`: omr-sim's rapier2d plant stepped from Python (its `step` with the
//! fastcall convention, `src/fastcall.rs`).

use numpy::PyArray1;
use omr_core::nalgebra::Vector3;
use omr_sim::{Plant, PlantOptions, SimError};
use pyo3::prelude::*;
use pyo3::sync::PyOnceLock;
use pyo3::types::PyBytes;

use crate::convert::{positive, value_error, vec3};
use crate::error::OmrError;
use crate::fastcall::{FastMethod, Signature};
use crate::persist::{self, SIM_MAGIC};
use crate::sim::common::{Pair, arr3, sim_error};
use crate::sim::robot::Robot;

/// The rapier2d plant stepped from Python: `Simulator(robot, dt=0.001, friction=True,
/// seed=0)`. `friction=False` means ideal wheels (no losses, no traction limit). `step(tau)`
/// applies a body wrench for one `dt` through the wheel allocation.
#[pyclass(module = "omr._omr")]
#[derive(Debug)]
pub(crate) struct Simulator {
    pub(crate) plant: Plant,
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
        Ok(PyBytes::new(slf.py(), &persist::seal(SIM_MAGIC, &crate::busy::read(slf)?.plant.snapshot())))
    }

    /// Rebuilds a simulator from `to_bytes()`; corrupted or foreign data raises
    /// `ValueError` naming `data`.
    #[staticmethod]
    fn from_bytes(#[pyo3(from_py_with = crate::convert::arg::data)] data: Vec<u8>) -> PyResult<Self> {
        let body = persist::unseal(SIM_MAGIC, &data, "omr simulator").map_err(|e| value_error("data", e))?;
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

/// `Simulator.step`'s docstring, text signature first (see [`crate::step::STEP_DOC`]).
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
