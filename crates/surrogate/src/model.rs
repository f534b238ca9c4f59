//! The inverse network (candle, CPU): presets, training, calibrated uncertainty,
//! identifiability verdicts, save/load and prediction.
//!
//! Tensor conventions: inputs `x` (batch, n_features) f32 (see [`crate::features`]);
//! targets and predictions in the normalised parameter space, (batch, n_params) in [0, 1];
//! ensemble outputs (members, batch, n_params).

use std::path::Path;
use std::time::Instant;

use candle_core::{Device, Tensor, Var};
use candle_nn::{AdamW, Optimizer, ParamsAdamW, VarMap};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::dataset::{Dataset, SampleOutputs, write_atomic};
use crate::error::{Error, Result};
use crate::features::{
    ContourInput, ForceTransform, HistoryInput, InputSpec, Normalisation, Whitening, raw_features,
};
use crate::measurement::MeasurementModel;
use crate::posterior::{PitMap, Posterior, contraction_of};
use crate::rng::Rng;
use crate::space::ParameterSpace;

/// Two-sided 90 % standard normal quantile, z_0.95.
pub const Z90: f64 = 1.644_853_626_951_472_2;
/// Identifiable if the held-out R^2 is at least this ...
pub const R2_MIN: f64 = 0.8;
/// ... and the mean calibrated 90 % interval width (normalised units) is at most this
/// (half of 0.9, the width of the central 90 % of the uniform prior).
pub const WIDTH_MAX: f64 = 0.45;
/// A parameter is pinned by one experiment when its posterior contraction
/// (`1 - var_post / var_prior`) is at least this: the posterior standard deviation is at most
/// `sqrt(1 - 0.75) = 0.5` of the prior's.
pub const CONTRACTION_MIN: f64 = 0.75;
/// File names inside a model directory.
pub const MODEL_WEIGHTS: &str = "model.safetensors";
/// See [`MODEL_WEIGHTS`].
pub const MODEL_CARD: &str = "model.json";
const FORMAT: &str = "surrogate-model/1";

/// A training recipe.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum Preset {
    /// This crate's default: a mixture density network (an MLP, 2 x 128, SiLU, whose head
    /// gives the weights, means and variances of 6 diagonal Gaussians over the normalised
    /// parameters) on standardised asinh(force) features, mixture negative log-likelihood,
    /// AdamW with cosine decay (peak 5e-3), 800 epochs of batch 128 (counted on the clean
    /// set's size), and one temperature per parameter fitted on a calibration split so that
    /// the 90 % intervals cover 90 %.
    #[default]
    Default,
    /// Paper section 4.2: a 1D convolution mapping each history to 75 points, ReLU, fully
    /// connected 75-75-25-P with ReLU, sigmoid; Adam, 10 epochs, MSE, 85/15 split; inputs
    /// F / median|F|. Uncertainty: the training RMSE per parameter (homoscedastic).
    Paper,
}

/// Network architecture, stored in `model.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Architecture {
    /// A mixture density network: one MLP whose last layer gives, per sample, `components`
    /// weight logits, then `components x n_outputs` means (sigmoid) and as many log-variances
    /// (soft-clamped to (-14, 0)), component-major.
    MixtureMlp {
        /// Features in.
        n_inputs: usize,
        /// Hidden widths.
        hidden: Vec<usize>,
        /// Mixture components.
        components: usize,
        /// Parameters out.
        n_outputs: usize,
    },
    /// `members` independent MLPs evaluated as one batched matmul per layer; each outputs a
    /// mean (sigmoid) and a log-variance (soft-clamped to (-14, 0)) per parameter.
    EnsembleMlp {
        /// Features in.
        n_inputs: usize,
        /// Hidden widths.
        hidden: Vec<usize>,
        /// Ensemble size.
        members: usize,
        /// Parameters out.
        n_outputs: usize,
    },
    /// The paper's network; contour features (if any) join after the convolutions.
    PaperConv {
        /// Number of histories (each `n_points` long, first in the feature vector).
        n_histories: usize,
        /// Points per history.
        n_points: usize,
        /// Convolution output length per history (75); kernel = n_points - conv_points + 1.
        conv_points: usize,
        /// Contour features after the histories.
        n_extra: usize,
        /// Hidden widths of the fully connected part (75, 75, 25).
        hidden: Vec<usize>,
        /// Parameters out.
        n_outputs: usize,
    },
}

/// Training configuration; [`TrainConfig::preset`] gives the recipes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrainConfig {
    /// Recipe name (architecture family and input transform).
    pub preset: Preset,
    /// Seed of the split, the initialisation and the batch order.
    pub seed: u64,
    /// Epochs, counted on the clean set's size: with `c` augmented copies of each sample the
    /// optimiser makes `ceil(epochs / c)` passes over the augmented set (the same number of
    /// steps).
    pub epochs: usize,
    /// Mini-batch size.
    pub batch_size: usize,
    /// Peak learning rate (cosine decay to 1/30 of it for the default preset).
    pub learning_rate: f64,
    /// AdamW weight decay (0 = Adam).
    pub weight_decay: f64,
    /// Hidden widths.
    pub hidden: Vec<usize>,
    /// Ensemble members (with `components = 1`).
    pub members: usize,
    /// Mixture components of the mixture density network (1: a Gaussian head, or an
    /// ensemble with `members > 1`).
    #[serde(default = "one")]
    pub components: usize,
    /// beta of the beta-NLL loss (default preset; 0 = plain Gaussian NLL).
    pub beta_nll: f64,
    /// Fraction of samples held out for the test metrics.
    pub test_fraction: f64,
    /// Fraction of the remaining samples used to calibrate the intervals (0: none).
    pub calibration_fraction: f64,
    /// History names to use (default: all histories of the first sample).
    pub histories: Option<Vec<String>>,
    /// Use the contour vectors of the samples as extra inputs.
    pub use_contours: bool,
    /// Points per resampled history (default: the median sample count of the data).
    pub n_points: Option<usize>,
    /// PCA-whiten the standardised features, keeping at most this many components
    /// (default preset only; None: feed the standardised features).
    pub pca_components: Option<usize>,
    /// Append the consecutive differences of each transformed history (default preset).
    pub differences: bool,
}

fn one() -> usize {
    1
}

