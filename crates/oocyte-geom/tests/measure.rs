//! Image measurement on synthetic bright-field images made here (seeded).

mod common;

use common::{Scene, to_u8, to_u16};
use image::{ImageBuffer, Luma};
use oocyte_geom::measure::{MeasureOptions, measure_gray};
use oocyte_geom::measure_image;

fn check(scene: &Scene, m: &oocyte_geom::Measurement) {
    let r_in = scene.r_in.unwrap();
    let eo = m.outer_radius_px - scene.r_out;
    let ei = m.inner_radius_px - r_in;
    let et = (m.outer_radius_px - m.inner_radius_px) - (scene.r_out - r_in);
    let ec = (m.center_px[0] - scene.center[0]).hypot(m.center_px[1] - scene.center[1]);
    eprintln!(
        "outer {eo:+.3} inner {ei:+.3} thickness {et:+.3} centre {ec:.3} px, rms {:.3}",
        m.rms_residual_px
    );
    assert!(eo.abs() < 0.5, "outer radius off by {eo} px");
    assert!(ei.abs() < 0.5, "inner radius off by {ei} px");
    assert!(et.abs() < 1.0, "thickness off by {et} px");
    assert!(ec < 0.5, "centre off by {ec} px");
    assert!(m.rms_residual_px < 1.0);
}

#[test]
fn clean_ring() {
    let s = Scene::default();
    let m = measure_gray(&s.render(), 0.68, &MeasureOptions::default()).unwrap();
    check(&s, &m);
    approx::assert_relative_eq!(m.outer_radius_um, 0.68 * m.outer_radius_px);
    approx::assert_relative_eq!(
        m.zona_thickness_um,
        m.outer_radius_um - m.inner_radius_um,
        max_relative = 1e-12
    );
}

#[test]
fn noise_gradient_pipette_polar_body_and_debris() {
    for seed in [1, 2, 3] {
        let s = Scene {
            seed,
            ..Scene::realistic()
        };
        let m = measure_gray(&s.render(), 0.68, &MeasureOptions::default()).unwrap();
        check(&s, &m);
    }
}

#[test]
fn pipette_at_the_far_pole_and_inverted_contrast() {
    // Holding pipette below the cell, as for the indentation set-up.
    let s = Scene {
        pipette_at_bottom: true,
        ..Scene::realistic()
    };
    let m = measure_gray(&s.render(), 0.68, &MeasureOptions::default()).unwrap();
    check(&s, &m);
    // A bright zona on a dark background (dark-field-like contrast).
    let s = Scene {
        background: 0.2,
        zona: 0.75,
        cytoplasm: 0.45,
        ..Scene::realistic()
    };
    let m = measure_gray(&s.render(), 0.68, &MeasureOptions::default()).unwrap();
    check(&s, &m);
}

#[test]
fn off_centre_cell_with_thin_zona() {
    let s = Scene {
        size: [400, 300],
        center: [230.7, 141.2],
        r_out: 96.0,
        r_in: Some(84.5),
        ..Scene::realistic()
    };
    let m = measure_gray(&s.render(), 0.78, &MeasureOptions::default()).unwrap();
    check(&s, &m);
}

#[test]
fn sixteen_bit_png_and_eight_bit_tiff_files() {
    let dir = tempfile::tempdir().unwrap();
    let s = Scene::realistic();
    let img = s.render();
    let p16 = dir.path().join("cell16.png");
    to_u16(&img).save(&p16).unwrap();
    let m = measure_image(&p16, 0.68).unwrap();
    check(&s, &m);
    let p8 = dir.path().join("cell8.tif");
    to_u8(&img).save(&p8).unwrap();
    let m = measure_image(&p8, 0.68).unwrap();
    check(&s, &m);
    assert_eq!(m.image_size_px, [320, 320]);
    let json = serde_json::to_value(&m).unwrap();
    for k in [
        "outer_radius_um",
        "inner_radius_um",
        "zona_thickness_um",
        "center_px",
        "rms_residual_px",
    ] {
        assert!(json.get(k).is_some(), "{k}");
    }
}

