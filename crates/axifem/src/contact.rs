//! Frictionless contact of the cell's outer surface with rigid indenters, by exact Lagrange
//! multipliers and an active set (issue 5).
//!
//! Each active node carries the constraint that it lies on the rigid surface, imposed exactly
//! by elimination in a nodal frame rotated to the surface normal ([`NodalConstraint`]); the
//! multiplier is the normal component of the nodal residual (a ring force in nN, the
//! `2 pi R` weighting included). After each converged Newton solve the active set is updated:
//! active nodes pulled by the indenter (negative multiplier) are released, inactive nodes that
//! penetrate are activated, and on a curved indenter the normals of active nodes are moved to
//! their new positions; the solve is repeated until nothing changes. So at a converged step
//! every active node is on the surface (to round-off for a flat indenter, below
//! `gap_tolerance` on a sphere), every multiplier is non-negative, and no inactive node
//! penetrates by more than `gap_tolerance`.
//!
//! Geometry: the indenter moves along -z; `travel(t)` (um, positive down) is measured from
//! first contact with the undeformed surface, found from the mesh.

use crate::{ActiveSet, History, NodalConstraint, StateView};

/// The shape of a rigid indenter (or a rigid support plate).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum RigidShape {
    /// A plane normal to z; below it (indenter) or above it (support plate) is the body.
    Flat,
    /// A sphere of radius `radius_um` centred on the axis.
    Sphere {
        /// Radius, um.
        radius_um: f64,
    },
}

/// Which side of the body a rigid surface touches.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Side {
    /// Above the body (an indenter coming down onto the top pole).
    Top,
    /// Below the body (a support plate under the far pole).
    Bottom,
}

/// One rigid obstacle: shape, side, and its position over time.
#[derive(Debug, Clone, PartialEq)]
pub struct RigidObstacle {
    /// Shape.
    pub shape: RigidShape,
    /// Side of the body it touches.
    pub side: Side,
    /// Height (um) of its lowest point (Top) or highest point (Bottom) at first contact.
    pub z_contact: f64,
    /// Travel toward the body (um) versus time (s), from first contact.
    pub travel: History,
}

impl RigidObstacle {
    /// A rigid obstacle touching the undeformed surface `nodes` (reference (r, z), um) at
    /// first contact: the highest point for a top obstacle, the lowest for a bottom one.
    pub fn touching(
        shape: RigidShape,
        side: Side,
        nodes: &[[f64; 2]],
        candidates: &[usize],
        travel: History,
    ) -> Self {
        let sign = match side {
            Side::Top => 1.0,
            Side::Bottom => -1.0,
        };
        let mut best = f64::NEG_INFINITY;
        for &i in candidates {
            let [r, z] = nodes[i];
            let h = match shape {
                RigidShape::Flat => sign * z,
                RigidShape::Sphere { radius_um: a } => {
                    if r >= a {
                        continue;
                    }
                    // centre height at touch minus the radius
                    sign * z + (a * a - r * r).sqrt() - a
                }
            };
            best = best.max(h);
        }
        RigidObstacle {
            shape,
            side,
            z_contact: sign * best,
            travel,
        }
    }

    fn sign(&self) -> f64 {
        match self.side {
            Side::Top => 1.0,
            Side::Bottom => -1.0,
        }
    }

    /// Height of the surface's extreme point (lowest for Top) at time `t`, um.
    pub fn z_at(&self, t: f64) -> f64 {
        self.z_contact - self.sign() * self.travel.at(t)
    }

    /// Signed gap (um, positive = separated) of the point `x` and the unit normal of the
    /// rigid surface at its closest point, pointing into the body.
    pub fn gap(&self, x: [f64; 2], t: f64) -> (f64, [f64; 2]) {
        let s = self.sign();
        let z0 = self.z_at(t);
        match self.shape {
            RigidShape::Flat => (s * (z0 - x[1]), [0.0, -s]),
            RigidShape::Sphere { radius_um: a } => {
                let c = [0.0, z0 + s * a];
                let d = [x[0] - c[0], x[1] - c[1]];
                let len = (d[0] * d[0] + d[1] * d[1]).sqrt();
                if len < 1e-300 {
                    return (-a, [0.0, -s]);
                }
                (len - a, [d[0] / len, d[1] / len])
            }
        }
    }

