//! What a calibration returns: [`Calibration`] (written as `calibration.json` and `fit.png`),
//! its per-parameter posterior and uncertainty, the fitted curves and the diagnostics, and
//! its one-screen report ([`std::fmt::Display`]).

use std::collections::BTreeMap;
use std::fmt;
use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::error::{Result, invalid};
use crate::experiment::Indenter;
use crate::files::{create_dir, write_atomic};

/// Uncertainty of one parameter.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Uncertainty {
    /// The surrogate's estimate (its posterior median), the model's units: kPa, 1/s.
    pub surrogate_estimate: f64,
    /// The surrogate's 90 % interval (5 % and 95 % quantiles).
    pub surrogate_lower90: f64,
    /// See `surrogate_lower90`.
    pub surrogate_upper90: f64,
    /// Standard deviation of `ln p` from the Laplace posterior (~ relative standard
    /// deviation; log-scaled parameters); None for parameters not refined.
    pub fe_std_relative: Option<f64>,
    /// The final 90 % interval (as `posterior`), None for parameters not refined.
    pub fe_lower90: Option<f64>,
    /// See `fe_lower90`.
    pub fe_upper90: Option<f64>,
}

/// The final posterior of one parameter, the model's units: kPa, 1/s.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ParameterPosterior {
    /// Posterior median (the MAP after a refinement).
    pub median: f64,
    /// 5 % quantile.
    pub q05: f64,
    /// 95 % quantile.
    pub q95: f64,
    /// `1 - var_post / var_prior` in the normalised coordinate (1: pinned by the data, 0:
    /// nothing learnt beyond the prior; 1 for a fixed parameter). It lies in [-2, 1]: below
    /// 0 the posterior is wider than the uniform prior, its mass towards the space's edges
    /// (a recalibrated marginal where the network's raw answer is confidently wrong).
    pub contraction: f64,
}

/// A measured curve beside its fit.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FittedCurve {
    /// The indenter.
    pub indenter: Indenter,
    /// Time from contact, s.
    pub time_s: Vec<f64>,
    /// Measured force (baseline removed), nN.
    pub measured_nn: Vec<f64>,
    /// Simulated force at the fitted parameters, nN, with the fitted scale, offset, drift
    /// and shape nuisances applied (empty if not simulated).
    pub fitted_nn: Vec<f64>,
    /// Relative RMS error of this curve (|fitted - measured| / |measured|, RMS).
    pub relative_error: f64,
    /// Estimated noise of this curve, nN.
    #[serde(rename = "noise_nN", default)]
    pub noise_nn: f64,
    /// RMS of (fitted - measured) over the noise: 1 at the noise floor.
    #[serde(default)]
    pub rms_over_noise: f64,
    /// Fitted force-scale nuisance `a` (the model force is scaled by 1 + a).
    #[serde(default)]
    pub force_scale: f64,
    /// Fitted residual baseline offset, nN.
    #[serde(default)]
    pub offset_nn: f64,
    /// Fitted residual baseline drift, nN/s (the fitted force carries `drift t`, `t` the
    /// time from contact).
    #[serde(default)]
    pub drift_nn_per_s: f64,
    /// Fitted contact-time correction, s (positive: contact earlier than cleaning found).
    #[serde(default)]
    pub contact_shift_s: f64,
}

/// An observed contour in the finite element fit beside the model's (`--contours` with a
/// refinement).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FittedContour {
    /// `outer` or `interface`.
    pub name: String,
    /// Time since contact, s.
    pub time_s: f64,
    /// Standard deviation of each profile value in the fit, um: the pixel noise and the
    /// mesh's contour error (one pattern per contour worth
    /// [`MESH_CONTOUR_DOF`](super::MESH_CONTOUR_DOF) independent values).
    pub sigma_um: f64,
    /// RMS of (model - observed) over the profile's values at the final estimate, um.
    pub rms_um: f64,
}

