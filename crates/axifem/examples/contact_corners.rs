//! Every corner of the default parameter space (surrogate's `ParameterSpace::oocyte_default`,
//! bounds below) indented by the flat (or sharp) indenter with exact contact.
//!
//! Run: `cargo run --release -p axifem --example contact_corners -- [fast|balanced] [flat|sharp] [hold_s]`
//!
//! Scene: the default oocyte (R = 75 um, zona 15 um, pipette), 10 um at 1 um/s, then a hold
//! (default 10 s), samples every 0.5 s. The zona has `g_zs`, `g_zd` (at rate `k_z`) and
//! `kappa_z`; the cytoplasm is an incompressible Maxwell network `g_c` at `k_c`. Each of the
//! 64 corners of `g_zs 0.2..8, g_zd 0.05..4 kPa, k_z 0.02..2 1/s, kappa_z 2..200 kPa,
//! g_c 0.01..1 kPa, k_c 0.01..10 1/s` is run with default solver options, and one table row
//! printed: the force at the end of the ramp and of the hold, steps, Newton iterations,
//! active-set passes, cut-backs, the worst gap at active nodes, penetration at inactive ones,
//! the smallest multiplier, the equilibrium error |F - reaction| / F, and the wall time; or
//! the error if the run failed.
//!
//! Expected: every corner converges (no cut-back to `dt_min`, no NaN), gaps and penetrations
//! below 1e-10 um, multipliers >= 0, equilibrium to ~1e-10.
//!
//! Sample run (`fast flat 10`, loaded 2-core machine): 64 of 64 converge, 43 steps each (one
//! corner 45, with one cut-back), 135-584 Newton iterations (the most with a stiff zona and
//! the softest cytoplasm: Uzawa), gaps and penetrations 0, smallest multiplier 3.9e-6 nN,
//! equilibrium <= 5.4e-11, F at the ramp end 25.9-2267.7 nN, 1.3-11.1 s each, 191 s in all.
//!
//! Sample run (`fast sharp 10`, loaded machine, with the frames of the sphere contact following
//! the nodes inside Newton): 62 of 64 converge, 43 steps each, 0-1 active-set passes per
//! corner, gaps <= 2e-12 um, no penetration, multipliers > 0, equilibrium <= 2.6e-11; 530 s in
//! all. A failed attempt's contact active set is not carried into its cut-backs: each starts
//! from the last accepted state. Corners 24 and 28 (soft zona 0.2 + 0.05 kPa with kappa_z 200
//! kPa on a stiff slow cytoplasm 1 kPa at 0.01 1/s) fail, at 8.65 um (k_z = 0.02) and 8.88 um
//! (k_z = 2) with residuals of ~2e-7 nN: the surface elements under the 5 um tip are inverted
//! between their Gauss points (the first surface edge wraps from the apex to the sphere's
//! equator), the tangent has a negative eigenvalue (-4.6 nN/um) living on them, and Newton on
//! the shifted tangent stalls. The onset moves with the mesh (corner 24: 8.65, 8.68, 9.76 um on
//! Fast, Balanced, Reference): a discretisation artefact, not a round-off floor; see
//! `tests/contact/hard.rs`, `sharp_soft_incompressible_zona_stiff_cytoplasm` (ignored), for the
//! numbers.

use std::sync::Arc;
use std::time::Instant;

use axifem::contact::{
    ContactTolerances, EDGE_OVERRUN_RADII, RigidContact, RigidObstacle, RigidShape, Side,
};
use axifem::{Condition, Constitutive, History, Mesh, Outputs, Simulation, SolverOptions};
use oocyte_geom::{MeshPreset, Section};
use tnt_constitutive::{Kinetics, Material, Network, Volumetric};

fn materials(p: [f64; 6]) -> Vec<(&'static str, Arc<dyn Constitutive>)> {
    let zona = Material::try_new(
        Volumetric::quadratic(p[3]),
        vec![
            Network::Static {
                shear_modulus: p[0],
            },
            Network::Dynamic {
                shear_modulus: p[1],
                kinetics: Kinetics::Constant {
                    detachment_rate: p[2],
                },
            },
        ],
    )
    .expect("valid zona");
    let cytoplasm = Material::try_new(
        Volumetric::Incompressible,
        vec![Network::Dynamic {
            shear_modulus: p[4],
            kinetics: Kinetics::Constant {
                detachment_rate: p[5],
            },
        }],
    )
    .expect("valid cytoplasm");
    vec![("zona", Arc::new(zona)), ("cytoplasm", Arc::new(cytoplasm))]
}

struct Row {
    f_ramp: f64,
    f_end: f64,
    steps: usize,
    newton: usize,
    passes: usize,
    cutbacks: usize,
    gap: f64,
    pen: f64,
    lmin: f64,
    equilibrium: f64,
    /// Largest penetration of the tip between surface nodes, um.
    edge: f64,
    /// The sphere went through the surface between nodes (more than [`EDGE_OVERRUN_RADII`]
    /// of its radius): its forces are not to be trusted.
    overrun: bool,
}

