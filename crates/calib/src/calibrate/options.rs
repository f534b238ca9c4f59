//! What a calibration may do: [`CalibrationOptions`], their check, the parsing of the
//! `name=value` and name lists the command line and the Python package pass, and the mesh
//! presets' force errors.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::experiment::Indenter;
use crate::scene::NetworkUpdateSpec;

/// Largest contact-time correction of [`CalibrationOptions::fit_contact`], s.
pub const MAX_CONTACT_SHIFT_S: f64 = 0.5;

/// Prior standard deviation of a contact-time correction, s.
pub const CONTACT_SHIFT_PRIOR_S: f64 = 0.3;

/// Default [`CalibrationOptions::sharp_tip_size_fraction`]: the `fast` preset with 1 um
/// elements under the paper's 5 um tip is 0.38 % from the reference preset on the default
/// sharp scene at 4218 dofs, against 0.37 % for `balanced` (5906 dofs) and 5.35 % unrefined.
pub const SHARP_TIP_SIZE_FRACTION: f64 = 0.2;

/// Residual baseline offset prior of a curve recorded without an approach, fraction of its
/// peak force (the instrument's baseline is unknown there).
pub const OFFSET_PRIOR_NO_APPROACH: f64 = 0.05;

/// Default [`CalibrationOptions::drift_prior_per_s`]: the sd of a baseline drift uniform
/// within +-0.05 % of the peak per second (`0.0005 / sqrt(3)`), the range the shipped
/// networks are trained with (`surrogate::MeasurementModel::default`).
pub const DRIFT_PRIOR_PER_S: f64 = 2.9e-4;

/// Default simulation budget of the refinement of one curve (every simulation counted): on
/// 48 held-out flat curves (balanced mesh, 1 % noise, all six unknown), with 60 the chosen
/// fit of 31 stopped at its optimum's share of it and 80.9 % of the 90 % intervals covered
/// the truth; with 76, 16 and 84.7 %; with 92, 9 and 86.1 %, at a median of 8.0, 10.2 and
/// 11.6 s (`docs/calibration.md`, section 2).
pub const MAX_SIMULATIONS_ONE_CURVE: usize = 92;

/// Default simulation budget of the refinement of a flat + sharp pair (whose simulations
/// cost about three and a half times as much as a flat curve's on the fits' meshes).
pub const MAX_SIMULATIONS_PAIR: usize = 48;

/// Default [`CalibrationOptions::network_update`]: the exponential update, exact in the
/// viscous limit, so the fits' ramp can take the samples' own steps over the whole space.
/// On the `fit_ramp_step` example's scenes (the centre of the space's fastest cytoplasm,
/// `k_c` 3 1/s) it moves the force by at most 0.088 % of the peak flat and 0.053 % sharp
/// against a split run with a 0.125 cap, in 32-36 steps, where the split update with its
/// cap of [`FIT_RAMP_RATE_STEP_SPLIT`] takes 49-53 steps for 0.023-0.19 %.
pub const FIT_NETWORK_UPDATE: NetworkUpdateSpec = NetworkUpdateSpec::Exponential;

/// Default [`CalibrationOptions::ramp_rate_step`] with the exponential update: 4, so that
/// in the default space (`k_c` at most 3 1/s) the ramp steps onto its 1 s samples
/// uncapped, and a faster network than the space holds still gets a few steps per
/// relaxation time.
pub const FIT_RAMP_RATE_STEP: f64 = 4.0;

/// Default [`CalibrationOptions::ramp_rate_step`] with the split update: its steps keep
/// `k_max dt <= 1` (and at most the 1 s sample interval). The split update errs by about
/// `k dt^2` along the ramp, so the worst case is where the cap meets the samples: on the
/// centre of the space's stiffest cytoplasm (`g_c` 0.3 kPa) at `k_c` 1 1/s, the default
/// zona, the fits' meshes, the force moves by at most 0.53 % of the peak flat and 0.37 %
/// sharp (0.16 and 0.11 % RMS) against a 0.125 cap; at `k_c` 3 1/s by 0.19 and 0.13 %,
/// with two thirds of the steps of the scenes' default cap (0.5). The `fit_ramp_step`
/// example measures it; the noise is 1 % of the peak, the fast mesh's own error larger
/// ([`mesh_force_error`]).
pub const FIT_RAMP_RATE_STEP_SPLIT: f64 = 1.0;

