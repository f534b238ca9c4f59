//! What accuracy costs in time: every knob of the finite element model that trades accuracy
//! for speed, measured on the default oocyte scene in one run.
//!
//! ```text
//! cargo run --release -p calib --example accuracy_cost [-- flat|sharp] [--quick]
//! ```
//!
//! Knobs:
//! - the mesh: the three presets and a sweep of the element size at the pole (the far size
//!   and the grading following it); for the sharp tip also the `fast` preset refined under
//!   the tip (`[mesh] tip_size_fraction`);
//! - the element order: each preset read as Q9 or as four bilinear sub-elements per Q9
//!   (`[mesh] order`);
//! - the time step: the sample interval, which bounds the ramp's step;
//! - the sampling: every sample stepped onto, or the hold's steps chosen by the error
//!   estimate (`[solver] sampling`, `step_tolerance`);
//! - the contact method: exact Lagrange, augmented Lagrangian, penalty;
//! - Newton's relative tolerance (`solver.newton_tolerance`).
//!
//! It prints one markdown table: per run the knob and variant, dofs, steps, Newton
//! iterations, peak force, the force error against the finest run of its knob (in percent:
//! the largest relative error over the samples carrying more than 1 % of the peak force,
//! and the largest absolute error over the peak), the largest contact penetration and the
//! wall time (one thread). `--quick` skips the reference-size runs (then the finest run of
//! the mesh sweep is `balanced`).

use std::time::Instant;

use calib::scene::{ContactMethod, IndenterSpec, Scene, SolverSpec, StepSampling};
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

/// A fraction as a percentage with two decimals; "-" for NaN (no reference).
fn percent(x: f64) -> String {
    if x.is_nan() {
        "-".into()
    } else {
        format!("{:.2} %", 100.0 * x)
    }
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
                    "| {} | {}{} | {} | {} | {} | {:.2} | {} | {} | {} | {:.2} |",
                    row.knob,
                    row.variant,
                    if i == finest { " (finest)" } else { "" },
                    s.dofs,
                    s.steps,
                    s.newton_iterations,
                    peak,
                    percent(rel),
                    percent(abs),
                    if s.max_penetration_um == 0.0 {
                        "0".to_string()
                    } else {
                        format!("{:.1e}", s.max_penetration_um)
                    },
                    row.wall,
                );
            }
            Err(e) => println!(
                "| {} | {} | failed: {} | | | | | | | | |",
                row.knob,
                row.variant,
                e.replace('|', "/").replace('\n', " ")
            ),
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
        "Default oocyte, {} indenter, 10 um at 1 um/s, 50 s hold, one thread. Errors against \
         the finest run of each knob: the largest relative error over the samples above 1 % \
         of the peak (max rel) and the largest absolute error over the peak (max / peak).",
        if sharp { "sharp (5 um sphere)" } else { "flat" }
    );
    println!();
    println!(
        "| knob | variant | dofs | steps | Newton its | peak nN | max rel | max / peak | penetration um | wall s |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|");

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

    // Sampling: every sample stepped onto, or the hold's steps chosen by the error estimate
    // (`[solver] sampling`, `step_tolerance`), against the scene stepped every 0.1 s.
    let mut sampling_rows = Vec::new();
    let mut s = base.clone();
    s.solver.sampling = Some(StepSampling::Stepped);
    sampling_rows.push(run("sampling", "stepped".into(), &s));
    for tol in [2e-3, 5e-3, 1e-2] {
        let mut s = base.clone();
        s.solver.sampling = Some(StepSampling::Interpolated);
        s.solver.step_tolerance = Some(tol);
        let default = if tol == SolverSpec::DEFAULT_STEP_TOLERANCE {
            " (default)"
        } else {
            ""
        };
        sampling_rows.push(run(
            "sampling",
            format!("interpolated, step tolerance {tol:e}{default}"),
            &s,
        ));
    }
    let mut s = base.clone();
    s.solver.sampling = Some(StepSampling::Stepped);
    s.protocol.sample_dt_s = 0.1;
    sampling_rows.push(run("sampling", "stepped, samples every 0.1 s".into(), &s));
    print_group(&sampling_rows, sampling_rows.len() - 1);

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
