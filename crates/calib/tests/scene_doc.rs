//! `docs/scene.md`, kept honest: every fenced `toml` block is a scene that `oocyte simulate`
//! accepts (`Scene::from_file`, with a relative `mesh_file` beside it), the complete and
//! minimal examples are `Scene::default_oocyte(IndenterSpec::Flat)`, the tables' defaults and
//! presets are the code's, every key in a table is set in some example, and every key of the
//! complete example has a table row.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

use axifem::NewtonOptions;
use calib::scene::{
    ContactMethod, GeometrySpec, IndenterSpec, NetworkUpdateSpec, SHARP_TIP_RADIUS_UM, Scene,
    SolverSpec, SupportSpec,
};
use oocyte_geom::{MeshPreset, MeshSpec};

fn doc_path() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../docs/scene.md")
}

fn doc() -> String {
    std::fs::read_to_string(doc_path()).expect("docs/scene.md is readable")
}

/// A fenced block: its info string, the doc line of its opening fence, its text.
struct Block {
    info: String,
    line: usize,
    text: String,
}

impl Block {
    /// The name given by a first line `# scene: NAME`.
    fn name(&self) -> Option<&str> {
        self.text
            .lines()
            .next()
            .and_then(|l| l.strip_prefix("# scene:"))
            .map(str::trim)
    }
}

fn fenced_blocks(doc: &str) -> Vec<Block> {
    let mut blocks = Vec::new();
    let mut open: Option<Block> = None;
    for (i, line) in doc.lines().enumerate() {
        match open.take() {
            None => {
                if let Some(info) = line.trim_start().strip_prefix("```") {
                    open = Some(Block {
                        info: info.trim().to_string(),
                        line: i + 1,
                        text: String::new(),
                    });
                }
            }
            Some(mut b) => {
                if line.trim() == "```" {
                    blocks.push(b);
                } else {
                    b.text.push_str(line);
                    b.text.push('\n');
                    open = Some(b);
                }
            }
        }
    }
    assert!(
        open.is_none(),
        "docs/scene.md: a fenced block is not closed"
    );
    blocks
}

fn toml_blocks(doc: &str) -> Vec<Block> {
    fenced_blocks(doc)
        .into_iter()
        .filter(|b| b.info == "toml")
        .collect()
}

/// Reads a block the way `oocyte simulate` does: written to `scene.toml` in a fresh
/// directory that also holds `cell.msh` (the quarter oocyte fixture), then
/// `Scene::from_file`. Blocks without a mesh file are also read with `Scene::from_toml_str`,
/// which must agree.
fn load(block: &Block) -> calib::Result<Scene> {
    let dir = tempfile::tempdir().expect("temporary directory");
    let fixture = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../oocyte-geom/tests/fixtures/oocyte_quarter.msh");
    std::fs::copy(&fixture, dir.path().join("cell.msh")).expect("copy the mesh fixture");
    let path = dir.path().join("scene.toml");
    std::fs::write(&path, &block.text).expect("write the scene");
    let scene = Scene::from_file(&path)?;
    if !matches!(scene.geometry, GeometrySpec::Mesh { .. }) {
        let from_text = Scene::from_toml_str(&block.text, &path)?;
        assert_eq!(from_text, scene, "block at line {}", block.line);
    }
    Ok(scene)
}

fn named(name: &str) -> Scene {
    let doc = doc();
    let blocks = toml_blocks(&doc);
    let block = blocks
        .iter()
        .find(|b| b.name() == Some(name))
        .unwrap_or_else(|| panic!("docs/scene.md has no toml block `# scene: {name}`"));
    load(block).unwrap_or_else(|e| panic!("block `{name}` (line {}): {e}", block.line))
}

