//! Calibration of an [`Experiment`]: the surrogate network's posterior, then a maximum a
//! posteriori fit of the finite element model with that posterior as the prior.
//!
//! Stages, one module each (`estimate`, `problem`, `fit`, `uncertainty`; [`calibrate`]
//! runs them in order):
//!
//! 1. **Estimate** ([`surrogate_inputs`], then the model's posterior): the network reads the
//!    experiment's cleaned curves and returns a posterior over all its parameters (a
//!    truncated Gaussian mixture in the normalised space). Parameters given with `fixed`
//!    condition it exactly (the mixture's weights are re-weighted by their densities there).
//! 2. **Problem**: the unknowns are the free parameters in normalised coordinates `u` (the
//!    model space's `[0, 1]`, logarithmic for log-scaled parameters) and, for curves whose
//!    contact was found from the force signal, the contact time (within
//!    +-[`MAX_CONTACT_SHIFT_S`]). The negative log posterior is a sum of squares:
//!    * data: `(F_model - F_measured) / sigma` per sample, `sigma` the curve's noise estimated
//!      from its own second differences ([`noise_estimate`]);
//!    * per curve, nuisances eliminated in closed form at every evaluation (variable
//!      projection, the same as integrating them out of a Gaussian likelihood): a force
//!      scale `1 + a` with `a ~ N(0, eps^2)` (`eps`, the mesh's force error,
//!      [`mesh_force_error`], and the sensor's scale error), a residual baseline offset
//!      `b ~ N(0, sd_b^2)` (`sd_b` from the baseline fit, or 5 % of the peak without an
//!      approach), a residual baseline drift `d t ~ N(0, sd_d^2)` per second from contact
//!      ([`drift_prior_sd`]: an instrument's drift, [`DRIFT_PRIOR_PER_S`] of the peak per
//!      second, narrowed by a drift measured before contact), and the mesh's discrepancy
//!      along the ramp: hats in depth every 1 um,
//!      zero on the hold, each with a coefficient `~ N(0, (e peak)^2 3 / 2)` so that the
//!      pointwise size is `e peak`, `e` the mesh's shape error [`mesh_shape_error`] (a
//!      coarse mesh's force wiggles along the ramp as the contact's edge crosses element
//!      nodes, by a pattern that moves with the material: read as material, it biases the
//!      rates and the dynamic moduli and makes the intervals too narrow);
//!    * the prior: the surrogate posterior's mean and covariance over the free parameters
//!      (from joint samples), `L^-1 (u - m)` with `C = L L^T`; a contact shift has a weak
//!      `N(0, (0.3 s)^2)` prior.
//! 3. **Fit**: Levenberg-Marquardt from each of the best `optima` (default 2; 1 for a
//!    flat + sharp pair) of several starting points (the posterior's median and joint
//!    samples, simulated in parallel; one simulation budget, 92 for one curve and 48 for a
//!    pair, counts the starts, the fits and their final Jacobians). The second optimum
//!    starts from the first with the cytoplasm's rate `k_c` moved to its other regime
//!    (`k_c dt` 2.5 for a slow one, 0.25 for a fast one, `dt` the fit's sample interval):
//!    a slow cytoplasm relaxing beside the zona's network and a fast one that acts as a
//!    viscosity during the ramp can make the same flat curve, and a local fit stays in the
//!    regime of its start. A box `u in [0, 1]` and
//!    a trust region of 0.25 per step. The fit's coordinates are `u` except for the zona's
//!    shear moduli, which are replaced by their stiffness at the bulk modulus
//!    `f(G) = G / (1 + c G / kappa_z)` (of `g_zs`, and of `g_zs + g_zd` less that; `c`,
//!    [`RIDGE_BULK_WEIGHT`]): the forces pin `f` and leave `kappa_z` nearly free, and in
//!    `u` that ridge is bent, so that a Gauss-Newton step cannot follow it. The Jacobian is
//!    by forward differences (all columns in parallel, one simulation per core), refreshed
//!    when Broyden's secant update stops predicting the decrease. It stops when chi^2 / n
//!    of the data is within the noise band (`1 + 3 sqrt(2 / n)`), the last step lowered the
//!    objective (a chi^2) by less than 0.5 and the Gauss-Newton step from there is
//!    predicted to lower it by less than 0.5 too (a slow step along a ridge is not the
//!    optimum), when a step gains less than `tolerance` (relative), or at the simulation
//!    budget.
//! 4. **Uncertainty** (Laplace): at each optimum the covariance of the fit's coordinates
//!    and the shifts is the inverse of `J^T J` (data and nuisance rows, a fresh Jacobian;
//!    the prior's rows are the model space's box, a variance of 1/12 per normalised
//!    parameter, not the surrogate's posterior: that is made from the same curves, and
//!    counting it again would use the data twice), multiplied by `max(1, chi^2 / n)` so
//!    that a misfit widens the intervals. Its Gaussian is drawn in the fit's coordinates
//!    and mapped to `u`, so that it bends along the ridge; the draws inside the model space
//!    (an interval never leaves the prior's range) make a kernel mixture. The final
//!    posterior is the mixture of the optima's, weighted by their mass `exp(-cost / 2)
//!    sqrt(det C)`: a flat curve leaves ridges along which two optima can sit far apart
//!    with the same misfit, and one local curvature would then claim a precision the data
//!    do not have. The point estimate (`parameters`) is the best optimum; the 90 %
//!    interval the mixture's 5 % and 95 % quantiles, mapped back to physical units.
//!    `contraction = 1 - var_post / var_prior` (prior variance 1/12 in `u`) is the
//!    per-experiment identifiability verdict.
//!
//! The finite element model of each curve ([`model_curve_scene`]) is the scene template of
//! the history the network reads from that curve, from the model directory's
//! `scene_<history>.toml` ([`Model`], [`ModelScenes`]; `oocyte train` writes them), with the
//! experiment's geometry, the options' mesh and the curve's protocol set and the parameters
//! written by the model's space. Without that file (an older model directory, a bare
//! [`TrainedModel`](surrogate::TrainedModel), a curve the network does not read) it is the
//! default oocyte ([`curve_scene`]), and the calibration's notes say so.

