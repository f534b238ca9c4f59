//! Calibration of an [`Experiment`]: the surrogate network's estimate, refined by
//! Levenberg-Marquardt on the finite element model.
//!
//! 1. Surrogate: the model's force histories (e.g. `flat:fast`) are read from the
//!    experiment's cleaned curves; the estimate comes with the network's calibrated 90 %
//!    interval and the model's identifiability verdict per parameter.
//! 2. Refinement: weighted least squares on `ln p` of the refined parameters (by default the
//!    identifiable ones; the others stay at the surrogate estimate), every curve of the
//!    experiment simulated on its own indenter (flat and sharp jointly), each curve's residual
//!    divided by its RMS force and the square root of its sample count (so each curve weighs
//!    the same). The Jacobian is computed by forward differences, all columns in parallel
//!    (rayon, one simulation per core), once at the start and again whenever the secant
//!    (Broyden) update stops giving progress; each iteration tries two damping factors in
//!    parallel. Parameters stay inside the model's space. The fit stops when an accepted
//!    step improves the relative RMS error by less than `tolerance` (relative), when the step
//!    is below 1e-4 in `ln p`, or at the simulation budget.
//! 3. Covariance of `ln p`: `s^2 (J^T J)^-1` with the final Jacobian and the residual
//!    variance `s^2 = |r|^2 / (n - k)`; reported as a relative standard deviation and a 90 %
//!    interval beside the surrogate's.

use std::collections::BTreeMap;
use std::path::Path;
use std::time::Instant;

use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use surrogate::{ForceHistory, ParameterPoint, SampleOutputs, TrainedModel};

use crate::dataset::apply;
use crate::error::{Error, Result, invalid};
use crate::experiment::{Curve, Experiment, Indenter, interp, solve_dense};
use crate::scene::{GeometrySpec, ProtocolSpec, Scene};
use crate::simulate::{SimulationOptions, simulate};

/// Largest contact-time correction of [`CalibrationOptions::fit_contact`], s.
pub const MAX_CONTACT_SHIFT_S: f64 = 0.5;

/// Two-sided 90 % standard normal quantile.
const Z90: f64 = 1.644_853_626_951_472_2;

/// Options of [`calibrate`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CalibrationOptions {
    /// Mesh preset of the finite element model: `"fast"` (default), `"balanced"`, `"reference"`.
    pub mesh_preset: String,
    /// Skip the finite element refinement (the fitted curve is still simulated once unless
    /// `simulate_surrogate_only` is false).
    pub surrogate_only: bool,
    /// With `surrogate_only`, simulate the surrogate estimate to report its curve and error.
    pub simulate_surrogate_only: bool,
    /// Parameters to refine (None: the model's identifiable ones, minus `fixed`).
    pub refine: Option<Vec<String>>,
    /// Parameters known beforehand, name -> value (DESIGN.md units): they replace the
    /// surrogate's estimate and are never refined.
    pub fixed: BTreeMap<String, f64>,
    /// Stop when an accepted step improves the relative RMS error by less than this fraction.
    pub tolerance: f64,
    /// Stop below this relative RMS error (0: never early).
    pub target_relative_error: f64,
    /// Stop once the relative RMS error is within this factor of the noise floor (the
    /// pre-contact noise over the RMS force, combined over the curves; 0: never, the
    /// default). Faster, but measured to stop far from the minimum in parameter terms
    /// (1.1 x the floor is ~20 % above the minimum cost): use it for a quick look only.
    pub noise_floor_factor: f64,
    /// Largest number of simulations of the refinement (all curves of one parameter point
    /// count as one).
    pub max_simulations: usize,
    /// Refine the contact time of curves whose contact was found from the force signal as
    /// one more least-squares unknown (within +-[`MAX_CONTACT_SHIFT_S`]; default true).
    pub fit_contact: bool,
    /// Forward-difference step in `ln p`.
    pub fd_step: f64,
    /// Simulation time step / sample interval of the finite element model, s (rounded so
    /// that the end of the ramp is a sample). Default 1 s: on the default flat oocyte (fast
    /// mesh) its force differs from a 0.25 s run by 0.1 % RMS (interpolated; max 1.1 nN of
    /// 223 nN), at about half the cost of 0.5 s (0.03 % RMS).
    pub sample_dt_s: f64,
}

