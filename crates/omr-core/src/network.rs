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
        let mut centers = SMatrix::<T, K, INPUTS>::zeros();
        seed_centers(&mut centers, seed, range);
        Self {
            centers,
            widths: SVector::repeat(width),
            inv_two_sigma2: SVector::repeat(inv),
            weights: SMatrix::zeros(),
        }
    }

    /// [`Network::seeded`] in place: the same centers, widths and (zero) weights.
    pub(crate) fn seed_in_place(&mut self, seed: u64, range: T, width: T, inv: T) {
        seed_centers(&mut self.centers, seed, range);
        self.widths.fill(width);
        self.inv_two_sigma2.fill(inv);
        self.weights.fill(T::zero());
    }

    /// Becomes a copy of `other`, field by field (`*self = other.clone()` would build the
    /// copy on the stack first).
    pub(crate) fn copy_from(&mut self, other: &Self) {
        self.centers = other.centers;
        self.widths = other.widths;
        self.inv_two_sigma2 = other.inv_two_sigma2;
        self.weights = other.weights;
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

/// Centers uniform in `[-range, range]^12` from xoshiro256++ seeded with `seed`, in
/// nalgebra's element order (column-major).
fn seed_centers<T: Real, const K: usize>(centers: &mut SMatrix<T, K, INPUTS>, seed: u64, range: T) {
    use rand_core::{Rng, SeedableRng};
    let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(seed);
    for c in centers.iter_mut() {
        // 53 random bits -> uniform in [0, 1).
        let u = (rng.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64);
        *c = T::of(2.0 * u - 1.0) * range;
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
fn hidden_body<T: Real, const K: usize, const PREFIX: bool, const THRESH: bool, const POS: bool>(
    x: &[T; INPUTS],
    centers: &SMatrix<T, K, INPUTS>,
    inv_two_sigma2: &SVector<T, K>,
    phi: &mut SVector<T, K>,
    act: &Active<T>,
    mut book: Option<&mut Book<'_, T, K>>,
) {
    let c = &centers.data.0;
    let [inv] = &inv_two_sigma2.data.0;
    let [phi] = &mut phi.data.0;
    // Every neuron awake, `n` is the constant `K`.
    let n = if PREFIX { act.active.min(K) } else { K };
    if K < LANES {
        for i in 0..n {
            let mut d2 = T::zero();
            for j in 0..INPUTS {
                let d = x[j] - c[j][i];
                d2 += d * d;
            }
            let p = T::exp_nonpos(-(d2 * inv[i]));
            let p = if !THRESH || p >= act.threshold { p } else { T::zero() };
            phi[i] = p;
            if let Some(book) = book.as_deref_mut() {
                book.row(i, p);
            }
        }
        return;
    }
    // Blocks cover the awake prefix; lanes past it (asleep neurons) are written as 0.
    let blocks = n.div_ceil(LANES);
    let mut first = 0;
    while first + GROUP <= blocks {
        hidden_group::<T, K, GROUP, PREFIX, THRESH, POS>(x, c, inv, phi, first, act, book.as_deref_mut());
        first += GROUP;
    }
    match blocks - first {
        1 => hidden_group::<T, K, 1, PREFIX, THRESH, POS>(x, c, inv, phi, first, act, book),
        2 => hidden_group::<T, K, 2, PREFIX, THRESH, POS>(x, c, inv, phi, first, act, book),
        3 => hidden_group::<T, K, 3, PREFIX, THRESH, POS>(x, c, inv, phi, first, act, book),
        _ => {}
    }
}

/// `G` blocks of `LANES` neurons, blocks `first..first + G`; a block that would run past
/// `K` is moved back to start at `K - LANES` (requires `K >= LANES`).
#[inline(always)]
fn hidden_group<T: Real, const K: usize, const G: usize, const PREFIX: bool, const THRESH: bool, const POS: bool>(
    x: &[T; INPUTS],
    c: &[[T; K]; INPUTS],
    inv: &[T; K],
    phi: &mut [T; K],
    first: usize,
    act: &Active<T>,
    mut book: Option<&mut Book<'_, T, K>>,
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
        // With a book, the rows written with a non-zero `phi`, as a bit mask made in the
        // same loop: one comparison per row (with `POS`, a kept row's `phi` is at least a
        // positive threshold, so the comparison that keeps it is the one that counts it).
        // Every block but the last from lane 0: lanes known at compile time.
        let (a, tracked) = (&arg[g], book.is_some());
        let nonzero = if skip == 0 {
            store_block::<T, PREFIX, THRESH, POS>(out, a, base[g], 0, act, tracked)
        } else {
            store_block::<T, PREFIX, THRESH, POS>(out, a, base[g], skip, act, tracked)
        };
        if let Some(book) = book.as_deref_mut() {
            book.block(out, base[g], skip, first + g, nonzero);
        }
    }
}

/// Writes lanes `skip..` of one block of `phi` (rows `base..`) from the exponentials `a`:
/// 0 for a row outside the awake prefix (`PREFIX`) or below the threshold (`THRESH`).
/// With `tracked`, returns the lanes written with a non-zero `phi` as a bit mask, made in
/// the same loop (with `POS`, the threshold is positive: the comparison that keeps a row
/// is the one that counts it).
#[inline(always)]
fn store_block<T: Real, const PREFIX: bool, const THRESH: bool, const POS: bool>(
    out: &mut [T; LANES],
    a: &[T; LANES],
    base: usize,
    skip: usize,
    act: &Active<T>,
    tracked: bool,
) -> u32 {
    if THRESH && POS && tracked {
        // A block whose largest exponential is below the threshold (most, when few rows
        // are near) is stored as zeros without a comparison per row. `phi` is never NaN:
        // a plain comparison is the maximum, in any order.
        let max = |a: T, b: T| if a > b { a } else { b };
        let m = max(max(max(a[0], a[4]), max(a[2], a[6])), max(max(a[1], a[5]), max(a[3], a[7])));
        // (A NaN threshold keeps no row either way.)
        if m < act.threshold {
            for o in out.iter_mut().skip(skip) {
                *o = T::zero();
            }
            return 0;
        }
        // Likewise a block whose smallest is at least the threshold (every row near, as
        // when the input is among the centers) is stored as it is.
        let min = |a: T, b: T| if a < b { a } else { b };
        let m = min(min(min(a[0], a[4]), min(a[2], a[6])), min(min(a[1], a[5]), min(a[3], a[7])));
        if m >= act.threshold {
            // Indexed, not `copy_from_slice`: no length check to panic, and the zip-skip
            // form cost 0.5-10 % more in the all-awake classes (callgrind).
            #[allow(clippy::manual_memcpy)]
            for l in skip..LANES {
                out[l] = a[l];
            }
            return (0xff << skip) & 0xff;
        }
    }
    let mut nonzero = 0u32;
    for l in skip..LANES {
        let p = a[l];
        let keep = (!PREFIX || base + l < act.active) && (!THRESH || p >= act.threshold);
        let v = if keep { p } else { T::zero() };
        out[l] = v;
        if tracked {
            let bit = if POS { keep } else { v > T::zero() };
            nonzero |= u32::from(bit) << l;
        }
    }
    nonzero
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

/// Dormancy's per-step bookkeeping of rule 1, done by the hidden layer as it writes `phi`
/// (so that no second pass over the rows is needed): a row is *near* when its `phi > 0`
/// and `phi >= threshold`; a near row gets `stamp = now` and (when `track_used`) `used =
/// true`, counted in `fresh` if it was not. The hidden layer hands over each block of
/// `LANES` rows with a mask of its rows of non-zero `phi`, made as it stores them (with
/// every row awake and a positive threshold, a block whose largest exponential is below
/// the threshold is stored as zeros without a comparison per row). A block without such
/// a row is passed over; the others are listed with their mask (`blocks`), so that the
/// weight pass visits only those rows ([`weights_column`]), and only their rows are
/// looked at for the largest `phi` (`max`, the novelty test) and for rule 1.
pub(crate) struct Book<'a, T: Real, const K: usize> {
    /// Per row: the operation time at which it was last near.
    pub(crate) stamp: &'a mut SVector<T, K>,
    /// Per row: has it ever been near.
    pub(crate) used: &'a mut [bool; K],
    /// Near: `phi > 0` and `phi >= threshold` (dormancy's `activation_threshold`).
    pub(crate) threshold: T,
    /// The stamp of a near row: the operation time after this step.
    pub(crate) now: T,
    /// Whether `used` is tracked (it only matters while some row was never used).
    pub(crate) track_used: bool,
    /// Out: the largest `phi` written (0 if none was, or none is positive).
    pub(crate) max: T,
    /// Out: rows near for the first time (counted only when `used` is tracked).
    pub(crate) fresh: usize,
    /// Out: the blocks holding a non-zero `phi`, in order, as `b << 8 | rows`: block `b`
    /// (rows `b LANES ..` up to the next block, the last block up to `K`), bit `r` of
    /// `rows` set when row `b LANES + r`'s `phi` is not 0. Only the first [`LISTED`].
    blocks: [u32; LISTED],
    /// Out: how many blocks hold a non-zero `phi` (more than [`LISTED`]: the weight pass
    /// visits every row).
    count: usize,
    /// Every non-zero `phi` is near (`threshold` at most the pass's own, or 0).
    implied: bool,
    /// How many blocks have every row they wrote with a non-zero `phi`.
    full: usize,
}

impl<'a, T: Real, const K: usize> Book<'a, T, K> {
    pub(crate) fn new(
        stamp: &'a mut SVector<T, K>,
        used: &'a mut [bool; K],
        threshold: T,
        now: T,
        track_used: bool,
    ) -> Self {
        let (max, fresh, blocks, count, implied) = (T::zero(), 0, [0; LISTED], 0, threshold <= T::zero());
        Self { stamp, used, threshold, now, track_used, max, fresh, blocks, count, implied, full: 0 }
    }

    /// One row (the `K < LANES` path): `p` is its `phi`.
    #[inline(always)]
    fn row(&mut self, i: usize, p: T) {
        self.max = if p > self.max { p } else { self.max };
        if p > T::zero() && p >= self.threshold {
            self.stamp_row(i);
        }
    }

    /// Row `i` is near: its stamp, its first use.
    #[inline(always)]
    fn stamp_row(&mut self, i: usize) {
        if let Some(s) = self.stamp.as_mut_slice().get_mut(i) {
            *s = self.now;
        }
        if self.track_used {
            if let Some(u) = self.used.get_mut(i) {
                self.fresh += usize::from(!*u);
                *u = true;
            }
        }
    }

    /// Block `b` of the hidden layer, rows `base .. base + LANES` of `phi` (`out`), just
    /// written: the last block, moved back to end at `K`, wrote only its lanes from `skip`
    /// on, and its others hold the block before's rows (already counted). `nonzero`: bit
    /// `l` set when lane `l` (from `skip` on) was written with a non-zero `phi`.
    ///
    /// A block without one changes nothing (`phi >= 0`, so the largest `phi` is at least
    /// the 0 it starts from). Otherwise only its rows of non-zero `phi` are looked at: for
    /// the largest `phi` (a plain comparison is the maximum, `phi` is never NaN, and the
    /// maximum does not depend on the order) and, the near ones, for rule 1.
    #[inline(always)]
    fn block(&mut self, out: &[T; LANES], base: usize, skip: usize, b: usize, nonzero: u32) {
        if nonzero == 0 {
            return;
        }
        if let Some(e) = self.blocks.get_mut(self.count) {
            *e = ((b as u32) << 8) | (nonzero >> skip);
        }
        self.count += 1;
        self.full += usize::from(nonzero == (0xff << skip) & 0xff);
        let max = |a: T, b: T| if a > b { a } else { b };
        if self.implied && nonzero == 0xff {
            // Every row of the block near (every row near at once is the costliest
            // all-awake step): straight-line, no bit scan.
            let m = max(max(max(out[0], out[4]), max(out[2], out[6])), max(max(out[1], out[5]), max(out[3], out[7])));
            self.max = max(self.max, m);
            if let Some(s) = self.stamp.as_mut_slice().get_mut(base..).and_then(|s| s.first_chunk_mut::<LANES>()) {
                *s = [self.now; LANES];
            }
            if self.track_used {
                if let Some(u) = self.used.get_mut(base..).and_then(|s| s.first_chunk_mut::<LANES>()) {
                    for u in u {
                        self.fresh += usize::from(!*u);
                        *u = true;
                    }
                }
            }
            return;
        }
        let mut rest = nonzero;
        while rest != 0 {
            let l = rest.trailing_zeros() as usize;
            rest &= rest - 1;
            let Some(&p) = out.get(l) else { break };
            self.max = max(self.max, p);
            if self.implied || p >= self.threshold {
                self.stamp_row(base + l);
            }
        }
    }
}

impl<T: Real, const K: usize> Book<'_, T, K> {
    /// The listed blocks, if they are all there are.
    #[inline(always)]
    fn listed(&self) -> Option<&[u32]> {
        self.blocks.get(..self.count)
    }
}

/// What the bookkeeping found, for the rules after the pass.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Marks<T: Real> {
    /// The largest `phi` of the awake rows (0 when none is awake).
    pub(crate) max: T,
    /// Rows near for the first time (counted only when `used` is tracked).
    pub(crate) fresh: usize,
}

