//! The state of one planning run and the evaluation of iterates.
//!
//! An [`Iterate`] is λ with its end point K(λ), the error e = K(λ) − q_d
//! (or e(K(λ)) for an output goal), the Jacobian J = (∂e/∂q)·∂K/∂λ (the
//! Galerkin form of DK, eq. (8) of seed 001) and its SVD for the
//! pseudoinverse (14). The [`Solver`]
//! holds the end-point map, the goal, the options and the history, chooses
//! the integrator tolerances of each evaluation (inexact Newton), verifies
//! a converged end point by a 100× tighter integration, and assembles the
//! [`PlanReport`].

use nalgebra::DMatrix;

use super::failure::IterationFailure;
use super::goal::{Goal, output_jacobian};
use super::linalg::{Svd, norm};
use super::{
    EndpointMap, EndpointMethod, EnergyRefinement, IterationRecord, PlanReport, PlanStatus,
    PlannerOptions, SingularStart, Verification,
};
use crate::error::{Error, Result};
use crate::sim::{self, IntegratorOptions};
use crate::system::{ControlAffine, state_error};

/// An evaluated iterate: λ, K(λ), J(λ) with its SVD, and the error e = K − q_d.
#[derive(Clone)]
pub(crate) struct Iterate {
    pub lambda: Vec<f64>,
    pub endpoint: Vec<f64>,
    pub jacobian: DMatrix<f64>,
    pub svd: Svd,
    pub error: Vec<f64>,
    /// Integrator tolerance of `endpoint`.
    pub rtol: f64,
    /// Whether `endpoint` comes from the verification integration already.
    pub verified: bool,
    /// With `verified`: ‖K_map − K_verification‖ when the map's own end
    /// point at λ is known too (a fixed-rule map's, computed beside the
    /// verification).
    pub discrepancy: Option<f64>,
}

impl Iterate {
    pub fn error_norm(&self) -> f64 {
        norm(&self.error)
    }
    pub fn sigma_ratio(&self) -> f64 {
        self.svd.ratio()
    }
}

/// One planning run: the end-point map, the goal, the options and what has
/// been done so far.
pub(crate) struct Solver<'a, M: ?Sized> {
    pub map: EndpointMap<'a, M>,
    pub goal: &'a dyn Goal,
    pub opts: PlannerOptions,
    pub history: Vec<IterationRecord>,
    pub iterations: usize,
    /// Full-accuracy integrator options (tightened if verification fails).
    pub base: IntegratorOptions,
    pub verification: Option<Verification>,
    /// Goal error at which the Newton loop returns its iterate as it is
    /// (neither re-evaluated at full accuracy nor verified): the start of a
    /// minimum-energy SQP, which moves off it anyway.
    pub handover: Option<f64>,
}

