//! Cost and accuracy of the default indentation scenes.
//!
//! Run: `cargo run --release -p calib --example scene_timing -- [PRESET[:ORDER] ...] [--save DIR]`
//! (presets `fast`, `balanced`, `reference`; default `balanced reference`; `:1` reads the
//! preset's mesh with linear elements, `[mesh] order = 1`, e.g. `balanced:1`; the reference
//! is `reference` with order 2; `--save DIR` writes each run's force history to
//! `DIR/<scene>-<preset>[-o1].csv`, `time_s,depth_um,force_nN`, for comparisons against other
//! runs).
//!
//! 1. Loads `examples/scenes/oocyte_flat.toml` and `oocyte_sharp.toml` (the paper's flat and
//!    5 um sphere indentation of the default oocyte: 10 um at 1 um/s, 50 s hold, a sample
//!    every 0.5 s) and sets the mesh preset (the sharp scene's `balanced` and `reference`
//!    get calib's contact-zone refinement, `Scene::mesh_options`).
//! 2. Simulates each scene on one thread, one run after the other.
//! 3. Prints one row per run: dofs, steps, Newton iterations, multiplier (Uzawa) updates,
//!    global assemblies and factorizations, wall and CPU seconds (user + system of this
//!    process, from `/proc/self/stat`; "-" elsewhere), the share of the wall time in assembly
//!    (material updates included), in the material updates alone and in numeric
//!    factorization, and,
//!    when `reference` is among the presets, the largest relative force error against the
//!    reference run of the same scene over the samples whose reference force exceeds 1 % of
//!    its peak.
//!
//! Expected on this machine (2 cores, unloaded, one thread): flat balanced 3738 dofs, sharp
//! balanced 5906 dofs, 123 steps; balanced within 1 % of reference on both scenes.
//!
//! The solver speed work, measured on the meshes before the mesh-preset change (2 cores
//! shared with other jobs, load average 4-6, one thread;
//! `cargo run --release -p calib --example scene_timing -- fast balanced`, the second of two
//! interleaved rounds of the solver before and after the solver speed work; CPU s is
//! the whole `simulate` call, mesh generation included; the shares are of the wall time):
//!
//! | scene | preset | dofs | Newton its | Uzawa | assemblies | factorizations | wall s | CPU s | assembly | material | factorization |
//! |---|---|---|---|---|---|---|---|---|---|---|---|
//! | flat, before | fast | 2198 | 559 | 204 | 707 | 40 | 1.37 | 1.25 | 81 % | 54 % | 8 % |
//! | flat, after | fast | 2198 | 559 | 204 | 707 | 40 | 0.93 | 0.91 | 62 % | 31 % | 9 % |
//! | flat, before | balanced | 5658 | 518 | 201 | 671 | 49 | 3.33 | 3.27 | 78 % | 53 % | 10 % |
//! | flat, after | balanced | 5658 | 517 | 201 | 670 | 49 | 2.14 | 2.10 | 58 % | 30 % | 12 % |
//! | sharp, before | fast | 2198 | 376 | 172 | 749 | 373 | 2.26 | 2.23 | 70 % | 40 % | 27 % |
//! | sharp, after | fast | 2198 | 548 | 172 | 706 | 62 | 1.28 | 0.88 | 59 % | 30 % | 15 % |
//! | sharp, before | balanced | 5658 | 366 | 170 | 732 | 366 | 6.80 | 6.52 | 65 % | 37 % | 31 % |
//! | sharp, after | balanced | 5658 | 520 | 175 | 682 | 65 | 3.66 | 2.52 | 58 % | 28 % | 15 % |
//!
//! 123 steps everywhere. The balanced forces after the change (`oocyte simulate`'s
//! force.csv) agree with those before to 1e-9 relative at every sample. On a quieter
//! moment of the same session flat balanced took 2.47 s CPU before and 1.93 s after, sharp
//! balanced 6.12 s and 1.92 s. After the merge with the new presets (same session, load
//! average 3-4):
//!
//! | scene | preset | dofs | Newton its | Uzawa | assemblies | factorizations | wall s | CPU s | assembly | material | factorization |
//! |---|---|---|---|---|---|---|---|---|---|---|---|
//! | flat | fast | 2198 | 559 | 204 | 707 | 40 | 0.93 | 0.86 | 62 % | 31 % | 9 % |
//! | flat | balanced | 3738 | 613 | 216 | 762 | 44 | 1.99 | 1.87 | 61 % | 30 % | 10 % |
//! | sharp | fast | 2198 | 548 | 172 | 706 | 62 | 1.15 | 1.05 | 60 % | 29 % | 14 % |
//! | sharp | balanced | 5906 | 540 | 178 | 718 | 82 | 2.98 | 2.86 | 56 % | 27 % | 17 % |
//!
//! Wall times depend on the machine's load (the shares much less).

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

