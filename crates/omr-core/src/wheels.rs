//! Wheels: the allocation between the body wrench and wheel torques, saturation that keeps
//! the wrench's direction, odometry, and exact SE(2) pose integration.
//!
//! # Conventions
//!
//! Body frame: `x` forward, `y` to the left, `z` up, yaw counter-clockwise. Each wheel `i`
//! touches the ground at `p_i = (px, py)` and has a *drive vector* `d_i`: a positive wheel
//! torque `t_i` pushes the body with the force `(t_i / r) d_i` at `p_i`, and the wheel's
//! rim speed is `r w_i = d_i . (v + omega x p_i)`. So, with the rim force `f_i = t_i / r`,
//!
//! ```text
//! body wrench [Fx, Fy, Mz] = B f,      B[:, i] = [d_x, d_y, px d_y - py d_x]
//! rim speeds  r w          = B^T v,    v = [vx, vy, omega]
//! ```
//!
//! and power balances exactly: `sum(t_i w_i) = f . (r w) = (B f) . v`.
//!
//! Four mecanum wheels (rollers at 45 degrees, "X" arrangement seen from above), in the
//! order front-left, front-right, rear-left, rear-right; half-length `lx`, half-width `ly`:
//!
//! ```text
//!            x (forward)
//!            ^
//!     0 FL   |   1 FR        d_0 = (1, -1)   d_1 = (1,  1)
//!    (lx,ly) |  (lx,-ly)
//!  y <-------+--------       d_2 = (1,  1)   d_3 = (1, -1)
//!     2 RL   |   3 RR
//!   (-lx,ly) | (-lx,-ly)
//! ```
//!
//! which gives the published wheel-speed formula (Taheri et al., 2015)
//! `w_FL = (vx - vy - (lx+ly) omega) / r`, `w_FR = (vx + vy + (lx+ly) omega) / r`,
//! `w_RL = (vx + vy - (lx+ly) omega) / r`, `w_RR = (vx - vy + (lx+ly) omega) / r`.
//!
//! `N` omni wheels at mounting angles `theta_i` (counter-clockwise from `x`) and distance
//! `L` from the center: `p_i = L (cos theta_i, sin theta_i)`, drive direction tangent to the
//! circle, `d_i = (-sin theta_i, cos theta_i)`, so `r w_i = -sin theta_i vx + cos theta_i vy + L omega`.
//!
//! # A failed wheel
//!
//! When a motor driver reports a dead motor, [`WheelLayout::with_available`] gives the
//! layout that allocates over the remaining wheels only: `B_a` is `B` with the failed
//! wheels' columns set to zero, and the allocation is `B_a^T (B_a B_a^T)^-1`, so a failed
//! wheel is commanded zero torque and the others deliver the whole wrench. Four mecanum
//! wheels or four or more omni wheels keep full control with any one wheel lost; three omni
//! wheels do not (refused as [`WheelError::Singular`]). Odometry and `wheel_speeds` keep
//! every wheel: a motor that delivers no torque still turns its encoder with the wheel.

use core::fmt;

use nalgebra::{Matrix3, SMatrix, SVector, Vector3};

use crate::Real;

/// Why a wheel layout was refused.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum WheelError {
    /// A parameter is NaN or infinite.
    NotFinite {
        /// The parameter's name.
        field: &'static str,
    },
    /// A parameter that must be positive is zero or negative.
    NotPositive {
        /// The parameter's name.
        field: &'static str,
    },
    /// The wheels cannot produce every body wrench (`B B^T` is singular).
    Singular,
}

impl fmt::Display for WheelError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::NotFinite { field } => write!(f, "wheel parameter `{field}` must be finite"),
            Self::NotPositive { field } => write!(f, "wheel parameter `{field}` must be positive"),
            Self::Singular => write!(f, "wheel layout cannot produce every body wrench (B B^T is singular)"),
        }
    }
}

impl core::error::Error for WheelError {}

/// Wheel torques for a requested wrench, after saturation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Allocation<T: Real, const N: usize> {
    /// Wheel torques, N m, each within `[-torque_max, torque_max]`.
    pub torques: SVector<T, N>,
    /// The body wrench those torques produce: `scale` times the request.
    pub wrench: Vector3<T>,
    /// Factor in `(0, 1]` applied to the whole wheel vector; 1 means no saturation.
    pub scale: T,
}

