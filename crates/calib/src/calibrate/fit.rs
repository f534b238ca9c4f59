//! Stage 3, the fit: Levenberg-Marquardt in the box of normalised coordinates, with a trust
//! region, forward-difference Jacobians refreshed when Broyden's update stops predicting the
//! decrease, and the noise-band stopping rule.

use surrogate::Posterior;
use surrogate::rng::Rng;

use super::Diagnostics;
use super::uncertainty::laplace;
use nalgebra::{DMatrix, DVector};

use super::problem::{Evaluation, Problem, norm2, total_relative_error};
use crate::error::{Result, invalid};

/// Solves (J^T J + lambda diag(J^T J)) delta = -J^T r; J as columns.
pub(super) fn lm_step(jac: &[Vec<f64>], r: &[f64], lambda: f64) -> Option<Vec<f64>> {
    let k = jac.len();
    let mut a = DMatrix::<f64>::zeros(k, k);
    let mut g = DVector::<f64>::zeros(k);
    for i in 0..k {
        g[i] = -jac[i].iter().zip(r).map(|(a, b)| a * b).sum::<f64>();
        for j in 0..=i {
            let v: f64 = jac[i].iter().zip(&jac[j]).map(|(a, b)| a * b).sum();
            a[(i, j)] = v;
            a[(j, i)] = v;
        }
    }
    for i in 0..k {
        let d = a[(i, i)].max(1e-12);
        a[(i, i)] += lambda * d;
    }
    let x = a.lu().solve(&g)?;
    x.iter()
        .all(|v| v.is_finite())
        .then(|| x.iter().copied().collect())
}

/// Broyden's rank-one secant update of the column Jacobian for the step `s` that changed
/// the residual by `y`.
pub(super) fn broyden(jac: &mut [Vec<f64>], s: &[f64], y: &[f64]) {
    let ss = norm2(s);
    if ss <= 0.0 {
        return;
    }
    let js: Vec<f64> = (0..y.len())
        .map(|i| jac.iter().zip(s).map(|(c, sj)| c[i] * sj).sum())
        .collect();
    for (j, col) in jac.iter_mut().enumerate() {
        for i in 0..y.len() {
            col[i] += (y[i] - js[i]) * s[j] / ss;
        }
    }
}

/// The objective `|r + J s|^2` that the linear model predicts after the step `s`.
fn model_cost(jac: &[Vec<f64>], r: &[f64], s: &[f64]) -> f64 {
    (0..r.len())
        .map(|q| {
            let v = r[q] + jac.iter().zip(s).map(|(c, sj)| c[q] * sj).sum::<f64>();
            v * v
        })
        .sum()
}

/// The decrease of the objective that the linear model predicts for the Gauss-Newton step
/// from `theta`, kept inside the box.
fn predicted_gain(problem: &Problem, jac: &[Vec<f64>], theta: &[f64], r: &[f64]) -> f64 {
    let Some(d) = lm_step(jac, r, 1e-9) else {
        return 0.0;
    };
    let mut t: Vec<f64> = theta.iter().zip(&d).map(|(a, b)| a + b).collect();
    problem.clamp(&mut t);
    let st: Vec<f64> = t.iter().zip(theta).map(|(a, b)| a - b).collect();
    (norm2(r) - model_cost(jac, r, &st)).max(0.0)
}

/// The factor that keeps the step `d` within the trust region: 0.25 per fit coordinate,
/// 0.25 s per contact shift.
fn trust_factor(d: &[f64]) -> f64 {
    let m = d.iter().fold(0.0f64, |a, v| a.max(v.abs()));
    if m > 0.25 { 0.25 / m } else { 1.0 }
}

/// Largest chi^2 / n at which a step's small relative gain (the options' `tolerance`) ends a
/// fit by itself; above it the Gauss-Newton model must predict as little.
const TOLERANCE_STOP_CHI2: f64 = 2.0;

/// Where the ridge probes sit along `kappa_z`, in its normalised coordinate.
pub(super) const RIDGE_PROBES: [f64; 4] = [0.125, 0.375, 0.625, 0.875];

/// A point along the zona's stiffness ridge: the best optimum with `kappa_z` moved (the
/// stiffnesses kept, so both shear moduli move with it), then the other coordinates
/// stepped once ([`ridge_probes`]).
#[derive(Debug, Clone)]
pub(super) struct RidgePoint {
    pub(super) theta: Vec<f64>,
    pub(super) eval: Evaluation,
}

