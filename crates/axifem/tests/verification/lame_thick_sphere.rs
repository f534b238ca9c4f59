//! Thick-walled sphere under internal pressure, small load: Lame's solution.
//! Reference: Timoshenko & Goodier, Theory of Elasticity, sec. 137 (and docs/references.md):
//! u(r) = C1 r + C2 / r^2, C1 = p A^3 / (3K (B^3 - A^3)), C2 = p A^3 B^3 / (4G (B^3 - A^3)).
//! Mesh: quarter shell A = 1, B = 2 um, 4 x 8 Q9, symmetry plane z = 0, axis; G = 1 kPa.

use crate::common::{neo_hookean, pressurised_sphere};
use axifem::SolverOptions;

fn lame(a: f64, b: f64, g: f64, k: f64, p: f64, r: f64) -> f64 {
    let d = b.powi(3) - a.powi(3);
    let c1 = p * a.powi(3) / (3.0 * k * d);
    let c2 = p * a.powi(3) * b.powi(3) / (4.0 * g * d);
    c1 * r + c2 / (r * r)
}

#[test]
fn lame_small_load_compressible_and_nearly_incompressible() {
    let (a, b, g, p) = (1.0, 2.0, 1.0, 1e-5);
    for k in [1.5, 1e3] {
        let (sim, ui, uo) = pressurised_sphere(
            a,
            b,
            4,
            8,
            neo_hookean(g, Some(k)),
            p,
            SolverOptions::default(),
        );
        let (ei, eo) = (lame(a, b, g, k, p, a), lame(a, b, g, k, p, b));
        let (ri, ro) = ((ui - ei).abs() / ei, (uo - eo).abs() / eo);
        println!(
            "K/G = {k}: formulation {:?}, u(A) = {ui:.6e} (Lame {ei:.6e}, rel {ri:.2e}), u(B) = {uo:.6e} (Lame {eo:.6e}, rel {ro:.2e})",
            sim.region_formulations()[0]
        );
        println!(
            "| Lame thick sphere, p = 1e-5 G, 4 x 8 Q9, K/G = {k} ({}) | u(A) within {ri:.1e}, u(B) within {ro:.1e} relative |",
            format!("{:?}", sim.region_formulations()[0]).to_lowercase()
        );
        assert!(ri < 1e-3 && ro < 1e-3);
    }
}
