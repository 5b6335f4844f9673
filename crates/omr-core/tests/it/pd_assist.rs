//! The parallel PD assist of the learning stage (control-law.md, "The improved parts"):
//! `pd = beta(t) J^T (kp e + kv de)` with `beta = (1 + cos(pi t / fade)) / 2` for
//! `t < fade` and 0 after, `t` the sum of the `dt` of the accepted steps before this one,
//! and `tau = network + feedback + robust + pd`.
//!
//! Every expected value is computed here in plain f64 (our own `J`, `std`'s `exp`, `cos`,
//! `sin`, `atan2`) from the inputs, the gains and the network's public centers, widths and
//! weights, before the step runs; the fade clock `t` is summed here too.
//!
//! Metric: `|got - want| <= tol * scale`, `scale` the sum of the magnitudes of what was
//! added up (so cancellation is compared absolutely at the size of its summands); for
//! `pd` an absolute `8 eps (|kp e| + |kv de|)` is added, because `1 + cos(x)` near the
//! end of the fade carries an absolute round-off of an ulp of 1 whatever the `cos`.

use crate::common;

use common::{RawNet, Rng, f3, input_of, norm3 as norm, to_body, to_world};
use omr_core::nalgebra::Vector3;
use omr_core::{Config, ConfigError, Controller, DtPolicy, Faults, INPUTS, Input, Output, PdAssist, Real};
use std::f64::consts::PI;

// ---------------------------------------------------------------------------------
// The reference.
// ---------------------------------------------------------------------------------

/// One step's terms as the law defines them, with the scales to compare them at.
#[derive(Debug)]
struct Want {
    network: [f64; 3],
    feedback: [f64; 3],
    robust: [f64; 3],
    pd: [f64; 3],
    tau: [f64; 3],
    beta: f64,
    /// `|kp e| + |kv de|` (body frame has the same norm).
    pd_mag: f64,
    /// Sum of the magnitudes of everything in `tau`.
    tau_mag: f64,
}

/// The step the controller is about to take, at fade time `t`, from its current weights.
fn want<T: Real, const K: usize>(c: &Controller<T, K>, inp: &Input<T>, t: f64) -> Want {
    let cfg = c.config();
    let g = |v: &Vector3<T>| f3(v);
    let (q, v, q_d, dq_d, ddq_d) = (g(&inp.q), g(&inp.v), g(&inp.q_d), g(&inp.dq_d), g(&inp.ddq_d));
    let (kd, lam) = (g(&cfg.kd), g(&cfg.lam));
    let mut e = [q_d[0] - q[0], q_d[1] - q[1], q_d[2] - q[2]];
    e[2] = e[2].sin().atan2(e[2].cos());
    let jv = to_world(q[2], v);
    let de: [f64; 3] = std::array::from_fn(|i| dq_d[i] - jv[i]);
    let s: [f64; 3] = std::array::from_fn(|i| de[i] + lam[i] * e[i]);
    let s_mag: [f64; 3] = std::array::from_fn(|i| de[i].abs() + (lam[i] * e[i]).abs());
    let dq_r: [f64; 3] = std::array::from_fn(|i| dq_d[i] + lam[i] * e[i]);
    let ddq_r: [f64; 3] = std::array::from_fn(|i| ddq_d[i] + lam[i] * de[i]);
    let v_r = to_body(q[2], dq_r);
    let (sn, cs) = (q[2].sin(), q[2].cos());
    let w = v[2];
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
    let (mut network, mut net_mag) = ([0.0; 3], 0.0);
    for i in 0..K {
        let d2: f64 = (0..INPUTS).map(|j| (x[j] - c.centers()[(i, j)].to_f64()).powi(2)).sum();
        let sigma = c.widths()[i].to_f64();
        let phi = (-d2 / (2.0 * sigma * sigma)).exp();
        for k in 0..3 {
            let w = c.weights()[(i, k)].to_f64();
            network[k] += w * phi;
            net_mag += (w * phi).abs();
        }
    }
    let s_b = to_body(q[2], s);
    let feedback = to_body(q[2], std::array::from_fn(|i| kd[i] * s[i]));
    let fb_mag: f64 = (0..3).map(|i| kd[i] * s_mag[i]).sum();
    let nsb = norm(s_b);
    let (eps_n, d_b, delta) = (cfg.eps_n.to_f64(), cfg.d_b.to_f64(), cfg.boundary_layer.to_f64());
    let robust = if nsb == 0.0 { [0.0; 3] } else { s_b.map(|x| (eps_n + d_b) * x / nsb.max(delta)) };
    let (pd, beta, pd_mag) = match &cfg.pd {
        None => ([0.0; 3], 0.0, 0.0),
        Some(p) => {
            let (kp, kv, fade) = (g(&p.kp), g(&p.kv), p.fade.to_f64());
            let beta = if t < fade { (1.0 + (PI * t / fade).cos()) / 2.0 } else { 0.0 };
            let raw: [f64; 3] = std::array::from_fn(|i| kp[i] * e[i] + kv[i] * de[i]);
            let mag: f64 = (0..3).map(|i| (kp[i] * e[i]).abs() + (kv[i] * de[i]).abs()).sum();
            (to_body(q[2], raw).map(|x| beta * x), beta, mag)
        }
    };
    let tau = std::array::from_fn(|i| network[i] + feedback[i] + robust[i] + pd[i]);
    let tau_mag = net_mag + fb_mag + (eps_n + d_b) + beta * pd_mag;
    Want { network, feedback, robust, pd, tau, beta, pd_mag, tau_mag }
}

