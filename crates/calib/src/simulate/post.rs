//! Stage 5, post-processing: the contact's diagnostics (and the edge-overrun check), the
//! force history at the samples, the contours, and the summary.

use axifem::contact::RigidContact;
use axifem::{History, RunOutput};

use super::run::Schedule;
use super::{Contour, EDGE_OVERRUN_RADII, ForceSample};
use crate::error::{Error, Result};
use crate::scene::{IndenterSpec, Scene, SupportSpec};

/// The contact's worst values over every accepted step.
pub(super) struct ContactDiagnostics {
    /// Largest gap of an active node (um).
    pub max_active_gap_um: f64,
    /// Largest penetration of any node, active or not (um).
    pub max_penetration_um: f64,
    /// Largest penetration of the surface between its nodes (um).
    pub max_edge_penetration_um: f64,
    /// Smallest multiplier of a step with active nodes (nN; 0 when none was active).
    pub min_multiplier_nn: f64,
}

/// The diagnostics of `contact`; a sphere that went through the surface between nodes by
/// more than [`EDGE_OVERRUN_RADII`] radii fails the run ([`Error::EdgeOverrun`]).
pub(super) fn contact_diagnostics(
    scene: &Scene,
    contact: &RigidContact,
) -> Result<ContactDiagnostics> {
    let (mut gap, mut pen, mut min_mult) = (0.0f64, 0.0f64, f64::INFINITY);
    let mut edge_pen = 0.0f64;
    for rec in contact.records(0) {
        gap = gap.max(rec.max_active_gap);
        edge_pen = edge_pen.max(rec.max_edge_penetration);
        if let IndenterSpec::Sphere { radius_um } = scene.indenter
            && rec.max_edge_penetration > EDGE_OVERRUN_RADII * radius_um
        {
            return Err(Error::EdgeOverrun {
                radius_um,
                penetration_um: rec.max_edge_penetration,
                time_s: rec.time,
                depth_um: rec.travel,
            });
        }
        pen = pen
            .max(rec.max_inactive_penetration)
            .max(rec.max_penetration);
        if rec.active > 0 {
            min_mult = min_mult.min(rec.min_multiplier);
        }
    }
    Ok(ContactDiagnostics {
        max_active_gap_um: gap,
        max_penetration_um: pen,
        max_edge_penetration_um: edge_pen,
        min_multiplier_nn: if min_mult.is_finite() { min_mult } else { 0.0 },
    })
}

/// The force history (a zero row at t = 0, then the indenter's force at every sample, the
/// depth from `travel`) and the largest relative difference between the indenter's and the
/// support's force over the recorded times (the equilibrium error).
pub(super) fn force_history(
    scene: &Scene,
    run: &RunOutput,
    schedule: &Schedule,
    travel: &History,
) -> (Vec<ForceSample>, f64) {
    let mut force = vec![ForceSample {
        time_s: 0.0,
        depth_um: 0.0,
        force_nn: 0.0,
    }];
    let mut eq_err = 0.0f64;
    // the samples (stepped on, or interpolated from the steps)
    for (sample, &t) in run.samples.iter().zip(&schedule.times) {
        let indenter = sample.observed.first().copied().unwrap_or(0.0);
        let support = match scene.support {
            SupportSpec::Plate => sample.observed.get(1).copied().unwrap_or(0.0),
            _ => sample.reactions.first().map_or(0.0, |r| r[1]),
        };
        if indenter.abs() > 0.0 {
            eq_err = eq_err.max((indenter - support).abs() / indenter.abs());
        }
        if schedule.is_sample(t) {
            force.push(ForceSample {
                time_s: t,
                depth_um: travel.at(t),
                force_nn: indenter,
            });
        }
    }
    (force, eq_err)
}

/// The recorded surfaces as contours.
pub(super) fn contours(run: &RunOutput) -> Vec<Contour> {
    run.surfaces
        .iter()
        .map(|s| Contour {
            name: s.edge_set.clone(),
            time_s: s.time,
            points: s.points.clone(),
        })
        .collect()
}
