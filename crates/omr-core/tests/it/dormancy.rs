//! Dormant neurons (`Dormancy` in config.rs), checked from outside the crate: every
//! expectation here is computed from the documented rules, the public getters and our own
//! clock (the sum of the `dt` of accepted steps, with `dt = 2^-10 s` so that the sums are
//! exact), never read back from the controller's bookkeeping.
//!
//! - Zero thresholds: `activation_threshold = 0` and `novelty_threshold = 0` give outputs,
//!   weights, centers, widths and `phi` bit-identical to `Config::paper()` without
//!   dormancy over thousands of random steps (f32 and f64, K = 25 and 100), whatever the
//!   other dormancy fields.
//! - A life cycle: the input sits in a region A, moves to a far region B, and comes back.
//!   Neurons far from A sleep exactly when our clock says they have been far for
//!   `sleep_after`; the neurons near A sleep the same way after the move; while far and
//!   while asleep their weights stay bit-identical (tracked by `neuron_ids()`); back at A
//!   they wake, with those weights, within `ceil(asleep / wake_checks)` steps of the
//!   round-robin tests (novelty off); `awake()` equals the number of rows whose id our
//!   model says is awake, and the ids are always a permutation of `0..K`.
//! - The same bound after a scrambled history (the input wanders for seconds, neurons
//!   sleep and wake in every order, then the input jumps back to an earlier point and
//!   stays): 900 returns, f32 and f64.
//! - The far mask: an awake neuron whose activation (computed here) is below the threshold
//!   outputs `phi = 0` and keeps its weights bit for bit in that step although the leak
//!   alone would have changed them; the near ones are updated by the plain law's formula.
//! - Novelty: a slot is placed at the scaled input exactly (inputs built so that the
//!   scaled input is exact in binary), with the width `width_factor` times the distance
//!   to the nearest other center clamped to `[min_width, max_width]` (computed here, and
//!   each clamp exercised), zero weights; a never-used slot is always taken before a used
//!   one, and once every slot is used, the sleeping one idle the longest (our clock); an
//!   input that comes back to a sleeping neuron wakes it in the same step.
//! - The weight bound: `||W||_F <= w_max` (computed here) holds with weights asleep:
//!   neurons trained up to the bound, put to sleep, then others trained elsewhere.
//! - A property test (proptest, f32 and f64): any finite input sequence with any valid
//!   dormancy settings keeps every output finite, `||W||_F <= w_max` (when finite,
//!   computed here) and the id permutation valid.

use crate::common;

use std::collections::BTreeSet;

use common::{Rng, frobenius, input_of, output_bits, state_bits};
use omr_core::nalgebra::Vector3;
use omr_core::{Config, Controller, Dormancy, INPUTS, Input, Real};
use proptest::prelude::*;

/// The control period: 2^-10 s, so that the operation clock (a sum of `dt`) and the
/// differences the sleep rule takes are exact in f32 and f64, and "far for `sleep_after`"
/// happens at an exact step count.
const DT: f64 = 1.0 / 1024.0;

fn boxed<T: Real, const K: usize>(cfg: Config<T>) -> Box<Controller<T, K>> {
    Box::new(Controller::new(cfg).expect("valid config"))
}

/// `ids` is a permutation of `0..K`: the pool never frees or grows a neuron.
fn assert_permutation<const K: usize>(ids: &[u32; K], what: &str) {
    let mut seen = [false; K];
    for &id in ids {
        assert!((id as usize) < K && !seen[id as usize], "{what}: ids {ids:?} are not a permutation of 0..{K}");
        seen[id as usize] = true;
    }
}

fn row_of<const K: usize>(ids: &[u32; K], id: usize) -> usize {
    ids.iter().position(|&x| x as usize == id).expect("every id is in the pool")
}

/// The weights of neuron `id` (by id, wherever its row is now), as bits.
fn weight_bits<T: Real, const K: usize>(c: &Controller<T, K>, id: usize) -> [u64; 3] {
    let r = row_of(c.neuron_ids(), id);
    core::array::from_fn(|j| c.weights()[(r, j)].to_f64().to_bits())
}

/// `exp(-||x - c||^2 / (2 sigma^2))` of neuron `id`, in f64 with std's `exp`.
fn activation<T: Real, const K: usize>(c: &Controller<T, K>, id: usize, x: &[f64; INPUTS]) -> f64 {
    let r = row_of(c.neuron_ids(), id);
    let d2: f64 = (0..INPUTS).map(|k| (x[k] - c.centers()[(r, k)].to_f64()).powi(2)).sum();
    let s = c.widths()[r].to_f64();
    (-d2 / (2.0 * s * s)).exp()
}

/// Squared distance from `x` to the center of neuron `id`.
fn dist2<T: Real, const K: usize>(c: &Controller<T, K>, id: usize, x: &[f64; INPUTS]) -> f64 {
    let r = row_of(c.neuron_ids(), id);
    (0..INPUTS).map(|k| (x[k] - c.centers()[(r, k)].to_f64()).powi(2)).sum()
}