fn corner(
    p: [f64; 6],
    preset: MeshPreset,
    shape: RigidShape,
    hold: f64,
) -> Result<Row, Box<dyn std::error::Error>> {
    let mesh: Mesh =
        oocyte_geom::oocyte(75.0, 15.0, Section::Half, &preset.options_for_radius(75.0))?;
    let outer = mesh.edge_set_nodes("outer")?;
    let mut sim = Simulation::try_new(
        mesh,
        &materials(p),
        &Condition::pipette(),
        SolverOptions::default(),
    )?;
    let (depth, t_ramp) = (10.0, 10.0);
    let obstacle = RigidObstacle::touching(
        shape,
        Side::Top,
        &sim.mesh().nodes,
        &outer,
        History::ramp_hold(depth, t_ramp)?,
    );
    let mut contact = RigidContact::new(vec![obstacle], outer, ContactTolerances::default());
    let n = ((t_ramp + hold) / 0.5).round() as usize;
    let times: Vec<f64> = (1..=n).map(|i| 0.5 * i as f64).collect();
    let out = sim.run_with(
        &Outputs {
            sample_times: times.clone(),
            reaction_sets: vec!["far_cap".into()],
            ..Default::default()
        },
        &mut contact,
    )?;
    let mut row = Row {
        f_ramp: 0.0,
        f_end: 0.0,
        steps: out.stats.steps,
        newton: out.stats.newton_iterations,
        passes: out.stats.active_set_passes,
        cutbacks: out.stats.cutbacks,
        gap: 0.0,
        pen: 0.0,
        lmin: f64::INFINITY,
        equilibrium: 0.0,
        edge: 0.0,
        overrun: false,
    };
    for (s, &t) in out.samples.iter().zip(&times) {
        let r = contact.record_at(0, t).ok_or("no contact record")?;
        if !r.force.is_finite() {
            return Err(format!("non-finite force at t = {t}").into());
        }
        if (t - t_ramp).abs() < 1e-12 {
            row.f_ramp = r.force;
        }
        row.f_end = r.force;
        row.gap = row.gap.max(r.max_active_gap);
        row.edge = row.edge.max(r.max_edge_penetration);
        row.pen = row.pen.max(r.max_inactive_penetration);
        if r.active > 0 {
            row.lmin = row.lmin.min(r.min_multiplier);
            row.equilibrium = row
                .equilibrium
                .max((r.force - s.reactions[0][1]).abs() / r.force.abs());
        }
    }
    if let RigidShape::Sphere { radius_um } = shape {
        row.overrun = row.edge > EDGE_OVERRUN_RADII * radius_um;
    }
    Ok(row)
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let preset = MeshPreset::from_name(&args.next().unwrap_or_else(|| "fast".into()))?;
    let shape = match args.next().as_deref() {
        Some("sharp") => RigidShape::Sphere { radius_um: 5.0 },
        _ => RigidShape::Flat,
    };
    let hold: f64 = args.next().map(|s| s.parse()).transpose()?.unwrap_or(10.0);
    let low = [0.2, 0.05, 0.02, 2.0, 0.01, 0.01];
    let high = [8.0, 4.0, 2.0, 200.0, 1.0, 10.0];
    println!("{preset:?} {shape:?}, 10 um at 1 um/s, hold {hold} s");
    println!(
        "{:>2} {:>5} {:>5} {:>5} {:>5} {:>5} {:>5} | {:>10} {:>10} {:>5} {:>6} {:>6} {:>4} \
         {:>8} {:>8} {:>10} {:>8} {:>6} {:>6}",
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
        "passes",
        "cut",
        "gap",
        "pen",
        "min mult",
        "equil",
        "edge",
        "wall s"
    );
    let (mut failures, mut overruns) = (0, 0);
    let total = Instant::now();
    for mask in 0..64u32 {
        let p: [f64; 6] =
            std::array::from_fn(|i| if mask >> i & 1 == 1 { high[i] } else { low[i] });
        let clock = Instant::now();
        let result = corner(p, preset, shape, hold);
        let wall = clock.elapsed().as_secs_f64();
        let head = format!(
            "{mask:>2} {:>5} {:>5} {:>5} {:>5} {:>5} {:>5} |",
            p[0], p[1], p[2], p[3], p[4], p[5]
        );
        match result {
            Ok(r) => {
                overruns += usize::from(r.overrun);
                println!(
                    "{head} {:>10.4} {:>10.4} {:>5} {:>6} {:>6} {:>4} {:>8.1e} {:>8.1e} {:>10.3e} \
                 {:>8.1e} {:>6.3} {wall:>6.2}{}",
                    r.f_ramp,
                    r.f_end,
                    r.steps,
                    r.newton,
                    r.passes,
                    r.cutbacks,
                    r.gap,
                    r.pen,
                    r.lmin,
                    r.equilibrium,
                    r.edge,
                    if r.overrun { " OVERRUN" } else { "" }
                )
            }
            Err(e) => {
                failures += 1;
                println!("{head} FAILED after {wall:.2} s: {e}");
            }
        }
    }
    println!(
        "{failures} of 64 corners failed, {overruns} more went through the surface between \
         nodes (edge > {EDGE_OVERRUN_RADII} tip radii); total {:.1} s",
        total.elapsed().as_secs_f64()
    );
    Ok(())
}
