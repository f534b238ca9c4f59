//! Named parameters with bounds and scales, normalisation to [0, 1], the default oocyte space.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};

/// How a parameter is spread between its bounds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum Scale {
    /// u = (x - low) / (high - low).
    Linear,
    /// u = ln(x / low) / ln(high / low); needs low > 0. The default.
    #[default]
    Log,
}

/// One named parameter: bounds in physical units and a scale.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Parameter {
    /// Name, e.g. `g_zs` (docs/architecture.md lists the oocyte's).
    pub name: String,
    /// Lower bound, physical units.
    pub low: f64,
    /// Upper bound, physical units.
    pub high: f64,
    /// Scale of the normalisation and of uniform sampling (default log).
    #[serde(default)]
    pub scale: Scale,
    /// Unit, for reports only ("kPa", "1/s").
    #[serde(default)]
    pub unit: String,
    /// The scene keys the parameter sets (empty: the finite element side knows the name,
    /// e.g. the oocyte's six). This crate only carries and checks them; `calib::dataset`
    /// applies them.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub sets: Vec<SceneTarget>,
}

/// One scene key a parameter sets: the material of `region`, the `key` in it, and the factor
/// the parameter's value is multiplied by (ties: a factor 2 on a second target makes that
/// modulus twice the first). TOML: `sets = [{ region = "zona", key = "static.shear_kpa" },
/// { region = "cytoplasm", key = "static.shear_kpa", factor = 2.0 }]`.
///
/// Keys (read by `calib::dataset::apply_space`): `static.shear_kpa`, `dynamic.shear_kpa`,
/// `dynamic.rate_per_s`, `dynamic.force_scale` (Bell kinetics), and `bulk_kpa`; a network
/// index picks among several of a kind, `dynamic[1].rate_per_s` the second dynamic network
/// (default 0).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SceneTarget {
    /// Region of the scene's materials (`zona`, `cytoplasm`, `body`, a mesh file's group).
    pub region: String,
    /// The key in that material (see the type's docs).
    pub key: String,
    /// The parameter's value is multiplied by it (finite, > 0; default 1).
    #[serde(default = "unit_factor", skip_serializing_if = "is_unit_factor")]
    pub factor: f64,
}

fn unit_factor() -> f64 {
    1.0
}

fn is_unit_factor(f: &f64) -> bool {
    *f == 1.0
}

impl Parameter {
    /// A checked parameter: finite bounds, low < high, low > 0 on a log scale.
    pub fn try_new(name: &str, low: f64, high: f64, scale: Scale, unit: &str) -> Result<Self> {
        let p = Parameter {
            name: name.to_string(),
            low,
            high,
            scale,
            unit: unit.to_string(),
            sets: Vec::new(),
        };
        p.validate()?;
        Ok(p)
    }

    fn validate(&self) -> Result<()> {
        let log_ok = self.scale == Scale::Linear || self.low > 0.0;
        if !(self.low.is_finite() && self.high.is_finite() && self.low < self.high && log_ok) {
            return Err(Error::InvalidBounds {
                name: self.name.clone(),
                low: self.low,
                high: self.high,
                log_note: if self.scale == Scale::Log {
                    ", and low > 0 for a log scale"
                } else {
                    ""
                },
            });
        }
        for t in &self.sets {
            if t.region.is_empty() || t.key.is_empty() || !(t.factor.is_finite() && t.factor > 0.0)
            {
                return Err(Error::InvalidConfig {
                    what: "parameter space",
                    message: format!(
                        "parameter `{}`: sets {{ region = {:?}, key = {:?}, factor = {} }} needs a region, a key and a finite factor > 0",
                        self.name, t.region, t.key, t.factor
                    ),
                });
            }
        }
        Ok(())
    }

    /// Physical value to [0, 1]; errors outside the bounds (1e-9 relative slack).
    pub fn to_unit(&self, value: f64) -> Result<f64> {
        let slack = 1e-9 * (self.high - self.low).abs().max(self.high.abs());
        if !value.is_finite() || value < self.low - slack || value > self.high + slack {
            return Err(Error::OutOfBounds {
                name: self.name.clone(),
                value,
                low: self.low,
                high: self.high,
            });
        }
        Ok(self.to_unit_unchecked(value).clamp(0.0, 1.0))
    }

    /// Physical value to the normalised coordinate, without the bounds check (may leave [0, 1]).
    pub fn to_unit_unchecked(&self, value: f64) -> f64 {
        match self.scale {
            Scale::Linear => (value - self.low) / (self.high - self.low),
            Scale::Log => (value / self.low).ln() / (self.high / self.low).ln(),
        }
    }

