//! Persistence of the adapted state to and from a caller-supplied byte buffer.
//!
//! [`Controller::save`] writes exactly [`Controller::STATE_BYTES`] bytes;
//! [`Controller::load`] reads them back into a controller of the same scalar type and
//! neuron count. Neither allocates, neither panics, and a refused load leaves the
//! controller bit-identical: every byte is checked before the first one is written.
//!
//! # What is saved
//!
//! Everything the next steps depend on, so that a controller that loads a state and then
//! steps produces bit-identical outputs to the one that saved it (and saves the same
//! bytes again), given the same config and inputs, with or without dormancy, with
//! [`Controller::step`] or [`Controller::step_with_wheels`]:
//!
//! - the online network B and the prior A (centers, widths, weights of each) and the leak
//!   target of `leak_to_prior` (the prior's weights with the rows that novelty re-placed
//!   zeroed);
//! - the operation clock (`elapsed`, the PD fade clock, with the compensation term of its
//!   Kahan sum) and the divergence monitor's timer;
//! - `||W||_F^2` as the controller holds it (the step accumulates it in the order of its
//!   passes, awake rows first, which can differ from a fresh sum in the last bits);
//! - the anti-windup memory of [`Controller::step_with_wheels`] (whether the last
//!   allocation saturated, and the wrench that did);
//! - the dormancy bookkeeping ([`Dormancy`](crate::Dormancy)): the number awake (the
//!   awake neurons are rows `0..awake`), each row's permanent id, its stamp (when it was
//!   last near, or fell asleep), whether it was ever used, and the id the round-robin wake
//!   test looks at next.
//!
//! Not saved, because the loading side recomputes or owns them, or they only concern the
//! last step and the next step recomputes them before reading them:
//!
//! - the [`Config`](crate::Config): the loading controller keeps its own, and the loaded
//!   weights must be within *its* `w_max`;
//! - `1 / (2 sigma^2)` per neuron, recomputed from the widths with the same function
//!   the width setters use (so it is bit-identical to the saving side's);
//! - the sleeping rows' sum of squares (recomputed from the weights and `awake`), the
//!   id-to-row map (the inverse of the ids) and the count of never-used neurons (from
//!   the used flags);
//! - the last step's activations `phi` ([`Controller::phi`]), which read zero after a
//!   load, as after [`Controller::reset`].
//!
//! # Format, version 3
//!
//! All integers and scalars little-endian. `B` is the scalar size (4 for `f32`, 8 for
//! `f64`), `K` the neuron count. Matrices are stored column-major (as nalgebra holds
//! them): the `K` entries of column 0 (input 0 of every center, or output `Fx` of every
//! weight row), then column 1, and so on. Per-neuron sections are in row order (rows move
//! when neurons sleep and wake; the ids say which neuron each row holds).
//!
//! | offset | size | field | value |
//! |---|---|---|---|
//! | 0 | 4 | magic | `b"OMRS"` |
//! | 4 | 2 | format version | `u16`, 3 |
//! | 6 | 1 | scalar tag | `u8`, 4 (`f32`) or 8 (`f64`): `B` |
//! | 7 | 1 | reserved | `u8`, 0 |
//! | 8 | 4 | neurons | `u32`, `K` |
//! | 12 | 2 | inputs | `u16`, 12 |
//! | 14 | 2 | outputs | `u16`, 3 |
//! | 16 | `12 K B` | B: centers | `K x 12`, column-major |
//! | | `K B` | B: widths | `sigma_i` |
//! | | `3 K B` | B: weights | `K x 3`, column-major |
//! | | `12 K B` | A: centers | as above |
//! | | `K B` | A: widths | |
//! | | `3 K B` | A: weights | |
//! | | `B` | elapsed | seconds of operation |
//! | | `B` | elapsed compensation | what the Kahan sum of `elapsed` last rounded off |
//! | | `B` | diverging | seconds `\|\|s\|\|` has been above the divergence bound |
//! | | `3 K B` | leak target | `K x 3`, column-major |
//! | | `B` | `\|\|W\|\|_F^2` | as held by the controller |
//! | | `3 B` | saturated wrench | `[Fx, Fy, Mz]` of the last saturated allocation, zeros if none |
//! | | `1` | saturated | `u8`, 0 or 1 |
//! | | `4` | pool: awake | `u32`, at most `K` |
//! | | `4` | pool: wake cursor | `u32`, below `K` (0 when `K = 0`) |
//! | | `4 K` | pool: ids | `u32` per row, a permutation of `0..K` |
//! | | `K B` | pool: stamps | seconds of operation, per row |
//! | | `K` | pool: used | `u8` per row, 0 or 1 |
//! | `STATE_BYTES - 4` | 4 | CRC-32 | `u32`, IEEE (zlib, `CRC_32_ISO_HDLC`) of every byte before it |
//!
//! The last five rows are the dormancy pool's section, written and read by the pool's
//! own code (`controller/pool.rs`). So `STATE_BYTES = 16 + (36 K + 7) B + 5 K + 9 + 4`:
//! 3 782 bytes for `f32` and 7 410 for `f64` at `K = 25`.
//!
//! **Version 2** (the same fields and size, the pool's in three places: the stamps after
//! the leak target, then `||W||_F^2`, the saturated wrench, the ids, awake, the wake
//! cursor, the used flags and the saturated flag) **still loads**, into exactly the state
//! that saved it: a controller that loads a version-2 state steps on bit for bit as the
//! one that saved it, and saves it back as version 3.
//!
//! **Version 1** (the version-2 layout up to `diverging`, without the dormancy
//! bookkeeping, the leak target, `||W||^2` and the anti-windup memory) **is refused** with
//! [`PersistError::UnsupportedVersion`]: it cannot resume bit-identically (after such a
//! load every neuron was awake and counted as used, so a dormant controller behaved
//! differently from the one that saved it), and no reading rule could make up what it
//! does not hold. A v1 state's networks and clocks are at the offsets above; a caller
//! that wants them must read them itself and use the setters.
//!
//! # What a load refuses
//!
//! In this order, with the first failure reported ([`PersistError`]): a wrong magic, a
//! version other than 2 or 3, another scalar type, a non-zero reserved byte, another `K`,
//! input or output count; a buffer shorter than `STATE_BYTES` (truncated) or **longer**
//! (trailing bytes: the format carries no length of its own, so a buffer that is not
//! exactly what [`Controller::save`] wrote is refused rather than guessed at; pass
//! `&buf[..n]` with the `n` that `save` returned); a CRC mismatch; then the contents,
//! section by section in the order of the table:
//!
//! - a non-finite center, width or weight, a width whose `1 / (2 sigma^2)` is not a
//!   finite positive number, weights of either network with `||W||_F` above the loading
//!   controller's `w_max` (the prior is what a reset copies into B, so it must meet the
//!   bound too);
//! - a non-finite or negative `elapsed` or `diverging`, a non-finite compensation term;
//! - a non-finite leak target or one with `||.||_F` above `w_max` (the leak pulls the
//!   weights toward it);
//! - a stored `||W||_F^2` that is not finite, is negative, has its square root above
//!   `w_max`, or differs from the sum of squares of the stored weights by more than
//!   summation order explains (`2 (3 K + 2) eps` relative, plus `3 K` times the smallest
//!   normal number);
//! - a non-finite saturated wrench; the saturated flag other than 0 or 1, a non-zero
//!   saturated wrench with the flag at 0 (one state, one encoding: an accepted buffer
//!   saves back to the same bytes);
//! - the pool: `awake` above `K`, a wake cursor not below `K`; ids that are not a
//!   permutation of `0..K` (the first row holding an id that is out of range or repeated
//!   is named); a non-finite or negative stamp; a used flag other than 0 or 1;
//! - sleeping neurons (`awake < K`) when the loading controller has no dormancy: it would
//!   step over every row while counting the sleeping ones' weights twice.
//!
//! A version-2 state is checked for the same things, section by section in its own order
//! except the pool's fields, which are checked together after its saturated flag.
//!
//! # Adding a section
//!
//! (For maintainers.) A later version appends sections: one line in `save` (a `Writer`
//! call), one parse line and one commit line in `load` (a `Reader` call, then the write
//! into `self`), and its size in `payload_bytes`; bump [`VERSION`], and keep reading the
//! previous version (a test loads states the previous code saved, kept as fixtures in
//! `tests/it/fixtures/`). A unit test checks that save and load each consume exactly
//! `STATE_BYTES`.
//!
//! # Resources
//!
//! `load` keeps one `K x 3` weight matrix on the stack, to compute `||W||_F` exactly as
//! the step does before accepting (9.6 KB for `f64` at `K = 400`), and `K` flags to check
//! that the ids are a permutation; nothing else of size `K` is copied. The CRC uses a 1 KB
//! table in static memory.

