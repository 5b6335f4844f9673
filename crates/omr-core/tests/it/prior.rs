//! The prior network (NN-A) and the online one (NN-B): `Controller::from_prior`, the leak
//! toward the prior (control-law.md step 12 with `W_prior = W_A`), `reset_to_prior`,
//! `reset`, and the divergence monitor.
//!
//! Expected values are computed here in plain f64 from the inputs, the config and the
//! public centers, widths and weights: our own `J`, `std`'s `exp`, and step 12 written
//! as the document writes it, `W + dt (phi s_b^T - zeta ||s|| (W - W_prior)) diag(gamma)`,
//! from the weights the controller held before the step. Step counts of the divergence
//! monitor are counted here, not derived from the controller's clock.
//!
//! Metric for the weights: per entry, `|got - want| <= 1e-12 * m`, `m` the sum of the
//! magnitudes of the terms of that entry's update (`|w| + dt gamma (phi S + zeta S (|w| +
//! |w_prior|))`, `S = || |de| + |lambda e| ||` the size of what `s` is summed from), i.e.
//! relative to what was added up.

use crate::common;

use common::{RawNet, Rng, f3, frobenius, input_of, norm3 as norm, to_body, to_world};
use omr_core::nalgebra::{SMatrix, Vector3};
use omr_core::{Config, ConfigError, Controller, Divergence, Faults, INPUTS, Input, Network, PdAssist, Real};

const TOL: f64 = 1e-12;

// ---------------------------------------------------------------------------------
// The reference.
// ---------------------------------------------------------------------------------

/// What the adaptive law needs from one step: steps 1-7 and 9.
#[derive(Debug)]
struct Law {
    phi: Vec<f64>,
    s_b: [f64; 3],
    ns: f64,
    /// `|| |de| + |lambda e| ||`: the size of what `s` was summed from.
    s_mag: f64,
}

fn law<T: Real, const K: usize>(cfg: &Config<T>, net: &Network<T, K>, inp: &Input<T>) -> Law {
    let (q, v, q_d, dq_d, ddq_d) = (f3(&inp.q), f3(&inp.v), f3(&inp.q_d), f3(&inp.dq_d), f3(&inp.ddq_d));
    let lam = f3(&cfg.lam);
    let mut e: [f64; 3] = std::array::from_fn(|i| q_d[i] - q[i]);
    e[2] = e[2].sin().atan2(e[2].cos());
    let jv = to_world(q[2], v);
    let de: [f64; 3] = std::array::from_fn(|i| dq_d[i] - jv[i]);
    let s: [f64; 3] = std::array::from_fn(|i| de[i] + lam[i] * e[i]);
    let v_r = to_body(q[2], std::array::from_fn(|i| dq_d[i] + lam[i] * e[i]));
    let ddq_r: [f64; 3] = std::array::from_fn(|i| ddq_d[i] + lam[i] * de[i]);
    let (sn, cs, w) = (q[2].sin(), q[2].cos(), v[2]);
    let dj_vr = [w * (-sn * v_r[0] - cs * v_r[1]), w * (cs * v_r[0] - sn * v_r[1]), 0.0];
    let dv_r = to_body(q[2], std::array::from_fn(|i| ddq_r[i] - dj_vr[i]));
    let mut x = [0.0; INPUTS];
    x[..3].copy_from_slice(&dv_r);
    x[3..6].copy_from_slice(&v_r);
    x[6..9].copy_from_slice(&v);
    x[9..].copy_from_slice(&q);
    for (xk, sk) in x.iter_mut().zip(cfg.input_scale.iter()) {
        *xk *= sk.to_f64();
    }
    let phi = (0..K)
        .map(|i| {
            let d2: f64 = (0..INPUTS).map(|j| (x[j] - net.centers()[(i, j)].to_f64()).powi(2)).sum();
            let sigma = net.widths()[i].to_f64();
            (-d2 / (2.0 * sigma * sigma)).exp()
        })
        .collect();
    let s_mag = norm(std::array::from_fn(|i| de[i].abs() + (lam[i] * e[i]).abs()));
    Law { phi, s_b: to_body(q[2], s), ns: norm(s), s_mag }
}

