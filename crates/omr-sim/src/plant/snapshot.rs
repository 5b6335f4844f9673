//! A plant as bytes and back: [`Plant::snapshot`] and [`Plant::from_snapshot`], CBOR of
//! every field (rapier's world included), checked on the way in.

use super::{Plant, SNAPSHOT_VERSION};
use crate::error::{DecodeError, SimError};
use crate::robot::{Layout, MAX_WHEELS};

impl Plant {
    /// The whole plant as bytes (CBOR of every field, rapier's world included):
    /// [`Plant::from_snapshot`] gives back a plant that continues bit for bit as this one
    /// would. Version [`SNAPSHOT_VERSION`]; not meant as an archive format across versions.
    pub fn snapshot(&self) -> Vec<u8> {
        let mut out = Vec::with_capacity(16 * 1024);
        out.extend_from_slice(&SNAPSHOT_VERSION.to_le_bytes());
        // Writing into a Vec cannot fail, and every field serializes (no maps with non-string
        // keys, no untagged data): an error here would be a bug, reported as an empty snapshot
        // that `from_snapshot` refuses rather than a panic.
        if ciborium::into_writer(self, &mut out).is_err() {
            out.clear();
        }
        out
    }

    /// A plant from [`Plant::snapshot`]'s bytes. Refused ([`SimError::Snapshot`]) if the
    /// bytes are not a snapshot of this version, are truncated, or describe a plant that
    /// [`Plant::new`] could not have built (the robot and options are validated again, and
    /// every index the plant uses is checked), or hold a physics world that cannot take a
    /// step (a trial step of a second copy, rapier's panics caught). A panic inside rapier
    /// in a later step becomes [`SimError::Diverged`] rather than unwinding.
    pub fn from_snapshot(bytes: &[u8]) -> Result<Self, SimError> {
        let bad = |m: String| SimError::Snapshot { reason: m, source: None };
        let undecodable = |e: ciborium::de::Error<std::io::Error>| SimError::Snapshot {
            reason: e.to_string(),
            source: Some(DecodeError::new(e)),
        };
        let (version, body) = bytes.split_at_checked(4).ok_or_else(|| bad("truncated".into()))?;
        let version = u32::from_le_bytes([version[0], version[1], version[2], version[3]]);
        if version != SNAPSHOT_VERSION {
            return Err(bad(format!("version {version}, this build reads {SNAPSHOT_VERSION}")));
        }
        let mut p: Self = ciborium::from_reader(body).map_err(undecodable)?;
        // The allocation in use is the nominal one less the reported wheels (what
        // `reset` and `report_wheel_fault` make it), not the stored geometry's full layout.
        if p.wheels.available().iter().any(|&a| !a) {
            p.layout.core = p.nominal.with_available(&p.wheels.available()).unwrap_or(p.nominal);
        } else {
            p.layout.core = p.nominal;
        }
        p.robot.validate()?;
        let n = Layout::new(&p.robot)?.n;
        p.opts.validate(n)?;
        let ok = p.layout.n == n
            && p.state.wheel_count == n
            && p.world.bodies.get(p.chassis).is_some()
            && p.payload.is_none_or(|b| p.world.bodies.get(b.body).is_some())
            && p.dist.len() == p.opts.disturbances.len()
            && p.events.next <= p.events.list.len()
            && p.sensors.consistent(n);
        if !ok {
            return Err(bad("inconsistent plant state".into()));
        }
        // rapier does not validate the world it deserializes (its arenas, islands, shapes),
        // and a structurally valid but inconsistent one panics inside rapier or parry on the
        // first step (tests/regression_snapshot_panic.rs found dozens among single-byte
        // corruptions). Checking all of rapier's invariants here is not possible from
        // outside, so a second copy takes one trial step, panics caught: a world that
        // cannot step is refused. A diverged plant is not stepped (it refuses to step).
        if !p.diverged {
            let mut probe: Self = ciborium::from_reader(body).map_err(undecodable)?;
            probe.layout.core = p.layout.core;
            let trial = crate::quiet_panic::catch(|| probe.advance_unguarded(&[0.0; MAX_WHEELS], 1.0));
            if trial.is_err() {
                return Err(bad("inconsistent physics world (a trial step panicked in rapier)".into()));
            }
        }
        Ok(p)
    }
}
