//! How the gain from contours falls as their pixel noise grows: one panel per parameter,
//! R^2 of the networks trained and tested at each contour noise (a line through the levels)
//! against the force-only network's R^2 on the same noisy hidden samples (a dashed level).
//!
//! The inputs are the `report.json` files of `contour_validation` (one per noise level, with
//! the contour network's rows; and one holding the force-only network's rows, the model
//! whose `contours read` is 0). `scripts/contour_study.sh` writes them and calls this.
//!
//! ```text
//! cargo run --release -p calib --example noise_curve -- --out curve.png \
//!     --force-only noisy.json 0=noise_0.json 0.1=noise_0.1.json 0.3=noise_0.3.json 1=noise_1.json
//! ```
//!
//! Prints the curve as a markdown table (parameter, force-only R^2, then R^2 at each level).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use calib::surrogate::report::{font_available, render_png};
use plotters::prelude::*;
use serde::Deserialize;

mod common;
use common::Args;

/// A row of `contour_validation`'s `report.json`.
#[derive(Deserialize)]
struct Row {
    contours: usize,
    parameter: String,
    r2: f64,
}

fn rows(path: &Path) -> Result<Vec<Row>, String> {
    let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
    serde_json::from_str(&text).map_err(|e| format!("{}: {e}", path.display()))
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args = Args::from_env();
    let out = PathBuf::from(args.value("--out").ok_or("--out PNG is required")?);
    let baseline_file = args
        .value("--force-only")
        .ok_or("--force-only REPORT is required")?;
    // the force-only network's rows (it reads no contour), in the design's order
    let baseline_rows: Vec<Row> = rows(Path::new(&baseline_file))?
        .into_iter()
        .filter(|r| r.contours == 0)
        .collect();
    if baseline_rows.is_empty() {
        return Err(format!("{baseline_file}: no force-only rows (contours read 0)").into());
    }
    let order: Vec<String> = baseline_rows.iter().map(|r| r.parameter.clone()).collect();
    let baseline: BTreeMap<String, f64> = baseline_rows
        .into_iter()
        .map(|r| (r.parameter, r.r2))
        .collect();
    // (noise um, parameter -> R^2 of the contour network)
    let mut levels: Vec<(f64, BTreeMap<String, f64>)> = Vec::new();
    for arg in args.positional() {
        let (s, file) = arg
            .split_once('=')
            .ok_or_else(|| format!("`{arg}`: give NOISE_UM=REPORT.json"))?;
        let s: f64 = s
            .parse()
            .map_err(|_| format!("`{arg}`: the noise `{s}` is not a number"))?;
        let r2 = rows(Path::new(file))?
            .into_iter()
            .filter(|r| r.contours > 0)
            .map(|r| (r.parameter, r.r2))
            .collect();
        levels.push((s, r2));
    }
    if levels.is_empty() {
        return Err("give at least one NOISE_UM=REPORT.json".into());
    }
    levels.sort_by(|a, b| a.0.total_cmp(&b.0));

    print!("| parameter | force only |");
    for (s, _) in &levels {
        print!(" {s} um |");
    }
    println!("\n|---|---|{}", "---|".repeat(levels.len()));
    for p in &order {
        print!("| {p} | {:.3} |", baseline[p]);
        for (_, r2) in &levels {
            match r2.get(p) {
                Some(v) => print!(" {v:.3} |"),
                None => print!(" - |"),
            }
        }
        println!();
    }
    plot(&out, &order, &baseline, &levels)?;
    Ok(())
}

/// One panel per parameter: x the contour noise (um), y R^2 (clipped below at -0.5).
fn plot(
    path: &Path,
    order: &[String],
    baseline: &BTreeMap<String, f64>,
    levels: &[(f64, BTreeMap<String, f64>)],
) -> Result<(), Box<dyn std::error::Error>> {
    let s = |e: &dyn std::fmt::Display| e.to_string();
    let labels = font_available();
    let x_max = levels.last().map_or(1.0, |l| l.0).max(1e-3) * 1.05;
    let y_min = -0.5;
    let clip = |v: f64| v.max(y_min);
    let cols = order.len().clamp(1, 3);
    let rows = order.len().div_ceil(cols);
    render_png(path, (260 * cols as u32, 240 * rows as u32), |root| {
        root.fill(&WHITE).map_err(|e| s(&e))?;
        let panels = root.split_evenly((rows, cols));
        for (panel, p) in panels.iter().zip(order) {
            let mut builder = ChartBuilder::on(panel);
            builder
                .margin(8)
                .x_label_area_size(if labels { 30 } else { 0 })
                .y_label_area_size(if labels { 36 } else { 0 });
            if labels {
                builder.caption(p, ("sans-serif", 16));
            }
            let mut chart = builder
                .build_cartesian_2d(0.0..x_max, y_min..1.05)
                .map_err(|e| s(&e))?;
            if labels {
                chart
                    .configure_mesh()
                    .disable_mesh()
                    .x_desc("contour noise, um")
                    .y_desc("R^2")
                    .x_labels(4)
                    .y_labels(4)
                    .draw()
                    .map_err(|e| s(&e))?;
            }
            let b = clip(baseline[p]);
            chart
                .draw_series(DashedLineSeries::new(
                    [(0.0, b), (x_max, b)],
                    6,
                    4,
                    RED.mix(0.8).stroke_width(2),
                ))
                .map_err(|e| s(&e))?;
            let points: Vec<(f64, f64)> = levels
                .iter()
                .filter_map(|(x, r2)| r2.get(p).map(|&v| (*x, clip(v))))
                .collect();
            chart
                .draw_series(LineSeries::new(points.clone(), BLUE.stroke_width(2)))
                .map_err(|e| s(&e))?;
            chart
                .draw_series(
                    points
                        .iter()
                        .map(|&(x, y)| Circle::new((x, y), 3, BLUE.filled())),
                )
                .map_err(|e| s(&e))?;
        }
        Ok(())
    })?;
    Ok(())
}
