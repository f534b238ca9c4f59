//! Every corner of the default parameter space through `calib::simulate` (what `oocyte
//! simulate` and `oocyte dataset` run: the scene's mesh preset with the tip refinement, the
//! ramp's step cap, the deep-sphere fallback to bilinear elements at the axis).
//!
//! ```text
//! cargo run --release -p calib --example scene_corners -- [fast|balanced|reference] [flat|sharp] [hold_s] [--order 1|2] [--threads N]
//! cargo run --release -p calib --example scene_corners -- --table PRESET:INDENTER ... [--hold S] [--order 1|2] [--threads N]
//! ```
//!
//! The datasets' templates `flat:PRESET` and `sharp:PRESET` (the default oocyte: R = 75 um,
//! zona 15 um, 20 um pipette, 10 um at 1 um/s, samples every 0.5 s) with a hold (default
//! 10 s), at the 64 corners of `g_zs 0.2..8, g_zd 0.05..4 kPa,
//! k_z 0.02..2 1/s, kappa_z 2..200 kPa, g_c 0.01..1 kPa, k_c 0.01..10 1/s` (docs/architecture.md) run
//! `--threads` at a time (default 2), one thread each. One row per corner: the force at the
//! end of the ramp and of the hold, steps, Newton iterations, the largest penetration of the
//! tip between surface nodes, the wall time, and whether the run needed the fallback to
//! bilinear elements at the axis (`Summary::fallback`) or failed (then why). Then a count of
//! each.
//!
//! With `--table` (e.g. `--table balanced:sharp balanced:flat fast:sharp`) the corner rows of
//! each variant go to standard error and standard output gets one markdown table, a row per
//! variant: corners converged, by the fallback and failed (with their indices), the largest
//! penetration of the tip between surface nodes over the converged corners, and the wall time
//! of the 64 runs.

use std::path::Path;
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

use calib::dataset::{Template, apply, template};
use calib::{Error, Scene, SimulationOptions, SimulationResult, simulate};
use surrogate::space::ParameterSpace;

mod common;

/// The scene of one corner: the dataset template `flat:PRESET` or `sharp:PRESET` (the default
/// oocyte, `calib::dataset::template`) at the corner's parameters (`calib::dataset::apply`),
/// held `hold` s, with element order `order`.
fn corner_scene(
    space: &ParameterSpace,
    base: &Template,
    mask: usize,
    order: u8,
    hold: f64,
) -> Result<(Scene, [f64; 6]), Box<dyn std::error::Error + Send + Sync>> {
    let unit: Vec<f64> = (0..space.len())
        .map(|i| f64::from(u8::from(mask >> i & 1 == 1)))
        .collect();
    let values = space.denormalise(&unit)?;
    let mut scene = apply(&base.scene, &space.point(mask as u64, &values)?)?;
    scene.protocol.hold_s = hold;
    scene.mesh.order = Some(order);
    let p: [f64; 6] = values
        .try_into()
        .map_err(|_| "the default space has 6 parameters")?;
    Ok((scene, p))
}

