//! The contract: control-law.md, steps 1-13, written a second time, plainly (scalar f64
//! loops, our own `J`, `std`'s `exp`, `sin`, `cos` and `atan2`), and compared with
//! `Controller::step` over thousands of random steps on random networks.
//!
//! Metric. For a scalar quantity `a` (implementation) against `r` (reference):
//! `|a - r| / max(|r|, floor)`, relative with an absolute floor so that values that
//! are zero or cancel to near zero are compared absolutely. The floor is 1 in the
//! quantity's own unit for `tau`, its terms, `e`, `de`, `s`, `s_b` and `phi`
//! (i.e. at most 1e-12 N, m, m/s absolute below 1); for the weights it is
//! `max(||W_ref||_F, 1)`, one scale for the whole matrix, because a weight that is
//! near zero after cancelling updates carries round-off of the size of its
//! neighbours. The bound is 1e-12 everywhere.
//!
//! The reference is never resynchronised with the implementation: both start from the
//! same network and run on the same inputs, so round-off differences in the weights
//! accumulate over the whole run and are part of what is compared.
//!
//! Measured (worst over every scenario, printed with `--nocapture`): 5.2e-14 for the
//! terms, 3.0e-14 for `tau`, 2.2e-16 for `e`, `de`, `s`, `s_b` and `phi`, 3.8e-15 for
//! the weights, against the bound 1e-12.

use crate::common;

use common::{Raw, RawNet, Rng, frobenius, input_of};
use omr_core::nalgebra::{SVector, Vector3};
use omr_core::{Config, Controller, Faults, INPUTS, Real};
use std::f64::consts::PI;

const TOL: f64 = 1e-12;

// ---------------------------------------------------------------------------------
// The reference: control-law.md, one step, in plain f64.
// ---------------------------------------------------------------------------------

#[derive(Clone, Debug)]
struct RefCfg {
    kd: [f64; 3],
    lam: [f64; 3],
    gamma: [f64; 3],
    zeta: f64,
    eps_n: f64,
    d_b: f64,
    delta: f64,
    w_max: f64,
    scale: [f64; INPUTS],
}

#[derive(Debug, Default)]
struct RefOut {
    tau: [f64; 3],
    network: [f64; 3],
    feedback: [f64; 3],
    robust: [f64; 3],
    e: [f64; 3],
    de: [f64; 3],
    s: [f64; 3],
    s_b: [f64; 3],
    phi: Vec<f64>,
    /// ||s_b|| and whether step 13 scaled the weights.
    nsb: f64,
    bound_active: bool,
    /// ||W||_F before step 13 (to know whether a bound decision was a near tie).
    norm_before_bound: f64,
}

