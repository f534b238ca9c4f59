//! # What the force curves can tell: Cramér-Rao bounds at held-out oocytes
//!
//! For each of the first `--n` oocytes of a held-out set, the Fisher information of the
//! calibration's own data model is computed at the true parameters: the finite element
//! model the fit uses (`CalibrationOptions::default()`: flat on `fast`, sharp on `fast`
//! refined under the tip), white noise of `--noise` x the curve's peak on every sample, and
//! per curve the nuisances the fit carries (force scale with the mesh's error as its prior,
//! baseline offset with `OFFSET_PRIOR_NO_APPROACH` x peak, contact time with
//! `CONTACT_SHIFT_PRIOR_S`). Columns are central differences of the simulated forces, 0.01
//! (`--step`) in the normalised (log) parameters and 0.05 s in the contact time.
//!
//! The inverse of the information bounds the covariance of any unbiased estimator. Its
//! diagonal, turned into a relative standard deviation, gives the chance that an efficient
//! estimator lands within a target (`2 Phi(ln(1 + target) / sd) - 1`). A target whose
//! chance is well below one for most oocytes is out of reach of the data, whatever the
//! optimiser or the network does.
//!
//! Designs, from one set of simulations: flat only, without and with the box prior below;
//! flat + sharp; flat + sharp with a linear baseline drift as a further nuisance per curve
//! (the fit's prior without an approach, `calibrate::DRIFT_PRIOR_PER_S` x peak per s);
//! flat + sharp with the cytoplasm (`g_c`, `k_c`) known; with `kappa_z` known; with both
//! known; with the force scale known exactly; with noise 0.3 % of the peak;
//! flat + sharp with the model's box as a prior (each normalised parameter with the sd of a
//! uniform on [0, 1]); and, last, with the ramp's shape nuisance that the fit carries too
//! (`calibrate::shape_functions`, prior from `calibrate::mesh_shape_error`).
//!
//! `HOLDOUT_DIR` may be `demo` for the demo's five oocytes (`calib::synthetic::DEMO_OOCYTES`).
//!
//! Run (after `oocyte dataset examples/datasets/oocyte_holdout_balanced.toml --out
//! data/holdout_balanced`):
//!
//! ```text
//! cargo run --release -p calib --example information_bounds -- data/holdout_balanced \
//!     models/oocyte-flat-sharp --n 12 [--noise 0.01] [--hold 50] [--step 0.01]
//! ```
//!
//! Prints, per design, the median relative sd of each parameter over the oocytes and the
//! expected number of oocytes within the acceptance targets (g_zs and g_zd 5 %, k_z 10 %),
//! then the per-oocyte sd of g_zs, g_zd and k_z for flat + sharp.

use std::collections::BTreeMap;

use calib::calibrate::{
    CONTACT_SHIFT_PRIOR_S, CalibrationOptions, DRIFT_PRIOR_PER_S, OFFSET_PRIOR_NO_APPROACH,
    load_model, mesh_force_error, mesh_shape_error, shape_coefficient_sd, shape_functions,
    simulate_curve,
};
use calib::experiment::{Curve, Geometry, Indenter, Metadata};
use calib::measurement::write_experiment;
use calib::scene::ProtocolSpec;
use calib::surrogate::posterior::normal_cdf;
use calib::surrogate::rng::Rng;
use calib::surrogate::{Dataset, MeasurementModel};
use calib::synthetic::DEMO_OOCYTES;
use calib::{Experiment, Result};
mod common;
use common::Args;
use nalgebra::DMatrix;
use rayon::prelude::*;

/// Step of the central differences in the contact time, s.
const H_SHIFT_S: f64 = 0.05;
/// The acceptance targets: parameter and relative tolerance.
const TARGETS: [(&str, f64); 3] = [("g_zs", 0.05), ("g_zd", 0.05), ("k_z", 0.10)];

/// One design: which curves, which parameters are known, which extra nuisances, the noise.
struct Design {
    name: &'static str,
    sharp: bool,
    known: &'static [&'static str],
    drift: bool,
    noise_factor: f64,
    box_prior: bool,
    /// Keep the force-scale nuisance (false: the force scale is known exactly).
    scale: bool,
    /// Add the ramp's shape nuisance of the fit (`calibrate::shape_functions`).
    shape: bool,
}

/// The flat + sharp pair with the fit's nuisances and 1 % noise: the base of the designs.
const PAIR: Design = Design {
    name: "flat + sharp",
    sharp: true,
    known: &[],
    drift: false,
    noise_factor: 1.0,
    box_prior: false,
    scale: true,
    shape: false,
};

const FLAT: Design = Design {
    name: "flat only",
    sharp: false,
    ..PAIR
};

