//! The finite element forward model of training sets: a parameter point of the oocyte space
//! applied to a scene template, simulated, and returned as [`surrogate::SampleOutputs`].
//!
//! Templates (the dataset spec's `templates`): `"flat"` and `"sharp"` are the default
//! oocyte with a flat or a 5 um spherical indenter; a suffix `:fast`, `:balanced` or
//! `:reference` picks the mesh preset (default `balanced`); anything else is a scene file
//! path (relative to the spec's directory), whose mesh preset the same suffix overrides
//! (`"flat40.toml:balanced"`: the pairs of a set of `"flat40.toml"` on a finer mesh).
//!
//! Parameters: a parameter of the space with `sets` ([`surrogate::SceneTarget`]) writes
//! each of its scene keys (region, network and key, times a factor: ties), so a space can
//! range over any scene: a one-body sphere's `G` and `kappa`, a two-layer sphere's rates.
//! Without `sets` the name must be one of the oocyte's (docs/architecture.md): `g_zs`,
//! `g_zd`, `k_z`, `kappa_z` (zona static and dynamic moduli, detachment rate, bulk modulus),
//! `g_c`, `k_c` (cytoplasm modulus and rate). A key a template lacks is an error.
//!
//! Records: a set's directory holds the scene of each of its templates
//! (`scene_<template>.toml`, [`scene_file_name`], [`record_templates`]), and a trained
//! model's directory the scene of each history its network reads ([`write_templates`]),
//! from which a calibration builds its finite element model of each curve.

use std::path::{Path, PathBuf};

use oocyte_geom::ContourKind;
use surrogate::{ContourSampling, ForceHistory, OutputRequest, ParameterPoint, SampleOutputs};
use tnt_constitutive::spec::{KineticsSpec, NetworkSpec, VolumetricSpec};

use crate::error::{Result, invalid};
use crate::scene::{IndenterSpec, SHARP_TIP_RADIUS_UM, Scene};
use crate::simulate::{SimulationOptions, simulate};

/// A resolved scene template.
#[derive(Debug, Clone, PartialEq)]
pub struct Template {
    /// The name in the spec.
    pub name: String,
    /// Its scene.
    pub scene: Scene,
}

/// Resolves a template name (see the module docs); `base` is the spec file's directory.
pub fn template(name: &str, base: &Path) -> Result<Template> {
    let (kind, preset) = name.split_once(':').unwrap_or((name, "balanced"));
    let mut scene = match kind {
        "flat" => Scene::default_oocyte(IndenterSpec::Flat),
        "sharp" => Scene::default_oocyte(IndenterSpec::Sphere {
            radius_um: SHARP_TIP_RADIUS_UM,
        }),
        path => {
            let p: PathBuf = base.join(path);
            if !p.is_file() {
                return Err(invalid(
                    "templates",
                    format!("\"{name}\""),
                    "use \"flat\" or \"sharp\" (optionally \":fast\", \":balanced\", \":reference\") or a scene file path (optionally with such a suffix)",
                ));
            }
            let mut scene = Scene::from_file(&p)?;
            if name.contains(':') {
                scene.mesh.preset = Some(preset.to_string());
                scene.validate()?;
            }
            return Ok(Template {
                name: name.to_string(),
                scene,
            });
        }
    };
    scene.mesh.preset = Some(preset.to_string());
    scene.validate()?;
    Ok(Template {
        name: name.to_string(),
        scene,
    })
}

/// The file a template's scene is recorded in ([`write_templates`], [`record_templates`]):
/// `scene_<name>.toml`,
/// the name without a trailing `.toml` and with every character other than an ASCII
/// letter, digit, `-` or `_` written as `_`.
///
/// ```
/// use calib::dataset::scene_file_name;
/// assert_eq!(scene_file_name("flat:fast"), "scene_flat_fast.toml");
/// assert_eq!(scene_file_name("scenes/sphere.toml"), "scene_scenes_sphere.toml");
/// ```
pub fn scene_file_name(template: &str) -> String {
    let stem = template.strip_suffix(".toml").unwrap_or(template);
    let safe: String = stem
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' || c == '_' {
                c
            } else {
                '_'
            }
        })
        .collect();
    format!("{SCENE_FILE_PREFIX}{safe}.toml")
}

