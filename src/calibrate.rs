//! `oocyte calibrate EXPERIMENT.csv|DIR --model MODEL_DIR [...] --out DIR`.
//!
//! One experiment: `DIR/calibration.json` and `DIR/fit.png`. A folder: every `*.csv` in it
//! (except curves another experiment's sidecar names as its `sharp` curve), each into
//! `DIR/<name>/`, and `DIR/summary.csv` (one row per experiment, failures included), with a
//! progress bar.

use std::path::{Path, PathBuf};

use oocyte::calib::batch::{Outcome, calibrate_all, experiments_in};
use oocyte::calib::calibrate::{
    CalibrationOptions, Model, calibrate, load_model, parse_assignments, parse_names,
};
use oocyte::calib::experiment::{Experiment, Indenter, Metadata};
use oocyte::calib::files::check_writable;
use oocyte::calib::scene::NetworkUpdateSpec;

use crate::CliError;

/// Flags of `oocyte calibrate`.
#[derive(Debug, Clone, Default, clap::Args)]
pub struct Flags {
    /// Trained model directory (e.g. models/oocyte-flat).
    #[arg(long)]
    pub model: PathBuf,
    /// Output directory.
    #[arg(long)]
    pub out: PathBuf,
    /// Bright-field image of the oocyte: radius and zona thickness measured from it.
    #[arg(long)]
    pub image: Option<PathBuf>,
    /// Pixel size of --image, um per pixel.
    #[arg(long, allow_negative_numbers = true)]
    pub pixel_size_um: Option<f64>,
    /// Skip the finite element refinement.
    #[arg(long)]
    pub surrogate_only: bool,
    /// Outer radius, um (default: the sidecar's, else the model's cell, else 75).
    #[arg(long, allow_negative_numbers = true)]
    pub radius_um: Option<f64>,
    /// Zona thickness, um (default: the sidecar's, else the model's cell, else 15).
    #[arg(long, allow_negative_numbers = true)]
    pub zona_thickness_um: Option<f64>,
    /// Indenter of the curve: flat (default) or sharp.
    #[arg(long)]
    pub indenter: Option<String>,
    /// A sharp-indenter curve of the same oocyte, fitted jointly.
    #[arg(long)]
    pub sharp: Option<PathBuf>,
    /// Folder of deformed contours of the curve, contour_<outer|interface>_t<time>.csv
    /// (r_um,z_um, the cell's centre at the origin, time since contact), as `oocyte
    /// simulate` writes them: read by a model trained with `oocyte train --contours`,
    /// and fitted with the force by the finite element refinement.
    #[arg(long)]
    pub contours: Option<PathBuf>,
    /// Pixel noise of the contours in the refinement, um (default: estimated from the
    /// contours themselves); the mesh's contour error is added to it.
    #[arg(long, allow_negative_numbers = true)]
    pub contour_noise_um: Option<f64>,
    /// Give the contours to the surrogate only: the refinement fits the force alone.
    #[arg(long)]
    pub contours_surrogate_only: bool,
    /// Mesh preset of the finite element model of flat curves: fast, balanced or reference.
    #[arg(long, default_value = "fast")]
    pub mesh: String,
    /// Mesh preset of the finite element model of sharp curves (refined under the tip,
    /// see --sharp-tip-fraction).
    #[arg(long, default_value = "fast")]
    pub sharp_mesh: String,
    /// Element size under the sharp curves' sphere indenter, as a fraction of its radius
    /// (default 0.2).
    #[arg(long, allow_negative_numbers = true)]
    pub sharp_tip_fraction: Option<f64>,
    /// Parameters to refine, comma separated, or "all" (default: every parameter not fixed).
    #[arg(long)]
    pub refine: Option<String>,
    /// Parameters known beforehand, e.g. kappa_z=50,g_c=0.1,k_c=1 (never refined).
    #[arg(long)]
    pub fix: Option<String>,
    /// Largest number of simulations of the refinement (default 92; 48 for a flat + sharp
    /// pair).
    #[arg(long)]
    pub max_simulations: Option<usize>,
    /// Time step of the finite element model, s (default 1; the ramp's step is also
    /// capped against the fastest network's rate).
    #[arg(long, allow_negative_numbers = true)]
    pub fe_dt_s: Option<f64>,
    /// How the finite element model updates its networks over a step: exponential
    /// (default, as in the scenes; exact in the viscous limit) or split (Strang
    /// splitting).
    #[arg(long)]
    pub fe_network_update: Option<NetworkUpdateSpec>,
    /// Largest k_max dt of the finite element model's ramp steps, k_max the fastest
    /// network's rate (default 4 with the exponential update, 1 with the split one;
    /// smaller is more accurate and slower).
    #[arg(long, allow_negative_numbers = true)]
    pub fe_ramp_rate_step: Option<f64>,
    /// Standard deviation of the instrument's baseline drift, as a fraction of each
    /// curve's peak force per second: the prior of the drift that the fit carries per curve
    /// (default 0.00029; a drift measured before contact narrows it; 0: no drift in the fit).
    #[arg(long, allow_negative_numbers = true)]
    pub drift_prior: Option<f64>,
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
    m.contours = flags.contours.clone();
    Ok(m)
}

