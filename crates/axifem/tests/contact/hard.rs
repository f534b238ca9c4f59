//! Hard cases of issue 5 that must converge with default solver options (no tuning), no NaN,
//! and the contact exact at every sample: the sharp (5 um sphere) indenter to 10 um on the
//! default oocyte; the flat indenter to 40 um; the paper's section 6.1 (a rigid sphere of
//! radius R/2 pressed to depth R into a compressible neo-Hookean sphere on a rigid plate);
//! a near-incompressible zona (bulk/shear = 1e4); detachment rates with `k dt` = 100; and the
//! most extreme corners of the default parameter space (DESIGN.md). Fast meshes and short
//! holds keep them quick; the printout gives forces and solver counts.

use std::sync::Arc;

use axifem::contact::{RigidObstacle, RigidShape, Side};
use axifem::{Constitutive, History, Mesh, SolverOptions, StepOptions};
use oocyte_geom::{MeshPreset, Section};
use tnt_constitutive::{Material, Network, Volumetric, VolumetricEnergy};

use crate::common::{
    Run, default_oocyte_materials, indent_oocyte, oocyte_materials, oocyte_mesh, run, sample_times,
};

/// Asserts a converged, exact, finite run and prints it.
fn check(name: &str, out: &Run) {
    let (gap, pen, lmin) = out.exactness();
    let forces = out.forces(0);
    println!(
        "{name}: F(ramp end) max {:.4} nN, F(end) {:.4} nN, equilibrium {:.1e} | {}",
        forces.iter().cloned().fold(f64::NAN, f64::max),
        forces.last().unwrap(),
        out.equilibrium_error(),
        out.summary()
    );
    assert!(
        forces.iter().all(|f| f.is_finite() && *f > 0.0),
        "{forces:?}"
    );
    assert!(gap < 1e-10, "{name}: gap {gap:e}");
    assert!(pen < 1e-10, "{name}: penetration {pen:e}");
    assert!(lmin >= 0.0, "{name}: multiplier {lmin:e}");
}

fn oocyte(
    materials: &[(&str, Arc<dyn Constitutive>)],
    shape: RigidShape,
    depth: f64,
    rate: f64,
    hold: f64,
    n: usize,
    options: SolverOptions,
) -> Run {
    indent_oocyte(
        oocyte_mesh(Section::Half, MeshPreset::Fast),
        Section::Half,
        materials,
        shape,
        depth,
        rate,
        hold,
        n,
        options,
    )
    .unwrap()
}

#[test]
fn hard_sharp_indenter_to_10_um() {
    let out = oocyte(
        &default_oocyte_materials(),
        RigidShape::Sphere { radius_um: 5.0 },
        10.0,
        1.0,
        5.0,
        15,
        SolverOptions::default(),
    );
    check("sharp 10 um", &out);
}

#[test]
fn hard_flat_indenter_to_40_um() {
    let out = oocyte(
        &default_oocyte_materials(),
        RigidShape::Flat,
        40.0,
        2.0,
        4.0,
        12,
        SolverOptions::default(),
    );
    check("flat 40 um", &out);
}

#[test]
fn hard_near_incompressible_zona() {
    let g = 1.3 + 0.51;
    let out = oocyte(
        &oocyte_materials([1.3, 0.51, 0.112, 1e4 * g, 0.1, 1.0]),
        RigidShape::Flat,
        10.0,
        1.0,
        5.0,
        15,
        SolverOptions::default(),
    );
    check("zona bulk/shear 1e4", &out);
}

#[test]
fn hard_zona_rate_times_step_far_above_one() {
    // k_z = 100 1/s with 1 s steps (k dt = 100): the zona's dynamic network relaxes fully in
    // a step; the static one keeps the tangent definite. Every step is taken at 1 s.
    let options = SolverOptions {
        steps: StepOptions {
            dt_initial: 1.0,
            ..StepOptions::default()
        },
        ..SolverOptions::default()
    };
    let out = oocyte(
        &oocyte_materials([1.3, 0.51, 100.0, 50.0, 0.1, 1.0]),
        RigidShape::Flat,
        10.0,
        1.0,
        5.0,
        15,
        options,
    );
    check("k_z dt = 100", &out);
    assert_eq!(out.stats.steps, 15, "{}", out.summary());
    assert_eq!(out.stats.cutbacks, 0, "{}", out.summary());
}