/// Default [`CalibrationOptions::newton_tolerance`]: the scenes' own (`axifem::NewtonOptions`).
/// 1e-6 saves 8-22 % of the Newton iterations in the fits' scenes with forces within 5e-7
/// of the peak (the `fit_ramp_step` example), but on 12 held-out flat + sharp calibrations
/// it did not shorten the time per simulation measurably, and a looser Newton can cost steps
/// in the hold's error-controlled stepping.
pub const FIT_NEWTON_TOLERANCE: f64 = 1e-8;

/// Options of [`calibrate`](fn@super::calibrate).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CalibrationOptions {
    /// Mesh preset of the finite element model of flat curves: `"fast"` (default),
    /// `"balanced"`, `"reference"`.
    pub mesh_preset: String,
    /// Mesh preset of sharp (sphere) curves (default `"fast"`, refined under the tip by
    /// [`CalibrationOptions::sharp_tip_size_fraction`]).
    pub sharp_mesh_preset: String,
    /// Element size under the sphere indenter of sharp curves, as a fraction of its radius
    /// (the scene key `[mesh] tip_size_fraction`, `calib::Scene::mesh_options`), in (0, 1];
    /// default [`SHARP_TIP_SIZE_FRACTION`]. Applied whatever the preset.
    pub sharp_tip_size_fraction: f64,
    /// Skip the finite element refinement (the surrogate's curve is still simulated once
    /// unless `simulate_surrogate_only` is false).
    pub surrogate_only: bool,
    /// With `surrogate_only`, simulate the surrogate estimate to report its curve and error.
    pub simulate_surrogate_only: bool,
    /// Parameters to refine (None: every parameter of the model not in `fixed`). The others
    /// stay at the surrogate's posterior median.
    pub refine: Option<Vec<String>>,
    /// Parameters known beforehand, name -> value (the model's units: kPa, 1/s): they condition the
    /// surrogate's posterior and are never refined.
    pub fixed: BTreeMap<String, f64>,
    /// Stop when an accepted step lowers the objective by less than this fraction.
    pub tolerance: f64,
    /// Largest number of simulations of the refinement, all of them counted: the starts,
    /// the local fits and the Jacobians of their Laplace approximations (all curves of one
    /// parameter point count as one). Each optimum needs two Jacobians and a step: a
    /// smaller budget searches fewer optima, and one too small for a single optimum after
    /// the starts is raised to that. None: [`MAX_SIMULATIONS_ONE_CURVE`] for one curve,
    /// [`MAX_SIMULATIONS_PAIR`] for a flat + sharp pair (see
    /// [`CalibrationOptions::simulation_budget`]).
    pub max_simulations: Option<usize>,
    /// Refine the contact time of curves whose contact was found from the force signal
    /// (within +-[`MAX_CONTACT_SHIFT_S`]; default true).
    pub fit_contact: bool,
    /// Forward-difference step in the normalised coordinates.
    pub fd_step: f64,
    /// Simulation time step / sample interval of the finite element model, s (rounded so
    /// that the end of the ramp is a sample). Default 1 s: on the default flat oocyte (fast
    /// mesh) its force differs from a 0.25 s run by 0.1 % RMS (interpolated; max 1.1 nN of
    /// 223 nN), at about half the cost of 0.5 s (0.03 % RMS).
    pub sample_dt_s: f64,
    /// Largest `k_max dt` of the ramp's steps in the fits' scenes (the scene key `[solver]
    /// ramp_rate_step`, set in every curve's scene, a model's template's too), in
    /// (0, 100]. None: the default of the update in use, [`FIT_RAMP_RATE_STEP`] for the
    /// exponential one, [`FIT_RAMP_RATE_STEP_SPLIT`] for the split one
    /// ([`CalibrationOptions::ramp_rate_step_in_use`]).
    #[serde(default)]
    pub ramp_rate_step: Option<f64>,
    /// How the fits' scenes update their constant-rate networks (the scene key `[solver]
    /// network_update`, set in every curve's scene; default [`FIT_NETWORK_UPDATE`]).
    #[serde(default = "default_network_update")]
    pub network_update: NetworkUpdateSpec,
    /// Newton's relative tolerance in the fits' scenes (the scene key `[solver]
    /// newton_tolerance`, set in every curve's scene), in (0, 1e-3]; default
    /// [`FIT_NEWTON_TOLERANCE`].
    #[serde(default = "default_newton_tolerance")]
    pub newton_tolerance: f64,
    /// Posterior samples the fit may start from, besides the posterior median.
    pub starts: usize,
    /// Local optima searched, each from one of the best starts (the simulation budget is
    /// shared), the second from the first with the cytoplasm's rate in its other regime
    /// (when `k_c` is free); the final posterior is the mixture of their Laplace
    /// approximations. None:
    /// 2 for one curve, 1 for a flat + sharp pair (whose simulations cost about 3.5 times
    /// as much).
    pub optima: Option<usize>,
    /// Relative standard deviation of the force sensor's calibration (a force-scale error
    /// shared by nothing else; added in quadrature to the mesh's force error). Default 0.
    pub force_scale_error: f64,
    /// Standard deviation of an instrument's baseline drift, as a fraction of each curve's
    /// peak force per second: the prior of the drift nuisance that the fit carries per curve
    /// (`calibrate::drift_prior_sd`, which also weighs a drift measured before contact). 0
    /// removes the nuisance. Default [`DRIFT_PRIOR_PER_S`].
    #[serde(default = "default_drift_prior_per_s")]
    pub drift_prior_per_s: f64,
    /// Seed of the posterior samples.
    pub seed: u64,
    /// Fit the experiment's contours ([`Experiment::contours`](crate::Experiment::contours))
    /// with the force in the finite element refinement (default true; without contours,
    /// nothing to fit). False: they inform the surrogate's posterior only.
    #[serde(default = "default_fit_contours")]
    pub fit_contours: bool,
    /// Pixel noise of the contours' profiles in the refinement, um (None: estimated from
    /// the contours themselves, [`contour_noise_estimate`](super::contour_noise_estimate));
    /// the mesh's contour error ([`mesh_contour_error`]) is added in quadrature.
    #[serde(default)]
    pub contour_noise_um: Option<f64>,
}

