//! Validation of the inverse on data it was not made to fit.
//!
//! Held-out oocytes simulated on a mesh the networks never saw (the balanced preset; the
//! shipped networks are trained on the fast mesh), from where measured oocytes lie (the
//! centre of the default space: `examples/datasets/oocyte_holdout_balanced.toml`), are
//! turned into experiment files with 1 % force noise, a baseline offset and drift, and for
//! half of them raw indenter positions with a 6 s approach (contact found from the force
//! signal); the rest start at an instrument's contact that is up to 0.2 s off. Each file goes
//! through `calib::Experiment::from_file` and `calib::calibrate`, as a user's would.
//!
//! 1. Surrogate only, every held-out oocyte: R^2 of the log parameters (posterior mean),
//!    coverage of the central 50 / 90 / 95 % intervals, the expected-coverage curve and the
//!    rank (PIT) histogram per parameter.
//! 2. The full calibration (all six parameters unknown) of the first `--fe N`: error of
//!    every parameter, whether its 90 % interval covers the truth, fit RMS over the noise,
//!    and the time split between surrogate and refinement.
//!
//! `--mesh PRESET` sets the flat curves' mesh of the fit (`CalibrationOptions::mesh_preset`),
//! `--sharp-mesh PRESET` the sharp curves' (`CalibrationOptions::sharp_mesh_preset`).
//! `--optima N` and `--max-simulations N` set the fit's local optima and its simulation
//! budget (`CalibrationOptions::optima`, `max_simulations`); `--ramp-rate-step R` the
//! largest `k_max dt` of the fits' ramp steps (`CalibrationOptions::ramp_rate_step`), and
//! `--network-update U` their networks' update (`CalibrationOptions::network_update`),
//! `--drift-prior D` the drift nuisance's prior (`CalibrationOptions::drift_prior_per_s`;
//! 0: none).
//! `--skip N` calibrates the `--fe` experiments after the first N (a second group of the
//! same set, to judge a change on oocytes it was not tuned on).
//!
//! Writes `OUT/report.json`, `OUT/coverage.png`, `OUT/rank_histograms.png`, each full
//! calibration's `calibration.json` as `OUT/calibrations/holdout_<id>.json`, and prints
//! Markdown tables (the ones in `docs/calibration.md`).
//!
//! Run (after `oocyte dataset examples/datasets/oocyte_holdout_balanced.toml --out
//! data/holdout_balanced --threads 2`):
//!
//! ```text
//! cargo run --release -p calib --example inverse_validation -- data/holdout_balanced \
//!     models/oocyte-flat --fe 12 --out out/validation/flat
//! cargo run --release -p calib --example inverse_validation -- data/holdout_balanced \
//!     models/oocyte-flat-sharp --fe 8 --out out/validation/flat-sharp
//! ```

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::time::Instant;

use calib::Experiment;
use calib::calibrate::{CalibrationOptions, calibrate, load_model, surrogate_inputs};
use calib::experiment::{Geometry, Indenter, Metadata};
use calib::measurement::write_experiment;
use calib::scene::ProtocolSpec;
use calib::surrogate::report::render_png;
mod common;
use calib::surrogate::rng::Rng;
use calib::surrogate::{Dataset, ForceHistory, MeasurementModel};
use common::Args;
use plotters::prelude::*;
use serde::Serialize;

#[derive(Serialize, Default)]
struct ParameterSummary {
    name: String,
    r2_log: f64,
    coverage50: f64,
    coverage90: f64,
    coverage95: f64,
    mean_contraction: f64,
    rank_histogram: Vec<usize>,
}

#[derive(Serialize)]
struct FeRow {
    id: u64,
    approach: bool,
    truth: BTreeMap<String, f64>,
    estimate: BTreeMap<String, f64>,
    q05: BTreeMap<String, f64>,
    q95: BTreeMap<String, f64>,
    contraction: BTreeMap<String, f64>,
    covered: BTreeMap<String, bool>,
    rms_over_noise: Vec<f64>,
    surrogate_seconds: f64,
    refinement_seconds: f64,
    simulations: usize,
    stop_reason: String,
}

