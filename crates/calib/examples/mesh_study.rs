//! How the mesh sets the force error of the default indentation scenes: the presets and the
//! variants of their sizes and of the sharp tip's contact-zone refinement, against the
//! `reference` preset or against finer check runs.
//!
//! ```text
//! cargo run --release -p calib --example mesh_study [-- --check]
//! ```
//!
//! Loads `examples/scenes/oocyte_flat.toml` and `oocyte_sharp.toml` (the default oocyte,
//! flat and 5 um sphere indenter, 10 um at 1 um/s, 50 s hold, a sample every 0.5 s) and runs
//! each mesh variant through `calib::simulate`, one after the other on one thread. A variant
//! is a preset with `[mesh]` keys set over it (sizes written pole / far / growth / zona layers,
//! um; "zone" is the sharp tip's refined surface zone, `refine_radius_um`, with elements of
//! `tip_size_fraction` x 5 um; "no zone" sets `refine_radius_um = 0`).
//!
//! Without flags every variant is compared with `reference`; with `--check` only the presets
//! are run and compared with a finer check run of each scene (flat 0.35 / 3 / 1.08 / 8; sharp
//! 0.25 / 4 / 1.12 / 6 with a 6 um zone at 0.25 um; about 41k and 44k dofs). Each mode takes
//! a few minutes on 2 cores.
//!
//! Prints one markdown table: scene, mesh, dofs, CPU seconds of the run (user + system from
//! `/proc/self/stat`, "-" elsewhere), the largest relative force error over the samples whose
//! force exceeds 1 % of the peak (with the time of that sample), and the largest over the hold
//! (t > 10.5 s).

use std::path::Path;

use calib::Scene;
use calib::simulate::{ForceSample, SimulationOptions, simulate};
use oocyte_geom::MeshSpec;

mod common;

/// One mesh: a label and the `[mesh]` keys set over the scene's.
struct Variant {
    label: &'static str,
    preset: &'static str,
    /// pole, far, growth, zona layers
    sizes: Option<(f64, f64, f64, usize)>,
    /// `refine_radius_um` (0: no zone)
    zone: Option<f64>,
    tip_size_fraction: Option<f64>,
}

const fn preset(label: &'static str, preset: &'static str) -> Variant {
    Variant {
        label,
        preset,
        sizes: None,
        zone: None,
        tip_size_fraction: None,
    }
}

impl Variant {
    fn apply(&self, mesh: &mut MeshSpec) {
        mesh.preset = Some(self.preset.to_string());
        if let Some((pole, far, growth, layers)) = self.sizes {
            mesh.size_at_pole_um = Some(pole);
            mesh.size_far_um = Some(far);
            mesh.growth = Some(growth);
            mesh.zona_layers = Some(layers);
        }
        if self.zone.is_some() {
            mesh.refine_radius_um = self.zone;
        }
        if self.tip_size_fraction.is_some() {
            mesh.tip_size_fraction = self.tip_size_fraction;
        }
    }
}

fn variants(scene: &str, check: bool) -> Vec<Variant> {
    let sized = |label, sizes, zone| Variant {
        label,
        preset: "balanced",
        sizes: Some(sizes),
        zone,
        tip_size_fraction: None,
    };
    let mut v = vec![preset("fast", "fast")];
    match (scene, check) {
        ("flat", false) => {
            v.push(preset("balanced (1.0 / 12 / 1.3 / 3)", "balanced"));
            v.push(sized("1.0 / 8 / 1.25 / 3", (1.0, 8.0, 1.25, 3), None));
            v.push(sized("1.0 / 12 / 1.35 / 3", (1.0, 12.0, 1.35, 3), None));
            v.push(sized("1.0 / 16 / 1.3 / 3", (1.0, 16.0, 1.3, 3), None));
        }
        (_, false) => {
            v.push(preset("balanced (zone 6 um at 0.75 um)", "balanced"));
            v.push(Variant {
                zone: Some(5.0),
                ..preset("balanced, zone 5 um", "balanced")
            });
            v.push(sized(
                "1.0 / 8 / 1.25 / 3, no zone",
                (1.0, 8.0, 1.25, 3),
                Some(0.0),
            ));
            v.push(Variant {
                sizes: Some((1.0, 12.0, 1.35, 3)),
                tip_size_fraction: Some(0.2),
                ..preset("1.0 / 12 / 1.35 / 3, zone 6 um at 1.0 um", "balanced")
            });
            v.push(sized(
                "0.4 / 12 / 1.25 / 3, no zone",
                (0.4, 12.0, 1.25, 3),
                Some(0.0),
            ));
            v.push(Variant {
                zone: Some(0.0),
                ..preset("reference sizes, no zone", "reference")
            });
        }
        (_, true) => v.push(preset("balanced", "balanced")),
    }
    v.push(preset("reference", "reference"));
    if check {
        v.push(if scene == "flat" {
            sized("check run, 0.35 / 3 / 1.08 / 8", (0.35, 3.0, 1.08, 8), None)
        } else {
            Variant {
                tip_size_fraction: Some(0.05),
                ..sized(
                    "check run, 0.25 / 4 / 1.12 / 6, zone 6 um at 0.25 um",
                    (0.25, 4.0, 1.12, 6),
                    None,
                )
            }
        });
    }
    v
}

