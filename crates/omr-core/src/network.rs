//! The Gaussian RBF network (eqs. 3-5) and the two hot loops of the step.
//!
//! Layout: nalgebra matrices are column-major, so `centers: K x 12` stores each input
//! coordinate contiguously across neurons and `weights: K x 3` each output across
//! neurons. Both loops walk neurons in blocks of `LANES` with lane-wise accumulators,
//! which is what lets the compiler keep whole blocks in vector registers without
//! reassociating any floating-point sum: the result does not depend on the vector width.
//!
//! Tails: when `K` is not a multiple of `LANES`, the last block is moved back to end at
//! `K` and overlaps the one before it. The hidden layer simply recomputes the overlapped
//! neurons (identical values); the weight pass masks them out with selects, so every
//! neuron is counted once and no scalar tail loop is left.
//!
//! CPU features: with the `std` feature on x86_64 the kernels pick, at run time, a copy of
//! the same generic body compiled for AVX-512 or AVX2 + FMA; otherwise the body compiled
//! for the crate's own target features runs. `Controller::step` is dispatched as a whole
//! (the network pass inlined into it), so its scalar work is compiled for the same
//! instruction set and overlaps with the kernels: 8 % off the f32 K = 25 step.
//! No FMA is ever written or contracted (Rust never fuses `a * b + c` by itself), so every
//! copy performs the same IEEE operations in the same order and gives bit-identical
//! results; a unit test checks that.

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
        /// `"centers"`, `"widths"` or `"weights"`.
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
                write!(f, "widths[{index}] must be positive, with 1/(2 sigma^2) finite and non-zero")
            }
            Self::AboveWeightBound => write!(f, "weights: Frobenius norm exceeds w_max"),
        }
    }
}

impl core::error::Error for NetworkError {}

/// The RBF network: centers, widths and output weights of `K` Gaussian neurons.
#[derive(Clone, Debug, PartialEq)]
pub struct Network<T: Real, const K: usize> {
    pub(crate) centers: SMatrix<T, K, INPUTS>,
    pub(crate) widths: SVector<T, K>,
    /// `1 / (2 sigma_i^2)`, kept in step with `widths`.
    pub(crate) inv_two_sigma2: SVector<T, K>,
    pub(crate) weights: SMatrix<T, K, 3>,
}

impl<T: Real, const K: usize> Network<T, K> {
    /// Centers uniform in `[-range, range]^12` from xoshiro256++ seeded with `seed`,
    /// every width `width` (already validated), zero weights.
    pub(crate) fn seeded(seed: u64, range: T, width: T, inv: T) -> Self {
        use rand_core::{Rng, SeedableRng};
        let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(seed);
        let mut centers = SMatrix::<T, K, INPUTS>::zeros();
        for c in centers.iter_mut() {
            // 53 random bits -> uniform in [0, 1).
            let u = (rng.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64);
            *c = T::of(2.0 * u - 1.0) * range;
        }
        Self {
            centers,
            widths: SVector::repeat(width),
            inv_two_sigma2: SVector::repeat(inv),
            weights: SMatrix::zeros(),
        }
    }

    /// Centers, one row per neuron, one column per (scaled) input.
    pub fn centers(&self) -> &SMatrix<T, K, INPUTS> {
        &self.centers
    }

    /// Widths `sigma_i`.
    pub fn widths(&self) -> &SVector<T, K> {
        &self.widths
    }

    /// Output weights `W` (K x 3), one column per output `[Fx, Fy, Mz]`.
    pub fn weights(&self) -> &SMatrix<T, K, 3> {
        &self.weights
    }

    /// The hidden layer alone (step 7) on an already scaled input, with the same
    /// CPU-feature dispatch as [`Controller::step`](crate::Controller::step). For benchmarks.
    #[doc(hidden)]
    pub fn hidden_layer(&self, x: &[T; INPUTS], phi: &mut SVector<T, K>) {
        hidden(x, self, phi);
    }

    /// Exchanges neurons `i` and `j` (centers, widths, weights).
    /// Rows outside `0..K` (which no caller passes) change nothing.
    pub(crate) fn swap_rows(&mut self, i: usize, j: usize) {
        swap_rows(&mut self.centers, i, j);
        swap_rows(&mut self.widths, i, j);
        swap_rows(&mut self.inv_two_sigma2, i, j);
        swap_rows(&mut self.weights, i, j);
    }

