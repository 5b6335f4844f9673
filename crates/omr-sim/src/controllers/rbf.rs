//! `rbf`: the improved controller (the default), omr-core's `Config::improved()` with
//! [`NEURONS`] = 25 neurons: leak toward the prior, parallel PD assist in the learning
//! stage, divergence monitor, dormant neurons, a 0.01 m/s boundary layer, stepped through
//! omr-core's `step_with_model` with the robot's wheel layout and torque limit, so that
//! learning is held while the wheels saturate (anti-windup), and with the nominal Coulomb
//! rolling resistance added to the wrench.
//!
//! **The Coulomb term** (`controller.coulomb_model`, default on). The wheels' rolling
//! resistance `F_c(v) = sum_i b_i c_i tanh(b_i . v / v_smooth)` ([`RigidModel::coulomb`],
//! about 18 N on the walker) switches sign within `v_smooth` = 0.01 m/s of each wheel's
//! ground speed reversing: a hundred times narrower than the network's neurons (width 1 on
//! inputs scaled to 1 m/s), so the network cannot represent it and relearned it through the
//! error after every velocity reversal, which left `rbf` behind computed torque (`ct`, which
//! has it exactly) on figure-eight and paper-fig5. The nominal term at the virtual reference
//! `v_r` is now added to the wrench (as `ct` adds `F(v_r)`), and the network learns what is
//! left, which is smooth. Measured in docs/results.md, "Learning against the model" (`omr-sim
//! report`): `rbf` at or below `ct` on every built-in scenario.
//!
//! **Why the anti-windup.** Stepped with the plain `step`, the controller never learns that
//! its wrench is being scaled down, and on `wheel-fault` (a wheel locked at 70 s) the
//! weights wound up: RMS wrench 492 N (the walker's four wheels deliver at most
//! `4 x 7 N m / 0.0762 m = 367 N` together), 26 % of the steps saturated, `||W||_F` from 457
//! to 578. Through `step_with_wheels`: 98 N, 21 %, at most 460 (BENCHMARKS.md, "Closed-loop
//! simulation"); `tests/it/regression_wheel_fault_windup.rs`. `w_max` stays infinite: the
//! prior alone has `||W_A||_F = 457` (large weights of opposite signs on overlapping
//! neurons), so a bound derived from the force range (`||W|| <= ||W_A|| + 367`, what one
//! fully active neuron could add) would sit far above anything the anti-windup lets the
//! weights reach and change nothing.
//!
//! **A reported wheel failure.** When a sensor frame flags a wheel as failed
//! (`Measurement::wheel_ok`, a motor driver's report), the anti-windup's layout drops that
//! wheel too (omr-core's `WheelLayout::with_available`), the same allocation the plant
//! switches to, so that saturation is judged on the wheels that still drive.
//!
//! **An unreported wheel failure** (`controller.monitor`, on by default): omr-core's
//! `WheelMonitor` on the nominal model ([`super::monitor`]); a wheel it declares failed
//! leaves this allocation and the plant's (`Command::excluded`), as a report would. Its
//! null-space probe rides on the wheel torques (`Command::probe`).
//!
//! **The prior (NN-A), the paper's offline stage.** Before the run, a 25-neuron network is
//! fitted with omr-core's [`omr_core::fit::fit`] to inverse-dynamics samples of the
//! robot's *nominal* model: mass and inertia (payload and reflected wheel inertia included,
//! [`RigidModel`]) and a nominal viscous friction, the viscous part `D` of the
//! wheel-ground losses, *not* the Coulomb rolling resistance (added as a model term instead,
//! above) and nothing the scenario does
//! (floor, events, disturbances): what a designer knows from a datasheet. The online
//! network B starts as a copy of it and learns the rest. The samples are
//! `X = [dv, v, v, q]` with `tau = M dv + C(v) v + D v`, drawn uniformly within
//! [`PRIOR_SPEED`] and [`PRIOR_ACCELERATION`] (`q = 0`: its scale is 0); centers by k-means++
//! on the scaled samples and [`PRIOR_LLOYD`] Lloyd iterations, widths `Config::width` (1, the
//! paper), ridge least squares and [`PRIOR_EPOCHS`] gradient epochs on [`PRIOR_SAMPLES`]
//! samples. It takes 15-20 ms and is cached per robot and input scale within the process,
//! so a batch of runs pays it once. The normalized fit error is 0.0145 for the walker
//! (0.0141 youbot, 0.0125 ROSbot XL; the paper's target is 0.01).
//!
//! **Input scaling.** The network sees `x = X * input_scale`. Defaults: the velocities
//! over [`VELOCITY_SCALE`], the accelerations over [`ACCELERATION_SCALE`]
//! ([`ControllerSettings::velocity_scale`], [`ControllerSettings::acceleration_scale`]) and
//! the pose dropped (scale 0): the dynamics of a robot on a flat floor do not depend on
//! where it is, a run 20 m from the origin would otherwise put every neuron out of reach,
//! and a center coordinate for an input that is always 0 only scales every activation down.
//! See the crate docs ("Controllers") for what the scaling and the centers do to tracking.

