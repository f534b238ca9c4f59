//! The measurement model: what a measured force curve carries beyond the simulated force.
//!
//! One model serves training and use. Training draws a [`MeasurementDraw`] per augmented
//! copy of a simulated sample, the forward model's owner (the `calib` crate) turns the clean
//! history into a raw record with it (approach, baseline offset and drift, noise, contact-time
//! error, force-scale error) and cleans that record with the very code that cleans an
//! experiment; the network learns from what cleaning returns. The ranges are stored in
//! `model.json` ([`crate::ModelCard::measurement`]).
//!
//! Fractions are of the curve's peak force; times in s.
//!
//! The discretisation difference between meshes is part of the model too
//! ([`MeshDiscrepancy`]): pairs of the same parameters simulated on the training mesh and on
//! a finer one give relative difference curves, and a draw scales one of them onto a clean
//! history before the measurement is synthesised.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use crate::dataset::{Dataset, ForceHistory, SampleOutputs};
use crate::error::{Error, Result};
use crate::rng::Rng;

/// Ranges of the measurement effects (see the module docs). Every draw is independent.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MeasurementModel {
    /// White force noise, standard deviation as a fraction of the peak force, drawn
    /// log-uniform in `[low, high]`.
    pub white_noise: [f64; 2],
    /// Low-frequency noise (an Ornstein-Uhlenbeck process): its standard deviation as a
    /// fraction of the peak is drawn uniform in `[0, low_frequency_noise]`.
    pub low_frequency_noise: f64,
    /// Correlation time of the low-frequency noise, s, log-uniform in `[low, high]`.
    pub low_frequency_time_s: [f64; 2],
    /// Baseline offset of the raw record, fraction of the peak, uniform in `[-v, v]`.
    pub baseline_offset: f64,
    /// Baseline drift of the raw record, fraction of the peak per second, uniform in `[-v, v]`.
    pub baseline_drift_per_s: f64,
    /// Probability that a record holds raw indenter positions with an approach before
    /// contact (contact then found from the force signal); otherwise the record starts at
    /// the instrument's contact with a depth column.
    pub approach_probability: f64,
    /// Approach duration before contact, s, uniform in `[low, high]`.
    pub approach_s: [f64; 2],
    /// Error of the instrument's contact time in records without an approach, s, uniform in
    /// `[-v, v]` (the depth column is shifted by it).
    pub contact_time_error_s: f64,
    /// Force-scale (sensor calibration) error, relative, uniform in `[-v, v]`.
    pub force_scale_error: f64,
    /// Scale of the mesh discrepancy curves, uniform in `[low, high]` (1: the finer mesh of
    /// the pairs; 2: about the reference mesh, whose error is twice the pairs' difference).
    pub mesh_discrepancy_scale: [f64; 2],
    /// Pixel noise of the contours: the standard deviation of every contour value (a
    /// radius, um), drawn uniform in `[low, high]` per sample, each value independent.
    /// `[0, 0]` (the default of a model card without the field) leaves contours clean.
    #[serde(default)]
    pub contour_noise_um: [f64; 2],
    /// Augmented copies of each training sample.
    pub copies: usize,
}

impl Default for MeasurementModel {
    /// The ranges the shipped models are trained with: noise 0.2-3 % of the peak, up to
    /// 1 % low-frequency noise with 2-20 s correlation, baselines of up to 5 % of the peak
    /// drifting up to 0.05 %/s, half the records with a 3-10 s approach, contact-time error
    /// up to 0.3 s, force scale within 3 %, mesh discrepancy scaled by -0.5 to 2.5, contour
    /// pixel noise of 0-0.6 um (from sharp, simulated contours to about two pixels of a 20x
    /// bright-field image: a network that has seen sharp contours reads them as such).
    fn default() -> Self {
        MeasurementModel {
            white_noise: [0.002, 0.03],
            low_frequency_noise: 0.01,
            low_frequency_time_s: [2.0, 20.0],
            baseline_offset: 0.05,
            baseline_drift_per_s: 5e-4,
            approach_probability: 0.5,
            approach_s: [3.0, 10.0],
            contact_time_error_s: 0.3,
            force_scale_error: 0.03,
            mesh_discrepancy_scale: [-0.5, 2.5],
            contour_noise_um: [0.0, 0.6],
            copies: 8,
        }
    }
}

