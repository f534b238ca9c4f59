//! Stage 4, the run: the times the solver must land on, what it records, and the ramp and
//! hold as one or two runs with their step options.

use axifem::contact::RigidContact;
use axifem::{History, Outputs, RunOutput, Sampling, Simulation, StepOptions};

use crate::error::{Error, Result};
use crate::scene::{IndenterSpec, Scene, StepSampling};

/// Largest time step (s) of interpolated sampling ([`StepSampling::Interpolated`]); the
/// error estimate chooses the steps below it.
pub const INTERPOLATED_DT_MAX_S: f64 = 10.0;

/// Depth, in radii of a sphere indenter, beyond which a failed run gets the deep-sphere hint
/// ([`Error::DeepSphere`]). Measured failures of the 5 um sphere: 8.65-9.76 um on the soft,
/// nearly incompressible zona corners of the default space; 11.0-14.1 um (fast to
/// reference mesh) in a one-body sphere of G = 1 kPa, nu = 0.45; 10 and 2 um spheres fail
/// at 2.1-2.4 radii.
pub const DEEP_SPHERE_RADII: f64 = 1.5;

/// The times of a run: the force samples after t = 0, and every time a step ends on.
pub(super) struct Schedule {
    /// Sample times (s) after t = 0.
    pub samples: Vec<f64>,
    /// The samples, the contour times and the end of the ramp (a kink), sorted, without
    /// duplicates: the times the run records.
    pub times: Vec<f64>,
}

impl Schedule {
    pub(super) fn new(scene: &Scene) -> Self {
        let p = &scene.protocol;
        let n = p.sample_count();
        let samples: Vec<f64> = (1..n).map(|i| i as f64 * p.sample_dt_s).collect();
        let mut times = samples.clone();
        times.extend(
            scene
                .output
                .contours_at_s
                .iter()
                .copied()
                .filter(|&t| t > 0.0),
        );
        times.push(p.ramp_s());
        times.sort_by(f64::total_cmp);
        times.dedup_by(|a, b| (*a - *b).abs() <= 1e-9 * (1.0 + b.abs()));
        Schedule { samples, times }
    }

    /// Whether `t` is one of the force samples.
    pub(super) fn is_sample(&self, t: f64) -> bool {
        self.samples
            .iter()
            .any(|&s| (s - t).abs() <= 1e-9 * (1.0 + t.abs()))
    }
}

/// What the run records: every time of the schedule, the support's reaction, the surfaces
/// (`outer`, and `interface` where the mesh has one) at the contour times, with the scene's
/// sampling.
pub(super) fn outputs(
    scene: &Scene,
    sim: &Simulation,
    schedule: &Schedule,
    support_set: Option<&str>,
) -> Outputs {
    let times = &schedule.times;
    let mut surfaces = vec!["outer".to_string()];
    if sim.mesh().edge_sets.contains_key("interface") {
        surfaces.push("interface".into());
    }
    Outputs {
        sample_times: times.clone(),
        reaction_sets: support_set.map(|s| vec![s.to_string()]).unwrap_or_default(),
        surfaces: if scene.output.contours_at_s.is_empty() {
            Vec::new()
        } else {
            surfaces
        },
        surface_times: scene
            .output
            .contours_at_s
            .iter()
            .filter_map(|&t| {
                times
                    .iter()
                    .copied()
                    .find(|&s| (s - t).abs() <= 1e-9 * (1.0 + t.abs()))
            })
            .collect(),
        sampling: match scene.solver.sampling.unwrap_or_default() {
            StepSampling::Interpolated => Sampling::Interpolated {
                tolerance: scene.solver.step_tolerance_in_use(),
            },
            StepSampling::Stepped => Sampling::Stepped,
        },
    }
}

