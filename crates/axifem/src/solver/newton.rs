//! Newton with line search and modified-Newton tangent reuse.

use std::time::Instant;

use crate::error::{Error, Result};
use crate::sparse::Cholesky;

use super::Simulation;
use super::constraints::PENDING_REUSE_TOLERANCE;
use super::hook::ActiveSet;

impl Simulation {
    /// Numeric Cholesky factorization of the last assembled tangent (symbolic analysis on
    /// the first call). For benchmarks and diagnostics.
    pub fn factorize_tangent(&mut self) -> Result<()> {
        if self.work.cholesky.is_none() {
            self.work.cholesky = Some(Cholesky::analyse(&self.model.pattern)?);
            self.stats.symbolic_factorizations += 1;
        }
        self.work.factor_valid = false;
        match self.work.cholesky.as_mut() {
            Some(c) => c.factorize(&self.model.pattern, &self.work.values),
            None => Err(Error::Factorization {
                reason: "no symbolic factorization".into(),
            }),
        }
    }

    pub(crate) fn force_tolerance(&self, fscale: f64) -> f64 {
        let o = self.options.newton;
        (self.work.tolerance_factor * o.relative_tolerance * fscale)
            .max(o.absolute_tolerance * self.model.force_scale)
            .max(self.work.term_floor)
    }

    /// Newton solve at time `t` (step `dt`) from the current `u`, constraints set.
    /// Returns the iterations made.
    /// With `residual_current`, `residual` already holds the residual at `u` (after a
    /// multiplier update) and is not assembled again unless a tangent is needed.
    pub(crate) fn newton(
        &mut self,
        t: f64,
        dt: f64,
        trace: &mut Vec<f64>,
        residual_current: bool,
        hook: &mut dyn ActiveSet,
    ) -> Result<usize> {
        let mut du = std::mem::take(&mut self.work.du);
        let mut u0 = std::mem::take(&mut self.work.u0);
        let r = self.newton_with(t, dt, trace, residual_current, hook, &mut du, &mut u0);
        self.work.du = du;
        self.work.u0 = u0;
        r
    }

    /// [`Self::newton`] with the increment `du` and line-search start `u0` buffers.
    #[allow(clippy::too_many_arguments)]
    fn newton_with(
        &mut self,
        t: f64,
        dt: f64,
        trace: &mut Vec<f64>,
        residual_current: bool,
        hook: &mut dyn ActiveSet,
        du: &mut [f64],
        u0: &mut [f64],
    ) -> Result<usize> {
        let o = self.options.newton;
        let disp_tol = self.constraint_tolerance();
        // modified Newton: keep the last factorization (same constrained dofs, frames within
        // FRAME_REUSE_TOLERANCE, pending constrained motion below PENDING_REUSE_TOLERANCE)
        // while it contracts the residual by `tangent_reuse_ratio`
        let pending_max =
            (0..self.model.pattern.n).fold(0.0f64, |m, d| m.max(self.pending(d).abs()));
        let pend_tol = PENDING_REUSE_TOLERANCE * self.model.length;
        let motion = pending_max > pend_tol;
        let mut fresh = !self.work.factor_valid || motion;
        if fresh {
            self.count_new_tangent(motion, false);
        }
        let (mut rmax, mut fscale, mut pmax) = if residual_current && !fresh {
            self.residual_norms()?
        } else {
            self.assemble(t, dt, fresh, hook)?
        };
        // a constraint that followed its node (curved contact) invalidates the factorization
        if !self.work.factor_valid && !fresh {
            fresh = true;
            self.count_new_tangent(false, false);
            (rmax, fscale, pmax) = self.assemble(t, dt, true, hook)?;
        }
        trace.clear();
        trace.push(rmax);
        for it in 0..o.max_iterations {
            if pmax <= disp_tol && rmax <= self.force_tolerance(fscale) {
                return Ok(it);
            }
            if self.work.cholesky.is_none() {
                let clock = Instant::now();
                self.work.cholesky = Some(Cholesky::analyse(&self.model.pattern)?);
                self.stats.symbolic_factorizations += 1;
                self.stats.factorization_seconds += clock.elapsed().as_secs_f64();
            }
            if fresh {
                self.factorize_shifted()?;
            }
            let Some(chol) = self.work.cholesky.as_mut() else {
                return Err(Error::Factorization {
                    reason: "no symbolic factorization".into(),
                });
            };
            let clock = Instant::now();
            du.copy_from_slice(&self.work.rhs);
            chol.solve(du)?;
            self.stats.solve_seconds += clock.elapsed().as_secs_f64();
            for (d, x) in du.iter_mut().enumerate() {
                if self.constraints.fixed[d] {
                    *x = self.pending(d);
                }
            }
            for (node, fr) in self.constraints.frame.iter().enumerate() {
                if let Some(nv) = fr {
                    let (a, b) = (du[2 * node], du[2 * node + 1]);
                    du[2 * node] = a * nv[0] + b * nv[1];
                    du[2 * node + 1] = a * nv[1] - b * nv[0];
                }
            }
            if du.iter().any(|x| !x.is_finite()) {
                return Err(Error::NonFinite {
                    what: "Newton increment",
                });
            }
            let dnorm = du.iter().fold(0.0f64, |m, x| m.max(x.abs()));
            u0.copy_from_slice(&self.state.u);
            let r0 = rmax;
            let constrained_step = pmax > disp_tol;
            let (r, f, p, alpha, backtracks) =
                self.line_search(t, dt, hook, du, u0, r0, constrained_step)?;
            (rmax, fscale, pmax) = (r, f, p);
            self.stats.newton_iterations += 1;
            self.stats.line_search_backtracks += backtracks;
            trace.push(rmax);
            // the next iteration (if any) with the tangent here unless this one contracted well
            let slow = backtracks > 0 || !(rmax <= o.tangent_reuse_ratio * r0);
            let motion = pmax > pend_tol;
            fresh = slow || motion || !self.work.factor_valid;
            if fresh && !(pmax <= disp_tol && rmax <= self.force_tolerance(fscale)) {
                self.count_new_tangent(motion, slow);
                (rmax, fscale, pmax) = self.assemble(t, dt, true, hook)?;
            }
            // round-off floor: the increment no longer moves anything
            if alpha == 1.0
                && dnorm <= 1e-14 * self.model.length
                && pmax <= disp_tol
                && rmax <= 1e3 * self.force_tolerance(fscale)
            {
                return Ok(it + 1);
            }
        }
        if pmax <= disp_tol && rmax <= self.force_tolerance(fscale) {
            return Ok(o.max_iterations);
        }
        Err(Error::NewtonDiverged {
            time: t,
            iterations: o.max_iterations,
            residual: rmax,
        })
    }