/// One local optimum of the objective.
pub(super) struct Optimum {
    pub(super) start: usize,
    pub(super) theta: Vec<f64>,
    pub(super) eval: Evaluation,
    /// Laplace covariance of theta (None: singular Hessian).
    pub(super) cov: Option<DMatrix<f64>>,
    pub(super) stop: String,
    /// Stopped by the simulation budget: its last step's gain ([`FitEnd::budget_gain`]).
    pub(super) budget_gain: Option<f64>,
    pub(super) error_history: Vec<f64>,
    /// Points along the ridge from this optimum ([`ridge_probes`]; the best optimum's only).
    pub(super) ridge: Vec<RidgePoint>,
}

/// A local fit's last accepted step lowers the objective (chi^2) by less than this when the
/// fit has converged within the noise band.
pub(super) const CONVERGED_GAIN: f64 = 0.5;

/// How a local fit ([`fit`]) ended.
pub(super) struct FitEnd {
    /// Why it stopped, in words.
    pub(super) stop: String,
    /// The column Jacobian at the final point.
    pub(super) jac: Vec<Vec<f64>>,
    /// Whether `jac` is a finite-difference one (not Broyden-updated).
    pub(super) fresh: bool,
    /// Stopped by the simulation budget: what its last accepted step lowered the objective
    /// by (infinite if it accepted none).
    pub(super) budget_gain: Option<f64>,
}

impl FitEnd {
    /// An end before the budget, for the reason `stop`.
    fn stopped(stop: String, jac: Vec<Vec<f64>>, fresh: bool) -> Self {
        FitEnd {
            stop,
            jac,
            fresh,
            budget_gain: None,
        }
    }

    /// The end at the simulation budget `budget`, the last accepted step having lowered the
    /// objective by `last_gain`.
    fn at_budget(budget: usize, last_gain: f64, jac: Vec<Vec<f64>>, fresh: bool) -> Self {
        FitEnd {
            stop: format!("simulation budget ({budget}) reached"),
            jac,
            fresh,
            budget_gain: Some(last_gain),
        }
    }
}

/// The ridge probes of the optimum `best` (see [`RIDGE_PROBES`]): `kappa_z` set to each
/// probe's value farther than `max(2 sd, 0.1)` from the optimum's (`sd` its Laplace
/// standard deviation; nearer, the optimum's Gaussian stands for that part of the ridge),
/// the other fit coordinates kept, each point inside the model's space
/// simulated (in parallel); then one Gauss-Newton step of the other coordinates from each,
/// with the optimum's Jacobian `jac` (no new one), kept where it lowers the objective. The
/// forces pin the zona's stiffness and barely its compressibility: a local fit that ends at
/// one end of that ridge sees the rest of it through these points, at two simulations'
/// cost each instead of a constrained fit each.
fn ridge_probes(
    problem: &Problem,
    best: &Optimum,
    jac: &[Vec<f64>],
    diagnostics: &mut Diagnostics,
    notes: &mut Vec<String>,
) -> Vec<RidgePoint> {
    let Some(q) = problem.coords.kappa() else {
        return Vec::new();
    };
    let sd = best.cov.as_ref().map_or(0.0, |c| c[(q, q)].max(0.0).sqrt());
    let pts: Vec<Vec<f64>> = RIDGE_PROBES
        .iter()
        .filter(|&&v| (v - best.theta[q]).abs() > (2.0 * sd).max(0.1))
        .map(|&v| {
            let mut t = best.theta.clone();
            t[q] = v;
            t
        })
        .filter(|t| problem.coords.inside(t))
        .collect();
    let evals = problem.evaluate_many(&pts);
    diagnostics.simulations += pts.len();
    let mut probes: Vec<RidgePoint> = Vec::new();
    for (theta, e) in pts.into_iter().zip(evals) {
        match e {
            Ok(eval) => probes.push(RidgePoint { theta, eval }),
            Err(err) => notes.push(format!("a ridge probe failed to simulate ({err})")),
        }
    }
    // one step of the other coordinates from each probe, kappa_z held
    let rest: Vec<usize> = (0..jac.len()).filter(|&j| j != q).collect();
    let jac_rest: Vec<Vec<f64>> = rest.iter().map(|&j| jac[j].clone()).collect();
    let stepped: Vec<Vec<f64>> = probes
        .iter()
        .map(|p| {
            let mut t = p.theta.clone();
            if let Some(d) = lm_step(&jac_rest, &p.eval.r, 1e-3) {
                let f = trust_factor(&d);
                for (&j, dj) in rest.iter().zip(&d) {
                    t[j] += f * dj;
                }
                problem.clamp(&mut t);
                t[q] = p.theta[q];
            }
            t
        })
        .collect();
    let evals = problem.evaluate_many(&stepped);
    diagnostics.simulations += stepped.len();
    for ((p, theta), e) in probes.iter_mut().zip(stepped).zip(evals) {
        if let Ok(eval) = e
            && eval.cost() < p.eval.cost()
        {
            *p = RidgePoint { theta, eval };
        }
    }
    probes
}

