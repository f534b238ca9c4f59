//! Stage 2, the problem: the finite element model of each curve ([`model_curve_scene`]:
//! the model's scene of its history, [`template_curve_scene`], else the default oocyte,
//! [`curve_scene`]), the unknowns in normalised coordinates (free parameters, contact
//! shifts), and the negative log posterior as a sum of squares: data over the noise, the
//! scale and offset nuisances eliminated in closed form, and the surrogate posterior as a
//! Gaussian prior.

use std::collections::BTreeMap;

use nalgebra::{DMatrix, DVector};
use rayon::prelude::*;
use surrogate::{ContourSampling, ParameterPoint, ParameterSpace, Posterior};

use super::estimate::{observed_profile, prior_over};
use super::model::{CalibrationModel, curve_history, scene_indenter};
use super::ridge::Coordinates;
use super::{
    CONTACT_SHIFT_PRIOR_S, CalibrationOptions, MAX_CONTACT_SHIFT_S, OFFSET_PRIOR_NO_APPROACH,
    mesh_contour_error, mesh_force_error, mesh_shape_error,
};
use crate::dataset::{apply, apply_space, contour_profile};
use crate::error::{Result, invalid};
use crate::experiment::{Curve, Experiment, Indenter, ObservedContour, interp, median};
use crate::scene::{GeometrySpec, IndenterSpec, OutputSpec, ProtocolSpec, Scene};
use crate::simulate::{SimulationOptions, simulate};

/// The scene that simulates `curve` of `experiment` at `params` on the default oocyte
/// (`Scene::default_oocyte` with the curve's indenter): the experiment's radius and zona
/// thickness, the options' mesh preset and tip fraction, the curve's protocol, then the
/// parameters by the oocyte's names ([`crate::dataset::apply`]). The model of a curve
/// whose history has no scene file ([`model_curve_scene`]).
pub fn curve_scene(
    experiment: &Experiment,
    curve: &Curve,
    params: &BTreeMap<String, f64>,
    options: &CalibrationOptions,
) -> Result<Scene> {
    let mut scene = Scene::default_oocyte(curve.indenter.spec());
    scene.geometry = GeometrySpec::Oocyte {
        radius_um: experiment.geometry.radius_um,
        zona_thickness_um: experiment.geometry.zona_thickness_um,
    };
    set_curve_settings(&mut scene, curve, options);
    let scene = apply(&scene, &point(params)).map_err(|e| invalid("parameters", "(point)", e))?;
    scene.validate()?;
    Ok(scene)
}

/// The scene that simulates `curve` of `experiment` at `params` from a model's scene
/// `template` (the scene file of the history read from the curve, [`super::ModelScenes`]):
/// the template, with what the experiment and the options determine set as
/// [`curve_scene`] sets it (an `oocyte` geometry's radius and zona thickness from the
/// experiment, the mesh preset, tip fraction, ramp step cap and Newton tolerance from the
/// options, the protocol from the curve), no extra outputs (a calibration reads the force),
/// then the parameters written by `space` ([`crate::dataset::apply_space`]: a parameter's
/// scene keys, or the oocyte's names). Everything else (support, materials beyond the
/// parameters, indenter size, other mesh keys, the rest of the solver) is the template's.
/// The template's indenter must be of the curve's kind (flat, or a sphere for a sharp
/// curve).
pub fn template_curve_scene(
    template: &Scene,
    space: &ParameterSpace,
    experiment: &Experiment,
    curve: &Curve,
    params: &BTreeMap<String, f64>,
    options: &CalibrationOptions,
) -> Result<Scene> {
    if scene_indenter(template) != curve.indenter {
        return Err(invalid(
            "indenter.kind",
            match template.indenter {
                IndenterSpec::Flat => "\"flat\"",
                IndenterSpec::Sphere { .. } => "\"sphere\"",
            },
            format!(
                "the model's scene of the {} curve has another kind of indenter: give the curve its own indenter (sidecar key `indenter`, --indenter) or use a model trained for it",
                curve.indenter.name()
            ),
        ));
    }
    let mut scene = template.clone();
    if let GeometrySpec::Oocyte {
        radius_um,
        zona_thickness_um,
    } = &mut scene.geometry
    {
        *radius_um = experiment.geometry.radius_um;
        *zona_thickness_um = experiment.geometry.zona_thickness_um;
    }
    set_curve_settings(&mut scene, curve, options);
    scene.output = OutputSpec::default();
    let scene = apply_space(&scene, &point(params), space)
        .map_err(|e| invalid("parameters", "(point)", e))?;
    scene.validate()?;
    Ok(scene)
}

/// The scene that simulates `curve` of `experiment` at `params` with `model`, as a
/// calibration builds it: from the scene of the history the model reads from the curve
/// ([`template_curve_scene`], parameters mapped by the model's space), or, when there is
/// none (a model directory without scene files, a bare network, a curve the model does
/// not read), from the default oocyte ([`curve_scene`]).
pub fn model_curve_scene<M: CalibrationModel + ?Sized>(
    model: &M,
    experiment: &Experiment,
    curve: &Curve,
    params: &BTreeMap<String, f64>,
    options: &CalibrationOptions,
) -> Result<Scene> {
    match curve_history(model, curve.indenter)?.and_then(|(_, scene)| scene) {
        Some(template) => template_curve_scene(
            template,
            &model.network().card().space,
            experiment,
            curve,
            params,
            options,
        ),
        None => curve_scene(experiment, curve, params, options),
    }
}

/// What the options and the curve set in every curve's scene: the mesh preset and tip
/// fraction of its indenter, the networks' update, the ramp's step cap and Newton's
/// tolerance (`options.network_update`, `options.ramp_rate_step_in_use()`,
/// `options.newton_tolerance`), and its protocol sampled every `options.sample_dt_s`
/// (rounded so that the end of the ramp is a sample).
fn set_curve_settings(scene: &mut Scene, curve: &Curve, options: &CalibrationOptions) {
    scene.mesh.preset = Some(options.preset_for(curve.indenter).to_string());
    scene.mesh.tip_size_fraction = options.tip_fraction_for(curve.indenter);
    scene.solver.ramp_rate_step = Some(options.ramp_rate_step_in_use());
    scene.solver.network_update = Some(options.network_update);
    scene.solver.newton_tolerance = Some(options.newton_tolerance);
    let p = curve.protocol;
    let ramp = p.ramp_s();
    let n_ramp = (ramp / options.sample_dt_s).ceil().max(1.0);
    let dt = ramp / n_ramp;
    let hold = (p.hold_s / dt - 1e-6).ceil().max(0.0) * dt;
    scene.protocol = ProtocolSpec {
        depth_um: p.depth_um,
        rate_um_per_s: p.rate_um_per_s,
        hold_s: hold,
        sample_dt_s: dt,
    };
}