/// What every recorded scene file's name starts with ([`scene_file_name`]).
pub const SCENE_FILE_PREFIX: &str = "scene_";

/// Writes each template's scene into `dir` (created if missing) as a scene file that
/// `oocyte simulate` reads, named by [`scene_file_name`], each written atomically over any
/// file of that name. A mesh geometry's file is copied beside it (the scene file's name
/// with `.msh`) and the written scene names that copy, so that the directory holds
/// everything its scenes read. Two templates whose names give one file name are an error,
/// and nothing is written. `oocyte train` writes the templates of the histories its
/// network reads into the model directory this way.
pub fn write_templates(dir: &Path, templates: &[Template]) -> Result<()> {
    store_templates(dir, templates, Store::Overwrite)
}

/// As [`write_templates`], for the directory of a set that may already hold a run: a
/// template whose file is there already must have been recorded with the same scene (else
/// the set's samples would come from two scenes), and is left as it is. What `oocyte
/// dataset` records in the set's directory when a run ends, for `oocyte train`.
pub fn record_templates(dir: &Path, templates: &[Template]) -> Result<()> {
    store_templates(dir, templates, Store::Record)
}

/// The check of [`record_templates`] alone, writing nothing: what `oocyte dataset` runs
/// before a run (a resumed run whose templates changed is refused).
pub fn check_recorded_templates(dir: &Path, templates: &[Template]) -> Result<()> {
    store_templates(dir, templates, Store::Check)
}

#[derive(Clone, Copy, PartialEq)]
enum Store {
    Overwrite,
    Record,
    Check,
}

fn store_templates(dir: &Path, templates: &[Template], how: Store) -> Result<()> {
    let mut files: Vec<(String, &Template)> = Vec::with_capacity(templates.len());
    for t in templates {
        let file = scene_file_name(&t.name);
        if let Some((_, other)) = files.iter().find(|(f, _)| *f == file) {
            return Err(invalid(
                "templates",
                format!("\"{}\", \"{}\"", other.name, t.name),
                format!("both would be recorded as {file}: rename one of the templates"),
            ));
        }
        files.push((file, t));
    }
    if how != Store::Check {
        crate::files::create_dir(dir)?;
    }
    for (file, t) in files {
        let mut scene = t.scene.clone();
        let mut mesh = None;
        if let crate::scene::GeometrySpec::Mesh { mesh_file, .. } = &mut scene.geometry {
            let copy = PathBuf::from(format!(
                "{}.msh",
                file.strip_suffix(".toml").unwrap_or(&file)
            ));
            let target = dir.join(&copy);
            let same = match (
                std::fs::canonicalize(&*mesh_file),
                std::fs::canonicalize(&target),
            ) {
                (Ok(a), Ok(b)) => a == b,
                _ => false,
            };
            if !same {
                let bytes =
                    std::fs::read(&*mesh_file).map_err(|source| crate::files::FileError::Read {
                        path: mesh_file.clone(),
                        source,
                    })?;
                mesh = Some((target, bytes));
            }
            *mesh_file = copy;
        }
        let text = format!(
            "# The scene template {:?} (before any parameter point is applied).\n{}",
            t.name,
            scene.to_toml()?
        );
        let path = dir.join(&file);
        if how != Store::Overwrite && path.exists() {
            let unchanged = std::fs::read(&path).is_ok_and(|b| b == text.as_bytes())
                && mesh
                    .as_ref()
                    .is_none_or(|(m, bytes)| std::fs::read(m).is_ok_and(|b| b == *bytes));
            if unchanged {
                continue;
            }
            return Err(invalid(
                "templates",
                format!("\"{}\"", t.name),
                format!(
                    "{} records another scene for this template: the set's samples would come from two scenes; restore the template, or use a new --out directory",
                    path.display()
                ),
            ));
        }
        if how == Store::Check {
            continue;
        }
        if let Some((m, bytes)) = &mesh {
            crate::files::write_atomic(m, bytes)?;
        }
        crate::files::write_atomic(&path, text.as_bytes())?;
    }
    Ok(())
}

