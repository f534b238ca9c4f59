//! From [`SampleOutputs`] to the network's input vector: resampling and normalisation.
//!
//! A feature vector is, in order: each history of [`InputSpec::histories`] resampled
//! linearly onto `n_points` equally spaced times in `[t_start_s, t_end_s]` (constant
//! extrapolation at the ends) and transformed by [`ForceTransform`], then each contour of
//! [`InputSpec::contours`] as is; then every feature is standardised with the mean and
//! standard deviation computed on the training split ([`Normalisation`]). Shape
//! (n_features,) = (sum of n_points + sum of contour lengths,).

use serde::{Deserialize, Serialize};

use crate::dataset::{ForceHistory, SampleOutputs};
use crate::error::{Error, Result};

/// One force history input.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct HistoryInput {
    /// Template name (`"flat"`, `"sharp"`).
    pub name: String,
    /// First resampling time, s.
    pub t_start_s: f64,
    /// Last resampling time, s.
    pub t_end_s: f64,
    /// Number of resampled points.
    pub n_points: usize,
}

/// One contour input (a fixed-length vector, um).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ContourInput {
    /// Contour name as in [`SampleOutputs::contours`].
    pub name: String,
    /// Vector length.
    pub len: usize,
}

/// Which inputs a model reads.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct InputSpec {
    /// Force histories, in feature order.
    pub histories: Vec<HistoryInput>,
    /// Contours, after the histories.
    #[serde(default)]
    pub contours: Vec<ContourInput>,
}

impl InputSpec {
    /// Total feature count.
    pub fn n_features(&self) -> usize {
        self.histories.iter().map(|h| h.n_points).sum::<usize>()
            + self.contours.iter().map(|c| c.len).sum::<usize>()
    }
}

/// Force transform applied before standardisation.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ForceTransform {
    /// asinh(F / scale): linear near zero, logarithmic for F >> scale, so that a modulus
    /// factor becomes an additive shift (the parameters are log-uniform).
    Asinh,
    /// F / scale (the paper's plain scaling).
    Linear,
}

/// Input normalisation, fitted on the training split and stored in `model.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Normalisation {
    /// Transform of forces.
    pub transform: ForceTransform,
    /// Force scale per history (median |F| over the training data), nN. Shape (n_histories,).
    pub force_scale_nn: Vec<f64>,
    /// Whether consecutive differences of the transformed histories are appended.
    #[serde(default)]
    pub differences: bool,
    /// Per-feature mean after the transform. Shape (n_outputs,): histories, contours, then
    /// differences.
    pub mean: Vec<f64>,
    /// Per-feature standard deviation (1 where a feature is constant). Shape as `mean`.
    pub std: Vec<f64>,
    /// Optional PCA whitening after standardisation: the network then reads
    /// (n_components,) inputs `y_i = (v_i . z) / sqrt(lambda_i)`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub whitening: Option<Whitening>,
}

/// PCA whitening of the standardised features, fitted on the training split.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Whitening {
    /// Principal directions divided by sqrt(eigenvalue), largest variance first.
    /// Shape (n_components, n_features).
    pub components: Vec<Vec<f64>>,
    /// Eigenvalues of the kept directions (variance along each). Shape (n_components,).
    pub eigenvalues: Vec<f64>,
}

/// Eigen-decomposition of a symmetric matrix (nalgebra's `SymmetricEigen`: Householder
/// tridiagonalisation and implicit QR). Returns (eigenvalues, eigenvectors as rows), sorted
/// by decreasing eigenvalue. `a` is (n, n), row-major.
pub fn symmetric_eigen(a: Vec<Vec<f64>>) -> (Vec<f64>, Vec<Vec<f64>>) {
    let n = a.len();
    let m = nalgebra::DMatrix::from_fn(n, n, |i, j| a[i][j]);
    let e = m.symmetric_eigen();
    let mut idx: Vec<usize> = (0..n).collect();
    idx.sort_by(|&i, &j| e.eigenvalues[j].total_cmp(&e.eigenvalues[i]));
    let vals = idx.iter().map(|&i| e.eigenvalues[i]).collect();
    let vecs = idx
        .iter()
        .map(|&i| e.eigenvectors.column(i).iter().copied().collect())
        .collect();
    (vals, vecs)
}