    pub(crate) fn set_centers(&mut self, c: &SMatrix<T, K, INPUTS>) -> Result<(), NetworkError> {
        if let Some(index) = c.iter().position(|x| !x.is_finite()) {
            return Err(NetworkError::NotFinite { what: "centers", index });
        }
        self.centers = *c;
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

/// Exchanges rows `i` and `j` of a `K x C` matrix; nothing when either is not below `K`.
/// (nalgebra's `swap_rows` asserts instead: a panic path the optimizer cannot remove.)
#[inline]
pub(crate) fn swap_rows<T: Real, const K: usize, const C: usize>(m: &mut SMatrix<T, K, C>, i: usize, j: usize) {
    if i < K && j < K {
        for col in &mut m.data.0 {
            col.swap(i, j);
        }
    }
}

/// Squared Frobenius norm, accumulated in the order of the fused pass.
pub(crate) fn frobenius2<T: Real, const K: usize>(w: &SMatrix<T, K, 3>) -> T {
    let mut n2 = [[T::zero(); LANES]; 3];
    for (col, acc) in w.data.0.iter().zip(n2.iter_mut()) {
        if K < LANES {
            for i in 0..K {
                acc[i] += col[i] * col[i];
            }
            continue;
        }
        for blk in 0..K / LANES {
            let Some(wb) = block(col, blk * LANES) else { break };
            for l in 0..LANES {
                acc[l] += wb[l] * wb[l];
            }
        }
        if K % LANES != 0 {
            let skip = LANES - K % LANES;
            let Some(wb) = block(col, K - LANES) else { break };
            for l in 0..LANES {
                let sq = wb[l] * wb[l];
                acc[l] += if l >= skip { sq } else { T::zero() };
            }
        }
    }
    sum_columns(&n2)
}

/// The block of `LANES` entries starting at `o`; `None` only when it does not fit, which
/// the callers rule out (`o <= K - LANES`), so the compiler drops the check.
#[inline(always)]
fn block<T, const K: usize>(a: &[T; K], o: usize) -> Option<&[T; LANES]> {
    a.get(o..).and_then(|s| s.first_chunk::<LANES>())
}

#[inline(always)]
fn block_mut<T, const K: usize>(a: &mut [T; K], o: usize) -> Option<&mut [T; LANES]> {
    a.get_mut(o..).and_then(|s| s.first_chunk_mut::<LANES>())
}

/// Sums the lane accumulators in a fixed pairwise order.
#[inline(always)]
fn sum_lanes<T: Real>(a: &[T; LANES]) -> T {
    ((a[0] + a[4]) + (a[2] + a[6])) + ((a[1] + a[5]) + (a[3] + a[7]))
}

/// Blocks of the hidden layer evaluated together: the exponential is a long chain of
/// dependent multiply-adds, and four independent chains keep the FP units busy.
const GROUP: usize = 4;

/// Step 7: `phi_i = exp(-||x - c_i||^2 / (2 sigma_i^2))` for every neuron.
///
/// Each `phi_i` is computed by the same operations in the same order whatever the
/// blocking (the sum over the 12 inputs runs input by input), so the grouping and the
/// overlapped last block change nothing in the values.
#[inline(always)]
fn hidden_body<T: Real, const K: usize, const MASKED: bool>(
    x: &[T; INPUTS],
    centers: &SMatrix<T, K, INPUTS>,
    inv_two_sigma2: &SVector<T, K>,
    phi: &mut SVector<T, K>,
    act: &Active<T>,
) {
    let c = &centers.data.0;
    let [inv] = &inv_two_sigma2.data.0;
    let [phi] = &mut phi.data.0;
    // Unmasked (every neuron, no threshold), `n` is the constant `K`.
    let n = if MASKED { act.active.min(K) } else { K };
    if K < LANES {
        for i in 0..n {
            let mut d2 = T::zero();
            for j in 0..INPUTS {
                let d = x[j] - c[j][i];
                d2 += d * d;
            }
            let p = T::exp_nonpos(-(d2 * inv[i]));
            phi[i] = if !MASKED || p >= act.threshold { p } else { T::zero() };
        }
        return;
    }
    // Blocks cover the awake prefix; lanes past it (asleep neurons) are written as 0.
    let blocks = n.div_ceil(LANES);
    let mut first = 0;
    while first + GROUP <= blocks {
        hidden_group::<T, K, GROUP, MASKED>(x, c, inv, phi, first, act);
        first += GROUP;
    }
    match blocks - first {
        1 => hidden_group::<T, K, 1, MASKED>(x, c, inv, phi, first, act),
        2 => hidden_group::<T, K, 2, MASKED>(x, c, inv, phi, first, act),
        3 => hidden_group::<T, K, 3, MASKED>(x, c, inv, phi, first, act),
        _ => {}
    }
}

/// `G` blocks of `LANES` neurons, blocks `first..first + G`; a block that would run past
/// `K` is moved back to start at `K - LANES` (requires `K >= LANES`).
#[inline(always)]
fn hidden_group<T: Real, const K: usize, const G: usize, const MASKED: bool>(
    x: &[T; INPUTS],
    c: &[[T; K]; INPUTS],
    inv: &[T; K],
    phi: &mut [T; K],
    first: usize,
    act: &Active<T>,
) {
    let base: [usize; G] = core::array::from_fn(|g| core::cmp::min((first + g) * LANES, K - LANES));
    let mut d2 = [[T::zero(); LANES]; G];
    for j in 0..INPUTS {
        let xj = x[j];
        for g in 0..G {
            let Some(col) = block(&c[j], base[g]) else { return };
            for l in 0..LANES {
                let d = xj - col[l];
                d2[g][l] += d * d;
            }
        }
    }
    let mut arg = [[T::zero(); LANES]; G];
    for g in 0..G {
        let Some(iv) = block(inv, base[g]) else { return };
        for l in 0..LANES {
            arg[g][l] = -(d2[g][l] * iv[l]);
        }
    }
    if T::BYTES == 8 {
        // Eight f64 fill a register already: block by block.
        for a in &mut arg {
            for v in a {
                *v = T::exp_nonpos(*v);
            }
        }
    } else {
        // f32: one flat loop over all G blocks. Element-wise, so the vector width is free
        // (16 lanes on AVX-512 rather than two halves of 8) and no value changes: 17-29 %
        // off the f32 step at K = 100 and 400.
        for v in arg.as_flattened_mut() {
            *v = T::exp_nonpos(*v);
        }
    }
    for g in 0..G {
        let Some(out) = block_mut(phi, base[g]) else { return };
        // A block moved back to end at `K` stores only the lanes past the block before it
        // (theirs hold the same values). Overlapping stores made the weight pass's loads of
        // `phi` span two stores, which the store buffer cannot forward: they waited for the
        // stores to reach the cache (the hottest instruction of the f32 K = 25 step).
        let skip = if base[g] < (first + g) * LANES { LANES - K % LANES } else { 0 };
        for l in skip..LANES {
            let p = arg[g][l];
            let keep = !MASKED || (base[g] + l < act.active && p >= act.threshold);
            out[l] = if keep { p } else { T::zero() };
        }
    }
}

/// Which neurons a pass computes: the awake prefix `0..active` of the pool, and among
/// those only the ones whose activation reaches `threshold` (the others output 0 and are
/// not updated). `Active::all()` (every neuron, threshold 0) is the plain law: every
/// mask is then true and the passes are bit-identical to unmasked ones.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Active<T: Real> {
    /// Awake neurons are the slots `0..active`; `phi` is 0 beyond.
    pub(crate) active: usize,
    /// Activations below this are treated as 0: no output, no update.
    pub(crate) threshold: T,
}

impl<T: Real> Active<T> {
    /// Every neuron of a `K`-pool, no threshold.
    pub(crate) fn all(k: usize) -> Self {
        Self { active: k, threshold: T::zero() }
    }
}

/// What [`scan`] found over the awake rows.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Scan {
    /// Some row is far and has been for `sleep_after` (`now - stamp >= sleep_after`).
    pub(crate) due: bool,
    /// Some row's activation reaches the novelty threshold.
    pub(crate) responds: bool,
    /// Rows that were near for the first time (counted only when `used` is tracked).
    pub(crate) fresh: usize,
}

