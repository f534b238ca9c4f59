//! Exactness of the Lagrange-multiplier active set on the default oocyte (Fast
//! mesh, Table 2 zona with kappa 50 kPa, incompressible Maxwell cytoplasm 0.1 kPa at 1 1/s),
//! for a flat and a 5 um sphere ("sharp") indenter, on the pipette (clamped far cap, half
//! section) and on a symmetry plane (quarter section): 3 um at 1 um/s, 1 s hold.
//!
//! At every sample: the gap at every active node is below 1e-10 um (the constraint is imposed
//! by elimination, so it holds to round-off; on the sphere up to `R_i |dn|^2 / 2` with the
//! normal tolerance 1e-7), no inactive node penetrates by more than 1e-10 um, every
//! multiplier is >= 0, and the axial sum of the multipliers equals the support's reaction
//! (global equilibrium of the body: the only other loads are the axis' radial reactions) to
//! 1e-8 relative.

use axifem::SolverOptions;
use axifem::contact::RigidShape;
use oocyte_geom::{MeshPreset, Section};

use crate::common::{default_oocyte_materials, indent_oocyte, oocyte_mesh};

fn check(section: Section, shape: RigidShape) {
    let out = indent_oocyte(
        oocyte_mesh(section, MeshPreset::Fast),
        section,
        &default_oocyte_materials(),
        shape,
        3.0,
        1.0,
        1.0,
        8,
        SolverOptions::default(),
    )
    .unwrap();
    let (gap, pen, lmin) = out.exactness();
    let eq = out.equilibrium_error();
    let last = out.rows.last().unwrap();
    println!(
        "{section:?} {shape:?}: F(end) {:.4} nN, active {}, equilibrium {eq:.2e} | {}",
        last.records[0].force,
        last.records[0].active,
        out.summary()
    );
    let support = match section {
        Section::Half => "pipette (half section)",
        _ => "symmetry plane (quarter section)",
    };
    let indenter = match shape {
        RigidShape::Sphere { radius_um } => format!("{radius_um} um sphere"),
        _ => "flat".to_string(),
    };
    println!(
        "| contact exactness, default oocyte (fast), {indenter} on the {support}, 3 um | gap {gap:.0e} um at active nodes, penetration {pen:.0e} um, multipliers >= 0, force = support reaction to {eq:.0e} |"
    );
    assert!(out.rows.iter().all(|r| r.records[0].active > 0));
    assert!(gap < 1e-10, "gap at an active node {gap:e}");
    assert!(pen < 1e-10, "penetration at an inactive node {pen:e}");
    assert!(lmin >= 0.0, "negative multiplier {lmin:e}");
    assert!(eq < 1e-8, "contact force vs support reaction: {eq:e}");
}

#[test]
fn exact_flat_pipette() {
    check(Section::Half, RigidShape::Flat);
}

#[test]
fn exact_sharp_pipette() {
    check(Section::Half, RigidShape::Sphere { radius_um: 5.0 });
}

#[test]
fn exact_flat_symmetry() {
    check(Section::Quarter, RigidShape::Flat);
}

#[test]
fn exact_sharp_symmetry() {
    check(Section::Quarter, RigidShape::Sphere { radius_um: 5.0 });
}