use nalgebra::{SMatrix, Vector3};

use super::Controller;
use super::codec::*;
pub use super::codec::{MAGIC, PREVIOUS_VERSION, PersistError, VERSION};
use super::pool::{self, Pool, PoolBytes};
use crate::Real;
use crate::network::{self, INPUTS};

/// Bytes before the payload.
const HEADER: usize = 16;
/// Bytes of the trailing CRC-32.
const CRC_BYTES: usize = 4;
/// Payload bytes (between the header and the CRC), the same in versions 2 and 3. One
/// term per section, in the order of version 3.
const fn payload_bytes(k: usize, b: usize) -> usize {
    let network = k * (INPUTS + 1 + OUTPUTS) * b;
    network // B
        + network // A
        + b // elapsed
        + b // elapsed_c
        + b // diverging
        + k * OUTPUTS * b // leak target
        + b // w_norm2
        + OUTPUTS * b // saturated wrench
        + 1 // saturated flag
        + pool::section_bytes(k, b) // the pool: awake, wake cursor, ids, stamps, used
}

impl<T: Real, const K: usize> Controller<T, K> {
    /// Bytes of a saved state: `16 + (36 K + 7) B + 5 K + 9 + 4` for `B`-byte scalars (the
    /// [format](crate::persist)). Usable as an array length for a concrete controller
    /// type: `[0u8; PaperController::<f32>::STATE_BYTES]`.
    pub const STATE_BYTES: usize = HEADER + payload_bytes(K, T::BYTES) + CRC_BYTES;

