//! Adaptive time stepping: a step too large for Newton is cut back and the run still lands
//! exactly on every requested sample time.

use std::sync::Arc;

use axifem::{Condition, History, Mesh, Outputs, Simulation, SolverOptions};
use tnt_constitutive::{Material, Network, Volumetric};

#[test]
fn failed_steps_are_cut_back_and_samples_are_exact() {
    let mesh = Mesh::spherical_shell(1.0, 2.0, 4, 8, false).unwrap();
    let inc = Material::try_new(
        Volumetric::Incompressible,
        vec![Network::Static { shear_modulus: 1.0 }],
    )
    .unwrap();
    let conditions = [
        Condition::symmetry_plane(),
        Condition::Pressure {
            edge_set: "inner".into(),
            pressure: History::ramp_hold(0.45, 1.0).unwrap(),
        },
    ];
    let mut options = SolverOptions::default();
    options.steps.dt_initial = 1.0; // one step to p = 0.45 G fails from the undeformed state
    options.steps.dt_max = 1.0;
    // (a non-positive pivot is shifted, not cut back, so make the large step fail by its
    // iteration count)
    options.newton.max_iterations = 6;
    let mut sim =
        Simulation::try_new(mesh, &[("body", Arc::new(inc))], &conditions, options).unwrap();
    let times = vec![0.3, 0.7, 1.0, 1.5];
    let out = sim
        .run(&Outputs {
            sample_times: times.clone(),
            reaction_sets: vec!["equator".into()],
            surfaces: vec!["outer".into()],
            surface_times: vec![1.0],
        })
        .unwrap();
    let st = &out.stats;
    println!(
        "steps {}, cut-backs {}, Newton {}, Uzawa {}",
        st.steps, st.cutbacks, st.newton_iterations, st.uzawa_updates
    );
    assert!(st.cutbacks >= 1);
    let got: Vec<f64> = out.samples.iter().map(|s| s.time).collect();
    assert_eq!(got, times);
    assert_eq!(out.surfaces.len(), 1);
    assert_eq!(out.surfaces[0].points.len(), 17);
    // equilibrium of the quarter sphere: the equator reaction balances the pressure on the
    // cavity's projection, p pi a^2 with the deformed inner radius a (the plane z = 0 carries it)
    let a = sim
        .deformed_surface("inner")
        .unwrap()
        .last()
        .copied()
        .unwrap()[0];
    let f = out.samples[2].reactions[0][1];
    let expected = 0.45 * std::f64::consts::PI * a * a;
    println!("equator reaction {f:.9} nN, p pi a^2 = {expected:.9} nN");
    assert!((f.abs() - expected).abs() < 1e-8 * expected);
}
