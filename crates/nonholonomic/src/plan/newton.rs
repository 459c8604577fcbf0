//! The Gauss–Newton iteration λ ← λ − γ J⁺(λ) e(λ), the Euler step of the
//! flow (11) of seed 001 with the Moore–Penrose pseudoinverse
//! J⁺ = Jᵀ(JJᵀ)⁻¹ of eq. (14) (the minimum-energy solution (13) of the
//! Jacobian equation (12)), its singularity-robust damped variant
//! λ ← λ − Jᵀ(JJᵀ + μ²I)⁻¹ e (on an ill-conditioned J, after a rejected
//! pure step has been halved up to three times along its own direction),
//! and the handling of a start at a singular control
//! (σ_min/σ_max < `singular_tol`).

use super::failure::IterationFailure;
use super::guess::unit_direction;
use super::linalg::norm;
use super::solver::{Iterate, Solver};
use super::{IterationRecord, Method, SingularStart};
use crate::system::ControlAffine;

/// Most perturbations tried on a singular start before reporting `Singular`.
const MAX_PERTURBATIONS: usize = 8;
/// Relative size of the error outside the range of J below which a singular
/// start is iterated on without perturbation.
const IN_RANGE: f64 = 1e-6;
/// Fractions of a rejected pure pseudoinverse step tried, in order, before
/// damped steps, when σ_min/σ_max < [`ILL_CONDITIONED`].
const BACKTRACK: [f64; 3] = [0.5, 0.25, 0.125];
/// σ_min/σ_max below which the damped steps (μ ≥ 1e-6 σ_max) cannot move
/// along the smallest singular directions.
const ILL_CONDITIONED: f64 = 1e-6;
/// Most damping increases tried in one iteration before reporting `Stalled`.
const MAX_DAMPING_TRIES: usize = 14;

/// How a loop ended.
pub(super) enum Outcome {
    /// The goal was reached (and verified when enabled).
    Done(Iterate),
    /// The loop stopped short, at the best iterate if there is one.
    Failed(IterationFailure, Option<Iterate>),
}

