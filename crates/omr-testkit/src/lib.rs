#![doc = include_str!("../README.md")]
#![warn(missing_docs)]

pub mod doc_defaults;
pub mod panic_sites;

use omr_core::nalgebra::{SMatrix, Vector3};
use omr_core::{Config, Controller, Input, Output, Real};

/// SplitMix64 (Steele, Lea, Flood 2014): tiny, seeded, and unrelated to the xoshiro
/// generator the crate uses for its own centers.
#[derive(Clone, Debug)]
pub struct Rng(u64);

impl Rng {
    /// A generator seeded with `seed`.
    pub fn new(seed: u64) -> Self {
        Self(seed)
    }

    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }

    /// Uniform in [0, 1), from 53 random bits.
    pub fn unit(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// Uniform in [lo, hi).
    pub fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.unit()
    }

    /// Uniform in [-a, a).
    pub fn sym(&mut self, a: f64) -> f64 {
        self.range(-a, a)
    }

    /// Three draws uniform in [-a, a).
    pub fn vec3(&mut self, a: f64) -> [f64; 3] {
        [self.sym(a), self.sym(a), self.sym(a)]
    }

    /// Uniform in 0..n (n > 0; modulo bias below 2^-40 for the n used in tests).
    pub fn below(&mut self, n: usize) -> usize {
        (self.next_u64() % n as u64) as usize
    }
}

/// Every field of a step's output as bits: the nine vectors, `w_norm`, `dt_used`, the
/// awake count and the fault flags.
pub fn output_bits<T: Real>(o: &Output<T>) -> Vec<u64> {
    let mut v = Vec::with_capacity(32);
    for x in [&o.tau, &o.network, &o.feedback, &o.robust, &o.pd, &o.e, &o.de, &o.s, &o.s_b] {
        v.extend(x.iter().map(|x| x.to_f64().to_bits()));
    }
    v.extend([o.w_norm.to_f64().to_bits(), o.dt_used.to_f64().to_bits(), o.awake as u64, u64::from(o.faults.bits())]);
    v
}

/// Every vector of an output and its scalars are finite.
pub fn all_finite<T: Real>(o: &Output<T>) -> bool {
    [&o.tau, &o.network, &o.feedback, &o.robust, &o.pd, &o.e, &o.de, &o.s, &o.s_b]
        .iter()
        .all(|v| v.iter().all(|x| x.is_finite()))
        && o.w_norm.is_finite()
        && o.dt_used.is_finite()
}

/// What a step sequence does before a step (see [`run_step_sequence`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SeqAction {
    /// Just the step.
    Step,
    /// The step this many times.
    Repeat(usize),
    /// `reset()` (the loaded twin too, if there is one), then the step.
    Reset,
    /// `reset_to_prior()` (the twin too), then the step.
    ResetToPrior,
    /// Save, load into a fresh controller of the same config (which must accept it and
    /// save the same bytes), then step both: from then on they must agree bit for bit.
    SaveLoad,
}

/// One entry of a step sequence.
#[derive(Clone, Copy, Debug)]
pub struct SeqStep<T> {
    /// The input entries in the order q, v, q_d, dq_d, ddq_d.
    pub input: [T; 15],
    /// The step's `dt`.
    pub dt: T,
    /// What happens before the step.
    pub action: SeqAction,
}

