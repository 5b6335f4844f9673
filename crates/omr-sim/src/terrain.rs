//! What the robot drives on and into: floor regions that scale the wheels' friction (ice,
//! carpet) and static walls. Plain data with their validation; the plant reads them
//! ([`crate::Plant`]), scenarios and events carry them.

use serde::{Deserialize, Serialize};

use crate::error::{SimError, finite, positive};

/// A static wall: a rectangle in the world.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Wall {
    /// Center, m.
    pub center: [f64; 2],
    /// Half length and half width, m.
    pub half_extents: [f64; 2],
    /// Rotation, rad.
    #[serde(default)]
    pub angle: f64,
}

/// An axis-aligned floor region that scales the friction coefficient (ice, carpet).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FloorRegion {
    /// Lower-left corner, m.
    pub min: [f64; 2],
    /// Upper-right corner, m.
    pub max: [f64; 2],
    /// Factor on `mu` for wheels touching the floor inside (e.g. 0.1 for ice).
    pub mu_scale: f64,
}

impl FloorRegion {
    pub(crate) fn validate(&self, at: &str) -> Result<(), SimError> {
        for k in 0..2 {
            finite(&format!("{at}.min[{k}]"), self.min[k])?;
            finite(&format!("{at}.max[{k}]"), self.max[k])?;
            if self.max[k] <= self.min[k] {
                return Err(SimError::param(format!("{at}.max[{k}]"), "must be greater than min"));
            }
        }
        crate::error::non_negative(&format!("{at}.mu_scale"), self.mu_scale)
    }

    pub(crate) fn contains(&self, p: [f64; 2]) -> bool {
        p[0] >= self.min[0] && p[0] <= self.max[0] && p[1] >= self.min[1] && p[1] <= self.max[1]
    }
}

impl Wall {
    pub(crate) fn validate(&self, at: &str) -> Result<(), SimError> {
        for k in 0..2 {
            finite(&format!("{at}.center[{k}]"), self.center[k])?;
            positive(&format!("{at}.half_extents[{k}]"), self.half_extents[k])?;
        }
        finite(&format!("{at}.angle"), self.angle)
    }
}

/// The friction coefficient at `p` (world frame, m) on a floor of `mu`: the last region of
/// `floor` that contains `p` scales it.
pub(crate) fn mu_at(floor: &[FloorRegion], mu: f64, p: [f64; 2]) -> f64 {
    let mut scale = 1.0;
    for r in floor {
        if r.contains(p) {
            scale = r.mu_scale;
        }
    }
    mu * scale
}
