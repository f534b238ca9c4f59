//! The scene file (`oocyte simulate SCENE --out DIR`), as a typed, validated value.
//!
//! A scene declares what exists (docs/scene.md); the solver builds only what it
//! declares. Every section is checked by [`Scene::validate`]; errors name `section.key`.
//!
//! ```
//! use calib::scene::{IndenterSpec, Scene};
//! let scene = Scene::default_oocyte(IndenterSpec::Flat);
//! scene.validate()?;
//! let text = scene.to_toml()?;
//! let back = Scene::from_toml_str(&text, "scene.toml".as_ref())?;
//! assert_eq!(back, scene);
//! # Ok::<(), calib::Error>(())
//! ```

use std::path::{Path, PathBuf};

use oocyte_geom::{MeshOptions, MeshSpec};
use serde::{Deserialize, Deserializer, Serialize};
use tnt_constitutive::spec::{MaterialSpec, NetworkSpec, VolumetricSpec, no_keys};

use crate::error::{Error, Result, invalid};
use crate::files::{parse_toml, read_toml};
pub use crate::protocol::{IndenterSpec, ProtocolSpec, SHARP_TIP_RADIUS_UM};

/// The most samples a protocol may ask for (the solver takes at least one time step per
/// sample; the default protocol has 121).
pub const MAX_SAMPLES: usize = 20_000;

/// The longest ramp or hold, s.
pub const MAX_DURATION_S: f64 = 1e6;

/// The largest sphere indenter, in cell radii; larger ones are flat plates.
pub const MAX_SPHERE_OVER_CELL: f64 = 100.0;

/// Largest surface element size in the contact zone of a sphere indenter, over the tip
/// radius, for the `balanced` preset (0.75 um for the 5 um tip). See [`Scene::mesh_options`].
pub const TIP_SIZE_FRACTION_BALANCED: f64 = 0.15;

/// As [`TIP_SIZE_FRACTION_BALANCED`] for the `reference` preset: half of it.
pub const TIP_SIZE_FRACTION_REFERENCE: f64 = 0.075;

/// The contact-zone element size, as a fraction of a small sphere indenter's radius, that a
/// `[mesh]` table with this `preset` (None: `balanced`) and `tip_size_fraction` refines with
/// ([`Scene::mesh_options`]): the explicit fraction, else [`TIP_SIZE_FRACTION_BALANCED`] or
/// [`TIP_SIZE_FRACTION_REFERENCE`]; None for `fast` without one (no refinement).
pub fn tip_fraction_in_use(preset: Option<&str>, tip_size_fraction: Option<f64>) -> Option<f64> {
    tip_size_fraction.or(match preset.unwrap_or("balanced") {
        "balanced" => Some(TIP_SIZE_FRACTION_BALANCED),
        "reference" => Some(TIP_SIZE_FRACTION_REFERENCE),
        _ => None,
    })
}

/// Sphere indenters of radius up to this fraction of the cell radius get the contact-zone
/// refinement of [`Scene::mesh_options`] (the paper's 5 um tip on a 75 um cell: 0.067).
pub const SMALL_TIP_FRACTION: f64 = 0.2;

/// A whole scene file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scene {
    /// `[geometry]`: the cell.
    pub geometry: GeometrySpec,
    /// `[mesh]`: a preset or explicit sizes (default: the `balanced` preset).
    #[serde(default)]
    pub mesh: MeshSpec,
    /// `[[material]]`: one table per region.
    #[serde(rename = "material")]
    pub materials: Vec<MaterialSpec>,
    /// `[indenter]`: the rigid indenter moving along -z onto the top pole.
    pub indenter: IndenterSpec,
    /// `[support]`: how the far side of the cell is held.
    pub support: SupportSpec,
    /// `[protocol]`: ramp to a depth, then hold.
    pub protocol: ProtocolSpec,
    /// `[output]`: extra outputs (contours, VTK); none by default.
    #[serde(default)]
    pub output: OutputSpec,
    /// `[solver]`: numerical choices.
    #[serde(default)]
    pub solver: SolverSpec,
}

