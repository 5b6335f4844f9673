//! `rbf` with its wheel monitor on (`controller.monitor = true`, omr-core's
//! `WheelMonitor`): the fault campaign's unreported wheel failure recovers within 2 s (it
//! takes 28.6 s without the monitor, `fault_campaign::wheel_failure_unreported`), and on the
//! ice patch (slip is not failure), under motor saturation (every motor derated to 5 %) and
//! in the payload drop the monitor excludes nothing, so each run is bit for bit the run
//! without it.

use omr_lab::campaign::{fault_case, recovery};
use omr_sim::scenario::Scenario;
use omr_sim::{RunOptions, run};

fn with_monitor(sc: &Scenario) -> Scenario {
    let mut s = sc.clone();
    s.controller.monitor = Some(true);
    s
}

#[test]
fn an_unreported_failure_recovers_within_2_s() {
    let case = fault_case("wheel-failure-unreported").unwrap();
    let r = run(&with_monitor(&case.scenario), "rbf", &RunOptions::default()).unwrap();
    let rec = recovery(&r.series, case.fault_at, 1.0, 10.0).unwrap();
    let time = rec.time.expect("recovers within the run");
    assert!(time <= 2.0, "recovery {time} s: {rec:?}");
    // Without the monitor the same failure shows: the error peaks above 5 x the level.
    let plain = run(&case.scenario, "rbf", &RunOptions::default()).unwrap();
    let rec0 = recovery(&plain.series, case.fault_at, 1.0, 10.0).unwrap();
    assert!(rec0.time.is_none_or(|t| t > 10.0) && rec.peak < 0.5 * rec0.peak, "{rec0:?} against {rec:?}");
}

/// The run with the monitor is the run without it, bit for bit: no wheel was taken out.
fn no_false_alarm(sc: &Scenario) {
    let a = run(sc, "rbf", &RunOptions::default()).unwrap();
    let b = run(&with_monitor(sc), "rbf", &RunOptions::default()).unwrap();
    assert_eq!(a.series.q, b.series.q, "{}: a wheel was taken out", sc.name);
    assert_eq!(a.series.tau, b.series.tau, "{}", sc.name);
}

#[test]
fn no_false_alarm_on_the_ice_patch() {
    no_false_alarm(&Scenario::builtin("ice-patch").unwrap());
}

#[test]
fn no_false_alarm_under_motor_saturation() {
    no_false_alarm(&fault_case("motor-saturation").unwrap().scenario);
}

#[test]
fn no_false_alarm_in_the_payload_drop() {
    no_false_alarm(&Scenario::builtin("payload-drop").unwrap());
}
