//! Contour parametrizations against analytic shapes.

use std::f64::consts::{FRAC_PI_2, PI};

use approx::assert_relative_eq;
use oocyte_geom::contour::polyline_length;
use oocyte_geom::{ContourKind, MeshOptions, Section, arc_length_resample, oocyte, radial_profile};

/// Meridian of an ellipse with semi-axes `a` (along r) and `b` (along z), from the top pole.
fn ellipse(a: f64, b: f64, n: usize, theta_max: f64) -> Vec<[f64; 2]> {
    (0..=n)
        .map(|k| {
            let t = theta_max * k as f64 / n as f64;
            [a * t.sin(), b * t.cos()]
        })
        .collect()
}

#[test]
fn circle_gives_its_radius_at_every_angle() {
    let poly = ellipse(75.0, 75.0, 4000, PI);
    let p = radial_profile(&poly, [0.0, 0.0], 33, PI).unwrap();
    assert!(p.star_shaped);
    assert_eq!(p.theta_rad.len(), 33);
    assert_relative_eq!(p.theta_rad[16], FRAC_PI_2, epsilon = 1e-15);
    for r in &p.radius_um {
        // Chord error of 4000 segments: R (1 - cos(pi / 8000)) = 5.8e-6 um.
        assert_relative_eq!(*r, 75.0, epsilon = 1e-5);
    }
}

#[test]
fn ellipse_matches_the_polar_equation() {
    let (a, b) = (80.0, 60.0);
    let poly = ellipse(a, b, 6000, FRAC_PI_2);
    let p = radial_profile(&poly, [0.0, 0.0], 19, FRAC_PI_2).unwrap();
    for (t, r) in p.theta_rad.iter().zip(&p.radius_um) {
        let exact = 1.0 / ((t.sin() / a).powi(2) + (t.cos() / b).powi(2)).sqrt();
        assert_relative_eq!(*r, exact, epsilon = 1e-4);
    }
    assert_relative_eq!(p.radius_um[0], 60.0, epsilon = 1e-12);
    assert_relative_eq!(p.radius_um[18], 80.0, epsilon = 1e-9);
}

#[test]
fn off_centre_circle() {
    // A circle of radius 50 centred at (0, 10), seen from the origin: rho(theta) solves
    // rho^2 - 20 rho cos(theta) + 100 - 2500 = 0.
    let poly: Vec<[f64; 2]> = (0..=4000)
        .map(|k| {
            let t = PI * k as f64 / 4000.0;
            [50.0 * t.sin(), 10.0 + 50.0 * t.cos()]
        })
        .collect();
    let p = radial_profile(&poly, [0.0, 0.0], 13, PI).unwrap();
    for (t, r) in p.theta_rad.iter().zip(&p.radius_um) {
        let c = t.cos();
        let exact = 10.0 * c + (100.0 * c * c + 2400.0).sqrt();
        assert_relative_eq!(*r, exact, epsilon = 1e-4);
    }
}

/// A sphere of radius 75 with a deep dimple under a sharp indenter: the surface runs from
/// the dimple floor on the axis at z = 40 out to r = 5, up a wall leaning toward the axis
/// to (8, 72), over a lip to (12, 74), then down the sphere. Rays at polar angles between
/// 6.3 and 7.1 degrees cross it three times (floor, wall, lip).
#[test]
fn indented_surface_uses_the_farthest_crossing() {
    let mut poly = vec![[0.0, 40.0], [5.0, 40.0], [8.0, 72.0], [12.0, 74.0]];
    let t0 = (12.0f64 / 75.0).asin();
    for k in 1..=400 {
        let t = t0 + (PI - t0) * k as f64 / 400.0;
        poly.push([75.0 * t.sin(), 75.0 * t.cos()]);
    }
    let p = radial_profile(&poly, [0.0, 0.0], 181, PI).unwrap();
    assert!(!p.star_shaped);
    assert_relative_eq!(p.radius_um[0], 40.0, epsilon = 1e-12);
    // theta = 3 deg: only the floor.
    assert_relative_eq!(
        p.radius_um[3],
        40.0 / 3f64.to_radians().cos(),
        epsilon = 1e-9
    );
    // theta = 7 deg: the farthest crossing is on the lip from (8, 72) to (12, 74).
    let t = 7f64.to_radians();
    let (d, q, e) = ([t.sin(), t.cos()], [8.0, 72.0], [4.0, 2.0]);
    let cross = |a: [f64; 2], b: [f64; 2]| a[0] * b[1] - a[1] * b[0];
    let s = -cross(q, d) / cross(e, d);
    assert!((0.0..=1.0).contains(&s));
    let x = [q[0] + s * e[0], q[1] + s * e[1]];
    assert_relative_eq!(p.radius_um[7], x[0].hypot(x[1]), epsilon = 1e-9);
    // Away from the dimple the sphere is untouched.
    for r in &p.radius_um[10..] {
        assert_relative_eq!(*r, 75.0, epsilon = 2e-3);
    }
}

