//! Every fault scenario (`payload-drop`, `ice-patch`, `wheel-fault`) completes with every
//! controller, with finite outputs throughout: series, metrics, terms. The faults really
//! happen: the payload leaves, the wheels slip on the ice, the controllers refuse the NaN
//! sensor frames, the failed wheel delivers nothing.

use crate::common;

use common::finite_run;
use omr_sim::{CONTROLLERS, Run, RunOptions, Scenario, Simulation, run};

fn run_all(name: &str) -> Vec<Run> {
    let sc = Scenario::builtin(name).unwrap();
    CONTROLLERS
        .iter()
        .map(|c| {
            let r = run(&sc, c, &RunOptions::default()).unwrap();
            finite_run(&r);
            assert_eq!(r.metrics.steps, (sc.duration * 1000.0).round() as u64);
            r
        })
        .collect()
}

#[test]
fn payload_drop() {
    for r in run_all("payload-drop") {
        // Tracking survives losing a quarter of the mass.
        assert!(r.metrics.position_max_after < 0.3, "{}: {:?}", r.controller, r.metrics);
    }
    // The payload is really gone after 40 s.
    let sc = Scenario::builtin("payload-drop").unwrap();
    let mut c = omr_sim::controllers::build(
        "pd",
        &omr_sim::controllers::Context { robot: &sc.robot(), friction: true, settings: &sc.controller, dt: sc.dt },
    )
    .unwrap();
    let mut sim = Simulation::new(&sc, c.as_mut(), &RunOptions::default()).unwrap();
    for _ in 0..39_990 {
        sim.step().unwrap();
    }
    assert!(sim.plant().state().payload.is_some());
    for _ in 0..20 {
        sim.step().unwrap();
    }
    assert!(sim.plant().state().payload.is_none());
}

#[test]
fn ice_patch() {
    for r in run_all("ice-patch") {
        assert!(r.metrics.slip_fraction > 0.05, "{}: slip {}", r.controller, r.metrics.slip_fraction);
    }
}

#[test]
fn wheel_fault() {
    for r in run_all("wheel-fault") {
        // 20 NaN frames at 1 kHz: 20 refused control steps, zero wrench, nothing else.
        assert_eq!(r.metrics.rejected_steps, 20, "{}", r.controller);
        assert!(r.metrics.position_max_after > 0.05, "{}: the locked wheel must show", r.controller);
    }
}