fn point(params: &BTreeMap<String, f64>) -> ParameterPoint {
    ParameterPoint {
        id: 0,
        values: params.clone(),
    }
}

/// The model of one curve: a model's scene template and the space that maps a point onto
/// it, or None for the default oocyte.
pub(super) type CurveTemplate<'a> = Option<(&'a Scene, &'a ParameterSpace)>;

/// Simulated force of one curve at `params`, at its own sample times, on the default
/// oocyte ([`curve_scene`]).
pub fn simulate_curve(
    experiment: &Experiment,
    curve: &Curve,
    params: &BTreeMap<String, f64>,
    options: &CalibrationOptions,
) -> Result<Vec<f64>> {
    simulate_in(
        None,
        experiment,
        curve,
        params,
        options,
        &ContourRequest::NONE,
    )
    .map(|(f, _)| f)
}

/// The contours a simulation of a curve records for the fit: `terms`, at their times
/// later by `shift` s (a contact earlier by `shift`), each read as `sampling` reads it.
pub(super) struct ContourRequest<'a> {
    pub(super) terms: &'a [ContourTerm],
    pub(super) shift: f64,
    pub(super) sampling: ContourSampling,
}

impl ContourRequest<'_> {
    const NONE: ContourRequest<'static> = ContourRequest {
        terms: &[],
        shift: 0.0,
        sampling: ContourSampling::Radial,
    };
}

/// A curve's simulated force at its sample times, and the profiles of the contours asked
/// for.
type CurveRun = (Vec<f64>, Vec<Vec<f64>>);

/// [`simulate_curve`] on `template` ([`template_curve_scene`]) when it is given, with the
/// profiles of the `contours` requested (in their order).
fn simulate_in(
    template: CurveTemplate<'_>,
    experiment: &Experiment,
    curve: &Curve,
    params: &BTreeMap<String, f64>,
    options: &CalibrationOptions,
    contours: &ContourRequest<'_>,
) -> Result<CurveRun> {
    let mut scene = match template {
        Some((t, space)) => template_curve_scene(t, space, experiment, curve, params, options)?,
        None => curve_scene(experiment, curve, params, options)?,
    };
    let end = scene.protocol.duration_s();
    let at = |c: &ContourTerm| (c.time_s + contours.shift).clamp(0.0, end);
    scene.output.contours_at_s = contours.terms.iter().map(at).collect();
    let r = simulate(&scene, &SimulationOptions::default())?;
    let t: Vec<f64> = r.force.iter().map(|f| f.time_s).collect();
    let f: Vec<f64> = r.force.iter().map(|f| f.force_nn).collect();
    let profiles = contours
        .terms
        .iter()
        .map(|c| {
            let ti = at(c);
            let found = r
                .contours
                .iter()
                .find(|s| s.name == c.name && (s.time_s - ti).abs() <= 1e-6 * (1.0 + ti))
                .ok_or_else(|| {
                    invalid(
                        "contours",
                        &c.name,
                        format!(
                            "the finite element model records no `{}` contour at {ti} s (its surfaces: outer, and interface where the geometry has one)",
                            c.name
                        ),
                    )
                })?;
            contour_profile(&found.points, contours.sampling).map_err(|e| {
                invalid(
                    "contours",
                    &c.name,
                    format!("the simulated contour at {ti} s cannot be read: {e}"),
                )
            })
        })
        .collect::<Result<Vec<_>>>()?;
    Ok((
        curve.time_s.iter().map(|&ti| interp(&t, &f, ti)).collect(),
        profiles,
    ))
}

/// One observed contour of the main curve in the finite element fit: its profile
/// ([`contour_profile`]) and the standard deviation of each of its values.
#[derive(Debug, Clone)]
pub(super) struct ContourTerm {
    /// `outer` or `interface`.
    pub(super) name: String,
    /// Time since contact, s.
    pub(super) time_s: f64,
    /// The observed profile, um.
    pub(super) observed: Vec<f64>,
    /// Standard deviation of one value, um: the pixel noise and the mesh's contour error
    /// ([`contour_terms`]).
    pub(super) sigma_um: f64,
}

impl ContourTerm {
    /// RMS of `model - observed` over the profile's values, um.
    pub(super) fn rms_um(&self, model: &[f64]) -> f64 {
        let sq: f64 = model
            .iter()
            .zip(&self.observed)
            .map(|(a, b)| (a - b).powi(2))
            .sum();
        (sq / self.observed.len().max(1) as f64).sqrt()
    }
}

/// Noise of contour profiles (um) from their own values: per series (a radial profile; an
/// arc-length profile's r and z apart), `1.4826 MAD(d4) / sqrt(70)` of the fourth
/// differences `x[i-2] - 4 x[i-1] + 6 x[i] - 4 x[i+1] + x[i+2]` (white noise of sd s has
/// sd `sqrt(70) s` there, and a smooth contour next to none); the median over the series.
/// 0 without a series of at least 8 values.
pub fn contour_noise_estimate(profiles: &[Vec<f64>], sampling: ContourSampling) -> f64 {
    let series: Vec<Vec<f64>> = profiles
        .iter()
        .flat_map(|p| match sampling {
            ContourSampling::Radial => vec![p.clone()],
            ContourSampling::ArcLength => vec![
                p.iter().step_by(2).copied().collect(),
                p.iter().skip(1).step_by(2).copied().collect(),
            ],
        })
        .filter(|x| x.len() >= 8)
        .collect();
    if series.is_empty() {
        return 0.0;
    }
    median(
        series
            .iter()
            .map(|x| {
                let d: Vec<f64> = x
                    .windows(5)
                    .map(|w| w[0] - 4.0 * w[1] + 6.0 * w[2] - 4.0 * w[3] + w[4])
                    .collect();
                robust_sd(&d) / 70f64.sqrt()
            })
            .collect(),
    )
}