/// Step 12 as written in control-law.md, entry by entry: the new weights and, per entry,
/// the sum of the magnitudes of its terms.
fn step12<T: Real, const K: usize>(
    cfg: &Config<T>,
    w: &SMatrix<T, K, 3>,
    w_prior: &SMatrix<T, K, 3>,
    l: &Law,
    dt: f64,
) -> (Vec<[f64; 3]>, Vec<[f64; 3]>) {
    let (gamma, zeta) = (f3(&cfg.gamma), cfg.zeta.to_f64());
    let mut new = vec![[0.0; 3]; K];
    let mut mag = vec![[0.0; 3]; K];
    for i in 0..K {
        for j in 0..3 {
            let (wij, pij) = (w[(i, j)].to_f64(), w_prior[(i, j)].to_f64());
            new[i][j] = wij + dt * (l.phi[i] * l.s_b[j] - zeta * l.ns * (wij - pij)) * gamma[j];
            mag[i][j] = wij.abs() + dt * gamma[j] * (l.phi[i] * l.s_mag + zeta * l.s_mag * (wij.abs() + pij.abs()));
        }
    }
    (new, mag)
}

fn bits<T: Real>(x: impl IntoIterator<Item = T>) -> Vec<u64> {
    x.into_iter().map(|v| v.to_f64().to_bits()).collect()
}

fn net_bits<T: Real, const K: usize>(n: &Network<T, K>) -> Vec<u64> {
    let mut v = bits(n.centers().iter().copied());
    v.extend(bits(n.widths().iter().copied()));
    v.extend(bits(n.weights().iter().copied()));
    v
}

/// Every output field and the whole observable state, as bits.
fn everything<T: Real, const K: usize>(c: &Controller<T, K>, o: &omr_core::Output<T>) -> Vec<u64> {
    let mut v = Vec::new();
    for x in [&o.tau, &o.network, &o.feedback, &o.robust, &o.pd, &o.e, &o.de, &o.s, &o.s_b] {
        v.extend(bits(x.iter().copied()));
    }
    v.extend(bits([o.w_norm, o.dt_used, c.weight_norm(), c.elapsed()]));
    v.push(u64::from(o.faults.bits()));
    v.extend(net_bits(c.network()));
    v.extend(bits(c.phi().iter().copied()));
    v
}

// ---------------------------------------------------------------------------------
// Set-up.
// ---------------------------------------------------------------------------------

/// Paper gains with a strong leak (so the leak is visible in every update), random
/// adaptation gains and input scale, no bound, no PD, no monitor.
fn config<T: Real>(rng: &mut Rng, leak_to_prior: bool) -> Config<T> {
    let mut cfg = Config::<T>::paper();
    cfg.leak_to_prior = leak_to_prior;
    cfg.zeta = T::of(rng.range(0.2, 1.0));
    for g in cfg.gamma.iter_mut() {
        *g = T::of(rng.range(50.0, 300.0));
    }
    for s in cfg.input_scale.iter_mut() {
        *s = T::of(rng.range(0.5, 1.5));
    }
    cfg
}

/// A random prior network, made through the public setters of a scratch controller.
fn random_prior<T: Real, const K: usize>(rng: &mut Rng, weight: f64) -> Network<T, K> {
    let mut scratch = Controller::<T, K>::new(Config::paper()).unwrap();
    RawNet::random(rng, K, 1.0, (0.8, 2.0), weight).install(&mut scratch);
    scratch.network().clone()
}