/// Runs `steps` on a controller built from `cfg` (a config `new` refuses ends the run
/// with `Ok`) and checks after every step, at most `max_steps` of them in all: the output
/// and the weights are finite, `||W||_F` (exact, [`frobenius`]) and `weight_norm()` are at
/// most `w_max`, a refused step outputs zero and changes nothing ([`snapshot`]), and the
/// loaded twin of the last [`SeqAction::SaveLoad`] steps bit-identically. The first
/// violation comes back as its description, for a fuzz target to panic with or a
/// property test to fail with.
pub fn run_step_sequence<T: Real, const K: usize>(
    cfg: Config<T>,
    steps: &[SeqStep<T>],
    max_steps: usize,
) -> Result<(), String> {
    let Ok(mut c) = Controller::<T, K>::new(cfg) else { return Ok(()) };
    let w_max = cfg.w_max.to_f64();
    let mut twin: Option<Controller<T, K>> = None;
    let mut buf = vec![0u8; Controller::<T, K>::STATE_BYTES];
    let mut done = 0;
    for (i, st) in steps.iter().enumerate() {
        let x = &st.input;
        let v = |k: usize| Vector3::new(x[k], x[k + 1], x[k + 2]);
        let input = Input { q: v(0), v: v(3), q_d: v(6), dq_d: v(9), ddq_d: v(12) };
        let dt = st.dt;
        let mut reps = 1;
        match st.action {
            SeqAction::Step => {}
            SeqAction::Repeat(n) => reps = n,
            SeqAction::Reset => {
                c.reset();
                if let Some(t) = &mut twin {
                    t.reset();
                }
            }
            SeqAction::ResetToPrior => {
                c.reset_to_prior();
                if let Some(t) = &mut twin {
                    t.reset_to_prior();
                }
            }
            SeqAction::SaveLoad => {
                let n = c.save(&mut buf).map_err(|e| format!("step {i}: save into STATE_BYTES: {e:?}"))?;
                let mut fresh = Controller::<T, K>::new(cfg).map_err(|e| format!("the same config refused: {e:?}"))?;
                if let Err(e) = fresh.load(&buf[..n]) {
                    return Err(format!("step {i}: a state the controller reached itself does not load back: {e:?}"));
                }
                if snapshot(&fresh).0 != buf {
                    return Err(format!("step {i}: the loaded state saves different bytes"));
                }
                twin = Some(fresh);
            }
        }
        for r in 0..reps {
            if done >= max_steps {
                return Ok(());
            }
            done += 1;
            let before = snapshot(&c);
            let o = c.step(&input, dt);
            let what = || format!("step {i}.{r}: input {x:?}, dt {dt:?}, config {cfg:?}");
            if !all_finite(&o) {
                return Err(format!("{}: output not finite: {o:?}", what()));
            }
            if !c.weights().iter().all(|w| w.is_finite()) {
                return Err(format!("{}: weights not finite", what()));
            }
            let n = frobenius(c.weights());
            if n > w_max || c.weight_norm().to_f64() > w_max {
                return Err(format!(
                    "{}: ||W||_F = {n:e} (weight_norm {:?}) > w_max = {w_max:e}",
                    what(),
                    c.weight_norm()
                ));
            }
            if o.faults.is_rejected() {
                if !o.tau.iter().all(|&t| t == T::zero()) {
                    return Err(format!("{}: a refused step's tau {:?}", what(), o.tau));
                }
                if snapshot(&c) != before {
                    return Err(format!("{}: a refused step changed the state", what()));
                }
            }
            if let Some(t) = &mut twin {
                let ot = t.step(&input, dt);
                if output_bits(&o) != output_bits(&ot) {
                    return Err(format!("{}: the loaded copy steps differently: {o:?} vs {ot:?}", what()));
                }
            }
        }
    }
    Ok(())
}

/// The controller's saved bytes, and as bits what `save` does not hold: `phi`, `||W||`,
/// the awake count and the neuron ids.
pub fn snapshot<T: Real, const K: usize>(c: &Controller<T, K>) -> (Vec<u8>, Vec<u64>) {
    let mut buf = vec![0u8; Controller::<T, K>::STATE_BYTES];
    c.save(&mut buf).expect("save into a buffer of STATE_BYTES");
    let mut bits: Vec<u64> = c.phi().iter().map(|x| x.to_f64().to_bits()).collect();
    bits.push(c.weight_norm().to_f64().to_bits());
    bits.push(c.awake() as u64);
    bits.extend(c.neuron_ids().iter().map(|&i| u64::from(i)));
    (buf, bits)
}

