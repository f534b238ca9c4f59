//! Measured indentation experiments: force-time data, indenter, protocol and geometry,
//! cleaned up (baseline offset and drift removed, contact found) with a report of what was
//! done.
//!
//! Input: a CSV file with the header `time_s,depth_um,force_nN` (depth = indenter travel
//! beyond first contact; samples before contact have depth < 0) or `time_s,position_um,force_nN`
//! (raw indenter position, any origin: the contact point is found from the force signal).
//! Lines starting with `#` are comments. Metadata (all optional) come from a sidecar TOML
//! file `<name>.toml` beside the CSV ([`Metadata`]), then from flags or an image
//! ([`Metadata::merge`], [`Metadata::from_image`]); missing geometry is the default oocyte
//! (R = 75 um, zona 15 um; a calibration with a model trained on another cell takes that
//! cell's, [`Experiment::geometry_given`]), a missing indenter is flat.
//!
//! Processing of each curve ([`process_curve`]):
//! 1. checks: at least [`MIN_ROWS`] rows, finite values, strictly increasing time, and units
//!    guessed from magnitudes (forces in N, mN or uN, depth in m or nm, time in ms are
//!    refused with the conversion to apply);
//! 2. contact: for a depth column, where depth crosses 0; for a position column (or a depth
//!    column given `depth = "position"`), the contact time that best fits "linear baseline
//!    before, baseline + a d + b d^1.5 + c d^2 after" (d = travel since contact) to the force
//!    over the approach and ramp, refined between samples (on finite element curves of the
//!    default space with 0.7 nN noise: bias +0.05 s, sd 0.045 s at 1 um/s; the d^1.5 term
//!    matters: without it the bias is +0.14 s);
//! 3. baseline: offset and drift (a least-squares line in time, with the standard errors of
//!    both) fitted to the samples before contact and subtracted everywhere; the drift only
//!    when it exceeds [`DRIFT_SIGNIFICANCE`] standard errors (otherwise the offset is the
//!    plain mean of those samples and no drift is removed: a short or noisy approach cannot
//!    tell a drift from noise, and a spurious one extrapolated over the hold costs more than a
//!    small real one left in). Offset only with fewer than [`MIN_DRIFT_SAMPLES`] such
//!    samples, nothing with fewer than 3;
//! 4. protocol: depth (travel during the hold), ramp rate and hold duration from the travel
//!    after contact, unless given in the metadata.
//!
//! ```
//! use calib::experiment::{Experiment, Metadata};
//! // a contact-referenced flat curve: 1 um/s to 2 um, then held; force 10 nN/um + 3 nN offset
//! let mut csv = String::from("time_s,depth_um,force_nN\n");
//! for i in 0..=80 {
//!     let t = i as f64 * 0.1 - 2.0;
//!     let d = t.clamp(-2.0, 2.0);
//!     let f = 3.0 + 10.0 * d.max(0.0);
//!     csv += &format!("{t},{d},{f}\n");
//! }
//! let e = Experiment::from_csv_str(&csv, "demo.csv".as_ref(), &Metadata::default())?;
//! let c = &e.curves[0];
//! assert!((c.preprocessing.baseline_offset_nn - 3.0).abs() < 1e-9);
//! assert!((c.protocol.depth_um - 2.0).abs() < 1e-9);
//! # Ok::<(), calib::Error>(())
//! ```

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

mod clean;
mod contact;
pub(crate) mod contours;
mod metadata;
mod read;

pub(crate) use clean::median;
pub use clean::{DRIFT_SIGNIFICANCE, MIN_DRIFT_SAMPLES, Preprocessing, process_curve};
pub use contours::{
    ObservedContour, TracedContours, contour_csv, contour_file_key, contour_file_name,
    read_contours, trace_contours,
};
pub use metadata::{DepthReference, Geometry, MAX_CELL_RADIUS_UM, Metadata};
use read::read_text;
pub use read::{MIN_ROWS, RawCurve, parse_csv};

