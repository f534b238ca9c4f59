//! The crate's error type.

use thiserror::Error;

/// Everything that can go wrong in `tnt-constitutive`.
///
/// Messages name the offending key or quantity and say what a valid value looks like, so that
/// a command-line tool can print them as they are.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum TntError {
    /// A material or path parameter is out of its valid range.
    #[error("{name} = {value}: {requirement}")]
    InvalidParameter {
        /// Key of the parameter, e.g. `networks[1].shear_kpa`.
        name: String,
        /// The value that was given.
        value: f64,
        /// What a valid value is, e.g. "must be positive and finite (kPa)".
        requirement: &'static str,
    },
    /// A required key is missing or a key is not allowed for this kind of input.
    #[error("{key}: {message}")]
    InvalidInput {
        /// The key concerned, e.g. `path.times`.
        key: String,
        /// What is wrong and how to fix it.
        message: String,
    },
    /// A material has no network at all, so it carries no shear stress.
    #[error("networks: a material needs at least one network (static or dynamic)")]
    NoNetworks,
    /// The deformation gradient is inverted, singular or not finite.
    #[error(
        "deformation gradient with det F = {det} is not admissible (det F must be positive and finite)"
    )]
    InadmissibleDeformation {
        /// Its determinant.
        det: f64,
    },
    /// The time step is negative or not finite.
    #[error("time step dt = {dt} s: must be non-negative and finite")]
    InvalidTimeStep {
        /// The time step, s.
        dt: f64,
    },
    /// The traction-free lateral stretch of a uniaxial path could not be found.
    #[error(
        "uniaxial path at t = {time} s: the traction-free lateral stretch did not converge (|s22| = {residual} kPa)"
    )]
    LateralSolve {
        /// Time of the failure, s.
        time: f64,
        /// The remaining lateral stress, kPa.
        residual: f64,
    },
}
