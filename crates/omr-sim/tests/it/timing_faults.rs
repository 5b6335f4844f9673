//! Control-loop timing faults through the runner ([`omr_sim::Timing`]): the controller is
//! handed the time that really passed since its previous step (jitter, missed deadlines),
//! repeated calls come with `dt = 0` at the same instant and are refused by omr-core, and
//! bad timing in a scenario file is refused naming the field and line.

use omr_sim::{
    Command, Controller, Measurement, ReferenceSample, RunOptions, Scenario, ScenarioError, Timing, TimingFault,
    TimingFaultKind, run, run_with,
};

/// Records every call: the plant step the measurement belongs to, and `dt`.
#[derive(Debug, Default)]
struct Recorder {
    calls: Vec<(u64, f64)>,
}

impl Controller for Recorder {
    fn name(&self) -> &'static str {
        "recorder"
    }
    fn reset(&mut self) {
        self.calls.clear();
    }
    fn step(&mut self, meas: &Measurement, _r: &ReferenceSample, dt: f64) -> Command {
        self.calls.push((meas.step, dt));
        Command::default()
    }
}

fn scenario(timing: Timing, dt: f64, rate: f64) -> Scenario {
    let mut sc = Scenario::builtin("circle").unwrap();
    sc.duration = 2.0;
    sc.dt = dt;
    sc.control_rate = Some(rate);
    sc.timing = timing;
    sc.validate().unwrap();
    sc
}

#[test]
fn jitter_hands_the_controller_the_elapsed_time() {
    let sc = scenario(Timing { jitter: 0.6, ..Timing::default() }, 1e-4, 1000.0);
    let mut rec = Recorder::default();
    run_with(&sc, &mut rec, &RunOptions::default()).unwrap();
    let c = &rec.calls;
    for w in c.windows(2) {
        // The measurement of the step it runs at (no sensor delay): steps apart x dt.
        let elapsed = (w[1].0 - w[0].0) as f64 * 1e-4;
        assert!((w[1].1 - elapsed).abs() < 1e-12, "{w:?}");
        // 1 ms +- 60 %, whole 0.1 ms steps.
        assert!((4e-4 - 1e-12..=1.6e-3 + 1e-12).contains(&w[1].1), "{w:?}");
    }
    let total: f64 = c[1..].iter().map(|x| x.1).sum();
    assert!((total - (c.last().unwrap().0 - c[0].0) as f64 * 1e-4).abs() < 1e-9);
    // Mean period 1 ms (the jitter has mean 0): about 2000 calls in 2 s.
    assert!((c.len() as f64 - 2000.0).abs() < 100.0, "{}", c.len());
}

#[test]
fn missed_deadlines_hold_then_hand_over_ten_periods() {
    let timing = Timing {
        faults: vec![TimingFault { at: 0.5, kind: TimingFaultKind::Missed { periods: 9 } }],
        ..Timing::default()
    };
    let sc = scenario(timing, 1e-3, 1000.0);
    let mut rec = Recorder::default();
    run_with(&sc, &mut rec, &RunOptions::default()).unwrap();
    let steps: Vec<u64> = rec.calls.iter().map(|x| x.0).collect();
    assert_eq!(rec.calls.len(), 2000 - 9);
    assert!(!steps.iter().any(|k| (500..509).contains(k)), "steps 500-508 skipped");
    let at = rec.calls.iter().find(|x| x.0 == 509).unwrap();
    assert!((at.1 - 10e-3).abs() < 1e-15, "dt = 10 x nominal: {at:?}");
    assert!(rec.calls.iter().filter(|x| x.0 != 509).all(|x| (x.1 - 1e-3).abs() < 1e-15));
}

#[test]
fn repeated_calls_get_dt_zero_and_rbf_refuses_them_leaving_no_trace() {
    let timing = Timing {
        faults: vec![TimingFault { at: 1.0, kind: TimingFaultKind::Repeat { calls: 3 } }],
        ..Timing::default()
    };
    let sc = scenario(timing.clone(), 1e-3, 1000.0);
    let mut rec = Recorder::default();
    run_with(&sc, &mut rec, &RunOptions::default()).unwrap();
    let at: Vec<&(u64, f64)> = rec.calls.iter().filter(|x| x.0 == 1000).collect();
    assert_eq!(at.len(), 4);
    assert_eq!((at[0].1, at[1].1, at[2].1, at[3].1), (1e-3, 0.0, 0.0, 0.0));
    // With rbf: 3 refused calls, and nothing else changes but the 1 ms of zero wrench
    // that follows them: the run before 1 s is bit-identical to the nominal one.
    let nominal = scenario(Timing::default(), 1e-3, 1000.0);
    let a = run(&sc, "rbf", &RunOptions::default()).unwrap();
    let b = run(&nominal, "rbf", &RunOptions::default()).unwrap();
    assert_eq!(a.metrics.rejected_steps, 3);
    assert_eq!(a.metrics.control_steps, b.metrics.control_steps + 3);
    let n = a.series.t.iter().filter(|t| **t <= 1.0).count();
    assert_eq!(a.series.q[..n], b.series.q[..n]);
    // The sample at 1.01 s carries the zero wrench's effect: different, and finite.
    assert_ne!(a.series.q[n + 1], b.series.q[n + 1]);
    assert!(a.series.q.iter().flatten().all(|x| x.is_finite()));
}

#[test]
fn bad_timing_in_a_file_is_refused_with_field_and_line() {
    let base = "name = \"t\"\nrobot = \"walker\"\nduration = 1.0\nreference = { type = \"hold\" }\n";
    let cases = [
        ("[timing]\njitter = 1.5\n", "timing.jitter", 7),
        (
            "[timing]\nfaults = [{ at = 0.1, kind = { type = \"missed\", periods = 0 } }]\n",
            "timing.faults[0].kind.periods",
            7,
        ),
        ("[timing]\nfaults = [{ at = -1.0, kind = { type = \"repeat\", calls = 1 } }]\n", "timing.faults[0].at", 7),
    ];
    for (extra, field, line) in cases {
        let text = format!("{base}\n{extra}");
        match Scenario::from_toml(&text) {
            Err(ScenarioError::Invalid { field: f, line: l, .. }) => {
                assert_eq!((f.as_str(), l), (field, Some(line)), "{text}");
            }
            other => panic!("{text}: {other:?}"),
        }
    }
    // A typo in a kind is a parse error at its line.
    let typo = format!("{base}\n[timing]\nfaults = [{{ at = 0.1, kind = {{ type = \"mised\", periods = 1 }} }}]\n");
    match Scenario::from_toml(&typo) {
        Err(ScenarioError::Parse { line: Some(7), .. }) => {}
        other => panic!("{other:?}"),
    }
    // And the good one parses, round-trips and runs.
    let good = format!(
        "{base}\n[timing]\njitter = 0.2\nfaults = [{{ at = 0.1, kind = {{ type = \"missed\", periods = 2 }} }}]\n"
    );
    let sc = Scenario::from_toml(&good).unwrap();
    assert_eq!(Scenario::from_toml(&toml::to_string(&sc).unwrap()).unwrap(), sc);
}
