//! Reference trajectories: pose, velocity and acceleration in the world frame, all analytic
//! (no numerical differentiation), smooth everywhere.
//!
//! | type | path | heading |
//! |---|---|---|
//! | `paper-eq35` | the paper's eq. (35): `x = A sin(w t)`, `y = 2 A sin(w t)`, a straight segment traced back and forth | 0 |
//! | `circle` | `center + R (cos w t, sin w t)`, counter-clockwise | fixed, or tangent to the path |
//! | `figure-eight` | `x = a sin(w t)`, `y = b sin(2 w t)` (a lemniscate of Gerono) | `h sin(w t)` |
//! | `rounded-square` | the Lamé curve `|x/a|^n + |y/a|^n = 1` (even `n`), by polar angle | fixed |
//! | `hold` | a fixed set-point: no motion, so nothing excites the network (the drift soak) | fixed |
//!
//! `w = 2 pi / period` throughout.
//!
//! **Rounded square.** The usual parametrization `x = a sgn(cos t) |cos t|^(2/n)` has an
//! infinite derivative where `cos t = 0`; instead the curve is traced by its polar angle
//! `theta = w t` at radius `rho(theta) = a g(theta)^(-1/n)`, `g = cos^n theta + sin^n theta`.
//! For an even `n` that is a trigonometric polynomial that never vanishes (`g >= 2^(1 - n/2)`),
//! so `rho` and the path are analytic: first and second derivatives exist everywhere in
//! closed form and no blending (arcs, clothoids) is needed. `n = 2` is a circle; `n = 4`
//! (default) a "squircle"; larger `n` approaches the square of half side `a`, with tighter
//! corners (the speed along the path varies, highest at the corners).

use omr_core::nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use crate::error::{SimError, finite, positive};

/// The reference at one instant, world frame: `q_d`, `dq_d/dt`, `d^2 q_d/dt^2`.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ReferenceSample {
    /// Pose `[x, y, phi]`, m, m, rad.
    pub q: Vector3<f64>,
    /// Velocity, m/s, m/s, rad/s.
    pub dq: Vector3<f64>,
    /// Acceleration, m/s^2, m/s^2, rad/s^2.
    pub ddq: Vector3<f64>,
}

/// Which way a circle's reference heading points.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Facing {
    /// `phi = heading`, constant.
    #[default]
    Fixed,
    /// `phi = theta + pi/2 + heading`: the robot's x axis along the direction of travel.
    Tangent,
}

fn default_period() -> f64 {
    100.0
}
fn one() -> f64 {
    1.0
}
fn four() -> u32 {
    4
}

/// A reference trajectory (see the module docs).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "kebab-case", deny_unknown_fields)]
pub enum Reference {
    /// The paper's eq. (35): `x = A sin(2 pi t / T)`, `y = 2 A sin(2 pi t / T)`, `phi = 0`.
    PaperEq35 {
        /// `A`, m. Default 1 (the paper).
        #[serde(default = "one")]
        amplitude: f64,
        /// `T`, s. Default 100 (the paper).
        #[serde(default = "default_period")]
        period: f64,
    },
    /// A circle at constant speed.
    Circle {
        /// Radius, m.
        radius: f64,
        /// Time for one lap, s.
        period: f64,
        /// Center, m. Default the origin.
        #[serde(default)]
        center: [f64; 2],
        /// Heading mode. Default fixed.
        #[serde(default)]
        facing: Facing,
        /// The fixed heading, or the offset from the tangent, rad. Default 0.
        #[serde(default)]
        heading: f64,
    },
    /// `x = a sin(w t)`, `y = b sin(2 w t)`, `phi = h sin(w t)`.
    FigureEight {
        /// `a`, m.
        a: f64,
        /// `b`, m.
        b: f64,
        /// Time for one figure, s.
        period: f64,
        /// `h`, rad. Default 0.
        #[serde(default)]
        heading_amplitude: f64,
    },
    /// The Lamé curve `|x/a|^n + |y/a|^n = 1`, polar angle `theta = w t`.
    RoundedSquare {
        /// Half side `a`, m.
        half_side: f64,
        /// Exponent `n`: even, 2 to 16. Default 4.
        #[serde(default = "four")]
        exponent: u32,
        /// Time for one lap, s.
        period: f64,
        /// Fixed heading, rad. Default 0.
        #[serde(default)]
        heading: f64,
    },
    /// A fixed set-point: velocity and acceleration zero. The least exciting reference
    /// there is: the network's inputs stay near one point, the classic setting for
    /// parameter drift of an adaptive law (see the drift soak in `docs/results.md`).
    Hold {
        /// The pose `[x, y, phi]`, m, m, rad. Default the origin.
        #[serde(default)]
        pose: [f64; 3],
    },
}

