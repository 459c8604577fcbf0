//! Motion planning by the Jacobian pseudoinverse algorithm of the endogenous
//! configuration space approach (seed 001, eqs. (10)–(14)).
//!
//! A [`Task`] asks for a control steering the system from `start` to `goal` in
//! time T. [`plan`] iterates λ ← λ − γ J⁺(λ)(K(λ) − q_d) on the end-point map
//! K of a [`Parametrization`](crate::param::Parametrization) (the Galerkin form of eq. (11) with the
//! pseudoinverse (14)), with a singularity-robust damped variant, a guard
//! against starting at a singular control, verification of the end point by an
//! independent tighter integration, and an optional refinement toward minimum
//! control energy on the goal manifold: SQP with the exact Lagrangian Hessian
//! (issue 12; [`EnergyRefinement`] reports its KKT residual and second-order
//! test), with a first-order feasible-path method as the fallback.
//!
//! Modules, each importing only those below it (and this one's types):
//!
//! ```text
//! driver   plan, plan_to_goal (with_constraints): validate → guess → newton → refine → report
//!   ├─ validate   checks of the task and the options
//!   ├─ guess      initial control λ⁰, deterministic perturbation directions
//!   ├─ sqp        second-order minimum energy (SQP, exact W)  → solver, linalg
//!   ├─ refine     feasible-path minimum energy (the fallback) → solver
//!   └─ newton     Gauss–Newton / damped loop, singular starts → solver, guess
//!        solver   Iterate, Solver: evaluation, tolerances, verification, report
//!                                                             → failure, linalg
//!          failure    IterationFailure: why a phase stopped (→ PlanStatus, message)
//!          linalg     norm, thin SVD: J⁺e, damped step, range residual
//! endpoint, goal  the map K(λ) with J, and the goal's error e(q)
//! ```

mod constrained;
pub mod constraints;
mod driver;
mod endpoint;
mod failure;
mod goal;
mod guess;
mod linalg;
mod newton;
mod qp;
mod refine;
mod solver;
mod sqp;
mod validate;

pub use constraints::{
    Bound, ConstraintKind, ConstraintMargin, ConstraintReport, Constraints, PathConstraint,
    PathLimit,
};
pub use driver::{plan, plan_to_goal, plan_to_goal_with_constraints, plan_with_constraints};
pub use endpoint::{EndpointMap, singular_values};
pub use goal::{Goal, StateGoal};

use serde::{Deserialize, Serialize};

use crate::sim::IntegratorOptions;

/// A point-to-point motion planning task.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Task {
    /// Name, e.g. `"T01"`.
    pub name: String,
    /// Start state q₀.
    pub start: Vec<f64>,
    /// Goal state q_d.
    pub goal: Vec<f64>,
    /// Horizon T > 0.
    pub horizon: f64,
}

/// The update rule of the iteration.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Method {
    /// λ ← λ − γ J⁺ e (Moore–Penrose; eq. (14)); falls back to a damped step
    /// for an iteration whose full step does not reduce the error.
    Pseudoinverse,
    /// Singularity-robust damped least squares λ ← λ − Jᵀ(JJᵀ + μ²I)⁻¹ e with
    /// adaptive damping μ (divided by 10 after a successful step, multiplied by
    /// 10 after a failed one).
    Damped,
}

/// The initial control.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum InitialGuess {
    /// Straight line in the directly actuated coordinates
    /// ([`crate::system::ControlAffine::direct_input`]) plus a loop: input 2k
    /// gets `loop_amplitude` on its first sine, input 2k+1 on its first cosine
    /// (design note src-manipulator.md §6).
    Default {
        /// Amplitude of the loop (2 in the design note).
        loop_amplitude: f64,
    },
    /// The zero control.
    Zero,
    /// Given coefficients.
    Given(Vec<f64>),
}

