//! Why an iteration stopped short of the goal, as a typed value.
//!
//! Each failure maps to the [`PlanStatus`] it is reported with; its
//! `Display` is the sentence that becomes [`super::PlanReport::message`] at
//! the boundary (the report).

use super::PlanStatus;
use crate::error::Error;

/// An internal failure of the planner's phases (initial evaluation,
/// singular-start handling, the Newton loop, verification).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub(crate) enum IterationFailure {
    /// The initial control could not be integrated (or its end point is not
    /// finite).
    #[error("the initial control cannot be integrated: {0}")]
    InitialIntegration(Error),
    /// The initial control is singular, its error is not in the range of J,
    /// and no perturbation made it regular.
    #[error(
        "the initial control is singular (sigma_min/sigma_max = {ratio:.3e}) and {perturbations} \
         perturbations of size {size} did not make it regular; try another initial guess or a larger --perturbation"
    )]
    SingularStart {
        /// σ_min/σ_max at the initial control.
        ratio: f64,
        /// Perturbations tried.
        perturbations: usize,
        /// Their size δ.
        size: f64,
    },
    /// σ_max(J) = 0 at an iterate.
    #[error("the Jacobian vanishes")]
    VanishingJacobian,
    /// The iteration limit was reached.
    #[error("{max_iter} iterations did not reach the goal (error {error:.3e})")]
    MaxIterations {
        /// The limit.
        max_iter: usize,
        /// ‖e‖ at the last iterate.
        error: f64,
    },
    /// No step, even heavily damped, reduced the error.
    #[error(
        "no step reduced the error {error:.3e} (sigma_min/sigma_max = {sigma_ratio:.3e}); the goal may be \
         unreachable in this basis, or the tolerance below the integration accuracy"
    )]
    NoDescent {
        /// ‖e‖ at the iterate.
        error: f64,
        /// σ_min/σ_max there.
        sigma_ratio: f64,
    },
    /// Re-evaluating a converged iterate at the full accuracy failed.
    #[error("{0}")]
    FullAccuracy(Error),
    /// The verification integration failed.
    #[error("verification failed: {0}")]
    VerificationIntegration(Error),
    /// The verified error stays above the tolerance and the integration
    /// cannot be tightened further.
    #[error(
        "the error {error:.3e} cannot be verified below the tolerance {tol:e} at integration tolerance {rtol:e}"
    )]
    Unverifiable {
        /// Verified ‖e‖.
        error: f64,
        /// The goal tolerance.
        tol: f64,
        /// Relative tolerance of the verification integration.
        rtol: f64,
    },
    /// Re-evaluating the iterate at the tightened tolerances after a failed
    /// verification failed.
    #[error("{0}")]
    Tightened(Error),
}

impl IterationFailure {
    /// The status a run that ends with this failure is reported with.
    pub(crate) fn status(&self) -> PlanStatus {
        match self {
            Self::InitialIntegration(_) | Self::FullAccuracy(_) => PlanStatus::Diverged,
            Self::SingularStart { .. } | Self::VanishingJacobian => PlanStatus::Singular,
            Self::MaxIterations { .. } => PlanStatus::MaxIterations,
            Self::NoDescent { .. }
            | Self::VerificationIntegration(_)
            | Self::Unverifiable { .. }
            | Self::Tightened(_) => PlanStatus::Stalled,
        }
    }
}