use std::sync::Mutex;

use omr_core::fit::{CenterInit, FitOptions, FitReport, WidthInit, fit, scratch_len};
use omr_core::nalgebra::{SVector, Vector3};
use omr_core::network::{INPUTS, Network};
use omr_core::{Config, Tracking};

use super::common::{Command, Context, Controller, core_input, nominal};
use super::error::BuildError;
use super::monitor::{AnyMonitor, MONITOR_DISTURBANCE};
use super::settings::{ControllerSettings, configure};
use crate::model::RigidModel;
use crate::random::{stream_rng, uniform};
use crate::reference::ReferenceSample;
use crate::robot::{AnyLayout, Layout, MAX_WHEELS};
use crate::sensors::{FrameStatus, Measurement};

/// Neurons of the RBF controllers (the paper's 25).
pub const NEURONS: usize = 25;

/// Inverse-dynamics samples of the offline fit.
pub const PRIOR_SAMPLES: usize = 400;

/// Gradient epochs of the offline fit after the least-squares weights.
pub const PRIOR_EPOCHS: usize = 20;

/// Lloyd iterations after the k-means++ seeding of the prior's centers.
pub const PRIOR_LLOYD: usize = 10;

/// Default speed scale `[m/s, m/s, rad/s]` of the network inputs.
pub const VELOCITY_SCALE: [f64; 3] = [1.0, 1.0, 1.0];

/// Default acceleration scale `[m/s^2, m/s^2, rad/s^2]` of the network inputs.
pub const ACCELERATION_SCALE: [f64; 3] = [1.0, 1.0, 1.0];

/// The box the offline samples are drawn from: speeds within `[m/s, m/s, rad/s]`.
pub const PRIOR_SPEED: [f64; 3] = [0.5, 0.5, 0.5];

/// ... and accelerations within `[m/s^2, m/s^2, rad/s^2]`.
pub const PRIOR_ACCELERATION: [f64; 3] = [0.5, 0.5, 0.5];

type Net = omr_core::Controller<f64, NEURONS>;

/// The improved RBF controller.
#[derive(Clone, Debug)]
pub struct Rbf {
    ctrl: Net,
    initial: Net,
    report: FitReport<f64>,
    /// The robot's wheels and torque limit, for the anti-windup of `step_with_wheels`,
    /// without the wheels reported failed ...
    wheels: AnyLayout,
    /// ... which are the `false` entries here; and the layout with every wheel.
    wheel_ok: [bool; MAX_WHEELS],
    all_wheels: AnyLayout,
    /// The wheel monitor (`controller.monitor`, on by default): a failure nobody reports,
    /// detected from the body's momentum (see [`super::monitor`]) ...
    monitor: Option<AnyMonitor>,
    /// ... fed the torques the last step's allocation commanded.
    torques: [f64; MAX_WHEELS],
    /// Whether the last step ran (`dt > 0`): only then are its torques the monitor's record.
    stepped: bool,
    /// The nominal model, whose Coulomb rolling resistance at `v_r` is added to the wrench
    /// (omr-core's `step_with_model`): the part the network's smooth neurons cannot learn.
    /// `None` with `controller.coulomb_model = false`.
    coulomb: Option<RigidModel>,
}

