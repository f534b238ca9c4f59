//! The result of a simulation as files: `force.csv`, the contours, the VTK fields and
//! `summary.json`.

use std::path::Path;

use super::SimulationResult;
use crate::error::{Error, Result};
use crate::experiment::contours::file_time;
use crate::experiment::{contour_csv, contour_file_name};

/// The process's peak resident memory (bytes, `VmHWM` of `/proc/self/status`; Linux only).
pub(super) fn peak_memory_bytes() -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kb: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb * 1024)
}

impl SimulationResult {
    /// `force.csv` text.
    pub fn force_csv(&self) -> String {
        let mut s = String::from("time_s,depth_um,force_nN\n");
        for f in &self.force {
            s.push_str(&format!("{},{},{}\n", f.time_s, f.depth_um, f.force_nn));
        }
        s
    }

    /// The files [`SimulationResult::write`] writes beside `summary.json` (its `files`).
    pub fn file_names(&self) -> Vec<String> {
        let mut names = vec!["force.csv".to_string()];
        names.extend(
            self.contours
                .iter()
                .map(|c| contour_file_name(&c.name, c.time_s)),
        );
        if let Some((_, _, t)) = &self.fields {
            names.push(format!("fields_t{}.vtu", file_time(*t)));
        }
        names
    }

    /// Writes `force.csv`, the contours, the VTK file when asked, and `summary.json` last
    /// (its `files` lists the set) into `dir` (created if needed). The set is written with
    /// [`crate::files::write_output_set`]: `summary.json` is removed first and written last,
    /// and outputs of an earlier run that this one does not have (other contour times, a VTK
    /// file) are removed, so that when `summary.json` exists every output beside it is this
    /// run's. Other files in `dir` are left alone.
    pub fn write(&self, dir: &Path) -> Result<()> {
        let mut files: Vec<(String, Vec<u8>)> =
            vec![("force.csv".into(), self.force_csv().into_bytes())];
        for c in &self.contours {
            let name = contour_file_name(&c.name, c.time_s);
            files.push((name, contour_csv(&c.points).into_bytes()));
        }
        if let Some((mesh, u, t)) = &self.fields {
            let disp: Vec<[f64; 2]> = u.chunks_exact(2).map(|c| [c[0], c[1]]).collect();
            let text = oocyte_geom::vtk::vtu_string(
                mesh,
                &[oocyte_geom::vtk::Field::vector2("displacement_um", &disp)],
                &[],
            )
            .map_err(|source| Error::Geometry {
                context: "output.vtk".into(),
                source,
            })?;
            files.push((format!("fields_t{}.vtu", file_time(*t)), text.into_bytes()));
        }
        let json = serde_json::to_string_pretty(&self.summary)
            .map_err(|e| crate::error::invalid("summary", "(json)", e.to_string()))?;
        let is_output = |name: &str| {
            name == "force.csv"
                || (name.starts_with("contour_") && name.ends_with(".csv"))
                || (name.starts_with("fields_t") && name.ends_with(".vtu"))
        };
        crate::files::write_output_set(dir, &files, ("summary.json", json.as_bytes()), &is_output)?;
        Ok(())
    }
}
