//! The robot's rigid-body model in closed form, from its parameters: what the computed-torque
//! oracle (`ct`) cancels, what the offline fit of the RBF prior (NN-A) learns from, and
//! where the theorem-1 bound takes `D_qmin` from.
//!
//! Body frame, generalized velocity `v = [vx, vy, omega]` of the chassis origin (the center
//! of the wheel layout):
//!
//! `tau = M dv + C(v) v + F(v)`
//!
//! - `M`: chassis (plus the robot's own payload, taken as rigid at its offset `c`), plus the
//!   wheels' rotational inertia reflected to the body, `(J / r^2) B B^T` (with friction on;
//!   ideal wheels are massless). That term is exact while the wheels roll: a rim force `f_i`
//!   must also spin wheel `i` up, `J dw_i = t_i - r f_i` with `r w_i = b_i . v`.
//! - `C(v) = m omega [[0, -1, -c_x], [1, 0, -c_y], [c_x, c_y, 0]]`: skew-symmetric (so
//!   `x^T C x = 0`), and `C(v) v` is the exact centripetal and Coriolis wrench of a rigid
//!   body whose center of mass sits at `c` (for `c = 0`: `[-m omega vy, m omega vx, 0]`).
//! - `F(v) = D v + F_c(v)`: the wheel-ground losses of the plant in closed form, summed over
//!   the wheels. `D = sum_i (c_v b_i b_i^T + c_roll g_i g_i^T)` is the viscous part (rolling
//!   loss along the drive vector `b_i`, roller friction across it, `g_i` the unit vector
//!   across `d_i` as a wrench direction); `F_c = sum_i c_rr N_i tanh(b_i . v / v_s) b_i` is
//!   the smoothed Coulomb rolling resistance, `N_i` the static normal loads.
//!
//! *Nominal* here means: the robot's parameters as given (start of the run), no floor
//! regions, no events (a payload dropped mid-run or a failed wheel is not in the model), no
//! traction limit.

use omr_core::nalgebra::{Matrix3, Vector3};

use crate::error::SimError;
use crate::robot::{GRAVITY, Layout, MAX_WHEELS, Robot};
use crate::wheel_model::normal_loads;

/// The closed-form model of a robot (see the module docs).
#[derive(Clone, Debug, PartialEq)]
pub struct RigidModel {
    /// `M`, body frame, wheels included.
    pub mass_matrix: Matrix3<f64>,
    /// Total mass moving with the chassis, kg.
    pub mass: f64,
    /// Center of mass in the chassis frame, m.
    pub com: [f64; 2],
    /// The viscous part `D` of the losses, body frame.
    pub viscous: Matrix3<f64>,
    /// Coulomb rolling resistance per wheel: `c_rr N_i` (N), along `b_i`.
    coulomb: [f64; MAX_WHEELS],
    b: [Vector3<f64>; MAX_WHEELS],
    n: usize,
    v_smooth: f64,
}