impl<T: Real, const K: usize> Book<'_, T, K> {
    /// The findings, once the pass is done.
    pub(crate) fn marks(&self) -> Marks<T> {
        Marks { max: self.max, fresh: self.fresh }
    }
}

/// Blocks with a non-zero `phi` a [`Book`] lists; with more, the weight pass visits every
/// row (as without the list).
const LISTED: usize = 32;

/// Blocks with at most this many rows of non-zero `phi` are updated row by row in the
/// weight pass; denser ones as a whole block (with selects, which vectorize).
const SPARSE: u32 = 5;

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
/// `PREFIX`: only the awake rows `0..act.active`; `THRESH`: a row whose `phi` is below
/// `act.threshold` keeps its weight. `rows` ([`Book`]'s, used only with `THRESH` and a
/// positive threshold): per block, its rows with a non-zero `phi`, the only ones that
/// change.
#[inline(always)]
fn weights_body<T: Real, const K: usize, const PREFIX: bool, const THRESH: bool>(
    weights: &mut SMatrix<T, K, 3>,
    phi: &SVector<T, K>,
    pass: &Pass<T>,
    prior: &SMatrix<T, K, 3>,
    act: &Active<T>,
    rows: Option<&[u32]>,
) -> (Vector3<T>, T) {
    let z = Vector3::zeros();
    let m = Mask { act, rows };
    match pass {
        Pass::Output => weights_loop::<T, K, false, false, PREFIX, THRESH>(weights, phi, &z, &z, &z, prior, &m),
        Pass::Update { a, b } => weights_loop::<T, K, true, false, PREFIX, THRESH>(weights, phi, a, b, &z, prior, &m),
        Pass::UpdateToward { a, b, c } => {
            weights_loop::<T, K, true, true, PREFIX, THRESH>(weights, phi, a, b, c, prior, &m)
        }
    }
}

