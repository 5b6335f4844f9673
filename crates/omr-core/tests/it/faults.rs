//! Every bad-input path of the step, config validation, and the network setters.
//!
//! For a refused step the contract is: a zero wrench and zero terms (exactly +0.0),
//! `dt_used = 0`, the right flags, the controller state bit-identical (centers, widths,
//! weights, `phi`, `||W||`), and a following good step bit-identical, output and state,
//! to that of a clone that never saw the refused step.
//!
//! All tests run in f32 and f64, on a controller that has already adapted (so that
//! weights and `phi` are non-trivial).

use crate::common;

use common::{RawNet, Rng, frobenius, input_of, output_bits, set_entry, state_bits};
use omr_core::nalgebra::{SMatrix, SVector, Vector3};
use omr_core::network::NetworkError;
use omr_core::{Config, ConfigError, Controller, DtPolicy, Faults, INPUTS, Input, Output, Real};

const K: usize = 13;

fn good_input<T: Real>(rng: &mut Rng) -> Input<T> {
    let mut r = [[0.0; 3]; 5];
    for v in r.iter_mut() {
        *v = rng.vec3(1.0);
    }
    input_of(&r)
}

/// A controller after 50 good steps on a random network.
fn primed<T: Real>(cfg: Config<T>, seed: u64) -> Controller<T, K> {
    let mut rng = Rng::new(seed);
    let mut ctrl = Controller::<T, K>::new(cfg).unwrap();
    RawNet::random(&mut rng, K, 1.0, (0.5, 3.0), 0.3).install(&mut ctrl);
    for _ in 0..50 {
        let out = ctrl.step(&good_input(&mut rng), T::of(1e-3));
        assert!(!out.faults.is_rejected());
    }
    assert!(ctrl.weight_norm() > T::zero() && ctrl.phi().iter().any(|&p| p > T::zero()));
    ctrl
}

fn assert_zero_output<T: Real>(out: &Output<T>, w_norm: T, what: &str) {
    for v in common::vectors(out) {
        assert!(v.iter().all(|x| x.to_f64().to_bits() == 0), "{what}: not +0: {out:?}");
    }
    assert_eq!(out.dt_used.to_f64().to_bits(), 0, "{what}");
    assert_eq!(out.w_norm.to_f64().to_bits(), w_norm.to_f64().to_bits(), "{what}: w_norm");
}

/// Steps `bad` on a clone of `ctrl`, checks the refusal, then checks that a good step
/// afterwards is bit-identical to that of a clone that never saw `bad`.
fn check_refused<T: Real>(ctrl: &Controller<T, K>, bad: &Input<T>, dt: T, want: Faults, what: &str) {
    let mut seen = ctrl.clone();
    let mut never = ctrl.clone();
    let before = state_bits(ctrl);
    let out = seen.step(bad, dt);
    assert_eq!(out.faults, want | Faults::REJECTED, "{what}");
    assert!(out.faults.is_rejected());
    assert_zero_output(&out, ctrl.weight_norm(), what);
    assert_eq!(state_bits(&seen), before, "{what}: state changed");

    let mut rng = Rng::new(99);
    for _ in 0..3 {
        let good = good_input::<T>(&mut rng);
        let a = seen.step(&good, T::of(2e-3));
        let b = never.step(&good, T::of(2e-3));
        assert!(a.faults.is_empty(), "{what}");
        assert_eq!(output_bits(&a), output_bits(&b), "{what}: next good step differs");
        assert_eq!(state_bits(&seen), state_bits(&never), "{what}: state after next step differs");
    }
}

fn non_finite<T: Real>() -> [T; 3] {
    [T::of(f64::NAN), T::of(f64::INFINITY), T::of(f64::NEG_INFINITY)]
}

// ---------------------------------------------------------------------------------
// Non-finite input, bad dt.
// ---------------------------------------------------------------------------------

