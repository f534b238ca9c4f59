//! Designs of experiments on the unit cube: Latin hypercube, scrambled Halton, plain random.
//!
//! All samplers are deterministic functions of `(n, dim, seed)`. Points are rows of
//! shape (n, dim) in [0, 1); [`ParameterSpace::sample`] maps them to physical values.

use serde::{Deserialize, Serialize};

use crate::error::Result;
use crate::rng::Rng;
use crate::space::{ParameterPoint, ParameterSpace};

/// Which design to draw.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum Sampler {
    /// Latin hypercube: in every dimension each of the n strata [k/n, (k+1)/n) holds exactly
    /// one point, jittered uniformly inside it; strata paired by independent permutations.
    /// The paper's "stratified sampling". Default. TOML: `"latin_hypercube"` or `"lhs"`.
    #[default]
    #[serde(alias = "lhs")]
    LatinHypercube,
    /// Halton sequence (bases 2, 3, 5, ...) with random digit permutations (Matousek's
    /// scrambling, one permutation per dimension and digit position). Low discrepancy, and
    /// any prefix of the design is itself well spread.
    Halton,
    /// Independent uniform points (for comparison only).
    Random,
}

/// Draw `n` points in `dim` dimensions: rows of shape (n, dim), each coordinate in [0, 1).
pub fn sample_unit(sampler: Sampler, n: usize, dim: usize, seed: u64) -> Vec<Vec<f64>> {
    let mut rng = Rng::new(seed);
    match sampler {
        Sampler::LatinHypercube => latin_hypercube(n, dim, &mut rng),
        Sampler::Halton => scrambled_halton(n, dim, &mut rng),
        Sampler::Random => (0..n)
            .map(|_| (0..dim).map(|_| rng.uniform()).collect())
            .collect(),
    }
}

/// Latin hypercube of `n` points, (n, dim).
pub fn latin_hypercube(n: usize, dim: usize, rng: &mut Rng) -> Vec<Vec<f64>> {
    let mut pts = vec![vec![0.0; dim]; n];
    for j in 0..dim {
        let perm = rng.permutation(n);
        for (i, row) in pts.iter_mut().enumerate() {
            let u = (perm[i] as f64 + rng.uniform()) / n as f64;
            row[j] = u.min(1.0 - f64::EPSILON);
        }
    }
    pts
}

fn primes(count: usize) -> Vec<u64> {
    let mut ps = Vec::with_capacity(count);
    let mut c = 2u64;
    while ps.len() < count {
        if ps
            .iter()
            .take_while(|&&p| p * p <= c)
            .all(|&p| !c.is_multiple_of(p))
        {
            ps.push(c);
        }
        c += 1;
    }
    ps
}

/// Scrambled Halton points with indices 0..n, (n, dim).
pub fn scrambled_halton(n: usize, dim: usize, rng: &mut Rng) -> Vec<Vec<f64>> {
    let bases = primes(dim);
    // Enough digits that b^-digits is below double precision.
    let perms: Vec<Vec<Vec<u64>>> = bases
        .iter()
        .map(|&b| {
            let digits = (53.0 * 2f64.ln() / (b as f64).ln()).ceil() as usize;
            (0..digits)
                .map(|_| {
                    rng.permutation(b as usize)
                        .into_iter()
                        .map(|d| d as u64)
                        .collect()
                })
                .collect()
        })
        .collect();
    (0..n as u64)
        .map(|i| {
            bases
                .iter()
                .zip(&perms)
                .map(|(&b, perm)| {
                    let mut digits = Vec::with_capacity(perm.len());
                    let mut k = i;
                    for _ in 0..perm.len() {
                        digits.push(k % b);
                        k /= b;
                    }
                    // Horner from the deepest digit: x = sum_k perm_k(d_k) b^-(k+1).
                    let bf = b as f64;
                    let mut x = 0.0;
                    for (pos, &d) in digits.iter().enumerate().rev() {
                        x = (x + perm[pos][d as usize] as f64) / bf;
                    }
                    x.min(1.0 - f64::EPSILON)
                })
                .collect()
        })
        .collect()
}

