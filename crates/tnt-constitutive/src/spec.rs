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

use serde::{Deserialize, Deserializer, Serialize};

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

/// `volumetric = { kind = ..., ... }`. A key beside `kind = "incompressible"` is an error.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", from = "VolumetricKeys")]
pub enum VolumetricSpec {
    /// `{ kind = "compressible", bulk_kpa = K, energy = "quadratic" | "log_barrier" }`.
    Compressible {
        /// Bulk modulus kappa, kPa.
        bulk_kpa: f64,
        /// Volumetric energy; default the paper's quadratic one.
        energy: VolumetricEnergy,
    },
    /// `{ kind = "incompressible" }`: exact incompressibility, pressure from the solver.
    Incompressible,
}

/// What [`VolumetricSpec`] is read from: the same table, with the keys of the keyless
/// variant checked (serde ignores any key beside the tag of a unit variant).
#[derive(Deserialize)]
#[serde(
    rename = "VolumetricSpec",
    tag = "kind",
    rename_all = "snake_case",
    deny_unknown_fields
)]
enum VolumetricKeys {
    Compressible {
        bulk_kpa: f64,
        #[serde(default)]
        energy: VolumetricEnergy,
    },
    Incompressible(#[serde(deserialize_with = "incompressible_keys")] ()),
}

impl From<VolumetricKeys> for VolumetricSpec {
    fn from(keys: VolumetricKeys) -> Self {
        match keys {
            VolumetricKeys::Compressible { bulk_kpa, energy } => {
                VolumetricSpec::Compressible { bulk_kpa, energy }
            }
            VolumetricKeys::Incompressible(()) => VolumetricSpec::Incompressible,
        }
    }
}

fn incompressible_keys<'de, D: Deserializer<'de>>(d: D) -> Result<(), D::Error> {
    no_keys(d, "volumetric", "kind", "incompressible", |key| match key {
        "bulk_kpa" => Some("only kind = \"compressible\" takes a bulk modulus"),
        "energy" => Some("only kind = \"compressible\" takes an energy"),
        _ => None,
    })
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

/// `kinetics = { law = ... }` on a dynamic network. A key beside `law = "constant"` is an
/// error.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "law", rename_all = "snake_case", from = "KineticsKeys")]
pub enum KineticsSpec {
    /// `{ law = "constant" }`: the rate is `rate_per_s`.
    Constant,
    /// `{ law = "bell", force_scale = s }`: `k = rate_per_s * exp((sqrt(tr(mu)/3) - 1) / s)`.
    Bell {
        /// Chain-stretch scale of the Bell law (dimensionless, > 0).
        force_scale: f64,
    },
}

/// What [`KineticsSpec`] is read from, as [`VolumetricKeys`].
#[derive(Deserialize)]
#[serde(
    rename = "KineticsSpec",
    tag = "law",
    rename_all = "snake_case",
    deny_unknown_fields
)]
enum KineticsKeys {
    Constant(#[serde(deserialize_with = "constant_keys")] ()),
    Bell { force_scale: f64 },
}

impl From<KineticsKeys> for KineticsSpec {
    fn from(keys: KineticsKeys) -> Self {
        match keys {
            KineticsKeys::Constant(()) => KineticsSpec::Constant,
            KineticsKeys::Bell { force_scale } => KineticsSpec::Bell { force_scale },
        }
    }
}

fn constant_keys<'de, D: Deserializer<'de>>(d: D) -> Result<(), D::Error> {
    no_keys(d, "kinetics", "law", "constant", |key| {
        (key == "force_scale").then_some("only law = \"bell\" takes a force scale")
    })
}

/// Reads the rest of a table whose `tag = "variant"` selects a variant without keys, and
/// rejects its first key: `table.key: hint (tag = "variant" has no keys besides tag)`, with
/// `hint(key)` for a key of another variant and `unknown field` otherwise. The error's
/// position is the table's, as for serde's unknown-field errors in tagged tables.
///
/// A serde `deserialize_with` helper for a keyless variant of an internally tagged enum
/// (serde ignores any key beside the tag of a unit variant); also used by calib's scene
/// file for `[indenter]` and `[support]`.
pub fn no_keys<'de, D: Deserializer<'de>>(
    d: D,
    table: &'static str,
    tag: &'static str,
    variant: &'static str,
    hint: fn(&str) -> Option<&'static str>,
) -> Result<(), D::Error> {
    struct NoKeys {
        table: &'static str,
        tag: &'static str,
        variant: &'static str,
        hint: fn(&str) -> Option<&'static str>,
    }
    impl<'de> serde::de::Visitor<'de> for NoKeys {
        type Value = ();
        fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
            write!(f, "no keys besides {}", self.tag)
        }
        fn visit_map<A: serde::de::MapAccess<'de>>(self, mut map: A) -> Result<(), A::Error> {
            let Some(key) = map.next_key::<String>()? else {
                return Ok(());
            };
            let NoKeys {
                table,
                tag,
                variant,
                hint,
            } = self;
            let what = hint(&key).unwrap_or("unknown field");
            Err(serde::de::Error::custom(format!(
                "{table}.{key}: {what} ({tag} = \"{variant}\" has no keys besides {tag})"
            )))
        }
    }
    d.deserialize_map(NoKeys {
        table,
        tag,
        variant,
        hint,
    })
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

