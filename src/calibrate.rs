//! `oocyte calibrate EXPERIMENT.csv|DIR --model MODEL_DIR [...] --out DIR`.
//!
//! One experiment: `DIR/calibration.json` and `DIR/fit.png`. A folder: every `*.csv` in it
//! (except curves another experiment's sidecar names as its `sharp` curve), each into
//! `DIR/<name>/`, and `DIR/summary.csv` (one row per experiment, failures included), with a
//! progress bar.

use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::time::Instant;

use calib::surrogate::TrainedModel;
use oocyte::calib::calibrate::{Calibration, CalibrationOptions, calibrate, load_model};
use oocyte::calib::experiment::{Experiment, Indenter, Metadata};
use oocyte::calib::files::{create_dir, write_atomic};
use oocyte::calib::plot::write_plot;
use rayon::prelude::*;

use crate::CliError;

/// Flags of `oocyte calibrate`.
#[derive(Debug, Clone, Default)]
pub struct Flags {
    pub model: PathBuf,
    pub out: PathBuf,
    pub image: Option<PathBuf>,
    pub pixel_size_um: Option<f64>,
    pub surrogate_only: bool,
    pub radius_um: Option<f64>,
    pub zona_thickness_um: Option<f64>,
    pub indenter: Option<String>,
    pub sharp: Option<PathBuf>,
    pub mesh: String,
    pub sharp_mesh: String,
    pub refine: Option<String>,
    pub fix: Option<String>,
    pub max_simulations: Option<usize>,
    pub fe_dt_s: Option<f64>,
}

fn calib_err(file: &Path) -> impl Fn(oocyte::calib::Error) -> CliError + '_ {
    move |source| CliError::Scene {
        file: file.to_path_buf(),
        source,
    }
}

/// The metadata the flags set.
pub fn flag_metadata(flags: &Flags) -> Result<Metadata, CliError> {
    let mut m = Metadata::default();
    if let Some(img) = &flags.image {
        let p = flags.pixel_size_um.ok_or_else(|| {
            CliError::Usage("--image needs --pixel-size-um (um per pixel)".into())
        })?;
        m = Metadata::from_image(img, p).map_err(|e| CliError::Usage(e.to_string()))?;
    } else if flags.pixel_size_um.is_some() {
        return Err(CliError::Usage(
            "--pixel-size-um is only used with --image".into(),
        ));
    }
    m.radius_um = flags.radius_um.or(m.radius_um);
    m.zona_thickness_um = flags.zona_thickness_um.or(m.zona_thickness_um);
    if let Some(i) = &flags.indenter {
        m.indenter = Some(
            i.parse::<Indenter>()
                .map_err(|e| CliError::Usage(format!("--indenter {e}")))?,
        );
    }
    m.sharp = flags.sharp.clone();
    Ok(m)
}

pub fn options(flags: &Flags) -> Result<CalibrationOptions, CliError> {
    for (flag, value) in [("--mesh", &flags.mesh), ("--sharp-mesh", &flags.sharp_mesh)] {
        if !["fast", "balanced", "reference"].contains(&value.as_str()) {
            return Err(CliError::Usage(format!(
                "{flag} {value}: use \"fast\", \"balanced\" or \"reference\""
            )));
        }
    }
    let mut fixed = std::collections::BTreeMap::new();
    if let Some(list) = &flags.fix {
        for item in list.split(',').map(str::trim).filter(|s| !s.is_empty()) {
            let parsed = item
                .split_once('=')
                .and_then(|(n, v)| v.trim().parse::<f64>().ok().map(|v| (n.trim(), v)));
            let Some((n, v)) = parsed else {
                return Err(CliError::Usage(format!(
                    "--fix {item}: use name=value, e.g. --fix kappa_z=50,g_c=0.1"
                )));
            };
            fixed.insert(n.to_string(), v);
        }
    }
    Ok(CalibrationOptions {
        fixed,
        mesh_preset: flags.mesh.clone(),
        sharp_mesh_preset: flags.sharp_mesh.clone(),
        surrogate_only: flags.surrogate_only,
        // `all` (the default): every parameter of the model that is not fixed
        refine: flags
            .refine
            .as_ref()
            .filter(|s| s.as_str() != "all")
            .map(|s| {
                s.split(',')
                    .map(|p| p.trim().to_string())
                    .filter(|p| !p.is_empty())
                    .collect()
            }),
        max_simulations: match flags.max_simulations {
            Some(0) => {
                return Err(CliError::Usage(
                    "--max-simulations 0: use at least 1".into(),
                ));
            }
            Some(n) => n,
            None => CalibrationOptions::default().max_simulations,
        },
        sample_dt_s: match flags.fe_dt_s {
            Some(dt) if !(dt.is_finite() && dt > 0.0 && dt <= 10.0) => {
                return Err(CliError::Usage(format!(
                    "--fe-dt-s {dt}: use a time step in (0, 10] s"
                )));
            }
            Some(dt) => dt,
            None => CalibrationOptions::default().sample_dt_s,
        },
        ..CalibrationOptions::default()
    })
}

