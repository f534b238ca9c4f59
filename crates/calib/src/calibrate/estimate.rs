//! Stage 1, the estimate: the network reads the experiment's cleaned curves
//! ([`surrogate_inputs`]) and returns a posterior over every parameter; values given with
//! `fixed` condition it exactly. Also the checks that the experiment is one the network can
//! read (its geometry and force scale against the training set's).

use nalgebra::{DMatrix, DVector};
use surrogate::rng::Rng;
use surrogate::{ContourSampling, ParameterSpace, Posterior, SampleOutputs, TrainedModel};

use super::model::{CalibrationModel, history_indenter};
use super::{CalibrationOptions, ParameterPosterior};
use crate::dataset::{contour_profile, parse_contour_key};
use crate::error::{Result, invalid};
use crate::experiment::{
    Experiment, ObservedContour, contour_file_name, history_from_curve, median,
};
use crate::scene::{GeometrySpec, IndenterSpec, Scene};

/// The surrogate's inputs from the experiment: every history the model reads, the curve of
/// its indenter with the contact point (0, 0) prepended. A history is read from the curve
/// its name says (`flat...`, `sharp...`), else from the curve of its scene's indenter kind
/// (a [`Model`](super::Model) with the history's scene file). Every contour the model reads
/// (`"<history>/<name>@<time>"`) is the radial profile of the experiment's contour of that
/// name and time ([`crate::dataset::contour_profile`]); only the main curve's contours can
/// be given.
pub fn surrogate_inputs<M: CalibrationModel + ?Sized>(
    model: &M,
    experiment: &Experiment,
) -> Result<SampleOutputs> {
    let mut out = SampleOutputs::default();
    for h in &model.network().card().inputs.histories {
        let ind = history_indenter(model, &h.name)?;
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
        out.histories
            .insert(h.name.clone(), history_from_curve(c, Some(h.t_end_s)));
    }
    for c in &model.network().card().inputs.contours {
        out.contours
            .insert(c.name.clone(), contour_input(model, experiment, &c.name)?);
    }
    Ok(out)
}

/// The radial profile of the experiment's contour that the model's contour input `key`
/// reads.
fn contour_input<M: CalibrationModel + ?Sized>(
    model: &M,
    experiment: &Experiment,
    key: &str,
) -> Result<Vec<f64>> {
    let bad = |message: String| invalid("experiment", &experiment.name, message);
    let (history, name, time_s, sampling) = parse_contour_key(key).ok_or_else(|| {
        invalid(
            "model.inputs",
            key,
            "not a contour key <history>/<name>@<time>",
        )
    })?;
    let main = experiment.curves.first().map(|c| c.indenter);
    if Some(history_indenter(model, history)?) != main {
        return Err(bad(format!(
            "the model reads contours of its `{history}` curve, which is not this experiment's main curve: give the contours of that curve's experiment"
        )));
    }
    let found = experiment
        .contours
        .iter()
        .find(|c| c.name == name && (c.time_s - time_s).abs() <= 1e-6 * time_s.abs().max(1.0));
    let Some(c) = found else {
        let have: Vec<String> = experiment
            .contours
            .iter()
            .map(|c| format!("{} at {} s", c.name, c.time_s))
            .collect();
        return Err(bad(format!(
            "the model reads the {name} contour at {time_s} s (file {}): give it with --contours DIR (or the sidecar key `contours`){}",
            contour_file_name(name, time_s),
            if have.is_empty() {
                String::new()
            } else {
                format!("; the contours given: {}", have.join(", "))
            }
        )));
    };
    observed_profile(c, sampling)
}

/// The profile of an experiment's contour ([`contour_profile`]); an error naming its file
/// when it cannot be read so.
pub(super) fn observed_profile(c: &ObservedContour, sampling: ContourSampling) -> Result<Vec<f64>> {
    contour_profile(&c.points, sampling).map_err(|e| {
        invalid(
            "contour",
            c.path.display().to_string(),
            format!("{e}: the contour must span the top pole to the bottom pole around the cell's centre at the origin"),
        )
    })
}

