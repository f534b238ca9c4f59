//! Boundary conditions, loads and their time histories.

use crate::error::{Error, Result};

/// Displacement component in the global (r, z) frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum Component {
    /// Radial, u_r.
    R,
    /// Axial, u_z.
    Z,
}

impl Component {
    /// Dof offset within a node (0 = r, 1 = z).
    pub fn offset(self) -> usize {
        match self {
            Component::R => 0,
            Component::Z => 1,
        }
    }
}

/// Piecewise-linear function of time, constant beyond its first and last points.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct History {
    times: Vec<f64>,
    values: Vec<f64>,
}

impl History {
    /// From (time s, value) points with strictly increasing, finite times.
    pub fn try_new(points: &[(f64, f64)]) -> Result<History> {
        if points.is_empty() {
            return Err(Error::InvalidHistory {
                reason: "no points".into(),
            });
        }
        for w in points.windows(2) {
            if !(w[1].0 > w[0].0) {
                return Err(Error::InvalidHistory {
                    reason: format!("times must increase strictly ({} then {})", w[0].0, w[1].0),
                });
            }
        }
        if points.iter().any(|p| !p.0.is_finite() || !p.1.is_finite()) {
            return Err(Error::InvalidHistory {
                reason: "non-finite point".into(),
            });
        }
        Ok(History {
            times: points.iter().map(|p| p.0).collect(),
            values: points.iter().map(|p| p.1).collect(),
        })
    }

    /// Constant value for all times.
    pub fn constant(value: f64) -> History {
        History {
            times: vec![0.0],
            values: vec![value],
        }
    }

    /// Linear ramp from 0 at t = 0 to `value` at `t_ramp`, then held.
    pub fn ramp_hold(value: f64, t_ramp: f64) -> Result<History> {
        History::try_new(&[(0.0, 0.0), (t_ramp, value)])
    }

    /// Value at time `t`.
    pub fn at(&self, t: f64) -> f64 {
        let n = self.times.len();
        if t <= self.times[0] {
            return self.values[0];
        }
        if t >= self.times[n - 1] {
            return self.values[n - 1];
        }
        let k = self.times.partition_point(|&x| x <= t);
        let (t0, t1) = (self.times[k - 1], self.times[k]);
        let (v0, v1) = (self.values[k - 1], self.values[k]);
        v0 + (v1 - v0) * (t - t0) / (t1 - t0)
    }

    /// Kinks of the history (the solver steps on them exactly).
    pub fn breakpoints(&self) -> &[f64] {
        &self.times
    }
}

/// A boundary condition or load of a scene.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub enum Condition {
    /// Component held at zero on a node set (symmetry plane: `"equator"`, Z; pipette clamp:
    /// `"far_cap"`, R and Z).
    Fixed {
        /// Node set name.
        node_set: String,
        /// Component.
        component: Component,
    },
    /// Component prescribed (um) versus time on a node set.
    Prescribed {
        /// Node set name.
        node_set: String,
        /// Component.
        component: Component,
        /// Displacement history (um).
        displacement: History,
    },
    /// Follower pressure (kPa, positive pushes into the body) on an edge set.
    Pressure {
        /// Edge set name.
        edge_set: String,
        /// Pressure history (kPa).
        pressure: History,
    },
}

impl Condition {
    /// Symmetry plane z = 0 (node set `"equator"`): u_z = 0.
    pub fn symmetry_plane() -> Condition {
        Condition::Fixed {
            node_set: "equator".into(),
            component: Component::Z,
        }
    }
    /// Pipette: clamped far-pole cap (node set `"far_cap"`), both components.
    pub fn pipette() -> [Condition; 2] {
        [
            Condition::Fixed {
                node_set: "far_cap".into(),
                component: Component::R,
            },
            Condition::Fixed {
                node_set: "far_cap".into(),
                component: Component::Z,
            },
        ]
    }
}

/// A constraint `u . n = value` at one node in a frame rotated to the unit normal `n`
/// (the tangential component stays free). Imposed exactly by elimination; its multiplier is
/// the residual's normal component (nN), reported by `Simulation::nodal_reaction`.
/// This is the hook the frictionless contact ([`crate::contact`]) uses.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct NodalConstraint {
    /// Node index.
    pub node: usize,
    /// Unit normal (r, z).
    pub normal: [f64; 2],
    /// Prescribed normal displacement u . n (um).
    pub value: f64,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn history_interpolates_and_validates() {
        let h = History::try_new(&[(0.0, 0.0), (2.0, 4.0), (3.0, 4.0)]).unwrap();
        assert_eq!(h.at(-1.0), 0.0);
        assert_eq!(h.at(1.0), 2.0);
        assert_eq!(h.at(2.5), 4.0);
        assert_eq!(h.at(9.0), 4.0);
        let e = History::try_new(&[(1.0, 0.0), (1.0, 1.0)]).unwrap_err();
        assert_eq!(
            e.to_string(),
            "invalid history: times must increase strictly (1 then 1)"
        );
    }
}