impl<T: Real, const N: usize> Allocation<T, N> {
    /// True when the request had to be scaled down.
    pub fn saturated(&self) -> bool {
        self.scale < T::one()
    }
}

/// A wheel layout: positions, drive vectors, radius and torque limit, with the allocation
/// matrix and its minimum-norm inverse computed once.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WheelLayout<T: Real, const N: usize> {
    positions: [[T; 2]; N],
    drive: [[T; 2]; N],
    radius: T,
    torque_max: T,
    /// `B`: rim forces to body wrench.
    b: SMatrix<T, 3, N>,
    /// `B^+ = B^T (B B^T)^-1`: body wrench to the minimum-norm rim forces.
    b_pinv: SMatrix<T, N, 3>,
    /// `(B B^T)^-1`, for least-squares odometry.
    bbt_inv: Matrix3<T>,
    /// Wheels the allocation may use (all, unless [`WheelLayout::with_available`] said otherwise).
    available: [bool; N],
}

impl<T: Real> WheelLayout<T, 4> {
    /// Four mecanum wheels (see the module docs for order and signs).
    ///
    /// `lx`, `ly`: half the wheelbase and half the track (m); `radius` (m);
    /// `torque_max`: per-wheel torque limit (N m, `+inf` for none).
    pub fn mecanum(lx: T, ly: T, radius: T, torque_max: T) -> Result<Self, WheelError> {
        check("lx", lx)?;
        check("ly", ly)?;
        let o = T::one();
        let positions = [[lx, ly], [lx, -ly], [-lx, ly], [-lx, -ly]];
        let drive = [[o, -o], [o, o], [o, o], [o, -o]];
        Self::new(positions, drive, radius, torque_max)
    }
}

impl<T: Real, const N: usize> WheelLayout<T, N> {
    /// `N` omni wheels at mounting angles `angles` (rad, counter-clockwise from `x`) on a
    /// circle of radius `distance` (m), drive directions tangent to the circle.
    pub fn omni(angles: [T; N], distance: T, radius: T, torque_max: T) -> Result<Self, WheelError> {
        check("distance", distance)?;
        let mut positions = [[T::zero(); 2]; N];
        let mut drive = [[T::zero(); 2]; N];
        for (i, &a) in angles.iter().enumerate() {
            if !a.is_finite() {
                return Err(WheelError::NotFinite { field: "angles" });
            }
            let (s, c) = a.sin_cos_libm();
            positions[i] = [distance * c, distance * s];
            drive[i] = [-s, c];
        }
        Self::new(positions, drive, radius, torque_max)
    }

    /// Any layout: contact points `positions` (m, body frame), drive vectors `drive`
    /// (body frame; see the module docs), wheel `radius` (m), `torque_max` (N m, may be `+inf`).
    pub fn new(positions: [[T; 2]; N], drive: [[T; 2]; N], radius: T, torque_max: T) -> Result<Self, WheelError> {
        check("radius", radius)?;
        // +inf means "no limit"; everything else must be a positive finite torque.
        if torque_max != T::of(f64::INFINITY) {
            check("torque_max", torque_max)?;
        }
        let mut b = SMatrix::<T, 3, N>::zeros();
        for i in 0..N {
            let ([px, py], [dx, dy]) = (positions[i], drive[i]);
            if !(px.is_finite() && py.is_finite()) {
                return Err(WheelError::NotFinite { field: "positions" });
            }
            if !(dx.is_finite() && dy.is_finite()) {
                return Err(WheelError::NotFinite { field: "drive" });
            }
            b[(0, i)] = dx;
            b[(1, i)] = dy;
            b[(2, i)] = px * dy - py * dx;
        }
        let bbt_inv = gram_inverse(&b)?;
        let b_pinv = b.transpose() * bbt_inv;
        Ok(Self { positions, drive, radius, torque_max, b, b_pinv, bbt_inv, available: [true; N] })
    }