#[derive(Serialize)]
struct Report {
    holdout: String,
    model: String,
    curves: Vec<String>,
    n_experiments: usize,
    measurement: MeasurementModel,
    surrogate: Vec<ParameterSummary>,
    surrogate_coverage90_all: f64,
    expected_coverage: Vec<(f64, f64)>,
    fe: Vec<FeRow>,
    fe_coverage90_all: Option<f64>,
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args = Args::from_env();
    let usage = "usage: inverse_validation HOLDOUT_DIR MODEL_DIR [--fe N] [--skip N] [--out DIR] [--seed S] [--mesh PRESET] [--sharp-mesh PRESET] [--optima N] [--max-simulations N] [--ramp-rate-step R] [--network-update split|exponential] [--drift-prior D]";
    let (Some(holdout), Some(model_dir)) = (args.get(0), args.get(1)) else {
        return Err(usage.into());
    };
    let n_fe: usize = args.parse_or("--fe", 0)?;
    let seed: u64 = args.parse_or("--seed", 1)?;
    let out = PathBuf::from(
        args.value("--out")
            .unwrap_or_else(|| "out/validation".into()),
    );
    std::fs::create_dir_all(&out)?;
    let data = Dataset::load(holdout.as_ref())?;
    let model = load_model(model_dir.as_ref())?;
    let card = model.card();
    let space = &card.space;
    let names = space.names();
    let p = names.len();
    // which held-out histories the model reads: by indenter
    let wanted: Vec<Indenter> = card
        .inputs
        .histories
        .iter()
        .map(|h| {
            if h.name.starts_with("sharp") {
                Indenter::Sharp
            } else {
                Indenter::Flat
            }
        })
        .collect();
    let protocol = ProtocolSpec {
        depth_um: 10.0,
        rate_um_per_s: 1.0,
        hold_s: 50.0,
        sample_dt_s: 0.5,
    };
    let mm = MeasurementModel::validation();
    let tmp = out.join("experiments");
    let mut rng = Rng::with_stream(seed, 7);
    let mut pits: Vec<Vec<f64>> = Vec::new();
    let mut truth_u: Vec<Vec<f64>> = Vec::new();
    let mut mean_u: Vec<Vec<f64>> = Vec::new();
    let mut contraction = vec![0.0; p];
    let mut fe_rows = Vec::new();
    let mut experiments = Vec::new();
    for r in &data.records {
        let Some(o) = &r.outputs else { continue };
        let mut curves: Vec<(Indenter, ForceHistory, ProtocolSpec)> = Vec::new();
        for ind in &wanted {
            let h = o
                .histories
                .iter()
                .find(|(n, _)| n.starts_with(ind.name()))
                .map(|(_, h)| h.clone())
                .ok_or("the held-out set lacks a history the model reads")?;
            curves.push((*ind, h, protocol));
        }
        let draw = mm.draw(&mut rng, 0);
        let name = format!("holdout_{:03}", r.id);
        let path = write_experiment(
            &tmp,
            &name,
            &curves,
            &draw,
            Some(&r.parameters),
            Geometry::default(),
        )?;
        let exp = Experiment::from_file(&path, &Metadata::default())?;
        let inputs = surrogate_inputs(&model, &exp)?;
        let post = model.posteriors(&[&inputs])?.pop().ok_or("no posterior")?;
        let t = space.normalise(&space.values_from_map(&r.parameters)?)?;
        pits.push((0..p).map(|j| post.marginal_cdf(j, t[j])).collect());
        mean_u.push((0..p).map(|j| post.marginal_moments(j).0).collect());
        for (j, c) in contraction.iter_mut().enumerate() {
            *c += post.contraction(j);
        }
        truth_u.push(t);
        experiments.push((r.id, draw.approach_s.is_some(), exp));
    }
    let n = pits.len();
    let cov = |j: usize, level: f64| {
        pits.iter()
            .filter(|u| (u[j] - 0.5).abs() <= 0.5 * level)
            .count() as f64
            / n as f64
    };
    let mut summaries = Vec::new();
    for j in 0..p {
        let tr: Vec<f64> = truth_u.iter().map(|t| t[j]).collect();
        let pr: Vec<f64> = mean_u.iter().map(|m| m[j]).collect();
        let mt = tr.iter().sum::<f64>() / n as f64;
        let ss_res: f64 = tr.iter().zip(&pr).map(|(a, b)| (a - b).powi(2)).sum();
        let ss_tot: f64 = tr.iter().map(|a| (a - mt).powi(2)).sum();
        let mut hist = vec![0usize; 10];
        for u in &pits {
            hist[((u[j] * 10.0) as usize).min(9)] += 1;
        }
        summaries.push(ParameterSummary {
            name: names[j].clone(),
            r2_log: 1.0 - ss_res / ss_tot.max(1e-300),
            coverage50: cov(j, 0.5),
            coverage90: cov(j, 0.9),
            coverage95: cov(j, 0.95),
            mean_contraction: contraction[j] / n as f64,
            rank_histogram: hist,
        });
    }
    let levels: Vec<f64> = (1..20).map(|i| f64::from(i) * 0.05).collect();
    let expected: Vec<(f64, f64)> = levels
        .iter()
        .map(|&l| (l, (0..p).map(|j| cov(j, l)).sum::<f64>() / p as f64))
        .collect();
    let cov90_all = (0..p).map(|j| cov(j, 0.9)).sum::<f64>() / p as f64;
    println!(
        "## Surrogate only: {n} held-out oocytes (balanced mesh, 1 % noise), model {model_dir}\n"
    );
    println!("| parameter | R^2 (log) | 50 % | 90 % | 95 % | mean contraction |");
    println!("|---|---|---|---|---|---|");
    for s in &summaries {
        println!(
            "| {} | {:.3} | {:.2} | {:.2} | {:.2} | {:.2} |",
            s.name, s.r2_log, s.coverage50, s.coverage90, s.coverage95, s.mean_contraction
        );
    }
    println!(
        "| all | | {:.2} | {:.2} | {:.2} | |\n",
        (0..p).map(|j| cov(j, 0.5)).sum::<f64>() / p as f64,
        cov90_all,
        (0..p).map(|j| cov(j, 0.95)).sum::<f64>() / p as f64
    );

