//! A pre-trained prior (NN-A, fitted offline with `omr_core::fit::fit`) against zero
//! weights, and `Config::improved()` against `Config::paper()`, on the independent plant
//! of `omr_tests` (paper eq. 1, walker: m = 80 kg, Iz = 10 kg m^2, D = diag(20, 20, 4),
//! explicit Euler at 1 ms) in the paper's scenario: eq. 35, starting 0.1 m / 0.05 rad off
//! at rest, the random bounded disturbance (||tau_d|| <= 5 N, redrawn every 50 ms).
//! Errors come from the plant's state (`run_closed_loop`), never from the controller.
//!
//! The fit. Inverse-dynamics samples `tau = M dv + C(v) v + D v` of the *test plant*,
//! computed here from `PlantParams::walker()`, with `X = [dv, v, v, q]` drawn along the
//! regime of eq. 35: a time `t` uniform over the 100 s period, `q` within 0.15 m / 0.06 rad
//! of `q_d(t)`, `v` within (0.1, 0.1, 0.05) of the reference velocity in the body frame,
//! `dv` within (0.08, 0.08, 0.05) of the reference acceleration (margins that cover the
//! start-up transient). 25 neurons, k-means++ centers (10 Lloyd steps), widths 3x the
//! nearest-center distance, the q inputs dropped (`input_scale` 0 on them, 1 elsewhere:
//! the dynamics do not depend on the pose), the paper's refinement (rate 0.3, 300 epochs,
//! target 0.01). The controllers use the same `input_scale`.
//!
//! Measured (seed 1 unless noted; `cargo test -p omr-tests --test pretrained -- --nocapture`
//! prints everything; BENCHMARKS.md, "Pre-trained prior and PD assist", has the table):
//! - fit: least-squares error 0.0191, after 300 epochs 0.0143 (normalized, training set);
//!   held-out relative error 0.0068 (500 fresh samples); with factor 2 instead of 3: 0.0165.
//!   ||W_A||_F = 264.3: wide Gaussians, large weights of both signs.
//! - first 5 s, RMS position error: pre-trained 63.69 mm against zero weights 73.50 mm
//!   (seeds 1-4: 63.66-63.72 against 71.88-73.93); RMS ||s|| 0.0306 against 0.0333; with
//!   leak_to_prior 63.69 mm. Most of it is the initial offset: with `s = 0` from t = 0 the
//!   error would decay as `e0 exp(-lambda t)`, RMS over 5 s = 0.1414 m x sqrt((1 - e^-5) / 5)
//!   = 63.0 mm, which no network can beat with lambda = 0.5 /s. The pre-trained start costs
//!   a larger peak wrench, 69.7 N against 40.8 N (the fit has only seen `v_r = v`, and the
//!   start-up has `v = 0`, `v_r != 0`). The paper's e-modification leaks A's weights
//!   toward zero (||W|| 264 -> 228 in 5 s); leak_to_prior keeps them.
//! - `Config::improved()` from zero against `Config::paper()` from zero (default
//!   input_scale): first 5 s 48.93 mm against 73.60 mm (seeds 1-4: 48.8-49.8 against
//!   72.2-74.1); but over [10, 20] s, after the PD assist has faded at 10 s, 5.31 mm against
//!   1.13 mm RMS (seeds 1-4: 4.2-6.0 against 1.1-3.9): while the PD term carries the
//!   error, `s` is small and the network learns less, and it pays for that at the
//!   hand-over. Peak wrench 99.0 N against 40.8 N. No divergence reset in any run.
//! - `Config::improved()` from the fitted prior: first 5 s 58.75 mm (between the two
//!   above), over [10, 20] s 0.48 mm, the best of all.
//! - 100 s (the ignored `hundred_seconds`, `-- --ignored --nocapture`), RMS after 20 s,
//!   fit's input_scale for all: zero weights 2.28 mm, pre-trained 0.38 mm (||W|| decays to
//!   98), pre-trained with leak_to_prior 0.36 mm (||W|| stays 264.3); improved() from zero
//!   2.28 mm, from the prior 0.36 mm.

use omr_core::{Config, Controller};
use omr_tests::prior::{K, fitted};
use omr_tests::{Run, Scenario, run_closed_loop};

const D_B: f64 = 5.0;

fn scenario(seed: u64, duration: f64) -> Scenario {
    let mut sc = Scenario::paper(D_B, seed);
    sc.duration = duration;
    // Metrics "after the transient" are over [10 s, end): after the PD fade of improved().
    sc.transient = 10.0;
    sc.tail = duration;
    sc
}

fn run(mut c: Controller<f64, K>, sc: &Scenario, name: &str) -> Run {
    assert_eq!(c.config().d_b, D_B, "the disturbance bound is the config's d_B");
    let r = run_closed_loop(&mut c, sc);
    eprintln!(
        "{name}: {} s, pos RMS {:.2} mm, max {:.2} mm, RMS after {} s {:.2} mm, max after {:.2} mm, \
         RMS ||s|| {:.4}, max ||tau|| {:.1} N, final ||W|| {:.3}",
        sc.duration,
        r.pos_rms * 1e3,
        r.pos_max * 1e3,
        sc.transient,
        r.pos_rms_after * 1e3,
        r.pos_max_after * 1e3,
        r.s_rms_tail,
        r.tau_max,
        r.w_final
    );
    assert_eq!(r.faulty_steps, 0, "{name}: no step refused, limited or reset");
    assert!(r.s_mismatch <= 1e-12, "{name}: the controller's s is ours: {}", r.s_mismatch);
    assert!(r.tau_d_max <= D_B && r.tau_d_max > 0.8 * D_B);
    r
}