fn non_finite_input_entries<T: Real>() {
    let ctrl = primed::<T>(Config::paper(), 1);
    let mut rng = Rng::new(2);
    for idx in 0..15 {
        for bad in non_finite::<T>() {
            let mut inp = good_input::<T>(&mut rng);
            set_entry(&mut inp, idx, bad);
            check_refused(&ctrl, &inp, T::of(1e-3), Faults::INPUT_NOT_FINITE, &format!("entry {idx} = {bad:?}"));
        }
    }
    // Every entry bad at once, and together with a bad dt.
    let mut inp = good_input::<T>(&mut rng);
    for idx in 0..15 {
        set_entry(&mut inp, idx, T::of(f64::NAN));
    }
    check_refused(&ctrl, &inp, T::of(1e-3), Faults::INPUT_NOT_FINITE, "all NaN");
    check_refused(&ctrl, &inp, T::of(f64::NAN), Faults::INPUT_NOT_FINITE | Faults::DT_NOT_FINITE, "all NaN, dt NaN");
    check_refused(&ctrl, &inp, T::zero(), Faults::INPUT_NOT_FINITE | Faults::DT_NOT_POSITIVE, "all NaN, dt 0");
}

#[test]
fn non_finite_input_entries_are_refused_f64() {
    non_finite_input_entries::<f64>();
}

#[test]
fn non_finite_input_entries_are_refused_f32() {
    non_finite_input_entries::<f32>();
}

fn bad_dt<T: Real>(policy: DtPolicy) {
    let mut cfg = Config::<T>::paper();
    cfg.dt_policy = policy;
    let ctrl = primed::<T>(cfg, 3);
    let mut rng = Rng::new(4);
    let good = good_input::<T>(&mut rng);
    for dt in non_finite::<T>() {
        check_refused(&ctrl, &good, dt, Faults::DT_NOT_FINITE, &format!("dt = {dt:?}"));
    }
    let neg = |x: T| -x;
    for dt in [T::zero(), neg(T::zero()), T::of(-1e-3), neg(T::MIN_POSITIVE), neg(T::MAX), T::of(-1.0)] {
        check_refused(&ctrl, &good, dt, Faults::DT_NOT_POSITIVE, &format!("dt = {dt:?}"));
    }
    // The smallest positive dt is a valid step.
    let mut c = ctrl.clone();
    assert!(c.step(&good, T::MIN_POSITIVE).faults.is_empty());
}

#[test]
fn non_finite_zero_and_negative_dt_are_refused() {
    for p in [DtPolicy::Clamp, DtPolicy::Refuse] {
        bad_dt::<f64>(p);
        bad_dt::<f32>(p);
    }
}

fn dt_above_max<T: Real>() {
    let dt_max = T::of(0.05);
    let mut rng = Rng::new(5);
    let good = good_input::<T>(&mut rng);
    let above = [dt_max * (T::one() + T::EPS), T::of(0.2), T::of(1e6), T::MAX];

    // Clamp: runs exactly as a step of dt_max, plus the flag.
    let ctrl = primed::<T>(Config::paper(), 6);
    assert_eq!(ctrl.config().dt_policy, DtPolicy::Clamp, "Clamp is the default");
    for dt in above {
        let mut a = ctrl.clone();
        let mut b = ctrl.clone();
        let oa = a.step(&good, dt);
        let ob = b.step(&good, dt_max);
        assert_eq!(oa.faults, Faults::DT_ABOVE_MAX, "dt = {dt:?}");
        assert_eq!(ob.faults, Faults::empty());
        assert_eq!(oa.dt_used, dt_max);
        let (mut ba, mut bb) = (output_bits(&oa), output_bits(&ob));
        ba.pop(); // faults
        bb.pop();
        assert_eq!(ba, bb, "dt = {dt:?}: clamped step differs from a step of dt_max");
        assert_eq!(state_bits(&a), state_bits(&b));
    }
    // dt_max itself is not above the maximum.
    let mut a = ctrl.clone();
    let o = a.step(&good, dt_max);
    assert_eq!(o.faults, Faults::empty());
    assert_eq!(o.dt_used, dt_max);

    // Refuse: rejected, state unchanged.
    let mut cfg = Config::<T>::paper();
    cfg.dt_policy = DtPolicy::Refuse;
    let ctrl = primed::<T>(cfg, 6);
    for dt in above {
        check_refused(&ctrl, &good, dt, Faults::DT_ABOVE_MAX, &format!("Refuse, dt = {dt:?}"));
    }
    let mut a = ctrl.clone();
    assert_eq!(a.step(&good, dt_max).faults, Faults::empty());
}

#[test]
fn dt_above_max_is_clamped_or_refused_f64() {
    dt_above_max::<f64>();
}

#[test]
fn dt_above_max_is_clamped_or_refused_f32() {
    dt_above_max::<f32>();
}