fn default_fit_contours() -> bool {
    true
}

impl Default for CalibrationOptions {
    fn default() -> Self {
        CalibrationOptions {
            mesh_preset: "fast".into(),
            sharp_mesh_preset: "fast".into(),
            sharp_tip_size_fraction: SHARP_TIP_SIZE_FRACTION,
            surrogate_only: false,
            simulate_surrogate_only: true,
            refine: None,
            fixed: BTreeMap::new(),
            tolerance: 1e-3,
            max_simulations: None,
            optima: None,
            fit_contact: true,
            fd_step: 0.01,
            sample_dt_s: 1.0,
            ramp_rate_step: None,
            network_update: FIT_NETWORK_UPDATE,
            newton_tolerance: FIT_NEWTON_TOLERANCE,
            starts: 3,
            force_scale_error: 0.0,
            drift_prior_per_s: DRIFT_PRIOR_PER_S,
            seed: 0,
            fit_contours: true,
            contour_noise_um: None,
        }
    }
}

fn default_drift_prior_per_s() -> f64 {
    DRIFT_PRIOR_PER_S
}

fn default_network_update() -> NetworkUpdateSpec {
    FIT_NETWORK_UPDATE
}

fn default_newton_tolerance() -> f64 {
    FIT_NEWTON_TOLERANCE
}

