//! Two exact behaviours of the step:
//!
//! - all-zero input with zero weights gives exactly zero output, every term, and the
//!   weights stay exactly zero (f32 and f64, several K, paper and random networks);
//! - the robust term of step 10, `alpha = (eps_n + d_b) s_b / max(||s_b||, delta)`:
//!   continuous across the boundary layer `||s_b|| = delta` (Lipschitz with constant
//!   `(eps_n + d_b) / delta`), discontinuous at `s_b = 0` when `delta = 0`, of magnitude
//!   exactly `eps_n + d_b` outside the layer, linear in `s_b` inside, and always along
//!   `s_b`.
//!
//! Inputs are built so that `s_b` is what the test wants: `v = 0`, `q_d = q`, and
//! `dq_d = J(phi) u` with our own `J`, so that `e = 0`, `s = dq_d` and `s_b = J^T s = u`
//! up to round-off. Expected values are computed here from the `s_b` that the step
//! reports (itself checked against an independent computation in contract.rs).

use crate::common;

use common::{Raw, RawNet, Rng, input_of};
use omr_core::nalgebra::Vector3;
use omr_core::{Config, Controller, Faults, Output, Real};
use proptest::prelude::*;

// ---------------------------------------------------------------------------------
// Zero in, zero out.
// ---------------------------------------------------------------------------------

fn zero_in_zero_out<T: Real, const K: usize>(random_net: bool) {
    let mut ctrl = Controller::<T, K>::new(Config::paper()).unwrap();
    if random_net {
        let mut rng = Rng::new(K as u64);
        let mut net = RawNet::random(&mut rng, K, 1.0, (0.3, 3.0), 1.0);
        net.w.iter_mut().for_each(|w| *w = [0.0; 3]);
        net.install(&mut ctrl);
    }
    for dt in [1e-3, 1e-2, 0.05, 1e-6] {
        let out = ctrl.step(&input_of::<T>(&[[0.0; 3]; 5]), T::of(dt));
        assert_eq!(out.faults, Faults::empty());
        for (name, v) in
            ["tau", "network", "feedback", "robust", "e", "de", "s", "s_b"].iter().zip(common::vectors(&out))
        {
            assert!(v.iter().all(|&x| x == T::zero()), "K = {K}: {name} = {v:?}");
        }
        assert_eq!(out.w_norm, T::zero());
        assert!(ctrl.weights().iter().all(|&x| x == T::zero()));
        assert_eq!(ctrl.weight_norm(), T::zero());
        // The network did run: the hidden layer is not trivially zero.
        assert!(ctrl.phi().iter().any(|&p| p > T::zero()), "K = {K}: phi all zero");
    }
}

#[test]
fn all_zero_input_with_zero_weights_gives_exactly_zero_f64() {
    zero_in_zero_out::<f64, 1>(false);
    zero_in_zero_out::<f64, 5>(true);
    zero_in_zero_out::<f64, 25>(false);
    zero_in_zero_out::<f64, 25>(true);
    zero_in_zero_out::<f64, 100>(true);
}

#[test]
fn all_zero_input_with_zero_weights_gives_exactly_zero_f32() {
    zero_in_zero_out::<f32, 1>(false);
    zero_in_zero_out::<f32, 13>(true);
    zero_in_zero_out::<f32, 25>(false);
    zero_in_zero_out::<f32, 25>(true);
    zero_in_zero_out::<f32, 100>(true);
}

// ---------------------------------------------------------------------------------
// The robust term.
// ---------------------------------------------------------------------------------

/// The input whose `s_b` is `u` (up to round-off) at heading `phi`.
fn input_for(phi: f64, u: [f64; 3]) -> Raw {
    let (s, c) = (phi.sin(), phi.cos());
    let q = [0.3, -0.2, phi];
    let dq_d = [c * u[0] - s * u[1], s * u[0] + c * u[1], u[2]];
    [q, [0.0; 3], q, dq_d, [0.0; 3]]
}

fn robust_at<T: Real>(cfg: Config<T>, phi: f64, u: [f64; 3]) -> Output<T> {
    let mut ctrl = Controller::<T, 25>::new(cfg).unwrap();
    let out = ctrl.step(&input_of::<T>(&input_for(phi, u)), T::of(1e-3));
    assert!(out.faults.is_empty());
    out
}

fn cfg_with<T: Real>(delta: f64) -> Config<T> {
    let mut cfg = Config::<T>::paper();
    cfg.boundary_layer = T::of(delta);
    cfg
}

fn f64v<T: Real>(v: &Vector3<T>) -> Vector3<f64> {
    v.map(|x| x.to_f64())
}