/// Levenberg-Marquardt from `theta` (evaluated as `at`); returns why it stopped, the last
/// Jacobian and whether it is a finite-difference one at the final `theta`.
pub(super) fn fit(
    problem: &Problem,
    theta: &mut Vec<f64>,
    at: &mut Evaluation,
    diagnostics: &mut Diagnostics,
    budget: usize,
    notes: &mut Vec<String>,
) -> Result<FitEnd> {
    let options = problem.options;
    let n_theta = theta.len();
    let k = problem.k();
    let experiment = problem.experiment;
    let rel = |e: &Evaluation| total_relative_error(experiment, &e.fitted);
    diagnostics.error_history.push(rel(at));
    let mut jac = problem.jacobian(theta, at)?;
    diagnostics.simulations += n_theta;
    diagnostics.jacobians += 1;
    let mut fresh = true;
    let mut lambda = 1e-3;
    let mut last_gain = f64::INFINITY;
    let noise_band = |e: &Evaluation| {
        let n = e.n_data.max(1) as f64;
        e.chi2 / n <= 1.0 + 3.0 * (2.0 / n).sqrt()
    };
    loop {
        if diagnostics.simulations + 2 > budget {
            return Ok(FitEnd::at_budget(budget, last_gain, jac, fresh));
        }
        diagnostics.iterations += 1;
        let mut trials = Vec::new();
        for lam in [lambda, lambda * 10.0] {
            if let Some(d) = lm_step(&jac, &at.r, lam) {
                let f = trust_factor(&d);
                let mut t: Vec<f64> = theta.iter().zip(&d).map(|(a, b)| a + f * b).collect();
                problem.clamp(&mut t);
                trials.push((lam, t));
            }
        }
        if trials.is_empty() {
            return Ok(FitEnd::stopped(
                "singular normal equations".into(),
                jac,
                fresh,
            ));
        }
        let pts: Vec<Vec<f64>> = trials.iter().map(|(_, t)| t.clone()).collect();
        let predicted: Vec<f64> = pts
            .iter()
            .map(|t| {
                let st: Vec<f64> = t.iter().zip(theta.iter()).map(|(a, b)| a - b).collect();
                model_cost(&jac, &at.r, &st)
            })
            .collect();
        let results = problem.evaluate_many(&pts);
        diagnostics.simulations += pts.len();
        let mut best: Option<(usize, Evaluation)> = None;
        for (i, res) in results.into_iter().enumerate() {
            match res {
                Ok(e) => {
                    let st: Vec<f64> = pts[i]
                        .iter()
                        .zip(theta.iter())
                        .map(|(a, b)| a - b)
                        .collect();
                    let y: Vec<f64> = e.r.iter().zip(&at.r).map(|(a, b)| a - b).collect();
                    broyden(&mut jac, &st, &y);
                    if best.as_ref().is_none_or(|b| e.cost() < b.1.cost()) {
                        best = Some((i, e));
                    }
                }
                Err(e) => notes.push(format!("a trial simulation failed ({e}); damping more")),
            }
        }
        let cost = at.cost();
        match best {
            Some((i, e)) if e.cost() < cost => {
                let gain_rel = (cost - e.cost()) / cost.max(1e-300);
                let moved = pts[i]
                    .iter()
                    .zip(theta.iter())
                    .take(k)
                    .fold(0.0f64, |a, (x, y)| a.max((x - y).abs()));
                let quality = (cost - e.cost()) / (cost - predicted[i]).max(1e-300);
                *theta = pts[i].clone();
                last_gain = cost - e.cost();
                *at = e;
                fresh = false;
                lambda = (trials[i].0 / 3.0).max(1e-7);
                diagnostics.error_history.push(rel(at));
                // Within the noise band, stop when the last step gained little and the
                // Gauss-Newton model sees little left to gain either: a slow step along a
                // ridge (the moduli against the force-scale nuisance) is not the optimum.
                if noise_band(at)
                    && last_gain < CONVERGED_GAIN
                    && predicted_gain(problem, &jac, theta, &at.r) < CONVERGED_GAIN
                {
                    return Ok(FitEnd::stopped(
                        format!(
                            "chi^2 / n = {:.3} within the noise band and the last step lowered the objective by {:.2} (< {CONVERGED_GAIN}, and less predicted)",
                            at.chi2 / at.n_data.max(1) as f64,
                            last_gain
                        ),
                        jac,
                        fresh,
                    ));
                }
                // A small relative gain ends the fit near the noise floor; far above it
                // (data without noise, a model that misses) only when the Gauss-Newton
                // model sees as little left to gain.
                let far_above = at.chi2 / at.n_data.max(1) as f64 > TOLERANCE_STOP_CHI2;
                if gain_rel < options.tolerance
                    && (!far_above
                        || predicted_gain(problem, &jac, theta, &at.r)
                            < options.tolerance * at.cost())
                {
                    return Ok(FitEnd::stopped(
                        format!(
                            "objective improved by {gain_rel:.2e} < tolerance {:.1e}",
                            options.tolerance
                        ),
                        jac,
                        fresh,
                    ));
                }
                if moved < 1e-5 {
                    return Ok(FitEnd::stopped("step below 1e-5 in u".into(), jac, fresh));
                }
                if quality < 0.25 && diagnostics.simulations + n_theta + 2 <= budget {
                    jac = problem.jacobian(theta, at)?;
                    diagnostics.simulations += n_theta;
                    diagnostics.jacobians += 1;
                    fresh = true;
                }
            }
            _ => {
                if fresh {
                    lambda *= 30.0;
                    if lambda > 1e6 {
                        return Ok(FitEnd::stopped(
                            "no decrease along the gradient: at a minimum".into(),
                            jac,
                            fresh,
                        ));
                    }
                } else {
                    if diagnostics.simulations + n_theta + 2 > budget {
                        return Ok(FitEnd::at_budget(budget, last_gain, jac, fresh));
                    }
                    jac = problem.jacobian(theta, at)?;
                    diagnostics.simulations += n_theta;
                    diagnostics.jacobians += 1;
                    fresh = true;
                }
            }
        }
    }
}