impl Whitening {
    /// Fit on standardised rows (n_samples, n_features): keep at most `max_components`
    /// directions with eigenvalue above `rel_floor` times the largest.
    #[allow(clippy::needless_range_loop)]
    pub fn fit(rows: &[Vec<f64>], max_components: usize, rel_floor: f64) -> Self {
        let nf = rows.first().map_or(0, |r| r.len());
        let n = rows.len().max(1) as f64;
        let mut cov = vec![vec![0.0; nf]; nf];
        for r in rows {
            for i in 0..nf {
                for j in i..nf {
                    cov[i][j] += r[i] * r[j] / n;
                }
            }
        }
        for i in 0..nf {
            for j in 0..i {
                cov[i][j] = cov[j][i];
            }
        }
        let (vals, vecs) = symmetric_eigen(cov);
        let top = vals.first().copied().unwrap_or(1.0).max(1e-300);
        let mut components = Vec::new();
        let mut eigenvalues = Vec::new();
        for (l, v) in vals.iter().zip(vecs) {
            if components.len() >= max_components || *l <= rel_floor * top {
                break;
            }
            let s = 1.0 / l.sqrt();
            components.push(v.iter().map(|x| x * s).collect());
            eigenvalues.push(*l);
        }
        Whitening {
            components,
            eigenvalues,
        }
    }

    /// Project one standardised vector: (n_features,) -> (n_components,).
    pub fn project(&self, z: &[f64]) -> Vec<f64> {
        self.components
            .iter()
            .map(|c| c.iter().zip(z).map(|(a, b)| a * b).sum())
            .collect()
    }
}

/// Linear interpolation of `h` at `n` equally spaced times in [t0, t1] (constant outside the
/// history's own time range). `n >= 2`.
pub fn resample(h: &ForceHistory, t0: f64, t1: f64, n: usize) -> Vec<f64> {
    let mut out = Vec::with_capacity(n);
    let mut j = 0;
    let last = h.time_s.len() - 1;
    for i in 0..n {
        let t = if n == 1 {
            t0
        } else {
            t0 + (t1 - t0) * i as f64 / (n - 1) as f64
        };
        if t <= h.time_s[0] {
            out.push(h.force_nn[0]);
            continue;
        }
        if t >= h.time_s[last] {
            out.push(h.force_nn[last]);
            continue;
        }
        while h.time_s[j + 1] < t {
            j += 1;
        }
        let (ta, tb) = (h.time_s[j], h.time_s[j + 1]);
        let w = (t - ta) / (tb - ta);
        out.push(h.force_nn[j] * (1.0 - w) + h.force_nn[j + 1] * w);
    }
    out
}

/// Resampled histories and contours of one sample, before any transform. Shape (n_features,).
pub fn raw_features(spec: &InputSpec, outputs: &SampleOutputs) -> Result<Vec<f64>> {
    let mut x = Vec::with_capacity(spec.n_features());
    for hi in &spec.histories {
        let h = outputs
            .histories
            .get(&hi.name)
            .ok_or_else(|| Error::MissingInput {
                name: hi.name.clone(),
                available: outputs.histories.keys().cloned().collect(),
            })?;
        h.validate(&hi.name)?;
        let span = h.time_s[h.time_s.len() - 1] - h.time_s[0];
        let need = hi.t_end_s - hi.t_start_s;
        // Allow one sampling interval of slack at either end, not more.
        let dt = span / (h.time_s.len() - 1) as f64;
        if h.time_s[0] > hi.t_start_s + dt || h.time_s[h.time_s.len() - 1] < hi.t_end_s - dt {
            return Err(Error::InvalidInput {
                name: hi.name.clone(),
                message: format!(
                    "covers {:.3}..{:.3} s but the model needs {:.3}..{:.3} s ({need:.3} s)",
                    h.time_s[0],
                    h.time_s[h.time_s.len() - 1],
                    hi.t_start_s,
                    hi.t_end_s
                ),
            });
        }
        x.extend(resample(h, hi.t_start_s, hi.t_end_s, hi.n_points));
    }
    for ci in &spec.contours {
        let c = outputs
            .contours
            .get(&ci.name)
            .ok_or_else(|| Error::MissingInput {
                name: ci.name.clone(),
                available: outputs.contours.keys().cloned().collect(),
            })?;
        if c.len() != ci.len {
            return Err(Error::WrongLength {
                what: format!("contour `{}`", ci.name),
                expected: ci.len,
                got: c.len(),
            });
        }
        if c.iter().any(|v| !v.is_finite()) {
            return Err(Error::InvalidInput {
                name: ci.name.clone(),
                message: "non-finite contour value".into(),
            });
        }
        x.extend_from_slice(c);
    }
    Ok(x)
}

