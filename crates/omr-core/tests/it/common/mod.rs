//! Helpers shared by the integration tests of omr-core: a seeded generator, random
//! networks and inputs, and bit-level comparisons. Nothing here computes an expected
//! value of the control law; each test file does that on its own.
#![allow(dead_code)]

use omr_core::nalgebra::{SMatrix, SVector, Vector3};
use omr_core::{Controller, INPUTS, Input, Output, Real};

/// The generator, bit snapshots, the exact norm and the rotations live in omr-testkit
/// (shared with tests/ and the fuzz targets).
#[allow(unused_imports)] // each test file uses its own part
pub use omr_testkit::{Rng, frobenius, output_bits, to_body, to_world};

/// The 15 input entries as plain arrays: q, v, q_d, dq_d, ddq_d.
pub type Raw = [[f64; 3]; 5];

pub fn v3<T: Real>(a: [f64; 3]) -> Vector3<T> {
    Vector3::new(T::of(a[0]), T::of(a[1]), T::of(a[2]))
}

pub fn input_of<T: Real>(r: &Raw) -> Input<T> {
    Input { q: v3(r[0]), v: v3(r[1]), q_d: v3(r[2]), dq_d: v3(r[3]), ddq_d: v3(r[4]) }
}

/// Sets entry `idx` (0..15, in the order q, v, q_d, dq_d, ddq_d) of an input.
pub fn set_entry<T: Real>(inp: &mut Input<T>, idx: usize, x: T) {
    let v = match idx / 3 {
        0 => &mut inp.q,
        1 => &mut inp.v,
        2 => &mut inp.q_d,
        3 => &mut inp.dq_d,
        _ => &mut inp.ddq_d,
    };
    v[idx % 3] = x;
}

/// A random network in plain arrays: centers (K x 12), widths (K), weights (K x 3).
#[derive(Clone, Debug)]
pub struct RawNet {
    pub c: Vec<[f64; INPUTS]>,
    pub sigma: Vec<f64>,
    pub w: Vec<[f64; 3]>,
}

impl RawNet {
    pub fn random(rng: &mut Rng, k: usize, center: f64, sigma: (f64, f64), weight: f64) -> Self {
        let mut c = vec![[0.0; INPUTS]; k];
        for row in c.iter_mut() {
            for x in row.iter_mut() {
                *x = rng.sym(center);
            }
        }
        let sigma = (0..k).map(|_| rng.range(sigma.0, sigma.1)).collect();
        let w = (0..k).map(|_| rng.vec3(weight)).collect();
        Self { c, sigma, w }
    }

    /// Writes this network into a controller through the public setters.
    pub fn install<T: Real, const K: usize>(&self, ctrl: &mut Controller<T, K>) {
        assert_eq!(self.c.len(), K);
        let c = SMatrix::<T, K, INPUTS>::from_fn(|i, j| T::of(self.c[i][j]));
        let s = SVector::<T, K>::from_fn(|i, _| T::of(self.sigma[i]));
        let w = SMatrix::<T, K, 3>::from_fn(|i, j| T::of(self.w[i][j]));
        ctrl.set_centers(&c).expect("finite centers");
        ctrl.set_widths(&s).expect("valid widths");
        ctrl.set_weights(&w).expect("weights within w_max");
    }
}

fn bits<T: Real>(x: T) -> u64 {
    x.to_f64().to_bits()
}

/// Every scalar of the controller's observable state, as bits, for exact comparison.
pub fn state_bits<T: Real, const K: usize>(c: &Controller<T, K>) -> Vec<u64> {
    let mut v = Vec::new();
    v.extend(c.centers().iter().map(|&x| bits(x)));
    v.extend(c.widths().iter().map(|&x| bits(x)));
    v.extend(c.weights().iter().map(|&x| bits(x)));
    v.extend(c.phi().iter().map(|&x| bits(x)));
    v.push(bits(c.weight_norm()));
    v
}

/// All eight vectors of an output.
pub fn vectors<T: Real>(o: &Output<T>) -> [Vector3<T>; 8] {
    [o.tau, o.network, o.feedback, o.robust, o.e, o.de, o.s, o.s_b]
}

/// A vector of the crate's scalar as f64s.
pub fn f3<T: Real>(v: &Vector3<T>) -> [f64; 3] {
    [v[0].to_f64(), v[1].to_f64(), v[2].to_f64()]
}

/// Euclidean norm of a 3-vector.
pub fn norm3(x: [f64; 3]) -> f64 {
    (x[0] * x[0] + x[1] * x[1] + x[2] * x[2]).sqrt()
}
