//! Whether the held-out calibrations that miss an accuracy target could have met it from
//! their data: each miss is calibrated again with the parameters that force curves do not
//! pin (the confounders: the zona's compressibility and the cytoplasm, by default) fixed at
//! their true values, and the two fits' data misfits are compared.
//!
//! Reads the output of `inverse_validation` (`OUT/calibrations/holdout_<id>.json` and the
//! experiment files `OUT/experiments/holdout_<id>.csv` it calibrated) and, for every
//! calibration that misses a target (g_zs beyond 5 %; for a flat + sharp pair also g_zd
//! beyond 5 % and k_z beyond 10 %, the realistic-calibration targets), runs
//! `calib::calibrate` on the same experiment file with `CalibrationOptions::fixed` set to the
//! truth of the `--fix` parameters (default `kappa_z,g_c,k_c`), the other options the
//! defaults that `inverse_validation` used.
//!
//! The data's chi^2 of a fit is `sum over curves of n (RMS / noise)^2` (n samples, the
//! curve's own noise estimate, the same for both fits). `delta chi^2 = chi^2(confounders at
//! the truth) - chi^2(free)`: below the likelihood-ratio test's 90 % point for as many
//! degrees of freedom as parameters fixed (2.71, 4.61, 6.25 for 1, 2, 3), the data do not
//! reject the truth's confounders, so they cannot tell the free fit's point from one where
//! the target is met: the miss is set by what the curves carry (and by the prior along the
//! directions they leave free), not by the fit. A delta below minus that point means the
//! free fit ended at a worse local optimum than the constrained one: a miss of the fit.
//!
//! ```text
//! cargo run --release -p calib --example inverse_validation -- data/holdout_balanced \
//!     models/oocyte-flat-sharp --fe 48 --out out/validation/flat-sharp
//! cargo run --release -p calib --example known_confounders -- out/validation/flat-sharp \
//!     models/oocyte-flat-sharp
//! ```
//!
//! Prints one markdown table (a row per miss) and a summary line.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use calib::Experiment;
use calib::calibrate::{Calibration, CalibrationOptions, calibrate, load_model};
use calib::experiment::Metadata;
mod common;
use common::Args;

/// The targets: parameter, largest relative error, and whether it applies to one curve.
const TARGETS: [(&str, f64, bool); 3] = [
    ("g_zs", 0.05, true),
    ("g_zd", 0.05, false),
    ("k_z", 0.10, false),
];

/// The likelihood-ratio test's 90 % point of chi^2 with 1..=6 degrees of freedom.
const CHI2_90: [f64; 6] = [2.706, 4.605, 6.251, 7.779, 9.236, 10.645];

/// The data's chi^2 of a calibration: per curve, samples times (RMS / noise)^2.
fn chi2(c: &Calibration) -> f64 {
    c.curves
        .iter()
        .map(|k| k.time_s.len() as f64 * k.rms_over_noise * k.rms_over_noise)
        .sum()
}

/// Relative error of `name` in `c` against `truth`.
fn error(c: &Calibration, truth: &BTreeMap<String, f64>, name: &str) -> Option<f64> {
    Some(c.parameters.get(name)? / truth.get(name)? - 1.0)
}

/// The targets `c` misses.
fn misses(c: &Calibration, truth: &BTreeMap<String, f64>) -> Vec<&'static str> {
    TARGETS
        .iter()
        .filter(|(_, _, single)| *single || c.curves.len() > 1)
        .filter(|(n, tol, _)| error(c, truth, n).is_some_and(|e| e.abs() > *tol))
        .map(|(n, _, _)| *n)
        .collect()
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args = Args::from_env();
    let usage = "usage: known_confounders VALIDATION_OUT MODEL_DIR [--fix NAME,NAME,...]";
    let (Some(out), Some(model_dir)) = (args.get(0), args.get(1)) else {
        return Err(usage.into());
    };
    let fix: Vec<String> = args
        .value("--fix")
        .unwrap_or_else(|| "kappa_z,g_c,k_c".into())
        .split(',')
        .map(|s| s.trim().to_string())
        .filter(|s| !s.is_empty())
        .collect();
    if fix.is_empty() || fix.len() > CHI2_90.len() {
        return Err(format!("--fix: 1 to {} parameter names", CHI2_90.len()).into());
    }
    let threshold = CHI2_90[fix.len() - 1];
    let model = load_model(model_dir.as_ref())?;
    let out = Path::new(out);
    let mut files: Vec<PathBuf> = std::fs::read_dir(out.join("calibrations"))
        .map_err(|e| {
            format!(
                "{}: {e} (run inverse_validation with --out first)",
                out.display()
            )
        })?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "json"))
        .collect();
    files.sort();
    println!(
        "| id | misses | free: g_zs / g_zd / k_z err % | {} known: g_zs / g_zd / k_z err % | chi^2 free | chi^2 known | delta chi^2 | data tell the truth's {} apart |",
        fix.join(", "),
        fix.join(", ")
    );
    println!("|---|---|---|---|---|---|---|---|");
    let (mut n_cal, mut n_miss, mut n_untold, mut n_worse, mut n_met) = (0, 0, 0, 0, 0);
    for file in &files {
        let free: Calibration = serde_json::from_str(&std::fs::read_to_string(file)?)
            .map_err(|e| format!("{}: {e}", file.display()))?;
        n_cal += 1;
        let Some(truth) = free.truth.clone() else {
            return Err(
                format!("{}: no truth (not a held-out calibration)", file.display()).into(),
            );
        };
        let missed = misses(&free, &truth);
        if missed.is_empty() {
            continue;
        }
        n_miss += 1;
        let csv = out
            .join("experiments")
            .join(format!("{}.csv", free.experiment));
        let exp = Experiment::from_file(&csv, &Metadata::default())?;
        let mut options = CalibrationOptions::default();
        for name in &fix {
            let v = truth
                .get(name)
                .ok_or_else(|| format!("--fix {name}: not a parameter of {}", file.display()))?;
            options.fixed.insert(name.clone(), *v);
        }
        eprintln!(
            "known_confounders: {} ({})",
            free.experiment,
            missed.join(", ")
        );
        let known = calibrate(&exp, &model, &options)?;
        let errs = |c: &Calibration| {
            ["g_zs", "g_zd", "k_z"]
                .iter()
                .map(|n| error(c, &truth, n).map_or("-".into(), |e| format!("{:+.1}", 100.0 * e)))
                .collect::<Vec<_>>()
                .join(" / ")
        };
        let (c_free, c_known) = (chi2(&free), chi2(&known));
        let delta = c_known - c_free;
        let untold = delta.abs() < threshold;
        let worse = delta <= -threshold;
        let met = misses(&known, &truth).is_empty();
        n_untold += usize::from(untold);
        n_worse += usize::from(worse);
        n_met += usize::from(met);
        println!(
            "| {} | {} | {} | {} | {c_free:.1} | {c_known:.1} | {delta:+.1} | {} |",
            free.experiment.trim_start_matches("holdout_"),
            missed.join(", "),
            errs(&free),
            errs(&known),
            match (untold, worse) {
                (true, _) => "no",
                (false, true) => "the free fit ended at a worse optimum",
                (false, false) => "yes",
            }
        );
    }
    println!();
    println!(
        "{n_miss} of {n_cal} calibrations miss a target. For {n_untold} of them the data do not tell the truth's {} from the free fit's (|delta chi^2| below {threshold}, the 90 % point for {} degrees of freedom); for {n_worse} the free fit ended at a worse optimum than the constrained one. With them known, {n_met} meet every target.",
        fix.join(", "),
        fix.len()
    );
    Ok(())
}