/// Dormancy's bookkeeping after the pass, over the awake rows `0..n`, without branches:
/// a row is near when `phi > 0` and `phi >= threshold`; a near row gets `stamp = now`
/// and (when `track_used`) `used = true`, counted in [`Scan::fresh`] if it was not. Only
/// element-wise selects and integer reductions, so both loops vectorize.
#[inline(always)]
fn scan_body<T: Real, const K: usize>(
    phi: &SVector<T, K>,
    stamp: &mut SVector<T, K>,
    used: &mut [bool; K],
    n: usize,
    [threshold, now, sleep_after, novelty]: [T; 4],
    track_used: bool,
) -> Scan {
    let [phi] = &phi.data.0;
    let [stamp] = &mut stamp.data.0;
    let n = n.min(K);
    let (phi, stamp, used) = (&phi[..n], &mut stamp[..n], &mut used[..n]);
    let (mut due, mut responds) = (0u32, 0u32);
    for (&p, s) in phi.iter().zip(stamp.iter_mut()) {
        let near = (p > T::zero()) & (p >= threshold);
        let s0 = *s;
        *s = if near { now } else { s0 };
        due |= (!near & (now - s0 >= sleep_after)) as u32;
        responds |= (p >= novelty) as u32;
    }
    let mut fresh = 0u32;
    if track_used {
        for (&p, u) in phi.iter().zip(used.iter_mut()) {
            let near = (p > T::zero()) & (p >= threshold);
            fresh += (near & !*u) as u32;
            *u |= near;
        }
    }
    Scan { due: due != 0, responds: responds != 0, fresh: fresh as usize }
}

/// What the weight pass does after the hidden layer.
#[derive(Clone, Copy, Debug)]
pub(crate) enum Pass<T: Real> {
    /// Step 8 only: `f_hat = W^T phi` (adaptation held).
    Output,
    /// Steps 8 and 12 fused: `w_ij <- a_j w_ij + b_j phi_i`, with
    /// `a_j = 1 - dt gamma_j zeta ||s||` and `b_j = dt gamma_j s_b[j]`.
    Update { a: Vector3<T>, b: Vector3<T> },
    /// The same with the leak toward a prior `W_p` instead of zero:
    /// `w_ij <- a_j w_ij + b_j phi_i + c_j wp_ij`, with `c_j = dt gamma_j zeta ||s||`.
    /// The prior comes as the separate argument of [`pass`].
    UpdateToward { a: Vector3<T>, b: Vector3<T>, c: Vector3<T> },
}