/// The surrogate's posterior for `experiment`, conditioned on the fixed parameters.
pub(super) struct Estimate {
    pub(super) posterior: Posterior,
    pub(super) per_parameter: Vec<ParameterPosterior>,
}

pub(super) fn summarise(post: &Posterior, space: &ParameterSpace, j: usize) -> ParameterPosterior {
    let par = &space.parameters()[j];
    ParameterPosterior {
        median: par.from_unit(post.quantile(j, 0.5)),
        q05: par.from_unit(post.quantile(j, 0.05)),
        q95: par.from_unit(post.quantile(j, 0.95)),
        contraction: post.contraction(j),
    }
}

/// Beyond this factor between an experiment's typical force and the training set's, the
/// network extrapolates: a note beyond [`FORCE_RATIO_NOTE`], an error beyond
/// [`FORCE_RATIO_ERROR`] (typically a unit mistake: pN read as nN is 1000x).
pub const FORCE_RATIO_NOTE: f64 = 10.0;

/// See [`FORCE_RATIO_NOTE`].
pub const FORCE_RATIO_ERROR: f64 = 100.0;

/// Compares each input curve's median |force| with the training set's (the model's
/// normalisation scale): an experiment 100 times off is refused (nothing the network or the
/// fit says about it can be trusted), 10 times off gets a note.
pub(super) fn check_force_scale(
    model: &TrainedModel,
    experiment: &Experiment,
    inputs: &SampleOutputs,
    notes: &mut Vec<String>,
) -> Result<()> {
    let card = model.card();
    for (h, &scale) in card
        .inputs
        .histories
        .iter()
        .zip(&card.normalisation.force_scale_nn)
    {
        let Some(history) = inputs.histories.get(&h.name) else {
            continue;
        };
        let abs: Vec<f64> = history.force_nn.iter().map(|f| f.abs()).collect();
        let typical = median(abs);
        if !(typical > 0.0 && scale > 0.0) {
            continue;
        }
        let ratio = typical / scale;
        let message = format!(
            "the {} curve's typical force ({typical:.4} nN, median |F|) is {:.3}x the training set's ({scale:.4} nN)",
            h.name, ratio
        );
        if !(1.0 / FORCE_RATIO_ERROR..=FORCE_RATIO_ERROR).contains(&ratio) {
            return Err(invalid(
                "experiment",
                &experiment.name,
                format!(
                    "{message}: check the force unit (the column header names it, e.g. force_nN or force_pN; pN read as nN is 1000x) or use a model trained for such forces"
                ),
            ));
        }
        if !(1.0 / FORCE_RATIO_NOTE..=FORCE_RATIO_NOTE).contains(&ratio) {
            notes.push(format!(
                "{message}: the network extrapolates; check the force unit"
            ));
        }
    }
    Ok(())
}

pub(super) fn estimate<M: CalibrationModel + ?Sized>(
    model: &M,
    experiment: &Experiment,
    fixed: &[(usize, f64)],
    notes: &mut Vec<String>,
) -> Result<Estimate> {
    let inputs = surrogate_inputs(model, experiment)?;
    if !experiment.contours.is_empty() && inputs.contours.is_empty() {
        notes.push(
            "the surrogate reads no contours (trained without `--contours`): the experiment's contours inform only the finite element refinement, if one runs".into(),
        );
    }
    let model = model.network();
    check_force_scale(model, experiment, &inputs, notes)?;
    let posts = model.posteriors(&[&inputs]).map_err(|e| {
        invalid(
            "experiment",
            &experiment.name,
            format!("the surrogate cannot read this experiment: {e}"),
        )
    })?;
    let post = posts
        .into_iter()
        .next()
        .ok_or_else(|| invalid("model", "(posterior)", "one posterior per experiment"))?
        .condition(fixed);
    let space = &model.card().space;
    let per_parameter = (0..space.len())
        .map(|j| summarise(&post, space, j))
        .collect();
    Ok(Estimate {
        posterior: post,
        per_parameter,
    })
}