/// Options of [`plan`]. Missing fields deserialize to their defaults.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct PlannerOptions {
    /// Stop when ‖K(λ) − q_d‖ ≤ `tol` (default 1e-10).
    pub tol: f64,
    /// Largest number of iterations (default 100).
    pub max_iter: usize,
    /// Step length γ ∈ (0, 1] (default 1).
    pub gamma: f64,
    /// Update rule.
    pub method: Method,
    /// Reach angle goals literally instead of modulo 2π.
    pub lift_angles: bool,
    /// A control is treated as singular when σ_min(J)/σ_max(J) < `singular_tol`
    /// (default 1e-6, i.e. 1e-12 on the Gramian JJᵀ).
    pub singular_tol: f64,
    /// Size δ of the perturbation applied to a singular start (default 0.5, in
    /// the L² norm of the control).
    pub perturbation: f64,
    /// Refine the solution toward minimum control energy while keeping the
    /// goal: a local solution of min |λ|² s.t. e(K(λ)) = 0 by SQP with the
    /// exact Lagrangian Hessian, started from the pseudoinverse plan (the
    /// first-order feasible-path method where SQP cannot be used or stops);
    /// see [`EnergyRefinement`].
    pub refine_energy: bool,
    /// Re-integrate the result with 100× tighter tolerances and report that end
    /// point (default true).
    pub verify: bool,
    /// Integrator tolerances of the iteration.
    pub integrator: IntegratorOptions,
    /// Initial control.
    pub guess: InitialGuess,
    /// How the end-point map and its derivatives are computed (default
    /// `auto`: quadrature for a detected cascade, collocation for other
    /// triangular fields, the integrator otherwise).
    pub endpoint: EndpointMethod,
    /// How the integrator's Jacobian of the goal's error is computed
    /// (default `auto`: the adjoint for goals with few outputs against many
    /// coefficients, forward sensitivities otherwise; [`JacobianMethod`]).
    pub jacobian: JacobianMethod,
}

/// How the end-point map K(λ), J(λ) and the Hessians are computed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum EndpointMethod {
    /// The quadrature map where the system is a cascade
    /// ([`crate::system::detect_cascade`]), the collocation where its fields
    /// are otherwise triangular ([`crate::system::is_triangular`]), the
    /// integrator otherwise. A failed plan on a quadrature or collocation
    /// map is planned again on the integrator.
    #[default]
    Auto,
    /// Adaptive DOP853 on the state with its (first- or second-order)
    /// sensitivities.
    Integrator,
    /// Composite Gauss–Legendre quadrature of a cascade system
    /// ([`crate::sim::cascade`]); an error for a system without one.
    Quadrature,
    /// Gauss–Legendre collocation on a grid sized for the control, with
    /// the Jacobian by its discrete adjoint ([`crate::sim::collocation`]);
    /// any system (an evaluation whose stage equations do not contract
    /// integrates instead, and so does the rest of the plan).
    Collocation,
}

impl EndpointMethod {
    /// The serialized name: `auto`, `integrator`, `quadrature` or
    /// `collocation`.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Auto => "auto",
            Self::Integrator => "integrator",
            Self::Quadrature => "quadrature",
            Self::Collocation => "collocation",
        }
    }
    /// Whether the method evaluates the end point by a rule on a grid
    /// (quadrature, collocation) rather than the error-controlled
    /// integrator: the planners verify its converged plans by the
    /// integrator and fall back to it where the two disagree.
    pub fn is_fixed_rule(self) -> bool {
        matches!(self, Self::Quadrature | Self::Collocation)
    }
}

/// How the integrator computes the Jacobian (∂e/∂q)·∂K/∂λ of the goal's
/// error e (k outputs) in the Newton iteration (the quadrature map of a
/// cascade has its own), and the minimum-energy SQP's Lagrangian Hessians:
/// by the second-order discrete adjoint ([`crate::sim`]'s `curvature`: a
/// recorded forward-sensitivity integration swept backward, n·p states)
/// except with `Forward`, which integrates the n·p(p+1)/2 second-order
/// sensitivities.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum JacobianMethod {
    /// `Adjoint` when 2k ≤ p (p = m·pb coefficients) and the forward
    /// sensitivities would add n·p ≥ 200 states, `Forward` otherwise
    /// (measured crossover; the figures are in `plan/endpoint.rs`).
    #[default]
    Auto,
    /// Forward sensitivities S = ∂q/∂λ integrated with the state (n × m·p
    /// extra states, in the error control).
    Forward,
    /// The discrete adjoint of the state's integration
    /// ([`crate::sim`]'s recorded steps swept backward with the k rows of
    /// ∂e/∂q): a cost in k instead of m·p. Falls back to `Forward` where
    /// the recording would be too large (over 64 MiB).
    Adjoint,
}