    /// Counts a new tangent by its reason, the first that holds: no usable factorization
    /// (constraints), pending constrained `motion`, a `slow` contraction.
    fn count_new_tangent(&mut self, motion: bool, slow: bool) {
        let account = &mut self.stats.tangents;
        if !self.work.factor_valid {
            account.for_constraints += 1;
        } else if motion {
            account.for_motion += 1;
        } else if slow {
            account.for_contraction += 1;
        }
    }

    /// Numeric factorization of the assembled tangent. A tangent that is not positive
    /// definite (a non-positive pivot: a softening material or contact curvature far from
    /// equilibrium) is shifted on its free diagonal by 1e-6, 1e-4, 1e-2 of the largest
    /// entry: Newton on the exact residual with a damped tangent, instead of a cut-back.
    fn factorize_shifted(&mut self) -> Result<()> {
        let Some(chol) = self.work.cholesky.as_mut() else {
            return Err(Error::Factorization {
                reason: "no symbolic factorization".into(),
            });
        };
        let n = self.model.pattern.n;
        let clock = Instant::now();
        let mut shift = 0;
        self.work.factor_valid = false;
        while let Err(e) = chol.factorize(&self.model.pattern, &self.work.values) {
            if shift == 3 || !matches!(e, Error::Factorization { .. }) {
                return Err(e);
            }
            let slots = &self.model.pattern.diag_slot;
            let dmax = (0..n)
                .filter(|&d| !self.constraints.fixed[d])
                .fold(0.0f64, |m, d| m.max(self.work.values[slots[d]].abs()));
            let delta = dmax * 10f64.powi(-6 + 2 * shift);
            for d in (0..n).filter(|&d| !self.constraints.fixed[d]) {
                self.work.values[slots[d]] += delta;
            }
            shift += 1;
            self.stats.factorizations += 1;
        }
        self.stats.factorizations += 1;
        self.stats.factorization_seconds += clock.elapsed().as_secs_f64();
        self.work.factor_valid = true;
        self.work.factor_fixed.clone_from(&self.constraints.fixed);
        self.work.factor_frame.clone_from(&self.constraints.frame);
        Ok(())
    }

    /// Backtracking along `du` from `u0` (max free residual `r0` there): secant on the
    /// energy slope, accepted on a residual or slope decrease. Leaves `u` at the accepted
    /// point; returns its (max free residual, force scale, max pending), the step length and
    /// the backtracks.
    #[allow(clippy::too_many_arguments)]
    fn line_search(
        &mut self,
        t: f64,
        dt: f64,
        hook: &mut dyn ActiveSet,
        du: &[f64],
        u0: &[f64],
        r0: f64,
        constrained_step: bool,
    ) -> Result<(f64, f64, f64, f64, usize)> {
        let o = self.options.newton;
        // slope of the energy along du: s(alpha) = du . R(u0 + alpha du)
        let s0: f64 = du.iter().zip(&self.work.residual).map(|(a, b)| a * b).sum();
        let mut alpha = 1.0;
        let mut backtracks = 0;
        loop {
            for ((u, a), d) in self.state.u.iter_mut().zip(u0).zip(du) {
                *u = a + alpha * d;
            }
            match self.assemble(t, dt, false, hook) {
                Ok((r, f, p)) => {
                    let s1: f64 = du.iter().zip(&self.work.residual).map(|(a, b)| a * b).sum();
                    let accept = !o.line_search
                        || constrained_step
                        || r <= self.force_tolerance(f)
                        || backtracks >= o.max_backtracks
                        || (s1.abs() <= 0.8 * s0.abs() && r < 1e3 * r0)
                        || r <= 0.5 * r0;
                    if accept {
                        return Ok((r, f, p, alpha, backtracks));
                    }
                    // secant on the slope (s changes sign at the energy minimum along du)
                    let next = if s0 != s1 {
                        alpha * s0 / (s0 - s1)
                    } else {
                        0.5 * alpha
                    };
                    alpha = if next.is_finite() {
                        next.clamp(0.1 * alpha, 0.9 * alpha)
                    } else {
                        0.5 * alpha
                    };
                }
                Err(
                    Error::ElementInverted { .. }
                    | Error::NonFinite { .. }
                    | Error::Material { .. },
                ) if backtracks < o.max_backtracks => {
                    alpha *= 0.5;
                }
                Err(e) => return Err(e),
            }
            backtracks += 1;
        }
    }
}