/// One realisation of the measurement effects, shared by every curve of one sample (the
/// same sensor) except the noise, which each curve draws from `noise_seed`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MeasurementDraw {
    /// White noise, fraction of the peak.
    pub white_noise: f64,
    /// Low-frequency noise standard deviation, fraction of the peak.
    pub low_frequency_noise: f64,
    /// Its correlation time, s.
    pub low_frequency_time_s: f64,
    /// Baseline offset, fraction of the peak.
    pub baseline_offset: f64,
    /// Baseline drift, fraction of the peak per s.
    pub baseline_drift_per_s: f64,
    /// Approach before contact, s (None: the record starts at the instrument's contact).
    pub approach_s: Option<f64>,
    /// Contact-time error of a record without approach, s.
    pub contact_time_error_s: f64,
    /// Force scale factor (1 + error).
    pub force_scale: f64,
    /// Mesh discrepancy: (index of the pair, scale), if the model has pairs.
    pub mesh_discrepancy: Option<(usize, f64)>,
    /// Seed of the noise sequences.
    pub noise_seed: u64,
    /// Contour pixel noise, standard deviation in um (0: clean contours).
    #[serde(default)]
    pub contour_noise_um: f64,
}

fn uniform_in(rng: &mut Rng, lo: f64, hi: f64) -> f64 {
    lo + (hi - lo) * rng.uniform()
}

fn log_uniform_in(rng: &mut Rng, lo: f64, hi: f64) -> f64 {
    if lo > 0.0 && hi > lo {
        (lo.ln() + (hi.ln() - lo.ln()) * rng.uniform()).exp()
    } else {
        lo
    }
}

impl MeasurementModel {
    /// No measurement effects at all (a draw of it returns the clean curve, contact known).
    pub fn none() -> Self {
        MeasurementModel {
            white_noise: [0.0, 0.0],
            low_frequency_noise: 0.0,
            low_frequency_time_s: [1.0, 1.0],
            baseline_offset: 0.0,
            baseline_drift_per_s: 0.0,
            approach_probability: 0.0,
            approach_s: [0.0, 0.0],
            contact_time_error_s: 0.0,
            force_scale_error: 0.0,
            mesh_discrepancy_scale: [0.0, 0.0],
            contour_noise_um: [0.0, 0.0],
            copies: 1,
        }
    }

    /// The measurement of the held-out validation and demo experiments: 1 % white noise, a
    /// baseline offset of up to 5 % of the peak drifting up to 0.02 % of the peak per s, half
    /// the records with a 6 s approach, the others from an instrument's contact up to 0.2 s
    /// off; contour pixel noise of 0.3 um; no force-scale error, no mesh discrepancy (the
    /// experiments come from a finer mesh themselves).
    pub fn validation() -> Self {
        MeasurementModel {
            white_noise: [0.01, 0.01],
            low_frequency_noise: 0.0,
            low_frequency_time_s: [5.0, 5.0],
            baseline_offset: 0.05,
            baseline_drift_per_s: 2e-4,
            approach_probability: 0.5,
            approach_s: [6.0, 6.0],
            contact_time_error_s: 0.2,
            force_scale_error: 0.0,
            mesh_discrepancy_scale: [0.0, 0.0],
            contour_noise_um: [0.3, 0.3],
            copies: 1,
        }
    }

