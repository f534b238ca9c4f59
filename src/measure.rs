//! `oocyte measure IMAGE --pixel-size-um P [--deformed IMAGE@TIME_S ... --out DIR]`.

use std::path::{Path, PathBuf};

use calib::experiment::trace_contours;
use calib::files::{create_dir, write_atomic};
use calib::oocyte_geom::GeomError;

use crate::CliError;

/// A geometry error of `file` as the CLI prints it (a file error already names the file).
fn geom_err(file: &Path) -> impl Fn(GeomError) -> CliError + '_ {
    move |source| match source {
        e @ GeomError::Io { .. } => CliError::Usage(e.to_string()),
        source => CliError::Measure {
            file: file.to_path_buf(),
            source,
        },
    }
}

/// `IMAGE@TIME_S`: the image and its time since contact (s, finite, >= 0).
fn deformed_arg(arg: &str) -> Result<(PathBuf, f64), CliError> {
    let bad = |why: &str| {
        CliError::Usage(format!(
            "--deformed {arg}: {why} (give IMAGE@TIME_S, the time since contact in s, e.g. pressed.png@10)"
        ))
    };
    let (path, time) = arg.rsplit_once('@').ok_or_else(|| bad("no @TIME_S"))?;
    let t: f64 = time
        .trim()
        .parse()
        .map_err(|_| bad("the time is not a number"))?;
    if !(t.is_finite() && t >= 0.0) || path.is_empty() {
        return Err(bad("the time must be finite and >= 0, the image named"));
    }
    Ok((PathBuf::from(path), t))
}

/// Measures `image` (the free cell) and prints the measurement as JSON; with `deformed`,
/// traces the outer outline of each deformed image about the free cell's centre and writes
/// it to `out/contour_outer_t<time>.csv` ([`calib::experiment::trace_contours`]). Every
/// image is read before anything is written.
pub fn run(
    image: &Path,
    pixel_size_um: f64,
    deformed: &[String],
    out: Option<&Path>,
) -> Result<(), CliError> {
    let out = match (deformed.is_empty(), out) {
        (true, Some(_)) => {
            return Err(CliError::Usage(
                "--out is only used with --deformed IMAGE@TIME_S".into(),
            ));
        }
        (false, None) => {
            return Err(CliError::Usage(
                "--deformed needs --out DIR (the folder of the contour files)".into(),
            ));
        }
        (_, out) => out,
    };
    let args = deformed
        .iter()
        .map(|a| deformed_arg(a))
        .collect::<Result<Vec<_>, _>>()?;
    let (m, files) =
        trace_contours(image, pixel_size_um, &args).map_err(|(file, e)| geom_err(&file)(e))?;
    println!("{}", m.to_json_pretty());
    if let Some(dir) = out {
        create_dir(dir)?;
        for (name, text) in &files {
            let path = dir.join(name);
            write_atomic(&path, text.as_bytes())?;
            eprintln!("-> {}", path.display());
        }
    }
    Ok(())
}
