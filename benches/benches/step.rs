//! Cost of one `Controller::step`, f64 and f32, K = 25, 100 and 400, beside the "exp
//! floor" (25 scalar `exp` calls of std) and the hidden layer alone.
//!
//! The inputs are a ring of 64 samples spread over one period of the paper's reference
//! (eq. 35: `x = sin(2 pi t / 100)`, `y = 2 sin(2 pi t / 100)`, heading 0) with small
//! tracking errors, so the branches and the exponentials see realistic, varying data.
//!
//! Run: `cargo bench -p omr-benches --bench step`.

use std::f64::consts::PI;
use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use omr_core::nalgebra::{SVector, Vector3};
use omr_core::{Config, Controller, INPUTS, Input, Real};

const RING: usize = 64;
const DT: f64 = 1e-3;

/// 64 inputs along the paper's reference, with tracking errors of a few cm / mrad.
fn ring<T: Real>() -> Vec<Input<T>> {
    let w = 2.0 * PI / 100.0;
    (0..RING)
        .map(|i| {
            let t = i as f64 * 100.0 / RING as f64;
            let (s, c) = (w * t).sin_cos();
            let q_d = [s, 2.0 * s, 0.0];
            let dq_d = [w * c, 2.0 * w * c, 0.0];
            let ddq_d = [-w * w * s, -2.0 * w * w * s, 0.0];
            // Deterministic, irregular small errors.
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

/// The paper's configuration (25 neurons' gains, widths 1, centres in [-1, 1]^12), with the
/// weights warmed up over 1000 steps so the update works on non-trivial values.
fn controller<T: Real, const K: usize>() -> Controller<T, K> {
    let mut cfg = Config::<T>::paper();
    cfg.seed = 7;
    let mut c = Controller::<T, K>::new(cfg).expect("valid config");
    let inputs = ring::<T>();
    for k in 0..1000 {
        c.step(&inputs[k % RING], T::of(DT));
    }
    c
}

fn bench_step<T: Real, const K: usize>(cr: &mut Criterion, name: &str) {
    let inputs = ring::<T>();
    let mut ctrl = controller::<T, K>();
    let dt = T::of(DT);
    let mut i = 0;
    cr.bench_function(&format!("step/{name}/K={K}"), |b| {
        b.iter(|| {
            let out = ctrl.step(black_box(&inputs[i]), black_box(dt));
            i = (i + 1) % RING;
            black_box(out.tau)
        })
    });
}

fn bench_hidden<T: Real, const K: usize>(cr: &mut Criterion, name: &str) {
    let ctrl = controller::<T, K>();
    let xs: Vec<[T; INPUTS]> =
        (0..RING).map(|i| core::array::from_fn(|j| T::of(((i * 31 + j * 17) % 97) as f64 / 48.5 - 1.0))).collect();
    let mut phi = SVector::<T, K>::zeros();
    let mut i = 0;
    cr.bench_function(&format!("hidden/{name}/K={K}"), |b| {
        b.iter(|| {
            ctrl.network().hidden_layer(black_box(&xs[i]), &mut phi);
            i = (i + 1) % RING;
            black_box(&phi);
        })
    });
}

fn values<T: Real>() -> [T; 25] {
    // The magnitudes the hidden layer sees: -||x - c||^2 / 2 over a few units.
    core::array::from_fn(|i| T::of(-0.1 - 0.37 * i as f64))
}

fn exp_floor(cr: &mut Criterion) {
    let xs64 = values::<f64>();
    cr.bench_function("exp_floor/f64/25", |b| {
        b.iter(|| {
            let mut acc = 0.0;
            for &x in &xs64 {
                acc += black_box(x).exp();
            }
            black_box(acc)
        })
    });
    let xs32 = values::<f32>();
    cr.bench_function("exp_floor/f32/25", |b| {
        b.iter(|| {
            let mut acc = 0.0f32;
            for &x in &xs32 {
                acc += black_box(x).exp();
            }
            black_box(acc)
        })
    });
}

fn benches(cr: &mut Criterion) {
    exp_floor(cr);
    bench_step::<f64, 25>(cr, "f64");
    bench_step::<f64, 100>(cr, "f64");
    bench_step::<f64, 400>(cr, "f64");
    bench_step::<f32, 25>(cr, "f32");
    bench_step::<f32, 100>(cr, "f32");
    bench_step::<f32, 400>(cr, "f32");
    bench_hidden::<f64, 25>(cr, "f64");
    bench_hidden::<f64, 100>(cr, "f64");
    bench_hidden::<f64, 400>(cr, "f64");
    bench_hidden::<f32, 25>(cr, "f32");
    bench_hidden::<f32, 100>(cr, "f32");
    bench_hidden::<f32, 400>(cr, "f32");
}

criterion_group! {
    name = step;
    config = Criterion::default().sample_size(200).measurement_time(std::time::Duration::from_secs(4));
    targets = benches
}
criterion_main!(step);
