//! What accuracy costs in time: every knob of the finite element model that trades accuracy
//! for speed, measured on the default oocyte scene in one run.
//!
//! ```text
//! cargo run --release -p calib --example accuracy_cost [-- flat|sharp] [--quick]
//! ```
//!
//! Knobs: the mesh (the three presets and a sweep of the element size at the pole, the far
//! size and grading following it; for the sharp tip also the `fast` preset refined under
//! the tip, `[mesh] tip_size_fraction`), the element order (each preset read as Q9 or as four
//! bilinear sub-elements per Q9, `[mesh] order`), the time step (the sample interval, which bounds the
//! step), the contact method (exact Lagrange, augmented Lagrangian, penalty with growing
//! factors) and Newton's relative tolerance (`solver.newton_tolerance`). Each row prints the
//! force error against the finest run of its knob (fractions, not percent), as the largest
//! relative error over the samples carrying more than 1% of the peak force and as the
//! largest absolute error over the peak, the wall time (one thread) and the work done.
//! `--quick` skips the reference-size runs (then the finest run of the mesh sweep is
//! `balanced`).

use std::time::Instant;

use calib::scene::{ContactMethod, IndenterSpec, Scene};
use calib::simulate::{ForceSample, SimulationOptions, SimulationResult, simulate};

struct Row {
    knob: &'static str,
    variant: String,
    result: Result<SimulationResult, String>,
    wall: f64,
}

fn run(knob: &'static str, variant: String, scene: &Scene) -> Row {
    let clock = Instant::now();
    let result = scene
        .validate()
        .map_err(|e| e.to_string())
        .and_then(|_| simulate(scene, &SimulationOptions::default()).map_err(|e| e.to_string()));
    Row {
        knob,
        variant,
        result,
        wall: clock.elapsed().as_secs_f64(),
    }
}

/// Force of `a` at time `t` (s), linearly interpolated.
fn force_at(a: &[ForceSample], t: f64) -> f64 {
    match a.iter().position(|s| s.time_s >= t - 1e-9) {
        Some(0) | None => a.first().map_or(0.0, |s| s.force_nn),
        Some(i) => {
            let (p, q) = (a[i - 1], a[i]);
            let w = (t - p.time_s) / (q.time_s - p.time_s);
            p.force_nn + w * (q.force_nn - p.force_nn)
        }
    }
}

/// (max relative error over samples above 1% of the peak, max absolute error / peak), on
/// the sample times of `coarse`.
fn errors(coarse: &[ForceSample], fine: &[ForceSample]) -> (f64, f64) {
    let peak = fine.iter().fold(0.0f64, |m, s| m.max(s.force_nn.abs()));
    let (mut rel, mut abs) = (0.0f64, 0.0f64);
    for s in coarse {
        let f = force_at(fine, s.time_s);
        let e = (s.force_nn - f).abs();
        abs = abs.max(e / peak);
        if f.abs() > 0.01 * peak {
            rel = rel.max(e / f.abs());
        }
    }
    (rel, abs)
}

fn print_group(rows: &[Row], finest: usize) {
    print_against(rows, &rows[finest], Some(finest));
}

