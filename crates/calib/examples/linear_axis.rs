//! Bilinear elements at the axis against the collapse of the Q9 element there: corner 24 of
//! the default parameter space under the sharp tip, with Q9 elements, with the elements near
//! the axis read as bilinear, and all bilinear.
//!
//! ```text
//! cargo run --release -p calib --example linear_axis
//! ```
//!
//! Corner 24 is `g_zs 0.2, g_zd 0.05 kPa, k_z 0.02 1/s, kappa_z 200 kPa, g_c 1 kPa, k_c 0.01
//! 1/s` (a soft, nearly incompressible zona on a stiff slow cytoplasm): the dataset template
//! `sharp:balanced` (the default oocyte under the 5 um sphere, 10 um at 1 um/s, a sample every
//! 0.5 s, `calib::dataset::template`) at that corner, held 1 s, through `calib::simulate`, one
//! run after the other on one thread. Variants: Q9 (`[mesh] linear_axis_radius_um = 0`, so
//! no fallback), the elements with a node within 2, 5 (the tip radius) and 10 um of the axis
//! bilinear (`linear_axis_radius_um`), all bilinear (`order = 1`) on `balanced` and on
//! `reference`.
//!
//! Prints one markdown table: variant, dofs, CPU seconds (user + system from
//! `/proc/self/stat`, "-" elsewhere), the peak force (or the depth where the run stopped) and
//! its relative difference from the all-bilinear `reference` run.

use std::path::Path;

use calib::dataset::{apply, template};
use calib::{Error, Scene, SimulationOptions, simulate};
use surrogate::space::ParameterSpace;

mod common;

/// Corner 24's index in the default space (bit i set: parameter i at its upper bound).
const CORNER: u64 = 24;

fn corner_scene(preset: &str) -> Result<Scene, Box<dyn std::error::Error>> {
    let space = ParameterSpace::oocyte_default();
    let unit: Vec<f64> = (0..space.len())
        .map(|i| f64::from(u8::from(CORNER >> i & 1 == 1)))
        .collect();
    let values = space.denormalise(&unit)?;
    let base = template(&format!("sharp:{preset}"), Path::new("."))?;
    let mut scene = apply(&base.scene, &space.point(CORNER, &values)?)?;
    scene.protocol.hold_s = 1.0;
    Ok(scene)
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    if let Some(a) = std::env::args().nth(1) {
        return Err(format!("{a}: linear_axis takes no arguments").into());
    }
    // (label, preset, order, linear_axis_radius_um)
    let variants: [(&str, &str, u8, Option<f64>); 6] = [
        ("Q9, balanced", "balanced", 2, Some(0.0)),
        ("linear within 2 um of the axis", "balanced", 2, Some(2.0)),
        (
            "linear within 5 um (the tip radius)",
            "balanced",
            2,
            Some(5.0),
        ),
        ("linear within 10 um", "balanced", 2, Some(10.0)),
        ("all linear, balanced", "balanced", 1, None),
        ("all linear, reference", "reference", 1, None),
    ];
    let mut rows = Vec::new();
    for (label, preset, order, radius) in variants {
        let mut scene = corner_scene(preset)?;
        scene.mesh.order = Some(order);
        scene.mesh.linear_axis_radius_um = radius;
        scene.validate().map_err(|e| format!("{label}: {e}"))?;
        eprintln!("linear_axis: {label}");
        let cpu0 = common::cpu_seconds();
        let result = simulate(&scene, &SimulationOptions::default());
        let cpu = common::cpu_seconds().zip(cpu0).map(|(b, a)| b - a);
        let outcome = match result {
            Ok(r) => Ok((
                r.summary.dofs,
                r.force.iter().fold(0.0f64, |m, s| m.max(s.force_nn)),
            )),
            Err(Error::DeepSphere { depth_um, .. }) => Err(format!("stops at {depth_um:.2} um")),
            Err(e) => return Err(format!("{label}: {e}").into()),
        };
        rows.push((label, outcome, cpu));
    }
    let reference = match rows.last() {
        Some((_, Ok((_, peak)), _)) => *peak,
        _ => return Err("the all-linear reference run did not converge".into()),
    };
    println!("| variant | dofs | CPU s | peak nN | against the linear reference mesh |");
    println!("|---|---|---|---|---|");
    let last = rows.len() - 1;
    for (i, (label, outcome, cpu)) in rows.iter().enumerate() {
        let cpu = cpu.map_or("-".into(), |c| format!("{c:.1}"));
        match outcome {
            Ok((dofs, peak)) => {
                let diff = if i == last {
                    "-".to_string()
                } else {
                    format!("{:+.2} %", 100.0 * (peak - reference) / reference)
                };
                println!("| {label} | {dofs} | {cpu} | {peak:.3} | {diff} |");
            }
            Err(stop) => println!("| {label} | - | {cpu} | {stop} | - |"),
        }
    }
    Ok(())
}
