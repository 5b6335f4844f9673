//! The controller trait and the four controllers: names, terms that add up to the wrench,
//! refusal of a non-finite measurement, the oracle on an exactly known plant, the quality of
//! the offline fit, and a controller from outside the crate through `run_with`.

use omr_core::nalgebra::Vector3;
use omr_sim::controllers::{CONTROLLERS, Command, Context, Controller, Terms, build, rbf::Rbf};
use omr_sim::{Measurement, ReferenceSample, RunOptions, Scenario, run, run_with};

fn scenario() -> Scenario {
    Scenario::builtin("figure-eight").unwrap()
}

fn measurement(q: [f64; 3], v: [f64; 3]) -> Measurement {
    let mut sc = scenario();
    sc.disturbances.clear();
    let p = omr_sim::Plant::new(sc.robot(), sc.plant_options(0)).unwrap();
    Measurement { q: Vector3::from(q), v: Vector3::from(v), ..*p.measure() }
}

#[test]
fn names_terms_and_refusals() {
    let sc = scenario();
    let robot = sc.robot();
    let ctx = Context { robot: &robot, friction: true, settings: &sc.controller, dt: 1e-3 };
    let r = sc.reference.at(3.0);
    let m = measurement([0.1, -0.05, 0.2], [0.1, 0.0, 0.05]);
    for name in CONTROLLERS {
        let mut c = build(name, &ctx).unwrap();
        assert_eq!(c.name(), name);
        assert_eq!(c.neurons(), if name.starts_with("rbf") { 25 } else { 0 });
        let Command { tau, terms, excluded, probe } = c.step(&m, &r, 1e-3);
        assert_eq!(excluded, [false; omr_sim::MAX_WHEELS], "{name}: no failure, nothing excluded");
        if name != "rbf" {
            assert_eq!(probe, [0.0; omr_sim::MAX_WHEELS], "{name}: no monitor, no probe");
        }
        let sum: Vector3<f64> = [terms.network, terms.feedback, terms.robust, terms.pd, terms.model]
            .iter()
            .map(|t| Vector3::from(*t))
            .sum();
        assert!((tau - sum).amax() <= 1e-12 * (1.0 + tau.amax()), "{name}: {tau:?} vs {sum:?}");
        assert!(!terms.rejected && tau.amax() > 0.0, "{name}");
        // NaN in: zero out, flagged, and the state is untouched (the next step repeats a
        // fresh controller's second step bit for bit).
        let nan = measurement([f64::NAN, 0.0, 0.0], [0.0; 3]);
        let out = c.step(&nan, &r, 1e-3);
        assert!(out.terms.rejected && out.tau == Vector3::zeros(), "{name}: {out:?}");
        let mut fresh = build(name, &ctx).unwrap();
        fresh.step(&m, &r, 1e-3);
        assert_eq!(c.step(&m, &r, 1e-3), fresh.step(&m, &r, 1e-3), "{name}");
        // reset goes back to the start.
        c.reset();
        let mut fresh = build(name, &ctx).unwrap();
        assert_eq!(c.step(&m, &r, 1e-3), fresh.step(&m, &r, 1e-3), "{name}");
    }
}

#[test]
fn computed_torque_is_exact_on_ideal_wheels() {
    // Ideal wheels, no disturbance: the plant is M dv + C(v) v = tau exactly, and so is ct's model.
    let mut sc = scenario();
    sc.friction = false;
    sc.disturbances.clear();
    // The start offset decays as exp(-lambda t) = exp(-t / 2 s): judge after 50 s. What is
    // left (55 um) is the discretization: rapier's first-order integrator and the wrench
    // computed from the state at the start of each step.
    sc.transient = Some(50.0);
    let m = run(&sc, "ct", &RunOptions::default()).unwrap().metrics;
    assert!(m.position_max_after < 1e-4 && m.heading_max_after < 5e-5, "{m:?}");
    let pd = run(&sc, "pd", &RunOptions::default()).unwrap().metrics;
    assert!(pd.position_rms_after > 100.0 * m.position_rms_after, "{pd:?}");
}

#[test]
fn the_prior_fits_the_nominal_model() {
    for preset in omr_sim::PRESETS {
        let robot = omr_sim::Robot::preset(preset).unwrap();
        let settings = Default::default();
        let rbf = Rbf::new(&Context { robot: &robot, friction: true, settings: &settings, dt: 1e-3 }).unwrap();
        let rep = rbf.fit_report();
        // Normalized error (1 = predicting zero): the paper's target is 0.01.
        assert!(rep.final_error < 0.03, "{preset}: {rep:?}");
        assert!(rep.final_error <= rep.least_squares_error);
    }
}

/// A controller written outside the crate: hold still.
#[derive(Debug)]
struct Brake;

impl Controller for Brake {
    fn name(&self) -> &'static str {
        "brake"
    }
    fn reset(&mut self) {}
    fn step(&mut self, meas: &Measurement, _: &ReferenceSample, _: f64) -> Command {
        let tau = -50.0 * meas.v;
        Command { tau, terms: Terms { feedback: tau.into(), ..Terms::default() }, ..Command::default() }
    }
}

#[test]
fn any_controller_runs() {
    let sc = scenario();
    let r = run_with(&sc, &mut Brake, &RunOptions { duration: Some(5.0), ..RunOptions::default() }).unwrap();
    assert_eq!((r.controller.as_str(), r.metrics.steps), ("brake", 5000));
    assert!(r.metrics.theorem1.is_none() && r.metrics.neurons == 0);
}
