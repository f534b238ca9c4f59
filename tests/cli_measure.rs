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

/// The ring's centre and outer radius, px.
const RING: (f64, f64, f64) = (120.3, 110.6, 90.0);

/// A blurred-edge ring: background 200, zona 110 between radii 70 and 90 px, cytoplasm 150,
/// centred at (120.3, 110.6) in a 240 x 230 image (4 x 4 supersampled edges).
fn ring(path: &Path) {
    pressed_ring(path, 0.0);
}

/// [`ring`] pressed `depth` px by a flat punch from the image's top: everything above the
/// line `depth` px below the top pole is background.
fn pressed_ring(path: &Path, depth: f64) {
    let (cx, cy, ro) = RING;
    let ri = 70.0;
    let img = ImageBuffer::from_fn(240, 230, |x, y| {
        let mut s = 0.0f64;
        for j in 0..4 {
            for i in 0..4 {
                let px = x as f64 + (i as f64 + 0.5) / 4.0 - 0.5;
                let py = y as f64 + (j as f64 + 0.5) / 4.0 - 0.5;
                let d = (px - cx).hypot(py - cy);
                s += if d > ro || py < cy - ro + depth {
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

/// `--deformed IMAGE@TIME --out DIR` writes the pressed cell's outline as the contour file
/// `oocyte calibrate --contours DIR` reads: about the free cell's centre, in um, z toward
/// the image's top, from the top pole; flat at the punch and round beyond its edge, within
/// a pixel of the drawn outline.
#[test]
fn writes_the_outline_of_a_pressed_cell_as_a_contour_file() {
    let dir = tempfile::tempdir().unwrap();
    let (free, pressed) = (dir.path().join("free.png"), dir.path().join("pressed.png"));
    let depth = 14.0;
    ring(&free);
    pressed_ring(&pressed, depth);
    let out = dir.path().join("contours");
    let pressed_arg = format!("{}@10", pressed.display());
    let args = [
        "measure",
        free.to_str().unwrap(),
        "--pixel-size-um",
        "0.5",
        "--deformed",
        &pressed_arg,
        "--out",
        out.to_str().unwrap(),
    ];
    let o = oocyte(&args);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let contours = calib::experiment::read_contours(&out).unwrap();
    assert_eq!(contours.len(), 1);
    let c = &contours[0];
    assert_eq!((c.name.as_str(), c.time_s), ("outer", 10.0));
    let ro = RING.2;
    let top = ro - depth;
    let corner = (top / ro).acos();
    let mut worst: f64 = 0.0;
    for [r, z] in &c.points {
        let (r, z) = (r / 0.5, z / 0.5); // px
        let theta = r.atan2(z);
        if (theta - corner).abs() < 4f64.to_radians() {
            continue; // the blurred corner of the cut
        }
        let exact = if theta < corner {
            top / theta.cos()
        } else {
            ro
        };
        worst = worst.max((r.hypot(z) - exact).abs());
    }
    assert!(worst < 1.0, "outline off by {worst} px");
    assert!(
        (c.points[0][1] / 0.5 - top).abs() < 1.0,
        "{:?}",
        c.points[0]
    );
    // a time that is not one, and --deformed without --out: one line, nothing written
    for (bad, expect) in [
        (
            vec!["--deformed", "pressed.png@soon", "--out", "x"],
            "not a number",
        ),
        (vec!["--deformed", &pressed_arg], "needs --out"),
        (vec!["--out", "x"], "only used with --deformed"),
    ] {
        let mut a = vec!["measure", free.to_str().unwrap(), "--pixel-size-um", "0.5"];
        a.extend(bad.iter().copied());
        let o = oocyte(&a);
        assert!(!o.status.success());
        let err = String::from_utf8(o.stderr).unwrap();
        assert_eq!(err.lines().count(), 1, "{err}");
        assert!(err.contains(expect), "{err}");
    }
    assert!(!Path::new("x").exists());
}
