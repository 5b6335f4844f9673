//! The closed loop: one physics step of `paper-fig4` with the controller in the loop (rbf,
//! K = 25, improved config; plus pd and ct for comparison), beside the plant step alone and
//! rapier2d-f64's bare step; and the whole `paper-fig4` run (100 s at 1 kHz).
//!
//! Run: `cargo bench -p omr-benches --bench closed_loop`.

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use omr_benches::{bare_step, bare_world};
use omr_sim::controllers::{Context, build};
use omr_sim::{Plant, RunOptions, Scenario, Simulation, run};

fn bare_rapier(c: &mut Criterion) {
    let (mut w, h) = bare_world();
    let mut k = 0u32;
    c.bench_function("closed_loop/rapier_bare_step", |b| {
        b.iter(|| {
            k = k.wrapping_add(1);
            black_box(bare_step(&mut w, h, k))
        })
    });
}

/// The plant of `paper-fig4` driven by a fixed wrench pattern (no controller).
fn plant_step(c: &mut Criterion) {
    let sc = Scenario::builtin("paper-fig4").unwrap();
    let mut p = Plant::new(sc.robot(), sc.plant_options(1)).unwrap();
    let mut k = 0u32;
    c.bench_function("closed_loop/plant_step_fig4", |b| {
        b.iter(|| {
            k = k.wrapping_add(1);
            let s = ((k % 2000) as f64 * std::f64::consts::PI / 1000.0).sin();
            p.step_wrench(black_box(&omr_core::nalgebra::Vector3::new(20.0 * s, 20.0 * s, 2.0 * s))).unwrap();
            black_box(p.state().q)
        })
    });
}

/// One runner step with the controller in the loop: measurement, reference, controller,
/// allocation, wheel model, rapier step, metrics.
fn closed_loop_step(c: &mut Criterion) {
    let sc = Scenario::builtin("paper-fig4").unwrap();
    let robot = sc.robot();
    let opts = RunOptions { sample_rate: 0.0, ..RunOptions::default() };
    for name in ["rbf", "rbf-paper", "pd", "ct"] {
        let ctx = Context { robot: &robot, friction: sc.friction, settings: &sc.controller, dt: sc.dt };
        let mut ctrl = build(name, &ctx).unwrap();
        let mut sim = Simulation::new(&sc, ctrl.as_mut(), &opts).unwrap();
        c.bench_function(&format!("closed_loop/step_{name}"), |b| {
            b.iter(|| {
                if sim.done() {
                    sim.restart().unwrap();
                }
                sim.step().unwrap();
                black_box(sim.plant().state().q)
            })
        });
    }
}

/// The whole `paper-fig4` run (100 s at 1 kHz), rbf, prior cached, series at 100 Hz.
fn whole_run(c: &mut Criterion) {
    let sc = Scenario::builtin("paper-fig4").unwrap();
    let mut g = c.benchmark_group("closed_loop");
    g.sample_size(10);
    g.bench_function("paper_fig4_rbf_100s", |b| {
        b.iter(|| black_box(run(&sc, "rbf", &RunOptions::default()).unwrap().metrics.position_rms_after))
    });
    g.finish();
}

criterion_group!(benches, bare_rapier, plant_step, closed_loop_step, whole_run);
criterion_main!(benches);