    /// Checks the ranges: finite, non-negative where they must be, `low <= high`.
    pub fn validate(&self) -> Result<()> {
        let bad = |message: String| Error::InvalidConfig {
            what: "measurement model",
            message,
        };
        let pairs = [
            ("white_noise", self.white_noise),
            ("low_frequency_time_s", self.low_frequency_time_s),
            ("approach_s", self.approach_s),
            ("mesh_discrepancy_scale", self.mesh_discrepancy_scale),
            ("contour_noise_um", self.contour_noise_um),
        ];
        for (name, [lo, hi]) in pairs {
            if !(lo.is_finite() && hi.is_finite() && lo <= hi) {
                return Err(bad(format!(
                    "{name} = [{lo}, {hi}] needs finite low <= high"
                )));
            }
        }
        for (name, v) in [
            ("white_noise", self.white_noise[0]),
            ("low_frequency_noise", self.low_frequency_noise),
            ("low_frequency_time_s", self.low_frequency_time_s[0]),
            ("baseline_offset", self.baseline_offset),
            ("baseline_drift_per_s", self.baseline_drift_per_s),
            ("approach_s", self.approach_s[0]),
            ("contact_time_error_s", self.contact_time_error_s),
            ("force_scale_error", self.force_scale_error),
            ("contour_noise_um", self.contour_noise_um[0]),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(bad(format!("{name} = {v} must be finite and >= 0")));
            }
        }
        if !(0.0..=1.0).contains(&self.approach_probability) {
            return Err(bad(format!(
                "approach_probability = {} must be in [0, 1]",
                self.approach_probability
            )));
        }
        if self.force_scale_error >= 0.5 {
            return Err(bad(format!(
                "force_scale_error = {} must be below 0.5",
                self.force_scale_error
            )));
        }
        if self.copies == 0 {
            return Err(bad("copies must be at least 1".into()));
        }
        Ok(())
    }

    /// One realisation; `n_pairs` is the number of mesh discrepancy pairs available (0: none).
    /// The contour noise is drawn from a stream of its own (seeded by the force noise's
    /// seed), so the force effects of a draw do not depend on whether contours are read.
    pub fn draw(&self, rng: &mut Rng, n_pairs: usize) -> MeasurementDraw {
        let [w0, w1] = self.white_noise;
        let [t0, t1] = self.low_frequency_time_s;
        let approach = rng.uniform() < self.approach_probability;
        let [a0, a1] = self.approach_s;
        let [m0, m1] = self.mesh_discrepancy_scale;
        let mut draw = MeasurementDraw {
            white_noise: log_uniform_in(rng, w0, w1),
            low_frequency_noise: self.low_frequency_noise * rng.uniform(),
            low_frequency_time_s: log_uniform_in(rng, t0, t1),
            baseline_offset: uniform_in(rng, -self.baseline_offset, self.baseline_offset),
            baseline_drift_per_s: uniform_in(
                rng,
                -self.baseline_drift_per_s,
                self.baseline_drift_per_s,
            ),
            approach_s: approach.then(|| uniform_in(rng, a0, a1)),
            contact_time_error_s: uniform_in(
                rng,
                -self.contact_time_error_s,
                self.contact_time_error_s,
            ),
            force_scale: 1.0 + uniform_in(rng, -self.force_scale_error, self.force_scale_error),
            mesh_discrepancy: if n_pairs > 0 && (m0 != 0.0 || m1 != 0.0) {
                Some((rng.below(n_pairs), uniform_in(rng, m0, m1)))
            } else {
                None
            },
            noise_seed: rng.next_u64(),
            contour_noise_um: 0.0,
        };
        let [lo, hi] = self.contour_noise_um;
        if hi > 0.0 {
            let mut stream = Rng::with_stream(draw.noise_seed, MeasurementDraw::CONTOUR_STREAM);
            draw.contour_noise_um = uniform_in(&mut stream, lo, hi);
        }
        draw
    }
}

impl MeasurementDraw {
    /// Stream of the contour noise's draws, beside the force noise's ([`Rng::with_stream`]).
    pub const CONTOUR_STREAM: u64 = 0x636f_6e74;