pub use crate::error::ExperimentError;
pub use crate::protocol::Indenter;
use crate::protocol::ProtocolSpec;

/// One cleaned-up force curve: time and depth from first contact, baseline-free force.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Curve {
    /// The indenter.
    pub indenter: Indenter,
    /// Ramp-and-hold protocol (from the data or the metadata); `sample_dt_s` is the median
    /// interval of the data.
    pub protocol: ProtocolSpec,
    /// Time from first contact, s (> 0, increasing).
    pub time_s: Vec<f64>,
    /// Indenter travel beyond first contact, um.
    pub depth_um: Vec<f64>,
    /// Force with the baseline removed, nN.
    pub force_nn: Vec<f64>,
    /// What was done.
    pub preprocessing: Preprocessing,
    /// The file it came from.
    pub source: PathBuf,
}

impl Curve {
    /// Root mean square of the force, nN (the scale of relative errors).
    pub fn rms_force_nn(&self) -> f64 {
        (self.force_nn.iter().map(|f| f * f).sum::<f64>() / self.force_nn.len().max(1) as f64)
            .sqrt()
    }

    /// The force linearly interpolated at `t` (s from contact), clamped at the ends.
    pub fn force_at(&self, t: f64) -> f64 {
        interp(&self.time_s, &self.force_nn, t)
    }
}

/// The force history the surrogate reads from a cleaned curve: the point (0 s, 0 nN) of
/// first contact, then the curve's samples. With `t_end_s` (the end of the model's span,
/// which starts at 0), a record that stops short of it by at most 2 % of the span is
/// extended by one sample at `t_end_s` holding the mean force of its last second (the force
/// is nearly flat late in the hold); a record shorter than that, or longer, is left as it is.
pub fn history_from_curve(curve: &Curve, t_end_s: Option<f64>) -> surrogate::ForceHistory {
    let mut time_s = Vec::with_capacity(curve.time_s.len() + 2);
    let mut force_nn = Vec::with_capacity(curve.time_s.len() + 2);
    time_s.push(0.0);
    force_nn.push(0.0);
    time_s.extend_from_slice(&curve.time_s);
    force_nn.extend_from_slice(&curve.force_nn);
    let last = time_s[time_s.len() - 1];
    if let Some(t_end) = t_end_s
        && last < t_end
        && last >= t_end - 0.02 * t_end
    {
        let tail: Vec<f64> = curve
            .time_s
            .iter()
            .zip(&curve.force_nn)
            .filter(|(t, _)| **t >= last - 1.0)
            .map(|(_, f)| *f)
            .collect();
        time_s.push(t_end);
        force_nn.push(tail.iter().sum::<f64>() / tail.len().max(1) as f64);
    }
    surrogate::ForceHistory { time_s, force_nn }
}

/// An experiment on one cell: its geometry and one curve per indenter (flat and/or sharp,
/// fitted jointly).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Experiment {
    /// Name (the CSV file stem).
    pub name: String,
    /// Cell geometry.
    pub geometry: Geometry,
    /// Whether the radius or the zona thickness was given (metadata, flags, an image);
    /// false: both are the default oocyte's, and a calibration with a model trained on
    /// another cell takes that cell's.
    #[serde(default = "given")]
    pub geometry_given: bool,
    /// Curves, at most one per indenter.
    pub curves: Vec<Curve>,
    /// Known parameters (synthetic experiments), from the metadata.
    pub truth: Option<BTreeMap<String, f64>>,
    /// Deformed contours of the main curve (metadata `contours`, `--contours`; empty
    /// without).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub contours: Vec<ObservedContour>,
}

fn given() -> bool {
    true
}

/// Linear interpolation in a table with increasing `x` (clamped at the ends; 0 for an
/// empty table): [`surrogate::measurement::interpolate`].
pub fn interp(x: &[f64], y: &[f64], t: f64) -> f64 {
    surrogate::measurement::interpolate(x, y, t)
}

