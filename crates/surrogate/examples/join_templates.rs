//! Joins datasets of one design that were run with different templates (e.g. a flat set and
//! a sharp set with the same space, count, seed and sampler) into one set whose samples
//! carry every template's history, as if run with `templates = [..all..]`.
//!
//! ```text
//! cargo run --release -p surrogate --example join_templates -- OUT_DIR SET_A SET_B [SET_C ...]
//! ```
//!
//! A sample id is kept only if it succeeded in every set; ids whose parameters differ
//! between sets (a different design) are an error. The joined set is written as `spec.toml`
//! (the templates of all sets in order) and `samples.jsonl`, sorted by id, with every set's
//! template scene files (`scene_<kind>_<preset>.toml`, which `oocyte train` copies into the
//! model); two sets with the same scene file name and other contents are an error.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use surrogate::{DatasetSpec, SampleRecord, SampleStatus, load_samples};

fn join(out: &Path, sets: &[PathBuf]) -> Result<String, String> {
    let mut spec: Option<DatasetSpec> = None;
    let mut joined: BTreeMap<u64, SampleRecord> = BTreeMap::new();
    let mut present: BTreeMap<u64, usize> = BTreeMap::new();
    for dir in sets {
        let s = DatasetSpec::from_toml_file(&dir.join("spec.toml")).map_err(|e| e.to_string())?;
        match &mut spec {
            None => spec = Some(s.clone()),
            Some(first) => {
                if first.count != s.count
                    || first.seed != s.seed
                    || first.sampler != s.sampler
                    || first.space != s.space
                {
                    return Err(format!(
                        "{} is not the same design (count, seed, sampler and space must agree)",
                        dir.display()
                    ));
                }
                first.templates.extend(s.templates.iter().cloned());
            }
        }
        let loaded = load_samples(&dir.join("samples.jsonl")).map_err(|e| e.to_string())?;
        let mut seen = std::collections::BTreeSet::new();
        for r in loaded.records {
            if r.status != SampleStatus::Ok || !seen.insert(r.id) {
                continue;
            }
            let Some(outputs) = r.outputs.clone() else {
                continue;
            };
            *present.entry(r.id).or_default() += 1;
            match joined.get_mut(&r.id) {
                None => {
                    joined.insert(r.id, r);
                }
                Some(j) => {
                    if j.parameters != r.parameters {
                        return Err(format!(
                            "sample {} has other parameters in {}",
                            r.id,
                            dir.display()
                        ));
                    }
                    j.wall_s += r.wall_s;
                    if let Some(o) = j.outputs.as_mut() {
                        o.histories.extend(outputs.histories);
                        o.contours.extend(outputs.contours);
                    }
                }
            }
        }
    }
    let spec = spec.ok_or("give at least one set")?;
    spec.validate().map_err(|e| e.to_string())?;
    let n_sets = sets.len();
    joined.retain(|id, _| present.get(id) == Some(&n_sets));
    let scenes = scene_files(sets)?;
    std::fs::create_dir_all(out).map_err(|e| format!("create {}: {e}", out.display()))?;
    let mut text = String::new();
    for r in joined.values() {
        text.push_str(&serde_json::to_string(r).map_err(|e| e.to_string())?);
        text.push('\n');
    }
    std::fs::write(out.join("spec.toml"), spec.to_toml_string())
        .map_err(|e| format!("write spec.toml: {e}"))?;
    for (name, text) in &scenes {
        std::fs::write(out.join(name), text).map_err(|e| format!("write {name}: {e}"))?;
    }
    std::fs::write(out.join("samples.jsonl"), text)
        .map_err(|e| format!("write samples.jsonl: {e}"))?;
    Ok(format!(
        "{} samples with templates {:?} -> {}",
        joined.len(),
        spec.templates,
        out.display()
    ))
}

/// The template scene files (`scene_*.toml`) of all `sets`, by file name; the same name
/// with other contents in two sets is an error.
fn scene_files(sets: &[PathBuf]) -> Result<BTreeMap<String, String>, String> {
    let mut scenes: BTreeMap<String, String> = BTreeMap::new();
    for dir in sets {
        let entries = std::fs::read_dir(dir).map_err(|e| format!("read {}: {e}", dir.display()))?;
        for entry in entries {
            let path = entry
                .map_err(|e| format!("read {}: {e}", dir.display()))?
                .path();
            let Some(name) = path.file_name().and_then(|n| n.to_str()) else {
                continue;
            };
            if !(name.starts_with("scene_") && name.ends_with(".toml")) {
                continue;
            }
            let text = std::fs::read_to_string(&path)
                .map_err(|e| format!("read {}: {e}", path.display()))?;
            match scenes.get(name) {
                Some(other) if *other != text => {
                    return Err(format!(
                        "{} differs from the {name} of an earlier set: the sets' templates disagree",
                        path.display()
                    ));
                }
                Some(_) => {}
                None => {
                    scenes.insert(name.to_string(), text);
                }
            }
        }
    }
    Ok(scenes)
}

fn main() {
    let args: Vec<PathBuf> = std::env::args_os().skip(1).map(PathBuf::from).collect();
    if args.len() < 3 {
        eprintln!("usage: join_templates OUT_DIR SET_A SET_B [SET_C ...]");
        std::process::exit(2);
    }
    match join(&args[0], &args[1..]) {
        Ok(msg) => println!("{msg}"),
        Err(e) => {
            eprintln!("error: {e}");
            std::process::exit(1);
        }
    }
}