impl Reference {
    /// Checks every parameter; the error names the first bad one (`reference.<field>`).
    pub fn validate(&self) -> Result<(), SimError> {
        let p = |f: &str| format!("reference.{f}");
        match self {
            Self::PaperEq35 { amplitude, period } => {
                positive(&p("amplitude"), *amplitude)?;
                positive(&p("period"), *period)
            }
            Self::Circle { radius, period, center, heading, .. } => {
                positive(&p("radius"), *radius)?;
                positive(&p("period"), *period)?;
                finite(&p("center[0]"), center[0])?;
                finite(&p("center[1]"), center[1])?;
                finite(&p("heading"), *heading)
            }
            Self::FigureEight { a, b, period, heading_amplitude } => {
                positive(&p("a"), *a)?;
                positive(&p("b"), *b)?;
                positive(&p("period"), *period)?;
                finite(&p("heading_amplitude"), *heading_amplitude)
            }
            Self::RoundedSquare { half_side, exponent, period, heading } => {
                positive(&p("half_side"), *half_side)?;
                if !(2..=16).contains(exponent) || exponent % 2 != 0 {
                    return Err(SimError::param(p("exponent"), "must be even, 2 to 16"));
                }
                positive(&p("period"), *period)?;
                finite(&p("heading"), *heading)
            }
            Self::Hold { pose } => {
                for (k, x) in pose.iter().enumerate() {
                    finite(&p(&format!("pose[{k}]")), *x)?;
                }
                Ok(())
            }
        }
    }

