//! `oocyte demo [--out DIR] [--model MODEL_DIR]`: calibrates the synthetic experiments
//! embedded in the binary (examples/experiments/) with the shipped model and prints fitted
//! against true parameters; and the hidden `oocyte demo-experiments --out DIR` that
//! regenerates those experiments with the simulator.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

use calib::surrogate::ParameterPoint;
use calib::surrogate::rng::Rng;
use oocyte::calib::Scene;
use oocyte::calib::calibrate::load_model;
use oocyte::calib::dataset::apply;
use oocyte::calib::files::{create_dir, write_atomic};
use oocyte::calib::scene::IndenterSpec;
use oocyte::calib::simulate::{SimulationOptions, simulate};

use crate::CliError;
use crate::calibrate::{Flags, experiments_in, options, run_batch};

/// The embedded experiments: (file name, contents).
const EMBEDDED: [(&str, &str); 10] = [
    (
        "oocyte1.csv",
        include_str!("../examples/experiments/oocyte1.csv"),
    ),
    (
        "oocyte1.toml",
        include_str!("../examples/experiments/oocyte1.toml"),
    ),
    (
        "oocyte2.csv",
        include_str!("../examples/experiments/oocyte2.csv"),
    ),
    (
        "oocyte2.toml",
        include_str!("../examples/experiments/oocyte2.toml"),
    ),
    (
        "oocyte3.csv",
        include_str!("../examples/experiments/oocyte3.csv"),
    ),
    (
        "oocyte3.toml",
        include_str!("../examples/experiments/oocyte3.toml"),
    ),
    (
        "oocyte4.csv",
        include_str!("../examples/experiments/oocyte4.csv"),
    ),
    (
        "oocyte4.toml",
        include_str!("../examples/experiments/oocyte4.toml"),
    ),
    (
        "oocyte5.csv",
        include_str!("../examples/experiments/oocyte5.csv"),
    ),
    (
        "oocyte5.toml",
        include_str!("../examples/experiments/oocyte5.toml"),
    ),
];

/// The model the demo uses unless `--model` is given.
pub const DEFAULT_MODEL: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/models/oocyte-flat");

/// The zona parameters the demo checks.
const CHECKED: [&str; 3] = ["g_zs", "g_zd", "k_z"];

/// What the demo refines by default: the zona (the paper's Table 2 parameters).
pub const DEMO_REFINE: &str = "g_zs,g_zd,k_z";
/// What the demo takes as known by default: the default oocyte's zona bulk modulus and
/// cytoplasm (a single flat force curve does not determine them, the paper's section 5).
pub const DEMO_FIX: &str = "kappa_z=50,g_c=0.1,k_c=1";

