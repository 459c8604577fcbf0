//! Plans: point-to-point tasks by the Jacobian pseudoinverse (or damped)
//! iteration of seed 001, eqs. (10)–(14), and Chaplygin maneuvers
//! ([`super::maneuver`]).

use std::fmt;
use std::time::Instant;

use nonholonomic::param::{BasisSpec, Control};
use nonholonomic::plan::{
    self, ConstraintMargin, Derivatives, EndpointMethod, EnergyRefinement, InitialGuess,
    IterationRecord, JacobianMethod, Method, PlanReport, PlanStatus, PlannerOptions, SingularStart,
    Task, Verification,
};
use nonholonomic::sim::{self, IntegratorOptions};
use serde::{Deserialize, Serialize};

use super::maneuver::{self, ManeuverPlan, ManeuverSpec};
use super::params::nullable;
use super::series::Sampled;
use super::{ApiError, Model, Params, Result, positive};

/// The planner.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PlanMethod {
    /// Jacobian pseudoinverse (Gauss–Newton) steps.
    #[default]
    Pinv,
    /// Damped least squares with adaptive damping (singularity robust).
    Damped,
    /// The pseudoinverse planner; the name used for the Chaplygin models'
    /// exact planning on the full dynamics.
    Jacobian,
    /// The perturbative two-stage planner of Shen–Schneider–Bloch Sec. 6
    /// (Chaplygin models with three rotors).
    Perturbation,
}

/// The initial control of an iterative planner.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Guess {
    /// The planner's default: a straight line in the directly actuated
    /// coordinates plus a loop (tasks); the `initial` kind of the maneuver
    /// (Chaplygin).
    #[default]
    Default,
    /// The zero control.
    Zero,
    /// A given control (e.g. a previous plan's `control`).
    Control(Control),
}

/// What to plan and how. Every field has a default (`PlanRequest::default()`:
/// the model's default problem, Fourier with 2 harmonics for tasks and 8 per
/// torque for maneuvers, tolerance 1e-10).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PlanRequest {
    /// The task's name for the report (`custom` when start and goal are given).
    pub task: Option<String>,
    /// Start state (default: the model's default task).
    pub start: Option<Vec<f64>>,
    /// Goal state.
    pub goal: Option<Vec<f64>>,
    /// Horizon T (s) (default: the task's, else 1; maneuvers: the
    /// perturbative plan's T, else 4π).
    pub horizon: Option<f64>,
    /// Control basis (default: Fourier, 2 harmonics; 8 for maneuvers).
    pub basis: Option<BasisSpec>,
    /// The planner.
    pub method: PlanMethod,
    /// Stop when the end-point error is at most this.
    pub tol: f64,
    /// Largest number of iterations.
    pub max_iter: usize,
    /// Step length γ ∈ (0, 1].
    pub gamma: f64,
    /// Reach angle goals literally instead of modulo 2π.
    pub lift_angles: bool,
    /// Lower the control energy afterwards, keeping the goal.
    pub refine_energy: bool,
    /// Size of the perturbation of a singular initial control.
    pub perturbation: f64,
    /// Integrator tolerance (rtol = atol).
    pub rtol: f64,
    /// The initial control.
    pub guess: Guess,
    /// Chaplygin models: the maneuver.
    pub maneuver: ManeuverSpec,
    /// Samples of the trajectory returned with the outcome.
    pub samples: usize,
    /// Return the sampled motion (for files and pictures).
    pub trajectory: bool,
    /// Plan this many times and report the median wall time (the exact
    /// Chaplygin planner too; its closed-form perturbative plan is computed
    /// once).
    pub repeat: usize,
    /// State and input bounds (issue 13): name → [lo, hi], null for an
    /// open side, on all of [0, T]; added to (and overriding) a model
    /// file's `[bounds]`.
    pub bounds: super::BoundsSpec,
    /// Path constraints: expressions h over the states (model-file
    /// language), meaning h(q(t)) ≥ 0 on all of [0, T]; added to a model
    /// file's `[[constraint]]`.
    pub constraints: Vec<String>,
    /// How the end-point map is computed: `auto` (quadrature for a cascade
    /// system such as the SRC manipulator, collocation for other triangular
    /// fields such as the kinematic car, the integrator otherwise),
    /// `integrator`, `quadrature` or `collocation`.
    pub endpoint: EndpointMethod,
    /// How the integrator computes the goal's Jacobian: `auto` (the adjoint
    /// for few outputs against many coefficients, as the Chaplygin
    /// maneuvers' 8 or 11 outputs against 51 coefficients), `forward`
    /// (sensitivities) or `adjoint`.
    pub jacobian: JacobianMethod,
}

