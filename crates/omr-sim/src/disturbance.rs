//! Disturbance wrenches and timed events (faults, payload changes, floor patches, sensor
//! faults), all deterministic for a seed.

use omr_core::nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use crate::error::{SimError, non_negative, positive};
use crate::random::{Xoshiro256PlusPlus, stream_rng, uniform};
use crate::robot::{Ground, Payload};
use crate::terrain::FloorRegion;

/// An external wrench added to the chassis, `[Fx, Fy, Mz]` (N, N, N m).
///
/// Sign: this wrench is *applied* to the robot, so it enters the paper's eq. (1) as
/// `tau_d = -wrench` (`M dv + C v + D v + tau_d = tau`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Disturbance {
    /// The signal.
    pub kind: DisturbanceKind,
    /// Active from this time on, s.
    #[serde(default)]
    pub start: f64,
    /// Active until this time, s (`inf`: to the end).
    #[serde(default = "infinity")]
    pub end: f64,
    /// Multiplies the signal.
    #[serde(default)]
    pub envelope: Envelope,
    /// Frame the wrench is expressed in.
    #[serde(default)]
    pub frame: Frame,
}

fn infinity() -> f64 {
    f64::INFINITY
}

/// The signal of a [`Disturbance`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "kebab-case", deny_unknown_fields)]
pub enum DisturbanceKind {
    /// Uniform in `[-bound_k, bound_k]` per axis, a new sample every `hold` seconds, then
    /// optionally through a first-order low-pass of time constant `filter` (the paper's
    /// figure 4: "random bounded disturbance").
    RandomBounded {
        /// Per-axis bound `[N, N, N m]`.
        bound: [f64; 3],
        /// Sample-and-hold period, s (> 0; the physics step for white noise).
        hold: f64,
        /// Low-pass time constant, s (0: none, the held samples are used as they are).
        #[serde(default)]
        filter: f64,
    },
    /// A constant wrench (a step at `start`, back to zero at `end`).
    Step {
        /// The wrench `[N, N, N m]`.
        wrench: [f64; 3],
    },
    /// `amplitude sin(2 pi frequency (t - start) + phase)`, per axis.
    Sine {
        /// `[N, N, N m]`.
        amplitude: [f64; 3],
        /// Hz.
        frequency: f64,
        /// rad, per axis.
        #[serde(default)]
        phase: [f64; 3],
    },
}

/// A time envelope multiplying a disturbance.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "kebab-case", deny_unknown_fields)]
pub enum Envelope {
    /// 1.
    #[default]
    Constant,
    /// `exp(-(t - start) / time_constant)`: a disturbance decaying to zero (the paper's figure 5).
    Exponential {
        /// s.
        time_constant: f64,
    },
}

/// Frame of a disturbance wrench.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Frame {
    /// Chassis frame (the paper's `tau_d`).
    #[default]
    Body,
    /// World frame (a push, wind); the moment is the same in both.
    World,
}

impl Disturbance {
    pub(crate) fn validate(&self, at: &str) -> Result<(), SimError> {
        non_negative(&format!("{at}.start"), self.start)?;
        if self.end.is_nan() || self.end < self.start {
            return Err(SimError::param(format!("{at}.end"), "must not be before start"));
        }
        match &self.kind {
            DisturbanceKind::RandomBounded { bound, hold, filter } => {
                for k in 0..3 {
                    non_negative(&format!("{at}.kind.bound[{k}]"), bound[k])?;
                }
                positive(&format!("{at}.kind.hold"), *hold)?;
                non_negative(&format!("{at}.kind.filter"), *filter)?;
            }
            DisturbanceKind::Step { wrench } => {
                for k in 0..3 {
                    crate::error::finite(&format!("{at}.kind.wrench[{k}]"), wrench[k])?;
                }
            }
            DisturbanceKind::Sine { amplitude, frequency, phase } => {
                for k in 0..3 {
                    crate::error::finite(&format!("{at}.kind.amplitude[{k}]"), amplitude[k])?;
                    crate::error::finite(&format!("{at}.kind.phase[{k}]"), phase[k])?;
                }
                non_negative(&format!("{at}.kind.frequency"), *frequency)?;
            }
        }
        if let Envelope::Exponential { time_constant } = self.envelope {
            positive(&format!("{at}.envelope.time_constant"), time_constant)?;
        }
        Ok(())
    }
}

/// The running state of one disturbance.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub(crate) struct DisturbanceState {
    rng: Xoshiro256PlusPlus,
    next_sample: u64,
    target: [f64; 3],
    value: [f64; 3],
    started: bool,
}

impl DisturbanceState {
    pub fn new(seed: u64, index: usize) -> Self {
        Self {
            rng: stream_rng(seed, 1 + index as u64),
            next_sample: 0,
            target: [0.0; 3],
            value: [0.0; 3],
            started: false,
        }
    }

