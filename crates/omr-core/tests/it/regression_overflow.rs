//! Regression: valid but extreme configs made `step` emit NaN/inf or break `w_max` (leakage factor overflow, robust term overflow, underflowing norms).
//!
//! Found by the property tests: (1) `dt gamma zeta ||s||` overflowed to inf and
//! `(1 - inf) * 0` turned zero weights into NaN; (2) `(eps_n + d_b) / max(||s_b||, delta)`
//! overflowed before multiplying the (small) `s_b`; (3) a `w_max` so small that the
//! squares of weights near it underflow could never trigger step 13; (4) `||s_b||` below
//! ~1e-154 underflowed, so the discontinuous robust term had the wrong magnitude or vanished.

use omr_core::nalgebra::Vector3;
use omr_core::{Config, ConfigError, Controller, Input};

const K: usize = 25;

fn finite(v: &Vector3<f64>) -> bool {
    v.iter().all(|x| x.is_finite())
}

#[test]
fn huge_gamma_zeta_keeps_weights_finite() {
    let mut cfg = Config::<f64>::paper();
    cfg.gamma = Vector3::repeat(1e120);
    cfg.zeta = 1e260;
    let mut ctrl = Controller::<f64, K>::new(cfg).unwrap();
    let mut inp = Input::<f64>::zeros();
    inp.dq_d[0] = 1.0;
    for _ in 0..3 {
        let out = ctrl.step(&inp, 1e-3);
        assert!(finite(&out.tau), "{:?} {:?}", out.tau, out.faults);
        assert!(ctrl.weights().iter().all(|x| x.is_finite()), "{:?}", ctrl.weights());
    }
}

#[test]
fn huge_eps_n_keeps_the_robust_term_finite() {
    for delta in [0.0, 0.05] {
        let mut cfg = Config::<f64>::paper();
        cfg.eps_n = 1e300;
        cfg.boundary_layer = delta;
        let mut ctrl = Controller::<f64, K>::new(cfg).unwrap();
        let mut inp = Input::<f64>::zeros();
        inp.dq_d[0] = if delta == 0.0 { 1e-10 } else { 1e8 };
        let out = ctrl.step(&inp, 1e-3);
        assert!(finite(&out.tau), "delta {delta}: tau {:?}, {:?}", out.tau, out.faults);
        // Outside the layer (or with delta = 0) it is eps_n + d_b along s_b = [s, 0, 0].
        // (Its norm squared would overflow, so compare the entries.)
        let want = 1e300 + 5.0;
        assert!((out.robust[0] - want).abs() <= 1e-12 * want, "alpha = {:e}", out.robust[0]);
        assert_eq!((out.robust[1], out.robust[2]), (0.0, 0.0));
    }
}

#[test]
fn w_max_below_epsilon_is_refused_and_epsilon_is_enforced() {
    let mut cfg = Config::<f64>::paper();
    cfg.w_max = 1e-200;
    assert_eq!(Controller::<f64, K>::new(cfg).err(), Some(ConfigError::OutOfRange { field: "w_max" }));
    cfg.w_max = f64::EPSILON;
    let mut ctrl = Controller::<f64, K>::new(cfg).unwrap();
    let mut inp = Input::<f64>::zeros();
    for scale in [1e-190, 1e-20, 1e-8, 1.0] {
        inp.dq_d = Vector3::new(scale, 0.5 * scale, 0.2 * scale);
        for _ in 0..3 {
            ctrl.step(&inp, 1e-2);
            // The true norm, scaled so that it cannot underflow.
            let m = ctrl.weights().amax();
            let n = if m == 0.0 { 0.0 } else { m * (ctrl.weights() / m).norm() };
            assert!(n <= f64::EPSILON, "scale {scale:e}: ||W||_F = {n:e}");
        }
    }
}

#[test]
fn tiny_s_b_still_gives_a_unit_robust_direction() {
    let mut cfg = Config::<f64>::paper();
    cfg.boundary_layer = 0.0;
    for r in [2.72e-162, 1e-162, 1e-158, 1e-170, 5e-324] {
        let mut ctrl = Controller::<f64, K>::new(cfg).unwrap();
        let mut inp = Input::<f64>::zeros();
        // s = de = dq_d at q = 0, v = 0, e = 0; s_b = s at heading 0.
        inp.dq_d[0] = r;
        let out = ctrl.step(&inp, 1e-3);
        assert!((out.robust.norm() - 5.5).abs() <= 1e-12, "r {r:e}: |alpha| = {}", out.robust.norm());
        assert!(out.robust[0] > 0.0 && out.robust[1] == 0.0 && out.robust[2] == 0.0);
    }
}
