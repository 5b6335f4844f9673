//! Offline fitting of a network to inverse-dynamics samples (the paper's RBF-NN-A).
//!
//! Samples are borrowed slices `(X_j, tau_j)`: `X_j` the 12 raw network inputs
//! `[dv_r, v_r, v, q]` (for recorded data, `dv_r = dv` and `v_r = v`), `tau_j` the wrench
//! that produced them. Nothing is allocated: the caller passes a scratch slice of at least
//! [`scratch_len`]`(K)` entries (a `static` buffer on firmware, a `Vec` on a host).
//!
//! The procedure, in order:
//! 1. **Centers**: seeded uniform in `[-range, range]^12` (the paper), or k-means++ seeding
//!    followed by Lloyd iterations on the scaled samples.
//! 2. **Widths**: one fixed value (the paper: 1), or `factor` times the distance to the
//!    nearest other center.
//! 3. **Weights** by ridge least squares, `(Phi^T Phi + ridge n I) W = Phi^T tau`
//!    (Cholesky, in the scratch slice).
//! 4. **Gradient refinement** of centers, widths and weights on the normalized error
//!    `E = mean_j sum_k ((f_hat_k(X_j) - tau_jk) / scale_k)^2 / 3`, `scale_k` the RMS of
//!    output `k` over the samples: full-batch gradient descent with the learning rate (the
//!    paper: 0.3), until `E <= target_error` (the paper: 0.01) or `max_epochs` (300). An
//!    epoch that would raise `E` is undone and the rate halved, so `E` never increases.
//!    `on_epoch(epoch, E)` reports every epoch (epoch 0 is the least-squares fit).

use core::fmt;

use nalgebra::{SMatrix, SVector};

use crate::Real;
use crate::network::{INPUTS, Network, check_width};

/// How the centers are placed.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum CenterInit<T: Real> {
    /// Uniform in `[-range, range]` per scaled input, from xoshiro256++ with `seed` (the paper).
    Random {
        /// Generator seed.
        seed: u64,
        /// Half-width of the box, in scaled input units.
        range: T,
    },
    /// k-means++ seeding on the scaled samples, then `iterations` Lloyd steps.
    KMeansPlusPlus {
        /// Generator seed.
        seed: u64,
        /// Lloyd iterations after seeding.
        iterations: usize,
    },
}

/// How the widths are set.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum WidthInit<T: Real> {
    /// Every width equal to this value (the paper: 1).
    Fixed(T),
    /// `factor` times the distance from each center to its nearest other center.
    NearestCenter {
        /// Multiplier of the nearest-center distance.
        factor: T,
    },
}

/// Options of [`fit`]. Defaults are the paper's where it gives them.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FitOptions<T: Real> {
    /// Center placement. Default `Random { seed: 0, range: 1 }`.
    pub centers: CenterInit<T>,
    /// Widths. Default `Fixed(1)`.
    pub widths: WidthInit<T>,
    /// Element-wise input scale; must equal the controller's `input_scale`. Default ones.
    pub input_scale: SVector<T, INPUTS>,
    /// Ridge regularization of the least-squares weights, relative to the sample count.
    /// Default `1e-6`. Must be finite and `> 0`.
    pub ridge: T,
    /// Gradient-descent learning rate on the normalized error. Default `0.3` (the paper).
    pub learning_rate: T,
    /// Maximum refinement epochs. Default `300` (the paper).
    pub max_epochs: usize,
    /// Stop when the normalized error is at or below this. Default `0.01` (the paper).
    pub target_error: T,
}

impl<T: Real> Default for FitOptions<T> {
    fn default() -> Self {
        Self {
            centers: CenterInit::Random { seed: 0, range: T::one() },
            widths: WidthInit::Fixed(T::one()),
            input_scale: SVector::repeat(T::one()),
            ridge: T::of(1e-6),
            learning_rate: T::of(0.3),
            max_epochs: 300,
            target_error: T::of(0.01),
        }
    }
}

/// What [`fit`] achieved.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FitReport<T: Real> {
    /// Normalized error of the least-squares weights (before refinement).
    pub least_squares_error: T,
    /// Normalized error at the end.
    pub final_error: T,
    /// Refinement epochs run.
    pub epochs: usize,
    /// True if `final_error <= target_error`.
    pub converged: bool,
}

