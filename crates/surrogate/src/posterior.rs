//! The network's answer for one sample: a posterior over the normalised parameters.
//!
//! A mixture of `K` diagonal Gaussians, truncated to the unit box `[0, 1]^P` (the prior's
//! support: the prior is uniform there). Shapes: `weights` (K,), `means` and `stds` (K, P),
//! normalised units. Marginals, quantiles and moments are of the truncated mixture; joint
//! samples are drawn component by component with rejection outside the box.
//!
//! A posterior may carry one [`PitMap`] per parameter, the recalibration of its marginal
//! (Kuleshov, Fenner and Ermon 2018, "Accurate uncertainties for deep learning using
//! calibrated regression"): the recalibrated marginal CDF is `R_j(F_j(u))`, where `F_j` is
//! the truncated mixture's and `R_j` a monotone map of [0, 1] fitted on a calibration split
//! so that the probability integral transforms there are uniform. Joint samples keep the
//! mixture's dependence (its copula): each coordinate of a mixture draw `x` is moved to
//! `F_j^-1(R_j^-1(F_j(x_j)))`.

use serde::{Deserialize, Serialize};

use crate::rng::Rng;

/// Variance of the uniform prior on [0, 1] (normalised units).
pub const PRIOR_VARIANCE: f64 = 1.0 / 12.0;

/// A truncated Gaussian mixture over the normalised parameters (see the module docs).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Posterior {
    /// Component weights, summing to 1, (K,).
    pub weights: Vec<f64>,
    /// Component means, (K, P).
    pub means: Vec<Vec<f64>>,
    /// Component standard deviations (calibrated), (K, P).
    pub stds: Vec<Vec<f64>>,
    /// Recalibration of each parameter's marginal, (P,), or empty (none).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub recalibration: Vec<PitMap>,
}

/// A monotone, piecewise-linear map of [0, 1] onto itself through the knots
/// `(i / M, values[i])`, `i = 0..=M`, with `values[0] = 0` and `values[M] = 1`: the
/// recalibration of a marginal CDF (see the module docs).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PitMap {
    /// The map at the `M + 1` equally spaced knots, non-decreasing from 0 to 1.
    pub values: Vec<f64>,
}

impl PitMap {
    /// The identity on `knots` intervals.
    pub fn identity(knots: usize) -> PitMap {
        let m = knots.max(1);
        PitMap {
            values: (0..=m).map(|i| i as f64 / m as f64).collect(),
        }
    }

    /// The map that makes `pits` (probability integral transforms on a calibration split)
    /// uniform: at each of `knots` equally spaced levels, the fraction of `pits` at or below
    /// it, shrunk towards the identity by `prior_weight` pseudo-observations (which keeps
    /// the map strictly increasing and a small split from over-fitting). Empty `pits`: the
    /// identity.
    pub fn fit(pits: &[f64], knots: usize, prior_weight: f64) -> PitMap {
        let m = knots.max(1);
        let mut sorted: Vec<f64> = pits.iter().copied().filter(|u| u.is_finite()).collect();
        sorted.sort_by(f64::total_cmp);
        let n = sorted.len() as f64;
        let a = prior_weight.max(1e-9);
        let values = (0..=m)
            .map(|i| {
                let level = i as f64 / m as f64;
                if i == 0 {
                    0.0
                } else if i == m {
                    1.0
                } else {
                    let below = sorted.partition_point(|&u| u <= level) as f64;
                    (below + a * level) / (n + a)
                }
            })
            .collect();
        PitMap { values }
    }

    /// `R(u)`, for `u` in [0, 1] (clamped).
    pub fn apply(&self, u: f64) -> f64 {
        let m = self.values.len().saturating_sub(1);
        if m == 0 {
            return u.clamp(0.0, 1.0);
        }
        let x = u.clamp(0.0, 1.0) * m as f64;
        let i = (x.floor() as usize).min(m - 1);
        let f = x - i as f64;
        self.values[i] + f * (self.values[i + 1] - self.values[i])
    }

    /// `R^-1(v)`, for `v` in [0, 1] (clamped): the smallest `u` with `R(u) = v`.
    pub fn inverse(&self, v: f64) -> f64 {
        let m = self.values.len().saturating_sub(1);
        if m == 0 {
            return v.clamp(0.0, 1.0);
        }
        let v = v.clamp(0.0, 1.0);
        let i = self.values[1..].partition_point(|&r| r < v).min(m - 1);
        let (a, b) = (self.values[i], self.values[i + 1]);
        let f = if b > a { (v - a) / (b - a) } else { 0.0 };
        (i as f64 + f.clamp(0.0, 1.0)) / m as f64
    }

