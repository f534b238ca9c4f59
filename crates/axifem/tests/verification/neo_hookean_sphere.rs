//! Thick-walled incompressible neo-Hookean sphere inflated to finite strain.
//! Reference: Ogden, Non-linear Elastic Deformations (1984), sec. 5.3.2 (docs/references.md):
//! p = G [2/l_b + 1/(2 l_b^4) - 2/l_a - 1/(2 l_a^4)], b^3 - a^3 = B^3 - A^3.
//! Mesh: quarter shell A = 1, B = 2 um, 4 x 8 Q9; p = 0.6 G (inner stretch about 1.3).

use crate::common::{neo_hookean, pressurised_sphere};
use axifem::SolverOptions;

fn pressure_of_stretch(a: f64, b: f64, g: f64, la: f64) -> f64 {
    let ai = la * a;
    let bi = (ai.powi(3) + b.powi(3) - a.powi(3)).cbrt();
    let lb = bi / b;
    g * (2.0 / lb + 0.5 / lb.powi(4) - 2.0 / la - 0.5 / la.powi(4))
}

#[test]
fn incompressible_inflation_matches_closed_form() {
    let (a, b, g, p) = (1.0, 2.0, 1.0, 0.6);
    // tighter than the default 1e-8: the Uzawa loop reaches |J - 1| < 1e-10 when asked
    let mut options = SolverOptions::default();
    options.formulation.constraint_tolerance = 1e-10;
    let (sim, ui, _) = pressurised_sphere(a, b, 4, 8, neo_hookean(g, None), p, options);
    let la = 1.0 + ui / a;
    let pc = pressure_of_stretch(a, b, g, la);
    let st = sim.stats();
    println!(
        "incompressible: l_a = {la:.6}, p(l_a) closed form = {pc:.6} vs applied {p} (rel {:.2e}); steps {}, Newton {}, Uzawa {}, pressure unknowns {}",
        (pc - p).abs() / p,
        st.steps,
        st.newton_iterations,
        st.uzawa_updates,
        st.pressure_unknowns
    );
    assert!((pc - p).abs() / p < 2e-3);
    assert!(la > 1.25);
    let viol = sim
        .element_dilatation()
        .iter()
        .flatten()
        .fold(0.0f64, |m, x| m.max(x.abs()));
    println!(
        "| incompressible neo-Hookean sphere, p = 0.6 G | l_a = {la:.2}; closed-form p(l_a) within {:.1e}; max projected abs(J - 1) = {viol:.0e} (tolerance 1e-10) |",
        (pc - p).abs() / p
    );
    assert!(viol < 1e-10, "constraint {viol}");
}

#[test]
fn nearly_incompressible_mixed_inflation_close_to_incompressible() {
    let (a, b, g, p) = (1.0, 2.0, 1.0, 0.6);
    let (_, ui, _) = pressurised_sphere(
        a,
        b,
        4,
        8,
        neo_hookean(g, None),
        p,
        SolverOptions::default(),
    );
    let (_, uk, _) = pressurised_sphere(
        a,
        b,
        4,
        8,
        neo_hookean(g, Some(1e4 * g)),
        p,
        SolverOptions::default(),
    );
    println!("u(A): incompressible {ui:.6}, K/G = 1e4 mixed {uk:.6}");
    println!(
        "| neo-Hookean sphere, p = 0.6 G, mixed K/G = 1e4 vs incompressible | u(A) within {:.1e} |",
        (ui - uk).abs() / ui
    );
    assert!((ui - uk).abs() / ui < 1e-3);
}
