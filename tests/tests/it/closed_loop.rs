//! Closed loop: omr-core's controller on the independent plant of `omr_tests` (paper
//! eq. 1, body frame, M = diag(80, 80, 10), C(v) v = [-m w vy, m w vx, 0],
//! D = diag(20, 20, 4), explicit Euler at 1 ms), with the random bounded disturbance
//! (uniform per axis, ||tau_d|| <= d_B = 5 N, redrawn every 50 ms), starting 0.1 m /
//! 0.05 rad off the reference, 100 s. Errors and `s` are computed from the plant state.
//!
//! Measured (seed 1; `cargo test -p omr-tests --test closed_loop -- --nocapture` prints
//! every number; the same table comes from the `paper_fig4` example):
//!
//! | reference, robust term | pos. RMS / max after 20 s | heading max | ultimate ||s|| | eq. 31 | eq. 34 |
//! |---|---|---|---|---|---|
//! | eq. 35, paper (delta = 0.05) | 7.4 mm / 14.8 mm | 5.5 mrad | 0.0161 | 0.00137 | 0.0543 |
//! | eq. 35, frozen network (gamma = 0) | 13.4 mm / 21.2 mm | 5.4 mrad | 0.0169 | - | 0.0529 |
//! | eq. 35, delta = 0 (eq. 23 exactly) | 2.0 mm / 6.2 mm | 0.3 mrad | 0.00077 | 0.00131 | 0.0542 |
//! | figure-eight, paper | 20.0 mm / 31.2 mm | 8.4 mrad | 0.0217 | 0.00358 | 0.0565 |
//! | figure-eight, frozen network | 29.6 mm / 43.1 mm | 10.5 mrad | 0.0274 | - | 0.0529 |
//! | figure-eight, delta = 0 | 2.8 mm / 10.5 mm | 3.0 mrad | 0.0047 | 0.00352 | 0.0564 |
//!
//! Over seeds 1-4 the paper rows move by about 25 % (max position error after the
//! transient 12-20 mm on eq. 35, 29-33 mm on the figure-eight).
//!
//! What the bounds mean here. Eq. 31 (theorem 1) is for continuous time, the
//! discontinuous robust term of eq. 23, and a network whose approximation error stays
//! below eps_N; W_max is taken as the largest ||W||_F of the run.
//! - With the paper config's boundary layer (delta = 0.05) the robust term is linear
//!   inside the layer, so it attenuates the disturbance instead of dominating it, and
//!   eq. 31 does not apply: the measured ultimate ||s|| is about 12x (eq. 35) and 6x
//!   (figure-eight) above it. The applicable bound is eq. 34 (theorem 3): its proof only
//!   needs `s_b . alpha >= 0`, which the boundary-layer term satisfies, so the term can
//!   only help. The tests assert ||s|| against eq. 34.
//! - With delta = 0 (eq. 23 exactly) eq. 31 holds on the paper's reference (0.00077
//!   against 0.00131, seeds 1-4 within 0.00074-0.00081 against 0.00131-0.00170), and
//!   the test asserts it. On the figure-eight it does not (0.0047 against 0.0035):
//!   the unmodeled dynamics there (friction ~4 N, inertia ~2 N) plus the disturbance
//!   exceed eps_N + d_B = 5.5 N, outside theorem 1's assumption 3; eq. 34 is asserted.

use omr_core::{Config, PaperController};
use omr_tests::{Bounds, Reference, Run, Scenario, run_closed_loop};

const D_B: f64 = 5.0;

fn run(reference: Reference, delta: f64, adapt: bool, seed: u64) -> (Run, Bounds, Scenario) {
    let mut sc = Scenario::paper(D_B, seed);
    sc.reference = reference;
    let mut cfg = Config::paper();
    assert_eq!(cfg.d_b, D_B, "the disturbance bound is the config's d_B");
    cfg.boundary_layer = delta;
    cfg.seed = seed;
    if !adapt {
        cfg.gamma *= 0.0;
    }
    let mut ctrl = PaperController::<f64>::new(cfg).unwrap();
    let r = run_closed_loop(&mut ctrl, &sc);
    let b = r.bounds(&ctrl, &sc.plant);
    eprintln!("{reference:?}, delta {delta}, adapt {adapt}, seed {seed}:\n  {r:?}\n  {b:?}");
    // Sanity of the run itself, whatever the scenario.
    assert_eq!(r.faulty_steps, 0, "no step was refused or limited");
    assert!(r.s_mismatch <= 1e-12, "the controller's s is ours: {}", r.s_mismatch);
    assert!(r.tau_d_max <= D_B && r.tau_d_max > 0.8 * D_B, "disturbance bounded by d_B and near it");
    (r, b, sc)
}

