//! Incompressible limit on a compression problem: a bonded cylinder (radius 1 um, height
//! 1 um, 4 x 4 Q9) compressed by 5 % between rigid bonded plates, neo-Hookean G = 1 kPa.
//! The mixed u-p element with bulk/shear from 1e1 to 1e6 approaches the exact
//! incompressible (augmented-Lagrangian) force like G/K, and is within 0.5 % of it from
//! bulk/shear = 1e3 on (at 1e1 and 1e2 the bonded disc is physically softer: nu = 0.45,
//! 0.495); the displacement-only Q9 element locks (over-stiff by tens of percent
//! at bulk/shear = 1e4, and growing with it).

use axifem::{
    Component, Condition, ElementChoice, ElementOrder, History, Mesh, Outputs, Simulation,
    SolverOptions,
};

use crate::common::neo_hookean;

fn force(bulk: Option<f64>, choice: ElementChoice) -> f64 {
    force_order(bulk, choice, ElementOrder::Quadratic)
}

fn force_order(bulk: Option<f64>, choice: ElementChoice, order: ElementOrder) -> f64 {
    let mesh = Mesh::rectangle(0.0, 1.0, 0.0, 1.0, 4, 4).unwrap();
    let conditions = [
        Condition::Fixed {
            node_set: "bottom".into(),
            component: Component::R,
        },
        Condition::Fixed {
            node_set: "bottom".into(),
            component: Component::Z,
        },
        Condition::Fixed {
            node_set: "top".into(),
            component: Component::R,
        },
        Condition::Prescribed {
            node_set: "top".into(),
            component: Component::Z,
            displacement: History::ramp_hold(-0.05, 1.0).unwrap(),
        },
    ];
    let mut options = SolverOptions::default();
    options.formulation.choice = choice;
    options.formulation.order = order;
    let mut sim = Simulation::try_new(
        mesh,
        &[("body", neo_hookean(1.0, bulk))],
        &conditions,
        options,
    )
    .unwrap();
    let out = sim
        .run(&Outputs {
            sample_times: vec![1.0],
            reaction_sets: vec!["top".into()],
            ..Default::default()
        })
        .unwrap();
    -out.samples[0].reactions[0][1]
}

/// Justifies `FormulationOptions::mixed_threshold`: below it, displacement elements agree
/// with the (locking-free) mixed ones within 0.5 % even on this coarse, singular problem.
#[test]
fn displacement_elements_are_accurate_below_the_mixed_threshold() {
    let threshold = axifem::FormulationOptions::default().mixed_threshold;
    let mut worst: f64 = 0.0;
    for ratio in [0.5, 1.0, 2.0, 3.0, 5.0, 10.0] {
        let fm = force(Some(ratio), ElementChoice::Mixed);
        let fd = force(Some(ratio), ElementChoice::Displacement);
        let d = (fd - fm) / fm;
        println!("K/G = {ratio}: displacement-only vs mixed: {d:+.3e}");
        if ratio < threshold {
            worst = worst.max(d.abs());
            assert!(d.abs() < 5e-3, "K/G = {ratio}: {d}");
        }
    }
    println!(
        "| bonded disc below the mixed threshold (K/G < {threshold}), displacement vs mixed Q9 | largest difference {worst:.1e} |"
    );
}

#[test]
fn mixed_elements_reach_the_incompressible_limit_and_displacement_elements_lock() {
    let exact = force(None, ElementChoice::Auto);
    println!("exact incompressible (augmented Lagrangian): F = {exact:.8} nN");
    let mut prev = f64::INFINITY;
    let (mut mixed, mut locked) = (Vec::new(), Vec::new());
    for e in 1..=6 {
        let k = 10f64.powi(e);
        let f = force(Some(k), ElementChoice::Mixed);
        let d = (f - exact).abs() / exact;
        let fd = force(Some(k), ElementChoice::Displacement);
        let dd = (fd - exact) / exact;
        println!(
            "K/G = 1e{e}: mixed F = {f:.8} (rel. diff {d:.2e}), displacement-only F = {fd:.8} (rel. diff {dd:+.2e})"
        );
        mixed.push(format!("{d:.1e}"));
        locked.push(format!("{:+.0} %", 100.0 * dd));
        assert!(d < prev, "mixed difference must decrease with K/G");
        prev = d;
        if e >= 3 {
            assert!(d < 5e-3, "K/G = 1e{e}: {d}");
        }
        if e >= 4 {
            assert!(
                d < 1e-3 * 10f64.powi(3 - e) * 5.0,
                "K/G = 1e{e}: {d} not ~ G/K"
            );
            assert!(
                dd > 0.1,
                "displacement elements should lock at K/G = 1e{e}: {dd}"
            );
        }
    }
    println!(
        "| incompressible limit, bonded disc, Q9, K/G = 1e1..1e6 | mixed vs exact: {}; displacement-only: {} |",
        mixed.join(", "),
        locked.join(", ")
    );
}

/// [`ElementOrder::Linear`] (8 x 8 bilinear sub-elements on the same nodes, the P1 pressure
/// of each 2 x 2 patch): the mixed element reaches the incompressible limit too (it does not
/// lock), its exact-incompressible force is close to Q9's, and its displacement-only form
/// locks harder than Q9's.
#[test]
fn linear_order_mixed_elements_do_not_lock() {
    let lin = ElementOrder::Linear;
    let exact_q9 = force(None, ElementChoice::Auto);
    let exact = force_order(None, ElementChoice::Auto, lin);
    let mixed = force_order(Some(1e4), ElementChoice::Mixed, lin);
    let disp = force_order(Some(1e4), ElementChoice::Displacement, lin);
    let disp_q9 = force(Some(1e4), ElementChoice::Displacement);
    let rel = |a: f64, b: f64| (a - b) / b;
    println!(
        "linear: exact incompressible F = {exact:.8} nN ({:+.2e} from Q9's {exact_q9:.8}); \
         K/G = 1e4: mixed {:+.2e}, displacement-only {:+.2e} (Q9 {:+.2e})",
        rel(exact, exact_q9),
        rel(mixed, exact),
        rel(disp, exact),
        rel(disp_q9, exact_q9)
    );
    println!(
        "| incompressible limit, bonded disc, linear, K/G = 1e4 | exact force {:+.1e} from Q9's; mixed {:.1e} from exact; displacement-only {:.1} x the exact force (Q9 {:.2} x) |",
        rel(exact, exact_q9),
        rel(mixed, exact).abs(),
        disp / exact,
        disp_q9 / exact_q9
    );
    assert!(rel(exact, exact_q9).abs() < 0.05);
    assert!(rel(mixed, exact).abs() < 5e-3);
    assert!(rel(disp, exact) > rel(disp_q9, exact_q9) && rel(disp, exact) > 0.1);
}
