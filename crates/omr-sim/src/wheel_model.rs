//! The wheel-ground model's pieces that need no physics engine: normal loads, the
//! smoothed rolling resistance, the motor envelope and the implicit traction solve.

use omr_core::nalgebra::Vector3;

use crate::robot::MAX_WHEELS;

/// Normal loads of `n` wheels at `pos` carrying the weight `weight` (N) whose center of
/// mass is at `com` (chassis frame), from the planar rigid-plate solution.
///
/// A rigid plate on `n` equally stiff supports deflects as a plane, `N_i = a + b x_i + c y_i`;
/// the three equilibrium equations `sum N_i = W`, `sum N_i x_i = W com_x`,
/// `sum N_i y_i = W com_y` then fix `a, b, c`. For three wheels this is the exact
/// (determinate) statics; for four or more it is the standard resolution of the
/// indeterminacy (equal suspension stiffness). A negative load means the center of mass
/// lies outside what the wheels can carry (the robot would tip): it is clamped to zero and
/// the return value is `true`.
pub fn normal_loads(pos: &[[f64; 2]], weight: f64, com: [f64; 2], out: &mut [f64]) -> bool {
    let n = pos.len();
    // Normal equations G [a b c]^T = W [1 com_x com_y]^T with G = sum [1 x y]^T [1 x y].
    let mut g = [[0.0f64; 3]; 3];
    for p in pos {
        let row = [1.0, p[0], p[1]];
        for i in 0..3 {
            for j in 0..3 {
                g[i][j] += row[i] * row[j];
            }
        }
    }
    let rhs = [weight, weight * com[0], weight * com[1]];
    let abc = solve3(&g, &rhs).unwrap_or([weight / n as f64, 0.0, 0.0]);
    let mut tipping = false;
    for (o, p) in out.iter_mut().zip(pos) {
        let v = abc[0] + abc[1] * p[0] + abc[2] * p[1];
        if v < 0.0 {
            tipping = true;
        }
        *o = v.max(0.0);
    }
    tipping
}

/// `A x = b` for a 3 x 3 system by Cramer's rule; `None` if singular.
pub(crate) fn solve3(a: &[[f64; 3]; 3], b: &[f64; 3]) -> Option<[f64; 3]> {
    let det = |m: &[[f64; 3]; 3]| {
        m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1]) - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
            + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0])
    };
    let d = det(a);
    let scale = a.iter().flatten().fold(0.0f64, |m, x| m.max(x.abs()));
    if d.is_nan() || d.abs() <= 1e-12 * scale * scale * scale {
        return None;
    }
    let mut x = [0.0; 3];
    for k in 0..3 {
        let mut m = *a;
        for i in 0..3 {
            m[i][k] = b[i];
        }
        x[k] = det(&m) / d;
    }
    Some(x)
}

/// Inverse of a symmetric positive definite 3 x 3 matrix (`None` if singular).
pub(crate) fn inverse3(a: &[[f64; 3]; 3]) -> Option<[[f64; 3]; 3]> {
    let mut inv = [[0.0; 3]; 3];
    for k in 0..3 {
        let mut e = [0.0; 3];
        e[k] = 1.0;
        let col = solve3(a, &e)?;
        for i in 0..3 {
            inv[i][k] = col[i];
        }
    }
    Some(inv)
}

/// Rolling-resistance rim force at ground speed `u` (m/s, rim units) under the load `normal`:
/// `c_v u + c_rr N tanh(u / v_s)`, always of the sign of `u` (it dissipates).
#[inline]
pub fn rolling_resistance(u: f64, normal: f64, c_v: f64, c_rr: f64, v_s: f64) -> f64 {
    c_v * u + c_rr * normal * (u / v_s).tanh()
}

/// The secant of [`rolling_resistance`] at `u`: the coefficient `s >= 0` with
/// `rolling_resistance(u) = s u` (at `u = 0`, its limit, the slope there). The plant takes the
/// loss as `-s u'` at the end-of-step speed `u'`, which never reverses a speed in one step.
/// `s` does not grow with `|u|` (`tanh x / x` falls), so the lagged coefficient never
/// overshoots the speed where the loss balances a constant push.
#[inline]
pub fn rolling_secant(u: f64, normal: f64, ground: &crate::robot::Ground) -> f64 {
    let x = u / ground.v_smooth;
    let ratio = if x == 0.0 { 1.0 } else { x.tanh() / x };
    ground.rolling_viscous + ground.rolling_coulomb * normal / ground.v_smooth * ratio
}

/// One piece of [`motor_envelope`] as a function of the wheel speed: full torque, the linear
/// taper between `0.9 w_max` and `w_max` (motoring only), or off beyond `w_max`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Piece {
    /// `|w| <= 0.9 w_max`, or braking, or no speed limit: the clamped command.
    Full,
    /// `0.9 w_max < |w| < w_max` while motoring: tapering to zero.
    Taper,
    /// `|w| >= w_max` while motoring: no torque.
    Off,
}

