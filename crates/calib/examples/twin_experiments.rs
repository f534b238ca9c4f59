//! Twin experiments: what the data can tell, apart from any model error.
//!
//! One oocyte of the demo (`calib::synthetic::DEMO_OOCYTES`, its six parameters known) is
//! simulated once on exactly the finite element model a calibration fits with (flat curve on
//! the `fast` mesh, sharp curve on `fast` refined to `SHARP_TIP_SIZE_FRACTION` of the tip,
//! and the fit's time step set to the data's 0.5 s sample interval instead of 1 s), so that
//! the fit's model is the truth's. The curves are then recorded `N` times with
//! independent white noise of the given level (no offset, drift or contact error), and once
//! without noise, and each record is calibrated with all six parameters unknown
//! (`calib::calibrate`, default options).
//!
//! - The noise-free twin shows the bias of the fit itself (prior, optimiser, stopping rule).
//! - The spread of the noisy twins is the information the curve carries at that noise:
//!   a parameter whose estimates scatter by more than a target cannot be brought within it
//!   by any fit of such data. Beside it, the mean half-width of the reported 90 % interval
//!   and how often it covers the truth say whether the intervals are honest.
//!
//! Run:
//!
//! ```text
//! cargo run --release -p calib --example twin_experiments -- models/oocyte-flat-sharp \
//!     --oocyte oocyte4 --n 6 --noise 0.01 --out out/twins/oocyte4
//! cargo run --release -p calib --example twin_experiments -- models/oocyte-flat \
//!     --oocyte oocyte1 --n 6 --noise 0.01 --out out/twins/oocyte1
//! ```
//!
//! `--max-simulations M` gives the fit one optimum and M simulations (the default: two
//! optima and 60 for one curve, one and 48 for a pair), to tell a fit that stopped early
//! from one that converged.
//!
//! `--fit-mesh balanced` fits the flat curves on that preset instead of `fast`.
//!
//! `--data-mesh balanced` (or `fast`, `reference`) simulates the truth on that preset instead
//! (sharp curves with the preset's own tip refinement): the noise-free row is then the bias
//! that the fit's mesh error alone causes.
//!
//! Prints a Markdown table per parameter and writes `OUT/twins.json`.

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::time::Instant;

use calib::Experiment;
use calib::calibrate::{CalibrationOptions, ParameterPosterior, calibrate, load_model};
use calib::dataset::apply;
use calib::experiment::{Geometry, Indenter, Metadata};
use calib::measurement::write_experiment;
use calib::scene::{IndenterSpec, SHARP_TIP_RADIUS_UM, Scene};
use calib::simulate::{SimulationOptions, simulate};
use calib::surrogate::{ForceHistory, MeasurementDraw, ParameterPoint};
use calib::synthetic::{DEMO_OOCYTES, PARAMETER_NAMES};

use serde::Serialize;

mod common;
use common::Args;

#[derive(Serialize)]
struct Twin {
    noise: f64,
    seed: u64,
    estimate: BTreeMap<String, f64>,
    posterior: BTreeMap<String, ParameterPosterior>,
    covered: BTreeMap<String, bool>,
    rms_over_noise: Vec<f64>,
    simulations: usize,
    seconds: f64,
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args = Args::from_env();
    let usage = "usage: twin_experiments MODEL_DIR [--oocyte NAME] [--n N] [--noise X] [--data-mesh fit|fast|balanced|reference] [--max-simulations M] [--fit-mesh PRESET] [--out DIR]";
    let Some(model_dir) = args.get(0) else {
        return Err(usage.into());
    };
    let flag = |name: &str| args.value(name);
    let name = flag("--oocyte").unwrap_or_else(|| "oocyte4".into());
    let n: u64 = args.parse_or("--n", 6)?;
    let noise: f64 = args.parse_or("--noise", 0.01)?;
    let data_mesh = flag("--data-mesh").unwrap_or_else(|| "fit".into());
    if !["fit", "fast", "balanced", "reference"].contains(&data_mesh.as_str()) {
        return Err(format!("--data-mesh {data_mesh}: {usage}").into());
    }
    let out = PathBuf::from(flag("--out").unwrap_or_else(|| format!("out/twins/{name}")));
    let oocyte = DEMO_OOCYTES
        .iter()
        .find(|o| o.name == name)
        .ok_or_else(|| format!("--oocyte {name}: use one of oocyte1 .. oocyte5"))?;
    let model = load_model(model_dir.as_ref())?;
    let mut options = CalibrationOptions::default();
    if data_mesh == "fit" {
        // the fit's model samples as the data do, so that it is the truth's exactly
        options.sample_dt_s = Scene::default_oocyte(IndenterSpec::Flat)
            .protocol
            .sample_dt_s;
    }
    if let Some(m) = flag("--fit-mesh") {
        // the flat curves' preset of the fit
        options.mesh_preset = m;
        options.check()?;
    }
    if let Some(m) = flag("--max-simulations") {
        options.max_simulations = Some(m.parse().map_err(|_| format!("--max-simulations {m}"))?);
    }
    let truth = oocyte.parameters();
    let point = ParameterPoint {
        id: 0,
        values: truth.clone(),
    };