fn close(got: [f64; 3], want: [f64; 3], tol: f64, what: &str) {
    for k in 0..3 {
        let err = (got[k] - want[k]).abs();
        assert!(err <= tol, "{what}[{k}]: got {got:?} want {want:?} (|err| {err:e} > {tol:e})");
    }
}

/// A random input near the network's centers, with a visible tracking error.
fn random_input<T: Real>(rng: &mut Rng) -> Input<T> {
    let q = [rng.sym(1.0), rng.sym(1.0), rng.sym(3.0)];
    let q_d = [q[0] + rng.sym(0.3), q[1] + rng.sym(0.3), q[2] + rng.sym(0.5)];
    input_of(&[q, rng.vec3(0.5), q_d, rng.vec3(0.5), rng.vec3(0.5)])
}

fn pd_config<T: Real>(rng: &mut Rng, fade: f64) -> Config<T> {
    let mut cfg = Config::<T>::paper();
    for s in cfg.input_scale.iter_mut() {
        *s = T::of(rng.range(0.5, 1.5));
    }
    let kp = rng.vec3(1.0).map(|x| 300.0 + 200.0 * x);
    let kv = rng.vec3(1.0).map(|x| 80.0 + 40.0 * x);
    let t = T::of;
    cfg.pd = Some(PdAssist {
        kp: Vector3::new(t(kp[0]), t(kp[1]), t(kp[2])),
        kv: Vector3::new(t(kv[0]), t(kv[1]), t(kv[2])),
        fade: t(fade),
    });
    cfg
}

fn controller<T: Real, const K: usize>(cfg: Config<T>, rng: &mut Rng) -> Controller<T, K> {
    let mut c = Controller::<T, K>::new(cfg).unwrap();
    RawNet::random(rng, K, 1.0, (0.8, 2.0), 5.0).install(&mut c);
    c
}

// ---------------------------------------------------------------------------------
// The law.
// ---------------------------------------------------------------------------------