fn apply_transform(spec: &InputSpec, transform: ForceTransform, scale: &[f64], x: &mut [f64]) {
    let mut k = 0;
    for (hi, &s) in spec.histories.iter().zip(scale) {
        for v in &mut x[k..k + hi.n_points] {
            *v = match transform {
                ForceTransform::Asinh => (*v / s).asinh(),
                ForceTransform::Linear => *v / s,
            };
        }
        k += hi.n_points;
    }
}

impl Normalisation {
    /// Fit on raw training features (rows of [`raw_features`]). With `standardise_histories`
    /// false, history features keep mean 0 and std 1 (only the transform); contour features
    /// are always standardised. With `differences`, the consecutive differences of each
    /// transformed history are appended (standardised like the histories): the shape of
    /// the relaxation, which the levels carry only as tiny differences of large numbers.
    pub fn fit(
        spec: &InputSpec,
        rows: &[Vec<f64>],
        transform: ForceTransform,
        standardise_histories: bool,
        differences: bool,
    ) -> Self {
        let mut force_scale_nn = Vec::new();
        let mut k = 0;
        for hi in &spec.histories {
            let mut mags: Vec<f64> = rows
                .iter()
                .flat_map(|r| r[k..k + hi.n_points].iter().map(|v| v.abs()))
                .filter(|v| *v > 0.0)
                .collect();
            mags.sort_by(f64::total_cmp);
            let median = if mags.is_empty() {
                1.0
            } else {
                mags[mags.len() / 2]
            };
            force_scale_nn.push(median);
            k += hi.n_points;
        }
        let mut norm = Normalisation {
            transform,
            force_scale_nn,
            differences,
            mean: Vec::new(),
            std: Vec::new(),
            whitening: None,
        };
        let transformed: Vec<Vec<f64>> = rows.iter().map(|r| norm.transformed(spec, r)).collect();
        let nf = transformed.first().map_or(0, |r| r.len());
        let n_hist: usize = spec.histories.iter().map(|h| h.n_points).sum();
        let n_contour: usize = spec.contours.iter().map(|c| c.len).sum();
        let n = transformed.len().max(1) as f64;
        norm.mean = vec![0.0; nf];
        norm.std = vec![1.0; nf];
        for j in 0..nf {
            let is_contour = j >= n_hist && j < n_hist + n_contour;
            if !is_contour && !standardise_histories {
                continue;
            }
            let m = transformed.iter().map(|r| r[j]).sum::<f64>() / n;
            let v = transformed.iter().map(|r| (r[j] - m).powi(2)).sum::<f64>() / n;
            norm.mean[j] = m;
            norm.std[j] = if v.sqrt() > 1e-12 * (1.0 + m.abs()) {
                v.sqrt()
            } else {
                1.0
            };
        }
        norm
    }

    /// Raw features -> transformed histories, contours, then differences (if enabled).
    fn transformed(&self, spec: &InputSpec, raw: &[f64]) -> Vec<f64> {
        let mut x = raw.to_vec();
        apply_transform(spec, self.transform, &self.force_scale_nn, &mut x);
        if self.differences {
            let mut k = 0;
            for hi in &spec.histories {
                for i in 1..hi.n_points {
                    x.push(x[k + i] - x[k + i - 1]);
                }
                k += hi.n_points;
            }
        }
        x
    }