/// How a derivative was computed ([`Derivatives`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum DerivativeMethod {
    /// The cascade's quadrature map.
    Quadrature,
    /// Forward sensitivities integrated with the state (first or second
    /// order).
    Forward,
    /// The discrete adjoint of the integration (first or second order).
    Adjoint,
    /// The discrete adjoint of the Gauss collocation.
    Collocation,
}

/// Which methods gave a plan's derivatives (what [`JacobianMethod::Auto`]
/// and [`EndpointMethod::Auto`] chose): the goal's Jacobian in the
/// iterations of the last phase that ran (the Newton iteration, or the
/// minimum-energy SQP), and the SQP's Lagrangian Hessians (`None` without
/// refinement).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Derivatives {
    /// The goal's Jacobian (`None`: none was evaluated).
    pub jacobian: Option<DerivativeMethod>,
    /// The SQP's Hessians.
    pub hessian: Option<DerivativeMethod>,
}

impl Default for PlannerOptions {
    fn default() -> Self {
        Self {
            tol: 1e-10,
            max_iter: 100,
            gamma: 1.0,
            method: Method::Pseudoinverse,
            lift_angles: false,
            singular_tol: 1e-6,
            perturbation: 0.5,
            refine_energy: false,
            verify: true,
            integrator: IntegratorOptions::default(),
            guess: InitialGuess::Default {
                loop_amplitude: 2.0,
            },
            endpoint: EndpointMethod::Auto,
            jacobian: JacobianMethod::Auto,
        }
    }
}

/// How a planning run ended. Only `Converged` reached the goal within `tol`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PlanStatus {
    /// ‖K − q_d‖ ≤ tol, confirmed by the verification integration.
    Converged,
    /// The iteration limit was reached.
    MaxIterations,
    /// No step (even heavily damped) reduced the error.
    Stalled,
    /// The control stayed singular (σ_min/σ_max below `singular_tol`) after
    /// the allowed perturbations.
    Singular,
    /// The error or the state became non-finite, or the integrator failed.
    Diverged,
    /// A non-iterative plan (e.g. the perturbative planner of the Chaplygin
    /// models): the goal is reached only to the method's order, and the
    /// outcome reports the error actually reached.
    Approximate,
    /// A non-iterative plan whose error exceeds what its method promises
    /// (the perturbative planner on a maneuver too large for it).
    Inaccurate,
    /// No plan satisfying every constraint (state and input bounds, path
    /// constraints) on the dense check grid was found; the message names
    /// the worst violation, its constraint and its time.
    Infeasible,
}

impl PlanStatus {
    /// Whether the goal was reached.
    pub fn is_success(self) -> bool {
        self == PlanStatus::Converged
    }

    /// The serialized name of the status.
    ///
    /// ```
    /// use nonholonomic::plan::PlanStatus;
    ///
    /// assert_eq!(PlanStatus::MaxIterations.as_str(), "max_iterations");
    /// assert_eq!(
    ///     serde_json::to_string(&PlanStatus::Converged).expect("serializable"),
    ///     format!("\"{}\"", PlanStatus::Converged.as_str())
    /// );
    /// ```
    pub fn as_str(self) -> &'static str {
        match self {
            PlanStatus::Converged => "converged",
            PlanStatus::MaxIterations => "max_iterations",
            PlanStatus::Stalled => "stalled",
            PlanStatus::Singular => "singular",
            PlanStatus::Diverged => "diverged",
            PlanStatus::Approximate => "approximate",
            PlanStatus::Inaccurate => "inaccurate",
            PlanStatus::Infeasible => "infeasible",
        }
    }
}

