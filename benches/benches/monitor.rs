//! Cost of one period of the wheel monitor (omr-core's `WheelMonitor`), f64 and f32, four
//! mecanum wheels: `probe` (the null-space probe added to the allocation's torques) and
//! `update` (the momentum observer and the test), each alone and the two as a firmware
//! calls them once per control period.
//!
//! The inputs are a ring of 64 periods of a body on the paper's eq. 35 path at 1 kHz
//! (encoders rolling with it) with the torques its allocation would command, so the
//! observer, the test and the probe's search see varying, realistic data; the monitor is
//! warmed for one baseline time first, so every call judges.
//!
//! Run: `cargo bench -p omr-benches --bench monitor`.

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use omr_benches::{DT, RING};
use omr_core::nalgebra::{SVector, Vector3};
use omr_core::{MonitorConfig, Real, WheelLayout, WheelMonitor};

type Frame<T> = (Vector3<T>, SVector<T, 4>, SVector<T, 4>);

fn frames<T: Real>(layout: &WheelLayout<T, 4>) -> Vec<Frame<T>> {
    (0..RING)
        .map(|i| {
            let t = i as f64 * 100.0 / RING as f64;
            let w = 2.0 * core::f64::consts::PI / 100.0;
            let v = Vector3::new(w * (w * t).cos(), 2.0 * w * (w * t).cos(), 0.0).map(T::of);
            let tau = Vector3::new(12.0 * (w * t).sin(), -8.0, 1.5).map(T::of);
            (v, layout.wheel_speeds(&v), layout.allocate(&tau).torques)
        })
        .collect()
}

fn bench_monitor<T: Real>(cr: &mut Criterion, name: &str) {
    let t = T::of;
    let layout = WheelLayout::<T, 4>::mecanum(t(0.25), t(0.22), t(0.0762), t(7.0)).unwrap();
    let mut mon = WheelMonitor::new(MonitorConfig::new(t(90.0), t(7.0)), &layout).unwrap();
    let ring = frames(&layout);
    for k in 0..1000 {
        let (v, w, tq) = &ring[k % RING];
        let sent = mon.probe(&layout, tq);
        mon.update(v, w, &sent, t(DT));
    }
    let mut i = 0;
    cr.bench_function(&format!("monitor/{name}/probe"), |b| {
        b.iter(|| {
            let out = mon.probe(black_box(&layout), black_box(&ring[i].2));
            i = (i + 1) % RING;
            black_box(out)
        })
    });
    let mut m = mon;
    cr.bench_function(&format!("monitor/{name}/update"), |b| {
        b.iter(|| {
            let (v, w, tq) = &ring[i];
            let out = m.update(black_box(v), black_box(w), black_box(tq), black_box(t(DT)));
            i = (i + 1) % RING;
            black_box(out.newly_failed)
        })
    });
    let mut m = mon;
    cr.bench_function(&format!("monitor/{name}/period"), |b| {
        b.iter(|| {
            let (v, w, tq) = &ring[i];
            let sent = m.probe(black_box(&layout), black_box(tq));
            let out = m.update(black_box(v), black_box(w), &sent, black_box(t(DT)));
            i = (i + 1) % RING;
            black_box((sent, out.newly_failed))
        })
    });
}

fn benches(cr: &mut Criterion) {
    bench_monitor::<f64>(cr, "f64");
    bench_monitor::<f32>(cr, "f32");
}

criterion_group! {
    name = monitor;
    config = Criterion::default().sample_size(200).measurement_time(std::time::Duration::from_secs(3));
    targets = benches
}
criterion_main!(monitor);
