//! Models know their scene: a calibration models each curve on the scene file of the
//! history the network reads from it (`scene_<history>.toml` in the model directory), and
//! on the default oocyte without one.
//!
//! * the shipped models' scene files are the templates of the dataset specs they were
//!   trained on (with the split network update their sets were simulated with), and for
//!   the five demo experiments every curve's scene is the same with and without them (the
//!   scene files change nothing for the shipped models);
//! * a setting of a model's scene that is not a parameter (the pipette's inner radius)
//!   reaches the curve's scene and the simulated force, and a sphere template keeps its own
//!   geometry with the parameters written by the model's space;
//! * a directory without scene files, or a bare network, gets the default oocyte and a note;
//! * a scene file that does not parse, or is no valid scene, or does not fit its history,
//!   is a one-line `Error::ModelScene` naming the file.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use calib::calibrate::{
    CalibrationOptions, Model, ModelScenes, calibrate, curve_scene, load_model, model_curve_scene,
    template_curve_scene,
};
use calib::dataset::{
    Template, check_recorded_templates, record_templates, scene_file_name, template,
};
use calib::experiment::{Experiment, Indenter, Metadata};
use calib::scene::{GeometrySpec, IndenterSpec, SupportSpec};
use calib::surrogate::ParameterSpace;
use calib::tnt_constitutive::spec::{NetworkSpec, VolumetricSpec};
use calib::training::{dataset_templates, model_scenes, spec_model_scenes};
use calib::{Error, Scene, SimulationOptions, simulate};

fn repo(path: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../..")
        .join(path)
}

fn demo(i: usize) -> Experiment {
    let csv = repo(&format!("examples/experiments/oocyte{i}.csv"));
    Experiment::from_file(&csv, &Metadata::default()).unwrap()
}

/// The shipped model a demo experiment is calibrated with (as `oocyte demo` chooses).
fn demo_model(e: &Experiment) -> &'static str {
    if e.curve(Indenter::Sharp).is_some() {
        "models/oocyte-flat-sharp"
    } else {
        "models/oocyte-flat"
    }
}

/// A copy of a shipped model's network (model.json, model.safetensors) in a new directory,
/// without its scene files.
fn network_copy(model: &str) -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    for f in ["model.json", "model.safetensors"] {
        std::fs::copy(repo(model).join(f), dir.path().join(f)).unwrap();
    }
    dir
}

fn surrogate_only() -> CalibrationOptions {
    CalibrationOptions {
        surrogate_only: true,
        simulate_surrogate_only: false,
        ..CalibrationOptions::default()
    }
}

#[test]
fn shipped_scene_files_are_the_templates_of_the_models_specs() {
    for (model, specs) in [
        ("models/oocyte-flat", vec!["oocyte_flat_fast.toml"]),
        (
            "models/oocyte-flat-sharp",
            vec!["oocyte_flat_fast.toml", "oocyte_sharp_fast.toml"],
        ),
    ] {
        let m = load_model(&repo(model)).unwrap();
        let histories: Vec<&str> = m
            .card()
            .inputs
            .histories
            .iter()
            .map(|h| h.name.as_str())
            .collect();
        assert_eq!(
            m.scenes.histories().collect::<Vec<_>>(),
            histories,
            "{model}: a scene file per history"
        );
        let specs: Vec<PathBuf> = specs
            .iter()
            .map(|s| repo(&format!("examples/datasets/{s}")))
            .collect();
        // the shipped sets were simulated with the split update at its cap (the scene
        // files say so); the specs' templates default to the exponential one
        let as_trained = |mut scene: calib::Scene| {
            scene.solver.network_update = Some(calib::scene::NetworkUpdateSpec::Split);
            scene.solver.ramp_rate_step =
                Some(calib::scene::SolverSpec::DEFAULT_RAMP_RATE_STEP_SPLIT);
            scene
        };
        let expected = spec_model_scenes(&specs, m.card()).unwrap();
        assert_eq!(m.scenes.histories().count(), expected.histories().count());
        for h in histories {
            let e = expected.get(h).cloned().map(as_trained);
            assert_eq!(m.scenes.get(h), e.as_ref(), "{model}: {h}");
            // the datasets' templates themselves
            let t = template(h, &repo("examples/datasets")).unwrap();
            assert_eq!(m.scenes.get(h), Some(&as_trained(t.scene)), "{model}: {h}");
        }
    }
}

