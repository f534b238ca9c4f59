//! Contours of an experiment (`calib::experiment::read_contours`) read back exactly what
//! `calib::simulate` writes, and the radial profile a set records of them
//! (`calib::dataset::contour_profile`) is the analytic one of a circle, whole or half.

use calib::dataset::{CONTOUR_RAYS, contour_profile};
use calib::experiment::{contour_file_key, read_contours};
use calib::surrogate::ContourSampling;
use calib::{Scene, SimulationOptions, simulate};

/// `n + 1` points of a circle of radius `r` from the top pole to the polar angle `end`.
fn arc(r: f64, end: f64, n: usize) -> Vec<[f64; 2]> {
    (0..=n)
        .map(|k| {
            let t = end * k as f64 / n as f64;
            [r * t.sin(), r * t.cos()]
        })
        .collect()
}

#[test]
fn the_profile_of_a_circle_is_its_radius_whole_or_half() {
    for end in [std::f64::consts::PI, std::f64::consts::FRAC_PI_2] {
        let p = contour_profile(&arc(40.0, end, 400), ContourSampling::Radial).unwrap();
        assert_eq!(p.len(), CONTOUR_RAYS);
        // chords of a 400-segment arc: at most r (1 - cos(pi / 800)) = 3.1e-4 um inside
        for v in &p {
            assert!(v <= &(40.0 + 1e-9) && *v > 40.0 - 4e-4, "{v}");
        }
    }
    // a contour that ends well before the equator spans only its own angles: the profile of
    // an arc to 1 rad is still the radius, not a miss
    let p = contour_profile(&arc(40.0, 1.0, 200), ContourSampling::Radial).unwrap();
    assert!(p.iter().all(|v| (v - 40.0).abs() < 1e-3));
    // arc length: 64 (r, z) points at equal angles along the half circle, ends exact
    let q = contour_profile(
        &arc(40.0, std::f64::consts::PI, 400),
        ContourSampling::ArcLength,
    )
    .unwrap();
    assert_eq!(q.len(), 2 * CONTOUR_RAYS);
    assert_eq!((q[0], q[1]), (0.0, 40.0));
    for (k, p) in q.chunks_exact(2).enumerate() {
        let t = std::f64::consts::PI * k as f64 / (CONTOUR_RAYS - 1) as f64;
        assert!((p[0] - 40.0 * t.sin()).abs() < 1e-3 && (p[1] - 40.0 * t.cos()).abs() < 1e-3);
    }
}

/// A sphere pressed to the depth of its radius: its top passes the initial centre, which the
/// rays cannot read; the arc-length sampling can.
#[test]
fn a_top_pressed_past_the_centre_needs_the_arc_length_sampling() {
    // a circle of radius 40 centred 45 um below the origin: its top pole at z = -5, below
    // the origin, so the ray at 0 from the origin misses it
    let pts: Vec<[f64; 2]> = arc(40.0, std::f64::consts::PI, 200)
        .into_iter()
        .map(|[r, z]| [r, z - 45.0])
        .collect();
    let e = contour_profile(&pts, ContourSampling::Radial).unwrap_err();
    assert!(e.to_string().contains("misses"), "{e}");
    let q = contour_profile(&pts, ContourSampling::ArcLength).unwrap();
    assert_eq!((q[0], q[1]), (0.0, -5.0));
}

#[test]
fn contour_files_read_back_what_simulate_wrote() {
    let mut scene = Scene::from_file(
        &std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../../examples/scenes/oocyte_flat.toml"),
    )
    .unwrap();
    scene.mesh.preset = Some("fast".into());
    scene.protocol.hold_s = 1.0;
    scene.output.contours_at_s = vec![5.0, 10.5];
    let result = simulate(&scene, &SimulationOptions::default()).unwrap();
    let dir = tempfile::tempdir().unwrap();
    result.write(dir.path()).unwrap();
    let read = read_contours(dir.path()).unwrap();
    let mut want: Vec<_> = result.contours.iter().collect();
    want.sort_by(|a, b| a.name.cmp(&b.name).then(a.time_s.total_cmp(&b.time_s)));
    assert_eq!(read.len(), 4);
    for (r, w) in read.iter().zip(want) {
        assert_eq!((r.name.as_str(), r.time_s), (w.name.as_str(), w.time_s));
        // the file's decimal text is the shortest round-trip form of each f64
        assert_eq!(r.points, w.points);
        let file = r.path.file_name().unwrap().to_str().unwrap();
        assert_eq!(contour_file_key(file), Some((w.name.clone(), w.time_s)));
    }
}

#[test]
fn bad_contour_folders_are_refused_with_the_file_named() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let err = read_contours(d).unwrap_err().to_string();
    assert!(err.contains("no contour_<name>_t<time>.csv"), "{err}");
    std::fs::write(d.join("contour_outer_t10.csv"), "x,y\n1,2\n").unwrap();
    let err = read_contours(d).unwrap_err().to_string();
    assert!(
        err.contains("contour_outer_t10.csv") && err.contains("r_um,z_um"),
        "{err}"
    );
    std::fs::write(
        d.join("contour_outer_t10.csv"),
        "r_um,z_um\n0,75\n1,NaN\n2,74\n",
    )
    .unwrap();
    let err = read_contours(d).unwrap_err().to_string();
    assert!(err.contains("line 3") && err.contains("finite"), "{err}");
    std::fs::write(d.join("contour_outer_t10.csv"), "r_um,z_um\n0,75\n1,74.9\n").unwrap();
    let err = read_contours(d).unwrap_err().to_string();
    assert!(err.contains("at least 3"), "{err}");
    std::fs::write(
        d.join("contour_outer_t10.csv"),
        "r_um,z_um\n0,75\n1,74.9\n2,74.8\n",
    )
    .unwrap();
    std::fs::write(d.join("notes.csv"), "anything").unwrap();
    let ok = read_contours(d).unwrap();
    assert_eq!(ok.len(), 1);
    assert_eq!((ok[0].name.as_str(), ok[0].time_s), ("outer", 10.0));
}

/// A contour traced from an image has its poles a little off the axis: the radial profile
/// puts them back, so the rays at 0 and pi still read it (the noisy circle's profile stays
/// within the noise of its radius).
#[test]
fn poles_off_the_axis_are_put_back_on_it() {
    let mut pts = arc(40.0, std::f64::consts::PI, 400);
    pts[0][0] = 0.3;
    if let Some(last) = pts.last_mut() {
        last[0] = -0.2;
    }
    let p = contour_profile(&pts, ContourSampling::Radial).unwrap();
    assert!(p.iter().all(|v| (v - 40.0).abs() < 1e-3), "{p:?}");
    // a half model's last point a little below its plane
    let mut half = arc(40.0, std::f64::consts::FRAC_PI_2, 400);
    if let Some(last) = half.last_mut() {
        last[1] = -0.2;
    }
    let p = contour_profile(&half, ContourSampling::Radial).unwrap();
    assert!(p.iter().all(|v| (v - 40.0).abs() < 1e-3), "{p:?}");
}