/// Independent values the mesh's contour error counts for in one contour: the error is one
/// smooth pattern along the contour (zero under the indenter and on the support, one sign
/// change between; `docs/calibration.md`, "Contours in the fit"), not an independent error
/// per profile value.
pub const MESH_CONTOUR_DOF: f64 = 4.0;

/// The main curve's contours of `experiment` as terms of the fit: every contour after
/// contact, read as `sampling`, each of its `n` values with the sd
/// `sqrt(s^2 + e^2 n / MESH_CONTOUR_DOF)`: `s` the pixel noise (`options.contour_noise_um`,
/// else [`contour_noise_estimate`] of these contours), independent per value, and `e` the
/// mesh's contour error ([`mesh_contour_error`]) at the curve's depth, one pattern per
/// contour worth [`MESH_CONTOUR_DOF`] independent values. Returns the terms, `s` and `e`.
pub(super) fn contour_terms(
    experiment: &Experiment,
    options: &CalibrationOptions,
    sampling: ContourSampling,
) -> Result<(Vec<ContourTerm>, f64, f64)> {
    let Some(main) = experiment.curves.first() else {
        return Ok((Vec::new(), 0.0, 0.0));
    };
    let kept: Vec<&ObservedContour> = experiment
        .contours
        .iter()
        .filter(|c| c.time_s > 0.0)
        .collect();
    let profiles = kept
        .iter()
        .map(|c| observed_profile(c, sampling))
        .collect::<Result<Vec<_>>>()?;
    let pixel = options
        .contour_noise_um
        .unwrap_or_else(|| contour_noise_estimate(&profiles, sampling));
    let mesh = mesh_contour_error(options.preset_for(main.indenter), main.protocol.depth_um);
    let terms = kept
        .into_iter()
        .zip(profiles)
        .map(|(c, observed)| {
            let n = observed.len() as f64;
            ContourTerm {
                name: c.name.clone(),
                time_s: c.time_s,
                sigma_um: (pixel * pixel + mesh * mesh * n / MESH_CONTOUR_DOF)
                    .sqrt()
                    .max(1e-6),
                observed,
            }
        })
        .collect();
    Ok((terms, pixel, mesh))
}

/// Simulated forces of every curve at `params`, at the curves' own sample times, on the
/// default oocyte.
pub fn simulate_curves(
    experiment: &Experiment,
    params: &BTreeMap<String, f64>,
    options: &CalibrationOptions,
) -> Result<Vec<Vec<f64>>> {
    experiment
        .curves
        .iter()
        .map(|c| simulate_curve(experiment, c, params, options))
        .collect()
}

pub(super) fn relative_error(measured: &[f64], fitted: &[f64]) -> f64 {
    let num: f64 = measured
        .iter()
        .zip(fitted)
        .map(|(m, f)| (f - m).powi(2))
        .sum();
    let den: f64 = measured.iter().map(|m| m * m).sum();
    (num / den.max(1e-300)).sqrt()
}

/// Noise of a force curve from its own samples: the median absolute second difference,
/// `1.4826 MAD(F[i+1] - 2 F[i] + F[i-1]) / sqrt(6)` (robust to the ramp-hold kink; the
/// smooth force contributes little at the sample rates of indentation), floored at 1e-4 of
/// the RMS force.
pub fn noise_estimate(force_nn: &[f64]) -> f64 {
    let rms = (force_nn.iter().map(|f| f * f).sum::<f64>() / force_nn.len().max(1) as f64).sqrt();
    if force_nn.len() < 5 {
        return (1e-2 * rms).max(1e-12);
    }
    let d: Vec<f64> = force_nn
        .windows(3)
        .map(|w| w[2] - 2.0 * w[1] + w[0])
        .collect();
    (robust_sd(&d) / 6f64.sqrt()).max(1e-4 * rms).max(1e-12)
}

/// The standard deviation of normal values read robustly: `1.4826 MAD`.
fn robust_sd(d: &[f64]) -> f64 {
    let m = median(d.to_vec());
    1.4826 * median(d.iter().map(|v| (v - m).abs()).collect())
}

/// One evaluation of the objective.
#[derive(Debug, Clone)]
pub(super) struct Evaluation {
    /// The full residual vector (data, nuisances, prior).
    pub(super) r: Vec<f64>,
    /// Per curve: the model force with the nuisances applied.
    pub(super) fitted: Vec<Vec<f64>>,
    /// Per curve: (scale a, offset b, drift d in nN/s).
    pub(super) nuisance: Vec<(f64, f64, f64)>,
    /// Per curve: the simulated force before the nuisances, at the curve's sample times.
    pub(super) simulated: Vec<Vec<f64>>,
    /// The simulated profiles of the problem's contours (of the main curve).
    pub(super) contours: Vec<Vec<f64>>,
    /// Sum of squared data residuals, and their count.
    pub(super) chi2: f64,
    pub(super) n_data: usize,
}

impl Evaluation {
    pub(super) fn cost(&self) -> f64 {
        norm2(&self.r)
    }
}

/// The MAP problem (see the module docs).
pub(super) struct Problem<'a> {
    pub(super) experiment: &'a Experiment,
    pub(super) options: &'a CalibrationOptions,
    pub(super) space: &'a ParameterSpace,
    /// Per curve: the model's scene template it is simulated from (None: the default
    /// oocyte).
    pub(super) templates: Vec<Option<Scene>>,
    /// Values of every parameter that is not free (fixed, or the surrogate's median).
    pub(super) base: BTreeMap<String, f64>,
    /// Space indices of the free parameters.
    pub(super) free: Vec<usize>,
    /// Curves whose contact time is an unknown (theta after the free parameters).
    pub(super) shifted: Vec<usize>,
    pub(super) prior_mean: DVector<f64>,
    /// `L^-1` of the prior covariance `L L^T`.
    pub(super) prior_whiten: DMatrix<f64>,
    /// Per curve: noise (nN), scale prior sd, offset prior sd (nN).
    pub(super) noise: Vec<f64>,
    pub(super) scale_sd: Vec<f64>,
    pub(super) offset_sd: Vec<f64>,
    /// Per curve: prior sd of the drift left in the cleaned curve, nN/s (0: none;
    /// [`drift_prior_sd`]).
    pub(super) drift_sd: Vec<f64>,
    /// Per curve: prior sd of each shape function's coefficient, nN (0: none).
    pub(super) shape_sd: Vec<f64>,
    /// The fit's coordinates of the free parameters (a point `theta` is in them).
    pub(super) coords: Coordinates,
    /// The main curve's observed contours in the fit (none: the force alone), and how
    /// their profiles are read.
    pub(super) contours: Vec<ContourTerm>,
    pub(super) contour_sampling: ContourSampling,
}