    /// Whether the map is the identity (to 1e-12 at every knot).
    pub fn is_identity(&self) -> bool {
        let m = self.values.len().saturating_sub(1).max(1) as f64;
        self.values
            .iter()
            .enumerate()
            .all(|(i, v)| (v - i as f64 / m).abs() < 1e-12)
    }
}

/// Posterior contraction `1 - var_post / var_prior` of a normalised parameter whose
/// posterior variance is `variance` ([`Posterior::contraction`]).
pub fn contraction_of(variance: f64) -> f64 {
    1.0 - variance / PRIOR_VARIANCE
}

/// Standard normal cumulative distribution.
pub fn normal_cdf(x: f64) -> f64 {
    0.5 * libm::erfc(-x / std::f64::consts::SQRT_2)
}

impl Posterior {
    /// A mixture without recalibration.
    pub fn mixture(weights: Vec<f64>, means: Vec<Vec<f64>>, stds: Vec<Vec<f64>>) -> Posterior {
        Posterior {
            weights,
            means,
            stds,
            recalibration: Vec::new(),
        }
    }

    /// The same mixture with the marginal recalibrations `maps` (one per parameter, or
    /// empty for none).
    pub fn recalibrated(mut self, maps: &[PitMap]) -> Posterior {
        self.recalibration = maps.to_vec();
        self
    }

    /// Number of parameters P.
    pub fn dim(&self) -> usize {
        self.means.first().map_or(0, Vec::len)
    }

    /// Untruncated marginal CDF of parameter `j` at `u`.
    fn raw_cdf(&self, j: usize, u: f64) -> f64 {
        self.weights
            .iter()
            .zip(&self.means)
            .zip(&self.stds)
            .map(|((w, m), s)| w * normal_cdf((u - m[j]) / s[j].max(1e-12)))
            .sum()
    }

    /// Marginal CDF of parameter `j` at `u`, truncated to [0, 1] and recalibrated.
    pub fn marginal_cdf(&self, j: usize, u: f64) -> f64 {
        self.marginal_cdf_in(j, u, self.edges(j))
    }

    /// [`Self::marginal_cdf`] with the untruncated CDF at the box's edges given
    /// ([`Self::edges`]: computed once for many evaluations).
    fn marginal_cdf_in(&self, j: usize, u: f64, edges: (f64, f64)) -> f64 {
        let c = self.truncated_cdf_in(j, u, edges);
        match self.recalibration.get(j) {
            Some(map) => map.apply(c),
            None => c,
        }
    }

    /// The untruncated marginal CDF of parameter `j` at the box's edges, `(F(0), F(1))`.
    fn edges(&self, j: usize) -> (f64, f64) {
        (self.raw_cdf(j, 0.0), self.raw_cdf(j, 1.0))
    }

    /// Marginal CDF of the truncated mixture, before recalibration.
    fn truncated_cdf(&self, j: usize, u: f64) -> f64 {
        self.truncated_cdf_in(j, u, self.edges(j))
    }

    /// [`Self::truncated_cdf`] with the edges given.
    fn truncated_cdf_in(&self, j: usize, u: f64, (lo, hi): (f64, f64)) -> f64 {
        if hi - lo < 1e-300 {
            // all mass outside the box: the nearest edge
            return if self.raw_cdf(j, 0.5) > 0.5 {
                f64::from(u >= 0.0)
            } else {
                f64::from(u >= 1.0)
            };
        }
        ((self.raw_cdf(j, u.clamp(0.0, 1.0)) - lo) / (hi - lo)).clamp(0.0, 1.0)
    }

    /// Marginal quantile of parameter `j` at level `q` in (0, 1), normalised units.
    pub fn quantile(&self, j: usize, q: f64) -> f64 {
        match self.recalibration.get(j) {
            Some(map) => self.truncated_quantile(j, map.inverse(q)),
            None => self.truncated_quantile(j, q),
        }
    }

    /// Quantile of the truncated mixture, before recalibration (bisection).
    fn truncated_quantile(&self, j: usize, q: f64) -> f64 {
        let edges = self.edges(j);
        let (mut a, mut b) = (0.0, 1.0);
        for _ in 0..60 {
            let m = 0.5 * (a + b);
            if self.truncated_cdf_in(j, m, edges) < q {
                a = m;
            } else {
                b = m;
            }
        }
        0.5 * (a + b)
    }

