//! # Ablation: the measurements behind the default preset
//!
//! Run: `cargo run --release -p surrogate --example sweep_toy -- NOISE MEMBERS HIDDEN EPOCHS BATCH LR`
//! e.g. `... -- 0.002 5 128x128 150 64 3e-3 1500 0.01 0` (then: N, the cytoplasm share, PCA components or 0, beta of beta-NLL, weight decay, differences 1|0, preset default|paper). Generates 1500 toy samples (seed 42) with the
//! given relative noise, trains the default family with the given settings and prints the
//! R^2 / coverage table and the training time.

use surrogate::toy::ToyModel;
use surrogate::{
    Dataset, DatasetSpec, Preset, Progress, RunOptions, TrainConfig, run_dataset, train,
};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let a: Vec<String> = std::env::args().collect();
    let get = |i: usize, d: &str| a.get(i).cloned().unwrap_or_else(|| d.to_string());
    let noise: f64 = get(1, "0.002").parse()?;
    let preset = if get(13, "default") == "paper" {
        Preset::Paper
    } else {
        Preset::Default
    };
    let mut cfg = TrainConfig::preset(preset, 7);
    cfg.members = get(2, "5").parse()?;
    cfg.hidden = get(3, "128x128")
        .split('x')
        .map(|s| s.parse())
        .collect::<Result<_, _>>()?;
    cfg.epochs = get(4, "150").parse()?;
    cfg.batch_size = get(5, "64").parse()?;
    cfg.learning_rate = get(6, "3e-3").parse()?;
    let n: usize = get(7, "1500").parse()?;
    let pca: usize = get(9, "0").parse()?;
    cfg.pca_components = (pca > 0).then_some(pca);
    cfg.beta_nll = get(10, "0.5").parse()?;
    cfg.weight_decay = get(11, "1e-4").parse()?;
    cfg.differences = get(12, "1").parse::<u8>()? == 1;
    let tmp = tempfile::tempdir()?;
    let toy = ToyModel {
        noise_relative: noise,
        cytoplasm_share: get(8, "0.01").parse()?,
        ..ToyModel::default()
    };
    let opts = RunOptions {
        progress: Progress::Quiet,
        ..RunOptions::default()
    };
    run_dataset(
        &DatasetSpec::oocyte_flat(n, 42),
        tmp.path(),
        |p| toy.forward(p),
        &opts,
    )?;
    let ds = Dataset::load(tmp.path())?;
    let (_m, rep) = train(&ds, &cfg)?;
    println!(
        "diff {} beta {} wd {} noise {noise} members {} hidden {:?} epochs {} batch {} lr {}",
        cfg.differences,
        cfg.beta_nll,
        cfg.weight_decay,
        cfg.members,
        cfg.hidden,
        cfg.epochs,
        cfg.batch_size,
        cfg.learning_rate
    );
    print!("{}", rep.table());
    Ok(())
}
