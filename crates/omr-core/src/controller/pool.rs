//! The dormancy pool (control-law.md, "Dormant neurons"; the rules are documented on
//! [`Dormancy`]): the [`Pool`] type holds the bookkeeping of which row holds which neuron
//! and which neurons are awake; `dormancy.rs` applies rules 1-4 to the controller after
//! each accepted step, moving rows of the networks with the pool's.
//!
//! The pool's part of the saved state (format version 3) is one section,
//! [`Pool::save`] / [`Pool::parse`]; see [the format](crate::persist).

use nalgebra::SVector;

use super::codec::{PersistError, Reader, Writer};
use crate::Real;
use crate::config::Dormancy;
use crate::network;

/// The bookkeeping of a pool of `K` neuron slots (rows).
///
/// Invariants, kept by every method and checked by a load: `ids` is a permutation of
/// `0..K` and `rows` its inverse while some neuron sleeps; `pinned <= awake <= K`;
/// `wake_cursor < K` (0 when `K = 0`).
#[derive(Clone, Debug)]
pub(crate) struct Pool<T: Real, const K: usize> {
    /// The awake neurons are the rows `0..awake` (all `K` without dormancy).
    pub(crate) awake: usize,
    /// The rows `0..pinned` hold the prior's neurons (non-zero weights in the prior),
    /// which are never masked, put to sleep or re-placed (see [`Dormancy`]).
    pub(crate) pinned: usize,
    /// Per row: the operation time at which it last reached the activation threshold
    /// (awake), or went to sleep (asleep).
    pub(crate) stamp: SVector<T, K>,
    /// Per row: has its activation ever reached the threshold (or was it placed)?
    pub(crate) used: [bool; K],
    /// At least the number of rows not `used` (exact unless something outside the
    /// dormancy code marked rows used): novelty skips its search for one when it is 0.
    /// A `u32`, like the wake cursor (so that `oldest` fits in the controller's size, which
    /// the C ABI states): `K` fits in one (the state format stores ids as `u32`).
    pub(crate) never_used: u32,
    /// Per row: a permanent id (rows move when neurons sleep and wake).
    pub(crate) ids: [u32; K],
    /// Per id: its row, the inverse of `ids`, kept in step by every swap. Only used while
    /// some neuron sleeps; rebuilt from `ids` when one falls asleep with all awake, and by
    /// a load (which replaces `ids` wholesale).
    pub(crate) rows: [u32; K],
    /// The id the round-robin wake test (rule 3) looks at next.
    pub(crate) wake_cursor: u32,
    /// At most the stamp of every awake row (not saved: a load sets it to `-inf`, and the
    /// next step's rule 2 raises it). While `now - oldest < sleep_after` no awake row can
    /// be due to sleep, and rule 2 looks at none. Held as `f64` whatever `T` (each value
    /// is a `T`'s, so it converts back exactly): with the two `u32` fields, the controller
    /// keeps the size the C ABI states for every instantiation it has.
    oldest: f64,
    /// Sum of squares of the sleeping neurons' weights, which the passes do not see.
    pub(crate) asleep_n2: T,
    /// `-ln(activation_threshold)`: a sleeping neuron with `d^2 / (2 sigma^2)` at most
    /// this is near enough to wake (infinite without dormancy).
    pub(crate) cutoff: T,
}

impl<T: Real, const K: usize> Pool<T, K> {
    /// Every neuron awake in its own row, nothing stamped or used.
    pub(crate) fn new(dormancy: Option<&Dormancy<T>>) -> Self {
        Self {
            awake: K,
            pinned: 0,
            stamp: SVector::zeros(),
            used: [false; K],
            never_used: K as u32,
            ids: core::array::from_fn(|i| i as u32),
            rows: core::array::from_fn(|i| i as u32),
            wake_cursor: 0,
            oldest: 0.0,
            asleep_n2: T::zero(),
            cutoff: cutoff(dormancy),
        }
    }

    /// [`Pool::new`] in place: every field as it sets it.
    pub(crate) fn init_in_place(&mut self, dormancy: Option<&Dormancy<T>>) {
        self.awake = K;
        self.pinned = 0;
        self.stamp.fill(T::zero());
        self.used.fill(false);
        self.never_used = K as u32;
        for (i, (id, row)) in self.ids.iter_mut().zip(self.rows.iter_mut()).enumerate() {
            *id = i as u32;
            *row = i as u32;
        }
        self.wake_cursor = 0;
        self.oldest = 0.0;
        self.asleep_n2 = T::zero();
        self.cutoff = cutoff(dormancy);
    }