/// Why [`fit`] refused.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum FitError {
    /// No samples, or `x` and `tau` of different lengths.
    BadSamples,
    /// A sample holds NaN or infinity (index of the first).
    NotFinite {
        /// Index of the first bad sample.
        index: usize,
    },
    /// The scratch slice is shorter than [`scratch_len`].
    ScratchTooSmall {
        /// Entries needed.
        needed: usize,
    },
    /// An option is out of range (its name).
    BadOption {
        /// The option's name in [`FitOptions`].
        field: &'static str,
    },
    /// The least-squares system could not be solved (it is not positive definite).
    Singular,
    /// The fitted network would not be finite: the samples are finite but so large that a
    /// center (`what = "x"`: the scaled inputs, e.g. k-means sums beyond the float range) or
    /// a weight in physical units (`what = "tau"`: targets near the largest float) overflows.
    /// A fit never returns a non-finite network.
    Overflow {
        /// `"x"` or `"tau"`: which samples are too large.
        what: &'static str,
    },
    /// `keep_going` of [`fit_with`] returned false (the caller's interrupt).
    Interrupted,
}

impl fmt::Display for FitError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::BadSamples => write!(f, "fit needs at least one sample and as many tau as x"),
            Self::NotFinite { index } => write!(f, "sample {index} is not finite"),
            Self::ScratchTooSmall { needed } => write!(f, "scratch slice needs {needed} entries"),
            Self::BadOption { field } => write!(f, "fit option `{field}` is out of range"),
            Self::Singular => write!(f, "least-squares system is singular"),
            Self::Overflow { what } => {
                write!(f, "the fitted network overflows the float range: the `{what}` samples are too large")
            }
            Self::Interrupted => write!(f, "fit interrupted"),
        }
    }
}

impl core::error::Error for FitError {}

/// Scratch entries [`fit`] needs for `k` neurons: `k * k + 16 * k`.
pub const fn scratch_len(k: usize) -> usize {
    k * k + 16 * k
}

/// Fits a `K`-neuron network to the samples (see the module docs).
pub fn fit<T: Real, const K: usize>(
    x: &[[T; INPUTS]],
    tau: &[[T; 3]],
    opts: &FitOptions<T>,
    scratch: &mut [T],
    on_epoch: impl FnMut(usize, T),
) -> Result<(Network<T, K>, FitReport<T>), FitError> {
    fit_with(x, tau, opts, scratch, on_epoch, || true)
}

