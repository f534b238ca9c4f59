//! Cost and accuracy of the default indentation scenes.
//!
//! Run: `cargo run --release -p calib --example scene_timing -- [PRESET[:ORDER] ...]
//! [--runs N] [--sampling stepped,interpolated] [--threads 1,2] [--save DIR]`
//!
//! - `PRESET`: `fast`, `balanced` or `reference` (default `balanced reference`); `:1` reads the
//!   preset's mesh with linear elements (`[mesh] order = 1`, e.g. `balanced:1`).
//! - `--runs N`: timed runs of each variant (default 1); the variants alternate within each
//!   round, so a machine's drift reaches them alike, and the medians are printed.
//! - `--sampling`: `[solver] sampling` values to compare (default the scene's, interpolated).
//! - `--threads`: element-loop threads to compare (default 1).
//! - `--table breakdown`: instead of the cost table, where each variant's time goes (see 3).
//! - `--save DIR`: writes each variant's force history (last run) to
//!   `DIR/<scene>-<preset>[-o1][-stepped][-tN].csv`, `time_s,depth_um,force_nN`.
//!
//! 1. Loads `examples/scenes/oocyte_flat.toml` and `oocyte_sharp.toml` (the paper's flat and
//!    5 um sphere indentation of the default oocyte: 10 um at 1 um/s, 50 s hold, a sample
//!    every 0.5 s) and sets the mesh preset (the sharp scene's `balanced` and `reference`
//!    get calib's contact-zone refinement, `Scene::mesh_options`).
//! 2. Simulates each variant, one after the other in this process.
//! 3. Prints a markdown table, one row per variant: dofs, steps, Newton iterations,
//!    multiplier (Uzawa) updates, global assemblies and factorizations, median wall and CPU
//!    seconds of the simulation (CPU: user + system of this process, from `/proc/self/stat`;
//!    "-" elsewhere), the share of the wall time in assembly (material updates included), in
//!    the material updates alone and in numeric factorization, and, when `reference` is among
//!    the presets, the largest relative force error against the `reference` run (order 2, the
//!    first sampling and thread count) of the same scene over the samples whose reference
//!    force exceeds 1 % of its peak. The last line gives the load average before and after.
//!    With `--table breakdown`, a row per variant gives the residual-only and the tangent
//!    assemblies and the factorizations, each with its mean milliseconds (of the last run),
//!    why Newton built each new tangent instead of reusing its factorization (none usable:
//!    the first solve, or the constrained set or frames changed; constrained motion pending;
//!    a slow contraction), the triangular solves (one per Newton iteration) and the share of
//!    the wall time outside these four (the per-step material passes, the contact checks,
//!    the set-up and the output).

use std::path::Path;

use calib::axifem::Parallelism;
use calib::scene::StepSampling;
use calib::{Scene, SimulationOptions, SimulationResult, simulate};

mod common;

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

/// The 1, 5 and 15 minute load averages, or "-".
fn load_average() -> String {
    std::fs::read_to_string("/proc/loadavg")
        .ok()
        .map(|s| s.split_whitespace().take(3).collect::<Vec<_>>().join(" "))
        .unwrap_or_else(|| "-".into())
}

fn median(mut x: Vec<f64>) -> f64 {
    x.sort_by(f64::total_cmp);
    match x.len() {
        0 => f64::NAN,
        n if n % 2 == 1 => x[n / 2],
        n => 0.5 * (x[n / 2 - 1] + x[n / 2]),
    }
}

/// One compared set-up of a scene.
struct Variant {
    preset: String,
    order: u8,
    sampling: StepSampling,
    threads: usize,
}

impl Variant {
    fn is_reference(&self, first: &Variant) -> bool {
        self.preset == "reference"
            && self.order == 2
            && self.sampling == first.sampling
            && self.threads == first.threads
    }
}

