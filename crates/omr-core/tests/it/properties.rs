//! Properties that hold for every input, checked with proptest for f32 and f64:
//!
//! - any finite input and any finite `dt`, over a sequence of steps, on a random
//!   network with a random weight bound, gives a finite `tau` and finite terms, and the
//!   weights stay finite with `||W||_F <= w_max` (the norm computed here, in f64 with
//!   compensated summation, not taken from the controller);
//! - `J J^T = J^T J = I` within a few eps for any finite heading, and `to_world`,
//!   `to_body`, `derivative_times` agree with the matrix (and, in f64, with a central
//!   difference of `J`);
//! - the heading error across the +-pi seam is the short way round, and `wrap_angle`
//!   returns a value in (-pi, pi] that differs from its argument by a multiple of 2 pi.

use crate::common;

use common::frobenius;
use omr_core::nalgebra::{Matrix3, SMatrix, SVector, Vector3};
use omr_core::{Config, Controller, INPUTS, Input, Real, Rotation, wrap_angle};
use proptest::prelude::*;

const K: usize = 25;

fn input_from<T: Real>(x: &[T; 15]) -> Input<T> {
    let v = |i: usize| Vector3::new(x[i], x[i + 1], x[i + 2]);
    Input { q: v(0), v: v(3), q_d: v(6), dq_d: v(9), ddq_d: v(12) }
}

fn check_finite<T: Real>(o: &omr_core::Output<T>, what: &str) -> Result<(), TestCaseError> {
    for (name, v) in ["tau", "network", "feedback", "robust", "e", "de", "s", "s_b"].iter().zip(common::vectors(o)) {
        prop_assert!(v.iter().all(|x| x.is_finite()), "{what}: {name} = {v:?}, faults {:?}", o.faults);
    }
    prop_assert!(o.w_norm.is_finite(), "{what}: w_norm");
    prop_assert!(o.dt_used.is_finite(), "{what}: dt_used");
    Ok(())
}

/// Runs `steps` on a controller with the given network and checks every property.
fn run_steps<T: Real>(
    cfg: Config<T>,
    centers: &[T],
    widths: &[T],
    weights: &[T],
    steps: &[([T; 15], T)],
) -> Result<(), TestCaseError> {
    let mut ctrl = Controller::<T, K>::new(cfg).expect("valid config");
    ctrl.set_centers(&SMatrix::<T, K, INPUTS>::from_column_slice(centers)).expect("finite centers");
    ctrl.set_widths(&SVector::<T, K>::from_column_slice(widths)).expect("valid widths");
    let mut w = SMatrix::<T, K, 3>::from_column_slice(weights);
    let n = frobenius(&w);
    let w_max = cfg.w_max.to_f64();
    if n > 0.5 * w_max {
        w *= T::of(0.5 * w_max / n);
    }
    ctrl.set_weights(&w).expect("weights within w_max");
    for (i, (x, dt)) in steps.iter().enumerate() {
        let out = ctrl.step(&input_from(x), *dt);
        let what = format!("step {i}, dt {dt:?}, input {x:?}");
        check_finite(&out, &what)?;
        prop_assert!(ctrl.weights().iter().all(|x| x.is_finite()), "{what}: weights not finite");
        let n = frobenius(ctrl.weights());
        prop_assert!(n <= w_max, "{what}: ||W||_F = {n:e} > w_max = {w_max:e}");
        // The controller's own norm agrees with the independent one: relatively, down to
        // where its sum of squares underflows (sqrt(MIN_POSITIVE), ~1e-19 in f32).
        let own = out.w_norm.to_f64();
        let floor = 16.0 * T::MIN_POSITIVE.to_f64().sqrt();
        prop_assert!((own - n).abs() <= 1e3 * T::EPS.to_f64() * n + floor, "{what}: {own} vs {n}");
    }
    Ok(())
}