    /// The constraint that puts node `node` (reference `x_ref`) on the surface along `n`.
    fn constraint(&self, node: usize, x_ref: [f64; 2], n: [f64; 2], t: f64) -> NodalConstraint {
        let s = self.sign();
        let z0 = self.z_at(t);
        let value = match self.shape {
            // (X + u) . n = -s z0  with n = (0, -s)
            RigidShape::Flat => -s * z0 - (x_ref[0] * n[0] + x_ref[1] * n[1]),
            // (X + u - c) . n = a
            RigidShape::Sphere { radius_um: a } => {
                let c = [0.0, z0 + s * a];
                a - ((x_ref[0] - c[0]) * n[0] + (x_ref[1] - c[1]) * n[1])
            }
        };
        NodalConstraint {
            node,
            normal: n,
            value,
        }
    }
}

/// Tolerances of the active set.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContactTolerances {
    /// Largest penetration (um) accepted at an inactive node, and largest gap error at an
    /// active node on a curved surface before its normal is updated. Default 1e-11.
    pub gap: f64,
    /// A multiplier below `-force * max(multiplier)` releases its node. Default 1e-9.
    pub force: f64,
    /// Largest change (sum of the component changes) of an active node's normal on a curved
    /// surface before its frame is moved again. The constraint force is exactly along the
    /// imposed normal, so equilibrium holds regardless; this bounds the tangential (friction
    /// like) error to `normal` times the multiplier, and the gap error to
    /// `radius * normal^2 / 2`. Default 1e-7.
    pub normal: f64,
    /// A node that changed status this many times in one step is frozen (no chatter).
    /// Default 6.
    pub max_flips: u8,
}

impl Default for ContactTolerances {
    fn default() -> Self {
        ContactTolerances {
            gap: 1e-11,
            force: 1e-9,
            normal: 1e-7,
            max_flips: 6,
        }
    }
}

/// State of one accepted step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContactRecord {
    /// Time, s.
    pub time: f64,
    /// Travel of the obstacle beyond first contact, um.
    pub travel: f64,
    /// Axial contact force, nN, positive when the obstacle pushes the body (toward -z for a
    /// top obstacle): the sum of the multipliers' axial components (ring forces, the
    /// `2 pi R` weighting included).
    pub force: f64,
    /// Sum of the multipliers themselves (normal ring forces), nN.
    pub normal_force_sum: f64,
    /// Active nodes.
    pub active: usize,
    /// Largest |gap| at an active node, um.
    pub max_active_gap: f64,
    /// Largest penetration at an inactive node, um (0 if none).
    pub max_inactive_penetration: f64,
    /// Smallest multiplier of an active node, nN.
    pub min_multiplier: f64,
}

/// Exact frictionless contact of a set of surface nodes with rigid obstacles: an
/// [`ActiveSet`] for [`crate::Simulation::run_with`].
#[derive(Debug, Clone)]
pub struct RigidContact {
    obstacles: Vec<RigidObstacle>,
    candidates: Vec<usize>,
    /// per obstacle, per candidate: active, its normal, flips this step
    active: Vec<Vec<bool>>,
    normals: Vec<Vec<[f64; 2]>>,
    flips: Vec<Vec<u8>>,
    tolerances: ContactTolerances,
    records: Vec<Vec<ContactRecord>>,
}

impl RigidContact {
    /// Contact of `candidates` (node indices of the outer surface) with `obstacles`.
    pub fn new(
        obstacles: Vec<RigidObstacle>,
        candidates: Vec<usize>,
        tolerances: ContactTolerances,
    ) -> Self {
        let n = candidates.len();
        let m = obstacles.len();
        RigidContact {
            obstacles,
            candidates,
            active: vec![vec![false; n]; m],
            normals: vec![vec![[0.0, 0.0]; n]; m],
            flips: vec![vec![0; n]; m],
            tolerances,
            records: vec![Vec::new(); m],
        }
    }

    /// The obstacles.
    pub fn obstacles(&self) -> &[RigidObstacle] {
        &self.obstacles
    }

    /// Accepted steps of obstacle `k`, in order (the last record at a time is the accepted one).
    pub fn records(&self, k: usize) -> &[ContactRecord] {
        &self.records[k]
    }

    /// The record of obstacle `k` at time `t` (s), if a step ended there.
    pub fn record_at(&self, k: usize, t: f64) -> Option<&ContactRecord> {
        self.records[k]
            .iter()
            .rev()
            .find(|r| (r.time - t).abs() <= 1e-12 * (1.0 + t.abs()))
    }

    /// Active nodes of obstacle `k` now.
    pub fn active_nodes(&self, k: usize) -> Vec<usize> {
        self.candidates
            .iter()
            .zip(&self.active[k])
            .filter(|(_, a)| **a)
            .map(|(n, _)| *n)
            .collect()
    }