#[test]
fn paper_reference_is_tracked_under_the_random_bounded_disturbance() {
    let (r, b, _) = run(Reference::PaperLine, Config::<f64>::paper().boundary_layer, true, 1);
    // Measured 7.4 mm RMS, 14.8 mm max, 5.5 mrad after the 20 s transient.
    assert!(r.pos_rms_after <= 0.015, "{}", r.pos_rms_after);
    assert!(r.pos_max_after <= 0.030, "{}", r.pos_max_after);
    assert!(r.heading_max_after <= 0.02, "{}", r.heading_max_after);
    // The transient starts at 0.14 m and is gone: the error after it is a tenth.
    assert!(r.pos_max >= 0.1 && r.pos_max_after <= 0.25 * r.pos_max);
    // Ultimate ||s|| 0.0161 against eq. 34's 0.0543 (eq. 31's 0.00137 does not apply
    // with the boundary layer; see the module comment).
    assert!(r.s_ultimate <= b.eq34, "{} > eq. 34 {}", r.s_ultimate, b.eq34);
    // The weights stay bounded although w_max = inf (the e-modification): 7.6 max.
    assert!(r.w_max.is_finite() && r.w_max <= 50.0, "{}", r.w_max);

    // Adaptation helps: with the network frozen at zero (gamma = 0) the error is larger
    // (13.4 mm RMS against 7.4 mm).
    let (frozen, _, _) = run(Reference::PaperLine, Config::<f64>::paper().boundary_layer, false, 1);
    assert_eq!(frozen.w_max, 0.0);
    assert!(r.pos_rms_after <= 0.8 * frozen.pos_rms_after, "{} vs frozen {}", r.pos_rms_after, frozen.pos_rms_after);
}

#[test]
fn figure_eight_with_heading_is_tracked() {
    let (r, b, _) = run(Reference::figure_eight(), Config::<f64>::paper().boundary_layer, true, 1);
    // Measured 20.0 mm RMS, 31.2 mm max, 8.4 mrad after the transient, with the body
    // turning +-90 degrees.
    assert!(r.pos_rms_after <= 0.03, "{}", r.pos_rms_after);
    assert!(r.pos_max_after <= 0.05, "{}", r.pos_max_after);
    assert!(r.heading_max_after <= 0.03, "{}", r.heading_max_after);
    // Ultimate ||s|| 0.0217 against eq. 34's 0.0565.
    assert!(r.s_ultimate <= b.eq34, "{} > eq. 34 {}", r.s_ultimate, b.eq34);
    assert!(r.w_max.is_finite() && r.w_max <= 50.0, "{}", r.w_max);
    let (frozen, _, _) = run(Reference::figure_eight(), Config::<f64>::paper().boundary_layer, false, 1);
    // 29.6 mm RMS frozen against 20.0 mm adapted.
    assert!(r.pos_rms_after <= 0.85 * frozen.pos_rms_after, "{} vs frozen {}", r.pos_rms_after, frozen.pos_rms_after);
}

#[test]
fn discontinuous_robust_term_meets_theorem_1_on_the_paper_reference() {
    // delta = 0: the robust term of eq. 23 exactly, the setting of theorem 1.
    let (r, b, _) = run(Reference::PaperLine, 0.0, true, 1);
    // Measured 0.00077 against eq. 31's 0.00131.
    assert!(r.s_ultimate <= b.eq31, "ultimate ||s|| {} > eq. 31 {}", r.s_ultimate, b.eq31);
    assert!(r.pos_max_after <= 0.015, "{}", r.pos_max_after);

    // The figure-eight is outside theorem 1's assumptions (see the module comment):
    // 0.0047 measured against eq. 31's 0.0035; eq. 34 (0.0564) holds.
    let (r, b, _) = run(Reference::figure_eight(), 0.0, true, 1);
    assert!(r.s_ultimate <= b.eq34, "{} > eq. 34 {}", r.s_ultimate, b.eq34);
    assert!(r.pos_max_after <= 0.03, "{}", r.pos_max_after);
}
