//! # Twin experiments: does a flat curve pin the parameters, and does the sharp curve help?
//!
//! Run: `cargo run --release -p calib --example identifiability -- MODEL DATASET ID [ID ...]
//! [--max-simulations N]`, e.g. `... -- models/oocyte-flat data/flat_fast 621 81 481`
//! (DATASET: a set written by `oocyte dataset` with the `flat:fast` template).
//!
//! For each sample id:
//! 1. its noise-free flat force history becomes an experiment (depth = min(t, 10 um), the
//!    default oocyte geometry and protocol);
//! 2. `calibrate` refines **all six** parameters on the finite element model (fast mesh),
//!    starting from the surrogate's estimate, with a budget of N simulations (default 60);
//! 3. the sharp (5 um sphere) curve is simulated at the true and at the fitted parameters.
//!
//! Printed per id: the flat fit's relative RMS error, the fitted-minus-true parameters in
//! normalised units (the model space, [0, 1] = the prior's log range), and the relative RMS
//! difference of the two sharp curves. A flat fit far from the truth with an RMS error below
//! the noise of an experiment is a parameter set the flat data cannot exclude; the sharp
//! difference says whether a second, sharp curve would.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use calib::experiment::{Indenter, Metadata};
use calib::surrogate::Dataset;
use calib::{CalibrationOptions, Experiment, calibrate};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args: Vec<String> = std::env::args().skip(1).collect();
    let mut budget = 60;
    if let Some(i) = args.iter().position(|a| a == "--max-simulations") {
        budget = args.get(i + 1).ok_or("--max-simulations N")?.parse()?;
        args.drain(i..i + 2);
    }
    if args.len() < 3 {
        return Err(
            "usage: identifiability MODEL DATASET ID [ID ...] [--max-simulations N]".into(),
        );
    }
    let model = calib::calibrate::load_model(Path::new(&args[0]))?;
    let dataset = Dataset::load(Path::new(&args[1]))?;
    let space = model.card().space.clone();
    let options = CalibrationOptions {
        refine: Some(space.names()),
        max_simulations: Some(budget),
        ..CalibrationOptions::default()
    };
    println!(
        "| id | flat RMS (surrogate -> fit) | simulations | {} | sharp RMS difference |",
        space
            .names()
            .iter()
            .map(|n| format!("d{n}"))
            .collect::<Vec<_>>()
            .join(" | ")
    );
    println!("|---|---|---|{}---|", "---|".repeat(space.len()));
    for id in &args[2..] {
        let id: u64 = id.parse()?;
        let rec = dataset
            .records
            .iter()
            .find(|r| r.id == id)
            .ok_or(format!("no sample {id}"))?;
        let h = rec
            .outputs
            .as_ref()
            .and_then(|o| o.histories.get("flat:fast"))
            .ok_or(format!("sample {id} has no flat:fast history"))?;
        let mut csv = String::from("time_s,depth_um,force_nN\n");
        for (t, f) in h.time_s.iter().zip(&h.force_nn) {
            csv += &format!("{t},{},{f}\n", t.min(10.0));
        }
        let meta = Metadata {
            radius_um: Some(75.0),
            zona_thickness_um: Some(15.0),
            indenter: Some(Indenter::Flat),
            truth: Some(rec.parameters.clone()),
            ..Metadata::default()
        };
        let exp = Experiment::from_csv_str(&csv, &PathBuf::from(format!("sample{id}.csv")), &meta)?;
        let cal = calibrate(&exp, &model, &options)?;
        let truth_u = space.normalise(&space.values_from_map(&rec.parameters)?)?;
        let fit_u = space.normalise(&space.values_from_map(&cal.parameters)?)?;
        let sharp = sharp_difference(&exp, &rec.parameters, &cal.parameters, &options)?;
        println!(
            "| {id} | {:.2} % -> {:.3} % | {} | {} | {:.2} % |",
            100.0 * cal.diagnostics.surrogate_relative_error.unwrap_or(f64::NAN),
            100.0 * cal.relative_error,
            cal.diagnostics.simulations,
            fit_u
                .iter()
                .zip(&truth_u)
                .map(|(f, t)| format!("{:+.3}", f - t))
                .collect::<Vec<_>>()
                .join(" | "),
            100.0 * sharp
        );
    }
    Ok(())
}

/// Relative RMS difference of the sharp curves at `a` and `b` (RMS of `a`'s force).
fn sharp_difference(
    exp: &Experiment,
    a: &BTreeMap<String, f64>,
    b: &BTreeMap<String, f64>,
    options: &CalibrationOptions,
) -> Result<f64, Box<dyn std::error::Error>> {
    let mut curve = exp.curves[0].clone();
    curve.indenter = Indenter::Sharp;
    let fa = calib::calibrate::simulate_curve(exp, &curve, a, options)?;
    let fb = calib::calibrate::simulate_curve(exp, &curve, b, options)?;
    let rms = |v: &mut dyn Iterator<Item = f64>, n: usize| {
        (v.map(|x| x * x).sum::<f64>() / n as f64).sqrt()
    };
    let n = fa.len();
    Ok(rms(&mut fa.iter().zip(&fb).map(|(x, y)| x - y), n) / rms(&mut fa.iter().copied(), n))
}