impl Default for PlanRequest {
    fn default() -> Self {
        Self {
            task: None,
            start: None,
            goal: None,
            horizon: None,
            basis: None,
            method: PlanMethod::Pinv,
            tol: 1e-10,
            max_iter: 100,
            gamma: 1.0,
            lift_angles: false,
            refine_energy: false,
            perturbation: 0.5,
            rtol: 1e-12,
            guess: Guess::Default,
            maneuver: ManeuverSpec::default(),
            samples: 200,
            trajectory: false,
            repeat: 1,
            bounds: super::BoundsSpec::new(),
            constraints: Vec::new(),
            endpoint: EndpointMethod::Auto,
            jacobian: JacobianMethod::Auto,
        }
    }
}

impl PlanRequest {
    /// A request for `task` with the default options.
    pub fn for_task(task: &Task) -> Self {
        Self {
            task: Some(task.name.clone()),
            start: Some(task.start.clone()),
            goal: Some(task.goal.clone()),
            horizon: Some(task.horizon),
            ..Self::default()
        }
    }
}

/// A planned task (`plan --json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TaskPlan {
    /// Model name (or file).
    pub model: String,
    /// Parameter overrides.
    pub params: Params,
    /// Task name (`custom` for a given start and goal).
    pub task: String,
    /// Start state.
    pub start: Vec<f64>,
    /// Goal state.
    pub goal: Vec<f64>,
    /// Horizon (s).
    pub horizon: f64,
    /// State names.
    pub state_names: Vec<String>,
    /// Input names.
    pub input_names: Vec<String>,
    /// How the run ended.
    pub status: PlanStatus,
    /// A sentence on the outcome.
    pub message: String,
    /// Iterations of the main loop.
    pub iterations: usize,
    /// ‖K(λ) − q_d‖ of the verified end point (null if not finite).
    #[serde(with = "nullable")]
    pub endpoint_error: f64,
    /// K(λ).
    pub final_state: Vec<f64>,
    /// σ_min(J) at the result.
    #[serde(with = "nullable")]
    pub sigma_min: f64,
    /// σ_max(J) at the result.
    #[serde(with = "nullable")]
    pub sigma_max: f64,
    /// ∫|u|²dt = |λ|².
    pub control_energy: f64,
    /// Median wall time of the runs (s).
    pub wall_time_s: f64,
    /// Set when the initial control was singular.
    pub singular_start: Option<SingularStart>,
    /// Set when the energy was refined.
    pub refinement: Option<EnergyRefinement>,
    /// The verification of the end point.
    pub verification: Option<Verification>,
    /// The end-point map used: `integrator` or `quadrature` (a cascade's).
    #[serde(default)]
    pub endpoint_method: EndpointMethod,
    /// How the Jacobian and the SQP's Hessians were computed.
    #[serde(default)]
    pub derivatives: Derivatives,
    /// The control, for re-simulation.
    pub control: Control,
    /// Per-iteration history.
    pub history: Vec<IterationRecord>,
    /// Each constraint's smallest margin on the dense check grid and where
    /// (absent for an unconstrained plan).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub constraints: Option<Vec<ConstraintMargin>>,
    /// The worst violation max(0, −margin) over all constraints there.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_constraint_violation: Option<f64>,
    /// Time points of that check (≥ 1001 plus the integrator's steps).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub constraint_check_points: Option<usize>,
    /// The sampled motion, when asked for (not serialized).
    #[serde(skip)]
    pub sampled: Option<Sampled>,
}