    /// The as-constructed bookkeeping for rows holding the neurons `order` (row `r` holds
    /// neuron `order[r]`, a permutation of `0..K`), the first `pinned` of them pinned:
    /// every neuron awake, no stamps, only the pinned ones used, the wake cursor at 0.
    pub(crate) fn restart(&mut self, order: &[u32; K], pinned: usize) {
        self.ids = *order;
        for (r, &id) in order.iter().enumerate() {
            if let Some(slot) = self.rows.get_mut(id as usize) {
                *slot = r as u32;
            }
        }
        self.pinned = pinned;
        self.awake = K;
        self.stamp = SVector::zeros();
        // Pinned neurons count as used: novelty never takes them for a new placement.
        self.used = core::array::from_fn(|r| r < pinned);
        self.never_used = (K - pinned.min(K)) as u32;
        self.wake_cursor = 0;
        self.oldest = 0.0;
        self.asleep_n2 = T::zero();
    }

    /// Keeps [`Pool::oldest`] a bound after an awake row was stamped `t`.
    #[inline(always)]
    pub(crate) fn lower_oldest(&mut self, t: T) {
        if t < self.oldest() {
            self.oldest = t.to_f64();
        }
    }

    /// [`Pool::oldest`], a `T`.
    #[inline(always)]
    pub(crate) fn oldest(&self) -> T {
        T::of(self.oldest)
    }

    /// Sets [`Pool::oldest`] (to a `T`'s value: exact).
    #[inline(always)]
    pub(crate) fn set_oldest(&mut self, t: T) {
        self.oldest = t.to_f64();
    }

    /// Exchanges the bookkeeping of rows `i` and `j` (stamps, used flags, ids, and the
    /// rows of their ids). Rows outside `0..K` (which no caller passes) change nothing.
    pub(crate) fn swap(&mut self, i: usize, j: usize) {
        if i == j || i >= K || j >= K {
            return;
        }
        network::swap_rows(&mut self.stamp, i, j);
        self.used.swap(i, j);
        self.ids.swap(i, j);
        for r in [i, j] {
            if let Some(slot) = self.rows.get_mut(self.ids[r] as usize) {
                *slot = r as u32;
            }
        }
    }

    /// Rebuilds `rows` from `ids`, and the count of never-used rows from `used`.
    pub(crate) fn rebuild_maps(&mut self) {
        for (r, &id) in self.ids.iter().enumerate() {
            if let Some(slot) = self.rows.get_mut(id as usize) {
                *slot = r as u32;
            }
        }
        self.never_used = self.used.iter().filter(|&&u| !u).count() as u32;
    }

    /// The first sleeping neuron among the `budget` ids from `from` on (cyclically), and
    /// how many awake ones were passed over before it (`rows[id] >= awake` is asleep).
    /// The first few ids one by one (usually most neurons sleep), then sixteen at a time
    /// without branches, so that passing over many awake ones costs little too.
    pub(super) fn next_asleep(&self, from: usize, budget: usize) -> Option<(usize, usize)> {
        const FIRST: usize = 4;
        const CHUNK: usize = 16;
        let awake = self.awake as u32;
        let (mut id, mut skipped) = (from, 0);
        while skipped < budget.min(FIRST) {
            if self.rows.get(id).is_some_and(|&r| r >= awake) {
                return Some((id, skipped));
            }
            id = if id + 1 == K { 0 } else { id + 1 };
            skipped += 1;
        }
        while skipped < budget {
            let end = (id + (budget - skipped)).min(K);
            let start = id;
            while id < end {
                let n = (end - id).min(CHUNK);
                let rows = self.rows.get(id..id + n).unwrap_or(&[]);
                let mask = rows.iter().enumerate().fold(0u32, |m, (l, &r)| m | (((r >= awake) as u32) << l));
                if mask != 0 {
                    let l = mask.trailing_zeros() as usize;
                    return Some((id + l, skipped + (id - start) + l));
                }
                id += n;
            }
            skipped += end - start;
            id = 0;
        }
        None
    }

    /// Writes the pool's section of the saved state (format version 3): `awake`, the wake
    /// cursor, the ids, the stamps, the used flags.
    pub(crate) fn save(&self, w: &mut Writer<'_>) {
        // Both at most K, which fits (a K beyond u32 is refused by the header anyway).
        w.u32(self.awake as u32);
        w.u32(self.wake_cursor);
        for &id in &self.ids {
            w.u32(id);
        }
        w.scalars(self.stamp.as_slice());
        for &u in &self.used {
            w.bytes(&[u8::from(u)]);
        }
    }