impl<'a> Problem<'a> {
    /// The problem of `experiment`: each curve's noise (from its own second differences),
    /// the scale nuisance's prior (the mesh's force error and the sensor's), the offset's
    /// (the baseline fit's standard error, or a fraction of the peak without an approach),
    /// the drift's ([`drift_prior_sd`]),
    /// the contact shifts of curves whose contact came from the force signal, and the
    /// surrogate `posterior` over the `free` parameters as the prior. `templates`: per
    /// curve, the model's scene it is simulated from (None: the default oocyte).
    pub(super) fn new(
        experiment: &'a Experiment,
        options: &'a CalibrationOptions,
        space: &'a ParameterSpace,
        templates: Vec<Option<Scene>>,
        base: BTreeMap<String, f64>,
        free: Vec<usize>,
        posterior: &Posterior,
    ) -> Self {
        let noise: Vec<f64> = experiment
            .curves
            .iter()
            .map(|c| noise_estimate(&c.force_nn))
            .collect();
        let (prior_mean, prior_whiten) = prior_over(posterior, &free, options.seed);
        // a mesh's error for a curve, by the curve's preset, tip fraction and depth
        let mesh_error = |c: &Curve, error: fn(&str, Indenter, Option<f64>, f64) -> f64| {
            error(
                options.preset_for(c.indenter),
                c.indenter,
                options.tip_fraction_for(c.indenter),
                c.protocol.depth_um,
            )
        };
        let peak = |c: &Curve| c.force_nn.iter().fold(0.0f64, |a, f| a.max(f.abs()));
        Problem {
            experiment,
            options,
            space,
            templates,
            base,
            coords: Coordinates::new(space, &free),
            free,
            shifted: if options.fit_contact {
                experiment
                    .curves
                    .iter()
                    .enumerate()
                    .filter(|(_, c)| c.preprocessing.contact_method == "force signal")
                    .map(|(i, _)| i)
                    .collect()
            } else {
                Vec::new()
            },
            prior_mean,
            prior_whiten,
            scale_sd: experiment
                .curves
                .iter()
                .map(|c| {
                    let e = mesh_error(c, mesh_force_error);
                    (e * e + options.force_scale_error.powi(2)).sqrt()
                })
                .collect(),
            shape_sd: experiment
                .curves
                .iter()
                .map(|c| shape_coefficient_sd(mesh_error(c, mesh_shape_error), peak(c)))
                .collect(),
            offset_sd: experiment
                .curves
                .iter()
                .zip(&noise)
                .map(|(c, &sigma)| {
                    if c.preprocessing.pre_contact_samples >= 3 {
                        (3.0 * c.preprocessing.offset_se_nn).max(0.1 * sigma)
                    } else {
                        OFFSET_PRIOR_NO_APPROACH * peak(c)
                    }
                })
                .collect(),
            drift_sd: experiment
                .curves
                .iter()
                .map(|c| drift_prior_sd(&c.preprocessing, options.drift_prior_per_s * peak(c)))
                .collect(),
            noise: noise.clone(),
            contours: Vec::new(),
            contour_sampling: ContourSampling::Radial,
        }
    }
}

pub(super) fn norm2(r: &[f64]) -> f64 {
    r.iter().map(|v| v * v).sum()
}