/// The outcome of [`Model::plan`]: a task plan or a maneuver plan,
/// serialized as the one it is.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
#[allow(clippy::large_enum_variant)]
pub enum PlanOutcome {
    /// A point-to-point plan.
    Task(TaskPlan),
    /// A Chaplygin maneuver.
    Maneuver(ManeuverPlan),
}

impl PlanOutcome {
    /// How the run ended.
    pub fn status(&self) -> PlanStatus {
        match self {
            Self::Task(p) => p.status,
            Self::Maneuver(p) => p.status,
        }
    }

    /// Whether the goal was reached within the tolerance.
    pub fn converged(&self) -> bool {
        self.status().is_success()
    }

    /// Whether the planner did what it promises: converged, or produced its
    /// approximate (perturbative) plan. Front ends exit with success on it.
    pub fn succeeded(&self) -> bool {
        self.converged() || self.status() == PlanStatus::Approximate
    }

    /// The error reached: the end-point (or output) error of the iterative
    /// planners, the output error of the perturbative one.
    pub fn endpoint_error(&self) -> f64 {
        match self {
            Self::Task(p) => p.endpoint_error,
            Self::Maneuver(p) => p.endpoint_error.unwrap_or(p.output_error),
        }
    }

    /// The control as coefficients (none for the perturbative planner, whose
    /// torques are a feedback law).
    pub fn control(&self) -> Option<&Control> {
        match self {
            Self::Task(p) => Some(&p.control),
            Self::Maneuver(p) => p.control.as_ref(),
        }
    }

    /// The control energy ∫|u|²dt.
    pub fn control_energy(&self) -> f64 {
        match self {
            Self::Task(p) => p.control_energy,
            Self::Maneuver(p) => p.control_energy,
        }
    }

    /// The sampled motion, when the request asked for it.
    pub fn sampled(&self) -> Option<&Sampled> {
        match self {
            Self::Task(p) => p.sampled.as_ref(),
            Self::Maneuver(p) => p.sampled.as_ref(),
        }
    }
}

impl fmt::Display for PlanOutcome {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Task(p) => p.fmt(f),
            Self::Maneuver(p) => p.fmt(f),
        }
    }
}

impl Model {
    /// Plan: a task (start → goal in time T) for a kinematic model, a
    /// maneuver from rest for a Chaplygin model. Non-convergence is a status
    /// of the outcome, not an error; bad requests are errors naming the field.
    pub fn plan(&self, req: &PlanRequest) -> Result<PlanOutcome> {
        match self.robot() {
            Some(robot) => Ok(PlanOutcome::Maneuver(maneuver::plan(self, robot, req)?)),
            None => Ok(PlanOutcome::Task(self.plan_task(req)?)),
        }
    }

