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
use num_dual::Dual64;
use serde::Serialize;

use super::perturbation::{PerturbativePlan, simulate_plan};
use super::rotation::{quat_conj, quat_log, quat_mul};
use super::{ChaplyginRobot, OMEGA, POS, SHAPE};
use nonholonomic::param::{BasisSpec, Parametrization};
use nonholonomic::plan::{Goal, InitialGuess, PlanReport, PlannerOptions, plan_to_goal};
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
}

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
    /// Planner options (tolerance 1e-10 by default).
    pub planner: PlannerOptions,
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
    /// Whether the perturbative plan was the initial guess.
    pub warm_started: bool,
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
    let samples = 4000;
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
/// plan of the same maneuver and horizon to start from.
pub fn plan_exact(
    robot: &ChaplyginRobot,
    opts: &ExactOptions,
    warm: Option<&PerturbativePlan>,
) -> Result<ExactPlan, super::perturbation::PerturbationError> {
    if robot.has_shape_inputs() {
        return Err(super::perturbation::PerturbationError::Unsupported(
            "exact planning works on the torque inputs; use the robot without shape inputs".into(),
        ));
    }
    let param = torque_basis(robot, opts.horizon, opts.harmonics)?;
    let mut popts = opts.planner.clone();
    let warm_started = warm.is_some();
    if let Some(p) = warm {
        popts.guess = InitialGuess::Given(project_plan(robot, p, &opts.start, &param)?);
    }
    let goal = ManeuverGoal::new(robot, opts.start, opts.zf, opts.xf);
    let mut q0 = vec![0.0; robot.nx()];
    q0[..4].copy_from_slice(&opts.start);
    let report = plan_to_goal(robot, &q0, opts.horizon, &goal, &param, &popts)?;
    Ok(ExactPlan {
        report,
        outputs: goal.names(),
        basis: BasisSpec::Fourier {
            harmonics: opts.harmonics,
        },
        warm_started,
    })
}
