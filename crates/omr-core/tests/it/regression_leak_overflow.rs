//! Regression (fixed): a huge `zeta` with a tiny `dt_max` turns the weights NaN: the leak factor is checked as `(dt gamma zeta) ||s||` (finite) but applied as `dt gamma (zeta ||s||)`, whose inner product overflows to inf, so `1 - inf` times a zero weight is NaN.
//!
//! Found by the proptest version of the `step_sequence` fuzz target (tests/fuzz_props.rs,
//! 20 000 cases). Both configs are valid (every field finite and non-negative). A fix:
//! compute `c = (dtg * zeta) * ||s||` in the order the growth check uses; then both tests
//! pass and `#[ignore]` can go.

use omr_core::{Config, Controller, Input, Real};

fn weights_stay_finite<T: Real>(zeta: f64, dt_max: f64, s: f64) {
    let cfg = Config::<T> { zeta: T::of(zeta), dt_max: T::of(dt_max), ..Config::paper() };
    let mut c = Controller::<T, 25>::new(cfg).unwrap();
    let mut input = Input::<T>::zeros();
    // s = lambda e = 0.5 e.
    input.q_d[0] = T::of(2.0 * s);
    for i in 0..3 {
        let o = c.step(&input, T::of(1e-4));
        assert!(o.tau.iter().all(|x| x.is_finite()), "step {i}: tau {:?}", o.tau);
        assert!(o.w_norm.is_finite(), "step {i}: w_norm {:?}, faults {:?}", o.w_norm, o.faults);
        assert!(c.weights().iter().all(|w| w.is_finite()), "step {i}: weights not finite");
    }
}

#[test]
fn leak_factor_does_not_overflow_f64() {
    // The minimal case proptest found: zeta ||s|| = 5e308 overflows, dt gamma zeta ||s|| = 4.5e2.
    weights_stay_finite::<f64>(1e300, 4.511572872196397e-309, 5e8);
}

#[test]
fn leak_factor_does_not_overflow_f32() {
    weights_stay_finite::<f32>(1e38, 1e-30, 10.0);
}
