//! Sensors: pose and body velocity with optional Gaussian noise, wheel encoders with
//! quantization, a delay of whole steps, and NaN or dropped frames on demand.

use omr_core::nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use crate::error::{SimError, non_negative};
use crate::random::{Xoshiro256PlusPlus, gaussian, stream_rng};
use crate::robot::{Layout, MAX_WHEELS};

/// The most steps of sensor delay.
pub const MAX_DELAY: u32 = 1000;

/// Sensor configuration. The default is perfect, immediate measurement.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SensorOptions {
    /// Standard deviation of the pose noise `[m, m, rad]` (white, Gaussian).
    pub pose_noise: [f64; 3],
    /// Standard deviation of the body-velocity noise `[m/s, m/s, rad/s]`, when the velocity
    /// comes from [`VelocitySource::Truth`].
    pub velocity_noise: [f64; 3],
    /// Encoder counts per wheel revolution (0: exact wheel angles).
    pub encoder_counts: u32,
    /// Where the measured body velocity comes from.
    pub velocity: VelocitySource,
    /// Whole steps between the physics state and the measurement delivered.
    pub delay_steps: u32,
}

/// Source of the measured body velocity.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum VelocitySource {
    /// The true body velocity plus `velocity_noise`.
    #[default]
    Truth,
    /// Wheel odometry: the (quantized) encoder speeds through the layout's least-squares
    /// inverse, so wheel slip shows up as odometry error as on a real robot.
    Encoders,
}

impl SensorOptions {
    pub(crate) fn validate(&self) -> Result<(), SimError> {
        for k in 0..3 {
            non_negative(&format!("sensors.pose_noise[{k}]"), self.pose_noise[k])?;
            non_negative(&format!("sensors.velocity_noise[{k}]"), self.velocity_noise[k])?;
        }
        if self.delay_steps > MAX_DELAY {
            return Err(SimError::param("sensors.delay_steps", "at most 1000"));
        }
        Ok(())
    }
}

/// What a measurement frame is.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub enum FrameStatus {
    /// A new measurement.
    #[default]
    Fresh,
    /// A dropped frame: the previous frame delivered again.
    Repeated,
    /// An injected fault: every value is NaN.
    Nan,
}

/// One sensor frame.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Measurement {
    /// Time at which the measured state was true, s (`t` of the plant minus the delay).
    pub t: f64,
    /// Measured pose `[x, y, phi]`, world frame (heading unwrapped).
    pub q: Vector3<f64>,
    /// Measured body velocity `[vx, vy, omega]`.
    pub v: Vector3<f64>,
    /// Encoder wheel speeds, rad/s (first `wheels` entries).
    pub wheel_speeds: [f64; MAX_WHEELS],
    /// Number of wheels.
    pub wheels: usize,
    /// The motor drivers' health flags (first `wheels` entries): `false` once a wheel's
    /// fault has been reported (`Action::WheelFault::detected_after`).
    pub wheel_ok: [bool; MAX_WHEELS],
    /// Fresh, repeated (dropped frame) or NaN (injected).
    pub status: FrameStatus,
    /// Plant step the measured state belongs to.
    pub step: u64,
}

impl Measurement {
    fn nan(wheels: usize) -> Self {
        let n = f64::NAN;
        Self {
            t: n,
            q: Vector3::repeat(n),
            v: Vector3::repeat(n),
            wheel_speeds: [n; MAX_WHEELS],
            wheels,
            wheel_ok: [true; MAX_WHEELS],
            status: FrameStatus::Nan,
            step: 0,
        }
    }
}

/// The sensor chain's state.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub(crate) struct Sensors {
    opts: SensorOptions,
    rng: Xoshiro256PlusPlus,
    /// Delay line, `delay_steps + 1` frames; `head` is the newest.
    line: Vec<Measurement>,
    head: usize,
    out: Measurement,
    prev_counts: [f64; MAX_WHEELS],
    pub nan_frames: u32,
    pub drop_frames: u32,
}