use std::collections::BTreeMap;
use std::path::Path;
use std::time::Instant;

use crate::error::{Result, invalid};
use crate::experiment::Experiment;
use crate::scene::Scene;

mod estimate;
mod fit;
mod model;
mod options;
pub mod plot;
mod problem;
mod result;
mod ridge;
pub use ridge::RIDGE_BULK_WEIGHT;
mod uncertainty;

pub use estimate::{FORCE_RATIO_ERROR, FORCE_RATIO_NOTE, surrogate_inputs};
use estimate::{check_fixed, estimate, oocyte_cell, training_range_notes};
use fit::search;
pub use model::{CalibrationModel, Model, ModelScenes};
use problem::{Evaluation, Problem, contour_terms, relative_error, total_relative_error};
pub use problem::{
    MESH_CONTOUR_DOF, SHAPE_KNOT_SPACING_UM, contour_noise_estimate, curve_scene, drift_prior_sd,
    model_curve_scene, noise_estimate, shape_coefficient_sd, shape_functions, simulate_curve,
    simulate_curves, template_curve_scene,
};
use uncertainty::mixture;

pub use options::{
    CONTACT_SHIFT_PRIOR_S, CalibrationOptions, DRIFT_PRIOR_PER_S, FIT_NETWORK_UPDATE,
    FIT_NEWTON_TOLERANCE, FIT_RAMP_RATE_STEP, FIT_RAMP_RATE_STEP_SPLIT, MAX_CONTACT_SHIFT_S,
    MAX_SIMULATIONS_ONE_CURVE, MAX_SIMULATIONS_PAIR, MESH_PRESETS, OFFSET_PRIOR_NO_APPROACH,
    SHARP_TIP_SIZE_FRACTION, mesh_contour_error, mesh_depth_factor, mesh_force_error,
    mesh_shape_error, parse_assignments, parse_names,
};
pub use result::{
    Calibration, Diagnostics, FittedContour, FittedCurve, ParameterPosterior, Uncertainty,
};