/// Random steps of random length through the fade and past it, with every kind of refused
/// step and clamped `dt` mixed in: the PD term and `tau` follow the law, the clock is the
/// sum of the accepted (clamped) `dt`, a refused step neither advances it nor outputs a
/// PD term, and after the fade the PD term is exactly zero.
fn pd_follows_the_faded_law<T: Real, const K: usize>(seed: u64, tol: f64) {
    let mut rng = Rng::new(seed);
    let fade = 0.15;
    let cfg = pd_config::<T>(&mut rng, fade);
    let dt_max = cfg.dt_max;
    let mut c = controller::<T, K>(cfg, &mut rng);
    // The exact sum of the dt used, in f64 (the controller keeps a compensated sum).
    let mut t = 0.0f64;
    let (mut before, mut middle, mut after, mut refused, mut clamped) = (0, 0, 0, 0, 0);
    for n in 0..600 {
        let mut inp = random_input::<T>(&mut rng);
        let mut dt = T::of(rng.range(0.2e-3, 1.2e-3));
        let refuse = n % 7 == 3;
        if refuse {
            match (n / 7) % 6 {
                0 => inp.q[0] = T::of(f64::NAN),
                1 => dt = T::zero(),
                2 => dt = T::of(-1e-3),
                3 => dt = T::of(f64::NAN),
                4 => dt = T::of(f64::INFINITY),
                _ => inp.q_d[0] = T::MAX * T::of(0.5),
            }
        } else if n >= 300 && n % 11 == 5 {
            dt = dt_max * T::of(3.0);
        }
        let w = want(&c, &inp, t);
        let clock_before = c.elapsed().to_f64().to_bits();
        let out = c.step(&inp, dt);
        if refuse {
            refused += 1;
            assert!(out.faults.is_rejected(), "step {n}: {:?}", out.faults);
            assert_eq!(f3(&out.pd), [0.0; 3], "a refused step outputs no PD term");
            assert_eq!(c.elapsed().to_f64().to_bits(), clock_before, "a refused step does not advance t");
            continue;
        }
        assert!(!out.faults.is_rejected(), "step {n}: {:?}", out.faults);
        let used = if dt > dt_max {
            clamped += 1;
            assert!(out.faults.contains(Faults::DT_ABOVE_MAX));
            dt_max
        } else {
            dt
        };
        assert_eq!(out.dt_used, used);
        t += used.to_f64();
        let err = (c.elapsed().to_f64() - t).abs();
        // One rounding of the controller's compensated sum, plus the round-off of our own
        // plain f64 sum (n additions).
        let clock_tol = (T::EPS.to_f64() + (n as f64 + 1.0) * f64::EPSILON) * t;
        assert!(err <= clock_tol, "step {n}: t is the sum of the dt used ({} vs {t})", c.elapsed().to_f64());

        let pd_tol = tol * w.beta * w.pd_mag + 8.0 * T::EPS.to_f64() * w.pd_mag + tol;
        close(f3(&out.pd), w.pd, pd_tol, &format!("step {n} pd (beta {})", w.beta));
        close(f3(&out.network), w.network, tol * w.tau_mag, &format!("step {n} network"));
        close(f3(&out.feedback), w.feedback, tol * w.tau_mag, &format!("step {n} feedback"));
        close(f3(&out.robust), w.robust, tol * w.tau_mag, &format!("step {n} robust"));
        close(f3(&out.tau), w.tau, tol * w.tau_mag + pd_tol, &format!("step {n} tau"));
        // The decomposition the output documents.
        let sum = out.network + out.feedback + out.robust + out.pd;
        close(f3(&out.tau), f3(&sum), tol * w.tau_mag, &format!("step {n} tau = sum of terms"));
        if w.beta == 0.0 {
            after += 1;
            assert!(out.pd.iter().all(|x| *x == T::zero()), "step {n}: pd after the fade is {:?}", out.pd);
        } else {
            assert!(w.beta > 0.0 && w.beta <= 1.0);
            assert!(out.pd.iter().any(|x| *x != T::zero()), "step {n}: beta {} but pd is zero", w.beta);
            if w.beta > 0.9 {
                before += 1;
            } else if w.beta < 0.6 && w.beta > 0.4 {
                middle += 1;
            }
        }
    }
    assert!(t.to_f64() > 2.0 * fade, "the run went well past the fade: t = {}", t.to_f64());
    assert!(before > 10 && middle > 10 && after > 100, "{before} {middle} {after}");
    assert!(refused > 50 && clamped > 10, "{refused} {clamped}");
}

#[test]
fn pd_follows_the_faded_law_f64() {
    pd_follows_the_faded_law::<f64, 13>(1, 1e-12);
    pd_follows_the_faded_law::<f64, 25>(2, 1e-12);
}

