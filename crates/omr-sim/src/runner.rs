//! The runner: one scenario, one controller, one seed, start to end, with metrics.
//!
//! Timing: a fixed physics step `dt` (1 ms by default); the controller runs every
//! [`Scenario::control_ratio`] steps on the measurement the sensors deliver then and the
//! reference at that instant, and its wrench is held (zero-order hold) until the next
//! control step. The wrench goes to the wheels through omr-core's allocation with
//! direction-keeping saturation ([`Plant::step_wrench`]). [`Scenario::timing`] perturbs that
//! schedule (jitter, missed deadlines, repeated calls with `dt = 0`; see [`crate::timing`]):
//! the controller is always handed the time since its previous step.
//!
//! Determinism: everything random is seeded (disturbances and sensor noise from the run's
//! seed, the networks' centers from their config seed), nothing depends on wall time or
//! thread scheduling, so a rerun with the same seed is bit-identical.
//!
//! Metrics ([`Metrics`]) are taken every physics step from the plant's *true* state
//! (not the controller's measurement), against the reference at the same instant.

use omr_core::Config;
use omr_core::nalgebra::Vector3;
use serde::Serialize;

use std::path::PathBuf;

use crate::controllers::{self, Command, Context, Controller, Terms};
use crate::model::RigidModel;
use crate::plant::{Plant, State};
use crate::reference::ReferenceSample;
use crate::scenario::{Scenario, ScenarioError};
use crate::timing::Schedule;

/// How to run.
#[derive(Clone, Debug, PartialEq)]
pub struct RunOptions {
    /// Seed of the disturbances and sensor noise (default: the scenario's).
    pub seed: Option<u64>,
    /// Rate of the recorded time series, Hz (default 100; 0 records nothing). Rounded to a
    /// whole number of physics steps.
    pub sample_rate: f64,
    /// Run only this long, s (default: the scenario's duration). The transient and the
    /// ultimate window follow the shortened run.
    pub duration: Option<f64>,
}

impl Default for RunOptions {
    fn default() -> Self {
        Self { seed: None, sample_rate: 100.0, duration: None }
    }
}

/// Time series, one entry per sample (the first at `t = 0`, before the first step).
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct Series {
    /// Time, s.
    pub t: Vec<f64>,
    /// True pose, world frame.
    pub q: Vec<[f64; 3]>,
    /// Reference pose.
    pub q_d: Vec<[f64; 3]>,
    /// Commanded body wrench (held).
    pub tau: Vec<[f64; 3]>,
    /// The terms of the last control step.
    pub terms: Vec<Terms>,
    /// `||W||_F` after the last control step.
    pub w_norm: Vec<f64>,
    /// True filtered error `||s||` (world frame, the metrics' `lambda`).
    pub s_norm: Vec<f64>,
    /// Disturbance wrench applied during the last step, body frame.
    pub disturbance: Vec<[f64; 3]>,
}

/// Theorem 1 of the paper, eq. (31), evaluated from a run.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Theorem1 {
    /// `zeta W_max^2 / 4 / (D_qmin + Kd_min)`.
    pub bound: f64,
    /// Largest `||W||_F` of the run.
    pub w_max: f64,
    /// `zeta`.
    pub zeta: f64,
    /// Smallest eigenvalue of the nominal viscous friction ([`RigidModel::viscous_min`]).
    pub d_qmin: f64,
    /// Smallest entry of `Kd`.
    pub kd_min: f64,
    /// Measured ultimate `||s||` (max over the last 10 % of the run) is at or below `bound`.
    pub holds: bool,
}