impl Problem<'_> {
    pub(super) fn k(&self) -> usize {
        self.free.len()
    }

    /// The rows of the surrogate prior in an evaluation's residual (the `k` before the
    /// contact shifts' priors, which end it).
    pub(super) fn prior_rows(&self, e: &Evaluation) -> std::ops::Range<usize> {
        let end = e.r.len().saturating_sub(self.shifted.len());
        end.saturating_sub(self.k())..end
    }

    /// The objective without the surrogate prior's rows: minus twice the log likelihood
    /// (with the nuisances' and the contact shifts' priors) at `e`, up to a constant.
    pub(super) fn likelihood_cost(&self, e: &Evaluation) -> f64 {
        let prior = self.prior_rows(e);
        e.r.iter()
            .enumerate()
            .filter(|(q, _)| !prior.contains(q))
            .map(|(_, v)| v * v)
            .sum()
    }

    /// The range of a contact shift, entry `j >= k` of a point.
    fn shift_bounds(&self) -> (f64, f64) {
        (-MAX_CONTACT_SHIFT_S, MAX_CONTACT_SHIFT_S)
    }

    /// Moves `theta` (fit coordinates) into the box: each free parameter's `u` into
    /// `[0, 1]`, each contact shift into its range.
    pub(super) fn clamp(&self, theta: &mut [f64]) {
        let k = self.k();
        let w = self.coords.to_w(&self.coords.to_u(theta));
        theta[..k].copy_from_slice(&w[..k]);
        let (lo, hi) = self.shift_bounds();
        for t in theta.iter_mut().skip(k) {
            *t = t.clamp(lo, hi);
        }
    }

    /// The point `u` (normalised parameters, then the contact shifts) in the fit's
    /// coordinates.
    pub(super) fn to_fit(&self, u: &[f64]) -> Vec<f64> {
        self.coords.to_w(u)
    }

    /// The normalised parameters (clamped to the box), then the contact shifts, of the
    /// point `theta` in the fit's coordinates.
    pub(super) fn to_unit(&self, theta: &[f64]) -> Vec<f64> {
        self.coords.to_u(theta)
    }

    /// The parameters (physical units) at `theta` (fit coordinates).
    pub(super) fn params(&self, theta: &[f64]) -> BTreeMap<String, f64> {
        let mut p = self.base.clone();
        for (&i, &u) in self.free.iter().zip(&self.to_unit(theta)) {
            let par = &self.space.parameters()[i];
            p.insert(par.name.clone(), par.from_unit(u.clamp(0.0, 1.0)));
        }
        p
    }

    /// Curve `i`'s model: its template and the space, or None for the default oocyte.
    fn template(&self, i: usize) -> CurveTemplate<'_> {
        self.templates
            .get(i)
            .and_then(Option::as_ref)
            .map(|t| (t, self.space))
    }

    pub(super) fn shift(&self, theta: &[f64], curve: usize) -> f64 {
        self.shifted
            .iter()
            .position(|&j| j == curve)
            .map_or(0.0, |q| theta[self.k() + q])
    }

    /// Simulates every curve at `theta` and eliminates the nuisances.
    pub(super) fn evaluate(&self, theta: &[f64]) -> Result<Evaluation> {
        self.evaluate_reusing(theta, None)
    }

    /// As [`Problem::evaluate`]; with `reuse = Some((at, j))`, `theta` differs from `at`'s
    /// point only in curve `j`'s contact shift, and the other curves' forces are `at`'s.
    fn evaluate_reusing(
        &self,
        theta: &[f64],
        reuse: Option<(&Evaluation, usize)>,
    ) -> Result<Evaluation> {
        let params = self.params(theta);
        let mut r = Vec::new();
        let mut fitted = Vec::new();
        let mut nuisance = Vec::new();
        let mut simulated = Vec::new();
        let (mut chi2, mut n_data) = (0.0, 0);
        let shifts: Vec<f64> = (0..self.experiment.curves.len())
            .map(|i| self.shift(theta, i))
            .collect();
        // the curves' simulations in parallel (a flat + sharp pair's differ in cost, and a
        // batch of evaluations balances better curve by curve)
        let sims: Vec<Result<CurveRun>> = self
            .experiment
            .curves
            .par_iter()
            .enumerate()
            .map(|(i, c)| {
                let e = shifts[i];
                let contours = ContourRequest {
                    terms: if i == 0 { &self.contours } else { &[] },
                    shift: e,
                    sampling: self.contour_sampling,
                };
                if let Some((at, _)) = reuse.filter(|&(_, j)| j != i) {
                    let profiles = if i == 0 {
                        at.contours.clone()
                    } else {
                        Vec::new()
                    };
                    Ok((at.simulated[i].clone(), profiles))
                } else if e == 0.0 {
                    simulate_in(
                        self.template(i),
                        self.experiment,
                        c,
                        &params,
                        self.options,
                        &contours,
                    )
                } else {
                    // contact earlier by e: times from contact + e, depth + rate e
                    let mut shifted = c.clone();
                    shifted.protocol.depth_um += shifted.protocol.rate_um_per_s * e;
                    for t in &mut shifted.time_s {
                        *t += e;
                    }
                    simulate_in(
                        self.template(i),
                        self.experiment,
                        &shifted,
                        &params,
                        self.options,
                        &contours,
                    )
                }
            })
            .collect();
        let mut contours = Vec::new();
        for ((i, c), sim) in self.experiment.curves.iter().enumerate().zip(sims) {
            let (sim, profiles) = sim?;
            if i == 0 {
                contours = profiles;
            }
            let e = shifts[i];
            let w = 1.0 / self.noise[i];
            let phi = if self.shape_sd[i] > 0.0 {
                shape_functions(&c.time_s, &c.protocol, e)
            } else {
                Vec::new()
            };
            let n = Nuisances {
                time_s: &c.time_s,
                scale_sd: self.scale_sd[i],
                offset_sd: self.offset_sd[i],
                drift_sd: self.drift_sd[i],
                shape: &phi,
                shape_sd: self.shape_sd[i],
            };
            let (a, b, d, cs) = n.fit(&sim, &c.force_nn, w);
            let f: Vec<f64> = sim
                .iter()
                .zip(&c.time_s)
                .enumerate()
                .map(|(q, (s, t))| {
                    s * (1.0 + a)
                        + b
                        + d * t
                        + phi.iter().zip(&cs).map(|(p, c)| p[q] * c).sum::<f64>()
                })
                .collect();
            for (fi, mi) in f.iter().zip(&c.force_nn) {
                let v = (fi - mi) * w;
                chi2 += v * v;
                r.push(v);
            }
            n_data += f.len();
            r.push(if self.scale_sd[i] > 0.0 {
                a / self.scale_sd[i]
            } else {
                0.0
            });
            r.push(if self.offset_sd[i] > 0.0 {
                b / self.offset_sd[i]
            } else {
                0.0
            });
            r.push(if self.drift_sd[i] > 0.0 {
                d / self.drift_sd[i]
            } else {
                0.0
            });
            r.extend(cs.iter().map(|c| c / self.shape_sd[i]));
            fitted.push(f);
            nuisance.push((a, b, d));
            simulated.push(sim);
        }
        // the contours' rows: data, before the prior's
        for (term, sim) in self.contours.iter().zip(&contours) {
            for (s, o) in sim.iter().zip(&term.observed) {
                let v = (s - o) / term.sigma_um;
                chi2 += v * v;
                r.push(v);
            }
            n_data += term.observed.len();
        }
        let k = self.k();
        let u = DVector::from_iterator(k, self.to_unit(theta)[..k].iter().copied());
        let z = &self.prior_whiten * (u - &self.prior_mean);
        r.extend(z.iter());
        for q in 0..self.shifted.len() {
            r.push(theta[k + q] / CONTACT_SHIFT_PRIOR_S);
        }
        Ok(Evaluation {
            r,
            fitted,
            nuisance,
            simulated,
            contours,
            chi2,
            n_data,
        })
    }

    pub(super) fn evaluate_many(&self, thetas: &[Vec<f64>]) -> Vec<Result<Evaluation>> {
        thetas.par_iter().map(|t| self.evaluate(t)).collect()
    }

    /// Forward-difference Jacobian columns at `theta` (fit coordinates; evaluation `at`
    /// there), in parallel; steps inwards where a step outwards would leave the box. A
    /// contact shift's column simulates only its own curve.
    pub(super) fn jacobian(&self, theta: &[f64], at: &Evaluation) -> Result<Vec<Vec<f64>>> {
        let pts: Vec<Vec<f64>> = (0..theta.len())
            .map(|j| {
                let h = if j < self.k() {
                    self.options.fd_step
                } else {
                    0.05
                };
                let mut t = theta.to_vec();
                t[j] += h;
                let out = if j < self.k() {
                    !self.coords.inside(&t)
                } else {
                    t[j] > self.shift_bounds().1
                };
                if out {
                    t[j] = theta[j] - h;
                }
                t
            })
            .collect();
        let k = self.k();
        let evals: Vec<Result<Evaluation>> = pts
            .par_iter()
            .enumerate()
            .map(|(j, t)| {
                let reuse = (j >= k).then(|| (at, self.shifted[j - k]));
                self.evaluate_reusing(t, reuse)
            })
            .collect();
        evals
            .into_iter()
            .enumerate()
            .map(|(j, res)| {
                let ej = res?;
                let dt = pts[j][j] - theta[j];
                Ok(ej.r.iter().zip(&at.r).map(|(a, b)| (a - b) / dt).collect())
            })
            .collect()
    }
}

