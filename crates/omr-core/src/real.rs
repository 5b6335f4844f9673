//! The scalar types the controller runs on, and the vectorizable kernels they provide.
//!
//! [`Real`] is `nalgebra::RealField + Copy` plus what the hot path needs and `RealField`
//! cannot give generically: an exponential written with bit operations (so it
//! vectorizes and needs no `std`), a square root that stays in vector registers, and a
//! few constants. It is sealed and implemented for `f32` and `f64`.

use nalgebra::RealField;

mod sealed {
    pub trait Sealed {}
    impl Sealed for f32 {}
    impl Sealed for f64 {}
}

/// A floating-point scalar the controller can run on: `f32` or `f64`.
///
/// Everything generic in this crate is written against `RealField`; this trait only adds
/// the few operations that the hidden layer needs to be fast without `std`.
pub trait Real: RealField + Copy + sealed::Sealed {
    /// Machine epsilon (`f64::EPSILON` or `f32::EPSILON`).
    const EPS: Self;
    /// Largest finite value.
    const MAX: Self;
    /// Smallest positive normal value.
    const MIN_POSITIVE: Self;
    /// Below this argument [`Real::exp_nonpos`] returns exactly 0 (the normal range ends there).
    const EXP_MIN_ARG: Self;

    /// `exp(x)` for `x <= 0`, branch-free so that a loop of it vectorizes.
    ///
    /// Within 1 ulp of the correctly rounded value over `[EXP_MIN_ARG, 0]`; exactly 0
    /// below `EXP_MIN_ARG` (about -708.4 for f64, -87.3 for f32) and for NaN-free
    /// `-inf`, instead of a subnormal: subnormals are slow and carry no weight here.
    /// Positive arguments are not part of the contract (the hidden layer never makes them).
    fn exp_nonpos(x: Self) -> Self;

    /// Square root that compiles to one instruction where the target has one.
    ///
    /// `libm::sqrt` is inline assembly with a legacy-SSE instruction, which costs a
    /// state transition inside AVX code; the `core::arch` intrinsic does not.
    fn sqrt_fast(x: Self) -> Self;

    /// `(sin x, cos x)` from the `libm` crate, whatever else is in the build.
    ///
    /// nalgebra's `sin_cos` goes to the platform's C library when any crate in the build
    /// turns on nalgebra's `std` feature (the simulator does) and to `libm` otherwise; the
    /// two differ in the last bit for some arguments. Calling `libm` directly makes the step
    /// bit-identical between a host build, a firmware build and the C ABI.
    fn sin_cos_libm(self) -> (Self, Self);

    /// `cos x` from the `libm` crate (see [`Real::sin_cos_libm`]).
    fn cos_libm(self) -> Self;

    /// `atan2(self, other)` from the `libm` crate (see [`Real::sin_cos_libm`]).
    fn atan2_libm(self, other: Self) -> Self;

    /// `ln x` from the `libm` crate (see [`Real::sin_cos_libm`]).
    fn ln_libm(self) -> Self;

    /// Lossy conversion from `f64`, for constants and the seeded generator.
    fn of(x: f64) -> Self;

    /// Lossy conversion to `f64`, for reporting.
    fn to_f64(self) -> f64;

    /// Size of the scalar in bytes (4 or 8): its tag in a saved state.
    const BYTES: usize;

    /// Writes the little-endian bytes of `self` to `out[..BYTES]`. Returns `false`, and
    /// writes nothing, when `out` is shorter than `BYTES`.
    fn write_le(self, out: &mut [u8]) -> bool;

    /// Reads a value from the little-endian bytes `b[..BYTES]`, bit for bit (NaN payloads
    /// and signed zeros included); `None` when `b` is shorter than `BYTES`.
    fn read_le(b: &[u8]) -> Option<Self>;
}

impl Real for f64 {
    const EPS: Self = f64::EPSILON;
    const MAX: Self = f64::MAX;
    const MIN_POSITIVE: Self = f64::MIN_POSITIVE;
    // n = round(x / ln 2) stays >= -1022, so 2^n is a normal number.
    const EXP_MIN_ARG: Self = -708.39;