#[test]
fn pd_follows_the_faded_law_f32() {
    pd_follows_the_faded_law::<f32, 25>(3, 2e-5);
}

/// A `dt` above `dt_max` under [`DtPolicy::Refuse`] is a refused step: no clock, no PD.
#[test]
fn refused_long_dt_does_not_advance_the_fade() {
    let mut rng = Rng::new(4);
    let mut cfg = pd_config::<f64>(&mut rng, 0.1);
    cfg.dt_policy = DtPolicy::Refuse;
    let mut c = controller::<f64, 8>(cfg, &mut rng);
    let inp = random_input::<f64>(&mut rng);
    c.step(&inp, 1e-3);
    let t = c.elapsed();
    assert_eq!(t, 1e-3);
    let out = c.step(&inp, 1.0);
    assert!(out.faults.contains(Faults::REJECTED | Faults::DT_ABOVE_MAX));
    assert_eq!(c.elapsed(), t);
    let w = want(&c, &inp, t);
    let out = c.step(&inp, 1e-3);
    close(f3(&out.pd), w.pd, 1e-12 * w.pd_mag, "pd after the refused step");
}

/// With a `dt` that is exact in binary the clock has no round-off: `dt = 2^-10`, fade
/// `0.25` s, so steps 0..=255 run at `t = k / 1024 < fade` with `beta > 0` and from step
/// 256 (`t = fade`) the PD term is exactly zero. At `t = 0` the term is the whole PD law
/// (`beta = 1`), at `t = fade / 2` half of it.
#[test]
fn fade_ends_exactly_at_fade() {
    let mut rng = Rng::new(5);
    let cfg = pd_config::<f64>(&mut rng, 0.25);
    let mut c = controller::<f64, 25>(cfg, &mut rng);
    let dt = 1.0 / 1024.0;
    let inp = random_input::<f64>(&mut rng);
    let p = c.config().pd.unwrap();
    let raw = {
        let e = [inp.q_d[0] - inp.q[0], inp.q_d[1] - inp.q[1], inp.q_d[2] - inp.q[2]];
        let de: Vec<f64> = (0..3).map(|i| inp.dq_d[i] - to_world(inp.q[2], f3(&inp.v))[i]).collect();
        to_body(inp.q[2], std::array::from_fn(|i| p.kp[i] * e[i] + p.kv[i] * de[i]))
    };
    let m = norm(raw);
    assert!(m > 10.0, "a visible PD demand: {m}");
    for k in 0..400u32 {
        let t = f64::from(k) * dt;
        assert_eq!(c.elapsed(), t);
        let out = c.step(&inp, dt);
        let pd = f3(&out.pd);
        match k {
            0 => close(pd, raw, 1e-14 * m, "beta(0) = 1"),
            128 => close(pd, raw.map(|x| 0.5 * x), 1e-14 * m, "beta(fade / 2) = 1 / 2"),
            _ => {}
        }
        if k < 256 {
            let beta = (1.0 + (PI * t / 0.25).cos()) / 2.0;
            close(pd, raw.map(|x| beta * x), 1e-14 * m, &format!("step {k}"));
            assert!(norm(pd) > 0.0, "step {k}: still fading");
        } else {
            assert_eq!(pd, [0.0; 3], "step {k}: faded");
            let sum = out.network + out.feedback + out.robust;
            assert_eq!(f3(&out.tau), f3(&sum), "step {k}: tau without a PD term");
        }
    }
}

// ---------------------------------------------------------------------------------
// Off, and what the PD term does not touch.
// ---------------------------------------------------------------------------------

/// Every output field but `pd`, as bits.
fn bits_but_pd<T: Real>(o: &Output<T>) -> Vec<u64> {
    let mut v: Vec<u64> = [&o.tau, &o.network, &o.feedback, &o.robust, &o.e, &o.de, &o.s, &o.s_b]
        .iter()
        .flat_map(|x| x.iter().map(|y| y.to_f64().to_bits()).collect::<Vec<_>>())
        .collect();
    v.extend([o.w_norm.to_f64().to_bits(), o.dt_used.to_f64().to_bits(), u64::from(o.faults.bits())]);
    v
}