/// Writes `fit.png` then `calibration.json` into `dir`.
pub fn write_outputs(cal: &Calibration, dir: &Path) -> Result<(), CliError> {
    create_dir(dir)?;
    let err = calib_err(dir);
    write_plot(cal, &dir.join("fit.png")).map_err(&err)?;
    let json = cal.to_json().map_err(&err)?;
    write_atomic(&dir.join("calibration.json"), json.as_bytes())?;
    Ok(())
}

/// One line per parameter: the estimate, the final 90 % interval, the posterior contraction,
/// the surrogate's 90 % interval, and how the value was obtained.
pub fn table(cal: &Calibration) -> String {
    let mut s = format!(
        "{:<8} {:>10} {:>23} {:>7} {:>23}  {}\n",
        "param", "estimate", "90% interval", "contr.", "surrogate 90%", "status"
    );
    for (n, v) in &cal.parameters {
        let u = &cal.uncertainty[n];
        let (iv, contraction) = cal.posterior.get(n).map_or(("-".into(), "-".into()), |p| {
            (
                format!("[{:.4}, {:.4}]", p.q05, p.q95),
                format!("{:.2}", p.contraction),
            )
        });
        let status = if cal.refined.contains(n) {
            "refined"
        } else if cal.fixed.contains_key(n) {
            "fixed (given)"
        } else {
            "surrogate"
        };
        let verdict = if cal.identifiable.get(n).copied().unwrap_or(false) {
            "pinned"
        } else {
            "prior-dominated"
        };
        s += &format!(
            "{:<8} {:>10.4} {:>23} {:>7} {:>23}  {status}, {verdict} ({})\n",
            n,
            v,
            iv,
            contraction,
            format!("[{:.4}, {:.4}]", u.surrogate_lower90, u.surrogate_upper90),
            cal.units.get(n).map(String::as_str).unwrap_or("")
        );
    }
    let d = &cal.diagnostics;
    s += &format!(
        "relative RMS error {:.3} % (surrogate estimate: {}), chi^2/n {:.2} at noise {:.3} nN; {} iterations, {} simulations, surrogate {:.3} s + refinement {:.1} s; {}\n",
        100.0 * cal.relative_error,
        d.surrogate_relative_error
            .map_or("-".into(), |e| format!("{:.3} %", 100.0 * e)),
        d.chi2_per_sample,
        cal.noise_nn,
        d.iterations,
        d.simulations,
        d.surrogate_seconds,
        d.refinement_seconds,
        d.stop_reason
    );
    for n in &cal.notes {
        s += &format!("note: {n}\n");
    }
    s
}

/// The experiments of a folder: `*.csv`, sorted, minus the sharp curves named by sidecars.
pub fn experiments_in(dir: &Path) -> Result<Vec<PathBuf>, CliError> {
    let rd = std::fs::read_dir(dir).map_err(|source| {
        CliError::File(oocyte::files::FileError::Read {
            path: dir.to_path_buf(),
            source,
        })
    })?;
    let mut csvs: Vec<PathBuf> = rd
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "csv"))
        .collect();
    csvs.sort();
    let mut sharp = Vec::new();
    for c in &csvs {
        if let Ok(m) = Metadata::sidecar(c)
            && let Some(s) = m.sharp
        {
            sharp.push(std::fs::canonicalize(&s).unwrap_or(s));
        }
    }
    csvs.retain(|c| {
        let canon = std::fs::canonicalize(c).unwrap_or(c.clone());
        !sharp.contains(&canon)
    });
    if csvs.is_empty() {
        return Err(CliError::Usage(format!(
            "{}: no *.csv experiments in this folder",
            dir.display()
        )));
    }
    Ok(csvs)
}

/// Outcome of one experiment in a batch.
pub struct Outcome {
    pub name: String,
    pub result: Result<(Calibration, f64), String>,
}