/// [`fit`] that can be stopped: `keep_going()` is asked after every k-means++ placement,
/// every Lloyd iteration, the least-squares solve and every refinement epoch (each a pass
/// over the samples, about `N * K * 12` multiply-adds), and a `false` ends the fit with
/// [`FitError::Interrupted`]. A host checks its interrupt flag there (Ctrl-C).
pub fn fit_with<T: Real, const K: usize>(
    x: &[[T; INPUTS]],
    tau: &[[T; 3]],
    opts: &FitOptions<T>,
    scratch: &mut [T],
    mut on_epoch: impl FnMut(usize, T),
    mut keep_going: impl FnMut() -> bool,
) -> Result<(Network<T, K>, FitReport<T>), FitError> {
    check_inputs(x, tau, opts)?;
    let needed = scratch_len(K);
    if scratch.len() < needed {
        return Err(FitError::ScratchTooSmall { needed });
    }
    let Some(scratch) = scratch.get_mut(..needed) else {
        return Err(FitError::ScratchTooSmall { needed });
    };
    let n = x.len();
    // Every caller passes `j < n`: the zero sample is never used.
    let scaled = |j: usize| -> [T; INPUTS] {
        let mut s = x.get(j).copied().unwrap_or([T::zero(); INPUTS]);
        for (v, k) in s.iter_mut().zip(opts.input_scale.iter()) {
            *v *= *k;
        }
        s
    };

    let scale = output_scales(tau);

    // 1-2. Centers and widths.
    let mut net = match opts.centers {
        CenterInit::Random { seed, range } => Network::<T, K>::seeded(seed, range, T::one(), T::of(0.5)),
        CenterInit::KMeansPlusPlus { seed, iterations } => {
            let mut net = Network::<T, K>::seeded(seed, T::zero(), T::one(), T::of(0.5));
            kmeans(&mut net.centers, n, &scaled, seed, iterations, scratch, &mut keep_going)?;
            net
        }
    };
    let widths = match opts.widths {
        WidthInit::Fixed(w) => SVector::repeat(w),
        WidthInit::NearestCenter { factor } => nearest_widths(&net.centers, factor),
    };
    net.set_widths(&widths).map_err(|_| FitError::BadOption { field: "widths" })?;

    // 3. Ridge least squares, per output on normalized targets.
    let (gram, rest) = scratch.split_at_mut(K * K);
    let Some(rhs) = rest.get_mut(..3 * K) else {
        return Err(FitError::ScratchTooSmall { needed });
    };
    gram.fill(T::zero());
    rhs.fill(T::zero());
    let mut phi = SVector::<T, K>::zeros();
    for (j, t) in tau.iter().enumerate().take(n) {
        activations(&net, &scaled(j), &mut phi);
        for a in 0..K {
            for k in 0..3 {
                add_at(rhs, k * K + a, phi[a] * t[k] / scale[k]);
            }
            for b in 0..=a {
                add_at(gram, a * K + b, phi[a] * phi[b]);
            }
        }
    }
    let ridge = opts.ridge * T::of(n as f64);
    for a in 0..K {
        add_at(gram, a * K + a, ridge);
    }
    cholesky(gram, K)?;
    let mut w = SMatrix::<T, K, 3>::zeros();
    for (k, col) in rhs.chunks_exact_mut(K.max(1)).take(3).enumerate() {
        cholesky_solve(gram, K, col);
        for a in 0..K {
            w[(a, k)] = at(col, a);
        }
    }
    net.weights = w;
    let ls_error = error(&net, n, &scaled, tau, &scale, &mut phi);
    on_epoch(0, ls_error);
    if !keep_going() {
        return Err(FitError::Interrupted);
    }

    // 4. Gradient refinement of centers, widths and weights.
    let mut err = ls_error;
    let mut rate = opts.learning_rate;
    let mut epochs = 0;
    while epochs < opts.max_epochs && err > opts.target_error && rate > T::EPS {
        epochs += 1;
        let (gc, gs, gw) = gradients(&net, n, &scaled, tau, &scale, &mut phi);
        let mut trial = net.clone();
        trial.centers -= gc * rate;
        trial.weights -= gw * rate;
        let mut widths = trial.widths - gs * rate;
        // A width must stay positive: never shrink one by more than half in an epoch.
        for (s, old) in widths.iter_mut().zip(net.widths.iter()) {
            let floor = *old * T::of(0.5);
            // Also replaces a non-finite width.
            if *s < floor || !s.is_finite() {
                *s = floor;
            }
        }
        let ok = trial.set_widths(&widths).is_ok()
            && trial.centers.iter().chain(trial.weights.iter()).all(|v| v.is_finite());
        let trial_err = if ok { error(&trial, n, &scaled, tau, &scale, &mut phi) } else { T::MAX };
        if trial_err <= err {
            net = trial;
            err = trial_err;
        } else {
            rate *= T::of(0.5);
        }
        on_epoch(epochs, err);
        if !keep_going() {
            return Err(FitError::Interrupted);
        }
    }

    // Back to physical units.
    for k in 0..3 {
        for a in 0..K {
            net.weights[(a, k)] *= scale[k];
        }
    }
    // Never a non-finite network: finite samples can still overflow (k-means sums of inputs
    // near the float range, or weights times an RMS near it).
    if !(net.centers.iter().chain(net.widths.iter()).all(|v| v.is_finite())) {
        return Err(FitError::Overflow { what: "x" });
    }
    if !(net.weights.iter().all(|v| v.is_finite()) && ls_error.is_finite() && err.is_finite()) {
        return Err(FitError::Overflow { what: "tau" });
    }
    let report =
        FitReport { least_squares_error: ls_error, final_error: err, epochs, converged: err <= opts.target_error };
    Ok((net, report))
}

/// RMS of each output over the samples (1 for an output that is zero throughout), so the
/// error is unitless and comparable across axes. The plain sum of squares overflows for
/// targets above about 1e154 (f64) and underflows below 1e-162; then the RMS is computed
/// on the targets divided by their largest magnitude and multiplied back, which is finite
/// for every finite target (the plain sum is kept otherwise, bit for bit as before).
fn output_scales<T: Real>(tau: &[[T; 3]]) -> [T; 3] {
    let n = T::of(tau.len() as f64);
    let mut scale = [T::one(); 3];
    for (k, out) in scale.iter_mut().enumerate() {
        let sum = tau.iter().fold(T::zero(), |a, t| a + t[k] * t[k]);
        let plain = T::sqrt_fast(sum / n);
        let big = tau.iter().fold(T::zero(), |m, t| m.max(t[k].abs()));
        *out = if big <= T::zero() {
            T::one()
        } else if plain.is_finite() && plain > T::zero() && sum.is_finite() {
            plain
        } else {
            let sum = tau.iter().fold(T::zero(), |a, t| {
                let r = t[k] / big;
                a + r * r
            });
            // sum / n is in [1/n, 1]: the product is at most `big`.
            big * T::sqrt_fast(sum / n)
        };
    }
    scale
}