fn random_input<T: Real>(rng: &mut Rng) -> Input<T> {
    let q = [rng.sym(1.0), rng.sym(1.0), rng.sym(3.0)];
    let q_d = [q[0] + rng.sym(0.3), q[1] + rng.sym(0.3), q[2] + rng.sym(0.5)];
    input_of(&[q, rng.vec3(0.5), q_d, rng.vec3(0.5), rng.vec3(0.5)])
}

// ---------------------------------------------------------------------------------
// The leak.
// ---------------------------------------------------------------------------------

/// Random steps from a random prior: the update is step 12 with `W_prior = W_A` (with
/// `leak_to_prior`) or `W_prior = 0` (without), from the controller's previous weights;
/// the other hypothesis is refuted at least once by a wide margin, so the test tells them
/// apart. `phi` (public accessor, after the step) and the network term match ours, and
/// the prior never changes.
fn update_is_step_12<T: Real, const K: usize>(seed: u64, leak_to_prior: bool, tol: f64) {
    let mut rng = Rng::new(seed);
    let cfg = config::<T>(&mut rng, leak_to_prior);
    let a = random_prior::<T, K>(&mut rng, 5.0);
    let mut c = Controller::from_prior(cfg, a.clone()).unwrap();
    assert_eq!(net_bits(c.network()), net_bits(&a), "B starts as a copy of A");
    assert_eq!(c.prior(), &a);
    let fa = frobenius(a.weights());
    assert!((c.weight_norm().to_f64() - fa).abs() <= 4.0 * T::EPS.to_f64() * fa);
    let zero = SMatrix::<T, K, 3>::zeros();
    let mut refuted = 0.0f64;
    for n in 0..400 {
        let inp = random_input::<T>(&mut rng);
        let dt = T::of(rng.range(0.5e-3, 2e-3));
        let w_old = *c.weights();
        let l = law(c.config(), c.network(), &inp);
        let target = if leak_to_prior { a.weights() } else { &zero };
        let other = if leak_to_prior { &zero } else { a.weights() };
        let (want, mag) = step12(c.config(), &w_old, target, &l, dt.to_f64());
        let (alt, _) = step12(c.config(), &w_old, other, &l, dt.to_f64());
        let out = c.step(&inp, dt);
        assert_eq!(out.faults, Faults::empty(), "step {n}");
        for i in 0..K {
            let p = c.phi()[i].to_f64();
            assert!((p - l.phi[i]).abs() <= tol * (l.phi[i] + 1e-9), "step {n} phi[{i}]: {p} vs {}", l.phi[i]);
            for j in 0..3 {
                let got = c.weights()[(i, j)].to_f64();
                let err = (got - want[i][j]).abs();
                assert!(err <= tol * mag[i][j], "step {n} w[{i}][{j}]: {got} vs {} (|err| {err:e})", want[i][j]);
                refuted = refuted.max((got - alt[i][j]).abs() / (tol * mag[i][j]));
            }
        }
        for j in 0..3 {
            let f: f64 = (0..K).map(|i| w_old[(i, j)].to_f64() * l.phi[i]).sum();
            let m: f64 = (0..K).map(|i| (w_old[(i, j)].to_f64() * l.phi[i]).abs()).sum();
            assert!((out.network[j].to_f64() - f).abs() <= tol * m + tol, "step {n} network[{j}]");
        }
        assert_eq!(net_bits(c.prior()), net_bits(&a), "step {n}: the prior is never adapted");
    }
    assert!(refuted > 1e3, "the leak target is visible in the updates: {refuted}");
    assert_ne!(net_bits(c.network()), net_bits(&a), "B moved away from A");
}

#[test]
fn leak_to_prior_is_step_12_with_w_prior_a() {
    update_is_step_12::<f64, 13>(1, true, TOL);
    update_is_step_12::<f64, 25>(2, true, TOL);
    update_is_step_12::<f32, 25>(3, true, 2e-5);
}

