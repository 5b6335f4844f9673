//! Step cost with dormant neurons versus every neuron awake, K = 100 and 400, f64 and
//! f32, on inputs recorded from a closed-loop run.
//!
//! The inputs are `benches/data/eq35_k400_inputs.bin`: four windows of 1024 steps
//! (starting at t = 30, 50, 70 and 90 s) of the paper's eq. 35 closed loop on the
//! independent plant of `omr_tests` (1 kHz, the random bounded disturbance,
//! `Config::paper()`, K = 400), evenly spread over the run after its transient so that
//! the replay sees the ends of the segment (few random centers near) and its middle (many).
//! Regenerate with `cargo run --release -p omr-tests --example record_bench_inputs`.
//!
//! Each benchmark replays them in a loop through one controller whose state evolves
//! along the replay (neurons sleep, wake and are placed as the input moves; the jumps
//! between windows, and from the last step back to the first, are returns to regions left
//! seconds earlier). Before timing, two passes settle the state; the number awake over a
//! third pass is printed. "all_awake" is `Config::paper()`, "dormancy" is `Config::paper()`
//! with `Dormancy::default()`, "dormancy_before_tuning" the defaults before the tuning
//! (threshold 0.01, novelty 0.2, width factor 1 in [0.05, 5], 8 wake checks).
//!
//! Run: `cargo bench -p omr-benches --bench dormancy`.

use std::hint::black_box;
use std::time::Duration;

use criterion::{Criterion, criterion_group, criterion_main};
use omr_core::nalgebra::Vector3;
use omr_core::{Config, Controller, Dormancy, Input, Real};

static DATA: &[u8] = include_bytes!("../data/eq35_k400_inputs.bin");

/// The recorded steps: input and `dt`.
fn replay<T: Real>() -> Vec<(Input<T>, T)> {
    assert_eq!(&DATA[..8], b"OMRIN1\0\0", "not an input recording");
    let word = |i: usize| u32::from_le_bytes(DATA[i..i + 4].try_into().unwrap()) as usize;
    let (steps, per) = (word(8), word(12));
    assert_eq!(per, 16);
    assert_eq!(DATA.len(), 16 + 4 * steps * per);
    let value = |s: usize, k: usize| {
        let at = 16 + 4 * (s * per + k);
        T::of(f32::from_le_bytes(DATA[at..at + 4].try_into().unwrap()) as f64)
    };
    (0..steps)
        .map(|s| {
            let v = |k: usize| Vector3::new(value(s, k), value(s, k + 1), value(s, k + 2));
            (Input { q: v(0), v: v(3), q_d: v(6), dq_d: v(9), ddq_d: v(12) }, value(s, 15))
        })
        .collect()
}

#[derive(Clone, Copy, PartialEq)]
enum Variant {
    AllAwake,
    Dormancy,
    BeforeTuning,
}

fn bench_replay<T: Real, const K: usize>(c: &mut Criterion, ty: &str, variant: Variant) {
    let steps = replay::<T>();
    let t = T::of;
    let dormancy = match variant {
        Variant::AllAwake => None,
        Variant::Dormancy => Some(Dormancy::default()),
        Variant::BeforeTuning => Some(Dormancy {
            activation_threshold: t(0.01),
            sleep_after: t(0.5),
            wake_checks: 8,
            novelty_threshold: t(0.2),
            s_floor: t(0.01),
            width_factor: t(1.0),
            min_width: t(0.05),
            max_width: t(5.0),
        }),
    };
    let cfg = Config { dormancy, ..Config::<T>::paper() };
    let mut ctrl = Box::new(Controller::<T, K>::new(cfg).expect("valid config"));
    for (inp, dt) in steps.iter().chain(&steps) {
        ctrl.step(inp, *dt);
    }
    let (mut awake, mut lo, mut hi) = (0usize, K, 0usize);
    for (inp, dt) in &steps {
        let a = ctrl.step(inp, *dt).awake;
        awake += a;
        lo = lo.min(a);
        hi = hi.max(a);
    }
    let label = match variant {
        Variant::AllAwake => "all_awake",
        Variant::Dormancy => "dormancy",
        Variant::BeforeTuning => "dormancy_before_tuning",
    };
    let name = format!("dormancy/{label}/{ty}/K={K}");
    eprintln!("{name}: awake over a pass: mean {:.1}, min {lo}, max {hi}", awake as f64 / steps.len() as f64);
    let mut i = 0;
    c.bench_function(&name, |b| {
        b.iter(|| {
            let (inp, dt) = &steps[i];
            let out = ctrl.step(black_box(inp), black_box(*dt));
            i = if i + 1 == steps.len() { 0 } else { i + 1 };
            black_box(out.tau)
        })
    });
}

fn benches(c: &mut Criterion) {
    use Variant::*;
    bench_replay::<f64, 100>(c, "f64", AllAwake);
    bench_replay::<f64, 100>(c, "f64", Dormancy);
    bench_replay::<f64, 400>(c, "f64", AllAwake);
    bench_replay::<f64, 400>(c, "f64", Dormancy);
    bench_replay::<f64, 400>(c, "f64", BeforeTuning);
    bench_replay::<f32, 100>(c, "f32", AllAwake);
    bench_replay::<f32, 100>(c, "f32", Dormancy);
    bench_replay::<f32, 400>(c, "f32", AllAwake);
    bench_replay::<f32, 400>(c, "f32", Dormancy);
}

criterion_group! {
    name = dormancy;
    config = Criterion::default().warm_up_time(Duration::from_secs(2)).measurement_time(Duration::from_secs(6));
    targets = benches
}
criterion_main!(dormancy);
