//! Adaptation under wheel saturation: the learning term is held in the direction that
//! deepens the saturation, so a held saturation does not wind the weights up, and the
//! controller leaves saturation as soon as the demand drops.

use omr_core::nalgebra::Vector3;
use omr_core::{Config, Controller, Faults, Input, WheelLayout};

/// A robot blocked against a wall (it cannot move: q = 0, v = 0) asked to be 2 m ahead.
fn blocked(target: f64) -> Input<f64> {
    let mut inp = Input::zeros();
    inp.q_d = Vector3::new(target, 0.0, 0.0);
    inp
}

/// Weak motors: 1 N m per wheel gives at most 4 / 0.0475 = 84 N forward, below the
/// 200 N x 1 m/s the feedback alone asks for.
fn weak_wheels() -> WheelLayout<f64, 4> {
    WheelLayout::mecanum(0.228, 0.158, 0.0475, 1.0).unwrap()
}

fn frobenius(c: &Controller<f64, 25>) -> f64 {
    c.weights().iter().map(|w| w * w).sum::<f64>().sqrt()
}

#[test]
fn held_saturation_does_not_wind_up_the_weights() {
    let wheels = weak_wheels();
    let mut ctrl = Controller::<f64, 25>::new(Config::paper()).unwrap();
    // Plain `step` for comparison: the same demand without the saturation feedback.
    let mut plain = ctrl.clone();
    let dt = 1e-3;
    let mut norms = Vec::new();
    for k in 0..2000 {
        let (out, alloc) = ctrl.step_with_wheels(&blocked(2.0), dt, &wheels);
        assert!(alloc.saturated(), "step {k}: the demand must saturate the wheels");
        assert!(out.faults.contains(Faults::SATURATED));
        // The first step has no saturation history yet; every later one holds learning.
        assert_eq!(out.faults.contains(Faults::ANTI_WINDUP), k > 0, "step {k}");
        let peak = alloc.torques.iter().fold(0.0f64, |m, t| m.max(t.abs()));
        assert!(peak <= 1.0 + 1e-12);
        norms.push(frobenius(&ctrl));
        plain.step(&blocked(2.0), dt);
    }
    // After the first step (which learned before any saturation was known), ||W|| never
    // grows: only the e-modification leak acts.
    for w in norms[1..].windows(2) {
        assert!(w[1] <= w[0], "||W|| grew under held saturation: {} -> {}", w[0], w[1]);
    }
    // Without the rule the same 2000 steps wind the network up (independent check that
    // the scenario would wind up at all).
    assert!(frobenius(&plain) > 10.0 * norms[1], "plain {} vs held {}", frobenius(&plain), norms[1]);
}

#[test]
fn leaves_saturation_within_a_few_steps_once_the_demand_drops() {
    let wheels = weak_wheels();
    let mut ctrl = Controller::<f64, 25>::new(Config::paper()).unwrap();
    let dt = 1e-3;
    for _ in 0..1500 {
        ctrl.step_with_wheels(&blocked(2.0), dt, &wheels);
    }
    // The target is reached (the wall is gone and the reference is where the robot is).
    let mut steps = None;
    for k in 0..100 {
        let (_, alloc) = ctrl.step_with_wheels(&blocked(0.0), dt, &wheels);
        if !alloc.saturated() {
            steps = Some(k + 1);
            break;
        }
    }
    let steps = steps.expect("still saturated 100 steps after the demand dropped");
    assert!(steps <= 2, "took {steps} steps to leave saturation");
}

#[test]
fn rejected_steps_do_not_touch_the_saturation_state() {
    let wheels = weak_wheels();
    let mut ctrl = Controller::<f64, 25>::new(Config::paper()).unwrap();
    ctrl.step_with_wheels(&blocked(2.0), 1e-3, &wheels);
    let mut twin = ctrl.clone();
    let mut bad = blocked(2.0);
    bad.v[1] = f64::NAN;
    let (out, alloc) = ctrl.step_with_wheels(&bad, 1e-3, &wheels);
    assert!(out.faults.is_rejected() && !out.faults.contains(Faults::SATURATED));
    assert_eq!(alloc.torques, omr_core::nalgebra::SVector::<f64, 4>::zeros());
    let (a, _) = ctrl.step_with_wheels(&blocked(2.0), 1e-3, &wheels);
    let (b, _) = twin.step_with_wheels(&blocked(2.0), 1e-3, &wheels);
    assert_eq!(a, b);
    assert_eq!(ctrl.weights(), twin.weights());
}
