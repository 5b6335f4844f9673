//! What every controller shares: the [`Controller`] trait, the [`Command`] it returns with
//! its [`Terms`], the [`Context`] it is built from, omr-core's input for a measurement, and
//! steps 1-5 of the law from a measurement.

use omr_core::nalgebra::Vector3;
use omr_core::{Input, Output, Real, Rotation, Tracking};
use serde::Serialize;

use crate::model::RigidModel;
use crate::reference::ReferenceSample;
use crate::robot::{MAX_WHEELS, Robot};
use crate::sensors::Measurement;

use super::error::BuildError;
use super::settings::ControllerSettings;

/// Each term of one control step, for logging. Terms a controller does not have are zero.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct Terms {
    /// Network output `W^T phi` (RBF controllers), N, N, N m, body frame.
    pub network: [f64; 3],
    /// Feedback `J^T Kd s`.
    pub feedback: [f64; 3],
    /// Robust term (RBF controllers).
    pub robust: [f64; 3],
    /// Parallel PD assist (`rbf` during the learning stage).
    pub pd: [f64; 3],
    /// Model feed-forward: `M dv_r + C(v) v_r + F(v_r)` (`ct`), the Coulomb rolling
    /// resistance `F_c(v_r)` (`rbf`).
    pub model: [f64; 3],
    /// Filtered error `s` the controller computed from its measurement, world frame.
    pub s: [f64; 3],
    /// `||W||_F` after the step (0 without a network).
    pub w_norm: f64,
    /// Awake neurons (0 without a network).
    pub awake: usize,
    /// The step was refused (non-finite measurement): the wrench is zero.
    pub rejected: bool,
    /// omr-core's fault bits ([`omr_core::Faults`]), 0 for the other controllers.
    pub faults: u16,
}

/// What one control step commands.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Command {
    /// Body wrench `[Fx, Fy, Mz]`, N, N, N m.
    pub tau: Vector3<f64>,
    /// Its terms.
    pub terms: Terms,
    /// Wheels the controller has taken out of the allocation (a failure its wheel monitor
    /// detected, omr-core's [`omr_core::WheelMonitor`]); the runner passes them to
    /// [`Plant::exclude_wheels`](crate::Plant::exclude_wheels). All `false` for controllers
    /// without a monitor.
    pub excluded: [bool; MAX_WHEELS],
    /// Wheel torques added to the allocation of `tau`, N m: the wheel monitor's null-space
    /// probe (omr-core's [`WheelMonitor::probe`](omr_core::WheelMonitor::probe)), which the
    /// body does not feel. The runner passes them to
    /// [`Plant::step_wrench_with`](crate::Plant::step_wrench_with). All zero for
    /// controllers without a monitor.
    pub probe: [f64; MAX_WHEELS],
}

impl Command {
    /// The command of one omr-core step, every term copied for logging (the RBF
    /// controllers here and any omr-core controller driven through [`run_with`](crate::run_with)).
    /// Generic over the scalar so that f32 controllers report the same way.
    pub fn from_output<T: Real>(o: &Output<T>) -> Self {
        let a = |v: &Vector3<T>| [v[0].to_f64(), v[1].to_f64(), v[2].to_f64()];
        let terms = Terms {
            network: a(&o.network),
            feedback: a(&o.feedback),
            robust: a(&o.robust),
            pd: a(&o.pd),
            model: a(&o.model),
            s: a(&o.s),
            w_norm: o.w_norm.to_f64(),
            awake: o.awake,
            rejected: o.faults.is_rejected(),
            faults: o.faults.bits(),
        };
        Self { tau: Vector3::from(a(&o.tau)), terms, excluded: [false; MAX_WHEELS], probe: [0.0; MAX_WHEELS] }
    }
}

/// omr-core's input for a measurement and the reference at the same instant (rounded
/// once for an f32 controller).
pub fn core_input<T: Real>(meas: &Measurement, r: &ReferenceSample) -> Input<T> {
    let c = |v: &Vector3<f64>| v.map(T::of);
    Input { q: c(&meas.q), v: c(&meas.v), q_d: c(&r.q), dq_d: c(&r.dq), ddq_d: c(&r.ddq) }
}

/// A controller: measurement and reference in, body wrench out.
pub trait Controller: Send + core::fmt::Debug {
    /// Its name (one of [`CONTROLLERS`](super::CONTROLLERS) for the built-in ones).
    fn name(&self) -> &'static str;
    /// Back to the state it was built in (adapted weights, clocks).
    fn reset(&mut self);
    /// One control step over `dt` seconds.
    fn step(&mut self, meas: &Measurement, reference: &ReferenceSample, dt: f64) -> Command;
    /// The wrench the plant is sent when a caller adds `extra` (N, N, N m) to `cmd`, this
    /// period's command from [`step`](Self::step), before the plant applies it (the residual
    /// Gymnasium environment: the agent's action): `cmd.tau + extra`. A controller that
    /// keeps a record of the wheel torques it sends (`rbf`'s wheel monitor) re-derives that
    /// record from the sum, so that the addition does not read as a wheel fault; `cmd`'s
    /// probe goes out unchanged.
    fn sent_with(&mut self, cmd: &Command, extra: &Vector3<f64>) -> Vector3<f64> {
        cmd.tau + extra
    }
    /// Neurons in its network, 0 without one.
    fn neurons(&self) -> usize {
        0
    }
}

/// Everything a controller may be built from.
#[derive(Clone, Copy, Debug)]
pub struct Context<'a> {
    /// The robot at the start of the run (its nominal parameters).
    pub robot: &'a Robot,
    /// Whether the plant runs the wheel-ground model (`false`: ideal wheels).
    pub friction: bool,
    /// Gains and other overrides from the scenario.
    pub settings: &'a ControllerSettings,
    /// Control period, s.
    pub dt: f64,
}

/// Steps 1-5 of control-law.md from a measurement: omr-core's [`Tracking`] (the errors
/// `e`, `de`, `s` and the virtual reference), with the rotation `J(phi)` of the measured
/// heading, whose `sin` and `cos` come from the host's math library. `None` for a
/// non-finite measurement.
pub(crate) fn tracking(
    q: &Vector3<f64>,
    v: &Vector3<f64>,
    r: &ReferenceSample,
    lam: &Vector3<f64>,
) -> Option<(Tracking<f64>, Rotation<f64>)> {
    if !(q.iter().chain(v.iter()).all(|x| x.is_finite())) {
        return None;
    }
    Some(tracking_unchecked(q, v, r, lam))
}

/// [`tracking`] without the check: non-finite measurements give non-finite results.
pub(crate) fn tracking_unchecked(
    q: &Vector3<f64>,
    v: &Vector3<f64>,
    r: &ReferenceSample,
    lam: &Vector3<f64>,
) -> (Tracking<f64>, Rotation<f64>) {
    let (sin, cos) = q[2].sin_cos();
    let rot = Rotation { sin, cos };
    let input = Input { q: *q, v: *v, q_d: r.q, dq_d: r.dq, ddq_d: r.ddq };
    (Tracking::new(&rot, &input, lam), rot)
}

/// The nominal model the model-based parts use (see [`crate::model`]).
pub(crate) fn nominal(ctx: &Context<'_>) -> Result<RigidModel, BuildError> {
    RigidModel::new(ctx.robot, ctx.friction).map_err(BuildError::Sim)
}