    #[inline(always)]
    fn exp_nonpos(x: f64) -> f64 {
        const LOG2E: f64 = core::f64::consts::LOG2_E;
        // Cody-Waite split of ln 2: LN2_HI has trailing zero bits, so n * LN2_HI is exact.
        const LN2_HI: f64 = f64::from_bits(0x3fe6_2e42_fee0_0000);
        const LN2_LO: f64 = f64::from_bits(0x3dea_39ef_3579_3c76);
        // Adding 1.5 * 2^52 rounds to an integer and leaves it in the low mantissa bits.
        const MAGIC: f64 = 6_755_399_441_055_744.0;
        let xc = if x < Self::EXP_MIN_ARG { Self::EXP_MIN_ARG } else { x };
        let t = xc * LOG2E + MAGIC;
        let n = t - MAGIC;
        let r = (xc - n * LN2_HI) - n * LN2_LO;
        // Taylor series to degree 13 on |r| <= ln2 / 2: the remainder is below 2^-56.
        // The terms from r^5 on (at most 2^-12 of the result) are summed by Estrin's
        // scheme, which shortens the chain of dependent multiply-adds; the five leading
        // terms, which carry the rounding, by Horner's.
        let r2 = r * r;
        let r4 = r2 * r2;
        let q01 = 1.0 / 120.0 + r * (1.0 / 720.0);
        let q23 = 1.0 / 5_040.0 + r * (1.0 / 40_320.0);
        let q45 = 1.0 / 362_880.0 + r * (1.0 / 3_628_800.0);
        let q67 = 1.0 / 39_916_800.0 + r * (1.0 / 479_001_600.0);
        let q03 = q01 + r2 * q23;
        let q47 = q45 + r2 * q67;
        let q = (q03 + r4 * q47) + (r4 * r4) * (1.0 / 6_227_020_800.0);
        let mut p = q * r + 1.0 / 24.0;
        p = p * r + 1.0 / 6.0;
        p = p * r + 0.5;
        p = p * r + 1.0;
        p = p * r + 1.0;
        let ni = t.to_bits().wrapping_sub(MAGIC.to_bits());
        let scale = f64::from_bits(ni.wrapping_add(1023) << 52);
        let y = p * scale;
        if x < Self::EXP_MIN_ARG { 0.0 } else { y }
    }

    #[inline(always)]
    fn sqrt_fast(x: f64) -> f64 {
        #[cfg(target_arch = "x86_64")]
        {
            use core::arch::x86_64::{_mm_cvtsd_f64, _mm_set_sd, _mm_sqrt_sd};
            // SAFETY: SSE2 is part of the x86_64 baseline, so these are always available.
            unsafe {
                let v = _mm_set_sd(x);
                _mm_cvtsd_f64(_mm_sqrt_sd(v, v))
            }
        }
        #[cfg(not(target_arch = "x86_64"))]
        {
            libm::sqrt(x)
        }
    }

    #[inline(always)]
    fn sin_cos_libm(self) -> (f64, f64) {
        libm::sincos(self)
    }

    #[inline(always)]
    fn cos_libm(self) -> f64 {
        libm::cos(self)
    }

    #[inline(always)]
    fn atan2_libm(self, other: f64) -> f64 {
        libm::atan2(self, other)
    }

    #[inline(always)]
    fn ln_libm(self) -> f64 {
        libm::log(self)
    }

    #[inline(always)]
    fn of(x: f64) -> f64 {
        x
    }

    #[inline(always)]
    fn to_f64(self) -> f64 {
        self
    }

    const BYTES: usize = 8;

    #[inline]
    fn write_le(self, out: &mut [u8]) -> bool {
        match out.first_chunk_mut::<8>() {
            Some(c) => {
                *c = self.to_le_bytes();
                true
            }
            None => false,
        }
    }

    #[inline]
    fn read_le(b: &[u8]) -> Option<f64> {
        b.first_chunk::<8>().map(|c| f64::from_le_bytes(*c))
    }
}

impl Real for f32 {
    const EPS: Self = f32::EPSILON;
    const MAX: Self = f32::MAX;
    const MIN_POSITIVE: Self = f32::MIN_POSITIVE;
    // n = round(x / ln 2) stays >= -126, so 2^n is a normal number.
    const EXP_MIN_ARG: Self = -87.33;

    #[inline(always)]
    fn exp_nonpos(x: f32) -> f32 {
        const LOG2E: f32 = core::f32::consts::LOG2_E;
        // fdlibm's split for expf: LN2_HI has 15 trailing zero bits.
        const LN2_HI: f32 = f32::from_bits(0x3f31_7200);
        const LN2_LO: f32 = f32::from_bits(0x35bf_be8e);
        // 1.5 * 2^23.
        const MAGIC: f32 = 12_582_912.0;
        let xc = if x < Self::EXP_MIN_ARG { Self::EXP_MIN_ARG } else { x };
        let t = xc * LOG2E + MAGIC;
        let n = t - MAGIC;
        let r = (xc - n * LN2_HI) - n * LN2_LO;
        // Taylor series to degree 7 on |r| <= ln2 / 2: the remainder is below 2^-27.
        // The terms from r^3 on (at most 2^-7 of the result) by Estrin's scheme, which
        // shortens the chain of dependent multiply-adds; the leading ones by Horner's.
        let r2 = r * r;
        let q = (1.0 / 6.0 + r * (1.0 / 24.0)) + r2 * ((1.0 / 120.0 + r * (1.0 / 720.0)) + r2 * (1.0 / 5_040.0));
        let mut p = q * r + 0.5;
        p = p * r + 1.0;
        p = p * r + 1.0;
        let ni = t.to_bits().wrapping_sub(MAGIC.to_bits());
        let scale = f32::from_bits(ni.wrapping_add(127) << 23);
        let y = p * scale;
        if x < Self::EXP_MIN_ARG { 0.0 } else { y }
    }