pub fn run(
    out: &Path,
    model_dir: Option<&Path>,
    refine: String,
    fix: String,
) -> Result<(), CliError> {
    let wall = Instant::now();
    let model_dir: PathBuf = model_dir.map_or(PathBuf::from(DEFAULT_MODEL), Path::to_path_buf);
    let model = load_model(&model_dir).map_err(|source| CliError::Scene {
        file: model_dir.clone(),
        source,
    })?;
    let exp_dir = out.join("experiments");
    create_dir(&exp_dir)?;
    for (name, text) in EMBEDDED {
        write_atomic(&exp_dir.join(name), text.as_bytes())?;
    }
    let files = experiments_in(&exp_dir)?;
    let flags = Flags {
        model: model_dir.clone(),
        out: out.join("calibrations"),
        mesh: "fast".into(),
        sharp_mesh: "balanced".into(),
        refine: Some(refine.clone()).filter(|r| !r.is_empty()),
        fix: Some(fix.clone()).filter(|f| !f.is_empty()),
        ..Flags::default()
    };
    let opts = options(&flags)?;
    println!(
        "oocyte demo: {} embedded synthetic experiments, model {}, FE refinement on the `{}` mesh of {} (known: {})",
        files.len(),
        model_dir.display(),
        opts.mesh_preset,
        if refine.is_empty() {
            "the model's identifiable parameters"
        } else {
            &refine
        },
        if fix.is_empty() { "nothing" } else { &fix },
    );
    let outcomes = run_batch(
        &files,
        &model,
        &flags,
        &oocyte::calib::experiment::Metadata::default(),
        &opts,
    )?;
    let mut s = format!("{:<9}", "oocyte");
    for p in CHECKED {
        s += &format!(" {:>7} {:>7} {:>7}", format!("{p}"), "true", "err%");
    }
    s += &format!(" {:>8} {:>5} {:>7}\n", "relRMS%", "sims", "s");
    let mut worst_param = 0.0f64;
    let mut worst_rel = 0.0f64;
    let mut failures = Vec::new();
    for o in &outcomes {
        match &o.result {
            Ok((c, secs)) => {
                s += &format!("{:<9}", o.name);
                let truth = c.truth.clone().unwrap_or_default();
                for p in CHECKED {
                    let v = c.parameters.get(p).copied().unwrap_or(f64::NAN);
                    match truth.get(p) {
                        Some(&t) => {
                            let e = (v - t) / t;
                            worst_param = worst_param.max(e.abs());
                            s += &format!(" {v:>7.4} {t:>7.4} {:>+7.2}", 100.0 * e);
                        }
                        None => s += &format!(" {v:>7.4} {:>7} {:>7}", "-", "-"),
                    }
                }
                worst_rel = worst_rel.max(c.relative_error);
                s += &format!(
                    " {:>8.3} {:>5} {:>7.1}\n",
                    100.0 * c.relative_error,
                    c.diagnostics.simulations,
                    secs
                );
            }
            Err(m) => {
                s += &format!("{:<9} failed: {m}\n", o.name);
                failures.push(o.name.clone());
            }
        }
    }
    print!("{s}");
    if let Some(Ok((c, _))) = outcomes.first().map(|o| &o.result) {
        let fixed: Vec<&String> = c
            .parameters
            .keys()
            .filter(|k| !c.refined.contains(k) && !c.fixed.contains_key(*k))
            .collect();
        if !fixed.is_empty() {
            println!(
                "held at the surrogate estimate (not identifiable from these curves): {}",
                fixed
                    .iter()
                    .map(|s| s.as_str())
                    .collect::<Vec<_>>()
                    .join(", ")
            );
        }
    }
    println!(
        "largest |error| of g_zs, g_zd, k_z: {:.2} % (target 5 %); largest relative RMS force error {:.3} % (target 2 %); {:.1} s in all",
        100.0 * worst_param,
        100.0 * worst_rel,
        wall.elapsed().as_secs_f64()
    );
    println!(
        "-> {} (calibration.json and fit.png per oocyte, summary.csv)",
        flags.out.display()
    );
    if !failures.is_empty() {
        return Err(CliError::Usage(format!(
            "{} demo experiments failed: {}",
            failures.len(),
            failures.join(", ")
        )));
    }
    Ok(())
}

/// One synthetic oocyte of the demo.
struct Cell {
    name: &'static str,
    g_zs: f64,
    g_zd: f64,
    k_z: f64,
    /// force offset, nN
    offset: f64,
    /// drift, nN/s
    drift: f64,
    /// noise standard deviation, nN
    noise: f64,
    /// approach before contact, s
    approach_s: f64,
    /// raw indenter position (`position_um`, origin at `x0`) instead of depth
    raw_position: Option<f64>,
}

const CELLS: [Cell; 5] = [
    Cell {
        name: "oocyte1",
        g_zs: 1.3,
        g_zd: 0.51,
        k_z: 0.112,
        offset: 8.0,
        drift: 0.02,
        noise: 0.7,
        approach_s: 24.13,
        raw_position: None,
    },
    Cell {
        name: "oocyte2",
        g_zs: 1.05,
        g_zd: 0.42,
        k_z: 0.09,
        offset: -4.5,
        drift: 0.015,
        noise: 0.8,
        approach_s: 26.37,
        raw_position: Some(23.5),
    },
    Cell {
        name: "oocyte3",
        g_zs: 1.6,
        g_zd: 0.63,
        k_z: 0.135,
        offset: 15.0,
        drift: -0.012,
        noise: 0.6,
        approach_s: 25.61,
        raw_position: Some(4.0),
    },
    Cell {
        name: "oocyte4",
        g_zs: 1.2,
        g_zd: 0.62,
        k_z: 0.08,
        offset: 3.2,
        drift: 0.025,
        noise: 1.0,
        approach_s: 28.02,
        raw_position: None,
    },
    Cell {
        name: "oocyte5",
        g_zs: 1.45,
        g_zd: 0.4,
        k_z: 0.15,
        offset: -1.8,
        drift: 0.01,
        noise: 0.5,
        approach_s: 23.84,
        raw_position: Some(0.0),
    },
];

