//! Friction off (ideal wheels): a constant body wrench from rest, against an independent
//! RK4 integration of the paper's eq. (1) without friction and disturbance,
//! `M dv + C(v) v = tau` in the body frame, with `q' = J(q) v`.

use omr_core::nalgebra::Vector3;
use omr_sim::rapier2d_f64 as _;
use omr_sim::{Plant, PlantOptions, Robot, WheelGeometry};

/// `[x, y, phi, vx, vy, omega]'` for a rigid body of mass `m`, yaw inertia `izz`, under the
/// constant body wrench `tau`: `m (vx' - omega vy) = Fx`, `m (vy' + omega vx) = Fy`, `izz omega' = Mz`.
fn rhs(s: &[f64; 6], m: f64, izz: f64, tau: &[f64; 3]) -> [f64; 6] {
    let (sp, cp) = s[2].sin_cos();
    [
        cp * s[3] - sp * s[4],
        sp * s[3] + cp * s[4],
        s[5],
        tau[0] / m + s[5] * s[4],
        tau[1] / m - s[5] * s[3],
        tau[2] / izz,
    ]
}

fn rk4(m: f64, izz: f64, tau: [f64; 3], t_end: f64, h: f64) -> [f64; 6] {
    let mut s = [0.0; 6];
    let n = (t_end / h).round() as usize;
    for _ in 0..n {
        let add = |s: &[f64; 6], k: &[f64; 6], c: f64| {
            let mut o = *s;
            for i in 0..6 {
                o[i] += c * k[i];
            }
            o
        };
        let k1 = rhs(&s, m, izz, &tau);
        let k2 = rhs(&add(&s, &k1, h / 2.0), m, izz, &tau);
        let k3 = rhs(&add(&s, &k2, h / 2.0), m, izz, &tau);
        let k4 = rhs(&add(&s, &k3, h), m, izz, &tau);
        for i in 0..6 {
            s[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
        }
    }
    s
}

fn run(robot: Robot, tau: [f64; 3], substeps: usize) -> (f64, f64, f64) {
    let (m, izz) = (robot.mass, robot.inertia);
    let opts = PlantOptions { friction: false, substeps, ..PlantOptions::default() };
    let mut plant = Plant::new(robot, opts).unwrap();
    let t_end = 5.0;
    let steps = (t_end / plant.dt()).round() as usize;
    let w = Vector3::new(tau[0], tau[1], tau[2]);
    for _ in 0..steps {
        plant.step_wrench(&w).unwrap();
        assert_eq!(plant.state().allocation_scale, 1.0, "the test needs an unsaturated wrench");
    }
    let want = rk4(m, izz, tau, t_end, 1e-4);
    let q = plant.state().q;
    let v = plant.state().v;
    let pos = ((q[0] - want[0]).powi(2) + (q[1] - want[1]).powi(2)).sqrt();
    let head = (q[2] - want[2]).abs();
    let vel = (v - Vector3::new(want[3], want[4], want[5])).norm();
    eprintln!(
        "{} tau {tau:?} substeps {substeps}: |dp| = {pos:.3e} m, |dphi| = {head:.3e} rad, |dv| = {vel:.3e}",
        plant.robot().name
    );
    (pos, head, vel)
}

fn unlimited(mut r: Robot) -> Robot {
    // Rigid-body dynamics only: no speed envelope in the way.
    r.motor.speed_max = f64::INFINITY;
    r.motor.torque_max = 1e3;
    r
}

#[test]
fn constant_wrench_from_rest_matches_rk4_of_the_body_equations() {
    // (robot, wrench, substeps): rapier integrates semi-implicitly (symplectic Euler), whose
    // error is first order in the substep h = dt / substeps; the hardest case (walker at
    // 0.86 rad/s^2 for 5 s, 4.3 rad/s at the end) needs 4 substeps to stay under 2e-3 rad.
    for (robot, tau, substeps) in [
        (Robot::walker(), [20.0, 10.0, 3.0], 1),
        (Robot::walker(), [20.0, 10.0, 3.0], 4),
        (Robot::walker(), [-35.0, 25.0, -6.0], 4),
        (Robot::youbot(), [6.0, -4.0, 2.0], 1),
        (Robot::rosbot_xl(), [1.0, 0.6, -0.05], 1),
    ] {
        let alpha = tau[2] / robot.inertia;
        let (pos, head, _) = run(unlimited(robot), tau, substeps);
        assert!(pos < 2e-3, "position error {pos} m");
        assert!(head < 2e-3, "heading error {head} rad");
        // From rest under a constant yaw acceleration, symplectic Euler leads by exactly
        // alpha t h / 2: the error is the integrator's, not the model's.
        let theory = alpha.abs() * 5.0 * 1e-3 / substeps as f64 / 2.0;
        assert!((head - theory).abs() < 0.05 * theory + 1e-9, "heading error {head} vs first-order theory {theory}");
    }
}

#[test]
fn three_omni_wheels_give_the_same_rigid_body() {
    let mut r = unlimited(Robot::walker());
    r.wheels = WheelGeometry::Omni { angles_deg: vec![90.0, 210.0, 330.0], distance: 0.3 };
    let (pos, head, _) = run(r, [15.0, -10.0, 2.0], 1);
    assert!(pos < 2e-3 && head < 2e-3);
}
