//! `omr.EnvCore`: the per-step work of the Gymnasium environments of `omr.envs`
//! (`omr/Tracking-v0`, `omr/ResidualTracking-v0`), for N plants at once. The Python
//! `gymnasium.Env` and `gymnasium.vector.VectorEnv` classes are thin wrappers: they hold
//! one core (N = 1, or N = `num_envs`), preallocate the output arrays and call
//! [`EnvCore::step`], which steps every plant in parallel (rayon) without the GIL.
//!
//! One environment step is one control period of the scenario: the agent's action (and,
//! for the residual environment, one step of the built-in controller on the sensors'
//! measurement, exactly as omr-sim's runner calls it) gives a body wrench that is held for
//! `control_ratio` physics steps and allocated to the wheels by omr-core's
//! `WheelLayout::allocate` inside [`Plant::step_wrench`] (direction-keeping saturation at
//! the motors' torque limit). With a zero action the residual environment is therefore the
//! runner's loop, bit for bit (`tests/test_envs.py` compares it with `omr.simulate`).
//!
//! Observation (float32, body frame of the measured pose; clipped to the bounds below):
//!
//! | entries | what | units | bound |
//! |---|---|---|---|
//! | 0-2 | tracking error `R(phi)^T (q_d - q)`, heading error wrapped | m, m, rad | `max_position_error`, pi |
//! | 3-5 | body velocity `v` | m/s, m/s, rad/s | [`SPEED_BOUND`] |
//! | 6-8 | reference velocity `dq_d` in the body frame | m/s, m/s, rad/s | [`SPEED_BOUND`] |
//! | 9-11 | reference acceleration `ddq_d` in the body frame | m/s^2, m/s^2, rad/s^2 | [`ACCELERATION_BOUND`] |
//! | 12- | wheel speeds (encoders), with `wheel_speeds=True` | rad/s | [`WHEEL_SPEED_BOUND`] |
//!
//! A non-finite measurement (a scenario's injected NaN frame) reads as 0.
//!
//! Reward, from the *true* state after the step and the clipped action `a` in [-1, 1]^3:
//! `-(position_weight (ex^2 + ey^2) + heading_weight eh^2 + effort_weight |a|^2)`.
//! Terminated (divergence): the true position error beyond `max_position_error`, a body
//! velocity component beyond [`SPEED_BOUND`], a non-finite state, or a physics step the
//! plant refused. Truncated: the scenario's duration reached (the last period may be
//! shorter when the duration is not a whole number of periods, as in the runner). A
//! scenario with timing perturbations (`[timing]`) is refused: a step is one nominal period.

use numpy::{PyArray1, PyArrayDescrMethods, PyArrayMethods, PyUntypedArrayMethods};
use omr_core::nalgebra::Vector3;
use omr_core::{WheelLayout, wrap_angle};
use omr_sim::controllers::{Command, Controller as SimController};
use omr_sim::{Plant, ReferenceSample, RunOptions, Scenario as SimScenario, WheelGeometry};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyTuple};
use rayon::prelude::*;
use std::sync::Mutex;

use crate::convert::{positive, type_error, type_name, value_error};
use crate::error::OmrError;
use crate::sim::common::{arr3, scenario_error, sim_error};
use crate::sim::scenario::{Scenario, parse_scenario};

/// Bound of the body velocity and of the reference velocity, `[m/s, m/s, rad/s]`: a body
/// velocity beyond it ends the episode as diverged.
pub(crate) const SPEED_BOUND: [f64; 3] = [10.0, 10.0, 20.0];
/// Bound of the reference acceleration in the observation, `[m/s^2, m/s^2, rad/s^2]`.
pub(crate) const ACCELERATION_BOUND: [f64; 3] = [100.0, 100.0, 200.0];
/// Bound of a wheel speed in the observation, rad/s (the largest motor speed limit omr-sim
/// accepts).
pub(crate) const WHEEL_SPEED_BOUND: f64 = 1e4;
/// Entries of the observation without the wheel speeds.
const BASE_OBS: usize = 12;
/// Most plants one core holds.
const MAX_ENVS: usize = 1 << 16;
/// Fraction of the wrench limit one unit of residual action adds, by default.
const RESIDUAL_FRACTION: f64 = 0.1;

/// The reward's weights.
#[derive(Clone, Copy, Debug)]
struct Weights {
    /// Per m^2 of squared position error.
    position: f64,
    /// Per rad^2 of squared heading error.
    heading: f64,
    /// Per unit of squared (normalized) action.
    effort: f64,
}

/// What every plant of a core shares.
#[derive(Debug)]
struct Shared {
    sc: SimScenario,
    /// The built-in controller of the residual environment (`None`: the agent commands the
    /// whole wrench).
    controller: Option<String>,
    wheel_speeds: bool,
    weights: Weights,
    max_position_error: f64,
    /// Wrench per unit action, `[N, N, N m]`.
    action_scale: Vector3<f64>,
    /// The largest wrench along each body axis alone that the wheels deliver.
    wrench_limit: Vector3<f64>,
    low: Vec<f32>,
    high: Vec<f32>,
    ratio: u64,
    /// Physics steps in an episode.
    total: u64,
    record: bool,
}