    // the truth, simulated on the calibration's own finite element model (or a preset's)
    let mut kinds = vec![(Indenter::Flat, IndenterSpec::Flat)];
    if oocyte.sharp {
        kinds.push((
            Indenter::Sharp,
            IndenterSpec::Sphere {
                radius_um: SHARP_TIP_RADIUS_UM,
            },
        ));
    }
    let mut curves = Vec::new();
    for (ind, spec) in kinds {
        let mut scene = Scene::default_oocyte(spec);
        if data_mesh == "fit" {
            scene.mesh.preset = Some(options.preset_for(ind).to_string());
            scene.mesh.tip_size_fraction = options.tip_fraction_for(ind);
        } else {
            scene.mesh.preset = Some(data_mesh.clone());
        }
        let scene = apply(&scene, &point)?;
        let r = simulate(&scene, &SimulationOptions::default())?;
        let h = ForceHistory {
            time_s: r.force.iter().map(|f| f.time_s).collect(),
            force_nn: r.force.iter().map(|f| f.force_nn).collect(),
        };
        curves.push((ind, h, scene.protocol));
    }

    let mut twins = Vec::new();
    for k in 0..=n {
        let level = if k == 0 { 0.0 } else { noise };
        let draw = MeasurementDraw {
            white_noise: level,
            low_frequency_noise: 0.0,
            low_frequency_time_s: 5.0,
            baseline_offset: 0.0,
            baseline_drift_per_s: 0.0,
            approach_s: None,
            contact_time_error_s: 0.0,
            force_scale: 1.0,
            mesh_discrepancy: None,
            noise_seed: 100 + k,
            contour_noise_um: 0.0,
        };
        let stem = format!("{name}_twin{k}");
        let path = write_experiment(
            &out,
            &stem,
            &curves,
            &draw,
            Some(&truth),
            Geometry::default(),
        )?;
        let exp = Experiment::from_file(&path, &Metadata::default())?;
        let t0 = Instant::now();
        let cal = calibrate(&exp, &model, &options)?;
        let twin = Twin {
            noise: level,
            seed: draw.noise_seed,
            estimate: cal.parameters.clone(),
            posterior: cal.posterior.clone(),
            covered: cal.covers_truth().into_iter().collect(),
            rms_over_noise: cal.curves.iter().map(|c| c.rms_over_noise).collect(),
            simulations: cal.diagnostics.simulations,
            seconds: t0.elapsed().as_secs_f64(),
        };
        eprintln!(
            "twin {k} (noise {level}, {:.1} s, {} simulations): {}",
            twin.seconds,
            twin.simulations,
            PARAMETER_NAMES
                .iter()
                .map(|p| format!(
                    "{p} {:+.1}%{}",
                    100.0 * (twin.estimate[*p] / truth[*p] - 1.0),
                    if twin.covered[*p] { "" } else { "!" }
                ))
                .collect::<Vec<_>>()
                .join(" ")
        );
        twins.push(twin);
    }

    let noisy = &twins[1..];
    let m = noisy.len().max(1) as f64;
    println!(
        "## Twin experiments: {name} ({}), data on {}, {} records at {:.1} % white noise and one without\n",
        if oocyte.sharp { "flat + sharp" } else { "flat" },
        if data_mesh == "fit" {
            "the fit's own finite element model".to_string()
        } else {
            format!("the `{data_mesh}` mesh")
        },
        noisy.len(),
        100.0 * noise
    );
    println!(
        "| parameter | truth | noise-free error % | mean error % | sd of the error % | mean 90 % half-width % | covered | within 5 % | within 10 % |"
    );
    println!("|---|---|---|---|---|---|---|---|---|");
    for p in PARAMETER_NAMES {
        let t = truth[p];
        let errs: Vec<f64> = noisy
            .iter()
            .map(|w| 100.0 * (w.estimate[p] / t - 1.0))
            .collect();
        let mean = errs.iter().sum::<f64>() / m;
        let sd = (errs.iter().map(|e| (e - mean).powi(2)).sum::<f64>() / (m - 1.0).max(1.0)).sqrt();
        let half: f64 = noisy
            .iter()
            .map(|w| 50.0 * (w.posterior[p].q95 - w.posterior[p].q05) / t)
            .sum::<f64>()
            / m;
        let covered = noisy.iter().filter(|w| w.covered[p]).count();
        let within = |lim: f64| errs.iter().filter(|e| e.abs() <= lim).count();
        println!(
            "| {p} | {t} | {:+.1} | {mean:+.1} | {sd:.1} | {half:.1} | {covered}/{} | {}/{} | {}/{} |",
            100.0 * (twins[0].estimate[p] / t - 1.0),
            noisy.len(),
            within(5.0),
            noisy.len(),
            within(10.0),
            noisy.len()
        );
    }
    let rms: Vec<f64> = noisy
        .iter()
        .flat_map(|w| w.rms_over_noise.clone())
        .collect();
    let secs: Vec<f64> = noisy.iter().map(|w| w.seconds).collect();
    println!(
        "\nFit RMS / noise {:.2}-{:.2}; {:.1}-{:.1} s per calibration.",
        rms.iter().copied().fold(f64::INFINITY, f64::min),
        rms.iter().copied().fold(0.0, f64::max),
        secs.iter().copied().fold(f64::INFINITY, f64::min),
        secs.iter().copied().fold(0.0, f64::max),
    );
    std::fs::write(
        out.join("twins.json"),
        serde_json::to_string_pretty(&twins)?,
    )?;
    Ok(())
}
