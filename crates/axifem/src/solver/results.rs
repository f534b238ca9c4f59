//! Accessors: the converged state, reactions, stresses.

use crate::element::{self, NDOF};
use crate::error::{Error, Result};
use crate::mesh::{Mesh, MeshExt};
use crate::output::SolverStats;

use super::Simulation;
use super::model::RegionFormulation;

impl Simulation {
    /// The mesh.
    pub fn mesh(&self) -> &Mesh {
        &self.model.mesh
    }
    /// Current time (s) of the last converged state.
    pub fn time(&self) -> f64 {
        self.state.time
    }
    /// Nodal displacements of the last converged state, (u_r, u_z) interleaved (um), 2 x n_nodes.
    pub fn displacement(&self) -> &[f64] {
        &self.state.u_n
    }
    /// Formulation of each region.
    pub fn region_formulations(&self) -> &[RegionFormulation] {
        &self.model.formulations
    }
    /// Solver statistics so far.
    pub fn stats(&self) -> &SolverStats {
        &self.stats
    }
    /// Deformed nodal coordinates (r, z), um.
    pub fn deformed_nodes(&self) -> Vec<[f64; 2]> {
        self.model
            .mesh
            .nodes
            .iter()
            .enumerate()
            .map(|(i, p)| {
                [
                    p[0] + self.state.u_n[2 * i],
                    p[1] + self.state.u_n[2 * i + 1],
                ]
            })
            .collect()
    }
    /// Deformed coordinates of an edge set's nodes, ordered along the set (um).
    pub fn deformed_surface(&self, edge_set: &str) -> Result<Vec<[f64; 2]>> {
        let ids = self.model.mesh.ordered_edge_nodes(edge_set)?;
        Ok(ids
            .iter()
            .map(|&i| {
                [
                    self.model.mesh.nodes[i][0] + self.state.u_n[2 * i],
                    self.model.mesh.nodes[i][1] + self.state.u_n[2 * i + 1],
                ]
            })
            .collect())
    }
    /// Internal minus external nodal force at the last converged state, global frame (nN):
    /// at constrained dofs this is the force the constraint applies to the body.
    pub fn nodal_residual(&self) -> &[f64] {
        &self.work.residual
    }
    /// Total reaction (r, z) in nN on a node set: the force the constraints apply to the
    /// body there, with the 2 pi r weighting (an indenter pushing down gives a negative z).
    pub fn reaction(&self, node_set: &str) -> Result<[f64; 2]> {
        let set = self
            .model
            .mesh
            .node_sets
            .get(node_set)
            .ok_or_else(|| Error::UnknownNodeSet {
                name: node_set.to_string(),
            })?;
        let mut f = [0.0; 2];
        for &i in set {
            f[0] += self.work.residual[2 * i];
            f[1] += self.work.residual[2 * i + 1];
        }
        Ok(f)
    }
    /// Multiplier of a nodal constraint: the residual's component along `normal` (nN).
    pub fn nodal_reaction(&self, node: usize, normal: [f64; 2]) -> f64 {
        self.work.residual[2 * node] * normal[0] + self.work.residual[2 * node + 1] * normal[1]
    }
    /// Mean stress (kPa, tension positive) on the P1 modes [1, (R-Rc)/h, (Z-Zc)/h] of each
    /// element (zeros for displacement elements).
    pub fn element_mean_stress(&self) -> &[[f64; 3]] {
        &self.work.element_mean_stress
    }
    /// Projected dilatation theta - 1 of each mixed element (P1 coefficients).
    pub fn element_dilatation(&self) -> &[[f64; 3]] {
        &self.work.element_dilatation
    }
    /// Internal variables of the last converged state, flat: per element, per quadrature point
    /// (9, or 16 for a linear element), `state_len` values.
    pub fn internal_state(&self) -> &[f64] {
        &self.state.state_n
    }
    /// Cauchy stress (rr, zz, tt, rz; kPa) at the Gauss points of every element (9, or 16
    /// for [`crate::shape::ElementOrder::Linear`], in the order of [`crate::element::ElementGeometry::qp`]), at the last
    /// converged state.
    pub fn gauss_point_stress(&self) -> Vec<Vec<[f64; 4]>> {
        let mut out = Vec::with_capacity(self.model.mesh.elements.len());
        for (e, conn) in self.model.mesh.elements.iter().enumerate() {
            let reg = self.model.mesh.element_regions[e];
            let m = &self.model.materials[reg];
            let ns = m.state_len();
            let u: [f64; NDOF] = element::gather(&self.state.u_n, conn);
            let mut res = vec![[0.0; 4]; self.model.geometry[e].qp.len()];
            let mixed = !matches!(
                self.model.formulations[reg],
                RegionFormulation::Displacement
            );
            let p = self.work.element_mean_stress[e];
            for (k, q) in self.model.geometry[e].qp.iter().enumerate() {
                let f = element::deformation_gradient(q, &u);
                // the converged state already holds the stress at t_n: evaluate with dt = 0
                let s0 = &self.state.state_n[self.model.state_offset[e] + k * ns
                    ..self.model.state_offset[e] + (k + 1) * ns];
                let mut s1 = s0.to_vec();
                let r = if mixed {
                    m.update_networks(&f, &f, 0.0, s0, &mut s1)
                } else {
                    m.update(&f, &f, 0.0, s0, &mut s1)
                };
                let Ok(r) = r else { continue };
                let pm = if mixed {
                    q.psi[0] * p[0] + q.psi[1] * p[1] + q.psi[2] * p[2]
                } else {
                    0.0
                };
                res[k] = [
                    r.stress[(0, 0)] + pm,
                    r.stress[(1, 1)] + pm,
                    r.stress[(2, 2)] + pm,
                    r.stress[(0, 1)],
                ];
            }
            out.push(res);
        }
        out
    }
}