fn rotation_checks<T: Real>(phi: T, w: T, x: [T; 3]) -> Result<(), TestCaseError> {
    let r = Rotation::new(phi);
    let j = r.matrix();
    let eps = T::EPS.to_f64();
    for p in [j * j.transpose(), j.transpose() * j] {
        let d = (p - Matrix3::identity()).abs().max().to_f64();
        prop_assert!(d <= 4.0 * eps, "phi = {phi:?}: |J J^T - I| = {d:e}");
    }
    // det J = +1: a rotation, not a reflection.
    prop_assert!((j.determinant().to_f64() - 1.0).abs() <= 4.0 * eps);
    let x = Vector3::new(x[0], x[1], x[2]);
    let scale = x.abs().max().to_f64().max(T::MIN_POSITIVE.to_f64());
    let close = |a: Vector3<T>, b: Vector3<T>| (a - b).abs().max().to_f64() <= 4.0 * eps * scale;
    prop_assert!(close(r.to_world(&x), j * x));
    prop_assert!(close(r.to_body(&x), j.transpose() * x));
    prop_assert!(close(r.to_body(&r.to_world(&x)), x));
    // dJ x = w [[-s, -c, 0], [c, -s, 0], [0, 0, 0]] x, built from the matrix entries.
    let (c, s) = (j[(0, 0)], j[(1, 0)]);
    let o = T::zero();
    let dj = Matrix3::new(-s, -c, o, c, -s, o, o, o, o) * w;
    let got = r.derivative_times(w, &x);
    let tol = 4.0 * eps * scale * w.abs().to_f64().max(T::MIN_POSITIVE.to_f64());
    prop_assert!((got - dj * x).abs().max().to_f64() <= tol);
    Ok(())
}

/// The heading error for `q_d[2] = pi - a + 2 pi n`, `q[2] = -pi + b + 2 pi m` is
/// `-(a + b)` (and the mirrored case `a + b`): the short way across the seam.
fn seam_checks<T: Real>(a: f64, b: f64, n: i32, m: i32) -> Result<(), TestCaseError> {
    use std::f64::consts::PI;
    let mut ctrl = Controller::<T, K>::new(Config::paper()).unwrap();
    let tau = 2.0 * PI;
    let eps = T::EPS.to_f64();
    // Each heading carries a rounding of its own magnitude; the wrap adds a few more.
    let tol = 16.0 * eps * (PI + tau * (n.abs() + m.abs()) as f64);
    for (qd, q, want) in [
        (PI - a + tau * n as f64, -PI + b + tau * m as f64, -(a + b)),
        (-PI + a + tau * n as f64, PI - b + tau * m as f64, a + b),
    ] {
        let mut inp = Input::<T>::zeros();
        inp.q_d[2] = T::of(qd);
        inp.q[2] = T::of(q);
        let out = ctrl.step(&inp, T::of(0.001));
        let e = out.e[2].to_f64();
        prop_assert!((e - want).abs() <= tol, "q_d = {qd}, q = {q}: e = {e}, want {want}");
        let direct = wrap_angle(T::of(qd) - T::of(q)).to_f64();
        prop_assert!((direct - want).abs() <= tol, "wrap_angle: {direct}, want {want}");
    }
    Ok(())
}

fn wrap_checks<T: Real>(a: T) -> Result<(), TestCaseError> {
    use std::f64::consts::PI;
    let r = wrap_angle(a);
    let pi = T::pi();
    prop_assert!(r > -pi && r <= pi, "wrap_angle({a:?}) = {r:?}");
    let (a64, r64) = (a.to_f64(), r.to_f64());
    if a64.abs() <= 1e4 {
        // a - r is a multiple of 2 pi (computed in f64; a and r are exact there).
        let d = a64 - r64;
        let k = (d / (2.0 * PI)).round();
        let off = (d - 2.0 * PI * k).abs();
        let tol = 8.0 * T::EPS.to_f64() * PI + 4.0 * f64::EPSILON * a64.abs();
        prop_assert!(off <= tol, "wrap_angle({a:?}) = {r:?}, off a multiple of 2 pi by {off:e}");
    }
    Ok(())
}

