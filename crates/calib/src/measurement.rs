//! The measurement model applied: from a clean simulated force history to what calibration
//! feeds the network.
//!
//! [`surrogate::MeasurementModel`] holds the ranges of the measurement effects and draws
//! one realisation of them ([`MeasurementDraw`]); this module applies a draw the way an
//! instrument would, and then cleans the result with the code `oocyte calibrate` runs on an
//! experiment:
//!
//! 1. [`synthesize`] writes the raw CSV record an instrument would write for the history:
//!    the force scaled by the sensor's calibration error, on a baseline with an offset and a
//!    drift, with white and low-frequency (Ornstein-Uhlenbeck) noise; either raw indenter
//!    positions with an approach before contact (contact then found from the force signal)
//!    or a depth column starting at the instrument's contact, which is off the true one;
//! 2. [`observe_curve`] parses and cleans that text with [`parse_csv`] and
//!    [`process_curve`], exactly as for a measured file;
//! 3. [`observe`] does this for every history of a simulated sample (one draw per sample:
//!    the same sensor for all its curves, each curve its own noise), with the mesh
//!    discrepancy added first, and returns the histories [`history_from_curve`] makes of the
//!    cleaned curves: the inputs training learns from are made as calibration makes them.
//!
//! [`write_experiment`] writes synthetic experiments (CSV + sidecar TOML) that go through
//! `oocyte calibrate` unchanged.
//!
//! ```
//! use calib::experiment::Indenter;
//! use calib::measurement::observe_curve;
//! use calib::scene::ProtocolSpec;
//! use calib::surrogate::{ForceHistory, MeasurementModel, rng::Rng};
//! // 10 um at 1 um/s, 50 s hold, every 0.5 s: F = 20 d, then relaxing
//! let p = ProtocolSpec { depth_um: 10.0, rate_um_per_s: 1.0, hold_s: 50.0, sample_dt_s: 0.5 };
//! let time_s: Vec<f64> = (0..=120).map(|i| i as f64 * 0.5).collect();
//! let force_nn = time_s.iter().map(|&t| if t <= 10.0 { 20.0 * t } else {
//!     200.0 * (0.6 + 0.4 * (-(t - 10.0) / 5.0).exp()) }).collect();
//! let h = ForceHistory { time_s, force_nn };
//! let draw = MeasurementModel::none().draw(&mut Rng::new(1), 0);
//! let c = observe_curve(&h, &p, Indenter::Flat, &draw, 0)?;
//! assert!((c.force_at(10.0) - 200.0).abs() < 1e-9);
//! assert!((c.protocol.depth_um - 10.0).abs() < 1e-9);
//! # Ok::<(), calib::Error>(())
//! ```

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use surrogate::rng::Rng;
use surrogate::{ForceHistory, MeasurementDraw, MeasurementModel, MeshDiscrepancy, SampleOutputs};

use crate::error::{Result, invalid};
use crate::experiment::{
    Curve, Geometry, Indenter, Metadata, history_from_curve, interp, parse_csv, process_curve,
};
use crate::files::{FileError, create_dir, write_atomic};
use crate::scene::ProtocolSpec;

/// Indenter position at the true contact in synthesised raw-position records, um (an
/// arbitrary origin: cleaning must not depend on it).
pub const CONTACT_POSITION_UM: f64 = 3.7;

/// Sample interval of a history: the median of its intervals (`fallback` with fewer than 2
/// samples).
pub fn sample_interval(history: &ForceHistory, fallback: f64) -> f64 {
    let mut d: Vec<f64> = history.time_s.windows(2).map(|w| w[1] - w[0]).collect();
    if d.is_empty() {
        return fallback;
    }
    d.sort_by(f64::total_cmp);
    d[d.len() / 2]
}