impl Shared {
    fn obs_dim(&self) -> usize {
        BASE_OBS + if self.wheel_speeds { self.sc.robot().wheel_count() } else { 0 }
    }

    fn episode_steps(&self) -> u64 {
        self.total.div_ceil(self.ratio)
    }
}

/// What the last step of a plant did (its `info`).
#[derive(Clone, Debug, Default)]
struct Last {
    action: Vector3<f64>,
    tau: Vector3<f64>,
    /// The controller's command (the residual environment).
    ctrl: Command,
    costs: [f64; 3],
    reward: f64,
    terminated: bool,
    truncated: bool,
    /// Why the episode ended as diverged ("" while it runs).
    diverged: String,
    /// This step started a new episode (autoreset) instead of stepping.
    autoreset: bool,
}

/// One plant (and controller) of a core.
#[derive(Debug)]
struct Slot {
    plant: Plant,
    /// In a mutex only to be `Sync` (a pyclass must be): reached through `get_mut`.
    ctrl: Option<Mutex<Box<dyn SimController>>>,
    /// Physics steps and environment steps done in this episode.
    k: u64,
    steps: u64,
    r: ReferenceSample,
    /// Seed of this episode's disturbances and noise; the stream the next autoreset's seed
    /// comes from.
    seed: u64,
    stream: u64,
    done: bool,
    last: Last,
    path: Vec<[f64; 3]>,
    ref_path: Vec<[f64; 3]>,
}

/// The controller in its mutex (which no one else holds: the core is borrowed mutably).
fn unlocked(m: &mut Mutex<Box<dyn SimController>>) -> &mut Box<dyn SimController> {
    m.get_mut().unwrap_or_else(|e| e.into_inner())
}

