//! Hertz (docs/references.md): `F = (4/3) E* sqrt(R_eff) d^(3/2)`, `E* = E / (1 - nu^2)`,
//! `1/R_eff = 1/R_i + 1/R`. A rigid flat on an elastic sphere (R = 50 um, neo-Hookean G = 1 kPa,
//! K = 3 kPa, nu = 0.35) with a symmetry plane at z = 0 (a sphere between two plates, each
//! contact taking the indenter travel d), and a rigid sphere R_i = 10 um on the same sphere.
//! Small depth d/R <= 2e-3; quarter meshes graded to 0.1-0.15 um at the pole. The force
//! exceeds Hertz by ~1% per 1e-3 of d/R (finite strain and the finite body), see the printout.

use std::sync::Arc;

use axifem::contact::{ContactTolerances, RigidContact, RigidObstacle, RigidShape, Side};
use axifem::{Condition, ElementOrder, History, Mesh, Outputs, Simulation, SolverOptions};
use oocyte_geom::{MeshOptions, Section};
use tnt_constitutive::Material;

const R: f64 = 50.0;
const G: f64 = 1.0;
const K: f64 = 3.0;

struct Run {
    travel: Vec<f64>,
    force: Vec<f64>,
    support: Vec<f64>,
    worst_gap: f64,
    worst_penetration: f64,
    min_multiplier: f64,
}

fn indent(shape: RigidShape, pole_um: f64, depth: f64, order: ElementOrder) -> Run {
    let opts = MeshOptions {
        size_at_pole_um: pole_um,
        size_far_um: 5.0,
        growth: 1.2,
        top_cap_radius_um: 5.0,
        ..MeshOptions::default()
    };
    let mesh: Mesh = oocyte_geom::sphere(R, Section::Quarter, &opts).unwrap();
    let outer = mesh.edge_set_nodes("outer").unwrap();
    let material = Material::neo_hookean(G, K).unwrap();
    let mut options = SolverOptions::default();
    options.formulation.order = order;
    let mut sim = Simulation::try_new(
        mesh,
        &[("body", Arc::new(material))],
        &[Condition::symmetry_plane()],
        options,
    )
    .unwrap();
    let travel = History::ramp_hold(depth, 1.0).unwrap();
    let obstacle = RigidObstacle::touching(shape, Side::Top, &sim.mesh().nodes, &outer, travel);
    let mut contact = RigidContact::new(vec![obstacle], outer, ContactTolerances::default());
    let times: Vec<f64> = (1..=4).map(|i| i as f64 * 0.25).collect();
    let outputs = Outputs {
        sample_times: times.clone(),
        reaction_sets: vec!["equator".into()],
        ..Default::default()
    };
    let out = sim.run_with(&outputs, &mut contact).unwrap();
    let mut run = Run {
        travel: vec![],
        force: vec![],
        support: vec![],
        worst_gap: 0.0,
        worst_penetration: 0.0,
        min_multiplier: f64::INFINITY,
    };
    for (s, &t) in out.samples.iter().zip(&times) {
        let rec = contact.record_at(0, t).unwrap();
        assert!(rec.active > 0);
        run.travel.push(rec.travel);
        run.force.push(rec.force);
        run.support.push(s.reactions[0][1]);
        run.worst_gap = run.worst_gap.max(rec.max_active_gap);
        run.worst_penetration = run.worst_penetration.max(rec.max_inactive_penetration);
        run.min_multiplier = run.min_multiplier.min(rec.min_multiplier);
    }
    run
}

fn e_star() -> f64 {
    let e = 9.0 * K * G / (3.0 * K + G);
    let nu = (3.0 * K - 2.0 * G) / (2.0 * (3.0 * K + G));
    e / (1.0 - nu * nu)
}

fn check(label: &str, run: &Run, r_eff: f64, tol: f64) {
    let mut worst: f64 = 0.0;
    for ((&d, &f), &support) in run.travel.iter().zip(&run.force).zip(&run.support) {
        let hertz = 4.0 / 3.0 * e_star() * r_eff.sqrt() * d.powf(1.5);
        println!(
            "d = {d:.4} um: F = {f:.6} nN, Hertz {hertz:.6} nN, ratio {:.4}",
            f / hertz
        );
        worst = worst.max((f / hertz - 1.0).abs());
        assert!(
            (f / hertz - 1.0).abs() < tol,
            "d = {d}: {f} vs Hertz {hertz}"
        );
        // equilibrium: the multipliers' axial sum is the reaction on the symmetry plane
        assert!((f - support).abs() <= 1e-8 * f, "{f} vs support {support}");
    }
    assert!(
        run.worst_gap < 1e-10,
        "gap at an active node {:e}",
        run.worst_gap
    );
    assert!(
        run.worst_penetration < 1e-10,
        "penetration {:e}",
        run.worst_penetration
    );
    assert!(
        run.min_multiplier >= 0.0,
        "negative multiplier {:e}",
        run.min_multiplier
    );
    println!(
        "| Hertz, {label}, d/R <= 2e-3 | within {:.1} % of Hertz; gap {:.0e} um at active nodes, penetration {:.0e} um, multipliers >= 0 |",
        100.0 * worst,
        run.worst_gap,
        run.worst_penetration
    );
}

#[test]
fn hertz_flat_on_sphere_between_plates() {
    let run = indent(RigidShape::Flat, 0.15, 0.05, ElementOrder::Quadratic);
    check("rigid flat on a sphere, Q9", &run, R, 0.02);
}

#[test]
fn hertz_rigid_sphere_on_sphere() {
    let ri = 10.0;
    let run = indent(
        RigidShape::Sphere { radius_um: ri },
        0.1,
        0.1,
        ElementOrder::Quadratic,
    );
    check(
        "rigid 10 um sphere on a sphere, Q9",
        &run,
        1.0 / (1.0 / ri + 1.0 / R),
        0.02,
    );
}

/// Both Hertz cases with linear elements (four bilinear sub-elements on each Q9's nodes):
/// within 2 % of Hertz too, with the same exactness of the contact.
#[test]
fn hertz_with_linear_elements() {
    let lin = ElementOrder::Linear;
    check(
        "rigid flat on a sphere, linear",
        &indent(RigidShape::Flat, 0.15, 0.05, lin),
        R,
        0.02,
    );
    let ri = 10.0;
    let run = indent(RigidShape::Sphere { radius_um: ri }, 0.1, 0.1, lin);
    check(
        "rigid 10 um sphere on a sphere, linear",
        &run,
        1.0 / (1.0 / ri + 1.0 / R),
        0.02,
    );
}
