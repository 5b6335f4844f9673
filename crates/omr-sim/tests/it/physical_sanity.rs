//! Every accepted robot stays physically sane (issue 13, item 7: finite, accepted
//! parameters made the plant oscillate or reverse under a constant push).
//!
//! The argument is energy and momentum, not a snapshot. Under a constant body-frame push
//! along x from rest (a symmetric robot, so it moves straight), each step must:
//! - never reverse: the speed along the push stays `>= 0` and never falls (the loads, the
//!   motor taper near `speed_max` and the losses only slow the growth, they never push back);
//! - never make energy: the kinetic energy (chassis and wheels) grows by at most the work
//!   the motors did, `dt sum_i tau_i w_i'`, the losses and the rim's slip only take.
//!
//! Coasting from a speed, with the motors off: the kinetic energy never grows and the speed
//! keeps its sign (a loss stops a robot, it does not send it back).
//!
//! The cases: each parameter at both ends of its accepted range (`omr_sim::robot::limits`)
//! with the others at the walker's, `dt` at both ends, and a fixed-seed proptest over
//! combinations of all of them.

use omr_core::nalgebra::Vector3;
use omr_sim::robot::limits;
use omr_sim::{Plant, PlantOptions, Robot};
use proptest::prelude::*;
use proptest::test_runner::{Config, RngAlgorithm, TestRng, TestRunner};

/// Steps per case: enough to pass the lag and reach the motor taper of a light robot.
const STEPS: usize = 400;

/// Kinetic energy of chassis and wheels, computed here from the robot's parameters and
/// the state (not by the plant): `m |v_xy|^2 / 2 + I w_z^2 / 2 + J sum_i w_i^2 / 2`.
fn energy(robot: &Robot, p: &Plant) -> f64 {
    let s = p.state();
    let wheels: f64 = s.wheels().iter().map(|w| w.speed * w.speed).sum();
    0.5 * robot.mass * (s.v[0] * s.v[0] + s.v[1] * s.v[1])
        + 0.5 * robot.inertia * s.v[2] * s.v[2]
        + 0.5 * robot.wheel.inertia * wheels
}

/// Runs the push and the coast-down; `Err` names the first step that breaks a law.
fn sane(robot: &Robot, dt: f64) -> Result<(), String> {
    let opts = PlantOptions { dt, ..PlantOptions::default() };
    let mut plant = Plant::new(robot.clone(), opts.clone()).map_err(|e| format!("refused: {e}"))?;
    // The push: 0.8 of what the wheels can give along x (the allocation keeps it straight).
    let n = plant.wheel_count() as f64;
    let push = Vector3::new(0.8 * n * robot.motor.torque_max / robot.wheel.radius, 0.0, 0.0);
    let mut v_prev = 0.0f64;
    let mut e_prev = energy(robot, &plant);
    let scale = |x: f64| 1e-9 * (1.0 + x.abs());
    for k in 0..STEPS {
        plant.step_wrench(&push).map_err(|e| format!("push step {k}: {e}"))?;
        let s = plant.state();
        let vx = s.v[0];
        if vx < -scale(v_prev) || vx < v_prev - scale(v_prev) {
            return Err(format!("push step {k}: speed fell from {v_prev:e} to {vx:e}"));
        }
        let work: f64 = s.wheels().iter().map(|w| w.torque * w.speed).sum::<f64>() * dt;
        let e = energy(robot, &plant);
        if e - e_prev > work.max(0.0) + 1e-6 * (1.0 + e_prev) {
            return Err(format!("push step {k}: energy grew by {:e}, the motors did {work:e}", e - e_prev));
        }
        v_prev = vx;
        e_prev = e;
    }
    // Coasting from the speed reached (at least 1 cm/s), motors off.
    let v0 = v_prev.max(0.01);
    plant.reset(&Vector3::zeros(), &Vector3::new(v0, 0.0, 0.0)).map_err(|e| format!("reset: {e}"))?;
    let zero = vec![0.0; plant.wheel_count()];
    let mut e_prev = energy(robot, &plant);
    for k in 0..STEPS {
        plant.step_torques(&zero).map_err(|e| format!("coast step {k}: {e}"))?;
        let s = plant.state();
        let e = energy(robot, &plant);
        if s.v[0] < -scale(v0) {
            return Err(format!("coast step {k}: speed reversed to {:e} from {v0:e}", s.v[0]));
        }
        if e > e_prev + 1e-9 * (1.0 + e_prev) {
            return Err(format!("coast step {k}: energy grew from {e_prev:e} to {e:e}"));
        }
        e_prev = e;
    }
    Ok(())
}

/// The walker with one parameter set by `f`.
fn walker_with(f: impl Fn(&mut Robot)) -> Robot {
    let mut r = Robot::walker();
    f(&mut r);
    r
}

type Setter = fn(&mut Robot, f64);

