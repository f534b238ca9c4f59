#![doc = include_str!("../README.md")]
#![warn(missing_docs)]

pub mod dataset;
mod error;
pub mod files;
pub mod scene;
pub mod simulate;

pub use error::{Error, Result};
pub use scene::Scene;
pub use simulate::{SimulationOptions, SimulationResult, simulate};
