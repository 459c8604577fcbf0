//! Chaplygin maneuvers: from rest at R = R(0), x = 0 to (R(0)·expm(zf^), xf)
//! at rest, planned by the perturbative planner of Shen–Schneider–Bloch
//! Sec. 6 or exactly on the full dynamics (the core pseudoinverse planner on
//! the outputs (z − zf, x − xf, ṙ [, ω])); simulations reported in the
//! paper's coordinates z = log(R(0)ᵀR), x, ω, r, ṙ.

use std::fmt;
use std::time::Instant;

use nonholonomic::param::{BasisSpec, Control};
use nonholonomic::plan::{
    ConstraintMargin, Derivatives, EnergyRefinement, Method, PlanStatus, PlannerOptions,
    SingularStart,
};
use nonholonomic::sim::{self, IntegratorOptions, Trajectory};
use nonholonomic::system::ControlAffine;
use serde::{Deserialize, Serialize};

use super::params::nullable;
use super::plan::{Guess, PlanMethod, PlanRequest};
use super::series::{Panel, Sampled};
use super::simulate::SampleTimes;
use super::{ApiError, Model, Params, Result, positive};
use crate::chaplygin::exact::{ExactOptions, InitialControl, plan_exact_within, torque_basis};
use crate::chaplygin::perturbation::{
    Family, ManeuverResult, PerturbationOptions, PerturbativePlan, final_state_result,
    maneuver_result, plan_perturbative, simulate_plan, simulate_plan_at,
};
use crate::chaplygin::{ChaplyginRobot, OMEGA, POS, SHAPE};

/// The start of the exact planner.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum InitialKind {
    /// Zero torque, falling back to the perturbative plan when 30 iterations
    /// do not converge.
    Auto,
    /// Zero torque.
    Zero,
    /// The perturbative plan projected on the basis.
    Perturbative,
}

/// A maneuver as asked for: every field optional, defaults from the library
/// ([`Maneuver::resolve`]).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ManeuverSpec {
    /// Final exponential coordinates z = log(R(0)ᵀR(T)) (rad) (default: the
    /// paper's rotation maneuver when neither zf nor xf is given).
    pub zf: Option<[f64; 3]>,
    /// Final contact position (m) (default 0, 0).
    pub xf: Option<[f64; 2]>,
    /// Perturbative planner: the free third component of x̃ (default: the
    /// minimiser of a₁² + a₂² + a₃₁² + a₃₂²).
    pub x_tilde_3: Option<f64>,
    /// Perturbative planner: k₁, k₂, k₃₁, k₃₂ (default 4, 3, 2, 2).
    pub k: Option<[u32; 4]>,
    /// Perturbative planner: ω_v (default 1 sphere, 5π top).
    pub omega_v: Option<f64>,
    /// Perturbative planner: ω̃ (default 1 sphere, 20π top).
    pub omega_tilde: Option<f64>,
    /// Perturbative planner: the stage-1 family (default by ρ_c).
    pub family: Option<Family>,
    /// Exact planner: its start (default auto).
    pub initial: Option<InitialKind>,
}

impl ManeuverSpec {
    /// The first field given, by name (for "only for Chaplygin models" errors).
    pub fn first_given(&self) -> Option<&'static str> {
        [
            ("zf", self.zf.is_some()),
            ("xf", self.xf.is_some()),
            ("x_tilde_3", self.x_tilde_3.is_some()),
            ("k", self.k.is_some()),
            ("omega_v", self.omega_v.is_some()),
            ("omega_tilde", self.omega_tilde.is_some()),
            ("initial", self.initial.is_some()),
            ("family", self.family.is_some()),
        ]
        .into_iter()
        .find(|(_, g)| *g)
        .map(|(n, _)| n)
    }

    /// An error if any field is given: these options are the Chaplygin models'.
    pub(crate) fn reject(&self) -> Result<()> {
        match self.first_given() {
            Some(field) => Err(ApiError::field(
                field,
                "is an option of the Chaplygin models (chaplygin-sphere, chaplygin-top, ...)",
            )),
            None => Ok(()),
        }
    }
}

/// A maneuver with every parameter resolved.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Maneuver {
    /// Start attitude R(0) as a unit quaternion (w, x, y, z); at rest, x = 0.
    pub start: [f64; 4],
    /// Final exponential coordinates zf (rad).
    pub zf: [f64; 3],
    /// Final contact position xf (m).
    pub xf: [f64; 2],
    /// Perturbative planner: x̃₃ (`None`: the minimiser of Σa²).
    pub x_tilde_3: Option<f64>,
    /// Perturbative planner: k₁, k₂, k₃₁, k₃₂.
    pub k: [u32; 4],
    /// Perturbative planner: ω_v.
    pub omega_v: f64,
    /// Perturbative planner: ω̃.
    pub omega_tilde: f64,
    /// Perturbative planner: the stage-1 family (`None`: by ρ_c).
    pub family: Option<Family>,
}

