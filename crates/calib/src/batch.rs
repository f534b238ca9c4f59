//! Many experiments at once: the experiments of a folder, their calibrations in parallel
//! (each into its own folder), `summary.csv`, and, for synthetic experiments, the table of
//! truth, estimate and 90 % interval.
//!
//! ```no_run
//! use std::path::Path;
//! use calib::batch::{calibrate_all, experiments_in};
//! use calib::calibrate::{CalibrationOptions, load_model};
//! use calib::experiment::Metadata;
//!
//! let files = experiments_in(Path::new("examples/experiments"))?;
//! let flat = load_model(Path::new("models/oocyte-flat"))?;
//! let sharp = load_model(Path::new("models/oocyte-flat-sharp"))?;
//! let outcomes = calibrate_all(
//!     &files,
//!     &flat,
//!     Some(&sharp),
//!     &Metadata::default(),
//!     &CalibrationOptions::default(),
//!     Path::new("out/batch"),
//!     &|o| println!("{} done", o.name),
//! )?;
//! println!("{}", calib::batch::truth_table(&outcomes).text);
//! # Ok::<(), calib::Error>(())
//! ```

use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::time::Instant;

use rayon::prelude::*;

use crate::calibrate::{Calibration, CalibrationModel, CalibrationOptions, calibrate};
use crate::error::{Error, Result};
use crate::experiment::{Experiment, Indenter, Metadata};
use crate::files::{FileError, create_dir, write_atomic};

/// The experiments of a folder: its `*.csv` files, sorted, without the sharp curves that
/// another experiment's sidecar names as its `sharp` curve.
pub fn experiments_in(dir: &Path) -> Result<Vec<PathBuf>> {
    let rd = std::fs::read_dir(dir).map_err(|source| FileError::Read {
        path: dir.to_path_buf(),
        source,
    })?;
    let mut csvs: Vec<PathBuf> = rd
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.is_file() && p.extension().is_some_and(|x| x == "csv"))
        .collect();
    csvs.sort();
    let canonical = |p: &Path| std::fs::canonicalize(p).unwrap_or_else(|_| p.to_path_buf());
    let sharp: Vec<PathBuf> = csvs
        .iter()
        .filter_map(|c| Metadata::sidecar(c).ok().and_then(|m| m.sharp))
        .map(|s| canonical(&s))
        .collect();
    csvs.retain(|c| !sharp.contains(&canonical(c)));
    if csvs.is_empty() {
        return Err(Error::NoExperiments(dir.to_path_buf()));
    }
    Ok(csvs)
}

/// What became of one experiment of a batch.
#[derive(Debug)]
pub struct Outcome {
    /// The experiment's name (its file stem; also its output folder's name).
    pub name: String,
    /// The calibration and its wall time (s), or the one-line error.
    pub result: std::result::Result<(Calibration, f64), String>,
}

/// Calibrates every experiment of `files` (in parallel, one per core) into `out/<name>/`
/// (`calibration.json`, `fit.png`) and writes `out/summary.csv`, one row per experiment,
/// failures included. Experiments with a sharp curve use `sharp_model` when it is given.
/// The models are [`Model`](crate::calibrate::Model)s ([`load_model`](crate::calibrate::load_model):
/// each curve modelled on its history's scene file) or bare networks (the default oocyte).
/// `on_done` is called as each experiment finishes (a progress bar). The outcomes are
/// sorted by name; a failed experiment does not stop the others.
pub fn calibrate_all<M: CalibrationModel + ?Sized>(
    files: &[PathBuf],
    model: &M,
    sharp_model: Option<&M>,
    over: &Metadata,
    options: &CalibrationOptions,
    out: &Path,
    on_done: &(dyn Fn(&Outcome) + Sync),
) -> Result<Vec<Outcome>> {
    options.check()?;
    create_dir(out)?;
    let done = Mutex::new(Vec::with_capacity(files.len()));
    files.par_iter().for_each(|f| {
        let name = f
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default();
        let t = Instant::now();
        let result = (|| -> Result<(Calibration, f64)> {
            let e = Experiment::from_file(f, over)?;
            let m = match sharp_model {
                Some(m) if e.curve(Indenter::Sharp).is_some() => m,
                _ => model,
            };
            let cal = calibrate(&e, m, options)?;
            cal.write(&out.join(&name))?;
            Ok((cal, t.elapsed().as_secs_f64()))
        })()
        .map_err(|e| format!("{}: {e}", f.display()));
        let outcome = Outcome { name, result };
        on_done(&outcome);
        if let Ok(mut d) = done.lock() {
            d.push(outcome);
        }
    });
    let mut outcomes = done.into_inner().unwrap_or_default();
    outcomes.sort_by(|a, b| a.name.cmp(&b.name));
    let names = model.network().card().space.names();
    write_atomic(
        &out.join("summary.csv"),
        summary_csv(&outcomes, &names).as_bytes(),
    )?;
    Ok(outcomes)
}