/// What a run measured. Errors are `q_d - q` with the heading wrapped; "after" means
/// `t >= transient`; RMS are over physics steps.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Metrics {
    /// RMS of the position error `sqrt(ex^2 + ey^2)`, whole run, m.
    pub position_rms: f64,
    /// Max of the position error, whole run, m.
    pub position_max: f64,
    /// RMS of the position error after the transient, m.
    pub position_rms_after: f64,
    /// Max of the position error after the transient, m.
    pub position_max_after: f64,
    /// RMS heading error, whole run, rad.
    pub heading_rms: f64,
    /// RMS heading error after the transient, rad.
    pub heading_rms_after: f64,
    /// Max heading error after the transient, rad.
    pub heading_max_after: f64,
    /// Start of the "after" window, s.
    pub transient: f64,
    /// RMS of `||tau||` (commanded wrench, N and N m mixed as in the paper).
    pub wrench_rms: f64,
    /// RMS of each commanded wrench component `[N, N, N m]`.
    pub wrench_rms_axes: [f64; 3],
    /// `integral |tau_applied . v| dt`, J: mechanical work of the delivered body wrench.
    pub body_energy: f64,
    /// `integral sum_i |t_i w_i| dt`, J: work of the wheel motors.
    pub wheel_energy: f64,
    /// Fraction of physics steps whose wrench the allocation had to scale down.
    pub saturation_fraction: f64,
    /// Fraction of physics steps with at least one wheel at its traction limit.
    pub slip_fraction: f64,
    /// `||W||_F` at the end (0 without a network).
    pub final_w_norm: f64,
    /// Largest `||W||_F` of the run.
    pub w_max: f64,
    /// Awake neurons at the end (all `K` without dormancy, 0 without a network).
    pub awake: usize,
    /// Fewest awake neurons seen.
    pub awake_min: usize,
    /// Neurons in the network (0 without one).
    pub neurons: usize,
    /// Measured ultimate `||s||`: max over the last 10 % of the run (true state).
    pub ultimate_s: f64,
    /// Theorem 1's bound from the run (controllers with a network only).
    pub theorem1: Option<Theorem1>,
    /// Control steps the controller refused (non-finite measurement).
    pub rejected_steps: u64,
    /// Physics steps run.
    pub steps: u64,
    /// Control steps run.
    pub control_steps: u64,
}

/// A finished run.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Run {
    /// Scenario name.
    pub scenario: String,
    /// Controller name.
    pub controller: String,
    /// Seed used.
    pub seed: u64,
    /// Physics step, s.
    pub dt: f64,
    /// Control period, s.
    pub control_dt: f64,
    /// Simulated time, s.
    pub duration: f64,
    /// Recorded time series.
    pub series: Series,
    /// Metrics.
    pub metrics: Metrics,
}

/// Runs `scenario` with the built-in controller `controller` (see
/// [`controllers::CONTROLLERS`]).
pub fn run(scenario: &Scenario, controller: &str, opts: &RunOptions) -> Result<Run, ScenarioError> {
    let mut c = build_controller(scenario, controller)?;
    run_with(scenario, c.as_mut(), opts)
}

/// The built-in controller `controller` for `scenario` (its robot, friction, overrides and
/// control period).
pub fn build_controller(scenario: &Scenario, controller: &str) -> Result<Box<dyn Controller>, ScenarioError> {
    let robot = scenario.robot();
    Ok(controllers::build(controller, &Context::of(scenario, &robot))?)
}

/// Why a run with an [`Observer`] (a log, a progress bar) failed.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum RunError {
    /// The scenario, the controller or the options were refused, or the simulation failed.
    #[error(transparent)]
    Scenario(#[from] ScenarioError),
    /// An output (log, plot, metrics file) could not be written.
    #[error("cannot write `{}`: {reason}", path.display())]
    Output {
        /// The file or directory.
        path: PathBuf,
        /// What went wrong.
        reason: String,
        /// The underlying error (the file system's, the MCAP writer's), when there is one.
        #[source]
        source: Option<Box<dyn std::error::Error + Send + Sync + 'static>>,
    },
}

impl From<crate::output::OutputError> for RunError {
    fn from(e: crate::output::OutputError) -> Self {
        use crate::output::OutputError as E;
        let path = e.path().to_path_buf();
        match e {
            E::Io { source, .. } => Self::Output { path, reason: source.to_string(), source: Some(Box::new(source)) },
            e => {
                let text = e.to_string();
                let cut = format!("cannot write `{}`: ", path.display());
                let reason = text.split_once(&cut).map_or(text.clone(), |(_, r)| r.to_string());
                Self::Output { path, reason, source: Some(Box::new(e)) }
            }
        }
    }
}

impl RunError {
    /// An [`RunError::Output`] error for `path`, with no underlying error.
    pub fn output(path: impl Into<PathBuf>, reason: impl core::fmt::Display) -> Self {
        Self::Output { path: path.into(), reason: reason.to_string(), source: None }
    }

    /// An [`RunError::Output`] error for `path` caused by `source` (its message is the reason).
    pub fn io(path: impl Into<PathBuf>, source: impl std::error::Error + Send + Sync + 'static) -> Self {
        Self::Output { path: path.into(), reason: source.to_string(), source: Some(Box::new(source)) }
    }
}

