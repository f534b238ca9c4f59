//! The ramp's time step against a fast dynamic network: the step cap `[solver]
//! ramp_rate_step` (the ramp's step is at most `ramp_rate_step / k_max`) against a finely
//! stepped run.
//!
//! ```text
//! cargo run --release -p calib --example fast_kinetics
//! ```
//!
//! Corner `g_zs 0.2, g_zd 0.05 kPa, k_z 2 1/s, kappa_z 200 kPa, g_c 1 kPa, k_c 10 1/s` of
//! the default space (corner 60): the dataset template `flat:fast` (the default oocyte, flat
//! punch, fast mesh, 10 um at 1 um/s, a sample every 0.5 s, `calib::dataset::template`) at
//! that corner, held 1 s, through `calib::simulate`, one run after the other on one thread.
//! The finely stepped run steps onto a sample every 0.0125 s (`sampling = "stepped"`,
//! `k_c dt` = 0.125); the others use `ramp_rate_step` 100 (uncapped: the ramp's steps follow
//! the 0.5 s samples, `k_c dt` = 5), 4 (the exponential update's default), 2, 1, 0.5 (the
//! split update's default) and 0.25.
//!
//! Each cap is run with both network updates (`[solver] network_update`, `split` and
//! `exponential`, the default), each against the finely stepped run of the same update.
//!
//! Prints one markdown table: the update, the cap, steps, wall seconds, the relative force error at the
//! end of the ramp (t = 10 s), the largest relative error from t = 1 s on (with its time) and
//! the error 1 s into the hold, all against the finely stepped run at the same times; then a
//! line with the finely stepped runs' steps and ramp-end forces.

use std::path::Path;

use calib::dataset::{apply, template};
use calib::scene::{NetworkUpdateSpec, SolverSpec, StepSampling};
use calib::simulate::{ForceSample, SimulationResult};
use calib::{Scene, SimulationOptions, simulate};
use surrogate::space::ParameterSpace;

/// The corner's index in the default space (bit i set: parameter i at its upper bound).
const CORNER: u64 = 60;

fn corner_scene() -> Result<Scene, Box<dyn std::error::Error>> {
    let space = ParameterSpace::oocyte_default();
    let unit: Vec<f64> = (0..space.len())
        .map(|i| f64::from(u8::from(CORNER >> i & 1 == 1)))
        .collect();
    let values = space.denormalise(&unit)?;
    let base = template("flat:fast", Path::new("."))?;
    let mut scene = apply(&base.scene, &space.point(CORNER, &values)?)?;
    scene.protocol.hold_s = 1.0;
    scene.protocol.sample_dt_s = 0.5;
    Ok(scene)
}

fn run(label: &str, scene: &Scene) -> Result<SimulationResult, String> {
    scene.validate().map_err(|e| format!("{label}: {e}"))?;
    eprintln!("fast_kinetics: {label}");
    simulate(scene, &SimulationOptions::default()).map_err(|e| format!("{label}: {e}"))
}

/// The force of `fine` at time `t` (s): the sample at that time.
fn at(fine: &[ForceSample], t: f64) -> Result<f64, String> {
    fine.iter()
        .find(|s| (s.time_s - t).abs() < 1e-9)
        .map(|s| s.force_nn)
        .ok_or_else(|| format!("the finely stepped run has no sample at t = {t} s"))
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    if let Some(a) = std::env::args().nth(1) {
        return Err(format!("{a}: fast_kinetics takes no arguments").into());
    }
    let base = corner_scene()?;
    let updates = [
        ("split", NetworkUpdateSpec::Split),
        ("exponential (default)", NetworkUpdateSpec::Exponential),
    ];
    let mut fine = Vec::new();
    for (name, update) in updates {
        let mut fine_scene = base.clone();
        fine_scene.protocol.sample_dt_s = 0.0125;
        fine_scene.solver.sampling = Some(StepSampling::Stepped);
        fine_scene.solver.network_update = Some(update);
        fine.push(run(
            &format!("{name}, stepped every 0.0125 s"),
            &fine_scene,
        )?);
    }
    println!(
        "| `network_update` | `ramp_rate_step` | steps | wall s | F(ramp end) error | largest error, t >= 1 s | 1 s into the hold |"
    );
    println!("|---|---|---|---|---|---|---|");
    let caps = [100.0, 4.0, 2.0, 1.0, 0.5, 0.25];
    for ((name, update), fine) in updates.iter().zip(&fine) {
        let default_cap = SolverSpec {
            network_update: Some(*update),
            ramp_rate_step: None,
            ..base.solver
        }
        .ramp_rate_step_in_use();
        for cap in caps {
            let label = if cap == 100.0 {
                "uncapped (100: `k_c dt` = 5)".to_string()
            } else if cap == default_cap {
                format!("**{cap} (default)**")
            } else {
                format!("{cap}")
            };
            let mut scene = base.clone();
            scene.solver.ramp_rate_step = Some(cap);
            scene.solver.network_update = Some(*update);
            let r = run(&format!("{name}, {label}"), &scene)?;
            let rel = |s: &ForceSample| -> Result<f64, String> {
                let f = at(&fine.force, s.time_s)?;
                Ok((s.force_nn - f) / f)
            };
            let (mut worst, mut worst_t) = (0.0f64, 0.0);
            let (mut end, mut hold) = (f64::NAN, f64::NAN);
            for s in &r.force {
                if s.time_s < 1.0 - 1e-9 {
                    continue;
                }
                let e = rel(s)?;
                if e.abs() > worst.abs() {
                    (worst, worst_t) = (e, s.time_s);
                }
                if (s.time_s - 10.0).abs() < 1e-9 {
                    end = e;
                }
                if (s.time_s - 11.0).abs() < 1e-9 {
                    hold = e;
                }
            }
            println!(
                "| {name} | {label} | {} | {:.2} | {:+.2} % | {:+.2} % (t = {worst_t} s) | {:+.2} % |",
                r.summary.steps,
                r.summary.wall_seconds,
                100.0 * end,
                100.0 * worst,
                100.0 * hold
            );
        }
    }
    println!();
    let (a, b) = (at(&fine[0].force, 10.0)?, at(&fine[1].force, 10.0)?);
    println!(
        "Finely stepped runs: {} steps, {a:.3} nN (split) and {b:.3} nN (exponential) at the end of the ramp ({:+.3} % apart).",
        fine[0].summary.steps,
        100.0 * (b - a) / a
    );
    Ok(())
}
