//! Quadratic convergence of Newton on a finite-strain problem: the thick sphere inflated to
//! an inner stretch of about 1.2 (p = 0.45 G) in a single step (compressible neo-Hookean K/G = 5, mixed
//! elements; and the exact incompressible formulation at p = 0.05 G, first Uzawa pass; larger single steps
//! of the penalised first pass need the stepper's cut-backs, see the README).

use axifem::{Condition, History, Mesh, NewtonOptions, NoActiveSet, Simulation, SolverOptions};
use tnt_constitutive::{Material, Network, Volumetric};

fn trace(material: Material, p: f64) -> Vec<f64> {
    let mesh = Mesh::spherical_shell(1.0, 2.0, 4, 8, false).unwrap();
    let conditions = [
        Condition::symmetry_plane(),
        Condition::Pressure {
            edge_set: "inner".into(),
            pressure: History::ramp_hold(p, 1.0).unwrap(),
        },
    ];
    let mut sim = Simulation::try_new(
        mesh,
        &[("body", std::sync::Arc::new(material))],
        &conditions,
        SolverOptions {
            // full Newton: a fresh tangent every iteration (the default reuses the last
            // factorization once the residual contracts fast, which is linear convergence)
            newton: NewtonOptions {
                tangent_reuse_ratio: 0.0,
                // converge to round-off, to see the whole quadratic range
                relative_tolerance: 1e-12,
                ..NewtonOptions::default()
            },
            ..SolverOptions::default()
        },
    )
    .unwrap();
    let mut tr = Vec::new();
    if let Err(e) = sim.step_traced(1.0, &mut NoActiveSet, &mut tr) {
        panic!("{e}: trace {tr:?}");
    }
    tr
}

fn assert_quadratic(name: &str, tr: &[f64]) {
    let r0 = tr[0];
    let e: Vec<f64> = tr.iter().map(|r| r / r0).collect();
    println!(
        "{name}: relative residuals {:?}",
        e.iter().map(|x| format!("{x:.3e}")).collect::<Vec<_>>()
    );
    let mut checked = 0;
    let mut ratios = Vec::new();
    for k in 1..e.len() - 1 {
        let ratio = e[k + 1] / (e[k] * e[k]);
        println!("  k = {k}: e_k+1 / e_k^2 = {ratio:.3e}");
        // asymptotic range: the step is small, the next one above round-off
        if e[k] < 1e-2 && e[k + 1] > 1e-12 {
            ratios.push(format!("{ratio:.2}"));
            assert!(ratio < 50.0, "{name}: not quadratic at k = {k}: {ratio}");
            checked += 1;
        }
    }
    assert!(checked >= 1, "{name}: no iteration in the asymptotic range");
    println!(
        "| Newton, thick sphere inflated in one step, {name} | relative residuals {}; e_k+1 / e_k^2 = {} |",
        e.iter()
            .map(|x| format!("{x:.1e}"))
            .collect::<Vec<_>>()
            .join(", "),
        ratios.join(", ")
    );
    assert!(*e.last().unwrap() < 1e-10);
}

#[test]
fn newton_converges_quadratically_at_finite_strain() {
    let tr = trace(Material::neo_hookean(1.0, 5.0).unwrap(), 0.45);
    assert_quadratic(
        "p = 0.45 G, compressible neo-Hookean, K/G = 5 (mixed u-p)",
        &tr,
    );
    let inc = Material::try_new(
        Volumetric::Incompressible,
        vec![Network::Static { shear_modulus: 1.0 }],
    )
    .unwrap();
    let tr = trace(inc, 0.05);
    assert_quadratic(
        "p = 0.05 G, incompressible (augmented Lagrangian, first Uzawa pass)",
        &tr,
    );
}
