//! Newton's absolute residual floor scales with the forces the scene can make. A one-body
//! incompressible SLS sphere (R = 75 um, instantaneous G = 2 kPa, relaxing to 1 kPa at
//! 1 1/s) on a symmetry plane, indented 1 um by a 5 um sphere at 0.1 um/s, balanced mesh:
//! the floor is 1e-14 x the largest element modulus x ring area (6.0e6 nN here: 6e-8 nN),
//! and the run converges. A floor in units of G_max L^2 (1e-13 x 2 kPa x (75 um)^2 =
//! 1.1e-9 nN) would stop it at first contact (t = 0.165 s) with "Newton did not converge ...
//! residual 3.6e-9 nN", the round-off of the penalty pressure (1e3 G) on the largest ring
//! elements.

use std::path::Path;

use calib::{Scene, SimulationOptions, simulate};

const SCENE: &str = r#"
[geometry]
kind = "sphere"
radius_um = 75.0
[mesh]
preset = "balanced"
[[material]]
region = "body"
volumetric = { kind = "incompressible" }
networks = [
  { kind = "static",  shear_kpa = 1.0 },
  { kind = "dynamic", shear_kpa = 1.0, rate_per_s = 1.0 },
]
[indenter]
kind = "sphere"
radius_um = 5.0
[support]
kind = "symmetry"
[protocol]
depth_um = 1.0
rate_um_per_s = 0.1
hold_s = 0.0
sample_dt_s = 1.0
"#;

#[test]
fn an_incompressible_sphere_converges_at_first_contact() {
    let scene = Scene::from_toml_str(SCENE, Path::new("sls_sphere.toml")).unwrap();
    let r = simulate(&scene, &SimulationOptions::default()).unwrap();
    assert_eq!(r.force.len(), 11);
    let f = r.force.last().unwrap().force_nn;
    // Hertz, incompressible: F = (16/3) G sqrt(R_eff) d^1.5, R_eff = 5 x 75 / 80 um; the
    // relaxed (G = 1 kPa) and instantaneous (2 kPa) bounds, 10 % for the finite body
    let hertz = |g: f64| 16.0 / 3.0 * g * (5.0f64 * 75.0 / 80.0).sqrt();
    println!(
        "force at 1 um {f:.4} nN (Hertz {:.3} .. {:.3} nN)",
        hertz(1.0),
        hertz(2.0)
    );
    assert!(f > 0.9 * hertz(1.0) && f < 1.1 * hertz(2.0), "{f}");
}