impl TrainConfig {
    /// The recipe `preset` with `seed`.
    pub fn preset(preset: Preset, seed: u64) -> Self {
        match preset {
            Preset::Default => TrainConfig {
                preset,
                seed,
                epochs: 800,
                batch_size: 128,
                learning_rate: 5e-3,
                weight_decay: 1e-4,
                hidden: vec![128, 128],
                members: 1,
                components: 6,
                beta_nll: 0.5,
                test_fraction: 0.15,
                calibration_fraction: 0.15,
                histories: None,
                use_contours: false,
                n_points: None,
                pca_components: None,
                differences: false,
            },
            Preset::Paper => TrainConfig {
                preset,
                seed,
                epochs: 10,
                batch_size: 32,
                learning_rate: 1e-3,
                weight_decay: 0.0,
                hidden: vec![75, 75, 25],
                members: 1,
                components: 1,
                beta_nll: 0.0,
                test_fraction: 0.15,
                calibration_fraction: 0.0,
                histories: None,
                use_contours: false,
                n_points: None,
                pca_components: None,
                differences: false,
            },
        }
    }

    fn validate(&self) -> Result<()> {
        let bad = |message: String| Error::InvalidConfig {
            what: "training configuration",
            message,
        };
        if self.epochs == 0 || self.batch_size == 0 || self.members == 0 || self.components == 0 {
            return Err(bad(
                "epochs, batch_size, members and components must be at least 1".into(),
            ));
        }
        if self.components > 1 && self.members > 1 {
            return Err(bad(
                "a mixture density network (components > 1) has one member: set members = 1".into(),
            ));
        }
        if !(self.learning_rate > 0.0 && self.learning_rate.is_finite()) {
            return Err(bad(format!(
                "learning_rate {} must be > 0",
                self.learning_rate
            )));
        }
        if !(0.0 < self.test_fraction && self.test_fraction < 0.9) {
            return Err(bad(format!(
                "test_fraction {} must be in (0, 0.9)",
                self.test_fraction
            )));
        }
        if !(0.0..0.9).contains(&self.calibration_fraction) {
            return Err(bad(format!(
                "calibration_fraction {} must be in [0, 0.9)",
                self.calibration_fraction
            )));
        }
        if self.hidden.is_empty() || self.hidden.contains(&0) {
            return Err(bad(
                "hidden needs at least one layer, all widths >= 1".into()
            ));
        }
        Ok(())
    }
}

/// Held-out metrics of one parameter (normalised space).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ParameterMetrics {
    /// Parameter name.
    pub name: String,
    /// Coefficient of determination on the test split.
    pub r2: f64,
    /// Root mean square error, normalised units.
    pub rmse: f64,
    /// Fraction of test samples inside the calibrated 90 % interval.
    pub coverage90: f64,
    /// Fraction inside the central 50 % interval.
    #[serde(default)]
    pub coverage50: f64,
    /// Fraction inside the central 95 % interval.
    #[serde(default)]
    pub coverage95: f64,
    /// Mean posterior contraction `1 - var_post / var_prior` over the test split.
    #[serde(default)]
    pub mean_contraction: f64,
    /// Mean width of the calibrated 90 % interval, normalised units (prior: 0.9).
    pub mean_width90: f64,
    /// Temperature (a factor on every component's standard deviation) fitted on the
    /// calibration split.
    pub inflation: f64,
    /// Recalibration of the marginal after the temperature, fitted on the calibration
    /// split ([`PitMap`]; absent: none).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub recalibration: Option<PitMap>,
    /// Summary verdict over the test split: `r2 >= R2_MIN && mean_width90 <= WIDTH_MAX`. A
    /// calibration decides per experiment, from the posterior contraction.
    pub identifiable: bool,
}

/// Everything `model.json` holds.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ModelCard {
    /// Format tag, "surrogate-model/1".
    pub format: String,
    /// The recipe.
    pub preset: Preset,
    /// The network.
    pub architecture: Architecture,
    /// What the network reads.
    pub inputs: InputSpec,
    /// How inputs are normalised.
    pub normalisation: Normalisation,
    /// The parameter space the outputs are normalised in.
    pub space: ParameterSpace,
    /// Per-parameter standard deviation for networks without a variance head (paper).
    pub homoscedastic_std: Option<Vec<f64>>,
    /// Held-out metrics and verdicts per parameter.
    pub metrics: Vec<ParameterMetrics>,
    /// Mean coverage of the 90 % intervals over all parameters.
    pub coverage90: f64,
    /// The identifiability rule in words.
    pub identifiability_rule: String,
    /// The configuration trained with.
    pub config: TrainConfig,
    /// Samples in the fit / calibration / test splits.
    pub n_train: usize,
    /// See `n_train`.
    pub n_calibration: usize,
    /// See `n_train`.
    pub n_test: usize,
    /// Wall time of training (fit + calibration + evaluation), s.
    pub training_time_s: f64,
    /// Mean loss of the last epoch.
    pub final_train_loss: f64,
    /// The measurement model the training inputs were drawn with (None: clean simulations).
    #[serde(default)]
    pub measurement: Option<MeasurementModel>,
    /// Mesh discrepancy pairs the measurement model drew from (0: none).
    #[serde(default)]
    pub mesh_pairs: usize,
    /// Augmented copies whose cleaning failed (left out of training).
    #[serde(default)]
    pub observation_failures: usize,
}

/// The held-out predictions, normalised space, each (n_test, n_params).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct HeldOut {
    /// True values.
    pub truth: Vec<Vec<f64>>,
    /// Posterior means (the R^2 and RMSE are of these).
    pub mean: Vec<Vec<f64>>,
    /// Calibrated 90 % lower bounds.
    pub lower: Vec<Vec<f64>>,
    /// Calibrated 90 % upper bounds.
    pub upper: Vec<Vec<f64>>,
    /// Probability integral transform: the posterior marginal CDF at the truth (uniform on
    /// [0, 1] for a calibrated posterior; the rank histogram is its histogram).
    #[serde(default)]
    pub pit: Vec<Vec<f64>>,
}

/// What [`train`] reports.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrainReport {
    /// Metrics, coverage, splits, timing (the same as in `model.json`).
    pub card: ModelCard,
    /// Test split predictions (for the plots).
    pub held_out: HeldOut,
}

impl TrainReport {
    /// A plain-text table: parameter, R^2, RMSE, coverage, width, verdict.
    pub fn table(&self) -> String {
        let mut s = format!(
            "{:<9} {:>7} {:>7} {:>8} {:>7}  verdict\n",
            "param", "R^2", "RMSE", "cov90", "width"
        );
        for m in &self.card.metrics {
            s += &format!(
                "{:<9} {:>7.3} {:>7.3} {:>8.3} {:>7.3}  {}\n",
                m.name,
                m.r2,
                m.rmse,
                m.coverage90,
                m.mean_width90,
                if m.identifiable {
                    "identifiable"
                } else {
                    "NOT identifiable"
                }
            );
        }
        s += &format!(
            "coverage90 (all) {:.3}, train {} / cal {} / test {}, {:.1} s\n",
            self.card.coverage90,
            self.card.n_train,
            self.card.n_calibration,
            self.card.n_test,
            self.card.training_time_s
        );
        s
    }
}