impl Rbf {
    /// Fits (or takes from the cache) the prior and builds the controller.
    pub fn new(ctx: &Context<'_>) -> Result<Self, BuildError> {
        Self::variant(ctx, |_| {}, true)
    }

    /// The controller with its config edited after the scenario's overrides (`edit`) and,
    /// with `pretrained = false`, without the offline prior: the network then starts from
    /// omr-core's random centers and zero weights, as `rbf-paper` does, and the leak (if
    /// kept) pulls toward zero. This is what the ablation of `omr-sim report` switches the
    /// improvements off with, one at a time; [`Rbf::new`] is `variant(ctx, |_| {}, true)`.
    pub fn variant(
        ctx: &Context<'_>,
        edit: impl FnOnce(&mut Config<f64>),
        pretrained: bool,
    ) -> Result<Self, BuildError> {
        let mut config = configure(Config::improved(), ctx.settings)?;
        config.input_scale = input_scale(ctx.settings, true);
        edit(&mut config);
        config.validate().map_err(|e| BuildError::invalid(format!("controller.{}", e.field()), e.to_string()))?;
        let model = nominal(ctx)?;
        let (prior, report) = prior(&model, &config.input_scale, config.width, config.seed)?;
        let ctrl = if pretrained { Net::from_prior(config, prior) } else { Net::new(config) }
            .map_err(|e| BuildError::invalid(format!("controller.{}", e.field()), e.to_string()))?;
        let wheels = Layout::new(ctx.robot).map_err(BuildError::Sim)?.core;
        let monitor = if ctx.settings.monitor.unwrap_or(true) {
            let d = ctx.settings.monitor_disturbance.unwrap_or(MONITOR_DISTURBANCE);
            Some(AnyMonitor::new(ctx.robot, &model, ctx.friction, &wheels, d)?)
        } else {
            None
        };
        Ok(Self {
            initial: ctrl.clone(),
            ctrl,
            report,
            wheels,
            wheel_ok: [true; MAX_WHEELS],
            all_wheels: wheels,
            monitor,
            torques: [0.0; MAX_WHEELS],
            stepped: false,
            coulomb: ctx.settings.coulomb_model.unwrap_or(true).then_some(model),
        })
    }

    /// How well the prior fits the nominal model.
    pub fn fit_report(&self) -> &FitReport<f64> {
        &self.report
    }

    /// The omr-core controller inside.
    pub fn inner(&self) -> &Net {
        &self.ctrl
    }
}

