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
    // Tracking survives losing the 30 kg load (a quarter of the total mass): over the last lap
    // (60-80 s, the drop 20 s behind) the position error is no worse than over the lap
    // before the drop (20-40 s), for every controller that does not hold a model of the
    // load (the adaptive ones and PD). A plant left broken by the drop
    // (mass or inertia mis-set, the load still attached to a body that is gone) shows there;
    // a single bound over the whole run would not see it for the controllers whose error
    // is already large.
    // RMS position error of `r` over `[from, to)`, from its positions.
    fn lap(r: &Run, from: f64, to: f64) -> f64 {
        let e: Vec<f64> = (r.series.t.iter().zip(&r.series.q).zip(&r.series.q_d))
            .filter(|((t, _), _)| **t >= from && **t < to)
            .map(|((_, q), qd)| (qd[0] - q[0]).hypot(qd[1] - q[1]))
            .collect();
        assert!(e.len() > 100, "{}: too few samples in [{from}, {to})", r.controller);
        (e.iter().map(|x| x * x).sum::<f64>() / e.len() as f64).sqrt()
    }
    let runs = run_all("payload-drop");
    for r in &runs {
        let (before, after) = (lap(r, 20.0, 40.0), lap(r, 60.0, 80.0));
        eprintln!("{}: position RMS 20-40 s {:.2} mm, 60-80 s {:.2} mm", r.controller, before * 1e3, after * 1e3);
        if r.controller == "ct" {
            // Computed torque keeps the model it was built with, load included: after the
            // drop its feedforward is a third too heavy and its error grows. This is the
            // evidence that the plant really changed at 40 s.
            assert!(after > 5.0 * before, "ct: the drop did not change the plant: {before} m -> {after} m");
        } else if r.controller == "rbf" {
            // rbf holds one part of the model, the nominal Coulomb rolling resistance, load
            // included: after the drop it is a quarter too large, a sign-switching residual
            // the network relearns after each reversal, as it relearnt the whole resistance
            // before it had the term (measured 0.30 -> 0.99 mm). Asserted: no worse than
            // rbf without the term was before the drop.
            let mut sc = Scenario::builtin("payload-drop").unwrap();
            sc.controller.coulomb_model = Some(false);
            sc.controller.boundary_layer = Some(0.05);
            let old_before = lap(&run(&sc, "rbf", &RunOptions::default()).unwrap(), 20.0, 40.0);
            assert!(
                after <= old_before,
                "rbf after the drop {after} m, without the Coulomb term before it {old_before} m"
            );
        } else {
            assert!(after <= 1.25 * before, "{}: the drop left tracking worse: {before} m -> {after} m", r.controller);
        }
    }
    // The improved controller meets its 2 cm through the drop (README: 1.4 mm steady on
    // paper-fig4); the paper's and the baselines' errors are in docs/results.md.
    let rbf = runs.iter().find(|r| r.controller == "rbf").unwrap();
    assert!(rbf.metrics.position_max_after < 0.02, "rbf: {:?}", rbf.metrics);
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