/// A network's estimate for one sample. Vectors have shape (n_params,), in the order of
/// `names` (the model's parameter space).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Prediction {
    /// Parameter names.
    pub names: Vec<String>,
    /// Point estimate, physical units: the posterior marginal median.
    pub mean: Vec<f64>,
    /// Calibrated 90 % interval (the 5 % and 95 % marginal quantiles), physical units.
    pub lower: Vec<f64>,
    /// See `lower`.
    pub upper: Vec<f64>,
    /// Posterior mean in the normalised space, [0, 1].
    pub mean_normalised: Vec<f64>,
    /// Posterior standard deviation in the normalised space.
    pub std_normalised: Vec<f64>,
    /// Posterior contraction per parameter, `1 - var_post / var_prior`.
    pub contraction: Vec<f64>,
    /// Per-sample verdict: `contraction >= CONTRACTION_MIN`.
    pub identifiable: Vec<bool>,
    /// The posterior (normalised space), for joint samples.
    pub posterior: Posterior,
}

impl Prediction {
    /// (mean, lower, upper) of `name`, physical units.
    pub fn get(&self, name: &str) -> Option<(f64, f64, f64)> {
        let i = self.names.iter().position(|n| n == name)?;
        Some((self.mean[i], self.lower[i], self.upper[i]))
    }
}

enum Net {
    Mixture {
        layers: Vec<(Tensor, Tensor)>,
        components: usize,
        n_out: usize,
    },
    Ensemble {
        layers: Vec<(Tensor, Tensor)>,
        members: usize,
        n_out: usize,
    },
    Paper {
        convs: Vec<(Tensor, Tensor)>,
        layers: Vec<(Tensor, Tensor)>,
        n_hist: usize,
        n_points: usize,
        n_extra: usize,
    },
}

/// What the network gives for a batch: optional mixture logits (batch, K); means
/// (K, batch, P) in (0, 1); optional log-variances (K, batch, P). An ensemble is a mixture
/// of equal weights (no logits); the paper's network has one component and no variances.
struct Head {
    logits: Option<Tensor>,
    mean: Tensor,
    logvar: Option<Tensor>,
}

fn param(
    vm: &VarMap,
    name: &str,
    shape: &[usize],
    bound: f64,
    offset: f64,
    rng: &mut Rng,
) -> Result<Tensor> {
    let n: usize = shape.iter().product();
    let data: Vec<f32> = (0..n)
        .map(|_| (offset + bound * (2.0 * rng.uniform() - 1.0)) as f32)
        .collect();
    let var = Var::from_vec(data, shape, &Device::Cpu)?;
    let t = var.as_tensor().clone();
    vm.data()
        .lock()
        .unwrap_or_else(|p| p.into_inner())
        .insert(name.to_string(), var);
    Ok(t)
}

// Bias of the log-variance outputs so that training starts at var ~ 1/12 (the prior's).
const LOGVAR_HALF: f64 = 7.0;
fn logvar_bias0() -> f64 {
    let target = (1.0f64 / 12.0).ln();
    LOGVAR_HALF * ((target + LOGVAR_HALF) / LOGVAR_HALF).atanh()
}

fn soft_clamp_logvar(h: &Tensor) -> Result<Tensor> {
    Ok(h.affine(1.0 / LOGVAR_HALF, 0.0)?
        .tanh()?
        .affine(LOGVAR_HALF, -LOGVAR_HALF)?)
}

impl Net {
    fn build(arch: &Architecture, vm: &VarMap, seed: u64) -> Result<Net> {
        let mut rng = Rng::with_stream(seed, 2);
        match arch {
            Architecture::MixtureMlp {
                n_inputs,
                hidden,
                components,
                n_outputs,
            } => {
                let (k, p) = (*components, *n_outputs);
                let mut dims = vec![*n_inputs];
                dims.extend(hidden);
                dims.push(k * (1 + 2 * p));
                let mut layers = Vec::new();
                for (i, w) in dims.windows(2).enumerate() {
                    let (fi, fo) = (w[0], w[1]);
                    let last = i + 2 == dims.len();
                    let bound = if last {
                        0.1 * (3.0 / fi as f64).sqrt()
                    } else {
                        (6.0 / fi as f64).sqrt()
                    };
                    let wt = param(vm, &format!("l{i}.weight"), &[fi, fo], bound, 0.0, &mut rng)?;
                    let b = if last {
                        // one variable (a concatenation would be a copy that training and
                        // loading never update): logits 0, means spread over the box in
                        // logit space, log-variances at the prior's
                        let mut init = vec![0.0f32; k];
                        init.extend((0..k * p).map(|_| (2.0 * rng.uniform() - 1.0) as f32));
                        init.extend(std::iter::repeat_n(logvar_bias0() as f32, k * p));
                        let var = Var::from_vec(init, (1, k * (1 + 2 * p)), &Device::Cpu)?;
                        let t = var.as_tensor().clone();
                        vm.data()
                            .lock()
                            .unwrap_or_else(|p| p.into_inner())
                            .insert(format!("l{i}.bias"), var);
                        t
                    } else {
                        param(vm, &format!("l{i}.bias"), &[1, fo], 0.0, 0.0, &mut rng)?
                    };
                    layers.push((wt, b));
                }
                Ok(Net::Mixture {
                    layers,
                    components: k,
                    n_out: p,
                })
            }
            Architecture::EnsembleMlp {
                n_inputs,
                hidden,
                members,
                n_outputs,
            } => {
                let mut dims = vec![*n_inputs];
                dims.extend(hidden);
                dims.push(2 * n_outputs);
                let mut layers = Vec::new();
                for (i, w) in dims.windows(2).enumerate() {
                    let (fi, fo) = (w[0], w[1]);
                    let last = i + 2 == dims.len();
                    let bound = if last {
                        0.1 * (3.0 / fi as f64).sqrt()
                    } else {
                        (6.0 / fi as f64).sqrt()
                    };
                    let wt = param(
                        vm,
                        &format!("l{i}.weight"),
                        &[*members, fi, fo],
                        bound,
                        0.0,
                        &mut rng,
                    )?;
                    let b = if last {
                        let zeros = param(
                            vm,
                            &format!("l{i}.bias_mean"),
                            &[*members, 1, *n_outputs],
                            0.0,
                            0.0,
                            &mut rng,
                        )?;
                        let lv = param(
                            vm,
                            &format!("l{i}.bias_logvar"),
                            &[*members, 1, *n_outputs],
                            0.0,
                            logvar_bias0(),
                            &mut rng,
                        )?;
                        Tensor::cat(&[zeros, lv], 2)?
                    } else {
                        param(
                            vm,
                            &format!("l{i}.bias"),
                            &[*members, 1, fo],
                            0.0,
                            0.0,
                            &mut rng,
                        )?
                    };
                    layers.push((wt, b));
                }
                Ok(Net::Ensemble {
                    layers,
                    members: *members,
                    n_out: *n_outputs,
                })
            }
            Architecture::PaperConv {
                n_histories,
                n_points,
                conv_points,
                n_extra,
                hidden,
                n_outputs,
            } => {
                let k = n_points + 1 - conv_points;
                let mut convs = Vec::new();
                for h in 0..*n_histories {
                    let b = 1.0 / (k as f64).sqrt();
                    let w = param(vm, &format!("conv{h}.weight"), &[1, 1, k], b, 0.0, &mut rng)?;
                    let bias = param(vm, &format!("conv{h}.bias"), &[1, 1, 1], b, 0.0, &mut rng)?;
                    convs.push((w, bias));
                }
                let mut dims = vec![n_histories * conv_points + n_extra];
                dims.extend(hidden);
                dims.push(*n_outputs);
                let mut layers = Vec::new();
                for (i, w) in dims.windows(2).enumerate() {
                    let b = 1.0 / (w[0] as f64).sqrt();
                    let wt = param(
                        vm,
                        &format!("fc{i}.weight"),
                        &[w[0], w[1]],
                        b,
                        0.0,
                        &mut rng,
                    )?;
                    let bias = param(vm, &format!("fc{i}.bias"), &[1, w[1]], b, 0.0, &mut rng)?;
                    layers.push((wt, bias));
                }
                Ok(Net::Paper {
                    convs,
                    layers,
                    n_hist: *n_histories,
                    n_points: *n_points,
                    n_extra: *n_extra,
                })
            }
        }
    }

