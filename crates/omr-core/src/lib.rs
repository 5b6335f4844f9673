#![no_std]
#![doc = include_str!("../README.md")]
#![warn(missing_docs)]

#[cfg(feature = "std")]
extern crate std;

mod config;
mod controller;
mod faults;
pub mod fit;
pub mod kinematics;
mod law;
pub mod monitor;
pub mod network;
mod real;
pub mod wheels;

pub use config::fields::FieldValue;
pub use config::{Config, ConfigError, Divergence, Dormancy, DtPolicy, GAIN_MAX, PdAssist};
pub use controller::persist::{self, PersistError};
pub use controller::{Controller, Input, Output, PaperController};
pub use faults::Faults;
pub use kinematics::Rotation;
pub use law::{Tracking, norm3, wrap_angle};
pub use monitor::{MonitorConfig, MonitorError, Verdict, WheelMonitor};
pub use network::{INPUTS, Network, NetworkError};
pub use real::Real;
pub use wheels::{Allocation, WheelError, WheelLayout, integrate_pose};

/// Re-export of the linear-algebra crate the API is written in, so users match versions.
pub use nalgebra;
