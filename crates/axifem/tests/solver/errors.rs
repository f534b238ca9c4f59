//! Every error a user of the API can trigger, with its message.

use std::sync::Arc;

use axifem::{
    Component, Condition, Error, History, Mesh, NeoHookean, Outputs, Simulation, SolverOptions,
};

fn body() -> Arc<dyn axifem::Constitutive> {
    Arc::new(NeoHookean {
        shear_modulus: 1.0,
        bulk_modulus: Some(1.0),
    })
}

#[test]
fn error_messages() {
    let mesh = Mesh::rectangle(0.0, 1.0, 0.0, 1.0, 1, 1).unwrap();
    let e = Simulation::try_new(
        mesh.clone(),
        &[("zona", body())],
        &[],
        SolverOptions::default(),
    )
    .unwrap_err();
    assert_eq!(e.to_string(), "unknown region `zona` (mesh regions: body)");
    let e = Simulation::try_new(mesh.clone(), &[], &[], SolverOptions::default()).unwrap_err();
    assert_eq!(e.to_string(), "region `body` has no material");
    let c = [Condition::Fixed {
        node_set: "far_cap".into(),
        component: Component::Z,
    }];
    let e = Simulation::try_new(
        mesh.clone(),
        &[("body", body())],
        &c,
        SolverOptions::default(),
    )
    .unwrap_err();
    assert_eq!(e.to_string(), "unknown node set `far_cap`");
    let c = [Condition::Pressure {
        edge_set: "inner".into(),
        pressure: History::constant(1.0),
    }];
    let e = Simulation::try_new(
        mesh.clone(),
        &[("body", body())],
        &c,
        SolverOptions::default(),
    )
    .unwrap_err();
    assert_eq!(e.to_string(), "unknown edge set `inner`");
    let mut o = SolverOptions::default();
    o.steps.dt_initial = -1.0;
    let e = Simulation::try_new(mesh.clone(), &[("body", body())], &[], o).unwrap_err();
    assert_eq!(
        e.to_string(),
        "invalid parameter `dt_initial` = -1: must be > 0"
    );
    let bad = Arc::new(NeoHookean {
        shear_modulus: -1.0,
        bulk_modulus: Some(1.0),
    });
    let e = Simulation::try_new(
        mesh.clone(),
        &[("body", bad)],
        &[],
        SolverOptions::default(),
    )
    .unwrap_err();
    assert_eq!(
        e.to_string(),
        "invalid parameter `shear_modulus` = -1: instantaneous shear modulus must be > 0"
    );
    let mut flipped = mesh.clone();
    flipped.elements[0].swap(1, 3);
    let e = Simulation::try_new(flipped, &[("body", body())], &[], SolverOptions::default())
        .unwrap_err();
    assert!(matches!(e, Error::InvalidMesh { .. }), "{e}");
    let mut sim =
        Simulation::try_new(mesh, &[("body", body())], &[], SolverOptions::default()).unwrap();
    let e = sim
        .run(&Outputs {
            sample_times: vec![1.0, 0.5],
            ..Default::default()
        })
        .unwrap_err();
    assert_eq!(
        e.to_string(),
        "invalid parameter `sample_times` = 0.5: must increase strictly"
    );
    let e = sim
        .run(&Outputs {
            sample_times: vec![1.0],
            reaction_sets: vec!["tip".into()],
            ..Default::default()
        })
        .unwrap_err();
    assert_eq!(e.to_string(), "unknown node set `tip`");
    println!(
        "| error messages | every user-visible message of `try_new` / `run` checked verbatim |"
    );
}
