//! `oocyte dataset` records the scene of each template in the set's directory, `oocyte
//! train` gives the model the scene of each history its network reads, and `oocyte
//! calibrate` models the curves on it: a network trained on a scene that is not the oocyte
//! (a one-body sphere between two plates, a space over its own keys) calibrates on that
//! scene.

use std::path::Path;
use std::process::Command;

use oocyte::calib::Scene;

fn oocyte(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_oocyte"))
        .args(args)
        .output()
        .expect("run oocyte")
}

fn ok(args: &[&str]) {
    let o = oocyte(args);
    assert!(
        o.status.success(),
        "oocyte {}: {}",
        args.join(" "),
        String::from_utf8_lossy(&o.stderr)
    );
}

/// A sphere of radius 50 um between two plates, pressed 2 um at 0.5 um/s and held 2 s.
fn sphere(g: f64, kappa: f64) -> String {
    format!(
        r#"
[geometry]
kind = "sphere"
radius_um = 50.0
[mesh]
preset = "fast"
[[material]]
region = "body"
volumetric = {{ kind = "compressible", bulk_kpa = {kappa:?} }}
networks = [ {{ kind = "static", shear_kpa = {g:?} }} ]
[indenter]
kind = "flat"
[support]
kind = "symmetry"
[protocol]
depth_um = 2.0
rate_um_per_s = 0.5
hold_s = 2.0
sample_dt_s = 0.5
"#
    )
}

/// A set spec over the sphere's `G` (0.5-5 kPa) and `kappa` (`kappa` kPa), with `outputs`
/// (TOML, may be empty).
fn sphere_spec(count: usize, seed: u64, kappa: [f64; 2], outputs: &str) -> String {
    format!(
        r#"
templates = ["sphere.toml"]
count = {count}
seed = {seed}
{outputs}
[[space.parameters]]
name = "G"
low = 0.5
high = 5.0
unit = "kPa"
sets = [{{ region = "body", key = "static.shear_kpa" }}]
[[space.parameters]]
name = "kappa"
low = {:?}
high = {:?}
unit = "kPa"
sets = [{{ region = "body", key = "bulk_kpa" }}]
"#,
        kappa[0], kappa[1]
    )
}

/// `DIR/calibration.json`.
fn calibration(dir: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("calibration.json")).unwrap()).unwrap()
}

fn path(p: &Path) -> &str {
    p.to_str().unwrap()
}

#[test]
fn a_model_trained_on_a_sphere_calibrates_on_the_sphere() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::write(d.join("sphere.toml"), sphere(1.0, 10.0)).unwrap();
    std::fs::write(d.join("spec.toml"), sphere_spec(24, 3, [5.0, 50.0], "")).unwrap();
    let (data, model) = (d.join("data"), d.join("model"));
    ok(&[
        "dataset",
        path(&d.join("spec.toml")),
        "--out",
        path(&data),
        "--threads",
        "2",
    ]);
    let template = Scene::from_file(&d.join("sphere.toml")).unwrap();
    let recorded = data.join("scene_sphere.toml");
    assert_eq!(Scene::from_file(&recorded).unwrap(), template);
    // training reads the recorded scene, not the spec's file
    std::fs::remove_file(d.join("sphere.toml")).unwrap();
    ok(&[
        "train",
        path(&data),
        "--out",
        path(&model),
        "--measurement",
        "none",
    ]);
    assert_eq!(
        Scene::from_file(&model.join("scene_sphere.toml")).unwrap(),
        template
    );
    // an experiment of the same sphere at G = 2 kPa, kappa = 20 kPa
    std::fs::write(d.join("truth.toml"), sphere(2.0, 20.0)).unwrap();
    ok(&[
        "simulate",
        path(&d.join("truth.toml")),
        "--out",
        path(&d.join("truth")),
    ]);
    let exp = d.join("sphere2.csv");
    std::fs::copy(d.join("truth/force.csv"), &exp).unwrap();
    let out = d.join("cal");
    ok(&[
        "calibrate",
        path(&exp),
        "--model",
        path(&model),
        "--out",
        path(&out),
    ]);
    let cal = calibration(&out);
    let g = cal["parameters"]["G"].as_f64().unwrap();
    assert!((g / 2.0 - 1.0).abs() < 0.05, "G = {g} kPa (truth 2): {cal}");
    // the model's scene, not the default oocyte, and its protocol is the training one
    let notes = cal["notes"].as_array().unwrap();
    assert!(
        notes.iter().all(|n| {
            let n = n.as_str().unwrap();
            !n.contains("default oocyte") && !n.contains("training protocol")
        }),
        "{notes:?}"
    );
}

