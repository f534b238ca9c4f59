//! Assembly of the residual and the constrained tangent, and the scatter.

use std::time::Instant;

use rayon::prelude::*;

use crate::element::{self, ElementInput, ElementMatrix, ElementOutput, NDOF, Volumetric};
use crate::error::{Error, Result};

use super::Simulation;
use super::hook::{ActiveSet, NoActiveSet, StateView};
use super::model::RegionFormulation;
use super::options::Parallelism;
use super::pressure::pressure_side;

impl Simulation {
    /// Assembles the internal force and the constrained tangent at the last converged state
    /// with the constraints of time `t` and step `dt` (s); returns the max free residual (nN).
    /// For benchmarks and diagnostics; `step` does this internally.
    pub fn assemble_tangent(&mut self, t: f64, dt: f64) -> Result<f64> {
        self.set_constraints(t)?;
        self.prepare_step_cache(dt)?;
        self.state.u.copy_from_slice(&self.state.u_n);
        Ok(self.assemble(t, dt, true, &mut NoActiveSet)?.0)
    }

    /// Assembles the residual (global frame), and with `tangent` the constrained system
    /// (local frames) into `values` / `rhs`. Returns (max free residual, force scale, max pending).
    pub(crate) fn assemble(
        &mut self,
        t: f64,
        dt: f64,
        tangent: bool,
        hook: &mut dyn ActiveSet,
    ) -> Result<(f64, f64, f64)> {
        let clock = Instant::now();
        let moved = {
            let view = StateView {
                time: t,
                reference: &self.model.mesh.nodes,
                displacement: &self.state.u,
                residual: &self.work.residual,
                constraint_tolerance: self.constraint_tolerance(),
            };
            hook.refresh(&view, &mut self.constraints.extra)
        };
        if moved {
            self.set_constraints(t)?;
        }
        self.work.residual.iter_mut().for_each(|x| *x = 0.0);
        self.work.external.iter_mut().for_each(|x| *x = 0.0);
        if tangent {
            self.work.values.iter_mut().for_each(|x| *x = 0.0);
        }
        let mut pressures = std::mem::take(&mut self.work.load_values);
        for (v, p) in pressures.iter_mut().zip(&self.model.pressures) {
            *v = p.history.at(t);
        }
        let n_el = self.model.mesh.elements.len();
        let mut material_seconds = 0.0;
        let mut coupling = std::mem::take(&mut self.work.rhs);
        coupling.iter_mut().for_each(|x| *x = 0.0);
        // pending increments of constrained local dofs
        let mut pend = std::mem::take(&mut self.work.pending);
        for (d, p) in pend.iter_mut().enumerate() {
            *p = self.constraints.pending(&self.state.u, d);
        }
        match self.options.parallelism {
            Parallelism::Serial => {
                let mut out = std::mem::take(&mut self.work.outputs[0]);
                let mut state_new = std::mem::take(&mut self.state.state_new);
                for e in 0..n_el {
                    let st =
                        &mut state_new[self.model.state_offset[e]..self.model.state_offset[e + 1]];
                    let r = self.eval_element(e, dt, tangent, &pressures, &mut out, st);
                    if let Err(err) = r {
                        self.work.outputs[0] = out;
                        self.state.state_new = state_new;
                        self.work.pending = pend;
                        self.work.load_values = pressures;
                        self.work.rhs = coupling;
                        return Err(err);
                    }
                    material_seconds += out.material_seconds;
                    self.scatter(e, &mut out, tangent, &pend, &mut coupling);
                }
                self.state.state_new = state_new;
                self.work.outputs[0] = out;
            }
            Parallelism::Rayon { .. } => {
                let mut outs = std::mem::take(&mut self.work.outputs);
                let mut state_new = std::mem::take(&mut self.state.state_new);
                let result = {
                    let mut slices: Vec<&mut [f64]> = Vec::with_capacity(n_el);
                    let mut rest: &mut [f64] = &mut state_new;
                    for e in 0..n_el {
                        let len = self.model.state_offset[e + 1] - self.model.state_offset[e];
                        let (a, b) = rest.split_at_mut(len);
                        slices.push(a);
                        rest = b;
                    }
                    let this = &*self;
                    let pr = &pressures;
                    let work = || {
                        outs.par_iter_mut()
                            .zip(slices.into_par_iter())
                            .enumerate()
                            .try_for_each(|(e, (out, st))| {
                                this.eval_element(e, dt, tangent, pr, out, st)
                            })
                    };
                    match &self.work.pool {
                        Some(pool) => pool.install(work),
                        None => work(),
                    }
                };
                self.state.state_new = state_new;
                if let Err(err) = result {
                    self.work.outputs = outs;
                    self.work.pending = pend;
                    self.work.load_values = pressures;
                    self.work.rhs = coupling;
                    return Err(err);
                }
                for (e, out) in outs.iter_mut().enumerate() {
                    material_seconds += out.material_seconds;
                    self.scatter(e, out, tangent, &pend, &mut coupling);
                }
                self.work.outputs = outs;
            }
        }
        self.add_nodal_terms(t, tangent, &pend, &mut coupling, hook);
        let (rmax, fscale, pmax) = self.finish_system(&pend, &mut coupling, tangent);
        self.work.pending = pend;
        self.work.load_values = pressures;
        self.work.rhs = coupling;
        if !rmax.is_finite() || !fscale.is_finite() {
            return Err(Error::NonFinite { what: "residual" });
        }
        let seconds = clock.elapsed().as_secs_f64();
        self.stats.assembly_seconds += seconds;
        if tangent {
            self.stats.tangents.assemblies += 1;
            self.stats.tangent_assembly_seconds += seconds;
        }
        // one element in MATERIAL_TIMING_STRIDE was timed
        let timed = n_el.div_ceil(element::MATERIAL_TIMING_STRIDE).max(1);
        self.stats.material_seconds += material_seconds * n_el as f64 / timed as f64;
        self.stats.assemblies += 1;
        Ok((rmax, fscale, pmax))
    }

