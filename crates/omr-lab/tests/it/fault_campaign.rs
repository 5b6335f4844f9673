//! The fault campaign (issue 7 part 2): each case of `omr_lab::campaign::FAULTS` on the
//! `circle` scenario (1 m, 0.16 m/s, random bounded disturbance, seed 1) with the default
//! `rbf` controller, the fault at 20 s, 30 s of run after it. Each run completes, every
//! output stays finite, `||W||` stays bounded and the position error returns below its
//! pre-fault level within a stated time.
//!
//! *Level*: RMS position error over a trailing 1 s window; *pre-fault level*: its largest
//! value over the 10 s before the fault; *recovery time*: from the fault until the level is
//! at or below the pre-fault level for the rest of the run ([`omr_lab::recovery`]).
//!
//! Two bounds on the recovery time, both asserted:
//!
//! - **The filtered-error envelope.** On `s = de + lambda e = 0` the error decays as
//!   `exp(-lambda t)` (`lambda = 0.5 /s`), and `Kd` holds `s` near 0 with a time constant of
//!   `M / Kd` = 0.45 s. So once the fault has stopped pushing the error up (the later of the
//!   peak and the end of the fault), it is back at the pre-fault level after
//!   `ln(peak / before) / lambda` plus the 1 s window's lag. Asserted with a factor 1.5 for
//!   the `s` transient and the disturbance's noise on the level.
//! - **A stated time per case**, 1.5 x (rounded up) the largest measured over seeds 1-3
//!   (`cargo run --release -p omr-lab --example fault_campaign -- rbf 1,2,3`, numbers in
//!   `docs/results.md`), written in each test's doc.
//!
//! `||W||_F`: the online network starts as the prior (`||W_A|| = 457`) and leaks toward it,
//! so a fault moves it little; asserted below 1.25 x its largest value before the fault
//! (measured: at most 1.009 x, under motor saturation, which winds the weights up while the
//! motors cannot deliver).

use crate::common;

use common::finite_run;
use omr_lab::campaign::{FAULTS, FaultCase, fault_case, recovery};
use omr_sim::{Run, RunOptions, run};

const LAMBDA: f64 = 0.5;
const WINDOW: f64 = 1.0;
const BEFORE: f64 = 10.0;

/// Runs `name`, checks completion, finiteness and the weight bound; returns the run and the
/// recovery time.
fn campaign(name: &str, bound: f64) -> (FaultCase, Run, f64) {
    let case = fault_case(name).unwrap();
    let r = run(&case.scenario, "rbf", &RunOptions::default()).unwrap();
    assert_eq!(r.metrics.steps, (case.scenario.duration / case.scenario.dt).round() as u64, "{name}: completes");
    finite_run(&r);
    let s = &r.series;
    let w = |after: bool| {
        s.t.iter().zip(&s.w_norm).filter(|(t, _)| (**t > case.fault_at) == after).map(|x| *x.1).fold(0.0, f64::max)
    };
    let (w_before, w_after) = (w(false), w(true));
    assert!(w_before > 0.0 && w_after <= 1.25 * w_before, "{name}: ||W|| {w_before} before, {w_after} after");
    let rec = recovery(s, case.fault_at, WINDOW, BEFORE).unwrap();
    let time = rec.time.unwrap_or_else(|| panic!("{name}: the error does not come back within the run: {rec:?}"));
    let pushed_until = (rec.peak_at - case.fault_at).max(case.fault_end.map_or(0.0, |e| e - case.fault_at));
    let envelope = pushed_until + (rec.peak / rec.before).max(1.0).ln() / LAMBDA + WINDOW;
    assert!(time <= 1.5 * envelope, "{name}: recovered in {time} s, envelope {envelope} s: {rec:?}");
    assert!(time <= bound, "{name}: recovered in {time} s, stated bound {bound} s: {rec:?}");
    (case, r, time)
}

#[test]
fn every_case_is_known_and_refuses_unknown_names() {
    for name in FAULTS {
        assert_eq!(fault_case(name).unwrap().name, name);
    }
    let e = fault_case("gremlins").unwrap_err();
    assert_eq!(e.field(), Some("fault"), "{e}");
}

