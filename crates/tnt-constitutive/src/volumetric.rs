//! Volumetric behaviour of a material: one term per material, on `J = det F`.

use serde::{Deserialize, Serialize};

/// Strain energy `U(J)` of the volumetric term, per unit reference volume.
///
/// The Cauchy stress of the term is `U'(J) I` (the mean stress, kPa).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum VolumetricEnergy {
    /// The paper's Eq. 3: `U = (kappa/2) (J - 1)^2`, `U' = kappa (J - 1)`.
    ///
    /// Finite at `J = 0`: a strong enough compression can invert an element.
    #[default]
    Quadratic,
    /// `U = (kappa/4) (J^2 - 1 - 2 ln J)`, `U' = (kappa/2) (J - 1/J)`.
    ///
    /// Convex for every `J > 0` and infinite as `J -> 0`: well behaved under strong
    /// compression. Same small-strain bulk modulus `kappa` as [`Quadratic`](Self::Quadratic).
    LogBarrier,
}

/// The volumetric law of a material.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Volumetric {
    /// Exactly incompressible (`J = 1`): the material returns the network stress only and the
    /// solver supplies the pressure, a Lagrange multiplier (the paper's Eq. 5).
    Incompressible,
    /// Compressible with bulk modulus `bulk_modulus` (kPa, > 0) and energy `energy`.
    Compressible {
        /// Small-strain bulk modulus `kappa`, kPa.
        bulk_modulus: f64,
        /// Which energy `U(J)`.
        energy: VolumetricEnergy,
    },
}

impl Volumetric {
    /// The paper's compressible law `(kappa/2)(J - 1)^2` with `kappa = bulk_modulus` (kPa).
    pub fn quadratic(bulk_modulus: f64) -> Self {
        Volumetric::Compressible {
            bulk_modulus,
            energy: VolumetricEnergy::Quadratic,
        }
    }

    /// The bulk modulus, kPa, or `None` if incompressible.
    pub fn bulk_modulus(&self) -> Option<f64> {
        match *self {
            Volumetric::Incompressible => None,
            Volumetric::Compressible { bulk_modulus, .. } => Some(bulk_modulus),
        }
    }

    /// Whether the law is exact incompressibility.
    pub fn is_incompressible(&self) -> bool {
        matches!(self, Volumetric::Incompressible)
    }

    /// Energy `U(J)` per unit reference volume, kPa (= fJ/um^3); 0 when incompressible.
    pub fn energy(&self, j: f64) -> f64 {
        match *self {
            Volumetric::Incompressible => 0.0,
            Volumetric::Compressible {
                bulk_modulus: k,
                energy: VolumetricEnergy::Quadratic,
            } => 0.5 * k * (j - 1.0).powi(2),
            Volumetric::Compressible {
                bulk_modulus: k,
                energy: VolumetricEnergy::LogBarrier,
            } => 0.25 * k * (j * j - 1.0 - 2.0 * j.ln()),
        }
    }

    /// Mean Cauchy stress `U'(J)` of the term, kPa (the term's stress is `U'(J) I`).
    pub fn mean_stress(&self, j: f64) -> f64 {
        match *self {
            Volumetric::Incompressible => 0.0,
            Volumetric::Compressible {
                bulk_modulus: k,
                energy: VolumetricEnergy::Quadratic,
            } => k * (j - 1.0),
            Volumetric::Compressible {
                bulk_modulus: k,
                energy: VolumetricEnergy::LogBarrier,
            } => 0.5 * k * (j - 1.0 / j),
        }
    }

    /// Derivative `U''(J)` of the mean stress with respect to `J`, kPa.
    pub fn dmean_stress_dj(&self, j: f64) -> f64 {
        match *self {
            Volumetric::Incompressible => 0.0,
            Volumetric::Compressible {
                bulk_modulus: k,
                energy: VolumetricEnergy::Quadratic,
            } => k,
            Volumetric::Compressible {
                bulk_modulus: k,
                energy: VolumetricEnergy::LogBarrier,
            } => 0.5 * k * (1.0 + 1.0 / (j * j)),
        }
    }
}
