//! Stage 4, the uncertainty: the Laplace approximation at an optimum (the inverse of
//! `J^T J`, widened by chi^2 / n when above 1) in the fit's coordinates, drawn there and
//! mapped back to the normalised parameters.

use nalgebra::DMatrix;

use std::collections::BTreeMap;

use surrogate::posterior::PRIOR_VARIANCE;
use surrogate::rng::Rng;
use surrogate::{ParameterSpace, Posterior};

use super::fit::Optimum;
use super::problem::{Evaluation, Problem};
use super::ridge::Coordinates;
use super::{ParameterPosterior, Uncertainty};

/// Draws of the final posterior's components in all (shared by their mass), of which its
/// kernel mixture is made.
pub(super) const LAPLACE_DRAWS: usize = 1000;

/// The Laplace covariance at an optimum `theta` (fit coordinates `w`, then the contact
/// shifts), `(J^T J)^-1 max(1, chi^2 / n)` from the Jacobian columns `jac`, with the
/// surrogate's prior rows replaced by the model space's box prior (`1 / PRIOR_VARIANCE`, the
/// uniform's, on each normalised parameter `u`: `D^T D / PRIOR_VARIANCE` in `w`, `D = du /
/// dw`). The surrogate's posterior is made from the same curves as the fit's data: as the
/// fit's prior it regularises the point estimate, but counted again in its uncertainty it
/// would use the data twice and claim a precision they do not have.
pub(super) fn laplace(
    jac: &[Vec<f64>],
    at: &Evaluation,
    problem: &Problem,
    theta: &[f64],
) -> Option<DMatrix<f64>> {
    let n = jac.len();
    let k = problem.k().min(n);
    let prior_rows = problem.prior_rows(at);
    let mut h = DMatrix::<f64>::zeros(n, n);
    for i in 0..n {
        for j in 0..=i {
            let v: f64 = jac[i]
                .iter()
                .zip(&jac[j])
                .enumerate()
                .filter(|(q, _)| !prior_rows.contains(q))
                .map(|(_, (a, b))| a * b)
                .sum();
            h[(i, j)] = v;
            h[(j, i)] = v;
        }
    }
    if k > 0 {
        let d = problem.coords.jacobian(theta);
        let box_prior = d.transpose() * d / PRIOR_VARIANCE;
        for i in 0..k {
            for j in 0..k {
                h[(i, j)] += box_prior[(i, j)];
            }
        }
    }
    let misfit = (at.chi2 / at.n_data.max(1) as f64).max(1.0);
    h.cholesky().map(|c| c.inverse() * misfit)
}

/// `n` draws of the Gaussian `N(mean, cov)` over the first `k` coordinates of the fit,
/// mapped to `u` by `coords`, the ones outside the model's space left out (the posterior is
/// truncated to it), from at most `20 n` tries. With no draw inside (a Gaussian whose mass
/// lies outside), the draws clamped to the space instead.
fn draws_inside(
    mean: &[f64],
    cov: &DMatrix<f64>,
    coords: &Coordinates,
    n: usize,
    rng: &mut Rng,
) -> Vec<Vec<f64>> {
    let k = cov.nrows();
    let l = match cov.clone().cholesky() {
        Some(c) => c.l(),
        None => DMatrix::from_diagonal(&cov.diagonal().map(|v| v.max(0.0).sqrt())),
    };
    let mut inside = Vec::new();
    let mut clamped = Vec::new();
    for _ in 0..20 * n {
        let z: Vec<f64> = (0..k).map(|_| rng.normal()).collect();
        let w: Vec<f64> = (0..k)
            .map(|i| mean[i] + (0..=i).map(|j| l[(i, j)] * z[j]).sum::<f64>())
            .collect();
        let u = coords.to_u_raw(&w);
        if u.iter().all(|v| (0.0..=1.0).contains(v)) {
            inside.push(u);
            if inside.len() == n {
                break;
            }
        } else if clamped.len() < n {
            clamped.push(coords.to_u(&w));
        }
    }
    if inside.is_empty() { clamped } else { inside }
}