/// `[geometry]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum GeometrySpec {
    /// Zona pellucida shell (region `zona`) around a cytoplasm core (region `cytoplasm`).
    Oocyte {
        /// Outer radius R, um.
        radius_um: f64,
        /// Zona thickness h, um, `0 < h < R`.
        zona_thickness_um: f64,
    },
    /// One body (region `body`).
    Sphere {
        /// Radius R, um.
        radius_um: f64,
    },
    /// A Gmsh 2D mesh (`.msh` 4.1 ASCII, 9-node quads); physical groups name the regions.
    Mesh {
        /// Path of the mesh file, relative to the scene file's directory.
        mesh_file: PathBuf,
        /// Outer radius used to scale mesh presets and as the contour reference, um.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        radius_um: Option<f64>,
    },
}

/// `[support]`. A key beside `kind = "plate"` or `kind = "symmetry"` is an error.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", from = "SupportKeys")]
pub enum SupportSpec {
    /// Holding pipette: the outer surface within `inner_radius_um` of the axis at the far
    /// pole is clamped.
    Pipette {
        /// Pipette inner radius, um (default 20).
        inner_radius_um: f64,
    },
    /// A rigid frictionless plate touching the far pole.
    Plate,
    /// The plane z = 0 is a symmetry plane; the upper half is modelled (two-plate
    /// compression when the indenter is flat).
    Symmetry,
}

/// What [`SupportSpec`] is read from, as `protocol::IndenterKeys` is for the indenter.
#[derive(Deserialize)]
#[serde(
    rename = "SupportSpec",
    tag = "kind",
    rename_all = "snake_case",
    deny_unknown_fields
)]
enum SupportKeys {
    Pipette {
        #[serde(default = "pipette_radius")]
        inner_radius_um: f64,
    },
    Plate(#[serde(deserialize_with = "plate_keys")] ()),
    Symmetry(#[serde(deserialize_with = "symmetry_keys")] ()),
}

impl From<SupportKeys> for SupportSpec {
    fn from(keys: SupportKeys) -> Self {
        match keys {
            SupportKeys::Pipette { inner_radius_um } => SupportSpec::Pipette { inner_radius_um },
            SupportKeys::Plate(()) => SupportSpec::Plate,
            SupportKeys::Symmetry(()) => SupportSpec::Symmetry,
        }
    }
}

fn pipette_radius() -> f64 {
    20.0
}

fn pipette_keys(key: &str) -> Option<&'static str> {
    (key == "inner_radius_um").then_some("only kind = \"pipette\" takes an inner radius")
}

fn plate_keys<'de, D: Deserializer<'de>>(d: D) -> std::result::Result<(), D::Error> {
    no_keys(d, "support", "kind", "plate", pipette_keys)
}

fn symmetry_keys<'de, D: Deserializer<'de>>(d: D) -> std::result::Result<(), D::Error> {
    no_keys(d, "support", "kind", "symmetry", pipette_keys)
}

/// `[output]`.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct OutputSpec {
    /// Times (s) at which deformed contours (`outer`, `interface`) are written.
    pub contours_at_s: Vec<f64>,
    /// Write `*.vtu` fields for ParaView.
    pub vtk: bool,
}

/// Contact enforcement (`solver.contact`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ContactMethod {
    /// Exact Lagrange multipliers with an active set.
    #[default]
    Lagrange,
    /// Augmented Lagrangian (Uzawa) iterations.
    Augmented,
    /// Penalty.
    Penalty,
}