fn check_inputs<T: Real>(x: &[[T; INPUTS]], tau: &[[T; 3]], o: &FitOptions<T>) -> Result<(), FitError> {
    if x.is_empty() || x.len() != tau.len() {
        return Err(FitError::BadSamples);
    }
    if let Some(index) = x.iter().zip(tau).position(|(a, b)| !(a.iter().chain(b).all(|v| v.is_finite()))) {
        return Err(FitError::NotFinite { index });
    }
    let pos = |v: T| v.is_finite() && v > T::zero();
    let bad = |field| Err(FitError::BadOption { field });
    if !(pos(o.ridge)) {
        return bad("ridge");
    }
    if !(o.learning_rate.is_finite() && o.learning_rate >= T::zero()) {
        return bad("learning_rate");
    }
    if !(o.target_error.is_finite() && o.target_error >= T::zero()) {
        return bad("target_error");
    }
    if !o.input_scale.iter().all(|v| v.is_finite() && *v >= T::zero()) {
        return bad("input_scale");
    }
    match o.centers {
        CenterInit::Random { range, .. } if !(range.is_finite() && range >= T::zero()) => return bad("centers"),
        _ => {}
    }
    match o.widths {
        WidthInit::Fixed(w) if check_width(w).is_err() => bad("widths"),
        WidthInit::NearestCenter { factor } if !pos(factor) => bad("widths"),
        _ => Ok(()),
    }
}

/// Plain (scalar) hidden layer: offline code favours clarity over speed.
fn activations<T: Real, const K: usize>(net: &Network<T, K>, x: &[T; INPUTS], phi: &mut SVector<T, K>) {
    for i in 0..K {
        let mut d2 = T::zero();
        for k in 0..INPUTS {
            let d = x[k] - net.centers[(i, k)];
            d2 += d * d;
        }
        phi[i] = T::exp_nonpos(-(d2 * net.inv_two_sigma2[i]));
    }
}

fn error<T: Real, const K: usize>(
    net: &Network<T, K>,
    n: usize,
    scaled: &impl Fn(usize) -> [T; INPUTS],
    tau: &[[T; 3]],
    scale: &[T; 3],
    phi: &mut SVector<T, K>,
) -> T {
    let mut e = T::zero();
    for (j, t) in tau.iter().enumerate().take(n) {
        activations(net, &scaled(j), phi);
        let y = net.weights.transpose() * *phi;
        for k in 0..3 {
            let r = y[k] - t[k] / scale[k];
            e += r * r;
        }
    }
    e / T::of((3 * n) as f64)
}

/// Gradients of the normalized error with respect to centers, widths and weights.
#[allow(clippy::type_complexity)]
fn gradients<T: Real, const K: usize>(
    net: &Network<T, K>,
    n: usize,
    scaled: &impl Fn(usize) -> [T; INPUTS],
    tau: &[[T; 3]],
    scale: &[T; 3],
    phi: &mut SVector<T, K>,
) -> (SMatrix<T, K, INPUTS>, SVector<T, K>, SMatrix<T, K, 3>) {
    let mut gc = SMatrix::<T, K, INPUTS>::zeros();
    let mut gs = SVector::<T, K>::zeros();
    let mut gw = SMatrix::<T, K, 3>::zeros();
    let norm = T::of(2.0) / T::of((3 * n) as f64);
    for (j, t) in tau.iter().enumerate().take(n) {
        let x = scaled(j);
        activations(net, &x, phi);
        let y = net.weights.transpose() * *phi;
        let mut r = [T::zero(); 3];
        for k in 0..3 {
            r[k] = (y[k] - t[k] / scale[k]) * norm;
        }
        for i in 0..K {
            let p = phi[i];
            // dE/dphi_i = sum_k r_k w_ik.
            let g = r[0] * net.weights[(i, 0)] + r[1] * net.weights[(i, 1)] + r[2] * net.weights[(i, 2)];
            for k in 0..3 {
                gw[(i, k)] += r[k] * p;
            }
            let sigma = net.widths[i];
            let inv_s2 = T::one() / (sigma * sigma);
            let mut d2 = T::zero();
            for k in 0..INPUTS {
                let d = x[k] - net.centers[(i, k)];
                d2 += d * d;
                // dphi/dc = phi (x - c) / sigma^2.
                gc[(i, k)] += g * p * d * inv_s2;
            }
            // dphi/dsigma = phi d^2 / sigma^3.
            gs[i] += g * p * d2 * inv_s2 / sigma;
        }
    }
    (gc, gs, gw)
}