/// The calibration options the flags set, checked.
pub fn options(flags: &Flags) -> Result<CalibrationOptions, CliError> {
    let defaults = CalibrationOptions::default();
    let opts = CalibrationOptions {
        fixed: match &flags.fix {
            Some(list) => parse_assignments("--fix", list).map_err(CliError::Calib)?,
            None => Default::default(),
        },
        mesh_preset: flags.mesh.clone(),
        sharp_mesh_preset: flags.sharp_mesh.clone(),
        sharp_tip_size_fraction: flags
            .sharp_tip_fraction
            .unwrap_or(defaults.sharp_tip_size_fraction),
        surrogate_only: flags.surrogate_only,
        // `all` (the default): every parameter of the model that is not fixed
        refine: flags.refine.as_deref().and_then(parse_names),
        max_simulations: flags.max_simulations,
        sample_dt_s: flags.fe_dt_s.unwrap_or(defaults.sample_dt_s),
        network_update: flags.fe_network_update.unwrap_or(defaults.network_update),
        ramp_rate_step: flags.fe_ramp_rate_step,
        fit_contours: !flags.contours_surrogate_only,
        contour_noise_um: flags.contour_noise_um,
        drift_prior_per_s: flags.drift_prior.unwrap_or(defaults.drift_prior_per_s),
        ..defaults
    };
    opts.check().map_err(CliError::Calib)?;
    Ok(opts)
}

/// Calibrates a batch into `out` with a progress bar (see [`calib::batch::calibrate_all`]).
pub fn run_batch(
    files: &[PathBuf],
    model: &Model,
    sharp_model: Option<&Model>,
    out: &Path,
    over: &Metadata,
    opts: &CalibrationOptions,
) -> Result<Vec<Outcome>, CliError> {
    let pb = indicatif::ProgressBar::new(files.len() as u64);
    if let Ok(style) = indicatif::ProgressStyle::with_template(
        "{elapsed_precise} [{bar:40}] {pos}/{len} experiments ETA {eta} {msg}",
    ) {
        pb.set_style(style.progress_chars("=> "));
    }
    let outcomes = calibrate_all(files, model, sharp_model, over, opts, out, &|o| {
        pb.set_message(o.name.clone());
        pb.inc(1);
    })
    .map_err(calib_err(out))?;
    pb.finish_and_clear();
    Ok(outcomes)
}

pub fn run(experiment: &Path, flags: &Flags) -> Result<(), CliError> {
    let over = flag_metadata(flags)?;
    let opts = options(flags)?;
    check_writable(&flags.out)?;
    if experiment.is_dir() {
        if flags.sharp.is_some() || flags.contours.is_some() {
            return Err(CliError::Usage(
                "--sharp and --contours belong to one experiment: in batch mode use the sidecar keys `sharp` and `contours`".into(),
            ));
        }
        let files = experiments_in(experiment).map_err(CliError::Calib)?;
        let model = load_model(&flags.model).map_err(CliError::Calib)?;
        let outcomes = run_batch(&files, &model, None, &flags.out, &over, &opts)?;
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
    let model = load_model(&flags.model).map_err(CliError::Calib)?;
    let cal = calibrate(&e, &model, &opts).map_err(calib_err(experiment))?;
    cal.write(&flags.out).map_err(calib_err(&flags.out))?;
    for c in &e.curves {
        for n in &c.preprocessing.notes {
            println!("{} ({}): {n}", e.name, c.indenter.name());
        }
    }
    print!("{cal}");
    println!("-> {}", flags.out.display());
    Ok(())
}