fn state_bits<T: Real, const K: usize>(c: &Controller<T, K>) -> Vec<u64> {
    let b = |x: &T| x.to_f64().to_bits();
    c.weights().iter().chain(c.phi().iter()).map(b).chain([b(&c.weight_norm()), b(&c.elapsed())]).collect()
}

/// What "PD off" can mean, decided:
///
/// - `pd: None` against `PdAssist { kp: 0, kv: 0, .. }`: the PD term is zero in both, but
///   `0 * e` is `-0.0` for a negative `e`, so `Output::pd` may differ in the sign of a
///   zero; it compares equal as a number. Everything else, `tau` included, is
///   bit-identical: the network term is a sum of lane accumulators that start at `+0`,
///   so it is never `-0.0`, hence neither is `network + feedback + robust`, and adding a
///   signed zero to a number that is not `-0.0` leaves its bits alone.
/// - `pd: None` against a PD term with real gains: the PD term never enters the adaptive
///   law, so weights, `phi`, `||W||`, every other term, the clock and the faults are
///   bit-identical on the same inputs, and `tau` differs by exactly the PD term (to the
///   round-off of one addition).
/// - With `pd: None`, `Output::pd` is `+0.0` bits and `tau = network + feedback + robust`.
fn pd_off_and_pd_do_not_touch_the_law<T: Real, const K: usize>(seed: u64) {
    let mut rng = Rng::new(seed);
    let on_cfg = pd_config::<T>(&mut rng, 0.1);
    let off_cfg = Config { pd: None, ..on_cfg };
    let zero_cfg =
        Config { pd: Some(PdAssist { kp: Vector3::zeros(), kv: Vector3::zeros(), ..on_cfg.pd.unwrap() }), ..on_cfg };
    let net = RawNet::random(&mut rng, K, 1.0, (0.8, 2.0), 5.0);
    let make = |cfg| {
        let mut c = Controller::<T, K>::new(cfg).unwrap();
        net.install(&mut c);
        c
    };
    let (mut off, mut zero, mut on) = (make(off_cfg), make(zero_cfg), make(on_cfg));
    let mut signed_zeros = 0;
    for n in 0..400 {
        let mut inp = random_input::<T>(&mut rng);
        if n % 9 == 0 {
            // Exact zeros in e and de: the PD term's products are signed zeros.
            inp = input_of(&[[0.0, 0.0, 0.5], [0.0; 3], [0.0, -0.0, 0.5], [0.0, -0.0, 0.0], [0.0; 3]]);
        }
        let dt = T::of(if n % 13 == 0 { 0.2 } else { 1e-3 });
        let (a, b, c) = (off.step(&inp, dt), zero.step(&inp, dt), on.step(&inp, dt));
        assert_eq!(bits_but_pd(&a), bits_but_pd(&b), "step {n}: off vs zero gains");
        assert!(a.pd.iter().all(|x| x.to_f64().to_bits() == 0), "step {n}: off is +0: {:?}", a.pd);
        assert!(b.pd.iter().all(|x| *x == T::zero()), "step {n}: zero gains give zero: {:?}", b.pd);
        signed_zeros += b.pd.iter().filter(|x| x.to_f64().to_bits() != 0).count();
        assert_eq!(f3(&a.tau), f3(&(a.network + a.feedback + a.robust)), "step {n}");
        // With real gains: only tau (and pd) differ.
        let mut ab = bits_but_pd(&a);
        let mut cb = bits_but_pd(&c);
        ab.drain(..3);
        cb.drain(..3);
        assert_eq!(ab, cb, "step {n}: the PD term changed something besides tau");
        let tol = 4.0 * T::EPS.to_f64() * (norm(f3(&a.tau)) + norm(f3(&c.pd)));
        close(f3(&c.tau), f3(&(a.tau + c.pd)), tol, &format!("step {n}: tau_on = tau_off + pd"));
        assert_eq!(state_bits(&off), state_bits(&zero), "step {n}");
        assert_eq!(state_bits(&off), state_bits(&on), "step {n}");
    }
    assert!(signed_zeros > 0, "the signed-zero case was exercised");
}