/// Steps 8 and (for [`Pass::Update`]) 12 in one pass over `W`. Returns `f_hat = W^T phi`
/// with the weights *before* the update, and `||W_new||_F^2` (0 for [`Pass::Output`]).
#[inline(always)]
fn weights_body<T: Real, const K: usize, const MASKED: bool>(
    weights: &mut SMatrix<T, K, 3>,
    phi: &SVector<T, K>,
    pass: &Pass<T>,
    prior: &SMatrix<T, K, 3>,
    act: &Active<T>,
) -> (Vector3<T>, T) {
    let z = Vector3::zeros();
    match pass {
        Pass::Output => weights_loop::<T, K, false, false, MASKED>(weights, phi, &z, &z, &z, prior, act),
        Pass::Update { a, b } => weights_loop::<T, K, true, false, MASKED>(weights, phi, a, b, &z, prior, act),
        Pass::UpdateToward { a, b, c } => weights_loop::<T, K, true, true, MASKED>(weights, phi, a, b, c, prior, act),
    }
}

#[inline(always)]
fn weights_loop<T: Real, const K: usize, const UPDATE: bool, const PRIOR: bool, const MASKED: bool>(
    weights: &mut SMatrix<T, K, 3>,
    phi: &SVector<T, K>,
    a: &Vector3<T>,
    b: &Vector3<T>,
    c: &Vector3<T>,
    prior: &SMatrix<T, K, 3>,
    act: &Active<T>,
) -> (Vector3<T>, T) {
    let w = &mut weights.data.0;
    let wp = &prior.data.0;
    let [phi] = &phi.data.0;
    // One set of lane accumulators per column: the columns are independent passes, which
    // is what lets each block of a column live in one vector register.
    let mut f = [[T::zero(); LANES]; 3];
    let mut n2 = [[T::zero(); LANES]; 3];
    for j in 0..3 {
        let ab = [a[j], b[j], c[j]];
        weights_column::<T, K, UPDATE, PRIOR, MASKED>(&mut w[j], phi, &wp[j], ab, &mut f[j], &mut n2[j], act);
    }
    let f_hat = Vector3::new(sum_lanes(&f[0]), sum_lanes(&f[1]), sum_lanes(&f[2]));
    (f_hat, sum_columns(&n2))
}

/// `sum_j sum_lanes(n2[j])`, in a fixed order.
#[inline(always)]
fn sum_columns<T: Real>(n2: &[[T; LANES]; 3]) -> T {
    (sum_lanes(&n2[0]) + sum_lanes(&n2[1])) + sum_lanes(&n2[2])
}

/// One column of the weight pass.
#[inline(always)]
fn weights_column<T: Real, const K: usize, const UPDATE: bool, const PRIOR: bool, const MASKED: bool>(
    w: &mut [T; K],
    phi: &[T; K],
    wp: &[T; K],
    abc: [T; 3],
    f: &mut [T; LANES],
    n2: &mut [T; LANES],
    act: &Active<T>,
) {
    let [aj, bj, cj] = abc;
    let n = if MASKED { act.active.min(K) } else { K };
    if K < LANES || n < LANES {
        for i in 0..n {
            let (wi, pi) = (w[i], phi[i]);
            f[i % LANES] += wi * pi;
            if UPDATE {
                let mut nw = aj * wi + bj * pi;
                if PRIOR {
                    nw += cj * wp[i];
                }
                let nw = if !MASKED || pi >= act.threshold { nw } else { wi };
                w[i] = nw;
                n2[i % LANES] += nw * nw;
            }
        }
        return;
    }
    let thr = act.threshold;
    for blk in 0..n / LANES {
        let o = blk * LANES;
        let (Some(p), Some(pb), Some(wb)) = (block(phi, o), block(wp, o), block_mut(w, o)) else { return };
        weights_block::<T, UPDATE, PRIOR, MASKED>(wb, p, pb, abc, f, n2, 0, thr);
    }
    // The last block moved back to end at K, its already counted lanes masked out.
    // Adding the masked lanes' 0 changes nothing: an accumulator that starts at +0 can
    // never become -0.
    if n % LANES != 0 {
        let o = n - LANES;
        let (Some(p), Some(pb), Some(wb)) = (block(phi, o), block(wp, o), block_mut(w, o)) else { return };
        weights_block::<T, UPDATE, PRIOR, MASKED>(wb, p, pb, abc, f, n2, LANES - n % LANES, thr);
    }
}

/// One block of one column: lanes `skip..` are counted and updated, the others kept.
#[inline(always)]
fn weights_block<T: Real, const UPDATE: bool, const PRIOR: bool, const MASKED: bool>(
    wb: &mut [T; LANES],
    p: &[T; LANES],
    pb: &[T; LANES],
    [aj, bj, cj]: [T; 3],
    f: &mut [T; LANES],
    n2: &mut [T; LANES],
    skip: usize,
    threshold: T,
) {
    for l in 0..LANES {
        let fresh = l >= skip;
        let (wi, pi) = (wb[l], p[l]);
        let prod = wi * pi;
        f[l] += if fresh { prod } else { T::zero() };
        if UPDATE {
            let mut nw = aj * wi + bj * pi;
            if PRIOR {
                nw += cj * pb[l];
            }
            // A far neuron (activation below the threshold) keeps its weight.
            let nw = if !MASKED || pi >= threshold { nw } else { wi };
            let sq = nw * nw;
            n2[l] += if fresh { sq } else { T::zero() };
            wb[l] = if fresh { nw } else { wi };
        }
    }
}

