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
//! - the online network B and the prior A (centres, widths, weights of each) and the leak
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
//! them): the `K` entries of column 0 (input 0 of every centre, or output `Fx` of every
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
//! | 16 | `12 K B` | B: centres | `K x 12`, column-major |
//! | | `K B` | B: widths | `sigma_i` |
//! | | `3 K B` | B: weights | `K x 3`, column-major |
//! | | `12 K B` | A: centres | as above |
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
//! - a non-finite centre, width or weight, a width whose `1 / (2 sigma^2)` is not a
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

use core::fmt;
use core::marker::PhantomData;

use nalgebra::{SMatrix, Vector3};

use super::Controller;
use super::pool::{self, Pool, PoolBytes};
use crate::Real;
use crate::network::{self, INPUTS, Network};

/// The first four bytes of every saved state.
pub const MAGIC: [u8; 4] = *b"OMRS";
/// The format version this code writes (it reads this one and [`PREVIOUS_VERSION`]).
pub const VERSION: u16 = 3;
/// The previous format version, which this code still reads.
pub const PREVIOUS_VERSION: u16 = 2;
/// Bytes before the payload.
const HEADER: usize = 16;
/// Bytes of the trailing CRC-32.
const CRC_BYTES: usize = 4;
/// Network outputs `[Fx, Fy, Mz]`.
const OUTPUTS: usize = 3;

/// CRC-32/ISO-HDLC: the IEEE 802.3 polynomial, reflected, as zlib and PNG use it.
/// A `static` so that its 1 KB table exists once and is never copied.
static CRC32: crc::Crc<u32> = crc::Crc::<u32>::new(&crc::CRC_32_ISO_HDLC);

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

/// Why a [`Controller::save`] or [`Controller::load`] was refused. On a refused load the
/// controller keeps its state, bit for bit.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum PersistError {
    /// `save`: the buffer is shorter than [`Controller::STATE_BYTES`].
    BufferTooSmall {
        /// Bytes the state needs.
        needed: usize,
    },
    /// The buffer does not start with `b"OMRS"`: it is not a saved controller state.
    BadMagic,
    /// A format version this code does not read.
    UnsupportedVersion {
        /// The version in the buffer.
        found: u16,
    },
    /// The state was saved from another scalar type (`f32` versus `f64`).
    ScalarMismatch {
        /// Scalar size in bytes in the buffer (a valid state has 4 or 8).
        found: u8,
        /// Scalar size of the loading controller.
        expected: u8,
    },
    /// The reserved header byte is not 0.
    BadReserved {
        /// Its value.
        found: u8,
    },
    /// The state was saved from a network of another shape.
    SizeMismatch {
        /// `"neurons"`, `"inputs"` or `"outputs"`.
        what: &'static str,
        /// The count in the buffer.
        found: u64,
        /// The loading controller's count.
        expected: u64,
    },
    /// The buffer is shorter than the state its header describes.
    Truncated {
        /// Length of the buffer.
        found: usize,
        /// [`Controller::STATE_BYTES`].
        expected: usize,
    },
    /// The buffer is longer than the state its header describes. Refused: pass exactly
    /// the bytes [`Controller::save`] wrote.
    TrailingBytes {
        /// Length of the buffer.
        found: usize,
        /// [`Controller::STATE_BYTES`].
        expected: usize,
    },
    /// The CRC-32 does not match the contents: the buffer is corrupt.
    BadCrc {
        /// The CRC stored in the buffer.
        stored: u32,
        /// The CRC of the contents.
        computed: u32,
    },
    /// A stored value is NaN or infinite.
    NotFinite {
        /// `"net.centres"`, `"net.widths"`, `"net.weights"`, the same with `"prior."`,
        /// `"elapsed"`, `"elapsed_c"` or `"diverging"`.
        what: &'static str,
    },
    /// A stored time (`elapsed`, `diverging`) is negative.
    Negative {
        /// `"elapsed"` or `"diverging"`.
        what: &'static str,
    },
    /// A stored width is zero, negative, or so small or large that `1 / (2 sigma^2)` is
    /// not a finite positive number.
    BadWidth {
        /// `"net.widths"` or `"prior.widths"`.
        what: &'static str,
        /// Index of the first bad width.
        index: usize,
    },
    /// Stored weights have `||W||_F` above the loading controller's `w_max`.
    AboveWeightBound {
        /// `"net.weights"`, `"prior.weights"`, `"leak"` or `"w_norm2"`.
        what: &'static str,
    },
    /// A stored value contradicts the rest of the state: `"w_norm2"` (not the sum of
    /// squares of the stored weights) or `"saturated.tau"` (a wrench stored with the
    /// saturated flag at 0).
    Inconsistent {
        /// The field.
        what: &'static str,
    },
    /// The stored neuron ids are not a permutation of `0..K`.
    NotAPermutation {
        /// The first row whose id is out of range or repeats an earlier row's.
        index: usize,
    },
    /// A stored count or index is beyond its limit.
    OutOfRange {
        /// `"awake"` (at most `K`) or `"wake_cursor"` (below `K`).
        what: &'static str,
        /// The stored value.
        found: u64,
        /// The largest value allowed.
        max: u64,
    },
    /// A stored flag is neither 0 nor 1.
    BadFlag {
        /// `"used"` or `"saturated"`.
        what: &'static str,
        /// Row of the flag (0 for `"saturated"`).
        index: usize,
        /// Its value.
        found: u8,
    },
    /// The state has sleeping neurons but the loading controller has no
    /// [`Dormancy`](crate::Dormancy): without it every row is stepped, and the sleeping
    /// rows' weights would be counted twice in `||W||`.
    SleepingWithoutDormancy {
        /// Awake neurons in the state.
        awake: u64,
        /// `K`.
        neurons: u64,
    },
}

