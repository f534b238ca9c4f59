//! Hidden samples for models that read contours: each sample is simulated from the first
//! model's own scene file on another mesh than the training one (`--mesh`, default
//! balanced), its files written exactly as `oocyte simulate` writes them (`force.csv`,
//! `contour_<name>_t<time>.csv`), read back as an experiment with those contours
//! (`calib::Experiment::from_file` with the metadata key `contours`, what `oocyte calibrate
//! --contours` sets) and calibrated surrogate-only by every model given, on the same
//! samples: a model trained with `oocyte train --contours` reads the contours, one trained
//! without reads the force only.
//!
//! The hidden points are a scrambled Halton design (`--seed`, default 91) over the first
//! model's space, `--n` of them (default 48). With `--noise U`, the force curve gets the
//! held-out measurement (`MeasurementModel::validation`: 1 % white noise, baseline offset and
//! drift, half the records raw positions with a 6 s approach) and every contour point
//! independent normal noise of U um in r and in z; without, the files are used as
//! simulated.
//!
//! `--contour-times 10,50` records contours at those times too (s since contact; for a
//! model that reads none, whose refinement fits them).
//!
//! With `--refine force|contours`, each calibration also runs the finite element refinement
//! (on the fast mesh, `CalibrationOptions::default`) of the first `--n-refine` samples
//! (default 6), fitting the force only or the force and the contours
//! (`CalibrationOptions::fit_contours`), and the table gives the final posterior's, with
//! the median refinement time.
//!
//! Prints one markdown table: per model and parameter, the samples it calibrated (a
//! calibration that fails is reported on stderr and left out), R^2 of the posterior median
//! against truth in the space's own coordinates (of the log of a log-scale parameter, of the
//! value of a linear one) and the coverage of the 90 % intervals; then the wall
//! time of the hidden simulations. Writes the samples under `OUT/hidden/<k>/` (reused when present),
//! `OUT/report.json` and the predicted-against-true figure (normalised coordinates, a
//! row per model, a column per parameter) to `--figure PATH` (default
//! `OUT/predicted_vs_true.png`).
//!
//! ```text
//! cargo run --release -p calib --example contour_validation -- \
//!     models/oocyte-flat40-contours models/oocyte-flat40-force [--n 48] [--seed 91] \
//!     [--mesh balanced] [--noise 0.3] [--out out/contour_validation] [--figure PNG]
//! ```

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

use calib::calibrate::{CalibrationOptions, Model, calibrate, load_model};
use calib::dataset::{apply_space, parse_contour_key};
use calib::experiment::{
    Geometry, Indenter, Metadata, contour_csv, contour_file_name, read_contours,
};
use calib::measurement::write_experiment;
use calib::surrogate::report::render_png;
use calib::surrogate::rng::Rng;
use calib::surrogate::sampling::Sampler;
use calib::surrogate::{ForceHistory, MeasurementModel, Scale};
use calib::{Experiment, SimulationOptions, simulate};
use plotters::prelude::*;
use rayon::prelude::*;
use serde::Serialize;

mod common;
use common::Args;

/// A hidden sample: its folder and its true parameters.
type Hidden = (PathBuf, BTreeMap<String, f64>);

#[derive(Serialize)]
struct Row {
    model: String,
    contours: usize,
    parameter: String,
    /// R^2 in the space's own coordinates: of the log for a log-scale parameter, of the
    /// value for a linear one.
    r2: f64,
    coverage_90: f64,
    n: usize,
}