impl Default for CalibrationOptions {
    fn default() -> Self {
        CalibrationOptions {
            mesh_preset: "fast".into(),
            surrogate_only: false,
            simulate_surrogate_only: true,
            refine: None,
            fixed: BTreeMap::new(),
            tolerance: 1e-3,
            target_relative_error: 0.0,
            noise_floor_factor: 0.0,
            max_simulations: 30,
            fit_contact: true,
            fd_step: 0.02,
            sample_dt_s: 1.0,
        }
    }
}

/// Uncertainty of one parameter.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Uncertainty {
    /// The surrogate's estimate (its mean), DESIGN.md units.
    pub surrogate_estimate: f64,
    /// The surrogate's calibrated 90 % interval.
    pub surrogate_lower90: f64,
    /// See `surrogate_lower90`.
    pub surrogate_upper90: f64,
    /// Standard deviation of `ln p` from the local Jacobian (~ relative standard deviation);
    /// None for parameters not refined.
    pub fe_std_relative: Option<f64>,
    /// 90 % interval from the local covariance, `p exp(-+1.645 sd)`.
    pub fe_lower90: Option<f64>,
    /// See `fe_lower90`.
    pub fe_upper90: Option<f64>,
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
    /// Simulated force at the fitted parameters, nN (empty if not simulated).
    pub fitted_nn: Vec<f64>,
    /// Relative RMS error of this curve (|fitted - measured| / |measured|, RMS).
    pub relative_error: f64,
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
    /// Why the refinement stopped.
    pub stop_reason: String,
}

/// The result of [`calibrate`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Calibration {
    /// The experiment's name.
    pub experiment: String,
    /// Fitted parameters, name -> value (DESIGN.md units).
    pub parameters: BTreeMap<String, f64>,
    /// Units of the parameters.
    pub units: BTreeMap<String, String>,
    /// Uncertainty per parameter, surrogate and local covariance.
    pub uncertainty: BTreeMap<String, Uncertainty>,
    /// The model's identifiability verdict per parameter.
    pub identifiable: BTreeMap<String, bool>,
    /// Parameters refined by the finite element fit (the others: the surrogate estimate).
    pub refined: Vec<String>,
    /// Parameters fixed beforehand (given, not estimated).
    pub fixed: BTreeMap<String, f64>,
    /// Relative RMS error of the fitted force, all curves: sqrt(sum r^2 / sum F^2).
    pub relative_error: f64,
    /// Correlation matrix of the refined `ln p` (order of `refined`).
    pub correlation: Vec<Vec<f64>>,
    /// Known parameters (synthetic experiments).
    pub truth: Option<BTreeMap<String, f64>>,
    /// Fitted curves.
    pub curves: Vec<FittedCurve>,
    /// What was done to the data, per curve.
    pub preprocessing: Vec<crate::experiment::Preprocessing>,
    /// Counters and timings.
    pub diagnostics: Diagnostics,
    /// Sentences for the report (what stayed fixed, warnings).
    pub notes: Vec<String>,
}

/// The surrogate's inputs from the experiment: every history the model reads, the curve of
/// its indenter with the contact point (0, 0) prepended.
pub fn surrogate_inputs(model: &TrainedModel, experiment: &Experiment) -> Result<SampleOutputs> {
    let mut out = SampleOutputs::default();
    for h in &model.card().inputs.histories {
        let ind = match h.name.split(':').next() {
            Some("flat") => Indenter::Flat,
            Some("sharp") => Indenter::Sharp,
            _ => {
                return Err(invalid(
                    "model.inputs",
                    &h.name,
                    "the model reads a history that is neither flat nor sharp: use a model trained on the flat/sharp templates",
                ));
            }
        };
        let c = experiment.curve(ind).ok_or_else(|| {
            invalid(
                "experiment",
                &experiment.name,
                format!(
                    "the model needs a {} curve (history `{}`): give it (sidecar key `sharp`, or --sharp)",
                    ind.name(),
                    h.name
                ),
            )
        })?;
        let mut time_s = vec![0.0];
        let mut force_nn = vec![0.0];
        time_s.extend_from_slice(&c.time_s);
        force_nn.extend_from_slice(&c.force_nn);
        // a record that stops up to 2 % short of the model's span: hold the mean of its
        // last second (the force is nearly flat late in the hold)
        let last = time_s[time_s.len() - 1];
        if last < h.t_end_s && last >= h.t_end_s - 0.02 * (h.t_end_s - h.t_start_s) {
            let tail: Vec<f64> = c
                .time_s
                .iter()
                .zip(&c.force_nn)
                .filter(|(t, _)| **t >= last - 1.0)
                .map(|(_, f)| *f)
                .collect();
            time_s.push(h.t_end_s);
            force_nn.push(tail.iter().sum::<f64>() / tail.len().max(1) as f64);
        }
        out.histories
            .insert(h.name.clone(), ForceHistory { time_s, force_nn });
    }
    Ok(out)
}

