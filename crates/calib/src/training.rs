//! Training the inverse network on a simulated set, its inputs made through the measurement
//! model ([`crate::measurement`]): each augmented copy of a sample is the record an
//! instrument would write for it, cleaned by the code `oocyte calibrate` runs on an
//! experiment.
//!
//! The scenes of the histories (indenter and protocol) come from the set's `spec.toml`
//! templates (history names are template names, e.g. `"flat:fast"`), as the set's
//! directory records them ([`dataset_templates`]); [`model_scenes`] gives the scene of each
//! history the network reads, which `oocyte train` writes into the model directory. With a fine set of
//! the same design (same count, seed and space, a finer mesh preset), the pairs of samples
//! with the same id give the mesh discrepancy the measurement model adds: history
//! `"flat:fast"` pairs with the fine set's history of the same kind, e.g. `"flat:balanced"`.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use surrogate::dataset::SPEC_FILE;
use surrogate::rng::Rng;
use surrogate::{
    Dataset, DatasetSpec, Measurement, MeasurementModel, MeshDiscrepancy, ModelCard, SampleOutputs,
    TrainConfig, TrainReport, TrainedModel, train_observed,
};
use thiserror::Error;

use crate::calibrate::ModelScenes;
use crate::dataset::{Template, recorded_template, scene_file_name, template};
use crate::experiment::Indenter;
use crate::measurement::observe;
use crate::scene::ProtocolSpec;

/// What can go wrong in [`train_model`]; each message is one line naming the directory.
#[derive(Debug, Error)]
pub enum TrainError {
    /// Loading a set or training failed.
    #[error("{path}: {source}")]
    Surrogate {
        /// The dataset directory.
        path: PathBuf,
        /// The cause.
        source: surrogate::Error,
    },
    /// A template of a set's spec cannot be resolved.
    #[error("{path}: {source}")]
    Template {
        /// The spec file.
        path: PathBuf,
        /// The cause.
        source: crate::Error,
    },
    /// A history the network reads cannot be observed through the measurement model.
    #[error("{path}: history `{name}`: {message}")]
    History {
        /// The dataset directory.
        path: PathBuf,
        /// The history name.
        name: String,
        /// What is wrong and what to do.
        message: String,
    },
}

/// The templates of the set in `dir`, in the order of its `spec.toml`: each name's scene as
/// `oocyte dataset` recorded it in `dir` ([`crate::dataset::write_templates`]), else
/// resolved from the name ([`template`]: `flat`, `sharp`, with a mesh suffix). A scene
/// file that `dir` does not hold is an error that says how to give it.
pub fn dataset_templates(dir: &Path) -> Result<Vec<Template>, TrainError> {
    let spec_path = dir.join(SPEC_FILE);
    let spec = DatasetSpec::from_toml_file(&spec_path).map_err(|source| TrainError::Surrogate {
        path: dir.to_path_buf(),
        source,
    })?;
    let err = |source| TrainError::Template {
        path: spec_path.clone(),
        source,
    };
    let mut out = Vec::with_capacity(spec.templates.len());
    for name in &spec.templates {
        if let Some(t) = recorded_template(dir, name).map_err(err)? {
            out.push(t);
            continue;
        }
        let (kind, _) = name.split_once(':').unwrap_or((name, ""));
        if !matches!(kind, "flat" | "sharp") {
            return Err(err(crate::error::invalid(
                "templates",
                format!("\"{name}\""),
                format!(
                    "a scene file that the set's directory does not hold: copy that scene into it as {} (what `oocyte dataset` records)",
                    scene_file_name(name)
                ),
            )));
        }
        out.push(template(name, dir).map_err(err)?);
    }
    Ok(out)
}