    // 2. full calibrations
    let mut options = CalibrationOptions::default();
    if let Some(m) = args.value("--mesh") {
        options.mesh_preset = m;
    }
    if let Some(m) = args.value("--sharp-mesh") {
        options.sharp_mesh_preset = m;
    }
    if let Some(v) = args.value("--optima") {
        options.optima = Some(v.parse().map_err(|_| "--optima: a count")?);
    }
    if let Some(v) = args.value("--max-simulations") {
        options.max_simulations = Some(v.parse().map_err(|_| "--max-simulations: a count")?);
    }
    if let Some(v) = args.value("--network-update") {
        options.network_update = v.parse().map_err(|e| format!("--network-update {e}"))?;
    }
    if let Some(v) = args.value("--ramp-rate-step") {
        options.ramp_rate_step = Some(v.parse().map_err(|_| "--ramp-rate-step: a number")?);
    }
    if let Some(v) = args.value("--drift-prior") {
        options.drift_prior_per_s = v.parse().map_err(|_| "--drift-prior: a number")?;
    }
    options.check()?;
    let skip: usize = args.parse_or("--skip", 0)?;
    let saved = out.join("calibrations");
    std::fs::create_dir_all(&saved)?;
    for (id, approach, exp) in experiments.iter().skip(skip).take(n_fe) {
        let t0 = Instant::now();
        let cal = calibrate(exp, &model, &options)?;
        std::fs::write(saved.join(format!("holdout_{id:03}.json")), cal.to_json()?)?;
        let truth = exp.truth.clone().unwrap_or_default();
        let covered: BTreeMap<String, bool> = cal.covers_truth().into_iter().collect();
        let row = FeRow {
            id: *id,
            approach: *approach,
            estimate: cal.parameters.clone(),
            q05: cal
                .posterior
                .iter()
                .map(|(k, v)| (k.clone(), v.q05))
                .collect(),
            q95: cal
                .posterior
                .iter()
                .map(|(k, v)| (k.clone(), v.q95))
                .collect(),
            contraction: cal
                .posterior
                .iter()
                .map(|(k, v)| (k.clone(), v.contraction))
                .collect(),
            covered,
            rms_over_noise: cal.curves.iter().map(|c| c.rms_over_noise).collect(),
            surrogate_seconds: cal.diagnostics.surrogate_seconds,
            refinement_seconds: cal.diagnostics.refinement_seconds,
            simulations: cal.diagnostics.simulations,
            stop_reason: cal.diagnostics.stop_reason.clone(),
            truth,
        };
        eprintln!(
            "{} ({:.1} s): {}",
            id,
            t0.elapsed().as_secs_f64(),
            names
                .iter()
                .map(|n| format!(
                    "{n} {:+.1}%{}",
                    100.0 * (row.estimate[n] / row.truth[n] - 1.0),
                    if row.covered[n] { "" } else { "!" }
                ))
                .collect::<Vec<_>>()
                .join(" ")
        );
        fe_rows.push(row);
    }
    let fe_cov = (!fe_rows.is_empty()).then(|| {
        let c: usize = fe_rows
            .iter()
            .map(|r| r.covered.values().filter(|v| **v).count())
            .sum();
        c as f64 / (fe_rows.len() * p) as f64
    });
    if !fe_rows.is_empty() {
        println!(
            "## Full calibration, all six unknown: {} experiments\n",
            fe_rows.len()
        );
        let mut head = "| id | approach |".to_string();
        for n in &names {
            head += &format!(" {n} err % |");
        }
        head += " RMS / noise | surrogate s | refinement s | sims |";
        println!("{head}");
        println!("|{}", "---|".repeat(names.len() + 6));
        for r in &fe_rows {
            let mut line = format!("| {} | {} |", r.id, if r.approach { "yes" } else { "no" });
            for n in &names {
                line += &format!(
                    " {:+.1}{} |",
                    100.0 * (r.estimate[n] / r.truth[n] - 1.0),
                    if r.covered[n] { "" } else { " (out)" }
                );
            }
            line += &format!(
                " {} | {:.2} | {:.1} | {} |",
                r.rms_over_noise
                    .iter()
                    .map(|v| format!("{v:.2}"))
                    .collect::<Vec<_>>()
                    .join(" / "),
                r.surrogate_seconds,
                r.refinement_seconds,
                r.simulations
            );
            println!("{line}");
        }
        println!(
            "\n90 % intervals covering the truth: {:.1} % of (experiment, parameter) pairs",
            100.0 * fe_cov.unwrap_or(0.0)
        );
    }
    let report = Report {
        holdout: holdout.to_string(),
        model: model_dir.to_string(),
        curves: wanted.iter().map(|i| i.name().to_string()).collect(),
        n_experiments: n,
        measurement: mm,
        surrogate: summaries,
        surrogate_coverage90_all: cov90_all,
        expected_coverage: expected,
        fe: fe_rows,
        fe_coverage90_all: fe_cov,
    };
    std::fs::write(
        out.join("report.json"),
        serde_json::to_string_pretty(&report)?,
    )?;
    plots(&report, &out)?;
    Ok(())
}