/// At heading 0, `J = I` exactly, so `s_b = u` exactly and radii are exact.
#[test]
fn robust_term_is_continuous_across_the_boundary_layer() {
    let c = 0.5 + 5.0; // eps_n + d_b of the paper config
    let mut rng = Rng::new(30);
    for delta in [0.05, 1e-3, 1.0] {
        let cfg = cfg_with::<f64>(delta);
        for _ in 0..20 {
            let mut d = rng.vec3(1.0);
            let n = d.iter().map(|x| x * x).sum::<f64>().sqrt();
            d.iter_mut().for_each(|x| *x /= n);
            let at = |r: f64| f64v(&robust_at(cfg, 0.0, [d[0] * r, d[1] * r, d[2] * r]).robust);
            let (lo, hi) = (at(delta * (1.0 - 1e-9)), at(delta * (1.0 + 1e-9)));
            let jump = (hi - lo).norm();
            // The exact jump is c * 1e-9 (inside: c r / delta; outside: c).
            assert!(jump <= 2e-9 * c, "delta {delta}: jump {jump:e}");
            assert!((jump - 1e-9 * c).abs() <= 1e-12 * c, "delta {delta}: jump {jump:e}");
            // Lipschitz with constant c / delta on a grid through the layer's edge.
            let mut prev = (0.0, at(0.0));
            for i in 1..=300 {
                let r = 3.0 * delta * i as f64 / 300.0;
                let a = at(r);
                let lip = (a - prev.1).norm() / (r - prev.0);
                assert!(lip <= c / delta * (1.0 + 1e-9), "delta {delta}, r {r}: slope {lip}");
                prev = (r, a);
            }
        }
    }
}

#[test]
fn robust_term_with_delta_zero_is_the_papers_discontinuous_term() {
    let c = 5.5;
    let cfg = cfg_with::<f64>(0.0);
    let zero = f64v(&robust_at(cfg, 0.0, [0.0; 3]).robust);
    assert_eq!(zero, Vector3::zeros());
    for r in [1e-9, 1e-100, 1e-150, 1.0, 1e6] {
        for d in [[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, 1.0]] {
            let a = f64v(&robust_at(cfg, 0.0, [d[0] * r, d[1] * r, d[2] * r]).robust);
            // A unit vector times c, however small s_b is: a jump of c at 0.
            assert!((a.norm() - c).abs() <= 1e-14 * c, "r {r:e}: |alpha| = {}", a.norm());
            let b = f64v(&robust_at(cfg, 0.0, [-d[0] * r, -d[1] * r, -d[2] * r]).robust);
            assert!(((a - b).norm() - 2.0 * c).abs() <= 1e-13 * c, "r {r:e}: jump across 0");
        }
    }
}

fn magnitude_and_direction<T: Real>(delta: f64, phi: f64, u: [f64; 3]) -> Result<(), TestCaseError> {
    let cfg = cfg_with::<T>(delta);
    let c = (cfg.eps_n + cfg.d_b).to_f64();
    let out = robust_at(cfg, phi, u);
    let a = f64v(&out.robust);
    let sb = f64v(&out.s_b);
    let nsb = sb.norm();
    let eps = T::EPS.to_f64();
    if nsb == 0.0 {
        prop_assert_eq!(a, Vector3::zeros());
        return Ok(());
    }
    // Along s_b: parallel and the same way.
    prop_assert!(a.cross(&sb).norm() <= 16.0 * eps * a.norm() * nsb);
    prop_assert!(a.dot(&sb) > 0.0);
    if nsb > delta {
        prop_assert!((a.norm() - c).abs() <= 16.0 * eps * c, "outside: |alpha| = {}, c = {c}", a.norm());
    } else {
        // Linear: alpha = (c / delta) s_b.
        let want = sb * (c / delta);
        prop_assert!((a - want).norm() <= 16.0 * eps * want.norm(), "inside: {a:?} vs {want:?}");
        // Doubling s_b (still inside) doubles alpha.
        if 2.0 * nsb <= delta * (1.0 - 1e-3) {
            let a2 = f64v(&robust_at(cfg, phi, [2.0 * u[0], 2.0 * u[1], 2.0 * u[2]]).robust);
            prop_assert!((a2 - a * 2.0).norm() <= 32.0 * eps * a2.norm());
        }
    }
    Ok(())
}

macro_rules! robust_props {
    ($name:ident, $t:ty) => {
        mod $name {
            use super::*;
            proptest! {
                /// Random boundary layers, headings (far beyond +-pi) and s_b spanning
                /// both sides of the layer.
                #[test]
                fn robust_magnitude_is_c_outside_and_linear_inside(
                    delta in prop_oneof![Just(0.0), 1e-3..2.0f64],
                    phi in -20.0..20.0f64,
                    dir in proptest::array::uniform::<_, 3>(-1.0..1.0f64),
                    r in prop_oneof![0.0..3.0f64, 0.0..0.01f64],
                ) {
                    let n = dir.iter().map(|x| x * x).sum::<f64>().sqrt();
                    prop_assume!(n > 1e-3);
                    let u = [dir[0] / n * r, dir[1] / n * r, dir[2] / n * r];
                    magnitude_and_direction::<$t>(delta, phi, u)?;
                }
            }
        }
    };
}

robust_props!(f64_robust, f64);
robust_props!(f32_robust, f32);