/// CRC-32 (IEEE 802.3, reflected, the zlib one), from a table built here at compile time:
/// independent of the `crc` crate that omr-core's persistence uses, and fast enough for the
/// fuzz targets' re-sealing.
pub fn crc32(bytes: &[u8]) -> u32 {
    const TABLE: [u32; 256] = {
        let mut t = [0u32; 256];
        let mut i = 0;
        while i < 256 {
            let mut c = i as u32;
            let mut k = 0;
            while k < 8 {
                c = if c & 1 != 0 { (c >> 1) ^ 0xedb8_8320 } else { c >> 1 };
                k += 1;
            }
            t[i] = c;
            i += 1;
        }
        t
    };
    !bytes.iter().fold(!0u32, |crc, &b| TABLE[((crc ^ u32::from(b)) & 0xff) as usize] ^ (crc >> 8))
}

/// Re-seals an edited blob: its last four bytes become the CRC-32 of the rest (little
/// endian), so that a load gets past the checksum to the field checks.
pub fn fix_crc(buf: &mut [u8]) {
    if let Some(n) = buf.len().checked_sub(4) {
        let crc = crc32(&buf[..n]);
        buf[n..].copy_from_slice(&crc.to_le_bytes());
    }
}

/// Frobenius norm of a K x 3 matrix computed in f64: entries scaled by a power of two
/// (exact) so that the largest is in [1, 2), squares exact through `mul_add`, summed
/// with Neumaier's compensation. Accurate to about one ulp of f64 whatever the scalar
/// and the magnitude of the entries: nothing overflows or underflows on the way.
pub fn frobenius<T: Real, const K: usize>(w: &SMatrix<T, K, 3>) -> f64 {
    let m = w.iter().map(|x| x.to_f64().abs()).fold(0.0, f64::max);
    if m == 0.0 || !m.is_finite() {
        return m;
    }
    let e = m.log2().floor() as i32;
    // 2^-e and 2^e, each applied as two factors so that no factor overflows.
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

/// `J(phi)^T x`: a world-frame vector in the body frame, written out (the tests' own
/// rotation, not the crate's).
pub fn to_body(phi: f64, x: [f64; 3]) -> [f64; 3] {
    let (s, c) = (phi.sin(), phi.cos());
    [c * x[0] + s * x[1], -s * x[0] + c * x[1], x[2]]
}

/// `J(phi) x`: a body-frame vector in the world frame.
pub fn to_world(phi: f64, x: [f64; 3]) -> [f64; 3] {
    let (s, c) = (phi.sin(), phi.cos());
    [c * x[0] - s * x[1], s * x[0] + c * x[1], x[2]]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn crc32_of_the_check_string_is_the_published_value() {
        // The standard check value of CRC-32/ISO-HDLC for "123456789".
        assert_eq!(crc32(b"123456789"), 0xcbf4_3926);
        assert_eq!(crc32(b""), 0);
        // zlib's crc32 of the ASCII pangram.
        assert_eq!(crc32(b"The quick brown fox jumps over the lazy dog"), 0x414f_a339);
    }

    #[test]
    fn splitmix64_matches_the_reference_sequence() {
        // First outputs of the reference implementation seeded with 1234567.
        let mut r = Rng::new(1_234_567);
        assert_eq!(r.next_u64(), 6_457_827_717_110_365_317);
        assert_eq!(r.next_u64(), 3_203_168_211_198_807_973);
    }

    #[test]
    fn rotations_are_inverse_and_turn_x_into_y_at_a_right_angle() {
        let phi = core::f64::consts::FRAC_PI_2;
        let w = to_world(phi, [1.0, 0.0, 0.5]);
        assert!((w[0]).abs() < 1e-15 && (w[1] - 1.0).abs() < 1e-15 && w[2] == 0.5);
        let b = to_body(0.7, to_world(0.7, [0.3, -1.2, 2.0]));
        assert!((b[0] - 0.3).abs() < 1e-15 && (b[1] + 1.2).abs() < 1e-15);
    }
}