fn row(mask: usize, p: [f64; 6], result: &Result<SimulationResult, String>, wall: f64) -> String {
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

/// One corner's line, its kind (0 converged, 1 by the fallback, 2 failed) and its largest
/// penetration of the tip between surface nodes (um; 0 for a failed run).
type Corner = (usize, String, u8, f64);

/// Runs the 64 corners of one variant, `threads` at a time, and returns them in order with
/// the total wall time.
fn run_corners(
    preset: &str,
    sharp: bool,
    hold: f64,
    order: u8,
    threads: usize,
) -> Result<(Vec<Corner>, f64), Box<dyn std::error::Error>> {
    let base = template(
        &format!("{}:{preset}", if sharp { "sharp" } else { "flat" }),
        Path::new("."),
    )?;
    let space = ParameterSpace::oocyte_default();
    let next = AtomicUsize::new(0);
    let rows: Mutex<Vec<Corner>> = Mutex::new(Vec::new());
    let total = Instant::now();
    std::thread::scope(|scope| {
        for _ in 0..threads {
            scope.spawn(|| {
                loop {
                    let mask = next.fetch_add(1, Ordering::Relaxed);
                    if mask >= 1 << space.len() {
                        break;
                    }
                    let clock = Instant::now();
                    let (p, result) = match corner_scene(&space, &base, mask, order, hold) {
                        Ok((scene, p)) => (
                            p,
                            simulate(&scene, &SimulationOptions::default())
                                .map_err(|e: Error| e.to_string()),
                        ),
                        Err(e) => ([f64::NAN; 6], Err(e.to_string())),
                    };
                    let wall = clock.elapsed().as_secs_f64();
                    let (kind, edge) = match &result {
                        Ok(r) if r.summary.fallback.is_some() => {
                            (1, r.summary.max_edge_penetration_um)
                        }
                        Ok(r) => (0, r.summary.max_edge_penetration_um),
                        Err(_) => (2, 0.0),
                    };
                    let line = row(mask, p, &result, wall);
                    if let Ok(mut rows) = rows.lock() {
                        rows.push((mask, line, kind, edge));
                    }
                }
            });
        }
    });
    let mut rows = rows.into_inner().map_err(|_| "a worker panicked")?;
    rows.sort_by_key(|r| r.0);
    Ok((rows, total.elapsed().as_secs_f64()))
}

fn header(preset: &str, sharp: bool, order: u8, hold: f64, threads: usize) -> String {
    format!(
        "{preset} mesh, order {order}, {} indenter, 10 um at 1 um/s, hold {hold} s, {threads} at a time\n{:>2} {:>4} {:>4} {:>4} {:>5} {:>4} {:>5} | {:>10} {:>10} {:>5} {:>6} {:>6} {:>7} how",
        if sharp { "sharp (5 um sphere)" } else { "flat" },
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
    )
}

/// The corners of `kind` as a list of indices, "-" for none.
fn corners_of(rows: &[Corner], kind: u8) -> String {
    let list: Vec<String> = rows
        .iter()
        .filter(|r| r.2 == kind)
        .map(|r| r.0.to_string())
        .collect();
    if list.is_empty() {
        "-".into()
    } else {
        list.join(", ")
    }
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args = common::Args::from_env();
    let order: u8 = args.parse_or("--order", 2)?;
    let threads: usize = args.parse_or("--threads", 2usize)?.max(1);
    let positional: Vec<&str> = {
        let mut out = Vec::new();
        let mut i = 0;
        while let Some(a) = args.get(i) {
            if a == "--table" {
                i += 1;
            } else if a.starts_with("--") {
                i += 2;
            } else {
                out.push(a);
                i += 1;
            }
        }
        out
    };
    let table = (0..).map_while(|i| args.get(i)).any(|a| a == "--table");
    if table {
        let hold: f64 = args.parse_or("--hold", 10.0)?;
        if positional.is_empty() {
            return Err("--table needs one or more PRESET:INDENTER (e.g. balanced:sharp)".into());
        }
        let mut variants = Vec::new();
        for v in &positional {
            let Some((preset, indenter)) = v.split_once(':') else {
                return Err(format!("{v}: not PRESET:INDENTER (e.g. balanced:sharp)").into());
            };
            oocyte_geom::MeshPreset::from_name(preset)?;
            let sharp = match indenter {
                "sharp" => true,
                "flat" => false,
                _ => return Err(format!("{v}: the indenter is flat or sharp").into()),
            };
            variants.push((preset, indenter, sharp));
        }
        let mut lines = Vec::new();
        for (preset, indenter, sharp) in variants {
            eprintln!("{}", header(preset, sharp, order, hold, threads));
            let (rows, wall) = run_corners(preset, sharp, hold, order, threads)?;
            let count = |k: u8| rows.iter().filter(|r| r.2 == k).count();
            let edge = rows.iter().fold(0.0f64, |m, r| m.max(r.3));
            for (_, line, _, _) in &rows {
                eprintln!("{line}");
            }
            lines.push(format!(
                "| {preset} | {indenter} | {} of {} | {} ({}) | {} ({}) | {edge:.3} | {wall:.1} |",
                count(0) + count(1),
                rows.len(),
                count(1),
                corners_of(&rows, 1),
                count(2),
                corners_of(&rows, 2),
            ));
        }
        println!(
            "Order {order}, 10 um at 1 um/s, hold {hold} s, {threads} corners at a time, one thread each."
        );
        println!();
        println!(
            "| mesh | indenter | converged | by the fallback (corners) | failed (corners) | largest tip penetration between nodes, um | wall s |"
        );
        println!("|---|---|---|---|---|---|---|");
        for l in lines {
            println!("{l}");
        }
        return Ok(());
    }
    let preset = positional.first().copied().unwrap_or("fast");
    oocyte_geom::MeshPreset::from_name(preset)?;
    let sharp = match positional.get(1).copied() {
        None | Some("flat") => false,
        Some("sharp") => true,
        Some(other) => return Err(format!("{other}: the indenter is flat or sharp").into()),
    };
    let hold: f64 = match positional.get(2) {
        None => 10.0,
        Some(h) => h
            .parse()
            .map_err(|_| format!("hold {h}: not a number of seconds"))?,
    };
    println!("{}", header(preset, sharp, order, hold, threads));
    let (rows, wall) = run_corners(preset, sharp, hold, order, threads)?;
    let mut counts = [0usize; 3];
    for (_, line, kind, _) in &rows {
        println!("{line}");
        counts[usize::from(*kind)] += 1;
    }
    println!(
        "{} of 64 converged ({} of them by the fallback to bilinear elements at the axis), {} failed; {wall:.1} s in all",
        counts[0] + counts[1],
        counts[1],
        counts[2],
    );
    Ok(())
}