impl fmt::Display for PersistError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::BufferTooSmall { needed } => write!(f, "buffer too small: the state needs {needed} bytes"),
            Self::BadMagic => write!(f, "not a saved controller state (bad magic)"),
            Self::UnsupportedVersion { found } => {
                write!(
                    f,
                    "unsupported state format version {found} (this build reads {PREVIOUS_VERSION} and {VERSION})"
                )
            }
            Self::ScalarMismatch { found, expected } => {
                write!(f, "state saved with {found}-byte scalars, this controller uses {expected}-byte scalars")
            }
            Self::BadReserved { found } => write!(f, "reserved header byte is {found}, must be 0"),
            Self::SizeMismatch { what, found, expected } => {
                write!(f, "state has {found} {what}, this controller has {expected}")
            }
            Self::Truncated { found, expected } => write!(f, "state truncated: {found} bytes of {expected}"),
            Self::TrailingBytes { found, expected } => {
                write!(f, "state buffer has {found} bytes, expected exactly {expected}")
            }
            Self::BadCrc { stored, computed } => {
                write!(f, "state corrupt: CRC-32 {computed:#010x} does not match the stored {stored:#010x}")
            }
            Self::NotFinite { what } => write!(f, "state field `{what}` holds a non-finite value"),
            Self::Negative { what } => write!(f, "state field `{what}` is negative"),
            Self::BadWidth { what, index } => {
                write!(f, "state field `{what}[{index}]` must be positive, with 1/(2 sigma^2) finite and non-zero")
            }
            Self::AboveWeightBound { what } => {
                write!(f, "state field `{what}`: Frobenius norm exceeds this controller's w_max")
            }
            Self::Inconsistent { what } => write!(f, "state field `{what}` contradicts the rest of the state"),
            Self::NotAPermutation { index } => {
                write!(f, "state field `ids[{index}]` is out of range or repeated: ids must be a permutation of 0..K")
            }
            Self::OutOfRange { what, found, max } => {
                write!(f, "state field `{what}` is {found}, at most {max} allowed")
            }
            Self::BadFlag { what, index, found } => {
                write!(f, "state field `{what}[{index}]` is {found}, must be 0 or 1")
            }
            Self::SleepingWithoutDormancy { awake, neurons } => write!(
                f,
                "state has {awake} of {neurons} neurons awake, but this controller has no dormancy to keep the rest asleep"
            ),
        }
    }
}

impl core::error::Error for PersistError {}

/// Field names of one network's sections, for errors.
struct Names {
    centres: &'static str,
    widths: &'static str,
    weights: &'static str,
}

const NET: Names = Names { centres: "net.centres", widths: "net.widths", weights: "net.weights" };
const PRIOR: Names = Names { centres: "prior.centres", widths: "prior.widths", weights: "prior.weights" };

/// Appends to a buffer already known to hold the whole state (bounds-checked anyway, so
/// that nothing can panic: a write past the end is dropped).
pub(crate) struct Writer<'a> {
    buf: &'a mut [u8],
    pos: usize,
}

impl<'a> Writer<'a> {
    fn new(buf: &'a mut [u8]) -> Self {
        Self { buf, pos: 0 }
    }

    pub(crate) fn bytes(&mut self, b: &[u8]) {
        if let Some(dst) = self.buf.get_mut(self.pos..) {
            for (d, s) in dst.iter_mut().zip(b) {
                *d = *s;
            }
        }
        self.pos += b.len();
    }

    pub(crate) fn scalars<T: Real>(&mut self, xs: &[T]) {
        for &x in xs {
            if let Some(dst) = self.buf.get_mut(self.pos..) {
                x.write_le(dst);
            }
            self.pos += T::BYTES;
        }
    }

    fn scalar<T: Real>(&mut self, x: T) {
        self.scalars(core::slice::from_ref(&x));
    }

    pub(crate) fn u32(&mut self, x: u32) {
        self.bytes(&x.to_le_bytes());
    }

    fn network<T: Real, const K: usize>(&mut self, net: &Network<T, K>) {
        self.scalars(net.centres.as_slice());
        self.scalars(net.widths.as_slice());
        self.scalars(net.weights.as_slice());
    }

    /// Appends the CRC-32 of everything written so far; returns the total length.
    fn finish(mut self) -> usize {
        let crc = CRC32.checksum(self.buf.get(..self.pos).unwrap_or(&[]));
        self.bytes(&crc.to_le_bytes());
        self.pos
    }
}