/// The scene that simulates `curve` of `experiment` at `params`.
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
    scene.mesh.preset = Some(options.mesh_preset.clone());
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
    let point = ParameterPoint {
        id: 0,
        values: params.clone(),
    };
    let scene = apply(&scene, &point).map_err(|e| invalid("parameters", "(point)", e))?;
    scene.validate()?;
    Ok(scene)
}

/// Simulated force of one curve at `params`, at its own sample times.
pub fn simulate_curve(
    experiment: &Experiment,
    curve: &Curve,
    params: &BTreeMap<String, f64>,
    options: &CalibrationOptions,
) -> Result<Vec<f64>> {
    let scene = curve_scene(experiment, curve, params, options)?;
    let r = simulate(&scene, &SimulationOptions::default())?;
    let t: Vec<f64> = r.force.iter().map(|f| f.time_s).collect();
    let f: Vec<f64> = r.force.iter().map(|f| f.force_nn).collect();
    Ok(curve.time_s.iter().map(|&ti| interp(&t, &f, ti)).collect())
}

/// Simulated forces of every curve at `params`, at the curves' own sample times.
pub fn simulate_curves(
    experiment: &Experiment,
    params: &BTreeMap<String, f64>,
    options: &CalibrationOptions,
) -> Result<Vec<Vec<f64>>> {
    experiment
        .curves
        .iter()
        .map(|c| {
            let scene = curve_scene(experiment, c, params, options)?;
            let r = simulate(&scene, &SimulationOptions::default())?;
            let t: Vec<f64> = r.force.iter().map(|f| f.time_s).collect();
            let f: Vec<f64> = r.force.iter().map(|f| f.force_nn).collect();
            Ok(c.time_s.iter().map(|&ti| interp(&t, &f, ti)).collect())
        })
        .collect()
}

fn relative_error(measured: &[f64], fitted: &[f64]) -> f64 {
    let num: f64 = measured
        .iter()
        .zip(fitted)
        .map(|(m, f)| (f - m).powi(2))
        .sum();
    let den: f64 = measured.iter().map(|m| m * m).sum();
    (num / den.max(1e-300)).sqrt()
}

/// Weighted residuals and the simulated curves at one point.
type Evaluation = (Vec<f64>, Vec<Vec<f64>>);

/// The least-squares problem over `ln p` of the refined parameters.
struct Problem<'a> {
    experiment: &'a Experiment,
    options: &'a CalibrationOptions,
    base: BTreeMap<String, f64>,
    names: Vec<String>,
    lo: Vec<f64>,
    hi: Vec<f64>,
    /// per curve: 1 / (rms force * sqrt(n))
    weights: Vec<f64>,
    /// curves whose contact time is refined (theta after the parameters: the shift, s)
    shifted: Vec<usize>,
}

