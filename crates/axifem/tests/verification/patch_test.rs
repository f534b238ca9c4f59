//! Patch test: a homogeneous finite deformation u_r = a R, u_z = c Z imposed on the
//! boundary of a distorted Q9 patch off the axis must be reproduced exactly inside, with a
//! uniform stress equal to the material point's. (Hoop stretch r/R = 1 + a = F_rr, so the
//! state is in equilibrium: sigma_rr = sigma_tt.) Both element orders: the bilinear
//! sub-elements of [`axifem::ElementOrder::Linear`] reproduce a linear field too.

use std::collections::BTreeMap;

use axifem::{
    Component, Condition, History, Mesh, NeoHookean, Outputs, Simulation, SolverOptions,
    material::Constitutive,
};
use nalgebra::Matrix3;

fn patch(formulation: axifem::ElementChoice, order: axifem::ElementOrder) {
    let mut mesh = Mesh::rectangle(0.5, 2.0, -1.0, 1.0, 3, 3).unwrap();
    // distort interior nodes
    let boundary: std::collections::BTreeSet<usize> = ["left", "right", "top", "bottom"]
        .iter()
        .flat_map(|s| mesh.node_sets[*s].clone())
        .collect();
    for i in 0..mesh.nodes.len() {
        if !boundary.contains(&i) {
            let k = i as f64;
            mesh.nodes[i][0] += 0.04 * (1.7 * k).sin();
            mesh.nodes[i][1] += 0.04 * (2.3 * k).cos();
        }
    }
    let (a, c) = (0.08, -0.05);
    let mut conditions = Vec::new();
    let mut sets = BTreeMap::new();
    for &i in &boundary {
        let name = format!("n{i}");
        sets.insert(name.clone(), vec![i]);
        let x = mesh.nodes[i];
        conditions.push(Condition::Prescribed {
            node_set: name.clone(),
            component: Component::R,
            displacement: History::ramp_hold(a * x[0], 1.0).unwrap(),
        });
        conditions.push(Condition::Prescribed {
            node_set: name,
            component: Component::Z,
            displacement: History::ramp_hold(c * x[1], 1.0).unwrap(),
        });
    }
    mesh.node_sets.extend(sets);
    let mat = NeoHookean {
        shear_modulus: 1.3,
        bulk_modulus: Some(20.0),
    };
    let mut options = SolverOptions::default();
    options.formulation.choice = formulation;
    options.formulation.order = order;
    let mut sim = Simulation::try_new(
        mesh,
        &[("body", std::sync::Arc::new(mat))],
        &conditions,
        options,
    )
    .unwrap();
    sim.run(&Outputs {
        sample_times: vec![1.0],
        ..Default::default()
    })
    .unwrap();
    let u = sim.displacement();
    let mut err: f64 = 0.0;
    for (i, x) in sim.mesh().nodes.iter().enumerate() {
        err = err
            .max((u[2 * i] - a * x[0]).abs())
            .max((u[2 * i + 1] - c * x[1]).abs());
    }
    let f = Matrix3::new(1.0 + a, 0.0, 0.0, 0.0, 1.0 + c, 0.0, 0.0, 0.0, 1.0 + a);
    let s = mat.update(&f, &f, 0.0, &[], &mut []).unwrap().stress;
    let mut serr: f64 = 0.0;
    for qp in sim.gauss_point_stress() {
        for st in qp {
            serr = serr
                .max((st[0] - s[(0, 0)]).abs())
                .max((st[1] - s[(1, 1)]).abs())
                .max((st[2] - s[(2, 2)]).abs())
                .max(st[3].abs());
        }
    }
    println!(
        "patch {formulation:?} {order:?}: max displacement error {err:e} um, max stress error {serr:e} kPa"
    );
    let element = match order {
        axifem::ElementOrder::Quadratic => "Q9",
        axifem::ElementOrder::Linear => "linear (2 x 2 Q4 on the Q9 nodes)",
    };
    println!(
        "| patch test, distorted {element} patch, {}, finite homogeneous stretch | displacement error {err:.0e} um, stress error {serr:.0e} kPa |",
        format!("{formulation:?}").to_lowercase()
    );
    assert!(err < 1e-12, "displacement error {err}");
    assert!(serr < 1e-10, "stress error {serr}");
}

#[test]
fn displacement_patch_is_exact() {
    patch(
        axifem::ElementChoice::Displacement,
        axifem::ElementOrder::Quadratic,
    );
}

#[test]
fn mixed_patch_is_exact() {
    patch(
        axifem::ElementChoice::Mixed,
        axifem::ElementOrder::Quadratic,
    );
}

#[test]
fn linear_order_patches_are_exact() {
    patch(
        axifem::ElementChoice::Displacement,
        axifem::ElementOrder::Linear,
    );
    patch(axifem::ElementChoice::Mixed, axifem::ElementOrder::Linear);
}
