//! The motor: torque limit, first-order lag, speed envelope; and the plant is `Send`
//! (runs fan out over threads).

use omr_sim::{Plant, PlantOptions, Robot};

#[test]
fn lag_is_an_exact_first_order_response() {
    let mut r = Robot::walker();
    r.motor.lag = 0.02;
    let mut p = Plant::new(r, PlantOptions::default()).unwrap();
    for k in 1..=100 {
        p.step_torques(&[5.0, -5.0, 2.0, 0.0]).unwrap();
        let g = 1.0 - (-(k as f64) * 1e-3 / 0.02).exp();
        let w = p.state().wheels;
        for (i, want) in [5.0 * g, -5.0 * g, 2.0 * g, 0.0].into_iter().enumerate() {
            assert!((w[i].torque - want).abs() < 1e-12, "step {k}, wheel {i}: {} vs {want}", w[i].torque);
        }
    }
}

#[test]
fn torque_limit_and_speed_envelope_hold_the_wheels_below_speed_max() {
    let r = Robot::walker();
    let (t_max, w_max) = (r.motor.torque_max, r.motor.speed_max);
    let mut p = Plant::new(r, PlantOptions { friction: false, ..PlantOptions::default() }).unwrap();
    let mut top: f64 = 0.0;
    for _ in 0..20_000 {
        p.step_torques(&[100.0; 4]).unwrap();
        for w in p.state().wheels() {
            assert!(w.torque.abs() <= t_max);
            top = top.max(w.speed);
        }
    }
    // Full torque below 0.9 w_max, none at w_max: the wheels settle in between.
    assert!(top > 0.9 * w_max && top < w_max, "top speed {top} vs limit {w_max}");
}

#[test]
fn plant_is_send() {
    fn send<T: Send>() {}
    send::<Plant>();
}