/// k-means++ seeding (squared-distance sampling without storing the distances: each draw
/// makes two passes) and Lloyd iterations. Uses `scratch` for the per-center sums.
fn kmeans<T: Real, const K: usize>(
    centers: &mut SMatrix<T, K, INPUTS>,
    n: usize,
    scaled: &impl Fn(usize) -> [T; INPUTS],
    seed: u64,
    iterations: usize,
    scratch: &mut [T],
    keep_going: &mut impl FnMut() -> bool,
) -> Result<(), FitError> {
    use rand_core::{Rng, SeedableRng};
    let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(seed ^ 0x6b6d_6561_6e73_2b2b);
    let mut uniform = || T::of((rng.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64));
    let d2_to = |c: &SMatrix<T, K, INPUTS>, i: usize, x: &[T; INPUTS]| {
        (0..INPUTS).fold(T::zero(), |a, k| {
            let d = x[k] - c[(i, k)];
            a + d * d
        })
    };
    let nearest = |c: &SMatrix<T, K, INPUTS>, placed: usize, x: &[T; INPUTS]| {
        (0..placed).fold((T::MAX, 0), |(best, bi), i| {
            let d = d2_to(c, i, x);
            if d < best { (d, i) } else { (best, bi) }
        })
    };
    let first = ((uniform().to_f64() * n as f64) as usize).min(n - 1);
    let x0 = scaled(first);
    for k in 0..INPUTS {
        centers[(0, k)] = x0[k];
    }
    for placed in 1..K {
        let total = (0..n).fold(T::zero(), |a, j| a + nearest(centers, placed, &scaled(j)).0);
        let mut target = uniform() * total;
        let mut pick = n - 1;
        for j in 0..n {
            let d = nearest(centers, placed, &scaled(j)).0;
            if target < d {
                pick = j;
                break;
            }
            target -= d;
        }
        let xp = scaled(pick);
        for k in 0..INPUTS {
            centers[(placed, k)] = xp[k];
        }
        if !keep_going() {
            return Err(FitError::Interrupted);
        }
    }
    let (sums, counts) = scratch.split_at_mut(K * INPUTS);
    let Some(counts) = counts.get_mut(..K) else { return Ok(()) };
    for _ in 0..iterations {
        sums.fill(T::zero());
        counts.fill(T::zero());
        for j in 0..n {
            let x = scaled(j);
            let (_, i) = nearest(centers, K, &x);
            add_at(counts, i, T::one());
            for k in 0..INPUTS {
                add_at(sums, i * INPUTS + k, x[k]);
            }
        }
        for i in 0..K {
            // An empty cluster keeps its center.
            let count = at(counts, i);
            if count > T::zero() {
                for k in 0..INPUTS {
                    centers[(i, k)] = at(sums, i * INPUTS + k) / count;
                }
            }
        }
        if !keep_going() {
            return Err(FitError::Interrupted);
        }
    }
    Ok(())
}

fn nearest_widths<T: Real, const K: usize>(c: &SMatrix<T, K, INPUTS>, factor: T) -> SVector<T, K> {
    let mut w = SVector::<T, K>::repeat(T::one());
    for i in 0..K {
        let mut best = T::MAX;
        for j in 0..K {
            if i != j {
                let d2 = (0..INPUTS).fold(T::zero(), |a, k| {
                    let d = c[(i, k)] - c[(j, k)];
                    a + d * d
                });
                if d2 < best {
                    best = d2;
                }
            }
        }
        // Coincident centers (or K = 1) fall back to width 1.
        if best > T::zero() && best < T::MAX {
            w[i] = factor * T::sqrt_fast(best);
        }
    }
    w
}