/// Each robot parameter the limits bound, with its range and how to set it.
fn parameters() -> Vec<(&'static str, (f64, f64), Setter)> {
    vec![
        ("mass", limits::MASS, |r, x| r.mass = x),
        ("inertia", limits::INERTIA, |r, x| r.inertia = x),
        ("wheel.radius", limits::WHEEL_RADIUS, |r, x| r.wheel.radius = x),
        ("wheel.inertia", limits::WHEEL_INERTIA, |r, x| r.wheel.inertia = x),
        ("motor.torque_max", limits::TORQUE_MAX, |r, x| r.motor.torque_max = x),
        ("motor.speed_max", limits::SPEED_MAX, |r, x| r.motor.speed_max = x),
        ("motor.lag", limits::LAG, |r, x| r.motor.lag = x),
        ("ground.mu", limits::MU, |r, x| r.ground.mu = x),
        ("ground.rolling_coulomb", limits::ROLLING_COULOMB, |r, x| r.ground.rolling_coulomb = x),
        ("ground.rolling_viscous", limits::VISCOUS, |r, x| r.ground.rolling_viscous = x),
        ("ground.roller_viscous", limits::VISCOUS, |r, x| r.ground.roller_viscous = x),
        ("ground.v_smooth", limits::V_SMOOTH, |r, x| r.ground.v_smooth = x),
    ]
}

#[test]
fn every_parameter_at_both_ends_of_its_range_is_sane() {
    let mut bad = Vec::new();
    let mut tried = 0;
    for (name, (lo, hi), set) in parameters() {
        for x in [lo, hi] {
            let robot = walker_with(|r| set(r, x));
            // A robot the limits accept may still be refused by a rule between two fields
            // (the rim inertia against the mass): such a refusal is not a sanity failure.
            if robot.validate().is_err() {
                continue;
            }
            tried += 1;
            if let Err(e) = sane(&robot, 1e-3) {
                bad.push(format!("{name} = {x:e}: {e}"));
            }
        }
    }
    for dt in [limits::DT.0, limits::DT.1] {
        tried += 1;
        if let Err(e) = sane(&Robot::walker(), dt) {
            bad.push(format!("dt = {dt:e}: {e}"));
        }
    }
    assert!(tried >= 20, "only {tried} cases ran");
    assert!(bad.is_empty(), "{} of {tried} cases not sane:\n{}", bad.len(), bad.join("\n"));
}

#[test]
fn the_presets_are_sane() {
    for name in omr_sim::PRESETS {
        let robot = Robot::preset(name).unwrap();
        sane(&robot, 1e-3).unwrap_or_else(|e| panic!("{name}: {e}"));
    }
}

/// A value in `[lo, hi]`, log-uniform for ranges over a decade.
fn in_range((lo, hi): (f64, f64)) -> BoxedStrategy<f64> {
    if lo > 0.0 && hi / lo > 10.0 {
        (lo.ln()..=hi.ln()).prop_map(f64::exp).prop_map(move |x| x.clamp(lo, hi)).boxed()
    } else {
        (lo..=hi).boxed()
    }
}

#[test]
fn random_combinations_within_the_limits_are_sane() {
    let params = parameters();
    let strategy = (params.iter().map(|(_, range, _)| in_range(*range)).collect::<Vec<_>>(), in_range(limits::DT));
    let config = Config { cases: 96, failure_persistence: None, ..Config::default() };
    let rng = TestRng::from_seed(RngAlgorithm::ChaCha, &[0x6f; 32]);
    let mut runner = TestRunner::new_with_rng(config, rng);
    let ran = std::cell::Cell::new(0usize);
    runner
        .run(&strategy, |(values, dt)| {
            let mut robot = Robot::walker();
            for ((_, _, set), x) in params.iter().zip(&values) {
                set(&mut robot, *x);
            }
            if robot.validate().is_err() {
                return Ok(());
            }
            ran.set(ran.get() + 1);
            let names: Vec<String> = params.iter().zip(&values).map(|((n, _, _), x)| format!("{n} = {x:e}")).collect();
            sane(&robot, dt).map_err(|e| TestCaseError::fail(format!("{e}\n  dt = {dt:e}, {}", names.join(", "))))
        })
        .unwrap();
    let ran = ran.get();
    assert!(ran >= 48, "only {ran} of 96 combinations were accepted");
}

#[test]
fn values_beyond_the_limits_are_refused_naming_the_field_and_the_range() {
    for (name, (lo, hi), set) in parameters() {
        for x in [lo / 2.0, hi * 2.0] {
            if x == 0.0 {
                continue;
            }
            let robot = walker_with(|r| set(r, x));
            let err = robot.validate().expect_err(&format!("{name} = {x:e} must be refused")).to_string();
            assert!(err.contains(name), "{name} = {x:e}: {err}");
            assert!(
                err.contains(&format!("{lo}")) || err.contains(&format!("{lo:e}")),
                "{name}: no lower limit in {err}"
            );
        }
    }
    let opts = PlantOptions { dt: limits::DT.1 * 2.0, ..PlantOptions::default() };
    let err = Plant::new(Robot::walker(), opts).unwrap_err().to_string();
    assert!(err.contains("dt"), "{err}");
}
