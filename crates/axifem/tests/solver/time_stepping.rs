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
            ..Outputs::default()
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
    println!(
        "| adaptive stepping (dt = 1 s too large for the incompressible sphere in 6 Newton iterations; a non-positive pivot is shifted, not cut back) | {} cut-back(s), samples exactly at 0.3, 0.7, 1.0, 1.5 s; equator reaction = p pi a^2 to {:.0e} |",
        st.cutbacks,
        (f.abs() - expected).abs() / expected
    );
    assert!((f.abs() - expected).abs() < 1e-8 * expected);
}

/// A viscoelastic shell inflated for 1 s and held for 20 s: with interpolated sampling the
/// steps follow the relaxation instead of the samples, and the interpolated samples agree
/// with a run stepped onto every sample.
#[test]
fn interpolated_samples_follow_a_relaxation_with_few_steps() {
    use tnt_constitutive::Kinetics;
    let run = |sampling: axifem::Sampling| {
        let mesh = Mesh::spherical_shell(1.0, 2.0, 4, 8, false).unwrap();
        let body = Material::try_new(
            Volumetric::quadratic(5.0),
            vec![
                Network::Static { shear_modulus: 0.5 },
                Network::Dynamic {
                    shear_modulus: 1.0,
                    kinetics: Kinetics::Constant {
                        detachment_rate: 0.5,
                    },
                },
            ],
        )
        .unwrap();
        let conditions = [
            Condition::symmetry_plane(),
            Condition::Pressure {
                edge_set: "inner".into(),
                pressure: History::ramp_hold(0.3, 1.0).unwrap(),
            },
        ];
        let mut options = SolverOptions::default();
        options.steps.dt_max = 10.0;
        let mut sim =
            Simulation::try_new(mesh, &[("body", Arc::new(body))], &conditions, options).unwrap();
        let times: Vec<f64> = (1..=210).map(|i| i as f64 * 0.1).collect();
        sim.run(&Outputs {
            sample_times: times,
            reaction_sets: vec!["equator".into()],
            sampling,
            ..Outputs::default()
        })
        .unwrap()
    };
    let stepped = run(axifem::Sampling::Stepped);
    let dense = run(axifem::Sampling::Interpolated { tolerance: 1e-3 });
    let force = |o: &axifem::RunOutput| -> Vec<f64> {
        o.samples.iter().map(|s| s.reactions[0][1]).collect()
    };
    let (a, b) = (force(&stepped), force(&dense));
    let peak = a.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    let err = a
        .iter()
        .zip(&b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max);
    println!(
        "stepped {} steps, interpolated {} steps; largest difference {:.2e} of the peak {peak:.4}",
        stepped.stats.steps,
        dense.stats.steps,
        err / peak
    );
    assert_eq!(a.len(), b.len());
    assert!(err <= 2e-3 * peak, "difference {err} against peak {peak}");
    assert!(dense.stats.steps * 3 <= stepped.stats.steps);
    // the shell creeps in the hold (the dynamic network lets go), so the reaction of the
    // held pressure grows with the cavity ...
    println!("reaction at 1 s {:.6}, at 21 s {:.6}", a[9], a[209]);
    assert!(a[209].abs() > 1.05 * a[9].abs());
    // ... by 39 %: the runs differ by under 1 % of that creep (mostly the first-order
    // error of the networks' update in the longer ramp steps)
    assert!(err <= 1e-2 * (a[209] - a[9]).abs());
}
