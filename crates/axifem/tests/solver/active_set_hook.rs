//! The active-set hook that the contact builds on, exercised by a minimal rigid flat
//! punch written in the test: nodes of the outer surface that would cross the plane
//! z = z_top - d(t) are constrained (u . e_z = g, exact elimination), released when their
//! multiplier turns tensile. Quarter sphere R = 10 um (oocyte-geom, balanced preset) on the
//! symmetry plane = a sphere between two plates; Hertz (docs/references.md): each contact takes
//! d, F = (4/3) E* sqrt(R) d^(3/2). Neo-Hookean G = 1, K = 3 kPa; d = 0.2 um (d/R = 0.02).
//! Asserted: zero gap at active nodes, non-negative multipliers, multipliers = support
//! reaction, and Hertz within the finite-size effect.

use std::collections::BTreeSet;
use std::sync::Arc;

use axifem::{
    ActiveSet, Condition, Mesh, NeoHookean, NodalConstraint, Outputs, Simulation, SolverOptions,
    StateView,
};
use oocyte_geom::{MeshPreset, Section};

struct FlatPunch {
    z_top: f64,
    rate: f64,
    nodes: Vec<usize>,
    active: BTreeSet<usize>,
}

impl FlatPunch {
    /// Activates nodes beyond the plane and, after a solve (`release`), releases those
    /// pulled by it; rewrites `constraints`; true if the set changed.
    fn update(
        &mut self,
        v: &StateView<'_>,
        constraints: &mut Vec<NodalConstraint>,
        release: bool,
    ) -> bool {
        let plane = self.z_top - self.rate * v.time;
        let mut changed = false;
        for &i in &self.nodes {
            let z = v.reference[i][1] + v.displacement[2 * i + 1];
            if !self.active.contains(&i) && z > plane + 1e-12 {
                self.active.insert(i);
                changed = true;
            } else if release && self.active.contains(&i) && v.residual[2 * i + 1] > 0.0 {
                self.active.remove(&i);
                changed = true;
            }
        }
        constraints.clear();
        constraints.extend(self.active.iter().map(|&i| NodalConstraint {
            node: i,
            normal: [0.0, 1.0],
            value: plane - v.reference[i][1],
        }));
        changed
    }
}

impl ActiveSet for FlatPunch {
    fn begin_step(&mut self, v: &StateView<'_>, constraints: &mut Vec<NodalConstraint>) {
        self.update(v, constraints, false);
    }

    fn after_solve(&mut self, v: &StateView<'_>, constraints: &mut Vec<NodalConstraint>) -> bool {
        self.update(v, constraints, true)
    }
}

#[test]
fn active_set_hook_supports_exact_frictionless_contact() {
    let radius = 10.0;
    let mesh: Mesh = oocyte_geom::sphere(
        radius,
        Section::Quarter,
        &MeshPreset::Balanced.options_for_radius(radius),
    )
    .unwrap();
    let nodes = mesh.edge_set_nodes("outer").unwrap();
    let z_top = nodes
        .iter()
        .map(|&i| mesh.nodes[i][1])
        .fold(f64::MIN, f64::max);
    let (g, k) = (1.0, 3.0);
    let body = Arc::new(NeoHookean {
        shear_modulus: g,
        bulk_modulus: Some(k),
    });
    let mut options = SolverOptions::default();
    options.steps.dt_initial = 0.1;
    options.steps.dt_max = 0.1;
    let mut sim = Simulation::try_new(
        mesh,
        &[("body", body)],
        &[Condition::symmetry_plane()],
        options,
    )
    .unwrap();
    let mut punch = FlatPunch {
        z_top,
        rate: 0.2,
        nodes,
        active: BTreeSet::new(),
    };
    sim.run_with(
        &Outputs {
            sample_times: vec![0.5, 1.0],
            ..Default::default()
        },
        &mut punch,
    )
    .unwrap();
    let plane = z_top - 0.2;
    let u = sim.displacement();
    let mut force = 0.0;
    let mut worst_gap: f64 = 0.0;
    let mut min_multiplier = f64::INFINITY;
    for &i in &punch.active {
        let z = sim.mesh().nodes[i][1] + u[2 * i + 1];
        worst_gap = worst_gap.max((z - plane).abs());
        let lambda = -sim.nodal_reaction(i, [0.0, 1.0]);
        min_multiplier = min_multiplier.min(lambda);
        force += lambda;
    }
    let e = 9.0 * k * g / (3.0 * k + g);
    let nu = (3.0 * k - 2.0 * g) / (2.0 * (3.0 * k + g));
    let hertz = 4.0 / 3.0 * e / (1.0 - nu * nu) * radius.sqrt() * 0.2f64.powf(1.5);
    let equator = sim.reaction("equator").unwrap()[1];
    println!(
        "active nodes {}, max |gap| {worst_gap:.1e} um, min multiplier {min_multiplier:.3e} nN, force {force:.5} nN (Hertz {hertz:.5}, rel {:.2e}), equator reaction {equator:.5}, active-set passes {}",
        punch.active.len(),
        (force - hertz).abs() / hertz,
        sim.stats().active_set_passes
    );
    println!(
        "| active-set hook (test-local rigid flat on a quarter sphere, R = 10 um, d = 0.2 um) | gap {worst_gap:.0e} um at {} active nodes, multipliers >= {min_multiplier:.1e} nN, multipliers = equator reaction to {:.0e}; {:+.1} % from Hertz (finite-size effect, a/R = {:.2}) |",
        punch.active.len(),
        (force - equator).abs() / force,
        100.0 * (force - hertz) / hertz,
        (radius * 0.2f64).sqrt() / radius
    );
    assert!(punch.active.len() >= 3);
    assert!(worst_gap < 1e-12);
    assert!(min_multiplier >= 0.0);
    assert!((force - equator).abs() < 1e-8 * force);
    // a / R = 0.14 here: the finite sphere is stiffer than Hertz's half-space by O(a/R)
    // (7 %; 2.9 % at d/R = 0.002 on the same mesh), so this is a plausibility bound only.
    assert!((force - hertz).abs() / hertz < 0.1);
}
