//! Writes the scene files of a trained model directory from the dataset specs its sets were
//! made from: `scene_<history>.toml` for every history the network reads (what `oocyte
//! train` writes), for a model directory that lacks them.
//!
//! ```text
//! cargo run --release -p calib --example model_scenes -- MODEL_DIR SPEC [SPEC ...]
//! cargo run --release -p calib --example model_scenes -- models/oocyte-flat-sharp examples/datasets/oocyte_flat_fast.toml examples/datasets/oocyte_sharp_fast.toml
//! ```
//!
//! Each spec's templates are resolved against the spec's own directory, as `oocyte dataset`
//! resolves them (`calib::training::spec_model_scenes`); `model.json`, `model.safetensors`
//! and `report.json` are not touched.

use std::path::{Path, PathBuf};

use calib::calibrate::load_model;
use calib::dataset::scene_file_name;
use calib::training::spec_model_scenes;

fn main() {
    if let Err(e) = run() {
        eprintln!("error: {e}");
        std::process::exit(1);
    }
}

fn run() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let [dir, specs @ ..] = args.as_slice() else {
        return Err("usage: model_scenes MODEL_DIR SPEC [SPEC ...]".into());
    };
    if specs.is_empty() {
        return Err("usage: model_scenes MODEL_DIR SPEC [SPEC ...]".into());
    }
    let dir = Path::new(dir);
    let model = load_model(dir)?;
    let specs: Vec<PathBuf> = specs.iter().map(PathBuf::from).collect();
    let scenes = spec_model_scenes(&specs, model.card())?;
    scenes.write(dir)?;
    for h in scenes.histories() {
        println!("{}", dir.join(scene_file_name(h)).display());
    }
    Ok(())
}
