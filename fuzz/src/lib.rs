//! The bodies of the fuzz targets, shared by `fuzz_targets/*.rs` (see `README.md`).
//!
//! - [`load::run`]: arbitrary bytes (raw, or a patch of a valid saved state, with or
//!   without a recomputed CRC) into `Controller::<f32 | f64, 25>::load`. Never panics;
//!   a refused load leaves the state bit-identical (saved bytes, `phi`, `||W||`, the next
//!   step's output); an accepted one saves back to exactly the same bytes, is finite and
//!   within `w_max`, and steps finite.
//! - [`step_sequence::run`]: a config tweak and a sequence of inputs and `dt` (NaN,
//!   infinities, huge and tiny values included) with resets and save/load round trips.
//!   `step` never panics, every output is finite, `||W||_F <= w_max` (an exact norm
//!   computed here), a refused step changes nothing, every state the controller reaches
//!   saves and loads back, and the loaded copy steps bit-identically (dormancy included).

use omr_core::nalgebra::SMatrix;
use omr_core::{Controller, Output, Real};

/// CRC-32/ISO-HDLC, the one the format uses: to craft buffers that pass the CRC check.
static CRC32: crc::Crc<u32> = crc::Crc::<u32>::new(&crc::CRC_32_ISO_HDLC);

/// Rewrites the last four bytes as the CRC-32 of the rest (buffers of 4 bytes or more).
pub fn fix_crc(buf: &mut [u8]) {
    if let Some(n) = buf.len().checked_sub(4) {
        let crc = CRC32.checksum(&buf[..n]);
        buf[n..].copy_from_slice(&crc.to_le_bytes());
    }
}

/// `||W||_F` in f64, entries scaled by a power of two so that nothing overflows or
/// underflows, squares exact through `mul_add`, summed with Neumaier's compensation.
pub fn frobenius<T: Real, const K: usize>(w: &SMatrix<T, K, 3>) -> f64 {
    let m = w.iter().map(|x| x.to_f64().abs()).fold(0.0, f64::max);
    if m == 0.0 || !m.is_finite() {
        return m;
    }
    let e = m.log2().floor() as i32;
    let (d1, d2) = (2f64.powi(-e / 2), 2f64.powi(-e + e / 2));
    let (u1, u2) = (2f64.powi(e / 2), 2f64.powi(e - e / 2));
    let (mut sum, mut comp) = (0.0f64, 0.0f64);
    let mut add = |x: f64| {
        let t = sum + x;
        comp += if sum.abs() >= x.abs() { (sum - t) + x } else { (x - t) + sum };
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

/// The saved state, plus what `save` does not hold but a refusal must not touch either.
pub fn snapshot<T: Real, const K: usize>(c: &Controller<T, K>) -> (Vec<u8>, Vec<u64>) {
    let mut buf = vec![0u8; Controller::<T, K>::STATE_BYTES];
    c.save(&mut buf).expect("save into a buffer of STATE_BYTES");
    let mut bits: Vec<u64> = c.phi().iter().map(|x| x.to_f64().to_bits()).collect();
    bits.push(c.weight_norm().to_f64().to_bits());
    bits.push(c.awake() as u64);
    bits.extend(c.neuron_ids().iter().map(|&i| u64::from(i)));
    (buf, bits)
}

/// Every field of an output as bits.
pub fn output_bits<T: Real>(o: &Output<T>) -> Vec<u64> {
    let mut v = Vec::with_capacity(32);
    for x in [&o.tau, &o.network, &o.feedback, &o.robust, &o.pd, &o.e, &o.de, &o.s, &o.s_b] {
        v.extend(x.iter().map(|x| x.to_f64().to_bits()));
    }
    v.extend([o.w_norm.to_f64().to_bits(), o.dt_used.to_f64().to_bits(), o.awake as u64, u64::from(o.faults.bits())]);
    v
}

/// Every vector of an output is finite, and so is `w_norm`.
pub fn check_output<T: Real>(o: &Output<T>, what: &dyn Fn() -> String) {
    for (name, v) in [
        ("tau", &o.tau),
        ("network", &o.network),
        ("feedback", &o.feedback),
        ("robust", &o.robust),
        ("pd", &o.pd),
        ("e", &o.e),
        ("de", &o.de),
        ("s", &o.s),
        ("s_b", &o.s_b),
    ] {
        assert!(v.iter().all(|x| x.is_finite()), "{}: {name} = {v:?}, faults {:?}", what(), o.faults);
    }
    assert!(o.w_norm.is_finite() && o.dt_used.is_finite(), "{}: w_norm {:?} dt_used {:?}", what(), o.w_norm, o.dt_used);
}

/// Deterministic inputs for building the templates.
struct Lcg(u64);

impl Lcg {
    fn unit(&mut self) -> f64 {
        self.0 = self.0.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1_442_695_040_888_963_407);
        (self.0 >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    }
}

pub mod load;
pub mod step_sequence;