/// What the runner shows an [`Observer`] after every physics step (and once at `t = 0`):
/// the plant's true state, the reference and the held command at the same instant.
#[derive(Clone, Copy, Debug)]
pub struct StepRecord<'s> {
    /// Physics steps done (0 before the first).
    pub step: u64,
    /// Time, s (`step * dt`).
    pub t: f64,
    /// The plant's true state after the step.
    pub state: &'s State,
    /// The reference at `t`.
    pub reference: &'s ReferenceSample,
    /// The command held during the step (zero before the first).
    pub command: &'s Command,
    /// A control step ran at the start of this physics step.
    pub control_step: bool,
    /// True filtered error `||s||` at `t` (world frame, the metrics' `lambda`).
    pub s_norm: f64,
}

/// Watches a run step by step without taking part in it: logs ([`crate::logging::McapLogger`]),
/// progress bars. The runner owns the loop ([`run_observed`]); an observer only reads
/// [`Simulation::record`], so every consumer sees the same steps the metrics saw.
pub trait Observer {
    /// Before the first step; [`Simulation::record`] is the state at `t = 0`.
    fn start(&mut self, _sim: &Simulation<'_>) -> Result<(), RunError> {
        Ok(())
    }
    /// After every physics step.
    fn step(&mut self, sim: &Simulation<'_>) -> Result<(), RunError>;
    /// After the last step, with the finished run.
    fn finish(&mut self, _run: &Run) -> Result<(), RunError> {
        Ok(())
    }
}

/// Two observers, in order (e.g. a log and a progress bar).
impl<A: Observer, B: Observer> Observer for (A, B) {
    fn start(&mut self, sim: &Simulation<'_>) -> Result<(), RunError> {
        self.0.start(sim)?;
        self.1.start(sim)
    }
    fn step(&mut self, sim: &Simulation<'_>) -> Result<(), RunError> {
        self.0.step(sim)?;
        self.1.step(sim)
    }
    fn finish(&mut self, run: &Run) -> Result<(), RunError> {
        self.0.finish(run)?;
        self.1.finish(run)
    }
}

/// Runs `scenario` with the built-in controller `controller`, showing every step to `obs`.
/// The run itself is the one [`run`] gives (bit-identical metrics and series).
pub fn run_observed(
    scenario: &Scenario,
    controller: &str,
    opts: &RunOptions,
    obs: &mut dyn Observer,
) -> Result<Run, RunError> {
    let mut c = build_controller(scenario, controller)?;
    run_observed_with(scenario, c.as_mut(), opts, obs)
}

/// Runs `scenario` with any controller (it is [`Controller::reset`] first), showing every
/// step to `obs`: [`run_with`] with an observer, so a controller built outside omr-sim
/// (the Python binding's `omr.Controller` of any size and scalar) is logged like a
/// built-in one. The run is the one [`run_with`] gives, bit for bit.
pub fn run_observed_with(
    scenario: &Scenario,
    ctrl: &mut dyn Controller,
    opts: &RunOptions,
    obs: &mut dyn Observer,
) -> Result<Run, RunError> {
    let mut sim = Simulation::new(scenario, ctrl, opts)?;
    obs.start(&sim)?;
    while !sim.done() {
        sim.step()?;
        obs.step(&sim)?;
    }
    let run = sim.finish()?;
    obs.finish(&run)?;
    Ok(run)
}

/// Runs `scenario` with any controller (it is [`Controller::reset`] first).
pub fn run_with(scenario: &Scenario, ctrl: &mut dyn Controller, opts: &RunOptions) -> Result<Run, ScenarioError> {
    let mut sim = Simulation::new(scenario, ctrl, opts)?;
    while !sim.done() {
        sim.step()?;
    }
    sim.finish()
}

/// A run in progress, one physics step at a time ([`run`] and [`run_with`] drive it to the end).
#[derive(Debug)]
pub struct Simulation<'a> {
    scenario: &'a Scenario,
    ctrl: &'a mut dyn Controller,
    plant: Plant,
    seed: u64,
    dt: f64,
    steps: u64,
    k: u64,
    schedule: Schedule,
    control_dt: f64,
    sample_every: u64,
    lam: Vector3<f64>,
    zeta: f64,
    kd_min: f64,
    transient: f64,
    ultimate_from: f64,
    neurons: usize,
    awake_min: usize,
    r: ReferenceSample,
    cmd: Command,
    acc: Accumulator,
    series: Series,
    control_step: bool,
    s_norm: f64,
}

