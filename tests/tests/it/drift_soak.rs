//! Drift soak (issue 7 part 4), the suite's version: omr-core's plain law
//! (`Config::paper()`, 25 fixed neurons, no weight bound) on the independent plant of
//! `omr_tests` (rigid body, M = diag(80, 80, 10), D = diag(20, 20, 4), explicit Euler at
//! 1 ms; not omr-sim's rapier plant, which is ~10x slower per step), holding the set-point
//! (0.5, -0.3, 0.2) for a simulated hour (3.6 million steps, ~2 s of wall time) under a
//! random bounded disturbance within +-(3 N, 3 N, 2 N m) redrawn every 50 ms, starting on the
//! set-point at rest. Nothing excites the network: its inputs stay near one point.
//!
//! `||W||_F` is sampled every 1 s; its trend is the least-squares slope over the second
//! half (`omr_lab::trend`), reported as the rise it gives over that half relative to the
//! half's mean `||W||`:
//!
//! - with the e-modification (`zeta = 0.01`) the leak `zeta ||s|| W` balances the
//!   disturbance-driven updates: the rise must be within +-`TOLERANCE`;
//! - with `zeta = 0` nothing pulls the weights back: the rise must be above `TOLERANCE`
//!   (the test can see drift).
//!
//! Measured (seeds 1-3) and the full hour on omr-sim's plant
//! (`cargo run --release -p omr-lab --example drift_soak`): `docs/results.md`, "Drift soak".

use omr_core::{Config, PaperController};
use omr_tests::{Disturbance, PlantParams, Reference, Scenario, run_closed_loop};

/// Relative rise over the second half that counts as a trend: 10 % of the mean `||W||`
/// per half hour. Measured (seeds 1-3): e-modification +0.5 %, +0.3 %, -2.2 % (its
/// fluctuation, 4.5x inside); `zeta = 0` +64.8 %, +64.7 %, +65.4 % (6.5x above), its
/// mean `||W||` 2.04-2.06 against 0.36-0.37 and still growing (about as `sqrt(t)`, a random
/// walk of the weights the disturbance drives along directions the loop does not observe).
const TOLERANCE: f64 = 0.1;
const HOUR: f64 = 3600.0;

fn soak(zeta: f64, seed: u64, duration: f64) -> (f64, f64) {
    let hold = [0.5, -0.3, 0.2];
    let sc = Scenario {
        plant: PlantParams::walker(),
        q0: hold,
        reference: Reference::Hold(hold),
        disturbance: Disturbance::new([3.0, 3.0, 2.0], 0.05, seed),
        dt: 1e-3,
        duration,
        transient: 0.0,
        tail: 1.0,
        trace_every: 1.0,
    };
    let cfg = Config { zeta, ..Config::paper() };
    let mut c = PaperController::<f64>::new(cfg).unwrap();
    let r = run_closed_loop(&mut c, &sc);
    assert_eq!(r.faulty_steps, 0);
    let half: Vec<(f64, f64)> = r.w_trace.iter().copied().filter(|(t, _)| *t >= 0.5 * duration).collect();
    let t: Vec<f64> = half.iter().map(|x| x.0).collect();
    let w: Vec<f64> = half.iter().map(|x| x.1).collect();
    assert!(w.iter().all(|x| x.is_finite()));
    let slope = omr_lab::trend(&t, &w).unwrap();
    let mean = w.iter().sum::<f64>() / w.len() as f64;
    let rise = slope * 0.5 * duration / mean;
    eprintln!(
        "zeta {zeta} seed {seed}: mean ||W|| {mean:.4}, slope {slope:.3e} /s, rise {rise:+.4}, final {:.4}",
        r.w_final
    );
    (rise, mean)
}

#[test]
fn e_modification_has_no_trend_and_zeta_zero_drifts() {
    // The two hours in parallel (2 cores).
    let ((rise_e, mean_e), (rise_0, mean_0)) = std::thread::scope(|s| {
        let e = s.spawn(|| soak(0.01, 1, HOUR));
        let z = s.spawn(|| soak(0.0, 1, HOUR));
        (e.join().unwrap(), z.join().unwrap())
    });
    assert!(rise_e.abs() <= TOLERANCE, "e-modification: rise {rise_e}");
    assert!(rise_0 > TOLERANCE, "zeta = 0: rise {rise_0}, the drift is not seen");
    assert!(mean_0 > mean_e, "{mean_0} {mean_e}");
}
