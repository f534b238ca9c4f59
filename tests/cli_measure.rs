//! `oocyte measure`: JSON on stdout for a synthetic ring image, one-line errors otherwise.

use std::path::Path;
use std::process::Command;

use calib::oocyte_geom::image::{ImageBuffer, Luma};

fn oocyte(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_oocyte"))
        .args(args)
        .output()
        .expect("run oocyte")
}

/// A blurred-edge ring: background 200, zona 110 between radii 70 and 90 px, cytoplasm 150,
/// centred at (120.3, 110.6) in a 240 x 230 image (4 x 4 supersampled edges).
fn ring(path: &Path) {
    let (cx, cy, ro, ri) = (120.3f64, 110.6f64, 90.0f64, 70.0f64);
    let img = ImageBuffer::from_fn(240, 230, |x, y| {
        let mut s = 0.0f64;
        for j in 0..4 {
            for i in 0..4 {
                let px = x as f64 + (i as f64 + 0.5) / 4.0 - 0.5;
                let py = y as f64 + (j as f64 + 0.5) / 4.0 - 0.5;
                let d = (px - cx).hypot(py - cy);
                s += if d > ro {
                    200.0
                } else if d > ri {
                    110.0
                } else {
                    150.0
                };
            }
        }
        Luma([(s / 16.0).round() as u8])
    });
    img.save(path).unwrap();
}

fn number(json: &str, key: &str) -> f64 {
    let at = json
        .find(&format!("\"{key}\""))
        .unwrap_or_else(|| panic!("no {key} in {json}"));
    let rest = &json[at + key.len() + 3..];
    let end = rest.find([',', '\n', '}']).unwrap();
    rest[..end].trim().parse().unwrap()
}

#[test]
fn prints_the_measurement_as_json() {
    let dir = tempfile::tempdir().unwrap();
    let img = dir.path().join("cell.png");
    ring(&img);
    let o = oocyte(&["measure", img.to_str().unwrap(), "--pixel-size-um", "0.5"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let out = String::from_utf8(o.stdout).unwrap();
    assert!(
        (number(&out, "outer_radius_um") - 45.0).abs() < 0.25,
        "{out}"
    );
    assert!(
        (number(&out, "inner_radius_um") - 35.0).abs() < 0.25,
        "{out}"
    );
    assert!(
        (number(&out, "zona_thickness_um") - 10.0).abs() < 0.5,
        "{out}"
    );
    assert!(number(&out, "rms_residual_px") < 1.0, "{out}");
    assert!(out.contains("\"center_px\""), "{out}");
}

#[test]
fn bad_input_gives_a_one_line_error() {
    let dir = tempfile::tempdir().unwrap();
    let missing = dir.path().join("missing.png");
    let o = oocyte(&[
        "measure",
        missing.to_str().unwrap(),
        "--pixel-size-um",
        "0.5",
    ]);
    assert!(!o.status.success());
    let err = String::from_utf8(o.stderr).unwrap();
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(
        err.starts_with("error: ") && err.contains("no such file"),
        "{err}"
    );

    let flat = dir.path().join("flat.png");
    ImageBuffer::from_pixel(100, 100, Luma([128u8]))
        .save(&flat)
        .unwrap();
    let o = oocyte(&["measure", flat.to_str().unwrap(), "--pixel-size-um", "0.5"]);
    assert!(!o.status.success());
    let err = String::from_utf8(o.stderr).unwrap();
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(err.contains("the image is uniform"), "{err}");

    let img = dir.path().join("cell.png");
    ring(&img);
    let o = oocyte(&["measure", img.to_str().unwrap(), "--pixel-size-um", "-1"]);
    assert!(!o.status.success());
    let err = String::from_utf8(o.stderr).unwrap();
    assert!(
        err.contains("`pixel_size_um` = -1 is out of range"),
        "{err}"
    );
}