/// Which rows the weight pass counts and updates (see [`weights_body`]).
struct Mask<'a, T: Real> {
    act: &'a Active<T>,
    rows: Option<&'a [u32]>,
}

#[inline(always)]
fn weights_loop<
    T: Real,
    const K: usize,
    const UPDATE: bool,
    const PRIOR: bool,
    const PREFIX: bool,
    const THRESH: bool,
>(
    weights: &mut SMatrix<T, K, 3>,
    phi: &SVector<T, K>,
    a: &Vector3<T>,
    b: &Vector3<T>,
    c: &Vector3<T>,
    prior: &SMatrix<T, K, 3>,
    m: &Mask<'_, T>,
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
        weights_column::<T, K, UPDATE, PRIOR, PREFIX, THRESH>(&mut w[j], phi, &wp[j], ab, &mut f[j], &mut n2[j], m);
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
///
/// With `rows`, a row whose `phi` is 0 (below a positive threshold) keeps its weight and
/// adds `w * 0` to `f_hat`: adding a zero to an accumulator that started at +0 changes
/// nothing (it can never be -0), so only the rows `rows` names are visited
/// ([`listed_block`]: a block whose every row is named as the plain law's block, a dense
/// one as a whole), and every weight's square is added block by block, in the order of the
/// fused pass (each square is the one it would add: of the stored new weight, or of the
/// kept one); the runs of blocks the list passes over add only their squares.
#[inline(always)]
fn weights_column<
    T: Real,
    const K: usize,
    const UPDATE: bool,
    const PRIOR: bool,
    const PREFIX: bool,
    const THRESH: bool,
>(
    w: &mut [T; K],
    phi: &[T; K],
    wp: &[T; K],
    abc: [T; 3],
    f: &mut [T; LANES],
    n2: &mut [T; LANES],
    m: &Mask<'_, T>,
) {
    let [aj, bj, cj] = abc;
    let act = m.act;
    let n = if PREFIX { act.active.min(K) } else { K };
    if K < LANES || n < LANES {
        for i in 0..n {
            let (wi, pi) = (w[i], phi[i]);
            f[i % LANES] += wi * pi;
            if UPDATE {
                let mut nw = aj * wi + bj * pi;
                if PRIOR {
                    nw += cj * wp[i];
                }
                let nw = if !THRESH || pi >= act.threshold { nw } else { wi };
                w[i] = nw;
                n2[i % LANES] += nw * nw;
            }
        }
        return;
    }
    let thr = act.threshold;
    let rows = if THRESH && thr > T::zero() { m.rows } else { None };
    if let Some(rows) = rows {
        let tail = n - LANES;
        let skip = LANES - n % LANES;
        let full = n / LANES;
        // Block by block, in the fused pass's order: the runs of blocks the list passes
        // over only add their weights' squares, in a tight loop; every block but the last
        // from lane 0 (lanes known at compile time); the last (when `n` is not a multiple
        // of `LANES`) is the tail block's lanes from `skip` on, the rows of the hidden
        // layer's block `full`. The list is in block order.
        // The squares' accumulators as a local copy: indexed only by constants, they stay
        // in registers (and the runs of squares vectorize where there are vectors).
        let n2_out = n2;
        let mut acc = *n2_out;
        let n2 = &mut acc;
        let mut next = 0;
        let mut tail_rows = 0;
        for &e in rows {
            let b = (e >> 8) as usize;
            if b >= full {
                if b == full {
                    tail_rows = e & 0xff;
                }
                break;
            }
            if UPDATE {
                squares_run(w, n2, next, b);
            }
            let o = b * LANES;
            let (Some(p), Some(pb), Some(wb)) = (block(phi, o), block(wp, o), block_mut(w, o)) else { return };
            listed_block::<T, UPDATE, PRIOR, THRESH>(wb, p, pb, abc, f, n2, 0, e & 0xff, thr);
            next = b + 1;
        }
        if UPDATE {
            squares_run(w, n2, next, full);
        }
        if n % LANES != 0 {
            let (Some(p), Some(pb), Some(wb)) = (block(phi, tail), block(wp, tail), block_mut(w, tail)) else { return };
            listed_block::<T, UPDATE, PRIOR, THRESH>(wb, p, pb, abc, f, n2, skip, tail_rows, thr);
        }
        *n2_out = acc;
        return;
    }
    for blk in 0..n / LANES {
        let o = blk * LANES;
        let (Some(p), Some(pb), Some(wb)) = (block(phi, o), block(wp, o), block_mut(w, o)) else { return };
        weights_block::<T, UPDATE, PRIOR, THRESH, true>(wb, p, pb, abc, f, n2, 0, thr);
    }
    // The last block moved back to end at K, its already counted lanes masked out.
    // Adding the masked lanes' 0 changes nothing: an accumulator that starts at +0 can
    // never become -0.
    if n % LANES != 0 {
        let o = n - LANES;
        let (Some(p), Some(pb), Some(wb)) = (block(phi, o), block(wp, o), block_mut(w, o)) else { return };
        weights_block::<T, UPDATE, PRIOR, THRESH, true>(wb, p, pb, abc, f, n2, LANES - n % LANES, thr);
    }
}

/// One block of a column in the listed weight pass ([`weights_column`]): `rows`, bit `r`
/// set when lane `first + r`'s `phi` is not 0 (then at least the threshold). A block
/// without such a row only adds its weights' squares; one with every row (from `first`
/// on) is the plain law's block (no select: every row is near); one with a few is updated
/// row by row and then squared; one with more as a whole, with selects.
#[inline(always)]
fn listed_block<T: Real, const UPDATE: bool, const PRIOR: bool, const THRESH: bool>(
    wb: &mut [T; LANES],
    p: &[T; LANES],
    pb: &[T; LANES],
    abc: [T; 3],
    f: &mut [T; LANES],
    n2: &mut [T; LANES],
    first: usize,
    rows: u32,
    thr: T,
) {
    let [aj, bj, cj] = abc;
    let mut set = (rows << first) & 0xff;
    if set == 0 {
        if UPDATE {
            squares_block(wb, n2, first);
        }
        return;
    }
    if set == (0xff << first) & 0xff {
        weights_block::<T, UPDATE, PRIOR, false, true>(wb, p, pb, abc, f, n2, first, thr);
        return;
    }
    // More than `SPARSE` bits (without a population count instruction).
    let mut dense = set;
    for _ in 0..SPARSE {
        dense &= dense.wrapping_sub(1);
    }
    if dense != 0 {
        weights_block::<T, UPDATE, PRIOR, THRESH, true>(wb, p, pb, abc, f, n2, first, thr);
        return;
    }
    while set != 0 {
        let l = set.trailing_zeros() as usize;
        set &= set - 1;
        let (Some(&wi), Some(&pi), Some(&pbi)) = (wb.get(l), p.get(l), pb.get(l)) else { return };
        if let Some(fl) = f.get_mut(l) {
            *fl += wi * pi;
        }
        if UPDATE {
            let mut nw = aj * wi + bj * pi;
            if PRIOR {
                nw += cj * pbi;
            }
            if let Some(wl) = wb.get_mut(l) {
                *wl = nw;
            }
        }
    }
    if UPDATE {
        squares_block(wb, n2, first);
    }
}

/// Adds the squares of the weights of blocks `from..to` (from lane 0) to `n2`, block by
/// block.
#[inline(always)]
fn squares_run<T: Real, const K: usize>(w: &[T; K], n2: &mut [T; LANES], from: usize, to: usize) {
    for blk in from..to {
        let Some(wb) = block(w, blk * LANES) else { break };
        squares_block(wb, n2, 0);
    }
}

/// Adds the squares of a block's weights, lanes `skip..`, to `n2`.
#[inline(always)]
fn squares_block<T: Real>(wb: &[T; LANES], n2: &mut [T; LANES], skip: usize) {
    for l in 0..LANES {
        let sq = wb[l] * wb[l];
        n2[l] += if l >= skip { sq } else { T::zero() };
    }
}

/// One block of one column: lanes `skip..` are counted and updated, the others kept;
/// `N2`: the new weights' squares are added to `n2` (otherwise the caller adds them).
#[inline(always)]
fn weights_block<T: Real, const UPDATE: bool, const PRIOR: bool, const THRESH: bool, const N2: bool>(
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
            let nw = if !THRESH || pi >= threshold { nw } else { wi };
            if N2 {
                let sq = nw * nw;
                n2[l] += if fresh { sq } else { T::zero() };
            }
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
        hidden_body::<T, K, false, false, false>(x, &net.centers, &net.inv_two_sigma2, phi, act, None);
        weights_body::<T, K, false, false>(&mut net.weights, phi, pass, prior, act, None)
    } else {
        hidden_body::<T, K, true, true, false>(x, &net.centers, &net.inv_two_sigma2, phi, act, None);
        weights_body::<T, K, true, true>(&mut net.weights, phi, pass, prior, act, None)
    }
}

