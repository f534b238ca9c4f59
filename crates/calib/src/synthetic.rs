//! Synthetic experiments with a known truth: oocytes from where measured oocytes lie,
//! simulated on meshes finer than a calibration uses and recorded through the validation
//! measurement model ([`crate::measurement`]), written as experiment files with the truth
//! in their sidecars. The experiments `oocyte demo` calibrates are made this way
//! ([`demo_experiments`]).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

use surrogate::rng::Rng;
use surrogate::{ForceHistory, MeasurementDraw, MeasurementModel, ParameterPoint};

use crate::dataset::apply;
use crate::error::{Result, invalid};
use crate::experiment::{Geometry, Indenter};
use crate::files::create_dir;
use crate::measurement::write_experiment;
use crate::scene::{IndenterSpec, SHARP_TIP_RADIUS_UM, Scene};
use crate::simulate::{SimulationOptions, simulate};

/// One synthetic oocyte: its six parameters and whether it is also indented by the sharp
/// tip.
#[derive(Debug, Clone, PartialEq)]
pub struct SyntheticOocyte {
    /// Experiment name (its file stem).
    pub name: &'static str,
    /// Parameters in the order of [`PARAMETER_NAMES`] (kPa, 1/s).
    pub values: [f64; 6],
    /// Also a sharp curve (`<name>_sharp.csv`).
    pub sharp: bool,
}

impl SyntheticOocyte {
    /// The parameters by name ([`PARAMETER_NAMES`]), kPa and 1/s.
    pub fn parameters(&self) -> BTreeMap<String, f64> {
        PARAMETER_NAMES
            .iter()
            .zip(self.values)
            .map(|(n, v)| (n.to_string(), v))
            .collect()
    }
}

/// Parameter order of [`SyntheticOocyte::values`].
pub const PARAMETER_NAMES: [&str; 6] = ["g_zs", "g_zd", "k_z", "kappa_z", "g_c", "k_c"];

/// The demo's five oocytes, around the paper's Table 2 zona (the first is Table 2's, with
/// kappa_z 40 kPa, g_c 0.1 kPa and k_c 1 1/s); the last two with a sharp curve.
pub const DEMO_OOCYTES: [SyntheticOocyte; 5] = [
    SyntheticOocyte {
        name: "oocyte1",
        values: [1.3, 0.51, 0.112, 40.0, 0.1, 1.0],
        sharp: false,
    },
    SyntheticOocyte {
        name: "oocyte2",
        values: [1.05, 0.42, 0.09, 25.0, 0.05, 0.5],
        sharp: false,
    },
    SyntheticOocyte {
        name: "oocyte3",
        values: [1.9, 0.75, 0.2, 70.0, 0.2, 2.0],
        sharp: false,
    },
    SyntheticOocyte {
        name: "oocyte4",
        values: [1.2, 0.62, 0.08, 50.0, 0.15, 0.3],
        sharp: true,
    },
    SyntheticOocyte {
        name: "oocyte5",
        values: [1.6, 0.4, 0.3, 15.0, 0.03, 1.5],
        sharp: true,
    },
];

/// The demo's measurement of oocyte `k`: 1 % white noise, a baseline offset of up to 5 % of
/// the peak drifting up to 0.02 %/s, a 6 s approach in raw positions for odd `k` (contact
/// found from the force), an instrument's contact up to 0.2 s off for the others.
pub fn demo_draw(k: usize) -> MeasurementDraw {
    let mm = MeasurementModel {
        approach_probability: 0.0,
        ..MeasurementModel::validation()
    };
    let mut d = mm.draw(&mut Rng::new(2000 + k as u64), 0);
    if k % 2 == 1 {
        d.approach_s = Some(6.0);
    }
    d
}

/// Simulates `oocyte` (default oocyte scene, 10 um at 1 um/s, 50 s hold) with the flat
/// indenter on `flat_mesh` and, if it has one, the sharp tip on `sharp_mesh`, records the
/// curves with `draw` and writes `dir/<name>.csv` (+ `_sharp.csv`) and the sidecar with the
/// truth. Returns the main CSV's path.
pub fn write_synthetic(
    dir: &Path,
    oocyte: &SyntheticOocyte,
    draw: &MeasurementDraw,
    flat_mesh: &str,
    sharp_mesh: &str,
) -> Result<PathBuf> {
    let values = oocyte.parameters();
    let point = ParameterPoint {
        id: 0,
        values: values.clone(),
    };
    let flat = (Indenter::Flat, IndenterSpec::Flat, flat_mesh);
    let sharp = (
        Indenter::Sharp,
        IndenterSpec::Sphere {
            radius_um: SHARP_TIP_RADIUS_UM,
        },
        sharp_mesh,
    );
    let kinds = if oocyte.sharp {
        vec![flat, sharp]
    } else {
        vec![flat]
    };
    let mut curves = Vec::with_capacity(kinds.len());
    for (ind, spec, preset) in kinds {
        let mut scene = Scene::default_oocyte(spec);
        scene.mesh.preset = Some(preset.into());
        let scene = apply(&scene, &point).map_err(|e| invalid("parameters", oocyte.name, e))?;
        let r = simulate(&scene, &SimulationOptions::default())?;
        let h = ForceHistory {
            time_s: r.force.iter().map(|f| f.time_s).collect(),
            force_nn: r.force.iter().map(|f| f.force_nn).collect(),
        };
        curves.push((ind, h, scene.protocol));
    }
    write_experiment(
        dir,
        oocyte.name,
        &curves,
        draw,
        Some(&values),
        Geometry::default(),
    )
}

/// Writes the demo's experiments ([`DEMO_OOCYTES`], [`demo_draw`]) into `dir`: flat curves
/// simulated on the balanced mesh, sharp curves on the reference mesh (finer than a
/// calibration's fast and balanced). `on_done(path, seconds)` after each oocyte.
pub fn demo_experiments(dir: &Path, on_done: &dyn Fn(&Path, f64)) -> Result<Vec<PathBuf>> {
    create_dir(dir)?;
    let mut paths = Vec::with_capacity(DEMO_OOCYTES.len());
    for (k, oocyte) in DEMO_OOCYTES.iter().enumerate() {
        let t0 = Instant::now();
        let path = write_synthetic(dir, oocyte, &demo_draw(k), "balanced", "reference")?;
        on_done(&path, t0.elapsed().as_secs_f64());
        paths.push(path);
    }
    Ok(paths)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn demo_draws_alternate_between_an_approach_and_an_instrument_contact() {
        for k in 0..4 {
            let d = demo_draw(k);
            assert_eq!(d.approach_s.is_some(), k % 2 == 1, "oocyte {k}");
        }
        // the draws are seeded: the same oocyte gets the same record
        assert_eq!(format!("{:?}", demo_draw(2)), format!("{:?}", demo_draw(2)));
    }
}
