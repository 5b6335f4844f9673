//! Helpers shared by the integration tests.
#![allow(dead_code)]

use omr_sim::Run;

/// Every value of the run's series and metrics is finite (panics naming the first that is not).
pub fn finite_run(r: &Run) {
    let s = &r.series;
    // Sampled at the default 100 Hz, the first sample at t = 0.
    let samples = (r.metrics.steps as f64 * r.dt * 100.0).round() as usize + 1;
    assert_eq!(s.t.len(), samples, "{} {}", r.scenario, r.controller);
    let mut all = Vec::new();
    all.extend(s.t.iter().chain(&s.w_norm).chain(&s.s_norm).copied());
    for v in s.q.iter().chain(&s.q_d).chain(&s.tau).chain(&s.disturbance) {
        all.extend(v);
    }
    for t in &s.terms {
        for v in [t.network, t.feedback, t.robust, t.pd, t.model, t.s] {
            all.extend(v);
        }
        all.push(t.w_norm);
    }
    let m = &r.metrics;
    all.extend([
        m.position_rms,
        m.position_max,
        m.position_rms_after,
        m.position_max_after,
        m.heading_rms,
        m.heading_rms_after,
        m.wrench_rms,
        m.body_energy,
        m.wheel_energy,
        m.saturation_fraction,
        m.slip_fraction,
        m.final_w_norm,
        m.w_max,
        m.ultimate_s,
    ]);
    if let Some(t) = m.theorem1 {
        all.extend([t.bound, t.w_max, t.d_qmin]);
    }
    if let Some(i) = all.iter().position(|x| !x.is_finite()) {
        panic!("{} {}: value {i} is {}", r.scenario, r.controller, all[i]);
    }
}