/// An input whose scaled network input `X = [dv_r, v_r, v, q]` is exactly `x` (with
/// `input_scale = 1`): heading 0 and yaw rate 0 (so `x[8] = x[11] = 0`), no pose error,
/// `v_r = dq_d`, `dv_r = ddq_d + lambda (dq_d - v)`. With entries that are small
/// multiples of 1/4 and `lambda = 1/2` every operation of steps 1-6 is exact, so the
/// controller's `X` equals `x` bit for bit. Then `s = v_r - v`.
fn input_at<T: Real>(x: &[f64; INPUTS], lam: f64) -> Input<T> {
    assert!(x[8] == 0.0 && x[11] == 0.0, "yaw rate and heading must be 0");
    let v3 = |a: f64, b: f64, c: f64| Vector3::new(T::of(a), T::of(b), T::of(c));
    let dd: [f64; 3] = core::array::from_fn(|k| x[k] - lam * (x[3 + k] - x[6 + k]));
    Input {
        q: v3(x[9], x[10], x[11]),
        v: v3(x[6], x[7], x[8]),
        q_d: v3(x[9], x[10], x[11]),
        dq_d: v3(x[3], x[4], x[5]),
        ddq_d: v3(dd[0], dd[1], dd[2]),
    }
}

// ---------------------------------------------------------------------------------------
// Zero thresholds: the plain law, bit for bit.

fn zero_thresholds_are_the_plain_law<T: Real, const K: usize>(seed: u64, steps: usize) {
    let mut rng = Rng::new(seed);
    for variant in 0..3u64 {
        let mut base = Config::<T>::paper();
        base.seed = seed ^ variant;
        match variant {
            // A weight bound that the adaptation reaches (step 13 scales).
            1 => base.w_max = T::of(0.5),
            // Another scale and width, and the leak toward the (zero) prior.
            2 => {
                base.input_scale = omr_core::nalgebra::SVector::from_fn(|i, _| T::of(0.25 + 0.1 * i as f64));
                base.width = T::of(0.7);
                base.leak_to_prior = true;
            }
            _ => {}
        }
        // Every other dormancy field at random: with both thresholds 0 none may matter.
        let d = Dormancy {
            activation_threshold: T::zero(),
            novelty_threshold: T::zero(),
            sleep_after: T::of(if rng.unit() < 0.3 { 0.0 } else { rng.range(0.0, 0.01) }),
            wake_checks: rng.below(20),
            s_floor: T::of(if rng.unit() < 0.3 { 0.0 } else { rng.range(0.0, 0.5) }),
            width_factor: T::of(rng.range(0.1, 3.0)),
            min_width: T::of(rng.range(0.05, 0.5)),
            max_width: T::of(rng.range(0.5, 5.0)),
        };
        let mut plain = boxed::<T, K>(base);
        let mut dorm = boxed::<T, K>(Config { dormancy: Some(d), ..base });
        let identity: [u32; K] = core::array::from_fn(|i| i as u32);
        // A wandering input: a random walk of the pose with random errors around it.
        let mut q = [0.0f64; 3];
        for k in 0..steps {
            for (i, qi) in q.iter_mut().enumerate() {
                *qi = (*qi + rng.sym(0.05)).clamp(-2.0, 2.0) * if i == 2 { 1.5 } else { 1.0 };
            }
            let raw = [
                q,
                rng.vec3(1.0),
                [q[0] + rng.sym(0.2), q[1] + rng.sym(0.2), q[2] + rng.sym(0.1)],
                rng.vec3(1.0),
                rng.vec3(2.0),
            ];
            let inp = input_of::<T>(&raw);
            // Now and then a dt above dt_max (clamped) or refused (not positive).
            let dt = match rng.below(50) {
                0 => T::of(0.2),
                1 => T::zero(),
                _ => T::of(rng.range(2e-4, 2e-3)),
            };
            let (a, b) = (plain.step(&inp, dt), dorm.step(&inp, dt));
            let what = format!("variant {variant}, step {k}, K = {K}");
            assert_eq!(output_bits(&a), output_bits(&b), "{what}: outputs differ");
            assert_eq!((a.awake, b.awake), (K, K), "{what}: awake");
            assert_eq!(state_bits(&*plain), state_bits(&*dorm), "{what}: state differs");
            assert_eq!(dorm.neuron_ids(), &identity, "{what}: rows moved");
        }
    }
}

#[test]
fn zero_thresholds_are_bit_identical_to_the_plain_law() {
    zero_thresholds_are_the_plain_law::<f64, 25>(1, 4000);
    zero_thresholds_are_the_plain_law::<f32, 25>(2, 4000);
    zero_thresholds_are_the_plain_law::<f64, 100>(3, 2500);
    zero_thresholds_are_the_plain_law::<f32, 100>(4, 2500);
}

// ---------------------------------------------------------------------------------------
// A model of who is awake, kept by id from the documented rules and our own clock.

struct Model<T: Real, const K: usize> {
    /// Our clock: the sum of the accepted `dt`, in `T`.
    now: T,
    /// Per id: awake?
    awake: [bool; K],
    /// Per id: when last near (awake) or when it went to sleep (asleep), our clock.
    stamp: [T; K],
    /// Per id: ever near or placed.
    used: [bool; K],
    sleep_after: T,
    threshold: f64,
}

impl<T: Real, const K: usize> Model<T, K> {
    fn new(d: &Dormancy<T>) -> Self {
        Self {
            now: T::zero(),
            awake: [true; K],
            stamp: [T::zero(); K],
            used: [false; K],
            sleep_after: d.sleep_after,
            threshold: d.activation_threshold.to_f64(),
        }
    }

