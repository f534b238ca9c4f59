//! # Does force-dependent detachment soften the sharp curve and spare the flat one?
//!
//! The paper's section 5.2 (its Fig. 8): with parameters fitted to the flat curves, the model
//! overestimates the sharp (5 um sphere) indentation of every oocyte: the measured loading
//! slope is softer and the hold relaxes less than predicted. Its hypothesis is a detachment
//! rate that grows with the local stress, as Bell's law has it, which would matter under a
//! sharp tip and hardly under a flat punch.
//!
//! This study puts Bell kinetics on the zona's dynamic network of the default oocyte (Table
//! 2's zona, `docs/architecture.md`): `k = k_z exp((sqrt(tr(mu) / 3) - 1) / s)`, with the
//! chain-stretch scale `s` from large (constant kinetics) to small, and simulates the flat
//! and the sharp indentation (10 um at 1 um/s, 50 s hold, balanced mesh). For each `s` it
//! prints the peak force, the fraction relaxed in the hold, and the largest difference from
//! the constant-rate curve in % of that curve's peak, and draws the curves
//! (`OUT/bell_softening.png`).
//!
//! Run: `cargo run --release -p calib --example bell_softening -- [--out DIR] [--scales
//! 1,0.3,0.1,0.05,0.03]`
//! (a table for `docs/studies.md`).

use std::path::PathBuf;
use std::time::Instant;

use calib::scene::{IndenterSpec, SHARP_TIP_RADIUS_UM, Scene};
use calib::simulate::{SimulationOptions, simulate};
use calib::surrogate::report::{font_available, render_png};
use calib::tnt_constitutive::spec::{KineticsSpec, NetworkSpec};
mod common;
use common::Args;
use plotters::prelude::*;

/// One simulated curve: the force scale (None: constant kinetics) and the force history.
struct Run {
    scale: Option<f64>,
    time_s: Vec<f64>,
    force_nn: Vec<f64>,
    wall_s: f64,
}

fn run(indenter: IndenterSpec, scale: Option<f64>) -> Result<Run, Box<dyn std::error::Error>> {
    let mut scene = Scene::default_oocyte(indenter);
    let zona = scene
        .materials
        .iter_mut()
        .find(|m| m.region.as_deref() == Some("zona"))
        .ok_or("the default oocyte has a zona")?;
    for n in &mut zona.networks {
        if let NetworkSpec::Dynamic { kinetics, .. } = n {
            *kinetics = scale.map(|force_scale| KineticsSpec::Bell { force_scale });
        }
    }
    scene.validate()?;
    let t0 = Instant::now();
    let r = simulate(&scene, &SimulationOptions::default())?;
    Ok(Run {
        scale,
        time_s: r.force.iter().map(|f| f.time_s).collect(),
        force_nn: r.force.iter().map(|f| f.force_nn).collect(),
        wall_s: t0.elapsed().as_secs_f64(),
    })
}

fn peak(f: &[f64]) -> f64 {
    f.iter().fold(0.0f64, |a, &x| a.max(x))
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args = Args::from_env();
    let flag = |name: &str| args.value(name);
    let out = PathBuf::from(flag("--out").unwrap_or_else(|| "out/studies".into()));
    let scales: Vec<f64> = flag("--scales")
        .unwrap_or_else(|| "1,0.3,0.1,0.05,0.03".into())
        .split(',')
        .map(|s| s.trim().parse::<f64>())
        .collect::<Result<_, _>>()?;
    if scales.iter().any(|&s| !(s.is_finite() && s > 0.0)) {
        return Err("--scales: positive force scales, comma separated".into());
    }
    std::fs::create_dir_all(&out)?;
    let indenters = [
        ("flat", IndenterSpec::Flat),
        (
            "sharp",
            IndenterSpec::Sphere {
                radius_um: SHARP_TIP_RADIUS_UM,
            },
        ),
    ];
    let mut all: Vec<(&str, Vec<Run>)> = Vec::new();
    for (name, ind) in indenters {
        let mut runs = vec![run(ind, None)?];
        for &s in &scales {
            match run(ind, Some(s)) {
                Ok(r) => runs.push(r),
                Err(e) => eprintln!("{name}, s = {s}: {e}"),
            }
        }
        all.push((name, runs));
    }
    println!(
        "| indenter | chain-stretch scale s | peak nN | peak vs constant | relaxed in the hold | largest difference (% of the constant curve's peak) | wall s |"
    );
    println!("|---|---|---|---|---|---|---|");
    for (name, runs) in &all {
        let base = &runs[0];
        let p0 = peak(&base.force_nn);
        for r in runs {
            let p = peak(&r.force_nn);
            let end = r.force_nn.last().copied().unwrap_or(0.0);
            let diff = r
                .force_nn
                .iter()
                .zip(&base.force_nn)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0f64, f64::max);
            println!(
                "| {name} | {} | {p:.1} | {:+.1} % | {:.1} % | {:.2} % | {:.1} |",
                r.scale.map_or("constant".into(), |s| format!("{s}")),
                100.0 * (p / p0 - 1.0),
                100.0 * (1.0 - end / p.max(1e-300)),
                100.0 * diff / p0,
                r.wall_s
            );
        }
    }
    let path = out.join("bell_softening.png");
    let labels = font_available();
    let s = |e: &dyn std::fmt::Display| e.to_string();
    render_png(&path, (1000, 420), |root| {
        root.fill(&WHITE).map_err(|e| s(&e))?;
        for ((name, runs), panel) in all.iter().zip(root.split_evenly((1, 2))) {
            let top = runs.iter().map(|r| peak(&r.force_nn)).fold(1.0, f64::max) * 1.05;
            let mut b = ChartBuilder::on(&panel);
            b.margin(12).x_label_area_size(35).y_label_area_size(50);
            if labels {
                b.caption(
                    format!("{name}: Bell kinetics in the zona"),
                    ("sans-serif", 18),
                );
            }
            let mut chart = b
                .build_cartesian_2d(0.0..60.0, 0.0..top)
                .map_err(|e| s(&e))?;
            if labels {
                chart
                    .configure_mesh()
                    .x_desc("time (s)")
                    .y_desc("force (nN)")
                    .draw()
                    .map_err(|e| s(&e))?;
            }
            for (i, r) in runs.iter().enumerate() {
                let colour = Palette99::pick(i).to_rgba();
                let series = chart
                    .draw_series(LineSeries::new(
                        r.time_s.iter().copied().zip(r.force_nn.iter().copied()),
                        colour.stroke_width(2),
                    ))
                    .map_err(|e| s(&e))?;
                if labels {
                    series
                        .label(r.scale.map_or("constant".into(), |v| format!("s = {v}")))
                        .legend(move |(x, y)| {
                            PathElement::new([(x, y), (x + 18, y)], colour.stroke_width(2))
                        });
                }
            }
            if labels {
                chart
                    .configure_series_labels()
                    .background_style(WHITE.mix(0.8))
                    .border_style(BLACK)
                    .draw()
                    .map_err(|e| s(&e))?;
            }
        }
        Ok(())
    })?;
    eprintln!("-> {}", path.display());
    Ok(())
}