/// One iteration of the planner.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct IterationRecord {
    /// Error ‖e‖ before the step.
    pub error: f64,
    /// σ_min(J)/σ_max(J) at the iterate.
    pub sigma_ratio: f64,
    /// ‖Δλ‖ of the accepted step.
    pub step_norm: f64,
    /// Damping μ of the accepted step (0 for a pure pseudoinverse step).
    pub damping: f64,
}

/// A start at (or near) a singular control and what was done about it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SingularStart {
    /// σ_min(J)/σ_max(J) at the initial control.
    pub sigma_ratio: f64,
    /// Smallest eigenvalue σ_min(J)² of the Galerkin Gramian J Jᵀ there.
    pub gramian_min_eigenvalue: f64,
    /// Number of perturbations applied (0 when the error lay in the range
    /// of J, so that the iteration could go on without one).
    pub perturbations: usize,
    /// σ_min(J)/σ_max(J) after them.
    pub sigma_ratio_after: f64,
}

/// How the minimum-energy refinement was computed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum RefinementMethod {
    /// SQP with the exact Lagrangian Hessian (second-order sensitivities),
    /// a null-space step with inertia correction, an ℓ1 merit line search
    /// and a second-order correction (issue 12).
    Sqp,
    /// The first-order feasible-path descent with a Gauss–Newton merit
    /// phase (the fallback where SQP cannot be used or stops).
    #[default]
    FeasiblePath,
    /// SQP on the sampled state, input and path constraints (issue 13):
    /// the Lagrangian Hessian of the goal part, inequality QPs solved
    /// exactly, an ℓ1 merit line search.
    ConstrainedSqp,
}

/// One iteration of the SQP minimum-energy refinement.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SqpIteration {
    /// |λ|² at the iterate.
    pub energy: f64,
    /// ‖e(K(λ))‖ at the iterate.
    pub constraint_violation: f64,
    /// ‖2λ + Jᵀμ‖∞ with the least-squares multiplier μ at the iterate.
    pub kkt_residual: f64,
    /// Smallest eigenvalue of the reduced Hessian ZᵀWZ at the iterate.
    pub reduced_hessian_min_eigenvalue: f64,
    /// Shift δ added to ZᵀWZ for the step (0 when it was positive definite).
    pub hessian_shift: f64,
    /// Penalty parameter ρ of the ℓ1 merit |λ|² + ρ‖e‖₁ of the line search.
    pub penalty: f64,
    /// ‖Δλ‖ of the accepted step.
    pub step_norm: f64,
    /// Step length α of the accepted step.
    pub step_length: f64,
    /// Whether the accepted step used the second-order correction.
    pub second_order_correction: bool,
}

/// Result of the minimum-energy refinement: a local solution of
/// min |λ|² s.t. e(K(λ)) = 0 started from the pseudoinverse plan.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EnergyRefinement {
    /// Energy of the pseudoinverse iterate the refinement started from.
    /// Unconstrained, the Newton loop hands it over once its goal error is
    /// 1 % of the initial guess's (the SQP converges to the goal itself),
    /// so this is near, not equal to, the energy of the converged
    /// pseudoinverse plan (`plan` without `refine_energy`); with
    /// constraints it is the feasible plan's.
    pub energy_before: f64,
    /// Energy after refinement.
    pub energy_after: f64,
    /// Refinement iterations.
    pub iterations: usize,
    /// ‖(I − J⁺J) λ‖ / ‖λ‖ at the end: 0 at a stationary point of the energy
    /// on the goal manifold.
    pub null_space_residual: f64,
    /// True when refinement found nothing better and the pseudoinverse
    /// solution was kept.
    pub kept_original: bool,
    /// The method that produced the result.
    #[serde(default)]
    pub method: RefinementMethod,
    /// First-order optimality at the returned plan: ‖∇ₗL‖∞ = ‖2λ + Jᵀμ‖∞
    /// with μ = −2(JJᵀ)⁻¹Jλ the least-squares multiplier.
    #[serde(default = "f64_nan", deserialize_with = "nan_if_null")]
    pub kkt_residual: f64,
    /// Whether the reduced Hessian ZᵀWZ of the Lagrangian at the SQP
    /// solution (W = 2I + Σ μᵢ∇²eᵢ, Z a basis of ker J) is positive
    /// definite (smallest eigenvalue above 1e-7·max(2, ‖ZᵀWZ‖), i.e. beyond
    /// rounding and integration error): with the KKT conditions, a certified
    /// strict local minimum. `Some(false)` is a saddle point or a singular
    /// reduced Hessian (e.g. a family of minima, as on the Brockett lift);
    /// `message` says which. `None` when it was not computed (the
    /// feasible-path method).
    #[serde(default)]
    pub reduced_hessian_pd: Option<bool>,
    /// Smallest eigenvalue of ZᵀWZ there (`None` when not computed).
    #[serde(default)]
    pub reduced_hessian_min_eigenvalue: Option<f64>,
    /// The Lagrange multipliers μ of the goal constraints at the result
    /// (empty when not computed).
    #[serde(default)]
    pub multipliers: Vec<f64>,
    /// A sentence on the outcome (certified minimum, stationary point only,
    /// or why SQP handed over to the feasible-path method).
    #[serde(default)]
    pub message: String,
    /// The SQP iterations (those of the abandoned SQP attempt when the
    /// feasible-path method was used instead).
    #[serde(default)]
    pub log: Vec<SqpIteration>,
}

