//! Experiments from columns in memory (arrays of a notebook or a script) rather than CSV
//! files: the columns are written as the CSV text they stand for and read by the same
//! parser and cleaning as a file ([`crate::experiment::parse_csv`],
//! [`crate::experiment::process_curve`]), so every check and every message is the file's.
//! Row `i` (from 0) of the columns is line `i + 2` of that text (line 1 is the header).

use std::path::Path;

use crate::experiment::{
    DepthReference, Experiment, ExperimentError, Indenter, Metadata, parse_csv, process_curve,
};

/// One force curve as columns: time, depth beyond contact or raw indenter position, force.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Columns {
    /// Time, s.
    pub time_s: Vec<f64>,
    /// Depth beyond first contact (`DepthReference::Contact`, the `depth_um` column) or raw
    /// indenter position (`DepthReference::Position`, `position_um`), um.
    pub depth_um: Vec<f64>,
    /// Force, nN.
    pub force_nn: Vec<f64>,
    /// What `depth_um` holds (`Auto` reads as `Contact`).
    pub reference: DepthReference,
}

impl Columns {
    /// The CSV text of the columns (`time_s,depth_um,force_nN` or `time_s,position_um,force_nN`);
    /// numbers are written in Rust's shortest round-trip form, so they read back exactly.
    /// Columns of different lengths are refused.
    pub fn to_csv(&self, origin: &Path) -> Result<String, ExperimentError> {
        let (n, d, f) = (self.time_s.len(), self.depth_um.len(), self.force_nn.len());
        let second = match self.reference {
            DepthReference::Position => "position_um",
            DepthReference::Contact | DepthReference::Auto => "depth_um",
        };
        if d != n || f != n {
            return Err(ExperimentError::Parse {
                path: origin.to_path_buf(),
                line: 1,
                message: format!(
                    "columns of different lengths: time_s {n}, {second} {d}, force_nN {f}: give one value of each per sample"
                ),
            });
        }
        let mut s = format!("time_s,{second},force_nN\n");
        for i in 0..n {
            s.push_str(&format!(
                "{},{},{}\n",
                self.time_s[i], self.depth_um[i], self.force_nn[i]
            ));
        }
        Ok(s)
    }
}

impl Experiment {
    /// An experiment from the columns of its main curve, named `name` (in messages as the
    /// file would be), with `meta` as a sidecar would give it (its `sharp` key is ignored:
    /// see [`Experiment::add_sharp_csv`]).
    pub fn from_columns(name: &str, main: &Columns, meta: &Metadata) -> crate::Result<Experiment> {
        let path = Path::new(name);
        Experiment::from_csv_str(&main.to_csv(path)?, path, meta)
    }

    /// Adds the sharp-indenter curve of the same cell, given as CSV text (`path` names it
    /// in messages), as [`Experiment::from_file`] adds the sidecar's `sharp` curve: refused
    /// when the main curve is sharp; of `meta` only `depth` (what the second column holds)
    /// applies, the protocol overrides belong to the main curve.
    pub fn add_sharp_csv(&mut self, text: &str, path: &Path, meta: &Metadata) -> crate::Result<()> {
        if self.curves.iter().any(|c| c.indenter == Indenter::Sharp) {
            return Err(ExperimentError::Metadata {
                // the main curve's file (or the name the columns were given)
                origin: self
                    .curves
                    .first()
                    .map_or_else(|| self.name.clone(), |c| c.source.display().to_string()),
                key: "sharp".into(),
                value: path.display().to_string(),
                requirement:
                    "the main curve is already sharp: give the flat curve as the experiment".into(),
            }
            .into());
        }
        let raw = parse_csv(text, path)?;
        let sharp_meta = Metadata {
            depth: meta.depth,
            ..Metadata::default()
        };
        self.curves
            .push(process_curve(&raw, Indenter::Sharp, &sharp_meta, path)?);
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn flat_columns() -> Columns {
        let mut c = Columns::default();
        for i in 0..=80 {
            let t = i as f64 * 0.1 - 2.0;
            let d = t.clamp(-2.0, 2.0);
            c.time_s.push(t);
            c.depth_um.push(d);
            c.force_nn
                .push(3.0 + 10.0 * d.max(0.0) + 1e-3 * (i % 3) as f64);
        }
        c
    }

    /// Columns give the experiment their CSV text gives.
    #[test]
    fn columns_equal_their_csv() {
        let c = flat_columns();
        let meta = Metadata::default();
        let a = Experiment::from_columns("cell", &c, &meta).unwrap();
        let text = c.to_csv(Path::new("cell")).unwrap();
        let b = Experiment::from_csv_str(&text, Path::new("cell"), &meta).unwrap();
        assert_eq!(a, b);
        assert_eq!(a.name, "cell");
    }

    /// Bad columns give the parser's one-line messages.
    #[test]
    fn bad_columns_give_one_line_errors() {
        let mut c = flat_columns();
        c.force_nn.pop();
        let e = Experiment::from_columns("cell", &c, &Metadata::default())
            .unwrap_err()
            .to_string();
        assert!(e.contains("different lengths"), "{e}");
        let mut c = flat_columns();
        c.time_s[5] = c.time_s[4];
        let e = Experiment::from_columns("cell", &c, &Metadata::default())
            .unwrap_err()
            .to_string();
        assert!(e.contains("cell:7:") && !e.contains('\n'), "{e}");
        let mut c = flat_columns();
        c.force_nn[3] = f64::NAN;
        let e = Experiment::from_columns("cell", &c, &Metadata::default())
            .unwrap_err()
            .to_string();
        assert!(e.contains("finite"), "{e}");
    }

    /// A sharp curve is added as the sidecar's would be, once.
    #[test]
    fn sharp_curve_added_once() {
        let c = flat_columns();
        let mut e = Experiment::from_columns("cell", &c, &Metadata::default()).unwrap();
        let text = c.to_csv(Path::new("cell_sharp")).unwrap();
        e.add_sharp_csv(&text, Path::new("cell_sharp"), &Metadata::default())
            .unwrap();
        assert_eq!(e.curves.len(), 2);
        assert_eq!(e.curves[1].indenter, Indenter::Sharp);
        assert!(
            e.add_sharp_csv(&text, Path::new("cell_sharp"), &Metadata::default())
                .is_err()
        );
    }
}