// ---------------------------------------------------------------------------------
// Finite but huge input, held adaptation.
// ---------------------------------------------------------------------------------

fn huge_inputs<T: Real>() {
    let ctrl = primed::<T>(Config::paper(), 7);
    let mut rng = Rng::new(8);
    let big = T::MAX.sqrt(); // far above the products the step can form safely
    for idx in 0..15 {
        for v in [T::MAX, -T::MAX, big, -big] {
            let mut inp = good_input::<T>(&mut rng);
            set_entry(&mut inp, idx, v);
            if idx == 8 {
                // q_d[2], the desired heading, only enters through the wrapped error:
                // any finite heading is a valid angle, so the step runs.
                let mut c = ctrl.clone();
                let out = c.step(&inp, T::of(1e-3));
                assert!(out.faults.is_empty(), "q_d[2] = {v:?}: {:?}", out.faults);
                assert!(out.e[2].abs() <= T::pi());
                assert!(common::vectors(&out).iter().all(|v| v.iter().all(|x| x.is_finite())));
            } else {
                check_refused(&ctrl, &inp, T::of(1e-3), Faults::OUT_OF_RANGE, &format!("entry {idx} = {v:?}"));
            }
        }
    }
    // Large but ordinary values run normally.
    let mut c = ctrl.clone();
    let mut inp = good_input::<T>(&mut rng);
    set_entry(&mut inp, 0, T::of(1e6));
    let out = c.step(&inp, T::of(1e-3));
    assert!(!out.faults.is_rejected(), "{:?}", out.faults);
}

#[test]
fn huge_finite_inputs_are_refused_as_out_of_range_f64() {
    huge_inputs::<f64>();
}

#[test]
fn huge_finite_inputs_are_refused_as_out_of_range_f32() {
    huge_inputs::<f32>();
}

/// The update is skipped, the wrench still computed, when one update could overflow.
fn held<T: Real>(cfg: Config<T>, weight_scale: T, inp: &Input<T>, dt: T) {
    let mut ctrl = primed::<T>(cfg, 9);
    let w = *ctrl.weights();
    let n = frobenius(&w);
    ctrl.set_weights(&(w * (weight_scale / T::of(n)))).unwrap();
    let before = *ctrl.weights();
    let wn = ctrl.weight_norm();
    let out = ctrl.step(inp, dt);
    assert_eq!(out.faults, Faults::ADAPTATION_HELD, "{out:?}");
    assert_eq!(state_bits_weights(&ctrl), state_bits_weights_of(&before), "weights changed");
    assert_eq!(out.w_norm, wn);
    assert_eq!(out.dt_used, dt);
    // The wrench is computed: network = W^T phi with the (unchanged) weights and the new
    // phi, summed here in f64; tau = network + feedback + robust.
    let phi = ctrl.phi();
    for j in 0..3 {
        let f: f64 = (0..K).map(|i| before[(i, j)].to_f64() * phi[i].to_f64()).sum();
        let scale: f64 = (0..K).map(|i| (before[(i, j)].to_f64() * phi[i].to_f64()).abs()).sum::<f64>();
        assert!((out.network[j].to_f64() - f).abs() <= 64.0 * T::EPS.to_f64() * scale.max(1.0));
    }
    assert_eq!(out.tau, out.network + out.feedback + out.robust);
    assert!(out.tau.iter().all(|x| x.is_finite()));
    assert!(out.feedback.norm() > T::zero());
}

fn state_bits_weights<T: Real>(c: &Controller<T, K>) -> Vec<u64> {
    state_bits_weights_of(c.weights())
}

fn state_bits_weights_of<T: Real>(w: &SMatrix<T, K, 3>) -> Vec<u64> {
    w.iter().map(|x| x.to_f64().to_bits()).collect()
}