/// Samples of an approach of `approach_s` at interval `dt_s`: `round(approach_s / dt_s)`.
/// In a synthesised raw-position record the true contact is at file time
/// `approach_samples(a, dt) * dt`.
pub fn approach_samples(approach_s: f64, dt_s: f64) -> usize {
    if dt_s > 0.0 && approach_s > 0.0 {
        (approach_s / dt_s).round() as usize
    } else {
        0
    }
}

/// Indenter travel beyond the true contact at time `t` from it, um: the ramp at the
/// protocol rate (also before contact, negative), then held at the depth.
fn travel(protocol: &ProtocolSpec, t: f64) -> f64 {
    (protocol.rate_um_per_s * t).min(protocol.depth_um)
}

/// The raw CSV record an instrument would write for `history` (a clean simulated force
/// history from first contact) under the measurement effects of `draw`, and the metadata a
/// user would give with it.
///
/// Samples are taken at the history's own interval `dt`. With `peak = max |F|` of the
/// history, the written force at record time `t` (s from the record's first row) is
///
/// `F_true x draw.force_scale + peak (baseline_offset + baseline_drift_per_s t)
///  + white_noise peak N(0, 1) + u(t)`,
///
/// `u` an Ornstein-Uhlenbeck process of standard deviation `low_frequency_noise x peak` and
/// correlation time `low_frequency_time_s` (stationary from the first row). The noise comes
/// from `Rng::with_stream(draw.noise_seed, curve_seed)`: give each curve of one sample its
/// own `curve_seed`. `F_true` is 0 before contact and the history linearly interpolated
/// after it.
///
/// * `draw.approach_s = Some(a)`: header `time_s,position_um,force_nN`; the record starts
///   `n = approach_samples(a, dt)` samples before contact, approaching at the protocol rate,
///   so the true contact is at file time `n dt` and at position [`CONTACT_POSITION_UM`].
/// * `None`: header `time_s,depth_um,force_nN`; the record starts at the instrument's
///   contact, `e = draw.contact_time_error_s` after the true one (file time 0), and the depth
///   column is the instrument's: the true travel minus the travel at its contact, so 0 on
///   the first row, `rate (t_file)` on the ramp and `depth - rate e` in the hold (cleaning
///   then takes the first row as the contact, as for a user's file). The force is the true
///   force at the true time.
///
/// The record ends at the history's last time. The metadata are empty (a user typically
/// gives nothing but the indenter, which the caller sets): cleaning infers the protocol.
pub fn synthesize(
    history: &ForceHistory,
    protocol: &ProtocolSpec,
    draw: &MeasurementDraw,
    curve_seed: u64,
) -> (String, Metadata) {
    let dt = sample_interval(history, protocol.sample_dt_s);
    let peak = history.force_nn.iter().fold(0.0f64, |a, f| a.max(f.abs()));
    let t_end = history.time_s.last().copied().unwrap_or(0.0);
    // the history with the point of first contact, so that F_true(0) = 0
    let (mut ht, mut hf) = (Vec::new(), Vec::new());
    if history.time_s.first().is_none_or(|&t0| t0 > 0.0) {
        ht.push(0.0);
        hf.push(0.0);
    }
    ht.extend_from_slice(&history.time_s);
    hf.extend_from_slice(&history.force_nn);
    let force_true = |tau: f64| {
        if tau <= 0.0 {
            0.0
        } else {
            interp(&ht, &hf, tau)
        }
    };
    // true times (from contact) of the rows, and the file's time of the first row
    let eps = 1e-9 * dt.max(1e-12);
    let (first_k, shift): (i64, f64) = match draw.approach_s {
        Some(a) => (-(approach_samples(a, dt) as i64), 0.0),
        None => (0, draw.contact_time_error_s),
    };
    let mut rng = Rng::with_stream(draw.noise_seed, curve_seed);
    let sigma_lf = draw.low_frequency_noise * peak;
    let rho = if draw.low_frequency_time_s > 0.0 {
        (-dt / draw.low_frequency_time_s).exp()
    } else {
        0.0
    };
    let mut lf = sigma_lf * rng.normal();
    let mut csv = String::new();
    match draw.approach_s {
        Some(_) => csv.push_str("time_s,position_um,force_nN\n"),
        None => csv.push_str("time_s,depth_um,force_nN\n"),
    }
    let mut k = first_k;
    loop {
        // true time of the row; for records without approach the instrument's rows are
        // every dt from its contact
        let tau = shift + k as f64 * dt;
        if tau > t_end + eps {
            break;
        }
        let t_file = (k - first_k) as f64 * dt;
        let noise = draw.white_noise * peak * rng.normal() + lf;
        lf = rho * lf + sigma_lf * (1.0 - rho * rho).max(0.0).sqrt() * rng.normal();
        let force = force_true(tau) * draw.force_scale
            + peak * (draw.baseline_offset + draw.baseline_drift_per_s * t_file)
            + noise;
        let x = match draw.approach_s {
            Some(_) => CONTACT_POSITION_UM + travel(protocol, tau),
            None => (travel(protocol, tau) - travel(protocol, shift)).max(0.0),
        };
        csv.push_str(&format!("{t_file},{x},{force}\n"));
        k += 1;
    }
    (csv, Metadata::default())
}

