//! Deformed contours of an experiment's main curve: the files `contour_<name>_t<time>.csv`
//! (header `r_um,z_um`, one point per row from the top pole along the surface, in the frame
//! of the model: the cell's centre at the origin, z along the indenter's axis, time in s
//! since contact), exactly what `oocyte simulate` writes. The network reads each one as the
//! radial profile the training set recorded ([`crate::dataset::contour_profile`]).

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::error::ExperimentError;

/// One contour of an experiment: `name` (`outer`, `interface`) at `time_s` (s since contact).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ObservedContour {
    /// `outer` or `interface`.
    pub name: String,
    /// Time since contact, s.
    pub time_s: f64,
    /// (r, z) points, um, from the top pole along the surface.
    pub points: Vec<[f64; 2]>,
    /// The file it was read from.
    pub path: PathBuf,
}

/// The file name of contour `name` at `time_s`: `contour_<name>_t<time>.csv`, the time as
/// Rust prints an f64 with `m` for a minus (what `oocyte simulate` writes and
/// [`contour_file_key`] reads).
///
/// ```
/// use calib::experiment::contour_file_name;
/// assert_eq!(contour_file_name("outer", 40.0), "contour_outer_t40.csv");
/// assert_eq!(contour_file_name("interface", -0.5), "contour_interface_tm0.5.csv");
/// ```
pub fn contour_file_name(name: &str, time_s: f64) -> String {
    format!("contour_{name}_t{}.csv", file_time(time_s))
}

/// The text of a contour file: the header `r_um,z_um`, then one `r,z` row per point (um),
/// as `oocyte simulate` and `oocyte measure --deformed` write them and [`read_contours`]
/// reads them.
///
/// ```
/// use calib::experiment::contour_csv;
/// assert_eq!(contour_csv(&[[0.0, 75.0], [75.0, 0.5]]), "r_um,z_um\n0,75\n75,0.5\n");
/// ```
pub fn contour_csv(points: &[[f64; 2]]) -> String {
    let mut s = String::from("r_um,z_um\n");
    for p in points {
        s.push_str(&format!("{},{}\n", p[0], p[1]));
    }
    s
}

/// A time in a file name: as Rust prints an f64, with `m` for a minus.
pub(crate) fn file_time(t: f64) -> String {
    format!("{t}").replace('-', "m")
}

/// The name and time of a contour file name `contour_<name>_t<time>.csv` (a negative time
/// written with `m` for the minus, as `oocyte simulate` writes it); None for another name.
///
/// ```
/// use calib::experiment::contour_file_key;
/// assert_eq!(contour_file_key("contour_outer_t40.csv"), Some(("outer".to_string(), 40.0)));
/// assert_eq!(contour_file_key("contour_interface_t12.5.csv"), Some(("interface".to_string(), 12.5)));
/// assert_eq!(contour_file_key("force.csv"), None);
/// ```
pub fn contour_file_key(file_name: &str) -> Option<(String, f64)> {
    let stem = file_name.strip_prefix("contour_")?.strip_suffix(".csv")?;
    let (name, time) = stem.rsplit_once("_t")?;
    let t: f64 = time.replace('m', "-").parse().ok()?;
    (!name.is_empty() && t.is_finite()).then(|| (name.to_string(), t))
}