/// [`pass_body`] with dormancy's bookkeeping of rule 1 done by the hidden layer
/// ([`Book`]), and the weight pass skipping the blocks the bookkeeping found all zero.
/// The same `phi`, `f_hat`, `||W||^2` and weights as [`pass_body`], bit for bit.
#[inline(always)]
pub(crate) fn pass_dormant_body<T: Real, const K: usize>(
    x: &[T; INPUTS],
    net: &mut Network<T, K>,
    phi: &mut SVector<T, K>,
    pass: &Pass<T>,
    prior: &SMatrix<T, K, 3>,
    act: &Active<T>,
    book: &mut Book<'_, T, K>,
) -> (Vector3<T>, T) {
    let (c, inv) = (&net.centers, &net.inv_two_sigma2);
    if act.active >= K {
        // Every row awake: the loops run to the constant `K`.
        if act.threshold <= T::zero() {
            hidden_body::<T, K, false, false, false>(x, c, inv, phi, act, Some(&mut *book));
            weights_body::<T, K, false, false>(&mut net.weights, phi, pass, prior, act, None)
        } else {
            // Every non-zero `phi` is at least the pass's threshold.
            book.implied |= act.threshold >= book.threshold;
            hidden_body::<T, K, false, true, true>(x, c, inv, phi, act, Some(&mut *book));
            if K >= LANES && book.full == K.div_ceil(LANES) {
                // Every row's `phi` at least the threshold: the far mask would keep every
                // update, so the plain law's pass gives the same, bit for bit.
                weights_body::<T, K, false, false>(&mut net.weights, phi, pass, prior, act, None)
            } else {
                weights_body::<T, K, false, true>(&mut net.weights, phi, pass, prior, act, book.listed())
            }
        }
    } else {
        book.implied |= act.threshold >= book.threshold;
        hidden_body::<T, K, true, true, false>(x, c, inv, phi, act, Some(&mut *book));
        weights_body::<T, K, true, true>(&mut net.weights, phi, pass, prior, act, book.listed())
    }
}