    /// The task of a request: its start and goal, or the model's default task.
    fn task_of(&self, req: &PlanRequest) -> Result<Task> {
        let default = if req.start.is_none() && req.goal.is_none() {
            Some(self.own_default_task().ok_or_else(|| {
                ApiError::Request(format!(
                    "model '{}' has no default task; give a start and a goal (or a task)",
                    self.name
                ))
            })?)
        } else {
            None
        };
        let pick = |given: &Option<Vec<f64>>, field: &'static str, d: Option<&Vec<f64>>| match (
            given, d,
        ) {
            (Some(v), _) => Ok(v.clone()),
            (None, Some(v)) => Ok(v.clone()),
            (None, None) => Err(ApiError::field(
                field,
                "is needed as well: give both a start and a goal (or a task)",
            )),
        };
        let start = pick(&req.start, "start", default.as_ref().map(|t| &t.start))?;
        let goal = pick(&req.goal, "goal", default.as_ref().map(|t| &t.goal))?;
        self.check_state("start", &start)?;
        self.check_state("goal", &goal)?;
        let horizon = req
            .horizon
            .or(default.as_ref().map(|t| t.horizon))
            .unwrap_or(1.0);
        if !(horizon.is_finite() && horizon > 0.0) {
            return Err(ApiError::field(
                "horizon",
                format!("{horizon} must be a finite number > 0 (seconds)"),
            ));
        }
        let name = req
            .task
            .clone()
            .or(default.map(|t| t.name))
            .unwrap_or_else(|| "custom".to_string());
        Ok(Task {
            name,
            start,
            goal,
            horizon,
        })
    }

    fn plan_task(&self, req: &PlanRequest) -> Result<TaskPlan> {
        req.maneuver.reject()?;
        if req.method == PlanMethod::Perturbation {
            return Err(ApiError::field(
                "method",
                "perturbation is the planner of the Chaplygin models (chaplygin-sphere, chaplygin-top); use pinv or damped",
            ));
        }
        let task = self.task_of(req)?;
        let constraints = self.constraints(&req.bounds, &req.constraints)?;
        super::tol_ok(req.tol)?;
        super::rtol_ok(req.rtol)?;
        positive("perturbation", req.perturbation)?;
        if !(req.gamma > 0.0 && req.gamma <= 1.0) {
            return Err(ApiError::field(
                "gamma",
                format!("{} must be in (0, 1]", req.gamma),
            ));
        }
        super::count_ok("max_iter", req.max_iter, 100_000)?;
        super::count_ok("samples", req.samples, super::MAX_SAMPLES)?;
        super::count_ok("repeat", req.repeat, 100_000)?;
        let spec = req.basis.unwrap_or(BasisSpec::Fourier { harmonics: 2 });
        let param = nonholonomic::param::Parametrization::new(spec.build(task.horizon)?, self.nu());
        let guess = match &req.guess {
            Guess::Default => InitialGuess::Default {
                loop_amplitude: 2.0,
            },
            Guess::Zero => InitialGuess::Zero,
            Guess::Control(c) => {
                if c.spec != spec || (c.horizon - task.horizon).abs() > 1e-12 * task.horizon {
                    return Err(ApiError::field(
                        "guess",
                        format!(
                            "is a {} control on [0, {}] but the plan uses {spec:?} on [0, {}]; pass the matching basis/harmonics/horizon",
                            c.spec.name(),
                            c.horizon,
                            task.horizon
                        ),
                    ));
                }
                c.validate(self.nu())?;
                InitialGuess::Given(c.lambda())
            }
        };
        let opts = PlannerOptions {
            tol: req.tol,
            max_iter: req.max_iter,
            gamma: req.gamma,
            method: match req.method {
                PlanMethod::Damped => Method::Damped,
                _ => Method::Pseudoinverse,
            },
            lift_angles: req.lift_angles,
            perturbation: req.perturbation,
            refine_energy: req.refine_energy,
            integrator: IntegratorOptions {
                rtol: req.rtol,
                atol: req.rtol,
                ..IntegratorOptions::default()
            },
            guess,
            endpoint: req.endpoint,
            jacobian: req.jacobian,
            ..PlannerOptions::default()
        };
        let mut times = Vec::with_capacity(req.repeat);
        let mut report: Option<PlanReport> = None;
        for _ in 0..req.repeat {
            let clock = Instant::now();
            report = Some(plan::plan_with_constraints(
                &self.system,
                &task,
                &param,
                &opts,
                &constraints,
            )?);
            times.push(clock.elapsed().as_secs_f64());
        }
        let report = report.ok_or_else(|| ApiError::field("repeat", "must be at least 1"))?;
        times.sort_by(f64::total_cmp);
        let wall = times[times.len() / 2];
        let sampled = if req.trajectory {
            let traj = sim::simulate(
                &self.system,
                &param,
                &report.lambda,
                &task.start,
                req.samples,
                &opts.integrator,
            )?;
            Some(Sampled::plain(
                format!("{} — task {} — {:?}", self.name, task.name, report.status),
                &self.system,
                traj,
                Some(&task.goal),
            ))
        } else {
            None
        };
        let sampled = sampled.map(|s| s.with_limits(&constraints));
        let control = Control::from_lambda(spec, &param, &report.lambda);
        Ok(TaskPlan {
            model: self.name.clone(),
            params: self.params.clone(),
            task: task.name,
            start: task.start,
            goal: task.goal,
            horizon: task.horizon,
            state_names: self.state_names(),
            input_names: self.input_names(),
            status: report.status,
            message: report.message,
            iterations: report.iterations,
            endpoint_error: report.endpoint_error,
            final_state: report.final_state,
            sigma_min: report.sigma_min,
            sigma_max: report.sigma_max,
            control_energy: report.control_energy,
            wall_time_s: wall,
            singular_start: report.singular_start,
            refinement: report.refinement,
            verification: report.verification,
            endpoint_method: report.endpoint_method,
            derivatives: report.derivatives,
            control,
            history: report.history,
            max_constraint_violation: report
                .constraints
                .as_ref()
                .map(|c| c.max_constraint_violation),
            constraint_check_points: report.constraints.as_ref().map(|c| c.checked_points),
            constraints: report.constraints.map(|c| c.constraints),
            sampled,
        })
    }
}