/// Reads every `contour_<name>_t<time>.csv` of `dir`, sorted by name and time. A folder
/// without one, a file that is not `r_um,z_um` rows of finite numbers, or a contour of fewer
/// than 3 points is an error naming the file.
pub fn read_contours(dir: &Path) -> Result<Vec<ObservedContour>, ExperimentError> {
    let bad = |path: &Path, message: String| ExperimentError::Contour {
        path: path.to_path_buf(),
        message,
    };
    let entries = std::fs::read_dir(dir).map_err(|source| ExperimentError::Read {
        path: dir.to_path_buf(),
        source,
    })?;
    let mut out = Vec::new();
    for entry in entries {
        let entry = entry.map_err(|source| ExperimentError::Read {
            path: dir.to_path_buf(),
            source,
        })?;
        let path = entry.path();
        let Some((name, time_s)) = path
            .file_name()
            .and_then(|n| n.to_str())
            .and_then(contour_file_key)
        else {
            continue;
        };
        let text = std::fs::read_to_string(&path).map_err(|source| ExperimentError::Read {
            path: path.clone(),
            source,
        })?;
        let mut lines = text
            .lines()
            .enumerate()
            .filter(|(_, l)| !l.trim().is_empty() && !l.trim_start().starts_with('#'));
        match lines.next() {
            Some((_, h)) if h.trim().replace(' ', "") == "r_um,z_um" => {}
            other => {
                return Err(bad(
                    &path,
                    format!(
                        "header is `{}`: expected `r_um,z_um` (the contour files `oocyte simulate` writes)",
                        other.map_or("", |(_, h)| h.trim())
                    ),
                ));
            }
        }
        let mut points = Vec::new();
        for (i, line) in lines {
            let cells: Vec<&str> = line.split(',').map(str::trim).collect();
            let parsed: Option<Vec<f64>> = (cells.len() == 2)
                .then(|| cells.iter().map(|c| c.parse::<f64>().ok()).collect())
                .flatten();
            match parsed.as_deref() {
                Some(&[r, z]) if r.is_finite() && z.is_finite() => points.push([r, z]),
                _ => {
                    return Err(bad(
                        &path,
                        format!(
                            "line {}: `{line}` is not two finite numbers r_um,z_um",
                            i + 1
                        ),
                    ));
                }
            }
        }
        if points.len() < 3 {
            return Err(bad(
                &path,
                format!("{} points: a contour needs at least 3", points.len()),
            ));
        }
        out.push(ObservedContour {
            name,
            time_s,
            points,
            path,
        });
    }
    if out.is_empty() {
        return Err(bad(
            dir,
            "no contour_<name>_t<time>.csv file: give the folder `oocyte simulate` wrote, or the contours in that format".into(),
        ));
    }
    out.sort_by(|a, b| a.name.cmp(&b.name).then(a.time_s.total_cmp(&b.time_s)));
    Ok(out)
}

/// What [`trace_contours`] returns: the free cell's measurement and, per deformed image,
/// a contour file's name and text.
pub type TracedContours = (oocyte_geom::Measurement, Vec<(String, String)>);

/// Traces the outer outline of each deformed image about the free cell of `free` (measured
/// with [`oocyte_geom::measure_image`]; the outline by
/// [`oocyte_geom::measure::extract_contour`], both halves averaged), in the model's frame:
/// r and z in um from the free cell's centre, z toward the image's top (the indenter's
/// side), from the top pole. `deformed` gives each image with its time since contact (s).
/// Returns the free cell's measurement and, per image, the contour file's name
/// ([`contour_file_name`] of `outer`) and text ([`contour_csv`]), in the order given:
/// what `oocyte measure --deformed` writes. Every image is read before anything is
/// returned; an `Err` names the image that failed.
pub fn trace_contours(
    free: &Path,
    pixel_size_um: f64,
    deformed: &[(PathBuf, f64)],
) -> Result<TracedContours, (PathBuf, oocyte_geom::GeomError)> {
    use oocyte_geom::measure::{ContourOptions, ProfileSide, extract_contour, load_gray};
    let m = oocyte_geom::measure_image(free, pixel_size_um).map_err(|e| (free.to_path_buf(), e))?;
    let options = ContourOptions {
        side: ProfileSide::Mean,
        ..ContourOptions::default()
    };
    let mut files = Vec::new();
    for (path, t) in deformed {
        let err = |e| (path.clone(), e);
        let gray = load_gray(path).map_err(err)?;
        let points = extract_contour(
            &gray,
            m.center_px,
            m.outer_radius_px,
            pixel_size_um,
            &options,
        )
        .map_err(err)?;
        files.push((contour_file_name("outer", *t), contour_csv(&points)));
    }
    Ok((m, files))
}
