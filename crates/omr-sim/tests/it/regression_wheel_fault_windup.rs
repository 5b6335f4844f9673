//! Regression: on `wheel-fault` the `rbf` controller's weights wound up (RMS wrench 492 N,
//! more than the walker's four wheels can deliver in total; 26 % of the steps saturated;
//! ||W|| 458 -> 578) because omr-sim stepped it with `step`, so the anti-windup of
//! `step_with_wheels` never saw the saturation.
//!
//! Checked against the robot's own numbers, not against a run: the whole-run RMS wrench
//! stays below half of the largest force the wheels can deliver together (`N tau_max / r`,
//! an upper bound of `||sum f_i d_i||`), `||W||_F` stays within 2 % of the prior's (the
//! leak pulls toward the prior; the fault must not push the weights away), and the
//! anti-windup did hold learning while the locked wheel saturated the allocation.

use omr_core::Faults;
use omr_sim::controllers::rbf::Rbf;
use omr_sim::controllers::{Context, Controller};
use omr_sim::{RunOptions, Scenario, run};

#[test]
fn rbf_does_not_wind_up_on_wheel_fault() {
    let sc = Scenario::builtin("wheel-fault").unwrap();
    let robot = sc.robot();
    let ctx = Context { robot: &robot, friction: true, settings: &sc.controller, dt: sc.dt };
    let rbf = Rbf::new(&ctx).unwrap();
    assert_eq!(rbf.name(), "rbf");
    let prior = rbf.inner().prior().weights().norm();

    let r = run(&sc, "rbf", &RunOptions::default()).unwrap();
    let m = &r.metrics;
    let capacity = robot.wheel_count() as f64 * robot.motor.torque_max / robot.wheel.radius;
    assert!(
        m.wrench_rms < 0.5 * capacity,
        "RMS wrench {:.1} N against {capacity:.0} N the wheels deliver at most",
        m.wrench_rms
    );
    assert!(m.w_max <= 1.02 * prior, "max ||W|| {:.1} against the prior's {prior:.1}", m.w_max);
    let held = r.series.terms.iter().filter(|t| Faults::from_bits_retain(t.faults).contains(Faults::ANTI_WINDUP));
    assert!(held.count() > 10, "the anti-windup never held learning");
    assert!(m.saturation_fraction > 0.05, "the locked wheel saturates the allocation: {}", m.saturation_fraction);
}
