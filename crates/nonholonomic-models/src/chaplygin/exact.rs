//! Exact motion planning of the Chaplygin sphere/top on the full nonlinear
//! dynamics (beyond the paper): the core's Jacobian pseudoinverse planner
//! ([`nonholonomic::plan::plan_to_goal`]) on the torques in a Fourier basis,
//! with the outputs
//!
//! e(q(T)) = (z(T) − zf, x(T) − xf, ṙ(T) [, ω(T)]),  z = log(Reᵀ R),
//!
//! whose Jacobian ∂e/∂q is exact (forward AD through the quaternion log).
//! For the sphere started at rest K ≡ 0 (design note §3.1), so ω = −A(Γ)ṙ and
//! ω(T) = 0 follows from ṙ(T) = 0: adding ω would make J rank-deficient by 3,
//! so the sphere's outputs are (z, x, ṙ) (8) and the top's (z, x, ṙ, ω) (11).
//! The rotor angles r(T) are free. The warm start projects the perturbative
//! plan's torque history onto the basis (design note §11).

use nalgebra::DMatrix;
use num_dual::{Dual64, HyperDual64};
use serde::Serialize;

use super::perturbation::{PerturbativePlan, simulate_plan};
use super::rotation::{quat_conj, quat_log, quat_mul};
use super::{ChaplyginRobot, OMEGA, POS, SHAPE};
use nonholonomic::param::{BasisSpec, Parametrization};
use nonholonomic::plan::{
    Constraints, Goal, InitialGuess, PlanReport, PlannerOptions, plan_to_goal_with_constraints,
};
use nonholonomic::sim::IntegratorOptions;
use nonholonomic::system::{ControlAffine, Scalar};

/// The goal (z, x, ṙ [, ω])(T) = (zf, xf, 0 [, 0]) of a maneuver from rest.
#[derive(Debug, Clone)]
pub struct ManeuverGoal {
    start: [f64; 4],
    zf: [f64; 3],
    xf: [f64; 2],
    n: usize,
    nx: usize,
    with_omega: bool,
}

impl ManeuverGoal {
    /// The goal for `robot` from the attitude `start` (unit quaternion); ω(T)
    /// is an output unless the robot is a sphere (see the module docs).
    pub fn new(robot: &ChaplyginRobot, start: [f64; 4], zf: [f64; 3], xf: [f64; 2]) -> Self {
        Self {
            start,
            zf,
            xf,
            n: robot.actuators(),
            nx: robot.nx(),
            with_omega: !robot.is_sphere(),
        }
    }

    /// Names of the outputs, in order.
    pub fn names(&self) -> Vec<String> {
        let mut v: Vec<String> = ["z1", "z2", "z3", "x1", "x2"].map(String::from).to_vec();
        v.extend((1..=self.n).map(|i| format!("rdot{i}")));
        if self.with_omega {
            v.extend(["w1", "w2", "w3"].map(String::from));
        }
        v
    }

    fn attitude_error<S: Scalar>(&self, q: &[S]) -> [S; 3] {
        let qe = self.start.map(S::from);
        let qq = [q[0], q[1], q[2], q[3]];
        let z = quat_log(&quat_mul(&quat_conj(&qe), &qq));
        std::array::from_fn(|k| z[k] - S::from(self.zf[k]))
    }
}

impl Goal for ManeuverGoal {
    fn dim(&self) -> usize {
        5 + self.n + if self.with_omega { 3 } else { 0 }
    }
    fn error(&self, q: &[f64]) -> Vec<f64> {
        let mut e = self.attitude_error(q).to_vec();
        e.push(q[POS] - self.xf[0]);
        e.push(q[POS + 1] - self.xf[1]);
        e.extend_from_slice(&q[SHAPE + self.n..SHAPE + 2 * self.n]);
        if self.with_omega {
            e.extend_from_slice(&q[OMEGA..OMEGA + 3]);
        }
        e
    }
    fn jacobian(&self, q: &[f64]) -> Option<DMatrix<f64>> {
        let mut d = DMatrix::zeros(self.dim(), self.nx);
        for c in 0..4 {
            let qd: Vec<Dual64> = q[..4]
                .iter()
                .enumerate()
                .map(|(k, v)| Dual64::new(*v, if k == c { 1.0 } else { 0.0 }))
                .collect();
            let z = self.attitude_error(&qd);
            for r in 0..3 {
                d[(r, c)] = z[r].eps;
            }
        }
        d[(3, POS)] = 1.0;
        d[(4, POS + 1)] = 1.0;
        for i in 0..self.n {
            d[(5 + i, SHAPE + self.n + i)] = 1.0;
        }
        if self.with_omega {
            for k in 0..3 {
                d[(5 + self.n + k, OMEGA + k)] = 1.0;
            }
        }
        Some(d)
    }
    /// Σᵢ wᵢ ∇²eᵢ: only the attitude error z = log(Reᵀ R) is curved; its
    /// second derivatives in the quaternion come from hyper-dual numbers
    /// (exact), for the SQP minimum-energy refinement.
    fn weighted_hessian(&self, q: &[f64], w: &[f64]) -> Option<DMatrix<f64>> {
        let mut h = DMatrix::zeros(self.nx, self.nx);
        for k in 0..4 {
            for l in k..4 {
                let qh: Vec<HyperDual64> = q[..4]
                    .iter()
                    .enumerate()
                    .map(|(i, v)| {
                        HyperDual64::new(
                            *v,
                            if i == k { 1.0 } else { 0.0 },
                            if i == l { 1.0 } else { 0.0 },
                            0.0,
                        )
                    })
                    .collect();
                let z = self.attitude_error(&qh);
                let v: f64 = (0..3).map(|r| w[r] * z[r].eps1eps2).sum();
                h[(k, l)] = v;
                h[(l, k)] = v;
            }
        }
        Some(h)
    }
}