/// One number for a summary: six decimals, or six significant digits in
/// scientific notation when it is huge or tiny (no 300-digit expansions, no
/// "-0.000000" for a small negative number), `0.000000` for ±0.
pub(crate) fn fmt_num(x: f64) -> String {
    if x == 0.0 {
        "0.000000".to_string()
    } else if x.is_finite() && (x.abs() >= 1e6 || x.abs() < 1e-4) {
        format!("{x:.6e}")
    } else {
        format!("{x:.6}")
    }
}

/// `(a, b, c)` formatted by [`fmt_num`].
pub(crate) fn fmt_vec(v: &[f64]) -> String {
    let items: Vec<String> = v.iter().map(|&x| fmt_num(x)).collect();
    format!("({})", items.join(", "))
}

impl fmt::Display for TaskPlan {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let params = self.params.describe();
        let names = self.state_names.join(", ");
        writeln!(
            f,
            "nonholonomic plan: task {} on {}{}",
            self.task,
            self.model,
            if params.is_empty() {
                String::new()
            } else {
                format!(" ({params})")
            }
        )?;
        writeln!(f, "  start ({names}) = {}", fmt_vec(&self.start))?;
        writeln!(f, "  goal  ({names}) = {}", fmt_vec(&self.goal))?;
        let n: usize = self.control.coefficients.iter().map(Vec::len).sum();
        writeln!(
            f,
            "  control: {} basis, {} coefficients, T = {} s",
            self.control.spec.name(),
            n,
            self.horizon
        )?;
        if let Some(s) = &self.singular_start {
            writeln!(
                f,
                "  the initial control was singular (sigma_min/sigma_max = {:.2e}); {} perturbation(s) made it regular ({:.2e})",
                s.sigma_ratio, s.perturbations, s.sigma_ratio_after
            )?;
        }
        writeln!(
            f,
            "  status: {} after {} iterations in {:.3} ms — {}",
            self.status.as_str(),
            self.iterations,
            self.wall_time_s * 1e3,
            self.message
        )?;
        if !self.final_state.is_empty() {
            writeln!(f, "  final state      = {}", fmt_vec(&self.final_state))?;
            writeln!(f, "  end-point error  = {:.3e}", self.endpoint_error)?;
        }
        if let Some(v) = &self.verification {
            match v.discrepancy {
                Some(d) => writeln!(
                    f,
                    "  end point ({} map) verified by integration at rtol {:.0e} (discrepancy to the iteration's {d:.1e})",
                    self.endpoint_method.as_str(),
                    v.rtol
                )?,
                None => writeln!(
                    f,
                    "  end point ({} map) verified by integration at rtol {:.0e}",
                    self.endpoint_method.as_str(),
                    v.rtol
                )?,
            }
        }
        let name = |m: plan::DerivativeMethod| match m {
            plan::DerivativeMethod::Quadrature => "quadrature",
            plan::DerivativeMethod::Forward => "forward sensitivities",
            plan::DerivativeMethod::Adjoint => "adjoint",
            plan::DerivativeMethod::Collocation => "collocation adjoint",
        };
        match (self.derivatives.jacobian, self.derivatives.hessian) {
            (Some(j), Some(h)) => writeln!(
                f,
                "  derivatives      = J by {}, SQP Hessians by {}",
                name(j),
                name(h)
            )?,
            (Some(j), None) => writeln!(f, "  derivatives      = J by {}", name(j))?,
            _ => {}
        }
        writeln!(f, "  control energy   = {}", fmt_num(self.control_energy))?;
        if let Some(r) = &self.refinement {
            writeln!(
                f,
                "  energy refinement: {:.6} -> {:.6} in {} iterations ({:?}, KKT residual {:.1e}; {})",
                r.energy_before, r.energy_after, r.iterations, r.method, r.kkt_residual, r.message
            )?;
        }
        write_constraints(
            f,
            self.constraints.as_deref(),
            self.max_constraint_violation,
            self.constraint_check_points,
        )?;
        write!(
            f,
            "  sigma(J)         = [{:.4e}, {:.4e}] (min, max)",
            self.sigma_min, self.sigma_max
        )?;
        for (name, c) in self.input_names.iter().zip(&self.control.coefficients) {
            write!(f, "\n  {name} coefficients = {}", fmt_vec(c))?;
        }
        Ok(())
    }
}

