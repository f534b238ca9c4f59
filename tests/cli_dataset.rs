//! `oocyte dataset`: finite element samples of the default space appended to samples.jsonl.

use std::process::Command;

fn oocyte(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_oocyte"))
        .args(args)
        .output()
        .expect("run oocyte")
}

/// Two samples of the default oocyte space on the fast mesh: each line is ok, carries the
/// six parameters and a 121-sample force history (0 to 60 s every 0.5 s) that is zero at
/// t = 0, positive after and largest at the end of the ramp; --resume runs nothing more.
#[test]
fn simulates_samples_and_resumes() {
    let dir = tempfile::tempdir().unwrap();
    let spec = dir.path().join("spec.toml");
    std::fs::write(
        &spec,
        "templates = [\"flat:fast\"]\ncount = 1500\nseed = 7\n",
    )
    .unwrap();
    let out = dir.path().join("data");
    let args = [
        "dataset",
        spec.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--samples",
        "2",
        "--threads",
        "2",
    ];
    let o = oocyte(&args);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = std::fs::read_to_string(out.join("samples.jsonl")).unwrap();
    let lines: Vec<serde_json::Value> = text
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(lines.len(), 2);
    for l in &lines {
        assert_eq!(l["status"], "ok", "{l}");
        assert_eq!(l["parameters"].as_object().unwrap().len(), 6);
        let h = &l["outputs"]["histories"]["flat:fast"];
        let f: Vec<f64> = h["force_nN"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_f64().unwrap())
            .collect();
        assert_eq!(f.len(), 121);
        assert_eq!(f[0], 0.0);
        assert!(f[1..].iter().all(|&x| x > 0.0));
        let peak = f.iter().cloned().fold(0.0, f64::max);
        assert_eq!(peak, f[20], "peak at the end of the ramp (t = 10 s)");
    }
    let o = oocyte(&args.iter().copied().chain(["--resume"]).collect::<Vec<_>>());
    assert!(o.status.success());
    assert_eq!(
        std::fs::read_to_string(out.join("samples.jsonl"))
            .unwrap()
            .lines()
            .count(),
        2
    );
    // a template that does not exist
    std::fs::write(&spec, "templates = [\"cone\"]\ncount = 10\n").unwrap();
    let o = oocyte(&[
        "dataset",
        spec.to_str().unwrap(),
        "--out",
        dir.path().join("x").to_str().unwrap(),
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        !o.status.success() && err.contains("templates = \"cone\""),
        "{err}"
    );
}

/// Specs that could only produce failures, or ask for what they do not have, are refused on
/// one line before anything is written (no spec.toml, no samples.jsonl).
#[test]
fn impossible_specs_are_refused_before_anything_is_written() {
    let dir = tempfile::tempdir().unwrap();
    let spec = dir.path().join("spec.toml");
    let space = |name: &str, low: f64, scale: &str| {
        format!(
            "[[space.parameters]]\nname = \"{name}\"\nlow = {low}\nhigh = 2.0\nscale = \"{scale}\"\n"
        )
    };
    let cases: Vec<(String, Vec<&str>, &str)> = vec![
        (
            format!(
                "templates = [\"flat:fast\"]\ncount = 4\n{}",
                space("g_zz", 0.5, "log")
            ),
            vec![],
            "unknown parameter `g_zz`",
        ),
        (
            format!(
                "templates = [\"flat:fast\"]\ncount = 4\n{}",
                space("g_zs", -1.0, "linear")
            ),
            vec![],
            "lower corner",
        ),
        (
            "templates = [\"flat:fast\"]\ncount = 4\n[outputs]\ncontours_at_s = [1e9]\n".into(),
            vec![],
            "output.contours_at_s[0] = 1000000000",
        ),
        (
            "templates = [\"flat:fast\"]\ncount = 2\n".into(),
            vec!["--samples", "5"],
            "--samples 5 is more than the spec's count = 2",
        ),
        (
            "templates = [\"flat:fast\"]\ncount = 1000000000000000\n".into(),
            vec!["--samples", "1"],
            "more than 1000000 points",
        ),
    ];
    for (k, (text, extra, expect)) in cases.into_iter().enumerate() {
        std::fs::write(&spec, &text).unwrap();
        let out = dir.path().join(format!("out{k}"));
        let mut args = vec![
            "dataset",
            spec.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ];
        args.extend(extra);
        let o = oocyte(&args);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{text}: {err}");
        assert_eq!(err.trim_end().lines().count(), 1, "{err}");
        assert!(err.contains(expect), "{text}: expected `{expect}` in {err}");
        assert!(!out.exists(), "{text}: {} was created", out.display());
    }
}

/// A dataset run killed (SIGKILL) at moments spread over its run and resumed each time loses
/// nothing and duplicates nothing, and its samples equal those of an uninterrupted run bit
/// for bit (parameters and force histories; the wall times differ).
#[test]
fn a_killed_run_resumes_to_the_uninterrupted_result() {
    let dir = tempfile::tempdir().unwrap();
    let spec = dir.path().join("spec.toml");
    std::fs::write(
        &spec,
        "templates = [\"flat:fast\"]\ncount = 6\nseed = 3\n[outputs]\nforce = true\n",
    )
    .unwrap();
    let run = |out: &std::path::Path, resume: bool| {
        let mut c = Command::new(env!("CARGO_BIN_EXE_oocyte"));
        c.args([
            "dataset",
            spec.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--threads",
            "2",
        ]);
        if resume {
            c.arg("--resume");
        }
        c.stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::null());
        c
    };
    let records = |out: &std::path::Path| -> Vec<(u64, String, String)> {
        let text = std::fs::read_to_string(out.join("samples.jsonl")).unwrap();
        let mut v: Vec<(u64, String, String)> = text
            .lines()
            .map(|l| {
                let j: serde_json::Value = serde_json::from_str(l).unwrap();
                (
                    j["id"].as_u64().unwrap(),
                    j["parameters"].to_string(),
                    j["outputs"].to_string(),
                )
            })
            .collect();
        v.sort();
        v
    };
    let full = dir.path().join("full");
    let t0 = std::time::Instant::now();
    assert!(run(&full, false).status().unwrap().success());
    let wall = t0.elapsed();
    let reference = records(&full);
    assert_eq!(reference.len(), 6);
    let killed = dir.path().join("killed");
    // kill at 20 %, 45 % and 70 % of an uninterrupted run's wall time, then finish
    for (k, fraction) in [0.2, 0.45, 0.7].into_iter().enumerate() {
        let mut child = run(&killed, k > 0).spawn().unwrap();
        std::thread::sleep(wall.mul_f64(fraction));
        let _ = child.kill();
        let _ = child.wait();
    }
    assert!(run(&killed, true).status().unwrap().success());
    let text = std::fs::read_to_string(killed.join("samples.jsonl")).unwrap();
    assert_eq!(text.lines().count(), 6, "{text}");
    assert_eq!(records(&killed), reference);
}