/// Prior sd of the baseline drift left in a cleaned curve, nN/s, from its preprocessing
/// and `instrument`, the sd of an instrument's drift (nN/s; 0 removes the nuisance): a
/// drift measured before contact and subtracted leaves its standard error; one measured but
/// not significant (so not subtracted, [`crate::experiment`]) is still in the curve, and
/// the instrument's prior and the measurement together give it `(1 / instrument^2 + 1 /
/// se^2)^(-1/2)`; without enough samples before contact (no drift fitted) the instrument's
/// prior alone. Read as material, a drift of a few tenths of a percent of the peak over the
/// hold moves the relaxation rates by more than their Laplace intervals claim.
pub fn drift_prior_sd(p: &crate::experiment::Preprocessing, instrument: f64) -> f64 {
    let se = p.drift_se_nn_per_s;
    if instrument.is_nan() || instrument <= 0.0 {
        0.0
    } else if se.is_nan() || se <= 0.0 {
        instrument
    } else if p.drift_significant {
        se
    } else {
        (instrument.powi(-2) + se.powi(-2)).powf(-0.5)
    }
}

/// The nuisances of one curve and their Gaussian priors (an sd of 0 removes a nuisance):
/// the model is `G = F (1 + a) + b + d t + sum_m c_m phi_m` (simulated `F` at the sample
/// times `t`, shape functions `phi`).
pub(super) struct Nuisances<'a> {
    pub(super) time_s: &'a [f64],
    pub(super) scale_sd: f64,
    pub(super) offset_sd: f64,
    pub(super) drift_sd: f64,
    pub(super) shape: &'a [Vec<f64>],
    pub(super) shape_sd: f64,
}

impl Nuisances<'_> {
    /// The scale `a`, offset `b`, drift `d` and shape coefficients `c` that minimise `sum
    /// w^2 (G - M)^2 + a^2 / sa^2 + b^2 / sb^2 + d^2 / sd^2 + sum_m c_m^2 / sc^2` over the
    /// samples (measured `M`), in closed form.
    pub(super) fn fit(&self, sim: &[f64], meas: &[f64], w: f64) -> (f64, f64, f64, Vec<f64>) {
        // columns, each with its Gaussian prior, the ones without one left out
        let n = sim.len();
        let ones = vec![1.0; n];
        let mut cols: Vec<(&[f64], f64, usize)> = Vec::new();
        if self.scale_sd > 0.0 {
            cols.push((sim, self.scale_sd, 0));
        }
        if self.offset_sd > 0.0 {
            cols.push((&ones, self.offset_sd, 1));
        }
        if self.drift_sd > 0.0 {
            cols.push((self.time_s, self.drift_sd, 2));
        }
        if self.shape_sd > 0.0 {
            for (m, phi) in self.shape.iter().enumerate() {
                cols.push((phi, self.shape_sd, 3 + m));
            }
        }
        let mut out = (0.0, 0.0, 0.0, vec![0.0; self.shape.len()]);
        let q = cols.len();
        if q == 0 {
            return out;
        }
        let w2 = w * w;
        let mut a = DMatrix::<f64>::zeros(q, q);
        let mut g = DVector::<f64>::zeros(q);
        for (i, (ci, si, _)) in cols.iter().enumerate() {
            g[i] = -w2
                * ci.iter()
                    .zip(sim.iter().zip(meas))
                    .map(|(c, (f, m))| c * (f - m))
                    .sum::<f64>();
            for (j, (cj, _, _)) in cols.iter().enumerate().take(i + 1) {
                let v = w2 * ci.iter().zip(cj.iter()).map(|(x, y)| x * y).sum::<f64>();
                a[(i, j)] = v;
                a[(j, i)] = v;
            }
            a[(i, i)] += 1.0 / (si * si);
        }
        let Some(x) = a.cholesky().map(|c| c.solve(&g)) else {
            return out;
        };
        for (i, (_, _, slot)) in cols.iter().enumerate() {
            match slot {
                0 => out.0 = x[i],
                1 => out.1 = x[i],
                2 => out.2 = x[i],
                m => out.3[m - 3] = x[i],
            }
        }
        out
    }
}

/// The scale, offset and shape coefficients of a curve without a drift nuisance
/// ([`Nuisances::fit`] with `drift_sd` 0), for the tests.
#[cfg(test)]
pub(super) fn nuisances(
    sim: &[f64],
    meas: &[f64],
    w: f64,
    sa: f64,
    sb: f64,
    shape: &[Vec<f64>],
    sc: f64,
) -> (f64, f64, Vec<f64>) {
    let n = Nuisances {
        time_s: &[],
        scale_sd: sa,
        offset_sd: sb,
        drift_sd: 0.0,
        shape,
        shape_sd: sc,
    };
    let (a, b, _, c) = n.fit(sim, meas, w);
    (a, b, c)
}

/// Prior sd of each shape function's coefficient for a pointwise discrepancy of `e` times
/// `peak`: hats on knots h apart have a mean square of 2/3, so the coefficient's sd is
/// `e peak / sqrt(2/3)`.
pub fn shape_coefficient_sd(e: f64, peak: f64) -> f64 {
    e * peak / (2.0f64 / 3.0).sqrt()
}

/// Spacing of the ramp's shape functions ([`shape_functions`]), um of depth.
pub const SHAPE_KNOT_SPACING_UM: f64 = 1.0;