#[test]
fn bad_images_get_clear_errors() {
    let o = MeasureOptions::default();
    let empty: ImageBuffer<Luma<f32>, Vec<f32>> = ImageBuffer::new(0, 0);
    assert_eq!(
        measure_gray(&empty, 1.0, &o).unwrap_err().to_string(),
        "image measurement failed: the image is empty (0 x 0 pixels)"
    );
    let uniform: ImageBuffer<Luma<f32>, Vec<f32>> = ImageBuffer::from_pixel(200, 200, Luma([0.5]));
    let e = measure_gray(&uniform, 1.0, &o).unwrap_err().to_string();
    assert!(
        e.starts_with("image measurement failed: the image is uniform"),
        "{e}"
    );
    // Pure noise: edges everywhere, no ring.
    let mut rng = common::Rng(5);
    let noise: ImageBuffer<Luma<f32>, Vec<f32>> =
        ImageBuffer::from_fn(200, 200, |_, _| Luma([(0.5 + 0.1 * rng.normal()) as f32]));
    let e = measure_gray(&noise, 1.0, &o).unwrap_err().to_string();
    assert!(e.starts_with("image measurement failed: "), "{e}");
    // A plain disk: one circle, no zona.
    let disk = Scene {
        r_in: None,
        ..Scene::default()
    };
    let e = measure_gray(&disk.render(), 1.0, &o)
        .unwrap_err()
        .to_string();
    assert!(e.contains("no second concentric circle"), "{e}");
    let e = measure_gray(&Scene::default().render(), -1.0, &o)
        .unwrap_err()
        .to_string();
    assert_eq!(e, "`pixel_size_um` = -1 is out of range: must be > 0");
    let dir = tempfile::tempdir().unwrap();
    let e = measure_image(&dir.path().join("nope.png"), 1.0)
        .unwrap_err()
        .to_string();
    assert!(
        e.starts_with("cannot read `") && e.ends_with("nope.png`: no such file"),
        "{e}"
    );
    let fake = dir.path().join("fake.png");
    std::fs::write(&fake, b"not an image").unwrap();
    let e = measure_image(&fake, 1.0).unwrap_err().to_string();
    assert!(e.starts_with("cannot decode image `"), "{e}");
}

#[test]
fn contour_of_a_flat_indented_cell() {
    use oocyte_geom::measure::{ContourOptions, ProfileSide, extract_contour};
    use oocyte_geom::radial_profile;
    let px = 0.68;
    // Free cell first: centre and radius.
    let free = Scene::realistic();
    let m = measure_gray(&free.render(), px, &MeasureOptions::default()).unwrap();
    // The same cell flattened by a punch 15 px deep.
    let depth = 15.0;
    let s = Scene {
        flat_indent_px: Some(depth),
        ..Scene::realistic()
    };
    let img = s.render();
    for side in [ProfileSide::Right, ProfileSide::Mean] {
        let o = ContourOptions {
            side,
            ..ContourOptions::default()
        };
        let poly = extract_contour(&img, m.center_px, m.outer_radius_px, px, &o).unwrap();
        assert_eq!(poly.len(), 181);
        assert_eq!(poly[0][0], 0.0);
        let p = radial_profile(&poly, [0.0, 0.0], 181, std::f64::consts::PI).unwrap();
        let top = s.r_out - depth;
        let corner = (top / s.r_out).acos();
        let mut worst: f64 = 0.0;
        for (t, r) in p.theta_rad.iter().zip(&p.radius_um) {
            if (t - corner).abs() < 4f64.to_radians() {
                continue; // the blurred corner of the cut
            }
            let exact = if *t < corner { top / t.cos() } else { s.r_out };
            worst = worst.max((r / px - exact).abs());
        }
        eprintln!("{side:?}: worst contour error {worst:.3} px");
        assert!(worst < 1.0, "{side:?}: contour off by {worst} px");
    }
    // A wrong hint is reported, not guessed.
    let e = extract_contour(&img, m.center_px, 20.0, px, &ContourOptions::default()).unwrap_err();
    assert!(
        e.to_string().contains("the outline was found on only"),
        "{e}"
    );
}