    /// Rules 1 and 2 for an accepted step at input `x`, with the activations of the
    /// network as it was before the step. Returns the ids that must have gone to sleep.
    /// Panics when an activation is within 2e-5 (relative) of the threshold: the scenario must not
    /// depend on round-off.
    fn far_and_sleep(&mut self, p: &[f64; K], dt: T) -> Vec<usize> {
        self.now += dt;
        let mut slept = Vec::new();
        for id in 0..K {
            if !self.awake[id] {
                continue;
            }
            assert!((p[id] / self.threshold - 1.0).abs() > 2e-5, "neuron {id}: activation {} on the threshold", p[id]);
            if p[id] >= self.threshold {
                self.stamp[id] = self.now;
                self.used[id] = true;
            } else if self.now - self.stamp[id] >= self.sleep_after {
                self.awake[id] = false;
                self.stamp[id] = self.now;
                slept.push(id);
            }
        }
        slept
    }

    fn wake(&mut self, id: usize) {
        assert!(!self.awake[id], "neuron {id} woke but was awake");
        self.awake[id] = true;
        self.stamp[id] = self.now;
    }

    fn count(&self) -> usize {
        self.awake.iter().filter(|&&a| a).count()
    }

    /// The controller's pool agrees with the model: the first `awake()` rows hold exactly
    /// the ids the model says are awake.
    fn check(&self, c: &Controller<T, K>, what: &str) {
        let ids = c.neuron_ids();
        assert_permutation(ids, what);
        assert_eq!(c.elapsed(), self.now, "{what}: the controller's clock against ours");
        assert_eq!(c.awake(), self.count(), "{what}: awake() against the model");
        for (r, &id) in ids.iter().enumerate() {
            assert_eq!(r < c.awake(), self.awake[id as usize], "{what}: row {r} (id {id})");
        }
    }
}

fn activations<T: Real, const K: usize>(c: &Controller<T, K>, x: &[f64; INPUTS]) -> [f64; K] {
    core::array::from_fn(|id| activation(c, id, x))
}

/// Ids the controller has awake that the model has asleep.
fn newly_awake<T: Real, const K: usize>(c: &Controller<T, K>, m: &Model<T, K>) -> Vec<usize> {
    c.neuron_ids()[..c.awake()].iter().map(|&id| id as usize).filter(|&id| !m.awake[id]).collect()
}

// ---------------------------------------------------------------------------------------
// The life cycle: A, far away to B, back to A.