/// The refactor changes nothing for the shipped models: for every curve of the five demo
/// experiments (and of one on another cell), at two parameter points and two sets of
/// options, the scene built from the model's scene file equals the one built from the
/// default oocyte (a copy of the model without scene files, the bare network, and
/// `curve_scene` itself).
#[test]
fn demo_curve_scenes_are_the_same_with_and_without_the_model_scene_files() {
    let finer = CalibrationOptions {
        mesh_preset: "balanced".into(),
        sharp_mesh_preset: "reference".into(),
        sharp_tip_size_fraction: 0.3,
        sample_dt_s: 0.5,
        ramp_rate_step: Some(0.25),
        newton_tolerance: 1e-9,
        ..CalibrationOptions::default()
    };
    // the demo experiments, and oocyte1 on another cell (R = 60 um, zona 10 um)
    let other_cell = Metadata {
        radius_um: Some(60.0),
        zona_thickness_um: Some(10.0),
        ..Metadata::default()
    };
    let csv = repo("examples/experiments/oocyte1.csv");
    let experiments = (1..=5)
        .map(|i| (i, demo(i)))
        .chain([(6, Experiment::from_file(&csv, &other_cell).unwrap())]);
    let mut compared = 0;
    for (i, e) in experiments {
        let name = demo_model(&e);
        let with = load_model(&repo(name)).unwrap();
        let copy = network_copy(name);
        let without = load_model(copy.path()).unwrap();
        assert!(without.scenes.is_empty());
        let space = &with.card().space;
        let truth = e.truth.clone().unwrap();
        let corner: BTreeMap<String, f64> = space
            .parameters()
            .iter()
            .map(|p| (p.name.clone(), p.low))
            .collect();
        for c in &e.curves {
            let history = format!("{}:fast", c.indenter.name());
            assert!(
                with.scenes.get(&history).is_some(),
                "oocyte{i}: {name} has a scene for {history}"
            );
            for params in [&truth, &corner] {
                for opts in [&CalibrationOptions::default(), &finer] {
                    let from_file = model_curve_scene(&with, &e, c, params, opts).unwrap();
                    let default = curve_scene(&e, c, params, opts).unwrap();
                    assert_eq!(
                        default.solver.ramp_rate_step,
                        Some(opts.ramp_rate_step_in_use())
                    );
                    assert_eq!(default.solver.network_update, Some(opts.network_update));
                    assert_eq!(default.solver.newton_tolerance, Some(opts.newton_tolerance));
                    assert_eq!(from_file, default, "oocyte{i} {}", c.indenter.name());
                    assert_eq!(from_file.to_toml().unwrap(), default.to_toml().unwrap());
                    let no_files = model_curve_scene(&without, &e, c, params, opts).unwrap();
                    assert_eq!(no_files, default);
                    let bare = model_curve_scene(&with.network, &e, c, params, opts).unwrap();
                    assert_eq!(bare, default);
                    compared += 1;
                }
            }
        }
    }
    // 4 flat experiments, 2 flat + sharp: 8 curves, 2 points, 2 option sets
    assert_eq!(compared, 32);
}

