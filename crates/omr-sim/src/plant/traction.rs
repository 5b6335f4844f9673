//! Traction and wheel dynamics: the rim force the ground gives each wheel in one step, and
//! each wheel's speed and delivered torque after it. Pure functions over fixed arrays: the
//! plant gathers what they read ([`Setup`], the wheel arrays [`Wheels`]) and applies what
//! they return ([`Traction`]) to the rapier world. The per-wheel models they build on (the
//! motor envelope, rolling resistance, the solve) are [`crate::wheel_model`]'s.

use omr_core::nalgebra::Vector3;

use super::cache::SolverCache;
use super::wheels::Wheels;
use crate::disturbance::WheelFault;
use crate::robot::{Ground, Layout, MAX_WHEELS, Motor};
use crate::wheel_model::{
    Piece, dot3, dot3a, inverse_spd3, invert_free, mat3_vec, motor_envelope, rolling_secant, solve_traction,
};

/// How many times one step may move a motor to the next piece of its envelope (full
/// torque, taper, off) when the end-of-step wheel speed lands on another piece than the one
/// the step was solved on; after the last, the step keeps its last solution.
pub const MOTOR_PIECE_TRIES: usize = 3;

/// What one step's traction solve gives the chassis and the wheel state (per wheel).
pub(super) struct Traction {
    /// Rim force along the drive direction, N.
    pub force: [f64; MAX_WHEELS],
    /// Whether the wheel is at its friction limit.
    pub slipping: [bool; MAX_WHEELS],
    /// Rolling and roller losses, chassis frame, N.
    pub loss: [[f64; 2]; MAX_WHEELS],
    /// Friction coefficient under the wheel.
    pub mu: [f64; MAX_WHEELS],
}

/// What a traction solve reads besides the wheel arrays, gathered by the plant each step.
pub(super) struct Setup<'a> {
    /// The wheel geometry in use: positions, drive directions, `B`, radius, wheel count.
    pub layout: &'a Layout,
    /// Physics step, s.
    pub dt: f64,
    /// The motors' rating.
    pub motor: Motor,
    /// Each wheel's inertia about its axle, kg m^2.
    pub wheel_inertia: f64,
    /// The floor under the wheels now.
    pub ground: Ground,
    /// Fraction of the rated torque the motors deliver now (derating).
    pub torque_scale: f64,
    /// The solver caches (the mass matrix's inverse, the ideal path's traction matrix).
    pub cache: &'a SolverCache,
}

/// Ideal wheels (`friction = false`): the motor envelope at the current wheel speed, no
/// losses, no traction limit; only a stuck wheel's rim force is solved for (the others
/// push with exactly `t / r`). Returns the rim forces, the slipping flags (none), the
/// losses (none) and the friction coefficients.
pub(super) fn ideal(
    s: &Setup<'_>,
    wh: &mut Wheels,
    cmd: &[f64; MAX_WHEELS],
    v: &Vector3<f64>,
    wd: &Vector3<f64>,
    mu: &[f64; MAX_WHEELS],
) -> Traction {
    let (n, dt, r, motor) = (s.layout.n, s.dt, s.layout.radius, s.motor);
    for i in 0..n {
        let target = match wh.faults[i] {
            WheelFault::None => motor_envelope(cmd[i], wh.w[i], motor.torque_max * s.torque_scale, motor.speed_max),
            _ => 0.0,
        };
        wh.torque[i] = if wh.faults[i] == WheelFault::None {
            wh.torque[i] + s.cache.lag_alpha * (target - wh.torque[i])
        } else {
            0.0
        };
    }
    let mut fixed = [false; MAX_WHEELS];
    let mut f = wh.force;
    for i in 0..n {
        fixed[i] = !s.cache.free[i];
        if fixed[i] {
            f[i] = wh.torque[i] / r;
        }
    }
    let mut known = *wd;
    for i in 0..n {
        if fixed[i] {
            let b = &s.layout.b[i];
            known += Vector3::new(b[0], b[1], b[2]) * f[i];
        }
    }
    let acc = mat3_vec(&s.cache.minv, &[known[0], known[1], known[2]]);
    // Rotation of the chassis frame during the step (the C(v) v term).
    let vpred = [v[0] + dt * (acc[0] + v[2] * v[1]), v[1] + dt * (acc[1] - v[2] * v[0]), v[2] + dt * acc[2]];
    let mut rhs = [0.0; MAX_WHEELS];
    let mut any_free = false;
    for i in 0..n {
        if fixed[i] {
            continue;
        }
        any_free = true;
        // Only stuck wheels are solved for here: their rim does not turn.
        rhs[i] = -dot3a(&s.layout.b[i], &vpred);
    }
    if any_free {
        let limit = [f64::INFINITY; MAX_WHEELS];
        solve_traction(n, s.cache.a_inv.as_ref(), &s.cache.a_mat, &rhs, &limit, &fixed, &mut f);
    }
    for i in 0..n {
        if wh.faults[i] == WheelFault::Stuck {
            wh.w[i] = 0.0;
        }
    }
    Traction { force: f, slipping: [false; MAX_WHEELS], loss: [[0.0; 2]; MAX_WHEELS], mu: *mu }
}

