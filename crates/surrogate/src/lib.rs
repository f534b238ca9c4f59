#![doc = include_str!("../README.md")]
#![forbid(unsafe_code)]
#![warn(missing_docs)]

pub mod dataset;
pub mod error;
pub mod features;
pub mod measurement;
pub mod model;
pub mod posterior;
pub mod report;
pub mod rng;
pub mod sampling;
pub mod space;
pub mod toy;

pub use dataset::{
    ContourSampling, Dataset, DatasetSpec, ForceHistory, LoadedSamples, MAX_COUNT, MergeSummary,
    OutputRequest, Progress, RunOptions, RunSummary, SampleOutputs, SampleRecord, SampleStatus,
    Shard, load_samples, merge_shards, run_dataset,
};
pub use error::{Error, Result};
pub use features::{ForceTransform, InputSpec, Normalisation};
pub use measurement::{MeasurementDraw, MeasurementModel, MeshDiscrepancy};
pub use model::{
    Architecture, Measurement, ModelCard, Observe, ParameterMetrics, Prediction, Preset,
    TrainConfig, TrainReport, TrainedModel, train, train_observed,
};
pub use posterior::{PitMap, Posterior};
pub use report::{write_plots, write_report};
pub use sampling::Sampler;
pub use space::{Parameter, ParameterPoint, ParameterSpace, Scale, SceneTarget};
