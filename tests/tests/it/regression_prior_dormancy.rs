//! Regression: `Config::improved()` started from a fitted prior (`Controller::from_prior`)
//! tracked 6.5x worse after commit a39d298 tuned `Dormancy::default()` (2.35 mm RMS, 14.4 mm
//! peaks after 20 s of eq. 35, against 0.36 mm with dormancy off). Cause: the far mask
//! (activation threshold 0.35) cut fitted neurons whose activation was 0.1-0.35 but whose
//! weights are large (||W_A|| = 264, both signs), so the network's output was no longer the
//! fit, and novelty re-placed fitted neurons (at t = 0 and 0.5 s), zeroing their weights and
//! leak targets. Either alone did it (novelty off: 2.02 mm; threshold 0.1: 0.36 mm). The fix
//! pins the prior's neurons (never masked, asleep or re-placed).
//!
//! The reference is independent of dormancy: the same controller, the same prior, with
//! dormancy off. The plant, scenario and prior are those of `tests/pretrained.rs`
//! (`omr_tests::prior`): the walker, eq. 35, the bounded random disturbance, 1 kHz.

use omr_core::{Config, Controller};
use omr_tests::prior::{K, fitted};
use omr_tests::{Run, Scenario, run_closed_loop};

fn run(cfg: Config<f64>, sc: &Scenario, name: &str) -> (Run, usize) {
    let mut c = Controller::<f64, K>::from_prior(cfg, fitted().net.clone()).unwrap();
    let r = run_closed_loop(&mut c, sc);
    eprintln!(
        "{name}: RMS after {} s {:.3} mm, max after {:.2} mm, final ||W|| {:.1}, awake at the end {}",
        sc.transient,
        r.pos_rms_after * 1e3,
        r.pos_max_after * 1e3,
        r.w_final,
        c.awake()
    );
    assert_eq!(r.faulty_steps, 0, "{name}: no step refused, limited or reset");
    (r, c.awake())
}

/// 100 s of eq. 35 (about 0.5 s of test time): after the 20 s transient, the dormant
/// improved() is within 2 % of the same controller with dormancy off, RMS and peak, on two
/// disturbance seeds; and every fitted neuron is still awake at the end.
#[test]
fn prior_started_improved_tracks_as_well_as_with_dormancy_off() {
    let f = fitted();
    for seed in 1..=2 {
        let mut sc = Scenario::paper(5.0, seed);
        sc.transient = 20.0;
        let on = Config { input_scale: f.scale.into(), seed, ..Config::improved() };
        assert!(on.dormancy.is_some());
        let off = Config { dormancy: None, ..on };
        let (r_on, awake) = run(on, &sc, &format!("seed {seed}, dormancy on"));
        let (r_off, _) = run(off, &sc, &format!("seed {seed}, dormancy off"));
        assert!(
            r_on.pos_rms_after <= 1.02 * r_off.pos_rms_after,
            "seed {seed}: RMS after 20 s {} m with dormancy against {} m without",
            r_on.pos_rms_after,
            r_off.pos_rms_after
        );
        assert!(
            r_on.pos_max_after <= 1.02 * r_off.pos_max_after,
            "seed {seed}: max after 20 s {} m with dormancy against {} m without",
            r_on.pos_max_after,
            r_off.pos_max_after
        );
        assert_eq!(awake, K, "seed {seed}: the fitted neurons stay awake");
    }
}