impl Experiment {
    /// Reads `csv`, its sidecar `<name>.toml` (if any) and the sharp curve it names;
    /// `over` (flags, an image) overrides the sidecar.
    pub fn from_file(csv: &Path, over: &Metadata) -> crate::Result<Experiment> {
        let meta = Metadata::sidecar(csv)?.merge(over);
        let text = read_text(csv)?;
        let mut e = Experiment::from_csv_str(&text, csv, &meta)?;
        if let Some(sharp) = &meta.sharp {
            e.add_sharp_csv(&read_text(sharp)?, sharp, &meta)?;
        }
        if let Some(dir) = &meta.contours {
            e.contours = read_contours(dir)?;
        }
        Ok(e)
    }

    /// Parses one curve from CSV text with the given metadata (its `sharp` key is ignored);
    /// `path` names the experiment (its stem) and the file in messages.
    pub fn from_csv_str(text: &str, path: &Path, meta: &Metadata) -> crate::Result<Experiment> {
        let geometry = meta.geometry(&path.display().to_string())?;
        let raw = parse_csv(text, path)?;
        let curve = process_curve(&raw, meta.indenter.unwrap_or(Indenter::Flat), meta, path)?;
        Ok(Experiment {
            name: path
                .file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_else(|| "experiment".into()),
            geometry,
            geometry_given: meta.radius_um.is_some() || meta.zona_thickness_um.is_some(),
            curves: vec![curve],
            truth: meta.truth.clone(),
            contours: Vec::new(),
        })
    }

    /// The curve made with `indenter`, if any.
    pub fn curve(&self, indenter: Indenter) -> Option<&Curve> {
        self.curves.iter().find(|c| c.indenter == indenter)
    }
}

#[cfg(test)]
mod tests {
    use surrogate::rng::Rng;

    use super::*;

    /// A raw position curve: approach at 1 um/s from position 0, contact at `tc` (position
    /// `tc`), 10 um ramp, 20 s hold; force = offset + drift t + 20 d + 0.5 d^2 (ramp), relaxing
    /// during the hold; noise sd `sd`.
    fn synthetic(tc: f64, offset: f64, drift: f64, sd: f64, seed: u64) -> String {
        let mut rng = Rng::new(seed);
        let mut s = String::from("time_s,position_um,force_nN\n");
        let dt = 0.1;
        let t_end = tc + 10.0 + 20.0;
        let mut i = 0;
        loop {
            let t = i as f64 * dt;
            if t > t_end + 1e-9 {
                break;
            }
            let x = t.min(tc + 10.0);
            let d = (x - tc).max(0.0);
            let mut fc = 20.0 * d + 0.5 * d * d;
            if t > tc + 10.0 {
                fc *= 0.7 + 0.3 * (-(t - tc - 10.0) / 5.0).exp();
            }
            let f = offset + drift * t + fc + sd * rng.normal();
            s += &format!("{t:.3},{x:.4},{f:.4}\n");
            i += 1;
        }
        s
    }

    fn load(text: &str) -> crate::Result<Experiment> {
        Experiment::from_csv_str(text, "x.csv".as_ref(), &Metadata::default())
    }

    /// A sidecar's sharp curve is read with the main curve's cleaning, and refused beside a
    /// main curve that is itself sharp, with a message naming the main file and the key.
    #[test]
    fn sidecar_sharp_curve_added_or_refused() {
        let dir = tempfile::tempdir().unwrap();
        let (main, sharp) = (dir.path().join("cell.csv"), dir.path().join("cell_s.csv"));
        std::fs::write(&main, synthetic(3.0, 1.0, 0.0, 0.05, 1)).unwrap();
        std::fs::write(&sharp, synthetic(4.0, 2.0, 0.0, 0.05, 2)).unwrap();
        let with_sharp = Metadata {
            sharp: Some(sharp.clone()),
            ..Metadata::default()
        };
        let e = Experiment::from_file(&main, &with_sharp).unwrap();
        let kinds: Vec<Indenter> = e.curves.iter().map(|c| c.indenter).collect();
        assert_eq!(kinds, [Indenter::Flat, Indenter::Sharp]);
        assert!((e.curves[1].preprocessing.contact_time_s - 4.0).abs() < 0.05);
        let both_sharp = Metadata {
            indenter: Some(Indenter::Sharp),
            ..with_sharp
        };
        let msg = Experiment::from_file(&main, &both_sharp)
            .unwrap_err()
            .to_string();
        assert!(msg.contains("cell.csv") && msg.contains("sharp"), "{msg}");
        assert!(msg.contains("already sharp"), "{msg}");
    }