    /// The wrench for the step that starts at step `k` (time `k dt`).
    pub fn sample(&mut self, d: &Disturbance, k: u64, dt: f64) -> [f64; 3] {
        let t = k as f64 * dt;
        if t < d.start || t >= d.end {
            return [0.0; 3];
        }
        let since = t - d.start;
        let raw = match &d.kind {
            DisturbanceKind::RandomBounded { bound, hold, filter } => {
                if !self.started {
                    self.next_sample = k;
                    self.started = true;
                }
                if k >= self.next_sample {
                    for a in 0..3 {
                        self.target[a] = bound[a] * (2.0 * uniform(&mut self.rng) - 1.0);
                    }
                    // The next sample `hold` seconds on, counted in whole steps (at least one).
                    self.next_sample += ((hold / dt).round() as u64).max(1);
                }
                if *filter > 0.0 {
                    let alpha = 1.0 - (-dt / filter).exp();
                    for a in 0..3 {
                        self.value[a] += alpha * (self.target[a] - self.value[a]);
                    }
                } else {
                    self.value = self.target;
                }
                self.value
            }
            DisturbanceKind::Step { wrench } => *wrench,
            DisturbanceKind::Sine { amplitude, frequency, phase } => {
                let w = 2.0 * core::f64::consts::PI * frequency * since;
                [
                    amplitude[0] * (w + phase[0]).sin(),
                    amplitude[1] * (w + phase[1]).sin(),
                    amplitude[2] * (w + phase[2]).sin(),
                ]
            }
        };
        let g = match d.envelope {
            Envelope::Constant => 1.0,
            Envelope::Exponential { time_constant } => (-since / time_constant).exp(),
        };
        [raw[0] * g, raw[1] * g, raw[2] * g]
    }
}

/// Sum of the active disturbances at step `k`, converted to the body frame (heading `phi`,
/// given by its sine and cosine).
pub(crate) fn total_wrench(
    list: &[Disturbance],
    states: &mut [DisturbanceState],
    k: u64,
    dt: f64,
    sin_phi: f64,
    cos_phi: f64,
) -> Vector3<f64> {
    let mut w = Vector3::zeros();
    let (s, c) = (sin_phi, cos_phi);
    for (d, st) in list.iter().zip(states.iter_mut()) {
        let x = st.sample(d, k, dt);
        match d.frame {
            Frame::Body => w += Vector3::new(x[0], x[1], x[2]),
            Frame::World => w += Vector3::new(c * x[0] + s * x[1], -s * x[0] + c * x[1], x[2]),
        }
    }
    w
}

/// What a wheel suffers.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum WheelFault {
    /// Works.
    #[default]
    None,
    /// The motor delivers no torque; the wheel rolls freely.
    ZeroTorque,
    /// The wheel is locked: its speed is forced to zero and the floor drags it (within friction).
    Stuck,
}

/// Something that happens at a given time.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Event {
    /// When, s. Applied before the first step that starts at or after it.
    pub at: f64,
    /// What.
    pub action: Action,
}

/// The action of an [`Event`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "kebab-case", deny_unknown_fields)]
pub enum Action {
    /// A wheel fails (or is repaired, with `fault = "none"`).
    WheelFault {
        /// Wheel index, in the layout's order.
        wheel: usize,
        /// What happens to it.
        fault: WheelFault,
        /// Seconds after the fault at which the motor driver reports it (a dead motor draws no
        /// current): from the next step on the plant's allocation leaves the wheel out (omr-core's
        /// `WheelLayout::with_available`) and the sensor frames flag it
        /// (`Measurement::wheel_ok`). Absent (the default): never reported, the allocation
        /// keeps commanding the wheel and the controller has to cope unaware.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        detected_after: Option<f64>,
    },
    /// A payload is put on the robot (replacing any).
    AddPayload {
        /// The payload.
        payload: Payload,
    },
    /// The payload is taken off.
    DropPayload,
    /// A floor region appears (it wins over earlier ones where they overlap).
    FloorPatch {
        /// The region.
        region: FloorRegion,
    },
    /// The sensors output NaN for `frames` steps.
    SensorNan {
        /// Number of frames.
        frames: u32,
    },
    /// The sensors drop `frames` frames (the last frame is repeated and marked as a repeat).
    SensorDropout {
        /// Number of frames.
        frames: u32,
    },
    /// Every motor's torque limit becomes `scale` times its rated `torque_max` (thermal
    /// derating, a sagging battery), until the next such event or a reset; `scale = 1`
    /// restores it. The allocation is not told: it still plans for the rated limit, and
    /// the motors clip what they cannot deliver, as a controller that does not know of the
    /// derating would see it.
    MotorDerate {
        /// Fraction of the rated torque, in `[0, 1]`.
        scale: f64,
    },
    /// The robot rolls onto another floor: every wheel-ground parameter is replaced (floor
    /// regions then scale the new `mu`), until the next such event or a reset.
    Ground {
        /// The new floor.
        ground: Ground,
    },
}

impl Event {
    pub(crate) fn validate(&self, at: &str, wheels: usize) -> Result<(), SimError> {
        non_negative(&format!("{at}.at"), self.at)?;
        match &self.action {
            Action::WheelFault { wheel, .. } if *wheel >= wheels => {
                Err(SimError::param(format!("{at}.action.wheel"), "no such wheel"))
            }
            Action::WheelFault { detected_after: Some(d), .. } if !(d.is_finite() && *d >= 0.0) => {
                Err(SimError::param(format!("{at}.action.detected_after"), "must be finite and >= 0 s"))
            }
            Action::AddPayload { payload } => payload.validate(&format!("{at}.action.payload")),
            Action::FloorPatch { region } => region.validate(&format!("{at}.action.region")),
            Action::MotorDerate { scale } => derate_scale(&format!("{at}.action.scale"), *scale),
            Action::Ground { ground } => ground.validate(&format!("{at}.action.ground")),
            _ => Ok(()),
        }
    }
}

/// Checks a motor derating factor: finite, in `[0, 1]`.
pub(crate) fn derate_scale(field: &str, scale: f64) -> Result<(), SimError> {
    non_negative(field, scale)?;
    if scale > 1.0 { Err(SimError::param(field, "at most 1")) } else { Ok(()) }
}
