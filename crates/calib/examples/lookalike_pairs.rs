//! Look-alike pairs (the paper's Fig. 9a and Fig. 10): in a training set that records
//! contours, the pairs of samples whose force curves agree within the noise but whose
//! parameters differ, and whether their contours tell them apart.
//!
//! For every pair of the set's samples: the RMS difference of their force histories over
//! the larger peak, and the largest difference of a parameter in the space's normalised
//! coordinates (log-scaled parameters in log). A pair is a look-alike when the forces agree
//! within `--force-tol` (default 0.01, the 1 % noise of an indentation) and a parameter
//! differs by at least `--param-min` of its range (default 0.25). For each look-alike the
//! RMS difference of its contours (all the set records, um; arc-length profiles as r and z
//! values) is compared with a pixel's worth of noise (`--pixel-um`, default 0.3) and with
//! the mesh's contour error (`--mesh-um`, default 0: `calib::calibrate::mesh_contour_error`
//! gives it for a preset and depth).
//!
//! Prints one markdown table (pairs, look-alikes, how many differ in contours by more than
//! the pixel and the mesh error, the median contour difference), which parameter differs
//! most in the look-alikes, and the five look-alikes with the largest parameter difference.
//!
//! ```text
//! scripts/contour_study.sh flat40 WORK   # the set, WORK/set
//! cargo run --release -p calib --example lookalike_pairs -- WORK/set [--force-tol 0.01] \
//!     [--param-min 0.25] [--pixel-um 0.3] [--mesh-um 1.2]
//! ```

use std::collections::BTreeMap;

use calib::surrogate::Dataset;

mod common;
use common::{Args, rms_difference as rms};

/// One sample: its normalised parameters, its force history (the set's first), its peak,
/// and its contours in key order.
struct Sample {
    id: u64,
    u: Vec<f64>,
    force: Vec<f64>,
    peak: f64,
    contours: Vec<f64>,
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args = Args::from_env();
    let usage = "usage: lookalike_pairs DATASET_DIR [--force-tol 0.01] [--param-min 0.25] [--pixel-um 0.3] [--mesh-um 0]";
    let Some(dir) = args.get(0) else {
        return Err(usage.into());
    };
    let force_tol: f64 = args.parse_or("--force-tol", 0.01)?;
    let param_min: f64 = args.parse_or("--param-min", 0.25)?;
    let pixel: f64 = args.parse_or("--pixel-um", 0.3)?;
    let mesh: f64 = args.parse_or("--mesh-um", 0.0)?;
    let data = Dataset::load(dir.as_ref())?;
    let names = data.space.names();
    let mut samples = Vec::new();
    for r in &data.records {
        let Some(o) = &r.outputs else { continue };
        let Some(h) = o.histories.values().next() else {
            continue;
        };
        if o.contours.is_empty() {
            return Err(format!("sample {} records no contours", r.id).into());
        }
        let values: Vec<f64> = names.iter().map(|n| r.parameters[n]).collect();
        samples.push(Sample {
            id: r.id,
            u: data.space.normalise(&values)?,
            peak: h.force_nn.iter().fold(0.0f64, |a, f| a.max(f.abs())),
            force: h.force_nn.clone(),
            contours: o.contours.values().flatten().copied().collect(),
        });
    }
    let (mut pairs, mut alike) = (0usize, Vec::new());
    for (i, a) in samples.iter().enumerate() {
        for b in &samples[i + 1..] {
            if a.force.len() != b.force.len() || a.contours.len() != b.contours.len() {
                continue;
            }
            pairs += 1;
            let df = rms(&a.force, &b.force) / a.peak.max(b.peak).max(1e-300);
            if df > force_tol {
                continue;
            }
            let (j, du) =
                a.u.iter()
                    .zip(&b.u)
                    .map(|(x, y)| (x - y).abs())
                    .enumerate()
                    .max_by(|x, y| x.1.total_cmp(&y.1))
                    .unwrap_or((0, 0.0));
            if du >= param_min {
                alike.push((a, b, df, j, du, rms(&a.contours, &b.contours)));
            }
        }
    }
    let n = alike.len();
    let above = |t: f64| alike.iter().filter(|p| p.5 > t).count();
    let mut dc: Vec<f64> = alike.iter().map(|p| p.5).collect();
    dc.sort_by(f64::total_cmp);
    let pct = |k: usize| 100.0 * k as f64 / n.max(1) as f64;
    println!(
        "| samples | pairs | look-alikes (force within {:.1} %, a parameter {param_min} apart) | contours differ > {pixel} um | > the mesh's {mesh} um | contour difference (median) |",
        100.0 * force_tol
    );
    println!("|---|---|---|---|---|---|");
    println!(
        "| {} | {pairs} | {n} ({:.2} %) | {} ({:.0} %) | {} ({:.0} %) | {} |",
        samples.len(),
        100.0 * n as f64 / pairs.max(1) as f64,
        above(pixel),
        pct(above(pixel)),
        above(mesh.max(pixel)),
        pct(above(mesh.max(pixel))),
        dc.get(n / 2).map_or("-".into(), |v| format!("{v:.3} um"))
    );
    let mut by: BTreeMap<&str, usize> = BTreeMap::new();
    for p in &alike {
        *by.entry(names[p.3].as_str()).or_default() += 1;
    }
    println!(
        "\nThe parameter that differs most in the look-alikes: {}.",
        by.iter()
            .map(|(k, v)| format!("{k} {v}"))
            .collect::<Vec<_>>()
            .join(", ")
    );
    alike.sort_by(|x, y| y.4.total_cmp(&x.4));
    println!(
        "\n| samples | force RMS % of peak | parameter | normalised difference | contour RMS um |\n|---|---|---|---|---|"
    );
    for (a, b, df, j, du, c) in alike.iter().take(5) {
        println!(
            "| {} and {} | {:.2} | {} | {du:.2} | {c:.3} |",
            a.id,
            b.id,
            100.0 * df,
            names[*j]
        );
    }
    Ok(())
}