    #[test]
    fn finds_contact_offset_and_drift_in_noisy_raw_positions() {
        let tc = 7.37;
        let e = load(&synthetic(tc, 12.0, 0.05, 0.7, 3)).unwrap();
        let c = &e.curves[0];
        let p = &c.preprocessing;
        assert_eq!(p.contact_method, "force signal");
        assert!((p.contact_time_s - tc).abs() < 0.05, "{}", p.contact_time_s);
        assert!((p.contact_position_um - tc).abs() < 0.05);
        // offset at contact = 12 + 0.05 tc
        assert!(
            (p.baseline_offset_nn - (12.0 + 0.05 * tc)).abs() < 0.5,
            "{p:?}"
        );
        // 0.05 nN/s over a 7 s approach with 0.7 nN noise is within 3 standard errors of 0
        // (fitted 0.034 +- 0.036): not removed, the offset is the plain mean
        assert!(!p.drift_significant, "{p:?}");
        assert_eq!(p.drift_nn_per_s, 0.0);
        assert!((p.drift_se_nn_per_s - 0.7 / 18.4).abs() < 0.01, "{p:?}");
        assert!((p.noise_nn - 0.7).abs() < 0.15, "{p:?}");
        assert!((c.protocol.depth_um - (10.0 - (p.contact_position_um - tc))).abs() < 1e-9);
        assert!((c.protocol.rate_um_per_s - 1.0).abs() < 1e-6);
        assert!((c.protocol.hold_s - 20.0).abs() < 0.2);
        assert!((c.protocol.sample_dt_s - 0.1).abs() < 1e-9);
        // cleaned force at the end of the ramp: 20*10 + 50 = 250 nN
        let f10 = c.force_at(10.0);
        assert!((f10 - 250.0).abs() < 3.0, "{f10}");
    }

    #[test]
    fn a_significant_drift_is_removed_with_its_standard_error() {
        let tc = 7.37;
        let e = load(&synthetic(tc, 12.0, 0.3, 0.7, 3)).unwrap();
        let p = &e.curves[0].preprocessing;
        assert!(p.drift_significant, "{p:?}");
        assert!(
            (p.drift_nn_per_s - 0.3).abs() < 3.0 * p.drift_se_nn_per_s,
            "{p:?}"
        );
        assert!((p.baseline_offset_nn - (12.0 + 0.3 * tc)).abs() < 3.0 * p.offset_se_nn + 0.1);
        assert!(p.offset_se_nn > 0.0 && p.offset_se_nn < 0.3, "{p:?}");
    }

    #[test]
    fn noise_free_contact_is_found_within_5_ms() {
        let tc = 4.25;
        let e = load(&synthetic(tc, -3.0, 0.0, 0.0, 1)).unwrap();
        let p = &e.curves[0].preprocessing;
        assert!((p.contact_time_s - tc).abs() < 5e-3, "{}", p.contact_time_s);
        assert!((p.baseline_offset_nn + 3.0).abs() < 1e-6);
        assert!(p.drift_nn_per_s.abs() < 1e-6);
    }

