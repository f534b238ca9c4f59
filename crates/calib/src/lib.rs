#![doc = include_str!("../README.md")]
#![warn(missing_docs)]

pub mod calibrate;
pub mod dataset;
mod error;
pub mod experiment;
pub mod files;
pub mod plot;
pub mod scene;
pub mod simulate;

pub use calibrate::{Calibration, CalibrationOptions, calibrate};
pub use error::{Error, Result};
pub use experiment::Experiment;
pub use scene::Scene;
pub use simulate::{SimulationOptions, SimulationResult, simulate};