    /// Reads and validates the pool's section (format version 3).
    pub(crate) fn parse<'a>(r: &mut Reader<'a>) -> Result<PoolBytes<'a>, PersistError> {
        let awake = r.take(4);
        let cursor = r.take(4);
        let ids = r.take(4 * K);
        let stamps = r.take(K * T::BYTES);
        let used = r.take(K);
        PoolBytes::check::<T, K>(PoolBytes { awake, cursor, ids, stamps, used })
    }

    /// Writes a validated section into the pool. Derived fields (`rows`, `never_used`,
    /// `pinned`, `asleep_n2`) are the caller's to rebuild (`Controller::after_load`);
    /// `oldest` becomes `-inf` (rule 2 looks at every awake row once).
    pub(crate) fn commit(&mut self, p: &PoolBytes<'_>) {
        for (id, c) in self.ids.iter_mut().zip(p.ids.chunks_exact(4)) {
            *id = u32::from_le_bytes([c[0], c[1], c[2], c[3]]);
        }
        self.awake = u32_of(p.awake) as usize;
        self.wake_cursor = u32_of(p.cursor);
        for (s, c) in self.stamp.iter_mut().zip(p.stamps.chunks_exact(T::BYTES)) {
            if let Some(x) = T::read_le(c) {
                *s = x;
            }
        }
        for (u, &b) in self.used.iter_mut().zip(p.used) {
            *u = b == 1;
        }
        self.oldest = f64::NEG_INFINITY;
    }
}

/// `-ln(activation_threshold)`, or infinite without dormancy or with a zero threshold.
fn cutoff<T: Real>(dormancy: Option<&Dormancy<T>>) -> T {
    match dormancy {
        Some(d) if d.activation_threshold > T::zero() => -d.activation_threshold.ln_libm(),
        _ => T::of(f64::INFINITY),
    }
}

/// Bytes of the pool's section for `k` neurons and `b`-byte scalars: `(4 + b + 1) k + 8`.
pub(crate) const fn section_bytes(k: usize, b: usize) -> usize {
    4 + 4 + 4 * k + b * k + k
}

fn u32_of(b: &[u8]) -> u32 {
    b.first_chunk::<4>().map_or(0, |c| u32::from_le_bytes(*c))
}

/// The pool's stored fields, still as bytes. Version 2 stored them in three places
/// (stamps after the leak target, the rest after the saturated wrench); version 3 in one
/// section. Both validate the same way ([`PoolBytes::check`]).
#[derive(Clone, Copy, Debug)]
pub(crate) struct PoolBytes<'a> {
    pub(crate) awake: &'a [u8],
    pub(crate) cursor: &'a [u8],
    pub(crate) ids: &'a [u8],
    pub(crate) stamps: &'a [u8],
    pub(crate) used: &'a [u8],
}

impl PoolBytes<'_> {
    /// `awake <= K`, the wake cursor below `K`, ids a permutation of `0..K`, stamps finite
    /// and not negative, used flags 0 or 1: in that order (the order of the section in
    /// version 3), the first failure reported.
    pub(crate) fn check<T: Real, const K: usize>(self) -> Result<Self, PersistError> {
        let awake = u32_of(self.awake);
        if awake as usize > K {
            return Err(PersistError::OutOfRange { what: "awake", found: awake.into(), max: K as u64 });
        }
        let cursor = u32_of(self.cursor);
        if cursor as usize >= K.max(1) {
            let max = K.saturating_sub(1) as u64;
            return Err(PersistError::OutOfRange { what: "wake_cursor", found: cursor.into(), max });
        }
        let mut seen = [false; K];
        for (index, c) in self.ids.chunks_exact(4).enumerate() {
            let id = u32::from_le_bytes([c[0], c[1], c[2], c[3]]) as usize;
            match seen.get_mut(id) {
                Some(s) if !*s => *s = true,
                _ => return Err(PersistError::NotAPermutation { index }),
            }
        }
        let what = "stamps";
        let mut stamps = self.stamps.chunks_exact(T::BYTES).filter_map(T::read_le);
        if !stamps.clone().all(|x| x.is_finite()) {
            return Err(PersistError::NotFinite { what });
        }
        if stamps.any(|x| x < T::zero()) {
            return Err(PersistError::Negative { what });
        }
        if let Some(index) = self.used.iter().position(|&f| f > 1) {
            return Err(PersistError::BadFlag { what: "used", index, found: self.used[index] });
        }
        Ok(self)
    }

    /// The stored awake count (validated: at most `K`).
    pub(crate) fn awake(&self) -> usize {
        u32_of(self.awake) as usize
    }
}