/// CPU seconds (user + system) of this process so far, from `/proc/self/stat` (Linux; the
/// clock ticks are USER_HZ = 100 there); `None` where that file is unavailable.
fn cpu_seconds() -> Option<f64> {
    let stat = std::fs::read_to_string("/proc/self/stat").ok()?;
    // the fields after the parenthesised command name; utime and stime are fields 14 and 15
    let rest = stat.rsplit_once(')')?.1;
    let fields: Vec<&str> = rest.split_whitespace().collect();
    let ticks = |i: usize| fields.get(i)?.parse::<f64>().ok();
    Some((ticks(11)? + ticks(12)?) / 100.0)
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
    if args.is_empty() {
        args = vec!["balanced".into(), "reference".into()];
    }
    // (label, preset, order)
    let mut presets: Vec<(String, String, u8)> = Vec::new();
    for a in &args {
        let (p, order) = match a.split_once(':') {
            Some((p, "1")) => (p, 1),
            Some((p, "2")) => (p, 2),
            None => (a.as_str(), 2),
            Some(_) => return Err(format!("{a}: the order after ':' is 1 or 2").into()),
        };
        oocyte_geom::MeshPreset::from_name(p)?;
        let label = if order == 1 {
            format!("{p}, order 1")
        } else {
            p.to_string()
        };
        presets.push((label, p.to_string(), order));
    }
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../examples/scenes");
    println!(
        "| scene | preset | dofs | steps | Newton its | Uzawa updates | assemblies | factorizations | wall s | CPU s | assembly | material | factorization | max force error vs reference |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|");
    for name in ["flat", "sharp"] {
        let base = Scene::from_file(&dir.join(format!("oocyte_{name}.toml")))?;
        let mut runs: Vec<(String, SimulationResult, Option<f64>)> = Vec::new();
        for (label, p, order) in &presets {
            let mut scene = base.clone();
            scene.mesh.preset = Some(p.clone());
            scene.mesh.order = Some(*order);
            let cpu0 = cpu_seconds();
            let run = simulate(&scene, &SimulationOptions::default())?;
            let cpu = cpu_seconds().zip(cpu0).map(|(b, a)| b - a);
            if let Some(dir) = &save {
                let mut csv = String::from("time_s,depth_um,force_nN\n");
                for f in &run.force {
                    csv.push_str(&format!("{},{},{}\n", f.time_s, f.depth_um, f.force_nn));
                }
                let suffix = if *order == 1 { "-o1" } else { "" };
                std::fs::write(dir.join(format!("{name}-{p}{suffix}.csv")), csv)?;
            }
            runs.push((label.clone(), run, cpu));
        }
        let reference = runs
            .iter()
            .find(|(p, _, _)| p == "reference")
            .map(|(_, r, _)| r);
        for (p, r, cpu) in &runs {
            let s = &r.summary;
            let share = |x: f64| format!("{:.0} %", 100.0 * x / s.wall_seconds);
            let error = match reference {
                Some(reference) if p != "reference" => {
                    format!("{:.2} %", 100.0 * max_force_error(r, reference))
                }
                _ => "-".into(),
            };
            let cpu = cpu.map_or("-".into(), |c| format!("{c:.2}"));
            println!(
                "| {name} | {p} | {} | {} | {} | {} | {} | {} | {:.2} | {cpu} | {} | {} | {} | {error} |",
                s.dofs,
                s.steps,
                s.newton_iterations,
                s.uzawa_updates,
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
