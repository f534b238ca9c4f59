//! A trained model directory as a calibration reads it: the network (`model.json`,
//! `model.safetensors`) and the scene template of each history the network reads
//! (`scene_<history>.toml`, [`crate::dataset::scene_file_name`]: `scene_flat_fast.toml` for
//! the history `flat:fast`), which `oocyte train` writes from the set's templates.
//!
//! A curve's finite element model starts from the scene of the history the network reads
//! from it ([`super::template_curve_scene`]); without one, from the default oocyte
//! ([`super::curve_scene`]), and the calibration's notes say so.

use std::collections::BTreeMap;
use std::ops::Deref;
use std::path::Path;

use surrogate::{ModelCard, TrainedModel};

use crate::dataset::{Template, scene_file_name, write_templates};
use crate::error::{Error, Result, invalid};
use crate::experiment::Indenter;
use crate::scene::{IndenterSpec, Scene};

/// The scene templates of a model's histories, by history name (the template names of the
/// set it was trained on, e.g. `"flat:fast"`).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ModelScenes {
    scenes: BTreeMap<String, Scene>,
}

impl ModelScenes {
    /// No scenes.
    pub fn new() -> Self {
        Self::default()
    }

    /// Reads the scene file of every history `card` reads from `dir`; a history without
    /// one is left out. A file that cannot be read, is not a valid scene, or whose indenter
    /// is not the kind its history's name says (`flat...`: flat, `sharp...`: a sphere) is an
    /// [`Error::ModelScene`] that names it.
    pub fn load(dir: &Path, card: &ModelCard) -> Result<Self> {
        let mut scenes = ModelScenes::new();
        for h in &card.inputs.histories {
            let file = dir.join(scene_file_name(&h.name));
            if !file.exists() {
                continue;
            }
            let bad = |source: Error| Error::ModelScene {
                file: file.clone(),
                history: h.name.clone(),
                source: Box::new(source),
            };
            let scene = Scene::from_file(&file).map_err(bad)?;
            check_kind(&h.name, &scene).map_err(bad)?;
            scenes.insert(&h.name, scene);
        }
        Ok(scenes)
    }

    /// Sets the scene of `history`.
    pub fn insert(&mut self, history: &str, scene: Scene) {
        self.scenes.insert(history.to_string(), scene);
    }

    /// The scene of `history`, if there is one.
    pub fn get(&self, history: &str) -> Option<&Scene> {
        self.scenes.get(history)
    }

    /// The histories that have a scene, sorted.
    pub fn histories(&self) -> impl Iterator<Item = &str> {
        self.scenes.keys().map(String::as_str)
    }

    /// Number of scenes.
    pub fn len(&self) -> usize {
        self.scenes.len()
    }

    /// Whether there is none.
    pub fn is_empty(&self) -> bool {
        self.scenes.is_empty()
    }

    /// Writes every scene into `dir` as `scene_<history>.toml` ([`write_templates`]).
    pub fn write(&self, dir: &Path) -> Result<()> {
        let templates: Vec<Template> = self
            .scenes
            .iter()
            .map(|(name, scene)| Template {
                name: name.clone(),
                scene: scene.clone(),
            })
            .collect();
        write_templates(dir, &templates)
    }
}

/// A history's name says its curve (`flat...`, `sharp...`): its scene's indenter must be
/// of that kind.
fn check_kind(history: &str, scene: &Scene) -> Result<()> {
    let Some(named) = named_indenter(history) else {
        return Ok(());
    };
    if named == scene_indenter(scene) {
        return Ok(());
    }
    Err(invalid(
        "indenter.kind",
        match scene.indenter {
            IndenterSpec::Flat => "\"flat\"",
            IndenterSpec::Sphere { .. } => "\"sphere\"",
        },
        format!(
            "the history `{history}` is read from {} curves: its scene needs {} indenter",
            named.name(),
            match named {
                Indenter::Flat => "a flat",
                Indenter::Sharp => "a sphere",
            }
        ),
    ))
}