impl Piece {
    /// The piece the clamped command `t` is on at wheel speed `w`.
    #[inline]
    pub fn of(t: f64, w: f64, w_max: f64) -> Self {
        if !(w_max.is_finite() && t * w > 0.0) || w.abs() <= 0.9 * w_max {
            Self::Full
        } else if w.abs() < w_max {
            Self::Taper
        } else {
            Self::Off
        }
    }

    /// The envelope on this piece as `alpha + beta w` (`beta <= 0`): equal to
    /// [`motor_envelope`] wherever `w` is on the piece.
    #[inline]
    pub fn affine(self, t: f64, w_max: f64) -> (f64, f64) {
        match self {
            Self::Full => (t, 0.0),
            // t (w_max - |w|) / (0.1 w_max), with |w| = w sign(t) while motoring.
            Self::Taper => (10.0 * t, -10.0 * t.abs() / w_max),
            Self::Off => (0.0, 0.0),
        }
    }

    /// One piece from `self` toward `to` (so a solve never jumps over the taper).
    #[inline]
    pub fn toward(self, to: Self) -> Self {
        match (self, to) {
            (Self::Full, Self::Off) | (Self::Off, Self::Full) => Self::Taper,
            _ => to,
        }
    }
}

/// Torque the motor delivers for the command `cmd` at wheel speed `w`: clamped to
/// `±t_max`; motoring torque tapers linearly from full at `0.9 w_max` to zero at `w_max`.
#[inline]
pub fn motor_envelope(cmd: f64, w: f64, t_max: f64, w_max: f64) -> f64 {
    let t = cmd.clamp(-t_max, t_max);
    if w_max.is_finite() && t * w > 0.0 {
        let k = ((w_max - w.abs()) / (0.1 * w_max)).clamp(0.0, 1.0);
        t * k
    } else {
        t
    }
}

/// Inverse of a symmetric positive definite 3 x 3 matrix whose entries may differ by many
/// orders of magnitude (the chassis' mass plus `dt` times stiff losses): scaled to a unit
/// diagonal first (`D A D`, `D = diag(a_ii)^-1/2`), inverted, scaled back. `None` if the
/// diagonal is not positive and finite or the scaled matrix is singular.
pub(crate) fn inverse_spd3(a: &[[f64; 3]; 3]) -> Option<[[f64; 3]; 3]> {
    let mut d = [0.0; 3];
    for k in 0..3 {
        if !(a[k][k] > 0.0 && a[k][k].is_finite()) {
            return None;
        }
        d[k] = 1.0 / a[k][k].sqrt();
    }
    let mut s = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            s[i][j] = d[i] * a[i][j] * d[j];
        }
    }
    let si = inverse3(&s)?;
    let mut out = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            out[i][j] = d[i] * si[i][j] * d[j];
        }
    }
    Some(out)
}

/// Inverse of the sub-matrix of `a` on the indices with `free[i]` (the others are left 0),
/// by Gauss-Jordan with partial pivoting; `None` if singular.
pub(crate) fn invert_free(
    n: usize,
    a: &[[f64; MAX_WHEELS]; MAX_WHEELS],
    free: &[bool; MAX_WHEELS],
) -> Option<[[f64; MAX_WHEELS]; MAX_WHEELS]> {
    let mut idx = [0usize; MAX_WHEELS];
    let mut m = 0;
    for i in 0..n {
        if free[i] {
            idx[m] = i;
            m += 1;
        }
    }
    let mut w = [[0.0f64; 2 * MAX_WHEELS]; MAX_WHEELS];
    for r in 0..m {
        for c in 0..m {
            w[r][c] = a[idx[r]][idx[c]];
        }
        w[r][m + r] = 1.0;
    }
    for col in 0..m {
        let piv = (col..m).max_by(|&x, &y| w[x][col].abs().total_cmp(&w[y][col].abs()))?;
        if w[piv][col].abs() < 1e-300 || !w[piv][col].is_finite() {
            return None;
        }
        w.swap(col, piv);
        let d = w[col][col];
        for c in 0..2 * m {
            w[col][c] /= d;
        }
        for r in 0..m {
            if r != col {
                let f = w[r][col];
                if f != 0.0 {
                    for c in 0..2 * m {
                        w[r][c] -= f * w[col][c];
                    }
                }
            }
        }
    }
    let mut inv = [[0.0; MAX_WHEELS]; MAX_WHEELS];
    for r in 0..m {
        for c in 0..m {
            inv[idx[r]][idx[c]] = w[r][m + c];
        }
    }
    Some(inv)
}

