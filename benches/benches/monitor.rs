//! Cost of one period of the wheel monitor (omr-core's `WheelMonitor`), f64 and f32, four
//! mecanum wheels: `probe` (the null-space probe added to the allocation's torques) and
//! `update` (the momentum observer and the test); a firmware calls each once per control
//! period.
//!
//! The inputs are a ring of 64 frames of a body along the paper's eq. 35 path (encoders
//! rolling with it) with the torques its allocation would command for a varying wrench,
//! so the probe's search and the test see varying data. `probe` is timed on a monitor that
//! has seen nothing wrong (its working path, checked before timing); `update` after one
//! baseline time of frames, so that every call runs the whole test.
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
    let fresh = WheelMonitor::new(MonitorConfig::new(t(90.0), t(7.0)), &layout).unwrap();
    let ring = frames(&layout);
    // The probe's working path: a monitor that has seen nothing wrong adds it to every frame.
    for (_, _, tq) in &ring {
        assert_ne!(fresh.probe(&layout, tq), *tq, "the probe must be on for this bench");
    }
    let mut i = 0;
    cr.bench_function(&format!("monitor/{name}/probe"), |b| {
        b.iter(|| {
            let out = fresh.probe(black_box(&layout), black_box(&ring[i].2));
            i = (i + 1) % RING;
            black_box(out)
        })
    });
    // `update` past its settling, so that every call runs the whole test.
    let mut m = fresh;
    for k in 0..1000 {
        let (v, w, tq) = &ring[k % RING];
        m.update(v, w, tq, t(DT));
    }
    cr.bench_function(&format!("monitor/{name}/update"), |b| {
        b.iter(|| {
            let (v, w, tq) = &ring[i];
            let out = m.update(black_box(v), black_box(w), black_box(tq), black_box(t(DT)));
            i = (i + 1) % RING;
            black_box(out.newly_failed)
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
