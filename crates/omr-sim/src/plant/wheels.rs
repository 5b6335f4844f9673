//! The wheels' own state between steps: speed, angle, delivered torque, rim force, fault and
//! whether the fault has been reported. The traction solve ([`super::traction`]) reads and
//! advances it; [`super::State`] is the copy the plant reports.

use serde::{Deserialize, Serialize};

use crate::disturbance::WheelFault;
use crate::robot::MAX_WHEELS;

/// Per wheel, the first `n` of each array in use.
#[derive(Clone, Copy, Debug, Serialize, Deserialize)]
pub(crate) struct Wheels {
    /// Wheel speed, rad/s.
    pub w: [f64; MAX_WHEELS],
    /// Wheel angle, rad.
    pub angle: [f64; MAX_WHEELS],
    /// Torque the motor delivers, N m (the lag's state).
    pub torque: [f64; MAX_WHEELS],
    /// Rim force of the last step, N (also the traction solve's warm start).
    pub force: [f64; MAX_WHEELS],
    /// Each wheel's fault.
    pub faults: [WheelFault; MAX_WHEELS],
    /// Faults the motor drivers have reported.
    pub reported: [bool; MAX_WHEELS],
    /// Wheels the controller took out of the allocation itself (a failure its monitor
    /// detected, [`Plant::exclude_wheels`](crate::Plant::exclude_wheels)).
    #[serde(default)]
    pub excluded: [bool; MAX_WHEELS],
}

impl Wheels {
    /// At rest, healthy, nothing reported.
    pub(crate) fn new() -> Self {
        Self {
            w: [0.0; MAX_WHEELS],
            angle: [0.0; MAX_WHEELS],
            torque: [0.0; MAX_WHEELS],
            force: [0.0; MAX_WHEELS],
            faults: [WheelFault::None; MAX_WHEELS],
            reported: [false; MAX_WHEELS],
            excluded: [false; MAX_WHEELS],
        }
    }

    /// The wheels the allocation may use: neither reported nor excluded.
    pub(crate) fn available(&self) -> [bool; MAX_WHEELS] {
        core::array::from_fn(|i| !(self.reported[i] || self.excluded[i]))
    }
}