    /// Writes the adapted state (both networks, the operation clock, the divergence
    /// timer, the dormancy bookkeeping, the anti-windup memory: everything the next steps
    /// depend on, see [the format](crate::persist)) to `buf[..STATE_BYTES]` and returns
    /// [`STATE_BYTES`](Self::STATE_BYTES);
    /// the rest of `buf` is left as it was. Refused, writing nothing, when `buf` is too
    /// short. Never allocates.
    ///
    /// ```
    /// use omr_core::{Config, Input, PaperController};
    ///
    /// let mut a = PaperController::<f32>::new(Config::paper()).unwrap();
    /// let mut input = Input::zeros();
    /// input.q_d[0] = 0.1;
    /// a.step(&input, 0.001);
    ///
    /// // A static or stack buffer: no allocation anywhere.
    /// let mut buf = [0u8; PaperController::<f32>::STATE_BYTES];
    /// let n = a.save(&mut buf).unwrap();
    ///
    /// let mut b = PaperController::<f32>::new(Config::paper()).unwrap();
    /// b.load(&buf[..n]).unwrap();
    /// assert_eq!(a.step(&input, 0.001), b.step(&input, 0.001));
    ///
    /// // A corrupt buffer is refused and the controller keeps its state.
    /// buf[100] ^= 1;
    /// assert!(b.load(&buf[..n]).is_err());
    /// ```
    pub fn save(&self, buf: &mut [u8]) -> Result<usize, PersistError> {
        let Some(buf) = buf.get_mut(..Self::STATE_BYTES) else {
            return Err(PersistError::BufferTooSmall { needed: Self::STATE_BYTES });
        };
        let mut w = Writer::new(buf);
        w.bytes(&MAGIC);
        w.bytes(&VERSION.to_le_bytes());
        w.bytes(&[T::BYTES as u8, 0]);
        // A `K` beyond u32 is written as u32::MAX, which no controller loads.
        w.bytes(&u32::try_from(K).unwrap_or(u32::MAX).to_le_bytes());
        w.bytes(&(INPUTS as u16).to_le_bytes());
        w.bytes(&(OUTPUTS as u16).to_le_bytes());
        // The payload, in the order of the format table.
        w.network(&self.net);
        w.network(&self.prior);
        w.scalar(self.elapsed);
        w.scalar(self.elapsed_c);
        w.scalar(self.diverging);
        w.scalars(self.leak.as_slice());
        w.scalar(self.w_norm2);
        // No saturation is stored as +0 wrenches: one encoding per state.
        w.scalars(self.saturated.unwrap_or_else(Vector3::zeros).as_slice());
        w.bytes(&[u8::from(self.saturated.is_some())]);
        self.pool.save(&mut w);
        Ok(w.finish())
    }

