//! Regression: in f32 the operation clock `elapsed()` was a plain running sum and drifted (1 % slow after 2^20 steps of 1 ms, stalled at 2^15 s); it is now a compensated sum.

use omr_core::{Config, Controller, Input};

#[test]
fn f32_elapsed_keeps_time_over_long_runs() {
    let mut c = Controller::<f32, 1>::new(Config::paper()).unwrap();
    let inp = Input::<f32>::zeros();
    let dt = 1e-3f32;
    let n = 1u32 << 20;
    for _ in 0..n {
        c.step(&inp, dt);
    }
    // The exact sum of n copies of the f32 value of 1 ms, in f64.
    let exact = f64::from(n) * f64::from(dt);
    let got = f64::from(c.elapsed());
    // One f32 ulp at ~1048 s is 1.2e-4 s.
    assert!((got - exact).abs() <= 2.5e-4, "elapsed {got} after {n} steps of {dt} s = {exact} s");
}