fn plots(report: &Report, out: &std::path::Path) -> Result<(), Box<dyn std::error::Error>> {
    let s = |e: &dyn std::fmt::Display| e.to_string();
    let labels = calib::surrogate::report::font_available();
    render_png(&out.join("coverage.png"), (520, 480), |root| {
        root.fill(&WHITE).map_err(|e| s(&e))?;
        let mut chart = ChartBuilder::on(root)
            .margin(15)
            .x_label_area_size(35)
            .y_label_area_size(45)
            .build_cartesian_2d(0.0..1.0, 0.0..1.0)
            .map_err(|e| s(&e))?;
        if labels {
            chart.configure_mesh().draw().map_err(|e| s(&e))?;
        }
        chart
            .draw_series(LineSeries::new([(0.0, 0.0), (1.0, 1.0)], BLACK.mix(0.4)))
            .map_err(|e| s(&e))?;
        chart
            .draw_series(LineSeries::new(
                report.expected_coverage.iter().copied(),
                BLUE.stroke_width(2),
            ))
            .map_err(|e| s(&e))?;
        chart
            .draw_series(
                report
                    .expected_coverage
                    .iter()
                    .map(|&(x, y)| Circle::new((x, y), 3, BLUE.filled())),
            )
            .map_err(|e| s(&e))?;
        Ok(())
    })?;
    render_png(&out.join("rank_histograms.png"), (900, 520), |root| {
        root.fill(&WHITE).map_err(|e| s(&e))?;
        let panels = root.split_evenly((2, 3));
        for (panel, p) in panels.iter().zip(&report.surrogate) {
            let top = p.rank_histogram.iter().copied().max().unwrap_or(1).max(1) as f64 * 1.2;
            let mut chart = ChartBuilder::on(panel)
                .margin(10)
                .x_label_area_size(25)
                .y_label_area_size(35)
                .build_cartesian_2d(0.0..1.0, 0.0..top)
                .map_err(|e| s(&e))?;
            if labels {
                chart
                    .configure_mesh()
                    .disable_mesh()
                    .draw()
                    .map_err(|e| s(&e))?;
            }
            chart
                .draw_series(p.rank_histogram.iter().enumerate().map(|(i, &c)| {
                    let x0 = i as f64 / 10.0;
                    Rectangle::new([(x0, 0.0), (x0 + 0.1, c as f64)], BLUE.mix(0.5).filled())
                }))
                .map_err(|e| s(&e))?;
            let expected = report.n_experiments as f64 / 10.0;
            chart
                .draw_series(LineSeries::new([(0.0, expected), (1.0, expected)], RED))
                .map_err(|e| s(&e))?;
        }
        Ok(())
    })?;
    Ok(())
}
