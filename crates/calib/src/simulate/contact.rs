//! Stage 3, supports and contact: the `[support]` conditions and the rigid obstacles (the
//! `[indenter]` moved by the protocol, and a bottom plate when the support is one) with the
//! scene's enforcement.

use axifem::contact::{
    ContactTolerances, Enforcement, RigidContact, RigidObstacle, RigidShape, Side, tributary_areas,
};
use axifem::{Condition, History};

use crate::error::Result;
use crate::scene::{ContactMethod, IndenterSpec, Scene, SupportSpec};

/// The support's boundary conditions, and the edge set whose reaction is the support force
/// (none for a plate, whose force is its contact force).
pub(super) fn support(scene: &Scene) -> (Vec<Condition>, Option<&'static str>) {
    match scene.support {
        SupportSpec::Pipette { .. } => (Condition::pipette().to_vec(), Some("far_cap")),
        SupportSpec::Symmetry => (vec![Condition::symmetry_plane()], Some("equator")),
        SupportSpec::Plate => (Vec::new(), None),
    }
}

/// The contact of the outer surface `outer` (ordered nodes of `nodes`, reference
/// coordinates) with the indenter moved by `travel` (um over s) and, for a plate support,
/// the bottom plate; and the penalty stiffness (kPa/um) of a penalty or augmented method:
/// the scene's factor times `max_shear_kpa` over the shortest surface element side.
pub(super) fn build(
    scene: &Scene,
    nodes: &[[f64; 2]],
    outer: Vec<usize>,
    travel: History,
    max_shear_kpa: f64,
) -> Result<(RigidContact, Option<f64>)> {
    let shape = match scene.indenter {
        IndenterSpec::Flat => RigidShape::Flat,
        IndenterSpec::Sphere { radius_um } => RigidShape::Sphere { radius_um },
    };
    let mut obstacles = vec![RigidObstacle::touching(
        shape,
        Side::Top,
        nodes,
        &outer,
        travel,
    )];
    if let SupportSpec::Plate = scene.support {
        obstacles.push(RigidObstacle::touching(
            RigidShape::Flat,
            Side::Bottom,
            nodes,
            &outer,
            History::constant(0.0),
        ));
    }
    let stiffness = scene
        .solver
        .penalty_factor_in_use()
        .map(|factor| factor * max_shear_kpa / shortest_side(nodes, &outer));
    let enforcement = match (scene.solver.contact, stiffness) {
        (ContactMethod::Penalty, Some(eps)) => Enforcement::Penalty {
            stiffness_kpa_per_um: eps,
        },
        (ContactMethod::Augmented, Some(eps)) => Enforcement::Augmented {
            stiffness_kpa_per_um: eps,
            tolerance_um: scene.solver.contact_tolerance_in_use(),
        },
        _ => Enforcement::Lagrange,
    };
    let areas = tributary_areas(nodes, &outer);
    let contact = RigidContact::new(obstacles, outer, ContactTolerances::default())
        .with_enforcement(enforcement, areas)?;
    Ok((contact, stiffness))
}

/// Shortest corner-to-corner side (um) of the quadratic chain `ordered` (reference
/// coordinates): the element size `h` of the penalty stiffness.
fn shortest_side(nodes: &[[f64; 2]], ordered: &[usize]) -> f64 {
    let mut h = f64::INFINITY;
    let mut i = 0;
    while i + 2 < ordered.len() {
        let (a, b) = (nodes[ordered[i]], nodes[ordered[i + 2]]);
        let d = ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt();
        if d > 0.0 {
            h = h.min(d);
        }
        i += 2;
    }
    if h.is_finite() { h } else { 1.0 }
}