impl CalibrationOptions {
    /// Checks the options a user sets: mesh preset names, a tip fraction in (0, 1],
    /// `max_simulations >= 1`, a time
    /// step in (0, 10] s, finite fixed values. Each error names the command-line flag.
    pub fn check(&self) -> Result<()> {
        for (flag, value) in [
            ("--mesh", &self.mesh_preset),
            ("--sharp-mesh", &self.sharp_mesh_preset),
        ] {
            if !MESH_PRESETS.contains(&value.as_str()) {
                return Err(option(
                    flag,
                    value,
                    "use \"fast\", \"balanced\" or \"reference\"",
                ));
            }
        }
        let f = self.sharp_tip_size_fraction;
        if !(f.is_finite() && f > 0.0 && f <= 1.0) {
            return Err(option(
                "--sharp-tip-fraction",
                f,
                "use a fraction of the tip radius in (0, 1]",
            ));
        }
        if self.max_simulations == Some(0) {
            return Err(option("--max-simulations", 0, "use at least 1"));
        }
        let dt = self.sample_dt_s;
        if !(dt.is_finite() && dt > 0.0 && dt <= 10.0) {
            return Err(option("--fe-dt-s", dt, "use a time step in (0, 10] s"));
        }
        let r = self.ramp_rate_step_in_use();
        if !(r.is_finite() && r > 0.0 && r <= 100.0) {
            return Err(option(
                "--fe-ramp-rate-step",
                r,
                "use a largest k_max dt in (0, 100]",
            ));
        }
        let t = self.newton_tolerance;
        if !(t.is_finite() && t > 0.0 && t <= 1e-3) {
            return Err(option(
                "newton_tolerance",
                t,
                "use a relative tolerance in (0, 1e-3]",
            ));
        }
        let d = self.drift_prior_per_s;
        if !(d.is_finite() && (0.0..=0.1).contains(&d)) {
            return Err(option(
                "--drift-prior",
                d,
                "use a drift's sd in [0, 0.1] of the peak per second (0: no drift nuisance)",
            ));
        }
        if let Some(s) = self.contour_noise_um
            && !(s.is_finite() && (0.0..=10.0).contains(&s))
        {
            return Err(option(
                "--contour-noise-um",
                s,
                "use a pixel noise in [0, 10] um",
            ));
        }
        for (n, v) in &self.fixed {
            if !v.is_finite() {
                return Err(option("--fix", format!("{n}={v}"), "use a finite value"));
            }
        }
        Ok(())
    }

    /// The ramp's step cap in use: [`CalibrationOptions::ramp_rate_step`], or the default
    /// of [`CalibrationOptions::network_update`].
    ///
    /// ```
    /// use calib::CalibrationOptions;
    /// use calib::scene::NetworkUpdateSpec;
    /// let mut o = CalibrationOptions::default();
    /// assert_eq!(o.ramp_rate_step_in_use(), 4.0);
    /// o.network_update = NetworkUpdateSpec::Split;
    /// assert_eq!(o.ramp_rate_step_in_use(), 1.0);
    /// o.ramp_rate_step = Some(0.5);
    /// assert_eq!(o.ramp_rate_step_in_use(), 0.5);
    /// ```
    pub fn ramp_rate_step_in_use(&self) -> f64 {
        self.ramp_rate_step.unwrap_or(match self.network_update {
            NetworkUpdateSpec::Exponential => FIT_RAMP_RATE_STEP,
            NetworkUpdateSpec::Split => FIT_RAMP_RATE_STEP_SPLIT,
        })
    }

    /// The refinement's simulation budget for an experiment of `curves` curves: the one set
    /// in [`CalibrationOptions::max_simulations`], else the default for that many curves.
    ///
    /// ```
    /// use calib::CalibrationOptions;
    /// let mut o = CalibrationOptions::default();
    /// assert_eq!((o.simulation_budget(1), o.simulation_budget(2)), (92, 48));
    /// o.max_simulations = Some(100);
    /// assert_eq!(o.simulation_budget(2), 100);
    /// ```
    pub fn simulation_budget(&self, curves: usize) -> usize {
        self.max_simulations.unwrap_or(if curves > 1 {
            MAX_SIMULATIONS_PAIR
        } else {
            MAX_SIMULATIONS_ONE_CURVE
        })
    }

    /// The mesh preset for curves of `indenter`.
    pub fn preset_for(&self, indenter: Indenter) -> &str {
        match indenter {
            Indenter::Flat => &self.mesh_preset,
            Indenter::Sharp => &self.sharp_mesh_preset,
        }
    }

    /// The contact-zone element size (fraction of the tip radius) for curves of `indenter`:
    /// [`CalibrationOptions::sharp_tip_size_fraction`] for sharp curves, none for flat ones.
    pub fn tip_fraction_for(&self, indenter: Indenter) -> Option<f64> {
        match indenter {
            Indenter::Flat => None,
            Indenter::Sharp => Some(self.sharp_tip_size_fraction),
        }
    }
}