/// `[solver]`.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SolverSpec {
    /// Contact method (default `lagrange`).
    pub contact: ContactMethod,
    /// Penalty stiffness of the `penalty` and `augmented` methods as a multiple of
    /// `G_max / h` (dimensionless, > 0): `eps = penalty_factor x G_max / h` in kPa/um, with
    /// `G_max` the largest instantaneous shear modulus of the materials (kPa) and `h` the
    /// shortest side of the outer surface's elements (um). Default
    /// [`SolverSpec::DEFAULT_PENALTY_FACTOR`] (penalty) or
    /// [`SolverSpec::DEFAULT_AUGMENTED_FACTOR`] (augmented). Ignored by `lagrange`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub penalty_factor: Option<f64>,
    /// Largest penetration the `augmented` method accepts before it stops its multiplier
    /// updates, um (> 0; default [`SolverSpec::DEFAULT_CONTACT_TOLERANCE_UM`]).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub contact_tolerance_um: Option<f64>,
    /// Newton's relative tolerance: a step is converged when the largest free nodal residual
    /// is at most this times the largest nodal force (dimensionless, in (0, 1e-3]; default
    /// [`axifem::NewtonOptions`]'s 1e-8). 1e-12 changes the default scenes' forces by less
    /// than 1.1e-7 relative for 44-51 % more iterations; the `accuracy_cost` example
    /// measures the knob.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub newton_tolerance: Option<f64>,
    /// Largest `k_max dt` while the indenter moves: the time step of the ramp is capped at
    /// `ramp_rate_step / k_max`, with `k_max` (1/s) the fastest force-free detachment rate of
    /// the scene's materials (dimensionless, in (0, 100]; default
    /// [`SolverSpec::DEFAULT_RAMP_RATE_STEP`] with the exponential update,
    /// [`SolverSpec::DEFAULT_RAMP_RATE_STEP_SPLIT`] with the split one). The hold is not
    /// capped. The split update
    /// ([`NetworkUpdateSpec::Split`]) loses a network's viscous stress where it relaxes
    /// within a step: measured on the
    /// corner `g_zs 0.2, g_zd 0.05, k_z 2, kappa_z 200, g_c 1, k_c 10` of the default space
    /// (fast mesh, 10 um at 1 um/s, 1 s hold, samples every 0.5 s) against steps of
    /// 0.0125 s, the force at the ramp end is 15.7 % low uncapped (`k_c dt = 5`; 33 % at
    /// 1.5 um), 2.9 % at 2, 1.1 % at 1, 0.26 % at 0.5 (0.6 % in the hold), for 0.60, 0.72,
    /// 0.95 and 1.93 s of wall time; with [`NetworkUpdateSpec::Exponential`] 0.09 % low
    /// uncapped. Scenes whose `k_max` times the sample interval is at most this are run
    /// exactly as without the cap (the default oocyte: 1 1/s x 0.5 s).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub ramp_rate_step: Option<f64>,
    /// How the time steps meet the samples (default [`StepSampling::Interpolated`]).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub sampling: Option<StepSampling>,
    /// Step-size tolerance of [`StepSampling::Interpolated`]: the relative error with which
    /// each step's force is predicted from the steps before it (dimensionless, in
    /// (0, 0.1]; default [`SolverSpec::DEFAULT_STEP_TOLERANCE`]). Ignored by `stepped`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub step_tolerance: Option<f64>,
    /// How the constant-rate dynamic networks are updated over a step (default
    /// [`NetworkUpdateSpec::Exponential`]).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub network_update: Option<NetworkUpdateSpec>,
}

/// How the constant-rate dynamic networks are updated over a time step
/// (`solver.network_update`; `tnt_constitutive::NetworkUpdate`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum NetworkUpdateSpec {
    /// Strang splitting of the affine push and the kinetics: a network that relaxes within
    /// a step carries `h / sinh h` of its viscous stress (`h = k dt / 2`), which is why the
    /// ramp's step is capped at `ramp_rate_step / k_max`.
    Split,
    /// The pulled-back kinetics solved over the step: exact in the viscous limit, so the
    /// ramp's cap can be looser at the same accuracy (the `fast_kinetics` example measures
    /// both). The default: on 48 oocytes of the training space (`k_c` up to 8.6 1/s), flat
    /// and sharp, its ramp uncapped to `k_max dt = 4` is within 0.20 % of the peak of a
    /// finely stepped run where the split update at its cap of 0.5 is within 0.28 %, in
    /// 0.70 of the time.
    #[default]
    Exponential,
}