impl Controller for Rbf {
    fn name(&self) -> &'static str {
        "rbf"
    }

    fn reset(&mut self) {
        self.ctrl = self.initial.clone();
        self.wheels = self.all_wheels;
        self.wheel_ok = [true; MAX_WHEELS];
        if let Some(m) = &mut self.monitor {
            m.reset();
        }
        self.torques = [0.0; MAX_WHEELS];
        self.stepped = false;
    }

    fn step(&mut self, meas: &Measurement, reference: &ReferenceSample, dt: f64) -> Command {
        let mut changed = false;
        if meas.status == FrameStatus::Fresh && meas.wheel_ok != self.wheel_ok {
            self.wheel_ok = meas.wheel_ok;
            changed = true;
        }
        let mut detected = [false; MAX_WHEELS];
        if let Some(m) = &mut self.monitor {
            changed |= m.update(meas, &self.torques, dt).is_some();
            detected = m.failed();
        }
        if changed {
            // The plant keeps every wheel when the rest cannot do the job; so does this.
            let available = core::array::from_fn(|i| self.wheel_ok[i] && !detected[i]);
            self.wheels = self.all_wheels.with_available(&available).unwrap_or(self.all_wheels);
        }
        let coulomb = self.coulomb.as_ref();
        let model = |tr: &Tracking<f64>| coulomb.map_or_else(Vector3::zeros, |m| m.coulomb(&tr.v_r));
        let (mut cmd, torques) = step_wheels(&mut self.ctrl, meas, reference, dt, &self.wheels, model);
        // The monitor's probe rides on the allocation; the monitor is told what was sent.
        let sent = self.monitor.as_ref().map_or(torques, |m| m.probe(&self.wheels, &torques));
        for ((p, s), t) in cmd.probe.iter_mut().zip(sent.iter()).zip(torques.iter()) {
            *p = s - t;
        }
        self.stepped = dt > 0.0;
        if self.stepped {
            self.torques = sent;
        }
        cmd.excluded = detected;
        cmd
    }

    fn sent_with(&mut self, cmd: &Command, extra: &Vector3<f64>) -> Vector3<f64> {
        let tau = cmd.tau + extra;
        // Nothing added, nothing to re-derive (and the record stays the step's own bits).
        if self.monitor.is_none() || !self.stepped || *extra == Vector3::zeros() {
            return tau;
        }
        // The plant allocates the sum (the same allocation) and adds the probe to it. The
        // probe stays the one made for the controller's own torques: re-made on the sum, its
        // side would follow an exploring agent's every sign change, and the dead wheel's
        // missing force with it (an unreported dead wheel under a random residual of 5-10 %
        // of the wheels' limit was found 67-693 ms after the failure, against 53-74 ms so).
        let mut torques = [0.0; MAX_WHEELS];
        self.wheels.allocate(&tau, &mut torques);
        for ((r, t), p) in self.torques.iter_mut().zip(torques.iter()).zip(cmd.probe.iter()) {
            *r = t + p;
        }
        tau
    }

    fn neurons(&self) -> usize {
        NEURONS
    }
}

/// One omr-core step without wheels (`rbf-paper`: the paper's law as written), the terms
/// copied out.
pub(crate) fn step_core(c: &mut Net, meas: &Measurement, r: &ReferenceSample, dt: f64) -> Command {
    Command::from_output(&c.step(&core_input(meas, r), dt))
}

/// One omr-core step through `step_with_model` with the terms copied out: `model` (the
/// known part of the plant) is added to the wrench, and the allocation is the one the
/// plant makes of the sum (omr-core's `allocate` with the robot's nominal layout and torque
/// limit); when it saturates, the next step holds the learning that would deepen the
/// saturation (anti-windup). What a wheel fault does to the wheels the controller does not
/// know.
fn step_wheels(
    c: &mut Net,
    meas: &Measurement,
    r: &ReferenceSample,
    dt: f64,
    wheels: &AnyLayout,
    model: impl FnOnce(&Tracking<f64>) -> Vector3<f64>,
) -> (Command, [f64; MAX_WHEELS]) {
    let input = core_input(meas, r);
    let mut torques = [0.0; MAX_WHEELS];
    let o = match wheels {
        AnyLayout::W3(l) => with(c.step_with_model(&input, dt, l, model), &mut torques),
        AnyLayout::W4(l) => with(c.step_with_model(&input, dt, l, model), &mut torques),
        AnyLayout::W5(l) => with(c.step_with_model(&input, dt, l, model), &mut torques),
        AnyLayout::W6(l) => with(c.step_with_model(&input, dt, l, model), &mut torques),
    };
    (Command::from_output(&o), torques)
}

