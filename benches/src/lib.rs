//! Shared inputs of the benchmarks in `benches/` and `examples/`.

use std::f64::consts::PI;

use omr_core::nalgebra::Vector3;
use omr_core::{Config, Controller, Input, Real};

/// Inputs in the ring of [`ring`].
pub const RING: usize = 64;
/// Control period of the step benchmarks, s.
pub const DT: f64 = 1e-3;

/// 64 inputs spread over one period of the paper's reference (eq. 35: `x = sin(2 pi t /
/// 100)`, `y = 2 sin(2 pi t / 100)`, heading 0) with deterministic, irregular tracking errors
/// of a few cm, mm/s and mrad, so branches and exponentials see varying, realistic data.
pub fn ring<T: Real>() -> Vec<Input<T>> {
    let w = 2.0 * PI / 100.0;
    (0..RING)
        .map(|i| {
            let t = i as f64 * 100.0 / RING as f64;
            let (s, c) = (w * t).sin_cos();
            let q_d = [s, 2.0 * s, 0.0];
            let dq_d = [w * c, 2.0 * w * c, 0.0];
            let ddq_d = [-w * w * s, -2.0 * w * w * s, 0.0];
            let a = (i as f64 * 0.7).sin();
            let b = (i as f64 * 1.3).cos();
            let q = [q_d[0] - 0.02 * a, q_d[1] + 0.03 * b, 0.01 * (a - b)];
            let (sp, cp) = q[2].sin_cos();
            // Measured world velocity near the reference, expressed in the body frame.
            let vw = [dq_d[0] + 0.01 * b, dq_d[1] - 0.015 * a];
            let v = [cp * vw[0] + sp * vw[1], cp * vw[1] - sp * vw[0], 0.005 * a * b];
            let v3 = |x: [f64; 3]| Vector3::new(T::of(x[0]), T::of(x[1]), T::of(x[2]));
            Input { q: v3(q), v: v3(v), q_d: v3(q_d), dq_d: v3(dq_d), ddq_d: v3(ddq_d) }
        })
        .collect()
}

/// `Config::paper()` (seed 7) with the weights warmed up over 1000 steps of [`ring`], so
/// the update works on non-trivial values.
pub fn warmed<T: Real, const K: usize>() -> Controller<T, K> {
    let mut cfg = Config::<T>::paper();
    cfg.seed = 7;
    let mut c = Controller::<T, K>::new(cfg).expect("valid config");
    let inputs = ring::<T>();
    for k in 0..1000 {
        c.step(&inputs[k % RING], T::of(DT));
    }
    c
}

/// The magnitudes the hidden layer sees, `-||x - c||^2 / 2` over a few units: the
/// arguments of the "exp floor" (25 scalar `exp` calls of std).
pub fn exp_arguments<T: Real>() -> [T; 25] {
    core::array::from_fn(|i| T::of(-0.1 - 0.37 * i as f64))
}