/// The shape functions of the mesh's discrepancy at the sample times `time_s` (from
/// contact) of a curve indented by `protocol`, contact earlier by `shift` s: hats in depth with knots every [`SHAPE_KNOT_SPACING_UM`] (at least one) up to
/// the ramp's depth (their count from the curve's own depth, `protocol.depth_um`), zero on
/// the hold. A coarse mesh's force wiggles along the ramp as the
/// contact's edge crosses element nodes, by a pattern that moves with the material; the
/// hats let the fit absorb it, within its measured size ([`super::mesh_shape_error`]),
/// instead of reading it as material.
pub fn shape_functions(time_s: &[f64], p: &ProtocolSpec, shift: f64) -> Vec<Vec<f64>> {
    // the count from the curve's own depth (the residual's length must not change with
    // the shift); the ramp from the true contact is deeper by rate * shift
    let m = ((p.depth_um / SHAPE_KNOT_SPACING_UM).round() as usize).max(1);
    let rate = p.rate_um_per_s.max(1e-12);
    let depth = (p.depth_um + rate * shift).max(1e-12);
    let h = depth / m as f64;
    let t_end = depth / rate;
    (1..=m)
        .map(|k| {
            let knot = k as f64 * h;
            time_s
                .iter()
                .map(|&t| {
                    let t = t + shift;
                    if t > t_end + 1e-9 || t < 0.0 {
                        0.0
                    } else {
                        (1.0 - (rate * t - knot).abs() / h).max(0.0)
                    }
                })
                .collect()
        })
        .collect()
}