const DESIGNS: [Design; 13] = [
    FLAT,
    Design {
        name: "flat only, box prior",
        box_prior: true,
        ..FLAT
    },
    PAIR,
    Design {
        name: "flat + sharp, drift a nuisance",
        drift: true,
        ..PAIR
    },
    Design {
        name: "flat + sharp, cytoplasm known",
        known: &["g_c", "k_c"],
        ..PAIR
    },
    Design {
        name: "flat + sharp, kappa_z known",
        known: &["kappa_z"],
        ..PAIR
    },
    Design {
        name: "flat + sharp, kappa_z and cytoplasm known",
        known: &["kappa_z", "g_c", "k_c"],
        ..PAIR
    },
    Design {
        name: "flat + sharp, force scale exact",
        scale: false,
        ..PAIR
    },
    Design {
        name: "flat + sharp, noise 0.3 %",
        noise_factor: 0.3,
        ..PAIR
    },
    Design {
        name: "flat + sharp, box prior",
        box_prior: true,
        ..PAIR
    },
    Design {
        name: "flat only, shape nuisance, box prior",
        box_prior: true,
        shape: true,
        ..FLAT
    },
    Design {
        name: "flat + sharp, shape nuisance",
        shape: true,
        ..PAIR
    },
    Design {
        name: "flat + sharp, shape nuisance, box prior",
        box_prior: true,
        shape: true,
        ..PAIR
    },
];

/// Per curve at the truth: the forces and the columns d F / d theta.
struct CurveColumns {
    time_s: Vec<f64>,
    force: Vec<f64>,
    /// One column per parameter of the space, d F / d u (normalised units).
    params: Vec<Vec<f64>>,
    /// d F / d (contact time), nN/s.
    shift: Vec<f64>,
    /// The fit's prior sd of the force-scale nuisance.
    scale_sd: f64,
    /// The ramp's shape functions and their coefficients' prior sd, nN.
    shape: Vec<Vec<f64>>,
    shape_sd: f64,
}

fn shifted(curve: &Curve, e: f64) -> Curve {
    let mut c = curve.clone();
    c.protocol.depth_um += c.protocol.rate_um_per_s * e;
    for t in &mut c.time_s {
        *t += e;
    }
    c
}

fn columns(
    exp: &Experiment,
    curve: &Curve,
    truth: &BTreeMap<String, f64>,
    unit: &[f64],
    space: &calib::surrogate::ParameterSpace,
    options: &CalibrationOptions,
    h_u: f64,
) -> Result<CurveColumns> {
    let p = unit.len();
    // jobs: (parameter j or p for the shift, sign)
    let jobs: Vec<(usize, f64)> = (0..=p).flat_map(|j| [(j, 1.0), (j, -1.0)]).collect();
    let runs: Vec<Result<Vec<f64>>> = jobs
        .par_iter()
        .map(|&(j, s)| {
            if j == p {
                return simulate_curve(exp, &shifted(curve, s * H_SHIFT_S), truth, options);
            }
            let mut u = unit.to_vec();
            u[j] += s * h_u;
            let mut params = truth.clone();
            let par = &space.parameters()[j];
            params.insert(par.name.clone(), par.from_unit(u[j]));
            simulate_curve(exp, curve, &params, options)
        })
        .collect();
    let runs: Vec<Vec<f64>> = runs.into_iter().collect::<Result<_>>()?;
    let diff = |j: usize, h: f64| -> Vec<f64> {
        runs[2 * j]
            .iter()
            .zip(&runs[2 * j + 1])
            .map(|(a, b)| (a - b) / (2.0 * h))
            .collect()
    };
    let force = simulate_curve(exp, curve, truth, options)?;
    let peak = force.iter().fold(0.0f64, |a, f| a.max(f.abs()));
    Ok(CurveColumns {
        time_s: curve.time_s.clone(),
        shape: shape_functions(&curve.time_s, &curve.protocol, 0.0),
        shape_sd: shape_coefficient_sd(
            mesh_shape_error(
                options.preset_for(curve.indenter),
                curve.indenter,
                options.tip_fraction_for(curve.indenter),
                curve.protocol.depth_um,
            ),
            peak,
        ),
        force,
        params: (0..p).map(|j| diff(j, h_u)).collect(),
        shift: diff(p, H_SHIFT_S),
        scale_sd: mesh_force_error(
            options.preset_for(curve.indenter),
            curve.indenter,
            options.tip_fraction_for(curve.indenter),
            curve.protocol.depth_um,
        ),
    })
}

