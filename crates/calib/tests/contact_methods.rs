//! `solver.contact` = penalty | augmented through `calib::simulate`: the default
//! oocyte under the flat indenter, Fast mesh, 2 um at 1 um/s, 1 s hold. The penalty force is
//! within its ~1/eps error of the exact (Lagrange) one, the augmented force within 1e-4 (the
//! adaptive steps differ between methods and the viscous force depends on them at ~1e-5),
//! its penetration below `solver.contact_tolerance_um`; summary.json reports the method, the
//! penalty stiffness and the multiplier updates.

use calib::scene::{ContactMethod, IndenterSpec, SolverSpec};
use calib::{Scene, SimulationOptions, simulate};

fn scene(contact: ContactMethod) -> Scene {
    let mut s = Scene::default_oocyte(IndenterSpec::Flat);
    s.mesh.preset = Some("fast".into());
    s.protocol.depth_um = 2.0;
    s.protocol.hold_s = 1.0;
    s.output.contours_at_s.clear();
    s.solver = SolverSpec {
        contact,
        ..SolverSpec::default()
    };
    s
}

fn max_error(a: &calib::SimulationResult, b: &calib::SimulationResult) -> f64 {
    a.force
        .iter()
        .zip(&b.force)
        .filter(|(_, y)| y.force_nn > 0.0)
        .map(|(x, y)| (x.force_nn - y.force_nn).abs() / y.force_nn)
        .fold(0.0, f64::max)
}

#[test]
fn penalty_and_augmented_through_simulate() {
    let o = SimulationOptions::default();
    let exact = simulate(&scene(ContactMethod::Lagrange), &o).unwrap();
    assert_eq!(exact.summary.contact, ContactMethod::Lagrange);
    assert_eq!(exact.summary.penalty_stiffness_kpa_per_um, None);
    let penalty = simulate(&scene(ContactMethod::Penalty), &o).unwrap();
    let augmented = simulate(&scene(ContactMethod::Augmented), &o).unwrap();
    let (ep, ea) = (max_error(&penalty, &exact), max_error(&augmented, &exact));
    println!(
        "lagrange F_max {:.4} nN | penalty: error {ep:.3e}, penetration {:.3e} um, eps {:?} | \
         augmented: error {ea:.3e}, penetration {:.3e} um, updates {}",
        exact.force.iter().map(|f| f.force_nn).fold(0.0, f64::max),
        penalty.summary.max_penetration_um,
        penalty.summary.penalty_stiffness_kpa_per_um,
        augmented.summary.max_penetration_um,
        augmented.summary.contact_updates,
    );
    assert_eq!(penalty.summary.contact, ContactMethod::Penalty);
    assert!(penalty.summary.penalty_stiffness_kpa_per_um.unwrap() > 0.0);
    assert!(ep > 1e-6 && ep < 1e-2, "penalty error {ep:e}");
    assert!(penalty.summary.max_penetration_um > 0.0);
    assert!(ea < 1e-4, "augmented error {ea:e}");
    assert!(
        augmented.summary.max_penetration_um <= SolverSpec::DEFAULT_CONTACT_TOLERANCE_UM,
        "{}",
        augmented.summary.max_penetration_um
    );
    assert!(augmented.summary.contact_updates > 0);
    assert!(penalty.force.iter().all(|f| f.force_nn.is_finite()));
}

/// `solver.newton_tolerance` reaches the solver: a loose tolerance takes fewer Newton
/// iterations, and the forces stay within a few times it of the default's (relative to the
/// peak), while a tighter one moves them by less than 1e-7.
#[test]
fn newton_tolerance_trades_iterations_for_round_off() {
    let o = SimulationOptions::default();
    let run = |tol: Option<f64>| {
        let mut s = scene(ContactMethod::Lagrange);
        s.solver.newton_tolerance = tol;
        simulate(&s, &o).unwrap()
    };
    let default = run(None);
    let loose = run(Some(1e-6));
    let tight = run(Some(1e-11));
    let (n_loose, n_default, n_tight) = (
        loose.summary.newton_iterations,
        default.summary.newton_iterations,
        tight.summary.newton_iterations,
    );
    println!("Newton iterations: 1e-6 {n_loose}, default {n_default}, 1e-11 {n_tight}");
    assert!(n_loose < n_default && n_default < n_tight);
    let (e_loose, e_tight) = (max_error(&loose, &tight), max_error(&default, &tight));
    println!("max relative force change vs 1e-11: 1e-6 {e_loose:.2e}, default {e_tight:.2e}");
    assert!(e_tight < 1e-7, "default vs 1e-11: {e_tight}");
    assert!(e_loose < 1e-5, "1e-6 vs 1e-11: {e_loose}");
}