/// The cytoplasm's relaxation rate times the fit's sample interval that separates its two
/// regimes: below, the cytoplasm relaxes over the hold's samples; above, within about one
/// interval, and acts on the curve as a viscosity during the ramp.
pub(super) const CYTOPLASM_RATE_SPLIT: f64 = 1.0;

/// Where [`rate_flipped`] puts the cytoplasm's rate (times the sample interval) in the fast
/// and the slow regime.
pub(super) const CYTOPLASM_RATE_STARTS: (f64, f64) = (2.5, 0.25);

/// The cytoplasm's rate (1/s) of [`rate_flipped`]'s start for a point at `rate`, with the
/// fit's samples every `sample_dt_s`: in the fast regime for a slow rate, in the slow one
/// for a fast rate.
pub(super) fn other_regime(rate: f64, sample_dt_s: f64) -> f64 {
    let (fast, slow) = CYTOPLASM_RATE_STARTS;
    if rate * sample_dt_s < CYTOPLASM_RATE_SPLIT {
        fast / sample_dt_s
    } else {
        slow / sample_dt_s
    }
}

/// The point `theta` (fit coordinates) with the cytoplasm's rate `k_c` moved to its other
/// regime ([`CYTOPLASM_RATE_SPLIT`], [`CYTOPLASM_RATE_STARTS`]), kept in the model's space;
/// the rest kept. None when `k_c` is not free. Two relaxing networks, the zona's and the
/// cytoplasm's, can share a flat curve's relaxation in two ways: a slow cytoplasm beside
/// the zona's network, or a fast one whose relaxation is over within a sample of the hold.
/// A local fit from the surrogate's starts stays in the regime it starts in (along `k_c`
/// the objective flattens as the cytoplasm's relaxation leaves the samples), so the second
/// optimum starts in the other.
pub(super) fn rate_flipped(problem: &Problem, theta: &[f64]) -> Option<Vec<f64>> {
    let q = problem
        .free
        .iter()
        .position(|&i| problem.space.parameters()[i].name == "k_c")?;
    let par = &problem.space.parameters()[problem.free[q]];
    let dt = problem.options.sample_dt_s;
    let mut u = problem.to_unit(theta);
    let target = other_regime(par.from_unit(u[q]), dt);
    u[q] = par.to_unit_unchecked(target.clamp(par.low, par.high));
    let mut t = problem.to_fit(&u);
    t[problem.k()..].copy_from_slice(&theta[problem.k()..]);
    Some(t)
}

