//! Cost of one `Controller::step`, f64 and f32, K = 25, 100 and 400, beside the "exp
//! floor" (25 scalar `exp` calls of std) and the hidden layer alone.
//!
//! The inputs are a ring of 64 samples spread over one period of the paper's reference
//! (eq. 35: `x = sin(2 pi t / 100)`, `y = 2 sin(2 pi t / 100)`, heading 0) with small
//! tracking errors, so the branches and the exponentials see realistic, varying data.
//!
//! Run: `cargo bench -p omr-benches --bench step`.

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use omr_benches::{DT, RING, exp_arguments, ring, warmed as controller};
use omr_core::nalgebra::SVector;
use omr_core::{INPUTS, Real};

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

fn exp_floor(cr: &mut Criterion) {
    let xs64 = exp_arguments::<f64>();
    cr.bench_function("exp_floor/f64/25", |b| {
        b.iter(|| {
            let mut acc = 0.0;
            for &x in &xs64 {
                acc += black_box(x).exp();
            }
            black_box(acc)
        })
    });
    let xs32 = exp_arguments::<f32>();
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