/// A sphere between plates pressed 10 um (at 1 um/s, held 2 s) with its outer contour at the
/// end of the ramp: the set records the contour, `oocyte train --contours` reads it, and
/// `oocyte calibrate --contours DIR` feeds the network the contour file `oocyte simulate`
/// wrote; without the folder the calibration says which file is missing.
#[test]
fn a_model_trained_with_contours_reads_the_contour_files() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let scene = |g: f64, kappa: f64| {
        sphere(g, kappa)
            .replace("depth_um = 2.0", "depth_um = 10.0")
            .replace("rate_um_per_s = 0.5", "rate_um_per_s = 1.0")
            + "[output]\ncontours_at_s = [10.0]\n"
    };
    std::fs::write(d.join("sphere.toml"), scene(1.0, 10.0)).unwrap();
    let outputs = "[outputs]\nforce = true\ncontours_at_s = [10.0]\n";
    std::fs::write(
        d.join("spec.toml"),
        sphere_spec(32, 5, [1.0, 100.0], outputs),
    )
    .unwrap();
    let (data, model) = (d.join("data"), d.join("model"));
    ok(&[
        "dataset",
        path(&d.join("spec.toml")),
        "--out",
        path(&data),
        "--threads",
        "2",
    ]);
    ok(&["train", path(&data), "--out", path(&model), "--contours"]);
    // the same set without its contours: --contours is refused, and nothing is written
    let bare = d.join("bare");
    std::fs::create_dir_all(&bare).unwrap();
    for f in ["spec.toml", "scene_sphere.toml"] {
        std::fs::copy(data.join(f), bare.join(f)).unwrap();
    }
    let lines: Vec<String> = std::fs::read_to_string(data.join("samples.jsonl"))
        .unwrap()
        .lines()
        .map(|l| {
            let mut v: serde_json::Value = serde_json::from_str(l).unwrap();
            if let Some(o) = v["outputs"].as_object_mut() {
                o.remove("contours");
            }
            v.to_string()
        })
        .collect();
    std::fs::write(bare.join("samples.jsonl"), lines.join("\n") + "\n").unwrap();
    let refused = d.join("refused");
    let o = oocyte(&["train", path(&bare), "--out", path(&refused), "--contours"]);
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("no contours") && err.contains("contours_at_s"),
        "{err}"
    );
    assert!(!refused.exists());
    let card: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(model.join("model.json")).unwrap()).unwrap();
    let contours = card["inputs"]["contours"].as_array().unwrap();
    assert_eq!(contours.len(), 1, "{contours:?}");
    assert_eq!(contours[0]["name"], "sphere.toml/outer@10");
    assert_eq!(contours[0]["len"], 64);
    let mm = &card["measurement"]["contour_noise_um"];
    assert_eq!(mm[0].as_f64(), Some(0.0), "{mm}");
    assert_eq!(mm[1].as_f64(), Some(0.6), "{mm}");
    // an experiment at G = 2 kPa, kappa = 5 kPa: force and contour as simulate writes them
    std::fs::write(d.join("truth.toml"), scene(2.0, 5.0)).unwrap();
    let truth = d.join("truth");
    ok(&[
        "simulate",
        path(&d.join("truth.toml")),
        "--out",
        path(&truth),
    ]);
    assert!(truth.join("contour_outer_t10.csv").is_file());
    let exp = d.join("sphere2.csv");
    std::fs::copy(truth.join("force.csv"), &exp).unwrap();
    let plain = d.join("plain");
    let o = oocyte(&[
        "calibrate",
        path(&exp),
        "--model",
        path(&model),
        "--surrogate-only",
        "--out",
        path(&plain),
    ]);
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("contour_outer_t10.csv") && err.contains("--contours"),
        "{err}"
    );
    assert!(
        !plain.exists(),
        "a failed calibration wrote {}",
        plain.display()
    );
    let out = d.join("cal");
    ok(&[
        "calibrate",
        path(&exp),
        "--model",
        path(&model),
        "--surrogate-only",
        "--contours",
        path(&truth),
        "--out",
        path(&out),
    ]);
    let cal = calibration(&out);
    // a network of 32 samples: its intervals hold the truth (the refinement below pins it)
    for (name, truth) in [("G", 2.0), ("kappa", 5.0)] {
        let p = &cal["posterior"][name];
        let (lo, hi) = (p["q05"].as_f64().unwrap(), p["q95"].as_f64().unwrap());
        assert!(
            lo <= truth && truth <= hi,
            "{name} 90 % interval [{lo}, {hi}] (truth {truth}): {cal}"
        );
    }
    assert_eq!(cal["contours"].as_array().map(Vec::len), Some(0), "{cal}");
    // the refinement fits the contour with the force: the truth's own mesh, so at the
    // optimum the model's contour lies on the observed one, far inside its sd (nearly all
    // of it the fast mesh's contour error at 10 um, one pattern over the contour's 64
    // values), and the truth is found
    let refine = |out: &Path, extra: &[&str]| {
        let mut args = vec![
            "calibrate",
            path(&exp),
            "--model",
            path(&model),
            "--contours",
            path(&truth),
            "--max-simulations",
            "32",
            "--out",
            path(out),
        ];
        args.extend_from_slice(extra);
        ok(&args);
        calibration(out)
    };
    let cal = refine(&d.join("fit"), &[]);
    let fitted = cal["contours"].as_array().unwrap();
    assert_eq!(fitted.len(), 1, "{cal}");
    assert_eq!(fitted[0]["name"], "outer");
    assert_eq!(fitted[0]["time_s"].as_f64(), Some(10.0));
    let (rms, sd) = (
        fitted[0]["rms_um"].as_f64().unwrap(),
        fitted[0]["sigma_um"].as_f64().unwrap(),
    );
    let mesh = oocyte::calib::calibrate::mesh_contour_error("fast", 10.0)
        * (64.0 / oocyte::calib::calibrate::MESH_CONTOUR_DOF).sqrt();
    assert!(sd >= mesh && sd < mesh + 0.01, "sd {sd} um (mesh {mesh})");
    assert!(rms < 0.2 * sd, "contour RMS {rms} um against sd {sd}");
    // a noise-free contour reads as nearly no pixel noise (the kinks of its polyline)
    assert!(cal["contour_noise_um"].as_f64().unwrap() < 0.03, "{cal}");
    for (name, truth) in [("G", 2.0), ("kappa", 5.0)] {
        let v = cal["parameters"][name].as_f64().unwrap();
        assert!(
            (v / truth - 1.0).abs() < 0.05,
            "{name} {v} (truth {truth}): {}",
            cal["diagnostics"]
        );
    }
    // given to the surrogate only: the refinement fits the force alone
    let cal = refine(&d.join("force"), &["--contours-surrogate-only"]);
    assert_eq!(cal["contours"].as_array().map(Vec::len), Some(0), "{cal}");
    assert!(cal["contour_noise_um"].is_null(), "{cal}");
}