/// Stage 3: simulates the posterior's median `theta0` and `options.starts` posterior samples
/// (in parallel), then runs [`fit`] from the best of them, the second optimum (of `optima`)
/// from the first with the cytoplasm's rate in its other regime ([`rate_flipped`]; from the
/// second-best start when `k_c` is not free), any further one from the next-best start, and
/// returns the optima, the best first, each with its Laplace covariance, the best with its
/// ridge probes ([`ridge_probes`]). The simulation budget
/// ([`super::CalibrationOptions::simulation_budget`]) is shared by all of it: the starts,
/// the fits, their final Jacobians and the probes.
pub(super) fn search(
    problem: &Problem,
    theta0: &[f64],
    posterior: &Posterior,
    diagnostics: &mut Diagnostics,
    notes: &mut Vec<String>,
) -> Result<Vec<Optimum>> {
    let (experiment, options, free) = (problem.experiment, problem.options, &problem.free);
    let k = free.len();
    let mut starts = vec![theta0.to_vec()];
    let mut rng = Rng::with_stream(options.seed, 42);
    for s in posterior.sample(options.starts, &mut rng) {
        let mut t: Vec<f64> = free.iter().map(|&i| s[i]).collect();
        t.extend(problem.shifted.iter().map(|_| 0.0));
        starts.push(problem.to_fit(&t));
    }
    let evals = problem.evaluate_many(&starts);
    diagnostics.simulations += starts.len();
    diagnostics.starts = starts.len();
    let mut first_error = None;
    let mut ranked_evals = Vec::new();
    for (i, e) in evals.into_iter().enumerate() {
        match e {
            Ok(e) => {
                if i == 0 {
                    diagnostics.surrogate_relative_error =
                        Some(total_relative_error(experiment, &e.fitted));
                }
                ranked_evals.push((i, e));
            }
            Err(err) => {
                notes.push(format!("start {i} failed to simulate ({err})"));
                first_error.get_or_insert(err);
            }
        }
    }
    if ranked_evals.is_empty() {
        return Err(first_error.unwrap_or_else(|| invalid("calibration", "(starts)", "a start")));
    }
    // the best starts by objective, one local optimum from each
    let mut ranked: Vec<(usize, Evaluation)> = ranked_evals;
    ranked.sort_by(|a, b| a.1.cost().total_cmp(&b.1.cost()));
    // The budget counts every simulation: the starts above, each local fit, and the
    // Jacobian its Laplace approximation may need at the end (reserved here). Each optimum
    // needs at least two Jacobians and one step: a smaller budget searches fewer optima,
    // and one below a single optimum's minimum is raised to it.
    let n_theta = k + problem.shifted.len();
    let max_sims = options.simulation_budget(experiment.curves.len());
    let probes = if problem.coords.kappa().is_some() {
        2 * RIDGE_PROBES.len()
    } else {
        0
    };
    let left = max_sims.saturating_sub(starts.len() + probes);
    let n_opt = options
        .optima
        .unwrap_or(if experiment.curves.len() > 1 { 1 } else { 2 })
        .min(left / (2 * n_theta + 2))
        .clamp(1, ranked.len());
    let budget = (left / n_opt).saturating_sub(n_theta).max(n_theta + 2);
    let mut optima: Vec<Optimum> = Vec::new();
    let mut jacobians = Vec::new();
    for (m, (si, e0)) in ranked.into_iter().take(n_opt).enumerate() {
        let (mut th, mut at, mut start) = (starts[si].clone(), e0, si);
        let mut d = Diagnostics::default();
        // the second optimum: from the first with the cytoplasm's rate in its other regime
        if m == 1
            && let Some(flipped) = optima.first().and_then(|o| rate_flipped(problem, &o.theta))
        {
            d.simulations += 1;
            match problem.evaluate(&flipped) {
                Ok(e) => {
                    (th, at) = (flipped, e);
                    start = optima[0].start;
                }
                Err(err) => notes.push(format!(
                    "the start with the cytoplasm's rate in its other regime failed to simulate ({err}); the second optimum starts from start {si}"
                )),
            }
        }
        let FitEnd {
            stop,
            jac,
            fresh,
            budget_gain,
        } = fit(problem, &mut th, &mut at, &mut d, budget, notes)?;
        let jac = if fresh {
            jac
        } else {
            d.simulations += th.len();
            d.jacobians += 1;
            problem.jacobian(&th, &at)?
        };
        diagnostics.simulations += d.simulations;
        diagnostics.jacobians += d.jacobians;
        diagnostics.iterations += d.iterations;
        let cov = laplace(&jac, &at, problem, &th);
        jacobians.push(jac);
        optima.push(Optimum {
            start,
            theta: th,
            eval: at,
            cov,
            stop,
            budget_gain,
            error_history: d.error_history,
            ridge: Vec::new(),
        });
    }
    diagnostics.optima = optima.len();
    let best_m = (0..optima.len())
        .min_by(|&a, &b| optima[a].eval.cost().total_cmp(&optima[b].eval.cost()))
        .unwrap_or(0);
    let mut best = optima.swap_remove(best_m);
    best.ridge = ridge_probes(problem, &best, &jacobians[best_m], diagnostics, notes);
    optima.insert(0, best);
    if let Some(gain) = optima[0].budget_gain.filter(|&g| g >= CONVERGED_GAIN) {
        notes.push(budget_note(gain));
    }
    diagnostics.chosen_start = optima[0].start;
    diagnostics.stop_reason = optima[0].stop.clone();
    diagnostics.error_history = optima[0].error_history.clone();
    Ok(optima)
}