/// The rows' errors against `reference` (`finest`: its index in `rows`, if it is one).
fn print_against(rows: &[Row], reference: &Row, finest: Option<usize>) {
    let finest = finest.unwrap_or(usize::MAX);
    let fine = reference.result.as_ref().ok().map(|r| r.force.clone());
    for (i, row) in rows.iter().enumerate() {
        match &row.result {
            Ok(r) => {
                let s = &r.summary;
                let peak = r.force.iter().fold(0.0f64, |m, x| m.max(x.force_nn));
                let (rel, abs) = match (&fine, i == finest) {
                    (_, true) => (0.0, 0.0),
                    (Some(f), false) => errors(&r.force, f),
                    (None, false) => (f64::NAN, f64::NAN),
                };
                println!(
                    "{:<9} {:<28} {:>6} {:>5} {:>6} {:>10.4} {:>10.2e} {:>10.2e} {:>9.2e} {:>8.2}{}",
                    row.knob,
                    row.variant,
                    s.dofs,
                    s.steps,
                    s.newton_iterations,
                    peak,
                    rel,
                    abs,
                    s.max_penetration_um,
                    row.wall,
                    if i == finest { "  <- finest" } else { "" }
                );
            }
            Err(e) => println!("{:<9} {:<28} failed: {e}", row.knob, row.variant),
        }
    }
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let quick = args.iter().any(|a| a == "--quick");
    let sharp = args.iter().any(|a| a == "sharp");
    let indenter = if sharp {
        IndenterSpec::Sphere { radius_um: 5.0 }
    } else {
        IndenterSpec::Flat
    };
    let base = Scene::default_oocyte(indenter);
    println!(
        "default oocyte, {} indenter, 10 um at 1 um/s, 50 s hold; 1 thread",
        if sharp { "sharp (5 um sphere)" } else { "flat" }
    );
    println!(
        "{:<9} {:<28} {:>6} {:>5} {:>6} {:>10} {:>10} {:>10} {:>9} {:>8}",
        "knob",
        "variant",
        "dofs",
        "steps",
        "newton",
        "peak nN",
        "max rel",
        "max/peak",
        "pen. um",
        "wall s"
    );

    // Mesh: presets and the pole element size (far size 8x, growth and layers of balanced).
    let mut mesh_rows = Vec::new();
    let presets: &[&str] = if quick {
        &["fast", "balanced"]
    } else {
        &["fast", "balanced", "reference"]
    };
    for p in presets {
        let mut s = base.clone();
        s.mesh.preset = Some(p.to_string());
        mesh_rows.push(run("mesh", format!("preset {p}"), &s));
    }
    let sizes: &[f64] = if quick {
        &[3.0, 2.0, 1.5]
    } else {
        &[3.0, 2.0, 1.5, 0.7]
    };
    for &h in sizes {
        let mut s = base.clone();
        s.mesh.preset = Some("balanced".into());
        s.mesh.size_at_pole_um = Some(h);
        s.mesh.size_far_um = Some(8.0 * h);
        mesh_rows.push(run("mesh", format!("pole size {h} um"), &s));
    }
    let finest = presets.len() - 1;
    print_group(&mesh_rows, finest);
    if sharp {
        // The contact zone under the tip (`[mesh] tip_size_fraction`) on the fast preset:
        // the sharp curves' model of a calibration (fraction 0.2), against the finest mesh.
        let mut tip_rows = Vec::new();
        for f in [0.3, 0.25, 0.2, 0.15] {
            let mut s = base.clone();
            s.mesh.preset = Some("fast".into());
            s.mesh.tip_size_fraction = Some(f);
            tip_rows.push(run("tip", format!("fast, tip fraction {f}"), &s));
        }
        print_against(&tip_rows, &mesh_rows[finest], None);
    }

    // Element order: each preset's mesh read as Q9 or as bilinear sub-elements (`[mesh]
    // order = 1`: the same nodes and dofs), against the finest Q9.
    let mut order_rows = Vec::new();
    for p in presets {
        for order in [1u8, 2] {
            let mut s = base.clone();
            s.mesh.preset = Some(p.to_string());
            s.mesh.order = Some(order);
            order_rows.push(run("order", format!("{p}, order {order}"), &s));
        }
    }
    print_group(&order_rows, order_rows.len() - 1);

    // Time step: the sample interval bounds the step (balanced mesh).
    let mut dt_rows = Vec::new();
    for dt in [2.0, 1.0, 0.5, 0.25] {
        let mut s = base.clone();
        s.protocol.sample_dt_s = dt;
        dt_rows.push(run("time", format!("sample dt {dt} s"), &s));
    }
    print_group(&dt_rows, dt_rows.len() - 1);

    // Contact method (balanced mesh), against the exact method.
    let mut contact_rows = Vec::new();
    contact_rows.push(run("contact", "lagrange".into(), &base));
    let mut s = base.clone();
    s.solver.contact = ContactMethod::Augmented;
    contact_rows.push(run("contact", "augmented".into(), &s));
    let mut s = base.clone();
    s.solver.contact = ContactMethod::Penalty;
    contact_rows.push(run("contact", "penalty (default factor)".into(), &s));
    print_group(&contact_rows, 0);

    // Newton's relative tolerance (balanced mesh), against the tightest.
    let mut newton_rows = Vec::new();
    for tol in [1e-7, 1e-8, 1e-9, 1e-10, 1e-12] {
        let mut s = base.clone();
        s.solver.newton_tolerance = Some(tol);
        newton_rows.push(run("newton", format!("tolerance {tol:e}"), &s));
    }
    print_group(&newton_rows, newton_rows.len() - 1);
}