fn life_cycle<T: Real, const K: usize>(seed: u64, wake_checks: usize) {
    let t = T::of;
    let d = Dormancy {
        activation_threshold: t(0.2),
        sleep_after: t(50.0 * DT),
        wake_checks,
        // Novelty off: waking is the round robin's alone.
        novelty_threshold: T::zero(),
        ..Dormancy::default()
    };
    let cfg = Config { seed, dormancy: Some(d), ..Config::paper() };
    let lam = cfg.lam[0].to_f64();
    let mut c = boxed::<T, K>(cfg);
    let mut m = Model::<T, K>::new(&d);
    let dt = t(DT);
    // Near the centers' cube (so some neurons respond), with s = v_r - v = (1/4, 0, 0).
    let mut x_a = [0.0; INPUTS];
    x_a[3] = 0.25;
    // Far from everything, with s = (1/2, -1/2, 4) so that the leak is at work.
    let mut x_b = [4.0; INPUTS];
    x_b[4] = 3.5;
    x_b[5] = 4.0;
    x_b[8] = 0.0;
    x_b[11] = 0.0;
    x_b[3] = 4.5;
    let (inp_a, inp_b) = (input_at::<T>(&x_a, lam), input_at::<T>(&x_b, lam));

    let p_a = activations(&*c, &x_a);
    let near_a: BTreeSet<usize> = (0..K).filter(|&id| p_a[id] >= 0.2).collect();
    assert!(!near_a.is_empty() && near_a.len() < K, "seed {seed}: {} of {K} near A", near_a.len());
    let sleep_steps = (d.sleep_after.to_f64() / DT).round() as usize;

    // Phase 1: at A. The far ones sleep when our clock reaches sleep_after.
    let mut first_sleep: Option<usize> = None;
    for k in 0..200 {
        let p = activations(&*c, &x_a);
        let slept = m.far_and_sleep(&p, dt);
        let out = c.step(&inp_a, dt);
        assert!(out.faults.is_empty(), "{:?}", out.faults);
        assert_eq!(out.awake, c.awake());
        let what = format!("A, step {k}, K = {K}");
        assert!(newly_awake(&*c, &m).is_empty(), "{what}: nothing may wake");
        m.check(&c, &what);
        if !slept.is_empty() {
            let set: BTreeSet<usize> = slept.iter().copied().collect();
            let far: BTreeSet<usize> = (0..K).filter(|id| !near_a.contains(id)).collect();
            assert_eq!(set, far, "{what}: every neuron far from A sleeps in the same step");
            first_sleep.get_or_insert(k + 1);
        }
        // Awake rows: phi = 0 exactly for the far ones, the activation for the near ones.
        for r in 0..c.awake() {
            let id = c.neuron_ids()[r] as usize;
            let phi = c.phi()[r].to_f64();
            if near_a.contains(&id) {
                assert!((phi - p[id]).abs() <= 1e-5 * p[id], "{what}: phi of {id} = {phi} vs {}", p[id]);
            } else {
                assert_eq!(phi, 0.0, "{what}: far neuron {id} has phi {phi}");
            }
        }
    }
    // Counted in steps: far from the start, they sleep in step sleep_after / dt.
    assert_eq!(first_sleep, Some(sleep_steps), "the far neurons sleep after {sleep_steps} steps");
    assert_eq!(c.awake(), near_a.len());

    // Phase 2: at B. Everything is far; the neurons near A keep their weights bit for bit
    // from the first step at B on (far mask, then asleep), although the leak factor of the
    // plain law would change them.
    let saved: Vec<(usize, [u64; 3])> = near_a.iter().map(|&id| (id, weight_bits(&*c, id))).collect();
    assert!(saved.iter().any(|(_, w)| w.iter().any(|&b| f64::from_bits(b) != 0.0)), "the weights near A adapted");
    let leak = {
        let s: f64 = (0..3).map(|k| (x_b[3 + k] - x_b[6 + k]).powi(2)).sum::<f64>().sqrt();
        T::one() - dt * cfg.gamma[0] * cfg.zeta * t(s)
    };
    assert!(saved.iter().any(|(_, w)| w.iter().any(|&b| {
        let w = t(f64::from_bits(b));
        w * leak != w
    })));
    let mut second_sleep: Option<usize> = None;
    for k in 0..300 {
        let p = activations(&*c, &x_b);
        assert!(p.iter().all(|&p| p < 1e-10));
        let slept = m.far_and_sleep(&p, dt);
        let out = c.step(&inp_b, dt);
        assert!(out.faults.is_empty());
        let what = format!("B, step {k}, K = {K}");
        assert_eq!(out.network, Vector3::zeros(), "{what}: every neuron is far, f_hat = 0");
        assert!(newly_awake(&*c, &m).is_empty(), "{what}: nothing may wake");
        m.check(&c, &what);
        assert!(c.phi().iter().all(|&p| p == T::zero()), "{what}: phi");
        for (id, w) in &saved {
            assert_eq!(&weight_bits(&*c, *id), w, "{what}: weights of neuron {id} changed");
        }
        if !slept.is_empty() {
            let set: BTreeSet<usize> = slept.into_iter().collect();
            assert_eq!(set, near_a, "{what}: the neurons near A sleep together");
            second_sleep.get_or_insert(k + 1);
        }
    }
    assert_eq!(second_sleep, Some(sleep_steps), "the neurons near A sleep {sleep_steps} steps after leaving A");
    assert_eq!(c.awake(), 0, "all asleep");
    assert_permutation(c.neuron_ids(), "after B");

    // Phase 3: back at A. The round robin tests `wake_checks` sleeping neurons per step:
    // every neuron near A is awake within ceil(asleep / wake_checks) steps, with the
    // weights it fell asleep with, and no neuron far from A wakes.
    let asleep = K - c.awake();
    let bound = asleep.div_ceil(wake_checks);
    let mut woke_at = vec![None; K];
    for k in 0..bound + 50 {
        let p = activations(&*c, &x_a);
        m.far_and_sleep(&p, dt);
        // Weights of the neurons that are still asleep, before the step.
        let before: Vec<(usize, [u64; 3])> =
            (0..K).filter(|&id| !m.awake[id]).map(|id| (id, weight_bits(&*c, id))).collect();
        let out = c.step(&inp_a, dt);
        assert!(out.faults.is_empty());
        let what = format!("back at A, step {k}, K = {K}");
        for id in newly_awake(&*c, &m) {
            assert!(near_a.contains(&id), "{what}: neuron {id}, far from A, woke");
            m.wake(id);
            woke_at[id] = Some(k + 1);
        }
        m.check(&c, &what);
        // Sleeping neurons, and the ones that just woke (after the pass), kept their weights.
        for (id, w) in &before {
            assert_eq!(&weight_bits(&*c, *id), w, "{what}: neuron {id}");
        }
    }
    for &id in &near_a {
        let at = woke_at[id].unwrap_or_else(|| panic!("neuron {id} never woke"));
        assert!(at <= bound, "neuron {id} woke after {at} steps, bound ceil({asleep} / {wake_checks}) = {bound}");
        // And it learns again: its weights have moved on since.
        assert_ne!(weight_bits(&*c, id), saved.iter().find(|(i, _)| *i == id).unwrap().1);
    }
    assert_eq!(c.awake(), near_a.len());
}

#[test]
fn neurons_sleep_when_far_keep_their_weights_and_wake_when_the_input_returns() {
    for seed in 0..4 {
        life_cycle::<f64, 25>(seed, 4);
        life_cycle::<f32, 25>(seed + 10, 3);
        life_cycle::<f64, 100>(seed + 20, 8);
        life_cycle::<f32, 100>(seed + 30, 4);
    }
    // One check per step: the bound is the number asleep.
    life_cycle::<f64, 25>(40, 1);
}