impl Maneuver {
    /// The maneuver `spec` asks of `robot`, with the library's defaults: the
    /// paper's rotation zf = (0.006, −0.006, 0.006) (sphere) or (0, 0, 0.1)
    /// (top) when neither zf nor xf is given; k = (4, 3, 2, 2); ω_v = ω̃ = 1
    /// for the sphere, ω_v = 5π, ω̃ = 20π for the top (Sec. 6.1–6.2).
    pub fn resolve(robot: &ChaplyginRobot, spec: &ManeuverSpec) -> Result<Self> {
        let sphere = robot.is_sphere();
        let (zf, xf) = match (spec.zf, spec.xf) {
            (None, None) => (
                if sphere {
                    [0.006, -0.006, 0.006]
                } else {
                    [0.0, 0.0, 0.1]
                },
                [0.0; 2],
            ),
            (z, x) => (z.unwrap_or([0.0; 3]), x.unwrap_or([0.0; 2])),
        };
        let finite = |field: &'static str, v: &[f64]| -> Result<()> {
            match v.iter().find(|x| !x.is_finite()) {
                Some(x) => Err(ApiError::field(
                    field,
                    format!("contains {x}, which is not finite; give finite numbers"),
                )),
                None => Ok(()),
            }
        };
        finite("zf", &zf)?;
        finite("xf", &xf)?;
        let zn = zf.iter().map(|v| v * v).sum::<f64>().sqrt();
        if zn >= std::f64::consts::PI {
            return Err(ApiError::field(
                "zf",
                format!("has |zf| = {zn}: exponential coordinates of a rotation need |zf| < π"),
            ));
        }
        roll_within(&xf, robot, super::MAX_MANEUVER_RADII, "")?;
        let k = spec.k.unwrap_or([4, 3, 2, 2]);
        if k.iter().any(|&x| !(2..=1_000_000).contains(&x)) {
            return Err(ApiError::field(
                "k",
                format!("{k:?}: give four integers greater than one, e.g. 4,3,2,2"),
            ));
        }
        let pi = std::f64::consts::PI;
        let omega_v = spec.omega_v.unwrap_or(if sphere { 1.0 } else { 5.0 * pi });
        let omega_tilde = spec
            .omega_tilde
            .unwrap_or(if sphere { 1.0 } else { 20.0 * pi });
        finite("omega_v", &[omega_v])?;
        finite("omega_tilde", &[omega_tilde])?;
        if let Some(x) = spec.x_tilde_3 {
            finite("x_tilde_3", &[x])?;
        }
        Ok(Self {
            start: [1.0, 0.0, 0.0, 0.0],
            zf,
            xf,
            x_tilde_3: spec.x_tilde_3,
            k,
            omega_v,
            omega_tilde,
            family: spec.family,
        })
    }

    /// The perturbative planner's options.
    pub fn perturbation_options(&self) -> PerturbationOptions {
        PerturbationOptions {
            zf: self.zf,
            xf: self.xf,
            x_tilde_3: self.x_tilde_3,
            k: self.k,
            omega_v: self.omega_v,
            omega_tilde: self.omega_tilde,
            family: self.family,
            start: self.start,
        }
    }

    /// ‖(zf, xf)‖: the maneuver's size.
    pub fn size(&self) -> f64 {
        self.zf
            .iter()
            .chain(&self.xf)
            .map(|v| v * v)
            .sum::<f64>()
            .sqrt()
    }
}

/// The perturbative plan's parameters, as `plan --json` prints them under `plan`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PerturbativeSummary {
    /// Stage-1 amplitudes (a₁, a₂, a₃₁, a₃₂).
    pub a: [f64; 4],
    /// Stage-2 amplitudes (b₁, b₂, b₃).
    pub b: [f64; 3],
    /// x̃.
    pub x_tilde: [f64; 3],
    /// k₁, k₂, k₃₁, k₃₂.
    pub k: [u32; 4],
    /// ω_v.
    pub omega_v: f64,
    /// ω̃.
    pub omega_tilde: f64,
    /// The horizon T = T₁ + 2π/ω̃.
    #[serde(rename = "T")]
    pub horizon: f64,
    /// End of stage 1.
    pub t1: f64,
    /// The stage-1 family used.
    pub family: Family,
    /// I* = Pe⁻¹(x̃ − zf).
    pub i_star: [f64; 3],
    /// Rotor relabelling.
    pub relabel: [usize; 3],
    /// Predicted attitude after stage 1.
    pub z1_predicted: [f64; 3],
}

impl From<&PerturbativePlan> for PerturbativeSummary {
    fn from(p: &PerturbativePlan) -> Self {
        Self {
            a: p.a,
            b: p.b,
            x_tilde: p.x_tilde,
            k: p.k,
            omega_v: p.omega_v,
            omega_tilde: p.omega_tilde,
            horizon: p.horizon,
            t1: p.t1,
            family: p.family,
            i_star: p.i_star,
            relabel: p.relabel,
            z1_predicted: p.z1_predicted,
        }
    }
}