#[test]
fn pd_off_and_pd_do_not_touch_the_law_f64() {
    pd_off_and_pd_do_not_touch_the_law::<f64, 13>(6);
}

#[test]
fn pd_off_and_pd_do_not_touch_the_law_f32() {
    pd_off_and_pd_do_not_touch_the_law::<f32, 25>(7);
}

// ---------------------------------------------------------------------------------
// Validation.
// ---------------------------------------------------------------------------------

/// Every bad value of every PD field is refused, naming the field, by `validate`, `new`
/// and `from_prior`; zero gains are valid, a zero fade is not; with `pd: None` nothing is
/// checked.
#[test]
fn config_validation_names_the_pd_fields() {
    type E = ConfigError;
    let base = Config::<f64>::improved();
    let prior = Controller::<f64, 8>::new(base).unwrap().network().clone();
    let check = |cfg: Config<f64>, want: Result<(), E>| {
        assert_eq!(cfg.validate(), want, "{:?}", cfg.pd);
        assert_eq!(Controller::<f64, 8>::new(cfg).map(|_| ()).err(), want.err());
        assert_eq!(Controller::<f64, 8>::from_prior(cfg, prior.clone()).map(|_| ()).err(), want.err());
    };
    let pd = base.pd.unwrap();
    for axis in 0..3 {
        for (bad, err) in [
            (-1.0, E::Negative { field: "" }),
            (-f64::MIN_POSITIVE, E::Negative { field: "" }),
            (f64::NAN, E::NotFinite { field: "" }),
            (f64::INFINITY, E::NotFinite { field: "" }),
            (f64::NEG_INFINITY, E::NotFinite { field: "" }),
        ] {
            let with = |field| match err {
                E::Negative { .. } => E::Negative { field },
                _ => E::NotFinite { field },
            };
            let mut p = pd;
            p.kp[axis] = bad;
            check(Config { pd: Some(p), ..base }, Err(with("pd.kp")));
            let mut p = pd;
            p.kv[axis] = bad;
            check(Config { pd: Some(p), ..base }, Err(with("pd.kv")));
        }
        let mut p = pd;
        p.kp[axis] = 0.0;
        p.kv[axis] = 0.0;
        check(Config { pd: Some(p), ..base }, Ok(()));
    }
    for (bad, err) in [
        (0.0, E::NotPositive { field: "pd.fade" }),
        (-0.0, E::NotPositive { field: "pd.fade" }),
        (-1.0, E::Negative { field: "pd.fade" }),
        (f64::NAN, E::NotFinite { field: "pd.fade" }),
        (f64::INFINITY, E::NotFinite { field: "pd.fade" }),
    ] {
        check(Config { pd: Some(PdAssist { fade: bad, ..pd }), ..base }, Err(err));
    }
    check(Config { pd: Some(PdAssist { fade: f64::MIN_POSITIVE, ..pd }), ..base }, Ok(()));
    // The first bad field is named: kp before kv before fade.
    let all_bad = PdAssist { kp: Vector3::repeat(-1.0), kv: Vector3::repeat(-1.0), fade: 0.0 };
    check(Config { pd: Some(all_bad), ..base }, Err(E::Negative { field: "pd.kp" }));
    check(Config { pd: Some(PdAssist { kp: pd.kp, ..all_bad }), ..base }, Err(E::Negative { field: "pd.kv" }));
    assert_eq!(E::NotPositive { field: "pd.fade" }.field(), "pd.fade");
    assert!(E::NotFinite { field: "pd.kv" }.to_string().contains("`pd.kv`"));
    // Defaults are the documented ones.
    assert_eq!(pd.kp, Vector3::new(400.0, 400.0, 200.0));
    assert_eq!(pd.kv, Vector3::new(100.0, 100.0, 50.0));
    assert_eq!(pd.fade, 10.0);
    assert_eq!(Config::<f64>::paper().pd, None);
}
