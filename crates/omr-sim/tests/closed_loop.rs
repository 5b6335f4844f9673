//! Closed loop on `paper-fig4` and the figure-eight, every controller on equal terms (same
//! plant, seed, disturbance, `Kd` and `lambda`): `ct` beats the baselines, `rbf`'s error
//! after the transient is at most half of `pd`'s and within 2x of `ct`.
//!
//! Numbers (seed 1, recorded in BENCHMARKS.md "Closed-loop simulation"): run with
//! `cargo test -p omr-sim --test closed_loop -- --nocapture` to print them.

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
    assert!(rbf <= 2.0 * ct, "{name}: rbf {rbf} must be within 2x of ct {ct}");
    [rbf, paper, pd, ct]
}

#[test]
fn figure_eight() {
    let [rbf, _, _, ct] = check("figure-eight");
    // On the figure-eight the oracle is best outright.
    assert!(ct < rbf, "ct {ct} vs rbf {rbf}");
}

#[test]
fn paper_fig4() {
    check("paper-fig4");
}

/// On `paper-fig4` `rbf` beats the oracle (1.4 mm against 2.2 mm): `ct`'s error there is
/// the response of pure feedback to the random disturbance, which the network's adaptation
/// (an integral action of gain `Gamma phi phi^T`) rejects at low frequency. Without the
/// disturbance the oracle's model is exact and it is best by far.
#[test]
fn paper_fig4_without_disturbance_ct_is_best() {
    let mut sc = Scenario::builtin("paper-fig4").unwrap();
    sc.disturbances.clear();
    let [rbf, pd, ct] = ["rbf", "pd", "ct"].map(|c| metrics(&sc, c).position_rms_after);
    assert!(ct < rbf && ct < pd, "ct {ct}, rbf {rbf}, pd {pd}");
    assert!(ct < 0.5e-3, "ct {ct}");
}
