//! # Ablation on a stored dataset: train one configuration, print the held-out table
//!
//! Run: `cargo run --release -p surrogate --example train_dataset -- DATASET [KEY=VALUE ...]`
//!
//! Loads `DATASET/samples.jsonl` (e.g. a set written by `oocyte dataset`), starts from the
//! default preset (or `preset=paper`) and applies the overrides, trains, and prints the
//! configuration and the R^2 / RMSE / coverage table with the training time. Keys:
//! `preset` (default|paper), `seed`, `members`, `components` (mixture components; 1 = one
//! Gaussian head), `hidden` (e.g. `128x128`), `epochs`,
//! `batch`, `lr`, `beta` (beta-NLL), `wd` (weight decay), `diff` (0|1), `pca` (0 = off),
//! `test`, `cal` (fractions), `histories` (comma-separated names), `points`.
//! Nothing is written.

use std::path::Path;

use surrogate::{Dataset, Preset, TrainConfig, train};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let Some(dir) = args.first() else {
        return Err("usage: train_dataset DATASET [KEY=VALUE ...]".into());
    };
    let pairs: Vec<(&str, &str)> = args[1..]
        .iter()
        .map(|a| a.split_once('=').ok_or(format!("{a}: expected KEY=VALUE")))
        .collect::<Result<_, _>>()?;
    let preset = match pairs.iter().find(|(k, _)| *k == "preset").map(|p| p.1) {
        Some("paper") => Preset::Paper,
        Some("default") | None => Preset::Default,
        Some(other) => return Err(format!("preset={other}: use default or paper").into()),
    };
    let mut cfg = TrainConfig::preset(preset, 0);
    for &(k, v) in &pairs {
        match k {
            "preset" => {}
            "seed" => cfg.seed = v.parse()?,
            "members" => cfg.members = v.parse()?,
            "components" => cfg.components = v.parse()?,
            "hidden" => {
                cfg.hidden = v.split('x').map(str::parse).collect::<Result<_, _>>()?;
            }
            "epochs" => cfg.epochs = v.parse()?,
            "batch" => cfg.batch_size = v.parse()?,
            "lr" => cfg.learning_rate = v.parse()?,
            "beta" => cfg.beta_nll = v.parse()?,
            "wd" => cfg.weight_decay = v.parse()?,
            "diff" => cfg.differences = v == "1",
            "pca" => {
                let n: usize = v.parse()?;
                cfg.pca_components = (n > 0).then_some(n);
            }
            "test" => cfg.test_fraction = v.parse()?,
            "cal" => cfg.calibration_fraction = v.parse()?,
            "histories" => cfg.histories = Some(v.split(',').map(String::from).collect()),
            "points" => cfg.n_points = Some(v.parse()?),
            other => return Err(format!("unknown key {other}").into()),
        }
    }
    let ds = Dataset::load(Path::new(dir))?;
    let (_model, report) = train(&ds, &cfg)?;
    println!("{}: {} samples, {:?}", dir, ds.len(), pairs);
    print!("{}", report.table());
    Ok(())
}
