//! The Gaussian RBF network (eqs. 3-5) and the two hot loops of the step.
//!
//! Layout: nalgebra matrices are column-major, so `centres: K x 12` stores each input
//! coordinate contiguously across neurons and `weights: K x 3` each output across
//! neurons. Both loops walk neurons in blocks of [`LANES`] with lane-wise accumulators,
//! which is what lets the compiler keep whole blocks in vector registers without
//! reassociating any floating-point sum: the result does not depend on the vector width.

use core::fmt;

use nalgebra::{SMatrix, SVector, Vector3};

use crate::Real;

/// Number of network inputs: `X = [dv_r, v_r, v, q]`.
pub const INPUTS: usize = 12;

/// Neurons per block in the hot loops. Eight f64 fill one AVX-512 register (two AVX2).
pub(crate) const LANES: usize = 8;

/// Refuses a width whose `1 / (2 sigma^2)` is not a finite positive number.
pub(crate) fn check_width<T: Real>(sigma: T) -> Result<T, ()> {
    if !(sigma.is_finite() && sigma > T::zero()) {
        return Err(());
    }
    let inv = T::one() / (T::of(2.0) * sigma * sigma);
    if inv.is_finite() && inv > T::zero() { Ok(inv) } else { Err(()) }
}

/// Why a write to the network was refused. The network keeps its previous values.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum NetworkError {
    /// An entry is NaN or infinite. `index` is the flat column-major index.
    NotFinite {
        /// `"centres"`, `"widths"` or `"weights"`.
        what: &'static str,
        /// Column-major index of the first bad entry.
        index: usize,
    },
    /// A width is zero, negative, or so small that `1 / (2 sigma^2)` overflows.
    BadWidth {
        /// Index of the first bad width.
        index: usize,
    },
    /// The weights' Frobenius norm exceeds the configured `w_max`.
    AboveWeightBound,
}

impl fmt::Display for NetworkError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::NotFinite { what, index } => write!(f, "{what}[{index}] is not finite"),
            Self::BadWidth { index } => {
                write!(f, "widths[{index}] must be positive and large enough that 1/(2 sigma^2) is finite")
            }
            Self::AboveWeightBound => write!(f, "weights: Frobenius norm exceeds w_max"),
        }
    }
}

impl core::error::Error for NetworkError {}

/// The RBF network: centres, widths and output weights of `K` Gaussian neurons.
#[derive(Clone, Debug, PartialEq)]
pub struct Network<T: Real, const K: usize> {
    pub(crate) centres: SMatrix<T, K, INPUTS>,
    pub(crate) widths: SVector<T, K>,
    /// `1 / (2 sigma_i^2)`, kept in step with `widths`.
    pub(crate) inv_two_sigma2: SVector<T, K>,
    pub(crate) weights: SMatrix<T, K, 3>,
}

impl<T: Real, const K: usize> Network<T, K> {
    /// Centres uniform in `[-range, range]^12` from xoshiro256++ seeded with `seed`,
    /// every width `width` (already validated), zero weights.
    pub(crate) fn seeded(seed: u64, range: T, width: T, inv: T) -> Self {
        use rand_core::{Rng, SeedableRng};
        let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(seed);
        let mut centres = SMatrix::<T, K, INPUTS>::zeros();
        for c in centres.iter_mut() {
            // 53 random bits -> uniform in [0, 1).
            let u = (rng.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64);
            *c = T::of(2.0 * u - 1.0) * range;
        }
        Self {
            centres,
            widths: SVector::repeat(width),
            inv_two_sigma2: SVector::repeat(inv),
            weights: SMatrix::zeros(),
        }
    }

    /// Centres, one row per neuron, one column per (scaled) input.
    pub fn centres(&self) -> &SMatrix<T, K, INPUTS> {
        &self.centres
    }

    /// Widths `sigma_i`.
    pub fn widths(&self) -> &SVector<T, K> {
        &self.widths
    }

