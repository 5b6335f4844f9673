//! The `rbf` controller's wheel monitor: omr-core's [`WheelMonitor`] for the robot's
//! wheel count, configured from the robot's *nominal* model (what a designer knows: mass,
//! inertia, wheel inertia, the viscous losses and the rolling resistance of the datasheet),
//! fed with what the robot measures (body velocity and encoder speeds) and the torques the
//! controller's own allocation commanded. When it declares a wheel failed, `rbf` takes the
//! wheel out of its allocation and out of the plant's (`Command::excluded`), as a driver's
//! report would.

use omr_core::nalgebra::{Matrix3, SVector, Vector3};
use omr_core::{MonitorConfig, WheelLayout, WheelMonitor};

use super::error::BuildError;
use crate::model::RigidModel;
use crate::robot::{AnyLayout, MAX_WHEELS, Robot};
use crate::sensors::{FrameStatus, Measurement};

/// The disturbance box the monitor assumes when the scenario's settings do not give one
/// (`controller.monitor_disturbance`): the paper's fig. 4 bound, N, N, N m.
pub const MONITOR_DISTURBANCE: [f64; 3] = [3.0, 3.0, 2.0];

/// The monitor's configuration for `robot` (`layout`, every wheel) on its nominal `model`
/// (`friction`: whether the plant runs the wheel-ground model) and the disturbance box
/// `disturbance` (N, N, N m): mass and yaw inertia without the wheels' spin, the wheels'
/// spin inertia, the viscous matrix, the mean rolling resistance and its smoothing speed.
pub fn monitor_config<const N: usize>(
    robot: &Robot,
    model: &RigidModel,
    friction: bool,
    layout: &WheelLayout<f64, N>,
    disturbance: [f64; 3],
) -> MonitorConfig<f64> {
    let j = if friction { robot.wheel.inertia } else { 0.0 };
    let r = robot.wheel.radius;
    // `M` of the model less the wheels' reflected spin inertia (the monitor adds the
    // wheels' momentum from the encoders).
    let spin = |b: &Vector3<f64>| b * b.transpose() * (j / (r * r));
    let reflected: Matrix3<f64> = layout.matrix().column_iter().map(|c| spin(&c.into_owned())).sum();
    let chassis = model.mass_matrix - reflected;
    let rr = model.rolling_resistance();
    let mut config = MonitorConfig::new(chassis[(0, 0)], chassis[(2, 2)]);
    config.wheel_inertia = j;
    config.viscous = model.viscous;
    config.rolling_resistance = if rr.is_empty() { 0.0 } else { rr.iter().sum::<f64>() / rr.len() as f64 };
    config.rolling_speed = model.rolling_speed();
    config.disturbance = Vector3::from(disturbance);
    config
}

/// omr-core's monitor for 3 to 6 wheels.
#[derive(Clone, Copy, Debug)]
pub(crate) enum AnyMonitor {
    W3(WheelMonitor<f64, 3>),
    W4(WheelMonitor<f64, 4>),
    W5(WheelMonitor<f64, 5>),
    W6(WheelMonitor<f64, 6>),
}

impl AnyMonitor {
    /// The monitor of `robot`'s wheels (`layout`, every wheel) on its nominal `model`
    /// (`friction`: whether the plant runs the wheel-ground model).
    pub fn new(
        robot: &Robot,
        model: &RigidModel,
        friction: bool,
        layout: &AnyLayout,
        disturbance: [f64; 3],
    ) -> Result<Self, BuildError> {
        let bad = |e: omr_core::MonitorError| {
            BuildError::invalid(format!("controller.monitor ({})", e.field()), e.to_string())
        };
        fn make<const N: usize>(
            robot: &Robot,
            model: &RigidModel,
            friction: bool,
            l: &WheelLayout<f64, N>,
            d: [f64; 3],
        ) -> Result<WheelMonitor<f64, N>, omr_core::MonitorError> {
            WheelMonitor::new(monitor_config(robot, model, friction, l, d), l)
        }
        let (r, m, f, d) = (robot, model, friction, disturbance);
        Ok(match layout {
            AnyLayout::W3(l) => AnyMonitor::W3(make(r, m, f, l, d).map_err(bad)?),
            AnyLayout::W4(l) => AnyMonitor::W4(make(r, m, f, l, d).map_err(bad)?),
            AnyLayout::W5(l) => AnyMonitor::W5(make(r, m, f, l, d).map_err(bad)?),
            AnyLayout::W6(l) => AnyMonitor::W6(make(r, m, f, l, d).map_err(bad)?),
        })
    }