    /// Marginal mean and variance of parameter `j` (truncated), by the midpoint rule on
    /// 1000 cells of the CDF.
    pub fn marginal_moments(&self, j: usize) -> (f64, f64) {
        let n = 1000;
        let edges = self.edges(j);
        let (mut m1, mut m2) = (0.0, 0.0);
        let mut prev = 0.0;
        for i in 1..=n {
            let u = i as f64 / n as f64;
            let c = self.marginal_cdf_in(j, u, edges);
            let x = (i as f64 - 0.5) / n as f64;
            let p = c - prev;
            m1 += p * x;
            m2 += p * x * x;
            prev = c;
        }
        (m1, (m2 - m1 * m1).max(0.0))
    }

    /// Posterior contraction of parameter `j`: `1 - var_post / var_prior` (1: pinned, 0: the
    /// data tell nothing beyond the prior; down to -2, a posterior with its mass at the
    /// box's edges).
    pub fn contraction(&self, j: usize) -> f64 {
        contraction_of(self.marginal_moments(j).1)
    }

    /// `n` joint samples inside the box, (n, P). A component whose mass lies almost entirely
    /// outside the box gives up after 200 tries and clamps. With a recalibration, each
    /// coordinate is then moved to `F_j^-1(R_j^-1(F_j(x_j)))` (tabulated on 513 points and
    /// interpolated), so that the samples follow the recalibrated marginals.
    pub fn sample(&self, n: usize, rng: &mut Rng) -> Vec<Vec<f64>> {
        let mut draws = self.sample_mixture(n, rng);
        for (j, map) in self.recalibration.iter().enumerate() {
            if map.is_identity() {
                continue;
            }
            const GRID: usize = 512;
            let table: Vec<f64> = (0..=GRID)
                .map(|i| {
                    let x = i as f64 / GRID as f64;
                    self.truncated_quantile(j, map.inverse(self.truncated_cdf(j, x)))
                })
                .collect();
            for d in &mut draws {
                let x = d[j].clamp(0.0, 1.0) * GRID as f64;
                let i = (x.floor() as usize).min(GRID - 1);
                let f = x - i as f64;
                d[j] = table[i] + f * (table[i + 1] - table[i]);
            }
        }
        draws
    }

    /// Joint samples of the truncated mixture, before recalibration.
    fn sample_mixture(&self, n: usize, rng: &mut Rng) -> Vec<Vec<f64>> {
        let cum: Vec<f64> = self
            .weights
            .iter()
            .scan(0.0, |s, w| {
                *s += w;
                Some(*s)
            })
            .collect();
        let total = cum.last().copied().unwrap_or(1.0);
        (0..n)
            .map(|_| {
                let r = rng.uniform() * total;
                let k = cum.partition_point(|&c| c <= r).min(cum.len() - 1);
                let draw = |rng: &mut Rng| -> Vec<f64> {
                    self.means[k]
                        .iter()
                        .zip(&self.stds[k])
                        .map(|(m, s)| m + s * rng.normal())
                        .collect()
                };
                for _ in 0..200 {
                    let x = draw(rng);
                    if x.iter().all(|v| (0.0..=1.0).contains(v)) {
                        return x;
                    }
                }
                draw(rng).into_iter().map(|v| v.clamp(0.0, 1.0)).collect()
            })
            .collect()
    }

    /// Per component: log weight plus the log density of the coordinates `(index, value)`
    /// (normalised units, untruncated), (K,).
    fn component_log_densities(&self, coords: &[(usize, f64)]) -> Vec<f64> {
        self.weights
            .iter()
            .zip(&self.means)
            .zip(&self.stds)
            .map(|((w, m), s)| {
                w.max(1e-300).ln()
                    + coords
                        .iter()
                        .map(|&(j, v)| {
                            let sj = s[j].max(1e-12);
                            let z = (v - m[j]) / sj;
                            -0.5 * z * z - sj.ln() - 0.5 * (2.0 * std::f64::consts::PI).ln()
                        })
                        .sum::<f64>()
            })
            .collect()
    }

    /// Log density of the untruncated mixture at `u` (normalised units).
    pub fn log_density(&self, u: &[f64]) -> f64 {
        let coords: Vec<(usize, f64)> = u.iter().copied().enumerate().collect();
        let terms = self.component_log_densities(&coords);
        let mx = terms.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        mx + terms.iter().map(|t| (t - mx).exp()).sum::<f64>().ln()
    }