/// Wander for a while (neurons sleep and wake in a scrambled order), then hold the input
/// at one point: every neuron near it that was asleep wakes within
/// ceil(asleep / wake_checks) steps. Novelty off; `sleep_after` longer than the bound,
/// so that no neuron falls asleep during the hold.
fn scrambled_return<T: Real, const K: usize>(seed: u64, wake_checks: usize) -> Result<usize, String> {
    let t = T::of;
    let d = Dormancy {
        activation_threshold: t(0.2),
        sleep_after: t(256.0 * DT),
        wake_checks,
        novelty_threshold: T::zero(),
        ..Dormancy::default()
    };
    let cfg = Config { seed, dormancy: Some(d), ..Config::paper() };
    let mut c = boxed::<T, K>(cfg);
    let mut rng = Rng::new(seed);
    let mut x = [0.0f64; INPUTS];
    let mut vel = [0.0f64; INPUTS];
    let steps = 3000 + rng.below(3000);
    let back = rng.below(steps - 1000);
    let mut x_back = x;
    for k in 0..steps {
        if k == back {
            x_back = x;
        }
        for i in [0, 1, 2, 3, 4, 5, 6, 7, 9, 10] {
            vel[i] = (vel[i] + rng.sym(0.002)).clamp(-0.01, 0.01);
            x[i] = (x[i] + vel[i]).clamp(-1.5, 1.5);
            if x[i].abs() == 1.5 {
                vel[i] = -vel[i];
            }
        }
        c.step(&input_at::<T>(&x, 0.5), t(DT));
    }
    let x = x_back;
    let asleep: BTreeSet<usize> = c.neuron_ids()[c.awake()..].iter().map(|&i| i as usize).collect();
    let near: Vec<usize> = asleep.iter().copied().filter(|&id| activation(&*c, id, &x) >= 0.2).collect();
    if near.iter().any(|&id| (activation(&*c, id, &x) / 0.2 - 1.0).abs() < 2e-5) {
        return Ok(0);
    }
    let bound = asleep.len().div_ceil(wake_checks);
    for k in 1..=bound {
        c.step(&input_at::<T>(&x, 0.5), t(DT));
        let awake: BTreeSet<usize> = c.neuron_ids()[..c.awake()].iter().map(|&i| i as usize).collect();
        if near.iter().all(|id| awake.contains(id)) {
            return Ok(near.len());
        }
        if k == bound {
            let late: Vec<_> = near.iter().filter(|id| !awake.contains(id)).collect();
            return Err(format!(
                "seed {seed}: {late:?} of {} near, {} asleep, not awake after {bound} steps",
                near.len(),
                asleep.len()
            ));
        }
    }
    Ok(near.len())
}

/// The row order of the sleeping neurons is scrambled by their history (every wake moves
/// a row); the round robin's bound must not depend on it. (It once did: tests walked the
/// rows, and a wake moved the first sleeping row behind the cursor, 10 of these 900
/// returns missed the bound by up to a sweep.)
#[test]
fn the_round_robin_bound_holds_after_a_scrambled_history() {
    let (mut returns, mut neurons) = (0, 0);
    for seed in 0..300 {
        for r in [
            scrambled_return::<f64, 100>(seed, 4),
            scrambled_return::<f64, 25>(seed, 1),
            scrambled_return::<f32, 24>(seed, 3),
        ] {
            let n = r.unwrap_or_else(|e| panic!("{e}"));
            returns += (n > 0) as usize;
            neurons += n;
        }
    }
    // Not vacuous: many returns found sleeping neurons near the input.
    assert!(returns >= 50 && neurons >= 200, "{returns} returns, {neurons} neurons");
}

// ---------------------------------------------------------------------------------------
// The far mask.

fn far_mask<T: Real, const K: usize>(seed: u64) {
    let t = T::of;
    let mut rng = Rng::new(seed);
    let d = Dormancy {
        activation_threshold: t(0.2),
        sleep_after: t(100.0),
        novelty_threshold: T::zero(),
        ..Dormancy::default()
    };
    let cfg = Config { seed, dormancy: Some(d), ..Config::paper() };
    let lam = cfg.lam[0].to_f64();
    let mut c = boxed::<T, K>(cfg);
    let w = common::RawNet::random(&mut rng, K, 1.0, (1.0, 1.0), 2.0).w;
    let wm = omr_core::nalgebra::SMatrix::<T, K, 3>::from_fn(|i, j| t(w[i][j]));
    c.set_weights(&wm).unwrap();
    let (mut near, mut far) = (0, 0);
    for k in 0..50 {
        // Each step somewhere else near the cube of centers.
        let mut x = [0.0; INPUTS];
        for (i, xi) in x.iter_mut().enumerate() {
            if i != 8 && i != 11 {
                *xi = (rng.sym(1.0) * 4.0).round() / 4.0;
            }
        }
        let p = activations(&*c, &x);
        if p.iter().any(|&p| (p / 0.2 - 1.0).abs() < 2e-5) {
            continue;
        }
        let before: Vec<[u64; 3]> = (0..K).map(|id| weight_bits(&*c, id)).collect();
        let out = c.step(&input_at::<T>(&x, lam), t(DT));
        assert!(out.faults.is_empty());
        assert_eq!(c.awake(), K, "nothing sleeps here");
        let s_b = out.s_b;
        let ns = out.s.norm().to_f64();
        let mut f_hat = [0.0f64; 3];
        for id in 0..K {
            let r = row_of(c.neuron_ids(), id);
            let phi = c.phi()[r].to_f64();
            let now = weight_bits(&*c, id);
            if p[id] < 0.2 {
                far += 1;
                assert_eq!(phi, 0.0, "step {k}: far neuron {id} has phi {phi}");
                assert_eq!(now, before[id], "step {k}: far neuron {id} was updated");
            } else {
                near += 1;
                assert!((phi - p[id]).abs() <= 1e-5 * p[id]);
                for j in 0..3 {
                    let w0 = f64::from_bits(before[id][j]);
                    f_hat[j] += w0 * phi;
                    let g = DT * cfg.gamma[j].to_f64();
                    let want = (1.0 - g * cfg.zeta.to_f64() * ns) * w0 + g * s_b[j].to_f64() * phi;
                    let got = f64::from_bits(now[j]);
                    assert!((got - want).abs() <= 1e-5 * (1.0 + want.abs()), "step {k}: w[{id},{j}] {got} vs {want}");
                }
            }
        }
        for j in 0..3 {
            let got = out.network[j].to_f64();
            assert!((got - f_hat[j]).abs() <= 1e-4 * (1.0 + f_hat[j].abs()), "f_hat[{j}] {got} vs {}", f_hat[j]);
        }
    }
    assert!(near > 0 && far > 0, "near {near}, far {far}");
}