impl Problem<'_> {
    fn params(&self, theta: &[f64]) -> BTreeMap<String, f64> {
        let mut p = self.base.clone();
        for (n, &t) in self.names.iter().zip(theta) {
            p.insert(n.clone(), t.exp());
        }
        p
    }

    fn clamp(&self, theta: &mut [f64]) {
        for ((t, &lo), &hi) in theta.iter_mut().zip(&self.lo).zip(&self.hi) {
            *t = t.clamp(lo, hi);
        }
    }

    /// Weighted residual vector and the simulated curves.
    fn residual(&self, theta: &[f64]) -> Result<Evaluation> {
        let params = self.params(theta);
        let sims = self
            .experiment
            .curves
            .iter()
            .enumerate()
            .map(|(i, c)| {
                let e = self
                    .shifted
                    .iter()
                    .position(|&j| j == i)
                    .map_or(0.0, |q| theta[self.names.len() + q]);
                if e == 0.0 {
                    return simulate_curve(self.experiment, c, &params, self.options);
                }
                // contact earlier by e: times from contact + e, depth + rate e
                let mut shifted = c.clone();
                shifted.protocol.depth_um += shifted.protocol.rate_um_per_s * e;
                for t in &mut shifted.time_s {
                    *t += e;
                }
                simulate_curve(self.experiment, &shifted, &params, self.options)
            })
            .collect::<Result<Vec<_>>>()?;
        let mut r = Vec::new();
        for ((c, s), w) in self.experiment.curves.iter().zip(&sims).zip(&self.weights) {
            r.extend(c.force_nn.iter().zip(s).map(|(m, f)| (f - m) * w));
        }
        Ok((r, sims))
    }

    /// Residuals at many points, in parallel.
    fn residuals(&self, thetas: &[Vec<f64>]) -> Vec<Result<Evaluation>> {
        thetas.par_iter().map(|t| self.residual(t)).collect()
    }
}

fn norm2(r: &[f64]) -> f64 {
    r.iter().map(|v| v * v).sum()
}

/// Forward-difference Jacobian columns at `theta` (residual `r` there), all in parallel;
/// steps inwards at an upper bound.
fn fd_jacobian(problem: &Problem, theta: &[f64], r: &[f64], h: f64) -> Result<Vec<Vec<f64>>> {
    let pts: Vec<Vec<f64>> = (0..theta.len())
        .map(|j| {
            let mut t = theta.to_vec();
            t[j] += if t[j] + h > problem.hi[j] { -h } else { h };
            t
        })
        .collect();
    problem
        .residuals(&pts)
        .into_iter()
        .enumerate()
        .map(|(j, res)| {
            let (rj, _) = res?;
            let dt = pts[j][j] - theta[j];
            Ok(rj.iter().zip(r).map(|(a, b)| (a - b) / dt).collect())
        })
        .collect()
}

/// Solves (J^T J + lambda diag(J^T J)) delta = -J^T r; J as columns.
fn lm_step(jac: &[Vec<f64>], r: &[f64], lambda: f64) -> Option<Vec<f64>> {
    let k = jac.len();
    let mut a = vec![vec![0.0; k]; k];
    let mut g = vec![0.0; k];
    for i in 0..k {
        g[i] = -jac[i].iter().zip(r).map(|(a, b)| a * b).sum::<f64>();
        for j in 0..k {
            a[i][j] = jac[i].iter().zip(&jac[j]).map(|(a, b)| a * b).sum();
        }
    }
    for (i, row) in a.iter_mut().enumerate() {
        let d = row[i].max(1e-12);
        row[i] += lambda * d;
    }
    solve_dense(a, g)
}

/// Broyden's rank-one secant update of the column Jacobian for the step `s` that changed
/// the residual by `y`.
fn broyden(jac: &mut [Vec<f64>], s: &[f64], y: &[f64]) {
    let ss = norm2(s);
    if ss <= 0.0 {
        return;
    }
    let js: Vec<f64> = (0..y.len())
        .map(|i| jac.iter().zip(s).map(|(c, sj)| c[i] * sj).sum())
        .collect();
    for (j, col) in jac.iter_mut().enumerate() {
        for i in 0..y.len() {
            col[i] += (y[i] - js[i]) * s[j] / ss;
        }
    }
}

/// Inverse of a small symmetric positive definite matrix (None if singular).
fn inverse(a: &[Vec<f64>]) -> Option<Vec<Vec<f64>>> {
    let k = a.len();
    let mut cols = Vec::with_capacity(k);
    for j in 0..k {
        let mut e = vec![0.0; k];
        e[j] = 1.0;
        cols.push(solve_dense(a.to_vec(), e)?);
    }
    Some(
        (0..k)
            .map(|i| (0..k).map(|j| cols[j][i]).collect())
            .collect(),
    )
}