impl std::str::FromStr for NetworkUpdateSpec {
    type Err = String;
    /// `"split"` or `"exponential"`, the scene file's spelling.
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "split" => Ok(Self::Split),
            "exponential" => Ok(Self::Exponential),
            other => Err(format!("`{other}`: use \"split\" or \"exponential\"")),
        }
    }
}

impl From<NetworkUpdateSpec> for tnt_constitutive::NetworkUpdate {
    fn from(s: NetworkUpdateSpec) -> Self {
        match s {
            NetworkUpdateSpec::Split => Self::Split,
            NetworkUpdateSpec::Exponential => Self::Exponential,
        }
    }
}

/// How the time steps meet the sample times (`solver.sampling`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum StepSampling {
    /// The ramp steps onto its samples (capped by `ramp_rate_step`); the hold's steps are
    /// chosen by an error estimate and its samples interpolated from them (quadratic,
    /// [`axifem::dense`]).
    #[default]
    Interpolated,
    /// A step ends on every sample time.
    Stepped,
}

impl SolverSpec {
    /// Default `penalty_factor` of the `penalty` method: penetrations ~1e-3 of the element
    /// size, force errors of order 1e-4 to 1e-3 relative on the default oocyte.
    pub const DEFAULT_PENALTY_FACTOR: f64 = 1e3;
    /// Default `penalty_factor` of the `augmented` method (its multiplier updates, not the
    /// penalty, make it exact; a moderate penalty keeps the tangent well conditioned).
    pub const DEFAULT_AUGMENTED_FACTOR: f64 = 1e2;
    /// Default `contact_tolerance_um` of the `augmented` method, um.
    pub const DEFAULT_CONTACT_TOLERANCE_UM: f64 = 1e-9;
    /// Default `ramp_rate_step` of the exponential update (the default): a network faster
    /// than the samples still gets a step per quarter of its relaxation time, and the
    /// default oocyte (`k_c` = 1 1/s, samples every 0.5 s) is not capped.
    pub const DEFAULT_RAMP_RATE_STEP: f64 = 4.0;

    /// Default `ramp_rate_step` of the split update: its viscous stress is `h / sinh h` of
    /// the exact one (`h = k dt / 2`), 1 % low at 0.5.
    pub const DEFAULT_RAMP_RATE_STEP_SPLIT: f64 = 0.5;

    /// Default `step_tolerance`.
    pub const DEFAULT_STEP_TOLERANCE: f64 = 5e-3;

    /// The `step_tolerance` in use.
    pub fn step_tolerance_in_use(&self) -> f64 {
        self.step_tolerance.unwrap_or(Self::DEFAULT_STEP_TOLERANCE)
    }

    /// The `ramp_rate_step` in use: the scene's, or the default of its network update.
    pub fn ramp_rate_step_in_use(&self) -> f64 {
        self.ramp_rate_step
            .unwrap_or(match self.network_update.unwrap_or_default() {
                NetworkUpdateSpec::Exponential => Self::DEFAULT_RAMP_RATE_STEP,
                NetworkUpdateSpec::Split => Self::DEFAULT_RAMP_RATE_STEP_SPLIT,
            })
    }

    /// The penalty factor in use for the contact method (None for `lagrange`).
    pub fn penalty_factor_in_use(&self) -> Option<f64> {
        match self.contact {
            ContactMethod::Lagrange => None,
            ContactMethod::Penalty => {
                Some(self.penalty_factor.unwrap_or(Self::DEFAULT_PENALTY_FACTOR))
            }
            ContactMethod::Augmented => Some(
                self.penalty_factor
                    .unwrap_or(Self::DEFAULT_AUGMENTED_FACTOR),
            ),
        }
    }

    /// The augmented method's penetration tolerance in use, um.
    pub fn contact_tolerance_in_use(&self) -> f64 {
        self.contact_tolerance_um
            .unwrap_or(Self::DEFAULT_CONTACT_TOLERANCE_UM)
    }
}

fn check(key: &str, value: f64, ok: bool, requirement: &str) -> Result<()> {
    if value.is_finite() && ok {
        Ok(())
    } else {
        Err(invalid(key, value, requirement))
    }
}

