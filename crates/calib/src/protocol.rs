//! The protocol of an indentation, shared by scenes and experiments: which indenter
//! ([`Indenter`] for an experiment's curve, [`IndenterSpec`] for a scene's `[indenter]`)
//! and the ramp-and-hold travel ([`ProtocolSpec`], a scene's `[protocol]`). A leaf module:
//! it depends on nothing else of this crate.

use serde::{Deserialize, Deserializer, Serialize};
use tnt_constitutive::spec::no_keys;

/// Radius of the paper's "sharp" indenter tip, um.
pub const SHARP_TIP_RADIUS_UM: f64 = 5.0;

/// Which indenter made a curve.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Indenter {
    /// Rigid flat plane.
    Flat,
    /// Rigid sphere of radius [`SHARP_TIP_RADIUS_UM`] (the paper's "sharp" tip).
    Sharp,
}

impl Indenter {
    /// The scene's indenter.
    pub fn spec(self) -> IndenterSpec {
        match self {
            Indenter::Flat => IndenterSpec::Flat,
            Indenter::Sharp => IndenterSpec::Sphere {
                radius_um: SHARP_TIP_RADIUS_UM,
            },
        }
    }

    /// The kind a calibration reads a curve of `spec` as: flat, or sharp for any sphere.
    pub fn of_spec(spec: &IndenterSpec) -> Self {
        match spec {
            IndenterSpec::Flat => Indenter::Flat,
            IndenterSpec::Sphere { .. } => Indenter::Sharp,
        }
    }

    /// `"flat"` or `"sharp"`.
    pub fn name(self) -> &'static str {
        match self {
            Indenter::Flat => "flat",
            Indenter::Sharp => "sharp",
        }
    }
}

impl std::str::FromStr for Indenter {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "flat" => Ok(Indenter::Flat),
            "sharp" | "sphere" => Ok(Indenter::Sharp),
            other => Err(format!("`{other}`: use \"flat\" or \"sharp\"")),
        }
    }
}

/// `[indenter]`. A key beside `kind = "flat"` is an error.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", from = "IndenterKeys")]
pub enum IndenterSpec {
    /// A rigid flat plane.
    Flat,
    /// A rigid sphere; the paper's "sharp" tip has radius 5 um (the default).
    Sphere {
        /// Radius, um (default 5).
        radius_um: f64,
    },
}

/// What [`IndenterSpec`] is read from: the same table, with the keys of the keyless variant
/// checked (serde ignores any key beside the tag of a unit variant).
#[derive(Deserialize)]
#[serde(
    rename = "IndenterSpec",
    tag = "kind",
    rename_all = "snake_case",
    deny_unknown_fields
)]
enum IndenterKeys {
    Flat(#[serde(deserialize_with = "flat_keys")] ()),
    Sphere {
        #[serde(default = "sharp_radius")]
        radius_um: f64,
    },
}

impl From<IndenterKeys> for IndenterSpec {
    fn from(keys: IndenterKeys) -> Self {
        match keys {
            IndenterKeys::Flat(()) => IndenterSpec::Flat,
            IndenterKeys::Sphere { radius_um } => IndenterSpec::Sphere { radius_um },
        }
    }
}

fn sharp_radius() -> f64 {
    SHARP_TIP_RADIUS_UM
}

fn flat_keys<'de, D: Deserializer<'de>>(d: D) -> std::result::Result<(), D::Error> {
    no_keys(d, "indenter", "kind", "flat", |key| {
        (key == "radius_um").then_some("only kind = \"sphere\" takes a radius")
    })
}

/// `[protocol]`: the indenter travels `depth_um` beyond first contact at `rate_um_per_s`,
/// then holds for `hold_s`; samples every `sample_dt_s` from first contact.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ProtocolSpec {
    /// Indentation depth beyond first contact, um.
    pub depth_um: f64,
    /// Indenter speed during the ramp, um/s.
    pub rate_um_per_s: f64,
    /// Hold at full depth, s (default 0).
    #[serde(default)]
    pub hold_s: f64,
    /// Sample interval, s (default 0.5).
    #[serde(default = "half_second")]
    pub sample_dt_s: f64,
}

fn half_second() -> f64 {
    0.5
}

impl ProtocolSpec {
    /// Duration of the ramp, s.
    pub fn ramp_s(&self) -> f64 {
        self.depth_um / self.rate_um_per_s
    }

    /// Total duration (ramp + hold), s.
    pub fn duration_s(&self) -> f64 {
        self.ramp_s() + self.hold_s
    }

    /// Number of samples: t = 0 and every multiple of `sample_dt_s` up to the end.
    pub fn sample_count(&self) -> usize {
        (self.duration_s() / self.sample_dt_s * (1.0 + 1e-12) + 1e-9).floor() as usize + 1
    }

    /// Indenter travel beyond first contact at time `t` (s), um.
    pub fn depth_at(&self, t: f64) -> f64 {
        (self.rate_um_per_s * t.max(0.0)).min(self.depth_um)
    }
}