#[test]
fn far_neurons_output_zero_and_keep_their_weights_even_the_leak() {
    far_mask::<f64, 25>(5);
    far_mask::<f32, 25>(6);
    far_mask::<f64, 100>(7);
    far_mask::<f32, 100>(8);
}

// ---------------------------------------------------------------------------------------
// Novelty: placement, width, which slot.

/// Point `j` of a grid far from the initial centers (every free coordinate >= 4, the
/// centers are in [-1, 1]) with grid points at least 6 apart, and `||s|| >= 4`.
fn far_point(j: usize) -> [f64; INPUTS] {
    let mut x = [4.0; INPUTS];
    x[8] = 0.0;
    x[11] = 0.0;
    let mut n = j;
    for dim in [3, 4, 5, 0, 1, 9] {
        x[dim] += 6.0 * (n % 3) as f64;
        n /= 3;
    }
    assert_eq!(n, 0, "grid too small");
    x
}

/// Places a neuron at each of `phases` far points in turn (30 steps each), then comes
/// back to an earlier one. `clamp` says which end of the width range the widths hit.
fn novelty<T: Real, const K: usize>(seed: u64, d: Dormancy<T>, phases: usize, clamp: Option<bool>) {
    let t = T::of;
    let cfg = Config { seed, dormancy: Some(d), ..Config::paper() };
    let lam = cfg.lam[0].to_f64();
    let mut c = boxed::<T, K>(cfg);
    let mut m = Model::<T, K>::new(&d);
    let dt = t(DT);
    let mut placed_at: Vec<usize> = Vec::new();
    let mut placed_weights: Vec<Option<[u64; 3]>> = vec![None; phases];
    for phase in 0..phases {
        let x = far_point(phase);
        let inp = input_at::<T>(&x, lam);
        for k in 0..30 {
            let p = activations(&*c, &x);
            let ids_before = *c.neuron_ids();
            let centers_before = *c.centers();
            let slept = m.far_and_sleep(&p, dt);
            let never: Vec<usize> = (0..K).filter(|&id| !m.used[id]).collect();
            let out = c.step(&inp, dt);
            assert!(out.faults.is_empty());
            let what = format!("phase {phase}, step {k}, K = {K}");
            // Which neurons changed center: the placed one, if any.
            let moved: Vec<usize> = (0..K)
                .filter(|&id| {
                    let (r0, r1) = (row_of(&ids_before, id), row_of(c.neuron_ids(), id));
                    (0..INPUTS).any(|i| centers_before[(r0, i)] != c.centers()[(r1, i)])
                })
                .collect();
            if k > 0 {
                assert!(moved.is_empty(), "{what}: the neuron placed here responds, nothing is novel");
                assert!(newly_awake(&*c, &m).is_empty(), "{what}");
                m.check(&c, &what);
                continue;
            }
            // First step at a new far point: exactly one neuron is placed at x.
            assert_eq!(moved.len(), 1, "{what}: placed {moved:?}");
            let id = moved[0];
            if never.is_empty() {
                // Every slot used: the sleeping one idle the longest (unique here).
                let oldest =
                    (0..K).filter(|&i| !m.awake[i]).min_by(|&a, &b| m.stamp[a].partial_cmp(&m.stamp[b]).unwrap());
                assert_eq!(Some(id), oldest, "{what}: the longest-idle sleeping slot");
                let stamps: Vec<T> = (0..K).filter(|&i| !m.awake[i]).map(|i| m.stamp[i]).collect();
                assert_eq!(stamps.iter().filter(|&&s| s == m.stamp[id]).count(), 1, "{what}: tie");
            } else {
                assert!(never.contains(&id), "{what}: neuron {id} was used, never-used ones were free");
            }
            assert!(!slept.contains(&id) || !m.awake[id]);
            let r = row_of(c.neuron_ids(), id);
            for i in 0..INPUTS {
                assert_eq!(c.centers()[(r, i)].to_f64().to_bits(), t(x[i]).to_f64().to_bits(), "{what}: center");
            }
            for j in 0..3 {
                assert_eq!(c.weights()[(r, j)], T::zero(), "{what}: placed weights start at 0");
            }
            // Width: width_factor times the distance to the nearest other center, clamped.
            let nearest = (0..K).filter(|&i| i != id).map(|i| dist2(&*c, i, &x)).fold(f64::INFINITY, f64::min);
            let raw = d.width_factor.to_f64() * nearest.sqrt();
            let want = raw.clamp(d.min_width.to_f64(), d.max_width.to_f64());
            let got = c.widths()[r].to_f64();
            assert!((got - want).abs() <= 8.0 * T::EPS.to_f64() * want, "{what}: width {got} vs {want}");
            match clamp {
                None => assert!(raw > d.min_width.to_f64() && raw < d.max_width.to_f64(), "{what}: {raw}"),
                Some(false) => assert!(raw < d.min_width.to_f64(), "{what}: {raw}"),
                Some(true) => assert!(raw > d.max_width.to_f64(), "{what}: {raw}"),
            }
            // The model: placed, used, awake, its clock restarted.
            m.used[id] = true;
            if m.awake[id] {
                m.stamp[id] = m.now;
            } else {
                m.wake(id);
            }
            placed_at.push(id);
            m.check(&c, &what);
        }
        // Leaving this point: the neuron placed here keeps these weights until it is re-placed.
        let id = *placed_at.last().unwrap();
        placed_weights[phase] = Some(weight_bits(&*c, id));
    }
    // Come back to a point whose neuron is asleep and was not re-placed: novelty wakes it
    // in the first step, with its weights.
    let back = (0..phases.saturating_sub(3)).rev().find(|&ph| {
        let id = placed_at[ph];
        !m.awake[id] && placed_at[ph + 1..].iter().all(|&j| j != id)
    });
    if let Some(ph) = back {
        let id = placed_at[ph];
        let x = far_point(ph);
        let p = activations(&*c, &x);
        m.far_and_sleep(&p, dt);
        c.step(&input_at::<T>(&x, lam), dt);
        let row = row_of(c.neuron_ids(), id);
        assert!(row < c.awake(), "neuron {id} (placed at point {ph}) did not wake at once");
        assert_eq!(Some(weight_bits(&*c, id)), placed_weights[ph], "woke with other weights");
    }
}