/// `summary.csv`: `experiment,status,relative_error,<parameters>,iterations,simulations,
/// seconds,message`, one row per outcome.
pub fn summary_csv(outcomes: &[Outcome], parameters: &[String]) -> String {
    let mut csv = format!(
        "experiment,status,relative_error,{},iterations,simulations,seconds,message\n",
        parameters.join(",")
    );
    for o in outcomes {
        match &o.result {
            Ok((c, secs)) => {
                let vals: Vec<String> = parameters
                    .iter()
                    .map(|p| c.parameters.get(p).map_or(String::new(), |v| v.to_string()))
                    .collect();
                csv += &format!(
                    "{},ok,{},{},{},{},{:.2},\n",
                    o.name,
                    c.relative_error,
                    vals.join(","),
                    c.diagnostics.iterations,
                    c.diagnostics.simulations,
                    secs
                );
            }
            Err(m) => {
                csv += &format!(
                    "{},failed,,{},,,,\"{}\"\n",
                    o.name,
                    vec![""; parameters.len()].join(","),
                    m.replace('"', "'")
                );
            }
        }
    }
    csv
}

/// The table of a batch of synthetic experiments (truth in their sidecars).
#[derive(Debug, Clone, PartialEq)]
pub struct TruthTable {
    /// One row per (experiment, parameter): truth, estimate, 90 % interval, whether it
    /// covers the truth, contraction; failed experiments as one line each.
    pub text: String,
    /// One line per experiment: fit RMS over the noise per curve, simulations, wall time.
    pub fits: Vec<String>,
    /// (experiment, parameter) pairs with a known truth.
    pub pairs: usize,
    /// Of those, the pairs whose 90 % interval contains the truth.
    pub covered: usize,
    /// Names of the experiments that failed.
    pub failed: Vec<String>,
}

/// Truth beside estimate and interval for every outcome (see [`TruthTable`]).
pub fn truth_table(outcomes: &[Outcome]) -> TruthTable {
    let mut t = TruthTable {
        text: format!(
            "{:<9} {:<6} {:<8} {:>9} {:>9} {:>21} {:>6} {:>7}\n",
            "oocyte", "curves", "param", "true", "estimate", "90 % interval", "covers", "contr."
        ),
        fits: Vec::new(),
        pairs: 0,
        covered: 0,
        failed: Vec::new(),
    };
    for o in outcomes {
        let (c, secs) = match &o.result {
            Ok(r) => r,
            Err(m) => {
                t.text += &format!("{:<9} failed: {m}\n", o.name);
                t.failed.push(o.name.clone());
                continue;
            }
        };
        let truth = c.truth.clone().unwrap_or_default();
        let curves = if c.curves.len() > 1 {
            "flat+sh"
        } else {
            "flat"
        };
        for (p, post) in &c.posterior {
            let v = c.parameters.get(p).copied().unwrap_or(f64::NAN);
            let (tv, cov) = match truth.get(p) {
                Some(&tv) => {
                    let inside = post.q05 <= tv && tv <= post.q95;
                    t.pairs += 1;
                    t.covered += usize::from(inside);
                    (format!("{tv:.4}"), if inside { "yes" } else { "NO" })
                }
                None => ("-".into(), "-"),
            };
            t.text += &format!(
                "{:<9} {:<6} {:<8} {:>9} {:>9.4} {:>21} {:>6} {:>7.2}\n",
                o.name,
                curves,
                p,
                tv,
                v,
                format!("[{:.4}, {:.4}]", post.q05, post.q95),
                cov,
                post.contraction
            );
        }
        t.fits.push(format!(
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
    t
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_folder_without_experiments_is_an_error_that_names_it() {
        let dir = std::env::temp_dir().join(format!("calib-batch-empty-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(dir.join("notes.txt"), "not an experiment").unwrap();
        let e = experiments_in(&dir).unwrap_err().to_string();
        assert!(e.contains("no *.csv experiments"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn sharp_curves_named_by_a_sidecar_are_not_experiments_of_their_own() {
        let dir = std::env::temp_dir().join(format!("calib-batch-sharp-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        for f in ["a.csv", "a_sharp.csv", "b.csv"] {
            std::fs::write(dir.join(f), "time_s,depth_um,force_nN\n").unwrap();
        }
        std::fs::write(dir.join("a.toml"), "sharp = \"a_sharp.csv\"\n").unwrap();
        let files = experiments_in(&dir).unwrap();
        let names: Vec<_> = files
            .iter()
            .map(|p| p.file_name().unwrap().to_string_lossy().into_owned())
            .collect();
        assert_eq!(names, ["a.csv", "b.csv"]);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn the_summary_has_one_row_per_outcome_with_failures_quoted() {
        let outcomes = vec![Outcome {
            name: "x".into(),
            result: Err("x.csv: bad \"unit\"".into()),
        }];
        let csv = summary_csv(&outcomes, &["g_zs".into(), "k_z".into()]);
        let lines: Vec<&str> = csv.lines().collect();
        assert_eq!(lines.len(), 2);
        assert_eq!(
            lines[0],
            "experiment,status,relative_error,g_zs,k_z,iterations,simulations,seconds,message"
        );
        assert_eq!(lines[1], "x,failed,,,,,,,\"x.csv: bad 'unit'\"");
        assert_eq!(lines[1].split(',').count(), lines[0].split(',').count());
    }
}