/// splitmix64: the seeds of the episodes an autoreset starts.
fn splitmix64(x: &mut u64) -> u64 {
    *x = x.wrapping_add(0x9E37_79B9_7F4A_7C15);
    let mut z = *x;
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// `(x, y)` of the world frame in the body frame of heading `(sin, cos)`.
fn to_body(sin: f64, cos: f64, x: f64, y: f64) -> (f64, f64) {
    (cos * x + sin * y, -sin * x + cos * y)
}

impl Slot {
    fn new(sh: &Shared, seed: u64) -> PyResult<Self> {
        let ctrl = match &sh.controller {
            Some(name) => {
                Some(Mutex::new(omr_sim::build_controller(&sh.sc, name).map_err(|e| scenario_error("scenario", e))?))
            }
            None => None,
        };
        let plant = Plant::new(sh.sc.robot(), sh.sc.plant_options(seed)).map_err(sim_error)?;
        let mut s = Self {
            plant,
            ctrl,
            k: 0,
            steps: 0,
            r: sh.sc.reference.at(0.0),
            seed,
            stream: seed,
            done: false,
            last: Last::default(),
            path: Vec::new(),
            ref_path: Vec::new(),
        };
        s.reset(sh, seed).map_err(|e| OmrError::new_err(e.to_string()))?;
        Ok(s)
    }

    /// A new episode with `seed`, as omr-sim's runner starts a run: the plant built at the
    /// scenario's start state, the controller reset.
    fn reset(&mut self, sh: &Shared, seed: u64) -> Result<(), omr_sim::SimError> {
        let mut plant = Plant::new(sh.sc.robot(), sh.sc.plant_options(seed))?;
        let (q0, v0) = sh.sc.initial_state();
        plant.reset(&q0, &v0)?;
        self.plant = plant;
        if let Some(c) = self.ctrl.as_mut().map(unlocked) {
            c.reset();
        }
        self.k = 0;
        self.steps = 0;
        self.r = sh.sc.reference.at(0.0);
        self.seed = seed;
        self.done = false;
        self.last = Last::default();
        self.path.clear();
        self.ref_path.clear();
        self.record(sh);
        Ok(())
    }

    fn record(&mut self, sh: &Shared) {
        if sh.record {
            self.path.push(self.plant.state().q.into());
            self.ref_path.push(self.r.q.into());
        }
    }

    /// One control period with the agent's action `a` (already checked finite).
    fn step(&mut self, sh: &Shared, a: [f64; 3]) {
        let a = Vector3::from(a.map(|x| x.clamp(-1.0, 1.0)));
        let residual = a.component_mul(&sh.action_scale);
        let mut tau = residual;
        let dt = sh.sc.dt;
        let mut last = Last { action: a, ..Last::default() };
        let mut probe = [0.0; omr_sim::MAX_WHEELS];
        if let Some(c) = self.ctrl.as_mut().map(unlocked) {
            let mut cmd = c.step(self.plant.measure(), &self.r, sh.ratio as f64 * dt);
            if !cmd.tau.iter().all(|x| x.is_finite()) {
                cmd.tau = Vector3::zeros();
                cmd.terms.rejected = true;
            }
            // The agent's residual joins the command before the plant applies it, and the
            // controller is told (its wheel monitor then knows what the wheels were sent).
            tau = c.sent_with(&cmd, &residual);
            // A wheel the controller's monitor took out leaves the plant's allocation too,
            // as in omr-sim's runner.
            self.plant.exclude_wheels(&cmd.excluded);
            // Its null-space probe rides on the wheel torques, as in the runner.
            probe = cmd.probe;
            last.ctrl = cmd;
        }
        last.tau = tau;
        let n = sh.ratio.min(sh.total.saturating_sub(self.k));
        for _ in 0..n {
            if let Err(e) = self.plant.step_wrench_with(&tau, &probe) {
                last.diverged = format!("plant refused the step: {e}");
                break;
            }
            self.k += 1;
            self.r = sh.sc.reference.at(self.k as f64 * dt);
        }
        self.steps += 1;
        self.record(sh);
        let s = self.plant.state();
        let e = self.r.q - s.q;
        let (sin, cos) = s.q.z.sin_cos();
        let (ex, ey) = to_body(sin, cos, e.x, e.y);
        let eh = wrap_angle(e.z);
        let pos = (ex * ex + ey * ey).sqrt();
        if last.diverged.is_empty() {
            if !(s.q.iter().chain(s.v.iter()).all(|x| x.is_finite())) {
                last.diverged = "non-finite state".into();
            } else if pos > sh.max_position_error {
                last.diverged =
                    format!("position error {pos:.4} m beyond max_position_error = {} m", sh.max_position_error);
            } else if let Some((i, (v, b))) = s.v.iter().zip(SPEED_BOUND).enumerate().find(|(_, (v, b))| v.abs() > *b) {
                last.diverged = format!("body velocity v[{i}] = {v:.4} beyond the bound {b}");
            }
        }
        let w = sh.weights;
        last.costs = [w.position * (ex * ex + ey * ey), w.heading * eh * eh, w.effort * a.dot(&a)];
        last.reward = -(last.costs.iter().sum::<f64>());
        if !last.reward.is_finite() {
            last.reward = f64::MIN;
        }
        last.terminated = !last.diverged.is_empty();
        last.truncated = !last.terminated && self.k >= sh.total;
        self.done = last.terminated || last.truncated;
        self.last = last;
    }

    /// The observation into `out` (`obs_dim` entries).
    fn observe(&self, sh: &Shared, out: &mut [f32]) {
        let m = self.plant.measure();
        let fin = |x: f64| if x.is_finite() { x } else { 0.0 };
        let (q, v) = (m.q.map(fin), m.v.map(fin));
        let r = &self.r;
        let (sin, cos) = q.z.sin_cos();
        let (ex, ey) = to_body(sin, cos, r.q.x - q.x, r.q.y - q.y);
        let (dx, dy) = to_body(sin, cos, r.dq.x, r.dq.y);
        let (ax, ay) = to_body(sin, cos, r.ddq.x, r.ddq.y);
        let base = [ex, ey, wrap_angle(r.q.z - q.z), v.x, v.y, v.z, dx, dy, r.dq.z, ax, ay, r.ddq.z];
        let wheels = m.wheel_speeds.iter().take(if sh.wheel_speeds { m.wheels } else { 0 }).map(|w| fin(*w));
        for ((o, x), (lo, hi)) in out.iter_mut().zip(base.into_iter().chain(wheels)).zip(sh.low.iter().zip(&sh.high)) {
            *o = (fin(x) as f32).clamp(*lo, *hi);
        }
    }

    /// The next step of an episode that has ended: a new one (the autoreset of Gymnasium's
    /// vector environments, next-step mode), its first observation, reward 0.
    fn autoreset(&mut self, sh: &Shared) -> Result<(), omr_sim::SimError> {
        let seed = splitmix64(&mut self.stream);
        self.reset(sh, seed)?;
        self.last.autoreset = true;
        Ok(())
    }
}

/// The wrench along each body axis alone that the wheels deliver at their torque limit:
/// omr-core's allocation of a huge request along the axis, scaled down by it.
fn wrench_limit(robot: &omr_sim::Robot) -> PyResult<Vector3<f64>> {
    const BIG: f64 = 1e6;
    fn axes<const N: usize>(l: &WheelLayout<f64, N>) -> Vector3<f64> {
        let [x, y, z] = [Vector3::x(), Vector3::y(), Vector3::z()].map(|u| l.allocate(&(u * BIG)).wrench.dot(&u));
        Vector3::new(x, y, z)
    }
    fn omni<const N: usize>(angles: &[f64], d: f64, r: f64, t: f64) -> Result<Vector3<f64>, omr_core::WheelError> {
        let a: [f64; N] = core::array::from_fn(|i| angles.get(i).copied().unwrap_or(0.0).to_radians());
        Ok(axes(&WheelLayout::omni(a, d, r, t)?))
    }
    let (r, t) = (robot.wheel.radius, robot.motor.torque_max);
    let limit = match &robot.wheels {
        WheelGeometry::Mecanum { lx, ly } => WheelLayout::mecanum(*lx, *ly, r, t).map(|l| axes(&l)),
        WheelGeometry::Omni { angles_deg: a, distance: d } => match a.len() {
            3 => omni::<3>(a, *d, r, t),
            4 => omni::<4>(a, *d, r, t),
            5 => omni::<5>(a, *d, r, t),
            _ => omni::<6>(a, *d, r, t),
        },
    };
    limit.map_err(|e| value_error("scenario", format!("robot wheels: {e}")))
}

/// A weight: finite and >= 0.
fn weight(x: f64, arg: &str) -> PyResult<f64> {
    if x.is_finite() && x >= 0.0 { Ok(x) } else { Err(value_error(arg, format!("must be finite and >= 0, got {x}"))) }
}

/// numpy's name of the dtype of `T` (`float32`).
fn dtype_name<T: numpy::Element>(py: Python<'_>) -> String {
    T::get_dtype(py).typeobj().name().map_or_else(|_| "?".into(), |n| n.to_string())
}

/// A writable, C-contiguous numpy array of element type `T` and shape `shape`, named `arg`.
fn out_array<'py, T: numpy::Element, D: numpy::ndarray::Dimension>(
    o: &Bound<'py, PyAny>,
    arg: &str,
    shape: &[usize],
) -> PyResult<Bound<'py, numpy::PyArray<T, D>>> {
    let a = o.cast::<numpy::PyArray<T, D>>().map_err(|_| {
        type_error(arg, format!("expected a numpy array of dtype {}, got {}", dtype_name::<T>(o.py()), type_name(o)))
    })?;
    if a.shape() != shape {
        return Err(value_error(
            arg,
            format!(
                "expected shape {}, got {}",
                crate::convert::fmt_shape(shape),
                crate::convert::fmt_shape(a.shape())
            ),
        ));
    }
    if !a.is_c_contiguous() {
        return Err(value_error(arg, "must be a C-contiguous array"));
    }
    Ok(a.clone())
}