impl Scene {
    /// Reads and validates a scene file. A relative `geometry.mesh_file` is resolved
    /// against the scene file's directory.
    pub fn from_file(path: &Path) -> Result<Scene> {
        let mut scene: Scene = read_toml(path)?;
        if let GeometrySpec::Mesh { mesh_file, .. } = &mut scene.geometry
            && mesh_file.is_relative()
            && let Some(dir) = path.parent()
        {
            *mesh_file = dir.join(&*mesh_file);
        }
        scene.validate()?;
        Ok(scene)
    }

    /// Parses and validates scene text; `path` names the file in error messages.
    pub fn from_toml_str(text: &str, path: &Path) -> Result<Scene> {
        let scene: Scene = parse_toml(text, path)?;
        scene.validate()?;
        Ok(scene)
    }

    /// The scene as TOML text.
    pub fn to_toml(&self) -> Result<String> {
        toml::to_string(self).map_err(|e| invalid("scene", "(serialization)", e.to_string()))
    }

    /// The default oocyte (docs/architecture.md): R = 75 um, zona 15 um (Table 2: g_zs = 1.3 kPa,
    /// g_zd = 0.51 kPa, k_z = 1/8.9 1/s, bulk modulus 50 kPa), a soft viscous incompressible
    /// cytoplasm (g_c = 0.1 kPa, k_c = 1 1/s), a 20 um pipette, 10 um at 1 um/s, 50 s hold,
    /// samples every 0.5 s, `balanced` mesh, exact contact.
    pub fn default_oocyte(indenter: IndenterSpec) -> Scene {
        Scene {
            geometry: GeometrySpec::Oocyte {
                radius_um: 75.0,
                zona_thickness_um: 15.0,
            },
            mesh: MeshSpec {
                preset: Some("balanced".into()),
                ..MeshSpec::default()
            },
            materials: vec![
                MaterialSpec {
                    region: Some("zona".into()),
                    volumetric: VolumetricSpec::Compressible {
                        bulk_kpa: 50.0,
                        energy: Default::default(),
                    },
                    networks: vec![
                        NetworkSpec::Static { shear_kpa: 1.3 },
                        NetworkSpec::Dynamic {
                            shear_kpa: 0.51,
                            rate_per_s: 1.0 / 8.9,
                            kinetics: None,
                        },
                    ],
                },
                MaterialSpec {
                    region: Some("cytoplasm".into()),
                    volumetric: VolumetricSpec::Incompressible,
                    networks: vec![NetworkSpec::Dynamic {
                        shear_kpa: 0.1,
                        rate_per_s: 1.0,
                        kinetics: None,
                    }],
                },
            ],
            indenter,
            support: SupportSpec::Pipette {
                inner_radius_um: 20.0,
            },
            protocol: ProtocolSpec {
                depth_um: 10.0,
                rate_um_per_s: 1.0,
                hold_s: 50.0,
                sample_dt_s: 0.5,
            },
            output: OutputSpec::default(),
            solver: SolverSpec::default(),
        }
    }

    /// Outer radius R (um), if the geometry declares one.
    pub fn radius_um(&self) -> Option<f64> {
        match self.geometry {
            GeometrySpec::Oocyte { radius_um, .. } | GeometrySpec::Sphere { radius_um } => {
                Some(radius_um)
            }
            GeometrySpec::Mesh { radius_um, .. } => radius_um,
        }
    }

