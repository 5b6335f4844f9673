//! What a plant reports after each step: [`State`], with a [`WheelState`] per wheel and
//! the [`PayloadState`]. Plain data; the plant fills it (`Plant::refresh_state`).

use omr_core::nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use crate::disturbance::WheelFault;
use crate::robot::MAX_WHEELS;

/// One wheel's state after a step.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct WheelState {
    /// Torque commanded, N m.
    pub command: f64,
    /// Torque the motor delivered (limits, speed envelope, lag, faults applied), N m.
    pub torque: f64,
    /// Wheel speed, rad/s.
    pub speed: f64,
    /// Wheel angle, rad (integral of the speed).
    pub angle: f64,
    /// Slip: rim speed minus the ground speed along the drive direction (rim units), m/s.
    pub slip: f64,
    /// The traction force was at its friction limit during the step.
    pub slipping: bool,
    /// Normal load, N.
    pub normal: f64,
    /// Friction coefficient under the wheel (floor regions applied).
    pub mu: f64,
    /// Rim force the ground exerted through the wheel (`f` in omr-core's convention), N.
    pub force: f64,
    /// Fault.
    pub fault: WheelFault,
    /// The fault has been reported: the allocation leaves the wheel out.
    pub reported: bool,
}

/// The payload's state.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct PayloadState {
    /// Pose of its center of mass, world frame.
    pub q: Vector3<f64>,
    /// Position of its center of mass in the chassis frame, m.
    pub offset: [f64; 2],
    /// Mass, kg.
    pub mass: f64,
}

/// The plant's true state.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct State {
    /// Time, s.
    pub t: f64,
    /// Steps since the last reset.
    pub step: u64,
    /// Pose `[x, y, phi]`, world frame, heading unwrapped (continuous).
    pub q: Vector3<f64>,
    /// Body velocity `[vx, vy, omega]` of the chassis center, chassis frame.
    pub v: Vector3<f64>,
    /// Wheel states (first `wheel_count`).
    pub wheels: [WheelState; MAX_WHEELS],
    /// Number of wheels.
    pub wheel_count: usize,
    /// Disturbance wrench applied during the last step, chassis frame.
    pub disturbance: Vector3<f64>,
    /// Wrench the wheel-ground contacts exerted during the last step (traction, rolling and
    /// roller losses), chassis frame.
    pub wheel_wrench: Vector3<f64>,
    /// Scale of the last wrench allocation (1: none; see [`Plant::step_wrench`](crate::Plant::step_wrench)).
    pub allocation_scale: f64,
    /// The center of mass is outside what the wheels can carry (some normal load clamped to 0).
    pub tipping: bool,
    /// The payload, if one rides.
    pub payload: Option<PayloadState>,
}

impl State {
    /// The wheels, `wheel_count` of them.
    pub fn wheels(&self) -> &[WheelState] {
        &self.wheels[..self.wheel_count]
    }

    /// At rest at the origin, no wheels yet: what a plant holds before its first reset.
    pub(crate) fn zero() -> Self {
        Self {
            t: 0.0,
            step: 0,
            q: Vector3::zeros(),
            v: Vector3::zeros(),
            wheels: [WheelState::default(); MAX_WHEELS],
            wheel_count: 0,
            disturbance: Vector3::zeros(),
            wheel_wrench: Vector3::zeros(),
            allocation_scale: 1.0,
            tipping: false,
            payload: None,
        }
    }
}