    /// Output weights `W` (K x 3), one column per output `[Fx, Fy, Mz]`.
    pub fn weights(&self) -> &SMatrix<T, K, 3> {
        &self.weights
    }

    /// The hidden layer alone (step 7) on an already scaled input, for benchmarks.
    #[doc(hidden)]
    pub fn hidden_layer(&self, x: &[T; INPUTS], phi: &mut SVector<T, K>) {
        hidden_layer(x, &self.centres, &self.inv_two_sigma2, phi);
    }

    pub(crate) fn set_centres(&mut self, c: &SMatrix<T, K, INPUTS>) -> Result<(), NetworkError> {
        if let Some(index) = c.iter().position(|x| !x.is_finite()) {
            return Err(NetworkError::NotFinite { what: "centres", index });
        }
        self.centres = *c;
        Ok(())
    }

    pub(crate) fn set_widths(&mut self, w: &SVector<T, K>) -> Result<(), NetworkError> {
        let mut inv = SVector::<T, K>::zeros();
        for (i, (&sigma, slot)) in w.iter().zip(inv.iter_mut()).enumerate() {
            if !sigma.is_finite() {
                return Err(NetworkError::NotFinite { what: "widths", index: i });
            }
            *slot = check_width(sigma).map_err(|_| NetworkError::BadWidth { index: i })?;
        }
        self.widths = *w;
        self.inv_two_sigma2 = inv;
        Ok(())
    }

    /// Validates and stores `w`; returns its squared Frobenius norm.
    pub(crate) fn set_weights(&mut self, w: &SMatrix<T, K, 3>, w_max: T) -> Result<T, NetworkError> {
        if let Some(index) = w.iter().position(|x| !x.is_finite()) {
            return Err(NetworkError::NotFinite { what: "weights", index });
        }
        let n2 = frobenius2(w);
        // Written so that an overflowing sum of squares (inf) is refused too.
        if !(n2.is_finite() && T::sqrt_fast(n2) <= w_max) {
            return Err(NetworkError::AboveWeightBound);
        }
        self.weights = *w;
        Ok(n2)
    }
}

/// Squared Frobenius norm, accumulated lane-wise exactly as the fused pass does.
pub(crate) fn frobenius2<T: Real, const K: usize>(w: &SMatrix<T, K, 3>) -> T {
    let mut acc = [T::zero(); LANES];
    for j in 0..3 {
        let col = column(w, j);
        for (i, &x) in col.iter().enumerate() {
            acc[i % LANES] += x * x;
        }
    }
    sum_lanes(&acc)
}

#[inline(always)]
fn column<T: Real, const R: usize, const C: usize>(m: &SMatrix<T, R, C>, j: usize) -> &[T] {
    &m.as_slice()[j * R..(j + 1) * R]
}

#[inline(always)]
fn column_mut<T: Real, const R: usize, const C: usize>(m: &mut SMatrix<T, R, C>, j: usize) -> &mut [T] {
    &mut m.as_mut_slice()[j * R..(j + 1) * R]
}

/// Sums the lane accumulators in a fixed pairwise order.
#[inline(always)]
fn sum_lanes<T: Real>(a: &[T; LANES]) -> T {
    ((a[0] + a[4]) + (a[2] + a[6])) + ((a[1] + a[5]) + (a[3] + a[7]))
}

