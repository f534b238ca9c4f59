//! What the calibration's ramp step cap costs and buys: the fits' scenes (flat on the `fast`
//! mesh, sharp on `fast` refined under the 5 um tip to
//! [`calib::calibrate::SHARP_TIP_SIZE_FRACTION`] of its radius, 10 um at 1 um/s, 50 s
//! hold, a sample every 1 s as `CalibrationOptions::sample_dt_s`) at the paper's Table 2
//! zona with the centre of the space's fastest cytoplasm (`k_c` 3 1/s) and stiffest to
//! softest `g_c`, and at `k_c` 1 1/s; `[solver] ramp_rate_step` and `newton_tolerance` at
//! the scenes' defaults (0.5, 1e-8, the split network update), with the split update at
//! its calibration cap ([`calib::calibrate::FIT_RAMP_RATE_STEP_SPLIT`]), both split caps
//! with a Newton tolerance of 1e-6, a split cap of 2, and with the exponential network update
//! (`[solver] network_update`) caps of 1, 4 (the calibration's:
//! [`calib::calibrate::FIT_NETWORK_UPDATE`], [`calib::calibrate::FIT_RAMP_RATE_STEP`],
//! [`calib::calibrate::FIT_NEWTON_TOLERANCE`]) and none, against a cap of 0.125 with the
//! split update.
//!
//! ```text
//! cargo run --release -p calib --example fit_ramp_step
//! ```
//!
//! Prints one markdown table: curve, cytoplasm, cap, tolerance, steps (the ramp's are at
//! most `cap / k_c` long), Newton iterations, wall seconds on one thread, and the largest and the RMS force error
//! over the samples, both as a fraction of the reference's peak (the likelihood weighs
//! absolute errors against a noise that is a fraction of the peak).

use std::collections::BTreeMap;

use calib::calibrate::{
    FIT_NETWORK_UPDATE, FIT_NEWTON_TOLERANCE, FIT_RAMP_RATE_STEP, FIT_RAMP_RATE_STEP_SPLIT,
    SHARP_TIP_SIZE_FRACTION,
};
use calib::dataset::apply;
use calib::scene::{IndenterSpec, NetworkUpdateSpec};
use calib::simulate::SimulationResult;
use calib::{Scene, SimulationOptions, simulate};
use surrogate::space::ParameterPoint;

/// The cap of the reference runs.
const REFERENCE_CAP: f64 = 0.125;

/// The scenes' default Newton tolerance (`axifem::NewtonOptions`).
const SCENE_TOLERANCE: f64 = 1e-8;

/// A looser Newton tolerance.
const LOOSE_TOLERANCE: f64 = 1e-6;

fn fit_scene(
    sharp: bool,
    (g_c, k_c): (f64, f64),
    cap: f64,
    tol: f64,
    update: NetworkUpdateSpec,
) -> Result<Scene, String> {
    let indenter = if sharp {
        IndenterSpec::Sphere { radius_um: 5.0 }
    } else {
        IndenterSpec::Flat
    };
    let mut scene = Scene::default_oocyte(indenter);
    scene.mesh.preset = Some("fast".into());
    scene.mesh.tip_size_fraction = sharp.then_some(SHARP_TIP_SIZE_FRACTION);
    scene.protocol.sample_dt_s = 1.0;
    scene.protocol.hold_s = 50.0;
    scene.solver.ramp_rate_step = Some(cap);
    scene.solver.newton_tolerance = Some(tol);
    scene.solver.network_update = Some(update);
    scene.output = Default::default();
    let values = BTreeMap::from([
        ("g_zs".to_string(), 1.3),
        ("g_zd".to_string(), 0.51),
        ("k_z".to_string(), 0.112),
        ("kappa_z".to_string(), 40.0),
        ("g_c".to_string(), g_c),
        ("k_c".to_string(), k_c),
    ]);
    let scene = apply(&scene, &ParameterPoint { id: 0, values })?;
    scene.validate().map_err(|e| e.to_string())?;
    Ok(scene)
}

fn run(scene: &Scene) -> Result<SimulationResult, String> {
    simulate(scene, &SimulationOptions::default()).map_err(|e| e.to_string())
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    if let Some(a) = std::env::args().nth(1) {
        return Err(format!("{a}: fit_ramp_step takes no arguments").into());
    }
    println!(
        "| curve | g_c kPa | k_c 1/s | `network_update` | `ramp_rate_step` | `newton_tolerance` | steps | Newton its | wall s | largest error / peak | RMS error / peak |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|---|");
    let (split, exponential) = (NetworkUpdateSpec::Split, NetworkUpdateSpec::Exponential);
    let variants = [
        (0.5, SCENE_TOLERANCE, split, " (scenes' default)"),
        (FIT_RAMP_RATE_STEP_SPLIT, FIT_NEWTON_TOLERANCE, split, ""),
        (0.5, LOOSE_TOLERANCE, split, ""),
        (FIT_RAMP_RATE_STEP_SPLIT, LOOSE_TOLERANCE, split, ""),
        (2.0, FIT_NEWTON_TOLERANCE, split, ""),
        (1.0, FIT_NEWTON_TOLERANCE, exponential, ""),
        (
            FIT_RAMP_RATE_STEP,
            FIT_NEWTON_TOLERANCE,
            FIT_NETWORK_UPDATE,
            " (**calibration**)",
        ),
        (100.0, FIT_NEWTON_TOLERANCE, exponential, " (uncapped)"),
    ];
    let cytoplasms = [(0.3, 3.0), (0.1, 3.0), (0.02, 3.0), (0.3, 1.0)];
    for sharp in [false, true] {
        let curve = if sharp { "sharp" } else { "flat" };
        for (g_c, k_c) in cytoplasms {
            eprintln!("fit_ramp_step: {curve}, g_c {g_c}, k_c {k_c}");
            let reference = run(&fit_scene(
                sharp,
                (g_c, k_c),
                REFERENCE_CAP,
                SCENE_TOLERANCE,
                split,
            )?)?;
            let peak = reference
                .force
                .iter()
                .fold(0.0f64, |m, s| m.max(s.force_nn.abs()));
            for (cap, tol, update, label) in variants {
                let r = run(&fit_scene(sharp, (g_c, k_c), cap, tol, update)?)?;
                if r.force.len() != reference.force.len() {
                    return Err(format!(
                        "{curve} at cap {cap}: {} samples against the reference's {}",
                        r.force.len(),
                        reference.force.len()
                    )
                    .into());
                }
                let errors: Vec<f64> = r
                    .force
                    .iter()
                    .zip(&reference.force)
                    .map(|(a, b)| (a.force_nn - b.force_nn).abs() / peak)
                    .collect();
                let largest = errors.iter().fold(0.0f64, |m, &e| m.max(e));
                let rms = (errors.iter().map(|e| e * e).sum::<f64>() / errors.len() as f64).sqrt();
                println!(
                    "| {curve} | {g_c} | {k_c} | {} | {cap}{label} | {tol:.0e} | {} | {} | {:.2} | {:.3} % | {:.3} % |",
                    match update {
                        NetworkUpdateSpec::Split => "split",
                        NetworkUpdateSpec::Exponential => "exponential",
                    },
                    r.summary.steps,
                    r.summary.newton_iterations,
                    r.summary.wall_seconds,
                    100.0 * largest,
                    100.0 * rms
                );
            }
        }
    }
    println!();
    println!(
        "Reference: `ramp_rate_step` {REFERENCE_CAP}, `newton_tolerance` {SCENE_TOLERANCE:.0e}; the zona's own network (k_z 0.112 1/s) never sets the cap here."
    );
    Ok(())
}
