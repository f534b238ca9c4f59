//! The state: the converged solution at the current time (displacements, internal
//! variables, multipliers) with the one before it for the predictor, and the iterate of the
//! step being solved; its material-point passes (the step cache, the accepted state).

use crate::element::{self, NDOF};
use crate::error::{Error, Result};

use rayon::prelude::*;

use super::Simulation;
use super::model::Model;
use super::model::RegionFormulation;
use super::options::Parallelism;

/// Converged and trial state of a simulation.
pub(crate) struct State {
    /// Time (s) of the last converged state.
    pub(crate) time: f64,
    /// The step (s) that reached it (0 before the first).
    pub(crate) dt_prev: f64,
    /// Displacements of the current iterate, um.
    pub(crate) u: Vec<f64>,
    /// Converged displacements at `time` ...
    pub(crate) u_n: Vec<f64>,
    /// ... and one step before (the predictor extrapolates their difference).
    pub(crate) u_prev: Vec<f64>,
    /// Internal variables at `time` (flat, [`Model::state_offset`]) ...
    pub(crate) state_n: Vec<f64>,
    /// ... and of the accepted iterate (written by `accept_state`, swapped in on acceptance).
    pub(crate) state_new: Vec<f64>,
    /// Multipliers of incompressible elements: converged at `time` ...
    pub(crate) lambda_n: Vec<[f64; 3]>,
    /// ... one step before ...
    pub(crate) lambda_prev: Vec<[f64; 3]>,
    /// ... and of the current iterate.
    pub(crate) lambda: Vec<[f64; 3]>,
}

impl State {
    /// The undeformed state at t = 0 with the materials' initial internal variables.
    pub(crate) fn new(model: &Model) -> State {
        let mesh = &model.mesh;
        let mut state_n = vec![0.0; model.state_len()];
        for (e, &reg) in mesh.element_regions.iter().enumerate() {
            let ns = model.materials[reg].state_len();
            if ns > 0 {
                for k in 0..model.geometry[e].qp.len() {
                    let s = model.state_offset[e] + k * ns;
                    model.materials[reg].init_state(&mut state_n[s..s + ns]);
                }
            }
        }
        let state_new = state_n.clone();
        let n_dofs = 2 * mesh.nodes.len();
        State {
            time: 0.0,
            dt_prev: 0.0,
            u: vec![0.0; n_dofs],
            u_n: vec![0.0; n_dofs],
            u_prev: vec![0.0; n_dofs],
            state_n,
            state_new,
            lambda_n: vec![[0.0; 3]; model.n_lambda],
            lambda_prev: vec![[0.0; 3]; model.n_lambda],
            lambda: vec![[0.0; 3]; model.n_lambda],
        }
    }

    /// Starts the iterate of a step `dt` (s) from the converged state, with `extrapolate`
    /// the previous step's motion (displacements and multipliers) scaled to `dt`.
    pub(crate) fn predict(&mut self, dt: f64, extrapolate: bool) {
        self.u.copy_from_slice(&self.u_n);
        if extrapolate && self.dt_prev > 0.0 {
            let s = dt / self.dt_prev;
            for ((u, a), b) in self.u.iter_mut().zip(&self.u_n).zip(&self.u_prev) {
                *u += s * (a - b);
            }
        }
        self.lambda.copy_from_slice(&self.lambda_n);
        if extrapolate && self.dt_prev > 0.0 {
            let s = dt / self.dt_prev;
            for ((l, a), b) in self
                .lambda
                .iter_mut()
                .zip(&self.lambda_n)
                .zip(&self.lambda_prev)
            {
                for c in 0..3 {
                    l[c] += s * (a[c] - b[c]);
                }
            }
        }
    }

    /// Makes the iterate (with `state_new` written) the converged state at `t_new` after a
    /// step `dt` (s).
    pub(crate) fn commit(&mut self, t_new: f64, dt: f64) {
        std::mem::swap(&mut self.u_prev, &mut self.u_n);
        self.u_n.copy_from_slice(&self.u);
        std::mem::swap(&mut self.state_n, &mut self.state_new);
        std::mem::swap(&mut self.lambda_prev, &mut self.lambda_n);
        self.lambda_n.copy_from_slice(&self.lambda);
        self.dt_prev = dt;
        self.time = t_new;
    }

    /// Back to the converged state (a failed step).
    pub(crate) fn restore(&mut self) {
        self.u.copy_from_slice(&self.u_n);
        self.lambda.copy_from_slice(&self.lambda_n);
    }
}