/// The fit reproduces the plant's inverse dynamics on held-out samples, and a controller
/// started from it tracks better in the first 5 s than one started from zero weights, with
/// the same config (paper gains, the fit's input_scale) and center seed, on four
/// disturbance seeds.
#[test]
fn pretrained_prior_beats_zero_weights_in_the_first_5_seconds() {
    let f = fitted();
    assert!(f.report.final_error <= f.report.least_squares_error);
    assert!(f.heldout < 0.02, "held-out relative error {}", f.heldout);
    for seed in 1..=4 {
        let cfg = Config { input_scale: f.scale.into(), seed, ..Config::paper() };
        let sc = scenario(seed, 5.0);
        let pre =
            run(Controller::from_prior(cfg, f.net.clone()).unwrap(), &sc, &format!("{} seed {seed}", "pre-trained"));
        let zero = run(Controller::new(cfg).unwrap(), &sc, &format!("{} seed {seed}", "zero weights"));
        let leak = Config { leak_to_prior: true, ..cfg };
        let pre_leak = run(
            Controller::from_prior(leak, f.net.clone()).unwrap(),
            &sc,
            &format!("{} seed {seed}", "pre-trained, leak to prior"),
        );
        eprintln!(
            "seed {seed}: first 5 s RMS position error {:.2} mm (pre-trained) / {:.2} mm (leak to prior) vs {:.2} mm (zero)",
            pre.pos_rms * 1e3,
            pre_leak.pos_rms * 1e3,
            zero.pos_rms * 1e3
        );
        assert!(pre.pos_rms < zero.pos_rms, "seed {seed}: {} vs {}", pre.pos_rms, zero.pos_rms);
        assert!(pre_leak.pos_rms < zero.pos_rms, "seed {seed}");
        assert!(pre.s_rms_tail < zero.s_rms_tail, "seed {seed}: RMS ||s|| {} vs {}", pre.s_rms_tail, zero.s_rms_tail);
    }
}

/// `Config::improved()` (leak to the prior, PD assist fading over 10 s, divergence
/// monitor) against `Config::paper()`, both from zero weights, 20 s. Asserted: the PD
/// assist's first-5-second advantage (measured 1.5x on every seed tried) and that the
/// monitor never fires in the paper's scenario. Not asserted, only reported: after the
/// fade the improved config is *worse* here (module docs). Also reported: improved()
/// started from the fitted prior.
#[test]
fn improved_config_against_the_paper_config() {
    for seed in 1..=2 {
        let paper = Config { seed, ..Config::paper() };
        let improved = Config { seed, ..Config::improved() };
        let p5 = run(Controller::new(paper).unwrap(), &scenario(seed, 5.0), &format!("{} seed {seed}", "paper"));
        let i5 = run(Controller::new(improved).unwrap(), &scenario(seed, 5.0), &format!("{} seed {seed}", "improved"));
        let p20 = run(Controller::new(paper).unwrap(), &scenario(seed, 20.0), &format!("{} seed {seed}", "paper"));
        let i20 =
            run(Controller::new(improved).unwrap(), &scenario(seed, 20.0), &format!("{} seed {seed}", "improved"));
        eprintln!(
            "seed {seed}: first 5 s {:.2} mm (improved) vs {:.2} mm (paper); over [10, 20] s {:.2} mm vs {:.2} mm",
            i5.pos_rms * 1e3,
            p5.pos_rms * 1e3,
            i20.pos_rms_after * 1e3,
            p20.pos_rms_after * 1e3
        );
        assert!(i5.pos_rms < 0.8 * p5.pos_rms, "seed {seed}: {} vs {}", i5.pos_rms, p5.pos_rms);
    }
    let f = fitted();
    let cfg = Config { input_scale: f.scale.into(), seed: 1, ..Config::improved() };
    let both5 =
        run(Controller::from_prior(cfg, f.net.clone()).unwrap(), &scenario(1, 5.0), "improved, pre-trained, seed 1");
    let both20 =
        run(Controller::from_prior(cfg, f.net.clone()).unwrap(), &scenario(1, 20.0), "improved, pre-trained, seed 1");
    eprintln!(
        "improved + pre-trained, seed 1: first 5 s {:.2} mm, over [10, 20] s {:.2} mm",
        both5.pos_rms * 1e3,
        both20.pos_rms_after * 1e3
    );
}

/// 100 s runs, for BENCHMARKS.md only (about 1.5 s; not part of the normal suite):
/// zero weights against the fitted prior, with and without leak_to_prior, and
/// `Config::improved()` from both; the fit's input_scale throughout.
#[test]
#[ignore = "report only: five 100 s runs"]
fn hundred_seconds() {
    let f = fitted();
    let mut sc = Scenario::paper(D_B, 1);
    sc.transient = 20.0;
    let paper = Config { input_scale: f.scale.into(), seed: 1, ..Config::paper() };
    let improved = Config { input_scale: f.scale.into(), seed: 1, ..Config::improved() };
    let leak = Config { leak_to_prior: true, ..paper };
    for (name, cfg, pre) in [
        ("paper, zero weights", paper, false),
        ("paper, pre-trained", paper, true),
        ("paper + leak_to_prior, pre-trained", leak, true),
        ("improved, zero weights", improved, false),
        ("improved, pre-trained", improved, true),
    ] {
        let c = if pre { Controller::from_prior(cfg, f.net.clone()).unwrap() } else { Controller::new(cfg).unwrap() };
        run(c, &sc, &format!("100 s, {name}"));
    }
}