    /// One control period ending with `meas`, over which the wheels were commanded
    /// `torques`: the wheel declared failed in it, if one was. A frame that is not fresh
    /// restarts the observer.
    pub fn update(&mut self, meas: &Measurement, torques: &[f64; MAX_WHEELS], dt: f64) -> Option<usize> {
        fn go<const N: usize>(
            m: &mut WheelMonitor<f64, N>,
            meas: &Measurement,
            torques: &[f64; MAX_WHEELS],
            dt: f64,
        ) -> Option<usize> {
            if meas.status != FrameStatus::Fresh {
                m.skip();
                return None;
            }
            let w = SVector::<f64, N>::from_fn(|i, _| meas.wheel_speeds[i]);
            let t = SVector::<f64, N>::from_fn(|i, _| torques[i]);
            m.update(&meas.v, &w, &t, dt).newly_failed
        }
        match self {
            AnyMonitor::W3(m) => go(m, meas, torques, dt),
            AnyMonitor::W4(m) => go(m, meas, torques, dt),
            AnyMonitor::W5(m) => go(m, meas, torques, dt),
            AnyMonitor::W6(m) => go(m, meas, torques, dt),
        }
    }

    /// The torques to send for the allocation's `torques` (made with `layout`): omr-core's
    /// null-space probe added ([`WheelMonitor::probe`]). Unchanged for a layout of another
    /// wheel count.
    pub fn probe(&self, layout: &AnyLayout, torques: &[f64; MAX_WHEELS]) -> [f64; MAX_WHEELS] {
        fn go<const N: usize>(
            m: &WheelMonitor<f64, N>,
            l: &WheelLayout<f64, N>,
            torques: &[f64; MAX_WHEELS],
        ) -> [f64; MAX_WHEELS] {
            let t = SVector::<f64, N>::from_fn(|i, _| torques[i]);
            let p = m.probe(l, &t);
            let mut out = *torques;
            for (o, x) in out.iter_mut().zip(p.iter()) {
                *o = *x;
            }
            out
        }
        match (self, layout) {
            (AnyMonitor::W3(m), AnyLayout::W3(l)) => go(m, l, torques),
            (AnyMonitor::W4(m), AnyLayout::W4(l)) => go(m, l, torques),
            (AnyMonitor::W5(m), AnyLayout::W5(l)) => go(m, l, torques),
            (AnyMonitor::W6(m), AnyLayout::W6(l)) => go(m, l, torques),
            _ => *torques,
        }
    }

    /// Wheels declared failed, padded to [`MAX_WHEELS`].
    pub fn failed(&self) -> [bool; MAX_WHEELS] {
        fn pad<const N: usize>(f: [bool; N]) -> [bool; MAX_WHEELS] {
            core::array::from_fn(|i| f.get(i).copied().unwrap_or(false))
        }
        match self {
            AnyMonitor::W3(m) => pad(m.failed()),
            AnyMonitor::W4(m) => pad(m.failed()),
            AnyMonitor::W5(m) => pad(m.failed()),
            AnyMonitor::W6(m) => pad(m.failed()),
        }
    }

    /// Back to no wheel failed.
    pub fn reset(&mut self) {
        match self {
            AnyMonitor::W3(m) => m.reset(),
            AnyMonitor::W4(m) => m.reset(),
            AnyMonitor::W5(m) => m.reset(),
            AnyMonitor::W6(m) => m.reset(),
        }
    }
}