#[test]
fn without_leak_to_prior_it_leaks_toward_zero() {
    update_is_step_12::<f64, 13>(4, false, TOL);
    update_is_step_12::<f64, 25>(5, false, TOL);
    update_is_step_12::<f32, 25>(6, false, 2e-5);
}

/// Far from every center `phi` is exactly 0 and step 12 is pure leak: per output column
/// `W_n - W_prior = (1 - c_j)^n (W_0 - W_prior)` with `c_j = dt gamma_j zeta ||s||`, so B
/// relaxes geometrically to A with `leak_to_prior` and to zero without, in closed form.
#[test]
fn far_from_the_centers_b_relaxes_to_a_or_to_zero() {
    for leak_to_prior in [true, false] {
        let mut rng = Rng::new(7);
        let cfg = Config { zeta: 0.5, gamma: Vector3::new(100.0, 150.0, 200.0), ..config(&mut rng, leak_to_prior) };
        let a = random_prior::<f64, 25>(&mut rng, 5.0);
        let mut c = Controller::from_prior(cfg, a.clone()).unwrap();
        for _ in 0..200 {
            c.step(&random_input(&mut rng), 2e-3);
        }
        let w0 = *c.weights();
        let far = input_of(&[[1e3, -1e3, 0.3], [0.0; 3], [1e3 + 0.5, -1e3 - 0.3, 0.5], [0.2, 0.0, 0.0], [0.0; 3]]);
        let l = law(&cfg, c.network(), &far);
        assert!(l.phi.iter().all(|&p| p == 0.0), "far: {:?}", l.phi);
        let (n, dt) = (5, 0.01);
        for _ in 0..n {
            c.step(&far, dt);
        }
        assert!(c.phi().iter().all(|&p| p == 0.0));
        let mut moved = 0.0f64;
        for j in 0..3 {
            let cj = dt * cfg.gamma[j] * cfg.zeta * l.ns;
            let k = (1.0 - cj).powi(n);
            assert!(k < 0.5 && k > 1e-6, "a visible, incomplete relaxation: {k}");
            for i in 0..25 {
                let p = if leak_to_prior { a.weights()[(i, j)] } else { 0.0 };
                let want = p + k * (w0[(i, j)] - p);
                let got = c.weights()[(i, j)];
                let scale = w0[(i, j)].abs() + a.weights()[(i, j)].abs();
                assert!(
                    (got - want).abs() <= TOL * f64::from(n) * scale,
                    "leak {leak_to_prior} w[{i}][{j}]: {got} vs {want}"
                );
                moved = moved.max((w0[(i, j)] - got).abs());
            }
        }
        assert!(moved > 0.01, "the weights moved: {moved}");
    }
}

// ---------------------------------------------------------------------------------
// from_prior's refusals.
// ---------------------------------------------------------------------------------