    /// x (batch, n_features) -> the head (see [`Head`]).
    fn forward(&self, x: &Tensor) -> Result<Head> {
        match self {
            Net::Mixture {
                layers,
                components,
                n_out,
            } => {
                let (k, p) = (*components, *n_out);
                let b = x.dims2()?.0;
                let mut h = x.clone();
                for (i, (w, bias)) in layers.iter().enumerate() {
                    h = h.matmul(w)?.broadcast_add(bias)?;
                    if i + 1 < layers.len() {
                        h = candle_nn::ops::silu(&h)?;
                    }
                }
                let logits = h.narrow(1, 0, k)?.contiguous()?;
                let to_kbp = |t: Tensor| -> Result<Tensor> {
                    Ok(t.reshape((b, k, p))?.transpose(0, 1)?.contiguous()?)
                };
                let mean = candle_nn::ops::sigmoid(&to_kbp(h.narrow(1, k, k * p)?)?)?;
                let logvar = soft_clamp_logvar(&to_kbp(h.narrow(1, k + k * p, k * p)?)?)?;
                Ok(Head {
                    logits: Some(logits),
                    mean,
                    logvar: Some(logvar),
                })
            }
            Net::Ensemble {
                layers,
                members,
                n_out,
            } => {
                let (b, f) = x.dims2()?;
                let mut h = x
                    .unsqueeze(0)?
                    .broadcast_as((*members, b, f))?
                    .contiguous()?;
                for (i, (w, bias)) in layers.iter().enumerate() {
                    h = h.matmul(w)?.broadcast_add(bias)?;
                    if i + 1 < layers.len() {
                        h = candle_nn::ops::silu(&h)?;
                    }
                }
                let mean = candle_nn::ops::sigmoid(&h.narrow(2, 0, *n_out)?)?;
                let logvar = soft_clamp_logvar(&h.narrow(2, *n_out, *n_out)?)?;
                Ok(Head {
                    logits: None,
                    mean,
                    logvar: Some(logvar),
                })
            }
            Net::Paper {
                convs,
                layers,
                n_hist,
                n_points,
                n_extra,
            } => {
                let mut parts = Vec::new();
                for (h, (w, bias)) in convs.iter().enumerate().take(*n_hist) {
                    let xs = x.narrow(1, h * n_points, *n_points)?.unsqueeze(1)?;
                    let c = xs.conv1d(w, 0, 1, 1, 1)?.broadcast_add(bias)?;
                    parts.push(c.squeeze(1)?.relu()?);
                }
                if *n_extra > 0 {
                    parts.push(x.narrow(1, n_hist * n_points, *n_extra)?);
                }
                let mut h = Tensor::cat(&parts, 1)?;
                for (i, (w, bias)) in layers.iter().enumerate() {
                    h = h.matmul(w)?.broadcast_add(bias)?;
                    if i + 1 < layers.len() {
                        h = h.relu()?;
                    }
                }
                Ok(Head {
                    logits: None,
                    mean: candle_nn::ops::sigmoid(&h)?.unsqueeze(0)?,
                    logvar: None,
                })
            }
        }
    }
}

/// The training loss of a batch with targets `y` (batch, P).
fn loss(head: &Head, y: &Tensor, beta_nll: f64) -> Result<Tensor> {
    let yb = y.unsqueeze(0)?;
    let err2 = head.mean.broadcast_sub(&yb)?.sqr()?;
    match (&head.logits, &head.logvar) {
        (Some(logits), Some(lv)) => {
            // mixture negative log-likelihood: -log sum_k w_k N(y; mu_k, var_k)
            let p = lv.dims3()?.2 as f64;
            let log_n = ((lv + (&err2 / lv.exp()?)?)?.sum(2)? * -0.5)?
                .affine(1.0, -0.5 * p * (2.0 * std::f64::consts::PI).ln())?;
            let log_w = candle_nn::ops::log_softmax(logits, 1)?.t()?;
            let total = (log_w + log_n)?;
            let m = total.max_keepdim(0)?.detach();
            let lse = (total.broadcast_sub(&m)?.exp()?.sum_keepdim(0)?.log()? + m)?;
            Ok(lse.mean_all()?.neg()?)
        }
        (None, Some(lv)) => {
            // beta-NLL (Seitzer et al. 2022): 0.5 (log var + err^2 / var) * stopgrad(var)^beta
            let nll = ((lv + (&err2 / lv.exp()?)?)? * 0.5)?;
            if beta_nll > 0.0 {
                let w = (lv.detach() * beta_nll)?.exp()?;
                Ok((nll * w)?.mean_all()?)
            } else {
                Ok(nll.mean_all()?)
            }
        }
        _ => Ok(err2.mean_all()?),
    }
}

fn to_tensor(rows: &[Vec<f64>]) -> Result<Tensor> {
    let n = rows.len();
    let f = rows.first().map_or(0, |r| r.len());
    let flat: Vec<f32> = rows.iter().flatten().map(|&v| v as f32).collect();
    Ok(Tensor::from_vec(flat, (n, f), &Device::Cpu)?)
}

