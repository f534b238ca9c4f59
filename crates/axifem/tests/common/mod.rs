//! Helpers shared by the test binaries.
#![allow(dead_code)]

use std::sync::Arc;

use axifem::{
    Condition, Constitutive, History, Mesh, NeoHookean, Outputs, Simulation, SolverOptions,
};

/// Neo-Hookean material as a shared trait object.
pub fn neo_hookean(shear: f64, bulk: Option<f64>) -> Arc<dyn Constitutive> {
    Arc::new(NeoHookean {
        shear_modulus: shear,
        bulk_modulus: bulk,
    })
}

/// Quarter thick sphere A..B under internal pressure `p` ramped over 1 s; returns the
/// simulation after the run and the mean inner and outer radial displacements at the nodes.
pub fn pressurised_sphere(
    a: f64,
    b: f64,
    n_radial: usize,
    n_theta: usize,
    material: Arc<dyn Constitutive>,
    p: f64,
    options: SolverOptions,
) -> (Simulation, f64, f64) {
    let mesh = Mesh::spherical_shell(a, b, n_radial, n_theta, false).expect("mesh");
    let conditions = [
        Condition::symmetry_plane(),
        Condition::Pressure {
            edge_set: "inner".into(),
            pressure: History::ramp_hold(p, 1.0).expect("history"),
        },
    ];
    let mut sim =
        Simulation::try_new(mesh, &[("body", material)], &conditions, options).expect("simulation");
    sim.run(&Outputs {
        sample_times: vec![1.0],
        ..Default::default()
    })
    .expect("run");
    let (ui, uo) = (radial_mean(&sim, "inner"), radial_mean(&sim, "outer"));
    (sim, ui, uo)
}

/// Mean radial displacement (along the position vector) of a node set.
pub fn radial_mean(sim: &Simulation, set: &str) -> f64 {
    let mesh = sim.mesh();
    let u = sim.displacement();
    let ids = &mesh.node_sets[set];
    let mut s = 0.0;
    for &i in ids {
        let x = mesh.nodes[i];
        let rho = (x[0] * x[0] + x[1] * x[1]).sqrt();
        s += (u[2 * i] * x[0] + u[2 * i + 1] * x[1]) / rho;
    }
    s / ids.len() as f64
}

/// Adds one node set per node (`"n<i>"`) so that per-node prescribed values can be given.
pub fn per_node_sets(mesh: &mut Mesh, nodes: &[usize]) {
    for &i in nodes {
        mesh.node_sets.insert(format!("n{i}"), vec![i]);
    }
}