    /// Adds the draw's contour pixel noise to `values` (one contour's radii, um): independent
    /// normal deviates from a stream of the noise seed and `salt` (each contour its own).
    pub fn add_contour_noise(&self, values: &mut [f64], salt: u64) {
        if self.contour_noise_um <= 0.0 {
            return;
        }
        let mut rng = Rng::with_stream(self.noise_seed ^ salt, Self::CONTOUR_STREAM + 1);
        for v in values {
            *v += self.contour_noise_um * rng.normal();
        }
    }
}

/// One relative difference curve: (time_s, delta).
pub type DifferenceCurve = (Vec<f64>, Vec<f64>);

/// Relative difference curves between a finer mesh and the training mesh, per history name
/// of the training set: `delta(t) = (F_fine(t) - F_train(t)) / max(|F_train(t)|, 0.05 peak)`.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct MeshDiscrepancy {
    /// History name (of the training set) -> pairs, each (time_s, delta).
    pub curves: BTreeMap<String, Vec<DifferenceCurve>>,
    /// Contour key (of the training set) -> pairs, each the fine contour minus the training
    /// one (um, value by value), when both sets record that contour; the same pairs, in the
    /// same order, as `curves`.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub contours: BTreeMap<String, Vec<Vec<f64>>>,
}

impl MeshDiscrepancy {
    /// Pairs the samples of `train` and `fine` by id. `names` maps each history name of the
    /// training set to the name of the same scene in the fine set (e.g. `"flat:fast"` ->
    /// `"flat:balanced"`). Samples missing in either set, or failed, are skipped. When the
    /// fine set records contours, every contour of a training history (key
    /// `"<history>/<rest>"`) pairs with the fine set's `"<fine name>/<rest>"`, and a sample
    /// without all of them is skipped too.
    pub fn from_pairs(train: &Dataset, fine: &Dataset, names: &[(String, String)]) -> Result<Self> {
        let fine_by_id: BTreeMap<u64, &SampleOutputs> = fine
            .records
            .iter()
            .filter_map(|r| r.outputs.as_ref().map(|o| (r.id, o)))
            .collect();
        let fine_has_contours = fine_by_id.values().any(|o| !o.contours.is_empty());
        let mut curves: BTreeMap<String, Vec<DifferenceCurve>> = BTreeMap::new();
        let mut contours: BTreeMap<String, Vec<Vec<f64>>> = BTreeMap::new();
        for r in &train.records {
            let (Some(o), Some(f)) = (r.outputs.as_ref(), fine_by_id.get(&r.id)) else {
                continue;
            };
            let mut per = Vec::new();
            let mut per_contour = Vec::new();
            let mut complete = true;
            for (tn, fname) in names {
                let (Some(ht), Some(hf)) = (o.histories.get(tn), f.histories.get(fname)) else {
                    complete = false;
                    break;
                };
                per.push((tn.clone(), relative_difference(ht, hf)));
                if !fine_has_contours {
                    continue;
                }
                for (key, ct) in o.contours.iter().filter(|(k, _)| {
                    k.strip_prefix(tn.as_str())
                        .is_some_and(|rest| rest.starts_with('/'))
                }) {
                    let fine_key = format!("{fname}{}", &key[tn.len()..]);
                    match f.contours.get(&fine_key) {
                        Some(cf) if cf.len() == ct.len() => per_contour
                            .push((key.clone(), cf.iter().zip(ct).map(|(a, b)| a - b).collect())),
                        _ => complete = false,
                    }
                }
            }
            if !complete {
                continue;
            }
            for (name, d) in per {
                curves.entry(name).or_default().push(d);
            }
            for (key, d) in per_contour {
                contours.entry(key).or_default().push(d);
            }
        }
        if curves.values().all(|v| v.is_empty()) {
            return Err(Error::InvalidConfig {
                what: "mesh discrepancy",
                message: format!(
                    "no sample id is in both sets with the histories {names:?}: run the fine set with the training set's spec (same count, seed and space)"
                ),
            });
        }
        Ok(MeshDiscrepancy { curves, contours })
    }