/// Step 7: `phi_i = exp(-||x - c_i||^2 / (2 sigma_i^2))` for every neuron.
///
/// Blocks of `LANES` neurons; the last block overlaps the previous one when `K` is not a
/// multiple of `LANES`, which recomputes a few neurons with identical results instead of
/// running a scalar tail.
#[inline(always)]
pub(crate) fn hidden_layer<T: Real, const K: usize>(
    x: &[T; INPUTS],
    centres: &SMatrix<T, K, INPUTS>,
    inv_two_sigma2: &SVector<T, K>,
    phi: &mut SVector<T, K>,
) {
    let c = centres.as_slice();
    let inv = inv_two_sigma2.as_slice();
    let phi = phi.as_mut_slice();
    if K < LANES {
        for i in 0..K {
            let mut d2 = T::zero();
            for j in 0..INPUTS {
                let d = x[j] - c[j * K + i];
                d2 += d * d;
            }
            phi[i] = T::exp_nonpos(-(d2 * inv[i]));
        }
        return;
    }
    let mut start = 0;
    while start < K {
        let base = if start + LANES > K { K - LANES } else { start };
        let mut d2 = [T::zero(); LANES];
        for j in 0..INPUTS {
            let xj = x[j];
            // `first_chunk` cannot fail here (base + LANES <= K); the `else` keeps the hot
            // path free of a panic branch.
            let Some(col) = c[j * K + base..].first_chunk::<LANES>() else { return };
            for l in 0..LANES {
                let d = xj - col[l];
                d2[l] += d * d;
            }
        }
        let (Some(inv_b), Some(out)) = (inv[base..].first_chunk::<LANES>(), phi[base..].first_chunk_mut::<LANES>())
        else {
            return;
        };
        for l in 0..LANES {
            out[l] = T::exp_nonpos(-(d2[l] * inv_b[l]));
        }
        start += LANES;
    }
}

/// Steps 8 and 12 in one pass over `W`, the update written as
/// `w <- a_j w + b_j phi_i` with `a_j = 1 - dt gamma_j zeta ||s||`, `b_j = dt gamma_j s_b[j]`.
///
/// Returns `f_hat = W^T phi` with the weights *before* the update, and `||W_new||_F^2`.
#[inline(always)]
pub(crate) fn output_and_update<T: Real, const K: usize>(
    weights: &mut SMatrix<T, K, 3>,
    phi: &SVector<T, K>,
    a: &Vector3<T>,
    b: &Vector3<T>,
) -> (Vector3<T>, T) {
    let phi = phi.as_slice();
    let mut f_hat = Vector3::zeros();
    let mut n2 = [T::zero(); LANES];
    let blocks = K / LANES;
    for j in 0..3 {
        let (aj, bj) = (a[j], b[j]);
        let w = column_mut(weights, j);
        let mut f = [T::zero(); LANES];
        for blk in 0..blocks {
            let o = blk * LANES;
            for l in 0..LANES {
                let (wi, pi) = (w[o + l], phi[o + l]);
                f[l] += wi * pi;
                let nw = aj * wi + bj * pi;
                w[o + l] = nw;
                n2[l] += nw * nw;
            }
        }
        for i in blocks * LANES..K {
            let (wi, pi) = (w[i], phi[i]);
            let l = i % LANES;
            f[l] += wi * pi;
            let nw = aj * wi + bj * pi;
            w[i] = nw;
            n2[l] += nw * nw;
        }
        f_hat[j] = sum_lanes(&f);
    }
    (f_hat, sum_lanes(&n2))
}

/// `W^T phi` without touching the weights (used when adaptation is held).
#[inline(always)]
pub(crate) fn output<T: Real, const K: usize>(weights: &SMatrix<T, K, 3>, phi: &SVector<T, K>) -> Vector3<T> {
    let phi = phi.as_slice();
    let mut f_hat = Vector3::zeros();
    for j in 0..3 {
        let w = column(weights, j);
        let mut f = [T::zero(); LANES];
        for i in 0..K {
            f[i % LANES] += w[i] * phi[i];
        }
        f_hat[j] = sum_lanes(&f);
    }
    f_hat
}

/// Multiplies every weight by `k` (the projection of step 13).
pub(crate) fn scale_weights<T: Real, const K: usize>(weights: &mut SMatrix<T, K, 3>, k: T) {
    for w in weights.iter_mut() {
        *w *= k;
    }
}