    /// Normalised coordinate to the physical value; `u` is clamped to [0, 1].
    pub fn from_unit(&self, u: f64) -> f64 {
        let u = if u.is_nan() { 0.5 } else { u.clamp(0.0, 1.0) };
        match self.scale {
            Scale::Linear => self.low + u * (self.high - self.low),
            Scale::Log => {
                if u >= 1.0 {
                    self.high
                } else {
                    self.low * (self.high / self.low).powf(u)
                }
            }
        }
    }
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawSpace {
    parameters: Vec<Parameter>,
}

/// An ordered list of parameters; the order is the order of every vector in this crate.
///
/// TOML form (also inside a dataset spec as `[[space.parameters]]`):
/// ```toml
/// [[parameters]]
/// name = "g_zs"
/// low = 0.2
/// high = 8.0
/// scale = "log"    # or "linear"
/// unit = "kPa"
/// ```
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "RawSpace")]
pub struct ParameterSpace {
    parameters: Vec<Parameter>,
}

impl TryFrom<RawSpace> for ParameterSpace {
    type Error = Error;
    fn try_from(raw: RawSpace) -> Result<Self> {
        ParameterSpace::try_new(raw.parameters)
    }
}

impl ParameterSpace {
    /// A checked space: at least one parameter, unique names, valid bounds.
    pub fn try_new(parameters: Vec<Parameter>) -> Result<Self> {
        if parameters.is_empty() {
            return Err(Error::EmptySpace);
        }
        for (i, p) in parameters.iter().enumerate() {
            p.validate()?;
            if parameters[..i].iter().any(|q| q.name == p.name) {
                return Err(Error::DuplicateParameter(p.name.clone()));
            }
        }
        Ok(ParameterSpace { parameters })
    }

    /// The default oocyte training space (docs/architecture.md), all log-uniform:
    /// g_zs 0.2..8 kPa, g_zd 0.05..4 kPa, k_z 0.02..2 1/s, kappa_z 2..200 kPa,
    /// g_c 0.01..1 kPa, k_c 0.01..10 1/s.
    pub fn oocyte_default() -> Self {
        let p = |name: &str, low: f64, high: f64, unit: &str| Parameter {
            name: name.to_string(),
            low,
            high,
            scale: Scale::Log,
            unit: unit.to_string(),
            sets: Vec::new(),
        };
        ParameterSpace {
            parameters: vec![
                p("g_zs", 0.2, 8.0, "kPa"),
                p("g_zd", 0.05, 4.0, "kPa"),
                p("k_z", 0.02, 2.0, "1/s"),
                p("kappa_z", 2.0, 200.0, "kPa"),
                p("g_c", 0.01, 1.0, "kPa"),
                p("k_c", 0.01, 10.0, "1/s"),
            ],
        }
    }

    /// Parse the TOML form (see the type's docs).
    pub fn from_toml_str(text: &str) -> Result<Self> {
        toml::from_str(text).map_err(|e| crate::error::toml_error("parameter space", text, &e))
    }

    /// The TOML form.
    pub fn to_toml_string(&self) -> String {
        // Serialising plain numbers and strings cannot fail.
        toml::to_string(self).unwrap_or_default()
    }

    /// The parameters in order.
    pub fn parameters(&self) -> &[Parameter] {
        &self.parameters
    }

    /// Number of parameters.
    pub fn len(&self) -> usize {
        self.parameters.len()
    }

    /// Always false (a space has at least one parameter); for clippy's `len_without_is_empty`.
    pub fn is_empty(&self) -> bool {
        self.parameters.is_empty()
    }

    /// Names in order.
    pub fn names(&self) -> Vec<String> {
        self.parameters.iter().map(|p| p.name.clone()).collect()
    }

    /// Position of a parameter.
    pub fn index_of(&self, name: &str) -> Result<usize> {
        self.parameters
            .iter()
            .position(|p| p.name == name)
            .ok_or_else(|| Error::UnknownParameter {
                name: name.to_string(),
                known: self.names(),
            })
    }

    /// Physical values (len = `len()`) to normalised coordinates in [0, 1].
    pub fn normalise(&self, values: &[f64]) -> Result<Vec<f64>> {
        self.check_len("physical parameter vector", values.len())?;
        self.parameters
            .iter()
            .zip(values)
            .map(|(p, &v)| p.to_unit(v))
            .collect()
    }

    /// Normalised coordinates (clamped to [0, 1]) to physical values.
    pub fn denormalise(&self, unit: &[f64]) -> Result<Vec<f64>> {
        self.check_len("normalised parameter vector", unit.len())?;
        Ok(self
            .parameters
            .iter()
            .zip(unit)
            .map(|(p, &u)| p.from_unit(u))
            .collect())
    }