/// Silverman's bandwidth of one coordinate of `draws`: `0.9 min(sd, IQR / 1.34) n^(-1/5)`,
/// at least 1e-6.
fn bandwidth(draws: &[Vec<f64>], j: usize) -> f64 {
    let n = draws.len().max(1) as f64;
    let mut x: Vec<f64> = draws.iter().map(|d| d[j]).collect();
    x.sort_by(f64::total_cmp);
    let mean = x.iter().sum::<f64>() / n;
    let sd = (x.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n).sqrt();
    let at = |q: f64| x[((q * (x.len() - 1) as f64).round() as usize).min(x.len() - 1)];
    let iqr = if x.is_empty() {
        0.0
    } else {
        at(0.75) - at(0.25)
    };
    let spread = if iqr > 0.0 { sd.min(iqr / 1.34) } else { sd };
    (0.9 * spread * n.powf(-0.2)).max(1e-6)
}

/// One Gaussian of the final posterior, in the fit's coordinates: its mean and covariance
/// over the free parameters and the log of its mass in `u`.
struct Component {
    mean: Vec<f64>,
    cov: DMatrix<f64>,
    log_mass: f64,
}

/// The components of the final posterior: each optimum's Laplace Gaussian, of mass
/// `exp(-L / 2) (2 pi)^(k/2) sqrt(det C) |det du/dw|` (`L` the likelihood's cost, without
/// the surrogate's prior, whose place the box takes), and for each ridge point of the best
/// optimum a cell of the ridge along `kappa_z` (to the midpoints with the neighbouring
/// points, out of the optimum's +-2 sd): centred on the cell, the optimum's covariance of
/// the other coordinates given `kappa_z`, a uniform's variance over the cell's width
/// `delta` along it, and the mass `exp(-L / 2) (2 pi)^((k-1)/2) sqrt(det C_cond) delta |det du/dw|`.
fn components(problem: &Problem, optima: &[Optimum]) -> Vec<Component> {
    let k = problem.k();
    let coords = &problem.coords;
    let half_log_det = |c: &DMatrix<f64>| {
        c.clone().cholesky().map_or(0.0, |ch| {
            (0..c.nrows()).map(|i| ch.l()[(i, i)].ln()).sum::<f64>()
        })
    };
    let log_det_d = |w: &[f64]| coords.jacobian(w).determinant().abs().max(1e-300).ln();
    let half_log_2pi = 0.5 * (2.0 * std::f64::consts::PI).ln();
    let mut out = Vec::new();
    for (m, o) in optima.iter().enumerate() {
        let Some(c) = &o.cov else { continue };
        let block = c.view((0, 0), (k, k)).into_owned();
        out.push(Component {
            mean: o.theta[..k].to_vec(),
            log_mass: -0.5 * problem.likelihood_cost(&o.eval)
                + k as f64 * half_log_2pi
                + half_log_det(&block)
                + log_det_d(&o.theta),
            cov: block.clone(),
        });
        let (Some(q), true) = (coords.kappa(), m == 0) else {
            continue;
        };
        if o.ridge.is_empty() {
            continue;
        }
        // the other coordinates' covariance given kappa_z
        let rest: Vec<usize> = (0..k).filter(|&i| i != q).collect();
        let cond = DMatrix::from_fn(k - 1, k - 1, |a, b| {
            let (i, j) = (rest[a], rest[b]);
            block[(i, j)] - block[(i, q)] * block[(q, j)] / block[(q, q)].max(1e-300)
        });
        // each probe's cell along kappa_z: to the midpoints with its neighbours, clipped to
        // the box and kept out of the optimum's +-2 sd
        let sd = block[(q, q)].max(0.0).sqrt();
        let (lo, hi) = (o.theta[q] - 2.0 * sd, o.theta[q] + 2.0 * sd);
        // the conditional covariance in the full k x k layout, kappa_z's row and column 0
        let mut cond_full = DMatrix::<f64>::zeros(k, k);
        for (a, &i) in rest.iter().enumerate() {
            for (b, &j) in rest.iter().enumerate() {
                cond_full[(i, j)] = cond[(a, b)];
            }
        }
        let mut at: Vec<f64> = o.ridge.iter().map(|p| p.theta[q]).collect();
        at.sort_by(f64::total_cmp);
        for p in &o.ridge {
            let x = p.theta[q];
            let i = at.partition_point(|&v| v < x);
            let mut left = if i > 0 { 0.5 * (at[i - 1] + x) } else { 0.0 };
            let mut right = at.get(i + 1).map_or(1.0, |&v| 0.5 * (x + v));
            if x < o.theta[q] {
                right = right.min(lo);
            } else {
                left = left.max(hi);
            }
            let delta = right - left;
            if delta <= 1e-9 {
                continue;
            }
            let mut cov = cond_full.clone();
            cov[(q, q)] = delta * delta / 12.0;
            let mut mean = p.theta[..k].to_vec();
            mean[q] = 0.5 * (left + right);
            out.push(Component {
                log_mass: -0.5 * problem.likelihood_cost(&p.eval)
                    + (k - 1) as f64 * half_log_2pi
                    + half_log_det(&cond)
                    + delta.ln()
                    + log_det_d(&p.theta),
                mean,
                cov,
            });
        }
    }
    out
}