/// The summary lines of a plan's limits: the worst violation on the dense
/// check grid, then each constraint's smallest margin and where.
pub(crate) fn write_constraints(
    f: &mut fmt::Formatter<'_>,
    constraints: Option<&[ConstraintMargin]>,
    max_violation: Option<f64>,
    points: Option<usize>,
) -> fmt::Result {
    let Some(cs) = constraints else {
        return Ok(());
    };
    writeln!(
        f,
        "  constraints: worst violation {:.2e} on {} points (tolerance 1e-6)",
        max_violation.unwrap_or(f64::NAN),
        points.unwrap_or(0)
    )?;
    for c in cs {
        // A constraint named by its own expression (`--constraint EXPR`)
        // is shown once, in its description.
        let name = if c.kind == nonholonomic::plan::ConstraintKind::Path
            && c.description.starts_with(&c.name)
        {
            ""
        } else {
            c.name.as_str()
        };
        writeln!(
            f,
            "    {:<12} {:<11} {}: smallest margin {} at t = {:.4} s{}",
            name,
            c.kind.as_str(),
            c.description,
            fmt_num(c.margin),
            c.t,
            if c.margin < -1e-6 { "  VIOLATED" } else { "" }
        )?;
    }
    Ok(())
}

/// `(a, b)` with each number as Rust prints it (shortest round trip).
fn short_vec(v: &[f64]) -> String {
    let items: Vec<String> = v.iter().map(|x| format!("{x}")).collect();
    format!("({})", items.join(", "))
}

impl PlanOutcome {
    /// A short name of the plan for tables of results.
    pub fn label(&self) -> String {
        match self {
            Self::Task(p) => format!("{} plan ({})", p.control.spec.name(), p.status.as_str()),
            Self::Maneuver(p) if p.plan.is_some() => "perturbative (Sec. 6)".to_string(),
            Self::Maneuver(p) => format!(
                "exact ({}, start: {})",
                p.status.as_str(),
                p.initial.as_deref().unwrap_or("?")
            ),
        }
    }