/// The whole network part of a step: the hidden layer into `phi`, then the weight pass.
#[inline(always)]
pub(crate) fn pass_body<T: Real, const K: usize>(
    x: &[T; INPUTS],
    net: &mut Network<T, K>,
    phi: &mut SVector<T, K>,
    pass: &Pass<T>,
    prior: &SMatrix<T, K, 3>,
    act: &Active<T>,
) -> (Vector3<T>, T) {
    // Every neuron and no threshold (the plain law): every mask would be true, so the
    // unmasked copy runs, with `K` a constant for the loops (bit-identical results).
    if act.active >= K && act.threshold <= T::zero() {
        hidden_body::<T, K, false>(x, &net.centers, &net.inv_two_sigma2, phi, act);
        weights_body::<T, K, false>(&mut net.weights, phi, pass, prior, act)
    } else {
        hidden_body::<T, K, true>(x, &net.centers, &net.inv_two_sigma2, phi, act);
        weights_body::<T, K, true>(&mut net.weights, phi, pass, prior, act)
    }
}

#[inline(always)]
fn hidden_only<T: Real, const K: usize>(x: &[T; INPUTS], net: &Network<T, K>, phi: &mut SVector<T, K>) {
    hidden_body::<T, K, false>(x, &net.centers, &net.inv_two_sigma2, phi, &Active::all(K));
}

/// An instruction set the kernels have a copy for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(not(all(feature = "std", target_arch = "x86_64")), allow(dead_code))]
pub(crate) enum Isa {
    /// The crate's own target features (SSE2 on a default x86_64 build).
    Baseline,
    /// AVX2 and FMA (FMA enabled but never used: see the module docs).
    Avx2,
    /// AVX-512F.
    Avx512,
}

/// An [`Isa`] this CPU is known to support. Only this module can make one, after
/// checking, which is what makes calling the `target_feature` copies sound.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) struct Kernel(Isa);

impl Kernel {
    /// The fastest copy for this CPU.
    #[inline(always)]
    pub(crate) fn best() -> Self {
        #[cfg(all(feature = "std", target_arch = "x86_64"))]
        {
            // Both macros answer at compile time when the features are enabled statically.
            if std::arch::is_x86_feature_detected!("avx512f") {
                return Self(Isa::Avx512);
            }
            if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma") {
                return Self(Isa::Avx2);
            }
        }
        Self(Isa::Baseline)
    }

    /// `isa`, if this CPU (and this build) can run it.
    #[cfg(test)]
    pub(crate) fn get(isa: Isa) -> Option<Self> {
        let ok = match isa {
            Isa::Baseline => true,
            #[cfg(all(feature = "std", target_arch = "x86_64"))]
            Isa::Avx2 => std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma"),
            #[cfg(all(feature = "std", target_arch = "x86_64"))]
            Isa::Avx512 => std::arch::is_x86_feature_detected!("avx512f"),
            #[cfg(not(all(feature = "std", target_arch = "x86_64")))]
            _ => false,
        };
        ok.then_some(Self(isa))
    }

    /// The instruction set.
    #[cfg_attr(not(all(feature = "std", target_arch = "x86_64")), allow(dead_code))]
    pub(crate) fn isa(self) -> Isa {
        self.0
    }
}

