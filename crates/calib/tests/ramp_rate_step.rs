//! The ramp's time step is capped against the fastest detachment rate
//! (`[solver] ramp_rate_step`, default 4 with the exponential network update, 0.5 with the
//! split one). Corner `g_zs 0.2, g_zd 0.05, k_z 2, kappa_z
//! 200, g_c 1, k_c 10` of the default space, fast mesh, 10 um at 1 um/s, 1 s hold, samples
//! every 0.5 s. Reference: the same scene stepped every 0.0125 s (`k_c dt` = 0.125, 880
//! steps), force at the ramp end 37.169 nN. With the split update uncapped (`k_c dt` = 5)
//! the run is 15.7 % low there (31.317 nN) and 33 % low at 1.5 um; with its default cap
//! 0.26 % (37.073 nN).

use std::path::Path;

use calib::{Scene, SimulationOptions, simulate};

mod common;
use common::oocyte_scene;

/// The corner, flat indenter, 1 s hold, with `solver_line` in `[solver]`.
fn scene_text(solver_line: &str) -> String {
    let corner = [0.2, 0.05, 2.0, 200.0, 1.0, 10.0];
    format!(
        "{}[solver]\ncontact = \"lagrange\"\n{solver_line}\n",
        oocyte_scene(corner, "kind = \"flat\"", 1.0)
    )
}

/// Force at the end of the ramp (t = 10 s), nN, and the number of steps.
fn ramp_end_force(solver_line: &str) -> (f64, usize) {
    let text = scene_text(solver_line);
    let scene = Scene::from_toml_str(&text, Path::new("fast_cytoplasm.toml")).unwrap();
    let r = simulate(&scene, &SimulationOptions::default()).unwrap();
    let f = r
        .force
        .iter()
        .find(|s| (s.time_s - 10.0).abs() < 1e-9)
        .unwrap()
        .force_nn;
    // samples stay every 0.5 s whatever the steps
    assert_eq!(r.force.len(), 23);
    (f, r.summary.steps)
}

#[test]
fn the_split_updates_capped_ramp_matches_a_finely_stepped_reference() {
    const REFERENCE: f64 = 37.169;
    let (capped, steps) = ramp_end_force("network_update = \"split\"");
    let (uncapped, steps_uncapped) =
        ramp_end_force("network_update = \"split\"\nramp_rate_step = 100.0");
    let err = |f: f64| (f - REFERENCE) / REFERENCE;
    println!(
        "capped {capped:.3} nN ({:.2e}, {steps} steps), uncapped {uncapped:.3} nN ({:.2e}, \
         {steps_uncapped} steps)",
        err(capped),
        err(uncapped)
    );
    assert!(err(capped).abs() < 0.01, "{capped}");
    assert!(err(uncapped) < -0.1, "{uncapped}");
    // 0.05 s steps through the 10 s ramp, then the uncapped hold
    assert!(steps >= 200, "{steps}");
    assert!(steps_uncapped < 40, "{steps_uncapped}");
}

/// `network_update = "exponential"` (the default) needs no cap there: uncapped (33 steps),
/// the ramp-end force is within 0.2 % of the reference (37.143 nN, -0.07 %; the split's is
/// 15.7 % low), and with its default cap (4: steps of 0.4 s, 51 steps) within 0.05 %
/// (37.160 nN), as with a cap of 0.5.
#[test]
fn the_exponential_update_needs_no_cap_at_the_corner() {
    const REFERENCE: f64 = 37.169;
    let err = |f: f64| (f - REFERENCE) / REFERENCE;
    let (uncapped, steps) =
        ramp_end_force("network_update = \"exponential\"\nramp_rate_step = 100.0");
    println!(
        "uncapped {uncapped:.3} nN ({:.2e}, {steps} steps)",
        err(uncapped)
    );
    assert!(err(uncapped).abs() < 2e-3, "{uncapped}");
    assert!(steps < 40, "{steps}");
    let (default, default_steps) = ramp_end_force("");
    let (capped, capped_steps) =
        ramp_end_force("network_update = \"exponential\"\nramp_rate_step = 4.0");
    println!(
        "default {default:.3} nN ({:.2e}, {default_steps} steps)",
        err(default)
    );
    assert_eq!((default, default_steps), (capped, capped_steps));
    assert!(err(default).abs() < 5e-4, "{default}");
    let (tight, _) = ramp_end_force("network_update = \"exponential\"\nramp_rate_step = 0.5");
    assert!(err(tight).abs() < 5e-4, "{tight}");
}

#[test]
fn an_out_of_range_cap_is_refused_by_name() {
    for bad in ["0.0", "-1.0", "1000.0", "nan"] {
        let text = scene_text(&format!("ramp_rate_step = {bad}"));
        let e = Scene::from_toml_str(&text, Path::new("bad.toml")).unwrap_err();
        let msg = e.to_string();
        assert!(msg.contains("solver.ramp_rate_step"), "{msg}");
    }
}
