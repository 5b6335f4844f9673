//! A coasting mecanum robot slows as the rolling-resistance model predicts.
//!
//! Straight coasting along x with the wheels rolling (no slip): each wheel's rim speed is
//! `vx`, its inertia adds `J / r^2` to the mass it must be spun down with, each wheel loses
//! `c_v vx + c_rr N tanh(vx / v_s)` along its drive vector `(1, ±1)` (the y parts cancel
//! pairwise), and each roller drags `c_roll u_perp` across it, `u_perp = vx / sqrt 2` on
//! the unit vector `(1, ±1) / sqrt 2`, i.e. `c_roll vx / 2` in x per wheel. So
//!
//! `(m + 4 J / r^2) vx' = -4 (c_v vx + c_rr (m g / 4) tanh(vx / v_s)) - 2 c_roll vx`,
//!
//! integrated here by RK4 and compared with the plant.

use omr_core::nalgebra::Vector3;
use omr_sim::{GRAVITY, Plant, PlantOptions, Robot};

fn predicted(robot: &Robot, v0: f64, t_end: f64) -> (f64, f64) {
    let g = robot.ground;
    let m_eff = robot.mass + 4.0 * robot.wheel.inertia / robot.wheel.radius.powi(2);
    let n = robot.mass * GRAVITY / 4.0;
    let acc = |v: f64| {
        (-4.0 * (g.rolling_viscous * v + g.rolling_coulomb * n * (v / g.v_smooth).tanh()) - 2.0 * g.roller_viscous * v)
            / m_eff
    };
    let (mut x, mut v) = (0.0, v0);
    let h = 1e-4;
    for _ in 0..(t_end / h).round() as usize {
        let (k1x, k1v) = (v, acc(v));
        let (k2x, k2v) = (v + h / 2.0 * k1v, acc(v + h / 2.0 * k1v));
        let (k3x, k3v) = (v + h / 2.0 * k2v, acc(v + h / 2.0 * k2v));
        let (k4x, k4v) = (v + h * k3v, acc(v + h * k3v));
        x += h / 6.0 * (k1x + 2.0 * k2x + 2.0 * k3x + k4x);
        v += h / 6.0 * (k1v + 2.0 * k2v + 2.0 * k3v + k4v);
    }
    (x, v)
}

#[test]
fn coasting_follows_the_rolling_resistance_model() {
    for robot in [Robot::walker(), Robot::youbot(), Robot::rosbot_xl()] {
        let v0 = 0.4;
        let mut plant = Plant::new(robot.clone(), PlantOptions::default()).unwrap();
        plant.reset(&Vector3::zeros(), &Vector3::new(v0, 0.0, 0.0)).unwrap();
        let t_end = 2.0;
        let zero = [0.0; 4];
        let mut checked = 0;
        for k in 1..=(t_end / plant.dt()).round() as usize {
            plant.step_torques(&zero).unwrap();
            let s = plant.state();
            assert!(s.wheels().iter().all(|w| !w.slipping), "coasting wheels must roll");
            if k % 250 == 0 {
                let (x, v) = predicted(&robot, v0, s.t);
                let (ex, ev) = ((s.q[0] - x).abs(), (s.v[0] - v).abs());
                eprintln!(
                    "{} t = {:.2}: v {:.6} vs {:.6} (|dv| {ev:.2e}), x {:.6} vs {:.6} (|dx| {ex:.2e})",
                    robot.name, s.t, s.v[0], v, s.q[0], x
                );
                assert!(ev < 1e-3 * v0, "speed {} vs predicted {v}", s.v[0]);
                assert!(ex < 1e-3, "distance {} vs predicted {x}", s.q[0]);
                assert!(s.q[1].abs() < 1e-9 && s.q[2].abs() < 1e-9, "coasting straight must stay straight: {:?}", s.q);
                checked += 1;
            }
        }
        assert_eq!(checked, 8);
        // It really slowed down (the model is not trivially zero).
        assert!(plant.state().v[0] < 0.8 * v0);
    }
}