/// A planned maneuver (`plan --json` of a Chaplygin model).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ManeuverPlan {
    /// Model name.
    pub model: String,
    /// Parameter overrides.
    pub params: Params,
    /// `perturbation` or `jacobian`.
    pub method: String,
    /// How it ended: `approximate` for the perturbative planner (its error is
    /// O(ε²), see `output_error`; `inaccurate` when that error exceeds half
    /// the maneuver's size), the core planner's status for the exact one.
    pub status: PlanStatus,
    /// A sentence on the outcome.
    pub message: String,
    /// Final exponential coordinates asked for.
    pub zf: [f64; 3],
    /// Final contact position asked for.
    pub xf: [f64; 2],
    /// The horizon T (s).
    pub horizon: f64,
    /// ∫|u|²dt.
    pub control_energy: f64,
    /// Wall time of planning and simulation (s).
    pub wall_time_s: f64,
    /// z(T) of the simulated motion.
    pub z_final: [f64; 3],
    /// x(T).
    pub x_final: [f64; 2],
    /// ‖ω(T)‖∞.
    pub omega_final_inf: f64,
    /// ‖ṙ(T)‖∞.
    pub rdot_final_inf: f64,
    /// ‖(z, x)(T) − (zf, xf)‖.
    pub configuration_error: f64,
    /// ‖(z − zf, x − xf, ω, ṙ)(T)‖.
    pub output_error: f64,
    /// Perturbative planner: its parameters.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub plan: Option<PerturbativeSummary>,
    /// Exact planner: iterations.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub iterations: Option<usize>,
    /// Exact planner: the verified output error.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub endpoint_error: Option<f64>,
    /// Exact planner: the outputs driven to their goals.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub outputs: Option<Vec<String>>,
    /// Exact planner: whether it was warm-started from the perturbative plan.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub warm_start: Option<bool>,
    /// Exact planner: how it started.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub initial: Option<String>,
    /// Exact planner: torque harmonics.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub harmonics: Option<usize>,
    /// Exact planner: σ_min of the output Jacobian.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sigma_min: Option<f64>,
    /// Exact planner: σ_max.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sigma_max: Option<f64>,
    /// Exact planner: set when the start was singular.
    #[serde(default)]
    pub singular_start: Option<SingularStart>,
    /// Exact planner: set when energy refinement ran.
    #[serde(default)]
    pub refinement: Option<EnergyRefinement>,
    /// Exact planner: the torques (Fourier) for re-simulation.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub control: Option<Control>,
    /// Exact planner: the perturbative plan of the same maneuver, if any.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub perturbative_plan: Option<PerturbativeSummary>,
    /// Exact planner: how the output Jacobian and the SQP's Hessians were
    /// computed (forward sensitivities or the discrete adjoint).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub derivatives: Option<Derivatives>,
    /// The motion in the paper's coordinates (not serialized).
    /// Each limit's smallest margin on the dense check grid and where
    /// (exact plans with limits only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub constraints: Option<Vec<ConstraintMargin>>,
    /// The worst violation max(0, −margin) over all limits there.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_constraint_violation: Option<f64>,
    /// Time points of that check (≥ 1001 plus the integrator's steps).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub constraint_check_points: Option<usize>,
    /// The sampled motion, when asked for (not serialized).
    #[serde(skip)]
    pub sampled: Option<Sampled>,
}

/// |xf| within `max_radii` ball radii (`whose` names the limit's owner).
fn roll_within(xf: &[f64; 2], robot: &ChaplyginRobot, max_radii: f64, whose: &str) -> Result<()> {
    let xn = xf.iter().map(|v| v * v).sum::<f64>().sqrt();
    let radius = robot.params().radius;
    if xn > max_radii * radius {
        return Err(ApiError::field(
            "xf",
            format!(
                "has |xf| = {xn} m, more than {whose}{max_radii} ball radii ({} m) in one plan; plan long rolls in legs",
                max_radii * radius
            ),
        ));
    }
    Ok(())
}

/// The integrator options of maneuvers: rtol = atol = `rtol`, 200 000 steps.
fn integrator(rtol: f64) -> Result<IntegratorOptions> {
    super::rtol_ok(rtol)?;
    Ok(IntegratorOptions {
        rtol,
        atol: rtol,
        max_steps: 200_000,
    })
}

/// The paper's coordinates of a trajectory from `start`: (z, x, ω, r, ṙ).
fn paper_trajectory(robot: &ChaplyginRobot, tr: &Trajectory, start: &[f64; 4]) -> Trajectory {
    let n = robot.actuators();
    let q =
        tr.q.iter()
            .map(|q| {
                let mut v = robot.exponential_coordinates(q, start).to_vec();
                v.extend_from_slice(&q[POS..POS + 2]);
                v.extend_from_slice(&q[OMEGA..OMEGA + 3]);
                v.extend_from_slice(&q[SHAPE..SHAPE + 2 * n]);
                v
            })
            .collect();
    Trajectory {
        t: tr.t.clone(),
        q,
        u: tr.u.clone(),
    }
}

