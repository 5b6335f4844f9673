//! The stateless parts of the law that other code needs too: steps 1-5 of control-law.md
//! ([`Tracking`]), the norm of a 3-vector the step uses ([`norm3`]) and the heading wrap
//! of step 1 ([`wrap_angle`]). The step computes them here, and so can a simulator, a
//! logger or a baseline controller, with the same operations in the same order.

use nalgebra::Vector3;

use crate::Real;
use crate::kinematics::Rotation;

/// What the controller measures and is asked to follow at one instant.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Input<T: Real> {
    /// Measured pose `[x, y, phi]` in the world frame. Units: m, m, rad.
    pub q: Vector3<T>,
    /// Measured velocity `[vx, vy, w]` in the body frame. Units: m/s, m/s, rad/s.
    pub v: Vector3<T>,
    /// Desired pose, world frame. Units: m, m, rad.
    pub q_d: Vector3<T>,
    /// Desired velocity `dq_d/dt`, world frame. Units: m/s, m/s, rad/s.
    pub dq_d: Vector3<T>,
    /// Desired acceleration `d^2 q_d/dt^2`, world frame. Units: m/s^2, m/s^2, rad/s^2.
    pub ddq_d: Vector3<T>,
}

impl<T: Real> Input<T> {
    /// All five vectors zero.
    pub fn zeros() -> Self {
        let z = Vector3::zeros();
        Self { q: z, v: z, q_d: z, dq_d: z, ddq_d: z }
    }

    pub(crate) fn all_finite(&self) -> bool {
        [&self.q, &self.v, &self.q_d, &self.dq_d, &self.ddq_d].iter().all(|v| v.iter().all(|x| x.is_finite()))
    }
}

/// Steps 1-5 of control-law.md: the tracking errors and the virtual reference.
///
/// All world frame except `v_r` and `dv_r` (body frame). Computed from the measurement
/// and the reference in an [`Input`], the gain `lam` and the rotation `J(phi)` of the
/// measured heading `q[2]`. The rotation is an argument so that a caller whose `sin` and
/// `cos` come from elsewhere (a host `std` build) gets the rest bit for bit as the step
/// computes it; the step itself uses [`Rotation::new`] (`libm`).
#[derive(Clone, Copy, Debug, PartialEq)]
#[non_exhaustive]
pub struct Tracking<T: Real> {
    /// Step 1: `e = q_d - q`, heading wrapped to (-pi, pi] ([`wrap_angle`]). Units: m, m, rad.
    pub e: Vector3<T>,
    /// Step 2: `de = dq_d - J v`. Units: m/s, m/s, rad/s.
    pub de: Vector3<T>,
    /// Step 3 (eq. 7): `s = de + lam e`. Units: m/s, m/s, rad/s.
    pub s: Vector3<T>,
    /// Step 4: `dq_r = dq_d + lam e`. Units: m/s, m/s, rad/s.
    pub dq_r: Vector3<T>,
    /// Step 4: `ddq_r = ddq_d + lam de`. Units: m/s^2, m/s^2, rad/s^2.
    pub ddq_r: Vector3<T>,
    /// Step 5 (eq. 8): `v_r = J^T dq_r`, body frame. Units: m/s, m/s, rad/s.
    pub v_r: Vector3<T>,
    /// Step 5 (eq. 8): `dv_r = J^T (ddq_r - dJ v_r)`, body frame, with `dJ` at the
    /// measured yaw rate `v[2]`. Units: m/s^2, m/s^2, rad/s^2.
    pub dv_r: Vector3<T>,
}

impl<T: Real> Tracking<T> {
    /// Steps 1-5 for `input`, with `rot = J(input.q[2])` and the gain `lam`. No checks:
    /// non-finite inputs give non-finite results (the step refuses them before this).
    #[inline(always)]
    pub fn new(rot: &Rotation<T>, input: &Input<T>, lam: &Vector3<T>) -> Self {
        let Input { q, v, q_d, dq_d, ddq_d } = *input;
        let mut e = q_d - q;
        e[2] = wrap_angle(e[2]);
        let de = dq_d - rot.to_world(&v);
        let le = lam.component_mul(&e);
        let s = de + le;
        let dq_r = dq_d + le;
        let ddq_r = ddq_d + lam.component_mul(&de);
        let v_r = rot.to_body(&dq_r);
        let dv_r = rot.to_body(&(ddq_r - rot.derivative_times(v[2], &v_r)));
        Self { e, de, s, dq_r, ddq_r, v_r, dv_r }
    }
}

/// Euclidean norm of a 3-vector that neither underflows nor overflows: the plain sum of
/// squares (in nalgebra's order) when it is comfortably normal, a rescaled one otherwise
/// (tiny `s_b` must still give a unit direction for the robust term). Where the plain sum
/// is normal, bit-identical to nalgebra's `norm()`; NaN when an entry is NaN.
#[inline]
pub fn norm3<T: Real>(v: &Vector3<T>) -> T {
    let n2 = v.norm_squared();
    if n2 >= T::MIN_POSITIVE / T::EPS && n2 <= T::MAX {
        return T::sqrt_fast(n2);
    }
    // The largest magnitude below skips NaN entries: a NaN must not come out as a number.
    if n2.partial_cmp(&T::zero()).is_none() {
        return n2;
    }
    let m = v.amax();
    if m == T::zero() || !m.is_finite() {
        return m;
    }
    m * T::sqrt_fast((v / m).norm_squared())
}

/// Wraps an angle to (-pi, pi]: `atan2(sin a, cos a)`. Inside the interval that is `a`
/// itself up to round-off, so `a` is returned unchanged there (and no transcendental runs).
#[inline]
pub fn wrap_angle<T: Real>(a: T) -> T {
    let pi = T::pi();
    if a > -pi && a <= pi {
        a
    } else {
        let (s, c) = a.sin_cos_libm();
        let r = s.atan2_libm(c);
        // atan2 returns -pi for sin = -0: the interval is closed at +pi.
        if r <= -pi { pi } else { r }
    }
}