/// Counters and timings.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Diagnostics {
    /// Levenberg-Marquardt iterations.
    pub iterations: usize,
    /// Parameter points simulated (each simulates every curve).
    pub simulations: usize,
    /// Finite-difference Jacobians computed.
    pub jacobians: usize,
    /// Wall time of the surrogate estimate (model load excluded), s.
    pub surrogate_seconds: f64,
    /// Wall time of the finite element refinement, s.
    pub refinement_seconds: f64,
    /// Relative RMS error at the surrogate estimate (None if not simulated).
    pub surrogate_relative_error: Option<f64>,
    /// Relative RMS error after each accepted iteration.
    pub error_history: Vec<f64>,
    /// chi^2 / n of the data (residuals over the estimated noise) at the end.
    #[serde(default)]
    pub chi2_per_sample: f64,
    /// Starting points simulated, and the index of the one the fit started from (0: the
    /// posterior median).
    #[serde(default)]
    pub starts: usize,
    /// See `starts`.
    #[serde(default)]
    pub chosen_start: usize,
    /// Local optima found (see [`CalibrationOptions::optima`](super::CalibrationOptions::optima)).
    #[serde(default)]
    pub optima: usize,
    /// Why the refinement stopped.
    pub stop_reason: String,
}

/// The result of [`calibrate`](fn@super::calibrate).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Calibration {
    /// The experiment's name.
    pub experiment: String,
    /// The final point estimate, name -> value (the model's units: kPa, 1/s).
    pub parameters: BTreeMap<String, f64>,
    /// The final posterior per parameter.
    pub posterior: BTreeMap<String, ParameterPosterior>,
    /// Estimated force noise, nN (of the first curve; every curve's is in `curves`).
    #[serde(rename = "noise_nN")]
    pub noise_nn: f64,
    /// Units of the parameters.
    pub units: BTreeMap<String, String>,
    /// Uncertainty per parameter, surrogate and finite element.
    pub uncertainty: BTreeMap<String, Uncertainty>,
    /// Per-experiment verdict: the final posterior contraction is at least
    /// [`surrogate::model::CONTRACTION_MIN`].
    pub identifiable: BTreeMap<String, bool>,
    /// Parameters refined by the finite element fit (the others: fixed or the surrogate's).
    pub refined: Vec<String>,
    /// Parameters fixed beforehand (given, not estimated).
    pub fixed: BTreeMap<String, f64>,
    /// Relative RMS error of the fitted force, all curves: sqrt(sum r^2 / sum F^2).
    pub relative_error: f64,
    /// Correlation matrix of the refined normalised parameters (order of `refined`).
    pub correlation: Vec<Vec<f64>>,
    /// Known parameters (synthetic experiments).
    pub truth: Option<BTreeMap<String, f64>>,
    /// Fitted curves.
    pub curves: Vec<FittedCurve>,
    /// The contours the refinement fitted with the force (empty: none given, or none fitted).
    #[serde(default)]
    pub contours: Vec<FittedContour>,
    /// Pixel noise of the fitted contours, um (estimated from them, or as given); None
    /// without contours in the fit.
    #[serde(default)]
    pub contour_noise_um: Option<f64>,
    /// What was done to the data, per curve.
    pub preprocessing: Vec<crate::experiment::Preprocessing>,
    /// Counters and timings.
    pub diagnostics: Diagnostics,
    /// Sentences for the report (what stayed fixed, warnings).
    pub notes: Vec<String>,
    /// The final posterior as a mixture, for drawing samples
    /// ([`Calibration::posterior_samples`]); not part of `calibration.json`.
    #[serde(skip)]
    pub final_posterior: Option<crate::posterior_samples::FinalPosterior>,
}

impl Calibration {
    /// Writes `fit.png`, then `calibration.json` (last, so that its presence means the set is
    /// complete) into `dir`, created if missing.
    pub fn write(&self, dir: &Path) -> Result<()> {
        create_dir(dir)?;
        crate::plot::write_plot(self, &dir.join("fit.png"))?;
        write_atomic(&dir.join("calibration.json"), self.to_json()?.as_bytes())?;
        Ok(())
    }