/// Relative force error of the finite element model on a mesh preset, against a converged
/// reference: the largest error over the default scenes' samples above 1 % of the peak, as
/// a calibration samples them (every 1 s; docs/verification.md, "Element order", and
/// docs/calibration.md, "The sharp curves' mesh"). Flat: fast 1.13 %, balanced 0.57 %.
/// Sharp, by the contact-zone element size `tip_size_fraction` (None: the preset's own):
/// 0.15 0.37 %, 0.2 0.38 %, 0.25 0.69 %, 0.3 1.46 %, the unrefined fast mesh 5.35 %. The
/// reference preset is the reference, taken as 0.1 %. Those are at the default scenes'
/// depth; a flat curve pressed `depth_um` deeper than 10 um has [`mesh_depth_factor`] times
/// them. The scale nuisance's prior width.
pub fn mesh_force_error(
    preset: &str,
    indenter: Indenter,
    tip_size_fraction: Option<f64>,
    depth_um: f64,
) -> f64 {
    force_error_at_10_um(preset, indenter, tip_size_fraction)
        * mesh_depth_factor(preset, indenter, depth_um)
}

/// [`mesh_force_error`] at the default scenes' depth.
fn force_error_at_10_um(preset: &str, indenter: Indenter, tip_size_fraction: Option<f64>) -> f64 {
    let floor = 0.001;
    match (preset, indenter) {
        ("fast", Indenter::Flat) => 0.0113,
        ("balanced", Indenter::Flat) => 0.0057,
        (_, Indenter::Flat) => floor,
        (_, Indenter::Sharp) => {
            let e = match crate::scene::tip_fraction_in_use(Some(preset), tip_size_fraction) {
                Some(f) if f <= 0.15 => 0.0037,
                Some(f) if f <= 0.2 => 0.0038,
                Some(f) if f <= 0.25 => 0.0069,
                Some(f) if f <= 0.3 => 0.0146,
                _ => 0.0535,
            };
            if preset == "reference" { floor } else { e }
        }
    }
}

/// How much a flat curve's mesh errors ([`mesh_force_error`], [`mesh_shape_error`]) grow
/// with its depth beyond the default scene's 10 um, on a mesh preset: `(d / 10)^p` from 10
/// um on (1 shallower, and for sharp curves, measured at their default depth only), `p`
/// through the largest force error at 40 um, against a mesh finer than the reference preset
/// (examples/datasets/contour_mesh_flat40.toml; docs/calibration.md, "Contours in the
/// fit"): fast 16.1 %, balanced 13.8 %, reference 5.9 % (3 oocytes of the centre of the
/// default space). A 40 um indentation is not resolved by the presets to a percent.
///
/// ```
/// use calib::calibrate::mesh_depth_factor;
/// use calib::experiment::Indenter;
/// assert_eq!(mesh_depth_factor("fast", Indenter::Flat, 10.0), 1.0);
/// assert_eq!(mesh_depth_factor("fast", Indenter::Flat, 5.0), 1.0);
/// assert_eq!(mesh_depth_factor("fast", Indenter::Sharp, 40.0), 1.0);
/// assert!(mesh_depth_factor("fast", Indenter::Flat, 40.0) > 5.0);
/// ```
pub fn mesh_depth_factor(preset: &str, indenter: Indenter, depth_um: f64) -> f64 {
    if indenter == Indenter::Sharp {
        return 1.0;
    }
    // the force error at 40 um over the one at 10 um
    let growth = match preset {
        "fast" => 0.161 / 0.0113,
        "balanced" => 0.138 / 0.0057,
        _ => 0.059 / 0.001,
    };
    through_10_and_40_um(1.0, growth, depth_um)
}

/// An error measured at 10 um (`at_10`) and 40 um (`at_40`) at `depth_um`: the power of the
/// depth through both, and `at_10` shallower than 10 um (not measured below).
fn through_10_and_40_um(at_10: f64, at_40: f64, depth_um: f64) -> f64 {
    let p = (at_40 / at_10).ln() / 4f64.ln();
    at_10 * (depth_um / 10.0).max(1.0).powf(p)
}

