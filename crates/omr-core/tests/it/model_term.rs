//! `Controller::step_with_model`: a known model wrench, evaluated on the step's own virtual
//! reference, is added to the law's wrench and allocated with it; it leaves learning alone,
//! the anti-windup judges the sum, and a non-finite or huge model wrench is refused like a
//! bad input (state unchanged, zero torques).

use omr_core::nalgebra::Vector3;
use omr_core::{Config, Controller, Faults, Input, Real, Tracking, WheelLayout};

fn wheels<T: Real>(torque_max: f64) -> WheelLayout<T, 4> {
    WheelLayout::mecanum(T::of(0.228), T::of(0.158), T::of(0.0475), T::of(torque_max)).unwrap()
}

/// An input off the reference, heading turned, moving.
fn input<T: Real>(k: usize) -> Input<T> {
    let t = T::of;
    let a = k as f64 * 0.01;
    Input {
        q: Vector3::new(t(0.1 + 0.01 * a), t(-0.05), t(0.7)),
        v: Vector3::new(t(0.2), t(-0.1), t(0.3)),
        q_d: Vector3::new(t(0.12), t(0.02 * a), t(0.65)),
        dq_d: Vector3::new(t(0.25), t(0.05), t(0.2)),
        ddq_d: Vector3::new(t(0.1), t(-0.2), t(0.0)),
    }
}

/// `v_r` from control-law.md's steps 1-5, written out here: `dq_r = dq_d + lambda e`,
/// `v_r = R(phi)^T dq_r`.
fn v_r_by_hand(inp: &Input<f64>, lam: &Vector3<f64>) -> Vector3<f64> {
    let e = inp.q_d - inp.q;
    let dq_r = inp.dq_d + lam.component_mul(&e);
    let (s, c) = inp.q[2].sin_cos();
    Vector3::new(c * dq_r[0] + s * dq_r[1], -s * dq_r[0] + c * dq_r[1], dq_r[2])
}

/// A Coulomb-like rolling resistance: `c tanh(v / v_smooth)` per axis.
fn coulomb(v: &Vector3<f64>) -> Vector3<f64> {
    v.map(|x| 6.0 * (x / 0.01).tanh())
}

#[test]
fn the_model_wrench_is_added_on_the_steps_own_virtual_reference() {
    let w = wheels::<f64>(30.0);
    let mut plain = Controller::<f64, 25>::new(Config::improved()).unwrap();
    let mut with = plain.clone();
    let lam = plain.config().lam;
    for k in 0..200 {
        let inp = input::<f64>(k);
        let (a, _) = plain.step_with_wheels(&inp, 1e-3, &w);
        let mut seen = None;
        let (b, alloc) = with.step_with_model(&inp, 1e-3, &w, |tr: &Tracking<f64>| {
            seen = Some(tr.v_r);
            coulomb(&tr.v_r)
        });
        // The closure saw the virtual reference of control-law.md (to round-off).
        let v_r = seen.expect("model evaluated");
        assert!((v_r - v_r_by_hand(&inp, &lam)).amax() < 1e-12, "step {k}: {v_r:?}");
        // The wrench is the law's plus the model's; every other term is the plain step's.
        let m = coulomb(&v_r_by_hand(&inp, &lam));
        assert!((b.model - m).amax() < 1e-6, "step {k}");
        assert_eq!(b.tau, a.tau + b.model, "step {k}");
        assert_eq!((b.network, b.feedback, b.robust, b.pd, b.s_b), (a.network, a.feedback, a.robust, a.pd, a.s_b));
        assert_eq!(a.model, Vector3::zeros());
        // The allocation is of the sum: the torques give it back.
        assert!(!alloc.saturated(), "step {k}");
        assert!((w.wrench(&alloc.torques) - b.tau).amax() < 1e-9, "step {k}");
        // Learning is untouched by the model term (no saturation here).
        assert_eq!(with.weights(), plain.weights(), "step {k}");
    }
}