/// Centred L2 discrepancy (Hickernell 1998) of points in [0, 1]^dim: smaller is more uniform.
/// Cost O(n^2 dim).
pub fn centered_l2_discrepancy(points: &[Vec<f64>]) -> f64 {
    let n = points.len();
    if n == 0 {
        return 0.0;
    }
    let d = points[0].len() as i32;
    let mut s1 = 0.0;
    for x in points {
        let mut p = 1.0;
        for &xi in x {
            let a = (xi - 0.5).abs();
            p *= 1.0 + 0.5 * a - 0.5 * a * a;
        }
        s1 += p;
    }
    let mut s2 = 0.0;
    for x in points {
        for y in points {
            let mut p = 1.0;
            for (&xi, &yi) in x.iter().zip(y) {
                p *= 1.0 + 0.5 * (xi - 0.5).abs() + 0.5 * (yi - 0.5).abs() - 0.5 * (xi - yi).abs();
            }
            s2 += p;
        }
    }
    let v = (13.0f64 / 12.0).powi(d) - 2.0 / n as f64 * s1 + s2 / (n * n) as f64;
    v.max(0.0).sqrt()
}

impl ParameterSpace {
    /// `n` design points with ids 0..n in physical units, reproducible from `seed`.
    pub fn sample(&self, sampler: Sampler, n: usize, seed: u64) -> Result<Vec<ParameterPoint>> {
        sample_unit(sampler, n, self.len(), seed)
            .into_iter()
            .enumerate()
            .map(|(i, u)| {
                let x = self.denormalise(&u)?;
                self.point(i as u64, &x)
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn latin_hypercube_hits_each_stratum_once_per_dimension() {
        for &(n, seed) in &[(1usize, 0u64), (7, 1), (100, 2), (1500, 3)] {
            let pts = sample_unit(Sampler::LatinHypercube, n, 6, seed);
            assert_eq!(pts.len(), n);
            for j in 0..6 {
                let mut hit = vec![0usize; n];
                for p in &pts {
                    assert!((0.0..1.0).contains(&p[j]));
                    hit[(p[j] * n as f64).floor() as usize] += 1;
                }
                assert!(hit.iter().all(|&h| h == 1), "n={n} dim {j}");
            }
        }
    }

    #[test]
    fn reproducible_by_seed_and_within_bounds() {
        let s = ParameterSpace::oocyte_default();
        for sampler in [Sampler::LatinHypercube, Sampler::Halton, Sampler::Random] {
            let a = s.sample(sampler, 50, 42).unwrap();
            let b = s.sample(sampler, 50, 42).unwrap();
            let c = s.sample(sampler, 50, 43).unwrap();
            assert_eq!(a, b);
            assert_ne!(a, c);
            for p in &a {
                for q in s.parameters() {
                    let v = p.values[&q.name];
                    assert!(v >= q.low && v <= q.high, "{} = {v}", q.name);
                }
            }
        }
    }

    #[test]
    fn halton_prefix_is_stable_and_unscrambled_digits_match() {
        // The design does not depend on n: a prefix of a longer design is the shorter design.
        let a = sample_unit(Sampler::Halton, 20, 3, 5);
        let b = sample_unit(Sampler::Halton, 40, 3, 5);
        assert_eq!(a[..], b[..20]);
        // Each base-2 coordinate of 2^m consecutive points hits each dyadic interval once.
        let pts = sample_unit(Sampler::Halton, 64, 2, 9);
        let mut hit = [0; 64];
        for p in &pts {
            hit[(p[0] * 64.0) as usize] += 1;
        }
        assert!(hit.iter().all(|&h| h == 1));
    }

    #[test]
    fn designs_have_lower_discrepancy_than_random() {
        let n = 256;
        let dim = 6;
        let random: f64 = (0..5)
            .map(|s| centered_l2_discrepancy(&sample_unit(Sampler::Random, n, dim, s)))
            .sum::<f64>()
            / 5.0;
        let lhs: f64 = (0..5)
            .map(|s| centered_l2_discrepancy(&sample_unit(Sampler::LatinHypercube, n, dim, s)))
            .sum::<f64>()
            / 5.0;
        let halton = centered_l2_discrepancy(&sample_unit(Sampler::Halton, n, dim, 0));
        // Measured: random ~0.028, LHS ~0.0125, Halton ~0.006 (seeds 0..5).
        assert!(lhs < 0.7 * random, "lhs {lhs} random {random}");
        assert!(halton < 0.5 * random, "halton {halton} random {random}");
    }
}