#[test]
fn hard_cytoplasm_rate_times_step_far_above_one() {
    // k_c = 100 1/s asked for 1 s steps: the incompressible Maxwell cytoplasm relaxes to a
    // fluid with no shear stiffness (G e^{-k dt}) and its tangent is singular or indefinite
    // (Cholesky: non-positive pivot) for k_c dt above ~20; the stepper cuts back to
    // ~0.1-0.2 s and the run converges (measured: 131 steps, 38 cut-backs).
    let options = SolverOptions {
        steps: StepOptions {
            dt_initial: 1.0,
            ..StepOptions::default()
        },
        ..SolverOptions::default()
    };
    let out = oocyte(
        &oocyte_materials([1.3, 0.51, 100.0, 50.0, 0.1, 100.0]),
        RigidShape::Flat,
        10.0,
        1.0,
        5.0,
        15,
        options,
    );
    check("k_z = k_c = 100, dt 1 s asked", &out);
}

/// Paper section 6.1: rigid sphere of radius R/2 to depth R into a compressible neo-Hookean
/// sphere (log-barrier volumetric energy), on a rigid frictionless plate.
fn section_6_1(shear: f64, bulk: f64) -> Run {
    let r = 50.0;
    let mesh: Mesh = oocyte_geom::sphere(r, Section::Half, &MeshPreset::Fast.options_for_radius(r))
        .unwrap()
        .into();
    let material = Material::try_new(
        Volumetric::Compressible {
            bulk_modulus: bulk,
            energy: VolumetricEnergy::LogBarrier,
        },
        vec![Network::Static {
            shear_modulus: shear,
        }],
    )
    .unwrap();
    let t_ramp = 10.0;
    let times = sample_times(t_ramp, 10);
    run(
        mesh,
        &[("body", Arc::new(material))],
        &[],
        SolverOptions::default(),
        |nodes, outer| {
            vec![
                RigidObstacle::touching(
                    RigidShape::Sphere { radius_um: r / 2.0 },
                    Side::Top,
                    nodes,
                    outer,
                    History::ramp_hold(r, t_ramp).unwrap(),
                ),
                RigidObstacle::touching(
                    RigidShape::Flat,
                    Side::Bottom,
                    nodes,
                    outer,
                    History::constant(0.0),
                ),
            ]
        },
        &times,
        &[],
    )
    .unwrap()
}

fn check_6_1(name: &str, out: &Run) {
    let (gap, pen, lmin) = out.exactness();
    for row in &out.rows {
        let [top, bottom] = [row.records[0], row.records[1]];
        println!(
            "{name} t {:4.1} d {:6.2} F top {:10.4} bottom {:10.4} active {} / {}",
            row.time, top.travel, top.force, bottom.force, top.active, bottom.active
        );
        assert!(top.force.is_finite() && top.force > 0.0);
        assert!((top.force - bottom.force).abs() < 1e-8 * top.force);
    }
    println!("{name}: {}", out.summary());
    assert!(
        gap < 1e-10 && pen < 1e-10 && lmin >= 0.0,
        "{}",
        out.summary()
    );
}

#[test]
fn hard_section_6_1_highly_compressible() {
    let out = section_6_1(1.0, 1.0);
    check_6_1("6.1 G 1 K 1", &out);
}

#[test]
fn hard_section_6_1_nearly_incompressible() {
    let out = section_6_1(1.3, 130.0);
    check_6_1("6.1 G 1.3 K 130", &out);
}

/// The 8 most extreme corners of the default space `[g_zs, g_zd, k_z, kappa_z, g_c, k_c]`:
/// stiffest and softest zona against the softest and stiffest cytoplasm, with kappa/g at its
/// extremes and the fastest and slowest rates.
#[test]
fn hard_extreme_corners_of_the_parameter_space() {
    let corners = [
        // stiff zona, soft cytoplasm, kappa/g max and min
        [8.0, 4.0, 2.0, 200.0, 0.01, 10.0],
        [8.0, 4.0, 0.02, 2.0, 0.01, 0.01],
        // soft zona, stiff cytoplasm
        [0.2, 0.05, 2.0, 200.0, 1.0, 10.0],
        [0.2, 0.05, 0.02, 2.0, 1.0, 0.01],
        // soft zona with the largest kappa/g, soft cytoplasm, fast / slow
        [0.2, 0.05, 0.02, 200.0, 0.01, 0.01],
        [0.2, 4.0, 2.0, 2.0, 0.01, 10.0],
        // stiff everything, least compressible / most compressible zona
        [8.0, 0.05, 2.0, 200.0, 1.0, 0.01],
        [8.0, 4.0, 0.02, 2.0, 1.0, 10.0],
    ];
    for p in corners {
        let out = oocyte(
            &oocyte_materials(p),
            RigidShape::Flat,
            10.0,
            2.0,
            1.0,
            6,
            SolverOptions::default(),
        );
        check(&format!("corner {p:?}"), &out);
    }
}