/// (largest relative error over the samples above 1 % of the peak, its time; largest over
/// the hold, t > 10.5 s), on common sample times.
fn errors(run: &[ForceSample], reference: &[ForceSample]) -> Result<(f64, f64, f64), String> {
    if run.len() != reference.len() {
        return Err(format!(
            "{} samples against the reference's {}",
            run.len(),
            reference.len()
        ));
    }
    let peak = reference
        .iter()
        .fold(0.0f64, |m, s| m.max(s.force_nn.abs()));
    let (mut worst, mut at, mut hold) = (0.0f64, 0.0, 0.0f64);
    for (s, r) in run.iter().zip(reference) {
        if r.force_nn.abs() <= 0.01 * peak {
            continue;
        }
        let e = (s.force_nn - r.force_nn).abs() / r.force_nn.abs();
        if e > worst {
            (worst, at) = (e, s.time_s);
        }
        if s.time_s > 10.5 {
            hold = hold.max(e);
        }
    }
    Ok((worst, at, hold))
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args = common::Args::from_env();
    let check = match args.get(0) {
        None => false,
        Some("--check") => true,
        Some(other) => return Err(format!("{other}: unknown argument (only --check)").into()),
    };
    let against = if check { "check run" } else { "reference" };
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../examples/scenes");
    println!("| scene | mesh | dofs | CPU s | vs {against} | hold |");
    println!("|---|---|---|---|---|---|");
    for name in ["flat", "sharp"] {
        let file = dir.join(format!("oocyte_{name}.toml"));
        let base = Scene::from_file(&file).map_err(|e| format!("{}: {e}", file.display()))?;
        let mut runs = Vec::new();
        for v in variants(name, check) {
            let mut scene = base.clone();
            v.apply(&mut scene.mesh);
            scene
                .validate()
                .map_err(|e| format!("{name}, {}: {e}", v.label))?;
            eprintln!("mesh_study: {name}, {}", v.label);
            let cpu0 = common::cpu_seconds();
            let run = simulate(&scene, &SimulationOptions::default())
                .map_err(|e| format!("{name}, {}: {e}", v.label))?;
            let cpu = common::cpu_seconds().zip(cpu0).map(|(b, a)| b - a);
            runs.push((v.label, run, cpu));
        }
        let Some((_, finest, _)) = runs.last() else {
            return Err("no variant".into());
        };
        let finest = finest.force.clone();
        let last = runs.len() - 1;
        for (i, (label, run, cpu)) in runs.iter().enumerate() {
            let cpu = cpu.map_or("-".into(), |c| format!("{c:.1}"));
            let (error, hold) = if i == last {
                ("-".to_string(), "-".to_string())
            } else {
                let (worst, at, hold) =
                    errors(&run.force, &finest).map_err(|e| format!("{name}, {label}: {e}"))?;
                (
                    format!("{:.2} % (t = {at} s)", 100.0 * worst),
                    format!("{:.2} %", 100.0 * hold),
                )
            };
            println!(
                "| {name} | {label} | {} | {cpu} | {error} | {hold} |",
                run.summary.dofs
            );
        }
    }
    Ok(())
}
