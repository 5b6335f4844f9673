//! Regression (fixed): with `dt_max` near the largest finite value, the operation clock `elapsed` overflows to +inf and then turns NaN, so `Controller::elapsed()` is not finite and a saved state no longer loads (`PersistError::NotFinite { what: "elapsed" }`).
//!
//! Found by the `step_sequence` fuzz target (fuzz/). `elapsed` is a Kahan sum: once
//! `elapsed + y` overflows, the compensation `(t - elapsed) - y` is +inf, the next `y =
//! dt - inf` is -inf and `inf + -inf` is NaN. Any finite, positive `dt_max` is a valid
//! config, so this is reachable. A fix: saturate the clock (`elapsed = min(t, MAX)`,
//! compensation 0 once saturated); then both tests pass and `#[ignore]` can go.

use omr_core::nalgebra::Vector3;
use omr_core::{Config, Controller, Input, PdAssist, Real};

fn clock_stays_finite<T: Real>() {
    let cfg = Config::<T> {
        dt_max: T::MAX,
        pd: Some(PdAssist { fade: T::of(1.0), ..PdAssist::default() }),
        ..Config::paper()
    };
    let mut c = Controller::<T, 25>::new(cfg).unwrap();
    let mut input = Input::<T>::zeros();
    input.q_d = Vector3::new(T::of(0.1), T::of(0.0), T::of(0.0));
    for i in 0..4 {
        let o = c.step(&input, T::MAX);
        assert!(o.tau.iter().all(|x| x.is_finite()));
        assert!(c.elapsed().is_finite(), "step {i}: elapsed = {:?}", c.elapsed());
    }
    let mut buf = vec![0u8; Controller::<T, 25>::STATE_BYTES];
    c.save(&mut buf).unwrap();
    let mut d = Controller::<T, 25>::new(cfg).unwrap();
    assert_eq!(d.load(&buf), Ok(()), "a state the controller reached must load back");
}

#[test]
fn clock_stays_finite_f64() {
    clock_stays_finite::<f64>();
}

#[test]
fn clock_stays_finite_f32() {
    clock_stays_finite::<f32>();
}