impl RigidModel {
    /// The model of `robot` with the wheel-ground model on (`friction = true`) or ideal,
    /// massless, lossless wheels (`false`, as [`crate::PlantOptions::friction`]).
    pub fn new(robot: &Robot, friction: bool) -> Result<Self, SimError> {
        robot.validate()?;
        let layout = Layout::new(robot)?;
        let n = layout.n;
        let (mut m, mut iz, mut com) = (robot.mass, robot.inertia, [0.0, 0.0]);
        if let Some(p) = &robot.payload {
            let mt = m + p.mass;
            com = [p.mass * p.offset[0] / mt, p.mass * p.offset[1] / mt];
            iz += p.inertia + p.mass * (p.offset[0] * p.offset[0] + p.offset[1] * p.offset[1]);
            m = mt;
        }
        // About the chassis origin, with the center of mass at `com`.
        let mut mm = Matrix3::new(m, 0.0, -m * com[1], 0.0, m, m * com[0], -m * com[1], m * com[0], iz);
        let mut d = Matrix3::zeros();
        let mut b = [Vector3::zeros(); MAX_WHEELS];
        let mut coulomb = [0.0; MAX_WHEELS];
        let mut loads = [0.0; MAX_WHEELS];
        normal_loads(&layout.pos[..n], m * GRAVITY, com, &mut loads[..n]);
        let g = &robot.ground;
        let r = robot.wheel.radius;
        for i in 0..n {
            b[i] = Vector3::new(layout.b[i][0], layout.b[i][1], layout.b[i][2]);
            if friction {
                let ([px, py], [dx, dy]) = (layout.pos[i], layout.drive[i]);
                let dn = dx.hypot(dy);
                let (ex, ey) = (-dy / dn, dx / dn);
                let gi = Vector3::new(ex, ey, px * ey - py * ex);
                d += b[i] * b[i].transpose() * g.rolling_viscous + gi * gi.transpose() * g.roller_viscous;
                coulomb[i] = g.rolling_coulomb * loads[i];
                mm += b[i] * b[i].transpose() * (robot.wheel.inertia / (r * r));
            }
        }
        Ok(Self { mass_matrix: mm, mass: m, com, viscous: d, coulomb, b, n, v_smooth: g.v_smooth })
    }

    /// The Coulomb rolling resistance per wheel, `c_rr N_i` (N), in the layout's order.
    pub fn rolling_resistance(&self) -> &[f64] {
        &self.coulomb[..self.n]
    }

    /// The rim speed over which the rolling resistance changes sign, m/s.
    pub fn rolling_speed(&self) -> f64 {
        self.v_smooth
    }

    /// `C(v) x`.
    #[inline]
    pub fn coriolis(&self, v: &Vector3<f64>, x: &Vector3<f64>) -> Vector3<f64> {
        let k = self.mass * v[2];
        let [cx, cy] = self.com;
        Vector3::new(k * (-x[1] - cx * x[2]), k * (x[0] - cy * x[2]), k * (cx * x[0] + cy * x[1]))
    }

    /// The losses `F(v) = D v + F_c(v)` (the wrench the drive must supply against them).
    #[inline]
    pub fn friction(&self, v: &Vector3<f64>) -> Vector3<f64> {
        let mut f = self.viscous * v;
        for i in 0..self.n {
            if self.coulomb[i] != 0.0 {
                f += self.b[i] * (self.coulomb[i] * (self.b[i].dot(v) / self.v_smooth).tanh());
            }
        }
        f
    }

    /// The Coulomb part of [`RigidModel::friction`] alone, `F_c(v) = sum_i b_i c_i
    /// tanh(b_i . v / v_smooth)`: the rolling resistance a viscous model leaves out (zero
    /// on a plant without it).
    #[inline]
    pub fn coulomb(&self, v: &Vector3<f64>) -> Vector3<f64> {
        let mut f = Vector3::zeros();
        for i in 0..self.n {
            if self.coulomb[i] != 0.0 {
                f += self.b[i] * (self.coulomb[i] * (self.b[i].dot(v) / self.v_smooth).tanh());
            }
        }
        f
    }

    /// `M dv + C(v) v + F(v)`: the wrench that gives acceleration `dv` at velocity `v`.
    pub fn inverse_dynamics(&self, dv: &Vector3<f64>, v: &Vector3<f64>) -> Vector3<f64> {
        self.mass_matrix * dv + self.coriolis(v, v) + self.friction(v)
    }

    /// Smallest eigenvalue of `D` (the world-frame `D_q = J D J^T` has the same
    /// eigenvalues): the `D_qmin` of theorem 1.
    pub fn viscous_min(&self) -> f64 {
        self.viscous.symmetric_eigenvalues().iter().fold(f64::INFINITY, |m, x| m.min(*x))
    }

    /// Largest Coulomb rolling-resistance wrench component, N (or N m): what a viscous model
    /// leaves out.
    pub fn coulomb_bound(&self) -> Vector3<f64> {
        let mut s = Vector3::zeros();
        for i in 0..self.n {
            s += self.b[i].abs() * self.coulomb[i];
        }
        s
    }
}
