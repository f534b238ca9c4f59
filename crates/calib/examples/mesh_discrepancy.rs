//! The mesh's discrepancy along the ramp, the size behind `calib::calibrate::mesh_shape_error`.
//!
//! For each oocyte of a set simulated on a calibration's meshes and on the reference preset
//! (`examples/datasets/mesh_discrepancy.toml`), and for each indenter: the best force scale
//! of the fit's mesh onto the reference (least squares over the samples above 5 % of the
//! peak), then the RMS of what that scale leaves on the ramp (samples after contact up to
//! the end of the ramp) and on the hold, relative to the peak. The scale is what the
//! calibration's force-scale nuisance absorbs; the ramp's remainder is the wiggle of the
//! contact's edge crossing element nodes, which the ramp's shape nuisance absorbs.
//!
//! Run:
//!
//! ```text
//! oocyte dataset examples/datasets/mesh_discrepancy.toml --out data/mesh_discrepancy --threads 2
//! cargo run --release -p calib --example mesh_discrepancy -- data/mesh_discrepancy
//! ```
//!
//! `--pairs fit=reference,...` names the pairs of templates to compare (default
//! `flat:fast=flat:reference,sharp_fast_tip02.toml=sharp:reference`); `--ramp-s` the ramp's
//! duration (default 10 s, the default protocol's 10 um at 1 um/s).
//!
//! `--contours fit=reference,...` compares the pairs' contours instead, for a set that
//! records them (`examples/datasets/contour_mesh_discrepancy.toml`, the size behind
//! `calib::calibrate::mesh_contour_error`): per oocyte and contour (name and time), the RMS
//! over the profile's values of the fit's mesh against the reference, um; printed are its
//! median and its largest over the oocytes and contours, and the largest per contour name.

mod common;

use calib::surrogate::Dataset;
use common::{Args, rms_difference};

fn rms(v: &[f64]) -> f64 {
    (v.iter().map(|x| x * x).sum::<f64>() / v.len().max(1) as f64).sqrt()
}

/// The `fit=reference` pairs of a comma-separated `flag` value.
fn pairs<'a>(flag: &str, list: &'a str) -> Result<Vec<(&'a str, &'a str)>, String> {
    list.split(',')
        .map(str::trim)
        .filter(|p| !p.is_empty())
        .map(|p| {
            p.split_once('=')
                .ok_or_else(|| format!("{flag}: \"{p}\" is not fit=reference"))
        })
        .collect()
}

fn percentile(v: &mut [f64], q: f64) -> f64 {
    v.sort_by(f64::total_cmp);
    v[((v.len() - 1) as f64 * q).round() as usize]
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args = Args::from_env();
    let usage = "usage: mesh_discrepancy DATASET_DIR [--pairs fit=reference,...] [--ramp-s S]";
    let Some(dir) = args.get(0) else {
        return Err(usage.into());
    };
    let list = args
        .value("--pairs")
        .unwrap_or_else(|| "flat:fast=flat:reference,sharp_fast_tip02.toml=sharp:reference".into());
    let ramp_s: f64 = args.parse_or("--ramp-s", 10.0)?;
    let data = Dataset::load(dir.as_ref())?;
    if let Some(list) = args.value("--contours") {
        return contours(&data, &list);
    }
    println!(
        "| fit's mesh | reference | oocytes | best scale (median) | ramp RMS % of peak (median) | ramp RMS (largest) | hold RMS (median) |"
    );
    println!("|---|---|---|---|---|---|---|");
    for (fit, reference) in pairs("--pairs", &list)? {
        let (mut scales, mut ramp, mut hold) = (Vec::new(), Vec::new(), Vec::new());
        for r in &data.records {
            let Some(o) = &r.outputs else { continue };
            let (Some(f), Some(g)) = (o.histories.get(fit), o.histories.get(reference)) else {
                return Err(
                    format!("sample {} lacks the history {fit} or {reference}", r.id).into(),
                );
            };
            if f.time_s != g.time_s {
                return Err(
                    format!("sample {}: {fit} and {reference} differ in times", r.id).into(),
                );
            }
            let peak = g.force_nn.iter().fold(0.0f64, |a, v| a.max(v.abs()));
            let (mut sxy, mut sxx) = (0.0, 0.0);
            for (x, y) in f.force_nn.iter().zip(&g.force_nn) {
                if x.abs() > 0.05 * peak {
                    sxy += x * y;
                    sxx += x * x;
                }
            }
            let a = sxy / sxx.max(1e-300);
            let rel: Vec<(f64, f64)> = f
                .time_s
                .iter()
                .zip(f.force_nn.iter().zip(&g.force_nn))
                .map(|(&t, (x, y))| (t, (y - a * x) / peak.max(1e-300)))
                .collect();
            let on_ramp: Vec<f64> = rel
                .iter()
                .filter(|(t, _)| *t > 0.0 && *t <= ramp_s + 1e-9)
                .map(|(_, v)| *v)
                .collect();
            let on_hold: Vec<f64> = rel
                .iter()
                .filter(|(t, _)| *t > ramp_s + 1e-9)
                .map(|(_, v)| *v)
                .collect();
            scales.push(a);
            ramp.push(100.0 * rms(&on_ramp));
            hold.push(100.0 * rms(&on_hold));
        }
        if scales.is_empty() {
            return Err("the set has no successful samples".into());
        }
        let n = scales.len();
        println!(
            "| {fit} | {reference} | {n} | {:.4} | {:.3} | {:.3} | {:.3} |",
            percentile(&mut scales, 0.5),
            percentile(&mut ramp, 0.5),
            percentile(&mut ramp, 1.0),
            percentile(&mut hold, 0.5)
        );
    }
    Ok(())
}

/// The `--contours` table (see the crate docs).
fn contours(data: &Dataset, list: &str) -> Result<(), Box<dyn std::error::Error>> {
    println!(
        "| fit's mesh | reference | oocytes | contours | RMS um (median) | RMS um (largest) | largest per contour |"
    );
    println!("|---|---|---|---|---|---|---|");
    for (fit, reference) in pairs("--contours", list)? {
        let mut all = Vec::new();
        let mut by_name: std::collections::BTreeMap<String, f64> = Default::default();
        let mut oocytes = 0;
        for r in &data.records {
            let Some(o) = &r.outputs else { continue };
            oocytes += 1;
            for (key, f) in &o.contours {
                let Some(rest) = key.strip_prefix(&format!("{fit}/")) else {
                    continue;
                };
                let g = o
                    .contours
                    .get(&format!("{reference}/{rest}"))
                    .ok_or_else(|| format!("sample {}: no {reference}/{rest}", r.id))?;
                let e = rms_difference(f, g);
                all.push(e);
                let name = rest.split('@').next().unwrap_or(rest).to_string();
                let m = by_name.entry(name).or_insert(0.0);
                *m = m.max(e);
            }
        }
        if all.is_empty() {
            return Err(format!("the set records no contours of {fit}").into());
        }
        let per: Vec<String> = by_name.iter().map(|(n, e)| format!("{n} {e:.3}")).collect();
        println!(
            "| {fit} | {reference} | {oocytes} | {} | {:.3} | {:.3} | {} |",
            all.len(),
            percentile(&mut all.clone(), 0.5),
            percentile(&mut all, 1.0),
            per.join(", ")
        );
    }
    Ok(())
}
