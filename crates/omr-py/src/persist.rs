//! Persistence: the bytes of `to_bytes` / `from_bytes` and pickling.
//!
//! `Controller`: omr-core's persistence format wrapped with what it leaves out on purpose
//! (the scalar type, `K` and the configuration), so that a blob alone rebuilds the
//! controller. `Simulator`, `Robot` and `Scenario`: their bodies (omr-sim's plant snapshot,
//! TOML text) in the CRC-checked envelopes of [`seal`] and [`seal_versioned`], each with its
//! own magic.
//!
//! Controller layout, little endian: `b"OMRPY"`, envelope version (u16), scalar bytes (u8: 4 or 8),
//! `K` (u32), the configuration (fields in [`write_config`]'s order, every real as f64),
//! the length of omr-core's saved state (u32), that state (its own version, dimensions
//! and CRC), and a CRC-32 of everything before it. omr-core's format can change version
//! (it does when state is added): this envelope just carries its bytes.

use omr_core::nalgebra::{SVector, Vector3};
use omr_core::network::INPUTS;
use omr_core::{Config, Divergence, Dormancy, DtPolicy, PdAssist};
use pyo3::PyResult;

use crate::convert::value_error;
use crate::core::Dtype;

const MAGIC: &[u8; 5] = b"OMRPY";
const VERSION: u16 = 1;
static CRC: crc::Crc<u32> = crc::Crc::<u32>::new(&crc::CRC_32_ISO_HDLC);

/// Why a blob was refused (the message names what is wrong).
pub(crate) type BlobError = String;

/// What a blob holds.
pub(crate) struct Parts<'a> {
    pub dtype: Dtype,
    pub neurons: usize,
    pub config: Config<f64>,
    pub state: &'a [u8],
}

pub(crate) fn encode(dtype: Dtype, neurons: usize, config: &Config<f64>, state: &[u8]) -> Vec<u8> {
    let mut b = Vec::with_capacity(state.len() + 512);
    b.extend_from_slice(MAGIC);
    b.extend_from_slice(&VERSION.to_le_bytes());
    b.push(dtype.bytes());
    b.extend_from_slice(&(neurons as u32).to_le_bytes());
    write_config(&mut b, config);
    b.extend_from_slice(&(state.len() as u32).to_le_bytes());
    b.extend_from_slice(state);
    seal(&[], &b)
}

pub(crate) fn decode(b: &[u8]) -> Result<Parts<'_>, BlobError> {
    if !b.starts_with(MAGIC) {
        return Err("not a saved omr controller (bad magic)".into());
    }
    if b.len() < MAGIC.len() + 4 + 4 {
        return Err(format!("truncated: {} bytes", b.len()));
    }
    unseal(MAGIC, b, "omr controller")?;
    // The blob without its CRC (`unseal` has checked that it is there).
    let body = b.len().checked_sub(4).and_then(|n| b.get(..n)).ok_or("truncated")?;
    let mut r = Reader { b: body, at: MAGIC.len() };
    let version = r.u16()?;
    if version != VERSION {
        return Err(format!("unsupported envelope version {version} (this build reads {VERSION})"));
    }
    let dtype = match r.u8()? {
        8 => Dtype::F64,
        4 => Dtype::F32,
        n => return Err(format!("unknown scalar size {n}")),
    };
    let neurons = r.u32()? as usize;
    let config = read_config(&mut r)?;
    let n = r.u32()? as usize;
    let state = r.take(n)?;
    if r.at != body.len() {
        return Err(format!("{} trailing bytes", body.len() - r.at));
    }
    Ok(Parts { dtype, neurons, config, state })
}

fn put(b: &mut Vec<u8>, x: f64) {
    b.extend_from_slice(&x.to_le_bytes());
}

fn put3(b: &mut Vec<u8>, v: &Vector3<f64>) {
    v.iter().for_each(|&x| put(b, x));
}