    /// Evaluates element `e` (material, volume treatment, pressure loads) into `out`.
    pub(crate) fn eval_element(
        &self,
        e: usize,
        dt: f64,
        tangent: bool,
        pressures: &[f64],
        out: &mut ElementOutput,
        state_new: &mut [f64],
    ) -> Result<()> {
        let conn = &self.model.mesh.elements[e];
        let reg = self.model.mesh.element_regions[e];
        let u: [f64; NDOF] = element::gather(&self.state.u, conn);
        let u_n: [f64; NDOF] = element::gather(&self.state.u_n, conn);
        let volumetric = match self.model.formulations[reg] {
            RegionFormulation::Displacement => Volumetric::Displacement,
            RegionFormulation::Mixed => Volumetric::Mixed,
            RegionFormulation::Incompressible { penalty } => Volumetric::Augmented {
                penalty,
                lambda: self.state.lambda[self.model.lambda_index[e]],
            },
        };
        let (s0, s1) = (self.model.state_offset[e], self.model.state_offset[e + 1]);
        let input = ElementInput {
            geometry: &self.model.geometry[e],
            material: self.model.materials[reg].as_ref(),
            volumetric,
            u: &u,
            u_n: &u_n,
            dt,
            state_n: &self.state.state_n[s0..s1],
            step_cache: Some(
                &self.work.step_cache[self.model.cache_offset[e]..self.model.cache_offset[e + 1]],
            ),
            // iterates are trials: the state of the accepted one is written by accept_state
            write_state: false,
            tangent,
            time_material: e.is_multiple_of(element::MATERIAL_TIMING_STRIDE),
        };
        element::evaluate(&input, state_new, out).map_err(|f| match f {
            element::ElementFailure::Inverted { jacobian } => Error::ElementInverted {
                element: e,
                jacobian,
            },
            element::ElementFailure::Material(m) => Error::Material {
                element: e,
                reason: m.reason,
            },
        })?;
        // pressure loads on this element's sides
        for &(l, side) in &self.model.element_loads[e] {
            let p = pressures[l];
            if p != 0.0 {
                pressure_side(&self.model.geometry[e], &u, side, p, out, tangent);
            }
        }
        Ok(())
    }

