//! Cost and accuracy of the default indentation scenes (issue 5, Benchmarks).
//!
//! Run: `cargo run --release -p calib --example scene_timing -- [PRESET ...] [--save DIR]`
//! (presets `fast`, `balanced`, `reference`; default `balanced reference`; `--save DIR`
//! writes each run's force history to `DIR/<scene>-<preset>.csv`, `time_s,depth_um,force_nN`,
//! for comparisons against other runs).
//!
//! 1. Loads `examples/scenes/oocyte_flat.toml` and `oocyte_sharp.toml` (the paper's flat and
//!    5 um sphere indentation of the default oocyte: 10 um at 1 um/s, 50 s hold, a sample
//!    every 0.5 s) and sets the mesh preset (the sharp scene's `balanced` and `reference`
//!    get calib's contact-zone refinement, `Scene::mesh_options`).
//! 2. Simulates each scene on one thread, one run after the other.
//! 3. Prints one row per run: dofs, steps, Newton iterations, global assemblies and
//!    factorizations, wall seconds, the share of the wall time in assembly (material
//!    updates included), in the material updates alone and in numeric factorization, and,
//!    when `reference` is among the presets, the largest relative force error against the
//!    reference run of the same scene over the samples whose reference force exceeds 1 % of
//!    its peak.
//!
//! Expected on this machine (2 cores, unloaded, one thread): flat balanced 3738 dofs, sharp
//! balanced 5906 dofs, 123 steps, a few seconds each; balanced within 1 % of reference on
//! both scenes. Wall times depend on the machine's load (the shares
//! much less).

use std::path::Path;

use calib::{Scene, SimulationOptions, SimulationResult, simulate};

/// Largest |f - f_ref| / |f_ref| over samples with |f_ref| > 1 % of the reference peak.
fn max_force_error(run: &SimulationResult, reference: &SimulationResult) -> f64 {
    let peak = reference
        .force
        .iter()
        .fold(0.0f64, |m, s| m.max(s.force_nn.abs()));
    run.force
        .iter()
        .zip(&reference.force)
        .filter(|(_, r)| r.force_nn.abs() > 0.01 * peak)
        .map(|(s, r)| (s.force_nn - r.force_nn).abs() / r.force_nn.abs())
        .fold(0.0, f64::max)
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args: Vec<String> = std::env::args().skip(1).collect();
    let save = match args.iter().position(|a| a == "--save") {
        Some(i) if i + 1 < args.len() => {
            let dir = std::path::PathBuf::from(args.remove(i + 1));
            args.remove(i);
            std::fs::create_dir_all(&dir)?;
            Some(dir)
        }
        Some(_) => return Err("--save needs a directory".into()),
        None => None,
    };
    let mut presets = args;
    if presets.is_empty() {
        presets = vec!["balanced".into(), "reference".into()];
    }
    for p in &presets {
        oocyte_geom::MeshPreset::from_name(p)?;
    }
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../examples/scenes");
    println!(
        "| scene | preset | dofs | steps | Newton its | assemblies | factorizations | wall s | assembly | material | factorization | max force error vs reference |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|---|---|");
    for name in ["flat", "sharp"] {
        let base = Scene::from_file(&dir.join(format!("oocyte_{name}.toml")))?;
        let mut runs: Vec<(String, SimulationResult)> = Vec::new();
        for p in &presets {
            let mut scene = base.clone();
            scene.mesh.preset = Some(p.clone());
            let run = simulate(&scene, &SimulationOptions::default())?;
            if let Some(dir) = &save {
                let mut csv = String::from("time_s,depth_um,force_nN\n");
                for f in &run.force {
                    csv.push_str(&format!("{},{},{}\n", f.time_s, f.depth_um, f.force_nn));
                }
                std::fs::write(dir.join(format!("{name}-{p}.csv")), csv)?;
            }
            runs.push((p.clone(), run));
        }
        let reference = runs.iter().find(|(p, _)| p == "reference").map(|(_, r)| r);
        for (p, r) in &runs {
            let s = &r.summary;
            let share = |x: f64| format!("{:.0} %", 100.0 * x / s.wall_seconds);
            let error = match reference {
                Some(reference) if p != "reference" => {
                    format!("{:.2} %", 100.0 * max_force_error(r, reference))
                }
                _ => "-".into(),
            };
            println!(
                "| {name} | {p} | {} | {} | {} | {} | {} | {:.2} | {} | {} | {} | {error} |",
                s.dofs,
                s.steps,
                s.newton_iterations,
                s.assemblies,
                s.factorizations,
                s.wall_seconds,
                share(s.assembly_seconds),
                share(s.material_seconds),
                share(s.factorization_seconds),
            );
        }
    }
    Ok(())
}
