#![doc = include_str!("../README.md")]
#![warn(missing_docs)]

pub mod driver;
mod error;
mod material;
pub mod network;
pub mod spec;
pub mod tensor;
mod volumetric;

pub use error::TntError;
pub use material::{
    Material, PointResponse, STATE_PER_DYNAMIC_NETWORK, STEP_CACHE_PER_DYNAMIC_NETWORK,
};
pub use network::{Kinetics, Network, NetworkUpdate};
pub use volumetric::{Volumetric, VolumetricEnergy};