    pub(crate) fn scatter(
        &mut self,
        e: usize,
        out: &mut ElementOutput,
        tangent: bool,
        pend: &[f64],
        coupling: &mut [f64],
    ) {
        let conn = self.model.mesh.elements[e];
        self.work.element_mean_stress[e] = out.mean_stress;
        self.work.element_dilatation[e] = out.dilatation;
        let g: [usize; NDOF] = std::array::from_fn(|i| 2 * conn[i / 2] + i % 2);
        for i in 0..NDOF {
            self.work.residual[g[i]] += out.residual[i];
            self.work.external[g[i]] += out.external[i];
        }
        if !tangent {
            return;
        }
        // rotate rows/columns of nodes with a frame: K' = T^T K T
        let km: &mut ElementMatrix = &mut out.matrix;
        for a in 0..9 {
            if let Some(n) = self.constraints.frame[conn[a]] {
                let q = [[n[0], n[1]], [n[1], -n[0]]]; // rows: local axes (n, t) in global components
                let (i0, i1) = (2 * a, 2 * a + 1);
                for j in 0..NDOF {
                    let (x, y) = (km[(i0, j)], km[(i1, j)]);
                    km[(i0, j)] = q[0][0] * x + q[0][1] * y;
                    km[(i1, j)] = q[1][0] * x + q[1][1] * y;
                }
                for j in 0..NDOF {
                    let (x, y) = (km[(j, i0)], km[(j, i1)]);
                    km[(j, i0)] = q[0][0] * x + q[0][1] * y;
                    km[(j, i1)] = q[1][0] * x + q[1][1] * y;
                }
            }
        }
        let fixed = &self.constraints.fixed;
        for i in 0..NDOF {
            if fixed[g[i]] {
                continue;
            }
            for j in 0..NDOF {
                if fixed[g[j]] && pend[g[j]] != 0.0 {
                    coupling[g[i]] -= km[(i, j)] * pend[g[j]];
                }
            }
        }
        let slots = &self.model.pattern.element_slots[e];
        let mut k = 0;
        for i in 0..NDOF {
            let fi = fixed[g[i]];
            for j in 0..=i {
                if !fi && !fixed[g[j]] {
                    let v = if i == j {
                        km[(i, i)]
                    } else {
                        0.5 * (km[(i, j)] + km[(j, i)])
                    };
                    self.work.values[slots[k] as usize] += v;
                }
                k += 1;
            }
        }
    }

    /// (max free residual, force scale, max pending) and the right-hand side of a
    /// residual-only pass from the current `residual` (as [`Self::assemble`] computes them).
    pub(crate) fn residual_norms(&mut self) -> Result<(f64, f64, f64)> {
        let pend = std::mem::take(&mut self.work.pending);
        let mut rhs = std::mem::take(&mut self.work.rhs);
        rhs.iter_mut().for_each(|x| *x = 0.0);
        let (rmax, fscale, pmax) = self.finish_system(&pend, &mut rhs, false);
        self.work.pending = pend;
        self.work.rhs = rhs;
        if !rmax.is_finite() || !fscale.is_finite() {
            return Err(Error::NonFinite { what: "residual" });
        }
        Ok((rmax, fscale, pmax))
    }

    /// From the assembled residual (global frame) and the coupling terms already in `rhs`
    /// (the constrained columns of the tangent times `pend`, the pending motion): the
    /// right-hand side in local frames, with the constrained rows as unit rows scaled to the
    /// tangent's diagonal (set here when `tangent`, else as last assembled). Returns (max free
    /// residual, force scale, max pending).
    fn finish_system(&mut self, pend: &[f64], rhs: &mut [f64], tangent: bool) -> (f64, f64, f64) {
        let mut rmax: f64 = 0.0;
        let mut fscale: f64 = 0.0;
        let mut pmax: f64 = 0.0;
        for node in 0..self.model.mesh.nodes.len() {
            let (dr, dz) = (2 * node, 2 * node + 1);
            let (rr, rz) = (self.work.residual[dr], self.work.residual[dz]);
            let (lr, lz) = match self.constraints.frame[node] {
                None => (rr, rz),
                Some(n) => (n[0] * rr + n[1] * rz, n[1] * rr - n[0] * rz),
            };
            fscale = fscale
                .max(self.work.external[dr].abs())
                .max(self.work.external[dz].abs());
            for (d, l) in [(dr, lr), (dz, lz)] {
                if self.constraints.fixed[d] {
                    fscale = fscale.max(l.abs());
                    pmax = pmax.max(pend[d].abs());
                    rhs[d] = pend[d];
                } else {
                    rmax = rmax.max(l.abs());
                    rhs[d] -= l;
                }
            }
        }
        let diag = &self.model.pattern.diag_slot;
        if tangent {
            // constrained dofs: unit rows scaled to the diagonal
            let mut scale: f64 = 0.0;
            for d in 0..self.model.pattern.n {
                if !self.constraints.fixed[d] {
                    scale = scale.max(self.work.values[diag[d]].abs());
                }
            }
            if !(scale > 0.0) {
                scale = 1.0;
            }
            for d in 0..self.model.pattern.n {
                if self.constraints.fixed[d] {
                    self.work.values[diag[d]] = scale;
                }
            }
        }
        for d in 0..self.model.pattern.n {
            if self.constraints.fixed[d] {
                rhs[d] *= self.work.values[diag[d]];
            }
        }
        (rmax, fscale, pmax)
    }
}