/// `data` cut at `offsets` (`offsets[e]..offsets[e + 1]` for element `e`).
fn split_at_offsets<'a>(data: &'a mut [f64], offsets: &[usize]) -> Vec<&'a mut [f64]> {
    let mut parts = Vec::with_capacity(offsets.len().saturating_sub(1));
    let mut rest = data;
    for w in offsets.windows(2) {
        let (a, b) = std::mem::take(&mut rest).split_at_mut(w[1] - w[0]);
        parts.push(a);
        rest = b;
    }
    parts
}

impl Simulation {
    /// Runs `f(e, part_e)` on every element, `part_e` its slice of `data` (cut at
    /// `offsets`), on the element loop's threads; the first error wins.
    fn for_each_element<F>(&self, data: &mut [f64], offsets: &[usize], f: F) -> Result<()>
    where
        F: Fn(usize, &mut [f64]) -> Result<()> + Sync,
    {
        let parts = split_at_offsets(data, offsets);
        match self.options.parallelism {
            Parallelism::Serial => parts
                .into_iter()
                .enumerate()
                .try_for_each(|(e, part)| f(e, part)),
            Parallelism::Rayon { .. } => {
                let work = || {
                    parts
                        .into_par_iter()
                        .enumerate()
                        .try_for_each(|(e, part)| f(e, part))
                };
                match &self.work.pool {
                    Some(pool) => pool.install(work),
                    None => work(),
                }
            }
        }
    }

    /// Fills the material step cache for a step `dt` (s) from the converged state.
    pub(crate) fn prepare_step_cache(&mut self, dt: f64) -> Result<()> {
        let mut cache = std::mem::take(&mut self.work.step_cache);
        let this = &*self;
        let r = this.for_each_element(&mut cache, &this.model.cache_offset, |e, part| {
            if part.is_empty() {
                return Ok(());
            }
            let conn = &this.model.mesh.elements[e];
            let m = &this.model.materials[this.model.mesh.element_regions[e]];
            let (nc, ns) = (m.step_cache_len(), m.state_len());
            let s0 = this.model.state_offset[e];
            let u_n: [f64; NDOF] = element::gather(&this.state.u_n, conn);
            for (k, q) in this.model.geometry[e].qp.iter().enumerate() {
                let f_n = element::deformation_gradient(q, &u_n);
                m.prepare_step(
                    &f_n,
                    dt,
                    &this.state.state_n[s0 + k * ns..s0 + (k + 1) * ns],
                    &mut part[k * nc..(k + 1) * nc],
                )
                .map_err(material_error(e))?;
            }
            Ok(())
        });
        self.work.step_cache = cache;
        r
    }

    /// Writes `state_new` at the current iterate (the accepted solution of a step `dt`, s):
    /// the assemblies evaluate the material as trials without keeping the new state.
    pub(crate) fn accept_state(&mut self, dt: f64) -> Result<()> {
        let mut state_new = std::mem::take(&mut self.state.state_new);
        let this = &*self;
        let r = this.for_each_element(&mut state_new, &this.model.state_offset, |e, part| {
            if part.is_empty() {
                return Ok(());
            }
            let conn = &this.model.mesh.elements[e];
            let reg = this.model.mesh.element_regions[e];
            let m = &this.model.materials[reg];
            let mixed = !matches!(
                this.model.formulations[reg],
                RegionFormulation::Displacement
            );
            let (nc, ns) = (m.step_cache_len(), m.state_len());
            let (s0, c0) = (this.model.state_offset[e], this.model.cache_offset[e]);
            let reads_start = m.prepared_reads_step_start();
            let u: [f64; NDOF] = element::gather(&this.state.u, conn);
            let u_n: [f64; NDOF] = element::gather(&this.state.u_n, conn);
            for (k, q) in this.model.geometry[e].qp.iter().enumerate() {
                let f = element::deformation_gradient(q, &u);
                let f_n = if reads_start {
                    element::deformation_gradient(q, &u_n)
                } else {
                    nalgebra::Matrix3::identity()
                };
                m.update_prepared(
                    &f_n,
                    &f,
                    dt,
                    &this.state.state_n[s0 + k * ns..s0 + (k + 1) * ns],
                    &this.work.step_cache[c0 + k * nc..c0 + (k + 1) * nc],
                    Some(&mut part[k * ns..(k + 1) * ns]),
                    mixed,
                    None,
                )
                .map_err(material_error(e))?;
            }
            Ok(())
        });
        self.state.state_new = state_new;
        r
    }

    /// Back to the last converged state after a failed step; the factorization is stale.
    pub(crate) fn restore(&mut self) {
        self.work.factor_valid = false;
        self.state.restore();
    }
}

/// The error of a failed material update in element `e`.
pub(crate) fn material_error(e: usize) -> impl Fn(crate::material::MaterialFailure) -> Error {
    move |f| Error::Material {
        element: e,
        reason: f.reason,
    }
}
