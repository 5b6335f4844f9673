//! The plant's solver caches: quantities derived from the configuration, the payload and
//! the faults, kept so that a step does not recompute them. Not state: each is rebuilt from
//! the plant's state ([`SolverCache::new`], [`SolverCache::update_mass`],
//! [`SolverCache::refresh`]) whenever what it derives from changes.

use serde::{Deserialize, Serialize};

use crate::disturbance::WheelFault;
use crate::robot::{Layout, MAX_WHEELS, Robot};
use crate::wheel_model::{dot3a, mat3_vec};
use crate::wheel_model::{inverse3, invert_free};

#[derive(Clone, Copy, Debug, Serialize, Deserialize)]
pub(crate) struct SolverCache {
    /// `B_i^T M^-1 B_j` (chassis, plus a rigidly mounted payload).
    pub btmb: [[f64; MAX_WHEELS]; MAX_WHEELS],
    /// The ideal-wheel path's traction matrix for the current faults, which wheels it
    /// solves for (`free`), and the inverse of that block.
    pub a_mat: [[f64; MAX_WHEELS]; MAX_WHEELS],
    pub a_inv: Option<[[f64; MAX_WHEELS]; MAX_WHEELS]>,
    pub free: [bool; MAX_WHEELS],
    /// Normal loads and the tipping flag, while they cannot change (no swaying payload).
    pub loads: Option<([f64; MAX_WHEELS], bool)>,
    /// The mass matrix the traction solve predicts with (chassis frame: the chassis plus a
    /// rigidly mounted payload), and its inverse.
    pub mass: [[f64; 3]; 3],
    pub minv: [[f64; 3]; 3],
    /// `|d_i|`.
    pub dnorm: [f64; MAX_WHEELS],
    /// The motor lag's factor per step, `1 - exp(-dt / lag)` (1 without lag).
    pub lag_alpha: f64,
}

impl SolverCache {
    /// The constant part for `robot` on `layout` at step `dt`; the rest is filled by
    /// [`Self::update_mass`].
    pub(crate) fn new(robot: &Robot, layout: &Layout, dt: f64) -> Self {
        let mut dnorm = [1.0; MAX_WHEELS];
        for i in 0..layout.n {
            dnorm[i] = layout.drive[i][0].hypot(layout.drive[i][1]);
        }
        let lag_alpha = if robot.motor.lag > 0.0 { 1.0 - (-dt / robot.motor.lag).exp() } else { 1.0 };
        Self {
            btmb: [[0.0; MAX_WHEELS]; MAX_WHEELS],
            a_mat: [[0.0; MAX_WHEELS]; MAX_WHEELS],
            a_inv: None,
            free: [false; MAX_WHEELS],
            loads: None,
            mass: [[0.0; 3]; 3],
            minv: [[0.0; 3]; 3],
            dnorm,
            lag_alpha,
        }
    }

    /// After the mass matrix became `mm` (a reset, a payload on or off): it, its inverse,
    /// `B^T M^-1 B` and the traction matrix; the cached loads are dropped.
    pub(crate) fn update_mass(
        &mut self,
        robot: &Robot,
        layout: &Layout,
        mm: &[[f64; 3]; 3],
        friction: bool,
        dt: f64,
        faults: &[WheelFault; MAX_WHEELS],
    ) {
        self.loads = None;
        self.mass = *mm;
        let (m, i) = (robot.mass, robot.inertia);
        // Positive definite by construction (masses and inertias are validated positive).
        self.minv = inverse3(mm).unwrap_or([[1.0 / m, 0.0, 0.0], [0.0, 1.0 / m, 0.0], [0.0, 0.0, 1.0 / i]]);
        let n = layout.n;
        for a in 0..n {
            let mb = mat3_vec(&self.minv, &layout.b[a]);
            for b in 0..n {
                self.btmb[b][a] = dot3a(&layout.b[b], &mb);
            }
        }
        self.refresh(n, friction, dt, faults);
    }

    /// The ideal-wheel path's cached traction matrix: `A = dt B^T M^-1 B` over the stuck
    /// wheels (the only ones it solves for; a stuck rim has no wheel term), and the inverse
    /// of that block. The friction path builds its own `A` every step (it moves with the
    /// losses and the motor taper), so with friction no wheel is in the block.
    pub(crate) fn refresh(&mut self, n: usize, friction: bool, dt: f64, faults: &[WheelFault; MAX_WHEELS]) {
        for i in 0..n {
            self.free[i] = !friction && faults[i] == WheelFault::Stuck;
        }
        self.a_mat = [[0.0; MAX_WHEELS]; MAX_WHEELS];
        for i in 0..n {
            for j in 0..n {
                if self.free[i] && self.free[j] {
                    self.a_mat[i][j] = dt * self.btmb[i][j];
                }
            }
        }
        self.a_inv = invert_free(n, &self.a_mat, &self.free);
    }
}