fn novelty_dormancy<T: Real>(width_factor: f64, min_width: f64, max_width: f64) -> Dormancy<T> {
    Dormancy {
        activation_threshold: T::of(0.2),
        sleep_after: T::of(20.0 * DT),
        wake_checks: 2,
        novelty_threshold: T::of(0.4),
        s_floor: T::of(0.01),
        width_factor: T::of(width_factor),
        min_width: T::of(min_width),
        max_width: T::of(max_width),
    }
}

#[test]
fn novelty_places_never_used_slots_first_then_the_longest_idle() {
    // More phases than slots: every slot gets used, then the oldest sleeping are re-placed.
    novelty::<f64, 25>(1, novelty_dormancy(0.1, 0.05, 5.0), 25 + 4, None);
    novelty::<f32, 25>(2, novelty_dormancy(0.1, 0.05, 5.0), 25 + 4, None);
    novelty::<f64, 100>(3, novelty_dormancy(0.1, 0.05, 5.0), 100 + 3, None);
    novelty::<f32, 100>(4, novelty_dormancy(0.1, 0.05, 5.0), 100 + 3, None);
}

#[test]
fn novelty_width_is_clamped_at_both_ends() {
    novelty::<f64, 25>(5, novelty_dormancy(0.1, 2.0, 5.0), 8, Some(false));
    novelty::<f32, 25>(6, novelty_dormancy(0.1, 2.0, 5.0), 8, Some(false));
    novelty::<f64, 25>(7, novelty_dormancy(1.0, 0.05, 0.5), 8, Some(true));
    novelty::<f32, 25>(8, novelty_dormancy(1.0, 0.05, 0.5), 8, Some(true));
}

/// Below `s_floor` nothing is placed, however novel the input.
#[test]
fn no_placement_below_the_s_floor() {
    let d = Dormancy { s_floor: 5.0, ..novelty_dormancy::<f64>(0.1, 0.05, 5.0) };
    let mut c = boxed::<f64, 25>(Config { dormancy: Some(d), ..Config::paper() });
    let centers = *c.centers();
    for j in 0..5 {
        // ||s|| = ||v_r - v|| is 4 at these points, below the floor.
        c.step(&input_at::<f64>(&far_point(27 * j), 0.5), DT);
    }
    assert_eq!(c.centers(), &centers);
}

/// `||W||_F <= w_max` counts the sleeping neurons' weights too: train the neurons near A
/// up to the bound, put them to sleep far away, then train others elsewhere.
fn weight_bound_with_sleepers<T: Real, const K: usize>(seed: u64) {
    let t = T::of;
    let d = Dormancy {
        activation_threshold: t(0.2),
        sleep_after: t(50.0 * DT),
        wake_checks: 4,
        novelty_threshold: T::zero(),
        ..Dormancy::default()
    };
    let cfg = Config { seed, w_max: t(1.0), gamma: Vector3::repeat(t(2000.0)), dormancy: Some(d), ..Config::paper() };
    let mut c = boxed::<T, K>(cfg);
    let mut x_a = [0.0; INPUTS];
    x_a[3] = 0.5;
    let mut x_b = [4.0; INPUTS];
    x_b[8] = 0.0;
    x_b[11] = 0.0;
    // C: at the center of a neuron far from A (heading and yaw rate 0), s = (1/2, 0, 0).
    let p_a = activations(&*c, &x_a);
    let j = (0..K).min_by(|&a, &b| p_a[a].total_cmp(&p_a[b])).unwrap();
    assert!(p_a[j] < 0.2);
    let r = row_of(c.neuron_ids(), j);
    let mut x_c: [f64; INPUTS] = core::array::from_fn(|k| c.centers()[(r, k)].to_f64());
    x_c[8] = 0.0;
    x_c[11] = 0.0;
    x_c[6] = x_c[3] - 0.5;
    let mut hit = 0;
    let mut asleep_at_bound = 0;
    for (x, n) in [(x_a, 400), (x_b, 100), (x_c, 600)] {
        for k in 0..n {
            let out = c.step(&input_at::<T>(&x, 0.5), t(DT));
            let w = frobenius(c.weights());
            assert!(w <= 1.0, "step {k}: ||W||_F = {w} > w_max = 1 with {} awake", c.awake());
            if out.faults.contains(omr_core::Faults::WEIGHT_BOUND) {
                hit += 1;
                asleep_at_bound = asleep_at_bound.max(K - c.awake());
            }
        }
    }
    assert!(hit > 0 && asleep_at_bound > 0, "the bound was reached with neurons asleep ({hit}, {asleep_at_bound})");
}