pub(super) fn total_relative_error(experiment: &Experiment, fitted: &[Vec<f64>]) -> f64 {
    let (mut num, mut den) = (0.0, 0.0);
    for (c, f) in experiment.curves.iter().zip(fitted) {
        num += c
            .force_nn
            .iter()
            .zip(f)
            .map(|(m, f)| (f - m).powi(2))
            .sum::<f64>();
        den += c.force_nn.iter().map(|m| m * m).sum::<f64>();
    }
    (num / den.max(1e-300)).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;
    use surrogate::rng::Rng;

    #[test]
    fn nuisances_recover_scale_and_offset() {
        let sim: Vec<f64> = (0..50).map(|i| f64::from(i) * 2.0).collect();
        let meas: Vec<f64> = sim.iter().map(|f| f * 1.02 + 0.7).collect();
        // weak priors: the exact values
        let (a, b, _) = nuisances(&sim, &meas, 1.0, 1e3, 1e3, &[], 0.0);
        approx::assert_relative_eq!(a, 0.02, epsilon = 1e-6);
        approx::assert_relative_eq!(b, 0.7, epsilon = 1e-4);
        // no nuisances
        assert_eq!(
            nuisances(&sim, &meas, 1.0, 0.0, 0.0, &[], 0.0),
            (0.0, 0.0, vec![])
        );
        // a tight scale prior shrinks a towards 0
        let (a, _, _) = nuisances(&sim, &meas, 1.0, 1e-6, 1e3, &[], 0.0);
        assert!(a.abs() < 1e-6);
    }

    #[test]
    fn the_drift_nuisance_recovers_a_linear_baseline() {
        let t: Vec<f64> = (0..60).map(|i| f64::from(i) * 0.5).collect();
        let sim: Vec<f64> = t.iter().map(|t| 100.0 * (1.0 - (-t / 3.0).exp())).collect();
        let meas: Vec<f64> = sim
            .iter()
            .zip(&t)
            .map(|(f, t)| f * 1.01 + 0.4 - 0.05 * t)
            .collect();
        let n = Nuisances {
            time_s: &t,
            scale_sd: 1e3,
            offset_sd: 1e3,
            drift_sd: 1e3,
            shape: &[],
            shape_sd: 0.0,
        };
        let (a, b, d, _) = n.fit(&sim, &meas, 1.0);
        approx::assert_relative_eq!(a, 0.01, epsilon = 1e-6);
        approx::assert_relative_eq!(b, 0.4, epsilon = 1e-5);
        approx::assert_relative_eq!(d, -0.05, epsilon = 1e-7);
        // a tight drift prior holds it at 0 and leaves the others to absorb what they can
        let (_, _, d0, _) = Nuisances {
            drift_sd: 1e-9,
            ..n
        }
        .fit(&sim, &meas, 1.0);
        assert!(d0.abs() < 1e-6, "{d0}");
        // a lone drift column whose data information (sum t^2 = 16) equals its prior's
        // (1 / 0.25^2) is shrunk to half the data's drift (1 nN/s)
        let tt: Vec<f64> = vec![2.0; 4]; // sum t^2 = 16
        let zero = vec![0.0; 4];
        let obs = vec![2.0; 4]; // a drift of 1 nN/s
        let (_, _, dh, _) = Nuisances {
            time_s: &tt,
            scale_sd: 0.0,
            offset_sd: 0.0,
            drift_sd: 0.25,
            shape: &[],
            shape_sd: 0.0,
        }
        .fit(&zero, &obs, 1.0);
        approx::assert_relative_eq!(dh, 0.5, epsilon = 1e-12);
    }

    #[test]
    fn the_drift_prior_weighs_what_the_approach_measured() {
        let mut p = crate::experiment::Preprocessing {
            rows: 100,
            pre_contact_samples: 0,
            contact_time_s: 0.0,
            contact_position_um: 0.0,
            contact_method: "first row".into(),
            baseline_offset_nn: 0.0,
            drift_nn_per_s: 0.0,
            noise_nn: 0.0,
            offset_se_nn: 0.0,
            drift_se_nn_per_s: 0.0,
            drift_significant: false,
            notes: Vec::new(),
        };
        // nothing measured: the instrument's
        assert_eq!(drift_prior_sd(&p, 0.06), 0.06);
        assert_eq!(drift_prior_sd(&p, 0.0), 0.0);
        // measured, not significant, still in the curve: the two combined
        p.pre_contact_samples = 12;
        p.drift_se_nn_per_s = 0.08;
        approx::assert_relative_eq!(drift_prior_sd(&p, 0.06), 0.048, epsilon = 1e-12);
        // measured and subtracted: its standard error
        p.drift_significant = true;
        assert_eq!(drift_prior_sd(&p, 0.06), 0.08);
        // no instrument prior: no nuisance at all
        assert_eq!(drift_prior_sd(&p, 0.0), 0.0);
    }

    /// A ramp to `depth_um` at `rate` and `n` samples every 0.5 s from contact.
    fn ramp_and_samples(depth_um: f64, rate: f64, n: u32) -> (ProtocolSpec, Vec<f64>) {
        let p = ProtocolSpec {
            depth_um,
            rate_um_per_s: rate,
            hold_s: 40.0,
            sample_dt_s: 0.5,
        };
        (p, (1..=n).map(|i| f64::from(i) * 0.5).collect())
    }

    /// The ramp's hats sum to one from the first knot to the ramp's end (to `d / h` before
    /// the first knot: no hat at zero depth), vanish on the hold, and move with a contact
    /// shift.
    #[test]
    fn shape_functions_partition_the_ramp() {
        let (p, t) = ramp_and_samples(9.6, 1.2, 60);
        let phi = shape_functions(&t, &p, 0.0);
        assert_eq!(phi.len(), 10); // 9.6 um / 1 um, rounded
        let h = 0.96;
        for (q, &tq) in t.iter().enumerate() {
            let sum: f64 = phi.iter().map(|f| f[q]).sum();
            let d = 1.2 * tq;
            let expected = if tq > 8.0 + 1e-9 {
                0.0
            } else {
                (d / h).min(1.0)
            };
            assert!(
                (sum - expected).abs() < 1e-12,
                "t {tq}: {sum} vs {expected}"
            );
        }
        // the last hat peaks at the end of the ramp (t = 8 s, sample 15)
        assert!((phi[9][15] - 1.0).abs() < 1e-12);
        // contact 0.5 s earlier: the ramp 0.6 um deeper from the true contact, its end at
        // the same sample, the same count of hats
        let shifted = shape_functions(&t, &p, 0.5);
        assert_eq!(shifted.len(), 10);
        assert!((shifted[9][15] - 1.0).abs() < 1e-12);
        assert_eq!(shifted[9][16], 0.0);
        // 1.2 um deep at 0.5 s: the first hat (knot 1.02 um) at 1 - 0.18 / 1.02
        assert!((shifted[0][0] - (1.0 - 0.18 / 1.02)).abs() < 1e-12);
    }

    /// With weak priors the nuisances recover a scale, an offset and a wiggle on the ramp
    /// made of the hats exactly; a tight shape prior leaves the wiggle in the residual.
    #[test]
    fn nuisances_recover_a_ramp_wiggle() {
        let (p, t) = ramp_and_samples(10.0, 1.0, 100);
        let sim: Vec<f64> = t
            .iter()
            .map(|&x| {
                if x < 10.0 {
                    20.0 * x
                } else {
                    150.0 + 50.0 * (-(x - 10.0) / 5.0).exp()
                }
            })
            .collect();
        let phi = shape_functions(&t, &p, 0.0);
        let wiggle: Vec<f64> = (0..phi.len())
            .map(|m| if m % 2 == 0 { 0.8 } else { -0.6 })
            .collect();
        let meas: Vec<f64> = (0..t.len())
            .map(|q| {
                sim[q] * 0.99 - 1.5 + phi.iter().zip(&wiggle).map(|(f, c)| f[q] * c).sum::<f64>()
            })
            .collect();
        let (a, b, c) = nuisances(&sim, &meas, 1.0, 1e3, 1e3, &phi, 1e3);
        approx::assert_relative_eq!(a, -0.01, epsilon = 1e-6);
        approx::assert_relative_eq!(b, -1.5, epsilon = 1e-4);
        for (got, want) in c.iter().zip(&wiggle) {
            approx::assert_relative_eq!(got, want, epsilon = 1e-4);
        }
        let (_, _, tight) = nuisances(&sim, &meas, 1.0, 1e3, 1e3, &phi, 1e-6);
        assert!(tight.iter().all(|c| c.abs() < 1e-6), "{tight:?}");
    }

    /// The radial profile of a cell of radius 75 um pressed flat at z = 60 um (r = 60 / cos
    /// theta up to the flat's edge, 75 beyond), 64 rays over pi.
    fn pressed_profile() -> Vec<f64> {
        (0..64)
            .map(|i| {
                let theta = f64::from(i) * std::f64::consts::PI / 63.0;
                let flat = 60.0 / theta.cos();
                if theta.cos() > 0.0 && flat < 75.0 {
                    flat
                } else {
                    75.0
                }
            })
            .collect()
    }

    /// The fourth differences read the white noise of profiles, not their shape: a pressed
    /// cell without noise reads as nearly none, with 0.3 um of noise as 0.3 um within the
    /// estimator's spread; an arc-length profile's r and z are read apart.
    #[test]
    fn contour_noise_estimate_reads_noise_not_shape() {
        let clean = vec![pressed_profile(); 6];
        let s0 = contour_noise_estimate(&clean, ContourSampling::Radial);
        assert!(s0 < 0.01, "{s0}");
        let mut rng = Rng::new(3);
        let noisy: Vec<Vec<f64>> = clean
            .iter()
            .map(|p| p.iter().map(|v| v + 0.3 * rng.normal()).collect())
            .collect();
        let s = contour_noise_estimate(&noisy, ContourSampling::Radial);
        assert!((s / 0.3 - 1.0).abs() < 0.2, "{s}");
        // r, z interleaved: a circle's points with noise
        let arc: Vec<Vec<f64>> = (0..4)
            .map(|_| {
                (0..64)
                    .flat_map(|i| {
                        let t = f64::from(i) * std::f64::consts::PI / 63.0;
                        [
                            75.0 * t.sin() + 0.2 * rng.normal(),
                            75.0 * t.cos() + 0.2 * rng.normal(),
                        ]
                    })
                    .collect()
            })
            .collect();
        let s = contour_noise_estimate(&arc, ContourSampling::ArcLength);
        assert!((s / 0.2 - 1.0).abs() < 0.2, "{s}");
        // too short to read: none
        assert_eq!(
            contour_noise_estimate(&[vec![1.0; 7]], ContourSampling::Radial),
            0.0
        );
    }

    #[test]
    fn noise_estimate_of_white_noise_on_a_smooth_curve() {
        // 8 curves of 1000 samples: the estimator's spread is about 4 % per curve
        let mut sum = 0.0;
        for seed in 0..8 {
            let mut rng = Rng::new(seed);
            let f: Vec<f64> = (0..1000)
                .map(|i| {
                    let t = f64::from(i) * 0.5;
                    200.0 * (1.0 - (-t / 20.0).exp()) + 2.0 * rng.normal()
                })
                .collect();
            sum += noise_estimate(&f) / 8.0;
        }
        assert!((sum / 2.0 - 1.0).abs() < 0.04, "{sum}");
    }
}