    #[inline(always)]
    fn sqrt_fast(x: f32) -> f32 {
        #[cfg(target_arch = "x86_64")]
        {
            use core::arch::x86_64::{_mm_cvtss_f32, _mm_set_ss, _mm_sqrt_ss};
            // SAFETY: SSE is part of the x86_64 baseline, so these are always available.
            unsafe {
                let v = _mm_set_ss(x);
                _mm_cvtss_f32(_mm_sqrt_ss(v))
            }
        }
        #[cfg(not(target_arch = "x86_64"))]
        {
            libm::sqrtf(x)
        }
    }

    #[inline(always)]
    fn sin_cos_libm(self) -> (f32, f32) {
        libm::sincosf(self)
    }

    #[inline(always)]
    fn cos_libm(self) -> f32 {
        libm::cosf(self)
    }

    #[inline(always)]
    fn atan2_libm(self, other: f32) -> f32 {
        libm::atan2f(self, other)
    }

    #[inline(always)]
    fn ln_libm(self) -> f32 {
        libm::logf(self)
    }

    #[inline(always)]
    fn of(x: f64) -> f32 {
        x as f32
    }

    #[inline(always)]
    fn to_f64(self) -> f64 {
        self as f64
    }

    const BYTES: usize = 4;

    #[inline]
    fn write_le(self, out: &mut [u8]) -> bool {
        match out.first_chunk_mut::<4>() {
            Some(c) => {
                *c = self.to_le_bytes();
                true
            }
            None => false,
        }
    }

    #[inline]
    fn read_le(b: &[u8]) -> Option<f32> {
        b.first_chunk::<4>().map(|c| f32::from_le_bytes(*c))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Distance in units in the last place between two finite values of the same sign.
    fn ulps64(a: f64, b: f64) -> u64 {
        (a.to_bits() as i64 - b.to_bits() as i64).unsigned_abs()
    }

    #[test]
    fn exp_f64_within_one_ulp_of_std_over_the_normal_range() {
        let mut worst = 0;
        let n = 200_000;
        for i in 0..=n {
            let x = -708.39 * (i as f64) / (n as f64);
            worst = worst.max(ulps64(f64::exp_nonpos(x), x.exp()));
        }
        // Dense sweep near zero, where most Gaussian activations live.
        for i in 0..=n {
            let x = -4.0 * (i as f64) / (n as f64);
            worst = worst.max(ulps64(f64::exp_nonpos(x), x.exp()));
        }
        assert!(worst <= 1, "worst error {worst} ulp");
    }

    #[test]
    fn exp_f32_within_one_ulp_of_f64_reference() {
        let mut worst = 0;
        let n = 200_000;
        for i in 0..=n {
            let x = -87.33f32 * (i as f32) / (n as f32);
            let want = (x as f64).exp() as f32;
            let got = f32::exp_nonpos(x);
            worst = worst.max((got.to_bits() as i64 - want.to_bits() as i64).unsigned_abs());
        }
        assert!(worst <= 1, "worst error {worst} ulp");
    }

    #[test]
    fn exp_edges() {
        assert_eq!(f64::exp_nonpos(0.0), 1.0);
        assert_eq!(f64::exp_nonpos(-0.0), 1.0);
        assert_eq!(f64::exp_nonpos(-709.0), 0.0);
        assert_eq!(f64::exp_nonpos(f64::NEG_INFINITY), 0.0);
        assert_eq!(f64::exp_nonpos(-f64::MAX), 0.0);
        assert_eq!(f32::exp_nonpos(0.0), 1.0);
        assert_eq!(f32::exp_nonpos(-88.0), 0.0);
        assert_eq!(f32::exp_nonpos(f32::NEG_INFINITY), 0.0);
        assert!(f64::exp_nonpos(-708.39) > 0.0);
        assert!(f32::exp_nonpos(-87.33) > 0.0);
    }

    #[test]
    fn sqrt_matches_libm() {
        for &x in &[0.0, 1e-300, 0.5, 2.0, 1e300, f64::MAX] {
            assert_eq!(f64::sqrt_fast(x), libm::sqrt(x));
        }
        for &x in &[0.0f32, 1e-30, 0.5, 2.0, 1e30, f32::MAX] {
            assert_eq!(f32::sqrt_fast(x), libm::sqrtf(x));
        }
    }
}