/// The experiment of hidden sample `dir` (its `force.csv` and contour files, made with
/// `protocol`), noisy when `noise` holds the contour noise (um) and the draws' seed.
fn experiment(
    dir: &Path,
    (indenter, protocol): (Indenter, calib::scene::ProtocolSpec),
    noise: Option<(f64, u64)>,
) -> Result<Experiment, Box<dyn std::error::Error>> {
    // a sample of a model that records no contour has no contour file
    let has_contours = std::fs::read_dir(dir)?
        .filter_map(Result::ok)
        .any(|e| e.file_name().to_string_lossy().starts_with("contour_"));
    let Some((sigma, seed)) = noise else {
        let meta = Metadata {
            contours: has_contours.then(|| dir.to_path_buf()),
            indenter: Some(indenter),
            ..Metadata::default()
        };
        return Ok(Experiment::from_file(&dir.join("force.csv"), &meta)?);
    };
    let noisy = dir.join("noisy");
    std::fs::create_dir_all(&noisy)?;
    let mut rng = Rng::with_stream(seed, 3);
    // the contours in name and time order (not the folder's), so the draws are the same on
    // every machine
    let contours = if has_contours {
        read_contours(dir)?
    } else {
        Vec::new()
    };
    for c in contours {
        let points: Vec<[f64; 2]> = c
            .points
            .iter()
            .map(|[r, z]| [r + sigma * rng.normal(), z + sigma * rng.normal()])
            .collect();
        std::fs::write(
            noisy.join(contour_file_name(&c.name, c.time_s)),
            contour_csv(&points),
        )?;
    }
    let text = std::fs::read_to_string(dir.join("force.csv"))?;
    let (mut t, mut f) = (Vec::new(), Vec::new());
    for line in text.lines().skip(1) {
        let cells: Vec<f64> = line.split(',').map(str::parse).collect::<Result<_, _>>()?;
        t.push(cells[0]);
        f.push(cells[2]);
    }
    let draw = MeasurementModel::validation().draw(&mut rng, 0);
    let history = ForceHistory {
        time_s: t,
        force_nn: f,
    };
    let csv = write_experiment(
        &noisy,
        "experiment",
        &[(indenter, history, protocol)],
        &draw,
        None,
        Geometry::default(),
    )?;
    let meta = Metadata {
        contours: has_contours.then_some(noisy.clone()),
        ..Metadata::default()
    };
    Ok(Experiment::from_file(&csv, &meta)?)
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args = Args::from_env();
    let usage = "usage: contour_validation MODEL_DIR [MODEL_DIR...] [--n N] [--seed S] [--mesh PRESET] [--noise CONTOUR_UM] [--out DIR]";
    let dirs: Vec<PathBuf> = args.positional().iter().map(PathBuf::from).collect();
    if dirs.is_empty() {
        return Err(usage.into());
    }
    let n: usize = args.parse_or("--n", 48)?;
    let seed: u64 = args.parse_or("--seed", 91)?;
    let mesh = args.value("--mesh").unwrap_or_else(|| "balanced".into());
    let noise: Option<f64> = args.value("--noise").map(|v| v.parse()).transpose()?;
    let out = PathBuf::from(
        args.value("--out")
            .unwrap_or_else(|| "out/contour_validation".into()),
    );
    let models: Vec<Model> = dirs
        .iter()
        .map(|d| load_model(d))
        .collect::<Result<_, _>>()?;
    let first = &models[0];
    let card = first.card();
    let space = &card.space;
    let history = &card
        .inputs
        .histories
        .first()
        .ok_or("the first model reads no history")?
        .name;
    let template = first
        .scenes
        .get(history)
        .ok_or("the first model's directory has no scene file of its history")?;
    // the kind a calibration reads the curve as: a flat punch, or any sphere as `sharp`
    let indenter = Indenter::of_spec(&template.indenter);
    let mut times: Vec<f64> = models
        .iter()
        .flat_map(|m| m.card().inputs.contours.iter())
        .filter_map(|c| parse_contour_key(&c.name).map(|(_, _, t, _)| t))
        .collect();
    if let Some(list) = args.value("--contour-times") {
        for t in list.split(',').map(str::trim).filter(|t| !t.is_empty()) {
            times.push(t.parse().map_err(|e| format!("--contour-times {t}: {e}"))?);
        }
    }
    times.sort_by(f64::total_cmp);
    times.dedup();
    let points = space.sample(Sampler::Halton, n, seed)?;
    let hidden = out.join("hidden");
    let clock = Instant::now();
    let simulated: Vec<Result<Hidden, String>> = points
        .par_iter()
        .map(|p| {
            let dir = hidden.join(format!("{:03}", p.id));
            if !dir.join("summary.json").is_file() {
                let mut scene = apply_space(template, p, space)?;
                scene.mesh.preset = Some(mesh.clone());
                scene.output.contours_at_s = times.clone();
                let r = simulate(&scene, &SimulationOptions::default())
                    .map_err(|e| format!("sample {}: {e}", p.id))?;
                r.write(&dir).map_err(|e| e.to_string())?;
            }
            Ok((dir, p.values.clone()))
        })
        .collect();
    let sim_s = clock.elapsed().as_secs_f64();
    let ok: Vec<Hidden> = simulated
        .into_iter()
        .filter_map(|r| r.map_err(|e| eprintln!("contour_validation: {e}")).ok())
        .collect();
    let refine = args.value("--refine");
    let options = match refine.as_deref() {
        None => CalibrationOptions {
            surrogate_only: true,
            simulate_surrogate_only: false,
            ..CalibrationOptions::default()
        },
        Some(fit @ ("force" | "contours")) => CalibrationOptions {
            fit_contours: fit == "contours",
            ..CalibrationOptions::default()
        },
        Some(other) => return Err(format!("--refine {other}: use force or contours").into()),
    };
    let ok: Vec<Hidden> = if refine.is_some() {
        let m: usize = args.parse_or("--n-refine", 6)?;
        ok.into_iter().take(m).collect()
    } else {
        ok
    };
    let names = space.names();
    let mut rows = Vec::new();
    let mut scatter: Vec<Vec<Vec<(f64, f64)>>> = Vec::new();
    let scale = if space.parameters().iter().all(|p| p.scale == Scale::Log) {
        "log"
    } else if space.parameters().iter().all(|p| p.scale == Scale::Linear) {
        "linear"
    } else {
        "own scale"
    };
    println!(
        "| model | contours read | parameter | calibrated | R^2 ({scale}) | 90 % coverage |\n|---|---|---|---|---|---|"
    );
    for (dir, model) in dirs.iter().zip(&models) {
        let mut truth: Vec<Vec<f64>> = vec![Vec::new(); names.len()];
        let mut pred: Vec<Vec<f64>> = vec![Vec::new(); names.len()];
        let mut covered = vec![0usize; names.len()];
        let mut seconds = Vec::new();
        for (k, (sample, values)) in ok.iter().enumerate() {
            let e = experiment(
                sample,
                (indenter, template.protocol),
                noise.map(|s| (s, seed + k as u64)),
            )?;
            let cal = match calibrate(&e, model, &options) {
                Ok(c) => {
                    seconds.push(c.diagnostics.refinement_seconds);
                    if refine.is_some() {
                        eprintln!(
                            "contour_validation: {}: {:.1} s, chi^2/n {:.2}, contours {}",
                            sample.display(),
                            c.diagnostics.refinement_seconds,
                            c.diagnostics.chi2_per_sample,
                            c.contours
                                .iter()
                                .map(|f| format!("{:.2}", f.rms_um))
                                .collect::<Vec<_>>()
                                .join(" ")
                        );
                    }
                    c
                }
                Err(err) => {
                    eprintln!("contour_validation: {}: {err}", sample.display());
                    continue;
                }
            };
            for (j, name) in names.iter().enumerate() {
                let post = &cal.posterior[name];
                let v = values[name];
                let par = &space.parameters()[j];
                truth[j].push(par.to_unit_unchecked(v));
                pred[j].push(par.to_unit_unchecked(post.median));
                covered[j] += usize::from(post.q05 <= v && v <= post.q95);
            }
        }
        scatter.push(
            (0..names.len())
                .map(|j| {
                    truth[j]
                        .iter()
                        .copied()
                        .zip(pred[j].iter().copied())
                        .collect()
                })
                .collect(),
        );
        let mut label = dir
            .file_name()
            .map_or_else(|| dir.display().to_string(), |s| s.to_string_lossy().into());
        if let Some(fit) = &refine {
            seconds.sort_by(f64::total_cmp);
            let median = seconds.get(seconds.len() / 2).copied().unwrap_or(f64::NAN);
            label = format!(
                "{label}, FE fit of {} ({median:.0} s median)",
                if fit == "force" {
                    "the force"
                } else {
                    "force and contours"
                }
            );
        }
        for (j, name) in names.iter().enumerate() {
            let m = truth[j].iter().sum::<f64>() / truth[j].len() as f64;
            let ss_res: f64 = truth[j]
                .iter()
                .zip(&pred[j])
                .map(|(a, b)| (a - b).powi(2))
                .sum();
            let ss_tot: f64 = truth[j].iter().map(|a| (a - m).powi(2)).sum();
            let row = Row {
                model: label.clone(),
                contours: model.card().inputs.contours.len(),
                parameter: name.clone(),
                r2: 1.0 - ss_res / ss_tot.max(1e-300),
                coverage_90: covered[j] as f64 / truth[j].len() as f64,
                n: truth[j].len(),
            };
            println!(
                "| {} | {} | {} | {} of {} | {:.3} | {:.0} % |",
                row.model,
                row.contours,
                row.parameter,
                row.n,
                ok.len(),
                row.r2,
                100.0 * row.coverage_90
            );
            rows.push(row);
        }
    }
    println!(
        "\n{} of {} hidden samples simulated on the {mesh} mesh ({sim_s:.1} s wall, 0 if reused); {}.",
        ok.len(),
        n,
        match noise {
            Some(s) => format!(
                "1 % force noise with offset, drift and approach; contour noise {s} um in r and z"
            ),
            None => "noise-free files".into(),
        }
    );
    std::fs::create_dir_all(&out)?;
    std::fs::write(
        out.join("report.json"),
        serde_json::to_string_pretty(&rows)?,
    )?;
    let figure = args
        .value("--figure")
        .map_or_else(|| out.join("predicted_vs_true.png"), PathBuf::from);
    plot(&figure, &scatter)?;
    Ok(())
}

