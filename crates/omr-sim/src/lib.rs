#![doc = include_str!("../README.md")]
#![warn(missing_docs)]

pub mod controllers;
pub mod disturbance;
mod error;
pub mod logging;
pub mod model;
pub mod output;
pub mod overrides;
mod plant;
mod quiet_panic;
pub mod random;
pub mod recover;
pub mod reference;
pub mod robot;
pub mod runner;
pub mod scenario;
pub mod sensors;
pub mod terrain;
pub mod timing;
pub mod wheel_model;

pub use controllers::{BuildError, CONTROLLERS, Command, Controller, Terms};
pub use disturbance::{Action, Disturbance, DisturbanceKind, Envelope, Event, Frame, WheelFault};
pub use error::{DecodeError, SimError};
pub use logging::{LogOptions, McapLogger, run_scenario};
pub use model::RigidModel;
pub use plant::{
    INPUT_LIMIT, MOTOR_PIECE_TRIES, PayloadState, Plant, PlantOptions, SNAPSHOT_VERSION, STATE_LIMIT, State, WheelState,
};
pub use reference::{Facing, Reference, ReferenceSample};
pub use robot::{GRAVITY, Ground, MAX_WHEELS, Motor, Mount, PRESETS, Payload, Robot, Wheel, WheelGeometry};
pub use runner::{
    Metrics, Observer, Run, RunError, RunOptions, Series, Simulation, StepRecord, Theorem1, build_controller, run,
    run_observed, run_observed_with, run_with,
};
pub use scenario::{BUILTIN, ControllerSettings, Initial, RobotSpec, Scenario, ScenarioError};
pub use sensors::{FrameStatus, Measurement, SensorOptions, VelocitySource};
pub use terrain::{FloorRegion, Wall};
pub use timing::{Timing, TimingFault, TimingFaultKind};

/// Re-export of the physics engine, so users match its version.
pub use rapier2d_f64;