#[test]
fn every_toml_block_is_an_accepted_scene() {
    let doc = doc();
    let blocks = toml_blocks(&doc);
    assert!(
        blocks.len() >= 6,
        "expected at least 6 toml blocks, found {}",
        blocks.len()
    );
    let mut names = BTreeSet::new();
    for b in &blocks {
        if let Err(e) = load(b) {
            panic!("docs/scene.md, toml block at line {}: {e}", b.line);
        }
        if let Some(n) = b.name() {
            assert!(names.insert(n.to_string()), "block name `{n}` used twice");
        }
    }
    for required in ["complete", "minimal", "sharp"] {
        assert!(names.contains(required), "no `# scene: {required}` block");
    }
    // every indenter kind has an example
    let scenes: Vec<Scene> = blocks.iter().filter_map(|b| load(b).ok()).collect();
    assert!(scenes.iter().any(|s| s.indenter == IndenterSpec::Flat));
    assert!(
        scenes
            .iter()
            .any(|s| matches!(s.indenter, IndenterSpec::Sphere { .. }))
    );
}

/// The complete example sets every key to the value the code uses for the default oocyte.
#[test]
fn complete_example_is_the_default_oocyte() -> calib::Result<()> {
    let c = named("complete");
    let d = Scene::default_oocyte(IndenterSpec::Flat);
    assert_eq!(c.geometry, d.geometry);
    assert_eq!(c.indenter, d.indenter);
    assert_eq!(c.support, d.support);
    assert_eq!(c.protocol, d.protocol);
    assert_eq!(c.output, d.output);
    // materials: `kinetics = { law = "constant" }` is the omitted kinetics
    assert_eq!(c.materials.len(), d.materials.len());
    for (a, b) in c.materials.iter().zip(&d.materials) {
        assert_eq!(a.region, b.region);
        assert_eq!(a.volumetric, b.volumetric);
        let region = a.region.as_deref().expect("a region");
        assert_eq!(c.material(region)?, d.material(region)?, "region {region}");
    }
    // mesh: explicit keys at the balanced preset's values resolve to the same options
    assert_eq!(c.mesh.preset, d.mesh.preset);
    assert_eq!(c.mesh_options().ok(), d.mesh_options().ok());
    assert_eq!(
        c.mesh.resolve(75.0).ok(),
        Some(MeshPreset::Balanced.options())
    );
    // solver: the values in use
    assert_eq!(c.solver.contact, d.solver.contact);
    assert_eq!(
        c.solver.penalty_factor_in_use(),
        d.solver.penalty_factor_in_use()
    );
    assert_eq!(
        c.solver.penalty_factor,
        Some(SolverSpec::DEFAULT_PENALTY_FACTOR)
    );
    assert_eq!(
        c.solver.contact_tolerance_in_use(),
        d.solver.contact_tolerance_in_use()
    );
    assert_eq!(
        c.solver.ramp_rate_step_in_use(),
        d.solver.ramp_rate_step_in_use()
    );
    assert_eq!(
        c.solver.sampling.unwrap_or_default(),
        d.solver.sampling.unwrap_or_default()
    );
    assert_eq!(
        c.solver.sampling,
        Some(calib::scene::StepSampling::Interpolated)
    );
    assert_eq!(
        c.solver.step_tolerance_in_use(),
        d.solver.step_tolerance_in_use()
    );
    assert_eq!(
        c.solver.network_update,
        Some(NetworkUpdateSpec::Exponential)
    );
    assert_eq!(
        d.solver.network_update.unwrap_or_default(),
        NetworkUpdateSpec::Exponential
    );
    assert_eq!(
        c.solver.ramp_rate_step,
        Some(SolverSpec::DEFAULT_RAMP_RATE_STEP)
    );
    let newton_default = NewtonOptions::default().relative_tolerance;
    assert_eq!(d.solver.newton_tolerance, None);
    assert_eq!(c.solver.newton_tolerance, Some(newton_default));
    // the doc's warning: this [mesh] table turns the tip refinement off
    let mut sharp = c.clone();
    sharp.indenter = IndenterSpec::Sphere {
        radius_um: SHARP_TIP_RADIUS_UM,
    };
    let refined = Scene::default_oocyte(sharp.indenter).mesh_options().ok();
    assert_eq!(
        sharp.mesh_options().ok().map(|o| o.refine_radius_um),
        Some(0.0)
    );
    assert_ne!(sharp.mesh_options().ok(), refined);
    Ok(())
}