fn f64_nan() -> f64 {
    f64::NAN
}

/// The final end point's integration at 100× tighter tolerance than the
/// iteration's (the reported `final_state` and `endpoint_error` are from it).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Verification {
    /// Relative tolerance of that integration.
    pub rtol: f64,
    /// ‖K_iteration − K_verification‖, the error of the iteration's end
    /// point: when the iterate was also integrated at the working
    /// tolerance, or its end point taken by a fixed rule (quadrature,
    /// collocation) too; `None` when the last trial was integrated at the
    /// tight tolerance directly.
    pub discrepancy: Option<f64>,
}

/// The outcome of [`plan`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PlanReport {
    /// How the run ended.
    pub status: PlanStatus,
    /// A sentence on the outcome.
    pub message: String,
    /// Iterations of the main loop (refinement counted separately).
    pub iterations: usize,
    /// The (best) control coefficients found.
    pub lambda: Vec<f64>,
    /// K(λ): the end point of the continuous system (verified when enabled).
    pub final_state: Vec<f64>,
    /// ‖K(λ) − q_d‖ (angles modulo 2π unless lifted).
    #[serde(deserialize_with = "nan_if_null")]
    pub endpoint_error: f64,
    /// σ_min(J) at the result.
    #[serde(deserialize_with = "nan_if_null")]
    pub sigma_min: f64,
    /// σ_max(J) at the result.
    #[serde(deserialize_with = "nan_if_null")]
    pub sigma_max: f64,
    /// ∫|u|² dt = |λ|².
    pub control_energy: f64,
    /// Set when the start was a singular control.
    pub singular_start: Option<SingularStart>,
    /// Set when refinement was asked for.
    pub refinement: Option<EnergyRefinement>,
    /// Set when verification was enabled.
    pub verification: Option<Verification>,
    /// Per-iteration history.
    pub history: Vec<IterationRecord>,
    /// The constraints checked on the dense grid, when the plan had any.
    #[serde(default)]
    pub constraints: Option<ConstraintReport>,
    /// The end-point map the result was computed with: `integrator` or
    /// `quadrature` (what `auto` chose, or the integrator a quadrature plan
    /// fell back to).
    #[serde(default)]
    pub endpoint_method: EndpointMethod,
    /// How the Jacobian and the SQP's Hessians were computed.
    #[serde(default)]
    pub derivatives: Derivatives,
}

/// Deserialize an `f64` that may be `null` as NaN: serde_json writes NaN
/// (e.g. the error of a report without an iterate) as `null`.
fn nan_if_null<'de, D: serde::Deserializer<'de>>(d: D) -> std::result::Result<f64, D::Error> {
    Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
}

#[cfg(test)]
mod tests;