/// Writes the demo experiments (CSV + sidecar TOML with the truth) into `out`.
pub fn make_experiments(out: &Path) -> Result<(), CliError> {
    create_dir(out)?;
    let dt = 0.2;
    let err = |source| CliError::Scene {
        file: out.to_path_buf(),
        source,
    };
    for (k, c) in CELLS.iter().enumerate() {
        let mut scene = Scene::default_oocyte(IndenterSpec::Flat);
        scene.mesh.preset = Some("fast".into());
        scene.protocol.sample_dt_s = 0.25;
        let mut values = BTreeMap::new();
        values.insert("g_zs".to_string(), c.g_zs);
        values.insert("g_zd".to_string(), c.g_zd);
        values.insert("k_z".to_string(), c.k_z);
        values.insert("kappa_z".to_string(), 50.0);
        values.insert("g_c".to_string(), 0.1);
        values.insert("k_c".to_string(), 1.0);
        let point = ParameterPoint {
            id: k as u64,
            values: values.clone(),
        };
        let scene = apply(&scene, &point).map_err(CliError::Usage)?;
        let t0 = Instant::now();
        let r = simulate(&scene, &SimulationOptions::default()).map_err(err)?;
        let st: Vec<f64> = r.force.iter().map(|f| f.time_s).collect();
        let sf: Vec<f64> = r.force.iter().map(|f| f.force_nn).collect();
        let mut rng = Rng::new(1000 + k as u64);
        let header = if c.raw_position.is_some() {
            "time_s,position_um,force_nN"
        } else {
            "time_s,depth_um,force_nN"
        };
        let mut csv = format!(
            "# synthetic flat indentation of {} (oocyte demo-experiments): fast mesh, noise {} nN, offset {} nN, drift {} nN/s\n{header}\n",
            c.name, c.noise, c.offset, c.drift
        );
        let tc = c.approach_s;
        let p = scene.protocol;
        let t_end = tc + p.duration_s() + 0.4;
        let n = (t_end / dt).floor() as usize;
        for i in 0..=n {
            let t = i as f64 * dt;
            let tau = t - tc;
            let depth = p.depth_at(tau) + tau.min(0.0) * p.rate_um_per_s;
            let f = if tau > 0.0 {
                oocyte::calib::experiment::interp(&st, &sf, tau)
            } else {
                0.0
            };
            let f = f + c.offset + c.drift * t + c.noise * rng.normal();
            let x = match c.raw_position {
                Some(x0) => x0 + tc + depth,
                None => depth,
            };
            csv += &format!("{t:.1},{x:.4},{f:.3}\n");
        }
        write_atomic(&out.join(format!("{}.csv", c.name)), csv.as_bytes())?;
        let mut toml = format!(
            "# {}: default oocyte geometry, flat indenter; the true parameters of the simulation\nradius_um = 75.0\nzona_thickness_um = 15.0\nindenter = \"flat\"\n\n[truth]\n",
            c.name
        );
        for (name, v) in &values {
            toml += &format!("{name} = {v}\n");
        }
        write_atomic(&out.join(format!("{}.toml", c.name)), toml.as_bytes())?;
        println!(
            "{}: simulated in {:.1} s, peak {:.1} nN -> {}",
            c.name,
            t0.elapsed().as_secs_f64(),
            sf.iter().copied().fold(0.0, f64::max),
            out.join(format!("{}.csv", c.name)).display()
        );
    }
    Ok(())
}