    /// The same wheels with the allocation restricted to those marked `true` in
    /// `available` (a failed motor: see the module docs). The failed wheels get zero torque
    /// and the rest produce the whole wrench; saturation scales the remaining wheels.
    /// Marking every wheel available again gives back the full allocation.
    ///
    /// [`WheelError::Singular`] if the available wheels cannot produce every body wrench
    /// (the layout this is called on is untouched either way).
    pub fn with_available(&self, available: [bool; N]) -> Result<Self, WheelError> {
        let mut b_a = self.b;
        for (i, ok) in available.iter().enumerate() {
            if !ok {
                b_a.set_column(i, &Vector3::zeros());
            }
        }
        let b_pinv = b_a.transpose() * gram_inverse(&b_a)?;
        Ok(Self { b_pinv, available, ..*self })
    }

    /// The wheels the allocation uses (`true`: available).
    pub fn available(&self) -> &[bool; N] {
        &self.available
    }

    /// Contact points, body frame (m).
    pub fn positions(&self) -> &[[T; 2]; N] {
        &self.positions
    }

    /// Drive vectors, body frame.
    pub fn drive(&self) -> &[[T; 2]; N] {
        &self.drive
    }

    /// Wheel radius (m).
    pub fn radius(&self) -> T {
        self.radius
    }

    /// Per-wheel torque limit (N m).
    pub fn torque_max(&self) -> T {
        self.torque_max
    }

    /// The allocation matrix `B` (body wrench = `B` rim forces).
    pub fn matrix(&self) -> &SMatrix<T, 3, N> {
        &self.b
    }

    /// The allocation: the minimum-norm right inverse `B^T (B B^T)^-1`, over the available
    /// wheels only (rows of failed wheels are zero; see [`WheelLayout::with_available`]).
    pub fn pseudo_inverse(&self) -> &SMatrix<T, N, 3> {
        &self.b_pinv
    }

    /// The body wrench produced by wheel torques `t` (N m).
    pub fn wrench(&self, t: &SVector<T, N>) -> Vector3<T> {
        self.b * t / self.radius
    }

    /// Wheel torques for the body wrench `tau`: the minimum-norm solution, scaled as a
    /// whole (never clipped wheel by wheel) so that every torque is within `torque_max`.
    /// The direction of the produced wrench is always the direction of `tau`.
    ///
    /// A non-finite `tau` gives zero torques and `scale = 0`.
    pub fn allocate(&self, tau: &Vector3<T>) -> Allocation<T, N> {
        let torques = self.b_pinv * tau * self.radius;
        let peak = torques.iter().fold(T::zero(), |m, x| m.max(x.abs()));
        if !(peak.is_finite() && tau.iter().all(|x| x.is_finite())) {
            return Allocation { torques: SVector::zeros(), wrench: Vector3::zeros(), scale: T::zero() };
        }
        let scale = if peak > self.torque_max { self.torque_max / peak } else { T::one() };
        let torques = torques * scale;
        // Round-off of the product must not push a wheel above its limit.
        let torques = torques.map(|x| x.clamp(-self.torque_max, self.torque_max));
        Allocation { torques, wrench: tau * scale, scale }
    }

    /// Wheel speeds (rad/s) of the body velocity `v = [vx, vy, omega]`: `B^T v / r`.
    pub fn wheel_speeds(&self, v: &Vector3<T>) -> SVector<T, N> {
        self.b.transpose() * v / self.radius
    }

    /// Body velocity from wheel speeds (rad/s), by least squares:
    /// `v = (B B^T)^-1 B (r w)`. Exact when the speeds are consistent (no slip).
    pub fn body_velocity(&self, w: &SVector<T, N>) -> Vector3<T> {
        self.bbt_inv * (self.b * w) * self.radius
    }
}

/// `(B B^T)^-1`, refused when singular or so ill-conditioned that it inverts to huge or
/// non-finite entries.
fn gram_inverse<T: Real, const N: usize>(b: &SMatrix<T, 3, N>) -> Result<Matrix3<T>, WheelError> {
    let bbt = b * b.transpose();
    let inv = bbt.try_inverse().ok_or(WheelError::Singular)?;
    let cond_ok = inv.iter().all(|x| x.is_finite()) && bbt.norm() * inv.norm() < T::one() / (T::EPS * T::of(1e3));
    if cond_ok { Ok(inv) } else { Err(WheelError::Singular) }
}

