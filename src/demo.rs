//! `oocyte demo [--out DIR] [--model MODEL_DIR] [--sharp-model MODEL_DIR]`: calibrates the
//! synthetic experiments embedded in the binary (examples/experiments/) with the shipped
//! models, every parameter unknown, and prints truth, estimate, 90 % interval and whether
//! the interval covers the truth; and the hidden `oocyte demo-experiments --out DIR` that
//! regenerates those experiments with the simulator.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

use calib::surrogate::rng::Rng;
use calib::surrogate::{ForceHistory, MeasurementModel, ParameterPoint};
use oocyte::calib::Scene;
use oocyte::calib::calibrate::load_model;
use oocyte::calib::dataset::apply;
use oocyte::calib::experiment::{Geometry, Indenter};
use oocyte::calib::files::{create_dir, write_atomic};
use oocyte::calib::measurement::write_experiment;
use oocyte::calib::scene::{IndenterSpec, SHARP_TIP_RADIUS_UM};
use oocyte::calib::simulate::{SimulationOptions, simulate};

use crate::CliError;
use crate::calibrate::{Flags, experiments_in, options, run_batch};

/// The embedded experiments: (file name, contents).
const EMBEDDED: [(&str, &str); 12] = [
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
        "oocyte4_sharp.csv",
        include_str!("../examples/experiments/oocyte4_sharp.csv"),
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
        "oocyte5_sharp.csv",
        include_str!("../examples/experiments/oocyte5_sharp.csv"),
    ),
    (
        "oocyte5.toml",
        include_str!("../examples/experiments/oocyte5.toml"),
    ),
];

/// The model of the flat-only experiments unless `--model` is given.
pub const DEFAULT_MODEL: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/models/oocyte-flat");
/// The model of the flat + sharp experiments unless `--sharp-model` is given.
pub const DEFAULT_SHARP_MODEL: &str =
    concat!(env!("CARGO_MANIFEST_DIR"), "/models/oocyte-flat-sharp");

/// What the demo refines by default: every parameter.
pub const DEMO_REFINE: &str = "all";
/// What the demo takes as known by default: nothing.
pub const DEMO_FIX: &str = "";

fn load(dir: &Path) -> Result<calib::surrogate::TrainedModel, CliError> {
    load_model(dir).map_err(|source| CliError::Scene {
        file: dir.to_path_buf(),
        source,
    })
}