/// The curve cleaning makes of the record [`synthesize`] writes: [`parse_csv`] and
/// [`process_curve`] with the metadata a user would give (the indenter), the real code path
/// of `oocyte calibrate`.
pub fn observe_curve(
    history: &ForceHistory,
    protocol: &ProtocolSpec,
    indenter: Indenter,
    draw: &MeasurementDraw,
    curve_seed: u64,
) -> Result<Curve> {
    let (csv, mut meta) = synthesize(history, protocol, draw, curve_seed);
    meta.indenter = Some(indenter);
    let path = PathBuf::from(format!("synthetic-{}.csv", indenter.name()));
    let raw = parse_csv(&csv, &path)?;
    Ok(process_curve(&raw, indenter, &meta, &path)?)
}

/// A stable seed per history name (FNV-1a), so that each curve of a sample has its own
/// noise whatever other histories the sample holds.
fn name_seed(name: &str) -> u64 {
    name.bytes().fold(0xcbf2_9ce4_8422_2325u64, |h, b| {
        (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3)
    })
}

/// What calibration would feed the network for a simulated sample: one draw of `model` per
/// sample (the same sensor for every curve), and for each history (scene looked up by name
/// in `scenes`: its indenter and protocol) the mesh discrepancy added when the draw has one,
/// the record synthesised and cleaned ([`observe_curve`]; each curve its own noise, seeded
/// by its name), and the cleaned curve made a history with [`history_from_curve`] up to the
/// clean history's last time. Every contour gets the draw's mesh discrepancy (when the
/// pairs record it) and pixel noise
/// ([`MeasurementDraw::add_contour_noise`], each contour its own, seeded by its name). An `Err` names the history
/// and what failed (a history without a scene, or a record cleaning refuses).
pub fn observe(
    outputs: &SampleOutputs,
    scenes: &BTreeMap<String, (Indenter, ProtocolSpec)>,
    model: &MeasurementModel,
    discrepancy: Option<&MeshDiscrepancy>,
    rng: &mut Rng,
) -> std::result::Result<SampleOutputs, String> {
    let draw = model.draw(rng, discrepancy.map_or(0, |d| d.len()));
    let mut out = SampleOutputs {
        contours: outputs.contours.clone(),
        ..SampleOutputs::default()
    };
    for (name, c) in &mut out.contours {
        if let (Some(d), Some((index, scale))) = (discrepancy, draw.mesh_discrepancy) {
            d.apply_contour(name, c, index, scale);
        }
        draw.add_contour_noise(c, name_seed(name));
    }
    for (name, h) in &outputs.histories {
        let (indenter, protocol) = scenes.get(name).ok_or_else(|| {
            format!(
                "history `{name}`: no scene known (known: {:?})",
                scenes.keys().collect::<Vec<_>>()
            )
        })?;
        let h_disc;
        let h = match (discrepancy, draw.mesh_discrepancy) {
            (Some(d), Some((index, scale))) => {
                h_disc = d.apply(name, h, index, scale);
                &h_disc
            }
            _ => h,
        };
        let curve = observe_curve(h, protocol, *indenter, &draw, name_seed(name))
            .map_err(|e| format!("history `{name}`: {e}"))?;
        out.histories.insert(
            name.clone(),
            history_from_curve(&curve, h.time_s.last().copied()),
        );
    }
    Ok(out)
}

