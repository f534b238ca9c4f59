//! One step: predictor, Newton, Uzawa multiplier updates, active-set passes.

use crate::element::{self, NDOF};
use crate::error::{Error, Result};

use super::Simulation;
use super::hook::{ActiveSet, StateView};

/// Report of one step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepReport {
    /// Newton iterations (all Uzawa and active-set passes).
    pub iterations: usize,
    /// Most iterations of one Newton solve in the step.
    pub max_solve_iterations: usize,
    /// Multiplier updates.
    pub uzawa: usize,
}

impl Simulation {
    /// One step from the current time to `t_new` (s): predictor, Newton, multiplier
    /// (Uzawa) updates of incompressible elements, and active-set passes of `hook`. On
    /// failure the last converged state is kept (and `hook` told by
    /// [`ActiveSet::reject_step`]); on success `hook` gets [`ActiveSet::accept_step`].
    pub fn step(&mut self, t_new: f64, hook: &mut dyn ActiveSet) -> Result<StepReport> {
        let mut trace = Vec::new();
        self.step_traced(t_new, hook, &mut trace)
    }

    /// As [`Simulation::step`], also returning in `trace` the residual norms (nN, max over
    /// free dofs) of the step's first Newton solve, one per iteration (convergence studies).
    pub fn step_traced(
        &mut self,
        t_new: f64,
        hook: &mut dyn ActiveSet,
        trace: &mut Vec<f64>,
    ) -> Result<StepReport> {
        let dt = t_new - self.state.time;
        if !(dt > 0.0) || !t_new.is_finite() {
            return Err(Error::InvalidParameter {
                name: "t_new",
                value: t_new,
                reason: "must be finite and after the current time",
            });
        }
        let r = self.step_inner(t_new, dt, hook, trace);
        if r.is_err() {
            self.restore();
            hook.reject_step();
        }
        r
    }

    pub(crate) fn step_inner(
        &mut self,
        t_new: f64,
        dt: f64,
        hook: &mut dyn ActiveSet,
        trace: &mut Vec<f64>,
    ) -> Result<StepReport> {
        self.prepare_step_cache(dt)?;
        self.state.predict(dt, self.options.steps.extrapolate);
        {
            let view = StateView {
                time: t_new,
                reference: &self.model.mesh.nodes,
                displacement: &self.state.u,
                residual: &self.work.residual,
                constraint_tolerance: self.constraint_tolerance(),
            };
            hook.begin_step(&view, &mut self.constraints.extra);
        }
        self.set_constraints(t_new)?;
        let fo = self.options.formulation;
        let (mut iterations, mut uzawa, mut passes, mut max_solve) = (0, 0, 0, 0);
        // the Uzawa budget is per active-set pass: a new set restarts the multiplier updates
        let mut pass_uzawa = 0;
        // With incompressible regions, the Newton solves between multiplier updates are only
        // converged loosely (`uzawa_newton_factor` x the tolerance); the last one fully.
        let mut loose = !self.state.lambda.is_empty();
        let mut residual_current = false;
        loop {
            let mut scratch = Vec::new();
            let tr = if uzawa == 0 && passes == 0 {
                &mut *trace
            } else {
                &mut scratch
            };
            self.work.tolerance_factor = if loose { fo.uzawa_newton_factor } else { 1.0 };
            let result = self.newton(t_new, dt, tr, residual_current, hook);
            residual_current = false;
            self.work.tolerance_factor = 1.0;
            let it = result?;
            iterations += it;
            max_solve = max_solve.max(it);
            if !self.state.lambda.is_empty() {
                let viol = self.max_dilatation();
                if viol > fo.constraint_tolerance {
                    if pass_uzawa >= fo.max_uzawa {
                        return Err(Error::ConstraintNotConverged {
                            time: t_new,
                            updates: uzawa,
                            violation: viol,
                        });
                    }
                    self.uzawa_update();
                    residual_current = true;
                    uzawa += 1;
                    pass_uzawa += 1;
                    self.stats.uzawa_updates += 1;
                    // near the tolerance, loose solves would limit the attainable |J - 1|
                    if viol < 1e3 * fo.constraint_tolerance {
                        loose = false;
                    }
                    continue;
                }
                if loose {
                    loose = false;
                    continue;
                }
            }
            let changed = {
                let view = StateView {
                    time: t_new,
                    reference: &self.model.mesh.nodes,
                    displacement: &self.state.u,
                    residual: &self.work.residual,
                    constraint_tolerance: self.constraint_tolerance(),
                };
                hook.after_solve(&view, &mut self.constraints.extra)
            };
            if changed {
                passes += 1;
                pass_uzawa = 0;
                self.stats.active_set_passes += 1;
                if passes > 100 {
                    return Err(Error::ActiveSetNotConverged {
                        time: t_new,
                        passes,
                    });
                }
                self.set_constraints(t_new)?;
                continue;
            }
            break;
        }
        // accept
        self.accept_state(dt)?;
        self.state.commit(t_new, dt);
        hook.accept_step(&StateView {
            time: t_new,
            reference: &self.model.mesh.nodes,
            displacement: &self.state.u_n,
            residual: &self.work.residual,
            constraint_tolerance: self.constraint_tolerance(),
        });
        self.stats.steps += 1;
        self.stats.free_dofs = self.constraints.fixed.iter().filter(|f| !**f).count();
        Ok(StepReport {
            iterations,
            max_solve_iterations: max_solve,
            uzawa,
        })
    }

    /// Largest projected |J - 1| (P1 coefficients) over the incompressible elements at the
    /// last assembly.
    fn max_dilatation(&self) -> f64 {
        let mut viol: f64 = 0.0;
        for (e, &li) in self.model.lambda_index.iter().enumerate() {
            if li != usize::MAX {
                viol = self.work.element_dilatation[e]
                    .iter()
                    .fold(viol, |m, x| m.max(x.abs()));
            }
        }
        viol
    }

    /// Uzawa update of every incompressible element's multipliers to its mean stress,
    /// with the residual (linear in the multipliers: R += G^T dlambda) and the mean stress
    /// moved to match without an assembly.
    fn uzawa_update(&mut self) {
        for (e, &li) in self.model.lambda_index.iter().enumerate() {
            if li != usize::MAX {
                let p = self.work.element_mean_stress[e];
                let l = self.state.lambda[li];
                let d = nalgebra::Vector3::new(p[0] - l[0], p[1] - l[1], p[2] - l[2]);
                let conn = &self.model.mesh.elements[e];
                let u: [f64; NDOF] = element::gather(&self.state.u, conn);
                let g = element::pressure_coupling(&self.model.geometry[e], &u);
                let dr = g.transpose() * d;
                for (i, x) in dr.iter().enumerate() {
                    self.work.residual[2 * conn[i / 2] + i % 2] += x;
                }
                self.work.element_mean_stress[e] = std::array::from_fn(|c| p[c] + d[c]);
                self.state.lambda[li] = p;
            }
        }
    }
}