/// One uncalibrated posterior per sample of the batch; `homoscedastic` replaces missing
/// variances.
fn posteriors(head: &Head, homoscedastic: Option<&[f64]>) -> Result<Vec<Posterior>> {
    let mu: Vec<Vec<Vec<f32>>> = head.mean.to_vec3()?;
    let lv: Option<Vec<Vec<Vec<f32>>>> = head.logvar.as_ref().map(|l| l.to_vec3()).transpose()?;
    let w: Option<Vec<Vec<f32>>> = head
        .logits
        .as_ref()
        .map(|l| candle_nn::ops::softmax(l, 1)?.to_vec2())
        .transpose()?;
    let k = mu.len();
    let b = mu.first().map_or(0, |x| x.len());
    let p = mu.first().and_then(|x| x.first()).map_or(0, |x| x.len());
    (0..b)
        .map(|i| {
            let weights: Vec<f64> = match &w {
                Some(w) => w[i].iter().map(|&v| v as f64).collect(),
                None => vec![1.0 / k as f64; k],
            };
            let means = (0..k)
                .map(|c| mu[c][i].iter().map(|&v| v as f64).collect())
                .collect();
            let stds = (0..k)
                .map(|c| {
                    (0..p)
                        .map(|j| match (&lv, homoscedastic) {
                            (Some(l), _) => (0.5 * l[c][i][j] as f64).exp(),
                            (None, Some(h)) => h[j].max(1e-6),
                            (None, None) => 1e-6,
                        })
                        .collect()
                })
                .collect();
            Ok(Posterior::mixture(weights, means, stds))
        })
        .collect()
}

/// A trained network with its card: load, predict, save.
pub struct TrainedModel {
    card: ModelCard,
    varmap: VarMap,
    net: Net,
}

impl std::fmt::Debug for TrainedModel {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("TrainedModel")
            .field("card", &self.card)
            .finish_non_exhaustive()
    }
}

impl TrainedModel {
    /// The card (`model.json` content).
    pub fn card(&self) -> &ModelCard {
        &self.card
    }

    /// Load `dir/model.json` and `dir/model.safetensors`.
    pub fn load(dir: &Path) -> Result<Self> {
        let card_path = dir.join(MODEL_CARD);
        let text =
            std::fs::read_to_string(&card_path).map_err(|e| Error::io("read", &card_path, e))?;
        let card: ModelCard = serde_json::from_str(&text).map_err(|e| Error::Json {
            origin: format!("`{}`", card_path.display()),
            message: e.to_string(),
        })?;
        if card.format != FORMAT {
            return Err(Error::InvalidModel {
                path: dir.to_path_buf(),
                message: format!(
                    "format `{}` is not `{FORMAT}`: retrain with this version",
                    card.format
                ),
            });
        }
        let n_f = card.normalisation.n_outputs(&card.inputs);
        let n_std = card.normalisation.mean.len();
        if card.normalisation.whitening.is_none()
            && (n_std != n_f || card.normalisation.std.len() != n_f)
        {
            return Err(Error::InvalidModel {
                path: dir.to_path_buf(),
                message: format!(
                    "normalisation has {} features, the inputs {n_f}",
                    card.normalisation.mean.len()
                ),
            });
        }
        let mut varmap = VarMap::new();
        let net = Net::build(&card.architecture, &varmap, 0)?;
        let weights = dir.join(MODEL_WEIGHTS);
        if !weights.exists() {
            return Err(Error::io(
                "read",
                &weights,
                std::io::Error::new(std::io::ErrorKind::NotFound, "no such file"),
            ));
        }
        varmap.load(&weights).map_err(|e| Error::InvalidModel {
            path: dir.to_path_buf(),
            message: format!("weights do not match model.json: {e}"),
        })?;
        Ok(TrainedModel { card, varmap, net })
    }

    /// Write `dir/model.safetensors` and `dir/model.json` (each atomically: temporary name,
    /// then rename); creates `dir`.
    pub fn save(&self, dir: &Path) -> Result<()> {
        std::fs::create_dir_all(dir).map_err(|e| Error::io("create directory", dir, e))?;
        let weights = dir.join(MODEL_WEIGHTS);
        let tmp = dir.join(format!(".{MODEL_WEIGHTS}.tmp{}", std::process::id()));
        self.varmap.save(&tmp)?;
        std::fs::rename(&tmp, &weights).map_err(|e| Error::io("rename into", &weights, e))?;
        let json = serde_json::to_vec_pretty(&self.card).map_err(|e| Error::Json {
            origin: "model card".into(),
            message: e.to_string(),
        })?;
        write_atomic(&dir.join(MODEL_CARD), &json)
    }

    fn features(&self, samples: &[&SampleOutputs]) -> Result<Tensor> {
        let rows = samples
            .iter()
            .map(|s| {
                let x = raw_features(&self.card.inputs, s)?;
                Ok(self.card.normalisation.apply_vec(&self.card.inputs, x))
            })
            .collect::<Result<Vec<_>>>()?;
        to_tensor(&rows)
    }

    /// Calibrated posteriors (normalised space), one per sample.
    pub fn posteriors(&self, samples: &[&SampleOutputs]) -> Result<Vec<Posterior>> {
        let x = self.features(samples)?;
        let head = self.net.forward(&x)?;
        let t: Vec<f64> = self.card.metrics.iter().map(|m| m.inflation).collect();
        // every parameter's map, or none (a model trained without them)
        let maps: Vec<PitMap> = self
            .card
            .metrics
            .iter()
            .map(|m| m.recalibration.clone())
            .collect::<Option<_>>()
            .unwrap_or_default();
        Ok(posteriors(&head, self.card.homoscedastic_std.as_deref())?
            .into_iter()
            .map(|p| p.scaled(&t).recalibrated(&maps))
            .collect())
    }

    /// Predict one sample (its histories, and contours if the model uses them).
    pub fn predict(&self, inputs: &SampleOutputs) -> Result<Prediction> {
        let mut v = self.predict_batch(&[inputs])?;
        v.pop().ok_or(Error::NotEnoughSamples {
            needed: 1,
            found: 0,
        })
    }

    /// Predict many samples at once.
    pub fn predict_batch(&self, inputs: &[&SampleOutputs]) -> Result<Vec<Prediction>> {
        if inputs.is_empty() {
            return Ok(Vec::new());
        }
        let space = &self.card.space;
        self.posteriors(inputs)?
            .into_iter()
            .map(|post| {
                let p = post.dim();
                let q =
                    |level: f64| -> Vec<f64> { (0..p).map(|j| post.quantile(j, level)).collect() };
                let moments: Vec<(f64, f64)> = (0..p).map(|j| post.marginal_moments(j)).collect();
                let contraction: Vec<f64> = moments.iter().map(|m| contraction_of(m.1)).collect();
                Ok(Prediction {
                    names: space.names(),
                    mean: space.denormalise(&q(0.5))?,
                    lower: space.denormalise(&q(0.05))?,
                    upper: space.denormalise(&q(0.95))?,
                    mean_normalised: moments.iter().map(|m| m.0).collect(),
                    std_normalised: moments.iter().map(|m| m.1.sqrt()).collect(),
                    identifiable: contraction.iter().map(|&c| c >= CONTRACTION_MIN).collect(),
                    contraction,
                    posterior: post,
                })
            })
            .collect()
    }
}