    /// `values` (contour `key` of the training set) with pair `index` scaled by `scale`
    /// added: `c + scale (c_fine - c_train)`. A key without pairs is left as it is.
    pub fn apply_contour(&self, key: &str, values: &mut [f64], index: usize, scale: f64) {
        let Some(d) = self
            .contours
            .get(key)
            .and_then(|v| v.get(index % v.len().max(1)))
        else {
            return;
        };
        for (v, d) in values.iter_mut().zip(d) {
            *v += scale * d;
        }
    }

    /// Number of pairs (the smallest count over the history names).
    pub fn len(&self) -> usize {
        self.curves.values().map(Vec::len).min().unwrap_or(0)
    }

    /// True without pairs.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// `h` with pair `index` of history `name` scaled by `scale` added:
    /// `F (1 + scale delta(t))`. Unknown names leave `h` as it is.
    pub fn apply(&self, name: &str, h: &ForceHistory, index: usize, scale: f64) -> ForceHistory {
        let Some((t, d)) = self
            .curves
            .get(name)
            .and_then(|v| v.get(index % v.len().max(1)))
        else {
            return h.clone();
        };
        let force_nn = h
            .time_s
            .iter()
            .zip(&h.force_nn)
            .map(|(&ti, &f)| f * (1.0 + scale * interpolate(t, d, ti)))
            .collect();
        ForceHistory {
            time_s: h.time_s.clone(),
            force_nn,
        }
    }
}

/// Linear interpolation in a table with increasing `x`, constant outside it.
pub fn interpolate(x: &[f64], y: &[f64], t: f64) -> f64 {
    let n = x.len();
    if n == 0 {
        return 0.0;
    }
    if t <= x[0] {
        return y[0];
    }
    if t >= x[n - 1] {
        return y[n - 1];
    }
    let j = x.partition_point(|&v| v <= t).clamp(1, n - 1);
    let w = (t - x[j - 1]) / (x[j] - x[j - 1]);
    y[j - 1] * (1.0 - w) + y[j] * w
}