#[cfg(test)]
mod tests {
    use super::*;

    fn material(volumetric: &str, kinetics: &str) -> Result<MaterialSpec, toml::de::Error> {
        toml::from_str(&format!(
            "volumetric = {volumetric}\n\
             networks = [ {{ kind = \"dynamic\", shear_kpa = 1.0, rate_per_s = 1.0, \
             kinetics = {kinetics} }} ]\n"
        ))
    }

    /// A key beside `kind = "incompressible"` or `law = "constant"` is an error naming the
    /// key, at the inline table (for `kinetics`, at the `networks` array it is in); the
    /// keyless variants still read and write as before.
    #[test]
    fn keyless_variants_reject_keys() {
        let ok = material("{ kind = \"incompressible\" }", "{ law = \"constant\" }").unwrap();
        assert_eq!(ok.volumetric, VolumetricSpec::Incompressible);
        assert_eq!(
            ok.networks[0],
            NetworkSpec::Dynamic {
                shear_kpa: 1.0,
                rate_per_s: 1.0,
                kinetics: Some(KineticsSpec::Constant),
            }
        );
        let text = toml::to_string(&ok).unwrap();
        assert_eq!(
            text,
            "[volumetric]\nkind = \"incompressible\"\n\n[[networks]]\nkind = \"dynamic\"\n\
             shear_kpa = 1.0\nrate_per_s = 1.0\n\n[networks.kinetics]\nlaw = \"constant\"\n"
        );
        assert_eq!(toml::from_str::<MaterialSpec>(&text).unwrap(), ok);
        let bell = material(
            "{ kind = \"compressible\", bulk_kpa = 5 }",
            "{ law = \"bell\", force_scale = 0.2 }",
        )
        .unwrap();
        assert_eq!(
            bell.volumetric,
            VolumetricSpec::Compressible {
                bulk_kpa: 5.0,
                energy: VolumetricEnergy::Quadratic,
            }
        );

        for (volumetric, kinetics, at, message) in [
            (
                "{ kind = \"incompressible\", bulk_kpa = 50 }",
                "{ law = \"constant\" }",
                "{ kind = \"incompressible\", bulk_kpa = 50 }",
                "volumetric.bulk_kpa: only kind = \"compressible\" takes a bulk modulus \
                 (kind = \"incompressible\" has no keys besides kind)",
            ),
            (
                "{ kind = \"incompressible\", energy = \"log_barrier\" }",
                "{ law = \"constant\" }",
                "{ kind = \"incompressible\", energy = \"log_barrier\" }",
                "volumetric.energy: only kind = \"compressible\" takes an energy \
                 (kind = \"incompressible\" has no keys besides kind)",
            ),
            (
                "{ kind = \"incompressible\", foo = 1 }",
                "{ law = \"constant\" }",
                "{ kind = \"incompressible\", foo = 1 }",
                "volumetric.foo: unknown field (kind = \"incompressible\" has no keys besides \
                 kind)",
            ),
            (
                "{ kind = \"incompressible\" }",
                "{ law = \"constant\", force_scale = 1 }",
                // inside a tagged table serde keeps no positions: the error is at the array
                "[ { kind = \"dynamic\", shear_kpa = 1.0, rate_per_s = 1.0, \
                 kinetics = { law = \"constant\", force_scale = 1 } } ]",
                "kinetics.force_scale: only law = \"bell\" takes a force scale \
                 (law = \"constant\" has no keys besides law)",
            ),
            (
                "{ kind = \"compressible\", bulk_kpa = 5, foo = 1 }",
                "{ law = \"constant\" }",
                "{ kind = \"compressible\", bulk_kpa = 5, foo = 1 }",
                "unknown field `foo`, expected `bulk_kpa` or `energy`",
            ),
        ] {
            let text = format!(
                "volumetric = {volumetric}\n\
                 networks = [ {{ kind = \"dynamic\", shear_kpa = 1.0, rate_per_s = 1.0, \
                 kinetics = {kinetics} }} ]\n"
            );
            let e = material(volumetric, kinetics).unwrap_err();
            assert_eq!(e.message(), message);
            assert_eq!(e.span().map(|s| &text[s]), Some(at), "{message}");
        }
    }
}