/// A prior whose `||W_A||_F` (ours, exact to an ulp) exceeds `w_max` is refused naming
/// `w_max`; one within it is taken. An invalid config is refused naming its field, and
/// is checked before the prior.
#[test]
fn from_prior_refuses_a_prior_above_w_max_and_an_invalid_config() {
    type E = ConfigError;
    let mut rng = Rng::new(8);
    let a = random_prior::<f64, 25>(&mut rng, 5.0);
    let fa = frobenius(a.weights());
    assert!(fa > 10.0);
    let cfg = |w_max| Config { w_max, ..Config::<f64>::improved() };
    let r = Controller::from_prior(cfg(fa * (1.0 - 1e-9)), a.clone());
    assert_eq!(r.as_ref().map(|_| ()).unwrap_err(), &E::OutOfRange { field: "w_max" });
    assert_eq!(r.unwrap_err().field(), "w_max");
    assert!(Controller::from_prior(cfg(fa / 2.0), a.clone()).is_err());
    let ok = Controller::from_prior(cfg(fa * (1.0 + 1e-9)), a.clone()).unwrap();
    assert_eq!(net_bits(ok.network()), net_bits(&a));
    assert!(Controller::from_prior(cfg(f64::INFINITY), a.clone()).is_ok());

    let base = Config::<f64>::improved();
    let div = base.divergence.unwrap();
    let bad: [(Config<f64>, E); 11] = [
        (Config { kd: Vector3::new(-1.0, 0.0, 0.0), ..base }, E::Negative { field: "kd" }),
        (Config { zeta: f64::NAN, ..base }, E::NotFinite { field: "zeta" }),
        (Config { w_max: f64::NAN, ..base }, E::NotFinite { field: "w_max" }),
        (Config { width: 0.0, ..base }, E::NotPositive { field: "width" }),
        (
            Config { pd: Some(PdAssist { fade: 0.0, ..PdAssist::default() }), ..base },
            E::NotPositive { field: "pd.fade" },
        ),
        (
            Config { divergence: Some(Divergence { s_bound: 0.0, ..div }), ..base },
            E::NotPositive { field: "divergence.s_bound" },
        ),
        (
            Config { divergence: Some(Divergence { s_bound: f64::INFINITY, ..div }), ..base },
            E::NotFinite { field: "divergence.s_bound" },
        ),
        (
            Config { divergence: Some(Divergence { s_bound: -1.0, ..div }), ..base },
            E::Negative { field: "divergence.s_bound" },
        ),
        (
            Config { divergence: Some(Divergence { window: 0.0, ..div }), ..base },
            E::NotPositive { field: "divergence.window" },
        ),
        (
            Config { divergence: Some(Divergence { window: f64::NAN, ..div }), ..base },
            E::NotFinite { field: "divergence.window" },
        ),
        (
            Config { divergence: Some(Divergence { window: -0.5, ..div }), ..base },
            E::Negative { field: "divergence.window" },
        ),
    ];
    for (cfg, err) in bad {
        assert_eq!(cfg.validate(), Err(err));
        assert_eq!(Controller::<f64, 25>::new(cfg).err(), Some(err));
        assert_eq!(Controller::from_prior(cfg, a.clone()).err(), Some(err));
        // The config is named even when the prior is also out of bounds.
        let small = if err.field() == "w_max" { cfg } else { Config { w_max: 1.0, ..cfg } };
        assert_eq!(Controller::from_prior(small, a.clone()).err(), Some(err));
    }
    // The monitor's defaults are the documented ones.
    assert_eq!((div.s_bound, div.window), (1.0, 0.5));
    assert_eq!(Config::<f64>::paper().divergence, None);
    assert!(!Config::<f64>::paper().leak_to_prior && base.leak_to_prior);
}

// ---------------------------------------------------------------------------------
// Resets.
// ---------------------------------------------------------------------------------

/// Held inputs: `||s||` well above 1, and well below it (near the centers, so the
/// weights keep moving).
fn high<T: Real>() -> Input<T> {
    input_of(&[[0.2, -0.1, 0.3], [0.3, -0.2, 0.1], [0.5, -0.3, 0.4], [-1.2, 0.8, 0.3], [0.1, 0.0, 0.0]])
}

fn low<T: Real>() -> Input<T> {
    input_of(&[[0.2, -0.1, 0.3], [0.1, 0.0, 0.05], [0.25, -0.08, 0.31], [0.1, 0.05, 0.0], [0.0; 3]])
}