/// Stage 4: the final posterior of the free parameters is the mixture of [`components`]
/// (the optima's Laplace approximations and the ridge's cells), weighted by their mass and
/// truncated to the model's space. Each component lives in the fit's coordinates
/// (`problem.coords`): [`LAPLACE_DRAWS`] draws in all, shared by mass, mapped to `u`, make a
/// kernel mixture (Silverman's bandwidth per parameter), so that the posterior bends with
/// the coordinates. Writes each free parameter's `posterior` and `uncertainty` and returns
/// the mixture (over the free parameters, normalised) and the correlation matrix of its
/// draws (`theta` is the point estimate, in `u`). Without any
/// covariance (a singular Hessian) the surrogate's intervals stay, with a note: `None`.
#[allow(clippy::too_many_arguments)]
pub(super) fn mixture(
    problem: &Problem,
    optima: &[Optimum],
    seed: u64,
    free: &[usize],
    space: &ParameterSpace,
    theta: &[f64],
    posterior: &mut BTreeMap<String, ParameterPosterior>,
    uncertainty: &mut BTreeMap<String, Uncertainty>,
    notes: &mut Vec<String>,
) -> Option<(Posterior, Vec<Vec<f64>>)> {
    let k = free.len();
    let comps = components(problem, optima);
    if comps.is_empty() {
        notes
            .push("the Laplace Hessian is singular: the surrogate's intervals are reported".into());
        return None;
    }
    let mx = comps
        .iter()
        .map(|c| c.log_mass)
        .fold(f64::NEG_INFINITY, f64::max);
    let w: Vec<f64> = comps.iter().map(|c| (c.log_mass - mx).exp()).collect();
    let total: f64 = w.iter().sum();
    let mut rng = Rng::with_stream(seed, 77);
    let mut draws: Vec<Vec<f64>> = Vec::new();
    for (c, wm) in comps.iter().zip(&w) {
        let n = (LAPLACE_DRAWS as f64 * wm / total).round() as usize;
        if n > 0 {
            draws.extend(draws_inside(&c.mean, &c.cov, &problem.coords, n, &mut rng));
        }
    }
    let correlation = sample_correlation(&draws, k);
    let h: Vec<f64> = (0..k).map(|j| bandwidth(&draws, j)).collect();
    let nd = draws.len().max(1) as f64;
    let mix = Posterior::mixture(
        vec![1.0 / nd; draws.len()],
        draws.iter().map(|d| d[..k].to_vec()).collect(),
        vec![h; draws.len()],
    );
    for (q, &i) in free.iter().enumerate() {
        let par = &space.parameters()[i];
        // one midpoint-rule pass gives the contraction and the spread (as `contraction` does)
        let var = mix.marginal_moments(q).1;
        let pp = ParameterPosterior {
            median: par.from_unit(mix.quantile(q, 0.5)),
            q05: par.from_unit(mix.quantile(q, 0.05)),
            q95: par.from_unit(mix.quantile(q, 0.95)),
            contraction: surrogate::posterior::contraction_of(var),
        };
        let sd = var.sqrt();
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

/// The correlation matrix of the first `k` coordinates of `draws`.
fn sample_correlation(draws: &[Vec<f64>], k: usize) -> Vec<Vec<f64>> {
    let n = draws.len().max(1) as f64;
    let mean: Vec<f64> = (0..k)
        .map(|j| draws.iter().map(|d| d[j]).sum::<f64>() / n)
        .collect();
    let cov = |i: usize, j: usize| {
        draws
            .iter()
            .map(|d| (d[i] - mean[i]) * (d[j] - mean[j]))
            .sum::<f64>()
            / n
    };
    let sd: Vec<f64> = (0..k).map(|j| cov(j, j).sqrt()).collect();
    (0..k)
        .map(|i| {
            (0..k)
                .map(|j| cov(i, j) / (sd[i] * sd[j]).max(1e-300))
                .collect()
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use surrogate::ParameterSpace;

    fn moments(x: &[f64]) -> (f64, f64) {
        let n = x.len() as f64;
        let m = x.iter().sum::<f64>() / n;
        (
            m,
            (x.iter().map(|v| (v - m).powi(2)).sum::<f64>() / n).sqrt(),
        )
    }

    #[test]
    fn draws_of_a_gaussian_well_inside_the_box_follow_it() {
        let space = ParameterSpace::oocyte_default();
        let free = [1, 2]; // neither g_zs nor kappa_z: u itself
        let coords = Coordinates::new(&space, &free);
        let cov = DMatrix::from_row_slice(2, 2, &[0.01, 0.006, 0.006, 0.0144]);
        let mut rng = Rng::with_stream(3, 1);
        let d = draws_inside(&[0.4, 0.6], &cov, &coords, 4000, &mut rng);
        assert_eq!(d.len(), 4000);
        let (m0, s0) = moments(&d.iter().map(|x| x[0]).collect::<Vec<_>>());
        let (m1, s1) = moments(&d.iter().map(|x| x[1]).collect::<Vec<_>>());
        // sd of the mean 0.0016 and 0.0019, of the sd about 1.1 %
        assert!(
            (m0 - 0.4).abs() < 0.006 && (m1 - 0.6).abs() < 0.007,
            "{m0} {m1}"
        );
        assert!((s0 / 0.1 - 1.0).abs() < 0.05 && (s1 / 0.12 - 1.0).abs() < 0.05);
        let r = sample_correlation(&d, 2)[0][1];
        assert!((r - 0.5).abs() < 0.05, "{r}");
        // Silverman's bandwidth of a Gaussian: 0.9 sd n^(-1/5) (the IQR / 1.34 is the sd)
        let h = bandwidth(&d, 0);
        let expected = 0.9 * 0.1 * 4000f64.powf(-0.2);
        assert!((h / expected - 1.0).abs() < 0.08, "{h} {expected}");
    }

    #[test]
    fn draws_are_truncated_to_the_box() {
        let space = ParameterSpace::oocyte_default();
        let coords = Coordinates::new(&space, &[1]);
        let cov = DMatrix::from_element(1, 1, 0.04);
        let mut rng = Rng::with_stream(5, 2);
        let d = draws_inside(&[0.95], &cov, &coords, 2000, &mut rng);
        assert_eq!(d.len(), 2000);
        assert!(d.iter().all(|x| (0.0..=1.0).contains(&x[0])));
        // N(0.95, 0.2^2) truncated to [0, 1]: its median is 0.845 (the draws' within 0.02)
        let mut x: Vec<f64> = d.iter().map(|x| x[0]).collect();
        x.sort_by(f64::total_cmp);
        assert!((x[1000] - 0.845).abs() < 0.02, "{}", x[1000]);
        // all the mass outside: the clamped draws instead
        let d = draws_inside(
            &[3.0],
            &DMatrix::from_element(1, 1, 0.01),
            &coords,
            50,
            &mut rng,
        );
        assert_eq!(d.len(), 50);
        assert!(d.iter().all(|x| x[0] == 1.0));
    }
}