/// Builds a config from twelve drawn gains and runs the steps on it.
fn config_property<T: Real>(g: &[T; 12], split: T, steps: &[([T; 15], T)]) -> Result<(), TestCaseError> {
    let mut cfg = Config::<T>::paper();
    cfg.kd = Vector3::new(g[0], g[1], g[2]);
    cfg.lam = Vector3::new(g[3], g[4], g[5]);
    cfg.gamma = Vector3::new(g[6], g[7], g[8]);
    cfg.zeta = g[9];
    // eps_n + d_b must be finite: split one drawn value between them.
    cfg.eps_n = g[10] * split;
    cfg.d_b = g[10] * (T::one() - split);
    cfg.boundary_layer = g[11];
    prop_assume!(cfg.validate().is_ok());
    run_steps(cfg, &[T::zero(); K * INPUTS], &[T::one(); K], &[T::zero(); K * 3], steps)
}

macro_rules! props {
    ($name:ident, $t:ident) => {
        mod $name {
            use super::*;
            use proptest::num::$t as num;

            /// Any finite value: mostly moderate, often huge or tiny, sometimes exactly
            /// 0 or +-1e30, and every exponent through `NORMAL | SUBNORMAL`.
            fn finite() -> impl Strategy<Value = $t> {
                prop_oneof![
                    4 => -10.0..10.0 as $t,
                    2 => -1e4..1e4 as $t,
                    2 => num::POSITIVE | num::NEGATIVE | num::NORMAL | num::SUBNORMAL | num::ZERO,
                    1 => prop_oneof![Just(0.0), Just(1e30), Just(-1e30), Just($t::MAX), Just($t::MIN_POSITIVE)],
                    1 => -1e-30..1e-30 as $t,
                ]
            }

            fn dt() -> impl Strategy<Value = $t> {
                prop_oneof![4 => 1e-4..0.05 as $t, 1 => 0.05..10.0 as $t, 1 => finite()]
            }

            fn w_max() -> impl Strategy<Value = $t> {
                // The smallest bound the config accepts (machine epsilon): below it
                // ||W||^2 of weights near the bound could underflow.
                let tiny = $t::EPSILON;
                prop_oneof![Just($t::INFINITY), 0.01..100.0 as $t, Just(tiny), Just($t::MAX)]
            }

            fn step() -> impl Strategy<Value = ([$t; 15], $t)> {
                (proptest::array::uniform::<_, 15>(finite()), dt())
            }

            proptest! {
                /// Paper gains, a random network, a random weight bound, any steps.
                #[test]
                fn any_finite_input_gives_finite_output_and_bounded_weights(
                    w_max in w_max(),
                    delta in prop_oneof![Just(0.0 as $t), 0.0..1.0 as $t],
                    centers in proptest::collection::vec(prop_oneof![4 => -2.0..2.0 as $t, 1 => finite()], K * INPUTS),
                    widths in proptest::collection::vec(0.05..20.0 as $t, K),
                    weights in proptest::collection::vec(-50.0..50.0 as $t, K * 3),
                    steps in proptest::collection::vec(step(), 1..16),
                ) {
                    let mut cfg = Config::<$t>::paper();
                    cfg.w_max = w_max;
                    cfg.boundary_layer = delta;
                    run_steps(cfg, &centers, &widths, &weights, &steps)?;
                }

                /// Moderate inputs (so that steps are not refused as out of range) with
                /// gains that make the weights grow fast: the bound of step 13 is hit.
                #[test]
                fn weight_bound_holds_while_adapting_hard(
                    w_max in 0.01..10.0 as $t,
                    gamma in 1.0..1e4 as $t,
                    centers in proptest::collection::vec(-1.0..1.0 as $t, K * INPUTS),
                    steps in proptest::collection::vec(
                        (proptest::array::uniform::<_, 15>(-3.0..3.0 as $t), 1e-4..0.05 as $t), 1..40),
                ) {
                    let mut cfg = Config::<$t>::paper();
                    cfg.w_max = w_max;
                    cfg.gamma = Vector3::repeat(gamma);
                    run_steps(cfg, &centers, &[1.0; K], &[0.0; K * 3], &steps)?;
                }

                /// Every gain anywhere in [0, 1e6] (including subnormal and zero values),
                /// with moderate inputs.
                #[test]
                fn any_config_with_gains_up_to_1e6_gives_finite_output(
                    g in proptest::array::uniform::<_, 12>(prop_oneof![
                        3 => 0.0..1e3 as $t, 1 => 0.0..1e6 as $t, 1 => num::POSITIVE | num::SUBNORMAL | num::ZERO]),
                    split in 0.0..1.0 as $t,
                    steps in proptest::collection::vec(
                        (proptest::array::uniform::<_, 15>(-3.0..3.0 as $t), 1e-4..0.05 as $t), 1..10),
                ) {
                    config_property(&g, split, &steps)?;
                }

                /// The same over the whole valid range of every gain (any finite value
                /// >= 0). This once failed: huge `gamma * zeta` made the leakage factor of
                /// step 12 overflow to -inf (`-inf * 0` turned zero weights into NaN), and
                /// huge `eps_n + d_b` over a small `max(||s_b||, delta)` made the robust
                /// term inf/NaN. See tests/regression_overflow.rs.
                #[test]
                fn any_valid_config_gives_finite_output(
                    g in proptest::array::uniform::<_, 12>(prop_oneof![
                        3 => 0.0..1e3 as $t, 1 => num::POSITIVE | num::NORMAL | num::SUBNORMAL | num::ZERO]),
                    split in 0.0..1.0 as $t,
                    steps in proptest::collection::vec(
                        (proptest::array::uniform::<_, 15>(-3.0..3.0 as $t), 1e-4..0.05 as $t), 1..10),
                ) {
                    config_property(&g, split, &steps)?;
                }

                #[test]
                fn rotation_is_orthonormal(phi in finite(), w in -10.0..10.0 as $t,
                                           x in proptest::array::uniform::<_, 3>(-1e3..1e3 as $t)) {
                    rotation_checks(phi, w, x)?;
                }

                #[test]
                fn heading_error_across_the_seam_is_short(a in 0.0..1.5f64, b in 0.0..1.5f64,
                                                         n in -2i32..=2, m in -2i32..=2) {
                    seam_checks::<$t>(a, b, n, m)?;
                }

                #[test]
                fn wrap_angle_is_in_range_and_a_multiple_of_two_pi_away(
                    a in prop_oneof![3 => -20.0..20.0 as $t, 1 => -1e4..1e4 as $t, 1 => finite()]) {
                    wrap_checks(a)?;
                }
            }
        }
    };
}

props!(f64_props, f64);
props!(f32_props, f32);

proptest! {
    /// In f64, `derivative_times` is the time derivative of `J(phi(t))` with
    /// `dphi/dt = w`: compared with a central difference of our own `J` (step 1e-5:
    /// truncation ~1e-11, round-off ~1e-11).
    #[test]
    fn derivative_matches_central_difference(phi in -20.0..20.0f64, w in -10.0..10.0f64,
                                             x in proptest::array::uniform::<_, 3>(-10.0..10.0f64)) {
        let h = 1e-5;
        let jm = |p: f64| Matrix3::new(p.cos(), -p.sin(), 0.0, p.sin(), p.cos(), 0.0, 0.0, 0.0, 1.0);
        let x = Vector3::from(x);
        let fd = (jm(phi + h) - jm(phi - h)) / (2.0 * h) * w * x;
        let got = Rotation::new(phi).derivative_times(w, &x);
        prop_assert!((got - fd).norm() <= 1e-8 * (1.0 + w.abs() * x.norm()), "{got:?} vs {fd:?}");
    }
}