#[inline(always)]
fn hidden_only<T: Real, const K: usize>(x: &[T; INPUTS], net: &Network<T, K>, phi: &mut SVector<T, K>) {
    hidden_body::<T, K, false, false, false>(x, &net.centers, &net.inv_two_sigma2, phi, &Active::all(K), None);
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

#[cfg(test)]
dispatched! {
    /// [`pass`] with dormancy's bookkeeping ([`pass_dormant_body`]). The tests call the
    /// copies by instruction set (`pass_dormant_on`) only.
    #[allow(dead_code)]
    fn pass_dormant / pass_dormant_on(x: &[T; INPUTS], net: &mut Network<T, K>, phi: &mut SVector<T, K>, pass: &Pass<T>, prior: &SMatrix<T, K, 3>, act: &Active<T>, book: &mut Book<'_, T, K>) -> (Vector3<T>, T) = pass_dormant_body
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

    /// The pass with dormancy's bookkeeping, on every instruction set this CPU has, against
    /// the plain pass and rule 1 written plainly: the same `phi`, `f_hat`, `||W||^2` and
    /// weights bit for bit; stamps and `used` of the near rows, `fresh` and the largest
    /// `phi` of the awake rows. Awake prefixes of every length, thresholds from 0 (no far
    /// mask) to above most activations, inputs near and far from the centers.
    fn bookkeeping_matches_plain_rules<T: Real, const K: usize>(seed: u64) {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
        let kernels: [Option<Kernel>; 4] =
            [Kernel::get(Isa::Baseline), Kernel::get(Isa::Avx2), Kernel::get(Isa::Avx512), Some(Kernel::best())];
        let base = Kernel::get(Isa::Baseline).unwrap();
        for round in 0..60 {
            let mut net0 = random_network::<T, K>(&mut rng);
            if round % 6 == 4 {
                // Every row near (every block full) on the near inputs: the widths large.
                net0.set_widths(&SVector::repeat(T::of(50.0))).unwrap();
            }
            let spread = [0.5, 1.5, 3.0, 60.0][round % 4];
            let x: [T; INPUTS] = core::array::from_fn(|_| T::of(uniform(&mut rng, -spread, spread)));
            let stamp0 = SVector::<T, K>::from_fn(|_, _| T::of(uniform(&mut rng, 0.0, 2.0)));
            let used0: [bool; K] = core::array::from_fn(|_| uniform(&mut rng, 0.0, 1.0) < 0.5);
            let n = if round % 2 == 0 { K } else { (rng.next_u64() as usize) % (K + 1) };
            let thr = T::of([0.0, 0.05, 0.35, 0.9][(round / 2) % 4]);
            let now = T::of(2.0 + uniform(&mut rng, 0.0, 1.0));
            let track = round % 3 != 0;
            let a = Vector3::from_fn(|_, _| T::of(uniform(&mut rng, 0.9, 1.0)));
            let b = Vector3::from_fn(|_, _| T::of(uniform(&mut rng, -0.1, 0.1)));
            let c = Vector3::repeat(T::one()) - a;
            let prior = random_network::<T, K>(&mut rng).weights;
            // The far mask is on without pinned rows (the threshold), off with them (0).
            let at = if round % 5 == 4 { T::zero() } else { thr };
            let act = Active { active: n, threshold: at };
            for pass in [Pass::Update { a, b }, Pass::Output, Pass::UpdateToward { a, b, c }] {
                let (mut net_w, mut phi_w) = (net0.clone(), SVector::<T, K>::zeros());
                let (f_w, n2_w) = pass_on(base, &x, &mut net_w, &mut phi_w, &pass, &prior, &act);
                // Rule 1, one row at a time.
                let (mut stamp_w, mut used_w, mut fresh_w, mut max_w) = (stamp0, used0, 0, T::zero());
                for i in 0..n {
                    let p = phi_w[i];
                    max_w = if p > max_w { p } else { max_w };
                    if p > T::zero() && p >= thr {
                        stamp_w[i] = now;
                        if track && !used_w[i] {
                            fresh_w += 1;
                            used_w[i] = true;
                        }
                    }
                }
                for kernel in kernels.iter().flatten() {
                    let (mut stamp, mut used) = (stamp0, used0);
                    let (mut net, mut phi) = (net0.clone(), SVector::<T, K>::zeros());
                    let mut book = Book::new(&mut stamp, &mut used, thr, now, track);
                    let (f, n2) = pass_dormant_on(*kernel, &x, &mut net, &mut phi, &pass, &prior, &act, &mut book);
                    let marks = book.marks();
                    let isa = kernel.isa();
                    let what = || std::format!("{isa:?}, K = {K}, n = {n}, threshold {at:?}");
                    assert!(bits(phi.as_slice()).eq(bits(phi_w.as_slice())), "phi, {}", what());
                    assert!(bits(f.as_slice()).eq(bits(f_w.as_slice())), "f_hat, {}", what());
                    assert_eq!(n2.to_f64().to_bits(), n2_w.to_f64().to_bits(), "||W||^2, {}", what());
                    assert!(bits(net.weights.as_slice()).eq(bits(net_w.weights.as_slice())), "weights, {}", what());
                    assert_eq!(marks, Marks { max: max_w, fresh: fresh_w }, "{}", what());
                    assert!(bits(stamp.as_slice()).eq(bits(stamp_w.as_slice())), "stamps, {}", what());
                    assert_eq!(used, used_w, "used, {}", what());
                }
            }
        }
    }

    #[test]
    fn dormancy_bookkeeping_matches_the_plain_rules_on_every_isa() {
        bookkeeping_matches_plain_rules::<f64, 1>(41);
        bookkeeping_matches_plain_rules::<f64, 7>(42);
        bookkeeping_matches_plain_rules::<f64, 25>(43);
        bookkeeping_matches_plain_rules::<f64, 100>(44);
        bookkeeping_matches_plain_rules::<f64, 401>(45);
        bookkeeping_matches_plain_rules::<f32, 9>(46);
        bookkeeping_matches_plain_rules::<f32, 100>(47);
        bookkeeping_matches_plain_rules::<f32, 400>(48);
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