#[test]
fn adaptation_is_held_when_an_update_could_overflow() {
    let mut rng = Rng::new(10);
    // Enormous adaptation gain, with and without a weight bound.
    for w_max in [f64::INFINITY, 10.0] {
        let mut cfg = Config::<f64>::paper();
        cfg.gamma = Vector3::repeat(1e200);
        cfg.w_max = w_max;
        held(cfg, 1.0, &good_input(&mut rng), 1e-3);
        let mut cfg = Config::<f32>::paper();
        cfg.gamma = Vector3::repeat(1e30);
        cfg.w_max = w_max as f32;
        held(cfg, 1.0, &good_input(&mut rng), 1e-3);
    }
    // The paper's gains: ||W|| = 2e5, e = 1e149 m (s = 5e148, Kd s = 1e151, just inside
    // the range the step accepts), dt = dt_max. The bound on one update,
    // ||W|| (1 + dt gamma zeta ||s||) + dt gamma ||s_b||, is about 1e153, above the
    // safe norm sqrt(MAX / 3K) / 4 = 5.4e152 for K = 13. (With ||W|| = 1e5 the update
    // runs, and the leakage factor 1 - dt gamma zeta ||s|| = -5e147 takes ||W|| to
    // 4.9e152 in one step: explicit Euler of the e-modification is unstable for
    // ||s|| > 2 / (dt gamma zeta).)
    let mut inp = Input::<f64>::zeros();
    inp.q_d[0] = 1e149;
    held(Config::<f64>::paper(), 2e5, &inp, 0.05);
    // The same in f32: range ~1.8e16; e = 2e13, s = 1e13, Kd s = 2e15, ||W|| = 1e8.
    let mut inp = Input::<f32>::zeros();
    inp.q_d[0] = 2e13;
    held(Config::<f32>::paper(), 1e8, &inp, 0.05);
}

// ---------------------------------------------------------------------------------
// Config validation.
// ---------------------------------------------------------------------------------

#[derive(Debug, Clone, Copy, PartialEq)]
enum Kind {
    NotFinite,
    Negative,
    NotPositive,
    OutOfRange,
}

fn kind(e: &ConfigError) -> Kind {
    match e {
        ConfigError::NotFinite { .. } => Kind::NotFinite,
        ConfigError::Negative { .. } => Kind::Negative,
        ConfigError::NotPositive { .. } => Kind::NotPositive,
        ConfigError::OutOfRange { .. } => Kind::OutOfRange,
        _ => panic!("unknown variant {e:?}"),
    }
}

fn refused<T: Real>(cfg: Config<T>, field: &str, want: Kind, what: &str) {
    let e = cfg.validate().expect_err(what);
    assert_eq!(e.field(), field, "{what}");
    assert_eq!(kind(&e), want, "{what}: {e:?}");
    let text = e.to_string();
    assert!(text.contains(&format!("`{field}`")), "{what}: Display {text:?} does not name {field}");
    let via_new = Controller::<T, K>::new(cfg).expect_err(what);
    assert_eq!(via_new, e, "{what}: Controller::new disagrees with validate");
    let _: &dyn core::error::Error = &e;
}

fn accepted<T: Real>(cfg: Config<T>, what: &str) {
    assert!(cfg.validate().is_ok(), "{what}: {:?}", cfg.validate());
    assert!(Controller::<T, K>::new(cfg).is_ok(), "{what}");
}

type Setter<T> = fn(&mut Config<T>, T);
type Entries<T> = fn(&mut Config<T>) -> &mut [T];

