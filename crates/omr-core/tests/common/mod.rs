//! Helpers shared by the integration tests of omr-core: a seeded generator, random
//! networks and inputs, and bit-level comparisons. Nothing here computes an expected
//! value of the control law; each test file does that on its own.
#![allow(dead_code)]

use omr_core::nalgebra::{SMatrix, SVector, Vector3};
use omr_core::{Controller, INPUTS, Input, Output, Real};

/// SplitMix64 (Steele, Lea, Flood 2014): tiny, seeded, and unrelated to the
/// xoshiro generator the crate uses for its own centres.
#[derive(Clone, Debug)]
pub struct Rng(u64);

impl Rng {
    pub fn new(seed: u64) -> Self {
        Self(seed)
    }

    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }

    /// Uniform in [0, 1).
    pub fn unit(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// Uniform in [lo, hi).
    pub fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.unit()
    }

    /// Uniform in [-a, a).
    pub fn sym(&mut self, a: f64) -> f64 {
        self.range(-a, a)
    }

    pub fn vec3(&mut self, a: f64) -> [f64; 3] {
        [self.sym(a), self.sym(a), self.sym(a)]
    }

    pub fn below(&mut self, n: usize) -> usize {
        (self.next_u64() % n as u64) as usize
    }
}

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

/// A random network in plain arrays: centres (K x 12), widths (K), weights (K x 3).
#[derive(Clone, Debug)]
pub struct RawNet {
    pub c: Vec<[f64; INPUTS]>,
    pub sigma: Vec<f64>,
    pub w: Vec<[f64; 3]>,
}

impl RawNet {
    pub fn random(rng: &mut Rng, k: usize, centre: f64, sigma: (f64, f64), weight: f64) -> Self {
        let mut c = vec![[0.0; INPUTS]; k];
        for row in c.iter_mut() {
            for x in row.iter_mut() {
                *x = rng.sym(centre);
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
        ctrl.set_centres(&c).expect("finite centres");
        ctrl.set_widths(&s).expect("valid widths");
        ctrl.set_weights(&w).expect("weights within w_max");
    }
}

/// Frobenius norm of a K x 3 matrix computed in f64: entries scaled by a power of two
/// (exact) so that the largest is in [1, 2), squares exact through `mul_add`, summed
/// with Neumaier's compensation. Accurate to about one ulp of f64 whatever the scalar
/// and the magnitude of the entries: nothing overflows or underflows on the way.
pub fn frobenius<T: Real, const K: usize>(w: &SMatrix<T, K, 3>) -> f64 {
    let m = w.iter().map(|x| x.to_f64().abs()).fold(0.0, f64::max);
    if m == 0.0 || !m.is_finite() {
        return m;
    }
    let e = m.log2().floor() as i32;
    // 2^-e and 2^e, each applied as two factors so that no factor overflows.
    let (d1, d2) = (2f64.powi(-e / 2), 2f64.powi(-e + e / 2));
    let (u1, u2) = (2f64.powi(e / 2), 2f64.powi(e - e / 2));
    let mut sum = 0.0f64;
    let mut comp = 0.0f64;
    let mut add = |x: f64| {
        let t = sum + x;
        if sum.abs() >= x.abs() {
            comp += (sum - t) + x;
        } else {
            comp += (x - t) + sum;
        }
        sum = t;
    };
    for &x in w.iter() {
        let x = x.to_f64() * d1 * d2;
        let sq = x * x;
        add(sq);
        add(x.mul_add(x, -sq));
    }
    (sum + comp).sqrt() * u1 * u2
}

fn bits<T: Real>(x: T) -> u64 {
    x.to_f64().to_bits()
}

/// Every scalar of the controller's observable state, as bits, for exact comparison.
pub fn state_bits<T: Real, const K: usize>(c: &Controller<T, K>) -> Vec<u64> {
    let mut v = Vec::new();
    v.extend(c.centres().iter().map(|&x| bits(x)));
    v.extend(c.widths().iter().map(|&x| bits(x)));
    v.extend(c.weights().iter().map(|&x| bits(x)));
    v.extend(c.phi().iter().map(|&x| bits(x)));
    v.push(bits(c.weight_norm()));
    v
}

/// Every field of an output, as bits (faults as their integer).
pub fn output_bits<T: Real>(o: &Output<T>) -> Vec<u64> {
    let mut v = Vec::new();
    for x in [&o.tau, &o.network, &o.feedback, &o.robust, &o.e, &o.de, &o.s, &o.s_b] {
        v.extend(x.iter().map(|&x| bits(x)));
    }
    v.push(bits(o.w_norm));
    v.push(bits(o.dt_used));
    v.push(o.faults.bits() as u64);
    v
}

/// All eight vectors of an output.
pub fn vectors<T: Real>(o: &Output<T>) -> [Vector3<T>; 8] {
    [o.tau, o.network, o.feedback, o.robust, o.e, o.de, o.s, o.s_b]
}

/// `J(phi)^T x`, written out (the tests' own rotation, not the crate's).
pub fn to_body(phi: f64, x: [f64; 3]) -> [f64; 3] {
    let (s, c) = (phi.sin(), phi.cos());
    [c * x[0] + s * x[1], -s * x[0] + c * x[1], x[2]]
}

/// `J(phi) x`.
pub fn to_world(phi: f64, x: [f64; 3]) -> [f64; 3] {
    let (s, c) = (phi.sin(), phi.cos());
    [c * x[0] - s * x[1], s * x[0] + c * x[1], x[2]]
}

/// A vector of the crate's scalar as f64s.
pub fn f3<T: Real>(v: &Vector3<T>) -> [f64; 3] {
    [v[0].to_f64(), v[1].to_f64(), v[2].to_f64()]
}

/// Euclidean norm of a 3-vector.
pub fn norm3(x: [f64; 3]) -> f64 {
    (x[0] * x[0] + x[1] * x[1] + x[2] * x[2]).sqrt()
}
