//! `oocyte calibrate`: bad experiments are refused on one line with nothing written; the
//! surrogate-only path writes calibration.json and the plot; batch mode writes a summary.

use std::path::{Path, PathBuf};
use std::process::Command;

fn oocyte(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_oocyte"))
        .args(args)
        .output()
        .expect("run oocyte")
}

fn model() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("models/oocyte-flat")
}

fn demo(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("examples/experiments")
        .join(name)
}

/// `oocyte calibrate` of the demo experiment `name` with the shipped flat model and `extra`
/// flags into `out`; asserts success and returns calibration.json.
fn calibrate_demo(name: &str, extra: &[&str], out: &Path) -> serde_json::Value {
    let (exp, model) = (demo(name), model());
    let mut args = vec![
        "calibrate",
        exp.to_str().unwrap(),
        "--model",
        model.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    let o = oocyte(&args);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    serde_json::from_str(&std::fs::read_to_string(out.join("calibration.json")).unwrap()).unwrap()
}

/// A good contact-referenced curve with `f(t)` as force.
fn curve(f: impl Fn(f64) -> f64) -> String {
    let mut s = String::from("time_s,depth_um,force_nN\n");
    for i in 0..300 {
        let t = i as f64 * 0.2;
        let d = (t - 5.0).min(10.0);
        s += &format!("{t},{d},{}\n", f(t));
    }
    s
}

fn refused(text: &str, expect: &str) {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("bad.csv");
    std::fs::write(&csv, text).unwrap();
    let out = dir.path().join("out");
    let o = oocyte(&[
        "calibrate",
        csv.to_str().unwrap(),
        "--model",
        model().to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(1));
    let err = String::from_utf8(o.stderr).unwrap();
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(
        err.starts_with("error: ") && err.contains(expect),
        "{err} (expected `{expect}`)"
    );
    assert!(!out.exists(), "nothing may be written");
}

#[test]
fn bad_experiments_exit_1_on_one_line_and_write_nothing() {
    refused("", "0 data rows");
    refused("time_s,depth_um,force_nN\n", "0 data rows");
    refused(
        "time,depth,force\n1,2,3\n",
        "expected `time_s,depth_um,force_nN`",
    );
    let good = curve(|t| 2.0 + 20.0 * (t - 5.0).clamp(0.0, 10.0));
    let mut rows: Vec<String> = good.lines().map(String::from).collect();
    rows[40] = "7.8,2.8,nan".into();
    refused(&rows.join("\n"), "finite number");
    let mut rows: Vec<String> = good.lines().map(String::from).collect();
    rows.swap(10, 11);
    refused(&rows.join("\n"), "strictly increasing time");
    // forces in newtons / micronewtons, depth in metres
    refused(
        &curve(|t| 2e-9 + 20e-9 * (t - 5.0).clamp(0.0, 10.0)),
        "newtons",
    );
    refused(
        &curve(|t| 2e-3 + 20e-3 * (t - 5.0).clamp(0.0, 10.0)),
        "micronewtons",
    );
    let metres = good.replace(",depth_um,", ",DEPTH,");
    refused(&metres, "header");
    let mut s = String::from("time_s,depth_um,force_nN\n");
    for i in 0..300 {
        let t = i as f64 * 0.2;
        s += &format!(
            "{t},{:e},{}\n",
            (t - 5.0).min(10.0) * 1e-6,
            20.0 * (t - 5.0).clamp(0.0, 10.0)
        );
    }
    refused(&s, "metres");
    // no contact: the force does not rise
    let flat = curve(|t| 3.0 + 0.3 * (t * 7.0).sin());
    refused(&flat, "no contact");
    // a demo experiment's forces in pN under an nN header: 1000x the training set's
    let pn: String = std::fs::read_to_string(demo("oocyte1.csv"))
        .unwrap()
        .lines()
        .map(|l| match l.split(',').collect::<Vec<_>>()[..] {
            [t, d, f] if f.parse::<f64>().is_ok() => {
                format!("{t},{d},{}\n", 1000.0 * f.parse::<f64>().unwrap())
            }
            _ => format!("{l}\n"),
        })
        .collect();
    refused(&pn, "check the force unit");
    // a missing file
    let o = oocyte(&[
        "calibrate",
        "/nonexistent/x.csv",
        "--model",
        "m",
        "--out",
        "/tmp/never",
    ]);
    assert_eq!(o.status.code(), Some(1));
    let err = String::from_utf8(o.stderr).unwrap();
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(err.contains("cannot read"), "{err}");
    // bad geometry flags
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("ok.csv");
    std::fs::write(&csv, &good).unwrap();
    let out = dir.path().join("out");
    let o = oocyte(&[
        "calibrate",
        csv.to_str().unwrap(),
        "--model",
        model().to_str().unwrap(),
        "--zona-thickness-um",
        "80",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(1));
    let err = String::from_utf8(o.stderr).unwrap();
    assert!(err.contains("zona_thickness_um = 80"), "{err}");
    assert!(!out.exists());
    // bad options: one line naming the flag, nothing written
    for (flag, value, expect) in [
        ("--fix", "kappa_z", "--fix kappa_z: use name=value"),
        ("--fix", "g_c=0.1,g_c=0.2", "g_c is given twice"),
        (
            "--fix",
            "k_c=nan",
            "--fix k_c=nan: use name=value with a finite number",
        ),
        ("--mesh", "coarse", "--mesh coarse: use \"fast\""),
        (
            "--fe-dt-s",
            "0",
            "--fe-dt-s 0: use a time step in (0, 10] s",
        ),
        (
            "--fe-ramp-rate-step",
            "-1",
            "--fe-ramp-rate-step -1: use a largest k_max dt in (0, 100]",
        ),
        (
            "--max-simulations",
            "0",
            "--max-simulations 0: use at least 1",
        ),
        (
            "--drift-prior",
            "-0.001",
            "--drift-prior -0.001: use a drift's sd in [0, 0.1]",
        ),
    ] {
        let o = oocyte(&[
            "calibrate",
            csv.to_str().unwrap(),
            "--model",
            model().to_str().unwrap(),
            flag,
            value,
            "--out",
            out.to_str().unwrap(),
        ]);
        assert_eq!(o.status.code(), Some(1), "{flag} {value}");
        let err = String::from_utf8(o.stderr).unwrap();
        assert_eq!(err.lines().count(), 1, "{err}");
        assert!(err.contains(expect), "{flag} {value}: {err}");
        assert!(!out.exists());
    }
}

/// The surrogate alone on an embedded demo experiment (raw positions, offset, drift):
/// calibration.json has the contract's keys, the estimate of g_zs is within the model's own
/// 90 % interval of the truth, and the plot exists.
#[test]
fn surrogate_only_writes_calibration_json_and_plot() {
    if !model().join("model.json").exists() {
        eprintln!("skipped: no models/oocyte-flat");
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let v = calibrate_demo("oocyte2.csv", &["--surrogate-only"], &out);
    for key in [
        "parameters",
        "posterior",
        "noise_nN",
        "uncertainty",
        "identifiable",
        "relative_error",
    ] {
        assert!(v.get(key).is_some(), "{key} missing");
    }
    let g = v["parameters"]["g_zs"].as_f64().unwrap();
    let u = &v["uncertainty"]["g_zs"];
    assert!(u["surrogate_lower90"].as_f64().unwrap() <= g);
    assert!(g <= u["surrogate_upper90"].as_f64().unwrap());
    assert!((g / 1.05 - 1.0).abs() < 0.5, "g_zs {g} vs true 1.05");
    // nothing was refined on the finite element model
    assert_eq!(
        v["refined"].as_array().map(Vec::len),
        Some(0),
        "{}",
        v["refined"]
    );
    // the contact was found from the force (raw positions)
    assert_eq!(v["preprocessing"][0]["contact_method"], "force signal");
    // oocyte2 was recorded with a 6 s approach (12 samples every 0.5 s before contact)
    let tc = v["preprocessing"][0]["contact_time_s"].as_f64().unwrap();
    assert!((tc - 6.0).abs() < 0.3, "contact {tc} s vs 6.0 s");
    // the posterior: median inside its own 90 % interval, contraction in [-2, 1] (a
    // distribution on the unit box has a variance of at most 1/4, three times the uniform
    // prior's: below 0 its mass sits towards the edges); the noise (1 % of the 160-230 nN
    // peak) estimated from the curve
    for (name, p) in v["posterior"].as_object().unwrap() {
        let (m, lo, hi) = (
            p["median"].as_f64().unwrap(),
            p["q05"].as_f64().unwrap(),
            p["q95"].as_f64().unwrap(),
        );
        assert!(lo <= m && m <= hi, "{name}: {p}");
        let c = p["contraction"].as_f64().unwrap();
        assert!((-2.0..=1.0).contains(&c), "{name}: {p}");
    }
    let noise = v["noise_nN"].as_f64().unwrap();
    assert!((0.8..4.0).contains(&noise), "noise {noise} nN");
    assert!(out.join("fit.png").metadata().unwrap().len() > 1000);
}

/// The full refinement of the demo's oocyte1 with the shipped flat model and `extra` flags
/// (None, skipped, without the model).
fn calibrate_oocyte1(extra: &[&str]) -> Option<serde_json::Value> {
    if !model().join("model.json").exists() {
        eprintln!("skipped: no models/oocyte-flat");
        return None;
    }
    let dir = tempfile::tempdir().unwrap();
    Some(calibrate_demo(
        "oocyte1.csv",
        extra,
        &dir.path().join("out"),
    ))
}

/// The note of a refinement that the budget stopped while it was still improving.
const BUDGET_NOTE: &str = "the refinement stopped at its simulation budget while it was still improving (its last step still lowered chi^2 by ";

/// A full refinement of a demo experiment under `--max-simulations 30`: every simulation
/// (the starts, the fit, the Laplace Jacobian) counts against the budget, so
/// `diagnostics.simulations` stays within it, and the fit still lowers the misfit below the
/// surrogate estimate's. The budget stops it while its steps still lower chi^2 by more
/// than a converged fit's 0.5, and the notes say so.
#[test]
fn the_simulation_budget_counts_every_simulation() {
    let Some(v) = calibrate_oocyte1(&["--max-simulations", "30"]) else {
        return;
    };
    let d = &v["diagnostics"];
    let sims = d["simulations"].as_u64().unwrap();
    let starts = d["starts"].as_u64().unwrap();
    assert!(sims <= 30 && sims > starts, "{d}");
    let start_err = d["surrogate_relative_error"].as_f64().unwrap();
    let end_err = v["relative_error"].as_f64().unwrap();
    assert!(end_err < start_err, "{end_err} vs {start_err}");
    let stop = d["stop_reason"].as_str().unwrap();
    assert!(stop.starts_with("simulation budget"), "{stop}");
    let notes: Vec<&str> = v["notes"]
        .as_array()
        .unwrap()
        .iter()
        .filter_map(|n| n.as_str())
        .collect();
    let gain: f64 = notes
        .iter()
        .find_map(|n| n.strip_prefix(BUDGET_NOTE))
        .and_then(|rest| rest.split(';').next())
        .and_then(|g| g.parse().ok())
        .unwrap_or_else(|| panic!("no budget note in {notes:?}"));
    assert!(gain >= 0.5, "{gain}");
}

/// A refinement that converges within its budget (oocyte1 with the zona's compressibility
/// and the cytoplasm given) stops in the noise band and carries no budget note.
#[test]
fn a_converged_refinement_has_no_budget_note() {
    let Some(v) = calibrate_oocyte1(&["--fix", "kappa_z=50,g_c=0.1,k_c=1"]) else {
        return;
    };
    let stop = v["diagnostics"]["stop_reason"].as_str().unwrap();
    assert!(stop.contains("within the noise band"), "{stop}");
    let notes = v["notes"].as_array().unwrap();
    assert!(
        notes
            .iter()
            .all(|n| !n.as_str().unwrap().starts_with("the refinement stopped")),
        "{notes:?}"
    );
}

/// Batch mode over a folder with one good and one bad experiment: exit 1, the good one is
/// calibrated, summary.csv lists both.
#[test]
fn batch_mode_writes_a_summary_with_failures() {
    if !model().join("model.json").exists() {
        eprintln!("skipped: no models/oocyte-flat");
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let exps = dir.path().join("exps");
    std::fs::create_dir(&exps).unwrap();
    std::fs::copy(demo("oocyte1.csv"), exps.join("a.csv")).unwrap();
    std::fs::write(exps.join("b.csv"), "time_s,depth_um,force_nN\n1,2,3\n").unwrap();
    let out = dir.path().join("out");
    let o = oocyte(&[
        "calibrate",
        exps.to_str().unwrap(),
        "--model",
        model().to_str().unwrap(),
        "--surrogate-only",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(1));
    let summary = std::fs::read_to_string(out.join("summary.csv")).unwrap();
    let lines: Vec<&str> = summary.lines().collect();
    assert_eq!(lines.len(), 3, "{summary}");
    assert!(lines[0].starts_with("experiment,status,relative_error,g_zs"));
    assert!(lines[1].starts_with("a,ok,"), "{summary}");
    assert!(lines[2].starts_with("b,failed,"), "{summary}");
    assert!(out.join("a/calibration.json").exists());
    assert!(!out.join("b").exists());
}

/// The joint flat + sharp path: the default oocyte's two curves, simulated by `oocyte
/// simulate` (fast mesh), calibrated with `--sharp` and the shipped flat + sharp model
/// (surrogate only). g_zs and g_zd (1.3 and 0.51 kPa) lie inside the surrogate's 90 %
/// intervals, and its g_zs is within 25 % (the network's held-out RMS error of log g_zs is
/// 0.14 through the measurement model it was trained with); the calibration records both
/// curves.
#[test]
fn flat_and_sharp_curves_are_read_jointly() {
    let model = Path::new(env!("CARGO_MANIFEST_DIR")).join("models/oocyte-flat-sharp");
    let dir = tempfile::tempdir().unwrap();
    let mut csv = Vec::new();
    for name in ["flat", "sharp"] {
        let scene = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join(format!("examples/scenes/oocyte_{name}.toml"));
        let text = std::fs::read_to_string(scene)
            .unwrap()
            .replace("preset = \"balanced\"", "preset = \"fast\"");
        let path = dir.path().join(format!("scene_{name}.toml"));
        std::fs::write(&path, text).unwrap();
        let out = dir.path().join(name);
        let o = oocyte(&[
            "simulate",
            path.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let c = dir.path().join(format!("{name}.csv"));
        std::fs::copy(out.join("force.csv"), &c).unwrap();
        csv.push(c);
    }
    let out = dir.path().join("cal");
    let o = oocyte(&[
        "calibrate",
        csv[0].to_str().unwrap(),
        "--sharp",
        csv[1].to_str().unwrap(),
        "--model",
        model.to_str().unwrap(),
        "--surrogate-only",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("calibration.json")).unwrap())
            .unwrap();
    assert_eq!(v["curves"].as_array().unwrap().len(), 2);
    for (name, truth) in [("g_zs", 1.3), ("g_zd", 0.51)] {
        let g = v["parameters"][name].as_f64().unwrap();
        let u = &v["uncertainty"][name];
        // g_zd's held-out RMS error in log is 0.76 (R^2 0.63): only its interval is checked
        if name == "g_zs" {
            assert!((g / truth - 1.0).abs() < 0.25, "{name} {g} vs true {truth}");
        }
        assert!(
            u["surrogate_lower90"].as_f64().unwrap() <= truth,
            "{name}: {u}"
        );
        assert!(
            truth <= u["surrogate_upper90"].as_f64().unwrap(),
            "{name}: {u}"
        );
    }
}