fn infer_inputs(dataset: &Dataset, config: &TrainConfig) -> Result<InputSpec> {
    let first = dataset
        .records
        .first()
        .and_then(|r| r.outputs.as_ref())
        .ok_or(Error::NotEnoughSamples {
            needed: 1,
            found: 0,
        })?;
    let names: Vec<String> = match &config.histories {
        Some(n) => n.clone(),
        None => first.histories.keys().cloned().collect(),
    };
    if names.is_empty() {
        return Err(Error::InvalidConfig {
            what: "training configuration",
            message: "the samples have no force histories to learn from".into(),
        });
    }
    let mut histories = Vec::new();
    for name in names {
        let mut t0 = f64::NEG_INFINITY;
        let mut t1 = f64::INFINITY;
        let mut counts = Vec::new();
        for r in &dataset.records {
            let o = r.outputs.as_ref().ok_or(Error::NotEnoughSamples {
                needed: 1,
                found: 0,
            })?;
            let h = o.histories.get(&name).ok_or_else(|| Error::MissingInput {
                name: name.clone(),
                available: o.histories.keys().cloned().collect(),
            })?;
            h.validate(&name)?;
            t0 = t0.max(h.time_s[0]);
            t1 = t1.min(h.time_s[h.time_s.len() - 1]);
            counts.push(h.time_s.len());
        }
        counts.sort_unstable();
        let n_points = config.n_points.unwrap_or(counts[counts.len() / 2]).max(2);
        if t1 <= t0 {
            return Err(Error::InvalidInput {
                name,
                message: "the histories of the samples share no common time range".into(),
            });
        }
        histories.push(HistoryInput {
            name,
            t_start_s: t0,
            t_end_s: t1,
            n_points,
        });
    }
    let contours = if config.use_contours {
        first
            .contours
            .iter()
            .map(|(n, v)| ContourInput {
                name: n.clone(),
                len: v.len(),
            })
            .collect()
    } else {
        Vec::new()
    };
    Ok(InputSpec {
        histories,
        contours,
    })
}

fn r2_rmse(truth: &[f64], pred: &[f64]) -> (f64, f64) {
    let n = truth.len() as f64;
    let mean = truth.iter().sum::<f64>() / n;
    let ss_res: f64 = truth.iter().zip(pred).map(|(t, p)| (t - p).powi(2)).sum();
    let ss_tot: f64 = truth.iter().map(|t| (t - mean).powi(2)).sum();
    (1.0 - ss_res / ss_tot.max(1e-300), (ss_res / n).sqrt())
}

/// What training reads of a clean simulated sample: the measurement model's owner turns it
/// into what calibration would feed the network (synthesised raw record, cleaned), drawing
/// its effects from the generator it is given. An `Err` drops that copy.
pub type Observe<'a> =
    dyn Fn(&SampleOutputs, &mut Rng) -> std::result::Result<SampleOutputs, String> + Sync + 'a;

/// A measurement model for [`train_observed`]: its ranges (stored in `model.json`), the
/// function that applies them, and the number of mesh discrepancy pairs behind it.
pub struct Measurement<'a> {
    /// The ranges.
    pub model: &'a MeasurementModel,
    /// The observation (see [`Observe`]).
    pub observe: &'a Observe<'a>,
    /// Mesh discrepancy pairs the observation draws from.
    pub mesh_pairs: usize,
}

/// Feature rows and their normalised truths.
type Rows = (Vec<Vec<f64>>, Vec<Vec<f64>>);

/// Fraction of rows whose PIT lies in the central interval of probability `level`.
fn coverage(pit: &[f64], level: f64) -> f64 {
    let h = 0.5 * level;
    pit.iter().filter(|&&u| (u - 0.5).abs() <= h).count() as f64 / pit.len().max(1) as f64
}

/// Knots of the marginal recalibration maps (levels every 0.025).
const PIT_KNOTS: usize = 40;

/// Pseudo-observations that shrink a recalibration map towards the identity.
const PIT_PRIOR_WEIGHT: f64 = 20.0;

/// Observed copies of each calibration sample (each its own measurement draw).
const CALIBRATION_COPIES: usize = 4;

/// The temperature of parameter `j` that makes the central 90 % intervals of `posts` cover
/// 90 % of `truth` (bisection in log temperature over [1/4, 20]).
fn temperature(posts: &[Posterior], truth: &[Vec<f64>], j: usize) -> f64 {
    if posts.is_empty() {
        return 1.0;
    }
    let cover = |t: f64| -> f64 {
        let mut f = vec![1.0; posts[0].dim()];
        f[j] = t;
        let pit: Vec<f64> = posts
            .iter()
            .zip(truth)
            .map(|(p, y)| p.scaled(&f).marginal_cdf(j, y[j]))
            .collect();
        coverage(&pit, 0.9)
    };
    let (mut a, mut b) = (0.25f64.ln(), 20.0f64.ln());
    if cover(b.exp()) < 0.9 {
        return b.exp();
    }
    if cover(a.exp()) >= 0.9 {
        return a.exp();
    }
    for _ in 0..30 {
        let m = 0.5 * (a + b);
        if cover(m.exp()) < 0.9 {
            a = m;
        } else {
            b = m;
        }
    }
    b.exp()
}

/// Train a network on `dataset` with `config`; returns the model and its report. The
/// network learns from the clean simulated histories (see [`train_observed`] for inputs
/// drawn through a measurement model).
pub fn train(dataset: &Dataset, config: &TrainConfig) -> Result<(TrainedModel, TrainReport)> {
    train_observed(dataset, config, None)
}