/// Where the exact iteration starts.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum InitialControl {
    /// The zero torque (perturbed by the core planner when singular); if that
    /// does not converge within [`AUTO_ZERO_ITERATIONS`] iterations, the
    /// perturbative plan. The zero start usually gives far lower energies
    /// (the paper's families use high frequencies), the warm start is the
    /// more robust (README, "The paper's four examples").
    Auto,
    /// The zero torque.
    Zero,
    /// The perturbative plan's torques projected on the basis.
    Perturbative,
    /// Given coefficients.
    Given(Vec<f64>),
}

/// Iterations allowed to the zero start of [`InitialControl::Auto`] before
/// it falls back to the perturbative plan.
pub const AUTO_ZERO_ITERATIONS: usize = 30;

/// Options of [`plan_exact`].
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ExactOptions {
    /// Final exponential coordinates zf.
    pub zf: [f64; 3],
    /// Final contact position xf.
    pub xf: [f64; 2],
    /// Start attitude (unit quaternion); the start is at rest at x = 0.
    pub start: [f64; 4],
    /// Horizon T.
    pub horizon: f64,
    /// Harmonics of the Fourier basis of each torque.
    pub harmonics: usize,
    /// The initial control.
    pub initial: InitialControl,
    /// Planner options (its `guess` is set from `initial`).
    pub planner: PlannerOptions,
}

impl ExactOptions {
    /// The defaults for `robot`: 8 harmonics, tolerance 1e-10, start `Auto`,
    /// and a singular tolerance of 1e-12 for the top, whose Γ·K direction is
    /// reachable at second order only (σ_min/σ_max ≈ 1e-8 at every control;
    /// design note §11), 1e-6 (the core's default) for the sphere.
    pub fn new(robot: &ChaplyginRobot, zf: [f64; 3], xf: [f64; 2], horizon: f64) -> Self {
        Self {
            zf,
            xf,
            start: [1.0, 0.0, 0.0, 0.0],
            horizon,
            harmonics: 8,
            initial: InitialControl::Auto,
            planner: PlannerOptions {
                singular_tol: if robot.is_sphere() { 1e-6 } else { 1e-12 },
                integrator: IntegratorOptions {
                    max_steps: 200_000,
                    ..IntegratorOptions::default()
                },
                ..PlannerOptions::default()
            },
        }
    }
}

/// An exact plan: the core planner's report with the outputs named.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ExactPlan {
    /// The planner's report (`lambda` = torque coefficients, input by input,
    /// in the orthonormal Fourier basis of `harmonics` harmonics on [0, T]).
    pub report: PlanReport,
    /// Output names of the goal.
    pub outputs: Vec<String>,
    /// The basis.
    pub basis: BasisSpec,
    /// Whether the perturbative plan was the initial guess (of the run reported).
    pub warm_started: bool,
    /// How the run started: "zero", "perturbative", "given", or
    /// "zero, then perturbative" (an `Auto` start that fell back).
    pub initial: String,
}

/// The orthonormal Fourier parametrization of the torques on [0, T].
pub fn torque_basis(
    robot: &ChaplyginRobot,
    horizon: f64,
    harmonics: usize,
) -> Result<Parametrization, nonholonomic::Error> {
    let basis = BasisSpec::Fourier { harmonics }.build(horizon)?;
    Ok(Parametrization::new(basis, robot.nu()))
}

/// Project the torques of a perturbative plan onto the basis (the warm start).
pub fn project_plan(
    robot: &ChaplyginRobot,
    plan: &PerturbativePlan,
    start: &[f64; 4],
    param: &Parametrization,
) -> Result<Vec<f64>, super::perturbation::PerturbationError> {
    let samples = 800;
    let opts = IntegratorOptions {
        rtol: 1e-10,
        atol: 1e-12,
        max_steps: 200_000,
    };
    let tr = simulate_plan(robot, plan, start, samples, &opts)?;
    let t_end = plan.horizon;
    Ok(param.project(|t, u| {
        let x = (t / t_end * samples as f64).clamp(0.0, samples as f64);
        let k = (x.floor() as usize).min(samples - 1);
        let f = x - k as f64;
        for (j, uj) in u.iter_mut().enumerate() {
            *uj = (1.0 - f) * tr.u[k][j] + f * tr.u[k + 1][j];
        }
    }))
}