/// Calibrates `experiment` with `model` (see the module docs): a [`Model`] loaded from its
/// directory ([`load_model`]) models each curve on its history's scene file, a bare
/// [`TrainedModel`](surrogate::TrainedModel) on the default oocyte.
///
/// # Examples
///
/// The surrogate's posterior alone (no finite element refinement, no simulation of its
/// estimate; well under a second) for the synthetic flat curve `oocyte1` embedded in the
/// program, with the trained model `models/oocyte-flat` of the repository:
///
/// ```
/// use calib::experiment::{Experiment, Metadata};
/// use calib::protocol::Indenter;
/// use calib::calibrate::load_model;
/// use calib::{CalibrationOptions, calibrate};
///
/// let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/../../models/oocyte-flat");
/// // the network and the scene file of its history (scene_flat_fast.toml)
/// let model = load_model(dir.as_ref())?;
/// let csv = include_str!(concat!(
///     env!("CARGO_MANIFEST_DIR"),
///     "/../../examples/experiments/oocyte1.csv"
/// ));
/// // The sidecar oocyte1.toml, given in code: the cell's geometry and the indenter.
/// let meta = Metadata {
///     radius_um: Some(75.0),
///     zona_thickness_um: Some(15.0),
///     indenter: Some(Indenter::Flat),
///     ..Metadata::default()
/// };
/// let experiment = Experiment::from_csv_str(csv, "oocyte1.csv".as_ref(), &meta)?;
/// let options = CalibrationOptions {
///     surrogate_only: true,
///     simulate_surrogate_only: false,
///     ..Default::default()
/// };
/// let calibration = calibrate(&experiment, &model, &options)?;
///
/// // One posterior per parameter of the model (g_zs, g_zd, k_z, kappa_z, g_c, k_c), each an
/// // ordered 90 % interval around its median.
/// assert_eq!(calibration.posterior.len(), 6);
/// for (name, p) in &calibration.posterior {
///     assert!(p.q05 <= p.median && p.median <= p.q95, "{name}: {p:?}");
/// }
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
pub fn calibrate<M: CalibrationModel + ?Sized>(
    experiment: &Experiment,
    model: &M,
    options: &CalibrationOptions,
) -> Result<Calibration> {
    options.check()?;
    let mut scene_notes = Vec::new();
    let templates = curve_templates(model, experiment, &mut scene_notes)?;
    let adopted = model_cell(experiment, &templates);
    let experiment = adopted.as_ref().unwrap_or(experiment);
    let mut notes = training_range_notes(experiment, &templates);
    if adopted.is_some() {
        notes.push(format!(
            "no geometry given: the model's cell is used, R = {} um, zona {} um (give --radius-um and --zona-thickness-um, or the sidecar's keys, for another)",
            experiment.geometry.radius_um, experiment.geometry.zona_thickness_um
        ));
    }
    notes.extend(scene_notes);
    let card = model.network().card();
    let space = &card.space;
    let names = space.names();
    // 1. estimate
    let fixed_u = check_fixed(space, options, &mut notes)?;
    let t0 = Instant::now();
    let est = estimate(model, experiment, &fixed_u, &mut notes)?;
    let surrogate_seconds = t0.elapsed().as_secs_f64();
    let refine: Vec<String> = match &options.refine {
        Some(list) => {
            for n in list {
                if !names.contains(n) {
                    return Err(invalid(
                        "refine",
                        n,
                        format!("not a parameter of the model (known: {})", names.join(", ")),
                    ));
                }
            }
            list.clone()
        }
        None => names
            .iter()
            .filter(|n| !options.fixed.contains_key(*n))
            .cloned()
            .collect(),
    };
    let free: Vec<usize> = refine
        .iter()
        .filter_map(|n| space.index_of(n).ok())
        .collect();
    let mut units = BTreeMap::new();
    let mut uncertainty = BTreeMap::new();
    let mut base = BTreeMap::new();
    for (i, n) in names.iter().enumerate() {
        let s = &est.per_parameter[i];
        units.insert(n.clone(), space.parameters()[i].unit.clone());
        base.insert(n.clone(), options.fixed.get(n).copied().unwrap_or(s.median));
        uncertainty.insert(
            n.clone(),
            Uncertainty {
                surrogate_estimate: s.median,
                surrogate_lower90: s.q05,
                surrogate_upper90: s.q95,
                fe_std_relative: None,
                fe_lower90: None,
                fe_upper90: None,
            },
        );
    }
    let held: Vec<&String> = names
        .iter()
        .filter(|n| !refine.contains(n) && !options.fixed.contains_key(*n))
        .collect();
    // 2. problem
    let mut problem = Problem::new(
        experiment,
        options,
        space,
        templates,
        base,
        free.clone(),
        &est.posterior,
    );
    let mut contour_noise_um = None;
    if !options.surrogate_only && options.fit_contours && !experiment.contours.is_empty() {
        // the model's reading of a contour (radial, or arc length), else radial
        let sampling = card
            .inputs
            .contours
            .iter()
            .find_map(|c| crate::dataset::parse_contour_key(&c.name).map(|(_, _, _, s)| s))
            .unwrap_or_default();
        let (terms, pixel, mesh) = contour_terms(experiment, options, sampling)?;
        if !terms.is_empty() {
            notes.push(format!(
                "{} contours fitted with the force, each value at {:.3} um ({} pixel noise {pixel:.3} um; the {} mesh's contour error {mesh:.3} um, one pattern per contour)",
                terms.len(),
                terms[0].sigma_um,
                if options.contour_noise_um.is_some() { "given" } else { "estimated" },
                options.preset_for(experiment.curves[0].indenter),
            ));
            contour_noise_um = Some(pixel);
        }
        problem.contours = terms;
        problem.contour_sampling = sampling;
    }
    let noise = problem.noise.clone();
    let mut diagnostics = Diagnostics {
        surrogate_seconds,
        ..Diagnostics::default()
    };
    let t1 = Instant::now();
    let do_fit = !options.surrogate_only && !free.is_empty();
    if options.surrogate_only {
        notes.push("surrogate only: no finite element refinement".into());
    }
    if do_fit && !held.is_empty() {
        notes.push(format!(
            "not refined (held at the surrogate's posterior median): {}",
            held.iter()
                .map(|s| s.as_str())
                .collect::<Vec<_>>()
                .join(", ")
        ));
    }
    let mut posterior: BTreeMap<String, ParameterPosterior> = names
        .iter()
        .zip(&est.per_parameter)
        .map(|(n, p)| (n.clone(), p.clone()))
        .collect();
    for (n, &v) in &options.fixed {
        posterior.insert(
            n.clone(),
            ParameterPosterior {
                median: v,
                q05: v,
                q95: v,
                contraction: 1.0,
            },
        );
    }
    let k = free.len();
    let mut final_posterior = crate::posterior_samples::FinalPosterior::new(
        space,
        &(0..names.len()).collect::<Vec<_>>(),
        &est.posterior,
    );
    // the posterior's median, in the fit's coordinates
    let mut median: Vec<f64> = free
        .iter()
        .map(|&i| est.posterior.quantile(i, 0.5))
        .collect();
    median.extend(problem.shifted.iter().map(|_| 0.0));
    let mut theta = problem.to_fit(&median);
    let mut correlation = Vec::new();
    let mut final_eval: Option<Evaluation> = None;
    if do_fit {
        // 3. fit: a local optimum from each of the best starts, the best first
        let mut optima = search(
            &problem,
            &theta,
            &est.posterior,
            &mut diagnostics,
            &mut notes,
        )?;
        // the point estimate: the best optimum, or a ridge probe of it that the objective
        // (with the surrogate's prior) prefers
        let probe = optima[0]
            .ridge
            .iter()
            .filter(|p| p.eval.cost() < optima[0].eval.cost())
            .min_by(|a, b| a.eval.cost().total_cmp(&b.eval.cost()))
            .cloned();
        theta = probe
            .as_ref()
            .map_or_else(|| optima[0].theta.clone(), |p| p.theta.clone());
        let unit = problem.to_unit(&theta);
        // 4. uncertainty: the mixture of the optima's Laplace approximations and the ridge
        if let Some((mix, corr)) = mixture(
            &problem,
            &optima,
            options.seed,
            &free,
            space,
            &unit,
            &mut posterior,
            &mut uncertainty,
            &mut notes,
        ) {
            final_posterior = crate::posterior_samples::FinalPosterior::new(space, &free, &mix);
            correlation = corr;
        }
        for (q, &i) in free.iter().enumerate() {
            if unit[q] <= 1e-9 || unit[q] >= 1.0 - 1e-9 {
                let par = &space.parameters()[i];
                notes.push(format!(
                    "{} is at the bound of the model's space ({:.4}): the data may want a value outside it",
                    par.name,
                    par.from_unit(unit[q])
                ));
            }
        }
        let at = probe.map_or_else(|| optima.swap_remove(0).eval, |p| p.eval);
        final_eval = Some(at);
    } else if !options.surrogate_only || options.simulate_surrogate_only {
        diagnostics.simulations += 1;
        match problem.evaluate(&theta) {
            Ok(e) => {
                diagnostics.stop_reason = "no refinement".into();
                final_eval = Some(e);
            }
            // surrogate only: the posterior stands without the curve at its estimate
            Err(e) if options.surrogate_only => {
                notes.push(format!(
                    "the finite element model at the surrogate's estimate failed, so no fitted curve is reported: {e}"
                ));
                diagnostics.stop_reason = "no refinement, simulation failed".into();
            }
            Err(e) => return Err(e),
        }
    } else {
        diagnostics.stop_reason = "no refinement, not simulated".into();
    }
    diagnostics.refinement_seconds = t1.elapsed().as_secs_f64();
    let parameters: BTreeMap<String, f64> = if do_fit {
        problem.params(&theta)
    } else {
        problem.base.clone()
    };
    let curves: Vec<FittedCurve> = experiment
        .curves
        .iter()
        .enumerate()
        .map(|(i, c)| {
            let (fitted, (a, b, d)) = final_eval
                .as_ref()
                .map_or((Vec::new(), (0.0, 0.0, 0.0)), |e| {
                    (e.fitted[i].clone(), e.nuisance[i])
                });
            let rms_over_noise = if fitted.is_empty() {
                f64::NAN
            } else {
                (fitted
                    .iter()
                    .zip(&c.force_nn)
                    .map(|(f, m)| (f - m).powi(2))
                    .sum::<f64>()
                    / fitted.len() as f64)
                    .sqrt()
                    / noise[i]
            };
            FittedCurve {
                indenter: c.indenter,
                time_s: c.time_s.clone(),
                measured_nn: c.force_nn.clone(),
                relative_error: if fitted.is_empty() {
                    f64::NAN
                } else {
                    relative_error(&c.force_nn, &fitted)
                },
                fitted_nn: fitted,
                noise_nn: noise[i],
                rms_over_noise,
                force_scale: a,
                offset_nn: b,
                drift_nn_per_s: d,
                contact_shift_s: if do_fit {
                    problem.shift(&theta, i)
                } else {
                    0.0
                },
            }
        })
        .collect();
    for (q, &i) in problem.shifted.iter().enumerate() {
        if do_fit {
            let e = theta[k + q];
            notes.push(format!(
                "contact time of the {} curve refined with the finite element model: {:+.3} s from the force-signal estimate ({})",
                experiment.curves[i].indenter.name(),
                -e,
                if e > 0.0 { "earlier" } else { "later" }
            ));
        }
    }
    let fitted_contours: Vec<FittedContour> = match &final_eval {
        Some(e) => problem
            .contours
            .iter()
            .zip(&e.contours)
            .map(|(t, sim)| FittedContour {
                name: t.name.clone(),
                time_s: t.time_s,
                sigma_um: t.sigma_um,
                rms_um: t.rms_um(sim),
            })
            .collect(),
        None => Vec::new(),
    };
    let relative_error = final_eval
        .as_ref()
        .map_or(f64::NAN, |e| total_relative_error(experiment, &e.fitted));
    if let Some(e) = &final_eval {
        diagnostics.chi2_per_sample = e.chi2 / e.n_data.max(1) as f64;
    }
    if diagnostics.surrogate_relative_error.is_none() && final_eval.is_some() {
        diagnostics.surrogate_relative_error = Some(relative_error);
    }
    let identifiable = names
        .iter()
        .map(|n| {
            let c = posterior.get(n).map_or(0.0, |p| p.contraction);
            (n.clone(), c >= surrogate::model::CONTRACTION_MIN)
        })
        .collect();
    Ok(Calibration {
        experiment: experiment.name.clone(),
        parameters,
        posterior,
        noise_nn: noise.first().copied().unwrap_or(0.0),
        units,
        uncertainty,
        identifiable,
        refined: if do_fit { refine } else { Vec::new() },
        fixed: options.fixed.clone(),
        relative_error,
        correlation,
        truth: experiment.truth.clone(),
        curves,
        contours: fitted_contours,
        contour_noise_um,
        preprocessing: experiment
            .curves
            .iter()
            .map(|c| c.preprocessing.clone())
            .collect(),
        diagnostics,
        notes,
        final_posterior: Some(final_posterior),
    })
}