/// The motion in the paper's coordinates, with the maneuver's goals and the
/// six panels (z, x, ω, r, ṙ, u).
pub fn paper_sampled(
    robot: &ChaplyginRobot,
    tr: &Trajectory,
    title: String,
    goal: Option<(&[f64; 3], &[f64; 2])>,
) -> Sampled {
    let n = robot.actuators();
    let paper = paper_trajectory(robot, tr, &[1.0, 0.0, 0.0, 0.0]);
    let mut names: Vec<String> = ["z1", "z2", "z3", "x1", "x2", "w1", "w2", "w3"]
        .map(String::from)
        .to_vec();
    names.extend((1..=n).map(|i| format!("r{i}")));
    names.extend((1..=n).map(|i| format!("rdot{i}")));
    let goals = (0..names.len())
        .map(|k| {
            goal.and_then(|(z, x)| match k {
                0..3 => Some(z[k]),
                3..5 => Some(x[k - 3]),
                5..8 => Some(0.0),
                _ if k >= 8 + n => Some(0.0),
                _ => None,
            })
        })
        .collect();
    // Rotors turn (rad) under torques (N m); sliders move (m) under forces (N).
    let (shape, rate, effort) = if robot.has_rotors() {
        ("rad", "rad/s", "N m")
    } else {
        ("m", "m/s", "N")
    };
    let units = (0..names.len())
        .map(|k| {
            Some(
                match k {
                    0..3 => "rad",
                    3..5 => "m",
                    5..8 => "rad/s",
                    _ if k < 8 + n => shape,
                    _ => rate,
                }
                .to_string(),
            )
        })
        .collect();
    let panel = |caption: &str, unit: &str, columns: std::ops::Range<usize>| Panel {
        caption: caption.into(),
        unit: Some(unit.into()),
        columns: columns.collect(),
    };
    // With the paper's inputs ũ (u = Δ(Γ)ũ) the unit is not u's.
    let effort = (!robot.has_shape_inputs()).then(|| effort.to_string());
    Sampled {
        title,
        inputs: (1..=n).map(|i| format!("u{i}")).collect(),
        input_units: vec![effort.clone(); n],
        trajectory: paper,
        model_trajectory: Some(tr.clone()),
        goals,
        units,
        panels: vec![
            panel("attitude z = log(R(0)ᵀR(t))", "rad", 0..3),
            panel("contact point x", "m", 3..5),
            panel("body angular velocity ω", "rad/s", 5..8),
            panel("shape r (free at T)", shape, 8..8 + n),
            panel("shape velocity ṙ", rate, 8 + n..8 + 2 * n),
        ],
        names,
        input_caption: "actuator torques u".into(),
        input_unit: effort,
        ..Sampled::default()
    }
}

/// What the perturbative result means: its error is O(ε²) (10–11% of the
/// maneuver's size in the paper's sphere examples), so a maneuver whose final
/// error exceeds half its size is outside the planner's range.
fn perturbative_message(r: &ManeuverResult, m: &Maneuver) -> String {
    let size = m.size();
    if r.output_error > 0.5 * size {
        format!(
            "warning: the error {:.3e} exceeds half the maneuver's size {size:.3e}: the maneuver is too large \
             for the perturbative planner (errors O(eps^2)); use --method jacobian (up to {} ball radii in one plan), \
             or plan long rolls in legs",
            r.output_error,
            super::MAX_EXACT_MANEUVER_RADII
        )
    } else {
        format!(
            "perturbative plan (errors O(eps^2): {:.1}% of the maneuver's size), simulated on the full dynamics",
            100.0 * r.output_error / size.max(f64::MIN_POSITIVE)
        )
    }
}

/// The exact planner's initial control from the request's guess and initial kind.
fn initial_control(
    req: &PlanRequest,
    opts: &ExactOptions,
    robot: &ChaplyginRobot,
) -> Result<InitialControl> {
    let from_guess = match &req.guess {
        Guess::Default => None,
        Guess::Zero => Some(InitialControl::Zero),
        Guess::Control(c) => {
            let param = torque_basis(robot, opts.horizon, opts.harmonics)?;
            if c.spec
                != (BasisSpec::Fourier {
                    harmonics: opts.harmonics,
                })
                || (c.horizon - opts.horizon).abs() > 1e-12 * opts.horizon
            {
                return Err(ApiError::field(
                    "guess",
                    format!(
                        "must be a Fourier control with {} harmonics on [0, {}] (give the matching harmonics/horizon)",
                        opts.harmonics, opts.horizon
                    ),
                ));
            }
            let l = c.lambda();
            if l.len() != param.n_params() {
                return Err(ApiError::field(
                    "guess",
                    format!("has {} coefficients, {} needed", l.len(), param.n_params()),
                ));
            }
            Some(InitialControl::Given(l))
        }
    };
    Ok(match (from_guess, req.maneuver.initial) {
        (Some(_), Some(_)) => {
            return Err(ApiError::Request(
                "give either a `guess` or an `initial` control kind, not both".into(),
            ));
        }
        (Some(c), None) => c,
        (None, None | Some(InitialKind::Auto)) => InitialControl::Auto,
        (None, Some(InitialKind::Zero)) => InitialControl::Zero,
        (None, Some(InitialKind::Perturbative)) => InitialControl::Perturbative,
    })
}