fn relative_difference(train: &ForceHistory, fine: &ForceHistory) -> DifferenceCurve {
    let peak = train.force_nn.iter().fold(0.0f64, |a, f| a.max(f.abs()));
    let floor = (0.05 * peak).max(1e-12);
    let d = train
        .time_s
        .iter()
        .zip(&train.force_nn)
        .map(|(&t, &f)| {
            let g = interpolate(&fine.time_s, &fine.force_nn, t);
            (g - f) / f.abs().max(floor)
        })
        .collect();
    (train.time_s.clone(), d)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_is_valid_and_none_draws_nothing() {
        MeasurementModel::default().validate().unwrap();
        let m = MeasurementModel::none();
        m.validate().unwrap();
        let d = m.draw(&mut Rng::new(1), 10);
        assert_eq!(d.white_noise, 0.0);
        assert_eq!(d.force_scale, 1.0);
        assert!(d.approach_s.is_none());
        assert!(d.mesh_discrepancy.is_none());
    }

    #[test]
    fn draws_stay_in_their_ranges() {
        let m = MeasurementModel::default();
        let mut rng = Rng::new(3);
        let mut approaches = 0;
        for _ in 0..2000 {
            let d = m.draw(&mut rng, 5);
            assert!((0.002..=0.03).contains(&d.white_noise));
            assert!(d.baseline_offset.abs() <= 0.05);
            assert!((d.force_scale - 1.0).abs() <= 0.03);
            let (i, s) = d.mesh_discrepancy.unwrap();
            assert!(i < 5 && (-0.5..=2.5).contains(&s));
            approaches += usize::from(d.approach_s.is_some());
        }
        // binomial(2000, 0.5): 5 sigma is 112
        assert!((approaches as i64 - 1000).abs() < 112, "{approaches}");
        assert!(m.draw(&mut rng, 0).mesh_discrepancy.is_none());
    }

    #[test]
    fn bad_ranges_are_refused() {
        let m = MeasurementModel {
            white_noise: [0.03, 0.01],
            ..MeasurementModel::default()
        };
        assert!(
            m.validate()
                .unwrap_err()
                .to_string()
                .contains("white_noise")
        );
        let m = MeasurementModel {
            approach_probability: 1.5,
            ..MeasurementModel::default()
        };
        assert!(m.validate().is_err());
    }

    #[test]
    fn discrepancy_applies_the_relative_difference() {
        let t: Vec<f64> = (0..11).map(f64::from).collect();
        let train = ForceHistory {
            time_s: t.clone(),
            force_nn: t.iter().map(|x| 10.0 * x).collect(),
        };
        let fine = ForceHistory {
            time_s: t.clone(),
            force_nn: t.iter().map(|x| 10.2 * x).collect(),
        };
        let (tt, d) = relative_difference(&train, &fine);
        let disc = MeshDiscrepancy {
            curves: BTreeMap::from([("flat".to_string(), vec![(tt, d)])]),
            contours: BTreeMap::new(),
        };
        let h = disc.apply("flat", &train, 0, 1.0);
        approx::assert_relative_eq!(h.force_nn[10], 102.0, max_relative = 1e-12);
        let h = disc.apply("flat", &train, 0, 2.0);
        approx::assert_relative_eq!(h.force_nn[5], 52.0, max_relative = 1e-12);
    }

    /// Pairs by id give each training contour the fine set's same contour (its template
    /// name swapped) minus its own; a scaled pair is added value by value.
    #[test]
    fn contour_pairs_pair_by_id_and_key() {
        let h = |k: f64| ForceHistory {
            time_s: vec![0.0, 1.0, 2.0],
            force_nn: vec![0.0, k, 2.0 * k],
        };
        let record = |id: u64, name: &str, k: f64, c: Vec<f64>| crate::dataset::SampleRecord {
            id,
            parameters: BTreeMap::new(),
            status: crate::dataset::SampleStatus::Ok,
            reason: None,
            wall_s: 0.0,
            outputs: Some(SampleOutputs {
                histories: BTreeMap::from([(name.to_string(), h(k))]),
                contours: BTreeMap::from([(format!("{name}/outer@10"), c)]),
            }),
        };
        let set = |records| Dataset {
            space: crate::ParameterSpace::oocyte_default(),
            records,
            n_failed: 0,
        };
        let train = set(vec![
            record(1, "f.toml", 1.0, vec![75.0, 74.0]),
            record(2, "f.toml", 2.0, vec![70.0, 69.0]),
            record(3, "f.toml", 3.0, vec![60.0, 61.0]),
        ]);
        let fine = set(vec![
            record(3, "f.toml:balanced", 3.3, vec![60.5, 60.0]),
            record(1, "f.toml:balanced", 1.1, vec![75.1, 74.3]),
        ]);
        let names = [("f.toml".to_string(), "f.toml:balanced".to_string())];
        let d = MeshDiscrepancy::from_pairs(&train, &fine, &names).unwrap();
        assert_eq!(d.len(), 2);
        let pairs = &d.contours["f.toml/outer@10"];
        assert_eq!(pairs.len(), 2);
        for (got, want) in pairs.iter().zip([[0.1, 0.3], [0.5, -1.0]]) {
            for (g, w) in got.iter().zip(want) {
                approx::assert_abs_diff_eq!(*g, w, epsilon = 1e-12);
            }
        }
        let mut c = vec![10.0, 20.0];
        d.apply_contour("f.toml/outer@10", &mut c, 1, 2.0);
        approx::assert_abs_diff_eq!(c[0], 11.0, epsilon = 1e-12);
        approx::assert_abs_diff_eq!(c[1], 18.0, epsilon = 1e-12);
        // an unknown key is left alone
        d.apply_contour("g.toml/outer@10", &mut c, 0, 1.0);
        approx::assert_abs_diff_eq!(c[0], 11.0, epsilon = 1e-12);
    }
}