fn config_validation<T: Real>() {
    let t = T::of;
    let nan = t(f64::NAN);
    let inf = t(f64::INFINITY);
    let bad_nonneg = [
        (nan, Kind::NotFinite),
        (inf, Kind::NotFinite),
        (-inf, Kind::NotFinite),
        (t(-1.0), Kind::Negative),
        (-T::MIN_POSITIVE, Kind::Negative),
    ];
    accepted(Config::<T>::paper(), "paper");

    // Vectors: every entry.
    let vec_fields: [(&str, Entries<T>); 4] = [
        ("kd", |c| c.kd.as_mut_slice()),
        ("lam", |c| c.lam.as_mut_slice()),
        ("gamma", |c| c.gamma.as_mut_slice()),
        ("input_scale", |c| c.input_scale.as_mut_slice()),
    ];
    for (field, get) in vec_fields {
        let n = get(&mut Config::<T>::paper()).len();
        for i in 0..n {
            for (v, k) in bad_nonneg {
                let mut c = Config::<T>::paper();
                get(&mut c)[i] = v;
                refused(c, field, k, &format!("{field}[{i}] = {v:?}"));
            }
            let mut c = Config::<T>::paper();
            get(&mut c)[i] = T::zero();
            accepted(c, &format!("{field}[{i}] = 0"));
        }
    }
    // Scalars that must be finite and >= 0 (0 allowed).
    let nonneg: [(&str, Setter<T>); 5] = [
        ("zeta", |c, v| c.zeta = v),
        ("eps_n", |c, v| c.eps_n = v),
        ("d_b", |c, v| c.d_b = v),
        ("boundary_layer", |c, v| c.boundary_layer = v),
        ("center_range", |c, v| c.center_range = v),
    ];
    for (field, set) in nonneg {
        for (v, k) in bad_nonneg {
            let mut c = Config::<T>::paper();
            set(&mut c, v);
            refused(c, field, k, &format!("{field} = {v:?}"));
        }
        let mut c = Config::<T>::paper();
        set(&mut c, T::zero());
        accepted(c, &format!("{field} = 0"));
    }
    // eps_n + d_b must not overflow.
    let mut c = Config::<T>::paper();
    c.eps_n = T::MAX;
    c.d_b = T::MAX;
    refused(c, "d_b", Kind::NotFinite, "eps_n + d_b overflows");

    // Strictly positive scalars.
    let positive: [(&str, Setter<T>); 2] = [("width", |c, v| c.width = v), ("dt_max", |c, v| c.dt_max = v)];
    for (field, set) in positive {
        for (v, k) in bad_nonneg.into_iter().chain([(T::zero(), Kind::NotPositive), (-T::zero(), Kind::NotPositive)]) {
            let mut c = Config::<T>::paper();
            set(&mut c, v);
            refused(c, field, k, &format!("{field} = {v:?}"));
        }
    }
    // A width whose 1 / (2 sigma^2) overflows.
    let mut c = Config::<T>::paper();
    c.width = T::MIN_POSITIVE;
    refused(c, "width", Kind::OutOfRange, "width = MIN_POSITIVE");
    let mut c = Config::<T>::paper();
    c.width = t(1e-3);
    accepted(c, "width = 1e-3");

    // w_max: > 0, +inf allowed, NaN not.
    for (v, k) in [
        (nan, Kind::NotFinite),
        (T::zero(), Kind::NotPositive),
        (-T::zero(), Kind::NotPositive),
        (t(-1.0), Kind::NotPositive),
        (-inf, Kind::NotPositive),
    ] {
        let mut c = Config::<T>::paper();
        c.w_max = v;
        refused(c, "w_max", k, &format!("w_max = {v:?}"));
    }
    for v in [inf, T::MAX, t(1e-3)] {
        let mut c = Config::<T>::paper();
        c.w_max = v;
        accepted(c, &format!("w_max = {v:?}"));
    }

    // The first invalid field, in declaration order, is the one named.
    let mut c = Config::<T>::paper();
    c.kd[1] = nan;
    c.dt_max = T::zero();
    refused(c, "kd", Kind::NotFinite, "kd and dt_max both bad");
    let mut c = Config::<T>::paper();
    c.gamma[2] = t(-1.0);
    c.width = T::zero();
    refused(c, "gamma", Kind::Negative, "gamma and width both bad");

    // Any seed and either policy are valid.
    for seed in [0, 1, u64::MAX] {
        for p in [DtPolicy::Clamp, DtPolicy::Refuse] {
            let mut c = Config::<T>::paper();
            c.seed = seed;
            c.dt_policy = p;
            accepted(c, "seed/policy");
        }
    }
}

#[test]
fn config_validation_names_the_field_f64() {
    config_validation::<f64>();
}

#[test]
fn config_validation_names_the_field_f32() {
    config_validation::<f32>();
}

// ---------------------------------------------------------------------------------
// Network setters.
// ---------------------------------------------------------------------------------

/// A refused write leaves the state bit-identical, and the next step is bit-identical
/// to a clone's.
fn after_refusal<T: Real>(seen: &mut Controller<T, K>, never: &Controller<T, K>, what: &str) {
    let mut never = never.clone();
    assert_eq!(state_bits(seen), state_bits(&never), "{what}: state changed");
    let mut rng = Rng::new(11);
    let good = good_input::<T>(&mut rng);
    let a = seen.step(&good, T::of(1e-3));
    let b = never.step(&good, T::of(1e-3));
    assert_eq!(output_bits(&a), output_bits(&b), "{what}");
}