pub fn run(
    out: &Path,
    model_dir: Option<&Path>,
    sharp_model_dir: Option<&Path>,
    refine: String,
    fix: String,
) -> Result<(), CliError> {
    let wall = Instant::now();
    let model_dir: PathBuf = model_dir.map_or(PathBuf::from(DEFAULT_MODEL), Path::to_path_buf);
    let sharp_dir: PathBuf =
        sharp_model_dir.map_or(PathBuf::from(DEFAULT_SHARP_MODEL), Path::to_path_buf);
    let model = load(&model_dir)?;
    let sharp_model = load(&sharp_dir)?;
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
        "oocyte demo: {} embedded synthetic experiments (1 % noise, baseline offset and drift, made on finer meshes than the fit's), models {} and {} (flat + sharp); finite element fit of {} on the `{}` (flat) and `{}` (sharp) meshes; known: {}",
        files.len(),
        model_dir.display(),
        sharp_dir.display(),
        if refine.is_empty() || refine == "all" {
            "every parameter"
        } else {
            &refine
        },
        opts.mesh_preset,
        opts.sharp_mesh_preset,
        if fix.is_empty() { "nothing" } else { &fix },
    );
    let outcomes = run_batch(
        &files,
        &model,
        Some(&sharp_model),
        &flags,
        &oocyte::calib::experiment::Metadata::default(),
        &opts,
    )?;
    let mut s = format!(
        "{:<9} {:<6} {:<8} {:>9} {:>9} {:>21} {:>6} {:>7}\n",
        "oocyte", "curves", "param", "true", "estimate", "90 % interval", "covers", "contr."
    );
    let (mut pairs, mut covered) = (0usize, 0usize);
    let mut failures = Vec::new();
    let mut timing = Vec::new();
    for o in &outcomes {
        match &o.result {
            Ok((c, secs)) => {
                let truth = c.truth.clone().unwrap_or_default();
                let curves = if c.curves.len() > 1 {
                    "flat+sh"
                } else {
                    "flat"
                };
                for (p, post) in &c.posterior {
                    let v = c.parameters.get(p).copied().unwrap_or(f64::NAN);
                    let (t, cov) = match truth.get(p) {
                        Some(&t) => {
                            let inside = post.q05 <= t && t <= post.q95;
                            pairs += 1;
                            covered += usize::from(inside);
                            (format!("{t:.4}"), if inside { "yes" } else { "NO" })
                        }
                        None => ("-".into(), "-"),
                    };
                    s += &format!(
                        "{:<9} {:<6} {:<8} {:>9} {:>9.4} {:>21} {:>6} {:>7.2}\n",
                        o.name,
                        curves,
                        p,
                        t,
                        v,
                        format!("[{:.4}, {:.4}]", post.q05, post.q95),
                        cov,
                        post.contraction
                    );
                }
                timing.push(format!(
                    "{}: fit RMS {} x the noise, {} simulations, {:.1} s",
                    o.name,
                    c.curves
                        .iter()
                        .map(|k| format!("{:.2}", k.rms_over_noise))
                        .collect::<Vec<_>>()
                        .join(" / "),
                    c.diagnostics.simulations,
                    secs
                ));
            }
            Err(m) => {
                s += &format!("{:<9} failed: {m}\n", o.name);
                failures.push(o.name.clone());
            }
        }
    }
    print!("{s}");
    for t in &timing {
        println!("{t}");
    }
    println!(
        "90 % intervals cover the truth for {covered} of {pairs} (oocyte, parameter) pairs; {:.1} s in all",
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

/// One synthetic oocyte of the demo: all six parameters (from where measured oocytes lie,
/// around the paper's Table 2 zona), and whether it is also indented by the sharp tip.
struct Cell {
    name: &'static str,
    values: [f64; 6],
    sharp: bool,
}

/// Parameter order of [`Cell::values`].
const NAMES: [&str; 6] = ["g_zs", "g_zd", "k_z", "kappa_z", "g_c", "k_c"];

const CELLS: [Cell; 5] = [
    Cell {
        name: "oocyte1",
        values: [1.3, 0.51, 0.112, 40.0, 0.1, 1.0],
        sharp: false,
    },
    Cell {
        name: "oocyte2",
        values: [1.05, 0.42, 0.09, 25.0, 0.05, 0.5],
        sharp: false,
    },
    Cell {
        name: "oocyte3",
        values: [1.9, 0.75, 0.2, 70.0, 0.2, 2.0],
        sharp: false,
    },
    Cell {
        name: "oocyte4",
        values: [1.2, 0.62, 0.08, 50.0, 0.15, 0.3],
        sharp: true,
    },
    Cell {
        name: "oocyte5",
        values: [1.6, 0.4, 0.3, 15.0, 0.03, 1.5],
        sharp: true,
    },
];

/// The demo's measurement: 1 % white noise, a baseline offset of up to 5 % of the peak
/// drifting up to 0.02 %/s, a 6 s approach in raw positions for oocytes 2 and 4 (contact
/// found from the force), an instrument's contact up to 0.2 s off for the others.
fn demo_draw(k: usize) -> calib::surrogate::MeasurementDraw {
    let mm = MeasurementModel {
        approach_probability: 0.0,
        ..MeasurementModel::validation()
    };
    let mut d = mm.draw(&mut Rng::new(2000 + k as u64), 0);
    if k % 2 == 1 {
        d.approach_s = Some(6.0);
    }
    d
}

/// Writes the demo experiments (CSV + sidecar TOML with the truth) into `out`: flat curves
/// simulated on the balanced mesh and sharp curves on the reference mesh (finer than the
/// fit's fast and balanced), sampled every 0.5 s.
pub fn make_experiments(out: &Path) -> Result<(), CliError> {
    create_dir(out)?;
    let err = |source| CliError::Scene {
        file: out.to_path_buf(),
        source,
    };
    for (k, c) in CELLS.iter().enumerate() {
        let values: BTreeMap<String, f64> = NAMES
            .iter()
            .zip(c.values)
            .map(|(n, v)| (n.to_string(), v))
            .collect();
        let point = ParameterPoint {
            id: k as u64,
            values: values.clone(),
        };
        let mut curves = Vec::new();
        let t0 = Instant::now();
        let kinds: &[(Indenter, IndenterSpec, &str)] = if c.sharp {
            &[
                (Indenter::Flat, IndenterSpec::Flat, "balanced"),
                (
                    Indenter::Sharp,
                    IndenterSpec::Sphere {
                        radius_um: SHARP_TIP_RADIUS_UM,
                    },
                    "reference",
                ),
            ]
        } else {
            &[(Indenter::Flat, IndenterSpec::Flat, "balanced")]
        };
        for (ind, spec, preset) in kinds {
            let mut scene = Scene::default_oocyte(*spec);
            scene.mesh.preset = Some((*preset).into());
            let scene = apply(&scene, &point).map_err(CliError::Usage)?;
            let r = simulate(&scene, &SimulationOptions::default()).map_err(err)?;
            let h = ForceHistory {
                time_s: r.force.iter().map(|f| f.time_s).collect(),
                force_nn: r.force.iter().map(|f| f.force_nn).collect(),
            };
            curves.push((*ind, h, scene.protocol));
        }
        let path = write_experiment(
            out,
            c.name,
            &curves,
            &demo_draw(k),
            Some(&values),
            Geometry::default(),
        )
        .map_err(err)?;
        println!(
            "{}: simulated in {:.1} s -> {}",
            c.name,
            t0.elapsed().as_secs_f64(),
            path.display()
        );
    }
    Ok(())
}
