//! The metrics are what they say: recomputed here from a series recorded at every step.

use omr_sim::{RigidModel, RunOptions, Scenario, run};

#[test]
fn metrics_match_the_series() {
    let sc = Scenario::builtin("paper-fig4").unwrap();
    let r =
        run(&sc, "rbf", &RunOptions { sample_rate: 1000.0, duration: Some(20.0), ..RunOptions::default() }).unwrap();
    let (s, m) = (&r.series, &r.metrics);
    assert_eq!((s.t.len(), m.steps), (20_001, 20_000));
    // 10 % of the shortened run (the scenario gives no transient of its own).
    assert_eq!(m.transient, 2.0);
    let err = |i: usize| {
        let (q, d) = (s.q[i], s.q_d[i]);
        (((d[0] - q[0]).powi(2) + (d[1] - q[1]).powi(2)).sqrt(), omr_core::wrap_angle(d[2] - q[2]))
    };
    let steps: Vec<usize> = (1..s.t.len()).collect();
    let after: Vec<usize> = steps.iter().copied().filter(|&i| s.t[i] >= 2.0).collect();
    let rms = |idx: &[usize], f: &dyn Fn(usize) -> f64| {
        (idx.iter().map(|&i| f(i).powi(2)).sum::<f64>() / idx.len() as f64).sqrt()
    };
    let close = |a: f64, b: f64| (a - b).abs() <= 1e-12 * (1.0 + b.abs());
    assert!(close(m.position_rms, rms(&steps, &|i| err(i).0)));
    assert!(close(m.position_rms_after, rms(&after, &|i| err(i).0)));
    assert!(close(m.heading_rms, rms(&steps, &|i| err(i).1)));
    assert!(close(m.heading_rms_after, rms(&after, &|i| err(i).1)));
    let max_after = after.iter().map(|&i| err(i).0).fold(0.0, f64::max);
    assert!(close(m.position_max_after, max_after));
    assert!(close(m.position_max, steps.iter().map(|&i| err(i).0).fold(0.0, f64::max)));
    // Wrench RMS over the held commands.
    let tau2: f64 = steps.iter().map(|&i| s.tau[i].iter().map(|x| x * x).sum::<f64>()).sum();
    assert!(close(m.wrench_rms, (tau2 / steps.len() as f64).sqrt()));
    // Ultimate ||s||: the last 10 %.
    let ult = steps.iter().filter(|&&i| s.t[i] >= 18.0).map(|&i| s.s_norm[i]).fold(0.0, f64::max);
    assert!(close(m.ultimate_s, ult));
    // Theorem 1 from the run's own W_max, zeta, Kd and the nominal viscous friction.
    let t1 = m.theorem1.unwrap();
    let w_max = s.w_norm.iter().copied().fold(0.0, f64::max);
    assert!(close(t1.w_max, w_max) && close(m.w_max, w_max));
    let d = RigidModel::new(&sc.robot(), true).unwrap().viscous_min();
    assert!(d > 0.0 && close(t1.d_qmin, d));
    assert_eq!((t1.zeta, t1.kd_min), (0.01, 100.0));
    assert!(close(t1.bound, 0.01 * w_max * w_max / 4.0 / (d + 100.0)));
    assert_eq!(t1.holds, m.ultimate_s <= t1.bound);
    assert_eq!(m.final_w_norm, *s.w_norm.last().unwrap());
    assert_eq!((m.neurons, m.awake), (25, s.terms.last().unwrap().awake));
    assert!(m.awake_min <= m.awake && m.awake_min > 0);
    assert!(m.wheel_energy > m.body_energy && m.body_energy > 0.0);
    assert_eq!((m.saturation_fraction, m.slip_fraction, m.rejected_steps), (0.0, 0.0, 0));
    // Serializable (serde): the metrics as TOML.
    let text = toml::to_string(m).unwrap();
    assert!(text.contains("position_rms_after = ") && text.contains("[theorem1]"), "{text}");
}