/// `reset_to_prior` makes B bit-identical to A (centers, widths, weights), zeroes `phi`,
/// restores `||W||`, keeps the clock, restarts the monitor; from then on the adaptation is
/// bit-identical to a fresh `from_prior` controller's (the PD term differs: its clock
/// kept running).
#[test]
fn reset_to_prior_restores_b_bit_identically() {
    let mut rng = Rng::new(9);
    let mut cfg = config::<f64>(&mut rng, true);
    cfg.pd = Some(PdAssist { fade: 0.05, ..PdAssist::default() });
    cfg.divergence = Some(Divergence { s_bound: 1.0, window: 0.1 });
    let a = random_prior::<f64, 25>(&mut rng, 5.0);
    let mut c = Controller::from_prior(cfg, a.clone()).unwrap();
    for _ in 0..300 {
        c.step(&low(), 1e-3);
        c.step(&random_input(&mut rng), 1e-3);
    }
    // The monitor 60 steps into its 100-step window.
    for _ in 0..60 {
        assert!(!c.step(&high(), 1e-3).faults.contains(Faults::PRIOR_RESET));
    }
    assert_ne!(net_bits(c.network()), net_bits(&a));
    let t = c.elapsed();
    assert!(t > 0.6);
    c.reset_to_prior();
    let fresh = Controller::from_prior(cfg, a.clone()).unwrap();
    assert_eq!(net_bits(c.network()), net_bits(&a));
    assert_eq!(net_bits(c.network()), net_bits(fresh.network()));
    assert_eq!(net_bits(c.prior()), net_bits(&a));
    assert!(c.phi().iter().all(|p| p.to_bits() == 0));
    assert_eq!(c.weight_norm().to_bits(), fresh.weight_norm().to_bits());
    assert_eq!(c.elapsed().to_bits(), t.to_bits(), "the clock keeps running");
    let mut fresh = fresh;
    for n in 0..150 {
        let inp = if n < 120 { high() } else { random_input(&mut rng) };
        let (x, y) = (c.step(&inp, 1e-3), fresh.step(&inp, 1e-3));
        assert_eq!(x.faults, y.faults, "step {n}: the monitor restarted");
        assert_eq!(x.faults.contains(Faults::PRIOR_RESET), n == 99, "step {n}");
        assert_eq!(bits(x.network.iter().copied()), bits(y.network.iter().copied()), "step {n}");
        assert_eq!(net_bits(c.network()), net_bits(fresh.network()), "step {n}");
        assert_eq!(bits([x.w_norm]), bits([y.w_norm]), "step {n}");
        assert!(x.pd.iter().all(|&p| p == 0.0), "step {n}: faded long ago");
        if !(45..=55).contains(&n) {
            assert_eq!(y.pd.iter().any(|&p| p != 0.0), n < 45, "step {n}: the fresh clock");
        }
    }
}

/// `reset` is `reset_to_prior` plus a zero clock: afterwards the controller is
/// indistinguishable, bit for bit and output for output, from a fresh one; for a
/// controller from `new` that means zero weights on the initial centers.
#[test]
fn reset_also_zeroes_elapsed() {
    let mut rng = Rng::new(10);
    let mut cfg = config::<f64>(&mut rng, true);
    cfg.pd = Some(PdAssist { fade: 0.2, ..PdAssist::default() });
    cfg.divergence = Some(Divergence { s_bound: 1.0, window: 0.1 });
    let a = random_prior::<f64, 13>(&mut rng, 5.0);
    let from_a = Controller::from_prior(cfg, a.clone()).unwrap();
    let from_zero = Controller::<f64, 13>::new(cfg).unwrap();
    for fresh in [from_a, from_zero] {
        let mut c = fresh.clone();
        for _ in 0..300 {
            c.step(&random_input(&mut rng), 1.5e-3);
        }
        for _ in 0..90 {
            c.step(&high(), 1e-3);
        }
        assert!(c.elapsed() > 0.5);
        c.reset();
        assert_eq!(c.elapsed().to_bits(), 0);
        assert_eq!(net_bits(c.network()), net_bits(fresh.network()));
        let mut fresh = fresh;
        let mut trips = 0;
        for n in 0..400 {
            let inp = if n % 200 < 150 { high() } else { random_input(&mut rng) };
            let dt = if n % 17 == 0 { 2e-3 } else { 1e-3 };
            let (x, y) = (c.step(&inp, dt), fresh.step(&inp, dt));
            assert_eq!(everything(&c, &x), everything(&fresh, &y), "step {n}");
            trips += usize::from(x.faults.contains(Faults::PRIOR_RESET));
        }
        assert!(trips > 0, "the monitor's restart was exercised");
    }
    let mut c = Controller::<f64, 13>::new(cfg).unwrap();
    for _ in 0..100 {
        c.step(&random_input(&mut rng), 1e-3);
    }
    assert!(c.weight_norm() > 0.0);
    c.reset();
    assert!(c.weights().iter().all(|w| w.to_bits() == 0));
    assert_eq!(c.centers(), Controller::<f64, 13>::new(cfg).unwrap().centers());
}

