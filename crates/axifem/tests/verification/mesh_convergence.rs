//! Mesh convergence of a reaction force: a thick-walled tube (A = 1, B = 2 um, height
//! 0.5 um) in plane strain between frictionless plates (u_z = 0 at z = 0 and z = 0.5),
//! internal pressure p = 1e-3 kPa, G = 1, K = 3 kPa. The axial plate reaction is
//! F = sigma_zz pi (B^2 - A^2) = 2 nu p pi A^2 (Lame's tube, Timoshenko & Goodier sec. 28),
//! smooth but not polynomial in r. Meshes of 1, 2, 4, 8 Q9 through the wall: the observed
//! order log2(|F_h - F_h/2| / |F_h/2 - F_h/4|) is asserted, and the finest force is compared
//! with Lame's (finite-strain effect ~ p/G).

use std::sync::Arc;

use axifem::{
    Component, Condition, ElementOrder, History, Mesh, NeoHookean, Outputs, Simulation,
    SolverOptions,
};

fn force(n: usize, p: f64, order: ElementOrder) -> f64 {
    let mesh = Mesh::rectangle(1.0, 2.0, 0.0, 0.5, n, 1).unwrap();
    let conditions = [
        Condition::Fixed {
            node_set: "bottom".into(),
            component: Component::Z,
        },
        Condition::Fixed {
            node_set: "top".into(),
            component: Component::Z,
        },
        Condition::Pressure {
            edge_set: "left".into(),
            pressure: History::ramp_hold(p, 1.0).unwrap(),
        },
    ];
    let body = Arc::new(NeoHookean {
        shear_modulus: 1.0,
        bulk_modulus: Some(3.0),
    });
    // converge Newton to round-off: the force differences between meshes are ~1e-9 relative
    let mut options = SolverOptions::default();
    options.newton.relative_tolerance = 1e-12;
    options.newton.absolute_tolerance = 1e-18;
    options.formulation.order = order;
    let mut sim = Simulation::try_new(mesh, &[("body", body)], &conditions, options).unwrap();
    let out = sim
        .run(&Outputs {
            sample_times: vec![1.0],
            reaction_sets: vec!["top".into()],
            ..Default::default()
        })
        .unwrap();
    out.samples[0].reactions[0][1]
}

#[test]
fn reaction_force_converges_with_the_expected_order() {
    let (a, g, k, p) = (1.0f64, 1.0, 3.0, 1e-3);
    let nu = (3.0 * k - 2.0 * g) / (2.0 * (3.0 * k + g));
    let exact = 2.0 * nu * p * std::f64::consts::PI * a * a;
    let sizes = [1, 2, 4, 8];
    let f: Vec<f64> = sizes
        .iter()
        .map(|&n| force(n, p, ElementOrder::Quadratic))
        .collect();
    for (n, x) in sizes.iter().zip(&f) {
        println!(
            "{n} element(s) through the wall: plate reaction F_z = {x:.12e} nN (Lame {exact:.12e}, rel {:.2e})",
            (x.abs() - exact).abs() / exact
        );
    }
    let q1 = ((f[0] - f[1]).abs() / (f[1] - f[2]).abs()).log2();
    let q2 = ((f[1] - f[2]).abs() / (f[2] - f[3]).abs()).log2();
    println!("observed orders: {q1:.2}, {q2:.2}");
    println!(
        "| mesh convergence, plate reaction of a pressurised tube, Q9, 1-8 elements through the wall | observed orders {q1:.1}, {q2:.1}; finest within {:.1e} of Lame (finite-strain effect) |",
        (f[3].abs() - exact).abs() / exact
    );
    assert!(q1 >= 3.0 && q2 >= 3.5, "{q1} {q2}");
    assert!((f[3].abs() - exact).abs() / exact < 2e-3);
}

/// The same tube with [`ElementOrder::Linear`] (four bilinear sub-elements on each Q9's
/// nodes): the force converges at order 2 (Q9: 3.2-3.7), and at equal nodes it is much
/// further from the converged force (Q9 with 8 elements; the difference from Lame's, 6.4e-4,
/// is the finite-strain effect, the same for both).
#[test]
fn linear_order_converges_at_order_two() {
    let p = 1e-3;
    let sizes = [1, 2, 4, 8, 16];
    let lin: Vec<f64> = sizes
        .iter()
        .map(|&n| force(n, p, ElementOrder::Linear))
        .collect();
    let reference = force(8, p, ElementOrder::Quadratic);
    let quad = force(4, p, ElementOrder::Quadratic);
    let err = |x: f64| (x - reference).abs() / reference.abs();
    for (n, x) in sizes.iter().zip(&lin) {
        println!(
            "linear, {n} patch(es) through the wall: F_z = {x:.12e} nN (rel to Q9 x 8: {:.2e})",
            err(*x)
        );
    }
    let q: Vec<f64> = (0..3)
        .map(|i| ((lin[i] - lin[i + 1]).abs() / (lin[i + 1] - lin[i + 2]).abs()).log2())
        .collect();
    println!(
        "linear observed orders: {q:.2?}; quadratic, 4 elements: rel {:.2e}",
        err(quad)
    );
    println!(
        "| mesh convergence, the same tube, linear, 1-16 patches through the wall | observed orders {}; at 4: {:.1e} from Q9 x 8 (Q9 x 4: {:.1e}) |",
        q.iter()
            .map(|o| format!("{o:.2}"))
            .collect::<Vec<_>>()
            .join(", "),
        err(lin[2]),
        err(quad)
    );
    assert!(q.iter().all(|&o| o > 1.6 && o < 2.4), "{q:?}");
    assert!(
        err(lin[2]) > 10.0 * err(quad),
        "{} {}",
        err(lin[2]),
        err(quad)
    );
    assert!(err(lin[4]) < 1e-6, "{}", err(lin[4]));
}