/// Defines a dispatched kernel: `$name` picks [`Kernel::best`], `$on` runs a given
/// [`Kernel`]; both call `$body`, an `#[inline(always)]` generic function, compiled once
/// per instruction set.
macro_rules! dispatched {
    ($(#[$m:meta])* fn $name:ident / $on:ident ($($arg:ident : $ty:ty),*) -> $ret:ty = $body:ident) => {
        $(#[$m])*
        #[inline]
        pub(crate) fn $name<T: Real, const K: usize>($($arg: $ty),*) -> $ret {
            $on($crate::network::Kernel::best(), $($arg),*)
        }

        /// The same, on the given instruction set.
        #[inline]
        pub(crate) fn $on<T: Real, const K: usize>(kernel: $crate::network::Kernel, $($arg: $ty),*) -> $ret {
            #[cfg(all(feature = "std", target_arch = "x86_64"))]
            {
                #[target_feature(enable = "avx512f")]
                unsafe fn avx512<T: Real, const K: usize>($($arg: $ty),*) -> $ret {
                    $body($($arg),*)
                }
                #[target_feature(enable = "avx2,fma")]
                unsafe fn avx2<T: Real, const K: usize>($($arg: $ty),*) -> $ret {
                    $body($($arg),*)
                }
                match kernel.isa() {
                    // SAFETY: a `Kernel` holding `Avx512` is only made after the CPU was
                    // seen to support AVX-512F.
                    $crate::network::Isa::Avx512 => return unsafe { avx512::<T, K>($($arg),*) },
                    // SAFETY: likewise for AVX2 and FMA.
                    $crate::network::Isa::Avx2 => return unsafe { avx2::<T, K>($($arg),*) },
                    $crate::network::Isa::Baseline => {}
                }
            }
            let _ = kernel;
            $body($($arg),*)
        }
    };
}
pub(crate) use dispatched;

// The step inlines `pass_body` into its own dispatched copies; the tests call these.
#[cfg(test)]
dispatched! {
    /// Steps 7, 8 and 12: the hidden layer into `phi`, then `f_hat` and the weight update
    /// ([`Pass`]). Returns `f_hat` (weights before the update) and `||W_new||_F^2`.
    fn pass / pass_on(x: &[T; INPUTS], net: &mut Network<T, K>, phi: &mut SVector<T, K>, pass: &Pass<T>, prior: &SMatrix<T, K, 3>, act: &Active<T>) -> (Vector3<T>, T) = pass_body
}

dispatched! {
    /// Dormancy's per-step bookkeeping over the awake rows (see `scan_body`).
    fn scan / scan_on(phi: &SVector<T, K>, stamp: &mut SVector<T, K>, used: &mut [bool; K], n: usize, thresholds: [T; 4], track_used: bool) -> Scan = scan_body
}

dispatched! {
    /// Step 7 alone.
    fn hidden / hidden_on(x: &[T; INPUTS], net: &Network<T, K>, phi: &mut SVector<T, K>) -> () = hidden_only
}

/// Multiplies every weight by `k` (the projection of step 13).
pub(crate) fn scale_weights<T: Real, const K: usize>(weights: &mut SMatrix<T, K, 3>, k: T) {
    // Column by column over the arrays themselves: nalgebra's element iterator is not
    // vectorized (about 10 instructions per weight in the scalar build, 4x this loop).
    for col in &mut weights.data.0 {
        for w in col.iter_mut() {
            *w *= k;
        }
    }
}

#[cfg(test)]
mod tests {
    extern crate std;

    use super::*;
    use rand_core::{Rng, SeedableRng};
    use rand_xoshiro::Xoshiro256PlusPlus;

    fn uniform(rng: &mut Xoshiro256PlusPlus, lo: f64, hi: f64) -> f64 {
        let u = (rng.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64);
        lo + (hi - lo) * u
    }

    fn random_network<T: Real, const K: usize>(rng: &mut Xoshiro256PlusPlus) -> Network<T, K> {
        let mut net = Network::<T, K>::seeded(rng.next_u64(), T::of(2.0), T::one(), T::of(0.5));
        let widths = SVector::<T, K>::from_fn(|_, _| T::of(uniform(rng, 0.2, 3.0)));
        net.set_widths(&widths).unwrap();
        net.weights = SMatrix::from_fn(|_, _| T::of(uniform(rng, -5.0, 5.0)));
        net
    }

    fn bits<T: Real>(x: &[T]) -> impl Iterator<Item = u64> + '_ {
        x.iter().map(|v| v.to_f64().to_bits())
    }

    /// The kernels compiled for every instruction set this CPU has give bit-identical
    /// `phi`, `f_hat`, `||W||^2` and weights to the baseline copy, on random networks and
    /// inputs near and far from the centers (far ones underflow to exactly 0).
    fn dispatched_match_baseline<T: Real, const K: usize>(seed: u64) -> usize {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
        let base = Kernel::get(Isa::Baseline).unwrap();
        // Only the copies that are not the baseline: comparing the baseline with itself
        // proves nothing (`Kernel::best` is one of these or the baseline).
        let others: [Option<Kernel>; 2] = [Kernel::get(Isa::Avx2), Kernel::get(Isa::Avx512)];
        let mut compared = 0;
        for round in 0..40 {
            let net0 = random_network::<T, K>(&mut rng);
            let spread = [0.5, 2.0, 8.0, 60.0][round % 4];
            let x: [T; INPUTS] = core::array::from_fn(|_| T::of(uniform(&mut rng, -spread, spread)));
            let a = Vector3::from_fn(|_, _| T::of(uniform(&mut rng, 0.9, 1.0)));
            let b = Vector3::from_fn(|_, _| T::of(uniform(&mut rng, -0.1, 0.1)));
            let c = Vector3::repeat(T::one()) - a;
            let prior = random_network::<T, K>(&mut rng).weights;
            for pass in [Pass::Update { a, b }, Pass::Output, Pass::UpdateToward { a, b, c }] {
                let (mut net_b, mut phi_b) = (net0.clone(), SVector::<T, K>::zeros());
                let (f_b, n2_b) = pass_on(base, &x, &mut net_b, &mut phi_b, &pass, &prior, &Active::all(K));
                let mut phi_h = SVector::<T, K>::zeros();
                hidden_on(base, &x, &net0, &mut phi_h);
                assert!(bits(phi_h.as_slice()).eq(bits(phi_b.as_slice())));
                for kernel in others.iter().flatten() {
                    let (mut net_k, mut phi_k) = (net0.clone(), SVector::<T, K>::zeros());
                    let (f_k, n2_k) = pass_on(*kernel, &x, &mut net_k, &mut phi_k, &pass, &prior, &Active::all(K));
                    let isa = kernel.isa();
                    assert!(bits(phi_k.as_slice()).eq(bits(phi_b.as_slice())), "phi, {isa:?}, K = {K}");
                    assert!(bits(f_k.as_slice()).eq(bits(f_b.as_slice())), "f_hat, {isa:?}, K = {K}");
                    assert_eq!(n2_k.to_f64().to_bits(), n2_b.to_f64().to_bits(), "||W||^2, {isa:?}, K = {K}");
                    let (wk, wb) = (net_k.weights.as_slice(), net_b.weights.as_slice());
                    assert!(bits(wk).eq(bits(wb)), "weights, {isa:?}, K = {K}");
                    let mut phi_hk = SVector::<T, K>::zeros();
                    hidden_on(*kernel, &x, &net0, &mut phi_hk);
                    assert!(bits(phi_hk.as_slice()).eq(bits(phi_b.as_slice())), "hidden, {isa:?}, K = {K}");
                    compared += 1;
                }
            }
        }
        compared
    }

    /// Only where there is a second copy to compare: x86_64 with `std` (elsewhere the
    /// baseline is the only copy, and the test is reported as ignored, not passed).
    #[test]
    #[cfg_attr(not(all(feature = "std", target_arch = "x86_64")), ignore = "no SIMD copies in this build")]
    fn dispatched_kernels_are_bit_identical_to_the_baseline() {
        let isas: [Option<Kernel>; 2] = [Kernel::get(Isa::Avx2), Kernel::get(Isa::Avx512)];
        // `best` picks the widest available copy; this also checks the detection agrees.
        let widest = isas.iter().flatten().last().map_or(Isa::Baseline, |k| k.isa());
        assert_eq!(Kernel::best().isa(), widest, "Kernel::best disagrees with the copies this CPU can run");
        if isas.iter().all(Option::is_none) {
            // A CPU without AVX2: nothing to compare. Fail loudly unless the runner says it
            // knows (a silent pass would claim a comparison that never ran).
            assert!(
                std::env::var_os("OMR_NO_SIMD_OK").is_some(),
                "this CPU runs no SIMD copy (no AVX2+FMA): set OMR_NO_SIMD_OK=1 to accept that nothing is compared"
            );
            return;
        }
        let mut n = 0;
        n += dispatched_match_baseline::<f64, 1>(1);
        n += dispatched_match_baseline::<f64, 7>(2);
        n += dispatched_match_baseline::<f64, 8>(3);
        n += dispatched_match_baseline::<f64, 25>(4);
        n += dispatched_match_baseline::<f64, 33>(5);
        n += dispatched_match_baseline::<f64, 100>(6);
        n += dispatched_match_baseline::<f64, 400>(7);
        n += dispatched_match_baseline::<f32, 1>(8);
        n += dispatched_match_baseline::<f32, 9>(9);
        n += dispatched_match_baseline::<f32, 25>(10);
        n += dispatched_match_baseline::<f32, 100>(11);
        n += dispatched_match_baseline::<f32, 400>(12);
        let copies = isas.iter().flatten().count();
        // 12 instantiations x 40 rounds x 3 passes, once per available copy.
        assert_eq!(n, 12 * 40 * 3 * copies, "not every copy was compared");
        std::eprintln!("compared {n} kernel runs against the baseline on {isas:?}");
    }

    /// The blocked kernels against the formulas written plainly: every neuron counted
    /// once (the overlapped tail block), the update applied once, in f64 to 1e-13.
    fn kernels_match_plain_formulas<const K: usize>(seed: u64) {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
        for _ in 0..20 {
            let net0 = random_network::<f64, K>(&mut rng);
            let x: [f64; INPUTS] = core::array::from_fn(|_| uniform(&mut rng, -2.0, 2.0));
            let a = Vector3::from_fn(|_, _| uniform(&mut rng, 0.9, 1.0));
            let b = Vector3::from_fn(|_, _| uniform(&mut rng, -0.1, 0.1));
            let mut net = net0.clone();
            let mut phi = SVector::<f64, K>::zeros();
            let (f_hat, n2) = pass(&x, &mut net, &mut phi, &Pass::Update { a, b }, &SMatrix::zeros(), &Active::all(K));
            let close = |got: f64, want: f64| (got - want).abs() <= 1e-13 * want.abs().max(1e-300);
            let mut f_want = [0.0; 3];
            let mut n2_want = 0.0;
            for i in 0..K {
                let d2: f64 = (0..INPUTS).map(|j| (x[j] - net0.centers[(i, j)]).powi(2)).sum();
                let arg = d2 / (2.0 * net0.widths[i].powi(2));
                let p = (-arg).exp();
                // exp amplifies the argument's round-off by |arg|.
                let tol = 1e-15 * (1.0 + arg);
                assert!((phi[i] - p).abs() <= tol * p, "phi[{i}] = {:e} vs {p:e}, K = {K}", phi[i]);
                for j in 0..3 {
                    let w = net0.weights[(i, j)];
                    f_want[j] += w * p;
                    let nw = a[j] * w + b[j] * p;
                    assert!(close(net.weights[(i, j)], nw), "w[{i},{j}], K = {K}");
                    n2_want += nw * nw;
                }
            }
            for j in 0..3 {
                // Cancellation in the sums: compare against the sum of magnitudes.
                let scale: f64 = (0..K).map(|i| (net0.weights[(i, j)] * phi[i]).abs()).sum();
                assert!((f_hat[j] - f_want[j]).abs() <= 1e-13 * scale, "f_hat[{j}], K = {K}");
            }
            assert!(close(n2, n2_want), "||W||^2, K = {K}");
            assert!(close(frobenius2(&net.weights), n2_want));
            let f_out = pass(&x, &mut net0.clone(), &mut phi, &Pass::Output, &SMatrix::zeros(), &Active::all(K)).0;
            assert!(bits(f_out.as_slice()).eq(bits(f_hat.as_slice())), "Output and Update give the same f_hat");
            // The leak toward a prior: w <- a w + b phi + c wp.
            let prior = random_network::<f64, K>(&mut rng).weights;
            let c = Vector3::from_fn(|_, _| uniform(&mut rng, 0.0, 0.1));
            let mut net_p = net0.clone();
            let f_p = pass(&x, &mut net_p, &mut phi, &Pass::UpdateToward { a, b, c }, &prior, &Active::all(K)).0;
            assert!(bits(f_p.as_slice()).eq(bits(f_hat.as_slice())), "f_hat uses the weights before the update");
            for i in 0..K {
                for j in 0..3 {
                    let want = a[j] * net0.weights[(i, j)] + b[j] * phi[i] + c[j] * prior[(i, j)];
                    assert!(close(net_p.weights[(i, j)], want), "toward prior: w[{i},{j}], K = {K}");
                }
            }
        }
    }

    /// Dormancy's scan, on every instruction set this CPU has, against the rules written
    /// plainly: stamps and `used` of the near rows, `due`, `responds`, `fresh`.
    fn scan_matches_plain_rules<T: Real, const K: usize>(seed: u64) {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
        let kernels: [Option<Kernel>; 4] =
            [Kernel::get(Isa::Baseline), Kernel::get(Isa::Avx2), Kernel::get(Isa::Avx512), Some(Kernel::best())];
        for round in 0..60 {
            let phi = SVector::<T, K>::from_fn(|_, _| {
                let u = uniform(&mut rng, 0.0, 1.0);
                T::of(if u < 0.3 { 0.0 } else { u })
            });
            let stamp0 = SVector::<T, K>::from_fn(|_, _| T::of(uniform(&mut rng, 0.0, 2.0)));
            let used0: [bool; K] = core::array::from_fn(|_| uniform(&mut rng, 0.0, 1.0) < 0.5);
            let n = (rng.next_u64() as usize) % (K + 1);
            let (thr, now) = (T::of(uniform(&mut rng, 0.0, 0.6)), T::of(2.0 + uniform(&mut rng, 0.0, 1.0)));
            let (sleep_after, novelty) = (T::of(uniform(&mut rng, 0.0, 2.5)), T::of(uniform(&mut rng, 0.0, 1.0)));
            let track = round % 3 != 0;
            // The rules, one row at a time.
            let (mut stamp_w, mut used_w) = (stamp0, used0);
            let (mut due_w, mut responds_w, mut fresh_w) = (false, false, 0);
            for i in 0..n {
                let p = phi[i];
                let near = p > T::zero() && p >= thr;
                if near {
                    stamp_w[i] = now;
                    if track && !used_w[i] {
                        fresh_w += 1;
                        used_w[i] = true;
                    }
                } else if now - stamp0[i] >= sleep_after {
                    due_w = true;
                }
                responds_w |= p >= novelty;
            }
            for kernel in kernels.iter().flatten() {
                let (mut stamp, mut used) = (stamp0, used0);
                let got = scan_on(*kernel, &phi, &mut stamp, &mut used, n, [thr, now, sleep_after, novelty], track);
                let isa = kernel.isa();
                let want = Scan { due: due_w, responds: responds_w, fresh: fresh_w };
                assert_eq!(got, want, "{isa:?}, K = {K}, n = {n}");
                assert!(bits(stamp.as_slice()).eq(bits(stamp_w.as_slice())), "stamps, {isa:?}, K = {K}");
                assert_eq!(used, used_w, "used, {isa:?}, K = {K}");
            }
        }
    }

    #[test]
    fn dormancy_scan_matches_the_plain_rules_on_every_isa() {
        scan_matches_plain_rules::<f64, 1>(41);
        scan_matches_plain_rules::<f64, 7>(42);
        scan_matches_plain_rules::<f64, 25>(43);
        scan_matches_plain_rules::<f64, 100>(44);
        scan_matches_plain_rules::<f64, 401>(45);
        scan_matches_plain_rules::<f32, 9>(46);
        scan_matches_plain_rules::<f32, 100>(47);
        scan_matches_plain_rules::<f32, 400>(48);
    }

    #[test]
    fn kernels_match_plain_formulas_for_any_k() {
        kernels_match_plain_formulas::<1>(21);
        kernels_match_plain_formulas::<5>(22);
        kernels_match_plain_formulas::<8>(23);
        kernels_match_plain_formulas::<15>(24);
        kernels_match_plain_formulas::<25>(25);
        kernels_match_plain_formulas::<32>(26);
        kernels_match_plain_formulas::<41>(27);
        kernels_match_plain_formulas::<100>(28);
        kernels_match_plain_formulas::<403>(29);
    }
}