/// A comma-separated list of `parse`d values.
fn list<T>(text: &str, flag: &str, parse: impl Fn(&str) -> Option<T>) -> Result<Vec<T>, String> {
    text.split(',')
        .map(|v| parse(v.trim()).ok_or_else(|| format!("{flag} {text}: `{v}` is not valid")))
        .collect()
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args = common::Args::from_env();
    let runs: usize = args.parse_or("--runs", 1)?;
    if runs == 0 {
        return Err("--runs must be at least 1".into());
    }
    let samplings = match args.value("--sampling") {
        None => vec![StepSampling::default()],
        Some(v) => list(&v, "--sampling", |s| match s {
            "stepped" => Some(StepSampling::Stepped),
            "interpolated" => Some(StepSampling::Interpolated),
            _ => None,
        })?,
    };
    let threads = match args.value("--threads") {
        None => vec![1],
        Some(v) => list(&v, "--threads", |s| {
            s.parse::<usize>().ok().filter(|&t| t > 0)
        })?,
    };
    let breakdown = match args.value("--table").as_deref() {
        None | Some("costs") => false,
        Some("breakdown") => true,
        Some(t) => return Err(format!("--table {t}: use costs or breakdown").into()),
    };
    let save = args.value("--save").map(std::path::PathBuf::from);
    if let Some(dir) = &save {
        std::fs::create_dir_all(dir)?;
    }
    let mut presets: Vec<&str> = args.positional();
    if presets.is_empty() {
        presets = vec!["balanced", "reference"];
    }
    let mut variants: Vec<Variant> = Vec::new();
    for a in &presets {
        let (p, order) = match a.split_once(':') {
            Some((p, "1")) => (p, 1),
            Some((p, "2")) => (p, 2),
            None => (*a, 2),
            Some(_) => return Err(format!("{a}: the order after ':' is 1 or 2").into()),
        };
        oocyte_geom::MeshPreset::from_name(p)?;
        for &sampling in &samplings {
            for &t in &threads {
                variants.push(Variant {
                    preset: p.to_string(),
                    order,
                    sampling,
                    threads: t,
                });
            }
        }
    }
    let show_sampling = samplings.len() > 1;
    let show_threads = threads.len() > 1;
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../examples/scenes");
    let load_before = load_average();
    let mut header = String::from("| scene | preset |");
    if show_sampling {
        header.push_str(" sampling |");
    }
    if show_threads {
        header.push_str(" threads |");
    }
    header.push_str(if breakdown {
        " steps | Newton its (solves) | ms each | residual assemblies | ms each | tangent assemblies | ms each | factorizations | ms each | new tangents: constraints, motion, contraction | rest of wall |"
    } else {
        " dofs | steps | Newton its | Uzawa updates | assemblies | factorizations | wall s | CPU s | assembly | material | factorization | max force error vs reference |"
    });
    println!("{header}");
    println!("{}", "|---".repeat(header.matches('|').count() - 1) + "|");
    for name in ["flat", "sharp"] {
        let base = Scene::from_file(&dir.join(format!("oocyte_{name}.toml")))?;
        // per variant: the last run, and the wall and CPU seconds of every run
        let mut results: Vec<Option<SimulationResult>> = variants.iter().map(|_| None).collect();
        let mut walls: Vec<Vec<f64>> = vec![Vec::new(); variants.len()];
        let mut cpus: Vec<Vec<f64>> = vec![Vec::new(); variants.len()];
        for _ in 0..runs {
            for (i, v) in variants.iter().enumerate() {
                let mut scene = base.clone();
                scene.mesh.preset = Some(v.preset.clone());
                scene.mesh.order = Some(v.order);
                scene.solver.sampling = Some(v.sampling);
                let options = SimulationOptions {
                    parallelism: if v.threads == 1 {
                        Parallelism::Serial
                    } else {
                        Parallelism::Rayon { threads: v.threads }
                    },
                };
                let cpu0 = common::cpu_seconds();
                let run = simulate(&scene, &options)?;
                if let Some(c) = common::cpu_seconds().zip(cpu0).map(|(b, a)| b - a) {
                    cpus[i].push(c);
                }
                walls[i].push(run.summary.wall_seconds);
                results[i] = Some(run);
            }
        }
        if let Some(dir) = &save {
            for (v, r) in variants.iter().zip(&results) {
                let Some(r) = r else { continue };
                let mut csv = String::from("time_s,depth_um,force_nN\n");
                for f in &r.force {
                    csv.push_str(&format!("{},{},{}\n", f.time_s, f.depth_um, f.force_nn));
                }
                let mut file = format!("{name}-{}", v.preset);
                if v.order == 1 {
                    file.push_str("-o1");
                }
                if v.sampling == StepSampling::Stepped {
                    file.push_str("-stepped");
                }
                if v.threads > 1 {
                    file.push_str(&format!("-t{}", v.threads));
                }
                std::fs::write(dir.join(file + ".csv"), csv)?;
            }
        }
        let reference = variants
            .iter()
            .position(|v| v.is_reference(&variants[0]))
            .and_then(|i| results[i].as_ref());
        for (i, v) in variants.iter().enumerate() {
            let Some(r) = &results[i] else { continue };
            let s = &r.summary;
            let share = |x: f64| format!("{:.0} %", 100.0 * x / s.wall_seconds);
            let error = match reference {
                Some(reference) if !v.is_reference(&variants[0]) => {
                    format!("{:.2} %", 100.0 * max_force_error(r, reference))
                }
                _ => "-".into(),
            };
            let cpu = if cpus[i].is_empty() {
                "-".into()
            } else {
                format!("{:.2}", median(cpus[i].clone()))
            };
            let mut row = format!(
                "| {name} | {}{} |",
                v.preset,
                if v.order == 1 { ", order 1" } else { "" }
            );
            if show_sampling {
                row.push_str(match v.sampling {
                    StepSampling::Stepped => " stepped |",
                    StepSampling::Interpolated => " interpolated |",
                });
            }
            if show_threads {
                row.push_str(&format!(" {} |", v.threads));
            }
            if breakdown {
                let (account, residual) = (s.tangents, s.assemblies - s.tangents.assemblies);
                let each = |seconds: f64, n: usize| {
                    if n == 0 {
                        "-".to_string()
                    } else {
                        format!("{:.2}", 1e3 * seconds / n as f64)
                    }
                };
                let rest =
                    s.wall_seconds - s.assembly_seconds - s.factorization_seconds - s.solve_seconds;
                println!(
                    "{row} {} | {} | {} | {residual} | {} | {} | {} | {} | {} | {}, {}, {} | {} |",
                    s.steps,
                    s.newton_iterations,
                    each(s.solve_seconds, s.newton_iterations),
                    each(s.assembly_seconds - s.tangent_assembly_seconds, residual),
                    account.assemblies,
                    each(s.tangent_assembly_seconds, account.assemblies),
                    s.factorizations,
                    each(s.factorization_seconds, s.factorizations),
                    account.for_constraints,
                    account.for_motion,
                    account.for_contraction,
                    share(rest),
                );
                continue;
            }
            println!(
                "{row} {} | {} | {} | {} | {} | {} | {:.2} | {cpu} | {} | {} | {} | {error} |",
                s.dofs,
                s.steps,
                s.newton_iterations,
                s.uzawa_updates,
                s.assemblies,
                s.factorizations,
                median(walls[i].clone()),
                share(s.assembly_seconds),
                share(s.material_seconds),
                share(s.factorization_seconds),
            );
        }
    }
    println!();
    println!(
        "{runs} run(s) of each variant, alternating; {}. Load average before: {load_before}; after: {}.",
        if breakdown {
            "the counts and times of each variant's last run"
        } else {
            "medians"
        },
        load_average()
    );
    Ok(())
}