/// True state handed to the sensors after each step.
pub(crate) struct Truth<'a> {
    pub t: f64,
    pub step: u64,
    pub q: Vector3<f64>,
    pub v: Vector3<f64>,
    pub wheel_angles: &'a [f64; MAX_WHEELS],
    pub wheel_speeds: &'a [f64; MAX_WHEELS],
    pub wheel_ok: &'a [bool; MAX_WHEELS],
}

impl Sensors {
    pub fn new(opts: &SensorOptions, seed: u64, wheels: usize) -> Self {
        let len = opts.delay_steps as usize + 1;
        Self {
            opts: opts.clone(),
            rng: stream_rng(seed, 0x5E75_0000),
            line: vec![Measurement::nan(wheels); len],
            head: 0,
            out: Measurement::nan(wheels),
            prev_counts: [0.0; MAX_WHEELS],
            nan_frames: 0,
            drop_frames: 0,
        }
    }

    fn quantize(&self, angle: f64) -> f64 {
        if self.opts.encoder_counts == 0 {
            angle
        } else {
            let q = 2.0 * core::f64::consts::PI / self.opts.encoder_counts as f64;
            (angle / q).floor() * q
        }
    }

    /// Fills the delay line with the initial state (after a reset): no history, no noise on
    /// the encoder speeds' first difference.
    pub fn prime(&mut self, truth: &Truth<'_>, layout: &Layout, dt: f64) {
        for i in 0..layout.n {
            self.prev_counts[i] = self.quantize(truth.wheel_angles[i]) - truth.wheel_speeds[i] * dt;
        }
        let m = self.sample(truth, layout, dt);
        for slot in self.line.iter_mut() {
            *slot = m;
        }
        self.out = m;
        self.nan_frames = 0;
        self.drop_frames = 0;
    }

    fn sample(&mut self, truth: &Truth<'_>, layout: &Layout, dt: f64) -> Measurement {
        let mut w = [0.0; MAX_WHEELS];
        for i in 0..layout.n {
            if self.opts.encoder_counts == 0 {
                w[i] = truth.wheel_speeds[i];
            } else {
                let c = self.quantize(truth.wheel_angles[i]);
                w[i] = (c - self.prev_counts[i]) / dt;
                self.prev_counts[i] = c;
            }
        }
        let mut q = truth.q;
        for k in 0..3 {
            if self.opts.pose_noise[k] > 0.0 {
                q[k] += self.opts.pose_noise[k] * gaussian(&mut self.rng);
            }
        }
        let v = match self.opts.velocity {
            VelocitySource::Truth => {
                let mut v = truth.v;
                for k in 0..3 {
                    if self.opts.velocity_noise[k] > 0.0 {
                        v[k] += self.opts.velocity_noise[k] * gaussian(&mut self.rng);
                    }
                }
                v
            }
            VelocitySource::Encoders => layout.body_velocity(&w),
        };
        Measurement {
            t: truth.t,
            q,
            v,
            wheel_speeds: w,
            wheels: layout.n,
            wheel_ok: *truth.wheel_ok,
            status: FrameStatus::Fresh,
            step: truth.step,
        }
    }

    /// Records the state after a step and produces the frame delivered now.
    pub fn push(&mut self, truth: &Truth<'_>, layout: &Layout, dt: f64) {
        let m = self.sample(truth, layout, dt);
        let len = self.line.len();
        self.head = (self.head + 1) % len;
        self.line[self.head] = m;
        // The oldest slot is `delay_steps` behind the head.
        let delayed = self.line[(self.head + 1) % len];
        self.out = if self.nan_frames > 0 {
            self.nan_frames -= 1;
            Measurement::nan(layout.n)
        } else if self.drop_frames > 0 {
            self.drop_frames -= 1;
            Measurement { status: FrameStatus::Repeated, ..self.out }
        } else {
            delayed
        };
    }

    pub fn output(&self) -> &Measurement {
        &self.out
    }

    /// The invariants [`Sensors::push`] indexes by (for a restored snapshot): a delay line
    /// of `delay_steps + 1` frames, the head inside it, frames of `wheels` wheels.
    pub fn consistent(&self, wheels: usize) -> bool {
        self.line.len() == self.opts.delay_steps as usize + 1
            && self.head < self.line.len()
            && self.line.iter().chain([&self.out]).all(|m| m.wheels == wheels)
    }
}