/// The engine of `omr.envs`: N plants of one scenario (and N controllers for the residual
/// environment), stepped together. See `omr.envs` for the environments built on it.
#[pyclass(module = "omr._omr")]
#[derive(Debug)]
pub(crate) struct EnvCore {
    sh: Shared,
    slots: Vec<Slot>,
    /// A finished run of the scenario, the frame of every rendered one.
    template: Option<omr_sim::Run>,
}

impl crate::busy::Busy for EnvCore {}

#[pymethods]
impl EnvCore {
    #[new]
    #[pyo3(signature = (scenario, *, num_envs=1, controller=None, wheel_speeds=false, position_weight=100.0,
        heading_weight=10.0, effort_weight=0.01, max_position_error=1.0, action_scale=None, duration=None,
        control_rate=None, record_path=false))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        scenario: &Bound<'_, PyAny>,
        #[pyo3(from_py_with = crate::convert::arg::num_envs)] num_envs: usize,
        #[pyo3(from_py_with = crate::convert::arg::opt_controller)] controller: Option<String>,
        #[pyo3(from_py_with = crate::convert::arg::wheel_speeds)] wheel_speeds: bool,
        #[pyo3(from_py_with = crate::convert::arg::position_weight)] position_weight: f64,
        #[pyo3(from_py_with = crate::convert::arg::heading_weight)] heading_weight: f64,
        #[pyo3(from_py_with = crate::convert::arg::effort_weight)] effort_weight: f64,
        #[pyo3(from_py_with = crate::convert::arg::max_position_error)] max_position_error: f64,
        action_scale: Option<&Bound<'_, PyAny>>,
        #[pyo3(from_py_with = crate::convert::arg::duration)] duration: Option<f64>,
        #[pyo3(from_py_with = crate::convert::arg::control_rate)] control_rate: Option<f64>,
        #[pyo3(from_py_with = crate::convert::arg::record_path)] record_path: bool,
    ) -> PyResult<Self> {
        let mut sc = parse_scenario(scenario, "scenario")?;
        if !(1..=MAX_ENVS).contains(&num_envs) {
            return Err(value_error("num_envs", format!("must be 1 to {MAX_ENVS}, got {num_envs}")));
        }
        if let Some(name) = &controller
            && !omr_sim::CONTROLLERS.contains(&name.as_str())
        {
            return Err(value_error(
                "controller",
                format!("unknown controller {name:?}; choose one of {}", omr_sim::CONTROLLERS.join(", ")),
            ));
        }
        let weights = Weights {
            position: weight(position_weight, "position_weight")?,
            heading: weight(heading_weight, "heading_weight")?,
            effort: weight(effort_weight, "effort_weight")?,
        };
        if !(max_position_error.is_finite() && max_position_error > 0.0) {
            return Err(value_error("max_position_error", format!("must be finite and > 0, got {max_position_error}")));
        }
        if let Some(d) = duration {
            sc.duration = positive(d, "duration")?;
        }
        if let Some(rate) = control_rate {
            positive(rate, "control_rate")?;
            if rate * sc.dt > 1.0 {
                return Err(value_error(
                    "control_rate",
                    format!("{rate} Hz is faster than the physics rate {} Hz (1 / dt)", 1.0 / sc.dt),
                ));
            }
            sc.control_rate = Some(rate);
        }
        sc.validate().map_err(|e| scenario_error("scenario", e))?;
        // One environment step is one nominal control period: a perturbed schedule (jitter,
        // missed deadlines, repeated calls) would make the agent's step a varying time.
        if sc.timing != omr_sim::Timing::default() {
            return Err(value_error(
                "scenario",
                "timing perturbations ([timing]) are not supported: an environment step is one nominal control period",
            ));
        }
        let wrench_limit = wrench_limit(&sc.robot())?;
        let action_scale = match action_scale.filter(|o| !o.is_none()) {
            Some(o) => {
                let [x, y, z] = crate::convert::vec3(o, "action_scale")?;
                for v in [x, y, z] {
                    if !(v.is_finite() && v >= 0.0) {
                        return Err(value_error("action_scale", format!("entries must be finite and >= 0, got {v}")));
                    }
                }
                Vector3::new(x, y, z)
            }
            None if controller.is_some() => wrench_limit * RESIDUAL_FRACTION,
            None => wrench_limit,
        };
        let wheels = sc.robot().wheel_count();
        let e = max_position_error as f32;
        let pi = core::f32::consts::PI;
        let [s0, s1, s2] = SPEED_BOUND.map(|x| x as f32);
        let [a0, a1, a2] = ACCELERATION_BOUND.map(|x| x as f32);
        let mut high = vec![e, e, pi, s0, s1, s2, s0, s1, s2, a0, a1, a2];
        if wheel_speeds {
            high.extend(core::iter::repeat_n(WHEEL_SPEED_BOUND as f32, wheels));
        }
        let low = high.iter().map(|x| -x).collect();
        let total = sc.steps().max(1);
        let ratio = sc.control_ratio() as u64;
        let sh = Shared {
            sc,
            controller,
            wheel_speeds,
            weights,
            max_position_error,
            action_scale,
            wrench_limit,
            low,
            high,
            ratio,
            total,
            record: record_path,
        };
        let seed = sh.sc.seed;
        let slots = (0..num_envs).map(|i| Slot::new(&sh, seed.wrapping_add(i as u64))).collect::<PyResult<_>>()?;
        Ok(Self { sh, slots, template: None })
    }

    /// Starts a new episode in every plant, plant `i` with `seeds[i]` (its disturbances and
    /// sensor noise, as `omr.simulate(..., seed=...)`), and writes the first observations
    /// into `obs` (float32, `(num_envs, obs_dim)`).
    fn reset(
        slf: &Bound<'_, Self>,
        #[pyo3(from_py_with = crate::convert::arg::seeds)] seeds: Vec<u64>,
        obs: &Bound<'_, PyAny>,
    ) -> PyResult<()> {
        let py = slf.py();
        let mut guard = crate::busy::write(slf)?;
        let this = &mut *guard;
        let (n, d) = (this.slots.len(), this.sh.obs_dim());
        if seeds.len() != n {
            return Err(value_error("seeds", format!("expected {n} seeds, got {}", seeds.len())));
        }
        let obs = out_array::<f32, numpy::Ix2>(obs, "obs", &[n, d])?;
        let mut obs = obs.try_readwrite().map_err(|e| value_error("obs", e))?;
        let out = obs.as_slice_mut().map_err(|e| value_error("obs", e))?;
        let sh = &this.sh;
        let slots = &mut this.slots;
        py.detach(|| {
            slots.par_iter_mut().zip(out.par_chunks_mut(d)).zip(seeds.into_par_iter()).with_min_len(8).try_for_each(
                |((s, o), seed)| {
                    s.reset(sh, seed)?;
                    s.stream = seed;
                    s.observe(sh, o);
                    Ok::<_, omr_sim::SimError>(())
                },
            )
        })
        .map_err(|e| OmrError::new_err(e.to_string()))
    }

    /// One step of every plant with `actions` (`(num_envs, 3)`, each entry clipped to
    /// [-1, 1]), without the GIL, in parallel: observations into `obs` (float32,
    /// `(num_envs, obs_dim)`), rewards into `reward` (float64), the end flags into
    /// `terminated` and `truncated` (bool, `(num_envs,)`). A plant whose episode ended at
    /// its previous step starts a new one instead (its seed drawn from the previous one's):
    /// its first observation, reward 0, both flags false (Gymnasium's next-step autoreset).
    fn step(
        slf: &Bound<'_, Self>,
        actions: &Bound<'_, PyAny>,
        obs: &Bound<'_, PyAny>,
        reward: &Bound<'_, PyAny>,
        terminated: &Bound<'_, PyAny>,
        truncated: &Bound<'_, PyAny>,
    ) -> PyResult<()> {
        let py = slf.py();
        let n = crate::busy::read(slf)?.slots.len();
        let d = crate::busy::read(slf)?.sh.obs_dim();
        let (a, shape) = crate::convert::array(actions, "actions")?;
        if shape != [n, 3] {
            return Err(value_error(
                "actions",
                format!("expected shape ({n}, 3), got {}", crate::convert::fmt_shape(&shape)),
            ));
        }
        if let Some(i) = a.iter().position(|x| !x.is_finite()) {
            return Err(value_error("actions", format!("entry [{}, {}] is not finite", i / 3, i % 3)));
        }
        // `chunks_exact` yields only 3-entry chunks (the shape was checked).
        let actions: Vec<[f64; 3]> =
            a.chunks_exact(3).map(|c| if let &[x, y, z] = c { [x, y, z] } else { [0.0; 3] }).collect();
        let obs = out_array::<f32, numpy::Ix2>(obs, "obs", &[n, d])?;
        let reward = out_array::<f64, numpy::Ix1>(reward, "reward", &[n])?;
        let terminated = out_array::<bool, numpy::Ix1>(terminated, "terminated", &[n])?;
        let truncated = out_array::<bool, numpy::Ix1>(truncated, "truncated", &[n])?;
        let mut obs = obs.try_readwrite().map_err(|e| value_error("obs", e))?;
        let mut reward = reward.try_readwrite().map_err(|e| value_error("reward", e))?;
        let mut term = terminated.try_readwrite().map_err(|e| value_error("terminated", e))?;
        let mut trunc = truncated.try_readwrite().map_err(|e| value_error("truncated", e))?;
        let o = obs.as_slice_mut().map_err(|e| value_error("obs", e))?;
        let r = reward.as_slice_mut().map_err(|e| value_error("reward", e))?;
        let te = term.as_slice_mut().map_err(|e| value_error("terminated", e))?;
        let tr = trunc.as_slice_mut().map_err(|e| value_error("truncated", e))?;
        let mut guard = crate::busy::write(slf)?;
        let this = &mut *guard;
        let sh = &this.sh;
        let slots = &mut this.slots;
        py.detach(|| {
            slots
                .par_iter_mut()
                .zip(actions.par_iter())
                .zip(o.par_chunks_mut(d))
                .zip(r.par_iter_mut().zip(te.par_iter_mut().zip(tr.par_iter_mut())))
                .with_min_len(8)
                .try_for_each(|(((s, a), o), (r, (te, tr)))| {
                    if s.done {
                        s.autoreset(sh)?;
                    } else {
                        s.step(sh, *a);
                    }
                    s.observe(sh, o);
                    (*r, *te, *tr) = (s.last.reward, s.last.terminated, s.last.truncated);
                    Ok::<_, omr_sim::SimError>(())
                })
        })
        .map_err(|e| OmrError::new_err(e.to_string()))
    }

    /// What plant `index` did at its last step (or reset), as a new dict: time `t` (s);
    /// the true pose `q` (world), body velocity `v` and the reference pose `q_d`; the true
    /// tracking error `error` in the body frame (m, m, rad) and `position_error` (m); the
    /// clipped `action`; the commanded wrench `tau` and what the wheels delivered of it,
    /// `tau_applied` (`allocation_scale` times `tau`, N, N, N m); the reward's `costs`
    /// (position, heading, effort); `diverged` (why the episode ended, "" otherwise);
    /// `steps`, `seed`, `autoreset`; and for the residual environment the controller's
    /// `controller_tau` and terms `network`, `feedback`, `robust`, `pd`, `w_norm`, `awake`,
    /// `rejected`.
    fn info<'py>(
        slf: &Bound<'py, Self>,
        #[pyo3(from_py_with = crate::convert::arg::index)] index: usize,
    ) -> PyResult<Bound<'py, PyDict>> {
        let py = slf.py();
        let this = crate::busy::read(slf)?;
        let n = this.slots.len();
        let s = this.slots.get(index).ok_or_else(|| value_error("index", format!("must be below {n}, got {index}")))?;
        let st = s.plant.state();
        let d = PyDict::new(py);
        let e = s.r.q - st.q;
        let (sin, cos) = st.q.z.sin_cos();
        let (ex, ey) = to_body(sin, cos, e.x, e.y);
        d.set_item("t", s.k as f64 * this.sh.sc.dt)?;
        d.set_item("q", arr3(py, &st.q))?;
        d.set_item("v", arr3(py, &st.v))?;
        d.set_item("q_d", arr3(py, &s.r.q))?;
        d.set_item("error", arr3(py, &Vector3::new(ex, ey, wrap_angle(e.z))))?;
        d.set_item("position_error", (ex * ex + ey * ey).sqrt())?;
        let l = &s.last;
        d.set_item("action", arr3(py, &l.action))?;
        d.set_item("tau", arr3(py, &l.tau))?;
        d.set_item("tau_applied", arr3(py, &(l.tau * st.allocation_scale)))?;
        d.set_item("allocation_scale", st.allocation_scale)?;
        d.set_item("costs", PyArray1::from_slice(py, &l.costs))?;
        d.set_item("diverged", l.diverged.as_str())?;
        d.set_item("steps", s.steps)?;
        d.set_item("seed", s.seed)?;
        d.set_item("autoreset", l.autoreset)?;
        if this.sh.controller.is_some() {
            let t = &l.ctrl.terms;
            d.set_item("controller_tau", arr3(py, &l.ctrl.tau))?;
            for (k, v) in [("network", &t.network), ("feedback", &t.feedback), ("robust", &t.robust), ("pd", &t.pd)] {
                d.set_item(k, PyArray1::from_slice(py, v))?;
            }
            d.set_item("w_norm", t.w_norm)?;
            d.set_item("awake", t.awake)?;
            d.set_item("rejected", t.rejected)?;
            // The wheels the controller's monitor has taken out (indices), `()` while none.
            let out: Vec<usize> = l.ctrl.excluded.iter().enumerate().filter(|(_, x)| **x).map(|(i, _)| i).collect();
            d.set_item("excluded_wheels", PyTuple::new(py, out)?)?;
        }
        Ok(d)
    }

    /// The path of plant `index` in this episode drawn by omr-lab's path plot (desired in
    /// red, actual in blue, the dots at the robot's and the reference's current positions)
    /// as an RGB image, uint8 `(height, width, 3)`. Needs `record_path=True`.
    #[pyo3(signature = (index=0, width=640, height=480))]
    fn render<'py>(
        slf: &Bound<'py, Self>,
        #[pyo3(from_py_with = crate::convert::arg::index)] index: usize,
        #[pyo3(from_py_with = crate::convert::arg::render_width)] width: u32,
        #[pyo3(from_py_with = crate::convert::arg::render_height)] height: u32,
    ) -> PyResult<Bound<'py, PyAny>> {
        let py = slf.py();
        let mut guard = crate::busy::write(slf)?;
        let this = &mut *guard;
        if !this.sh.record {
            return Err(OmrError::new_err("render: this core does not record the path (record_path=False)"));
        }
        for (arg, v) in [("width", width), ("height", height)] {
            if !(200..=8000).contains(&v) {
                return Err(value_error(arg, format!("must be 200 to 8000 px, got {v}")));
            }
        }
        let n = this.slots.len();
        let s = this.slots.get(index).ok_or_else(|| value_error("index", format!("must be below {n}, got {index}")))?;
        let mut run = match &this.template {
            Some(t) => t.clone(),
            None => {
                let t = template(&this.sh.sc)?;
                this.template = Some(t.clone());
                t
            }
        };
        run.controller = match &this.sh.controller {
            Some(c) => format!("{c} + agent"),
            None => "agent".into(),
        };
        run.seed = s.seed;
        // Newest first: the plot marks the first sample of each path with a dot.
        let dt = this.sh.sc.control_dt();
        run.series.t = (0..s.path.len()).rev().map(|i| i as f64 * dt).collect();
        run.series.q = s.path.iter().rev().copied().collect();
        run.series.q_d = s.ref_path.iter().rev().copied().collect();
        if run.series.t.len() < 2 {
            // Before the first step: the start, twice.
            for v in [&mut run.series.q, &mut run.series.q_d] {
                if let Some(first) = v.first().copied() {
                    v.push(first);
                }
            }
            run.series.t = vec![0.0, 0.0];
        }
        let rgb = py.detach(|| draw_path(&run, width, height))?;
        let flat = PyArray1::from_vec(py, rgb);
        Ok(flat.reshape([height as usize, width as usize, 3])?.into_any())
    }

    /// Plants stepped together.
    #[getter]
    fn num_envs(slf: &Bound<'_, Self>) -> PyResult<usize> {
        Ok(crate::busy::read(slf)?.slots.len())
    }

    /// Entries of an observation.
    #[getter]
    fn obs_dim(slf: &Bound<'_, Self>) -> PyResult<usize> {
        Ok(crate::busy::read(slf)?.sh.obs_dim())
    }

    /// Lower bounds of the observation, float32.
    #[getter]
    fn obs_low<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyArray1<f32>>> {
        Ok(PyArray1::from_slice(slf.py(), &crate::busy::read(slf)?.sh.low))
    }

    /// Upper bounds of the observation, float32.
    #[getter]
    fn obs_high<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyArray1<f32>>> {
        Ok(PyArray1::from_slice(slf.py(), &crate::busy::read(slf)?.sh.high))
    }

    /// Body wrench of one unit of action per axis, `[N, N, N m]`.
    #[getter]
    fn action_scale<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        Ok(arr3(slf.py(), &crate::busy::read(slf)?.sh.action_scale))
    }

    /// The largest wrench along each body axis alone the wheels deliver, `[N, N, N m]`
    /// (omr-core's allocation at the motors' torque limit).
    #[getter]
    fn wrench_limit<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        Ok(arr3(slf.py(), &crate::busy::read(slf)?.sh.wrench_limit))
    }

    /// Length of an environment step: the scenario's control period, s.
    #[getter]
    fn control_dt(slf: &Bound<'_, Self>) -> PyResult<f64> {
        Ok(crate::busy::read(slf)?.sh.sc.control_dt())
    }

    /// Environment steps in an episode (the scenario's duration over the control period,
    /// rounded up).
    #[getter]
    fn max_steps(slf: &Bound<'_, Self>) -> PyResult<u64> {
        Ok(crate::busy::read(slf)?.sh.episode_steps())
    }

    /// The scenario run (with `duration` and `control_rate` applied).
    #[getter]
    fn scenario(slf: &Bound<'_, Self>) -> PyResult<Scenario> {
        Ok(Scenario { inner: crate::busy::read(slf)?.sh.sc.clone() })
    }

    /// The built-in controller under the agent's residual, or None.
    #[getter]
    fn controller(slf: &Bound<'_, Self>) -> PyResult<Option<String>> {
        Ok(crate::busy::read(slf)?.sh.controller.clone())
    }

    /// The reward's weights: `(position_weight, heading_weight, effort_weight)`.
    #[getter]
    fn weights(slf: &Bound<'_, Self>) -> PyResult<(f64, f64, f64)> {
        let w = crate::busy::read(slf)?.sh.weights;
        Ok((w.position, w.heading, w.effort))
    }

    /// The position error beyond which an episode ends as diverged, m.
    #[getter]
    fn max_position_error(slf: &Bound<'_, Self>) -> PyResult<f64> {
        Ok(crate::busy::read(slf)?.sh.max_position_error)
    }

    fn __repr__(slf: &Bound<'_, Self>) -> String {
        match crate::busy::read(slf) {
            Ok(s) => format!(
                "EnvCore(scenario={:?}, num_envs={}, controller={:?})",
                s.sh.sc.name,
                s.slots.len(),
                s.sh.controller
            ),
            Err(_) => "<omr.EnvCore, in use by another call>".into(),
        }
    }
}