/// `a[i]`, 0 past the end. The scratch slices hold every index the callers form (their
/// lengths are checked once, up front); `get` keeps a panic path out of the offline fit
/// that the optimizer could not remove from the index arithmetic.
#[inline(always)]
fn at<T: Real>(a: &[T], i: usize) -> T {
    a.get(i).copied().unwrap_or(T::zero())
}

/// `a[i] += v`; nothing past the end (see [`at`]).
#[inline(always)]
fn add_at<T: Real>(a: &mut [T], i: usize, v: T) {
    if let Some(x) = a.get_mut(i) {
        *x += v;
    }
}

/// `a[i] = v`; nothing past the end (see [`at`]).
#[inline(always)]
fn set_at<T: Real>(a: &mut [T], i: usize, v: T) {
    if let Some(x) = a.get_mut(i) {
        *x = v;
    }
}

/// In-place Cholesky of the lower triangle of the row-major `n x n` matrix `a`
/// (`a.len() >= n * n`).
fn cholesky<T: Real>(a: &mut [T], n: usize) -> Result<(), FitError> {
    for j in 0..n {
        let mut d = at(a, j * n + j);
        for k in 0..j {
            d -= at(a, j * n + k) * at(a, j * n + k);
        }
        if !(d > T::zero() && d.is_finite()) {
            return Err(FitError::Singular);
        }
        let d = T::sqrt_fast(d);
        set_at(a, j * n + j, d);
        for i in j + 1..n {
            let mut s = at(a, i * n + j);
            for k in 0..j {
                s -= at(a, i * n + k) * at(a, j * n + k);
            }
            set_at(a, i * n + j, s / d);
        }
    }
    Ok(())
}

/// Solves `L L^T x = b` in place, `L` the factor left by [`cholesky`] (`b.len() >= n`).
fn cholesky_solve<T: Real>(l: &[T], n: usize, b: &mut [T]) {
    for i in 0..n {
        let mut s = at(b, i);
        for k in 0..i {
            s -= at(l, i * n + k) * at(b, k);
        }
        set_at(b, i, s / at(l, i * n + i));
    }
    for i in (0..n).rev() {
        let mut s = at(b, i);
        for k in i + 1..n {
            s -= at(l, k * n + i) * at(b, k);
        }
        set_at(b, i, s / at(l, i * n + i));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cholesky_solves_a_known_system() {
        // A = [[4, 2, 0], [2, 5, 1], [0, 1, 3]], x = [1, -2, 3] -> b = A x.
        let mut a: [f64; 9] = [4.0, 0.0, 0.0, 2.0, 5.0, 0.0, 0.0, 1.0, 3.0];
        let mut b: [f64; 3] = [0.0, -5.0, 7.0];
        cholesky(&mut a, 3).unwrap();
        cholesky_solve(&a, 3, &mut b);
        for (got, want) in b.iter().zip([1.0, -2.0, 3.0]) {
            assert!((got - want).abs() < 1e-12, "{b:?}");
        }
        let mut singular = [1.0, 0.0, 1.0, 1.0];
        assert_eq!(cholesky(&mut singular, 2), Err(FitError::Singular));
    }

    #[test]
    fn refuses_bad_samples_and_options() {
        let x = [[0.0; INPUTS]; 4];
        let tau = [[1.0; 3]; 4];
        let mut scratch = [0.0; scratch_len(3)];
        let o = FitOptions::default();
        let f = |x: &[[f64; INPUTS]], t: &[[f64; 3]], o: &FitOptions<f64>, s: &mut [f64]| {
            fit::<f64, 3>(x, t, o, s, |_, _| {}).map(|_| ()).unwrap_err()
        };
        assert_eq!(f(&x, &tau[..3], &o, &mut scratch), FitError::BadSamples);
        assert_eq!(f(&[], &[], &o, &mut scratch), FitError::BadSamples);
        let mut bad = x;
        bad[2][5] = f64::NAN;
        assert_eq!(f(&bad, &tau, &o, &mut scratch), FitError::NotFinite { index: 2 });
        assert_eq!(f(&x, &tau, &o, &mut scratch[..10]), FitError::ScratchTooSmall { needed: scratch_len(3) });
        let o2 = FitOptions { ridge: 0.0, ..o };
        assert_eq!(f(&x, &tau, &o2, &mut scratch), FitError::BadOption { field: "ridge" });
        let o3 = FitOptions { widths: WidthInit::Fixed(-1.0), ..o };
        assert_eq!(f(&x, &tau, &o3, &mut scratch), FitError::BadOption { field: "widths" });
    }
}