/// Pointwise size of the finite element model's force discrepancy along the ramp that a
/// force scale does not remove, on a mesh preset, relative to the peak force: the prior
/// size of the ramp's shape nuisance (`docs/calibration.md`, "The mesh's discrepancy").
/// Measured against the reference preset on 12 oocytes from the centre of the default
/// space (ramp samples every 0.5 s, largest RMS after the best scale): flat on `fast`
/// 0.33 %, sharp on `fast` refined to 0.2 of the tip 0.16 %. Other meshes in proportion to
/// their [`mesh_force_error`] (flat 0.29, sharp 0.42 of it, at the curve's `depth_um`); the
/// reference preset none.
pub fn mesh_shape_error(
    preset: &str,
    indenter: Indenter,
    tip_size_fraction: Option<f64>,
    depth_um: f64,
) -> f64 {
    if preset == "reference" {
        return 0.0;
    }
    let ratio = match indenter {
        Indenter::Flat => 0.0033 / 0.0113,
        Indenter::Sharp => 0.0016 / 0.0038,
    };
    ratio * mesh_force_error(preset, indenter, tip_size_fraction, depth_um)
}

/// The finite element model's contour error on a mesh preset at an indentation depth, um:
/// the RMS over a radial profile's values ([`crate::dataset::contour_profile`]) of the
/// difference from a finer mesh, the largest over the outer and interface contours of
/// the ramp and the hold. Measured on the default flat scene pressed 10 um (6 oocytes of
/// the centre of the default space, against the reference preset: fast 0.039, balanced
/// 0.030 um) and on the 40 um flat scene of the contour study (3 oocytes, against a mesh
/// finer than the reference preset: fast 1.195, balanced 0.967, reference 0.446 um);
/// between and beyond the two depths a power of the depth through them, and shallower than
/// 10 um the 10 um error (docs/calibration.md, "Contours in the fit"). The refinement adds
/// it to the contours' pixel noise as one pattern per contour
/// ([`MESH_CONTOUR_DOF`](super::MESH_CONTOUR_DOF)).
///
/// ```
/// use calib::calibrate::mesh_contour_error;
/// assert!((mesh_contour_error("fast", 10.0) - 0.039).abs() < 1e-12);
/// // an order of magnitude more at 40 um, and more on a coarser mesh
/// assert!(mesh_contour_error("fast", 40.0) > 10.0 * mesh_contour_error("fast", 10.0));
/// assert!(mesh_contour_error("balanced", 20.0) < mesh_contour_error("fast", 20.0));
/// ```
pub fn mesh_contour_error(preset: &str, depth_um: f64) -> f64 {
    let (at_10, at_40) = match preset {
        "fast" => (0.039, 1.195),
        "balanced" => (0.030, 0.967),
        _ => (0.01, 0.446),
    };
    through_10_and_40_um(at_10, at_40, depth_um)
}

/// The mesh presets a calibration can simulate on.
pub const MESH_PRESETS: [&str; 3] = ["fast", "balanced", "reference"];

fn option(flag: &str, value: impl ToString, requirement: &str) -> Error {
    Error::Option {
        option: flag.to_string(),
        value: value.to_string(),
        requirement: requirement.to_string(),
    }
}

/// Parses `name=value, name=value` (the `--fix` list): an empty list gives an empty map.
///
/// ```
/// let fixed = calib::calibrate::parse_assignments("--fix", "kappa_z=50, g_c=0.1")?;
/// assert_eq!(fixed["kappa_z"], 50.0);
/// assert!(calib::calibrate::parse_assignments("--fix", "kappa_z").is_err());
/// # Ok::<(), calib::Error>(())
/// ```
pub fn parse_assignments(flag: &str, list: &str) -> Result<BTreeMap<String, f64>> {
    let mut out = BTreeMap::new();
    for item in list.split(',').map(str::trim).filter(|s| !s.is_empty()) {
        let parsed = item.split_once('=').and_then(|(n, v)| {
            let n = n.trim();
            let v = v.trim().parse::<f64>().ok()?;
            (!n.is_empty() && v.is_finite()).then(|| (n.to_string(), v))
        });
        let Some((n, v)) = parsed else {
            return Err(option(
                flag,
                item,
                &format!("use name=value with a finite number, e.g. {flag} kappa_z=50,g_c=0.1"),
            ));
        };
        if out.insert(n.clone(), v).is_some() {
            return Err(option(flag, item, &format!("{n} is given twice")));
        }
    }
    Ok(out)
}

/// Parses a comma-separated list of names (`--refine`, `--histories`); `None` for an empty
/// list and for `all`.
pub fn parse_names(list: &str) -> Option<Vec<String>> {
    let names: Vec<String> = list
        .split(',')
        .map(str::trim)
        .filter(|n| !n.is_empty())
        .map(String::from)
        .collect();
    (!names.is_empty() && names != ["all"]).then_some(names)
}
