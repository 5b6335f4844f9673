//! The planar rotation `J(phi)` between body and world frames, and its derivative.

use nalgebra::{Matrix3, Vector3};

use crate::Real;

/// `J(phi)` and its transpose for one heading, with `sin` and `cos` computed once.
///
/// `J = [[c, -s, 0], [s, c, 0], [0, 0, 1]]` maps body velocities to world velocities
/// (`dq = J v`); `J^-1 = J^T`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Rotation<T: Real> {
    /// `sin(phi)`.
    pub sin: T,
    /// `cos(phi)`.
    pub cos: T,
}

impl<T: Real> Rotation<T> {
    /// The rotation by heading `phi` (rad).
    #[inline]
    pub fn new(phi: T) -> Self {
        let (sin, cos) = phi.sin_cos_libm();
        Self { sin, cos }
    }

    /// `J x`: body frame to world frame.
    #[inline]
    pub fn to_world(&self, x: &Vector3<T>) -> Vector3<T> {
        let (s, c) = (self.sin, self.cos);
        Vector3::new(c * x[0] - s * x[1], s * x[0] + c * x[1], x[2])
    }

    /// `J^T x`: world frame to body frame.
    #[inline]
    pub fn to_body(&self, x: &Vector3<T>) -> Vector3<T> {
        let (s, c) = (self.sin, self.cos);
        Vector3::new(c * x[0] + s * x[1], c * x[1] - s * x[0], x[2])
    }

    /// `dJ x` for yaw rate `w` (rad/s): `dJ = w [[-s, -c, 0], [c, -s, 0], [0, 0, 0]]`.
    #[inline]
    pub fn derivative_times(&self, w: T, x: &Vector3<T>) -> Vector3<T> {
        let (s, c) = (self.sin, self.cos);
        Vector3::new(w * (-s * x[0] - c * x[1]), w * (c * x[0] - s * x[1]), T::zero())
    }

    /// The matrix `J`.
    pub fn matrix(&self) -> Matrix3<T> {
        let (s, c) = (self.sin, self.cos);
        let (o, l) = (T::zero(), T::one());
        Matrix3::new(c, -s, o, s, c, o, o, o, l)
    }
}