/// Train a network on `dataset` with `config`, its inputs drawn through `measurement` when
/// given; returns the model and its report.
///
/// Splits (seeded, by sample): a test set (`test_fraction`, metrics only), a calibration set
/// (`calibration_fraction` of the rest: fits one temperature per parameter so that 90 % of
/// its rows fall in the central 90 % interval, then one [`PitMap`] per parameter that makes
/// the marginal's probability integral transforms there uniform, so that every level's
/// interval covers as it says), and the fit set. With a measurement model,
/// every fit sample gives `copies` observed rows, every calibration sample 4 and every test
/// sample 1, each with its own draw, so the metrics are those of noisy, cleaned curves.
///
/// The measurement model's draws run on the caller's rayon pool; the network's tensor work
/// runs on one thread of its own: its batches and layers are small, and candle's CPU kernels
/// are faster on one thread than split over two (`docs/performance.md`, "The inverse
/// pipeline"). The result does not depend on the number of threads.
pub fn train_observed(
    dataset: &Dataset,
    config: &TrainConfig,
    measurement: Option<Measurement<'_>>,
) -> Result<(TrainedModel, TrainReport)> {
    let pool = |threads: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .map_err(|e| Error::InvalidConfig {
                what: "training",
                message: format!("cannot start {threads} worker threads: {e}"),
            })
    };
    let draws = pool(rayon::current_num_threads())?;
    pool(1)?.install(|| train_in(dataset, config, measurement, &draws))
}

