//! The solver's account of its tangents (`SolverStats::tangents`): every tangent assembly
//! of a run is counted under exactly one reason, and each reason is the one that holds
//! on problems built to have it: a bonded cylinder compressed 5 % over ten steps (neo-Hookean
//! G = 1 kPa, K = 10 kPa), with the prescribed top moved by the predictor or left behind.

use axifem::{
    Component, Condition, History, Mesh, NewtonOptions, Outputs, Simulation, SolverOptions,
    SolverStats, StepOptions,
};

use crate::common::neo_hookean;

/// Ten steps of 0.1 s over the 1 s ramp; returns the statistics and the top's reaction.
fn compress(newton: NewtonOptions, extrapolate: bool) -> (SolverStats, f64) {
    let mesh = Mesh::rectangle(0.0, 1.0, 0.0, 1.0, 3, 3).unwrap();
    let fixed = |set: &str, component| Condition::Fixed {
        node_set: set.into(),
        component,
    };
    let conditions = [
        fixed("bottom", Component::R),
        fixed("bottom", Component::Z),
        fixed("top", Component::R),
        Condition::Prescribed {
            node_set: "top".into(),
            component: Component::Z,
            displacement: History::ramp_hold(-0.05, 1.0).unwrap(),
        },
    ];
    let options = SolverOptions {
        newton,
        steps: StepOptions {
            dt_initial: 0.1,
            dt_max: 0.1,
            extrapolate,
            ..StepOptions::default()
        },
        ..SolverOptions::default()
    };
    let mut sim = Simulation::try_new(
        mesh,
        &[("body", neo_hookean(1.0, Some(10.0)))],
        &conditions,
        options,
    )
    .unwrap();
    let out = sim
        .run(&Outputs {
            sample_times: (1..=10).map(|i| 0.1 * i as f64).collect(),
            reaction_sets: vec!["top".into()],
            ..Default::default()
        })
        .unwrap();
    (out.stats, -out.samples[9].reactions[0][1])
}

fn reasons(st: &SolverStats) -> [usize; 3] {
    let a = st.tangents;
    [a.for_constraints, a.for_motion, a.for_contraction]
}

/// Every tangent assembly has its one reason, and the constrained set, fixed from the first
/// step on, accounts for only the first.
fn assert_accounted(name: &str, st: &SolverStats) {
    println!("{name}: {st:?}");
    assert_eq!(st.steps, 10, "{name}");
    assert_eq!(st.cutbacks, 0, "{name}");
    assert_eq!(
        reasons(st).iter().sum::<usize>(),
        st.tangents.assemblies,
        "{name}: {:?} against {} tangent assemblies",
        reasons(st),
        st.tangents.assemblies
    );
    assert_eq!(
        st.tangents.for_constraints, 1,
        "{name}: the first solve only"
    );
    assert!(st.tangents.assemblies <= st.assemblies, "{name}");
    assert!(
        st.tangent_assembly_seconds <= st.assembly_seconds && st.tangent_assembly_seconds > 0.0,
        "{name}"
    );
}

#[test]
fn every_new_tangent_has_its_reason() {
    // full Newton: each iteration that does not converge gets a new tangent for its
    // contraction (a step starts with the last one: the constrained set is unchanged)
    let full = NewtonOptions {
        tangent_reuse_ratio: 0.0,
        ..NewtonOptions::default()
    };
    let (st, f_full) = compress(full, true);
    assert_accounted("full Newton", &st);
    assert_eq!(st.factorizations, st.tangents.assemblies);
    assert_eq!(
        st.tangents.for_contraction + st.steps,
        st.newton_iterations,
        "full Newton: one new tangent per iteration but each step's last"
    );

    // modified Newton, the predictor extrapolating the steady ramp: the prescribed dofs land
    // on their targets, nothing is pending after the first steps
    let (st, f_modified) = compress(NewtonOptions::default(), true);
    assert_accounted("modified Newton, extrapolated", &st);
    assert!(st.tangents.for_motion <= 1, "{:?}", reasons(&st));

    // without extrapolation every step starts with the top's increment pending: each step
    // after the first gets a new tangent for it
    let (st, f_still) = compress(NewtonOptions::default(), false);
    assert_accounted("modified Newton, not extrapolated", &st);
    assert_eq!(st.tangents.for_motion, 9, "{:?}", reasons(&st));

    // the account changes the cost, not the solution
    for f in [f_modified, f_still] {
        assert!(
            (f - f_full).abs() <= 1e-7 * f_full.abs(),
            "{f} against {f_full}"
        );
    }
}