/// Runs the ramp and the hold. The ramp's step is capped at `solver.ramp_rate_step` over
/// `fastest_rate` (1/s). Ramp and hold are two runs when the ramp's step is capped below the
/// hold's: always when interpolating (the ramp steps onto its samples, capped: the contact
/// force is rough at the scale of the surface nodes as they touch, and interpolating it
/// between steps would cost more accuracy than the steps save; the hold by the error
/// estimate), and when stepping with a cap below the sample interval. A failure deeper than
/// [`DEEP_SPHERE_RADII`] sphere radii along `travel` gets the deep-sphere hint. `defaults`:
/// the step options the simulation was made with.
pub(super) fn run(
    scene: &Scene,
    sim: &mut Simulation,
    contact: &mut RigidContact,
    outputs: &Outputs,
    (defaults, fastest_rate): (StepOptions, f64),
    travel: &History,
) -> Result<RunOutput> {
    let p = &scene.protocol;
    let failed = |e| deep_sphere(e, scene.indenter, travel);
    let cap = scene.solver.ramp_rate_step_in_use() / fastest_rate;
    let ramp_end = p.ramp_s() * (1.0 + 1e-12);
    let split = |keep_ramp: bool, sampling: Sampling| Outputs {
        sample_times: outputs
            .sample_times
            .iter()
            .copied()
            .filter(|&t| (t <= ramp_end) == keep_ramp)
            .collect(),
        surface_times: outputs
            .surface_times
            .iter()
            .copied()
            .filter(|&t| (t <= ramp_end) == keep_ramp)
            .collect(),
        sampling,
        ..outputs.clone()
    };
    let capped = |dt_max: f64| StepOptions {
        dt_initial: defaults.dt_initial.min(dt_max),
        dt_min: defaults.dt_min.min(dt_max),
        dt_max,
        ..defaults
    };
    let phases = match outputs.sampling {
        Sampling::Interpolated { .. } => Some((
            cap.min(defaults.dt_max),
            StepOptions {
                dt_max: defaults.dt_max.max(INTERPOLATED_DT_MAX_S),
                ..defaults
            },
        )),
        Sampling::Stepped if cap < p.sample_dt_s.min(defaults.dt_max) && p.ramp_s() > 0.0 => {
            Some((cap, defaults))
        }
        Sampling::Stepped => None,
    };
    let run = match phases {
        Some((ramp_dt, hold_steps)) => {
            let mut run = RunOutput::default();
            if p.ramp_s() > 0.0 {
                sim.set_step_options(capped(ramp_dt))?;
                run = sim
                    .run_with(&split(true, Sampling::Stepped), contact)
                    .map_err(failed)?;
            }
            let hold = split(false, outputs.sampling);
            if !hold.sample_times.is_empty() {
                sim.set_step_options(hold_steps)?;
                let rest = sim.run_with(&hold, contact).map_err(failed)?;
                run.reaction_sets = rest.reaction_sets;
                run.samples.extend(rest.samples);
                run.surfaces.extend(rest.surfaces);
                run.stats = rest.stats;
            }
            run
        }
        None => sim.run_with(outputs, contact).map_err(failed)?,
    };
    Ok(run)
}

/// The solver's error, with the deep-sphere hint ([`Error::DeepSphere`]) when a sphere
/// indenter (moved by `travel`, um over s) failed more than [`DEEP_SPHERE_RADII`] radii deep.
fn deep_sphere(e: axifem::Error, indenter: IndenterSpec, travel: &History) -> Error {
    match (indenter, &e) {
        (IndenterSpec::Sphere { radius_um }, axifem::Error::StepFailed { time, .. }) => {
            let depth_um = travel.at(*time);
            if depth_um > DEEP_SPHERE_RADII * radius_um {
                Error::DeepSphere {
                    source: e,
                    radius_um,
                    depth_um,
                }
            } else {
                Error::Solver(e)
            }
        }
        _ => Error::Solver(e),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::IndenterSpec;

    /// The default scenes' indenter travel: 10 um at 1 um/s, then the hold.
    fn hint(e: axifem::Error, indenter: IndenterSpec) -> Error {
        let travel = History::try_new(&[(0.0, 0.0), (10.0, 10.0)]).unwrap();
        deep_sphere(e, indenter, &travel)
    }

    fn step_failed(time: f64) -> axifem::Error {
        axifem::Error::StepFailed {
            time,
            dt: 1e-9,
            reason: "Newton did not converge".into(),
        }
    }

    /// The deep-sphere hint names the depth of the failure, and only for a sphere deeper
    /// than 1.5 radii (the default sharp scene: 5 um sphere, 10 um at 1 um/s).
    #[test]
    fn deep_sphere_hint_only_beyond_one_and_a_half_radii() {
        let sharp = IndenterSpec::Sphere { radius_um: 5.0 };
        match hint(step_failed(9.5), sharp) {
            Error::DeepSphere {
                radius_um,
                depth_um,
                ..
            } => {
                assert_eq!(radius_um, 5.0);
                assert!((depth_um - 9.5).abs() < 1e-12, "{depth_um}");
            }
            e => panic!("expected the hint: {e}"),
        }
        // in the hold: the full depth
        match hint(step_failed(30.0), sharp) {
            Error::DeepSphere { depth_um, .. } => assert!((depth_um - 10.0).abs() < 1e-12),
            e => panic!("expected the hint: {e}"),
        }
        assert!(matches!(
            hint(step_failed(8.5), sharp),
            Error::DeepSphere { .. }
        ));
        assert!(matches!(hint(step_failed(7.4), sharp), Error::Solver(_)));
        assert!(matches!(
            hint(step_failed(9.5), IndenterSpec::Flat),
            Error::Solver(_)
        ));
        let other = axifem::Error::NonFinite { what: "residual" };
        assert!(matches!(hint(other, sharp), Error::Solver(_)));
    }
}