    /// `calibration.json` text.
    pub fn to_json(&self) -> Result<String> {
        serde_json::to_string_pretty(self)
            .map_err(|e| invalid("calibration", "(json)", e.to_string()))
    }

    /// Relative error of each parameter against the truth, where known: (name, fitted, true,
    /// (fitted - true) / true).
    pub fn errors_vs_truth(&self) -> Vec<(String, f64, f64, f64)> {
        let Some(truth) = &self.truth else {
            return Vec::new();
        };
        self.parameters
            .iter()
            .filter_map(|(n, &v)| truth.get(n).map(|&t| (n.clone(), v, t, (v - t) / t)))
            .collect()
    }

    /// Whether the final 90 % interval of each parameter contains the truth, where known.
    pub fn covers_truth(&self) -> Vec<(String, bool)> {
        let Some(truth) = &self.truth else {
            return Vec::new();
        };
        self.posterior
            .iter()
            .filter_map(|(n, p)| truth.get(n).map(|&t| (n.clone(), p.q05 <= t && t <= p.q95)))
            .collect()
    }
}

/// One line per parameter: the estimate, the final 90 % interval, the posterior contraction,
/// the surrogate's 90 % interval, and how the value was obtained; then the fit's summary and
/// the notes.
impl fmt::Display for Calibration {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(
            f,
            "{:<8} {:>10} {:>23} {:>7} {:>23}  status",
            "param", "estimate", "90% interval", "contr.", "surrogate 90%"
        )?;
        for (n, v) in &self.parameters {
            let (iv, contraction) = self.posterior.get(n).map_or(("-".into(), "-".into()), |p| {
                (
                    format!("[{:.4}, {:.4}]", p.q05, p.q95),
                    format!("{:.2}", p.contraction),
                )
            });
            let surrogate = self.uncertainty.get(n).map_or("-".into(), |u| {
                format!("[{:.4}, {:.4}]", u.surrogate_lower90, u.surrogate_upper90)
            });
            let status = if self.refined.contains(n) {
                "refined"
            } else if self.fixed.contains_key(n) {
                "fixed (given)"
            } else {
                "surrogate"
            };
            let verdict = if self.identifiable.get(n).copied().unwrap_or(false) {
                "pinned"
            } else {
                "prior-dominated"
            };
            writeln!(
                f,
                "{:<8} {:>10.4} {:>23} {:>7} {:>23}  {status}, {verdict} ({})",
                n,
                v,
                iv,
                contraction,
                surrogate,
                self.units.get(n).map(String::as_str).unwrap_or("")
            )?;
        }
        let d = &self.diagnostics;
        writeln!(
            f,
            "relative RMS error {:.3} % (surrogate estimate: {}), chi^2/n {:.2} at noise {:.3} nN; {} iterations, {} simulations, surrogate {:.3} s + refinement {:.1} s; {}",
            100.0 * self.relative_error,
            d.surrogate_relative_error
                .map_or("-".into(), |e| format!("{:.3} %", 100.0 * e)),
            d.chi2_per_sample,
            self.noise_nn,
            d.iterations,
            d.simulations,
            d.surrogate_seconds,
            d.refinement_seconds,
            d.stop_reason
        )?;
        if !self.contours.is_empty() {
            let worst = self
                .contours
                .iter()
                .map(|c| c.rms_um / c.sigma_um)
                .fold(0.0f64, f64::max);
            writeln!(
                f,
                "contours fitted: {}, each value at {:.3} um (pixel noise {:.3} um, and the mesh's error), RMS over sd at most {worst:.2}",
                self.contours.len(),
                self.contours[0].sigma_um,
                self.contour_noise_um.unwrap_or(0.0),
            )?;
        }
        for n in &self.notes {
            writeln!(f, "note: {n}")?;
        }
        Ok(())
    }
}
