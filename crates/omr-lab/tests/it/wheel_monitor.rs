//! `rbf` with its wheel monitor (`controller.monitor`, on by default; omr-core's
//! `WheelMonitor` and its null-space probe): the fault campaign's unreported wheel failure
//! is found within 100 ms and recovers within 2 s on seeds 1-3 (without the monitor the
//! error stays above 5 x its level for more than 10 s); on the ice patch (slip is not
//! failure), under motor saturation (every motor derated to 5 %) and in the payload drop
//! the monitor excludes nothing while its probe is on; and the probe, which the body does
//! not feel, leaves the tracking of paper-fig4 as it was to within 1 %.

use omr_core::nalgebra::Vector3;
use omr_lab::campaign::{fault_case, recovery};
use omr_sim::controllers::{self, Context};
use omr_sim::reference::ReferenceSample;
use omr_sim::runner::{RunOptions, run, run_with};
use omr_sim::scenario::Scenario;
use omr_sim::sensors::Measurement;
use omr_sim::{Command, Controller, Run};

/// `rbf` as the scenario builds it, watched: when it first excludes a wheel, and whether
/// its probe ever moved a wheel torque.
#[derive(Debug)]
struct Watch {
    inner: Box<dyn Controller>,
    first: Option<(f64, usize)>,
    probed: bool,
}

impl Controller for Watch {
    fn name(&self) -> &'static str {
        "rbf"
    }
    fn reset(&mut self) {
        self.inner.reset();
        self.first = None;
        self.probed = false;
    }
    fn step(&mut self, meas: &Measurement, reference: &ReferenceSample, dt: f64) -> Command {
        let cmd = self.inner.step(meas, reference, dt);
        if self.first.is_none() {
            self.first = cmd.excluded.iter().position(|x| *x).map(|k| (meas.t, k));
        }
        self.probed |= cmd.probe.iter().any(|p| *p != 0.0);
        cmd
    }
    fn sent_with(&mut self, cmd: &Command, extra: &Vector3<f64>) -> Vector3<f64> {
        self.inner.sent_with(cmd, extra)
    }
    fn neurons(&self) -> usize {
        self.inner.neurons()
    }
}

fn watched(sc: &Scenario, seed: u64) -> (Watch, Run) {
    let inner = controllers::build("rbf", &Context::of(sc, &sc.robot())).unwrap();
    let mut w = Watch { inner, first: None, probed: false };
    let run = run_with(sc, &mut w, &RunOptions { seed: Some(seed), ..RunOptions::default() }).unwrap();
    (w, run)
}

fn without_monitor(sc: &Scenario) -> Scenario {
    let mut s = sc.clone();
    s.controller.monitor = Some(false);
    s
}

#[test]
fn an_unreported_failure_is_found_within_100_ms_and_recovers_within_2_s() {
    let case = fault_case("wheel-failure-unreported").unwrap();
    for seed in 1..=3 {
        let (w, r) = watched(&case.scenario, seed);
        let (t, k) = w.first.unwrap_or_else(|| panic!("seed {seed}: not found"));
        assert_eq!(k, 1, "seed {seed}: the failed wheel is wheel 1");
        let delay = t - case.fault_at;
        assert!(delay > 0.0 && delay <= 0.1, "seed {seed}: found {delay} s after the failure");
        let rec = recovery(&r.series, case.fault_at, 1.0, 10.0).unwrap();
        let time = rec.time.expect("recovers within the run");
        assert!(time <= 2.0, "seed {seed}: recovery {time} s: {rec:?}");
    }
    // Without the monitor the same failure shows: the error peaks above 5 x the level.
    let with = run(&case.scenario, "rbf", &RunOptions::default()).unwrap();
    let rec = recovery(&with.series, case.fault_at, 1.0, 10.0).unwrap();
    let plain = run(&without_monitor(&case.scenario), "rbf", &RunOptions::default()).unwrap();
    let rec0 = recovery(&plain.series, case.fault_at, 1.0, 10.0).unwrap();
    assert!(rec0.time.is_none_or(|t| t > 10.0) && rec.peak < 0.5 * rec0.peak, "{rec0:?} against {rec:?}");
}

/// No wheel is taken out, though the probe was on.
fn no_false_alarm(sc: &Scenario) {
    for seed in 1..=2 {
        let (w, _) = watched(sc, seed);
        assert_eq!(w.first, None, "{} seed {seed}: a wheel was taken out", sc.name);
        assert!(w.probed, "{} seed {seed}: the probe never ran", sc.name);
    }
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

#[test]
fn the_probe_leaves_the_tracking_as_it_was() {
    let sc = Scenario::builtin("paper-fig4").unwrap();
    let with = run(&sc, "rbf", &RunOptions::default()).unwrap();
    let plain = run(&without_monitor(&sc), "rbf", &RunOptions::default()).unwrap();
    let (a, b) = (with.metrics.position_rms_after, plain.metrics.position_rms_after);
    assert!((a - b).abs() <= 0.01 * b, "with the monitor {a}, without {b}");
    assert_ne!(with.series.q, plain.series.q, "the probe did not reach the plant");
}
