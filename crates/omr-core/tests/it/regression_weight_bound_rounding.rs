//! Regression (fixed): with dormancy on, `||W||_F` can end a step one ulp above `w_max`: step 13 compares the *computed* norm, `sqrt(n2_awake + n2_asleep)`, which rounds down to exactly `w_max` while the exact norm is above it, so the projection does not run.
//!
//! Found by the proptest version of the `step_sequence` fuzz target (tests/fuzz_props.rs,
//! 40 000 cases): `Config::improved()` (dormancy on) with `w_max = 1e9`, a large body
//! rate that drives the weights to the bound, then ordinary inputs; after 27 steps the
//! exact norm (computed in f64 with compensated, rescaled summation, as in
//! tests/properties.rs) is 1.0000000000000001e9. A fix: trigger the projection a few ulps
//! below `w_max` (the scaling already aims `8 eps` below it), or compare a
//! recomputed `frobenius2` when the computed norm is within a few ulps of the bound.

use crate::common;

use omr_core::nalgebra::Vector3;
use omr_core::{Config, Controller, Input};

#[test]
fn weight_norm_never_exceeds_w_max_by_rounding() {
    let cfg = Config::<f64> { w_max: 1e9, ..Config::improved() };
    let mut c = Controller::<f64, 25>::new(cfg).unwrap();
    let a = [
        0.0,
        0.0,
        0.0,
        0.0,
        0.0,
        -1e7,
        -2.988631384019234,
        -2.5114973665409224,
        -0.8114386218091968,
        2.50202311103506,
        1.4168952443264604,
        -2.7954139497966914,
        0.0,
        0.0,
        0.0,
    ];
    let b = [
        0.0,
        -0.3278137346605906,
        0.5466784987947749,
        1.9423163056810344,
        2.6271296594646083,
        -2.5981740736800822,
        -0.24874306312716166,
        -0.3296607011508146,
        2.664034413921168,
        2.8581003468400485,
        -1.8640085777681943,
        1.621505653734329,
        0.0,
        0.0,
        0.0,
    ];
    let input = |x: &[f64; 15]| {
        let v = |k: usize| Vector3::new(x[k], x[k + 1], x[k + 2]);
        Input { q: v(0), v: v(3), q_d: v(6), dq_d: v(9), ddq_d: v(12) }
    };
    let mut step = 0;
    for (x, dt, n) in [(a, 0.011910765636622246, 13), (b, 0.014000550193890172, 15)] {
        for _ in 0..n {
            let o = c.step(&input(&x), dt);
            let exact = common::frobenius(c.weights());
            assert!(exact <= cfg.w_max, "step {step}: ||W||_F = {exact:e} > w_max (computed {:e})", o.w_norm);
            step += 1;
        }
    }
}