/// Writes a synthetic experiment `dir/<name>.csv` with its sidecar `dir/<name>.toml`, ready
/// for `oocyte calibrate`: each curve's record is [`synthesize`]d with `draw` (curve `k`
/// with `curve_seed = k`). The first curve is the experiment's; a second one must be sharp
/// with a flat first and is written to `dir/<name>_sharp.csv`, named by the sidecar key
/// `sharp`. The sidecar holds the geometry, the indenter and, when given, the true
/// parameters (`[truth]`). Returns the path of the main CSV file.
pub fn write_experiment(
    dir: &Path,
    name: &str,
    curves: &[(Indenter, ForceHistory, ProtocolSpec)],
    draw: &MeasurementDraw,
    truth: Option<&BTreeMap<String, f64>>,
    geometry: Geometry,
) -> Result<PathBuf> {
    let main = match curves {
        [only] => only,
        [first, second] if first.0 == Indenter::Flat && second.0 == Indenter::Sharp => first,
        _ => {
            return Err(invalid(
                "curves",
                format!(
                    "{:?}",
                    curves.iter().map(|c| c.0.name()).collect::<Vec<_>>()
                ),
                "one curve, or a flat and then a sharp curve of the same cell",
            ));
        }
    };
    if name.is_empty() || name.contains(['/', '\\']) {
        return Err(invalid("name", name, "a file stem without path separators"));
    }
    create_dir(dir)?;
    let mut meta = Metadata {
        radius_um: Some(geometry.radius_um),
        zona_thickness_um: Some(geometry.zona_thickness_um),
        indenter: Some(main.0),
        truth: truth.cloned(),
        ..Metadata::default()
    };
    // validates the geometry before anything is written
    meta.geometry(&format!("experiment {name}"))?;
    let header = |c: &(Indenter, ForceHistory, ProtocolSpec)| {
        format!(
            "# synthetic {} indentation of {name} (calib::measurement::synthesize): noise {:.4} of the peak, offset {:.4}, drift {:.2e}/s, force scale {:.4}, {}\n",
            c.0.name(),
            draw.white_noise,
            draw.baseline_offset,
            draw.baseline_drift_per_s,
            draw.force_scale,
            match draw.approach_s {
                Some(a) => format!("raw positions with a {a:.2} s approach"),
                None => format!(
                    "depth from the instrument's contact ({:+.3} s off)",
                    draw.contact_time_error_s
                ),
            }
        )
    };
    let csv_path = dir.join(format!("{name}.csv"));
    for (k, c) in curves.iter().enumerate() {
        let (csv, _) = synthesize(&c.1, &c.2, draw, k as u64);
        let path = if k == 0 {
            csv_path.clone()
        } else {
            let file = format!("{name}_sharp.csv");
            meta.sharp = Some(PathBuf::from(&file));
            dir.join(file)
        };
        write_atomic(&path, (header(c) + &csv).as_bytes())?;
    }
    let toml_path = dir.join(format!("{name}.toml"));
    let body = toml::to_string(&meta).map_err(|e| FileError::Write {
        path: toml_path.clone(),
        source: std::io::Error::other(e.to_string()),
    })?;
    let text = format!(
        "# {name}: synthetic experiment (calib::measurement::write_experiment){}\n{body}",
        if truth.is_some() {
            "; [truth] holds the parameters of the simulation"
        } else {
            ""
        }
    );
    write_atomic(&toml_path, text.as_bytes())?;
    Ok(csv_path)
}
