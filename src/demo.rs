//! `oocyte demo [--out DIR] [--model MODEL_DIR] [--sharp-model MODEL_DIR]`: calibrates the
//! synthetic experiments embedded in the binary (examples/experiments/) with the shipped
//! models, every parameter unknown, and prints truth, estimate, 90 % interval and whether
//! the interval covers the truth; and the hidden `oocyte demo-experiments --out DIR` that
//! regenerates those experiments with the simulator.

use std::path::{Path, PathBuf};
use std::time::Instant;

use oocyte::calib::batch::{experiments_in, truth_table};
use oocyte::calib::calibrate::load_model;
use oocyte::calib::experiment::Metadata;
use oocyte::calib::files::{create_dir, write_atomic};
use oocyte::calib::synthetic::demo_experiments;

use crate::CliError;
use crate::calibrate::{Flags, options, run_batch};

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

fn load(dir: &Path) -> Result<oocyte::calib::calibrate::Model, CliError> {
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
    let files = experiments_in(&exp_dir).map_err(CliError::Calib)?;
    let flags = Flags {
        model: model_dir.clone(),
        out: out.join("calibrations"),
        mesh: "fast".into(),
        sharp_mesh: "fast".into(),
        refine: Some(refine.clone()).filter(|r| !r.is_empty()),
        fix: Some(fix.clone()).filter(|f| !f.is_empty()),
        ..Flags::default()
    };
    let opts = options(&flags)?;
    println!(
        "oocyte demo: {} embedded synthetic experiments (1 % noise, baseline offset and drift, made on finer meshes than the fit's), models {} and {} (flat + sharp); finite element fit of {} on the `{}` (flat) and `{}` (sharp, refined under the tip to {} of its radius) meshes; known: {}",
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
        opts.sharp_tip_size_fraction,
        if fix.is_empty() { "nothing" } else { &fix },
    );
    let outcomes = run_batch(
        &files,
        &model,
        Some(&sharp_model),
        &flags.out,
        &Metadata::default(),
        &opts,
    )?;
    let table = truth_table(&outcomes);
    print!("{}", table.text);
    for t in &table.fits {
        println!("{t}");
    }
    println!(
        "90 % intervals cover the truth for {} of {} (oocyte, parameter) pairs; {:.1} s in all",
        table.covered,
        table.pairs,
        wall.elapsed().as_secs_f64()
    );
    println!(
        "-> {} (calibration.json and fit.png per oocyte, summary.csv)",
        flags.out.display()
    );
    if !table.failed.is_empty() {
        return Err(CliError::Usage(format!(
            "{} demo experiments failed: {}",
            table.failed.len(),
            table.failed.join(", ")
        )));
    }
    Ok(())
}

/// Writes the demo experiments into `out` (see [`calib::synthetic::demo_experiments`]).
pub fn make_experiments(out: &Path) -> Result<(), CliError> {
    demo_experiments(out, &|path, secs| {
        println!("simulated in {secs:.1} s -> {}", path.display());
    })
    .map_err(|source| CliError::Scene {
        file: out.to_path_buf(),
        source,
    })?;
    Ok(())
}
