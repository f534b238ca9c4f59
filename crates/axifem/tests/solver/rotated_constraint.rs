//! Nodal constraints in rotated frames (the contact hook): u . n = g imposed exactly, the
//! multiplier equals the normal reaction, and with n = e_z it reproduces a prescribed u_z.

use axifem::{
    Component, Condition, History, Mesh, NodalConstraint, Outputs, Simulation, SolverOptions,
};

fn block(r0: f64, rotated: Option<[f64; 2]>) -> (Simulation, Vec<usize>) {
    let mesh = Mesh::rectangle(r0, r0 + 1.0, 0.0, 1.0, 3, 3).unwrap();
    let top = mesh.node_sets["top"].clone();
    let mut conditions = vec![Condition::Fixed {
        node_set: "bottom".into(),
        component: Component::Z,
    }];
    if rotated.is_none() {
        conditions.push(Condition::Prescribed {
            node_set: "top".into(),
            component: Component::Z,
            displacement: History::constant(-0.05),
        });
    }
    let m = common_material();
    let mut sim =
        Simulation::try_new(mesh, &[("body", m)], &conditions, SolverOptions::default()).unwrap();
    if let Some(n) = rotated {
        // u . n = -0.05 n_z with the tangential part free
        sim.set_nodal_constraints(
            top.iter()
                .map(|&i| NodalConstraint {
                    node: i,
                    normal: n,
                    value: -0.05 * n[1],
                })
                .collect(),
        );
    }
    sim.run(&Outputs {
        sample_times: vec![1.0],
        ..Default::default()
    })
    .unwrap();
    (sim, top)
}

fn common_material() -> std::sync::Arc<dyn axifem::Constitutive> {
    std::sync::Arc::new(axifem::NeoHookean {
        shear_modulus: 1.0,
        bulk_modulus: Some(4.0),
    })
}

#[test]
fn normal_constraint_along_z_equals_prescribed_uz() {
    let (a, top) = block(0.0, None);
    let (b, _) = block(0.0, Some([0.0, 1.0]));
    let diff = a
        .displacement()
        .iter()
        .zip(b.displacement())
        .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()));
    let fa = a.reaction("top").unwrap()[1];
    let fb: f64 = top.iter().map(|&i| b.nodal_reaction(i, [0.0, 1.0])).sum();
    println!(
        "rotated (0,1) vs prescribed u_z: max |du| = {diff:.2e}, force {fa:.12} vs multipliers {fb:.12}"
    );
    println!(
        "| rotated nodal constraint along z vs a prescribed u_z | displacements equal to {diff:.0e} um; reaction = multipliers to {:.0e} relative |",
        (fa - fb).abs() / fa.abs()
    );
    assert!(diff < 1e-12);
    assert!((fa - fb).abs() < 1e-10 * fa.abs());
}

#[test]
fn inclined_constraint_on_the_axis_is_rejected() {
    let mesh = Mesh::rectangle(0.0, 1.0, 0.0, 1.0, 1, 1).unwrap();
    let node = mesh.node_sets["top"][0];
    let mut sim = Simulation::try_new(
        mesh,
        &[("body", common_material())],
        &[],
        SolverOptions::default(),
    )
    .unwrap();
    sim.set_nodal_constraints(vec![NodalConstraint {
        node,
        normal: [0.6, 0.8],
        value: 0.0,
    }]);
    let e = sim.step(0.1, &mut axifem::NoActiveSet).unwrap_err();
    assert_eq!(
        e.to_string(),
        format!(
            "invalid parameter `nodal_constraint` = {node}: a rotated constraint conflicts with a fixed component of the node"
        )
    );
}

#[test]
fn inclined_constraint_is_exact() {
    // off the axis (an inclined normal on an axis node conflicts with u_r = 0: rejected)
    let t = 0.3f64;
    let n = [t.sin(), t.cos()];
    let (b, top) = block(0.5, Some(n));
    let u = b.displacement();
    let worst = top.iter().fold(0.0f64, |m, &i| {
        m.max((u[2 * i] * n[0] + u[2 * i + 1] * n[1] + 0.05 * n[1]).abs())
    });
    // frictionless: the reaction at every constrained node is along n
    let tang = top.iter().fold(0.0f64, |m, &i| {
        let r = &b.nodal_residual()[2 * i..2 * i + 2];
        m.max((r[0] * n[1] - r[1] * n[0]).abs())
    });
    println!(
        "inclined n = {n:?}: max |u.n - g| = {worst:.2e} um, max tangential reaction {tang:.2e} nN"
    );
    println!(
        "| inclined nodal constraint, normal at 0.3 rad | max abs(u.n - g) {worst:.0e} um; tangential reaction {tang:.0e} nN |"
    );
    assert!(worst < 1e-13);
    assert!(tang < 1e-9);
}
