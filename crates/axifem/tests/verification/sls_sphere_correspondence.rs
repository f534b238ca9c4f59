//! Standard-linear-solid thick sphere under a ramp-hold internal pressure vs the
//! correspondence principle (Lee & Radok 1960; Findley, Lai & Onaran, Creep and Relaxation
//! of Nonlinear Viscoelastic Materials, ch. 9). Incompressible elastic thick sphere:
//! u(A) = p A B^3 / (4 G (B^3 - A^3)), so u(A, t) = A B^3 / (4 (B^3 - A^3)) int J(t - s) dp(s)
//! with the SLS shear creep compliance J(t) = 1/G_s - (1/G_s - 1/(G_s + G_d)) exp(-t / tau),
//! tau = (G_s + G_d) / (G_s k). TNT: static G_s = 1 kPa + dynamic G_d = 1 kPa at k = 1/s,
//! exactly incompressible; p ramps to 1e-3 kPa in 1 s, held to 6 s. Mesh: quarter shell
//! A = 1, B = 2 um, 4 x 8 Q9.

use std::sync::Arc;

use axifem::{Condition, History, Mesh, Outputs, Simulation, SolverOptions};
use tnt_constitutive::{Kinetics, Material, Network, Volumetric};

use crate::common::radial_mean;

#[test]
fn sls_sphere_ramp_hold_matches_correspondence_solution() {
    let (a, b, gs, gd, k, p0, tr) = (1.0, 2.0, 1.0, 1.0, 1.0, 1e-3, 1.0);
    let material = Material::try_new(
        Volumetric::Incompressible,
        vec![
            Network::Static { shear_modulus: gs },
            Network::Dynamic {
                shear_modulus: gd,
                kinetics: Kinetics::Constant { detachment_rate: k },
            },
        ],
    )
    .unwrap();
    let mesh = Mesh::spherical_shell(a, b, 4, 8, false).unwrap();
    let conditions = [
        Condition::symmetry_plane(),
        Condition::Pressure {
            edge_set: "inner".into(),
            pressure: History::ramp_hold(p0, tr).unwrap(),
        },
    ];
    let mut options = SolverOptions::default();
    options.steps.dt_max = 0.02;
    options.steps.dt_initial = 0.02;
    let mut sim =
        Simulation::try_new(mesh, &[("body", Arc::new(material))], &conditions, options).unwrap();
    let tau = (gs + gd) / (gs * k);
    let c = 1.0 / gs - 1.0 / (gs + gd);
    let anti = |x: f64| x / gs + c * tau * (-x / tau).exp();
    let geom = a * b.powi(3) / (4.0 * (b.powi(3) - a.powi(3)));
    let mut worst: f64 = 0.0;
    for i in 1..=12 {
        let t = 0.5 * i as f64;
        sim.run(&Outputs {
            sample_times: vec![t],
            ..Default::default()
        })
        .unwrap();
        let m = t.min(tr);
        let exact = geom * p0 / tr * (anti(t) - anti(t - m));
        let fe = radial_mean(&sim, "inner");
        let rel = (fe - exact).abs() / exact;
        worst = worst.max(rel);
        println!(
            "t = {t:.1} s: u(A) FE = {fe:.6e} um, correspondence = {exact:.6e} um (rel {rel:.2e})"
        );
    }
    let st = sim.stats();
    println!(
        "steps {}, Newton {}, Uzawa {}, cut-backs {}",
        st.steps, st.newton_iterations, st.uzawa_updates, st.cutbacks
    );
    println!(
        "| SLS sphere, ramp-hold pressure vs correspondence principle, 6 s | u(A) within {worst:.1e} relative |"
    );
    assert!(worst < 3e-3, "{worst}");
}
