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

/// Every setting of `[controller]` lands in the `Config` field of its name (through
/// omr-core's list of fields): each value below is distinct, so a setting written to the
/// wrong field, or to none, fails here.
#[test]
fn every_controller_setting_reaches_its_config_field() {
    use omr_core::nalgebra::Vector3;
    use omr_sim::controllers::configure;
    let s = omr_sim::ControllerSettings {
        kd: Some([201.0, 202.0, 103.0]),
        lam: Some([0.51, 0.52, 0.53]),
        gamma: Some([11.0, 12.0, 13.0]),
        zeta: Some(0.021),
        eps_n: Some(0.31),
        d_b: Some(4.1),
        boundary_layer: Some(0.061),
        w_max: Some(77.0),
        width: Some(1.7),
        pd_kp: Some([301.0, 302.0, 303.0]),
        pd_kv: Some([31.0, 32.0, 33.0]),
        pd_fade: Some(7.5),
        velocity_scale: Some([1.0, 1.0, 2.0]),
        acceleration_scale: Some([3.0, 3.0, 4.0]),
        input_scale: Some([0.5; 12]),
        // The simulator's own (the monitor of `rbf`): no `Config` field.
        monitor: Some(true),
        monitor_disturbance: Some([1.0, 2.0, 3.0]),
        coulomb_model: Some(false),
    };
    let c = configure(omr_core::Config::improved(), &s).unwrap();
    assert_eq!(
        (c.kd, c.lam, c.gamma),
        (Vector3::new(201.0, 202.0, 103.0), Vector3::new(0.51, 0.52, 0.53), Vector3::new(11.0, 12.0, 13.0))
    );
    assert_eq!([c.zeta, c.eps_n, c.d_b, c.boundary_layer, c.w_max, c.width], [0.021, 0.31, 4.1, 0.061, 77.0, 1.7]);
    let pd = c.pd.unwrap();
    assert_eq!((pd.kp, pd.kv, pd.fade), (Vector3::new(301.0, 302.0, 303.0), Vector3::new(31.0, 32.0, 33.0), 7.5));
    assert!(c.input_scale.iter().all(|&x| x == 0.5));
    // The rest is the base's own.
    let base = omr_core::Config::<f64>::improved();
    assert_eq!(
        (c.seed, c.center_range, c.dt_max, c.divergence, c.dormancy),
        (base.seed, base.center_range, base.dt_max, base.divergence, base.dormancy)
    );
    // An option the base has off takes none of its settings.
    assert_eq!(configure(omr_core::Config::paper(), &s).unwrap().pd, None);
}
