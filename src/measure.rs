//! `oocyte measure IMAGE --pixel-size-um P`.

use std::path::Path;

use crate::CliError;

pub fn run(image: &Path, pixel_size_um: f64) -> Result<(), CliError> {
    let m =
        calib::oocyte_geom::measure_image(image, pixel_size_um).map_err(|source| match source {
            // file errors already name the file
            e @ calib::oocyte_geom::GeomError::Io { .. } => CliError::Usage(e.to_string()),
            source => CliError::Measure {
                file: image.to_path_buf(),
                source,
            },
        })?;
    println!("{}", m.to_json_pretty());
    Ok(())
}