    /// Pose, velocity and acceleration at time `t` (s).
    pub fn at(&self, t: f64) -> ReferenceSample {
        use core::f64::consts::{FRAC_PI_2, TAU};
        match *self {
            Self::PaperEq35 { amplitude, period } => {
                let w = TAU / period;
                let (s, c) = (w * t).sin_cos();
                let a = amplitude;
                ReferenceSample {
                    q: Vector3::new(a * s, 2.0 * a * s, 0.0),
                    dq: Vector3::new(a * w * c, 2.0 * a * w * c, 0.0),
                    ddq: Vector3::new(-a * w * w * s, -2.0 * a * w * w * s, 0.0),
                }
            }
            Self::Circle { radius: r, period, center, facing, heading } => {
                let w = TAU / period;
                let th = w * t;
                let (s, c) = th.sin_cos();
                let (phi, dphi) = match facing {
                    Facing::Fixed => (heading, 0.0),
                    Facing::Tangent => (th + FRAC_PI_2 + heading, w),
                };
                ReferenceSample {
                    q: Vector3::new(center[0] + r * c, center[1] + r * s, phi),
                    dq: Vector3::new(-r * w * s, r * w * c, dphi),
                    ddq: Vector3::new(-r * w * w * c, -r * w * w * s, 0.0),
                }
            }
            Self::FigureEight { a, b, period, heading_amplitude: h } => {
                let w = TAU / period;
                let (s1, c1) = (w * t).sin_cos();
                let (s2, c2) = (2.0 * w * t).sin_cos();
                ReferenceSample {
                    q: Vector3::new(a * s1, b * s2, h * s1),
                    dq: Vector3::new(a * w * c1, 2.0 * b * w * c2, h * w * c1),
                    ddq: Vector3::new(-a * w * w * s1, -4.0 * b * w * w * s2, -h * w * w * s1),
                }
            }
            Self::RoundedSquare { half_side, exponent, period, heading } => {
                let w = TAU / period;
                let th = w * t;
                let (s, c) = th.sin_cos();
                let n = exponent as i32;
                let nf = n as f64;
                // g = c^n + s^n and its derivatives in theta.
                let g = c.powi(n) + s.powi(n);
                let g1 = nf * (s.powi(n - 1) * c - c.powi(n - 1) * s);
                let g2 = nf
                    * ((nf - 1.0) * s.powi(n - 2) * c * c - s.powi(n) + (nf - 1.0) * c.powi(n - 2) * s * s - c.powi(n));
                // rho = a g^(-1/n).
                let k = -1.0 / nf;
                let rho = half_side * g.powf(k);
                let rho1 = half_side * k * g.powf(k - 1.0) * g1;
                let rho2 = half_side * (k * (k - 1.0) * g.powf(k - 2.0) * g1 * g1 + k * g.powf(k - 1.0) * g2);
                let (x1, y1) = (rho1 * c - rho * s, rho1 * s + rho * c);
                let (x2, y2) = (rho2 * c - 2.0 * rho1 * s - rho * c, rho2 * s + 2.0 * rho1 * c - rho * s);
                ReferenceSample {
                    q: Vector3::new(rho * c, rho * s, heading),
                    dq: Vector3::new(w * x1, w * y1, 0.0),
                    ddq: Vector3::new(w * w * x2, w * w * y2, 0.0),
                }
            }
            Self::Hold { pose } => ReferenceSample {
                q: Vector3::new(pose[0], pose[1], pose[2]),
                dq: Vector3::zeros(),
                ddq: Vector3::zeros(),
            },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn all() -> Vec<Reference> {
        vec![
            Reference::PaperEq35 { amplitude: 1.0, period: 100.0 },
            Reference::Circle { radius: 1.2, period: 40.0, center: [0.3, -1.0], facing: Facing::Tangent, heading: 0.2 },
            Reference::Circle { radius: 0.5, period: 20.0, center: [0.0, 0.0], facing: Facing::Fixed, heading: 1.0 },
            Reference::FigureEight { a: 1.5, b: 0.75, period: 50.0, heading_amplitude: 1.5 },
            Reference::RoundedSquare { half_side: 1.0, exponent: 4, period: 60.0, heading: 0.0 },
            Reference::RoundedSquare { half_side: 2.0, exponent: 10, period: 60.0, heading: 0.3 },
            Reference::Hold { pose: [0.5, -1.0, 0.3] },
        ]
    }

    /// Central differences agree with the analytic derivatives along the whole path.
    #[test]
    fn derivatives_match_finite_differences() {
        let h = 1e-4;
        for r in all() {
            r.validate().unwrap();
            for k in 0..2000 {
                let t = k as f64 * 0.0731;
                let (a, m, b) = (r.at(t - h), r.at(t), r.at(t + h));
                let dq = (b.q - a.q) / (2.0 * h);
                let ddq = (b.dq - a.dq) / (2.0 * h);
                let scale = 1.0 + m.ddq.norm();
                assert!((dq - m.dq).amax() < 1e-6 * scale, "{r:?} t = {t}: {dq:?} vs {:?}", m.dq);
                assert!((ddq - m.ddq).amax() < 1e-5 * scale, "{r:?} t = {t}: {ddq:?} vs {:?}", m.ddq);
            }
        }
    }

    #[test]
    fn rounded_square_lies_on_its_lame_curve() {
        let r = Reference::RoundedSquare { half_side: 1.5, exponent: 6, period: 10.0, heading: 0.0 };
        for k in 0..500 {
            let q = r.at(k as f64 * 0.0217).q;
            let v = (q[0] / 1.5).powi(6) + (q[1] / 1.5).powi(6);
            assert!((v - 1.0).abs() < 1e-12, "{v}");
        }
        let bad = Reference::RoundedSquare { half_side: 1.5, exponent: 3, period: 10.0, heading: 0.0 };
        assert!(bad.validate().is_err());
    }
}