/// The radius and zona thickness of a scene's `oocyte` geometry (None for another).
pub(super) fn oocyte_cell(scene: &Scene) -> Option<(f64, f64)> {
    match scene.geometry {
        GeometrySpec::Oocyte {
            radius_um,
            zona_thickness_um,
        } => Some((radius_um, zona_thickness_um)),
        _ => None,
    }
}

/// Notes on an experiment that lies outside what the model was trained on: the scene of
/// each curve's history (`templates`, per curve; None: the default oocyte), its oocyte's
/// radius and zona thickness (none for another geometry) and its protocol.
pub(super) fn training_range_notes(
    experiment: &Experiment,
    templates: &[Option<Scene>],
) -> Vec<String> {
    let mut notes = Vec::new();
    let default_oocyte = Scene::default_oocyte(IndenterSpec::Flat);
    let trained = |i: usize| {
        templates
            .get(i)
            .and_then(Option::as_ref)
            .unwrap_or(&default_oocyte)
    };
    let trained_cell = (0..experiment.curves.len().max(1)).find_map(|i| oocyte_cell(trained(i)));
    if let Some((r0, h0)) = trained_cell
        && ((experiment.geometry.radius_um / r0 - 1.0).abs() > 0.02
            || (experiment.geometry.zona_thickness_um / h0 - 1.0).abs() > 0.02)
    {
        notes.push(format!(
            "geometry R = {:.1} um, zona {:.1} um differs from the model's training oocyte ({r0}, {h0} um): the surrogate posterior is only a starting point",
            experiment.geometry.radius_um, experiment.geometry.zona_thickness_um
        ));
    }
    for (i, c) in experiment.curves.iter().enumerate() {
        let p = c.protocol;
        let q = trained(i).protocol;
        if (p.depth_um / q.depth_um - 1.0).abs() > 0.03
            || (p.rate_um_per_s / q.rate_um_per_s - 1.0).abs() > 0.03
            || p.hold_s < q.hold_s - 1.0
        {
            notes.push(format!(
                "{} protocol ({:.2} um at {:.3} um/s, hold {:.1} s) differs from the model's training protocol ({} um at {} um/s, {} s hold): the surrogate posterior is only a starting point",
                c.indenter.name(),
                p.depth_um,
                p.rate_um_per_s,
                p.hold_s,
                q.depth_um,
                q.rate_um_per_s,
                q.hold_s
            ));
        }
    }
    notes
}

/// The normalised fixed values, after checking names and values.
pub(super) fn check_fixed(
    space: &ParameterSpace,
    options: &CalibrationOptions,
    notes: &mut Vec<String>,
) -> Result<Vec<(usize, f64)>> {
    let names = space.names();
    let mut out = Vec::new();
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
        notes.push(format!("{n} fixed at {v} {} (given)", par.unit));
        out.push((i, par.to_unit_unchecked(v)));
    }
    Ok(out)
}

/// Prior mean and `L^-1` over the free parameters, from joint posterior samples (a floor of
/// 0.01^2 on the variances keeps a sharp network posterior from freezing the fit).
pub(super) fn prior_over(
    post: &Posterior,
    free: &[usize],
    seed: u64,
) -> (DVector<f64>, DMatrix<f64>) {
    let k = free.len();
    if k == 0 {
        return (DVector::zeros(0), DMatrix::zeros(0, 0));
    }
    let samples = post.sample(4000, &mut Rng::with_stream(seed, 41));
    let sub: Vec<Vec<f64>> = samples
        .iter()
        .map(|s| free.iter().map(|&i| s[i]).collect())
        .collect();
    let (m, c) = Posterior::sample_moments(&sub);
    let mut cov = DMatrix::from_fn(k, k, |i, j| c[i][j]);
    for i in 0..k {
        cov[(i, i)] += 1e-4;
    }
    let whiten = match cov.clone().cholesky() {
        Some(ch) => ch.l().try_inverse().unwrap_or_else(|| {
            DMatrix::from_fn(k, k, |i, j| f64::from(i == j) / cov[(i, i)].sqrt())
        }),
        None => DMatrix::from_fn(k, k, |i, j| f64::from(i == j) / cov[(i, i)].sqrt()),
    };
    (DVector::from_vec(m), whiten)
}