/// The template `name` as [`write_templates`] recorded it in `dir`, if `dir` holds its
/// scene file; a recorded file that is not a valid scene is an error that names it.
pub fn recorded_template(dir: &Path, name: &str) -> Result<Option<Template>> {
    let file = dir.join(scene_file_name(name));
    if !file.exists() {
        return Ok(None);
    }
    Ok(Some(Template {
        name: name.to_string(),
        scene: Scene::from_file(&file)?,
    }))
}

/// Writes the parameters of `point` into a copy of `scene`, by the oocyte's names
/// (module docs); [`apply_space`] also reads a space's own scene keys.
pub fn apply(scene: &Scene, point: &ParameterPoint) -> std::result::Result<Scene, String> {
    apply_with(scene, point, |_| &[])
}

/// Writes the parameters of `point` into a copy of `scene`: a parameter of `space` with
/// scene targets (`sets`, [`surrogate::SceneTarget`]) sets each of them to its value times
/// the target's factor; one without sets goes by the oocyte's names, as [`apply`].
///
/// ```
/// use calib::dataset::apply_space;
/// use calib::scene::{GeometrySpec, IndenterSpec, Scene};
/// use calib::surrogate::{ParameterPoint, ParameterSpace};
/// use calib::tnt_constitutive::spec::NetworkSpec;
/// // a two-layer sphere (the oocyte's regions, core radius 0.8 R) with G_outer / G_core = 0.5
/// let mut scene = Scene::default_oocyte(IndenterSpec::Flat);
/// scene.geometry = GeometrySpec::Oocyte { radius_um: 75.0, zona_thickness_um: 15.0 };
/// let space = ParameterSpace::from_toml_str(r#"
///     [[parameters]]
///     name = "G1"
///     low = 0.1
///     high = 10.0
///     sets = [{ region = "zona", key = "static.shear_kpa" },
///             { region = "cytoplasm", key = "dynamic.shear_kpa", factor = 2.0 }]
///     [[parameters]]
///     name = "k1"
///     low = 0.01
///     high = 10.0
///     sets = [{ region = "zona", key = "dynamic.rate_per_s" }]
/// "#)?;
/// let point = space.point(0, &[1.5, 0.2])?;
/// let s = apply_space(&scene, &point, &space)?;
/// let zona = s.materials.iter().find(|m| m.region.as_deref() == Some("zona")).unwrap();
/// assert!(matches!(zona.networks[0], NetworkSpec::Static { shear_kpa } if shear_kpa == 1.5));
/// assert!(matches!(zona.networks[1], NetworkSpec::Dynamic { rate_per_s, .. } if rate_per_s == 0.2));
/// let core = s.materials.iter().find(|m| m.region.as_deref() == Some("cytoplasm")).unwrap();
/// assert!(matches!(core.networks[0], NetworkSpec::Dynamic { shear_kpa, .. } if shear_kpa == 3.0));
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
pub fn apply_space(
    scene: &Scene,
    point: &ParameterPoint,
    space: &surrogate::ParameterSpace,
) -> std::result::Result<Scene, String> {
    apply_with(scene, point, |name| {
        space
            .parameters()
            .iter()
            .find(|p| p.name == name)
            .map_or(&[][..], |p| p.sets.as_slice())
    })
}

/// [`apply_space`] with the scene targets of each parameter name given by `targets` (empty:
/// the oocyte's names).
fn apply_with<'a>(
    scene: &Scene,
    point: &ParameterPoint,
    targets: impl Fn(&str) -> &'a [surrogate::SceneTarget],
) -> std::result::Result<Scene, String> {
    let mut s = scene.clone();
    for (name, &value) in &point.values {
        let targets = targets(name);
        if targets.is_empty() {
            let (region, slot) = builtin(name)?;
            set(&mut s, name, region, slot, 0, value)?;
        }
        for t in targets {
            let (slot, index) = parse_key(name, &t.key)?;
            set(&mut s, name, &t.region, slot, index, value * t.factor)?;
        }
    }
    Ok(s)
}