    /// Physical values (in order) of a name -> value map; every parameter must be present.
    pub fn values_from_map(&self, map: &BTreeMap<String, f64>) -> Result<Vec<f64>> {
        self.parameters
            .iter()
            .map(|p| {
                map.get(&p.name)
                    .copied()
                    .ok_or_else(|| Error::UnknownParameter {
                        name: p.name.clone(),
                        known: map.keys().cloned().collect(),
                    })
            })
            .collect()
    }

    /// A point with id `id` at physical `values` (checked against the bounds).
    pub fn point(&self, id: u64, values: &[f64]) -> Result<ParameterPoint> {
        self.normalise(values)?;
        Ok(ParameterPoint {
            id,
            values: self
                .parameters
                .iter()
                .zip(values)
                .map(|(p, &v)| (p.name.clone(), v))
                .collect(),
        })
    }

    fn check_len(&self, what: &str, got: usize) -> Result<()> {
        if got != self.len() {
            return Err(Error::WrongLength {
                what: what.to_string(),
                expected: self.len(),
                got,
            });
        }
        Ok(())
    }
}

/// One design point: an id (its index in the design) and physical parameter values by name.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ParameterPoint {
    /// Index of the point in its design (0-based); the sample id in `samples.jsonl`.
    pub id: u64,
    /// name -> value, physical units (kPa, 1/s).
    pub values: BTreeMap<String, f64>,
}

impl ParameterPoint {
    /// The value of `name`.
    pub fn get(&self, name: &str) -> Result<f64> {
        self.values
            .get(name)
            .copied()
            .ok_or_else(|| Error::UnknownParameter {
                name: name.to_string(),
                known: self.values.keys().cloned().collect(),
            })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn round_trip_normalisation_and_bounds() {
        let s = ParameterSpace::oocyte_default();
        let x = [1.3, 0.51, 1.0 / 8.9, 50.0, 0.1, 1.0];
        let u = s.normalise(&x).unwrap();
        assert!(u.iter().all(|&v| (0.0..=1.0).contains(&v)));
        // g_zs = 1.3 on log(0.2..8): ln(6.5)/ln(40)
        assert_relative_eq!(u[0], 6.5f64.ln() / 40f64.ln(), epsilon = 1e-14);
        let back = s.denormalise(&u).unwrap();
        for (a, b) in x.iter().zip(&back) {
            assert_relative_eq!(a, b, max_relative = 1e-12);
        }
        assert_relative_eq!(s.denormalise(&[0.0; 6]).unwrap()[3], 2.0);
        assert_relative_eq!(s.denormalise(&[1.0; 6]).unwrap()[3], 200.0);
        let lin = Parameter::try_new("x", -1.0, 3.0, Scale::Linear, "").unwrap();
        assert_relative_eq!(lin.to_unit(0.0).unwrap(), 0.25);
        assert_relative_eq!(lin.from_unit(0.75), 2.0);
    }

    #[test]
    fn errors_say_what_to_fix() {
        let e = Parameter::try_new("g", 0.0, 1.0, Scale::Log, "kPa").unwrap_err();
        assert_eq!(
            e.to_string(),
            "parameter `g`: need finite bounds with low < high, and low > 0 for a log scale (got low = 0, high = 1)"
        );
        let s = ParameterSpace::oocyte_default();
        let e = s.normalise(&[9.0, 0.5, 0.1, 50.0, 0.1, 1.0]).unwrap_err();
        assert_eq!(
            e.to_string(),
            "value 9 of `g_zs` is outside its bounds [0.2, 8] (or not finite)"
        );
        let e = s.normalise(&[1.0]).unwrap_err();
        assert_eq!(
            e.to_string(),
            "physical parameter vector: expected 6 values, got 1"
        );
        let e = ParameterSpace::from_toml_str("parameters = []").unwrap_err();
        assert!(e.to_string().contains("add at least one"), "{e}");
        let dup =
            "[[parameters]]\nname='a'\nlow=1\nhigh=2\n[[parameters]]\nname='a'\nlow=1\nhigh=2\n";
        let e = ParameterSpace::from_toml_str(dup).unwrap_err();
        assert!(e.to_string().contains("declared twice"), "{e}");
    }

    #[test]
    fn toml_round_trip() {
        let s = ParameterSpace::oocyte_default();
        let text = s.to_toml_string();
        assert!(text.contains("[[parameters]]"));
        let back = ParameterSpace::from_toml_str(&text).unwrap();
        assert_eq!(s, back);
        let lin = ParameterSpace::from_toml_str(
            "[[parameters]]\nname = 'd'\nlow = 5.0\nhigh = 20.0\nscale = 'linear'\nunit = 'um'\n",
        )
        .unwrap();
        assert_eq!(lin.parameters()[0].scale, Scale::Linear);
    }
}