/// `J(phi)`, row-major.
fn jmat(phi: f64) -> [[f64; 3]; 3] {
    let (s, c) = (phi.sin(), phi.cos());
    [[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]
}

fn mul(m: &[[f64; 3]; 3], x: &[f64; 3]) -> [f64; 3] {
    let mut y = [0.0; 3];
    for i in 0..3 {
        for k in 0..3 {
            y[i] += m[i][k] * x[k];
        }
    }
    y
}

fn mul_t(m: &[[f64; 3]; 3], x: &[f64; 3]) -> [f64; 3] {
    let mut y = [0.0; 3];
    for i in 0..3 {
        for k in 0..3 {
            y[i] += m[k][i] * x[k];
        }
    }
    y
}

fn norm(x: &[f64]) -> f64 {
    x.iter().map(|v| v * v).sum::<f64>().sqrt()
}

fn ref_step(cfg: &RefCfg, net: &mut RawNet, inp: &Raw, dt: f64) -> RefOut {
    let [q, v, q_d, dq_d, ddq_d] = *inp;
    let j = jmat(q[2]);
    let w = v[2];
    let (sn, cs) = (q[2].sin(), q[2].cos());
    let dj = [[-w * sn, -w * cs, 0.0], [w * cs, -w * sn, 0.0], [0.0, 0.0, 0.0]];

    // 1. e = q_d - q, heading wrapped with atan2(sin, cos).
    let mut e = [0.0; 3];
    for i in 0..3 {
        e[i] = q_d[i] - q[i];
    }
    e[2] = e[2].sin().atan2(e[2].cos());
    // 2. de = dq_d - J v.
    let jv = mul(&j, &v);
    let mut de = [0.0; 3];
    for i in 0..3 {
        de[i] = dq_d[i] - jv[i];
    }
    // 3-4. s, dq_r, ddq_r.
    let mut s = [0.0; 3];
    let mut dq_r = [0.0; 3];
    let mut ddq_r = [0.0; 3];
    for i in 0..3 {
        s[i] = de[i] + cfg.lam[i] * e[i];
        dq_r[i] = dq_d[i] + cfg.lam[i] * e[i];
        ddq_r[i] = ddq_d[i] + cfg.lam[i] * de[i];
    }
    // 5. v_r = J^T dq_r, dv_r = J^T (ddq_r - dJ v_r).
    let v_r = mul_t(&j, &dq_r);
    let djv = mul(&dj, &v_r);
    let mut tmp = [0.0; 3];
    for i in 0..3 {
        tmp[i] = ddq_r[i] - djv[i];
    }
    let dv_r = mul_t(&j, &tmp);
    // 6. X = [dv_r, v_r, v, q] * scale.
    let mut x = [0.0; INPUTS];
    x[0..3].copy_from_slice(&dv_r);
    x[3..6].copy_from_slice(&v_r);
    x[6..9].copy_from_slice(&v);
    x[9..12].copy_from_slice(&q);
    for i in 0..INPUTS {
        x[i] *= cfg.scale[i];
    }
    // 7. phi_i = exp(-||x - c_i||^2 / (2 sigma_i^2)).
    let k = net.c.len();
    let mut phi = vec![0.0; k];
    for i in 0..k {
        let mut d2 = 0.0;
        for m in 0..INPUTS {
            let d = x[m] - net.c[i][m];
            d2 += d * d;
        }
        phi[i] = (-d2 / (2.0 * net.sigma[i] * net.sigma[i])).exp();
    }
    // 8. f_hat = W^T phi (weights before the update).
    let mut f_hat = [0.0; 3];
    for jj in 0..3 {
        for i in 0..k {
            f_hat[jj] += net.w[i][jj] * phi[i];
        }
    }
    // 9. s_b = J^T s.
    let s_b = mul_t(&j, &s);
    let nsb = norm(&s_b);
    // 10. alpha.
    let mut alpha = [0.0; 3];
    if nsb != 0.0 {
        let den = nsb.max(cfg.delta);
        for i in 0..3 {
            alpha[i] = (cfg.eps_n + cfg.d_b) * s_b[i] / den;
        }
    }
    // 11. tau = f_hat + J^T (kd * s) + alpha.
    let mut kds = [0.0; 3];
    for i in 0..3 {
        kds[i] = cfg.kd[i] * s[i];
    }
    let feedback = mul_t(&j, &kds);
    let mut tau = [0.0; 3];
    for i in 0..3 {
        tau[i] = f_hat[i] + feedback[i] + alpha[i];
    }
    // 12. W <- W + dt (phi s_b^T - zeta ||s|| W) diag(gamma).
    let ns = norm(&s);
    for i in 0..k {
        for jj in 0..3 {
            let wij = net.w[i][jj];
            net.w[i][jj] = wij + dt * (phi[i] * s_b[jj] - cfg.zeta * ns * wij) * cfg.gamma[jj];
        }
    }
    // 13. Scale to w_max exactly.
    let flat: Vec<f64> = net.w.iter().flatten().copied().collect();
    let wn = norm(&flat);
    let bound_active = wn > cfg.w_max;
    if bound_active {
        for row in net.w.iter_mut() {
            for x in row.iter_mut() {
                *x *= cfg.w_max / wn;
            }
        }
    }
    RefOut {
        tau,
        network: f_hat,
        feedback,
        robust: alpha,
        e,
        de,
        s,
        s_b,
        phi,
        nsb,
        bound_active,
        norm_before_bound: wn,
    }
}

// ---------------------------------------------------------------------------------
// Scenarios and the comparison.
// ---------------------------------------------------------------------------------

#[derive(Clone, Debug)]
struct Scenario {
    seed: u64,
    steps: usize,
    /// Random gains (else the paper's).
    random_gains: bool,
    delta: f64,
    w_max: f64,
    /// Random input scale in [0.1, 1] (else all 1).
    random_scale: bool,
    /// Headings drawn from [-heading, heading].
    heading: f64,
    /// Magnitude of the other input entries (positions 2 amp, velocities amp,
    /// accelerations 3 amp).
    amp: f64,
}

fn cfg_of(sc: &Scenario, rng: &mut Rng) -> RefCfg {
    let mut c = RefCfg {
        kd: [200.0, 200.0, 100.0],
        lam: [0.5; 3],
        gamma: [200.0, 200.0, 100.0],
        zeta: 0.01,
        eps_n: 0.5,
        d_b: 5.0,
        delta: sc.delta,
        w_max: sc.w_max,
        scale: [1.0; INPUTS],
    };
    if sc.random_gains {
        for i in 0..3 {
            c.kd[i] = rng.range(0.0, 300.0);
            c.lam[i] = rng.range(0.0, 2.0);
            c.gamma[i] = rng.range(0.0, 300.0);
        }
        c.zeta = rng.range(0.0, 0.1);
        c.eps_n = rng.range(0.0, 1.0);
        c.d_b = rng.range(0.0, 10.0);
    }
    if sc.random_scale {
        for x in c.scale.iter_mut() {
            *x = rng.range(0.1, 1.0);
        }
    }
    c
}

fn config_of<T: Real>(c: &RefCfg) -> Config<T> {
    let mut cfg = Config::<T>::paper();
    cfg.kd = common::v3(c.kd);
    cfg.lam = common::v3(c.lam);
    cfg.gamma = common::v3(c.gamma);
    cfg.zeta = T::of(c.zeta);
    cfg.eps_n = T::of(c.eps_n);
    cfg.d_b = T::of(c.d_b);
    cfg.boundary_layer = T::of(c.delta);
    cfg.w_max = T::of(c.w_max);
    cfg.input_scale = SVector::from_fn(|i, _| T::of(c.scale[i]));
    cfg
}

/// A random input. Headings may lie far outside (-pi, pi]; about one step in twenty is
/// "at rest on the reference" (v = 0, q_d = q, dq_d = 0), where s is exactly 0.
fn random_input(rng: &mut Rng, heading: f64, amp: f64) -> Raw {
    let mut q = rng.vec3(2.0 * amp);
    q[2] = rng.sym(heading);
    let mut q_d = rng.vec3(2.0 * amp);
    q_d[2] = rng.sym(heading);
    let mut v = rng.vec3(amp);
    let mut dq_d = rng.vec3(amp);
    let ddq_d = rng.vec3(3.0 * amp);
    if rng.below(20) == 0 {
        v = [0.0; 3];
        q_d = q;
        dq_d = [0.0; 3];
    }
    [q, v, q_d, dq_d, ddq_d]
}

#[derive(Debug, Default)]
struct Worst {
    /// Worst metric per compared quantity.
    tau: f64,
    terms: f64,
    errors: f64,
    phi: f64,
    weights: f64,
    w_norm: f64,
    inside_layer: usize,
    outside_layer: usize,
    s_zero: usize,
    bound_active: usize,
    /// Mean over the steps of max_i phi_i: shows the network term is exercised.
    mean_max_phi: f64,
}

fn rel(a: f64, r: f64, floor: f64) -> f64 {
    (a - r).abs() / r.abs().max(floor)
}

fn worst3(a: &Vector3<f64>, r: &[f64; 3]) -> f64 {
    (0..3).map(|i| rel(a[i], r[i], 1.0)).fold(0.0, f64::max)
}

fn run<const K: usize>(sc: &Scenario) -> Worst {
    let mut rng = Rng::new(sc.seed);
    let rc = cfg_of(sc, &mut rng);
    let mut ctrl = Controller::<f64, K>::new(config_of(&rc)).expect("valid config");
    // Random network in scaled input units: centers where the scaled inputs live, widths
    // from narrow to wide, initial weights inside w_max.
    let mut net = RawNet::random(&mut rng, K, 1.5, (1.0, 4.0), 1.0);
    let n0 = norm(&net.w.iter().flatten().copied().collect::<Vec<_>>());
    if n0 > 0.5 * rc.w_max {
        for row in net.w.iter_mut() {
            for x in row.iter_mut() {
                *x *= 0.5 * rc.w_max / n0;
            }
        }
    }
    net.install(&mut ctrl);

    let mut w = Worst::default();
    for step in 0..sc.steps {
        let raw = random_input(&mut rng, sc.heading, sc.amp);
        let dt = rng.range(1e-4, 0.02);
        let out = ctrl.step(&input_of::<f64>(&raw), dt);
        let r = ref_step(&rc, &mut net, &raw, dt);

        let ctx = || format!("{sc:?}, K = {K}, step {step}");
        let near_tie = (r.norm_before_bound - rc.w_max).abs() <= 1e-12 * rc.w_max;
        if !near_tie {
            let expected = if r.bound_active { Faults::WEIGHT_BOUND } else { Faults::empty() };
            assert_eq!(out.faults, expected, "{}", ctx());
        }
        assert_eq!(out.dt_used, dt, "{}", ctx());

        w.tau = w.tau.max(worst3(&out.tau, &r.tau));
        w.terms = w.terms.max(worst3(&out.network, &r.network));
        w.terms = w.terms.max(worst3(&out.feedback, &r.feedback));
        w.terms = w.terms.max(worst3(&out.robust, &r.robust));
        for (a, b) in [(&out.e, &r.e), (&out.de, &r.de), (&out.s, &r.s), (&out.s_b, &r.s_b)] {
            w.errors = w.errors.max(worst3(a, b));
        }
        for i in 0..K {
            w.phi = w.phi.max(rel(ctrl.phi()[i], r.phi[i], 1.0));
        }
        let rn = norm(&net.w.iter().flatten().copied().collect::<Vec<_>>());
        let floor = rn.max(1.0);
        for i in 0..K {
            for j in 0..3 {
                w.weights = w.weights.max(rel(ctrl.weights()[(i, j)], net.w[i][j], floor));
            }
        }
        w.w_norm = w.w_norm.max(rel(out.w_norm, rn, 1.0));
        w.w_norm = w.w_norm.max(rel(frobenius(ctrl.weights()), rn, 1.0));

        if r.nsb == 0.0 {
            w.s_zero += 1;
        } else if r.nsb > rc.delta {
            w.outside_layer += 1;
        } else {
            w.inside_layer += 1;
        }
        w.bound_active += r.bound_active as usize;
        w.mean_max_phi += r.phi.iter().copied().fold(0.0, f64::max) / sc.steps as f64;

        let worst = w.tau.max(w.terms).max(w.errors).max(w.phi).max(w.weights).max(w.w_norm);
        assert!(worst <= TOL, "{}: {w:?}", ctx());
    }
    assert!(w.mean_max_phi > 1e-3, "the network term must be exercised: {w:?}");
    eprintln!("K = {K}, {sc:?}: {w:?}");
    w
}

fn base(seed: u64) -> Scenario {
    Scenario {
        seed,
        steps: 1500,
        random_gains: false,
        delta: 0.05,
        w_max: f64::INFINITY,
        random_scale: false,
        heading: 10.0,
        amp: 1.0,
    }
}

#[test]
fn paper_gains_k25_unbounded_weights() {
    let w = run::<25>(&base(1));
    assert!(w.s_zero > 0 && w.outside_layer > 0);
    assert_eq!(w.bound_active, 0);
}

#[test]
fn paper_discontinuous_robust_term_delta_zero() {
    let w = run::<25>(&Scenario { delta: 0.0, random_gains: true, ..base(2) });
    assert_eq!(w.inside_layer, 0, "with delta = 0 there is no inside");
    assert!(w.s_zero > 0 && w.outside_layer > 0);
}

#[test]
fn boundary_layer_both_sides_and_active_weight_bound_k13() {
    let sc = Scenario { delta: 1.5, w_max: 4.0, random_gains: true, random_scale: true, amp: 0.5, ..base(3) };
    let w = run::<13>(&sc);
    assert!(w.inside_layer > 100 && w.outside_layer > 100, "{w:?}");
    assert!(w.bound_active > 100, "the bound of step 13 must be exercised: {w:?}");
}

#[test]
fn k5_below_one_block_with_weight_bound() {
    let sc = Scenario { delta: 1.0, w_max: 2.0, random_scale: true, amp: 0.5, heading: 4.0, ..base(4) };
    let w = run::<5>(&sc);
    assert!(w.inside_layer > 50 && w.outside_layer > 50, "{w:?}");
    assert!(w.bound_active > 100, "{w:?}");
}

#[test]
fn k100_random_everything() {
    let sc = Scenario { delta: 2.0, w_max: 8.0, random_gains: true, random_scale: true, amp: 0.5, ..base(5) };
    let w = run::<100>(&sc);
    assert!(w.inside_layer > 50 && w.outside_layer > 50, "{w:?}");
    assert!(w.bound_active > 0, "{w:?}");
}

#[test]
fn other_block_shapes_k1_k8_k16_k17() {
    let sc = |seed| Scenario { delta: 1.0, w_max: 3.0, random_gains: true, steps: 1000, ..base(seed) };
    run::<1>(&sc(6));
    run::<8>(&sc(7));
    run::<16>(&sc(8));
    run::<17>(&sc(9));
}

#[test]
fn headings_inside_the_interval_and_many_turns_out() {
    run::<25>(&Scenario { heading: PI, steps: 1000, ..base(10) });
    run::<25>(&Scenario { heading: 1000.0, steps: 1000, random_gains: true, ..base(11) });
}

// ---------------------------------------------------------------------------------
// f32 against f64.
// ---------------------------------------------------------------------------------

/// Same inputs, same network (all f32-representable, so both controllers see the very
/// same numbers), one step from the same weights: before every step the f64 weights are
/// rounded to f32 and written into the f32 controller.
///
/// Tolerance: `|a32 - a64| <= 2^-13 * max(|a64|, scale)`, with scale = `sum_i |W_ij|`
/// plus 1. Why: one step is a few tens of roundings of f32 (eps = 1.2e-7) in the
/// kinematics, the distance `||x - c||^2` and the update; the exponential turns a
/// relative error r of its argument `a` into `|a| r` of `phi`, and `|a| phi = |a|
/// exp(-|a|) <= 1/e`, so the network term's error is at most about `sum_i |W_ij|` times
/// a few eps. Heading entries up to 10 rad carry an absolute error of about 1e-6
/// before the wrap. 2^-13 (1.2e-4, about 1000 eps32) leaves a margin of about 10 over
/// the worst measured ratio, 1.1e-5 (printed with --nocapture); the weights after the
/// update agreed to 1.0e-7 of ||W||.
#[test]
fn f32_agrees_with_f64_within_f32_round_off() {
    const K: usize = 25;
    let tol = 2f64.powi(-13);
    let mut rng = Rng::new(20);
    let sc = Scenario { random_gains: true, random_scale: true, delta: 0.3, ..base(20) };
    // Round every number to f32 first, so that both controllers get identical values.
    let r32 = |x: f64| x as f32 as f64;
    let mut rc = cfg_of(&sc, &mut rng);
    for a in [&mut rc.kd, &mut rc.lam, &mut rc.gamma] {
        a.iter_mut().for_each(|x| *x = r32(*x));
    }
    rc.scale.iter_mut().for_each(|x| *x = r32(*x));
    (rc.zeta, rc.eps_n, rc.d_b) = (r32(rc.zeta), r32(rc.eps_n), r32(rc.d_b));
    let mut net = RawNet::random(&mut rng, K, 2.0, (0.5, 3.0), 1.0);
    net.c.iter_mut().flatten().for_each(|x| *x = r32(*x));
    net.sigma.iter_mut().for_each(|x| *x = r32(*x));
    net.w.iter_mut().flatten().for_each(|x| *x = r32(*x));

    let mut c64 = Controller::<f64, K>::new(config_of(&rc)).unwrap();
    let mut c32 = Controller::<f32, K>::new(config_of(&rc)).unwrap();
    net.install(&mut c64);
    net.install(&mut c32);

    let mut worst = 0.0f64;
    let mut worst_w = 0.0f64;
    for step in 0..1500 {
        let mut raw = random_input(&mut rng, 10.0, 1.0);
        raw.iter_mut().flatten().for_each(|x| *x = r32(*x));
        let dt = r32(rng.range(1e-4, 0.02));
        // Resynchronise: the f32 controller starts this step from the f64 weights, rounded.
        let w32 = c64.weights().map(|x| x as f32);
        c32.set_weights(&w32).unwrap();
        let w_start = w32.map(|x| x as f64);

        let o64 = c64.step(&input_of::<f64>(&raw), dt);
        let o32 = c32.step(&input_of::<f32>(&raw), dt as f32);
        assert_eq!(o32.faults, o64.faults, "step {step}");
        for j in 0..3 {
            let scale = 1.0 + (0..K).map(|i| w_start[(i, j)].abs()).sum::<f64>();
            for (a, b) in common::vectors(&o32).iter().zip(common::vectors(&o64).iter()) {
                let m = (a[j] as f64 - b[j]).abs() / b[j].abs().max(scale);
                worst = worst.max(m);
                assert!(m <= tol, "step {step}, entry {j}: {} vs {} ({m:e})", a[j], b[j]);
            }
        }
        // Updated weights: relative to the matrix norm.
        let n = frobenius(c64.weights()).max(1.0);
        for (a, b) in c32.weights().iter().zip(c64.weights().iter()) {
            let m = (*a as f64 - b).abs() / n;
            worst_w = worst_w.max(m);
            assert!(m <= tol, "step {step}: weight {a} vs {b}");
        }
    }
    eprintln!("f32 vs f64, one step from the same weights: worst {worst:e} (terms), {worst_w:e} (weights)");
}

/// The same comparison without resynchronising: over 1000 steps the f32 weights drift
/// from the f64 ones only by accumulated round-off. Each update adds a relative error
/// of a few eps32 and the update is a contraction (`1 - dt gamma zeta ||s|| <= 1`), so
/// the drift grows at most linearly: the bound is 1000 steps x 2^-20 (about 8 eps32).
#[test]
fn f32_free_run_drifts_only_by_round_off() {
    const K: usize = 13;
    let mut rng = Rng::new(21);
    let r32 = |x: f64| x as f32 as f64;
    let sc = Scenario { w_max: 30.0, delta: 0.5, ..base(21) };
    let rc = cfg_of(&sc, &mut rng);
    let mut net = RawNet::random(&mut rng, K, 2.0, (0.5, 3.0), 1.0);
    net.c.iter_mut().flatten().for_each(|x| *x = r32(*x));
    net.sigma.iter_mut().for_each(|x| *x = r32(*x));
    net.w.iter_mut().flatten().for_each(|x| *x = r32(*x) * 0.2);
    let mut c64 = Controller::<f64, K>::new(config_of(&rc)).unwrap();
    let mut c32 = Controller::<f32, K>::new(config_of(&rc)).unwrap();
    net.install(&mut c64);
    net.install(&mut c32);
    let steps = 1000;
    let mut worst = 0.0f64;
    for step in 0..steps {
        let mut raw = random_input(&mut rng, 10.0, 1.0);
        raw.iter_mut().flatten().for_each(|x| *x = r32(*x));
        let dt = r32(rng.range(1e-4, 0.02));
        c64.step(&input_of::<f64>(&raw), dt);
        c32.step(&input_of::<f32>(&raw), dt as f32);
        let n = frobenius(c64.weights()).max(1.0);
        let d = c32.weights().map(|x| x as f64) - c64.weights();
        let m = d.norm() / n;
        worst = worst.max(m);
        assert!(m <= (step + 1) as f64 * 2f64.powi(-20), "step {step}: drift {m:e}");
    }
    eprintln!("f32 free run, {steps} steps: worst weight drift {worst:e} of ||W||");
}

#[test]
fn the_reference_itself_matches_a_hand_computed_step() {
    // Guard against a reference that agrees with the implementation by sharing a
    // mistake: one step worked by hand. Heading 0 (J = I), v = 0, lam = 0.5, K = 1 with
    // the center on the input, so phi = 1; w = [1, 2, 3].
    // e = [1, 0, 0], de = dq_d = [0, 0.2, 0], s = [0.5, 0.2, 0], ||s|| = sqrt(0.29),
    // dq_r = [0.5, 0.2, 0], ddq_r = [0, 0.1, 0], v_r = dq_r, dv_r = ddq_r (dJ = 0).
    let rc = RefCfg {
        kd: [200.0, 200.0, 100.0],
        lam: [0.5; 3],
        gamma: [200.0, 200.0, 100.0],
        zeta: 0.01,
        eps_n: 0.5,
        d_b: 5.0,
        delta: 0.0,
        w_max: f64::INFINITY,
        scale: [1.0; INPUTS],
    };
    let mut x = [0.0; INPUTS];
    x[1] = 0.1; // dv_r
    x[3] = 0.5; // v_r
    x[4] = 0.2;
    let mut net = RawNet { c: vec![x], sigma: vec![1.0], w: vec![[1.0, 2.0, 3.0]] };
    let raw: Raw = [[0.0; 3], [0.0; 3], [1.0, 0.0, 0.0], [0.0, 0.2, 0.0], [0.0; 3]];
    let dt = 0.01;
    let mut ctrl = Controller::<f64, 1>::new(config_of(&rc)).unwrap();
    net.install(&mut ctrl);
    let r = ref_step(&rc, &mut net, &raw, dt);
    let out = ctrl.step(&input_of::<f64>(&raw), dt);

    let ns = 0.29f64.sqrt();
    let alpha = [5.5 * 0.5 / ns, 5.5 * 0.2 / ns, 0.0];
    let want_tau = [1.0 + 100.0 + alpha[0], 2.0 + 40.0 + alpha[1], 3.0];
    let a = 0.01 * ns; // zeta ||s||
    let want_w = [1.0 + dt * 200.0 * (0.5 - a), 2.0 + dt * 200.0 * (0.2 - 2.0 * a), 3.0 + dt * 100.0 * (-3.0 * a)];
    for i in 0..3 {
        assert!((r.tau[i] - want_tau[i]).abs() <= 1e-12 * want_tau[i].abs().max(1.0));
        assert!((out.tau[i] - want_tau[i]).abs() <= 1e-12 * want_tau[i].abs().max(1.0));
        assert!((net.w[0][i] - want_w[i]).abs() <= 1e-12);
        assert!((ctrl.weights()[(0, i)] - want_w[i]).abs() <= 1e-12);
    }
    assert_eq!(ctrl.phi()[0], 1.0);
}