    /// Mean and covariance of `samples` (n, P).
    pub fn sample_moments(samples: &[Vec<f64>]) -> (Vec<f64>, Vec<Vec<f64>>) {
        let n = samples.len().max(1) as f64;
        let p = samples.first().map_or(0, Vec::len);
        let mut mean = vec![0.0; p];
        for s in samples {
            for (m, v) in mean.iter_mut().zip(s) {
                *m += v / n;
            }
        }
        let mut cov = vec![vec![0.0; p]; p];
        for s in samples {
            for i in 0..p {
                for j in 0..p {
                    cov[i][j] += (s[i] - mean[i]) * (s[j] - mean[j]) / (n - 1.0).max(1.0);
                }
            }
        }
        (mean, cov)
    }

    /// The mixture conditioned on known values `(index, value)` (normalised units): each
    /// component's weight is multiplied by its density at the known values (exact for a
    /// mixture of diagonal Gaussians), and the known coordinates are set to their values
    /// with a negligible spread.
    pub fn condition(&self, known: &[(usize, f64)]) -> Posterior {
        let logw = self.component_log_densities(known);
        let mx = logw.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let w: Vec<f64> = logw.iter().map(|l| (l - mx).exp()).collect();
        let total: f64 = w.iter().sum();
        let fix = |rows: &Vec<Vec<f64>>, value: &dyn Fn(f64) -> f64| -> Vec<Vec<f64>> {
            rows.iter()
                .map(|r| {
                    let mut r = r.clone();
                    for &(j, v) in known {
                        r[j] = value(v);
                    }
                    r
                })
                .collect()
        };
        Posterior {
            weights: w.iter().map(|v| v / total).collect(),
            means: fix(&self.means, &|v| v),
            stds: fix(&self.stds, &|_| 1e-9),
            recalibration: self.recalibration.clone(),
        }
    }