/// Plan the maneuver exactly (see the module docs). `warm` is a perturbative
/// plan of the same maneuver and horizon, needed by
/// [`InitialControl::Perturbative`] and used as the fallback of `Auto`.
///
/// ```
/// use nonholonomic_models::chaplygin::{ChaplyginParams, ChaplyginRobot};
/// use nonholonomic_models::chaplygin::exact::{ExactOptions, plan_exact};
/// let sphere = ChaplyginRobot::new(ChaplyginParams::paper_sphere())?;
/// // Roll 2.5 mm along both axes and come back to the start attitude, at rest, in T = 4π.
/// let opts = ExactOptions::new(&sphere, [0.0; 3], [-0.0025, 0.0025], 4.0 * std::f64::consts::PI);
/// let plan = plan_exact(&sphere, &opts, None)?;
/// assert!(plan.report.status.is_success() && plan.report.endpoint_error <= 1e-10);
/// let q = &plan.report.final_state;
/// assert!((q[4] + 0.0025).abs() < 1e-10 && (q[5] - 0.0025).abs() < 1e-10);
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
pub fn plan_exact(
    robot: &ChaplyginRobot,
    opts: &ExactOptions,
    warm: Option<&PerturbativePlan>,
) -> Result<ExactPlan, super::perturbation::PerturbationError> {
    plan_exact_within(robot, opts, warm, &Constraints::default())
}

/// [`plan_exact`] with limits (issue 13): torque bounds, bounds on the
/// states (q, x, ω, r, ṙ) and path constraints h(q) ≥ 0 — an obstacle
/// around which the contact point x must roll, for instance — honoured by
/// the core's constrained planner
/// ([`nonholonomic::plan::plan_to_goal_with_constraints`]): `Converged`
/// only if the goal is reached and every limit holds on the dense check
/// grid, else `Infeasible` with the worst violation.
pub fn plan_exact_within(
    robot: &ChaplyginRobot,
    opts: &ExactOptions,
    warm: Option<&PerturbativePlan>,
    constraints: &Constraints,
) -> Result<ExactPlan, super::perturbation::PerturbationError> {
    use super::perturbation::PerturbationError as E;
    if robot.has_shape_inputs() {
        return Err(E::Unsupported(
            "exact planning works on the torque inputs; use the robot without shape inputs".into(),
        ));
    }
    if let Some(p) = warm
        && (p.horizon - opts.horizon).abs() > 1e-12 * opts.horizon
    {
        return Err(E::Invalid {
            what: "horizon".into(),
            reason: format!(
                "the perturbative plan lasts {} s but the exact plan {} s; a warm start needs the same horizon",
                p.horizon, opts.horizon
            ),
        });
    }
    let param = torque_basis(robot, opts.horizon, opts.harmonics)?;
    let goal = ManeuverGoal::new(robot, opts.start, opts.zf, opts.xf);
    let mut q0 = vec![0.0; robot.nx()];
    q0[..4].copy_from_slice(&opts.start);
    let run = |guess: InitialGuess, max_iter: usize| {
        let popts = PlannerOptions {
            guess,
            max_iter,
            ..opts.planner.clone()
        };
        plan_to_goal_with_constraints(robot, &q0, opts.horizon, &goal, &param, &popts, constraints)
    };
    let warm_guess = |p: &PerturbativePlan| -> Result<InitialGuess, E> {
        Ok(InitialGuess::Given(project_plan(
            robot,
            p,
            &opts.start,
            &param,
        )?))
    };
    let max_iter = opts.planner.max_iter;
    let (report, warm_started, initial) = match &opts.initial {
        InitialControl::Zero => (run(InitialGuess::Zero, max_iter)?, false, "zero"),
        InitialControl::Given(l) => (
            run(InitialGuess::Given(l.clone()), max_iter)?,
            false,
            "given",
        ),
        InitialControl::Perturbative => {
            let p = warm.ok_or_else(|| E::Invalid {
                what: "initial control".into(),
                reason: "a perturbative start needs the perturbative plan (three rotors)".into(),
            })?;
            (run(warm_guess(p)?, max_iter)?, true, "perturbative")
        }
        InitialControl::Auto => {
            let first = run(InitialGuess::Zero, max_iter.min(AUTO_ZERO_ITERATIONS))?;
            match warm {
                Some(p) if !first.status.is_success() => (
                    run(warm_guess(p)?, max_iter)?,
                    true,
                    "zero, then perturbative",
                ),
                _ => (first, false, "zero"),
            }
        }
    };
    Ok(ExactPlan {
        report,
        outputs: goal.names(),
        basis: BasisSpec::Fourier {
            harmonics: opts.harmonics,
        },
        warm_started,
        initial: initial.to_string(),
    })
}