#[test]
fn calibration_notes_say_when_the_default_oocyte_is_used() {
    let e = demo(1);
    let default_note = |notes: &[String]| {
        notes
            .iter()
            .find(|n| n.contains("default oocyte template"))
            .cloned()
    };
    let shipped = load_model(&repo("models/oocyte-flat")).unwrap();
    let cal = calibrate(&e, &shipped, &surrogate_only()).unwrap();
    assert_eq!(default_note(&cal.notes), None, "{:?}", cal.notes);

    let copy = network_copy("models/oocyte-flat");
    let older = load_model(copy.path()).unwrap();
    let cal_older = calibrate(&e, &older, &surrogate_only()).unwrap();
    let note = default_note(&cal_older.notes).unwrap();
    assert!(
        note.starts_with("flat curve: ") && note.contains("scene_flat_fast.toml"),
        "{note}"
    );
    // the surrogate does not read the scene
    assert_eq!(cal_older.posterior, cal.posterior);

    let cal_bare = calibrate(&e, &shipped.network, &surrogate_only()).unwrap();
    let note = default_note(&cal_bare.notes).unwrap();
    assert!(note.contains("load_model"), "{note}");

    // the training-range notes compare with the model's scene: the default oocyte's words
    let other_cell = Metadata {
        radius_um: Some(60.0),
        zona_thickness_um: Some(10.0),
        ..Metadata::default()
    };
    let e60 =
        Experiment::from_file(&repo("examples/experiments/oocyte1.csv"), &other_cell).unwrap();
    let cal = calibrate(&e60, &shipped, &surrogate_only()).unwrap();
    assert_eq!(
        cal.notes[0],
        "geometry R = 60.0 um, zona 10.0 um differs from the model's training oocyte (75, 15 um): the surrogate posterior is only a starting point"
    );

    // a flat + sharp experiment with the flat-only model: its sharp curve is not read
    let cal = calibrate(&demo(4), &shipped, &surrogate_only()).unwrap();
    let note = default_note(&cal.notes).unwrap();
    assert!(
        note.starts_with("sharp curve: ") && note.contains("reads no sharp curve"),
        "{note}"
    );
}

/// A model directory whose flat scene holds the cell with a 12 um pipette instead of 20 um.
fn model_with_pipette(inner_radius_um: f64) -> (tempfile::TempDir, Model) {
    let dir = network_copy("models/oocyte-flat");
    let mut scenes = ModelScenes::new();
    let mut scene = template("flat:fast", Path::new(".")).unwrap().scene;
    scene.support = SupportSpec::Pipette { inner_radius_um };
    scenes.insert("flat:fast", scene);
    scenes.write(dir.path()).unwrap();
    let model = load_model(dir.path()).unwrap();
    (dir, model)
}

#[test]
fn a_model_scene_setting_reaches_the_curve_scene_and_the_force() {
    let e = demo(1);
    let c = &e.curves[0];
    let truth = e.truth.clone().unwrap();
    let opts = CalibrationOptions::default();
    let (_dir, model) = model_with_pipette(12.0);
    let scene = model_curve_scene(&model, &e, c, &truth, &opts).unwrap();
    let mut expected = curve_scene(&e, c, &truth, &opts).unwrap();
    assert_eq!(
        expected.support,
        SupportSpec::Pipette {
            inner_radius_um: 20.0
        }
    );
    expected.support = SupportSpec::Pipette {
        inner_radius_um: 12.0,
    };
    assert_eq!(scene, expected, "only the pipette differs");
    // the finite element model uses it: the cell held on a smaller cap is softer
    let peak = |s: &Scene| {
        let r = simulate(s, &SimulationOptions::default()).unwrap();
        r.force.iter().map(|f| f.force_nn).fold(0.0, f64::max)
    };
    let (held_12, held_20) = (
        peak(&scene),
        peak(&curve_scene(&e, c, &truth, &opts).unwrap()),
    );
    assert!(
        (held_12 / held_20 - 1.0).abs() > 1e-3,
        "12 um: {held_12} nN, 20 um: {held_20} nN"
    );
    // and so does a calibration: its simulated curve is that scene's
    let with_sim = CalibrationOptions {
        simulate_surrogate_only: true,
        ..surrogate_only()
    };
    let shipped = load_model(&repo("models/oocyte-flat")).unwrap();
    let a = calibrate(&e, &model, &with_sim).unwrap();
    let b = calibrate(&e, &shipped, &with_sim).unwrap();
    assert_eq!(a.parameters, b.parameters, "the same surrogate estimate");
    let (fa, fb) = (&a.curves[0].fitted_nn, &b.curves[0].fitted_nn);
    assert_eq!(fa.len(), fb.len());
    assert!(fa.iter().zip(fb).any(|(x, y)| (x / y - 1.0).abs() > 1e-3));
}