/// The scene of every history `card` reads, from `templates` (the set's,
/// [`dataset_templates`]): what `oocyte train` writes into the model directory
/// ([`ModelScenes::write`]) so that a calibration models each curve on the scene the
/// network was trained on. A history without a template is an error.
pub fn model_scenes(
    dir: &Path,
    templates: &[Template],
    card: &ModelCard,
) -> Result<ModelScenes, TrainError> {
    let mut scenes = ModelScenes::new();
    for h in &card.inputs.histories {
        let t = templates
            .iter()
            .find(|t| t.name == h.name)
            .ok_or_else(|| TrainError::History {
                path: dir.to_path_buf(),
                name: h.name.clone(),
                message: format!(
                    "not a template of the set (its templates: {:?}): the model directory needs the scene of each history the network reads",
                    templates.iter().map(|t| &t.name).collect::<Vec<_>>()
                ),
            })?;
        scenes.insert(&h.name, t.scene.clone());
    }
    Ok(scenes)
}

/// The scene of every history `card` reads, from the templates of the dataset spec files
/// `specs` (each resolved against its own directory and checked against its space,
/// [`crate::dataset::spec_templates`]): the scene files of a model trained on sets made
/// from those specs, for a model directory that lacks them (`cargo run -p calib --example
/// model_scenes`). A history that no spec has is an error.
pub fn spec_model_scenes(specs: &[PathBuf], card: &ModelCard) -> Result<ModelScenes, TrainError> {
    let mut templates = Vec::new();
    for spec_path in specs {
        let spec =
            DatasetSpec::from_toml_file(spec_path).map_err(|source| TrainError::Surrogate {
                path: spec_path.clone(),
                source,
            })?;
        let base = spec_path.parent().unwrap_or(Path::new("."));
        templates.extend(
            crate::dataset::spec_templates(&spec, base).map_err(|source| TrainError::Template {
                path: spec_path.clone(),
                source,
            })?,
        );
    }
    let dir = specs.first().map_or(PathBuf::from("."), PathBuf::clone);
    model_scenes(&dir, &templates, card)
}

/// The indenter and protocol of each template of the set in `dir` (names as in its
/// `spec.toml`, scenes as [`dataset_templates`] resolves them): a flat punch is
/// [`Indenter::Flat`], any sphere [`Indenter::Sharp`] (the kind a calibration reads the
/// curve as).
pub fn scenes(dir: &Path) -> Result<BTreeMap<String, (Indenter, ProtocolSpec)>, TrainError> {
    let mut out = BTreeMap::new();
    for t in dataset_templates(dir)? {
        out.insert(
            t.name,
            (Indenter::of_spec(&t.scene.indenter), t.scene.protocol),
        );
    }
    Ok(out)
}

/// Sets the contour pixel noise of `measurement` to `range` (um, a standard deviation per
/// sample drawn uniform in it): what `oocyte train --contour-noise-um` and the Python
/// package's `contour_noise_um` set. It needs a measurement model and `use_contours`; the
/// range is checked as [`MeasurementModel::validate`] checks it. The `Err` says what to fix.
pub fn set_contour_noise(
    measurement: Option<&mut MeasurementModel>,
    use_contours: bool,
    range: [f64; 2],
) -> Result<(), String> {
    let Some(m) = measurement.filter(|_| use_contours) else {
        return Err(
            "the contour noise needs contours read and the default measurement model".into(),
        );
    };
    let checked = MeasurementModel {
        contour_noise_um: range,
        ..m.clone()
    };
    checked.validate().map_err(|e| e.to_string())?;
    *m = checked;
    Ok(())
}

/// The history names the network will read: `config.histories`, or every history of the
/// first sample.
fn input_names(dataset: &Dataset, config: &TrainConfig) -> Vec<String> {
    match &config.histories {
        Some(h) => h.clone(),
        None => dataset
            .records
            .first()
            .and_then(|r| r.outputs.as_ref())
            .map(|o| o.histories.keys().cloned().collect())
            .unwrap_or_default(),
    }
}

/// The kind of a template name: the part before `':'` (`"flat:fast"` -> `"flat"`).
fn kind(name: &str) -> &str {
    name.split_once(':').map_or(name, |(k, _)| k)
}