/// Plan a maneuver of `robot` (see [`Model::plan`]).
pub(crate) fn plan(
    model: &Model,
    robot: &ChaplyginRobot,
    req: &PlanRequest,
) -> Result<ManeuverPlan> {
    if req.endpoint != nonholonomic::plan::EndpointMethod::Auto {
        return Err(ApiError::field(
            "endpoint",
            "applies to task plans: a Chaplygin maneuver always integrates its full dynamics",
        ));
    }
    if req.task.is_some() || req.start.is_some() || req.goal.is_some() {
        return Err(ApiError::Request(
            "the Chaplygin models plan maneuvers from rest: give `zf` and `xf` (not a `task`, `start` or `goal`)"
                .into(),
        ));
    }
    let maneuver = Maneuver::resolve(robot, &req.maneuver)?;
    let limits = model.constraints(&req.bounds, &req.constraints)?;
    if !limits.is_empty() && req.method == PlanMethod::Perturbation {
        return Err(ApiError::Request(
            "plan limits (bounds and constraints, the model file's included) are honoured by the exact planner only (method jacobian); the perturbative planner's torques are in closed form".into(),
        ));
    }
    let mopts = maneuver.perturbation_options();
    let integ = integrator(req.rtol)?;
    let samples = req.samples.max(1);
    super::count_ok("repeat", req.repeat, 100_000)?;
    let t0 = Instant::now();
    let three_rotors = robot.has_rotors() && robot.actuators() == 3;
    let perturbative = if three_rotors {
        Some(plan_perturbative(robot, &mopts)?)
    } else {
        None
    };
    let name = model.name().to_string();
    let result_fields = |r: &ManeuverResult| {
        (
            r.z_final,
            r.x_final,
            r.omega_final_inf,
            r.rdot_final_inf,
            r.configuration_error,
            r.output_error,
        )
    };
    if req.method == PlanMethod::Perturbation {
        let d = PlanRequest::default();
        let exact_only: Vec<&str> = [
            ("guess", req.guess != Guess::Default),
            ("initial", req.maneuver.initial.is_some()),
            ("refine_energy", req.refine_energy),
            ("tol", req.tol != d.tol),
            ("max_iter", req.max_iter != d.max_iter),
            ("gamma", req.gamma != d.gamma),
            ("perturbation", req.perturbation != d.perturbation),
            ("basis", req.basis.is_some()),
            ("lift_angles", req.lift_angles),
        ]
        .into_iter()
        .filter_map(|(name, given)| given.then_some(name))
        .collect();
        if !exact_only.is_empty() {
            let given: Vec<String> = exact_only.iter().map(|n| format!("`{n}`")).collect();
            return Err(ApiError::Request(format!(
                "{} {} of the exact planner (`method` jacobian); the perturbative planner computes its torques in closed form, with no iterations or tolerance",
                given.join(", "),
                if given.len() == 1 {
                    "is an option"
                } else {
                    "are options"
                }
            )));
        }
        let p = perturbative.ok_or_else(|| {
            ApiError::Request(
                "the perturbative planner needs three rotors; use `method` jacobian".into(),
            )
        })?;
        let tr = simulate_plan(robot, &p, &mopts.start, samples, &integ)?;
        let r = maneuver_result(robot, &tr, &mopts.start, &mopts.zf, &mopts.xf, &tr.u);
        let wall = t0.elapsed().as_secs_f64();
        let sampled = req.trajectory.then(|| {
            paper_sampled(
                robot,
                &tr,
                format!("{name} — perturbative plan, T = {:.4} s", p.horizon),
                Some((&mopts.zf, &mopts.xf)),
            )
        });
        let (z_final, x_final, omega_final_inf, rdot_final_inf, configuration_error, output_error) =
            result_fields(&r);
        return Ok(ManeuverPlan {
            model: name,
            params: model.params().clone(),
            method: "perturbation".into(),
            status: if r.output_error > 0.5 * maneuver.size() {
                PlanStatus::Inaccurate
            } else {
                PlanStatus::Approximate
            },
            message: perturbative_message(&r, &maneuver),
            zf: mopts.zf,
            xf: mopts.xf,
            horizon: p.horizon,
            control_energy: r.control_energy,
            wall_time_s: wall,
            z_final,
            x_final,
            omega_final_inf,
            rdot_final_inf,
            configuration_error,
            output_error,
            plan: Some(PerturbativeSummary::from(&p)),
            iterations: None,
            endpoint_error: None,
            outputs: None,
            warm_start: None,
            initial: None,
            harmonics: None,
            sigma_min: None,
            sigma_max: None,
            singular_start: None,
            refinement: None,
            control: None,
            perturbative_plan: None,
            derivatives: None,
            constraints: None,
            max_constraint_violation: None,
            constraint_check_points: None,
            sampled,
        });
    }
    let horizon = match (req.horizon, &perturbative) {
        (Some(h), _) => h,
        (None, Some(p)) => p.horizon,
        // No perturbative plan (not three rotors): the paper's T = 4π.
        (None, None) => 4.0 * std::f64::consts::PI,
    };
    if !(horizon.is_finite() && horizon > 0.0 && horizon <= super::MAX_MANEUVER_HORIZON) {
        return Err(ApiError::field(
            "horizon",
            format!(
                "{horizon} must be a number > 0 and at most {} (seconds)",
                super::MAX_MANEUVER_HORIZON
            ),
        ));
    }
    let harmonics = match req.basis {
        None => 8,
        Some(BasisSpec::Fourier { harmonics }) => harmonics,
        Some(other) => {
            return Err(ApiError::field(
                "basis",
                format!(
                    "{} is not available to the exact Chaplygin planner: its torques are Fourier series",
                    other.name()
                ),
            ));
        }
    };
    roll_within(
        &maneuver.xf,
        robot,
        super::MAX_EXACT_MANEUVER_RADII,
        "the exact planner's ",
    )?;
    super::tol_ok(req.tol)?;
    positive("perturbation", req.perturbation)?;
    if !(req.gamma > 0.0 && req.gamma <= 1.0) {
        return Err(ApiError::field(
            "gamma",
            format!("{} must be in (0, 1]", req.gamma),
        ));
    }
    if req.max_iter == 0 {
        return Err(ApiError::field("max_iter", "must be at least 1"));
    }
    let warm = perturbative
        .as_ref()
        .filter(|p| (p.horizon - horizon).abs() <= 1e-12 * horizon);
    let mut opts = ExactOptions::new(robot, mopts.zf, mopts.xf, horizon);
    opts.harmonics = harmonics;
    opts.initial = initial_control(req, &opts, robot)?;
    opts.planner = PlannerOptions {
        tol: req.tol,
        max_iter: req.max_iter,
        gamma: req.gamma,
        method: if req.method == PlanMethod::Damped {
            Method::Damped
        } else {
            Method::Pseudoinverse
        },
        perturbation: req.perturbation,
        refine_energy: req.refine_energy,
        jacobian: req.jacobian,
        integrator: IntegratorOptions {
            max_steps: 200_000,
            ..integ
        },
        ..opts.planner
    };
    // Bad limits (a start inside an obstacle, ...) are the request's errors.
    let mut rest = vec![0.0; robot.nx()];
    rest[..4].copy_from_slice(&opts.start);
    limits.validate(robot, &rest, None)?;
    // `repeat` times the exact plan (the median; the perturbative warm
    // start, computed once, is added to it).
    let before = t0.elapsed().as_secs_f64();
    let mut times = Vec::with_capacity(req.repeat);
    let mut planned = None;
    for _ in 0..req.repeat {
        let clock = Instant::now();
        planned = Some(plan_exact_within(robot, &opts, warm, &limits)?);
        times.push(clock.elapsed().as_secs_f64());
    }
    let ex = planned.ok_or_else(|| ApiError::field("repeat", "must be at least 1"))?;
    times.sort_by(f64::total_cmp);
    let wall = before + times[times.len() / 2];
    let rep = &ex.report;
    let param = torque_basis(robot, horizon, harmonics)?;
    // The summary from the verified end point (integrated at 100× the
    // working tolerance already), or from a simulation at that tolerance
    // when the samples are asked for or nothing was verified (11 % of the
    // sphere rotation's command, callgrind).
    let (r, sampled) = if req.trajectory || rep.verification.is_none() {
        let mut q0 = vec![0.0; robot.nx()];
        q0[0] = 1.0;
        let tr = sim::simulate(
            robot,
            &param,
            &rep.lambda,
            &q0,
            samples,
            &integ.tightened(1e-2),
        )?;
        let r = maneuver_result(robot, &tr, &mopts.start, &mopts.zf, &mopts.xf, &tr.u);
        let sampled = req.trajectory.then(|| {
            paper_sampled(
                robot,
                &tr,
                format!("{name} — exact plan ({:?}), T = {horizon:.4} s", rep.status),
                Some((&mopts.zf, &mopts.xf)),
            )
            .with_limits(&limits)
        });
        (r, sampled)
    } else {
        let r = final_state_result(
            robot,
            &rep.final_state,
            &mopts.start,
            &mopts.zf,
            &mopts.xf,
            rep.control_energy,
        );
        (r, None)
    };
    let (z_final, x_final, omega_final_inf, rdot_final_inf, configuration_error, output_error) =
        result_fields(&r);
    Ok(ManeuverPlan {
        model: name,
        params: model.params().clone(),
        method: "jacobian".into(),
        status: rep.status,
        message: rep.message.clone(),
        zf: mopts.zf,
        xf: mopts.xf,
        horizon,
        control_energy: rep.control_energy,
        wall_time_s: wall,
        z_final,
        x_final,
        omega_final_inf,
        rdot_final_inf,
        configuration_error,
        output_error,
        plan: None,
        iterations: Some(rep.iterations),
        endpoint_error: Some(rep.endpoint_error),
        outputs: Some(ex.outputs.clone()),
        warm_start: Some(ex.warm_started),
        initial: Some(ex.initial.clone()),
        harmonics: Some(harmonics),
        sigma_min: Some(rep.sigma_min),
        sigma_max: Some(rep.sigma_max),
        singular_start: rep.singular_start.clone(),
        refinement: rep.refinement.clone(),
        control: Some(Control::new(ex.basis, horizon, param.split(&rep.lambda))),
        perturbative_plan: perturbative.as_ref().map(PerturbativeSummary::from),
        derivatives: Some(rep.derivatives),
        max_constraint_violation: rep.constraints.as_ref().map(|c| c.max_constraint_violation),
        constraint_check_points: rep.constraints.as_ref().map(|c| c.checked_points),
        constraints: rep.constraints.as_ref().map(|c| c.constraints.clone()),
        sampled,
    })
}