impl<M: ControlAffine + ?Sized> Solver<'_, M> {
    /// Perturb a singular start by δ·v (v a deterministic unit vector, δ =
    /// `perturbation`) until σ_min/σ_max ≥ `singular_tol`, instead of taking a
    /// 1/σ step.
    pub(super) fn desingularize(
        &self,
        it: &mut Iterate,
    ) -> Result<Option<SingularStart>, IterationFailure> {
        let ratio = it.sigma_ratio();
        if ratio >= self.opts.singular_tol {
            return Ok(None);
        }
        let sigma_min0 = it.svd.sigmas().last().copied().unwrap_or(0.0);
        // A singular control is harmless when the error lies in the range of
        // J (e.g. a symmetric maneuver that stays in an invariant set): the
        // pseudoinverse steps then work in that range without a perturbation.
        if it.svd.range_residual(&it.error, self.opts.singular_tol) <= IN_RANGE {
            return Ok(Some(SingularStart {
                sigma_ratio: ratio,
                gramian_min_eigenvalue: sigma_min0 * sigma_min0,
                perturbations: 0,
                sigma_ratio_after: ratio,
            }));
        }
        let base = it.lambda.clone();
        for k in 1..=MAX_PERTURBATIONS {
            let v = unit_direction(base.len(), k as u64);
            let trial: Vec<f64> = base
                .iter()
                .zip(&v)
                .map(|(l, d)| l + self.opts.perturbation * d)
                .collect();
            if let Ok(t) = self.evaluate(trial) {
                let after = t.sigma_ratio();
                if after >= self.opts.singular_tol {
                    *it = t;
                    return Ok(Some(SingularStart {
                        sigma_ratio: ratio,
                        gramian_min_eigenvalue: sigma_min0 * sigma_min0,
                        perturbations: k,
                        sigma_ratio_after: after,
                    }));
                }
            }
        }
        Err(IterationFailure::SingularStart {
            ratio,
            perturbations: MAX_PERTURBATIONS,
            size: self.opts.perturbation,
        })
    }

    /// Iterate until ‖e‖ ≤ tol (verified) or a failure.
    pub(super) fn newton_loop(&mut self, mut it: Iterate, max_iter: usize) -> Outcome {
        let tol = self.opts.tol;
        let mut mu = 0.0_f64;
        // Full pseudoinverse steps that increase the error (by < 10×) are
        // accepted a few times per run: Gauss–Newton is not monotone, and
        // forcing monotonicity turns 6 quadratic steps into 20 damped ones
        // (T10); allowing 100× lets it cycle (brockett-lift: 22 iterations
        // instead of 8).
        let mut nonmonotone_left = 5usize;
        let mut prev_en: Option<f64> = None;
        loop {
            let en = it.error_norm();
            if self.handover.is_some_and(|h| en <= h) {
                return Outcome::Done(it);
            }
            if en <= tol {
                let full = self.base_integrator();
                if it.rtol > full.rtol {
                    match self.reevaluate(it.clone(), full) {
                        Ok(t) => {
                            it = t;
                            continue;
                        }
                        Err(e) => {
                            return Outcome::Failed(IterationFailure::FullAccuracy(e), Some(it));
                        }
                    }
                }
                match self.verify(&mut it) {
                    Ok(true) => return Outcome::Done(it),
                    Ok(false) => continue,
                    Err(failure) => return Outcome::Failed(failure, Some(it)),
                }
            }
            if self.iterations >= max_iter {
                return Outcome::Failed(
                    IterationFailure::MaxIterations {
                        max_iter,
                        error: en,
                    },
                    Some(it),
                );
            }
            // The step uses the Jacobian of the current iterate; the trial is
            // integrated at the accuracy its smaller error calls for.
            let work = self.working_options(en);
            self.map.set_options(work);
            self.iterations += 1;
            let method = self.map.method();
            let smax = it.svd.max();
            let ratio = it.sigma_ratio();
            if smax == 0.0 {
                return Outcome::Failed(IterationFailure::VanishingJacobian, Some(it));
            }
            let gamma = self.opts.gamma;
            // At full accuracy, and when the observed quadratic rate predicts
            // e_next ≈ C e² ≤ tol/10 (C = e/e_prev²), the trial is likely the
            // last: it is evaluated as a final trial (a state-only check at
            // the verification accuracy first, J only for the report). That
            // saves a K + J integration when the trial converges and costs
            // the check when it does not. Where J comes from the adjoint
            // (several state-only integrations' worth) a prediction within
            // tol itself is enough: the Chaplygin sphere's translation from
            // zero, predicted 2.2e-11 against tol 1e-10 and landing there,
            // 300 → 240 M instructions. With forward sensitivities that
            // margin did not pay: SRC T02 and T03 +23 % (predicted 5×
            // optimistic), T04, T06, T07 −26 to −30 %.
            let predicted = prev_en.map_or(f64::INFINITY, |p: f64| en / (p * p) * en * en);
            let margin = if self.map.output_jacobian_by_adjoint(self.goal) {
                1.0
            } else {
                0.1
            };
            let final_phase = work.rtol <= self.base.rtol && predicted <= margin * tol;
            let try_step = |solver: &mut Self,
                            mu: f64,
                            frac: f64,
                            accept_up_to: f64|
             -> Option<(Iterate, f64)> {
                let gamma = gamma * frac;
                let d = it.svd.solve(&it.error, mu, solver.opts.singular_tol);
                let trial: Vec<f64> = it
                    .lambda
                    .iter()
                    .zip(&d)
                    .map(|(l, s)| l - gamma * s)
                    .collect();
                let t = if final_phase {
                    solver.evaluate_final_trial(trial, accept_up_to)?
                } else {
                    solver.evaluate(trial).ok()?
                };
                (t.error_norm() < accept_up_to).then(|| (t, gamma * norm(&d)))
            };
            // Pseudoinverse method: the pure step (unless the control is nearly
            // singular or the last step needed damping), then (on an
            // ill-conditioned J) the pure step halved up to three times, then
            // damped steps with growing μ; back to pure steps once
            // μ < 1e-6 σ_max. Damped method: adaptive μ throughout, never
            // below 1e-12 σ_max.
            let mut accepted = None;
            let pseudo = self.opts.method == Method::Pseudoinverse;
            if pseudo && mu == 0.0 && ratio >= self.opts.singular_tol {
                let bound = if nonmonotone_left > 0 { 10.0 * en } else { en };
                accepted = try_step(self, 0.0, 1.0, bound).map(|(t, s)| (t, s, 0.0));
                if let Some((t, _, _)) = &accepted
                    && t.error_norm() >= en
                {
                    nonmonotone_left -= 1;
                }
                // On an ill-conditioned J (σ_min/σ_max < 1e-6) a rejected pure
                // step is backtracked along its own direction before
                // damping: the damped steps' filter σ²/(σ² + μ²), μ ≥ 1e-6
                // σ_max, removes the components along the smaller singular
                // values, so an error left in such a direction (the top's
                // Γ·K, reachable at second order only, σ_min/σ_max ≈ 1e-10)
                // fell by 1 % per iteration: the top translation from zero
                // took 27 iterations, 20 of them damped, and takes 7 with
                // this. (Backtracking on every J led the parked car's
                // pseudoinverse plan, the constrained planner's start, to
                // one it could not make feasible.)
                if accepted.is_none() && ratio < ILL_CONDITIONED {
                    for frac in BACKTRACK {
                        // Half the decrease the linear model predicts.
                        let bound = (1.0 - 0.5 * frac) * en;
                        accepted = try_step(self, 0.0, frac, bound).map(|(t, s)| (t, s, 0.0));
                        if accepted.is_some() {
                            break;
                        }
                    }
                }
            }
            if accepted.is_none() {
                if mu == 0.0 {
                    mu = 1e-3 * smax;
                }
                for _ in 0..MAX_DAMPING_TRIES {
                    if let Some((t, s)) = try_step(self, mu, 1.0, en) {
                        accepted = Some((t, s, mu));
                        mu /= 10.0;
                        break;
                    }
                    mu *= 10.0;
                }
                if pseudo && mu < 1e-6 * smax {
                    mu = 0.0;
                } else if !pseudo {
                    mu = mu.max(1e-12 * smax);
                }
            }
            match accepted {
                Some((t, step_norm, damping)) => {
                    prev_en = Some(en);
                    self.history.push(IterationRecord {
                        error: en,
                        sigma_ratio: ratio,
                        step_norm,
                        damping,
                    });
                    it = t;
                }
                None if self.map.method() != method => {
                    // A trial found the quadrature map too coarse and the map
                    // fell back to the integrator: `it` was evaluated by the
                    // quadrature, so re-evaluate it and go on.
                    let full = self.base_integrator();
                    match self.reevaluate(it.clone(), full) {
                        Ok(t) => {
                            it = t;
                            mu = 0.0;
                        }
                        Err(e) => {
                            return Outcome::Failed(IterationFailure::FullAccuracy(e), Some(it));
                        }
                    }
                }
                None => {
                    return Outcome::Failed(
                        IterationFailure::NoDescent {
                            error: en,
                            sigma_ratio: ratio,
                        },
                        Some(it),
                    );
                }
            }
        }
    }
}
