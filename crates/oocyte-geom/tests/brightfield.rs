//! Measurement accuracy, in pixels, on bright-field scenes of the independent generator
//! (`tests/common/brightfield.rs`): 5 scenes for each of 6 looks (clean, halo, 16-bit,
//! polar body, pipette, strong noise), random sizes, zona thicknesses, pixel sizes,
//! centres and imaging conditions.
//!
//! The error table (median / 90th percentile / max of |error| per feature and look):
//! `cargo test -p oocyte-geom --test brightfield -- --nocapture error_table`

#[path = "common/brightfield.rs"]
mod brightfield;

use std::sync::OnceLock;

use brightfield::{BrightField, Depth, Look};
use oocyte_geom::measure::{MeasureOptions, measure_gray};
use oocyte_geom::{Measurement, measure_image};

const PER_LOOK: u64 = 5;

/// Signed errors, px: outer radius, inner radius, centre x, centre y.
type Errors = [f64; 4];
const FEATURES: [&str; 4] = ["outer radius", "inner radius", "centre x", "centre y"];

fn measure(scene: &BrightField, dir: &std::path::Path) -> Result<Measurement, String> {
    let img = scene.render();
    match scene.depth {
        Depth::Sixteen(_) => {
            // Through a file, as the CLI reads it: PNG or TIFF, 16-bit grayscale.
            let ext = if scene.seed.is_multiple_of(2) {
                "png"
            } else {
                "tif"
            };
            let path = dir.join(format!("scene{}.{ext}", scene.seed));
            BrightField::to_u16(&img)
                .save(&path)
                .map_err(|e| e.to_string())?;
            measure_image(&path, scene.pixel_um).map_err(|e| e.to_string())
        }
        Depth::Eight => measure_gray(&img, scene.pixel_um, &MeasureOptions::default())
            .map_err(|e| e.to_string()),
    }
}

struct Case {
    look: Look,
    seed: u64,
    scene: BrightField,
    result: Result<Errors, String>,
}

fn cases() -> &'static [Case] {
    static CASES: OnceLock<Vec<Case>> = OnceLock::new();
    CASES.get_or_init(|| {
        let dir = tempfile::tempdir().unwrap();
        let mut out = Vec::new();
        for look in Look::ALL {
            for seed in 1..=PER_LOOK {
                let scene = BrightField::random(look, seed);
                let result = measure(&scene, dir.path()).map(|m| {
                    [
                        m.outer_radius_px - scene.outer_px(),
                        m.inner_radius_px - scene.inner_px(),
                        m.center_px[0] - scene.center_px[0],
                        m.center_px[1] - scene.center_px[1],
                    ]
                });
                out.push(Case {
                    look,
                    seed,
                    scene,
                    result,
                });
            }
        }
        out
    })
}

/// Median, 90th percentile and max of |e| (nearest-rank percentiles).
fn stats(mut v: Vec<f64>) -> [f64; 3] {
    if v.is_empty() {
        return [f64::NAN; 3];
    }
    v.iter_mut().for_each(|e| *e = e.abs());
    v.sort_by(f64::total_cmp);
    let at = |q: f64| v[((q * v.len() as f64).ceil() as usize).clamp(1, v.len()) - 1];
    [at(0.5), at(0.9), v[v.len() - 1]]
}

fn column(cases: &[&Case], k: usize) -> Vec<f64> {
    cases
        .iter()
        .filter_map(|c| c.result.as_ref().ok().map(|e| e[k]))
        .collect()
}

#[test]
fn error_table() {
    let all = cases();
    for c in all {
        let s = &c.scene;
        match &c.result {
            Ok(e) => eprintln!(
                "{:>12} seed {}: {}x{} px, {:.3} um/px, R {:.1} px, r {:.1} px, halo {}, psf {:.2} px: errors outer {:+.3} inner {:+.3} x {:+.3} y {:+.3} px",
                c.look.name(),
                c.seed,
                s.width,
                s.height,
                s.pixel_um,
                s.outer_px(),
                s.inner_px(),
                s.halo_um
                    .map_or("none".to_string(), |h| format!("{:.1} px", h / s.pixel_um)),
                s.psf_px,
                e[0],
                e[1],
                e[2],
                e[3]
            ),
            Err(e) => eprintln!("{:>12} seed {}: FAILED: {e}", c.look.name(), c.seed),
        }
    }
    println!();
    println!(
        "| look | measured | outer radius | inner radius | centre x | centre y |\n|---|---|---|---|---|---|"
    );
    let mut groups: Vec<(String, Vec<&Case>)> = Look::ALL
        .iter()
        .map(|&l| {
            (
                l.name().to_string(),
                all.iter().filter(|c| c.look == l).collect(),
            )
        })
        .collect();
    groups.push(("all".to_string(), all.iter().collect()));
    for (name, group) in &groups {
        let ok = group.iter().filter(|c| c.result.is_ok()).count();
        let cells: Vec<String> = (0..4)
            .map(|k| {
                let [m, p, x] = stats(column(group, k));
                format!("{m:.2} / {p:.2} / {x:.2}")
            })
            .collect();
        println!("| {name} | {ok}/{} | {} |", group.len(), cells.join(" | "));
    }
    println!("\n(|error| in px: median / 90th percentile / max; features: {FEATURES:?})");
}
/// Bounds measured on these 30 scenes, with a margin. The halo looks put the dark line
/// 2-5 px wide on the outer boundary: locating one of its edges instead of its centre
/// errs by 1-2.5 px and fails the outer-radius bounds.
#[test]
fn pixel_errors_are_bounded() {
    let all = cases();
    let failed: Vec<String> = all
        .iter()
        .filter_map(|c| {
            c.result
                .as_ref()
                .err()
                .map(|e| format!("{} seed {}: {e}", c.look.name(), c.seed))
        })
        .collect();
    assert!(failed.is_empty(), "unmeasured scenes: {failed:#?}");
    let refs: Vec<&Case> = all.iter().collect();
    // [median, max] of |error| over all scenes, px.
    let bounds: [[f64; 2]; 4] = [[0.1, 0.5], [0.25, 2.5], [0.1, 0.25], [0.1, 0.25]];
    for (k, [med, max]) in bounds.iter().enumerate() {
        let [m, _, x] = stats(column(&refs, k));
        assert!(
            m <= *med,
            "{}: median |error| {m:.3} px > {med} px",
            FEATURES[k]
        );
        assert!(
            x <= *max,
            "{}: max |error| {x:.3} px > {max} px",
            FEATURES[k]
        );
    }
    // The halo line's centre, not its edges, on every halo scene.
    for c in all.iter().filter(|c| c.scene.halo_um.is_some()) {
        let e = c.result.as_ref().map_or(f64::NAN, |e| e[0]);
        let half = 0.5 * c.scene.halo_um.unwrap_or(0.0) / c.scene.pixel_um;
        assert!(
            e.abs() < 0.5 * half.max(1.0),
            "{} seed {}: outer radius off by {e:+.3} px (halo half-width {half:.2} px)",
            c.look.name(),
            c.seed
        );
    }
}