/// The oocyte's parameter names.
fn builtin(name: &str) -> std::result::Result<(&'static str, Slot), String> {
    Ok(match name {
        "g_zs" => ("zona", Slot::Static),
        "g_zd" => ("zona", Slot::DynamicShear),
        "k_z" => ("zona", Slot::DynamicRate),
        "kappa_z" => ("zona", Slot::Bulk),
        "g_c" => ("cytoplasm", Slot::DynamicShear),
        "k_c" => ("cytoplasm", Slot::DynamicRate),
        other => {
            return Err(format!(
                "unknown parameter `{other}` (known: g_zs, g_zd, k_z, kappa_z, g_c, k_c; give \
                 another name its scene keys with `sets`)"
            ));
        }
    })
}

/// `static.shear_kpa`, `dynamic[1].rate_per_s`, `bulk_kpa`, ... (see
/// [`surrogate::SceneTarget`]): the slot and the index among the networks of its kind.
fn parse_key(name: &str, key: &str) -> std::result::Result<(Slot, usize), String> {
    let bad = || {
        format!(
            "parameter `{name}`: key \"{key}\" is not one of static.shear_kpa, \
             dynamic.shear_kpa, dynamic.rate_per_s, dynamic.force_scale, bulk_kpa (a network \
             index as in dynamic[1].rate_per_s)"
        )
    };
    if key == "bulk_kpa" {
        return Ok((Slot::Bulk, 0));
    }
    let (network, field) = key.split_once('.').ok_or_else(bad)?;
    let (kind, index) = match network.split_once('[') {
        Some((kind, rest)) => {
            let i = rest.strip_suffix(']').ok_or_else(bad)?;
            (kind, i.parse::<usize>().map_err(|_| bad())?)
        }
        None => (network, 0),
    };
    let slot = match (kind, field) {
        ("static", "shear_kpa") => Slot::Static,
        ("dynamic", "shear_kpa") => Slot::DynamicShear,
        ("dynamic", "rate_per_s") => Slot::DynamicRate,
        ("dynamic", "force_scale") => Slot::BellScale,
        _ => return Err(bad()),
    };
    Ok((slot, index))
}