    /// The mesh options this scene's cell is meshed with: `[mesh]` resolved for the cell
    /// radius ([`MeshSpec::resolve`]), the far-cap radius set to the pipette's inner radius,
    /// and, for a sphere indenter, the contact-zone refinement below.
    ///
    /// **Contact-zone refinement** (sphere indenter of radius `r_tip`; preset `balanced` or
    /// `reference`, default `balanced`, or any preset with `tip_size_fraction`): the contact radius grows to about `a_max = min(r_tip,
    /// sqrt(2 r_tip depth))`, and the force is exact to 1 % only if the surface elements in
    /// contact are small against the tip, so the outer surface gets a refined zone of extent
    /// `refine_radius_um = 1.2 a_max` (arc length from the top pole) with elements of at most
    /// `h_tip = f r_tip` (`f` = `[mesh] tip_size_fraction` if set, else
    /// [`TIP_SIZE_FRACTION_BALANCED`] or [`TIP_SIZE_FRACTION_REFERENCE`]):
    /// `size_at_pole_um = min(preset pole size, h_tip)`,
    /// and the sizes grow inside the zone only up to `h_tip` (`refine_growth = 1 + (h_tip -
    /// pole) / refine_radius_um`, at most the preset growth). Applied only when the preset's
    /// own grading is coarser than `h_tip` at the zone's edge, and only for a small tip,
    /// `r_tip <= `[`SMALL_TIP_FRACTION`]` R` (a larger tip's contact, like the flat punch's,
    /// is resolved by the preset's grading). The preset `fast` is refined only when the scene
    /// sets `tip_size_fraction` (unrefined, it is the datasets' mesh).
    ///
    /// **Explicit keys win**: a `[mesh]` key the scene sets is never changed. Setting
    /// `size_um` turns the refinement off; setting `size_at_pole_um`, `refine_radius_um` or
    /// `refine_growth` keeps that value and fills in only the others.
    pub fn mesh_options(&self) -> std::result::Result<MeshOptions, oocyte_geom::GeomError> {
        let radius = self.radius_um().unwrap_or(75.0);
        let mut o = self.mesh.resolve(radius)?;
        if let SupportSpec::Pipette { inner_radius_um } = self.support {
            o.far_cap_radius_um = inner_radius_um;
        }
        let Some(fraction) =
            tip_fraction_in_use(self.mesh.preset.as_deref(), self.mesh.tip_size_fraction)
        else {
            return Ok(o);
        };
        let IndenterSpec::Sphere { radius_um: tip } = self.indenter else {
            return Ok(o);
        };
        if self.mesh.size_um.is_some()
            || tip.is_nan()
            || tip <= 0.0
            || tip > SMALL_TIP_FRACTION * radius
        {
            return Ok(o);
        }
        let depth = self.protocol.depth_um.max(0.0);
        let zone = self
            .mesh
            .refine_radius_um
            .unwrap_or(1.2 * tip.min((2.0 * tip * depth).sqrt()));
        let h_tip = fraction * tip;
        if zone.is_nan() || zone <= 0.0 || o.size_at_pole_um + (o.growth - 1.0) * zone <= h_tip {
            // No contact or the preset is already fine enough over the zone.
            return Ok(o);
        }
        if self.mesh.size_at_pole_um.is_none() {
            o.size_at_pole_um = o.size_at_pole_um.min(h_tip);
        }
        o.refine_radius_um = zone;
        if self.mesh.refine_growth.is_none() {
            let g = 1.0 + ((h_tip - o.size_at_pole_um) / zone).max(0.0);
            o.refine_growth = g.min(o.growth);
        }
        o.validate()?;
        Ok(o)
    }