fn setters<T: Real>() {
    let t = T::of;
    let mut cfg = Config::<T>::paper();
    cfg.w_max = t(50.0);
    let ctrl = primed::<T>(cfg, 12);
    let nan = t(f64::NAN);
    let inf = t(f64::INFINITY);

    // Centers: any non-finite entry, reported by its column-major index.
    for (i, j) in [(0, 0), (K - 1, INPUTS - 1), (5, 7)] {
        for v in [nan, inf, -inf] {
            let mut c = *ctrl.centers();
            c[(i, j)] = v;
            let mut seen = ctrl.clone();
            let e = seen.set_centers(&c).unwrap_err();
            assert_eq!(e, NetworkError::NotFinite { what: "centers", index: j * K + i });
            assert!(e.to_string().contains("centers"));
            after_refusal(&mut seen, &ctrl, &format!("centers[({i}, {j})] = {v:?}"));
        }
    }
    // Huge finite centers are fine (phi is then 0 for that neuron).
    let mut seen = ctrl.clone();
    let mut c = *ctrl.centers();
    c[(3, 3)] = T::MAX;
    seen.set_centers(&c).unwrap();
    let out = seen.step(&good_input(&mut Rng::new(13)), t(1e-3));
    assert!(out.faults.is_empty() && seen.phi()[3] == T::zero());

    // Widths: non-finite, zero, negative, too small.
    for i in [0, K - 1] {
        for (v, want) in [
            (nan, NetworkError::NotFinite { what: "widths", index: i }),
            (inf, NetworkError::NotFinite { what: "widths", index: i }),
            (T::zero(), NetworkError::BadWidth { index: i }),
            (-T::zero(), NetworkError::BadWidth { index: i }),
            (t(-1.0), NetworkError::BadWidth { index: i }),
            (T::MIN_POSITIVE, NetworkError::BadWidth { index: i }),
        ] {
            let mut w = *ctrl.widths();
            w[i] = v;
            let mut seen = ctrl.clone();
            assert_eq!(seen.set_widths(&w).unwrap_err(), want, "widths[{i}] = {v:?}");
            assert!(want.to_string().contains("widths"));
            after_refusal(&mut seen, &ctrl, &format!("widths[{i}] = {v:?}"));
        }
    }

    // Weights: non-finite, and above w_max.
    for (i, j) in [(0, 0), (K - 1, 2)] {
        for v in [nan, inf, -inf] {
            let mut w = *ctrl.weights();
            w[(i, j)] = v;
            let mut seen = ctrl.clone();
            assert_eq!(
                seen.set_weights(&w).unwrap_err(),
                NetworkError::NotFinite { what: "weights", index: j * K + i }
            );
            after_refusal(&mut seen, &ctrl, &format!("weights[({i}, {j})] = {v:?}"));
        }
    }
    let w_max = ctrl.config().w_max;
    let mut w = SMatrix::<T, K, 3>::zeros();
    w[(2, 1)] = w_max * (T::one() + t(4.0) * T::EPS);
    let mut seen = ctrl.clone();
    assert_eq!(seen.set_weights(&w).unwrap_err(), NetworkError::AboveWeightBound);
    assert!(NetworkError::AboveWeightBound.to_string().contains("w_max"));
    after_refusal(&mut seen, &ctrl, "weights above w_max");
    // Exactly w_max is allowed.
    w[(2, 1)] = w_max;
    let mut seen = ctrl.clone();
    seen.set_weights(&w).unwrap();
    assert_eq!(seen.weight_norm(), w_max);
    // With no bound, weights whose squares overflow are refused (the norm would be inf).
    let mut cfg = Config::<T>::paper();
    cfg.w_max = inf;
    let unbounded = primed::<T>(cfg, 14);
    let mut w = *unbounded.weights();
    w[(0, 0)] = T::MAX;
    let mut seen = unbounded.clone();
    assert_eq!(seen.set_weights(&w).unwrap_err(), NetworkError::AboveWeightBound);
    after_refusal(&mut seen, &unbounded, "weights with overflowing norm");

    // A successful write does change the state (the comparison above is not vacuous).
    let mut seen = ctrl.clone();
    seen.set_widths(&SVector::repeat(t(2.0))).unwrap();
    assert_ne!(state_bits(&seen), state_bits(&ctrl));
}

#[test]
fn network_setters_refuse_bad_values_and_keep_state_f64() {
    setters::<f64>();
}

#[test]
fn network_setters_refuse_bad_values_and_keep_state_f32() {
    setters::<f32>();
}