impl fmt::Display for ManeuverPlan {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let name = &self.model;
        if let Some(p) = &self.plan {
            writeln!(
                f,
                "{name}: perturbative plan (Sec. 6), simulated on the full dynamics"
            )?;
            writeln!(
                f,
                "  zf = ({}, {}, {}), xf = ({}, {}), T = {:.6}",
                self.zf[0], self.zf[1], self.zf[2], self.xf[0], self.xf[1], p.horizon
            )?;
            writeln!(
                f,
                "  a = ({:.6}, {:.6}, {:.6}, {:.6}), b = ({:.6e}, {:.6e}, {:.6e})",
                p.a[0], p.a[1], p.a[2], p.a[3], p.b[0], p.b[1], p.b[2]
            )?;
            writeln!(
                f,
                "  x~ = ({:.6e}, {:.6e}, {:.6e}), k = {:?}, omega_v = {:.6}, omega~ = {:.6}",
                p.x_tilde[0], p.x_tilde[1], p.x_tilde[2], p.k, p.omega_v, p.omega_tilde
            )?;
        } else {
            writeln!(
                f,
                "{name}: exact plan on the full dynamics (Jacobian pseudoinverse, {} harmonics per torque, start: {})",
                self.harmonics.unwrap_or(0),
                self.initial.as_deref().unwrap_or("?")
            )?;
            writeln!(f, "  status: {} — {}", self.status.as_str(), self.message)?;
            writeln!(
                f,
                "  iterations = {}, output error = {:.3e}, sigma_min/max = {:.3e}/{:.3e}",
                self.iterations.unwrap_or(0),
                self.endpoint_error.unwrap_or(f64::NAN),
                self.sigma_min.unwrap_or(f64::NAN),
                self.sigma_max.unwrap_or(f64::NAN)
            )?;
        }
        writeln!(
            f,
            "  z(T) = ({:+.6e}, {:+.6e}, {:+.6e})",
            self.z_final[0], self.z_final[1], self.z_final[2]
        )?;
        writeln!(
            f,
            "  x(T) = ({:+.6e}, {:+.6e})",
            self.x_final[0], self.x_final[1]
        )?;
        writeln!(
            f,
            "  |omega(T)|inf = {:.4e}, |rdot(T)|inf = {:.4e}",
            self.omega_final_inf, self.rdot_final_inf
        )?;
        writeln!(
            f,
            "  |(z, x)(T) - (zf, xf)| = {:.4e}",
            self.configuration_error
        )?;
        super::plan::write_constraints(
            f,
            self.constraints.as_deref(),
            self.max_constraint_violation,
            self.constraint_check_points,
        )?;
        write!(
            f,
            "  control energy = {:.6e}, wall time = {:.1} ms",
            self.control_energy,
            self.wall_time_s * 1e3
        )?;
        if self.plan.is_some() {
            write!(f, "\n  {}", self.message)?;
        }
        Ok(())
    }
}