fn write_config(b: &mut Vec<u8>, c: &Config<f64>) {
    put3(b, &c.kd);
    put3(b, &c.lam);
    put3(b, &c.gamma);
    for x in [c.zeta, c.eps_n, c.d_b, c.boundary_layer, c.w_max] {
        put(b, x);
    }
    c.input_scale.iter().for_each(|&x| put(b, x));
    put(b, c.width);
    put(b, c.center_range);
    b.extend_from_slice(&c.seed.to_le_bytes());
    put(b, c.dt_max);
    b.push(matches!(c.dt_policy, DtPolicy::Refuse) as u8);
    b.push(c.leak_to_prior as u8);
    b.push(c.pd.is_some() as u8);
    let pd = c.pd.unwrap_or_default();
    put3(b, &pd.kp);
    put3(b, &pd.kv);
    put(b, pd.fade);
    b.push(c.divergence.is_some() as u8);
    let dv = c.divergence.unwrap_or_default();
    put(b, dv.s_bound);
    put(b, dv.window);
    b.push(c.dormancy.is_some() as u8);
    let d = c.dormancy.unwrap_or_default();
    put(b, d.activation_threshold);
    put(b, d.sleep_after);
    b.extend_from_slice(&(d.wake_checks as u64).to_le_bytes());
    for x in [d.novelty_threshold, d.s_floor, d.width_factor, d.min_width, d.max_width] {
        put(b, x);
    }
}

struct Reader<'a> {
    b: &'a [u8],
    at: usize,
}

impl<'a> Reader<'a> {
    fn take(&mut self, n: usize) -> Result<&'a [u8], BlobError> {
        let s = self.at.checked_add(n).and_then(|end| self.b.get(self.at..end)).ok_or("truncated")?;
        self.at += n;
        Ok(s)
    }
    /// The next `N` bytes as an array.
    fn bytes<const N: usize>(&mut self) -> Result<[u8; N], BlobError> {
        self.take(N)?.try_into().map_err(|_| "truncated".into())
    }
    fn u8(&mut self) -> Result<u8, BlobError> {
        Ok(u8::from_le_bytes(self.bytes()?))
    }
    fn flag(&mut self) -> Result<bool, BlobError> {
        match self.u8()? {
            0 => Ok(false),
            1 => Ok(true),
            n => Err(format!("bad flag byte {n}")),
        }
    }
    fn u16(&mut self) -> Result<u16, BlobError> {
        Ok(u16::from_le_bytes(self.bytes()?))
    }
    fn u32(&mut self) -> Result<u32, BlobError> {
        Ok(u32::from_le_bytes(self.bytes()?))
    }
    fn u64(&mut self) -> Result<u64, BlobError> {
        Ok(u64::from_le_bytes(self.bytes()?))
    }
    fn f64(&mut self) -> Result<f64, BlobError> {
        Ok(f64::from_bits(self.u64()?))
    }
    fn v3(&mut self) -> Result<Vector3<f64>, BlobError> {
        Ok(Vector3::new(self.f64()?, self.f64()?, self.f64()?))
    }
}

fn read_config(r: &mut Reader<'_>) -> Result<Config<f64>, BlobError> {
    let kd = r.v3()?;
    let lam = r.v3()?;
    let gamma = r.v3()?;
    let (zeta, eps_n, d_b, boundary_layer, w_max) = (r.f64()?, r.f64()?, r.f64()?, r.f64()?, r.f64()?);
    let mut input_scale = SVector::<f64, INPUTS>::zeros();
    for x in input_scale.iter_mut() {
        *x = r.f64()?;
    }
    let width = r.f64()?;
    let center_range = r.f64()?;
    let seed = r.u64()?;
    let dt_max = r.f64()?;
    let dt_policy = if r.flag()? { DtPolicy::Refuse } else { DtPolicy::Clamp };
    let leak_to_prior = r.flag()?;
    let has_pd = r.flag()?;
    let pd = PdAssist { kp: r.v3()?, kv: r.v3()?, fade: r.f64()? };
    let has_div = r.flag()?;
    let div = Divergence { s_bound: r.f64()?, window: r.f64()? };
    let has_dorm = r.flag()?;
    let activation_threshold = r.f64()?;
    let sleep_after = r.f64()?;
    let wake_checks = usize::try_from(r.u64()?).map_err(|_| "wake_checks out of range")?;
    let dorm = Dormancy {
        activation_threshold,
        sleep_after,
        wake_checks,
        novelty_threshold: r.f64()?,
        s_floor: r.f64()?,
        width_factor: r.f64()?,
        min_width: r.f64()?,
        max_width: r.f64()?,
    };
    Ok(Config {
        kd,
        lam,
        gamma,
        zeta,
        eps_n,
        d_b,
        boundary_layer,
        w_max,
        input_scale,
        width,
        center_range,
        seed,
        dt_max,
        dt_policy,
        leak_to_prior,
        pd: has_pd.then_some(pd),
        divergence: has_div.then_some(div),
        dormancy: has_dorm.then_some(dorm),
    })
}