impl<'a> Simulation<'a> {
    /// Validates, builds the plant at the start state and resets the controller.
    pub fn new(scenario: &'a Scenario, ctrl: &'a mut dyn Controller, opts: &RunOptions) -> Result<Self, ScenarioError> {
        scenario.validate()?;
        let seed = opts.seed.unwrap_or(scenario.seed);
        let dt = scenario.dt;
        let duration = match opts.duration {
            Some(d) if d.is_finite() && d > 0.0 => d.min(scenario.duration),
            Some(_) => return Err(ScenarioError::invalid("duration", "run duration must be positive")),
            None => scenario.duration,
        };
        if !(opts.sample_rate.is_finite() && opts.sample_rate >= 0.0) {
            return Err(ScenarioError::invalid("sample_rate", "must be finite and >= 0"));
        }
        let steps = ((duration / dt).round() as u64).max(1);
        let ratio = scenario.control_ratio() as u64;
        let sample_every =
            if opts.sample_rate > 0.0 { ((1.0 / (opts.sample_rate * dt)).round() as u64).max(1) } else { 0 };
        let samples = steps.checked_div(sample_every).map_or(0, |n| n + 1);
        if samples > 50_000_000 {
            return Err(ScenarioError::invalid("sample_rate", "more than 5e7 samples: lower the rate"));
        }
        let mut plant = Plant::new(scenario.robot(), scenario.plant_options(seed)).map_err(ScenarioError::Sim)?;
        let (q0, v0) = scenario.initial_state();
        plant.reset(&q0, &v0).map_err(ScenarioError::Sim)?;
        ctrl.reset();
        let base = controllers::configure(Config::paper(), &scenario.controller)?;
        let transient = match scenario.transient {
            Some(t) if t < duration => t,
            _ => 0.1 * duration,
        };
        let mut series = Series::default();
        let n = samples as usize;
        series.t.reserve_exact(n);
        series.q.reserve_exact(n);
        series.q_d.reserve_exact(n);
        series.tau.reserve_exact(n);
        series.terms.reserve_exact(n);
        series.w_norm.reserve_exact(n);
        series.s_norm.reserve_exact(n);
        series.disturbance.reserve_exact(n);
        let r = scenario.reference.at(0.0);
        let cmd = Command::default();
        let s0 = plant.state();
        let s_norm0 = s_norm(&s0.q, &s0.v, &r, &base.lam);
        if sample_every > 0 {
            let s = plant.state();
            record(&mut series, 0.0, &s.q, &r, &cmd, s_norm0, &Vector3::zeros());
        }
        let neurons = ctrl.neurons();
        Ok(Self {
            scenario,
            ctrl,
            plant,
            seed,
            dt,
            steps,
            k: 0,
            schedule: Schedule::new(&scenario.timing, seed, ratio, dt),
            control_dt: ratio as f64 * dt,
            sample_every,
            lam: base.lam,
            zeta: base.zeta,
            kd_min: base.kd.min(),
            transient,
            ultimate_from: 0.9 * duration,
            neurons,
            awake_min: usize::MAX,
            r,
            cmd,
            acc: Accumulator::default(),
            series,
            control_step: false,
            s_norm: s_norm0,
        })
    }

    /// Back to the start: plant at the start state (streams re-seeded), controller reset,
    /// metrics and series cleared. The run that follows is bit-identical to the first.
    pub fn restart(&mut self) -> Result<(), ScenarioError> {
        let (q0, v0) = self.scenario.initial_state();
        self.plant.reset(&q0, &v0).map_err(ScenarioError::Sim)?;
        self.ctrl.reset();
        self.k = 0;
        self.schedule = Schedule::new(&self.scenario.timing, self.seed, self.scenario.control_ratio() as u64, self.dt);
        self.awake_min = usize::MAX;
        self.r = self.scenario.reference.at(0.0);
        self.cmd = Command::default();
        self.acc = Accumulator::default();
        self.control_step = false;
        let s = self.plant.state();
        self.s_norm = s_norm(&s.q, &s.v, &self.r, &self.lam);
        let series = &mut self.series;
        for v in [&mut series.t, &mut series.w_norm, &mut series.s_norm] {
            v.clear();
        }
        for v in [&mut series.q, &mut series.q_d, &mut series.tau, &mut series.disturbance] {
            v.clear();
        }
        series.terms.clear();
        if self.sample_every > 0 {
            let s = self.plant.state();
            record(&mut self.series, 0.0, &s.q, &self.r, &self.cmd, self.s_norm, &Vector3::zeros());
        }
        Ok(())
    }

