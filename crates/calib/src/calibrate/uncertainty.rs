//! Stage 4, the uncertainty: the Laplace approximation at an optimum (the inverse of
//! `J^T J`, widened by chi^2 / n when above 1).

use nalgebra::DMatrix;

use std::collections::BTreeMap;

use surrogate::posterior::PRIOR_VARIANCE;
use surrogate::{ParameterSpace, Posterior};

use super::fit::Optimum;
use super::problem::Evaluation;
use super::{ParameterPosterior, Uncertainty};

/// The Laplace covariance at an optimum, `(J^T J)^-1 max(1, chi^2 / n)` from the Jacobian
/// columns `jac`, with the surrogate's prior rows (`prior_whiten` over the first `k` columns)
/// replaced by the model space's box prior (`1 / PRIOR_VARIANCE`, the uniform's, on each
/// normalised parameter). The surrogate's posterior is made from the same curves as the fit's data:
/// as the fit's prior it regularises the point estimate, but counted again in its
/// uncertainty it would use the data twice and claim a precision they do not have.
pub(super) fn laplace(
    jac: &[Vec<f64>],
    at: &Evaluation,
    prior_whiten: &DMatrix<f64>,
) -> Option<DMatrix<f64>> {
    let n = jac.len();
    let mut h = DMatrix::<f64>::zeros(n, n);
    for i in 0..n {
        for j in 0..=i {
            let v: f64 = jac[i].iter().zip(&jac[j]).map(|(a, b)| a * b).sum();
            h[(i, j)] = v;
            h[(j, i)] = v;
        }
    }
    let k = prior_whiten.nrows().min(n);
    if k > 0 {
        let wtw = prior_whiten.transpose() * prior_whiten;
        for i in 0..k {
            for j in 0..k {
                h[(i, j)] -= wtw[(i, j)];
            }
            h[(i, i)] += 1.0 / PRIOR_VARIANCE;
        }
    }
    let misfit = (at.chi2 / at.n_data.max(1) as f64).max(1.0);
    h.cholesky().map(|c| c.inverse() * misfit)
}

/// Stage 4: the final posterior of the free parameters is the mixture of the optima's
/// Laplace approximations, weighted by their posterior mass `exp(-cost / 2) sqrt(det C)` and
/// truncated to the model's space; writes each free parameter's `posterior` and
/// `uncertainty` and returns the mixture (over the free parameters, normalised) and the
/// correlation matrix at the best optimum (`optima[0]`, whose point is `theta`). Without any
/// covariance (a singular Hessian) the surrogate's intervals stay, with a note: `None`.
pub(super) fn mixture(
    optima: &[Optimum],
    free: &[usize],
    space: &ParameterSpace,
    theta: &[f64],
    posterior: &mut BTreeMap<String, ParameterPosterior>,
    uncertainty: &mut BTreeMap<String, Uncertainty>,
    notes: &mut Vec<String>,
) -> Option<(Posterior, Vec<Vec<f64>>)> {
    let k = free.len();
    let mut correlation = Vec::new();
    let with_cov: Vec<&Optimum> = optima.iter().filter(|o| o.cov.is_some()).collect();
    if with_cov.is_empty() {
        notes
            .push("the Laplace Hessian is singular: the surrogate's intervals are reported".into());
        None
    } else {
        let c0 = with_cov
            .iter()
            .map(|o| o.eval.cost())
            .fold(f64::INFINITY, f64::min);
        let logw: Vec<f64> = with_cov
            .iter()
            .map(|o| {
                let c = o.cov.as_ref().map_or(0.0, |c| {
                    c.clone().cholesky().map_or(0.0, |ch| {
                        (0..c.nrows()).map(|i| ch.l()[(i, i)].ln()).sum::<f64>()
                    })
                });
                -0.5 * (o.eval.cost() - c0) + c
            })
            .collect();
        let mx = logw.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let w: Vec<f64> = logw.iter().map(|l| (l - mx).exp()).collect();
        let total: f64 = w.iter().sum();
        let mix = Posterior::mixture(
            w.iter().map(|v| v / total).collect(),
            with_cov.iter().map(|o| o.theta[..k].to_vec()).collect(),
            with_cov
                .iter()
                .map(|o| {
                    let c = o
                        .cov
                        .as_ref()
                        .map_or_else(|| DMatrix::zeros(k, k), Clone::clone);
                    (0..k).map(|i| c[(i, i)].max(1e-18).sqrt()).collect()
                })
                .collect(),
        );
        if let Some(cov) = &optima[0].cov {
            let sd: Vec<f64> = (0..k).map(|i| cov[(i, i)].max(0.0).sqrt()).collect();
            correlation = (0..k)
                .map(|i| {
                    (0..k)
                        .map(|j| cov[(i, j)] / (sd[i] * sd[j]).max(1e-300))
                        .collect()
                })
                .collect();
        }
        for (q, &i) in free.iter().enumerate() {
            let par = &space.parameters()[i];
            let pp = ParameterPosterior {
                median: par.from_unit(mix.quantile(q, 0.5)),
                q05: par.from_unit(mix.quantile(q, 0.05)),
                q95: par.from_unit(mix.quantile(q, 0.95)),
                contraction: mix.contraction(q),
            };
            let sd = mix.marginal_moments(q).1.sqrt();
            if let Some(un) = uncertainty.get_mut(&par.name) {
                un.fe_std_relative = Some(match par.scale {
                    surrogate::Scale::Log => sd * (par.high / par.low).ln(),
                    surrogate::Scale::Linear => {
                        sd * (par.high - par.low) / par.from_unit(theta[q]).abs().max(1e-300)
                    }
                });
                un.fe_lower90 = Some(pp.q05);
                un.fe_upper90 = Some(pp.q95);
            }
            posterior.insert(par.name.clone(), pp);
        }
        Some((mix, correlation))
    }
}
