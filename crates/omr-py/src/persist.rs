//! Persistence: the bytes of `to_bytes` / `from_bytes` and pickling.
//!
//! `Controller`: omr-core's persistence format wrapped with what it leaves out on purpose
//! (the scalar type, `K` and the configuration), so that a blob alone rebuilds the
//! controller. `Simulator`, `Robot` and `Scenario`: their bodies (omr-sim's plant snapshot,
//! TOML text) in the CRC-checked envelopes of [`seal`] and [`seal_versioned`], each with its
//! own magic.
//!
//! Controller layout, little endian: `b"OMRPY"`, envelope version (u16), scalar bytes (u8: 4 or 8),
//! `K` (u32), the configuration (omr-core's fields in their order, [`write_config`]),
//! the length of omr-core's saved state (u32), that state (its own version, dimensions
//! and CRC), and a CRC-32 of everything before it. omr-core's format can change version
//! (it does when state is added): this envelope just carries its bytes.

use omr_core::{Config, DtPolicy, FieldValue};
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

/// The configuration, field by field in omr-core's own order
/// ([`Config::try_for_each_field_mut`]): reals as f64, the seed and counts as u64, flags and
/// the dt policy as one byte (an absent option's fields as their defaults).
fn write_config(b: &mut Vec<u8>, c: &Config<f64>) {
    c.for_each_field(|_, value| match value {
        FieldValue::Reals(r) => r.iter().for_each(|x| b.extend_from_slice(&x.to_le_bytes())),
        FieldValue::Seed(s) => b.extend_from_slice(&s.to_le_bytes()),
        FieldValue::Count(n) => b.extend_from_slice(&(*n as u64).to_le_bytes()),
        FieldValue::Flag(f) | FieldValue::Present(f) => b.push(*f as u8),
        FieldValue::Policy(p) => b.push(matches!(p, DtPolicy::Refuse) as u8),
    });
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
}

/// The configuration [`write_config`] wrote.
fn read_config(r: &mut Reader<'_>) -> Result<Config<f64>, BlobError> {
    let mut c = Config::<f64>::paper();
    c.try_for_each_field_mut(|path, value| -> Result<(), BlobError> {
        match value {
            FieldValue::Reals(v) => {
                for x in v {
                    *x = r.f64()?;
                }
            }
            FieldValue::Seed(s) => *s = r.u64()?,
            FieldValue::Count(n) => *n = usize::try_from(r.u64()?).map_err(|_| format!("{path} out of range"))?,
            FieldValue::Flag(f) | FieldValue::Present(f) => *f = r.flag()?,
            FieldValue::Policy(p) => *p = if r.flag()? { DtPolicy::Refuse } else { DtPolicy::Clamp },
        }
        Ok(())
    })?;
    Ok(c)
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
