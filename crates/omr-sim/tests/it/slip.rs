//! A wheel slips once its torque exceeds what friction can carry: `mu N r / |d|`, which is
//! `mu N r` for omni wheels (`|d| = 1`) and `mu N r / sqrt 2` for mecanum wheels, whose
//! ground force acts along the roller axis at 45 degrees (`|d| = sqrt 2`).

use omr_sim::{FloorRegion, GRAVITY, Plant, PlantOptions, Robot, WheelGeometry};

fn omni() -> Robot {
    let mut r = Robot::walker();
    r.wheels = WheelGeometry::Omni { angles_deg: vec![45.0, 135.0, 225.0, 315.0], distance: 0.3 };
    r.motor.speed_max = f64::INFINITY;
    r.motor.torque_max = 100.0;
    r
}

/// Drives wheel 0 alone with `torque` for `steps` steps; returns the plant.
fn drive(robot: Robot, opts: PlantOptions, torque: f64, steps: usize) -> Plant {
    let mut plant = Plant::new(robot, opts).unwrap();
    for _ in 0..steps {
        plant.step_torques(&[torque, 0.0, 0.0, 0.0]).unwrap();
    }
    plant
}

fn threshold(robot: &Robot, dnorm: f64, mu_scale: f64) -> f64 {
    let n = robot.mass * GRAVITY / 4.0;
    robot.ground.mu * mu_scale * n * robot.wheel.radius / dnorm
}

fn check(robot: Robot, dnorm: f64, opts: PlantOptions, mu_scale: f64) {
    let t_star = threshold(&robot, dnorm, mu_scale);
    let (r, jw) = (robot.wheel.radius, robot.wheel.inertia);
    // Below the threshold: the wheel rolls.
    let p = drive(robot.clone(), opts.clone(), 0.9 * t_star, 300);
    let w = p.state().wheels[0];
    assert!(!w.slipping && w.slip.abs() < 1e-6, "below threshold: {w:?}");
    // Above: the traction saturates at mu N / |d| and the wheel spins up at (t - r mu N / |d|) / J.
    let steps = 300;
    let t = 1.1 * t_star;
    let p = drive(robot.clone(), opts.clone(), t, steps);
    let w = p.state().wheels[0];
    let limit = w.mu * w.normal / dnorm;
    assert!(w.slipping, "above threshold: {w:?}");
    assert!((w.force - limit).abs() < 1e-9 * limit, "traction {} vs limit {limit}", w.force);
    assert!(w.slip > 0.0, "a wheel driven beyond traction spins faster than the ground: {w:?}");
    // Its speed: the rolling speed at the moment it broke loose (step 1: it starts from
    // rest) plus the excess torque integrated: w_k = k dt (t - r f_lim) / J.
    let want = steps as f64 * p.dt() * (t - r * limit) / jw;
    assert!((w.speed - want).abs() < 1e-9 * want, "wheel speed {} vs {want}", w.speed);
    eprintln!("{}: threshold {t_star:.4} N m; at 1.1x: slip {:.4} m/s after {steps} steps", p.robot().name, w.slip);
}

#[test]
fn omni_wheel_slips_beyond_mu_n_r() {
    check(omni(), 1.0, PlantOptions::default(), 1.0);
}

#[test]
fn mecanum_wheel_slips_beyond_mu_n_r_over_sqrt2() {
    let mut r = Robot::walker();
    r.motor.torque_max = 100.0;
    r.motor.speed_max = f64::INFINITY;
    check(r, 2f64.sqrt(), PlantOptions::default(), 1.0);
}

#[test]
fn ice_scales_the_threshold() {
    let ice = FloorRegion { min: [-5.0, -5.0], max: [5.0, 5.0], mu_scale: 0.1 };
    check(omni(), 1.0, PlantOptions { floor: vec![ice], ..PlantOptions::default() }, 0.1);
}

#[test]
fn ideal_wheels_never_slip() {
    let robot = omni();
    let t = 5.0 * threshold(&robot, 1.0, 1.0);
    let p = drive(robot, PlantOptions { friction: false, ..PlantOptions::default() }, t, 100);
    let w = p.state().wheels[0];
    assert!(!w.slipping && w.slip.abs() < 1e-12);
    assert_eq!(w.force, t / p.robot().wheel.radius);
}
