//! What an experiment says about itself beyond its curve: the sidecar `<name>.toml`,
//! flags and image measurements ([`Metadata`], merged in that order), the cell's
//! [`Geometry`], and what the CSV's second column holds ([`DepthReference`]).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::error::ExperimentError;
use crate::protocol::Indenter;

/// The largest cell an experiment may describe, um (the largest oocytes, of amphibians, are
/// about 0.6 mm in radius; a human oocyte's is 50-60 um).
pub const MAX_CELL_RADIUS_UM: f64 = 5000.0;

/// What the second CSV column holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum DepthReference {
    /// From the header: `depth_um` is travel beyond contact, `position_um` is raw position.
    #[default]
    Auto,
    /// Travel beyond first contact (< 0 before contact).
    Contact,
    /// Raw indenter position (increasing towards the cell, any origin): contact is found
    /// from the force signal.
    Position,
}

/// Cell geometry, um.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Geometry {
    /// Outer radius R, um.
    pub radius_um: f64,
    /// Zona thickness h, um (0 < h < R).
    pub zona_thickness_um: f64,
}

impl Default for Geometry {
    /// The default oocyte (docs/architecture.md): R = 75 um, h = 15 um.
    fn default() -> Self {
        Geometry {
            radius_um: 75.0,
            zona_thickness_um: 15.0,
        }
    }
}

/// Metadata of an experiment: the sidecar TOML file's keys (all optional).
///
/// ```toml
/// radius_um = 75.0            # outer radius, um
/// zona_thickness_um = 15.0    # um
/// indenter = "flat"           # "flat" | "sharp"
/// depth = "auto"              # "auto" | "contact" | "position" (second column)
/// depth_um = 10.0             # protocol overrides (default: from the data)
/// rate_um_per_s = 1.0
/// hold_s = 50.0
/// sharp = "cell1_sharp.csv"   # a sharp curve of the same oocyte, fitted jointly
/// contours = "cell1_contours" # contour_<name>_t<time>.csv files of the main curve
/// [truth]                     # known parameters (synthetic data), reported beside the fit
/// g_zs = 1.3
/// ```
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Metadata {
    /// Outer radius, um.
    pub radius_um: Option<f64>,
    /// Zona thickness, um.
    pub zona_thickness_um: Option<f64>,
    /// Indenter of the main curve.
    pub indenter: Option<Indenter>,
    /// What the second column holds.
    pub depth: Option<DepthReference>,
    /// Indentation depth beyond contact, um.
    pub depth_um: Option<f64>,
    /// Ramp rate, um/s.
    pub rate_um_per_s: Option<f64>,
    /// Hold, s.
    pub hold_s: Option<f64>,
    /// A sharp-indenter curve of the same cell (path relative to the sidecar's directory).
    pub sharp: Option<PathBuf>,
    /// Known parameters (name -> value, kPa, 1/s), for synthetic experiments.
    pub truth: Option<BTreeMap<String, f64>>,
    /// A folder of deformed contours of the main curve, `contour_<name>_t<time>.csv` as
    /// `oocyte simulate` writes them (path relative to the sidecar's directory).
    pub contours: Option<PathBuf>,
}

impl Metadata {
    /// Reads `<csv without extension>.toml` if it exists (default metadata otherwise). A
    /// relative `sharp` path is resolved against the sidecar's directory.
    pub fn sidecar(csv: &Path) -> Result<Metadata, ExperimentError> {
        let path = csv.with_extension("toml");
        if !path.is_file() {
            return Ok(Metadata::default());
        }
        let mut m: Metadata = crate::files::read_toml(&path)?;
        for s in [&mut m.sharp, &mut m.contours].into_iter().flatten() {
            if s.is_relative()
                && let Some(dir) = path.parent()
            {
                *s = dir.join(&*s);
            }
        }
        Ok(m)
    }

    /// Geometry measured from a bright-field image (oocyte-geom's circle fits).
    pub fn from_image(image: &Path, pixel_size_um: f64) -> Result<Metadata, ExperimentError> {
        let m = oocyte_geom::measure_image(image, pixel_size_um).map_err(|source| {
            ExperimentError::Image {
                path: image.to_path_buf(),
                source,
            }
        })?;
        Ok(Metadata {
            radius_um: Some(m.outer_radius_um),
            zona_thickness_um: Some(m.zona_thickness_um),
            ..Metadata::default()
        })
    }

    /// `self` with every value `over` sets replacing its own.
    pub fn merge(&self, over: &Metadata) -> Metadata {
        Metadata {
            radius_um: over.radius_um.or(self.radius_um),
            zona_thickness_um: over.zona_thickness_um.or(self.zona_thickness_um),
            indenter: over.indenter.or(self.indenter),
            depth: over.depth.or(self.depth),
            depth_um: over.depth_um.or(self.depth_um),
            rate_um_per_s: over.rate_um_per_s.or(self.rate_um_per_s),
            hold_s: over.hold_s.or(self.hold_s),
            sharp: over.sharp.clone().or_else(|| self.sharp.clone()),
            truth: over.truth.clone().or_else(|| self.truth.clone()),
            contours: over.contours.clone().or_else(|| self.contours.clone()),
        }
    }

    /// The geometry (defaults filled in), validated: a radius in (0, [`MAX_CELL_RADIUS_UM`]]
    /// and a zona thinner than it.
    pub fn geometry(&self, origin: &str) -> Result<Geometry, ExperimentError> {
        let d = Geometry::default();
        let g = Geometry {
            radius_um: self.radius_um.unwrap_or(d.radius_um),
            zona_thickness_um: self.zona_thickness_um.unwrap_or(d.zona_thickness_um),
        };
        let bad = |key: &str, v: f64, req: &str| ExperimentError::Metadata {
            origin: origin.to_string(),
            key: key.into(),
            value: v.to_string(),
            requirement: req.into(),
        };
        if !(g.radius_um.is_finite() && g.radius_um > 0.0 && g.radius_um <= MAX_CELL_RADIUS_UM) {
            return Err(bad(
                "radius_um",
                g.radius_um,
                &format!("a positive radius in um, at most {MAX_CELL_RADIUS_UM} (5 mm)"),
            ));
        }
        if !(g.zona_thickness_um.is_finite()
            && g.zona_thickness_um > 0.0
            && g.zona_thickness_um < g.radius_um)
        {
            return Err(bad(
                "zona_thickness_um",
                g.zona_thickness_um,
                &format!(
                    "a positive thickness in um below the radius ({} um)",
                    g.radius_um
                ),
            ));
        }
        for (key, v) in [
            ("depth_um", self.depth_um),
            ("rate_um_per_s", self.rate_um_per_s),
        ] {
            if let Some(v) = v
                && !(v.is_finite() && v > 0.0)
            {
                return Err(bad(key, v, "a positive number"));
            }
        }
        if let Some(v) = self.hold_s
            && !(v.is_finite() && v >= 0.0)
        {
            return Err(bad("hold_s", v, "a non-negative number of seconds"));
        }
        Ok(g)
    }
}