/// The curve a history's name says it is read from: `flat...` or `sharp...`.
pub(super) fn named_indenter(history: &str) -> Option<Indenter> {
    match history.split(':').next() {
        Some("flat") => Some(Indenter::Flat),
        Some("sharp") => Some(Indenter::Sharp),
        _ => None,
    }
}

/// The kind of curve a scene simulates: flat, or sharp for any sphere.
pub(super) fn scene_indenter(scene: &Scene) -> Indenter {
    Indenter::of_spec(&scene.indenter)
}

/// A trained model directory: the network and its histories' scenes. Dereferences to the
/// network, so that `model.card()` and the prediction methods read as on a
/// [`TrainedModel`].
#[derive(Debug)]
pub struct Model {
    /// The network (`model.json`, `model.safetensors`).
    pub network: TrainedModel,
    /// The scene template of each history that has a scene file.
    pub scenes: ModelScenes,
}

impl Model {
    /// Loads `dir`: the network ([`TrainedModel::load`]) and the scene files of its
    /// histories ([`ModelScenes::load`]; a directory without them is a model of the default
    /// oocyte).
    pub fn load(dir: &Path) -> Result<Self> {
        let network = TrainedModel::load(dir).map_err(|source| Error::Model {
            dir: dir.to_path_buf(),
            source: Box::new(source),
        })?;
        let scenes = ModelScenes::load(dir, network.card())?;
        Ok(Model { network, scenes })
    }
}

impl Deref for Model {
    type Target = TrainedModel;
    fn deref(&self) -> &TrainedModel {
        &self.network
    }
}

/// What [`calibrate`](fn@super::calibrate) reads of a model: the network and, when known,
/// the scene templates of its histories. A bare [`TrainedModel`] has none (its curves are
/// modelled on the default oocyte); a [`Model`] loaded from its directory has those of its
/// scene files.
pub trait CalibrationModel: Sync {
    /// The network.
    fn network(&self) -> &TrainedModel;
    /// The histories' scenes; None when they are not known (a network without its
    /// directory).
    fn scenes(&self) -> Option<&ModelScenes>;
}

impl CalibrationModel for TrainedModel {
    fn network(&self) -> &TrainedModel {
        self
    }
    fn scenes(&self) -> Option<&ModelScenes> {
        None
    }
}

impl CalibrationModel for Model {
    fn network(&self) -> &TrainedModel {
        &self.network
    }
    fn scenes(&self) -> Option<&ModelScenes> {
        Some(&self.scenes)
    }
}

/// The curve a history of `model` is read from: the one its name says (`flat...`,
/// `sharp...`), else the kind of its scene's indenter.
pub(super) fn history_indenter<M: CalibrationModel + ?Sized>(
    model: &M,
    history: &str,
) -> Result<Indenter> {
    if let Some(i) = named_indenter(history) {
        return Ok(i);
    }
    match model.scenes().and_then(|s| s.get(history)) {
        Some(scene) => Ok(scene_indenter(scene)),
        None => Err(invalid(
            "model.inputs",
            history,
            "the model reads a history that is neither flat nor sharp and has no scene file: use a model trained on the flat/sharp templates, or one whose directory holds the scene of each history (written by `oocyte train`)",
        )),
    }
}

/// The history of `model` read from curves of `indenter`, and its scene: the first history
/// of that kind, with its scene when the model has one. None when the model reads no such
/// curve.
pub(super) fn curve_history<M: CalibrationModel + ?Sized>(
    model: &M,
    indenter: Indenter,
) -> Result<Option<(&str, Option<&Scene>)>> {
    for h in &model.network().card().inputs.histories {
        if history_indenter(model, &h.name)? == indenter {
            let scene = model.scenes().and_then(|s| s.get(&h.name));
            return Ok(Some((h.name.as_str(), scene)));
        }
    }
    Ok(None)
}