/// A one-body sphere between two plates with a space over its own keys: the template's
/// geometry, support and indenter stay, the options and the curve set the mesh and the
/// protocol, and the parameters go where the space's `sets` say.
#[test]
fn a_sphere_template_keeps_its_geometry_and_takes_the_space() {
    let template = Scene::from_toml_str(
        r#"
[geometry]
kind = "sphere"
radius_um = 50.0
[mesh]
preset = "balanced"
size_far_um = 8.0
[[material]]
region = "body"
volumetric = { kind = "compressible", bulk_kpa = 10.0 }
networks = [ { kind = "static", shear_kpa = 1.0 } ]
[indenter]
kind = "flat"
[support]
kind = "symmetry"
[protocol]
depth_um = 2.0
rate_um_per_s = 1.0
hold_s = 0.0
sample_dt_s = 0.5
[output]
contours_at_s = [1.0]
"#,
        "sphere.toml".as_ref(),
    )
    .unwrap();
    let space = ParameterSpace::from_toml_str(
        r#"
[[parameters]]
name = "G"
low = 0.1
high = 10.0
sets = [{ region = "body", key = "static.shear_kpa" }]
[[parameters]]
name = "kappa"
low = 2.0
high = 50.0
sets = [{ region = "body", key = "bulk_kpa" }]
"#,
    )
    .unwrap();
    let e = demo(1);
    let c = &e.curves[0];
    let params = BTreeMap::from([("G".to_string(), 2.5), ("kappa".to_string(), 30.0)]);
    let opts = CalibrationOptions::default();
    let s = template_curve_scene(&template, &space, &e, c, &params, &opts).unwrap();
    assert_eq!(s.geometry, GeometrySpec::Sphere { radius_um: 50.0 });
    assert_eq!(s.support, SupportSpec::Symmetry);
    assert_eq!(s.mesh.preset.as_deref(), Some("fast"));
    assert_eq!(s.mesh.size_far_um, Some(8.0));
    assert_eq!(
        s.solver.ramp_rate_step,
        Some(calib::calibrate::FIT_RAMP_RATE_STEP)
    );
    assert_eq!(
        s.solver.network_update,
        Some(calib::calibrate::FIT_NETWORK_UPDATE)
    );
    let oocyte = curve_scene(&e, c, e.truth.as_ref().unwrap(), &opts).unwrap();
    assert_eq!(s.protocol, oocyte.protocol);
    assert!(s.output.contours_at_s.is_empty());
    let body = &s.materials[0];
    assert!(matches!(body.networks[0], NetworkSpec::Static { shear_kpa } if shear_kpa == 2.5));
    assert!(matches!(
        body.volumetric,
        VolumetricSpec::Compressible { bulk_kpa, .. } if bulk_kpa == 30.0
    ));
    // a sphere-indenter template for a flat curve is refused
    let mut sharp = template.clone();
    sharp.indenter = IndenterSpec::Sphere { radius_um: 5.0 };
    let err = template_curve_scene(&sharp, &space, &e, c, &params, &opts).unwrap_err();
    assert!(
        err.to_string().starts_with("indenter.kind = \"sphere\""),
        "{err}"
    );
}

/// Writes `text` as the flat scene of a copy of models/oocyte-flat and loads it.
fn load_with_scene(text: &str) -> (tempfile::TempDir, PathBuf, Error) {
    let dir = network_copy("models/oocyte-flat");
    let file = dir.path().join(scene_file_name("flat:fast"));
    std::fs::write(&file, text).unwrap();
    let err = load_model(dir.path()).unwrap_err();
    (dir, file, err)
}

#[test]
fn a_model_scene_file_that_does_not_parse_is_a_typed_error() {
    let shipped = std::fs::read_to_string(repo("models/oocyte-flat/scene_flat_fast.toml")).unwrap();
    let cases = [
        ("[geometry\nkind = \"oocyte\"\n".to_string(), ":1:"),
        (
            shipped.replace("depth_um = 10.0", "depth_um = -1.0"),
            "protocol.depth_um = -1",
        ),
        (
            shipped.replace("kind = \"flat\"", "kind = \"sphere\""),
            "the history `flat:fast` is read from flat curves",
        ),
    ];
    for (text, expect) in cases {
        let (_dir, file, err) = load_with_scene(&text);
        let Error::ModelScene {
            file: named,
            history,
            ..
        } = &err
        else {
            panic!("not a ModelScene error: {err:?}");
        };
        assert_eq!((named, history.as_str()), (&file, "flat:fast"));
        let msg = err.to_string();
        assert_eq!(msg.lines().count(), 1, "{msg}");
        assert!(
            msg.starts_with(&file.display().to_string()) && msg.contains(expect),
            "{msg} (expected `{expect}`)"
        );
        assert!(msg.contains("oocyte train"), "{msg}");
    }
}