    #[test]
    fn depth_column_crossing_zero_gives_contact() {
        let mut s = String::from("time_s,depth_um,force_nN\n");
        for i in 0..200 {
            let t = i as f64 * 0.2;
            let d = (t - 5.1).min(10.0);
            let f = 2.0 + 0.01 * t + 30.0 * d.max(0.0);
            s += &format!("{t},{d},{f}\n");
        }
        let e = load(&s).unwrap();
        let c = &e.curves[0];
        assert_eq!(c.preprocessing.contact_method, "depth column crosses 0");
        assert!((c.preprocessing.contact_time_s - 5.1).abs() < 1e-9);
        assert!((c.preprocessing.drift_nn_per_s - 0.01).abs() < 1e-9);
        assert!((c.force_at(5.0) - 150.0).abs() < 1e-6);
        assert!((c.protocol.depth_um - 10.0).abs() < 1e-9);
        assert!((c.protocol.hold_s - (0.2 * 199.0 - 5.1 - 10.0)).abs() < 1e-6);
    }

    fn err(text: &str) -> String {
        load(text).unwrap_err().to_string()
    }

    #[test]
    fn bad_input_is_refused_with_the_fix() {
        assert!(err("").contains("0 data rows"));
        assert!(err("time_s,depth_um,force_nN\n").contains("0 data rows"));
        assert!(err("t,d,f\n0,0,0\n").contains("expected `time_s,depth_um,force_nN`"));
        let good = synthetic(5.0, 0.0, 0.0, 0.5, 2);
        let mut rows: Vec<String> = good.lines().map(String::from).collect();
        rows[3] = "0.2,0.2,NaN".into();
        assert!(err(&rows.join("\n")).contains("finite number"));
        rows[3] = "0.2,0.2,abc".into();
        assert!(err(&rows.join("\n")).contains("`abc` in column force_nN is not a number"));
        let mut rows: Vec<&str> = good.lines().collect();
        rows.swap(5, 6);
        assert!(err(&rows.join("\n")).contains("strictly increasing time"));
        // forces in newtons and micronewtons, depth in metres
        let scaled = |fs: f64, xs: f64| {
            let mut s = String::from("time_s,position_um,force_nN\n");
            for l in good.lines().skip(1) {
                let v: Vec<f64> = l.split(',').map(|c| c.parse().unwrap()).collect();
                s += &format!("{},{:e},{:e}\n", v[0], v[1] * xs, v[2] * fs);
            }
            s
        };
        assert!(err(&scaled(1e-9, 1.0)).contains("newtons"));
        assert!(err(&scaled(1e-3, 1.0)).contains("micronewtons"));
        assert!(err(&scaled(1.0, 1e-6)).contains("metres"));
        assert!(err(&scaled(1.0, 1e3)).contains("nanometres"));
        // no contact: the indenter moves, the force is only noise
        let mut rng = Rng::new(9);
        let mut s = String::from("time_s,position_um,force_nN\n");
        for i in 0..300 {
            let t = i as f64 * 0.1;
            s += &format!("{t},{},{}\n", t.min(20.0), 5.0 + 0.8 * rng.normal());
        }
        assert!(err(&s).contains("no contact"), "{}", err(&s));
        // one line each
        assert!(!err(&s).contains('\n'));
    }

    #[test]
    fn metadata_is_validated_and_merged() {
        let m = Metadata {
            radius_um: Some(40.0),
            zona_thickness_um: Some(50.0),
            ..Metadata::default()
        };
        let e = m.geometry("flags").unwrap_err().to_string();
        assert!(
            e.contains("zona_thickness_um = 50") && e.contains("below the radius"),
            "{e}"
        );
        let over = Metadata {
            zona_thickness_um: Some(10.0),
            indenter: Some(Indenter::Sharp),
            ..Metadata::default()
        };
        let g = m.merge(&over).geometry("flags").unwrap();
        assert_eq!(g.radius_um, 40.0);
        assert_eq!(g.zona_thickness_um, 10.0);
        let t: Metadata = toml::from_str("indenter = \"sharp\"\n[truth]\ng_zs = 1.3\n").unwrap();
        assert_eq!(t.indenter, Some(Indenter::Sharp));
        assert_eq!(t.truth.unwrap()["g_zs"], 1.3);
    }
}
