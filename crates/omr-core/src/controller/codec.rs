//! The byte-level codec of the persisted state: the refusal type [`PersistError`], the
//! bounds-checked [`Writer`] and [`Reader`] over a caller's buffer, and the views of a
//! network's sections. The format itself (the order of the sections, the header, the CRC)
//! is [`super::persist`]'s; each part of the state writes and reads its own section with
//! these (the dormancy pool's is [`super::pool`]'s).

use core::fmt;
use core::marker::PhantomData;

use nalgebra::SMatrix;

use crate::Real;
use crate::network::{self, INPUTS, Network};

/// The first four bytes of every saved state.
pub const MAGIC: [u8; 4] = *b"OMRS";
/// The format version this code writes (it reads this one and [`PREVIOUS_VERSION`]).
pub const VERSION: u16 = 3;
/// The previous format version, which this code still reads.
pub const PREVIOUS_VERSION: u16 = 2;
/// Network outputs `[Fx, Fy, Mz]`.
pub(crate) const OUTPUTS: usize = 3;

/// CRC-32/ISO-HDLC: the IEEE 802.3 polynomial, reflected, as zlib and PNG use it.
/// A `static` so that its 1 KB table exists once and is never copied.
pub(crate) static CRC32: crc::Crc<u32> = crc::Crc::<u32>::new(&crc::CRC_32_ISO_HDLC);

/// Why a [`Controller::save`](crate::Controller::save) or [`Controller::load`](crate::Controller::load) was refused. On a refused load the
/// controller keeps its state, bit for bit.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum PersistError {
    /// `save`: the buffer is shorter than [`Controller::STATE_BYTES`](crate::Controller::STATE_BYTES).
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
        /// [`Controller::STATE_BYTES`](crate::Controller::STATE_BYTES).
        expected: usize,
    },
    /// The buffer is longer than the state its header describes. Refused: pass exactly
    /// the bytes [`Controller::save`](crate::Controller::save) wrote.
    TrailingBytes {
        /// Length of the buffer.
        found: usize,
        /// [`Controller::STATE_BYTES`](crate::Controller::STATE_BYTES).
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
        /// `"net.centers"`, `"net.widths"`, `"net.weights"`, the same with `"prior."`,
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
pub(crate) struct Names {
    centers: &'static str,
    widths: &'static str,
    weights: &'static str,
}

pub(crate) const NET: Names = Names { centers: "net.centers", widths: "net.widths", weights: "net.weights" };
pub(crate) const PRIOR: Names = Names { centers: "prior.centers", widths: "prior.widths", weights: "prior.weights" };

/// Appends to a buffer already known to hold the whole state (bounds-checked anyway, so
/// that nothing can panic: a write past the end is dropped).
pub(crate) struct Writer<'a> {
    buf: &'a mut [u8],
    pos: usize,
}

impl<'a> Writer<'a> {
    pub(crate) fn new(buf: &'a mut [u8]) -> Self {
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

    pub(crate) fn scalar<T: Real>(&mut self, x: T) {
        self.scalars(core::slice::from_ref(&x));
    }

    pub(crate) fn u32(&mut self, x: u32) {
        self.bytes(&x.to_le_bytes());
    }

    pub(crate) fn network<T: Real, const K: usize>(&mut self, net: &Network<T, K>) {
        self.scalars(net.centers.as_slice());
        self.scalars(net.widths.as_slice());
        self.scalars(net.weights.as_slice());
    }

    /// Appends the CRC-32 of everything written so far; returns the total length.
    pub(crate) fn finish(mut self) -> usize {
        let crc = CRC32.checksum(self.buf.get(..self.pos).unwrap_or(&[]));
        self.bytes(&crc.to_le_bytes());
        self.pos
    }
}

/// `n` stored scalars, not yet decoded.
#[derive(Clone, Copy)]
pub(crate) struct Scalars<'a, T> {
    bytes: &'a [u8],
    _t: PhantomData<T>,
}

