//! Samples of a calibration's final posterior, in physical units: for corner plots,
//! ArviZ, or simulation-based-inference diagnostics.
//!
//! After a finite element refinement the posterior of the refined parameters is the
//! mixture of the optima's Laplace approximations and the cells along the zona's stiffness
//! ridge, drawn in the fit's coordinates (a kernel mixture of the draws,
//! [`crate::calibrate`](mod@crate::calibrate), stage 4), truncated to the model's space; otherwise (surrogate only, or a singular Hessian) it is the
//! surrogate network's posterior (conditioned on the fixed parameters). Fixed parameters, and
//! parameters outside the mixture (held at the surrogate's median), are constant.
//!
//! Each parameter's draws follow exactly the marginal that `calibration.json` summarises
//! (median, `q05`, `q95`: the mixture's marginal truncated to the model's space,
//! [`Posterior::marginal_cdf`]); the dependence between parameters is the untruncated
//! mixture's. A draw `x` of the untruncated mixture (a component by its weight, then its
//! Gaussian) is mapped coordinate by coordinate through the untruncated marginal CDF and
//! the truncated marginal's quantile: `u_j = Q_j(F_j(x_j))`, then to physical units.

use surrogate::posterior::normal_cdf;
use surrogate::rng::Rng;
use surrogate::{Parameter, ParameterSpace, Posterior};

use crate::calibrate::Calibration;

/// The final posterior of a calibration: a Gaussian mixture in the normalised coordinates
/// of `parameters` (the model space's `[0, 1]`, logarithmic for log-scaled parameters).
#[derive(Debug, Clone, PartialEq)]
pub struct FinalPosterior {
    /// The parameters the mixture covers, in its coordinate order.
    pub parameters: Vec<Parameter>,
    /// The mixture.
    pub mixture: Posterior,
}

impl FinalPosterior {
    /// The mixture `mixture` over the parameters `indices` of `space`.
    pub fn new(space: &ParameterSpace, indices: &[usize], mixture: &Posterior) -> FinalPosterior {
        FinalPosterior {
            parameters: indices
                .iter()
                .filter_map(|&i| space.parameters().get(i).cloned())
                .collect(),
            mixture: mixture.clone(),
        }
    }
}

/// Draws of the posterior: `values[s][j]` is draw `s` of parameter `names[j]`.
#[derive(Debug, Clone, PartialEq)]
pub struct PosteriorSamples {
    /// Parameter names, in the order of [`Calibration::parameters`].
    pub names: Vec<String>,
    /// Draws, physical units (kPa, 1/s), one row per draw.
    pub values: Vec<Vec<f64>>,
}

impl FinalPosterior {
    /// `n` draws (rows) of the mixture's parameters, physical units, in the order of
    /// `parameters` (see the module docs), with seed `seed`.
    pub fn draws(&self, n: usize, seed: u64) -> Vec<Vec<f64>> {
        let mix = &self.mixture;
        let cum: Vec<f64> = mix
            .weights
            .iter()
            .scan(0.0, |acc, w| {
                *acc += w;
                Some(*acc)
            })
            .collect();
        let total = cum.last().copied().unwrap_or(0.0);
        // the untruncated marginal CDF of coordinate q
        let raw_cdf = |q: usize, x: f64| -> f64 {
            mix.weights
                .iter()
                .zip(&mix.means)
                .zip(&mix.stds)
                .map(|((w, m), s)| w * normal_cdf((x - m[q]) / s[q].max(1e-12)))
                .sum::<f64>()
                / total.max(1e-300)
        };
        let mut rng = Rng::with_stream(seed, 7);
        (0..n)
            .map(|_| {
                let r = rng.uniform() * total;
                let k = cum
                    .partition_point(|&c| c <= r)
                    .min(cum.len().saturating_sub(1));
                self.parameters
                    .iter()
                    .enumerate()
                    .map(|(q, par)| {
                        let (m, s) = (mix.means[k][q], mix.stds[k][q]);
                        let level = raw_cdf(q, m + s * rng.normal()).clamp(1e-12, 1.0 - 1e-12);
                        par.from_unit(mix.quantile(q, level))
                    })
                    .collect()
            })
            .collect()
    }
}

impl Calibration {
    /// `n` draws of the final posterior with seed `seed`, every parameter of
    /// [`Calibration::parameters`] (None when the calibration was read back from
    /// `calibration.json`, which does not store the mixture).
    pub fn posterior_samples(&self, n: usize, seed: u64) -> Option<PosteriorSamples> {
        let post = self.final_posterior.as_ref()?;
        let names: Vec<String> = self.parameters.keys().cloned().collect();
        let draws = post.draws(n, seed);
        let column: Vec<Option<usize>> = names
            .iter()
            .map(|name| {
                post.parameters
                    .iter()
                    .position(|p| &p.name == name)
                    .filter(|_| !self.fixed.contains_key(name))
            })
            .collect();
        let values = draws
            .iter()
            .map(|d| {
                names
                    .iter()
                    .zip(&column)
                    .map(|(name, col)| match col {
                        Some(q) => d[*q],
                        None => self.parameters.get(name).copied().unwrap_or(f64::NAN),
                    })
                    .collect()
            })
            .collect();
        Some(PosteriorSamples { names, values })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The draws follow the truncated marginals that `calibration.json` reports, also when
    /// much of a component lies outside the space, and keep the components' dependence.
    #[test]
    fn draws_follow_the_reported_marginals() {
        let space = ParameterSpace::oocyte_default();
        let mixture = Posterior::mixture(
            vec![0.7, 0.3],
            vec![vec![0.95, 0.2], vec![0.3, 0.8]],
            vec![vec![0.2, 0.05], vec![0.1, 0.05]],
        );
        let post = FinalPosterior::new(&space, &[0, 1], &mixture);
        let draws = post.draws(20000, 3);
        for (q, par) in post.parameters.iter().enumerate() {
            let mut v: Vec<f64> = draws.iter().map(|d| par.to_unit_unchecked(d[q])).collect();
            v.sort_by(f64::total_cmp);
            for level in [0.05, 0.5, 0.95] {
                let empirical = v[(level * v.len() as f64) as usize];
                let exact = mixture.quantile(q, level);
                assert!(
                    (empirical - exact).abs() < 0.02,
                    "{q} {level}: {empirical} vs {exact}"
                );
            }
            assert!(v.iter().all(|u| (0.0..=1.0).contains(u)));
        }
        // the components' dependence: a high first coordinate goes with a low second
        let high: Vec<&Vec<f64>> = draws
            .iter()
            .filter(|d| post.parameters[0].to_unit_unchecked(d[0]) > 0.8)
            .collect();
        let low_second = high
            .iter()
            .filter(|d| post.parameters[1].to_unit_unchecked(d[1]) < 0.5)
            .count();
        assert!(low_second as f64 > 0.9 * high.len() as f64);
    }
}
