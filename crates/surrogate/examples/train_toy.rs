//! # Train the inverse network on the closed-form toy model, default vs paper preset
//!
//! Run: `cargo run --release -p surrogate --example train_toy [-- N_SAMPLES [OUT_DIR]]`
//!
//! 1. Generates N (default 1500) toy samples of the default oocyte space (Latin hypercube,
//!    seed 42) through the real dataset runner (`run_dataset`, rayon, `samples.jsonl`) into
//!    a temporary directory (or OUT_DIR) and prints the throughput.
//! 2. Trains the default preset (deep ensemble, heteroscedastic) and the paper preset on the
//!    same samples and the same held-out split; prints R^2 per parameter side by side, the
//!    coverage of the 90 % intervals, the verdicts and the training times.
//!    Then the same design run flat and sharp, trained on both histories: the change.
//! 3. Saves the default model (model.safetensors + model.json), reloads it, predicts one
//!    sample, and writes the predicted-vs-true PNGs of both presets.
//!
//! Sample run (2-core machine): see crates/surrogate/README.md, "Measured".

use std::path::PathBuf;

use surrogate::toy::ToyModel;
use surrogate::{
    Dataset, DatasetSpec, Preset, Progress, RunOptions, TrainConfig, TrainedModel, run_dataset,
    train, write_plots,
};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let n: usize = args.get(1).map(|s| s.parse()).transpose()?.unwrap_or(1500);
    let tmp = tempfile::tempdir()?;
    let out = args
        .get(2)
        .map(PathBuf::from)
        .unwrap_or_else(|| tmp.path().to_path_buf());
    let data_dir = out.join("dataset");

    // 1. Dataset through the real runner.
    let spec = DatasetSpec::oocyte_flat(n, 42);
    let toy = ToyModel::default();
    let opts = RunOptions {
        progress: Progress::Log,
        resume: true,
        ..RunOptions::default()
    };
    let run = run_dataset(&spec, &data_dir, |p| toy.forward(p), &opts)?;
    println!(
        "dataset: {} ran ({} ok, {} failed, {} skipped) in {:.2} s = {:.0} samples/min -> {}",
        run.ran,
        run.ok,
        run.failed,
        run.skipped,
        run.wall_s,
        run.per_minute,
        data_dir.display()
    );
    let ds = Dataset::load(&data_dir)?;

    // 2. Both presets on the same data and split (same seed).
    let (model, rep) = train(&ds, &TrainConfig::preset(Preset::Default, 7))?;
    let (_paper_model, paper) = train(&ds, &TrainConfig::preset(Preset::Paper, 7))?;
    println!("\ndefault preset:\n{}", rep.table());
    println!("paper preset:\n{}", paper.table());
    println!(
        "{:<9} {:>9} {:>9} {:>9} {:>9}  {:<18} {:<18}",
        "param", "R2 def", "R2 paper", "cov def", "cov pap", "verdict def", "verdict paper"
    );
    for (a, b) in rep.card.metrics.iter().zip(&paper.card.metrics) {
        let v = |x: bool| {
            if x {
                "identifiable"
            } else {
                "not identifiable"
            }
        };
        println!(
            "{:<9} {:>9.3} {:>9.3} {:>9.3} {:>9.3}  {:<18} {:<18}",
            a.name,
            a.r2,
            b.r2,
            a.coverage90,
            b.coverage90,
            v(a.identifiable),
            v(b.identifiable)
        );
    }
    println!(
        "training time: default {:.1} s, paper {:.1} s; mean coverage90: default {:.3}, paper {:.3}",
        rep.card.training_time_s,
        paper.card.training_time_s,
        rep.card.coverage90,
        paper.card.coverage90
    );

    // 2b. The same design run flat and sharp: both histories as inputs.
    let spec2 = DatasetSpec {
        templates: vec!["flat".into(), "sharp".into()],
        ..DatasetSpec::oocyte_flat(n, 42)
    };
    let data2 = out.join("dataset_flat_sharp");
    let run2 = run_dataset(
        &spec2,
        &data2,
        |p| toy.forward_templates(p, &spec2.templates),
        &opts,
    )?;
    let ds2 = Dataset::load(&data2)?;
    let (_m2, rep2) = train(&ds2, &TrainConfig::preset(Preset::Default, 7))?;
    println!(
        "\nflat + sharp ({} samples, {:.0} samples/min), default preset:",
        run2.ok, run2.per_minute
    );
    println!(
        "{:<9} {:>9} {:>12} {:>9} {:>12}",
        "param", "R2 flat", "R2 flat+sh", "width f", "width f+s"
    );
    for (a, b) in rep.card.metrics.iter().zip(&rep2.card.metrics) {
        println!(
            "{:<9} {:>9.3} {:>12.3} {:>9.3} {:>12.3}  {}",
            a.name,
            a.r2,
            b.r2,
            a.mean_width90,
            b.mean_width90,
            if b.identifiable {
                "identifiable"
            } else {
                "not identifiable"
            }
        );
    }
    println!(
        "training time flat + sharp: {:.1} s, coverage90 {:.3}",
        rep2.card.training_time_s, rep2.card.coverage90
    );

    // 3. Save, reload, predict, plot.
    let model_dir = out.join("model");
    model.save(&model_dir)?;
    let loaded = TrainedModel::load(&model_dir)?;
    let sample = ds.records[0]
        .outputs
        .clone()
        .ok_or("sample without outputs")?;
    let pred = loaded.predict(&sample)?;
    println!("\nsample 0 (true vs predicted [90% interval]):");
    for (i, name) in pred.names.iter().enumerate() {
        println!(
            "  {:<8} true {:>8.4}  pred {:>8.4} [{:>8.4}, {:>8.4}]{}",
            name,
            ds.records[0].parameters[name],
            pred.mean[i],
            pred.lower[i],
            pred.upper[i],
            if pred.identifiable[i] {
                ""
            } else {
                "  (not identifiable)"
            }
        );
    }
    let plots = out.join("plots");
    let mut written = write_plots(&rep, &plots.join("default"))?;
    written.extend(write_plots(&paper, &plots.join("paper"))?);
    println!("wrote {} PNGs under {}", written.len(), plots.display());
    Ok(())
}