/// The minimal example (defaults omitted) is the default oocyte too.
#[test]
fn minimal_example_is_the_default_oocyte() {
    let mut m = named("minimal");
    let d = Scene::default_oocyte(IndenterSpec::Flat);
    // no [mesh]: preset unset, which is `balanced`
    assert_eq!(m.mesh, MeshSpec::default());
    assert_eq!(m.mesh_options().ok(), d.mesh_options().ok());
    m.mesh = d.mesh.clone();
    assert_eq!(m, d);
}

/// The sharp example: the omitted radius is the paper's 5 um tip, and the omitted [mesh]
/// gets the refinement the doc states (pole 0.75 um, zone 6 um, refine_growth 1.0).
#[test]
fn sharp_example_takes_the_documented_defaults() {
    let s = named("sharp");
    assert_eq!(
        s.indenter,
        IndenterSpec::Sphere {
            radius_um: SHARP_TIP_RADIUS_UM
        }
    );
    assert_eq!(SHARP_TIP_RADIUS_UM, 5.0);
    let o = s.mesh_options().expect("mesh options");
    assert!((o.size_at_pole_um - 0.75).abs() < 1e-12, "{o:?}");
    assert!((o.refine_radius_um - 6.0).abs() < 1e-12, "{o:?}");
    assert!((o.refine_growth - 1.0).abs() < 1e-12, "{o:?}");
    let plates = named("plates");
    assert_eq!(
        plates.solver.penalty_factor_in_use(),
        Some(SolverSpec::DEFAULT_AUGMENTED_FACTOR)
    );
    // `tip_size_fraction` refines the fast preset: h_tip = 0.2 x 5 um over the same zone,
    // the rest of the sizes the fast preset's
    let f = named("sharp-fast-tip")
        .mesh_options()
        .expect("mesh options");
    let fast = MeshPreset::Fast.options();
    assert!((f.size_at_pole_um - 1.0).abs() < 1e-12, "{f:?}");
    assert!((f.refine_radius_um - 6.0).abs() < 1e-12, "{f:?}");
    assert!((f.refine_growth - 1.0).abs() < 1e-12, "{f:?}");
    assert_eq!(
        (f.size_far_um, f.growth, f.zona_layers),
        (fast.size_far_um, fast.growth, fast.zona_layers)
    );
    // without the key the fast preset is not refined
    let mut plain = named("sharp-fast-tip");
    plain.mesh.tip_size_fraction = None;
    let p = plain.mesh_options().expect("mesh options");
    assert_eq!((p.size_at_pole_um, p.refine_radius_um), (2.5, 0.0), "{p:?}");
}

/// The rows of the key tables (header `| key | ...`): `section.key` paths with `[]` removed,
/// the section taken from the first `[name]` / `[[name]]` in backticks of the heading above,
/// and each row's cells.
fn documented_rows(doc: &str) -> Vec<(String, Vec<String>)> {
    let mut rows = Vec::new();
    let mut section: Option<String> = None;
    let mut in_key_table = false;
    let mut in_fence = false;
    for line in doc.lines() {
        if line.trim_start().starts_with("```") {
            in_fence = !in_fence;
            continue;
        }
        if in_fence {
            continue;
        }
        if line.starts_with('#') {
            section = line.split('`').nth(1).and_then(|s| {
                s.starts_with('[')
                    .then(|| s.trim_matches(|c| c == '[' || c == ']').to_string())
            });
            in_key_table = false;
            continue;
        }
        if !line.starts_with('|') {
            in_key_table = false;
            continue;
        }
        let cells: Vec<String> = line
            .trim()
            .trim_matches('|')
            .split('|')
            .map(|c| c.trim().to_string())
            .collect();
        if cells[0] == "key" {
            in_key_table = true;
            continue;
        }
        if !in_key_table || cells[0].starts_with("---") {
            continue;
        }
        let key = cells[0].trim_matches('`').replace("[]", "");
        let section = section
            .clone()
            .expect("a key table under a `[section]` heading");
        rows.push((format!("{section}.{key}"), cells));
    }
    rows
}