/// `experiment` with the cell of the model's first `oocyte` scene template when the
/// experiment gives no geometry and that cell is not the default oocyte; None otherwise.
fn model_cell(experiment: &Experiment, templates: &[Option<Scene>]) -> Option<Experiment> {
    if experiment.geometry_given {
        return None;
    }
    let (radius_um, zona_thickness_um) = templates.iter().flatten().find_map(oocyte_cell)?;
    let g = crate::experiment::Geometry {
        radius_um,
        zona_thickness_um,
    };
    (g != experiment.geometry).then(|| Experiment {
        geometry: g,
        ..experiment.clone()
    })
}

/// Per curve of `experiment`, the scene template of the history `model` reads from it;
/// None (the default oocyte) with a note when there is none.
fn curve_templates<M: CalibrationModel + ?Sized>(
    model: &M,
    experiment: &Experiment,
    notes: &mut Vec<String>,
) -> Result<Vec<Option<Scene>>> {
    let mut out = Vec::with_capacity(experiment.curves.len());
    for c in &experiment.curves {
        let found = model::curve_history(model, c.indenter)?;
        let scene = found.and_then(|(_, s)| s).cloned();
        if scene.is_none() {
            let why = match (found, model.scenes()) {
                (None, _) => format!("the model reads no {} curve", c.indenter.name()),
                (Some((h, _)), Some(_)) => format!(
                    "the model directory has no scene file {} for its history `{h}`",
                    crate::dataset::scene_file_name(h)
                ),
                (Some((h, _)), None) => format!(
                    "the model's scene of history `{h}` is not known: load the model with calib::calibrate::load_model to use its directory's scene files"
                ),
            };
            notes.push(format!(
                "{} curve: finite element model from the default oocyte template ({why})",
                c.indenter.name()
            ));
        }
        out.push(scene);
    }
    Ok(out)
}

/// Loads a model directory: `model.json` + `model.safetensors` and the scene file of each
/// history the network reads ([`Model::load`]).
pub fn load_model(dir: &Path) -> Result<Model> {
    Model::load(dir)
}