#[test]
fn the_anti_windup_judges_the_whole_wrench() {
    // 2 N m per wheel: the law's own wrench fits, the law plus a 400 N model term does not.
    let w = wheels::<f64>(2.0);
    let mut c = Controller::<f64, 25>::new(Config::paper()).unwrap();
    let inp = input::<f64>(0);
    let (o, alloc) = c.step_with_wheels(&inp, 1e-3, &w);
    assert!(!alloc.saturated() && !o.faults.contains(Faults::SATURATED), "{:?}", o.tau);
    let big = |_: &Tracking<f64>| Vector3::new(400.0, 0.0, 0.0);
    let (o, alloc) = c.step_with_model(&inp, 1e-3, &w, big);
    assert!(alloc.saturated() && o.faults.contains(Faults::SATURATED));
    let peak = alloc.torques.iter().fold(0.0f64, |m, t| m.max(t.abs()));
    assert!(peak <= 2.0 + 1e-12, "{peak}");
    // The next step holds the learning that pushes along +x (s_b[0] > 0 here).
    let (o, _) = c.step_with_model(&inp, 1e-3, &w, big);
    assert!(o.s_b[0] > 0.0 && o.faults.contains(Faults::ANTI_WINDUP), "{o:?}");
}

fn refused<T: Real>(m: T, expect: Faults) {
    let w = wheels::<T>(30.0);
    let mut c = Controller::<T, 25>::new(Config::improved()).unwrap();
    for k in 0..50 {
        c.step_with_wheels(&input(k), T::of(1e-3), &w);
    }
    let mut before = vec![0u8; Controller::<T, 25>::STATE_BYTES];
    let n = c.save(&mut before).unwrap();
    let (o, alloc) = c.step_with_model(&input(50), T::of(1e-3), &w, |_| Vector3::new(T::zero(), m, T::zero()));
    assert!(o.faults.contains(expect | Faults::REJECTED), "{m:?}: {:?}", o.faults);
    assert_eq!(o.tau, Vector3::zeros());
    assert!(alloc.torques.iter().all(|x| *x == T::zero()));
    let mut after = vec![0u8; Controller::<T, 25>::STATE_BYTES];
    assert_eq!(c.save(&mut after).unwrap(), n);
    assert_eq!(before, after, "{m:?}: the state changed");
}

#[test]
fn a_non_finite_or_huge_model_wrench_is_refused_and_changes_nothing() {
    for m in [f64::NAN, f64::INFINITY, -f64::INFINITY] {
        refused::<f64>(m, Faults::INPUT_NOT_FINITE);
    }
    for m in [f32::NAN, f32::INFINITY] {
        refused::<f32>(m, Faults::INPUT_NOT_FINITE);
    }
    refused::<f64>(1e200, Faults::OUT_OF_RANGE);
    refused::<f32>(-1e30, Faults::OUT_OF_RANGE);
}

#[test]
fn the_model_is_not_evaluated_on_a_non_finite_input() {
    let w = wheels::<f64>(30.0);
    let mut c = Controller::<f64, 25>::new(Config::improved()).unwrap();
    let mut bad = input::<f64>(0);
    bad.v[1] = f64::NAN;
    let mut called = false;
    let (o, _) = c.step_with_model(&bad, 1e-3, &w, |_| {
        called = true;
        Vector3::zeros()
    });
    assert!(!called);
    assert!(o.faults.contains(Faults::INPUT_NOT_FINITE | Faults::REJECTED));
}

#[test]
fn f32_adds_the_model_like_f64() {
    let w = wheels::<f32>(30.0);
    let mut plain = Controller::<f32, 25>::new(Config::improved()).unwrap();
    let mut with = plain.clone();
    for k in 0..100 {
        let inp = input::<f32>(k);
        let (a, _) = plain.step_with_wheels(&inp, 1e-3, &w);
        let (b, _) = with.step_with_model(&inp, 1e-3, &w, |tr| tr.v_r.map(|x| 6.0 * (x / 0.01).tanh()));
        assert_eq!(b.tau, a.tau + b.model, "step {k}");
        assert!(b.model.iter().all(|x| x.is_finite() && x.abs() <= 6.0));
    }
}