    /// The regions the geometry has, for generated geometries (`None` for a mesh file,
    /// whose regions are known once it is read).
    pub fn expected_regions(&self) -> Option<Vec<&'static str>> {
        match self.geometry {
            GeometrySpec::Oocyte { .. } => Some(vec!["zona", "cytoplasm"]),
            GeometrySpec::Sphere { .. } => Some(vec!["body"]),
            GeometrySpec::Mesh { .. } => None,
        }
    }

    /// Checks every section. Errors name `section.key` and the value. Besides the physical
    /// ranges, a scene is refused when it could not finish on one machine: more than
    /// [`MAX_SAMPLES`] samples, a ramp or hold longer than [`MAX_DURATION_S`], a mesh of more
    /// than [`oocyte_geom::MAX_NODES`] nodes, or a sphere indenter larger than
    /// [`MAX_SPHERE_OVER_CELL`] cell radii (a flat plate).
    pub fn validate(&self) -> Result<()> {
        // [geometry]
        match &self.geometry {
            GeometrySpec::Oocyte {
                radius_um,
                zona_thickness_um,
            } => {
                check(
                    "geometry.radius_um",
                    *radius_um,
                    *radius_um > 0.0,
                    "must be positive (um)",
                )?;
                check(
                    "geometry.zona_thickness_um",
                    *zona_thickness_um,
                    *zona_thickness_um > 0.0 && zona_thickness_um < radius_um,
                    &format!(
                        "must be positive and smaller than geometry.radius_um = {radius_um} (um)"
                    ),
                )?;
            }
            GeometrySpec::Sphere { radius_um } => {
                check(
                    "geometry.radius_um",
                    *radius_um,
                    *radius_um > 0.0,
                    "must be positive (um)",
                )?;
            }
            GeometrySpec::Mesh {
                mesh_file,
                radius_um,
            } => {
                if let Some(r) = radius_um {
                    check("geometry.radius_um", *r, *r > 0.0, "must be positive (um)")?;
                }
                if !mesh_file.is_file() {
                    return Err(invalid(
                        "geometry.mesh_file",
                        mesh_file.display(),
                        if mesh_file.exists() {
                            "is not a regular file: name a Gmsh .msh file"
                        } else {
                            "no such file (a relative path is taken from the scene file's directory)"
                        },
                    ));
                }
            }
        }
        let radius = self.radius_um();
        // [mesh]
        self.mesh_options().map_err(|source| Error::Geometry {
            context: "mesh".into(),
            source,
        })?;
        // [[material]]
        self.validate_materials()?;
        // [indenter]
        if let IndenterSpec::Sphere { radius_um } = self.indenter {
            // Beyond this the sphere is a flat plate to within round-off, and its gap
            // function (a difference of nearly equal numbers) loses every digit.
            let largest = MAX_SPHERE_OVER_CELL * radius.unwrap_or(100.0);
            check(
                "indenter.radius_um",
                radius_um,
                radius_um > 0.0 && radius_um <= largest,
                &format!(
                    "must be positive and at most {largest} um ({MAX_SPHERE_OVER_CELL} cell radii); \
                     a larger sphere is a flat plate: use [indenter] kind = \"flat\""
                ),
            )?;
        }
        // [support]
        if let SupportSpec::Pipette { inner_radius_um } = self.support {
            let ok = inner_radius_um > 0.0 && radius.is_none_or(|r| inner_radius_um < r);
            check(
                "support.inner_radius_um",
                inner_radius_um,
                ok,
                "must be positive and smaller than the cell radius (um)",
            )?;
        }
        // [protocol]
        let p = &self.protocol;
        let max_depth = match (self.support, radius) {
            (SupportSpec::Symmetry, Some(r)) => Some(r),
            (_, Some(r)) => Some(2.0 * r),
            (_, None) => None,
        };
        check(
            "protocol.depth_um",
            p.depth_um,
            p.depth_um > 0.0 && max_depth.is_none_or(|d| p.depth_um < d),
            &match max_depth {
                Some(d) => {
                    format!("must be positive and below {d} um (the cell's extent along the axis)")
                }
                None => "must be positive (um)".into(),
            },
        )?;
        check(
            "protocol.rate_um_per_s",
            p.rate_um_per_s,
            p.rate_um_per_s > 0.0 && p.depth_um / p.rate_um_per_s <= MAX_DURATION_S,
            &format!(
                "must be positive (um/s), and the ramp (depth_um / rate_um_per_s = {:.3e} s) \
                 at most {MAX_DURATION_S:e} s",
                p.depth_um / p.rate_um_per_s
            ),
        )?;
        check(
            "protocol.hold_s",
            p.hold_s,
            (0.0..=MAX_DURATION_S).contains(&p.hold_s),
            &format!("must be in [0, {MAX_DURATION_S:e}] s"),
        )?;
        check(
            "protocol.sample_dt_s",
            p.sample_dt_s,
            p.sample_dt_s > 0.0,
            "must be positive (s)",
        )?;
        let samples = p.duration_s() / p.sample_dt_s;
        if samples > MAX_SAMPLES as f64 {
            return Err(invalid(
                "protocol.sample_dt_s",
                p.sample_dt_s,
                format!(
                    "gives {samples:.3e} samples over the {} s protocol, more than {MAX_SAMPLES} \
                     (the solver takes at least one step per sample): use at least {:.3e} s",
                    p.duration_s(),
                    p.duration_s() / MAX_SAMPLES as f64
                ),
            ));
        }
        // [solver]
        if let Some(f) = self.solver.penalty_factor {
            check(
                "solver.penalty_factor",
                f,
                f > 0.0 && f <= 1e12,
                "must be positive and at most 1e12 (a multiple of G_max / h)",
            )?;
        }
        if let Some(tol) = self.solver.contact_tolerance_um {
            check(
                "solver.contact_tolerance_um",
                tol,
                tol > 0.0,
                "must be positive (um)",
            )?;
        }
        if let Some(tol) = self.solver.newton_tolerance {
            check(
                "solver.newton_tolerance",
                tol,
                tol > 0.0 && tol <= 1e-3,
                "must be in (0, 1e-3] (relative to the largest nodal force)",
            )?;
        }
        if let Some(theta) = self.solver.ramp_rate_step {
            check(
                "solver.ramp_rate_step",
                theta,
                theta > 0.0 && theta <= 100.0,
                "must be in (0, 100] (the largest detachment rate times the ramp's time step)",
            )?;
        }
        if let Some(tol) = self.solver.step_tolerance {
            check(
                "solver.step_tolerance",
                tol,
                tol > 0.0 && tol <= 0.1,
                "must be in (0, 0.1] (relative error of a step's predicted force)",
            )?;
        }
        // [output]
        for (i, &t) in self.output.contours_at_s.iter().enumerate() {
            check(
                &format!("output.contours_at_s[{i}]"),
                t,
                (0.0..=p.duration_s() * (1.0 + 1e-12)).contains(&t),
                &format!("must be within the protocol, 0 to {} s", p.duration_s()),
            )?;
        }
        Ok(())
    }

    fn validate_materials(&self) -> Result<()> {
        if self.materials.is_empty() {
            return Err(invalid(
                "material",
                "[]",
                "give one [[material]] table per region",
            ));
        }
        let expected = self.expected_regions();
        let mut seen: Vec<&str> = Vec::new();
        for (i, m) in self.materials.iter().enumerate() {
            let region = m.region.as_deref().ok_or_else(|| {
                invalid(
                    &format!("material[{i}].region"),
                    "(missing)",
                    match &expected {
                        Some(names) => format!("name the region: one of {names:?}"),
                        None => "name the region (a physical group of the mesh)".into(),
                    },
                )
            })?;
            if let Some(names) = &expected
                && !names.contains(&region)
            {
                return Err(invalid(
                    &format!("material[{i}].region"),
                    format!("\"{region}\""),
                    format!("this geometry has the regions {names:?}"),
                ));
            }
            if seen.contains(&region) {
                return Err(invalid(
                    &format!("material[{i}].region"),
                    format!("\"{region}\""),
                    "a region may have only one [[material]] table",
                ));
            }
            seen.push(region);
            m.to_material().map_err(|source| Error::Material {
                region: region.to_string(),
                source,
            })?;
        }
        if let Some(names) = &expected
            && let Some(missing) = names.iter().find(|n| !seen.contains(n))
        {
            return Err(invalid(
                "material",
                format!("regions {seen:?}"),
                format!("region \"{missing}\" has no [[material]] table"),
            ));
        }
        Ok(())
    }

    /// The material of a region, validated.
    pub fn material(&self, region: &str) -> Result<tnt_constitutive::Material> {
        let spec = self
            .materials
            .iter()
            .find(|m| m.region.as_deref() == Some(region))
            .ok_or_else(|| {
                invalid(
                    "material",
                    format!("\"{region}\""),
                    "no [[material]] table for this region",
                )
            })?;
        spec.to_material().map_err(|source| Error::Material {
            region: region.to_string(),
            source,
        })
    }
}