/// Every key path of a TOML value: tables and arrays of tables are walked (array elements
/// share their array's path). `all` gets every path, `leaves` those with a non-table value.
fn key_paths(
    value: &toml::Value,
    prefix: &str,
    all: &mut BTreeSet<String>,
    leaves: &mut BTreeSet<String>,
) {
    match value {
        toml::Value::Table(t) => {
            for (k, v) in t {
                let path = if prefix.is_empty() {
                    k.clone()
                } else {
                    format!("{prefix}.{k}")
                };
                all.insert(path.clone());
                key_paths(v, &path, all, leaves);
            }
        }
        toml::Value::Array(items) if items.iter().any(toml::Value::is_table) => {
            for item in items {
                key_paths(item, prefix, all, leaves);
            }
        }
        _ => {
            leaves.insert(prefix.to_string());
        }
    }
}

#[test]
fn tables_and_examples_name_the_same_keys() {
    let doc = doc();
    let rows = documented_rows(&doc);
    assert!(rows.len() >= 40, "only {} key rows", rows.len());
    let documented: BTreeSet<String> = rows.iter().map(|(p, _)| p.clone()).collect();
    assert_eq!(documented.len(), rows.len(), "a key has two rows");
    let (mut used, mut complete_leaves) = (BTreeSet::new(), BTreeSet::new());
    for b in toml_blocks(&doc) {
        let value: toml::Value = toml::from_str(&b.text).expect("toml");
        let mut leaves = BTreeSet::new();
        key_paths(&value, "", &mut used, &mut leaves);
        if b.name() == Some("complete") {
            complete_leaves = leaves;
        }
    }
    for key in &documented {
        assert!(
            used.contains(key),
            "`{key}` has a row but no example sets it"
        );
    }
    assert!(!complete_leaves.is_empty());
    for key in &complete_leaves {
        assert!(
            documented.contains(key),
            "`{key}` is in the complete example but has no row"
        );
    }
}

/// The first number in a row's default cell.
fn default_of(rows: &[(String, Vec<String>)], key: &str) -> f64 {
    let (_, cells) = rows
        .iter()
        .find(|(p, _)| p == key)
        .unwrap_or_else(|| panic!("no row for `{key}`"));
    let first = cells[3].split_whitespace().next().unwrap_or("");
    first
        .trim_matches(|c| c == '`' || c == ';' || c == ',')
        .parse()
        .unwrap_or_else(|_| panic!("`{key}`: default cell `{}` is not a number", cells[3]))
}