/// Wheels with friction: the traction solve (rim forces such that every rolling wheel
/// ends the step without slip, within the friction limit; see the crate docs), with the
/// two stiff terms taken implicitly, at the end-of-step velocity, so that no accepted
/// parameter makes the step overshoot:
///
/// - the losses (rolling resistance along each drive direction, roller friction across
///   it) as `-C v'`, `C = sum_i s_i b_i b_i^T + c_roller g_i g_i^T` with `s_i` the secant
///   `rolling_resistance(u_i) / u_i` at the current ground speed (`>= 0`, so `C` is
///   positive semi-definite and the losses dissipate: `-v'^T C v' <= 0`); the chassis
///   then solves `(M + dt C) v' = M v + dt (F + B f)`;
/// - the motor's speed taper at the end-of-step wheel speed `w'`: on each piece of the
///   envelope (full torque, taper, off) the torque is affine in `w'` and the wheel's
///   equation `J (w' - w) = dt (t(w') - r f)` is solved for `w'` exactly; the piece is
///   guessed from the current speed and moved toward the one the solution lands on, at
///   most [`MOTOR_PIECE_TRIES`] times.
///
/// Returns the rim forces, the slipping flags, the losses (chassis frame, per wheel) and
/// the friction coefficients.
pub(super) fn implicit(
    s: &Setup<'_>,
    wh: &mut Wheels,
    cmd: &[f64; MAX_WHEELS],
    v: &Vector3<f64>,
    wd: &Vector3<f64>,
    normal: &[f64; MAX_WHEELS],
    mu: &[f64; MAX_WHEELS],
) -> Traction {
    let (n, dt, r, jw) = (s.layout.n, s.dt, s.layout.radius, s.wheel_inertia);
    let motor = s.motor;
    let ground = s.ground;
    let t_max = motor.torque_max * s.torque_scale;

    // Loss matrix C and the chassis' effective mass M + dt C.
    let mm = &s.cache.mass;
    let mut meff = *mm;
    let mut secant = [0.0; MAX_WHEELS];
    let mut gv = [[0.0; 3]; MAX_WHEELS];
    for i in 0..n {
        let (b, p, d) = (s.layout.b[i], s.layout.pos[i], s.layout.drive[i]);
        secant[i] = rolling_secant(dot3(&b, v), normal[i], &ground);
        let e = [-d[1] / s.cache.dnorm[i], d[0] / s.cache.dnorm[i]];
        gv[i] = [e[0], e[1], p[0] * e[1] - p[1] * e[0]];
        for a in 0..3 {
            for c in 0..3 {
                meff[a][c] += dt * (secant[i] * b[a] * b[c] + ground.roller_viscous * gv[i][a] * gv[i][c]);
            }
        }
    }
    let meff_inv = inverse_spd3(&meff).unwrap_or(s.cache.minv);
    // The end-of-step velocity without rim forces, and the rim forces' effect on it.
    let vfree = [v[0] + dt * v[2] * v[1], v[1] - dt * v[2] * v[0], v[2]];
    let mv = mat3_vec(mm, &vfree);
    let vpred = mat3_vec(&meff_inv, &[mv[0] + dt * wd[0], mv[1] + dt * wd[1], mv[2] + dt * wd[2]]);
    let mut mb = [[0.0; 3]; MAX_WHEELS];
    for j in 0..n {
        mb[j] = mat3_vec(&meff_inv, &s.layout.b[j]);
    }

    let mut limit = [f64::INFINITY; MAX_WHEELS];
    for i in 0..n {
        limit[i] = mu[i] * normal[i] / s.cache.dnorm[i];
    }
    let working: [bool; MAX_WHEELS] = core::array::from_fn(|i| i < n && wh.faults[i] == WheelFault::None);
    let stuck: [bool; MAX_WHEELS] = core::array::from_fn(|i| i < n && wh.faults[i] == WheelFault::Stuck);
    let mut t_cmd = [0.0; MAX_WHEELS];
    let mut piece = [Piece::Full; MAX_WHEELS];
    for i in 0..n {
        if working[i] {
            t_cmd[i] = cmd[i].clamp(-t_max, t_max);
            piece[i] = Piece::of(t_cmd[i], wh.w[i], motor.speed_max);
        }
    }
    let fixed = [false; MAX_WHEELS];
    let mut f = wh.force;
    let mut w_end = [0.0; MAX_WHEELS];
    let mut torque = [0.0; MAX_WHEELS];
    for attempt in 1..=MOTOR_PIECE_TRIES {
        // Wheel i's torque on its piece: tau = ta + tb w' (tb <= 0), and its equation
        // J (w' - w) = dt (tau - r f) gives w' = (J w + dt ta - dt r f) / (J - dt tb).
        let mut ta = [0.0; MAX_WHEELS];
        let mut tb = [0.0; MAX_WHEELS];
        for i in 0..n {
            if working[i] {
                let (alpha, beta) = piece[i].affine(t_cmd[i], motor.speed_max);
                ta[i] = wh.torque[i] + s.cache.lag_alpha * (alpha - wh.torque[i]);
                tb[i] = s.cache.lag_alpha * beta;
            }
        }
        let mut a = [[0.0; MAX_WHEELS]; MAX_WHEELS];
        let mut rhs = [0.0; MAX_WHEELS];
        for i in 0..n {
            for j in 0..n {
                a[i][j] = dt * dot3a(&s.layout.b[i], &mb[j]);
            }
            let jd = jw - dt * tb[i];
            let rim = if stuck[i] {
                0.0
            } else {
                a[i][i] += dt * r * r / jd;
                if tb[i] == 0.0 { r * wh.w[i] + dt * r * ta[i] / jw } else { r * (jw * wh.w[i] + dt * ta[i]) / jd }
            };
            rhs[i] = rim - dot3a(&s.layout.b[i], &vpred);
        }
        // Every wheel rolling: one solve. If some wheel would need more than friction
        // gives, projected Gauss-Seidel from that point.
        let inv = invert_free(n, &a, &[true; MAX_WHEELS]);
        solve_traction(n, inv.as_ref(), &a, &rhs, &limit, &fixed, &mut f);
        let mut settled = true;
        for i in 0..n {
            if stuck[i] {
                w_end[i] = 0.0;
                continue;
            }
            let jd = jw - dt * tb[i];
            w_end[i] = if tb[i] == 0.0 {
                wh.w[i] + dt * (ta[i] - r * f[i]) / jw
            } else {
                (jw * wh.w[i] + dt * ta[i] - dt * r * f[i]) / jd
            };
            torque[i] = if working[i] { ta[i] + tb[i] * w_end[i] } else { 0.0 };
            if working[i] {
                let landed = Piece::of(t_cmd[i], w_end[i], motor.speed_max);
                if landed != piece[i] {
                    settled = false;
                    if attempt < MOTOR_PIECE_TRIES {
                        piece[i] = piece[i].toward(landed);
                    }
                }
            }
        }
        if settled {
            break;
        }
    }

    // The end-of-step velocity and the losses at it.
    let mut vend = vpred;
    for j in 0..n {
        for a in 0..3 {
            vend[a] += dt * mb[j][a] * f[j];
        }
    }
    let mut loss = [[0.0f64; 2]; MAX_WHEELS];
    let mut slipping = [false; MAX_WHEELS];
    for i in 0..n {
        let d = s.layout.drive[i];
        let along = -secant[i] * dot3a(&s.layout.b[i], &vend);
        let across = -ground.roller_viscous * dot3a(&gv[i], &vend);
        let e = [gv[i][0], gv[i][1]];
        loss[i] = [along * d[0] + across * e[0], along * d[1] + across * e[1]];
        wh.w[i] = w_end[i];
        wh.torque[i] = torque[i];
        slipping[i] = limit[i].is_finite() && f[i].abs() >= limit[i] * (1.0 - 1e-9);
    }
    Traction { force: f, slipping, loss, mu: *mu }
}