    /// The problem, as (label, value) rows for reports.
    pub fn problem_rows(&self) -> Vec<(String, String)> {
        let model = |name: &str, params: &Params| {
            let d = params.describe();
            if d.is_empty() {
                format!("{name} (default parameters)")
            } else {
                format!("{name} ({d})")
            }
        };
        match self {
            Self::Task(p) => {
                let n: usize = p.control.coefficients.iter().map(Vec::len).sum();
                vec![
                    ("model".into(), model(&p.model, &p.params)),
                    ("task".into(), p.task.clone()),
                    ("state".into(), p.state_names.join(", ")),
                    ("start".into(), fmt_vec(&p.start)),
                    ("goal".into(), fmt_vec(&p.goal)),
                    ("horizon".into(), format!("{} s", p.horizon)),
                    (
                        "control".into(),
                        format!("{:?}, {n} coefficients", p.control.spec),
                    ),
                ]
            }
            Self::Maneuver(p) => vec![
                ("model".into(), model(&p.model, &p.params)),
                ("from".into(), "rest, R = I, x = 0".into()),
                (
                    "to".into(),
                    format!(
                        "rest, z = log(R(0)ᵀR) = {}, x = {}",
                        short_vec(&p.zf),
                        short_vec(&p.xf)
                    ),
                ),
                ("horizon".into(), format!("{:.6} s", p.horizon)),
            ],
        }
    }

    /// The results, as (label, value) rows for reports.
    pub fn result_rows(&self) -> Vec<(String, String)> {
        match self {
            Self::Task(p) => vec![
                ("status".into(), format!("{:?} — {}", p.status, p.message)),
                ("iterations".into(), p.iterations.to_string()),
                (
                    "end-point error".into(),
                    format!("{:.3e}", p.endpoint_error),
                ),
                ("final state".into(), fmt_vec(&p.final_state)),
                ("control energy".into(), format!("{:.6}", p.control_energy)),
                (
                    "σ(J) min / max".into(),
                    format!("{:.4e} / {:.4e}", p.sigma_min, p.sigma_max),
                ),
                (
                    "planning time".into(),
                    format!("{:.3} ms", p.wall_time_s * 1e3),
                ),
            ],
            Self::Maneuver(p) => {
                let plan = match &p.plan {
                    Some(s) => format!(
                        "a = {}, b = {}, x̃ = {}, k = {:?}, ω_v = {:.6}, ω̃ = {:.6}",
                        fmt_vec(&s.a),
                        fmt_vec(&s.b),
                        fmt_vec(&s.x_tilde),
                        s.k,
                        s.omega_v,
                        s.omega_tilde
                    ),
                    None => format!(
                        "{} iterations, output error {:.3e}, {} Fourier harmonics per torque",
                        p.iterations.unwrap_or(0),
                        p.endpoint_error.unwrap_or(f64::NAN),
                        p.harmonics.unwrap_or(0)
                    ),
                };
                vec![
                    ("z(T)".into(), fmt_vec(&p.z_final)),
                    (
                        "x(T)".into(),
                        format!("({:.6e}, {:.6e})", p.x_final[0], p.x_final[1]),
                    ),
                    ("‖ω(T)‖∞".into(), format!("{:.3e}", p.omega_final_inf)),
                    ("‖ṙ(T)‖∞".into(), format!("{:.3e}", p.rdot_final_inf)),
                    (
                        "‖(z − zf, x − xf, ω, ṙ)(T)‖".into(),
                        format!("{:.3e}", p.output_error),
                    ),
                    (
                        "control energy ∫|u|²".into(),
                        format!("{:.6e}", p.control_energy),
                    ),
                    ("wall time".into(), format!("{:.1} ms", p.wall_time_s * 1e3)),
                    ("plan".into(), plan),
                ]
            }
        }
    }
}
