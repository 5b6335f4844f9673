//! Regression: `reset()` set the clock back to 0 but left the dormancy bookkeeping as it
//! was (the awake set and the row order, stamps, used flags, placed centers, the wake
//! cursor), so the steps after a reset differed from a fresh controller's.
//!
//! After N steps that make neurons sleep, wake and get placed, `reset()`, then M steps:
//! every output field, `phi`, the weights, centers, widths, ids and the whole saved state
//! (`save`, which holds every piece of bookkeeping) are bit-identical to those of a freshly
//! constructed controller given the same M steps. Dormancy on, f32 and f64, from `new`
//! and from a prior (one with zero rows, so pinning reorders it), with the PD assist, the
//! divergence monitor and the wheel anti-windup memory in play.

use crate::common;

use common::{Rng, input_of, output_bits, state_bits};
use omr_core::wheels::WheelLayout;
use omr_core::{Config, Controller, Divergence, Dormancy, Input, Network, PdAssist, Real};

/// A reference that sweeps the input across the pool: neurons sleep, wake and get placed.
fn sweep<T: Real>(k: usize, rng: &mut Rng) -> Input<T> {
    let t = k as f64 * 1e-3;
    let q = [0.8 * (0.7 * t).sin() + rng.sym(0.02), 0.5 * (1.1 * t).cos(), 0.3 * (0.5 * t).sin()];
    let q_d = [q[0] + 0.1 * (3.0 * t).sin(), q[1] + rng.sym(0.05), q[2] + 0.05];
    let v = [0.6 * (0.7 * t).cos(), -0.5 * (1.1 * t).sin(), rng.sym(0.1)];
    input_of(&[q, v, q_d, [0.56 * (0.7 * t).cos(), -0.55 * (1.1 * t).sin(), 0.0], [rng.sym(0.5), 0.0, 0.0]])
}

fn saved<T: Real, const K: usize>(c: &Controller<T, K>) -> Vec<u8> {
    let mut buf = vec![0u8; Controller::<T, K>::STATE_BYTES];
    let n = c.save(&mut buf).expect("save");
    buf.truncate(n);
    buf
}

fn config<T: Real>() -> Config<T> {
    let mut cfg = Config::<T>::improved();
    cfg.dormancy = Some(Dormancy { sleep_after: T::of(0.05), wake_checks: 3, ..Dormancy::default() });
    cfg.pd = Some(PdAssist { fade: T::of(0.3), ..PdAssist::default() });
    cfg.divergence = Some(Divergence { s_bound: T::of(0.4), window: T::of(0.05) });
    cfg
}

/// A prior with random weights on every third row and zero rows elsewhere, from a fresh
/// controller's centers.
fn prior<T: Real, const K: usize>(cfg: Config<T>, rng: &mut Rng) -> Network<T, K> {
    let mut c = Controller::<T, K>::new(cfg).unwrap();
    let w = omr_core::nalgebra::SMatrix::<T, K, 3>::from_fn(|i, _| T::of(if i % 3 == 0 { rng.sym(5.0) } else { 0.0 }));
    c.set_weights(&w).unwrap();
    c.network().clone()
}

fn check<T: Real, const K: usize>(fresh: Controller<T, K>, seed: u64) {
    let wheels = WheelLayout::<T, 4>::mecanum(T::of(0.2), T::of(0.2), T::of(0.05), T::of(2.0)).unwrap();
    let mut rng = Rng::new(seed);
    let mut c = fresh.clone();
    let (mut moved, mut placed, mut saturated) = (0, 0, 0);
    for k in 0..3000 {
        let inp = sweep::<T>(k, &mut rng);
        let before = (*c.centers(), c.awake());
        let (o, _) = c.step_with_wheels(&inp, T::of(1e-3), &wheels);
        moved += usize::from(o.awake != before.1);
        placed += usize::from(c.centers().row_iter().any(|r| !before.0.row_iter().any(|b| b == r)));
        saturated += usize::from(o.faults.contains(omr_core::Faults::SATURATED));
    }
    assert!(moved > 5 && placed > 0, "the history exercised dormancy: {moved} awake changes, {placed} placements");
    assert!(saturated > 0, "and the anti-windup memory");
    assert!(saved(&c) != saved(&fresh), "the state moved away from the constructed one");
    c.reset();
    assert!(saved(&c) == saved(&fresh), "reset: the saved state is the constructed one");
    let mut f = fresh.clone();
    for k in 0..2000 {
        let inp = sweep::<T>(k, &mut rng);
        let dt = T::of(if k % 7 == 0 { 2e-3 } else { 1e-3 });
        let (oc, ac) = c.step_with_wheels(&inp, dt, &wheels);
        let (of, af) = f.step_with_wheels(&inp, dt, &wheels);
        assert_eq!(output_bits(&oc), output_bits(&of), "step {k}: outputs");
        assert_eq!(format!("{:?} {:?}", oc.pd, oc.awake), format!("{:?} {:?}", of.pd, of.awake), "step {k}: pd, awake");
        assert_eq!(format!("{ac:?}"), format!("{af:?}"), "step {k}: wheel allocation");
        assert_eq!(state_bits(&c), state_bits(&f), "step {k}: centers, widths, weights, phi, ||W||");
        assert_eq!(c.neuron_ids(), f.neuron_ids(), "step {k}: ids");
        if k % 100 == 0 {
            assert!(saved(&c) == saved(&f), "step {k}: saved state");
        }
    }
    assert!(saved(&c) == saved(&f), "saved state at the end");
}

#[test]
fn reset_is_a_fresh_controller_f64() {
    let cfg = config::<f64>();
    check(Controller::<f64, 100>::new(cfg).unwrap(), 1);
    let p = prior::<f64, 100>(cfg, &mut Rng::new(2));
    check(Controller::<f64, 100>::from_prior(cfg, p).unwrap(), 3);
}

#[test]
fn reset_is_a_fresh_controller_f32() {
    let cfg = config::<f32>();
    check(Controller::<f32, 64>::new(cfg).unwrap(), 4);
    let p = prior::<f32, 64>(cfg, &mut Rng::new(5));
    check(Controller::<f32, 64>::from_prior(cfg, p).unwrap(), 6);
}