/// Relative sd of each parameter of the space under `design` (NaN for a known one).
fn bounds(
    curves: &[CurveColumns],
    design: &Design,
    names: &[String],
    log_widths: &[f64],
    noise: f64,
) -> Vec<f64> {
    let free: Vec<usize> = (0..names.len())
        .filter(|&j| !design.known.contains(&names[j].as_str()))
        .collect();
    let used: Vec<&CurveColumns> = curves
        .iter()
        .take(if design.sharp { 2 } else { 1 })
        .collect();
    // per curve: scale, offset, contact time, then the drift and the shape functions
    let per_curve = |c: &CurveColumns| {
        3 + usize::from(design.drift) + if design.shape { c.shape.len() } else { 0 }
    };
    let k = free.len() + used.iter().map(|c| per_curve(c)).sum::<usize>();
    let mut info = DMatrix::<f64>::zeros(k, k);
    let mut base = free.len();
    for c in &used {
        let peak = c.force.iter().fold(0.0f64, |a, f| a.max(f.abs()));
        let sigma = noise * design.noise_factor * peak;
        let shape_base = base + 3 + usize::from(design.drift);
        let n = c.force.len();
        for i in 0..n {
            let mut row = vec![0.0; k];
            for (q, &j) in free.iter().enumerate() {
                row[q] = c.params[j][i];
            }
            row[base] = c.force[i]; // scale: F (1 + a)
            row[base + 1] = 1.0; // offset
            row[base + 2] = c.shift[i];
            if design.drift {
                row[base + 3] = c.time_s[i];
            }
            if design.shape {
                for (m, phi) in c.shape.iter().enumerate() {
                    row[shape_base + m] = phi[i];
                }
            }
            for a in 0..k {
                if row[a] == 0.0 {
                    continue;
                }
                for b in 0..k {
                    info[(a, b)] += row[a] * row[b] / (sigma * sigma);
                }
            }
        }
        // a known force scale: a prior of sd 1e-9 pins the nuisance
        let scale_sd = if design.scale { c.scale_sd } else { 1e-9 };
        info[(base, base)] += 1.0 / scale_sd.powi(2);
        info[(base + 1, base + 1)] += 1.0 / (OFFSET_PRIOR_NO_APPROACH * peak).powi(2);
        info[(base + 2, base + 2)] += 1.0 / CONTACT_SHIFT_PRIOR_S.powi(2);
        if design.drift {
            info[(base + 3, base + 3)] += 1.0 / (DRIFT_PRIOR_PER_S * peak).powi(2);
        }
        if design.shape {
            for m in 0..c.shape.len() {
                info[(shape_base + m, shape_base + m)] += 1.0 / c.shape_sd.powi(2);
            }
        }
        base += per_curve(c);
    }
    if design.box_prior {
        for q in 0..free.len() {
            info[(q, q)] += 12.0; // a uniform on [0, 1] has variance 1/12
        }
    }
    let cov = info
        .clone()
        .cholesky()
        .map(|c| c.inverse())
        .unwrap_or_else(|| DMatrix::from_element(k, k, f64::INFINITY));
    let mut out = vec![f64::NAN; names.len()];
    for (q, &j) in free.iter().enumerate() {
        out[j] = log_widths[j] * cov[(q, q)].max(0.0).sqrt();
    }
    out
}

/// Chance that a Gaussian estimate of log-sd `sd` lands within relative `tol`.
fn within(sd: f64, tol: f64) -> f64 {
    if !sd.is_finite() {
        return 0.0;
    }
    let z = (1.0 + tol).ln() / sd.max(1e-12);
    2.0 * normal_cdf(z) - 1.0
}

fn median(mut v: Vec<f64>) -> f64 {
    v.retain(|x| !x.is_nan());
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    let m = v.len() / 2;
    if v.len() % 2 == 1 {
        v[m]
    } else {
        0.5 * (v[m - 1] + v[m])
    }
}