#[test]
fn the_weight_bound_counts_sleeping_weights() {
    for seed in 0..4 {
        weight_bound_with_sleepers::<f64, 25>(seed);
        weight_bound_with_sleepers::<f32, 25>(seed);
        weight_bound_with_sleepers::<f64, 100>(seed);
    }
}

// ---------------------------------------------------------------------------------------
// Any finite input, any valid dormancy: finite, bounded, a valid pool.

const PK: usize = 25;

fn input_from<T: Real>(x: &[T; 15]) -> Input<T> {
    let v = |i: usize| Vector3::new(x[i], x[i + 1], x[i + 2]);
    Input { q: v(0), v: v(3), q_d: v(6), dq_d: v(9), ddq_d: v(12) }
}

fn pool_property<T: Real>(cfg: Config<T>, steps: &[([T; 15], T)]) -> Result<(), TestCaseError> {
    prop_assume!(cfg.validate().is_ok());
    let mut c = boxed::<T, PK>(cfg);
    let w_max = cfg.w_max.to_f64();
    for (i, (x, dt)) in steps.iter().enumerate() {
        let out = c.step(&input_from(x), *dt);
        let what = format!("step {i}, dt {dt:?}, input {x:?}");
        for v in common::vectors(&out) {
            prop_assert!(v.iter().all(|x| x.is_finite()), "{what}: {v:?}");
        }
        prop_assert!(out.w_norm.is_finite(), "{what}");
        prop_assert!(c.weights().iter().all(|x| x.is_finite()), "{what}: weights");
        let n = frobenius(c.weights());
        prop_assert!(n <= w_max, "{what}: ||W||_F = {n:e} > w_max = {w_max:e}");
        prop_assert!(c.centers().iter().all(|x| x.is_finite()) && c.widths().iter().all(|&s| s > T::zero()));
        let ids = c.neuron_ids();
        let mut seen = [false; PK];
        for &id in ids {
            prop_assert!((id as usize) < PK && !seen[id as usize], "{what}: ids {ids:?}");
            seen[id as usize] = true;
        }
        prop_assert!(c.awake() <= PK && out.awake == c.awake(), "{what}");
    }
    Ok(())
}

macro_rules! pool_props {
    ($name:ident, $t:ident) => {
        mod $name {
            use super::*;
            use proptest::num::$t as num;

            fn finite() -> impl Strategy<Value = $t> {
                prop_oneof![
                    6 => -3.0..3.0 as $t,
                    2 => -1e3..1e3 as $t,
                    1 => num::POSITIVE | num::NEGATIVE | num::NORMAL | num::SUBNORMAL | num::ZERO,
                    1 => prop_oneof![Just(0.0), Just(1e30), Just(-1e30), Just($t::MAX), Just($t::MIN_POSITIVE)],
                ]
            }

            fn dt() -> impl Strategy<Value = $t> {
                prop_oneof![6 => 1e-4..0.05 as $t, 1 => 0.05..10.0 as $t, 1 => finite()]
            }

            fn dormancy() -> impl Strategy<Value = Dormancy<$t>> {
                (
                    prop_oneof![Just(0.0 as $t), 0.0..0.99 as $t, Just(0.2 as $t)],
                    prop_oneof![Just(0.0 as $t), 0.0..0.05 as $t, 0.0..2.0 as $t],
                    0usize..12,
                    prop_oneof![Just(0.0 as $t), 0.0..1.0 as $t, Just(0.4 as $t)],
                    prop_oneof![Just(0.0 as $t), 0.0..0.5 as $t],
                    0.01..5.0 as $t,
                    (0.01..1.0 as $t, 1.0..10.0 as $t),
                )
                    .prop_map(|(a, sleep, wc, nov, floor, wf, (lo, hi))| Dormancy {
                        activation_threshold: a,
                        sleep_after: sleep,
                        wake_checks: wc,
                        novelty_threshold: nov,
                        s_floor: floor,
                        width_factor: wf,
                        min_width: lo,
                        max_width: hi,
                    })
            }

            proptest! {
                #![proptest_config(ProptestConfig { cases: 128, ..ProptestConfig::default() })]

                #[test]
                fn any_finite_input_keeps_the_pool_valid_and_bounded(
                    d in dormancy(),
                    w_max in prop_oneof![Just($t::INFINITY), 0.01..20.0 as $t, Just($t::EPSILON)],
                    gamma in prop_oneof![Just(200.0 as $t), 1.0..1e4 as $t],
                    leak_to_prior in any::<bool>(),
                    steps in proptest::collection::vec((proptest::array::uniform::<_, 15>(finite()), dt()), 1..80),
                ) {
                    let cfg = Config {
                        dormancy: Some(d),
                        w_max,
                        gamma: Vector3::repeat(gamma),
                        leak_to_prior,
                        ..Config::<$t>::paper()
                    };
                    pool_property(cfg, &steps)?;
                }
            }
        }
    };
}

pool_props!(f64_pool, f64);
pool_props!(f32_pool, f32);
