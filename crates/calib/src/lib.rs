#![doc = include_str!("../README.md")]
#![warn(missing_docs)]

mod error;
pub mod files;
pub mod scene;

pub use error::{Error, Result};
pub use scene::Scene;