impl<M: ControlAffine + ?Sized> Solver<'_, M> {
    /// Evaluate λ: K(λ) with its sensitivity, e and J = (∂e/∂q)·∂K/∂λ at the
    /// current integrator options. A non-finite error is an integration
    /// failure.
    pub(super) fn evaluate(&self, lambda: Vec<f64>) -> Result<Iterate> {
        let (endpoint, jacobian) = self.map.eval_output_jacobian(&lambda, self.goal)?;
        let error = self.goal.error(&endpoint);
        if error.iter().any(|v| !v.is_finite()) || jacobian.iter().any(|v| !v.is_finite()) {
            return Err(self.non_finite_endpoint());
        }
        Ok(Iterate {
            lambda,
            endpoint,
            svd: Svd::new(&jacobian),
            jacobian,
            error,
            // A quadrature end point does not depend on the working
            // tolerance: it is as accurate as at the full one (a
            // collocation's grid follows the tolerance, like the
            // integrator).
            rtol: if self.map.method() == EndpointMethod::Quadrature {
                self.base.rtol.min(self.map.options().rtol)
            } else {
                self.map.options().rtol
            },
            verified: false,
            discrepancy: None,
        })
    }

    /// The failure of an integration whose end point (or error) is not finite.
    fn non_finite_endpoint(&self) -> Error {
        Error::Integration {
            t: self.map.param().horizon(),
            reason: "the end point is not finite".into(),
        }
    }

    /// The error at `lambda` from a state-only integration.
    pub(super) fn state_error_at(&self, lambda: &[f64]) -> Result<(Vec<f64>, Vec<f64>)> {
        let k = self.map.eval(lambda)?;
        let e = self.goal.error(&k);
        if e.iter().any(|v| !v.is_finite()) {
            return Err(self.non_finite_endpoint());
        }
        Ok((k, e))
    }

    /// The error at `lambda` from the adaptive integrator (not the
    /// quadrature map) at the current options.
    fn integrated_error_at(&self, lambda: &[f64]) -> Result<(Vec<f64>, Vec<f64>)> {
        let k = self.map.eval_integrated(lambda)?;
        let e = self.goal.error(&k);
        if e.iter().any(|v| !v.is_finite()) {
            return Err(self.non_finite_endpoint());
        }
        Ok((k, e))
    }

    /// Evaluate a trial that is expected to reach the goal: its end point by a
    /// state-only integration at the verification tolerance first (several
    /// times cheaper than with sensitivities). If it meets `tol`, it is
    /// verified already, and J is only needed for the report (σ_min), so it is
    /// taken from an integration at rtol 1e-6; if the trial is rejected, J is
    /// not needed at all; otherwise the trial is evaluated as usual.
    pub(super) fn evaluate_final_trial(
        &mut self,
        lambda: Vec<f64>,
        accept_below: f64,
    ) -> Option<Iterate> {
        let work = *self.map.options();
        let check = if self.opts.verify {
            self.check_options(&work)
        } else {
            work
        };
        self.map.set_options(check);
        // With verification on, the check is the independent integration
        // whatever the end-point method (a quadrature end point is never
        // marked verified by itself).
        let state = if self.opts.verify {
            self.integrated_error_at(&lambda)
        } else {
            self.state_error_at(&lambda)
        };
        self.map.set_options(work);
        let (endpoint, error) = state.ok()?;
        let mut discrepancy = None;
        if self.opts.verify && self.map.is_fixed_rule() {
            // The quadrature end point must agree with the integrator's to
            // well within the goal tolerance, or the rule is too coarse for
            // this control: go on with the integrator.
            let quadrature = self.map.eval(&lambda).ok()?;
            let d = norm(&state_error(
                self.map.system(),
                &quadrature,
                &endpoint,
                true,
            ));
            if d > 0.1 * self.opts.tol {
                self.map.fall_back_to_integrator();
            } else {
                discrepancy = Some(d);
            }
        }
        let en = norm(&error);
        if en >= accept_below {
            return None;
        }
        if en > self.opts.tol {
            return self.evaluate(lambda).ok();
        }
        let loose = IntegratorOptions {
            rtol: work.rtol.max(1e-6),
            atol: work.atol.max(1e-6),
            ..work
        };
        self.map.set_options(loose);
        let j = self.map.eval_jacobian(&lambda);
        self.map.set_options(work);
        let (_, jacobian) = j.ok()?;
        let jacobian = output_jacobian(self.goal, &endpoint, jacobian);
        if jacobian.iter().any(|v| !v.is_finite()) {
            return None;
        }
        Some(Iterate {
            lambda,
            endpoint,
            svd: Svd::new(&jacobian),
            jacobian,
            error,
            rtol: check.rtol,
            verified: self.opts.verify,
            discrepancy,
        })
    }

    /// The options of the independent check of a converged end point: 100×
    /// tighter than the working tolerance of the integrator, or, for a
    /// fixed-rule map (quadrature, collocation: the check is of the rule,
    /// to well within the goal tolerance), [`REFERENCE_RTOL`] (never looser
    /// than the user's).
    fn check_options(&self, work: &IntegratorOptions) -> IntegratorOptions {
        if self.map.is_fixed_rule() {
            IntegratorOptions {
                rtol: REFERENCE_RTOL.min(self.base.rtol),
                atol: REFERENCE_RTOL.min(self.base.atol),
                ..*work
            }
        } else {
            verification_options(work)
        }
    }

    /// Integrator tolerances for an iterate with error `err` (inexact Newton,
    /// in the spirit of Dembo–Eisenstat–Steihaug): while the error is large
    /// the end point and Jacobian need not be accurate to 1e-12, so the
    /// tolerance is 1e-4·‖e‖², clamped to [`integrator.rtol`, 1e-6]. The goal
    /// test and the verification always use the full accuracy.
    pub(super) fn working_options(&self, err: f64) -> IntegratorOptions {
        let base = self.base_integrator();
        let tol = (1e-4 * err * err).clamp(base.rtol, 1e-6_f64.max(base.rtol));
        let scale = tol / base.rtol;
        IntegratorOptions {
            rtol: base.rtol * scale,
            atol: base.atol * scale,
            max_steps: base.max_steps,
        }
    }

    pub(super) fn base_integrator(&self) -> IntegratorOptions {
        self.base
    }

    /// Re-evaluate `it` with the integrator options `opts` when they differ
    /// from the current ones.
    pub(super) fn reevaluate(&mut self, it: Iterate, opts: IntegratorOptions) -> Result<Iterate> {
        self.map.set_options(opts);
        self.evaluate(it.lambda)
    }

    /// Re-integrate the iterate with 100× tighter tolerances. `Ok(true)`: the
    /// verified end point meets `tol` and replaces the iterate's; `Ok(false)`:
    /// it does not, the working tolerances were tightened and the iterate
    /// re-evaluated; `Err`: nothing tighter is possible.
    pub(super) fn verify(
        &mut self,
        it: &mut Iterate,
    ) -> std::result::Result<bool, IterationFailure> {
        if !self.opts.verify {
            return Ok(true);
        }
        if it.verified {
            self.verification = Some(Verification {
                rtol: it.rtol,
                discrepancy: it.discrepancy,
            });
            return Ok(true);
        }
        let tight = self.verification_integrator();
        let sys = self.map.system();
        let k = sim::endpoint(sys, self.map.param(), &it.lambda, self.map.start(), &tight)
            .map_err(IterationFailure::VerificationIntegration)?;
        self.accept_verified(it, k)
    }

    /// The options of the verification integration ([`Solver::verify`]).
    pub(super) fn verification_integrator(&self) -> IntegratorOptions {
        self.check_options(self.map.options())
    }

    /// [`Solver::verify`] with the end point `k` of `it` already integrated
    /// at [`Solver::verification_integrator`]'s options (by the constrained
    /// planner's dense check, when its options are those).
    pub(super) fn accept_verified(
        &mut self,
        it: &mut Iterate,
        k: Vec<f64>,
    ) -> std::result::Result<bool, IterationFailure> {
        let work = *self.map.options();
        let tight = self.verification_integrator();
        let sys = self.map.system();
        let e = self.goal.error(&k);
        if norm(&e) <= self.opts.tol {
            self.verification = Some(Verification {
                rtol: tight.rtol,
                discrepancy: Some(norm(&state_error(sys, &k, &it.endpoint, true))),
            });
            it.endpoint = k;
            it.error = e;
            return Ok(true);
        }
        if self.map.fall_back_to_integrator() {
            // The quadrature rule was not accurate enough for this control
            // (the contract of `sim::cascade`): go on with the integrator,
            // at full accuracy (the working options of the quadrature
            // iterates may be loose: they did not matter to it).
            self.map.set_options(self.base);
            *it = self
                .evaluate(it.lambda.clone())
                .map_err(IterationFailure::Tightened)?;
            return Ok(false);
        }
        if work.rtol <= 1e-14 {
            return Err(IterationFailure::Unverifiable {
                error: norm(&e),
                tol: self.opts.tol,
                rtol: tight.rtol,
            });
        }
        self.base = tight;
        self.map.set_options(tight);
        *it = self
            .evaluate(it.lambda.clone())
            .map_err(IterationFailure::Tightened)?;
        Ok(false)
    }

    /// The report of a run that ended with `status` and `message` at `it`
    /// (`None`: no iterate could be evaluated; `initial` is reported).
    #[allow(clippy::too_many_arguments)]
    pub(super) fn report(
        &self,
        status: PlanStatus,
        message: String,
        it: Option<&Iterate>,
        initial: &[f64],
        singular_start: Option<SingularStart>,
        refinement: Option<EnergyRefinement>,
        verification: Option<Verification>,
    ) -> PlanReport {
        let (lambda, final_state, endpoint_error, sigmas) = match it {
            Some(it) => (
                it.lambda.clone(),
                it.endpoint.clone(),
                it.error_norm(),
                it.svd.sigmas(),
            ),
            None => (initial.to_vec(), Vec::new(), f64::NAN, Vec::new()),
        };
        let verification = verification.and(self.verification.clone());
        PlanReport {
            status,
            message,
            iterations: self.iterations,
            control_energy: self.map.param().energy(&lambda),
            lambda,
            final_state,
            endpoint_error,
            sigma_min: sigmas.last().copied().unwrap_or(f64::NAN),
            sigma_max: sigmas.first().copied().unwrap_or(f64::NAN),
            singular_start,
            refinement,
            verification,
            history: self.history.clone(),
            constraints: None,
            endpoint_method: self.map.method(),
            derivatives: self.map.derivatives(),
        }
    }
}

/// The loosest integrator tolerance a verification runs at, whatever the
/// user's: "converged" means the goal is reached by the continuous system,
/// not by a coarse integration of it (issue 14: `--rtol 1e-6` must not
/// verify at 1e-8).
pub const REFERENCE_RTOL: f64 = 1e-12;

/// The options of the verification integration: a hundredth of the working
/// tolerance, and never looser than [`REFERENCE_RTOL`].
fn verification_options(work: &IntegratorOptions) -> IntegratorOptions {
    let t = work.tightened(1e-2);
    IntegratorOptions {
        rtol: t.rtol.min(REFERENCE_RTOL),
        atol: t.atol.min(REFERENCE_RTOL),
        ..t
    }
}