/// The numeric defaults in the tables are the code's (each checked on a scene that omits
/// the key, or the constant the code uses for it).
#[test]
fn table_defaults_are_the_code_defaults() {
    let doc = doc();
    let rows = documented_rows(&doc);
    let minimal = named("minimal");
    let sharp = named("sharp");
    let no_hold = Scene::from_toml_str(
        &doc_block_without(&doc, "minimal", "hold_s = 50.0"),
        Path::new("scene.toml"),
    )
    .expect("the minimal scene without hold_s");
    let balanced = MeshPreset::Balanced.options();
    let SupportSpec::Pipette { inner_radius_um } = minimal.support else {
        panic!("the minimal scene has a pipette");
    };
    let IndenterSpec::Sphere { radius_um: tip } = sharp.indenter else {
        panic!("the sharp scene has a sphere");
    };
    let newton = NewtonOptions::default().relative_tolerance;
    let solver = SolverSpec::default();
    let checks = [
        ("protocol.hold_s", no_hold.protocol.hold_s),
        ("protocol.sample_dt_s", minimal.protocol.sample_dt_s),
        ("support.inner_radius_um", inner_radius_um),
        ("indenter.radius_um", tip),
        ("mesh.order", f64::from(balanced.order)),
        ("mesh.refine_radius_um", balanced.refine_radius_um),
        ("mesh.refine_growth", balanced.refine_growth),
        ("mesh.far_cap_radius_um", balanced.far_cap_radius_um),
        ("mesh.top_cap_radius_um", balanced.top_cap_radius_um),
        (
            "solver.penalty_factor",
            SolverSpec {
                contact: ContactMethod::Penalty,
                ..solver
            }
            .penalty_factor_in_use()
            .unwrap_or(f64::NAN),
        ),
        (
            "solver.contact_tolerance_um",
            solver.contact_tolerance_in_use(),
        ),
        ("solver.newton_tolerance", newton),
        ("solver.ramp_rate_step", solver.ramp_rate_step_in_use()),
    ];
    for (key, code) in checks {
        assert_eq!(default_of(&rows, key), code, "default of `{key}`");
    }
    assert_eq!(no_hold.protocol.hold_s, 0.0);
    // the preset table (the preset-dependent [mesh] defaults)
    let mut presets = 0;
    for line in doc.lines().filter(|l| l.starts_with('|')) {
        let cells: Vec<&str> = line.trim_matches('|').split('|').map(str::trim).collect();
        let Ok(preset) = MeshPreset::from_name(cells[0]) else {
            continue;
        };
        let o = preset.options();
        let numbers: Vec<f64> = cells[1..5]
            .iter()
            .map(|c| c.parse().expect("a number"))
            .collect();
        assert_eq!(
            numbers,
            [
                o.size_at_pole_um,
                o.size_far_um,
                o.growth,
                o.zona_layers as f64
            ],
            "preset {}",
            cells[0]
        );
        assert_eq!(
            (o.refine_radius_um, o.refine_growth, o.order),
            (0.0, 1.15, 2)
        );
        presets += 1;
    }
    assert_eq!(presets, 3, "rows of the preset table");
}

/// `LINE:COLUMN` (1-based) of the first occurrence of `needle` in `text`.
fn position(text: &str, needle: &str) -> String {
    let before = &text[..text.find(needle).unwrap_or_else(|| panic!("{needle}"))];
    let line = before.matches('\n').count() + 1;
    let column = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
    format!("{line}:{column}")
}

/// The block `name` with the line `line` removed.
fn doc_block_without(doc: &str, name: &str, line: &str) -> String {
    let blocks = toml_blocks(doc);
    let block = blocks
        .iter()
        .find(|b| b.name() == Some(name))
        .expect("the block");
    assert!(block.text.lines().any(|l| l.trim() == line), "{line}");
    block
        .text
        .lines()
        .filter(|l| l.trim() != line)
        .map(|l| format!("{l}\n"))
        .collect()
}