/// Calibrates every experiment of `files` into `out/<name>/` (in parallel), with a
/// progress bar; writes `out/summary.csv`. Experiments with a sharp curve use `sharp_model`
/// when it is given.
pub fn run_batch(
    files: &[PathBuf],
    model: &TrainedModel,
    sharp_model: Option<&TrainedModel>,
    flags: &Flags,
    over: &Metadata,
    opts: &CalibrationOptions,
) -> Result<Vec<Outcome>, CliError> {
    create_dir(&flags.out)?;
    let pb = indicatif::ProgressBar::new(files.len() as u64);
    if let Ok(style) = indicatif::ProgressStyle::with_template(
        "{elapsed_precise} [{bar:40}] {pos}/{len} experiments ETA {eta} {msg}",
    ) {
        pb.set_style(style.progress_chars("=> "));
    }
    let done = Mutex::new(Vec::new());
    files.par_iter().for_each(|f| {
        let name = f
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default();
        let t = Instant::now();
        let result = (|| -> Result<(Calibration, f64), String> {
            let e = Experiment::from_file(f, over).map_err(|e| e.to_string())?;
            let m = match sharp_model {
                Some(m) if e.curve(Indenter::Sharp).is_some() => m,
                _ => model,
            };
            let cal = calibrate(&e, m, opts).map_err(|e| format!("{}: {e}", f.display()))?;
            write_outputs(&cal, &flags.out.join(&name)).map_err(|e| e.to_string())?;
            Ok((cal, t.elapsed().as_secs_f64()))
        })();
        pb.set_message(name.clone());
        pb.inc(1);
        if let Ok(mut d) = done.lock() {
            d.push(Outcome { name, result });
        }
    });
    pb.finish_and_clear();
    let mut outcomes = done.into_inner().unwrap_or_default();
    outcomes.sort_by(|a, b| a.name.cmp(&b.name));
    let params: Vec<String> = model.card().space.names();
    let mut csv = format!(
        "experiment,status,relative_error,{},iterations,simulations,seconds,message\n",
        params.join(",")
    );
    for o in &outcomes {
        match &o.result {
            Ok((c, secs)) => {
                let vals: Vec<String> = params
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
                    vec![""; params.len()].join(","),
                    m.replace('"', "'")
                );
            }
        }
    }
    write_atomic(&flags.out.join("summary.csv"), csv.as_bytes())?;
    Ok(outcomes)
}

pub fn run(experiment: &Path, flags: &Flags) -> Result<(), CliError> {
    let over = flag_metadata(flags)?;
    let opts = options(flags)?;
    if experiment.is_dir() {
        if flags.sharp.is_some() {
            return Err(CliError::Usage(
                "--sharp names the sharp curve of one experiment: in batch mode use the sidecar key `sharp`".into(),
            ));
        }
        let files = experiments_in(experiment)?;
        let model = load_model(&flags.model).map_err(calib_err(&flags.model))?;
        let outcomes = run_batch(&files, &model, None, flags, &over, &opts)?;
        let failed: Vec<&Outcome> = outcomes.iter().filter(|o| o.result.is_err()).collect();
        for o in &outcomes {
            match &o.result {
                Ok((c, s)) => println!(
                    "{}: relative error {:.3} %, {} simulations, {:.1} s",
                    o.name,
                    100.0 * c.relative_error,
                    c.diagnostics.simulations,
                    s
                ),
                Err(m) => println!("{}: failed: {m}", o.name),
            }
        }
        println!("-> {}", flags.out.join("summary.csv").display());
        if !failed.is_empty() {
            return Err(CliError::Usage(format!(
                "{} of {} experiments failed (see {})",
                failed.len(),
                outcomes.len(),
                flags.out.join("summary.csv").display()
            )));
        }
        return Ok(());
    }
    // read and check everything before writing anything
    let e = Experiment::from_file(experiment, &over).map_err(calib_err(experiment))?;
    let model = load_model(&flags.model).map_err(calib_err(&flags.model))?;
    let cal = calibrate(&e, &model, &opts).map_err(calib_err(experiment))?;
    write_outputs(&cal, &flags.out)?;
    for c in &e.curves {
        for n in &c.preprocessing.notes {
            println!("{} ({}): {n}", e.name, c.indenter.name());
        }
    }
    print!("{}", table(&cal));
    println!("-> {}", flags.out.display());
    Ok(())
}
