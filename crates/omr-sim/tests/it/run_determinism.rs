//! Whole runs are deterministic: the same seed gives a bit-identical run (series and
//! metrics), from a fresh controller, after `Simulation::restart`, and with the prior taken
//! from the cache; different seeds give different disturbances and trajectories.

use omr_sim::controllers::{Context, build};
use omr_sim::{Run, RunOptions, Scenario, Simulation, run};

/// Every number of a run as bits.
fn bits(r: &Run) -> Vec<u64> {
    let s = &r.series;
    let mut v: Vec<f64> = s.t.iter().chain(&s.w_norm).chain(&s.s_norm).copied().collect();
    for x in s.q.iter().chain(&s.q_d).chain(&s.tau).chain(&s.disturbance) {
        v.extend(x);
    }
    for t in &s.terms {
        for x in [t.network, t.feedback, t.robust, t.pd, t.model, t.s] {
            v.extend(x);
        }
    }
    let m = &r.metrics;
    v.extend([m.position_rms, m.position_rms_after, m.heading_rms, m.wrench_rms, m.wheel_energy, m.w_max]);
    v.iter().map(|x| x.to_bits()).collect()
}

fn opts(seed: u64) -> RunOptions {
    RunOptions { seed: Some(seed), sample_rate: 1000.0, duration: Some(15.0) }
}

#[test]
fn same_seed_is_bit_identical() {
    // The figure-eight with sensor noise on top of the random disturbance.
    let mut sc = Scenario::builtin("figure-eight").unwrap();
    sc.sensors.pose_noise = [1e-4, 1e-4, 1e-4];
    sc.sensors.velocity_noise = [1e-3, 1e-3, 1e-3];
    for c in ["rbf", "rbf-paper", "pd", "ct"] {
        let a = run(&sc, c, &opts(7)).unwrap();
        let b = run(&sc, c, &opts(7)).unwrap();
        assert_eq!(a, b, "{c}");
        assert_eq!(bits(&a), bits(&b), "{c}");
        // One controller and one simulation, restarted.
        let robot = sc.robot();
        let ctx = Context { robot: &robot, friction: sc.friction, settings: &sc.controller, dt: sc.dt };
        let mut ctrl = build(c, &ctx).unwrap();
        let mut sim = Simulation::new(&sc, ctrl.as_mut(), &opts(7)).unwrap();
        for _ in 0..5000 {
            sim.step().unwrap();
        }
        sim.restart().unwrap();
        while !sim.done() {
            sim.step().unwrap();
        }
        assert_eq!(bits(&sim.finish().unwrap()), bits(&a), "{c} after restart");
    }
}

#[test]
fn different_seeds_give_different_disturbances() {
    let sc = Scenario::builtin("paper-fig4").unwrap();
    let a = run(&sc, "rbf", &opts(1)).unwrap();
    let b = run(&sc, "rbf", &opts(2)).unwrap();
    let same = a.series.disturbance.iter().zip(&b.series.disturbance).skip(1).filter(|(x, y)| x == y).count();
    assert_eq!(same, 0, "{same} equal disturbance samples");
    assert_ne!(a.series.q.last(), b.series.q.last());
    assert_ne!(a.metrics.position_rms, b.metrics.position_rms);
    // The scenario's own seed is the default.
    assert_eq!(run(&sc, "rbf", &RunOptions { seed: None, ..opts(0) }).unwrap(), run(&sc, "rbf", &opts(1)).unwrap());
}