// ---------------------------------------------------------------------------------
// The divergence monitor.
// ---------------------------------------------------------------------------------

/// With `||s||` held above `s_bound`, `PRIOR_RESET` appears at exactly the `n`-th step,
/// `n = window / dt` counted here (cases where that is an integer), and at no other; the
/// trip step's wrench still uses B's weights, right after it B is A bit for bit and the
/// next network term is A's; the timer restarts so the next trip is `n` steps later.
/// Dipping to `||s|| <= s_bound` (equality included) restarts it; a refused step
/// neither counts nor restarts it.
fn monitor_trips_on_time<T: Real, const K: usize>(dt: f64, window: f64, tol: f64) {
    let n = (window / dt).round() as usize;
    assert!((n as f64 * dt - window).abs() < 1e-12, "an integer number of steps");
    let mut rng = Rng::new(11);
    let mut cfg = config::<T>(&mut rng, true);
    cfg.divergence = Some(Divergence { s_bound: T::one(), window: T::of(window) });
    let a = random_prior::<T, K>(&mut rng, 5.0);
    let a_bits = net_bits(&a);
    let mut c = Controller::from_prior(cfg, a.clone()).unwrap();
    let dt_t = T::of(dt);
    let (hi, lo) = (high::<T>(), low::<T>());
    let l_hi = law(&cfg, &a, &hi);
    assert!(l_hi.ns > 1.5, "held above the bound: {}", l_hi.ns);
    assert!(law(&cfg, &a, &lo).ns < 0.5);
    assert!(l_hi.phi.iter().cloned().fold(0.0, f64::max) > 0.1, "near the centers: the weights move");
    let tripped = |c: &mut Controller<T, K>, inp: &Input<T>| c.step(inp, dt_t).faults.contains(Faults::PRIOR_RESET);
    for _ in 0..10 {
        assert!(!tripped(&mut c, &lo));
    }
    // Three full windows in a row.
    for round in 0..3 {
        for k in 1..=n {
            let w_old = *c.weights();
            let out = c.step(&hi, dt_t);
            let trip = out.faults.contains(Faults::PRIOR_RESET);
            assert_eq!(trip, k == n, "round {round}, step {k} of {n}: {:?}", out.faults);
            assert!(!out.faults.is_rejected());
            if k == n {
                // This step's wrench came from B before the reset.
                let want: f64 = (0..K).map(|i| w_old[(i, 0)].to_f64() * l_hi.phi[i]).sum();
                let m: f64 = (0..K).map(|i| (w_old[(i, 0)].to_f64() * l_hi.phi[i]).abs()).sum();
                assert!((out.network[0].to_f64() - want).abs() <= tol * m + tol);
                assert_eq!(net_bits(c.network()), a_bits, "right after the trip B is A");
                assert_eq!(bits([out.w_norm]), bits([c.weight_norm()]));
                assert_eq!(
                    bits([c.weight_norm()]),
                    bits([Controller::from_prior(cfg, a.clone()).unwrap().weight_norm()])
                );
            } else if k > 1 {
                assert_ne!(net_bits(c.network()), a_bits, "round {round}, step {k}: B adapts between trips");
            }
        }
        // Right after a trip the network term is A's.
        let out = c.step(&lo, dt_t);
        let l_lo = law(&cfg, &a, &lo);
        let want: f64 = (0..K).map(|i| a.weights()[(i, 1)].to_f64() * l_lo.phi[i]).sum();
        let m: f64 = (0..K).map(|i| (a.weights()[(i, 1)].to_f64() * l_lo.phi[i]).abs()).sum();
        assert!((out.network[1].to_f64() - want).abs() <= tol * m + tol);
    }
    // A dip below the bound restarts the timer.
    let at_bound = input_of::<T>(&[[0.0; 3], [0.0; 3], [0.0; 3], [1.0, 0.0, 0.0], [0.0; 3]]);
    assert_eq!(law(&cfg, &a, &at_bound).ns, 1.0);
    for dip in [lo, at_bound] {
        for _ in 1..n {
            assert!(!tripped(&mut c, &hi));
        }
        assert!(!tripped(&mut c, &dip), "||s|| <= s_bound is not above it");
        for k in 1..n {
            assert!(!tripped(&mut c, &hi), "step {k} after the dip: the timer restarted");
        }
        assert!(tripped(&mut c, &hi), "n steps after the dip");
    }
    // Refused steps neither count nor restart.
    let mut nan = hi;
    nan.v[1] = T::of(f64::NAN);
    for _ in 1..n {
        assert!(!tripped(&mut c, &hi));
        assert!(c.step(&nan, dt_t).faults.is_rejected());
        assert!(c.step(&hi, T::zero()).faults.is_rejected());
    }
    assert!(tripped(&mut c, &hi), "the n-th accepted step above the bound");
}