    /// Replaces the adapted state with one written by [`save`](Self::save), from a
    /// controller of the same scalar type and `K`.
    ///
    /// `buf` must be exactly the bytes `save` wrote. Refused, with the controller
    /// unchanged bit for bit, when the buffer is not a valid state for this controller:
    /// bad magic, version, scalar type, dimensions, length (shorter or longer), CRC, or
    /// contents (non-finite values, bad widths, weights above this controller's
    /// `w_max`, dormancy bookkeeping that is not a valid pool, sleeping neurons without
    /// dormancy); the [format](crate::persist) lists the checks in order. On success
    /// `1 / (2 sigma^2)` is recomputed, `phi` reads zero, and the next step continues
    /// exactly where the saved controller would have, bit for bit. The config is not part
    /// of the state: this controller's own applies. Never allocates.
    pub fn load(&mut self, buf: &[u8]) -> Result<(), PersistError> {
        let n = Self::STATE_BYTES;
        if !buf.iter().zip(MAGIC.iter()).all(|(a, b)| a == b) {
            return Err(PersistError::BadMagic);
        }
        if buf.len() < HEADER {
            return Err(PersistError::Truncated { found: buf.len(), expected: n });
        }
        let version = u16_at(buf, 4);
        if version != VERSION && version != PREVIOUS_VERSION {
            return Err(PersistError::UnsupportedVersion { found: version });
        }
        let tag = buf.get(6).copied().unwrap_or(0);
        if usize::from(tag) != T::BYTES {
            return Err(PersistError::ScalarMismatch { found: tag, expected: T::BYTES as u8 });
        }
        let reserved = buf.get(7).copied().unwrap_or(0);
        if reserved != 0 {
            return Err(PersistError::BadReserved { found: reserved });
        }
        for (what, found, expected) in [
            ("neurons", u64::from(u32_at(buf, 8)), K as u64),
            ("inputs", u64::from(u16_at(buf, 12)), INPUTS as u64),
            ("outputs", u64::from(u16_at(buf, 14)), OUTPUTS as u64),
        ] {
            if found != expected {
                return Err(PersistError::SizeMismatch { what, found, expected });
            }
        }
        if buf.len() < n {
            return Err(PersistError::Truncated { found: buf.len(), expected: n });
        }
        if buf.len() > n {
            return Err(PersistError::TrailingBytes { found: buf.len(), expected: n });
        }
        let (body, crc) = buf.split_at(n - CRC_BYTES);
        let stored = u32_at(crc, 0);
        let computed = CRC32.checksum(body);
        if stored != computed {
            return Err(PersistError::BadCrc { stored, computed });
        }

        // Validate every section before writing any.
        let w_max = self.config.w_max;
        let mut scratch = SMatrix::<T, K, 3>::zeros();
        let mut r = Reader { rest: body.get(HEADER..).unwrap_or(&[]) };
        let net = r.network(&NET, w_max, &mut scratch)?;
        let prior = r.network(&PRIOR, w_max, &mut scratch)?;
        let elapsed = r.time::<T>("elapsed")?;
        let elapsed_c = r.scalar::<T>("elapsed_c")?;
        let diverging = r.time::<T>("diverging")?;
        let leak = r.weights("leak", w_max, &mut scratch)?;
        // Version 2 has the stamps here; version 3 in the pool's section.
        let v2_stamps = if version == PREVIOUS_VERSION { r.take(K * T::BYTES) } else { &[] };
        let w_norm2 = r.time::<T>("w_norm2")?;
        if T::sqrt_fast(w_norm2) > w_max {
            return Err(PersistError::AboveWeightBound { what: "w_norm2" });
        }
        // The step sums the squares in another order (awake rows, then sleeping ones):
        // the two sums of the same 3 K positive terms differ by at most about 3 K eps
        // relative, plus what underflowing squares lose.
        net.weights.write_to(scratch.as_mut_slice());
        let sum = network::frobenius2(&scratch);
        let terms = T::of((3 * K) as f64);
        let tol = sum * (terms + T::of(2.0)) * T::of(2.0) * T::EPS + terms * T::MIN_POSITIVE;
        if (w_norm2 - sum).abs() > tol {
            return Err(PersistError::Inconsistent { what: "w_norm2" });
        }
        let sat_tau = r.scalars::<T>(OUTPUTS).check_finite("saturated.tau")?;
        let (saturated, slots) = if version == PREVIOUS_VERSION {
            let (ids, awake, cursor, used) = (r.take(4 * K), r.take(4), r.take(4), r.take(K));
            let saturated = r.flags(1, "saturated")?;
            (saturated, PoolBytes { awake, cursor, ids, stamps: v2_stamps, used }.check::<T, K>()?)
        } else {
            let saturated = r.flags(1, "saturated")?;
            (saturated, Pool::<T, K>::parse(&mut r)?)
        };
        let saturated = saturated.first().copied().unwrap_or(0) == 1;
        if !saturated && sat_tau.iter().any(|x| x.to_f64().to_bits() != 0) {
            return Err(PersistError::Inconsistent { what: "saturated.tau" });
        }
        let awake = slots.awake();
        if awake < K && self.config.dormancy.is_none() {
            return Err(PersistError::SleepingWithoutDormancy { awake: awake as u64, neurons: K as u64 });
        }

        // Nothing can fail from here on.
        net.write_to(&mut self.net);
        prior.write_to(&mut self.prior);
        self.elapsed = elapsed;
        self.elapsed_c = elapsed_c;
        self.diverging = diverging;
        leak.write_to(self.leak.as_mut_slice());
        self.w_norm2 = w_norm2;
        let mut tau = Vector3::zeros();
        sat_tau.write_to(tau.as_mut_slice());
        self.saturated = saturated.then_some(tau);
        self.pool.commit(&slots);
        self.after_load();
        Ok(())
    }
}