/// The traction solve `A f = b`, each `|f_i| <= limit[i]`, for the wheels without
/// `fixed[i]`: one product with `inv` (the inverse of `A` on those wheels) when it is given
/// and its solution is within every limit, projected Gauss-Seidel ([`pgs`]) from that point
/// otherwise.
pub(crate) fn solve_traction(
    n: usize,
    inv: Option<&[[f64; MAX_WHEELS]; MAX_WHEELS]>,
    a: &[[f64; MAX_WHEELS]; MAX_WHEELS],
    rhs: &[f64; MAX_WHEELS],
    limit: &[f64; MAX_WHEELS],
    fixed: &[bool; MAX_WHEELS],
    f: &mut [f64; MAX_WHEELS],
) {
    let mut inside = false;
    if let Some(inv) = inv {
        inside = true;
        for i in 0..n {
            if !fixed[i] {
                let mut x = 0.0;
                for j in 0..n {
                    x += inv[i][j] * rhs[j];
                }
                f[i] = x;
                inside &= x.abs() <= limit[i];
            }
        }
    }
    if !inside {
        pgs(n, a, rhs, limit, fixed, f);
    }
}

/// The implicit, box-constrained traction solve of one step (see the crate docs).
///
/// Finds rim forces `f` with `A f = b` for the wheels in contact, each within
/// `±limit[i]`, by projected Gauss-Seidel from the warm start in `f`. Wheels with
/// `fixed[i]` keep `f[i]` (already folded into `b` by the caller). `A` is symmetric
/// positive definite, strongly diagonally dominant for realistic wheels, so this converges
/// in a few sweeps. Returns the number of sweeps.
pub(crate) fn pgs(
    n: usize,
    a: &[[f64; MAX_WHEELS]; MAX_WHEELS],
    b: &[f64; MAX_WHEELS],
    limit: &[f64; MAX_WHEELS],
    fixed: &[bool; MAX_WHEELS],
    f: &mut [f64; MAX_WHEELS],
) -> usize {
    const SWEEPS: usize = 64;
    for i in 0..n {
        if !fixed[i] {
            f[i] = f[i].clamp(-limit[i], limit[i]);
        }
    }
    for sweep in 1..=SWEEPS {
        let mut change = 0.0f64;
        let mut size = 0.0f64;
        for i in 0..n {
            if fixed[i] {
                continue;
            }
            let mut r = b[i];
            for j in 0..n {
                if j != i && !fixed[j] {
                    r -= a[i][j] * f[j];
                }
            }
            let new = (r / a[i][i]).clamp(-limit[i], limit[i]);
            change = change.max((new - f[i]).abs());
            size = size.max(new.abs());
            f[i] = new;
        }
        if change <= 1e-13 * (1.0 + size) {
            return sweep;
        }
    }
    SWEEPS
}

/// `b . v` for a row of `B` (chassis frame).
#[inline]
pub(crate) fn dot3(b: &[f64; 3], v: &Vector3<f64>) -> f64 {
    b[0] * v[0] + b[1] * v[1] + b[2] * v[2]
}

/// `a . b`.
#[inline]
pub(crate) fn dot3a(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// `m v`.
#[inline]
pub(crate) fn mat3_vec(m: &[[f64; 3]; 3], v: &[f64; 3]) -> [f64; 3] {
    [dot3a(&m[0], v), dot3a(&m[1], v), dot3a(&m[2], v)]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn centered_load_is_shared_equally_and_offsets_shift_it() {
        let p = [[0.2, 0.1], [0.2, -0.1], [-0.2, 0.1], [-0.2, -0.1]];
        let mut n = [0.0; 4];
        assert!(!normal_loads(&p, 400.0, [0.0, 0.0], &mut n));
        assert!(n.iter().all(|x| (x - 100.0).abs() < 1e-12));
        normal_loads(&p, 400.0, [0.1, 0.0], &mut n);
        // Moment balance about y: front pair carries W (1/2 + e / (2 lx)) = 300 N.
        assert!((n[0] + n[1] - 300.0).abs() < 1e-9 && (n[2] + n[3] - 100.0).abs() < 1e-9);
        assert!(normal_loads(&p, 400.0, [0.5, 0.0], &mut n));
        assert!(n.iter().all(|x| *x >= 0.0));
    }

    #[test]
    fn motor_envelope_tapers_only_when_motoring() {
        assert_eq!(motor_envelope(10.0, 0.0, 5.0, 10.0), 5.0);
        assert!((motor_envelope(5.0, 9.5, 5.0, 10.0) - 2.5).abs() < 1e-12);
        assert_eq!(motor_envelope(5.0, 10.5, 5.0, 10.0), 0.0);
        assert_eq!(motor_envelope(-5.0, 10.5, 5.0, 10.0), -5.0);
        assert_eq!(motor_envelope(3.0, 1e9, 5.0, f64::INFINITY), 3.0);
    }
}
