//! `oocyte dataset SPEC --out DIR [--samples N] [--shard i/n] [--resume] [--threads N]`:
//! `DIR/samples.jsonl`, `DIR/spec.toml` and the scene of each template,
//! `DIR/scene_<template>.toml`.

use std::path::Path;

use calib::surrogate::{DatasetSpec, RunOptions, Shard, run_dataset};
use oocyte::calib::dataset::{check_recorded_templates, forward, record_templates, spec_templates};

use crate::CliError;

pub fn run(
    spec_file: &Path,
    out: &Path,
    samples: Option<usize>,
    shard: Option<&str>,
    resume: bool,
    threads: Option<usize>,
) -> Result<(), CliError> {
    let sur = |source| CliError::Surrogate {
        file: spec_file.to_path_buf(),
        source,
    };
    let spec = DatasetSpec::from_toml_file(spec_file).map_err(sur)?;
    let base = spec_file.parent().unwrap_or(Path::new("."));
    let templates = spec_templates(&spec, base).map_err(|source| CliError::Scene {
        file: spec_file.to_path_buf(),
        source,
    })?;
    let shard = match shard {
        Some(s) => Some(s.parse::<Shard>().map_err(sur)?),
        None => None,
    };
    // the set records its templates' scenes (scene_<template>.toml, for `oocyte train`)
    // when a run ends; a resumed run whose templates changed is refused first
    let scene_err = |source| CliError::Scene {
        file: out.to_path_buf(),
        source,
    };
    check_recorded_templates(out, &templates).map_err(scene_err)?;
    let options = RunOptions {
        shard,
        resume,
        samples,
        threads,
        ..RunOptions::default()
    };
    let outputs = spec.outputs.clone();
    let summary = run_dataset(
        &spec,
        out,
        |p| forward(&templates, &outputs, &spec.space, p),
        &options,
    )
    .map_err(sur)?;
    record_templates(out, &templates).map_err(scene_err)?;
    println!(
        "{}: {} of {} samples in this shard: {} ran ({} ok, {} failed), {} skipped, {:.1} s, {:.1} simulations/min -> {}",
        spec_file.display(),
        summary.in_shard,
        summary.design,
        summary.ran,
        summary.ok,
        summary.failed,
        summary.skipped,
        summary.wall_s,
        summary.per_minute,
        out.join("samples.jsonl").display()
    );
    if let Some((id, reason)) = &summary.first_failure
        && summary.ok == 0
    {
        return Err(CliError::Usage(format!(
            "all {} samples of this run failed (they are recorded in {}); sample {id}: {reason}",
            summary.failed,
            out.join("samples.jsonl").display()
        )));
    }
    Ok(())
}
