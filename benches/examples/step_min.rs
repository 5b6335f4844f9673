//! The step-cost targets of issue 2 on a machine that other work is loading: the minimum
//! over many short batches, with every measured thing interleaved batch by batch so that all
//! of them see the same moments of load, and the exp floor measured in the same run.
//!
//! A batch is 256 consecutive calls timed together, after 32 untimed ones; the minimum over batches approaches
//! the uncontended cost (a batch that ran on a quiet core), the median shows the load.
//! Criterion's statistics (`cargo bench -p omr-benches --bench step`) are the better
//! figure on a quiet machine; this one is the robust figure on a busy one.
//!
//! Run: `cargo run --release -p omr-benches --example step_min [-- ROUNDS]` (default 3000).

use std::hint::black_box;
use std::time::Instant;

use omr_benches::{DT, RING, exp_arguments, ring, warmed};
use omr_core::Real;

const BATCH: usize = 256;
const WARM: usize = 32;

/// One thing to time: a closure that runs `n` calls.
struct Probe {
    name: String,
    run: Box<dyn FnMut(usize)>,
    samples: Vec<f64>,
}

fn step_probe<T: Real, const K: usize>(scalar: &str) -> Probe {
    let inputs = ring::<T>();
    let mut ctrl = warmed::<T, K>();
    let dt = T::of(DT);
    let mut i = 0;
    Probe {
        name: format!("step {scalar} K = {K}"),
        run: Box::new(move |n| {
            for _ in 0..n {
                black_box(ctrl.step(black_box(&inputs[i]), black_box(dt)).tau);
                i = (i + 1) % RING;
            }
        }),
        samples: Vec::new(),
    }
}

fn exp_probe<T: Real>(scalar: &str, exp: fn(T) -> T) -> Probe {
    let xs = exp_arguments::<T>();
    Probe {
        name: format!("exp floor {scalar} (25 x exp)"),
        run: Box::new(move |n| {
            for _ in 0..n {
                let mut acc = T::zero();
                for &x in &xs {
                    acc += exp(black_box(x));
                }
                black_box(acc);
            }
        }),
        samples: Vec::new(),
    }
}

fn main() {
    let rounds: usize = std::env::args().nth(1).and_then(|s| s.parse().ok()).unwrap_or(3000);
    let mut probes = vec![
        exp_probe::<f64>("f64", f64::exp),
        exp_probe::<f32>("f32", f32::exp),
        step_probe::<f64, 25>("f64"),
        step_probe::<f64, 100>("f64"),
        step_probe::<f64, 400>("f64"),
        step_probe::<f32, 25>("f32"),
        step_probe::<f32, 100>("f32"),
        step_probe::<f32, 400>("f32"),
    ];
    for _ in 0..rounds {
        for p in &mut probes {
            // Untimed calls first: the probe before this one has evicted its data from L1
            // (K = 400 f64 alone is 38 KB of centers) and retrained the branch predictors.
            (p.run)(WARM);
            let t0 = Instant::now();
            (p.run)(BATCH);
            p.samples.push(t0.elapsed().as_nanos() as f64 / BATCH as f64);
        }
    }
    println!("{rounds} rounds of {BATCH}-call batches, interleaved; ns per call");
    println!("{:<26} {:>9} {:>9} {:>9}", "", "minimum", "p10", "median");
    let mut mins = Vec::new();
    for p in &mut probes {
        p.samples.sort_by(f64::total_cmp);
        let q = |f: f64| p.samples[((p.samples.len() - 1) as f64 * f) as usize];
        println!("{:<26} {:>9.1} {:>9.1} {:>9.1}", p.name, q(0.0), q(0.1), q(0.5));
        mins.push(q(0.0));
    }
    // Issue 2's targets, on the minima.
    println!("step f64 K = 25 / exp floor f64 = {:.2} (target <= 1.5)", mins[2] / mins[0]);
    println!("step f32 K = 25 = {:.1} ns (target <= 110)", mins[5]);
    println!("step f64 K = 400 = {:.0} ns (target <= 2500)", mins[4]);
}