/// What the doc says about unknown keys: rejected in every table and at the top level,
/// also beside a `kind` / `law` that selects a variant without keys ("Reading and checking"
/// in docs/scene.md quotes these messages).
#[test]
fn unknown_keys_behave_as_documented() {
    let doc = doc();
    let text = toml_blocks(&doc)
        .into_iter()
        .find(|b| b.name() == Some("complete"))
        .expect("the complete block")
        .text;
    let path = Path::new("scene.toml");
    let with = |from: &str, to: &str| {
        assert!(text.contains(from), "{from}");
        Scene::from_toml_str(&text.replacen(from, to, 1), path)
    };
    for (from, to) in [
        ("depth_um = 10.0", "depth_um = 10.0\nfoo = 1"),
        (
            "preset = \"balanced\"",
            "preset = \"balanced\"\ncore_block_fraction = 0.5",
        ),
        ("contact = \"lagrange\"", "contact = \"lagrange\"\nfoo = 1"),
        ("vtk = false", "vtk = false\nfoo = 1"),
        ("inner_radius_um = 20.0", "inner_radius_um = 20.0\nfoo = 1"),
        ("region = \"zona\"", "region = \"zona\"\nfoo = 1"),
        (
            "zona_thickness_um = 15.0",
            "zona_thickness_um = 15.0\nmesh_file = \"x.msh\"",
        ),
        ("[indenter]", "[foo]\nbar = 1\n\n[indenter]"),
    ] {
        match with(from, to) {
            Err(e) => assert!(e.to_string().contains("unknown field"), "{to}: {e}"),
            Ok(_) => panic!("accepted an unknown key: {to}"),
        }
    }
    // a `kind` / `law` without keys: the key and what to fix, at the table's position
    let indenter = position(&text, "[indenter]");
    let support = position(&text, "[support]");
    let volumetric = position(&text, "{ kind = \"incompressible\" }");
    // inside a `networks` entry, the array's position (serde keeps none in a tagged table)
    let kinetics = position(&text, "[\n  { kind = \"static\", shear_kpa = 1.3 },");
    for (from, to, expected) in [
        (
            "kind = \"flat\"",
            "kind = \"flat\"\nradius_um = 5.0",
            format!(
                "scene.toml:{indenter}: indenter.radius_um: only kind = \"sphere\" takes a \
                 radius (kind = \"flat\" has no keys besides kind)"
            ),
        ),
        (
            "kind = \"flat\"",
            "kind = \"flat\"\nfoo = 1",
            format!(
                "scene.toml:{indenter}: indenter.foo: unknown field (kind = \"flat\" has no \
                 keys besides kind)"
            ),
        ),
        (
            "kind = \"pipette\"",
            "kind = \"plate\"",
            format!(
                "scene.toml:{support}: support.inner_radius_um: only kind = \"pipette\" \
                 takes an inner radius (kind = \"plate\" has no keys besides kind)"
            ),
        ),
        (
            "kind = \"pipette\"",
            "kind = \"symmetry\"",
            format!(
                "scene.toml:{support}: support.inner_radius_um: only kind = \"pipette\" \
                 takes an inner radius (kind = \"symmetry\" has no keys besides kind)"
            ),
        ),
        (
            "volumetric = { kind = \"incompressible\" }",
            "volumetric = { kind = \"incompressible\", bulk_kpa = 50 }",
            format!(
                "scene.toml:{volumetric}: volumetric.bulk_kpa: only kind = \"compressible\" \
                 takes a bulk modulus (kind = \"incompressible\" has no keys besides kind)"
            ),
        ),
        (
            "volumetric = { kind = \"incompressible\" }",
            "volumetric = { kind = \"incompressible\", energy = \"quadratic\" }",
            format!(
                "scene.toml:{volumetric}: volumetric.energy: only kind = \"compressible\" \
                 takes an energy (kind = \"incompressible\" has no keys besides kind)"
            ),
        ),
        (
            "kinetics = { law = \"constant\" }",
            "kinetics = { law = \"constant\", force_scale = 1 }",
            format!(
                "scene.toml:{kinetics}: kinetics.force_scale: only law = \"bell\" takes a \
                 force scale (law = \"constant\" has no keys besides law)"
            ),
        ),
    ] {
        match with(from, to) {
            Err(e) => assert_eq!(e.to_string(), expected, "{to}"),
            Ok(_) => panic!("accepted a key beside a kind without keys: {to}"),
        }
    }
    // the messages quoted in the doc
    for quoted in [
        "indenter.radius_um: only kind = \"sphere\" takes a radius (kind = \"flat\" has no keys \
         besides kind)",
        "support.inner_radius_um: only kind = \"pipette\" takes an inner radius (kind = \
         \"plate\" has no keys besides kind)",
        "volumetric.bulk_kpa: only kind = \"compressible\" takes a bulk modulus (kind = \
         \"incompressible\" has no keys besides kind)",
        "kinetics.force_scale: only law = \"bell\" takes a force scale (law = \"constant\" \
         has no keys besides law)",
    ] {
        assert!(doc.contains(quoted), "docs/scene.md quotes `{quoted}`");
    }
    // types: an integer for a float, not a float for an integer
    with("radius_um = 75.0", "radius_um = 75").expect("an integer radius");
    assert!(with("zona_layers = 3", "zona_layers = 3.0").is_err());
}