    /// All steps done.
    pub fn done(&self) -> bool {
        self.k >= self.steps
    }

    /// The plant.
    pub fn plant(&self) -> &Plant {
        &self.plant
    }

    /// The scenario being run.
    pub fn scenario(&self) -> &Scenario {
        self.scenario
    }

    /// The controller's name.
    pub fn controller_name(&self) -> &'static str {
        self.ctrl.name()
    }

    /// Seed of the disturbances and sensor noise.
    pub fn seed(&self) -> u64 {
        self.seed
    }

    /// Physics step, s.
    pub fn dt(&self) -> f64 {
        self.dt
    }

    /// Control period, s.
    pub fn control_dt(&self) -> f64 {
        self.control_dt
    }

    /// Physics steps the run will take.
    pub fn total_steps(&self) -> u64 {
        self.steps
    }

    /// The latest step (or the start state before the first step).
    pub fn record(&self) -> StepRecord<'_> {
        StepRecord {
            step: self.k,
            t: self.k as f64 * self.dt,
            state: self.plant.state(),
            reference: &self.r,
            command: &self.cmd,
            control_step: self.control_step,
            s_norm: self.s_norm,
        }
    }

    /// One physics step (and a control step when one is due). Past the end it does nothing.
    pub fn step(&mut self) -> Result<(), ScenarioError> {
        if self.done() {
            return Ok(());
        }
        let k = self.k;
        let acc = &mut self.acc;
        let due = self.schedule.due(k);
        self.control_step = due.is_some();
        if let Some(call) = due {
            // The call itself, then the repeated ones at the same instant (dt = 0): what the
            // last call returns is applied.
            for dt in core::iter::once(call.dt).chain(core::iter::repeat_n(0.0, call.repeats as usize)) {
                let mut cmd = self.ctrl.step(self.plant.measure(), &self.r, dt);
                if !cmd.tau.iter().all(|x| x.is_finite()) {
                    cmd.tau = Vector3::zeros();
                    cmd.terms.rejected = true;
                }
                acc.control_steps += 1;
                acc.rejected += cmd.terms.rejected as u64;
                acc.w_max = acc.w_max.max(cmd.terms.w_norm);
                if self.neurons > 0 {
                    self.awake_min = self.awake_min.min(cmd.terms.awake);
                }
                self.cmd = cmd;
            }
            // The command changes only here: so do the wheels its controller took out.
            self.plant.exclude_wheels(&self.cmd.excluded);
        }
        let cmd = &self.cmd;
        self.plant.step_wrench_with(&cmd.tau, &cmd.probe).map_err(ScenarioError::Sim)?;
        self.k = k + 1;
        let t = (k + 1) as f64 * self.dt;
        let r = self.scenario.reference.at(t);
        self.r = r;
        let s = self.plant.state();
        let mut e = r.q - s.q;
        e[2] = omr_core::wrap_angle(e[2]);
        let pos2 = e[0] * e[0] + e[1] * e[1];
        let sn = s_norm(&s.q, &s.v, &r, &self.lam);
        self.s_norm = sn;
        acc.pos2 += pos2;
        acc.head2 += e[2] * e[2];
        acc.pos_max = acc.pos_max.max(pos2);
        if t >= self.transient {
            acc.n_after += 1;
            acc.pos2_after += pos2;
            acc.head2_after += e[2] * e[2];
            acc.pos_max_after = acc.pos_max_after.max(pos2);
            acc.head_max_after = acc.head_max_after.max(e[2].abs());
        }
        if t >= self.ultimate_from {
            acc.ultimate = acc.ultimate.max(sn);
        }
        for a in 0..3 {
            acc.tau2[a] += cmd.tau[a] * cmd.tau[a];
        }
        let applied = cmd.tau * s.allocation_scale;
        acc.body_energy += applied.dot(&s.v).abs() * self.dt;
        let mut wheel_power = 0.0;
        let mut slipping = false;
        for w in s.wheels() {
            wheel_power += (w.torque * w.speed).abs();
            slipping |= w.slipping;
        }
        acc.wheel_energy += wheel_power * self.dt;
        acc.saturated += (s.allocation_scale < 1.0) as u64;
        acc.slipping += slipping as u64;
        if self.sample_every > 0 && (k + 1) % self.sample_every == 0 {
            record(&mut self.series, t, &s.q, &r, cmd, sn, &s.disturbance);
        }
        Ok(())
    }

    /// The metrics and series of the steps run so far.
    pub fn finish(self) -> Result<Run, ScenarioError> {
        let acc = &self.acc;
        let n = self.k.max(1) as f64;
        let after = acc.n_after.max(1) as f64;
        let tau_rms = [(acc.tau2[0] / n).sqrt(), (acc.tau2[1] / n).sqrt(), (acc.tau2[2] / n).sqrt()];
        let theorem1 = if self.neurons > 0 {
            let d_qmin = RigidModel::new(&self.scenario.robot(), self.scenario.friction)
                .map_err(ScenarioError::Sim)?
                .viscous_min();
            let bound = self.zeta * acc.w_max * acc.w_max / 4.0 / (d_qmin + self.kd_min);
            Some(Theorem1 {
                bound,
                w_max: acc.w_max,
                zeta: self.zeta,
                d_qmin,
                kd_min: self.kd_min,
                holds: acc.ultimate <= bound,
            })
        } else {
            None
        };
        let has_net = self.neurons > 0;
        let metrics = Metrics {
            position_rms: (acc.pos2 / n).sqrt(),
            position_max: acc.pos_max.sqrt(),
            position_rms_after: (acc.pos2_after / after).sqrt(),
            position_max_after: acc.pos_max_after.sqrt(),
            heading_rms: (acc.head2 / n).sqrt(),
            heading_rms_after: (acc.head2_after / after).sqrt(),
            heading_max_after: acc.head_max_after,
            transient: self.transient,
            wrench_rms: (tau_rms[0] * tau_rms[0] + tau_rms[1] * tau_rms[1] + tau_rms[2] * tau_rms[2]).sqrt(),
            wrench_rms_axes: tau_rms,
            body_energy: acc.body_energy,
            wheel_energy: acc.wheel_energy,
            saturation_fraction: acc.saturated as f64 / n,
            slip_fraction: acc.slipping as f64 / n,
            final_w_norm: self.cmd.terms.w_norm,
            w_max: acc.w_max,
            awake: if has_net { self.cmd.terms.awake } else { 0 },
            awake_min: if has_net && self.awake_min != usize::MAX { self.awake_min } else { 0 },
            neurons: self.neurons,
            ultimate_s: acc.ultimate,
            theorem1,
            rejected_steps: acc.rejected,
            steps: self.k,
            control_steps: acc.control_steps,
        };
        Ok(Run {
            scenario: self.scenario.name.clone(),
            controller: self.ctrl.name().to_string(),
            seed: self.seed,
            dt: self.dt,
            control_dt: self.control_dt,
            duration: self.k as f64 * self.dt,
            series: self.series,
            metrics,
        })
    }
}

