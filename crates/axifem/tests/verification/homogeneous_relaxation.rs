//! Relaxation of a homogeneously stretched body vs the material-point driver of
//! tnt-constitutive: F(t) = diag(l_r, l_z, l_r) ramped in 1 s to l_z = 1.2, l_r = 0.92,
//! held to 5 s, imposed on the boundary of a 2 x 2 Q9 block off the axis; zona-like TNT
//! material (static 1.3 kPa, dynamic 0.51 kPa at 1/s, K = 20 kPa). Every Gauss point must
//! carry the driver's stress.

use std::sync::Arc;

use axifem::{Component, Condition, History, Mesh, Outputs, Simulation, SolverOptions};
use nalgebra::Matrix3;
use tnt_constitutive::driver::{DriverOptions, LoadPath, PointProtocol, run_point};
use tnt_constitutive::{Kinetics, Material, Network, Volumetric};

use crate::common::per_node_sets;

#[test]
fn homogeneous_relaxation_matches_the_material_point_driver() {
    let (lr, lz) = (0.92, 1.2);
    let material = Material::try_new(
        Volumetric::quadratic(20.0),
        vec![
            Network::Static { shear_modulus: 1.3 },
            Network::Dynamic {
                shear_modulus: 0.51,
                kinetics: Kinetics::Constant {
                    detachment_rate: 1.0,
                },
            },
        ],
    )
    .unwrap();
    let mut mesh = Mesh::rectangle(1.0, 2.0, 0.0, 1.0, 2, 2).unwrap();
    let boundary: Vec<usize> = {
        let mut b: Vec<usize> = ["left", "right", "top", "bottom"]
            .iter()
            .flat_map(|s| mesh.node_sets[*s].clone())
            .collect();
        b.sort_unstable();
        b.dedup();
        b
    };
    per_node_sets(&mut mesh, &boundary);
    let mut conditions = Vec::new();
    for &i in &boundary {
        let x = mesh.nodes[i];
        conditions.push(Condition::Prescribed {
            node_set: format!("n{i}"),
            component: Component::R,
            displacement: History::ramp_hold((lr - 1.0) * x[0], 1.0).unwrap(),
        });
        conditions.push(Condition::Prescribed {
            node_set: format!("n{i}"),
            component: Component::Z,
            displacement: History::ramp_hold((lz - 1.0) * x[1], 1.0).unwrap(),
        });
    }
    let mut options = SolverOptions::default();
    options.steps.dt_max = 0.01;
    options.steps.dt_initial = 0.01;
    let mut sim = Simulation::try_new(
        mesh,
        &[("body", Arc::new(material.clone()))],
        &conditions,
        options,
    )
    .unwrap();
    let f1 = Matrix3::new(lr, 0.0, 0.0, 0.0, lz, 0.0, 0.0, 0.0, lr);
    let protocol = PointProtocol {
        path: LoadPath::DeformationGradient {
            times: vec![0.0, 1.0],
            f: vec![Matrix3::identity(), f1],
        },
        t_end: 1.0,
        hold: 4.0,
        dt: 0.5,
    };
    let reference = run_point(&material, &protocol, &DriverOptions::default()).unwrap();
    let mut worst: f64 = 0.0;
    let mut peak: f64 = 0.0;
    for sample in reference.samples.iter().skip(1) {
        sim.run(&axifem::Outputs {
            sample_times: vec![sample.time],
            ..Outputs::default()
        })
        .unwrap();
        let s = sample.stress;
        peak = peak.max(s[(1, 1)].abs());
        for qp in sim.gauss_point_stress() {
            for st in qp {
                let e = (st[0] - s[(0, 0)])
                    .abs()
                    .max((st[1] - s[(1, 1)]).abs())
                    .max((st[2] - s[(2, 2)]).abs())
                    .max(st[3].abs());
                worst = worst.max(e);
            }
        }
        println!(
            "t = {:.1} s: driver sigma_zz = {:.6} kPa, FE sigma_zz = {:.6} kPa",
            sample.time,
            s[(1, 1)],
            sim.gauss_point_stress()[0][0][1]
        );
    }
    println!("max |sigma_FE - sigma_driver| = {worst:.2e} kPa (peak {peak:.3} kPa)");
    println!(
        "| homogeneous relaxation vs tnt driver (zona TNT, 5 s) | max stress difference {worst:.1e} kPa (peak {peak:.2} kPa) |"
    );
    assert!(worst < 1e-4 * peak, "{worst}");
}