/// A simulated maneuver (`simulate --json` of a Chaplygin model).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ManeuverSimulation {
    /// Model name.
    pub model: String,
    /// Parameter overrides.
    pub params: Params,
    /// What was simulated: "the perturbative plan" or "the given torques".
    pub control: String,
    /// The horizon (s).
    pub horizon: f64,
    /// q(T) in the model's coordinates.
    pub final_state: Vec<f64>,
    /// z(T) relative to the start attitude.
    pub z_final: [f64; 3],
    /// x(T).
    pub x_final: [f64; 2],
    /// ω(T).
    pub omega_final: Vec<f64>,
    /// r(T).
    pub r_final: Vec<f64>,
    /// ṙ(T).
    pub rdot_final: Vec<f64>,
    /// ‖ω(T)‖∞.
    pub omega_final_inf: f64,
    /// ‖ṙ(T)‖∞.
    pub rdot_final_inf: f64,
    /// Energy at t = 0.
    pub energy_initial: f64,
    /// Energy at T.
    pub energy_final: f64,
    /// ∫|u|²dt.
    #[serde(with = "nullable")]
    pub control_energy: f64,
    /// The motion in the paper's coordinates (not serialized).
    #[serde(skip)]
    pub sampled: Option<Sampled>,
}

/// Simulate a Chaplygin model (see [`Model::simulate`]).
pub(crate) fn simulate(
    model: &Model,
    robot: &ChaplyginRobot,
    req: &super::SimulateRequest,
) -> Result<ManeuverSimulation> {
    let integ = integrator(req.rtol)?;
    let mut q0 = vec![0.0; robot.nx()];
    q0[0] = 1.0;
    if let Some(s) = &req.start {
        model.check_state("start", s)?;
        let qn = s[..4].iter().map(|v| v * v).sum::<f64>().sqrt();
        if (qn - 1.0).abs() > 1e-9 {
            return Err(ApiError::field(
                "start",
                format!(
                    "has an attitude quaternion (first four numbers) of norm {qn}; give a unit quaternion"
                ),
            ));
        }
        q0.clone_from(s);
    }
    let start: [f64; 4] = [q0[0], q0[1], q0[2], q0[3]];
    let (q, tr, t_end, label, energy) = match &req.control {
        None => {
            if req.start.is_some() {
                return Err(ApiError::Request(
                    "without a control the simulation runs the perturbative plan from rest; drop the `start` or give a `control`"
                        .into(),
                ));
            }
            let m = Maneuver::resolve(robot, &req.maneuver)?;
            let mopts = m.perturbation_options();
            let p = plan_perturbative(robot, &mopts)?;
            let times = SampleTimes::new(req, p.horizon)?;
            let tr = simulate_plan_at(robot, &p, &mopts.start, &times.times, &integ)?;
            // The energy of the whole plan, from its own uniform samples
            // when the requested ones do not cover [0, T].
            let r = if req.times.is_some() {
                let full = simulate_plan(robot, &p, &mopts.start, req.samples.max(200), &integ)?;
                maneuver_result(robot, &full, &start, &mopts.zf, &mopts.xf, &full.u)
            } else {
                maneuver_result(robot, &tr, &start, &mopts.zf, &mopts.xf, &tr.u)
            };
            let (q, tr) = times.split(tr);
            (
                q,
                tr,
                p.horizon,
                "the perturbative plan".to_string(),
                r.control_energy,
            )
        }
        Some(c) => {
            req.maneuver.reject()?;
            let param = c.validate(robot.nu())?;
            let lambda = c.lambda();
            let times = SampleTimes::new(req, c.horizon)?;
            let tr = sim::simulate_at(robot, &param, &lambda, &q0, &times.times, &integ)?;
            let (q, tr) = times.split(tr);
            (
                q,
                tr,
                c.horizon,
                "the given torques".to_string(),
                param.energy(&lambda),
            )
        }
    };
    let name = model.name().to_string();
    let n = robot.actuators();
    let z = robot.exponential_coordinates(&q, &start);
    let inf = |s: &[f64]| s.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let (e0, e1) = (robot.energy(&tr.q[0]), robot.energy(&q));
    let sampled = req.trajectory.then(|| {
        // The model file's own limits, drawn (a simulation enforces none),
        // as for the expression models.
        let limits = model
            .constraints(&super::BoundsSpec::new(), &[])
            .unwrap_or_default();
        paper_sampled(
            robot,
            &tr,
            format!("{name} — simulation of {label} over [0, {t_end:.4}] s"),
            None,
        )
        .with_limits(&limits)
    });
    Ok(ManeuverSimulation {
        model: name,
        params: model.params().clone(),
        control: label,
        horizon: t_end,
        z_final: z,
        x_final: [q[POS], q[POS + 1]],
        omega_final: q[OMEGA..OMEGA + 3].to_vec(),
        r_final: q[SHAPE..SHAPE + n].to_vec(),
        rdot_final: q[SHAPE + n..SHAPE + 2 * n].to_vec(),
        omega_final_inf: inf(&q[OMEGA..OMEGA + 3]),
        rdot_final_inf: inf(&q[SHAPE + n..SHAPE + 2 * n]),
        energy_initial: e0,
        energy_final: e1,
        control_energy: energy,
        final_state: q,
        sampled,
    })
}

impl fmt::Display for ManeuverSimulation {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let fmtv = |s: &[f64]| {
            s.iter()
                .map(|v| format!("{v:+.4e}"))
                .collect::<Vec<_>>()
                .join(", ")
        };
        writeln!(
            f,
            "{}: simulation of {} over [0, {:.6}] s",
            self.model, self.control, self.horizon
        )?;
        let z = &self.z_final;
        writeln!(f, "  z(T) = ({:+.6e}, {:+.6e}, {:+.6e})", z[0], z[1], z[2])?;
        writeln!(
            f,
            "  x(T) = ({:+.6e}, {:+.6e})",
            self.x_final[0], self.x_final[1]
        )?;
        let w = &self.omega_final;
        writeln!(
            f,
            "  omega(T) = ({:+.4e}, {:+.4e}, {:+.4e})",
            w[0], w[1], w[2]
        )?;
        writeln!(
            f,
            "  r(T) = ({}), rdot(T) = ({})",
            fmtv(&self.r_final),
            fmtv(&self.rdot_final)
        )?;
        write!(
            f,
            "  energy {:.6e} -> {:.6e}, control energy = {:.6e}",
            self.energy_initial, self.energy_final, self.control_energy
        )
    }
}
