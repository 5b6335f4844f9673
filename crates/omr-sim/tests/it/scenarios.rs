//! The built-in scenarios: each loads, validates, names itself, round-trips through TOML,
//! and runs; a lower control rate holds the wrench between control steps.

use omr_sim::{BUILTIN, RunOptions, Scenario, run, scenario::builtin_source};

#[test]
fn every_builtin_loads_and_round_trips() {
    for name in BUILTIN {
        let sc = Scenario::builtin(name).unwrap();
        assert_eq!(sc.name, name);
        assert!(!sc.description.is_empty(), "{name}");
        assert_eq!(sc.dt, 1e-3, "{name}");
        let text = toml::to_string(&sc).unwrap();
        assert_eq!(Scenario::from_toml(&text).unwrap(), sc, "{name}:\n{text}");
        assert!(builtin_source(name).unwrap().contains(&format!("name = \"{name}\"")));
    }
}

#[test]
fn the_paper_scenarios_have_eq_35_and_the_papers_gains() {
    for name in ["paper-fig4", "paper-fig5"] {
        let sc = Scenario::builtin(name).unwrap();
        assert_eq!(sc.duration, 100.0);
        let r = sc.reference.at(12.5);
        let w = 2.0 * std::f64::consts::PI / 100.0;
        assert!((r.q[0] - (w * 12.5).sin()).abs() < 1e-15 && (r.q[1] - 2.0 * (w * 12.5).sin()).abs() < 1e-15);
        assert_eq!(r.q[2], 0.0);
        assert_eq!(sc.controller.kd, Some([200.0, 200.0, 100.0]));
        assert_eq!(sc.controller.lam, Some([0.5; 3]));
        assert_eq!(sc.controller.gamma, Some([200.0, 200.0, 100.0]));
    }
}

#[test]
fn a_lower_control_rate_holds_the_wrench() {
    let mut sc = Scenario::builtin("circle").unwrap();
    sc.control_rate = Some(250.0);
    sc.validate().unwrap();
    assert_eq!(sc.control_ratio(), 4);
    let r = run(&sc, "rbf", &RunOptions { sample_rate: 1000.0, duration: Some(2.0), ..RunOptions::default() }).unwrap();
    assert_eq!((r.metrics.steps, r.metrics.control_steps), (2000, 500));
    assert_eq!(r.control_dt, 4e-3);
    // Sample k holds the wrench of control step floor((k - 1) / 4): four equal samples in a row.
    let tau = &r.series.tau[1..];
    for k in 0..tau.len() {
        assert_eq!(tau[k], tau[k - k % 4], "sample {k}");
    }
    assert_ne!(tau[3], tau[4]);
    // It still tracks.
    let full = run(&sc, "rbf", &RunOptions::default()).unwrap().metrics;
    assert!(full.position_rms_after < 0.01, "{full:?}");
    // A rate that does not divide the physics rate is refused.
    sc.control_rate = Some(300.0);
    assert_eq!(sc.validate().unwrap_err().field(), Some("control_rate"));
}