/// A finished run of `sc` with no step (metrics and names filled in): what [`draw_path`]
/// draws with its series replaced.
fn template(sc: &SimScenario) -> PyResult<omr_sim::Run> {
    let mut ctrl = omr_sim::build_controller(sc, "pd").map_err(|e| scenario_error("scenario", e))?;
    let opts = RunOptions { seed: None, sample_rate: 0.0, duration: None };
    let sim = omr_sim::Simulation::new(sc, ctrl.as_mut(), &opts).map_err(|e| scenario_error("scenario", e))?;
    sim.finish().map_err(|e| scenario_error("scenario", e))
}

/// omr-lab's path plot of `run` as RGB bytes. omr-lab draws into memory but hands out only
/// the PNG file, so the PNG goes through a temporary file and is decoded here.
fn draw_path(run: &omr_sim::Run, width: u32, height: u32) -> PyResult<Vec<u8>> {
    use std::sync::atomic::{AtomicU64, Ordering};
    static COUNT: AtomicU64 = AtomicU64::new(0);
    let file = std::env::temp_dir().join(format!(
        ".omr-render-{}-{}.png",
        std::process::id(),
        COUNT.fetch_add(1, Ordering::Relaxed)
    ));
    let opts = omr_lab::plots::PlotOptions { width, height };
    let drawn = omr_lab::plots::write_plot(run, "path.png", &file, &opts)
        .map_err(|e| OmrError::new_err(format!("render: {e}")))
        .and_then(|_| std::fs::read(&file).map_err(|e| OmrError::new_err(format!("render: {e}"))));
    let _ = std::fs::remove_file(&file);
    let img = image::load_from_memory_with_format(&drawn?, image::ImageFormat::Png)
        .map_err(|e| OmrError::new_err(format!("render: {e}")))?;
    Ok(img.to_rgb8().into_raw())
}