/// Calibrates `experiment` with `model` (see the module docs).
pub fn calibrate(
    experiment: &Experiment,
    model: &TrainedModel,
    options: &CalibrationOptions,
) -> Result<Calibration> {
    let mut notes = Vec::new();
    let card = model.card();
    let space = &card.space;
    // 1. surrogate
    let t0 = Instant::now();
    let inputs = surrogate_inputs(model, experiment)?;
    let pred = model.predict(&inputs).map_err(|e| {
        invalid(
            "experiment",
            &experiment.name,
            format!("the surrogate cannot read this experiment: {e}"),
        )
    })?;
    let surrogate_seconds = t0.elapsed().as_secs_f64();
    let default_geom = crate::experiment::Geometry::default();
    if (experiment.geometry.radius_um / default_geom.radius_um - 1.0).abs() > 0.02
        || (experiment.geometry.zona_thickness_um / default_geom.zona_thickness_um - 1.0).abs()
            > 0.02
    {
        notes.push(format!(
            "geometry R = {:.1} um, zona {:.1} um differs from the model's training oocyte (75, 15 um): the surrogate estimate is only a starting point",
            experiment.geometry.radius_um, experiment.geometry.zona_thickness_um
        ));
    }
    for c in &experiment.curves {
        let p = c.protocol;
        if (p.depth_um / 10.0 - 1.0).abs() > 0.03
            || (p.rate_um_per_s - 1.0).abs() > 0.03
            || p.hold_s < 49.0
        {
            notes.push(format!(
                "{} protocol ({:.2} um at {:.3} um/s, hold {:.1} s) differs from the model's training protocol (10 um at 1 um/s, 50 s hold): the surrogate estimate is only a starting point",
                c.indenter.name(),
                p.depth_um,
                p.rate_um_per_s,
                p.hold_s
            ));
        }
    }
    let names = space.names();
    let mut base = BTreeMap::new();
    let mut uncertainty = BTreeMap::new();
    let mut identifiable = BTreeMap::new();
    let mut units = BTreeMap::new();
    for (i, n) in names.iter().enumerate() {
        base.insert(n.clone(), pred.mean[i]);
        identifiable.insert(n.clone(), pred.identifiable[i]);
        units.insert(n.clone(), space.parameters()[i].unit.clone());
        uncertainty.insert(
            n.clone(),
            Uncertainty {
                surrogate_estimate: pred.mean[i],
                surrogate_lower90: pred.lower[i],
                surrogate_upper90: pred.upper[i],
                fe_std_relative: None,
                fe_lower90: None,
                fe_upper90: None,
            },
        );
    }
    for (n, &v) in &options.fixed {
        let i = space.index_of(n).map_err(|_| {
            invalid(
                "fixed",
                n,
                format!("not a parameter of the model (known: {})", names.join(", ")),
            )
        })?;
        let par = &space.parameters()[i];
        if !(v.is_finite() && v > 0.0) {
            return Err(invalid(&format!("fixed.{n}"), v, "a positive value"));
        }
        if options.refine.as_ref().is_some_and(|r| r.contains(n)) {
            return Err(invalid(
                &format!("fixed.{n}"),
                v,
                "a parameter cannot be both fixed and refined",
            ));
        }
        if v < par.low || v > par.high {
            notes.push(format!(
                "{n} fixed at {v} outside the model's space [{}, {}]",
                par.low, par.high
            ));
        }
        base.insert(n.clone(), v);
        notes.push(format!("{n} fixed at {v} {} (given)", par.unit));
    }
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
            .zip(&pred.identifiable)
            .filter(|(n, id)| **id && !options.fixed.contains_key(*n))
            .map(|(n, _)| n.clone())
            .collect(),
    };
    let fixed: Vec<&String> = names
        .iter()
        .filter(|n| !refine.contains(n) && !options.fixed.contains_key(*n))
        .collect();
    let mut diagnostics = Diagnostics {
        surrogate_seconds,
        ..Diagnostics::default()
    };
    let weights: Vec<f64> = experiment
        .curves
        .iter()
        .map(|c| 1.0 / (c.rms_force_nn().max(1e-12) * (c.force_nn.len() as f64).sqrt()))
        .collect();
    let problem = Problem {
        experiment,
        options,
        base: base.clone(),
        names: refine.clone(),
        lo: refine
            .iter()
            .map(|n| {
                let i = space.index_of(n).unwrap_or(0);
                space.parameters()[i].low.ln()
            })
            .collect(),
        hi: refine
            .iter()
            .map(|n| {
                let i = space.index_of(n).unwrap_or(0);
                space.parameters()[i].high.ln()
            })
            .collect(),
        weights,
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
    };
    let mut problem = problem;
    for _ in &problem.shifted {
        problem.lo.push(-MAX_CONTACT_SHIFT_S);
        problem.hi.push(MAX_CONTACT_SHIFT_S);
    }
    let problem = problem;
    let mut theta: Vec<f64> = refine.iter().map(|n| base[n].ln()).collect();
    theta.extend(problem.shifted.iter().map(|_| 0.0));
    problem.clamp(&mut theta);
    let t1 = Instant::now();
    let mut sims: Vec<Vec<f64>> = Vec::new();
    let mut correlation = Vec::new();
    let do_fit = !options.surrogate_only && !refine.is_empty();
    if options.surrogate_only {
        notes.push("surrogate only: no finite element refinement".into());
    } else if refine.is_empty() {
        notes.push(
            "the model marks no parameter identifiable: every parameter stays at the surrogate estimate".into(),
        );
    }
    if do_fit && !fixed.is_empty() {
        notes.push(format!(
            "not refined (held at the surrogate estimate): {}",
            fixed
                .iter()
                .map(|s| s.as_str())
                .collect::<Vec<_>>()
                .join(", ")
        ));
    }
    if do_fit {
        let k = theta.len();
        let h = options.fd_step;
        // r0 and the Jacobian columns together
        let mut points = vec![theta.clone()];
        for j in 0..k {
            let mut t = theta.clone();
            // step inwards at the upper bound
            t[j] += if t[j] + h > problem.hi[j] { -h } else { h };
            points.push(t);
        }
        let mut results = problem.residuals(&points);
        diagnostics.simulations += points.len();
        diagnostics.jacobians += 1;
        let (mut r, s0) = results.remove(0)?;
        sims = s0;
        let mut jac: Vec<Vec<f64>> = Vec::with_capacity(k);
        for (j, res) in results.into_iter().enumerate() {
            let (rj, _) = res?;
            let dt = points[j + 1][j] - theta[j];
            jac.push(rj.iter().zip(&r).map(|(a, b)| (a - b) / dt).collect());
        }
        let mut cost = norm2(&r);
        let rel = |c: f64| c.sqrt() / (experiment.curves.len() as f64).sqrt();
        diagnostics.surrogate_relative_error = Some(rel(cost));
        diagnostics.error_history.push(rel(cost));
        let floor = (experiment
            .curves
            .iter()
            .map(|c| (c.preprocessing.noise_nn / c.rms_force_nn().max(1e-12)).powi(2))
            .sum::<f64>()
            / experiment.curves.len() as f64)
            .sqrt();
        let mut lambda = 1e-3;
        let mut fresh = true; // the Jacobian is a finite-difference one
        let stop;
        loop {
            if options.target_relative_error > 0.0 && rel(cost) < options.target_relative_error {
                stop = format!("relative error below {}", options.target_relative_error);
                break;
            }
            if options.noise_floor_factor > 0.0
                && floor > 0.0
                && rel(cost) < options.noise_floor_factor * floor
            {
                stop = format!(
                    "relative error {:.4} within {} x the noise floor {:.4}",
                    rel(cost),
                    options.noise_floor_factor,
                    floor
                );
                break;
            }
            if diagnostics.simulations + 2 > options.max_simulations {
                stop = format!("simulation budget ({}) reached", options.max_simulations);
                break;
            }
            diagnostics.iterations += 1;
            let mut trials = Vec::new();
            for lam in [lambda, lambda * 10.0] {
                if let Some(d) = lm_step(&jac, &r, lam) {
                    let m = d.iter().fold(0.0f64, |a, v| a.max(v.abs()));
                    let f = if m > 1.0 { 1.0 / m } else { 1.0 };
                    let mut t: Vec<f64> = theta.iter().zip(&d).map(|(a, b)| a + f * b).collect();
                    problem.clamp(&mut t);
                    trials.push((lam, t));
                }
            }
            if trials.is_empty() {
                stop = "singular normal equations".into();
                break;
            }
            let pts: Vec<Vec<f64>> = trials.iter().map(|(_, t)| t.clone()).collect();
            // the linear model's cost at each trial (before the secant updates)
            let predicted: Vec<f64> = pts
                .iter()
                .map(|t| {
                    let st: Vec<f64> = t.iter().zip(&theta).map(|(a, b)| a - b).collect();
                    (0..r.len())
                        .map(|q| {
                            let v =
                                r[q] + jac.iter().zip(&st).map(|(c, sj)| c[q] * sj).sum::<f64>();
                            v * v
                        })
                        .sum()
                })
                .collect();
            let results = problem.residuals(&pts);
            diagnostics.simulations += pts.len();
            let mut best: Option<(usize, f64, Evaluation)> = None;
            for (i, res) in results.into_iter().enumerate() {
                match res {
                    Ok((ri, si)) => {
                        let c = norm2(&ri);
                        // secant update from every evaluated point (about the current one)
                        let st: Vec<f64> = pts[i].iter().zip(&theta).map(|(a, b)| a - b).collect();
                        let y: Vec<f64> = ri.iter().zip(&r).map(|(a, b)| a - b).collect();
                        broyden(&mut jac, &st, &y);
                        if best.as_ref().is_none_or(|b| c < b.1) {
                            best = Some((i, c, (ri, si)));
                        }
                    }
                    Err(e) => notes.push(format!("a trial simulation failed ({e}); damping more")),
                }
            }
            let step_max = |t: &[f64]| {
                t.iter()
                    .zip(&theta)
                    .fold(0.0f64, |a, (x, y)| a.max((x - y).abs()))
            };
            match best {
                Some((i, c, (ri, si))) if c < cost => {
                    let improvement = (rel(cost) - rel(c)) / rel(cost);
                    let moved = step_max(&pts[i]);
                    let gain = (cost - c) / (cost - predicted[i]).max(1e-300);
                    theta = pts[i].clone();
                    r = ri;
                    sims = si;
                    cost = c;
                    fresh = false;
                    lambda = (trials[i].0 / 3.0).max(1e-7);
                    diagnostics.error_history.push(rel(cost));
                    if improvement < options.tolerance {
                        stop = format!(
                            "relative error improved by {:.2e} < tolerance {:.1e}",
                            improvement, options.tolerance
                        );
                        break;
                    }
                    if moved < 1e-4 {
                        stop = "step below 1e-4 in ln p".into();
                        break;
                    }
                    // a secant Jacobian that predicted the decrease badly: a fresh one
                    if gain < 0.25 && diagnostics.simulations + k + 2 <= options.max_simulations {
                        jac = fd_jacobian(&problem, &theta, &r, h)?;
                        diagnostics.simulations += k;
                        diagnostics.jacobians += 1;
                        fresh = true;
                    }
                }
                _ => {
                    if fresh {
                        lambda *= 30.0;
                        if lambda > 1e6 {
                            stop = "no decrease along the gradient: at a minimum".into();
                            break;
                        }
                    } else {
                        // the secant Jacobian stopped helping: a fresh one
                        if diagnostics.simulations + k + 2 > options.max_simulations {
                            stop =
                                format!("simulation budget ({}) reached", options.max_simulations);
                            break;
                        }
                        jac = fd_jacobian(&problem, &theta, &r, h)?;
                        diagnostics.simulations += k;
                        diagnostics.jacobians += 1;
                        fresh = true;
                    }
                }
            }
        }
        diagnostics.stop_reason = stop;
        let r_fin = &r;
        let n = r_fin.len();
        // covariance of ln p
        let kk = jac.len();
        let jtj: Vec<Vec<f64>> = (0..kk)
            .map(|i| {
                (0..kk)
                    .map(|j| jac[i].iter().zip(&jac[j]).map(|(a, b)| a * b).sum())
                    .collect()
            })
            .collect();
        let s2 = norm2(r_fin) / (n.saturating_sub(kk)).max(1) as f64;
        if let Some(inv) = inverse(&jtj) {
            let sd: Vec<f64> = (0..kk).map(|i| (s2 * inv[i][i]).max(0.0).sqrt()).collect();
            correlation = (0..kk)
                .map(|i| {
                    (0..kk)
                        .map(|j| s2 * inv[i][j] / (sd[i] * sd[j]).max(1e-300))
                        .collect()
                })
                .collect();
            for (i, name) in refine.iter().enumerate() {
                let v = theta[i].exp();
                if let Some(u) = uncertainty.get_mut(name) {
                    u.fe_std_relative = Some(sd[i]);
                    u.fe_lower90 = Some(v * (-Z90 * sd[i]).exp());
                    u.fe_upper90 = Some(v * (Z90 * sd[i]).exp());
                }
            }
        } else {
            notes.push("the local Jacobian is singular: no covariance".into());
        }
        for (i, name) in refine.iter().enumerate() {
            if (theta[i] - problem.lo[i]).abs() < 1e-9 || (theta[i] - problem.hi[i]).abs() < 1e-9 {
                notes.push(format!(
                    "{name} is at the bound of the model's space ({:.4}): the data may want a value outside it",
                    theta[i].exp()
                ));
            }
        }
    } else if !options.surrogate_only || options.simulate_surrogate_only {
        sims = simulate_curves(experiment, &base, options)?;
        diagnostics.simulations += 1;
        diagnostics.stop_reason = "no refinement".into();
    } else {
        diagnostics.stop_reason = "no refinement, not simulated".into();
    }
    diagnostics.refinement_seconds = t1.elapsed().as_secs_f64();
    for (q, &i) in problem.shifted.iter().enumerate() {
        if let Some(e) = theta.get(refine.len() + q)
            && do_fit
        {
            notes.push(format!(
                "contact time of the {} curve refined with the finite element model: {:+.3} s from the force-signal estimate ({})",
                experiment.curves[i].indenter.name(),
                -e,
                if *e > 0.0 { "earlier" } else { "later" }
            ));
        }
    }
    let parameters = problem.params(&theta);
    let curves: Vec<FittedCurve> = experiment
        .curves
        .iter()
        .enumerate()
        .map(|(i, c)| {
            let fitted = sims.get(i).cloned().unwrap_or_default();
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
            }
        })
        .collect();
    let relative_error = if sims.is_empty() {
        f64::NAN
    } else {
        let (mut num, mut den) = (0.0, 0.0);
        for c in &curves {
            num += c
                .measured_nn
                .iter()
                .zip(&c.fitted_nn)
                .map(|(m, f)| (f - m).powi(2))
                .sum::<f64>();
            den += c.measured_nn.iter().map(|m| m * m).sum::<f64>();
        }
        (num / den.max(1e-300)).sqrt()
    };
    if diagnostics.surrogate_relative_error.is_none() && !sims.is_empty() {
        diagnostics.surrogate_relative_error = Some(relative_error);
    }
    Ok(Calibration {
        experiment: experiment.name.clone(),
        parameters,
        units,
        uncertainty,
        identifiable,
        refined: if do_fit { refine } else { Vec::new() },
        fixed: options.fixed.clone(),
        relative_error,
        correlation,
        truth: experiment.truth.clone(),
        curves,
        preprocessing: experiment
            .curves
            .iter()
            .map(|c| c.preprocessing.clone())
            .collect(),
        diagnostics,
        notes,
    })
}

impl Calibration {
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
}

/// Loads a model directory (`model.json` + `model.safetensors`).
pub fn load_model(dir: &Path) -> Result<TrainedModel> {
    TrainedModel::load(dir).map_err(|e| Error::Invalid {
        key: "model".into(),
        value: dir.display().to_string(),
        requirement: format!(
            "{e} (a directory written by `oocyte train`, e.g. models/oocyte-flat)"
        ),
    })
}