fn check<T: Real>(field: &'static str, x: T) -> Result<(), WheelError> {
    if !x.is_finite() {
        Err(WheelError::NotFinite { field })
    } else if x <= T::zero() {
        Err(WheelError::NotPositive { field })
    } else {
        Ok(())
    }
}

/// Integrates the pose `q = [x, y, phi]` (world) over `dt` with the body twist `v`
/// held constant: the exact arc on SE(2), not an Euler step.
///
/// With `theta = omega dt`, the world displacement is
/// `R(phi) [[sin theta / theta, -(1 - cos theta) / theta], [(1 - cos theta) / theta, sin theta / theta]] [vx, vy] dt`;
/// below `|theta| = 1e-4` the series to third order is used, which is exact to round-off there.
pub fn integrate_pose<T: Real>(q: &Vector3<T>, v: &Vector3<T>, dt: T) -> Vector3<T> {
    let th = v[2] * dt;
    let (a, b) = if th.abs() < T::of(1e-4) {
        let t2 = th * th;
        (T::one() - t2 / T::of(6.0), th / T::of(2.0) - th * t2 / T::of(24.0))
    } else {
        let (s, c) = th.sin_cos_libm();
        (s / th, (T::one() - c) / th)
    };
    let (ux, uy) = ((a * v[0] - b * v[1]) * dt, (b * v[0] + a * v[1]) * dt);
    let (s, c) = q[2].sin_cos_libm();
    Vector3::new(q[0] + c * ux - s * uy, q[1] + s * ux + c * uy, q[2] + th)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn youbot() -> WheelLayout<f64, 4> {
        // KUKA youBot base: wheel offsets 0.228 / 0.158 m, r = 0.0475 m, 30 N m.
        WheelLayout::mecanum(0.228, 0.158, 0.0475, 30.0).unwrap()
    }

    #[test]
    fn mecanum_matches_the_published_wheel_speed_formula() {
        let (lx, ly, r) = (0.228, 0.158, 0.0475);
        let w = youbot();
        for &(vx, vy, om) in &[(0.3, 0.0, 0.0), (0.0, -0.2, 0.0), (0.0, 0.0, 1.1), (0.4, 0.25, -0.7)] {
            let got = w.wheel_speeds(&Vector3::new(vx, vy, om));
            let k = lx + ly;
            let want = [(vx - vy - k * om) / r, (vx + vy + k * om) / r, (vx + vy - k * om) / r, (vx - vy + k * om) / r];
            for i in 0..4 {
                assert!((got[i] - want[i]).abs() < 1e-12, "wheel {i}: {} vs {}", got[i], want[i]);
            }
        }
    }

    #[test]
    fn three_omni_wheels_match_the_textbook_formula() {
        let (l, r) = (0.2, 0.05);
        let angles = [0.0, 2.0 * core::f64::consts::PI / 3.0, 4.0 * core::f64::consts::PI / 3.0];
        let w = WheelLayout::omni(angles, l, r, 5.0).unwrap();
        let v = Vector3::new(0.3, -0.1, 0.8);
        let got = w.wheel_speeds(&v);
        for i in 0..3 {
            let want = (-angles[i].sin() * v[0] + angles[i].cos() * v[1] + l * v[2]) / r;
            assert!((got[i] - want).abs() < 1e-12);
        }
    }

    #[test]
    fn wrench_round_trip_and_power_balance() {
        let w = youbot();
        let tau = Vector3::new(40.0, -25.0, 7.0);
        let a = w.allocate(&tau);
        assert_eq!(a.scale, 1.0);
        let back = w.wrench(&a.torques);
        assert!((back - tau).norm() < 1e-10 * tau.norm());
        let v = Vector3::new(0.2, 0.1, -0.4);
        let omega = w.wheel_speeds(&v);
        let p_wheels: f64 = a.torques.iter().zip(omega.iter()).map(|(t, o)| t * o).sum();
        assert!((p_wheels - back.dot(&v)).abs() < 1e-10);
    }

    #[test]
    fn saturation_keeps_the_direction() {
        let w = youbot();
        let tau = Vector3::new(5000.0, 3000.0, -800.0);
        let a = w.allocate(&tau);
        assert!(a.saturated() && a.scale > 0.0);
        let peak = a.torques.iter().fold(0.0f64, |m, x| m.max(x.abs()));
        assert!((peak - 30.0).abs() < 1e-9 && peak <= 30.0);
        let produced = w.wrench(&a.torques);
        let cos = produced.dot(&tau) / (produced.norm() * tau.norm());
        assert!((1.0 - cos).abs() < 1e-12, "direction changed: cos = {cos}");
        assert!((produced - a.wrench).norm() < 1e-9 * tau.norm());
    }

    /// With wheel `i` failed, the three others are a square system: `B_3 f = tau` solved by
    /// Cramer's rule here, independent of the crate's Gram-matrix inverse.
    #[test]
    fn a_failed_wheel_gets_zero_torque_and_the_others_deliver_the_wrench() {
        let w = youbot();
        let tau = Vector3::new(40.0, -25.0, 7.0);
        for failed in 0..4 {
            let mut ok = [true; 4];
            ok[failed] = false;
            let d = w.with_available(ok).unwrap();
            assert_eq!(d.available(), &ok);
            let a = d.allocate(&tau);
            assert_eq!((a.scale, a.torques[failed]), (1.0, 0.0), "wheel {failed}");
            let cols: [usize; 3] = core::array::from_fn(|k| if k < failed { k } else { k + 1 });
            let m = |r: usize, c: usize| w.matrix()[(r, cols[c])];
            let det3 = |c0: [f64; 3], c1: [f64; 3], c2: [f64; 3]| {
                c0[0] * (c1[1] * c2[2] - c1[2] * c2[1]) - c1[0] * (c0[1] * c2[2] - c0[2] * c2[1])
                    + c2[0] * (c0[1] * c1[2] - c0[2] * c1[1])
            };
            let col = |c: usize| [m(0, c), m(1, c), m(2, c)];
            let t = [tau[0], tau[1], tau[2]];
            let det = det3(col(0), col(1), col(2));
            let f = [det3(t, col(1), col(2)) / det, det3(col(0), t, col(2)) / det, det3(col(0), col(1), t) / det];
            for k in 0..3 {
                let want = f[k] * w.radius();
                assert!((a.torques[cols[k]] - want).abs() < 1e-12 * want.abs().max(1.0), "wheel {}", cols[k]);
            }
            assert!((w.wrench(&a.torques) - tau).norm() < 1e-10 * tau.norm());
            // Saturation scales the remaining wheels and keeps the direction.
            let big = d.allocate(&(tau * 100.0));
            assert!(big.saturated() && big.torques[failed] == 0.0);
            let produced = w.wrench(&big.torques);
            assert!((produced - big.wrench).norm() < 1e-9 * big.wrench.norm());
            assert!((1.0 - produced.dot(&tau) / (produced.norm() * tau.norm())).abs() < 1e-12);
            // Odometry still uses every encoder.
            let v = Vector3::new(-0.3, 0.45, 0.9);
            assert!((d.body_velocity(&w.wheel_speeds(&v)) - v).norm() < 1e-12);
            // Repaired: the full allocation again, bit for bit.
            assert_eq!(d.with_available([true; 4]).unwrap(), w);
        }
    }

    #[test]
    fn losing_a_wheel_that_control_needs_is_refused() {
        let third = 2.0 * core::f64::consts::FRAC_PI_3;
        let three = WheelLayout::<f64, 3>::omni([0.0, third, 2.0 * third], 0.2, 0.05, 1.0).unwrap();
        assert_eq!(three.with_available([true, false, true]), Err(WheelError::Singular));
        let q = core::f64::consts::FRAC_PI_2;
        let four = WheelLayout::<f64, 4>::omni([0.0, q, 2.0 * q, 3.0 * q], 0.2, 0.05, 1.0).unwrap();
        assert!(four.with_available([false, true, true, true]).is_ok());
        assert_eq!(four.with_available([false, true, false, true]), Err(WheelError::Singular));
        assert_eq!(youbot().with_available([false; 4]), Err(WheelError::Singular));
        // The mecanum pair on one diagonal drives the same way: two wheels are not enough.
        assert_eq!(youbot().with_available([true, false, false, true]), Err(WheelError::Singular));
    }

    #[test]
    fn odometry_inverts_wheel_speeds() {
        let w = youbot();
        let v = Vector3::new(-0.3, 0.45, 0.9);
        let back = w.body_velocity(&w.wheel_speeds(&v));
        assert!((back - v).norm() < 1e-12);
    }

    #[test]
    fn bad_layouts_are_refused() {
        assert_eq!(
            WheelLayout::<f64, 4>::mecanum(0.2, 0.1, 0.0, 1.0),
            Err(WheelError::NotPositive { field: "radius" })
        );
        assert_eq!(
            WheelLayout::<f64, 4>::mecanum(f64::NAN, 0.1, 0.05, 1.0),
            Err(WheelError::NotFinite { field: "lx" })
        );
        assert_eq!(
            WheelLayout::<f64, 4>::mecanum(0.2, 0.1, 0.05, -1.0),
            Err(WheelError::NotPositive { field: "torque_max" })
        );
        assert_eq!(
            WheelLayout::<f64, 4>::mecanum(0.2, 0.1, 0.05, f64::NAN),
            Err(WheelError::NotFinite { field: "torque_max" })
        );
        // Two wheels cannot produce three independent wrench components.
        assert_eq!(WheelLayout::<f64, 2>::omni([0.0, 1.0], 0.2, 0.05, 1.0), Err(WheelError::Singular));
        // All wheels driving the same way: singular.
        let p = [[0.1, 0.1], [0.1, -0.1], [-0.1, 0.1]];
        let d = [[1.0, 0.0]; 3];
        assert_eq!(WheelLayout::<f64, 3>::new(p, d, 0.05, 1.0), Err(WheelError::Singular));
        assert!(WheelLayout::<f64, 4>::mecanum(0.2, 0.1, 0.05, f64::INFINITY).is_ok());
    }

    #[test]
    fn non_finite_wrench_gives_zero_torques() {
        let a = youbot().allocate(&Vector3::new(f64::NAN, 0.0, 0.0));
        assert_eq!(a.torques, SVector::<f64, 4>::zeros());
        assert_eq!(a.scale, 0.0);
    }

    #[test]
    fn pose_integration_is_the_exact_arc() {
        // Constant twist: the closed-form trajectory is a circle of radius |v| / omega.
        let (vx, vy, om) = (0.5, 0.2, 0.8);
        let q0 = Vector3::new(1.0, -2.0, 0.3);
        let mut q = q0;
        let dt = 0.05;
        let n = 200;
        for _ in 0..n {
            q = integrate_pose(&q, &Vector3::new(vx, vy, om), dt);
        }
        let t = dt * n as f64;
        // World velocity rotates with phi(t) = phi0 + om t; integrate it analytically.
        let phi = |t: f64| q0[2] + om * t;
        let x = q0[0] + (vx * (phi(t).sin() - phi(0.0).sin()) + vy * (phi(t).cos() - phi(0.0).cos())) / om;
        let y = q0[1] + (-vx * (phi(t).cos() - phi(0.0).cos()) + vy * (phi(t).sin() - phi(0.0).sin())) / om;
        assert!((q[0] - x).abs() < 1e-12 && (q[1] - y).abs() < 1e-12, "{q:?} vs {x} {y}");
        assert!((q[2] - phi(t)).abs() < 1e-12);
        // Just inside the small-angle branch, against the closed form evaluated directly.
        let (om, dt) = (0.99e-4, 1.0);
        let q1 = integrate_pose(&q0, &Vector3::new(vx, vy, om), dt);
        let (p0, p1) = (q0[2], q0[2] + om * dt);
        let x = q0[0] + (vx * (p1.sin() - p0.sin()) + vy * (p1.cos() - p0.cos())) / om;
        let y = q0[1] + (-vx * (p1.cos() - p0.cos()) + vy * (p1.sin() - p0.sin())) / om;
        assert!((q1[0] - x).abs() < 1e-10 && (q1[1] - y).abs() < 1e-10, "{q1:?} vs {x} {y}");
    }
}
