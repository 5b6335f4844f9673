//! Cost of one simulator step: rapier2d-f64's bare step (one dynamic body, a collider, a
//! force every step: what any planar rigid-body simulation pays), beside one `Plant` step
//! with the wheel-ground model (friction on and ideal wheels, torques and wrench demand),
//! and the plant with 4 solver substeps.
//!
//! Run: `cargo bench -p omr-benches --bench sim_step`.

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use omr_benches::{bare_step, bare_world};
use omr_core::nalgebra::Vector3;
use omr_sim::{Plant, PlantOptions, Robot};

fn bare_rapier(c: &mut Criterion) {
    let (mut w, h) = bare_world();
    let mut k = 0u32;
    c.bench_function("sim/rapier_bare_step", |b| {
        b.iter(|| {
            k = k.wrapping_add(1);
            black_box(bare_step(&mut w, h, k))
        })
    });
}

/// Torques that keep the robot moving slowly back and forth (never far, never saturated).
fn torques(k: u32) -> [f64; 4] {
    let s = ((k % 2000) as f64 * std::f64::consts::PI / 1000.0).sin();
    [1.0 * s, 0.8 * s, 0.9 * s, 1.1 * s]
}

fn plant_steps(c: &mut Criterion) {
    for (name, friction, substeps) in [
        ("sim/plant_step_friction", true, 1),
        ("sim/plant_step_ideal", false, 1),
        ("sim/plant_step_friction_4sub", true, 4),
    ] {
        let opts = PlantOptions { friction, substeps, ..PlantOptions::default() };
        let mut p = Plant::new(Robot::walker(), opts).unwrap();
        let mut k = 0u32;
        c.bench_function(name, |b| {
            b.iter(|| {
                k = k.wrapping_add(1);
                p.step_torques(black_box(&torques(k))).unwrap();
                black_box(p.state().q)
            })
        });
    }
    let mut p = Plant::new(Robot::walker(), PlantOptions::default()).unwrap();
    let mut k = 0u32;
    c.bench_function("sim/plant_step_wrench", |b| {
        b.iter(|| {
            k = k.wrapping_add(1);
            let s = ((k % 2000) as f64 * std::f64::consts::PI / 1000.0).sin();
            p.step_wrench(black_box(&Vector3::new(40.0 * s, 20.0 * s, 5.0 * s))).unwrap();
            black_box(p.measure().q)
        })
    });
}

criterion_group!(benches, bare_rapier, plant_steps);
criterion_main!(benches);