/// Trains on the set in `data_dir` with `config`. With `measurement`, every input is
/// observed through it ([`observe`]: synthesised raw record, cleaned as `oocyte calibrate`
/// cleans an experiment) and the model card records its ranges (`model.json` field
/// `measurement`); with `mesh_pairs_dir` (a set of the same design on a finer mesh) the
/// draws add the mesh discrepancy of its pairs. Without `measurement` the network learns
/// from the clean histories (`mesh_pairs_dir` is then refused).
pub fn train_model(
    data_dir: &Path,
    config: &TrainConfig,
    measurement: Option<&MeasurementModel>,
    mesh_pairs_dir: Option<&Path>,
) -> Result<(TrainedModel, TrainReport), TrainError> {
    let sur = |path: &Path| {
        let path = path.to_path_buf();
        move |source| TrainError::Surrogate { path, source }
    };
    let dataset = Dataset::load(data_dir).map_err(sur(data_dir))?;
    let has_contours = dataset
        .records
        .iter()
        .find_map(|r| r.outputs.as_ref())
        .is_some_and(|o| !o.contours.is_empty());
    if config.use_contours && !has_contours {
        return Err(TrainError::History {
            path: data_dir.to_path_buf(),
            name: "*".into(),
            message: format!(
                "the set holds no contours to read: make it with `contours_at_s` (and `contour_names`) in the [outputs] of its {SPEC_FILE}, or train without contours"
            ),
        });
    }
    let Some(model) = measurement else {
        if let Some(fine) = mesh_pairs_dir {
            return Err(TrainError::History {
                path: fine.to_path_buf(),
                name: "*".into(),
                message: "mesh pairs are drawn by the measurement model: train with a measurement model (--measurement default) to use them".into(),
            });
        }
        return train_observed(&dataset, config, None).map_err(sur(data_dir));
    };
    let names = input_names(&dataset, config);
    let all = scenes(data_dir)?;
    let mut used = BTreeMap::new();
    for name in &names {
        let s = all.get(name).ok_or_else(|| TrainError::History {
            path: data_dir.to_path_buf(),
            name: name.clone(),
            message: format!(
                "not a template of {SPEC_FILE} (its templates: {:?}): the measurement model needs the indenter and protocol of every history",
                all.keys().collect::<Vec<_>>()
            ),
        })?;
        used.insert(name.clone(), *s);
    }
    let discrepancy = match mesh_pairs_dir {
        Some(fine_dir) => {
            let fine = Dataset::load(fine_dir).map_err(sur(fine_dir))?;
            let fine_names: Vec<String> = scenes(fine_dir)?.into_keys().collect();
            let mut pairs = Vec::new();
            for name in &names {
                let f = fine_names
                    .iter()
                    .find(|f| kind(f) == kind(name))
                    .ok_or_else(|| TrainError::History {
                        path: fine_dir.to_path_buf(),
                        name: name.clone(),
                        message: format!(
                            "the fine set has no `{}` template to pair with (its templates: {fine_names:?})",
                            kind(name)
                        ),
                    })?;
                pairs.push((name.clone(), f.clone()));
            }
            Some(MeshDiscrepancy::from_pairs(&dataset, &fine, &pairs).map_err(sur(fine_dir))?)
        }
        None => None,
    };
    let observe_fn = |o: &SampleOutputs, rng: &mut Rng| -> Result<SampleOutputs, String> {
        let read = SampleOutputs {
            histories: o
                .histories
                .iter()
                .filter(|(n, _)| used.contains_key(*n))
                .map(|(n, h)| (n.clone(), h.clone()))
                .collect(),
            contours: o.contours.clone(),
        };
        observe(&read, &used, model, discrepancy.as_ref(), rng)
    };
    train_observed(
        &dataset,
        config,
        Some(Measurement {
            model,
            observe: &observe_fn,
            mesh_pairs: discrepancy.as_ref().map_or(0, MeshDiscrepancy::len),
        }),
    )
    .map_err(sur(data_dir))
}
