//! The `oocyte` command-line tool. See `oocyte --help`.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};

mod calibrate;
mod dataset;
mod demo;
mod measure;
mod point;
mod simulate;

/// Mechanical profiling of cells by indentation (units: um, s, kPa, nN).
#[derive(Debug, Parser)]
#[command(name = "oocyte", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

// Parsed once per run: the size of the largest variant (the calibration's flags) costs nothing.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Subcommand)]
enum Command {
    /// Run one material through a homogeneous deformation path (material-point driver);
    /// writes DIR/stress.csv (time_s,s11,s22,s33,s12,s13,s23; Cauchy, kPa).
    Point {
        /// Point file (TOML): a [material] table and a [path] table.
        file: PathBuf,
        /// Output directory (created if missing).
        #[arg(long)]
        out: PathBuf,
    },
    /// Measure a free oocyte in a bright-field image (Canny edges, robust circle fits):
    /// prints JSON with outer_radius_um, inner_radius_um, zona_thickness_um, center_px
    /// ([x, y], x right, y down, pixel centres at integers) and rms_residual_px.
    Measure {
        /// Grayscale image of the free cell, 8- or 16-bit PNG or TIFF.
        image: PathBuf,
        /// Pixel size, um per pixel.
        #[arg(long, allow_negative_numbers = true)]
        pixel_size_um: f64,
        /// An image of the same cell pressed, with its time since contact, IMAGE@TIME_S
        /// (repeat the flag for more): its outer outline is written to
        /// DIR/contour_outer_t<time>.csv about the free cell's centre, z toward the image's
        /// top, as `oocyte calibrate --contours DIR` reads it.
        #[arg(long, value_name = "IMAGE@TIME_S")]
        deformed: Vec<String>,
        /// Folder of the contour files (with --deformed).
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// Simulate an indentation scene (TOML, see docs/scene.md): writes DIR/force.csv
    /// (time_s,depth_um,force_nN), DIR/summary.json, contours and VTK files when asked.
    Simulate {
        /// Scene file (TOML).
        scene: PathBuf,
        /// Output directory (created if missing).
        #[arg(long)]
        out: PathBuf,
        /// Threads for the element loop (default 1).
        #[arg(long, default_value_t = 1)]
        threads: usize,
    },
    /// Generate a training set: sample the spec's parameter space, simulate each point on
    /// each scene template, append one JSON line per sample to DIR/samples.jsonl (with
    /// DIR/spec.toml and each template's scene, DIR/scene_<template>.toml).
    Dataset {
        /// Dataset spec (TOML).
        spec: std::path::PathBuf,
        /// Output directory.
        #[arg(long)]
        out: std::path::PathBuf,
        /// Only the first N samples of the design.
        #[arg(long)]
        samples: Option<usize>,
        /// Run shard i of n (ids with id % n == i), e.g. 0/4.
        #[arg(long)]
        shard: Option<String>,
        /// Skip samples already in DIR/samples.jsonl.
        #[arg(long)]
        resume: bool,
        /// Simulations in parallel (default: all cores).
        #[arg(long)]
        threads: Option<usize>,
    },
    /// Train the inverse network on a dataset: MODEL_DIR/model.safetensors, model.json,
    /// report.json, predicted-vs-true plots, and the scene template of each history the
    /// network reads (scene_<template>.toml, which calibration models the curves on).
    Train {
        /// Dataset directory (with samples.jsonl).
        dataset: std::path::PathBuf,
        /// Model directory.
        #[arg(long)]
        out: std::path::PathBuf,
        /// "default" or "paper" (the paper's architecture, section 4.2).
        #[arg(long, default_value = "default")]
        preset: String,
        /// Seed.
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Measurement model of the training inputs: "default" (each input the record an
        /// instrument would write, cleaned as `oocyte calibrate` cleans it; ranges stored in
        /// model.json) or "none" (the clean simulated histories).
        #[arg(long, default_value = "default")]
        measurement: String,
        /// A set of the same design on a finer mesh: its pairs give the mesh discrepancy the
        /// measurement model adds.
        #[arg(long)]
        mesh_pairs: Option<std::path::PathBuf>,
        /// Histories the network reads, comma separated (default: all of the set's).
        #[arg(long)]
        histories: Option<String>,
        /// Also read the set's contours (every contour its samples hold, e.g. the outer
        /// surface and the interface at each recorded time), with the measurement model's
        /// pixel noise; `oocyte calibrate --contours DIR` then needs the same contour files.
        #[arg(long)]
        contours: bool,
        /// Pixel noise of the contours in the measurement model, um: a standard deviation
        /// per sample drawn uniform in LOW,HIGH (one value: fixed; default 0,0.6).
        #[arg(long)]
        contour_noise_um: Option<String>,
        /// Whiten the standardised inputs by principal components, keeping at most N
        /// (default preset; default: no whitening).
        #[arg(long)]
        pca_components: Option<usize>,
    },
    /// Calibrate an experiment (CSV time_s,depth_um,force_nN or time_s,position_um,force_nN,
    /// optional sidecar <name>.toml): the surrogate's posterior over all parameters, then a
    /// maximum a posteriori fit of the finite element model with it as the prior; writes
    /// DIR/calibration.json (estimate, 90 % intervals, contraction, noise) and DIR/fit.png.
    /// A folder of experiments: DIR/<name>/ each and DIR/summary.csv.
    Calibrate {
        /// Experiment CSV file, or a folder of them.
        experiment: PathBuf,
        #[command(flatten)]
        flags: calibrate::Flags,
    },
    /// Calibrate the synthetic experiments embedded in the repository (examples/experiments)
    /// with the shipped models, all parameters unknown; prints truth, estimate, 90 %
    /// interval and whether it covers the truth, writes the plots.
    Demo {
        /// Output directory.
        #[arg(long, default_value = "out/demo")]
        out: PathBuf,
        /// Model of the flat-only experiments (default: the repository's models/oocyte-flat).
        #[arg(long)]
        model: Option<PathBuf>,
        /// Model of the flat + sharp experiments (default: models/oocyte-flat-sharp).
        #[arg(long)]
        sharp_model: Option<PathBuf>,
        /// Parameters to refine, comma separated, or "all" (every parameter not fixed).
        #[arg(long, default_value = demo::DEMO_REFINE)]
        refine: String,
        /// Parameters taken as known, name=value, comma separated ("": none).
        #[arg(long, default_value = demo::DEMO_FIX)]
        fix: String,
    },
    /// Regenerate the demo's synthetic experiments (examples/experiments) with the simulator.
    #[command(hide = true)]
    DemoExperiments {
        /// Output directory.
        #[arg(long)]
        out: PathBuf,
    },
}

/// An error of a command, printed on one line.
#[derive(Debug, thiserror::Error)]
enum CliError {
    #[error(transparent)]
    File(#[from] oocyte::files::FileError),
    #[error("{file}: {source}")]
    Measure {
        file: PathBuf,
        source: calib::oocyte_geom::GeomError,
    },
    #[error("{file}: {source}")]
    Surrogate {
        file: PathBuf,
        source: calib::surrogate::Error,
    },
    #[error("{0}")]
    Usage(String),
    #[error(transparent)]
    Train(Box<calib::training::TrainError>),
    #[error(transparent)]
    Calib(oocyte::calib::Error),
    #[error("{file}: {source}")]
    Scene {
        file: PathBuf,
        source: oocyte::calib::Error,
    },
    #[error("{file}: {source}")]
    Material {
        file: PathBuf,
        source: oocyte::constitutive::TntError,
    },
}

/// `oocyte train DIR --out MODEL_DIR [--preset default|paper] [--seed S]
/// [--measurement default|none] [--mesh-pairs FINE_DIR] [--histories a,b]`: trains through
/// `calib::training::train_model`, saves the model, writes report.json, the plots and the
/// scene file of each history the network reads (`calib::training::model_scenes`), prints
/// the report table.
fn train(
    dataset_dir: &std::path::Path,
    out: &std::path::Path,
    preset: &str,
    seed: u64,
    measurement: &str,
    mesh_pairs: Option<&std::path::Path>,
    (histories, contours, contour_noise, pca): (Option<&str>, bool, Option<&str>, Option<usize>),
) -> Result<(), CliError> {
    use calib::surrogate::{MeasurementModel, Preset, TrainConfig, write_report};
    let preset = match preset {
        "default" => Preset::Default,
        "paper" => Preset::Paper,
        other => {
            return Err(CliError::Usage(format!(
                "--preset {other}: use \"default\" or \"paper\""
            )));
        }
    };
    let mut measurement = match measurement {
        "default" => Some(MeasurementModel::default()),
        "none" => None,
        other => {
            return Err(CliError::Usage(format!(
                "--measurement {other}: use \"default\" or \"none\""
            )));
        }
    };
    if let Some(text) = contour_noise {
        let usage = || {
            CliError::Usage(format!(
                "--contour-noise-um {text}: give LOW,HIGH or one value, um, finite and >= 0 (e.g. 0.1,0.6)"
            ))
        };
        let v: Vec<f64> = text
            .split(',')
            .map(|x| x.trim().parse::<f64>())
            .collect::<Result<_, _>>()
            .map_err(|_| usage())?;
        let range = match v[..] {
            [a] => [a, a],
            [a, b] => [a, b],
            _ => return Err(usage()),
        };
        calib::training::set_contour_noise(measurement.as_mut(), contours, range)
            .map_err(|e| CliError::Usage(format!("--contour-noise-um {text}: {e}")))?;
    }
    oocyte::files::check_writable(out)?;
    let mut config = TrainConfig::preset(preset, seed);
    config.use_contours = contours;
    config.pca_components = pca;
    if let Some(h) = histories {
        let names: Vec<String> = h
            .split(',')
            .map(str::trim)
            .filter(|n| !n.is_empty())
            .map(String::from)
            .collect();
        if names.is_empty() {
            return Err(CliError::Usage(format!(
                "--histories {h}: give history names, comma separated, e.g. flat:fast,sharp:fast"
            )));
        }
        config.histories = Some(names);
    }
    let train_err = |e| CliError::Train(Box::new(e));
    // the templates before the training, so that a set without them fails at once
    let templates = calib::training::dataset_templates(dataset_dir).map_err(train_err)?;
    let (model, report) =
        calib::training::train_model(dataset_dir, &config, measurement.as_ref(), mesh_pairs)
            .map_err(train_err)?;
    let scenes =
        calib::training::model_scenes(dataset_dir, &templates, model.card()).map_err(train_err)?;
    let sur = |source| CliError::Surrogate {
        file: out.to_path_buf(),
        source,
    };
    model.save(out).map_err(sur)?;
    write_report(&report, out).map_err(sur)?;
    scenes.write(out).map_err(|source| CliError::Scene {
        file: out.to_path_buf(),
        source,
    })?;
    print!("{}", report.table());
    println!("-> {}", out.display());
    Ok(())
}

/// Sets `RAYON_NUM_THREADS` to the thread count rayon would use anyway when it is unset.
/// candle's CPU matrix product reads it at every call and, without it, reads the CPU
/// topology from `/proc` each time: a quarter of the wall time of `oocyte train`, mostly in
/// the kernel (`docs/performance.md`, "The inverse pipeline"). The thread counts of rayon's
/// pool stay what they were.
fn pin_thread_count() {
    if std::env::var_os("RAYON_NUM_THREADS").is_none() {
        let n = std::thread::available_parallelism().map_or(1, |n| n.get());
        // SAFETY: called first in `main`, before any thread exists, so nothing reads the
        // environment concurrently.
        unsafe { std::env::set_var("RAYON_NUM_THREADS", n.to_string()) };
    }
}

fn main() -> ExitCode {
    pin_thread_count();
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Point { file, out } => point::run(&file, &out),
        Command::Measure {
            image,
            pixel_size_um,
            deformed,
            out,
        } => measure::run(&image, pixel_size_um, &deformed, out.as_deref()),
        Command::Simulate {
            scene,
            out,
            threads,
        } => simulate::run(&scene, &out, threads),
        Command::Dataset {
            spec,
            out,
            samples,
            shard,
            resume,
            threads,
        } => dataset::run(&spec, &out, samples, shard.as_deref(), resume, threads),
        Command::Train {
            dataset,
            out,
            preset,
            seed,
            measurement,
            mesh_pairs,
            histories,
            contours,
            contour_noise_um,
            pca_components,
        } => train(
            &dataset,
            &out,
            &preset,
            seed,
            &measurement,
            mesh_pairs.as_deref(),
            (
                histories.as_deref(),
                contours,
                contour_noise_um.as_deref(),
                pca_components,
            ),
        ),
        Command::Calibrate { experiment, flags } => calibrate::run(&experiment, &flags),
        Command::Demo {
            out,
            model,
            sharp_model,
            refine,
            fix,
        } => demo::run(&out, model.as_deref(), sharp_model.as_deref(), refine, fix),
        Command::DemoExperiments { out } => demo::make_experiments(&out),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {}", e.to_string().replace('\n', " "));
            ExitCode::FAILURE
        }
    }
}