/// A set's directory records its templates; training reads them from there (a scene file
/// template needs no longer be where the spec named it), refuses one it does not hold, and
/// gives the model the scene of each history its network reads.
#[test]
fn sets_record_their_templates_for_training() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(
        dir.path().join("spec.toml"),
        "templates = [\"flat:fast\", \"scenes/cell.toml\"]\ncount = 4\n",
    )
    .unwrap();
    let mut cell = template("flat:fast", Path::new(".")).unwrap().scene;
    cell.support = SupportSpec::Plate;
    let templates = vec![
        template("flat:fast", Path::new(".")).unwrap(),
        Template {
            name: "scenes/cell.toml".into(),
            scene: cell.clone(),
        },
    ];
    // not recorded: the scene file template cannot be found from the set's directory
    let err = dataset_templates(dir.path()).unwrap_err().to_string();
    assert!(
        err.contains("templates = \"scenes/cell.toml\"") && err.contains("scene_scenes_cell.toml"),
        "{err}"
    );
    record_templates(dir.path(), &templates).unwrap();
    assert!(dir.path().join("scene_scenes_cell.toml").is_file());
    let read = dataset_templates(dir.path()).unwrap();
    assert_eq!(read, templates);
    // recording again is a no-op; a changed template is refused
    record_templates(dir.path(), &templates).unwrap();
    let mut changed = templates.clone();
    changed[1].scene.support = SupportSpec::Symmetry;
    let err = check_recorded_templates(dir.path(), &changed)
        .unwrap_err()
        .to_string();
    assert!(err.contains("records another scene"), "{err}");
    // the model's scenes: those of the histories its network reads
    let m = load_model(&repo("models/oocyte-flat")).unwrap();
    let scenes = model_scenes(dir.path(), &read, m.card()).unwrap();
    assert_eq!(scenes.histories().collect::<Vec<_>>(), ["flat:fast"]);
    let err = model_scenes(dir.path(), &read[1..], m.card())
        .unwrap_err()
        .to_string();
    assert!(err.contains("history `flat:fast`"), "{err}");
}

/// An experiment that gives no geometry is calibrated on the model's cell when the model's
/// scene holds another cell than the default oocyte (`models/two-layer-contours`: R 50 um,
/// shell 10 um), and a note says so; one that gives its geometry keeps it, and the
/// training-range note says it differs from the model's.
#[test]
fn an_experiment_without_geometry_takes_the_models_cell() {
    let dir = tempfile::tempdir().unwrap();
    let scene = Scene::from_file(&repo("examples/datasets/two_layer62.toml")).unwrap();
    simulate(&scene, &SimulationOptions::default())
        .unwrap()
        .write(dir.path())
        .unwrap();
    let model = load_model(&repo("models/two-layer-contours")).unwrap();
    let csv = dir.path().join("force.csv");
    let meta = Metadata {
        contours: Some(dir.path().to_path_buf()),
        ..Metadata::default()
    };
    let differs = |notes: &[String]| {
        notes
            .iter()
            .any(|n| n.contains("differs from the model's training oocyte"))
    };
    let e = Experiment::from_file(&csv, &meta).unwrap();
    assert!(!e.geometry_given);
    assert_eq!(e.geometry.radius_um, 75.0);
    let cal = calibrate(&e, &model, &surrogate_only()).unwrap();
    assert!(
        cal.notes
            .iter()
            .any(|n| n
                .starts_with("no geometry given: the model's cell is used, R = 50 um, zona 10 um")),
        "{:?}",
        cal.notes
    );
    assert!(!differs(&cal.notes), "{:?}", cal.notes);
    let given = Metadata {
        radius_um: Some(75.0),
        ..meta
    };
    let e75 = Experiment::from_file(&csv, &given).unwrap();
    assert!(e75.geometry_given);
    let cal = calibrate(&e75, &model, &surrogate_only()).unwrap();
    assert!(differs(&cal.notes), "{:?}", cal.notes);
    assert!(
        !cal.notes.iter().any(|n| n.starts_with("no geometry given")),
        "{:?}",
        cal.notes
    );
}