/// Predicted against true, normalised coordinates: a row per model, a column per
/// parameter, the diagonal in grey.
fn plot(path: &Path, scatter: &[Vec<Vec<(f64, f64)>>]) -> Result<(), Box<dyn std::error::Error>> {
    let s = |e: &dyn std::fmt::Display| e.to_string();
    let rows = scatter.len();
    let cols = scatter.first().map_or(1, Vec::len).max(1);
    let labels = calib::surrogate::report::font_available();
    render_png(path, (220 * cols as u32, 220 * rows as u32), |root| {
        root.fill(&WHITE).map_err(|e| s(&e))?;
        let panels = root.split_evenly((rows, cols));
        for (panel, points) in panels.iter().zip(scatter.iter().flatten()) {
            let mut chart = ChartBuilder::on(panel)
                .margin(8)
                .x_label_area_size(if labels { 20 } else { 0 })
                .y_label_area_size(if labels { 30 } else { 0 })
                .build_cartesian_2d(-0.05..1.05, -0.05..1.05)
                .map_err(|e| s(&e))?;
            if labels {
                chart
                    .configure_mesh()
                    .disable_mesh()
                    .x_labels(3)
                    .y_labels(3)
                    .draw()
                    .map_err(|e| s(&e))?;
            }
            chart
                .draw_series(LineSeries::new([(0.0, 0.0), (1.0, 1.0)], BLACK.mix(0.3)))
                .map_err(|e| s(&e))?;
            chart
                .draw_series(
                    points
                        .iter()
                        .map(|&(x, y)| Circle::new((x, y), 2, BLUE.mix(0.7).filled())),
                )
                .map_err(|e| s(&e))?;
        }
        Ok(())
    })?;
    Ok(())
}