    fn position(view: &StateView<'_>, node: usize) -> [f64; 2] {
        let x = view.reference[node];
        [
            x[0] + view.displacement[2 * node],
            x[1] + view.displacement[2 * node + 1],
        ]
    }

    fn rebuild(&self, view: &StateView<'_>, constraints: &mut Vec<NodalConstraint>) {
        constraints.clear();
        for (k, ob) in self.obstacles.iter().enumerate() {
            for (j, &node) in self.candidates.iter().enumerate() {
                if self.active[k][j] {
                    constraints.push(ob.constraint(
                        node,
                        view.reference[node],
                        self.normals[k][j],
                        view.time,
                    ));
                }
            }
        }
    }

    fn record(&mut self, view: &StateView<'_>) {
        for (k, ob) in self.obstacles.iter().enumerate() {
            let mut rec = ContactRecord {
                time: view.time,
                travel: ob.travel.at(view.time),
                force: 0.0,
                normal_force_sum: 0.0,
                active: 0,
                max_active_gap: 0.0,
                max_inactive_penetration: 0.0,
                min_multiplier: f64::INFINITY,
            };
            for (j, &node) in self.candidates.iter().enumerate() {
                let (g, _) = ob.gap(Self::position(view, node), view.time);
                if self.active[k][j] {
                    let n = self.normals[k][j];
                    let lambda =
                        view.residual[2 * node] * n[0] + view.residual[2 * node + 1] * n[1];
                    rec.force -= ob.sign() * lambda * n[1];
                    rec.normal_force_sum += lambda;
                    rec.active += 1;
                    rec.max_active_gap = rec.max_active_gap.max(g.abs());
                    rec.min_multiplier = rec.min_multiplier.min(lambda);
                } else if g < 0.0 {
                    rec.max_inactive_penetration = rec.max_inactive_penetration.max(-g);
                }
            }
            if rec.active == 0 {
                rec.min_multiplier = 0.0;
            }
            let list = &mut self.records[k];
            while list.last().is_some_and(|r| r.time >= view.time) {
                list.pop();
            }
            list.push(rec);
        }
    }
}

impl ActiveSet for RigidContact {
    fn update(&mut self, view: &StateView<'_>, constraints: &mut Vec<NodalConstraint>) -> bool {
        let tol = self.tolerances;
        let mut changed = false;
        if !view.converged {
            // Start of a step: keep the active set, move it with the obstacles, and activate
            // nodes that the predicted motion makes penetrate.
            for k in 0..self.obstacles.len() {
                for j in 0..self.candidates.len() {
                    self.flips[k][j] = 0;
                    let x = Self::position(view, self.candidates[j]);
                    let (g, n) = self.obstacles[k].gap(x, view.time);
                    if self.active[k][j] || g < -tol.gap {
                        self.active[k][j] = true;
                        self.normals[k][j] = n;
                    }
                }
            }
            self.rebuild(view, constraints);
            return true;
        }
        for k in 0..self.obstacles.len() {
            let ob = &self.obstacles[k];
            let mut max_lambda: f64 = 0.0;
            for (j, &node) in self.candidates.iter().enumerate() {
                if self.active[k][j] {
                    let n = self.normals[k][j];
                    let lambda =
                        view.residual[2 * node] * n[0] + view.residual[2 * node + 1] * n[1];
                    max_lambda = max_lambda.max(lambda);
                }
            }
            for (j, &node) in self.candidates.iter().enumerate() {
                let x = Self::position(view, node);
                let (g, n) = ob.gap(x, view.time);
                let frozen = self.flips[k][j] >= tol.max_flips;
                if self.active[k][j] {
                    let m = self.normals[k][j];
                    let lambda =
                        view.residual[2 * node] * m[0] + view.residual[2 * node + 1] * m[1];
                    if lambda < -tol.force * max_lambda && !frozen {
                        self.active[k][j] = false;
                        self.flips[k][j] += 1;
                        changed = true;
                    } else if g.abs() > tol.gap
                        || (n[0] - m[0]).abs() + (n[1] - m[1]).abs() > tol.normal
                    {
                        // curved surface: move the frame to the node's new position
                        if matches!(ob.shape, RigidShape::Sphere { .. }) {
                            self.normals[k][j] = n;
                            changed = true;
                        }
                    }
                } else if g < -tol.gap && !frozen {
                    self.active[k][j] = true;
                    self.normals[k][j] = n;
                    self.flips[k][j] += 1;
                    changed = true;
                }
            }
        }
        if changed {
            self.rebuild(view, constraints);
        } else {
            self.record(view);
        }
        changed
    }
}
