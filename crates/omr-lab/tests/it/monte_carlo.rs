//! Monte Carlo (issue 7 part 3), the suite's sample: 20 runs of `paper-fig4` with `rbf`,
//! each with its own disturbance realization and mass, inertia and floor friction scaled
//! by factors uniform in `1 +- 0.3` (samples 0-19 of `Perturbation::sample`), the
//! controller built for the nominal robot. Every run's max position error after the 10 s
//! transient stays below `campaign::MONTE_CARLO_BOUND` (its measurement and reason:
//! `docs/results.md`, "Monte Carlo"). Short runs: the first 30 s of each (the reversal of
//! eq. 35 at 25 s, where the error peaks, is inside); the full campaign is
//! `cargo run --release -p omr-lab --example monte_carlo -- --runs 1000`.

use omr_lab::campaign::{MONTE_CARLO_BOUND, MONTE_CARLO_TRANSIENT};
use omr_lab::{Perturbation, run_perturbed};
use omr_sim::{RunOptions, Scenario};

#[test]
fn every_perturbed_run_stays_within_the_bound() {
    let mut sc = Scenario::builtin("paper-fig4").unwrap();
    sc.transient = Some(MONTE_CARLO_TRANSIENT);
    let opts = RunOptions { duration: Some(30.0), sample_rate: 0.0, ..RunOptions::default() };
    let mut errors = Vec::new();
    let mut masses = Vec::new();
    for i in 0..20 {
        let p = Perturbation::sample(i, 0.3).unwrap();
        let r = run_perturbed(&sc, "rbf", &p, &opts).unwrap();
        let m = &r.metrics;
        assert_eq!(m.steps, 30_000);
        assert!(m.position_max_after.is_finite() && m.w_max.is_finite(), "{i}: {m:?}");
        assert!(m.position_max_after <= MONTE_CARLO_BOUND, "sample {i} {p:?}: {} m", m.position_max_after);
        errors.push(m.position_max_after);
        masses.push(p.mass);
    }
    // The sample does spread: masses over most of +-30 %, errors that differ.
    let (lo, hi) = masses.iter().fold((f64::MAX, f64::MIN), |(a, b), m| (a.min(*m), b.max(*m)));
    assert!(lo < 0.85 && hi > 1.15, "{lo} {hi}");
    let (lo, hi) = errors.iter().fold((f64::MAX, f64::MIN), |(a, b), m| (a.min(*m), b.max(*m)));
    assert!(hi > 1.1 * lo, "{lo} {hi}");
}

#[test]
fn the_plant_is_perturbed_and_the_controller_is_not() {
    // ct models the nominal robot exactly: on the nominal plant without disturbance its
    // error is small; on a plant 30 % heavier with 30 % more friction, it is larger. With
    // the identity perturbation, run_perturbed is the plain run of the same seed.
    let mut sc = Scenario::builtin("paper-fig4").unwrap();
    sc.disturbances.clear();
    let opts = RunOptions { duration: Some(20.0), sample_rate: 0.0, ..RunOptions::default() };
    let same = Perturbation { seed: 7, ..Perturbation::default() };
    let a = run_perturbed(&sc, "ct", &same, &opts).unwrap();
    let b = omr_sim::run(&sc, "ct", &RunOptions { seed: Some(7), ..opts.clone() }).unwrap();
    assert_eq!(a.metrics, b.metrics);
    let heavy = Perturbation { mass: 1.3, inertia: 1.3, friction: 1.3, seed: 7 };
    let c = run_perturbed(&sc, "ct", &heavy, &opts).unwrap();
    assert!(c.metrics.position_rms_after > 1.5 * a.metrics.position_rms_after, "{:?} {:?}", c.metrics, a.metrics);
    // Refused, naming the field, for a factor the plant cannot take.
    let bad = Perturbation { mass: -1.0, ..Perturbation::default() };
    let e = run_perturbed(&sc, "ct", &bad, &opts).unwrap_err();
    assert!(e.field().is_some_and(|f| f.ends_with("mass")), "{e}");
}
