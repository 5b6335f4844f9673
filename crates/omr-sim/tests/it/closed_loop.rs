//! Closed loop on `paper-fig4` and the figure-eight, every controller on equal terms (same
//! plant, seed, disturbance, `Kd` and `lambda`): `ct` beats the baselines, `rbf`'s error
//! after the transient is at most half of `pd`'s and at most `ct`'s.
//!
//! **What `ct` is a bound of.** Issue 4 calls `ct` (computed torque with the true nominal
//! model) the oracle and expects it best. It is the bound for what *knowing the model*
//! buys: where the model is exact and nothing unknown acts (`paper-fig4` without the
//! disturbance) it is best by far, and that is asserted. It is not a bound under an
//! unknown disturbance: `ct` has no integral action, so the random bounded disturbance
//! of `paper-fig4` is answered by the feedback `J^T Kd s` alone, while the network's
//! adaptation (`d f_hat/dt = Gamma phi^T phi s_b`, an integral action) rejects its
//! low-frequency part. So on `paper-fig4` with the disturbance `rbf` beats `ct`, asserted
//! as the measured fact it is, with a margin (seed 1: 1.39 mm against 2.23 mm; seeds
//! 2-5: 1.39-1.41 against 1.78-2.48 mm), and the disturbance is shown to be what limits
//! `ct` (its error there is over 5x its error without). On the figure-eight, `rbf` without
//! the nominal Coulomb term (`controller.coulomb_model = false`, the controller before
//! 2026-12-25) is limited by the Coulomb friction it relearns after every reversal and `ct`
//! is best; with the term (the default) `rbf` is at or below `ct`, with and without the
//! disturbance (docs/results.md, "Learning against the model").
//!
//! Numbers (seed 1): run with `cargo test -p omr-sim --test it closed_loop -- --nocapture`
//! to print them.

use omr_sim::{Metrics, RunOptions, Scenario, run};

fn metrics(scenario: &Scenario, controller: &str) -> Metrics {
    let m = run(scenario, controller, &RunOptions { sample_rate: 0.0, ..RunOptions::default() }).unwrap().metrics;
    eprintln!(
        "{:14} {:9} RMS after {:8.3} mm, max after {:7.2} mm, RMS {:7.2} mm, heading RMS after {:6.2} mrad, \
         |W| {:7.2}, ultimate |s| {:.4}",
        scenario.name,
        controller,
        m.position_rms_after * 1e3,
        m.position_max_after * 1e3,
        m.position_rms * 1e3,
        m.heading_rms_after * 1e3,
        m.final_w_norm,
        m.ultimate_s
    );
    m
}

fn check(name: &str) -> [f64; 4] {
    let sc = Scenario::builtin(name).unwrap();
    let [rbf, paper, pd, ct] = ["rbf", "rbf-paper", "pd", "ct"].map(|c| metrics(&sc, c).position_rms_after);
    assert!(ct < pd && ct < paper, "{name}: ct {ct} must beat pd {pd} and rbf-paper {paper}");
    assert!(rbf <= 0.5 * pd, "{name}: rbf {rbf} must be at most half of pd {pd}");
    assert!(rbf <= ct, "{name}: rbf {rbf} must be at most ct {ct}");
    [rbf, paper, pd, ct]
}

#[test]
fn figure_eight() {
    let [_, _, _, ct] = check("figure-eight");
    // Without the Coulomb term (and with the old boundary layer) the oracle was best.
    let mut before = Scenario::builtin("figure-eight").unwrap();
    before.controller.coulomb_model = Some(false);
    before.controller.boundary_layer = Some(0.05);
    let old = metrics(&before, "rbf").position_rms_after;
    assert!(ct < old, "ct {ct} vs rbf without the Coulomb term {old}");
}

#[test]
fn paper_fig4() {
    check("paper-fig4");
}

/// On `paper-fig4` `rbf` beats the oracle (0.26 mm against 2.2 mm): `ct`'s error there is
/// the response of pure feedback to the random disturbance, which the network's adaptation
/// (an integral action of gain `Gamma phi phi^T`) rejects at low frequency. Without the
/// disturbance the oracle's model is exact and both are within 0.5 mm (measured `ct` 0.16,
/// `rbf` 0.14 mm: it learns the little the model lacks, the wheels' own dynamics). Asserted:
/// both under 0.5 mm and `ct` ahead of `pd` without the disturbance, `rbf` at most 0.8 of
/// `ct` with it (measured 0.12), and the disturbance raising `ct`'s error more than 5x
/// (measured 14x), so that it is what limits `ct`.
#[test]
fn paper_fig4_ct_bounds_the_known_model_not_the_unknown_disturbance() {
    let with = Scenario::builtin("paper-fig4").unwrap();
    let mut without = with.clone();
    without.disturbances.clear();
    let [rbf, pd, ct] = ["rbf", "pd", "ct"].map(|c| metrics(&without, c).position_rms_after);
    assert!(ct < pd, "without the disturbance: ct {ct}, pd {pd}");
    assert!(ct < 0.5e-3 && rbf < 0.5e-3, "ct {ct}, rbf {rbf}");
    let [rbf_d, ct_d] = ["rbf", "ct"].map(|c| metrics(&with, c).position_rms_after);
    assert!(rbf_d <= 0.8 * ct_d, "with the disturbance rbf {rbf_d} must beat ct {ct_d} by 20 %");
    assert!(ct_d > 5.0 * ct, "the disturbance must be what limits ct: {ct_d} against {ct} without");
}