/// The output of a `step_with_model`, its allocation's torques copied into `torques`.
fn with<const N: usize>(
    (o, a): (omr_core::Output<f64>, omr_core::Allocation<f64, N>),
    torques: &mut [f64; MAX_WHEELS],
) -> omr_core::Output<f64> {
    for (t, x) in torques.iter_mut().zip(a.torques.iter()) {
        *t = *x;
    }
    o
}

/// The network input scale: `input_scale` if given, else (with `scaled`) velocities and
/// accelerations over their scales and the pose dropped, or (without) all ones.
pub(crate) fn input_scale(s: &ControllerSettings, scaled: bool) -> SVector<f64, INPUTS> {
    if let Some(x) = s.input_scale {
        return SVector::from_column_slice(&x);
    }
    if !scaled && s.velocity_scale.is_none() && s.acceleration_scale.is_none() {
        return SVector::repeat(1.0);
    }
    let v = s.velocity_scale.unwrap_or(VELOCITY_SCALE);
    let a = s.acceleration_scale.unwrap_or(ACCELERATION_SCALE);
    let mut x = SVector::zeros();
    for k in 0..3 {
        x[k] = 1.0 / a[k];
        x[3 + k] = 1.0 / v[k];
        x[6 + k] = 1.0 / v[k];
    }
    x
}

/// Priors kept in the process-wide cache (the oldest goes first).
const PRIOR_CACHE: usize = 32;

type CacheEntry = (String, Network<f64, NEURONS>, FitReport<f64>);
static PRIORS: Mutex<Vec<CacheEntry>> = Mutex::new(Vec::new());

/// The offline fit of NN-A on the nominal model (see the module docs), cached.
pub(crate) fn prior(
    model: &RigidModel,
    scale: &SVector<f64, INPUTS>,
    width: f64,
    seed: u64,
) -> Result<(Network<f64, NEURONS>, FitReport<f64>), BuildError> {
    // Debug formatting of f64 round-trips exactly: equal keys mean equal inputs.
    let key = format!("{model:?} {scale:?} {width:?} {seed}");
    if let Ok(cache) = PRIORS.lock() {
        if let Some((_, net, rep)) = cache.iter().find(|(k, _, _)| *k == key) {
            return Ok((net.clone(), *rep));
        }
    }
    let mut rng = stream_rng(seed, 0xF17_0000);
    let mut xs = Vec::with_capacity(PRIOR_SAMPLES);
    let mut taus = Vec::with_capacity(PRIOR_SAMPLES);
    for _ in 0..PRIOR_SAMPLES {
        let mut dv = Vector3::zeros();
        let mut v = Vector3::zeros();
        for k in 0..3 {
            dv[k] = (2.0 * uniform(&mut rng) - 1.0) * PRIOR_ACCELERATION[k];
            v[k] = (2.0 * uniform(&mut rng) - 1.0) * PRIOR_SPEED[k];
        }
        let tau = model.mass_matrix * dv + model.coriolis(&v, &v) + model.viscous * v;
        let mut x = [0.0; INPUTS];
        for k in 0..3 {
            x[k] = dv[k];
            x[3 + k] = v[k];
            x[6 + k] = v[k];
        }
        xs.push(x);
        taus.push([tau[0], tau[1], tau[2]]);
    }
    let opts = FitOptions {
        centers: CenterInit::KMeansPlusPlus { seed, iterations: PRIOR_LLOYD },
        widths: WidthInit::Fixed(width),
        input_scale: *scale,
        max_epochs: PRIOR_EPOCHS,
        ..FitOptions::default()
    };
    let mut scratch = vec![0.0; scratch_len(NEURONS)];
    let (net, report) = fit::<f64, NEURONS>(&xs, &taus, &opts, &mut scratch, |_, _| {})
        .map_err(|e| BuildError::invalid("controller", format!("offline fit of the prior failed: {e}")))?;
    if let Ok(mut cache) = PRIORS.lock() {
        if cache.len() >= PRIOR_CACHE {
            cache.remove(0);
        }
        cache.push((key, net.clone(), report));
    }
    Ok((net, report))
}