#[derive(Debug, Default)]
struct Accumulator {
    pos2: f64,
    head2: f64,
    pos_max: f64,
    n_after: u64,
    pos2_after: f64,
    head2_after: f64,
    pos_max_after: f64,
    head_max_after: f64,
    ultimate: f64,
    tau2: [f64; 3],
    body_energy: f64,
    wheel_energy: f64,
    saturated: u64,
    slipping: u64,
    w_max: f64,
    rejected: u64,
    control_steps: u64,
}

/// `||s||` of the true state: `s = dq_d - J v + lambda e`, world frame (control-law.md
/// steps 1-3, omr-core's [`omr_core::Tracking`]).
#[inline]
fn s_norm(q: &Vector3<f64>, v: &Vector3<f64>, r: &ReferenceSample, lam: &Vector3<f64>) -> f64 {
    omr_core::norm3(&crate::controllers::tracking_unchecked(q, v, r, lam).0.s)
}

fn record(
    s: &mut Series,
    t: f64,
    q: &Vector3<f64>,
    r: &ReferenceSample,
    cmd: &Command,
    s_norm: f64,
    dist: &Vector3<f64>,
) {
    s.t.push(t);
    s.q.push((*q).into());
    s.q_d.push(r.q.into());
    s.tau.push(cmd.tau.into());
    s.terms.push(cmd.terms);
    s.w_norm.push(cmd.terms.w_norm);
    s.s_norm.push(s_norm);
    s.disturbance.push((*dist).into());
}