/// [`train_observed`] with the measurement model's draws on `draws`.
fn train_in(
    dataset: &Dataset,
    config: &TrainConfig,
    measurement: Option<Measurement<'_>>,
    draws: &rayon::ThreadPool,
) -> Result<(TrainedModel, TrainReport)> {
    config.validate()?;
    if let Some(m) = &measurement {
        m.model.validate()?;
    }
    let start = Instant::now();
    let n = dataset.len();
    if n < 20 {
        return Err(Error::NotEnoughSamples {
            needed: 20,
            found: n,
        });
    }
    let inputs = infer_inputs(dataset, config)?;
    let space = &dataset.space;
    let p = space.len();
    let mut clean = Vec::with_capacity(n);
    let mut y = Vec::with_capacity(n);
    for r in &dataset.records {
        let o = r.outputs.as_ref().ok_or(Error::NotEnoughSamples {
            needed: n,
            found: 0,
        })?;
        clean.push(o);
        y.push(space.normalise(&space.values_from_map(&r.parameters)?)?);
    }
    let mut order: Vec<usize> = (0..n).collect();
    Rng::with_stream(config.seed, 1).shuffle(&mut order);
    let n_test = ((config.test_fraction * n as f64).round() as usize).max(1);
    let n_cal = (config.calibration_fraction * (n - n_test) as f64).round() as usize;
    let (test_idx, rest) = order.split_at(n_test);
    let (cal_idx, fit_idx) = rest.split_at(n_cal);

    // rows: (raw features, normalised truth), observed through the measurement model
    let copies = measurement.as_ref().map_or(1, |m| m.model.copies);
    let failures = std::sync::atomic::AtomicUsize::new(0);
    let rows = |idx: &[usize], copies: usize, stream: u64| -> Result<Rows> {
        let jobs: Vec<(usize, usize)> = idx
            .iter()
            .flat_map(|&i| (0..copies).map(move |c| (i, c)))
            .collect();
        let out: Vec<Option<(Vec<f64>, Vec<f64>)>> = draws.install(|| {
            jobs.par_iter()
                .map(|&(i, c)| -> Result<Option<(Vec<f64>, Vec<f64>)>> {
                    let observed;
                    let o = match &measurement {
                        Some(m) => {
                            let mut rng = Rng::with_stream(
                                config.seed ^ stream.wrapping_mul(0x9E37_79B9),
                                (dataset.records[i].id << 8) + c as u64,
                            );
                            match (m.observe)(clean[i], &mut rng) {
                                Ok(v) => {
                                    observed = v;
                                    &observed
                                }
                                Err(_) => {
                                    failures.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                                    return Ok(None);
                                }
                            }
                        }
                        None => clean[i],
                    };
                    match raw_features(&inputs, o) {
                        Ok(x) => Ok(Some((x, y[i].clone()))),
                        Err(e) if measurement.is_none() => Err(e),
                        Err(_) => {
                            failures.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                            Ok(None)
                        }
                    }
                })
                .collect::<Result<Vec<_>>>()
        })?;
        Ok(out.into_iter().flatten().unzip())
    };
    let (raw_fit, y_fit_rows) = rows(fit_idx, copies, 11)?;
    let (raw_cal, y_cal) = rows(
        cal_idx,
        if measurement.is_some() {
            CALIBRATION_COPIES
        } else {
            1
        },
        12,
    )?;
    let (raw_test, y_test) = rows(test_idx, 1, 13)?;
    if raw_fit.len() < 10 || raw_test.is_empty() {
        return Err(Error::NotEnoughSamples {
            needed: 20,
            found: raw_fit.len() + raw_test.len(),
        });
    }

    let (transform, standardise, differences) = match config.preset {
        Preset::Default => (ForceTransform::Asinh, true, config.differences),
        Preset::Paper => (ForceTransform::Linear, false, false),
    };
    let mut normalisation =
        Normalisation::fit(&inputs, &raw_fit, transform, standardise, differences);
    if let (Some(k), Preset::Default) = (config.pca_components, config.preset) {
        let z: Vec<Vec<f64>> = raw_fit
            .iter()
            .map(|r| normalisation.standardised(&inputs, r))
            .collect();
        normalisation.whitening = Some(Whitening::fit(&z, k, 1e-10));
    }
    let norm = |raw: Vec<Vec<f64>>| -> Vec<Vec<f64>> {
        raw.into_iter()
            .map(|r| normalisation.apply_vec(&inputs, r))
            .collect()
    };
    let x_fit_rows = norm(raw_fit);
    let x_cal = norm(raw_cal);
    let x_test = norm(raw_test);
    let architecture = match config.preset {
        Preset::Default if config.components > 1 => Architecture::MixtureMlp {
            n_inputs: normalisation.n_outputs(&inputs),
            hidden: config.hidden.clone(),
            components: config.components,
            n_outputs: p,
        },
        Preset::Default => Architecture::EnsembleMlp {
            n_inputs: normalisation.n_outputs(&inputs),
            hidden: config.hidden.clone(),
            members: config.members,
            n_outputs: p,
        },
        Preset::Paper => {
            let n_points = inputs.histories[0].n_points;
            if inputs.histories.iter().any(|h| h.n_points != n_points) || n_points < 76 {
                return Err(Error::InvalidConfig {
                    what: "training configuration",
                    message: format!(
                        "the paper preset needs every history resampled to the same n_points > 75 (got {n_points})"
                    ),
                });
            }
            Architecture::PaperConv {
                n_histories: inputs.histories.len(),
                n_points,
                conv_points: 75,
                n_extra: inputs.contours.iter().map(|c| c.len).sum(),
                hidden: config.hidden.clone(),
                n_outputs: p,
            }
        }
    };
    let varmap = VarMap::new();
    let net = Net::build(&architecture, &varmap, config.seed)?;

    let x_fit = to_tensor(&x_fit_rows)?;
    let y_fit = to_tensor(&y_fit_rows)?;
    let params = ParamsAdamW {
        lr: config.learning_rate,
        weight_decay: config.weight_decay,
        ..ParamsAdamW::default()
    };
    let mut opt = AdamW::new(varmap.all_vars(), params)?;
    let mut rng = Rng::with_stream(config.seed, 3);
    let n_fit = x_fit_rows.len();
    let mut perm: Vec<u32> = (0..n_fit as u32).collect();
    let mut final_loss = f64::NAN;
    let epochs = config.epochs.div_ceil(copies).max(1);
    for epoch in 0..epochs {
        if config.preset == Preset::Default {
            let lr_min = config.learning_rate / 30.0;
            let c = (std::f64::consts::PI * epoch as f64 / epochs as f64).cos();
            opt.set_learning_rate(lr_min + 0.5 * (config.learning_rate - lr_min) * (1.0 + c));
        }
        rng.shuffle(&mut perm);
        let mut sum = 0.0;
        let mut batches = 0;
        for chunk in perm.chunks(config.batch_size) {
            let ids = Tensor::from_vec(chunk.to_vec(), chunk.len(), &Device::Cpu)?;
            let xb = x_fit.index_select(&ids, 0)?;
            let yb = y_fit.index_select(&ids, 0)?;
            let head = net.forward(&xb)?;
            let l = loss(&head, &yb, config.beta_nll)?;
            opt.backward_step(&l)?;
            sum += l.to_scalar::<f32>()? as f64;
            batches += 1;
        }
        final_loss = sum / batches.max(1) as f64;
    }

    let homoscedastic_std = if matches!(architecture, Architecture::PaperConv { .. }) {
        let post = posteriors(&net.forward(&x_fit)?, None)?;
        Some(
            (0..p)
                .map(|j| {
                    let s: f64 = post
                        .iter()
                        .zip(&y_fit_rows)
                        .map(|(q, y)| (y[j] - q.means[0][j]).powi(2))
                        .sum();
                    (s / post.len() as f64).sqrt()
                })
                .collect::<Vec<f64>>(),
        )
    } else {
        None
    };
    let predict = |x: &[Vec<f64>]| -> Result<Vec<Posterior>> {
        if x.is_empty() {
            return Ok(Vec::new());
        }
        posteriors(&net.forward(&to_tensor(x)?)?, homoscedastic_std.as_deref())
    };
    // temperatures on the calibration rows
    let cal_post = predict(&x_cal)?;
    let inflation: Vec<f64> = (0..p)
        .map(|j| {
            if cal_post.is_empty() {
                1.0
            } else {
                temperature(&cal_post, &y_cal, j)
            }
        })
        .collect();
    // then the marginal recalibration, on the same rows at those temperatures
    let cal_scaled: Vec<Posterior> = cal_post.iter().map(|q| q.scaled(&inflation)).collect();
    let maps: Vec<PitMap> = if cal_scaled.is_empty() {
        Vec::new()
    } else {
        (0..p)
            .map(|j| {
                let pit: Vec<f64> = cal_scaled
                    .iter()
                    .zip(&y_cal)
                    .map(|(q, y)| q.marginal_cdf(j, y[j]))
                    .collect();
                PitMap::fit(&pit, PIT_KNOTS, PIT_PRIOR_WEIGHT)
            })
            .collect()
    };
    let test_post: Vec<Posterior> = predict(&x_test)?
        .into_iter()
        .map(|q| q.scaled(&inflation).recalibrated(&maps))
        .collect();
    let mut held = HeldOut {
        truth: y_test.clone(),
        mean: Vec::new(),
        lower: Vec::new(),
        upper: Vec::new(),
        pit: Vec::new(),
    };
    let mut contraction = vec![0.0; p];
    for (q, t) in test_post.iter().zip(&y_test) {
        let moments: Vec<(f64, f64)> = (0..p).map(|j| q.marginal_moments(j)).collect();
        held.mean.push(moments.iter().map(|m| m.0).collect());
        held.lower
            .push((0..p).map(|j| q.quantile(j, 0.05)).collect());
        held.upper
            .push((0..p).map(|j| q.quantile(j, 0.95)).collect());
        held.pit
            .push((0..p).map(|j| q.marginal_cdf(j, t[j])).collect());
        for (j, c) in contraction.iter_mut().enumerate() {
            *c += contraction_of(moments[j].1) / test_post.len() as f64;
        }
    }
    let metrics: Vec<ParameterMetrics> = (0..p)
        .map(|j| {
            let t: Vec<f64> = held.truth.iter().map(|r| r[j]).collect();
            let m: Vec<f64> = held.mean.iter().map(|r| r[j]).collect();
            let pit: Vec<f64> = held.pit.iter().map(|r| r[j]).collect();
            let (r2, rmse) = r2_rmse(&t, &m);
            let nt = t.len() as f64;
            let mean_width90 = (0..t.len())
                .map(|k| held.upper[k][j] - held.lower[k][j])
                .sum::<f64>()
                / nt;
            ParameterMetrics {
                name: space.parameters()[j].name.clone(),
                r2,
                rmse,
                coverage90: coverage(&pit, 0.9),
                coverage50: coverage(&pit, 0.5),
                coverage95: coverage(&pit, 0.95),
                mean_contraction: contraction[j],
                mean_width90,
                inflation: inflation[j],
                recalibration: maps.get(j).cloned(),
                identifiable: r2 >= R2_MIN && mean_width90 <= WIDTH_MAX,
            }
        })
        .collect();
    let coverage90 = metrics.iter().map(|m| m.coverage90).sum::<f64>() / p as f64;
    let card = ModelCard {
        format: FORMAT.to_string(),
        preset: config.preset,
        architecture,
        inputs,
        normalisation,
        space: space.clone(),
        homoscedastic_std,
        metrics,
        coverage90,
        identifiability_rule: format!(
            "per experiment: a parameter is pinned when its posterior contraction 1 - var_post / var_prior >= {CONTRACTION_MIN}; summary over the test split: held-out R^2 >= {R2_MIN} and mean 90% interval width <= {WIDTH_MAX} (normalised units; the prior's central 90% is 0.9 wide)"
        ),
        config: config.clone(),
        n_train: fit_idx.len(),
        n_calibration: cal_idx.len(),
        n_test: test_idx.len(),
        training_time_s: start.elapsed().as_secs_f64(),
        final_train_loss: final_loss,
        measurement: measurement.as_ref().map(|m| m.model.clone()),
        mesh_pairs: measurement.as_ref().map_or(0, |m| m.mesh_pairs),
        observation_failures: failures.into_inner(),
    };
    let report = TrainReport {
        card: card.clone(),
        held_out: held,
    };
    Ok((TrainedModel { card, varmap, net }, report))
}
