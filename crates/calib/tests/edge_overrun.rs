//! A sphere indenter that goes through the surface between its nodes fails the run instead
//! of returning its forces (`calib::Error::EdgeOverrun`). Sample 331 of the stored sharp
//! training set (fast mesh, soft zona 0.29 + 0.064 kPa over a 0.66 kPa cytoplasm): its
//! force fell by 60 % between 9.5 and 10 um (a branch on which the 5 um tip has passed
//! 2.86 um into the surface between nodes); without the check it would be returned as a
//! good sample. Sample 750
//! (a soft zona too, over a soft fluid cytoplasm) stays at 0.22 um and converges.

use std::path::Path;

use calib::{EDGE_OVERRUN_RADII, Error, Scene, SimulationOptions, simulate};

mod common;
use common::oocyte_scene;

/// The scene at `[g_zs, g_zd, k_z, kappa_z, g_c, k_c]` (kPa, 1/s).
fn run(p: [f64; 6]) -> calib::Result<calib::SimulationResult> {
    let text = oocyte_scene(p, "kind = \"sphere\"\nradius_um = 5.0", 0.0);
    let scene = Scene::from_toml_str(&text, Path::new("overrun.toml"))?;
    simulate(&scene, &SimulationOptions::default())
}

#[test]
fn an_indenter_through_the_surface_fails_the_run() {
    match run([
        0.28904466405262286,
        0.06412657990487709,
        0.5109956349683169,
        6.179248359225808,
        0.6572678204260993,
        0.06995116601845941,
    ]) {
        Err(Error::EdgeOverrun {
            radius_um,
            penetration_um,
            time_s,
            depth_um,
        }) => {
            println!("{penetration_um:.3} um between nodes at t = {time_s} s, {depth_um} um deep");
            assert_eq!(radius_um, 5.0);
            assert!(penetration_um > EDGE_OVERRUN_RADII * 5.0);
            // measured: 2.86 um at 10 um (the sample where the force fell)
            assert!((9.0..=10.0).contains(&depth_um), "{depth_um}");
        }
        Ok(r) => {
            // a contact fix: then the force must not fall in the ramp
            let f: Vec<f64> = r.force.iter().map(|s| s.force_nn).collect();
            assert!(f.windows(2).all(|w| w[1] >= w[0]), "{f:?}");
            println!("converged with a rising force: update this test's doc");
        }
        Err(e) => panic!("expected the overrun error: {e}"),
    }
}

#[test]
fn a_resolved_surface_passes_the_check() {
    let r = run([
        0.22278726760990875,
        0.13143618560208734,
        0.20205706740180113,
        63.90579825780663,
        0.08871979610892736,
        7.3100691638478645,
    ])
    .unwrap();
    let s = &r.summary;
    println!("edge penetration {:.3} um", s.max_edge_penetration_um);
    assert!(s.max_edge_penetration_um > 0.0);
    assert!(s.max_edge_penetration_um < EDGE_OVERRUN_RADII * 5.0);
    let f: Vec<f64> = r.force.iter().map(|s| s.force_nn).collect();
    assert!(f.windows(2).all(|w| w[1] >= w[0]), "{f:?}");
}
