//! Serde descriptions of materials as they appear in scene and point files (TOML), and their
//! validated conversion into [`Material`].
//!
//! ```toml
//! volumetric = { kind = "compressible", bulk_kpa = 50.0 }   # energy = "quadratic" (default) | "log_barrier"
//! # volumetric = { kind = "incompressible" }
//! networks = [
//!   { kind = "static",  shear_kpa = 1.3 },
//!   { kind = "dynamic", shear_kpa = 0.51, rate_per_s = 0.112 },
//!   { kind = "dynamic", shear_kpa = 0.2, rate_per_s = 1.0, kinetics = { law = "bell", force_scale = 0.2 } },
//! ]
//! ```

use serde::{Deserialize, Serialize};

use crate::{Kinetics, Material, Network, TntError, Volumetric, VolumetricEnergy};

/// A `[[material]]` (scene file) or `[material]` (point file) table.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MaterialSpec {
    /// Region the material applies to (`"zona"`, `"cytoplasm"`, `"body"`, or a Gmsh physical
    /// name); used by scene files, ignored by the material-point driver.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub region: Option<String>,
    /// The volumetric law.
    pub volumetric: VolumetricSpec,
    /// The networks (at least one).
    pub networks: Vec<NetworkSpec>,
}

/// `volumetric = { kind = ..., ... }`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum VolumetricSpec {
    /// `{ kind = "compressible", bulk_kpa = K, energy = "quadratic" | "log_barrier" }`.
    Compressible {
        /// Bulk modulus kappa, kPa.
        bulk_kpa: f64,
        /// Volumetric energy; default the paper's quadratic one.
        #[serde(default)]
        energy: VolumetricEnergy,
    },
    /// `{ kind = "incompressible" }`: exact incompressibility, pressure from the solver.
    Incompressible,
}

/// One entry of `networks = [...]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum NetworkSpec {
    /// `{ kind = "static", shear_kpa = G }`.
    Static {
        /// Shear modulus G = c kT, kPa.
        shear_kpa: f64,
    },
    /// `{ kind = "dynamic", shear_kpa = G, rate_per_s = k, kinetics = {...} }`.
    Dynamic {
        /// Shear modulus G = c kT, kPa.
        shear_kpa: f64,
        /// Detachment rate (force-free rate for Bell kinetics), 1/s.
        rate_per_s: f64,
        /// Optional kinetics law; default constant rate.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        kinetics: Option<KineticsSpec>,
    },
}

/// `kinetics = { law = ... }` on a dynamic network.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "law", rename_all = "snake_case", deny_unknown_fields)]
pub enum KineticsSpec {
    /// `{ law = "constant" }`: the rate is `rate_per_s`.
    Constant,
    /// `{ law = "bell", force_scale = s }`: `k = rate_per_s * exp((sqrt(tr(mu)/3) - 1) / s)`.
    Bell {
        /// Chain-stretch scale of the Bell law (dimensionless, > 0).
        force_scale: f64,
    },
}

impl MaterialSpec {
    /// The validated material. Errors name the key, e.g. `networks[0].shear_kpa = -1: ...`.
    pub fn to_material(&self) -> Result<Material, TntError> {
        let volumetric = match self.volumetric {
            VolumetricSpec::Compressible { bulk_kpa, energy } => Volumetric::Compressible {
                bulk_modulus: bulk_kpa,
                energy,
            },
            VolumetricSpec::Incompressible => Volumetric::Incompressible,
        };
        let networks = self
            .networks
            .iter()
            .map(|n| match *n {
                NetworkSpec::Static { shear_kpa } => Network::Static {
                    shear_modulus: shear_kpa,
                },
                NetworkSpec::Dynamic {
                    shear_kpa,
                    rate_per_s,
                    kinetics,
                } => Network::Dynamic {
                    shear_modulus: shear_kpa,
                    kinetics: match kinetics {
                        None | Some(KineticsSpec::Constant) => Kinetics::Constant {
                            detachment_rate: rate_per_s,
                        },
                        Some(KineticsSpec::Bell { force_scale }) => Kinetics::Bell {
                            detachment_rate: rate_per_s,
                            force_scale,
                        },
                    },
                },
            })
            .collect();
        Material::try_new(volumetric, networks)
    }
}

impl TryFrom<&MaterialSpec> for Material {
    type Error = TntError;
    fn try_from(spec: &MaterialSpec) -> Result<Self, TntError> {
        spec.to_material()
    }
}