impl<'a, T: Real> Scalars<'a, T> {
    pub(crate) fn iter(self) -> impl Iterator<Item = T> + 'a {
        self.bytes.chunks_exact(T::BYTES).filter_map(T::read_le)
    }

    pub(crate) fn check_finite(self, what: &'static str) -> Result<Self, PersistError> {
        if self.iter().all(|x| x.is_finite()) { Ok(self) } else { Err(PersistError::NotFinite { what }) }
    }

    pub(crate) fn write_to(self, dst: &mut [T]) {
        for (d, x) in dst.iter_mut().zip(self.iter()) {
            *d = x;
        }
    }
}

/// One network's sections, validated, still as bytes.
pub(crate) struct NetworkBytes<'a, T> {
    pub(crate) centers: Scalars<'a, T>,
    pub(crate) widths: Scalars<'a, T>,
    pub(crate) weights: Scalars<'a, T>,
}

impl<T: Real> NetworkBytes<'_, T> {
    /// Writes the validated sections into `net`, recomputing `1 / (2 sigma^2)`.
    pub(crate) fn write_to<const K: usize>(self, net: &mut Network<T, K>) {
        self.centers.write_to(net.centers.as_mut_slice());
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
    pub(crate) rest: &'a [u8],
}

impl<'a> Reader<'a> {
    pub(crate) fn take(&mut self, n: usize) -> &'a [u8] {
        let (head, tail) = self.rest.split_at(n.min(self.rest.len()));
        self.rest = tail;
        head
    }

    pub(crate) fn scalars<T: Real>(&mut self, n: usize) -> Scalars<'a, T> {
        Scalars { bytes: self.take(n * T::BYTES), _t: PhantomData }
    }

    /// `n` flags, each 0 or 1.
    pub(crate) fn flags(&mut self, n: usize, what: &'static str) -> Result<&'a [u8], PersistError> {
        let b = self.take(n);
        match b.iter().position(|&f| f > 1) {
            Some(index) => Err(PersistError::BadFlag { what, index, found: b[index] }),
            None => Ok(b),
        }
    }

    /// One finite scalar.
    pub(crate) fn scalar<T: Real>(&mut self, what: &'static str) -> Result<T, PersistError> {
        Ok(self.scalars::<T>(1).check_finite(what)?.iter().next().unwrap_or(T::zero()))
    }

    /// A time: finite and not negative.
    pub(crate) fn time<T: Real>(&mut self, what: &'static str) -> Result<T, PersistError> {
        let t = self.scalar::<T>(what)?;
        if t < T::zero() { Err(PersistError::Negative { what }) } else { Ok(t) }
    }

    /// One network: finite centers, valid widths, finite weights within `w_max`.
    /// `scratch` receives the weights, to compute their norm exactly as the step does.
    pub(crate) fn network<T: Real, const K: usize>(
        &mut self,
        names: &Names,
        w_max: T,
        scratch: &mut SMatrix<T, K, 3>,
    ) -> Result<NetworkBytes<'a, T>, PersistError> {
        let centers = self.scalars::<T>(K * INPUTS).check_finite(names.centers)?;
        let widths = self.scalars::<T>(K).check_finite(names.widths)?;
        if let Some(index) = widths.iter().position(|s| network::check_width(s).is_err()) {
            return Err(PersistError::BadWidth { what: names.widths, index });
        }
        let weights = self.weights(names.weights, w_max, scratch)?;
        Ok(NetworkBytes { centers, widths, weights })
    }

    /// A `K x 3` weight matrix: finite, `||.||_F` within `w_max`, computed in `scratch`
    /// exactly as the step does.
    pub(crate) fn weights<T: Real, const K: usize>(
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

pub(crate) fn u16_at(b: &[u8], at: usize) -> u16 {
    b.get(at..).and_then(|s| s.first_chunk::<2>()).map_or(0, |c| u16::from_le_bytes(*c))
}

pub(crate) fn u32_at(b: &[u8], at: usize) -> u32 {
    b.get(at..).and_then(|s| s.first_chunk::<4>()).map_or(0, |c| u32::from_le_bytes(*c))
}