/// Sets `slot` (the `index`-th network of its kind) of `region`'s material to `value`.
fn set(
    s: &mut Scene,
    name: &str,
    region: &str,
    slot: Slot,
    index: usize,
    value: f64,
) -> std::result::Result<(), String> {
    let m = s
        .materials
        .iter_mut()
        .find(|m| m.region.as_deref() == Some(region))
        .ok_or_else(|| format!("parameter `{name}`: the template has no region \"{region}\""))?;
    let done = match slot {
        Slot::Bulk => match &mut m.volumetric {
            VolumetricSpec::Compressible { bulk_kpa, .. } => {
                *bulk_kpa = value;
                true
            }
            VolumetricSpec::Incompressible => false,
        },
        Slot::Static => m
            .networks
            .iter_mut()
            .filter_map(|n| match n {
                NetworkSpec::Static { shear_kpa } => Some(shear_kpa),
                NetworkSpec::Dynamic { .. } => None,
            })
            .nth(index)
            .map(|v| *v = value)
            .is_some(),
        _ => m
            .networks
            .iter_mut()
            .filter(|n| matches!(n, NetworkSpec::Dynamic { .. }))
            .nth(index)
            .is_some_and(|n| match (slot, n) {
                (Slot::DynamicShear, NetworkSpec::Dynamic { shear_kpa, .. }) => {
                    *shear_kpa = value;
                    true
                }
                (Slot::DynamicRate, NetworkSpec::Dynamic { rate_per_s, .. }) => {
                    *rate_per_s = value;
                    true
                }
                (
                    Slot::BellScale,
                    NetworkSpec::Dynamic {
                        kinetics: Some(KineticsSpec::Bell { force_scale }),
                        ..
                    },
                ) => {
                    *force_scale = value;
                    true
                }
                _ => false,
            }),
    };
    if done {
        Ok(())
    } else {
        Err(format!(
            "parameter `{name}`: region \"{region}\" of the template has no {}",
            match slot {
                Slot::Bulk => "bulk modulus (its volumetric law is incompressible)".to_string(),
                Slot::Static => format!("static network number {}", index + 1),
                Slot::BellScale =>
                    format!("dynamic network number {} with Bell kinetics", index + 1),
                _ => format!("dynamic network number {}", index + 1),
            }
        ))
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Slot {
    Static,
    DynamicShear,
    DynamicRate,
    BellScale,
    Bulk,
}

/// The scene templates of a dataset spec, resolved (names relative to `base`, the spec
/// file's directory; see [`template`]) and checked against its space and outputs
/// ([`check_templates`]): what `oocyte dataset` and the Python package run.
pub fn spec_templates(spec: &surrogate::DatasetSpec, base: &Path) -> Result<Vec<Template>> {
    let templates: Vec<Template> = spec
        .templates
        .iter()
        .map(|t| template(t, base))
        .collect::<Result<_>>()?;
    check_templates(&templates, &spec.outputs, &spec.space)?;
    Ok(templates)
}

/// Checks, before a run, that every template takes the space's parameters and the requested
/// outputs: the space's lower and upper corners are applied to each template and the scenes
/// validated (a parameter a template lacks, a non-positive modulus, a contour time outside
/// the protocol). Without it such a spec would run every sample to a recorded failure.
pub fn check_templates(
    templates: &[Template],
    outputs: &OutputRequest,
    space: &surrogate::ParameterSpace,
) -> Result<()> {
    for (corner, pick) in [("lower", false), ("upper", true)] {
        let point = ParameterPoint {
            id: 0,
            values: space
                .parameters()
                .iter()
                .map(|p| (p.name.clone(), if pick { p.high } else { p.low }))
                .collect(),
        };
        for t in templates {
            let what = || format!("template \"{}\" at the space's {corner} corner", t.name);
            let mut scene =
                apply_space(&t.scene, &point, space).map_err(|e| invalid("space", what(), e))?;
            scene.output.contours_at_s = outputs.contours_at_s.clone();
            scene
                .validate()
                .map_err(|e| invalid("space", what(), e.to_string()))?;
        }
    }
    Ok(())
}

/// Rays of a contour's radial profile, and points of its arc-length sampling
/// ([`contour_profile`]).
pub const CONTOUR_RAYS: usize = 64;

/// The fixed-length vector a set records of a deformed contour (and the network reads).
/// [`ContourSampling::Radial`]: the distance (um) from the cell's centre (the origin) to the
/// contour along [`CONTOUR_RAYS`] rays evenly spaced from the top pole (polar angle 0) to
/// the polar angle of the contour's last point: pi for a whole cell (it ends on the axis at
/// the bottom pole), pi/2 for a half model on a symmetry plane (it ends on z = 0), its ends
/// first put on the axis (and on the plane). [`ContourSampling::ArcLength`]:
/// [`CONTOUR_RAYS`] points equally spaced in arc length from the top pole, `r0, z0, r1, z1,
/// ...` (um), for shapes the rays cannot read (a top pressed past the centre). Both are
/// [`oocyte_geom::ContourKind::features`].
pub fn contour_profile(
    points: &[[f64; 2]],
    sampling: ContourSampling,
) -> std::result::Result<Vec<f64>, oocyte_geom::GeomError> {
    use std::f64::consts::PI;
    match sampling {
        ContourSampling::Radial => {
            // the ends onto the axis (and a half model's onto its plane), so that a contour
            // traced from an image, its poles a little off, spans the same rays
            let mut p = points.to_vec();
            if let Some(first) = p.first_mut() {
                first[0] = 0.0;
            }
            let mut theta_max = PI;
            if let Some(last) = p.last_mut() {
                let angle = last[0].abs().atan2(last[1]);
                if angle > 0.75 * PI {
                    last[0] = 0.0;
                } else if (angle - 0.5 * PI).abs() < PI / 8.0 {
                    last[1] = 0.0;
                    theta_max = 0.5 * PI;
                } else {
                    theta_max = angle;
                }
            }
            ContourKind::Radial {
                n: CONTOUR_RAYS,
                theta_max_rad: theta_max,
            }
            .features(&p, [0.0, 0.0])
        }
        ContourSampling::ArcLength => {
            ContourKind::ArcLength { n: CONTOUR_RAYS }.features(points, [0.0, 0.0])
        }
    }
}

/// The key of a contour in a sample's outputs: `"<template>/<name>@<time>"` (time in s as
/// Rust prints an f64, e.g. `"flat40.toml/outer@40"`), with `#arc` appended for the
/// arc-length sampling.
pub fn contour_key(template: &str, name: &str, time_s: f64, sampling: ContourSampling) -> String {
    match sampling {
        ContourSampling::Radial => format!("{template}/{name}@{time_s}"),
        ContourSampling::ArcLength => format!("{template}/{name}@{time_s}#arc"),
    }
}

/// The template, contour name, time and sampling of a contour key ([`contour_key`]); None
/// if `key` is not one.
///
/// ```
/// use calib::dataset::{contour_key, parse_contour_key};
/// use calib::surrogate::ContourSampling;
/// for sampling in [ContourSampling::Radial, ContourSampling::ArcLength] {
///     let k = contour_key("flat40.toml", "interface", 90.0, sampling);
///     assert_eq!(parse_contour_key(&k), Some(("flat40.toml", "interface", 90.0, sampling)));
/// }
/// ```
pub fn parse_contour_key(key: &str) -> Option<(&str, &str, f64, ContourSampling)> {
    let (key, sampling) = match key.strip_suffix("#arc") {
        Some(k) => (k, ContourSampling::ArcLength),
        None => (key, ContourSampling::Radial),
    };
    let (template, rest) = key.rsplit_once('/')?;
    let (name, time) = rest.rsplit_once('@')?;
    Some((template, name, time.parse().ok()?, sampling))
}

/// The forward model of a dataset: every template simulated at the point's parameters
/// (applied by [`apply_space`] with the spec's `space`)
/// (single-threaded: datasets run one simulation per core). Force histories are keyed by
/// template name; contours `"<template>/<name>@<time>"` are radial profiles (64 rays from the
/// top pole, um) of the deformed surface around the cell centre.
pub fn forward(
    templates: &[Template],
    outputs: &OutputRequest,
    space: &surrogate::ParameterSpace,
    point: &ParameterPoint,
) -> std::result::Result<SampleOutputs, String> {
    let mut out = SampleOutputs::default();
    for t in templates {
        let mut scene = apply_space(&t.scene, point, space)?;
        scene.output.contours_at_s = outputs.contours_at_s.clone();
        let result = simulate(&scene, &SimulationOptions::default()).map_err(|e| e.to_string())?;
        if outputs.force {
            out.histories.insert(
                t.name.clone(),
                ForceHistory {
                    time_s: result.force.iter().map(|f| f.time_s).collect(),
                    force_nn: result.force.iter().map(|f| f.force_nn).collect(),
                },
            );
        }
        let names: Vec<String> = if outputs.contour_names.is_empty() {
            vec!["outer".into()]
        } else {
            outputs.contour_names.clone()
        };
        for c in result.contours.iter().filter(|c| names.contains(&c.name)) {
            out.contours.insert(
                contour_key(&t.name, &c.name, c.time_s, outputs.contour_sampling),
                contour_profile(&c.points, outputs.contour_sampling).map_err(|e| e.to_string())?,
            );
        }
    }
    Ok(out)
}
