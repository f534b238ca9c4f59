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
use serde::{Deserialize, Serialize};

use crate::dataset::{Dataset, SampleOutputs, write_atomic};
use crate::error::{Error, Result};
use crate::features::{
    ContourInput, ForceTransform, HistoryInput, InputSpec, Normalisation, Whitening, raw_features,
};
use crate::rng::Rng;
use crate::space::ParameterSpace;

/// Two-sided 90 % standard normal quantile, z_0.95.
pub const Z90: f64 = 1.644_853_626_951_472_2;
/// Identifiable if the held-out R^2 is at least this ...
pub const R2_MIN: f64 = 0.8;
/// ... and the mean calibrated 90 % interval width (normalised units) is at most this
/// (half of 0.9, the width of the central 90 % of the uniform prior).
pub const WIDTH_MAX: f64 = 0.45;
/// File names inside a model directory.
pub const MODEL_WEIGHTS: &str = "model.safetensors";
/// See [`MODEL_WEIGHTS`].
pub const MODEL_CARD: &str = "model.json";
const FORMAT: &str = "surrogate-model/1";

/// A training recipe.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum Preset {
    /// This crate's default, chosen by measurement (README, "Choosing the default"): a
    /// heteroscedastic MLP (Gaussian head: mean and variance per parameter; 2 x 128, SiLU)
    /// on standardised asinh(force) features, beta-NLL loss (beta 0.5), AdamW with cosine
    /// decay (peak 5e-3), 800 epochs of batch 128, split-conformal variance inflation. `members > 1`
    /// makes it a deep ensemble (measured: no better per second of training here).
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
    /// Epochs.
    pub epochs: usize,
    /// Mini-batch size.
    pub batch_size: usize,
    /// Peak learning rate (cosine decay to 1/30 of it for the default preset).
    pub learning_rate: f64,
    /// AdamW weight decay (0 = Adam).
    pub weight_decay: f64,
    /// Hidden widths.
    pub hidden: Vec<usize>,
    /// Ensemble members (default preset).
    pub members: usize,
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
        if self.epochs == 0 || self.batch_size == 0 || self.members == 0 {
            return Err(bad(
                "epochs, batch_size and members must be at least 1".into()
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
    /// Mean width of the calibrated 90 % interval, normalised units (prior: 0.9).
    pub mean_width90: f64,
    /// Variance inflation (a factor on the standard deviation) fitted on the calibration split.
    pub inflation: f64,
    /// Verdict: `r2 >= R2_MIN && mean_width90 <= WIDTH_MAX`.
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
}

/// The held-out predictions, normalised space, each (n_test, n_params).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct HeldOut {
    /// True values.
    pub truth: Vec<Vec<f64>>,
    /// Predicted means.
    pub mean: Vec<Vec<f64>>,
    /// Calibrated 90 % lower bounds.
    pub lower: Vec<Vec<f64>>,
    /// Calibrated 90 % upper bounds.
    pub upper: Vec<Vec<f64>>,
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
    /// Point estimate, physical units (the normalised mean mapped back).
    pub mean: Vec<f64>,
    /// Calibrated 90 % interval, physical units.
    pub lower: Vec<f64>,
    /// See `lower`.
    pub upper: Vec<f64>,
    /// Mean in the normalised space, [0, 1].
    pub mean_normalised: Vec<f64>,
    /// Calibrated standard deviation in the normalised space.
    pub std_normalised: Vec<f64>,
    /// The model's identifiability verdict per parameter (from training, not per sample).
    pub identifiable: Vec<bool>,
}

impl Prediction {
    /// (mean, lower, upper) of `name`, physical units.
    pub fn get(&self, name: &str) -> Option<(f64, f64, f64)> {
        let i = self.names.iter().position(|n| n == name)?;
        Some((self.mean[i], self.lower[i], self.upper[i]))
    }
}

enum Net {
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

impl Net {
    fn build(arch: &Architecture, vm: &VarMap, seed: u64) -> Result<Net> {
        let mut rng = Rng::with_stream(seed, 2);
        match arch {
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

    /// x (batch, n_features) -> mean (members, batch, P) in (0, 1), log-variance (same) or
    /// None.
    fn forward(&self, x: &Tensor) -> Result<(Tensor, Option<Tensor>)> {
        match self {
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
                let logvar = h
                    .narrow(2, *n_out, *n_out)?
                    .affine(1.0 / LOGVAR_HALF, 0.0)?
                    .tanh()?
                    .affine(LOGVAR_HALF, -LOGVAR_HALF)?;
                Ok((mean, Some(logvar)))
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
                Ok((candle_nn::ops::sigmoid(&h)?.unsqueeze(0)?, None))
            }
        }
    }
}

/// Per-sample means and standard deviations, (batch, n_params) each.
type MeanStd = (Vec<Vec<f64>>, Vec<Vec<f64>>);

fn to_tensor(rows: &[Vec<f64>]) -> Result<Tensor> {
    let n = rows.len();
    let f = rows.first().map_or(0, |r| r.len());
    let flat: Vec<f32> = rows.iter().flatten().map(|&v| v as f32).collect();
    Ok(Tensor::from_vec(flat, (n, f), &Device::Cpu)?)
}

/// Mixture mean and standard deviation over members: (batch, P) each.
fn combine(mean: &Tensor, logvar: Option<&Tensor>) -> Result<MeanStd> {
    let mu: Vec<Vec<Vec<f32>>> = mean.to_vec3()?;
    let lv: Option<Vec<Vec<Vec<f32>>>> = logvar.map(|l| l.to_vec3()).transpose()?;
    let m = mu.len();
    let b = mu.first().map_or(0, |x| x.len());
    let p = mu.first().and_then(|x| x.first()).map_or(0, |x| x.len());
    let mut out_mu = vec![vec![0.0; p]; b];
    let mut out_sd = vec![vec![0.0; p]; b];
    for i in 0..b {
        for j in 0..p {
            let mut s = 0.0;
            let mut s2 = 0.0;
            for k in 0..m {
                let u = mu[k][i][j] as f64;
                let var = lv.as_ref().map_or(0.0, |l| (l[k][i][j] as f64).exp());
                s += u;
                s2 += var + u * u;
            }
            let mean = s / m as f64;
            out_mu[i][j] = mean;
            out_sd[i][j] = (s2 / m as f64 - mean * mean).max(0.0).sqrt();
        }
    }
    Ok((out_mu, out_sd))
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

    /// Normalised mean and calibrated std, (batch, P) each.
    fn predict_normalised(&self, samples: &[&SampleOutputs]) -> Result<MeanStd> {
        let x = self.features(samples)?;
        let (mean, logvar) = self.net.forward(&x)?;
        let (mu, mut sd) = combine(&mean, logvar.as_ref())?;
        for row in &mut sd {
            for (j, s) in row.iter_mut().enumerate() {
                let base = self.card.homoscedastic_std.as_ref().map_or(*s, |h| h[j]);
                *s = base * self.card.metrics[j].inflation;
            }
        }
        Ok((mu, sd))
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
        let (mu, sd) = self.predict_normalised(inputs)?;
        let space = &self.card.space;
        mu.iter()
            .zip(&sd)
            .map(|(m, s)| {
                let lo: Vec<f64> = m
                    .iter()
                    .zip(s)
                    .map(|(m, s)| (m - Z90 * s).max(0.0))
                    .collect();
                let hi: Vec<f64> = m
                    .iter()
                    .zip(s)
                    .map(|(m, s)| (m + Z90 * s).min(1.0))
                    .collect();
                Ok(Prediction {
                    names: space.names(),
                    mean: space.denormalise(m)?,
                    lower: space.denormalise(&lo)?,
                    upper: space.denormalise(&hi)?,
                    mean_normalised: m.clone(),
                    std_normalised: s.clone(),
                    identifiable: self.card.metrics.iter().map(|m| m.identifiable).collect(),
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

/// Train a network on `dataset` with `config`; returns the model and its report.
///
/// Splits (seeded): a test set (`test_fraction`, metrics only), a calibration set
/// (`calibration_fraction` of the rest: fits one inflation factor per parameter so that
/// 90 % of its samples fall in mean +- z90 * factor * std, the split-conformal quantile),
/// and the fit set. Verdict per parameter: identifiable iff R^2 >= [`R2_MIN`] and the mean
/// calibrated interval width <= [`WIDTH_MAX`] on the test set.
pub fn train(dataset: &Dataset, config: &TrainConfig) -> Result<(TrainedModel, TrainReport)> {
    config.validate()?;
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
    let mut raw = Vec::with_capacity(n);
    let mut y = Vec::with_capacity(n);
    for r in &dataset.records {
        let o = r.outputs.as_ref().ok_or(Error::NotEnoughSamples {
            needed: n,
            found: 0,
        })?;
        raw.push(raw_features(&inputs, o)?);
        y.push(space.normalise(&space.values_from_map(&r.parameters)?)?);
    }
    let mut order: Vec<usize> = (0..n).collect();
    Rng::with_stream(config.seed, 1).shuffle(&mut order);
    let n_test = ((config.test_fraction * n as f64).round() as usize).max(1);
    let n_cal = (config.calibration_fraction * (n - n_test) as f64).round() as usize;
    let (test_idx, rest) = order.split_at(n_test);
    let (cal_idx, fit_idx) = rest.split_at(n_cal);
    let pick =
        |idx: &[usize], rows: &[Vec<f64>]| idx.iter().map(|&i| rows[i].clone()).collect::<Vec<_>>();

    let (transform, standardise, differences) = match config.preset {
        Preset::Default => (ForceTransform::Asinh, true, config.differences),
        Preset::Paper => (ForceTransform::Linear, false, false),
    };
    let mut normalisation = Normalisation::fit(
        &inputs,
        &pick(fit_idx, &raw),
        transform,
        standardise,
        differences,
    );
    if let (Some(k), Preset::Default) = (config.pca_components, config.preset) {
        let z: Vec<Vec<f64>> = fit_idx
            .iter()
            .map(|&i| normalisation.standardised(&inputs, &raw[i]))
            .collect();
        normalisation.whitening = Some(Whitening::fit(&z, k, 1e-10));
    }
    let x: Vec<Vec<f64>> = raw
        .into_iter()
        .map(|r| normalisation.apply_vec(&inputs, r))
        .collect();
    let architecture = match config.preset {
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

    let x_fit = to_tensor(&pick(fit_idx, &x))?;
    let y_fit = to_tensor(&pick(fit_idx, &y))?;
    let params = ParamsAdamW {
        lr: config.learning_rate,
        weight_decay: config.weight_decay,
        ..ParamsAdamW::default()
    };
    let mut opt = AdamW::new(varmap.all_vars(), params)?;
    let mut rng = Rng::with_stream(config.seed, 3);
    let n_fit = fit_idx.len();
    let mut perm: Vec<u32> = (0..n_fit as u32).collect();
    let mut final_loss = f64::NAN;
    for epoch in 0..config.epochs {
        if config.preset == Preset::Default {
            let lr_min = config.learning_rate / 30.0;
            let c = (std::f64::consts::PI * epoch as f64 / config.epochs as f64).cos();
            opt.set_learning_rate(lr_min + 0.5 * (config.learning_rate - lr_min) * (1.0 + c));
        }
        rng.shuffle(&mut perm);
        let mut sum = 0.0;
        let mut batches = 0;
        for chunk in perm.chunks(config.batch_size) {
            let ids = Tensor::from_vec(chunk.to_vec(), chunk.len(), &Device::Cpu)?;
            let xb = x_fit.index_select(&ids, 0)?;
            let yb = y_fit.index_select(&ids, 0)?.unsqueeze(0)?;
            let (mean, logvar) = net.forward(&xb)?;
            let err2 = mean.broadcast_sub(&yb)?.sqr()?;
            let loss = match logvar {
                Some(lv) => {
                    // beta-NLL (Seitzer et al. 2022): 0.5 (log var + err^2 / var) * stopgrad(var)^beta
                    let nll = ((&lv + (&err2 / lv.exp()?)?)? * 0.5)?;
                    if config.beta_nll > 0.0 {
                        let w = (lv.detach() * config.beta_nll)?.exp()?;
                        (nll * w)?.mean_all()?
                    } else {
                        nll.mean_all()?
                    }
                }
                None => err2.mean_all()?,
            };
            opt.backward_step(&loss)?;
            sum += loss.to_scalar::<f32>()? as f64;
            batches += 1;
        }
        final_loss = sum / batches.max(1) as f64;
    }

    let predict = |idx: &[usize]| -> Result<MeanStd> {
        if idx.is_empty() {
            return Ok((Vec::new(), Vec::new()));
        }
        let (mean, logvar) = net.forward(&to_tensor(&pick(idx, &x))?)?;
        combine(&mean, logvar.as_ref())
    };
    let homoscedastic_std = if matches!(architecture, Architecture::PaperConv { .. }) {
        let (mu, _) = predict(fit_idx)?;
        Some(
            (0..p)
                .map(|j| {
                    let s: f64 = fit_idx
                        .iter()
                        .zip(&mu)
                        .map(|(&i, m)| (y[i][j] - m[j]).powi(2))
                        .sum();
                    (s / fit_idx.len() as f64).sqrt()
                })
                .collect::<Vec<f64>>(),
        )
    } else {
        None
    };
    let base_sd = |sd: Vec<Vec<f64>>| -> Vec<Vec<f64>> {
        match &homoscedastic_std {
            Some(h) => sd.iter().map(|_| h.clone()).collect(),
            None => sd,
        }
    };
    // Split-conformal inflation on the calibration set.
    let (cal_mu, cal_sd) = predict(cal_idx)?;
    let cal_sd = base_sd(cal_sd);
    let inflation: Vec<f64> = (0..p)
        .map(|j| {
            if cal_idx.is_empty() {
                return 1.0;
            }
            let mut r: Vec<f64> = cal_idx
                .iter()
                .enumerate()
                .map(|(k, &i)| (y[i][j] - cal_mu[k][j]).abs() / (Z90 * cal_sd[k][j].max(1e-9)))
                .collect();
            r.sort_by(f64::total_cmp);
            let m = r.len();
            let rank = ((0.9 * (m + 1) as f64).ceil() as usize).clamp(1, m);
            r[rank - 1]
        })
        .collect();

    let (test_mu, test_sd) = predict(test_idx)?;
    let test_sd = base_sd(test_sd);
    let mut held = HeldOut {
        truth: pick(test_idx, &y),
        mean: test_mu.clone(),
        lower: Vec::new(),
        upper: Vec::new(),
    };
    for (m, s) in test_mu.iter().zip(&test_sd) {
        held.lower.push(
            (0..p)
                .map(|j| (m[j] - Z90 * inflation[j] * s[j]).max(0.0))
                .collect(),
        );
        held.upper.push(
            (0..p)
                .map(|j| (m[j] + Z90 * inflation[j] * s[j]).min(1.0))
                .collect(),
        );
    }
    let metrics: Vec<ParameterMetrics> = (0..p)
        .map(|j| {
            let t: Vec<f64> = held.truth.iter().map(|r| r[j]).collect();
            let m: Vec<f64> = held.mean.iter().map(|r| r[j]).collect();
            let (r2, rmse) = r2_rmse(&t, &m);
            let nt = t.len() as f64;
            let coverage90 = (0..t.len())
                .filter(|&k| held.lower[k][j] <= t[k] && t[k] <= held.upper[k][j])
                .count() as f64
                / nt;
            let mean_width90 = (0..t.len())
                .map(|k| held.upper[k][j] - held.lower[k][j])
                .sum::<f64>()
                / nt;
            ParameterMetrics {
                name: space.parameters()[j].name.clone(),
                r2,
                rmse,
                coverage90,
                mean_width90,
                inflation: inflation[j],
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
            "identifiable iff held-out R^2 >= {R2_MIN} and mean calibrated 90% interval width <= {WIDTH_MAX} (normalised units; the prior's central 90% is 0.9 wide)"
        ),
        config: config.clone(),
        n_train: fit_idx.len(),
        n_calibration: cal_idx.len(),
        n_test: test_idx.len(),
        training_time_s: start.elapsed().as_secs_f64(),
        final_train_loss: final_loss,
    };
    let report = TrainReport {
        card: card.clone(),
        held_out: held,
    };
    Ok((TrainedModel { card, varmap, net }, report))
}