#[test]
fn arc_length_resampling_is_uniform_and_exact_at_the_ends() {
    let poly = ellipse(75.0, 75.0, 3000, PI);
    let l = polyline_length(&poly);
    assert_relative_eq!(l, 75.0 * PI, max_relative = 1e-6);
    let pts = arc_length_resample(&poly, 65).unwrap();
    assert_eq!(pts[0], [0.0, 75.0]);
    assert_eq!(pts[64], poly[3000]);
    for (k, p) in pts.iter().enumerate() {
        let t = PI * k as f64 / 64.0;
        assert_relative_eq!(p[0], 75.0 * t.sin(), epsilon = 1e-4);
        assert_relative_eq!(p[1], 75.0 * t.cos(), epsilon = 1e-4);
    }
    let k = ContourKind::ArcLength { n: 65 };
    assert_eq!(k.features(&poly, [0.0, 0.0]).unwrap().len(), k.len());
}

#[test]
fn mesh_outer_surface_contour() {
    let m = oocyte(75.0, 15.0, Section::Half, &MeshOptions::default()).unwrap();
    // A uniform 2% stretch of every node scales the contour by 1.02.
    let u: Vec<[f64; 2]> = m.nodes.iter().map(|x| [0.02 * x[0], 0.02 * x[1]]).collect();
    let poly = m.edge_set_polyline("outer", Some(&u)).unwrap();
    let kind = ContourKind::Radial {
        n: 64,
        theta_max_rad: PI,
    };
    let f = kind.features(&poly, [0.0, 0.0]).unwrap();
    assert_eq!(f.len(), 64);
    // The polyline through the surface nodes (spacing up to half the far size) cuts the
    // circle's chords: sagitta (s / 2)^2 / (2 R) with s = far / 2, about 0.08 % of R for
    // the balanced mesh (far size 12 um).
    let s = 0.5 * MeshOptions::default().size_far_um;
    let sagitta = 0.25 * s * s / (2.0 * 75.0);
    for r in f {
        assert!(r <= 76.5 * (1.0 + 1e-12), "{r}");
        assert!(r >= 76.5 * (1.0 - 1.02 * sagitta / 75.0), "{r}");
    }
    let inner = m.edge_set_polyline("interface", None).unwrap();
    let p = radial_profile(&inner, [0.0, 0.0], 10, PI).unwrap();
    // Same chords on the interface (node spacing scaled by 60 / 75): within 0.05 um.
    let c = s * 60.0 / 75.0;
    let sagitta_i = c * c / (8.0 * 60.0);
    assert!(sagitta_i < 0.05);
    assert!(
        p.radius_um
            .iter()
            .all(|r| *r <= 60.0 + 1e-9 && *r >= 60.0 - 1.02 * sagitta_i),
        "{:?}",
        p.radius_um
    );
}

#[test]
fn contour_errors() {
    let e = radial_profile(&[[0.0, 1.0]], [0.0, 0.0], 10, PI).unwrap_err();
    assert_eq!(
        e.to_string(),
        "contour: a polyline needs at least 2 points, got 1"
    );
    let quarter = ellipse(10.0, 10.0, 100, FRAC_PI_2);
    let e = radial_profile(&quarter, [0.0, 0.0], 10, PI).unwrap_err();
    assert!(
        e.to_string()
            .starts_with("contour: the ray at theta = 1.745329 rad"),
        "{e}"
    );
    let e = radial_profile(&[[0.0, 1.0], [f64::NAN, 0.0]], [0.0, 0.0], 10, PI).unwrap_err();
    assert_eq!(e.to_string(), "contour: point 1 is not finite: [NaN, 0.0]");
    let e = arc_length_resample(&[[1.0, 1.0], [1.0, 1.0]], 5).unwrap_err();
    assert_eq!(e.to_string(), "contour: the polyline has zero length");
    let e = radial_profile(&quarter, [0.0, 0.0], 1, PI).unwrap_err();
    assert_eq!(e.to_string(), "contour: need at least 2 angles, got 1");
}