    /// The same mixture with every standard deviation of parameter `j` multiplied by
    /// `factors[j]`.
    pub fn scaled(&self, factors: &[f64]) -> Posterior {
        Posterior {
            weights: self.weights.clone(),
            means: self.means.clone(),
            stds: self
                .stds
                .iter()
                .map(|s| s.iter().zip(factors).map(|(s, f)| s * f).collect())
                .collect(),
            recalibration: self.recalibration.clone(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn single(m: f64, s: f64) -> Posterior {
        Posterior::mixture(vec![1.0], vec![vec![m]], vec![vec![s]])
    }

    #[test]
    fn narrow_gaussian_quantiles_and_contraction() {
        let p = single(0.4, 0.01);
        approx::assert_relative_eq!(p.quantile(0, 0.5), 0.4, epsilon = 1e-9);
        approx::assert_relative_eq!(p.quantile(0, 0.95), 0.4 + 0.016_448_536, epsilon = 1e-6);
        let (m, v) = p.marginal_moments(0);
        approx::assert_relative_eq!(m, 0.4, epsilon = 1e-6);
        approx::assert_relative_eq!(v, 1e-4, max_relative = 2e-3);
        approx::assert_relative_eq!(p.contraction(0), 1.0 - 12e-4, epsilon = 1e-5);
    }

    #[test]
    fn wide_gaussian_tends_to_the_uniform_prior() {
        let p = single(0.5, 100.0);
        approx::assert_relative_eq!(p.quantile(0, 0.05), 0.05, epsilon = 1e-4);
        approx::assert_relative_eq!(p.marginal_moments(0).1, PRIOR_VARIANCE, max_relative = 1e-3);
        assert!(p.contraction(0).abs() < 1e-3);
    }

    #[test]
    fn truncation_at_an_edge() {
        // half a Gaussian at 0: median at 0.6745 s
        let p = single(0.0, 0.1);
        approx::assert_relative_eq!(p.quantile(0, 0.5), 0.067_449, epsilon = 1e-5);
        let mut rng = Rng::new(4);
        let s = p.sample(4000, &mut rng);
        assert!(s.iter().all(|x| (0.0..=1.0).contains(&x[0])));
        let (m, _) = Posterior::sample_moments(&s);
        // mean of a half-normal: s sqrt(2/pi) = 0.0798
        approx::assert_relative_eq!(m[0], 0.0798, epsilon = 0.004);
    }

    #[test]
    fn conditioning_reweights_the_components() {
        let p = Posterior::mixture(
            vec![0.5, 0.5],
            vec![vec![0.2, 0.8], vec![0.7, 0.3]],
            vec![vec![0.05, 0.05], vec![0.05, 0.05]],
        );
        // knowing the first coordinate near the first component's mean leaves almost only it
        let c = p.condition(&[(0, 0.25)]);
        assert!(c.weights[0] > 0.999, "{:?}", c.weights);
        approx::assert_relative_eq!(c.quantile(1, 0.5), 0.8, epsilon = 1e-3);
        approx::assert_relative_eq!(c.quantile(0, 0.5), 0.25, epsilon = 1e-6);
        // exact weights at the midpoint: equal densities, equal weights
        let c = p.condition(&[(0, 0.45)]);
        approx::assert_relative_eq!(c.weights[0], 0.5, epsilon = 1e-12);
    }

    #[test]
    fn mixture_samples_follow_the_weights() {
        let p = Posterior::mixture(
            vec![0.25, 0.75],
            vec![vec![0.2, 0.8], vec![0.7, 0.3]],
            vec![vec![0.02, 0.02], vec![0.02, 0.02]],
        );
        let s = p.sample(4000, &mut Rng::new(9));
        let first = s.iter().filter(|x| x[0] < 0.45).count() as f64 / 4000.0;
        assert!((first - 0.25).abs() < 0.03, "{first}");
        // the two coordinates are anti-correlated through the components
        let (_, c) = Posterior::sample_moments(&s);
        assert!(c[0][1] < -0.5 * (c[0][0] * c[1][1]).sqrt());
        approx::assert_relative_eq!(p.marginal_cdf(0, 0.45), 0.25, epsilon = 1e-6);
        let ld = p.log_density(&[0.7, 0.3]);
        let expected =
            (0.75f64).ln() + 2.0 * (-(0.02f64).ln() - 0.5 * (2.0 * std::f64::consts::PI).ln());
        approx::assert_relative_eq!(ld, expected, epsilon = 1e-9);
    }

    #[test]
    fn pit_map_inverts_and_fits_an_empirical_cdf() {
        let pits: Vec<f64> = (0..1000)
            .map(|i| ((i as f64 + 0.5) / 1000.0).powi(2))
            .collect();
        let map = PitMap::fit(&pits, 40, 1e-6);
        // the PITs' CDF is sqrt(u)
        for u in [0.1, 0.25, 0.5, 0.81] {
            approx::assert_relative_eq!(map.apply(u), f64::sqrt(u), epsilon = 0.02);
            approx::assert_relative_eq!(map.inverse(map.apply(u)), u, epsilon = 1e-12);
        }
        assert!(PitMap::identity(40).is_identity() && !map.is_identity());
        assert!(PitMap::fit(&[], 40, 5.0).is_identity());
    }

    #[test]
    fn recalibration_narrows_a_too_wide_posterior_to_the_truth() {
        // truths ~ N(0.5, 0.1); the network says N(0.5, 0.2): its 50 % interval covers 0.82
        let wide = single(0.5, 0.2);
        let mut rng = Rng::new(3);
        let truths: Vec<f64> = (0..20_000).map(|_| 0.5 + 0.1 * rng.normal()).collect();
        let pits: Vec<f64> = truths.iter().map(|&t| wide.marginal_cdf(0, t)).collect();
        let cover50 = |pits: &[f64]| {
            pits.iter().filter(|u| (*u - 0.5).abs() <= 0.25).count() as f64 / pits.len() as f64
        };
        assert!(cover50(&pits) > 0.75);
        let map = PitMap::fit(&pits, 40, 5.0);
        let fixed = wide.clone().recalibrated(&[map]);
        // quantiles of N(0.5, 0.1): 0.5 +- 0.1645 at 5 / 95 %, +- 0.0674 at 25 / 75 %
        approx::assert_relative_eq!(fixed.quantile(0, 0.95), 0.6645, epsilon = 0.006);
        approx::assert_relative_eq!(fixed.quantile(0, 0.25), 0.4326, epsilon = 0.006);
        let pits: Vec<f64> = truths.iter().map(|&t| fixed.marginal_cdf(0, t)).collect();
        approx::assert_relative_eq!(cover50(&pits), 0.5, epsilon = 0.01);
        // the samples follow the recalibrated marginal
        let s = fixed.sample(20_000, &mut Rng::new(5));
        let (m, c) = Posterior::sample_moments(&s);
        approx::assert_relative_eq!(m[0], 0.5, epsilon = 0.003);
        approx::assert_relative_eq!(c[0][0].sqrt(), 0.1, epsilon = 0.004);
        approx::assert_relative_eq!(fixed.marginal_moments(0).1.sqrt(), 0.1, epsilon = 0.004);
    }
}
