//! Every corner of the default parameter space through `calib::simulate` (what `oocyte
//! simulate` and `oocyte dataset` run: the scene's mesh preset with the tip refinement, the
//! ramp's step cap, the deep-sphere fallback to bilinear elements at the axis).
//!
//! ```text
//! cargo run --release -p calib --example scene_corners -- [fast|balanced|reference] [flat|sharp] [hold_s] [--order 1|2] [--threads N]
//! ```
//!
//! The default oocyte (R = 75 um, zona 15 um, 20 um pipette), 10 um at 1 um/s, then a hold
//! (default 10 s), samples every 0.5 s. The 64 corners of `g_zs 0.2..8, g_zd 0.05..4 kPa,
//! k_z 0.02..2 1/s, kappa_z 2..200 kPa, g_c 0.01..1 kPa, k_c 0.01..10 1/s` (DESIGN.md) run
//! `--threads` at a time (default 2), one thread each. One row per corner: the force at the
//! end of the ramp and of the hold, steps, Newton iterations, the largest penetration of the
//! tip between surface nodes, the wall time, and whether the run needed the fallback (then
//! the depth at which the Q9 run stopped) or failed (then why). Then a count of each.

use std::path::Path;
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

use calib::{Error, Scene, SimulationOptions, SimulationResult, simulate};

const LOW: [f64; 6] = [0.2, 0.05, 0.02, 2.0, 0.01, 0.01];
const HIGH: [f64; 6] = [8.0, 4.0, 2.0, 200.0, 1.0, 10.0];

fn scene_text(p: [f64; 6], preset: &str, order: u8, sharp: bool, hold: f64) -> String {
    let [g_zs, g_zd, k_z, kappa_z, g_c, k_c] = p;
    let indenter = if sharp {
        "kind = \"sphere\"\nradius_um = 5.0"
    } else {
        "kind = \"flat\""
    };
    format!(
        r#"
[geometry]
kind = "oocyte"
radius_um = 75.0
zona_thickness_um = 15.0
[mesh]
preset = "{preset}"
order = {order}
[[material]]
region = "zona"
volumetric = {{ kind = "compressible", bulk_kpa = {kappa_z:?} }}
networks = [
  {{ kind = "static",  shear_kpa = {g_zs:?} }},
  {{ kind = "dynamic", shear_kpa = {g_zd:?}, rate_per_s = {k_z:?} }},
]
[[material]]
region = "cytoplasm"
volumetric = {{ kind = "incompressible" }}
networks = [ {{ kind = "dynamic", shear_kpa = {g_c:?}, rate_per_s = {k_c:?} }} ]
[indenter]
{indenter}
[support]
kind = "pipette"
inner_radius_um = 20.0
[protocol]
depth_um = 10.0
rate_um_per_s = 1.0
hold_s = {hold:?}
sample_dt_s = 0.5
"#
    )
}

fn row(mask: usize, p: [f64; 6], result: &Result<SimulationResult, Error>, wall: f64) -> String {
    let head = format!(
        "{mask:>2} {:>4} {:>4} {:>4} {:>5} {:>4} {:>5} |",
        p[0], p[1], p[2], p[3], p[4], p[5]
    );
    match result {
        Ok(r) => {
            let s = &r.summary;
            let ramp = r
                .force
                .iter()
                .find(|f| (f.time_s - 10.0).abs() < 1e-9)
                .map_or(f64::NAN, |f| f.force_nn);
            let end = r.force.last().map_or(f64::NAN, |f| f.force_nn);
            let how = match (&s.fallback, s.linear_axis_radius_um) {
                (Some(_), Some(radius)) => format!("fallback: linear within {radius} um"),
                _ => "ok".into(),
            };
            format!(
                "{head} {ramp:>10.4} {end:>10.4} {:>5} {:>6} {:>6.3} {wall:>7.2} {how}",
                s.steps, s.newton_iterations, s.max_edge_penetration_um
            )
        }
        Err(e) => format!("{head} failed after {wall:.2} s: {e}"),
    }
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args: Vec<String> = std::env::args().skip(1).collect();
    let mut take = |flag: &str| -> Option<String> {
        let i = args.iter().position(|a| a == flag)?;
        let v = args.get(i + 1).cloned();
        args.drain(i..(i + 2).min(args.len()));
        v
    };
    let order: u8 = take("--order").map(|s| s.parse()).transpose()?.unwrap_or(2);
    let threads: usize = take("--threads")
        .map(|s| s.parse())
        .transpose()?
        .unwrap_or(2)
        .max(1);
    let preset = args.first().cloned().unwrap_or_else(|| "fast".into());
    let sharp = args.get(1).is_some_and(|s| s == "sharp");
    let hold: f64 = args.get(2).map(|s| s.parse()).transpose()?.unwrap_or(10.0);
    oocyte_geom::MeshPreset::from_name(&preset)?;
    println!(
        "{preset} mesh, order {order}, {} indenter, 10 um at 1 um/s, hold {hold} s, {threads} at a time",
        if sharp { "sharp (5 um sphere)" } else { "flat" }
    );
    println!(
        "{:>2} {:>4} {:>4} {:>4} {:>5} {:>4} {:>5} | {:>10} {:>10} {:>5} {:>6} {:>6} {:>7} how",
        "#",
        "g_zs",
        "g_zd",
        "k_z",
        "kap_z",
        "g_c",
        "k_c",
        "F_ramp nN",
        "F_end nN",
        "steps",
        "newton",
        "edge",
        "wall s"
    );
    let next = AtomicUsize::new(0);
    let rows: Mutex<Vec<(usize, String, u8)>> = Mutex::new(Vec::new());
    let total = Instant::now();
    std::thread::scope(|scope| {
        for _ in 0..threads {
            scope.spawn(|| {
                loop {
                    let mask = next.fetch_add(1, Ordering::Relaxed);
                    if mask >= 64 {
                        break;
                    }
                    let p: [f64; 6] =
                        std::array::from_fn(|i| if mask >> i & 1 == 1 { HIGH[i] } else { LOW[i] });
                    let text = scene_text(p, &preset, order, sharp, hold);
                    let clock = Instant::now();
                    let result = Scene::from_toml_str(&text, Path::new("corner.toml"))
                        .and_then(|scene| simulate(&scene, &SimulationOptions::default()));
                    let wall = clock.elapsed().as_secs_f64();
                    // 0 ok, 1 fallback, 2 failed
                    let kind = match &result {
                        Ok(r) if r.summary.fallback.is_some() => 1,
                        Ok(_) => 0,
                        Err(_) => 2,
                    };
                    let line = row(mask, p, &result, wall);
                    if let Ok(mut rows) = rows.lock() {
                        rows.push((mask, line, kind));
                    }
                }
            });
        }
    });
    let mut rows = rows.into_inner().map_err(|_| "a worker panicked")?;
    rows.sort_by_key(|r| r.0);
    let mut counts = [0usize; 3];
    for (_, line, kind) in &rows {
        println!("{line}");
        counts[usize::from(*kind)] += 1;
    }
    println!(
        "{} of 64 converged ({} of them by the fallback to bilinear elements at the axis), {} failed; {:.1} s in all",
        counts[0] + counts[1],
        counts[1],
        counts[2],
        total.elapsed().as_secs_f64()
    );
    Ok(())
}