fn main() -> std::result::Result<(), Box<dyn std::error::Error>> {
    let args = Args::from_env();
    let usage =
        "usage: information_bounds HOLDOUT_DIR MODEL_DIR [--n N] [--noise F] [--hold S] [--step H]";
    let (Some(holdout), Some(model_dir)) = (args.get(0), args.get(1)) else {
        return Err(usage.into());
    };
    let n: usize = args.parse_or("--n", 12)?;
    let noise: f64 = args.parse_or("--noise", 0.01)?;
    let hold: f64 = args.parse_or("--hold", 50.0)?;
    let h_u: f64 = args.parse_or("--step", 0.01)?;
    if !(noise > 0.0 && hold > 0.0 && n > 0 && h_u > 0.0 && h_u < 0.1) {
        return Err(format!("--n, --noise, --hold positive, --step in (0, 0.1); {usage}").into());
    }
    // the truths: a held-out set's parameters, or the demo's oocytes
    let truths: Vec<(String, BTreeMap<String, f64>)> = if holdout == "demo" {
        DEMO_OOCYTES
            .iter()
            .map(|o| (o.name.to_string(), o.parameters()))
            .collect()
    } else {
        Dataset::load(holdout.as_ref())?
            .records
            .iter()
            .map(|r| (r.id.to_string(), r.parameters.clone()))
            .collect()
    };
    let model = load_model(model_dir.as_ref())?;
    let space = model.card().space.clone();
    let names = space.names();
    let log_widths: Vec<f64> = space
        .parameters()
        .iter()
        .map(|p| (p.from_unit(1.0) / p.from_unit(0.0)).ln())
        .collect();
    let options = CalibrationOptions::default();
    let protocol = ProtocolSpec {
        depth_um: 10.0,
        rate_um_per_s: 1.0,
        hold_s: hold,
        sample_dt_s: 0.5,
    };
    let tmp = tempfile::tempdir()?;
    let dir = tmp.path().to_path_buf();
    let draw = MeasurementModel::none().draw(&mut Rng::new(1), 0);
    let mut all: Vec<Vec<Vec<f64>>> = vec![Vec::new(); DESIGNS.len()];
    let mut ids = Vec::new();
    for (id, truth) in truths.iter().take(n) {
        // a placeholder record for the sample times; the forces come from the fit's model
        let mut curves = Vec::new();
        for ind in [Indenter::Flat, Indenter::Sharp] {
            let n_s = (protocol.ramp_s() + hold) / protocol.sample_dt_s;
            let time_s: Vec<f64> = (0..=n_s.round() as usize)
                .map(|i| i as f64 * protocol.sample_dt_s)
                .collect();
            let force_nn = time_s.iter().map(|&t| 1.0 + t).collect();
            let h = calib::surrogate::ForceHistory { time_s, force_nn };
            curves.push((ind, h, protocol));
        }
        let path = write_experiment(
            &dir,
            &format!("bound_{id}"),
            &curves,
            &draw,
            None,
            Geometry::default(),
        )?;
        let exp = Experiment::from_file(&path, &Metadata::default())?;
        let unit = space.normalise(&space.values_from_map(truth)?)?;
        let cols: Vec<CurveColumns> = exp
            .curves
            .iter()
            .map(|c| columns(&exp, c, truth, &unit, &space, &options, h_u))
            .collect::<Result<_>>()?;
        for (d, design) in DESIGNS.iter().enumerate() {
            all[d].push(bounds(&cols, design, &names, &log_widths, noise));
        }
        ids.push(id.clone());
        eprintln!("oocyte {id} done");
    }
    let n_ok = ids.len();
    println!(
        "Cramér-Rao bounds at {n_ok} oocytes, noise {:.1} % of the peak, {hold} s hold",
        100.0 * noise
    );
    println!();
    print!("| design |");
    for name in &names {
        print!(" {name} sd |");
    }
    for (t, tol) in TARGETS {
        print!(" {t} within {:.0} % |", 100.0 * tol);
    }
    println!();
    println!("|---|{}", "---|".repeat(names.len() + TARGETS.len()));
    for (d, design) in DESIGNS.iter().enumerate() {
        print!("| {} |", design.name);
        for j in 0..names.len() {
            let m = median(all[d].iter().map(|b| b[j]).collect());
            if m.is_nan() {
                print!(" known |");
            } else {
                print!(" {:.1} % |", 100.0 * m);
            }
        }
        for (t, tol) in TARGETS {
            let j = names
                .iter()
                .position(|x| x == t)
                .ok_or("target not in space")?;
            let e: f64 = all[d].iter().map(|b| within(b[j], tol)).sum();
            print!(" {e:.1} / {n_ok} |");
        }
        println!();
    }
    println!();
    println!("Per oocyte, flat + sharp: relative sd of g_zs, g_zd, k_z, kappa_z");
    println!();
    println!("| id | g_zs | g_zd | k_z | kappa_z |");
    println!("|---|---|---|---|---|");
    let col = |t: &str| names.iter().position(|x| x == t);
    let pair = DESIGNS
        .iter()
        .position(|d| d.name == PAIR.name)
        .ok_or("no flat + sharp design")?;
    for (i, id) in ids.iter().enumerate() {
        let b = &all[pair][i];
        let f = |t: &str| col(t).map_or(f64::NAN, |j| 100.0 * b[j]);
        println!(
            "| {id} | {:.1} % | {:.1} % | {:.1} % | {:.0} % |",
            f("g_zs"),
            f("g_zd"),
            f("k_z"),
            f("kappa_z")
        );
    }
    Ok(())
}