#[test]
fn monitor_trips_on_time_f64() {
    monitor_trips_on_time::<f64, 13>(1.0 / 1024.0, 0.25, TOL);
    monitor_trips_on_time::<f64, 25>(1e-3, 0.5, TOL);
    monitor_trips_on_time::<f64, 25>(1e-3, 0.1, TOL);
    monitor_trips_on_time::<f64, 8>(2e-3, 0.3, TOL);
}

#[test]
fn monitor_trips_on_time_f32() {
    monitor_trips_on_time::<f32, 25>(1.0 / 1024.0, 0.25, 2e-5);
    monitor_trips_on_time::<f32, 13>(1e-3, 0.1, 2e-5);
    monitor_trips_on_time::<f32, 25>(2e-3, 0.5, 2e-5);
}

/// Regression: the monitor once compared a plain running sum of `dt` with `window`, and
/// the sum's round-off fell below the window for ordinary values, so it tripped one step
/// late: f64 at 1 ms with a 2 s window (2001 steps), f64 at 0.5 ms with 1 s (2001), and
/// f32 at 1 ms with the *default* 0.5 s window (501), 1 s (1001), f32 at 0.5 ms with
/// 0.5 s (1001). It now trips at the step whose end is nearest the window.
#[test]
fn monitor_trips_on_time_despite_round_off() {
    let cases: [(&str, fn()); 5] = [
        ("f64, 1 ms, 2 s", || monitor_trips_on_time::<f64, 8>(1e-3, 2.0, TOL)),
        ("f64, 0.5 ms, 1 s", || monitor_trips_on_time::<f64, 8>(5e-4, 1.0, TOL)),
        ("f32, 1 ms, 0.5 s", || monitor_trips_on_time::<f32, 8>(1e-3, 0.5, 2e-5)),
        ("f32, 1 ms, 1 s", || monitor_trips_on_time::<f32, 8>(1e-3, 1.0, 2e-5)),
        ("f32, 0.5 ms, 0.5 s", || monitor_trips_on_time::<f32, 8>(5e-4, 0.5, 2e-5)),
    ];
    let late: Vec<&str> = cases.iter().filter(|(_, f)| std::panic::catch_unwind(f).is_err()).map(|c| c.0).collect();
    assert!(late.is_empty(), "late: {late:?}");
}