    /// Number of network inputs.
    pub fn n_outputs(&self, spec: &InputSpec) -> usize {
        match &self.whitening {
            Some(w) => w.components.len(),
            None => {
                let diffs: usize = if self.differences {
                    spec.histories.iter().map(|h| h.n_points - 1).sum()
                } else {
                    0
                };
                spec.n_features() + diffs
            }
        }
    }

    /// Transform and standardise one raw feature vector (no whitening).
    pub fn standardised(&self, spec: &InputSpec, raw: &[f64]) -> Vec<f64> {
        let mut x = self.transformed(spec, raw);
        for ((v, m), s) in x.iter_mut().zip(&self.mean).zip(&self.std) {
            *v = (*v - m) / s;
        }
        x
    }

    /// Transform, standardise (and whiten, if fitted) one raw feature vector.
    /// Shape (n_features,) -> (n_outputs,).
    pub fn apply_vec(&self, spec: &InputSpec, raw: Vec<f64>) -> Vec<f64> {
        let x = self.standardised(spec, &raw);
        match &self.whitening {
            Some(w) => w.project(&x),
            None => x,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn jacobi_eigen_and_whitening_give_unit_covariance() {
        let a = vec![
            vec![4.0, 1.0, 0.5],
            vec![1.0, 3.0, 0.2],
            vec![0.5, 0.2, 1.0],
        ];
        let (vals, vecs) = symmetric_eigen(a.clone());
        for (l, v) in vals.iter().zip(&vecs) {
            for i in 0..3 {
                let av: f64 = (0..3).map(|k| a[i][k] * v[k]).sum();
                assert_relative_eq!(av, l * v[i], epsilon = 1e-12);
            }
        }
        assert!(vals[0] >= vals[1] && vals[1] >= vals[2]);
        let mut rng = crate::rng::Rng::new(3);
        let rows: Vec<Vec<f64>> = (0..2000)
            .map(|_| {
                let (u, w) = (rng.normal(), rng.normal());
                vec![u, 0.5 * u + 0.01 * w, -u]
            })
            .collect();
        // Rank 2 (u and w): the null direction is dropped.
        let wh = Whitening::fit(&rows, 10, 1e-12);
        assert_eq!(wh.components.len(), 2);
        let y: Vec<Vec<f64>> = rows.iter().map(|r| wh.project(r)).collect();
        for i in 0..2 {
            for j in 0..2 {
                let c: f64 = y.iter().map(|r| r[i] * r[j]).sum::<f64>() / 2000.0;
                assert_relative_eq!(c, if i == j { 1.0 } else { 0.0 }, epsilon = 1e-9);
            }
        }
    }

    #[test]
    fn resampling_is_exact_on_lines_and_checks_coverage() {
        let h = ForceHistory {
            time_s: (0..=20).map(|i| i as f64 * 0.5).collect(),
            force_nn: (0..=20).map(|i| 3.0 * i as f64 * 0.5 + 1.0).collect(),
        };
        let r = resample(&h, 0.0, 10.0, 7);
        for (i, v) in r.iter().enumerate() {
            assert_relative_eq!(*v, 3.0 * (10.0 * i as f64 / 6.0) + 1.0, epsilon = 1e-12);
        }
        let spec = InputSpec {
            histories: vec![HistoryInput {
                name: "flat".into(),
                t_start_s: 0.0,
                t_end_s: 60.0,
                n_points: 5,
            }],
            contours: vec![],
        };
        let mut o = SampleOutputs::default();
        o.histories.insert("flat".into(), h);
        let e = raw_features(&spec, &o).unwrap_err();
        assert_eq!(
            e.to_string(),
            "input `flat`: covers 0.000..10.000 s but the model needs 0.000..60.000 s (60.000 s)"
        );
        let e = raw_features(&spec, &SampleOutputs::default()).unwrap_err();
        assert_eq!(e.to_string(), "input `flat` is missing: the sample has []");
    }
}