/// `magic`, `body`, and a CRC-32 of both: the envelope of `Simulator.to_bytes` (whose body is
/// omr-sim's plant snapshot, which has its own version but no checksum).
pub(crate) fn seal(magic: &[u8], body: &[u8]) -> Vec<u8> {
    let mut b = Vec::with_capacity(magic.len() + body.len() + 4);
    b.extend_from_slice(magic);
    b.extend_from_slice(body);
    let crc = CRC.checksum(&b);
    b.extend_from_slice(&crc.to_le_bytes());
    b
}

/// The body of a [`seal`]ed blob, or why it was refused (foreign, truncated, corrupted).
pub(crate) fn unseal<'a>(magic: &[u8], b: &'a [u8], what: &str) -> Result<&'a [u8], BlobError> {
    let truncated = || format!("not a saved {what} (bad magic or truncated)");
    if b.len() < magic.len() + 4 || !b.starts_with(magic) {
        return Err(truncated());
    }
    let (body, crc) = b.split_last_chunk::<4>().ok_or_else(truncated)?;
    if CRC.checksum(body) != u32::from_le_bytes(*crc) {
        return Err("CRC mismatch: the data is corrupted".into());
    }
    body.get(magic.len()..).ok_or_else(truncated)
}

/// Envelope of the text-carrying pickles (`Robot`, `Scenario`): `magic`, the envelope
/// version (u16), the body's length (u32), the body, and a CRC-32 of everything before it,
/// little endian. The same checks as the controller's blob: a flipped bit anywhere (the
/// CRC catches every single-bit and every burst error up to 32 bits), a truncation or a
/// foreign blob is refused before the body is parsed.
pub(crate) fn seal_versioned(magic: &[u8], body: &[u8]) -> Vec<u8> {
    let mut b = Vec::with_capacity(magic.len() + body.len() + 10);
    b.extend_from_slice(magic);
    b.extend_from_slice(&VERSION.to_le_bytes());
    b.extend_from_slice(&(body.len() as u32).to_le_bytes());
    b.extend_from_slice(body);
    let crc = CRC.checksum(&b);
    b.extend_from_slice(&crc.to_le_bytes());
    b
}

/// The body of a [`seal_versioned`] blob, or why it was refused.
pub(crate) fn unseal_versioned<'a>(magic: &[u8], b: &'a [u8], what: &str) -> Result<&'a [u8], BlobError> {
    let body = unseal(magic, b, what)?;
    let mut r = Reader { b: body, at: 0 };
    let version = r.u16()?;
    if version != VERSION {
        return Err(format!("unsupported envelope version {version} (this build reads {VERSION})"));
    }
    let n = r.u32()? as usize;
    let text = r.take(n)?;
    if r.at != body.len() {
        return Err(format!("{} trailing bytes", body.len() - r.at));
    }
    Ok(text)
}

/// Magic of `Simulator.to_bytes` (version 1 of the envelope; the snapshot has its own).
pub(crate) const SIM_MAGIC: &[u8] = b"OMRSIM1";
/// Magic of `Robot.to_bytes` (the robot's TOML text in [`seal_versioned`]'s envelope).
pub(crate) const ROBOT_MAGIC: &[u8] = b"OMRROBOT";
/// Magic of `Scenario.to_bytes` (the scenario's TOML text, same envelope).
pub(crate) const SCENARIO_MAGIC: &[u8] = b"OMRSCENE";

/// The TOML text inside a [`seal_versioned`] blob (`ValueError` naming `data`).
pub(crate) fn unseal_text<'a>(magic: &[u8], data: &'a [u8], what: &str) -> PyResult<&'a str> {
    let body = unseal_versioned(magic, data, what).map_err(|e| value_error("data", e))?;
    std::str::from_utf8(body).map_err(|e| value_error("data", format!("not UTF-8 text: {e}")))
}