/// 100 NaN frames: 100 control steps refused (zero wrench). Measured recovery 1.40 s
/// (seeds 1-3: 1.40-1.62 s); bound 2.5 s.
#[test]
fn sensor_nan() {
    let (_, r, _) = campaign("sensor-nan", 2.5);
    assert_eq!(r.metrics.rejected_steps, 100);
}

/// 300 ms of the last frame repeated. Measured 4.76 s (seeds 1-3: 4.76-5.49 s); bound 8.3 s.
#[test]
fn stale_measurements() {
    campaign("stale-measurements", 8.3);
}

/// 5 s of +-90 % period jitter: no visible effect (the level stays below the pre-fault
/// level, measured recovery 0 s on seeds 1-3); bound 1 s (one level window).
#[test]
fn dt_jitter() {
    let (case, r, _) = campaign("dt-jitter", 1.0);
    // The jitter really happens: more or fewer control steps than the nominal 1 kHz.
    let nominal = (case.scenario.duration * 1000.0).round() as u64;
    assert_ne!(r.metrics.control_steps, nominal);
    assert!((r.metrics.control_steps as f64 - nominal as f64).abs() < 0.05 * nominal as f64);
}

/// 2 s of 9 deadlines in 10 missed (dt = 10 x nominal): measured 0 s; bound 1 s (one level
/// window).
#[test]
fn missed_deadlines() {
    let (case, r, _) = campaign("missed-deadlines", 1.0);
    // 200 bursts of 9 skipped steps.
    let nominal = (case.scenario.duration * 1000.0).round() as u64;
    assert_eq!(r.metrics.control_steps, nominal - 200 * 9);
}

/// 2 s of a repeated call with dt = 0 every 10 ms: 200 refused calls, each a 1 ms zero
/// wrench. Measured 0 s (seeds 1-3: 0, 1.62, 0 s); bound 2.5 s.
#[test]
fn dt_zero() {
    let (case, r, _) = campaign("dt-zero", 2.5);
    let nominal = (case.scenario.duration * 1000.0).round() as u64;
    assert_eq!((r.metrics.control_steps, r.metrics.rejected_steps), (nominal + 200, 200));
}

/// Wheel 1 loses its motor for good and its driver reports it 20 ms later; the allocation
/// moves the wheel's share to the other three. Measured: the level never rises above the
/// pre-fault level (recovery 0 s, peak 0.38-0.49 mm after the fault against 0.74-0.77 mm
/// before, seeds 1-3); bound 1 s (one level window).
#[test]
fn wheel_failure() {
    let (case, r, _) = campaign("wheel-failure", 1.0);
    // The report reached the controller: it saw the wheel flagged and nothing saturated.
    assert!(case.fault_end.is_some_and(|e| e > case.fault_at));
    assert_eq!(r.metrics.saturation_fraction, 0.0);
}

/// The same failure with no report: the allocation keeps commanding the dead wheel until
/// `rbf`'s wheel monitor (on by default, `wheel_monitor.rs`) finds it from the body's
/// momentum, 53-55 ms after the failure on seeds 1-3, and takes it out of the allocation
/// as a report would. Measured 1.30 s (seeds 1-3: 0, 1.30 and 1.30 s; peak 0.63-1.24 mm);
/// bound 2 s, the target. Without the monitor the error peaks at 11.0-12.0 mm and
/// hovers at the pre-fault level for the rest of the run (27.6 s, 29.0 s, not within 30 s).
#[test]
fn wheel_failure_unreported() {
    campaign("wheel-failure-unreported", 2.0);
}

/// 5 s of the motors at 5 % torque: saturated, the error grows to ~150 mm; after the
/// motors are back it decays at the rate lambda allows. Measured 15.7 s from the fault
/// (seeds 1-3: 15.60-16.51 s); bound 25 s.
#[test]
fn motor_saturation() {
    let (_, r, _) = campaign("motor-saturation", 25.0);
    assert!(r.metrics.saturation_fraction > 0.03, "the motors do saturate: {}", r.metrics.saturation_fraction);
}

/// +50 % mass and inertia for good. Measured 4.10 s (seeds 1-3: 4.01-4.43 s); bound 6.7 s.
#[test]
fn payload_step() {
    campaign("payload-step", 6.7);
}

/// Traction and losses drop to 20 % for good. Measured 5.12 s (seeds 1-3: 4.75-5.54 s);
/// bound 8.4 s.
#[test]
fn friction_drop() {
    campaign("friction-drop", 8.4);
}