impl<T: Real, const K: usize> Controller<T, K> {
    /// Everything derived from the loaded sections: the id-to-row map and the count of
    /// never-used slots (from the ids and the used flags), the sleeping rows' sum of
    /// squares; `phi` reads zero (the next step recomputes every awake row's before
    /// anything reads it; sleeping rows' are zero anyway).
    fn after_load(&mut self) {
        // Pinned: the leading awake rows with non-zero prior weights (what `restart`
        // put first; a state saved before pinning existed pins only that prefix).
        let pin = self.config.dormancy.is_some();
        self.pool.pinned = if pin {
            let cols = &self.prior.weights.data.0;
            let has_weights = |r: usize| cols.iter().any(|col| col.get(r).is_some_and(|&w| w != T::zero()));
            (0..self.pool.awake).take_while(|&r| has_weights(r)).count()
        } else {
            0
        };
        self.pool.rebuild_maps();
        self.pool.asleep_n2 = self.sleeping_norm2();
        self.phi.fill(T::zero());
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Config, Controller};

    /// Save writes, and load reads, exactly `STATE_BYTES`: the layout, `payload_bytes`
    /// and both sides agree.
    fn layout_agrees<T: Real, const K: usize>() {
        let c = Controller::<T, K>::new(Config::paper()).unwrap();
        let mut buf = [0u8; 8192];
        let n = c.save(&mut buf).unwrap();
        assert_eq!(n, Controller::<T, K>::STATE_BYTES);
        assert_eq!(n, 16 + (36 * K + 7) * T::BYTES + 5 * K + 9 + 4);
        let body = &buf[HEADER..n - CRC_BYTES];
        let mut r = Reader { rest: body };
        let mut scratch = SMatrix::<T, K, 3>::zeros();
        let w_max = T::of(f64::INFINITY);
        r.network(&NET, w_max, &mut scratch).ok().unwrap();
        r.network(&PRIOR, w_max, &mut scratch).ok().unwrap();
        r.time::<T>("elapsed").unwrap();
        r.scalar::<T>("elapsed_c").unwrap();
        r.time::<T>("diverging").unwrap();
        r.weights::<T, K>("leak", w_max, &mut scratch).ok().unwrap();
        r.time::<T>("w_norm2").unwrap();
        r.scalars::<T>(OUTPUTS).check_finite("saturated.tau").ok().unwrap();
        r.flags(1, "saturated").unwrap();
        let before = r.rest.len();
        let pool = Pool::<T, K>::parse(&mut r).unwrap();
        assert_eq!(pool.awake(), K);
        assert_eq!(before - r.rest.len(), pool::section_bytes(K, T::BYTES), "the pool's section");
        assert!(r.rest.is_empty(), "{} payload bytes left unread", r.rest.len());
    }

    #[test]
    fn save_and_load_consume_exactly_state_bytes() {
        layout_agrees::<f32, 1>();
        layout_agrees::<f32, 25>();
        layout_agrees::<f64, 7>();
        layout_agrees::<f64, 25>();
    }

    #[test]
    fn crc_is_ieee() {
        assert_eq!(CRC32.checksum(b"123456789"), 0xcbf4_3926);
    }
}
