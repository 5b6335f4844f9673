//! How a plant runs: [`PlantOptions`] and its validation.

use serde::{Deserialize, Serialize};

use crate::disturbance::{Disturbance, Event};
use crate::error::{SimError, within};
use crate::sensors::SensorOptions;
use crate::terrain::{FloorRegion, Wall};

/// How the plant runs.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PlantOptions {
    /// Physics step, s.
    pub dt: f64,
    /// `false`: ideal wheels (no losses, no traction limit; the wheel force is exactly
    /// `(t / r) d`, the wheel speed follows the ground).
    pub friction: bool,
    /// Seed of every random stream (disturbances, sensor noise).
    pub seed: u64,
    /// rapier's solver substeps per step (`num_solver_iterations`): more is more accurate
    /// (position error scales with `dt / substeps`) and slower.
    pub substeps: usize,
    /// Sensors.
    pub sensors: SensorOptions,
    /// Disturbance wrenches, summed.
    pub disturbances: Vec<Disturbance>,
    /// Timed events.
    pub events: Vec<Event>,
    /// Static walls.
    pub walls: Vec<Wall>,
    /// Floor regions; a later region wins where they overlap.
    pub floor: Vec<FloorRegion>,
}

impl Default for PlantOptions {
    fn default() -> Self {
        Self {
            dt: 1e-3,
            friction: true,
            seed: 0,
            substeps: 1,
            sensors: SensorOptions::default(),
            disturbances: Vec::new(),
            events: Vec::new(),
            walls: Vec::new(),
            floor: Vec::new(),
        }
    }
}

impl PlantOptions {
    pub(crate) fn validate(&self, wheels: usize) -> Result<(), SimError> {
        within("dt", self.dt, crate::robot::limits::DT, "s")?;
        if !(1..=16).contains(&self.substeps) {
            return Err(SimError::param("substeps", "1 to 16"));
        }
        self.sensors.validate()?;
        for (i, d) in self.disturbances.iter().enumerate() {
            d.validate(&format!("disturbances[{i}]"))?;
        }
        for (i, e) in self.events.iter().enumerate() {
            e.validate(&format!("events[{i}]"), wheels)?;
        }
        for (i, w) in self.walls.iter().enumerate() {
            w.validate(&format!("walls[{i}]"))?;
        }
        for (i, f) in self.floor.iter().enumerate() {
            f.validate(&format!("floor[{i}]"))?;
        }
        Ok(())
    }
}