/// `n` stored scalars, not yet decoded.
#[derive(Clone, Copy)]
struct Scalars<'a, T> {
    bytes: &'a [u8],
    _t: PhantomData<T>,
}

impl<'a, T: Real> Scalars<'a, T> {
    fn iter(self) -> impl Iterator<Item = T> + 'a {
        self.bytes.chunks_exact(T::BYTES).filter_map(T::read_le)
    }

    fn check_finite(self, what: &'static str) -> Result<Self, PersistError> {
        if self.iter().all(|x| x.is_finite()) { Ok(self) } else { Err(PersistError::NotFinite { what }) }
    }

    fn write_to(self, dst: &mut [T]) {
        for (d, x) in dst.iter_mut().zip(self.iter()) {
            *d = x;
        }
    }
}

/// One network's sections, validated, still as bytes.
struct NetworkBytes<'a, T> {
    centres: Scalars<'a, T>,
    widths: Scalars<'a, T>,
    weights: Scalars<'a, T>,
}

impl<T: Real> NetworkBytes<'_, T> {
    /// Writes the validated sections into `net`, recomputing `1 / (2 sigma^2)`.
    fn write_to<const K: usize>(self, net: &mut Network<T, K>) {
        self.centres.write_to(net.centres.as_mut_slice());
        self.widths.write_to(net.widths.as_mut_slice());
        self.weights.write_to(net.weights.as_mut_slice());
        for (inv, sigma) in net.inv_two_sigma2.iter_mut().zip(net.widths.iter()) {
            // Checked by `Reader::network`; the fallback is unreachable.
            *inv = network::check_width(*sigma).unwrap_or(T::zero());
        }
    }
}

/// Reads a payload whose length is already known to be right.
pub(crate) struct Reader<'a> {
    rest: &'a [u8],
}

impl<'a> Reader<'a> {
    pub(crate) fn take(&mut self, n: usize) -> &'a [u8] {
        let (head, tail) = self.rest.split_at(n.min(self.rest.len()));
        self.rest = tail;
        head
    }

    fn scalars<T: Real>(&mut self, n: usize) -> Scalars<'a, T> {
        Scalars { bytes: self.take(n * T::BYTES), _t: PhantomData }
    }

    /// `n` flags, each 0 or 1.
    fn flags(&mut self, n: usize, what: &'static str) -> Result<&'a [u8], PersistError> {
        let b = self.take(n);
        match b.iter().position(|&f| f > 1) {
            Some(index) => Err(PersistError::BadFlag { what, index, found: b[index] }),
            None => Ok(b),
        }
    }

    /// One finite scalar.
    fn scalar<T: Real>(&mut self, what: &'static str) -> Result<T, PersistError> {
        Ok(self.scalars::<T>(1).check_finite(what)?.iter().next().unwrap_or(T::zero()))
    }

    /// A time: finite and not negative.
    fn time<T: Real>(&mut self, what: &'static str) -> Result<T, PersistError> {
        let t = self.scalar::<T>(what)?;
        if t < T::zero() { Err(PersistError::Negative { what }) } else { Ok(t) }
    }

    /// One network: finite centres, valid widths, finite weights within `w_max`.
    /// `scratch` receives the weights, to compute their norm exactly as the step does.
    fn network<T: Real, const K: usize>(
        &mut self,
        names: &Names,
        w_max: T,
        scratch: &mut SMatrix<T, K, 3>,
    ) -> Result<NetworkBytes<'a, T>, PersistError> {
        let centres = self.scalars::<T>(K * INPUTS).check_finite(names.centres)?;
        let widths = self.scalars::<T>(K).check_finite(names.widths)?;
        if let Some(index) = widths.iter().position(|s| network::check_width(s).is_err()) {
            return Err(PersistError::BadWidth { what: names.widths, index });
        }
        let weights = self.weights(names.weights, w_max, scratch)?;
        Ok(NetworkBytes { centres, widths, weights })
    }

    /// A `K x 3` weight matrix: finite, `||.||_F` within `w_max`, computed in `scratch`
    /// exactly as the step does.
    fn weights<T: Real, const K: usize>(
        &mut self,
        what: &'static str,
        w_max: T,
        scratch: &mut SMatrix<T, K, 3>,
    ) -> Result<Scalars<'a, T>, PersistError> {
        let weights = self.scalars::<T>(K * OUTPUTS).check_finite(what)?;
        weights.write_to(scratch.as_mut_slice());
        let n2 = network::frobenius2(scratch);
        // Written so that an overflowing sum of squares (inf) is refused too.
        if !(n2.is_finite() && T::sqrt_fast(n2) <= w_max) {
            return Err(PersistError::AboveWeightBound { what });
        }
        Ok(weights)
    }
}

fn u16_at(b: &[u8], at: usize) -> u16 {
    b.get(at..).and_then(|s| s.first_chunk::<2>()).map_or(0, |c| u16::from_le_bytes(*c))
}

fn u32_at(b: &[u8], at: usize) -> u32 {
    b.get(at..).and_then(|s| s.first_chunk::<4>()).map_or(0, |c| u32::from_le_bytes(*c))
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
