//! `oocyte point FILE --out DIR`.

use std::path::Path;

use oocyte::constitutive::driver::{PointFile, run_point_file};
use oocyte::files::{create_dir, read_toml, write_atomic};

use crate::CliError;

pub fn run(file: &Path, out: &Path) -> Result<(), CliError> {
    let spec: PointFile = read_toml(file)?;
    let run = run_point_file(&spec).map_err(|source| CliError::Material {
        file: file.to_path_buf(),
        source,
    })?;
    create_dir(out)?;
    write_atomic(&out.join("stress.csv"), run.to_csv().as_bytes())?;
    println!(
        "{}: {} samples, {} material updates, max step-doubling error {:.2e} kPa -> {}",
        file.display(),
        run.samples.len(),
        run.updates,
        run.max_error_estimate,
        out.join("stress.csv").display()
    );
    Ok(())
}