/// The note of a chosen fit that the simulation budget stopped while its last step, with
/// `gain` (chi^2), still lowered the objective by at least [`CONVERGED_GAIN`].
fn budget_note(gain: f64) -> String {
    let last = if gain.is_finite() {
        format!("its last step still lowered chi^2 by {gain:.1}")
    } else {
        "no step was accepted".to_string()
    };
    format!(
        "the refinement stopped at its simulation budget while it was still improving ({last}; a converged fit's last step gains under {CONVERGED_GAIN}): the estimate may lie short of the optimum and its intervals are those of that point; a larger budget (`--max-simulations`) lets it finish"
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The budget note names the last step's gain, or that none was accepted.
    #[test]
    fn the_budget_note_names_the_last_gain() {
        let n = budget_note(12.63);
        assert!(n.contains("lowered chi^2 by 12.6;"), "{n}");
        assert!(n.contains("--max-simulations"), "{n}");
        let n = budget_note(f64::INFINITY);
        assert!(n.contains("(no step was accepted;"), "{n}");
    }

    /// The start's rate sits in the regime the point is not in, on either side of
    /// `k dt = 1`, and scales with the sample interval.
    #[test]
    fn the_other_regime_is_across_the_split() {
        assert_eq!(other_regime(0.2, 1.0), 2.5);
        assert_eq!(other_regime(0.999, 1.0), 2.5);
        assert_eq!(other_regime(1.0, 1.0), 0.25);
        assert_eq!(other_regime(3.0, 1.0), 0.25);
        // samples every 0.5 s: the split at 2 1/s, the starts at 5 and 0.5 1/s
        assert_eq!(other_regime(1.5, 0.5), 5.0);
        assert_eq!(other_regime(2.5, 0.5), 0.5);
        // each start lies in the other regime than the point it flips
        for k in [0.01, 0.3, 0.9, 1.1, 4.0, 10.0] {
            let t = other_regime(k, 1.0);
            assert_ne!(
                k < CYTOPLASM_RATE_SPLIT,
                t < CYTOPLASM_RATE_SPLIT,
                "{k} -> {t}"
            );
        }
    }
}