/// A space over another scene: a one-body sphere file as the template, its modulus `G` and
/// bulk modulus `kappa` given their scene keys (`sets`). Every sample is ok, carries `G` and
/// `kappa` only, and its force follows `G`: pressed between plates, the force is
/// proportional to `E* = 2 G / (1 - nu)` (Hertz), and with `kappa / G` from 2 to 500 the
/// Poisson ratio stays in [0.29, 0.5), so the force per unit `G` varies by less than 1.42.
#[test]
fn spaces_over_any_scene() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(
        dir.path().join("sphere.toml"),
        r#"
[geometry]
kind = "sphere"
radius_um = 50.0
[mesh]
preset = "fast"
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
"#,
    )
    .unwrap();
    let spec = dir.path().join("spec.toml");
    std::fs::write(
        &spec,
        r#"
templates = ["sphere.toml"]
count = 4
seed = 3
[[space.parameters]]
name = "G"
low = 0.1
high = 10.0
unit = "kPa"
sets = [{ region = "body", key = "static.shear_kpa" }]
[[space.parameters]]
name = "kappa"
low = 20.0
high = 50.0
unit = "kPa"
sets = [{ region = "body", key = "bulk_kpa" }]
"#,
    )
    .unwrap();
    let out = dir.path().join("data");
    let o = oocyte(&[
        "dataset",
        spec.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--threads",
        "2",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = std::fs::read_to_string(out.join("samples.jsonl")).unwrap();
    let mut rows: Vec<(f64, f64, f64)> = text
        .lines()
        .map(|l| {
            let v: serde_json::Value = serde_json::from_str(l).unwrap();
            assert_eq!(v["status"], "ok", "{v}");
            let p = v["parameters"].as_object().unwrap();
            assert_eq!(p.len(), 2, "{v}");
            let f = v["outputs"]["histories"]["sphere.toml"]["force_nN"]
                .as_array()
                .unwrap();
            assert_eq!(f.len(), 5);
            (
                p["G"].as_f64().unwrap(),
                p["kappa"].as_f64().unwrap(),
                f[4].as_f64().unwrap(),
            )
        })
        .collect();
    assert_eq!(rows.len(), 4);
    rows.sort_by(|a, b| a.0.total_cmp(&b.0));
    assert!(
        rows[3].0 / rows[0].0 > 5.0,
        "G spread over the space: {rows:?}"
    );
    let per_g: Vec<f64> = rows.iter().map(|r| r.2 / r.0).collect();
    let (lo, hi) = per_g
        .iter()
        .fold((f64::MAX, 0.0f64), |(a, b), &x| (a.min(x), b.max(x)));
    assert!(hi / lo < 1.5, "{rows:?}");
}
