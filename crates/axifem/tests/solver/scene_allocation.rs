//! Effects only when declared: an elastic scene allocates no internal variables and no
//! pressure unknowns; dynamic networks allocate 6 values per network per quadrature point;
//! an incompressible region 3 multipliers per element. An inert dynamic network (rate 0)
//! changes the result by < 1e-10 relative.

use std::sync::Arc;

use axifem::{
    Condition, History, Mesh, Outputs, Simulation, SolverOptions, material::Constitutive,
};
use tnt_constitutive::{Kinetics, Material, Network, Volumetric};

fn sphere(material: Material) -> Simulation {
    let mesh = Mesh::spherical_shell(1.0, 2.0, 3, 6, false).unwrap();
    let conditions = [
        Condition::symmetry_plane(),
        Condition::Pressure {
            edge_set: "inner".into(),
            pressure: History::ramp_hold(0.3, 1.0).unwrap(),
        },
    ];
    let m: Arc<dyn Constitutive> = Arc::new(material);
    let mut sim =
        Simulation::try_new(mesh, &[("body", m)], &conditions, SolverOptions::default()).unwrap();
    sim.run(&Outputs {
        sample_times: vec![0.5, 1.0, 2.0],
        ..Default::default()
    })
    .unwrap();
    sim
}

#[test]
fn elastic_scene_allocates_nothing() {
    for k in [1.5, 1e3] {
        let sim = sphere(Material::neo_hookean(1.0, k).unwrap());
        let st = sim.stats();
        println!(
            "K/G = {k}: {:?}, internal variables {}, pressure unknowns {}",
            sim.region_formulations()[0],
            st.internal_variables,
            st.pressure_unknowns
        );
        println!(
            "| elastic scene allocation, K/G = {k} ({}) | {} internal variables, {} pressure unknowns |",
            format!("{:?}", sim.region_formulations()[0]).to_lowercase(),
            st.internal_variables,
            st.pressure_unknowns
        );
        assert_eq!(st.internal_variables, 0);
        assert_eq!(st.pressure_unknowns, 0);
        assert!(sim.internal_state().is_empty());
    }
    let inc = sphere(
        Material::try_new(
            Volumetric::Incompressible,
            vec![Network::Static { shear_modulus: 1.0 }],
        )
        .unwrap(),
    );
    assert_eq!(inc.stats().pressure_unknowns, 3 * 18);
    assert_eq!(inc.stats().internal_variables, 0);
}

#[test]
fn inert_dynamic_network_changes_nothing() {
    let plain = Material::try_new(
        Volumetric::quadratic(5.0),
        vec![Network::Static { shear_modulus: 1.5 }],
    )
    .unwrap();
    let with_inert = Material::try_new(
        Volumetric::quadratic(5.0),
        vec![
            Network::Static { shear_modulus: 1.0 },
            Network::Dynamic {
                shear_modulus: 0.5,
                kinetics: Kinetics::Constant {
                    detachment_rate: 0.0,
                },
            },
        ],
    )
    .unwrap();
    let a = sphere(plain);
    let b = sphere(with_inert);
    assert_eq!(b.stats().internal_variables, 18 * 9 * 6);
    let (ua, ub) = (a.displacement(), b.displacement());
    let umax = ua.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    let diff = ua
        .iter()
        .zip(ub)
        .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()));
    let (ra, rb) = (
        a.reaction("equator").unwrap()[1],
        b.reaction("equator").unwrap()[1],
    );
    println!(
        "inert network: max |du| / max |u| = {:.2e}, reaction {ra:.12} vs {rb:.12}",
        diff / umax
    );
    println!(
        "| inert dynamic network (rate 0) | max displacement change {:.0e} relative, reaction to {:.0e} |",
        diff / umax,
        (ra - rb).abs() / ra.abs()
    );
    assert!(diff / umax < 1e-10);
    assert!((ra - rb).abs() / ra.abs() < 1e-10);
}
