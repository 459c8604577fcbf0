//! The library's one door: a model resolved from a name or a file, with a
//! method for everything the command line (and the Python package) does.
//!
//! Requests and outcomes are plain serde types; `nonholonomic plan --json`
//! prints the serialization of [`PlanOutcome`], and so on for every command.
//! This module is the only place that asks which kind of model it holds:
//! a front end asks [`Model::capabilities`] instead.
//!
//! ```
//! use nonholonomic_models::api::{Model, PlanRequest};
//! // Task T07 of the SRC manipulator (p3 = 0.2), planned by the Jacobian pseudoinverse.
//! let (model, task) = Model::for_task("T07", &[])?;
//! let outcome = model.plan(&PlanRequest::for_task(&task))?;
//! assert!(outcome.converged());
//! assert!(outcome.endpoint_error() <= 1e-10);
//! let json = serde_json::to_value(&outcome)?;
//! assert_eq!(json["status"], "converged");
//! assert_eq!(json["params"]["p3"], 0.2);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
//!
//! A Chaplygin sphere maneuver, planned exactly on the full dynamics:
//!
//! ```
//! use nonholonomic_models::api::{ManeuverSpec, Model, PlanMethod, PlanRequest};
//! let sphere = Model::new("chaplygin-sphere", &[])?;
//! assert!(sphere.capabilities().maneuvers);
//! let request = PlanRequest {
//!     method: PlanMethod::Jacobian,
//!     maneuver: ManeuverSpec { xf: Some([-0.0025, 0.0025]), ..ManeuverSpec::default() },
//!     ..PlanRequest::default()
//! };
//! let outcome = sphere.plan(&request)?;
//! assert!(outcome.converged() && outcome.endpoint_error() <= 1e-10);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

#![warn(missing_docs)]

mod analyze;
mod animate;
mod check;
mod error;
mod limits;
mod maneuver;
mod normal_form;
mod params;
mod plan;
mod series;
mod simulate;
mod singularity;

pub use crate::chaplygin::perturbation::Family;
pub use analyze::{
    ActuatorCase, AnalyzeOutcome, AnalyzeRequest, BracketValue, LieAnalysis, MechanicalAnalysis,
};
pub use animate::{AnimateRequest, Animation, Picture};
pub use check::{ChaplyginCheck, FileCheck, ModelCheck};
pub use error::ApiError;
pub use limits::BoundsSpec;
pub use maneuver::{
    InitialKind, Maneuver, ManeuverPlan, ManeuverSimulation, ManeuverSpec, PerturbativeSummary,
    paper_sampled,
};
pub use normal_form::{NormalFormOutcome, NormalFormRequest};
pub use params::Params;
pub use plan::{Guess, PlanMethod, PlanOutcome, PlanRequest, TaskPlan};
pub use series::{Panel, Sampled, implied_units};
pub use simulate::{SimulateOutcome, SimulateRequest, Simulation};
pub use singularity::{
    ControlFamily, GridCell, GridOutcome, GridRequest, SingularityOutcome, SingularityRequest,
};

use nonholonomic::plan::Task;
use nonholonomic::system::ControlAffine;
use serde::{Deserialize, Serialize};

use crate::chaplygin::ChaplyginRobot;
use crate::registry::{self, BuiltinTask};

/// Result alias of the facade.
pub type Result<T> = std::result::Result<T, ApiError>;

/// A model ready for every request: its name (or file path), its parameter
/// overrides, and the system.
#[derive(Debug, Clone)]
pub struct Model {
    name: String,
    params: Params,
    system: registry::Model,
}

/// What a model supports, so a front end can say "not available for this
/// model" without knowing model kinds.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Capabilities {
    /// Point-to-point plans between full states (`start`, `goal`, tasks).
    pub tasks: bool,
    /// Chaplygin maneuvers from rest (`zf`, `xf`, `method = perturbation|jacobian`).
    pub maneuvers: bool,
    /// The perturbative planner of Shen–Schneider–Bloch Sec. 6 (three rotors).
    pub perturbative_planner: bool,
    /// The normal forms (31)–(34) of seed 001 (SRC manipulator).
    pub normal_form: bool,
    /// The singular control families of Corollary 2 (SRC form (27)).
    pub corollary2_families: bool,
    /// The analysis that fits the model: `"lie"` (brackets, growth vector,
    /// LARC, E and S) or `"mechanical"` (configuration controllability of
    /// Sec. 5 with the Lie figures in the tangent space as supporting data).
    pub analysis: String,
    /// The animation the model has: `"mechanism"` (SRC base and links),
    /// `"ground-track"` (planar robots), `"rolling-body"` (Chaplygin), or none.
    pub scene: Option<String>,
}

/// The default problem of a model: a task, or a maneuver.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Problem {
    /// A point-to-point task.
    Task(Task),
    /// A Chaplygin maneuver from rest.
    Maneuver(Maneuver),
}

/// A built-in model's entry in the catalogue (`nonholonomic models --json`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CatalogModel {
    /// Name.
    pub name: &'static str,
    /// One line.
    pub description: &'static str,
    /// Parameters with defaults.
    pub params: Vec<registry::ParamInfo>,
    /// State names.
    pub states: Vec<String>,
    /// Input names.
    pub inputs: Vec<String>,
    /// Which states are angles.
    pub angles: Vec<bool>,
}

/// A built-in task's entry in the catalogue.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CatalogTask {
    /// Name, e.g. T01.
    pub name: String,
    /// The model it is posed on.
    pub model: String,
    /// Its parameter overrides.
    #[serde(serialize_with = "params::serialize_pairs")]
    pub params: Vec<(String, f64)>,
    /// Start state.
    pub start: Vec<f64>,
    /// Goal state.
    pub goal: Vec<f64>,
    /// Horizon (s).
    pub horizon: f64,
    /// What it exercises.
    pub feature: &'static str,
}

/// The built-in models and tasks.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Catalog {
    /// Models.
    pub models: Vec<CatalogModel>,
    /// Tasks.
    pub tasks: Vec<CatalogTask>,
}

/// Every built-in model (with its states and inputs) and task.
pub fn catalog() -> Catalog {
    let models = registry::models()
        .into_iter()
        .map(|i| {
            let (states, inputs, angles) = registry::build(i.name, &[]).map_or_else(
                |_| (vec![], vec![], vec![]),
                |m| {
                    (
                        m.state_names(),
                        m.input_names(),
                        (0..m.nx()).map(|k| m.is_angle(k)).collect(),
                    )
                },
            );
            CatalogModel {
                name: i.name,
                description: i.description,
                params: i.params,
                states,
                inputs,
                angles,
            }
        })
        .collect();
    let tasks = registry::src_tasks()
        .into_iter()
        .chain(registry::reference_tasks())
        .map(|t| CatalogTask {
            name: t.task.name,
            model: t.model,
            params: t.params,
            start: t.task.start,
            goal: t.task.goal,
            horizon: t.task.horizon,
            feature: t.feature,
        })
        .collect();
    Catalog { models, tasks }
}

impl Model {
    /// The model `name` (built in, or a `.toml` file path) with parameter
    /// overrides `params` (by name).
    pub fn new(name: &str, params: &[(String, f64)]) -> Result<Self> {
        let system = registry::build(name, params)?;
        Ok(Self {
            name: name.to_string(),
            params: Params(params.to_vec()),
            system,
        })
    }

    /// A model from the text of a model file (the format of
    /// `examples/models/README.md`; a `[chaplygin]` body too), called `name`
    /// in outcomes and errors, with parameter overrides: what a model file
    /// gives without the file (the Python package's SymPy and Pfaffian
    /// models). Its default task is the text's `[task]`.
    pub fn from_text(text: &str, name: &str, params: &[(String, f64)]) -> Result<Self> {
        let system = registry::build_text(text, name, params)?;
        Ok(Self {
            name: name.to_string(),
            params: Params(params.to_vec()),
            system,
        })
    }

    /// The model's own default task: a model file's `[task]`, or the
    /// registry's default task of a built-in model.
    pub fn own_default_task(&self) -> Option<Task> {
        match &self.system {
            registry::Model::File(fm) => fm.task().cloned(),
            registry::Model::Chaplygin(_) => None,
            _ => registry::default_task(&self.name).map(|t| t.task),
        }
    }

    /// The model with the parameters of its default task (T01's p3 = 0 for
    /// the SRC manipulator), then `user` overrides; what `analyze`,
    /// `simulate` and `singularity` use when no task is named.
    pub fn with_default_params(name: &str, user: &[(String, f64)]) -> Result<Self> {
        registry::build(name, &[])?;
        let base = registry::default_task(name)
            .map(|t| t.params)
            .unwrap_or_default();
        Self::new(name, &merge(&base, user))
    }

    /// The model a built-in task is posed on, with the task's parameters and
    /// then `user` overrides, and the task.
    pub fn for_task(task: &str, user: &[(String, f64)]) -> Result<(Self, Task)> {
        let bt = registry::builtin_task(task)?;
        let model = Self::new(&bt.model, &merge(&bt.params, user))?;
        Ok((model, bt.task))
    }

    /// Built-in task `task`, checked against a model the user also named:
    /// that model must be the task's (a Chaplygin model plans maneuvers, not
    /// tasks).
    pub fn for_task_on(
        model: Option<&str>,
        task: &str,
        user: &[(String, f64)],
    ) -> Result<(Self, Task)> {
        if let Some(m) = model {
            let named = Self::new(m, user)?;
            if named.robot().is_some() {
                return Err(ApiError::Request(
                    "the Chaplygin models plan maneuvers from rest: give `zf` and `xf` (not a `task`, `start` or `goal`)"
                        .into(),
                ));
            }
            let bt = registry::builtin_task(task)?;
            if bt.model != m {
                return Err(ApiError::Request(format!(
                    "task {} is posed on model '{}', not '{m}'; drop the model or give a start and a goal instead of the task",
                    bt.task.name, bt.model
                )));
            }
        }
        Self::for_task(task, user)
    }

    /// The model's default task (from the registry or the model file's
    /// `[task]` table), with its parameters then `user` overrides.
    pub fn default_task(name: &str, user: &[(String, f64)]) -> Result<Option<(Self, Task)>> {
        registry::build(name, &[])?;
        match registry::default_task(name) {
            Some(BuiltinTask { params, task, .. }) => {
                Ok(Some((Self::new(name, &merge(&params, user))?, task)))
            }
            None => Ok(None),
        }
    }

    /// Name (or file path) as given.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// Parameter overrides, in the order given.
    pub fn params(&self) -> &Params {
        &self.params
    }

    /// The system, for the core algorithms (`nonholonomic::plan`, `sim`, `analysis`).
    pub fn system(&self) -> &registry::Model {
        &self.system
    }

    /// Dimension of the state.
    pub fn nx(&self) -> usize {
        self.system.nx()
    }

    /// Number of inputs.
    pub fn nu(&self) -> usize {
        self.system.nu()
    }

    /// State names.
    pub fn state_names(&self) -> Vec<String> {
        self.system.state_names()
    }

    /// Input names.
    pub fn input_names(&self) -> Vec<String> {
        self.system.input_names()
    }

    /// What the model supports.
    pub fn capabilities(&self) -> Capabilities {
        let robot = self.robot();
        let src = matches!(&self.system, registry::Model::Src(_));
        let planar = self.nx() >= 2;
        Capabilities {
            tasks: robot.is_none(),
            maneuvers: robot.is_some(),
            perturbative_planner: robot.is_some_and(|r| r.has_rotors() && r.actuators() == 3),
            normal_form: src,
            corollary2_families: matches!(&self.system, registry::Model::Src(m) if m.form == crate::SrcForm::Relative),
            analysis: if robot.is_some() {
                "mechanical".into()
            } else {
                "lie".into()
            },
            scene: if robot.is_some() {
                Some("rolling-body".into())
            } else if src {
                Some("mechanism".into())
            } else if planar {
                Some("ground-track".into())
            } else {
                None
            },
        }
    }

    /// The default problem: the model's default task, or the paper's
    /// maneuver for a Chaplygin model.
    pub fn default_problem(&self) -> Option<Problem> {
        if let Some(robot) = self.robot() {
            return Maneuver::resolve(robot, &ManeuverSpec::default())
                .ok()
                .map(Problem::Maneuver);
        }
        self.own_default_task().map(Problem::Task)
    }

    /// The Chaplygin robot, if the model is one.
    fn robot(&self) -> Option<&ChaplyginRobot> {
        match &self.system {
            registry::Model::Chaplygin(r) => Some(r),
            _ => None,
        }
    }

    /// The start of the model's default task, for requests that give none
    /// (`field` names the request field in the error).
    fn default_start(&self, field: &'static str) -> Result<Vec<f64>> {
        self.own_default_task().map(|t| t.start).ok_or_else(|| {
            ApiError::field(
                field,
                format!("is needed: model '{}' has no default start", self.name),
            )
        })
    }

    /// Check a state vector has the model's dimension (`field` names it in the error).
    pub fn check_state(&self, field: &'static str, v: &[f64]) -> Result<()> {
        if v.len() != self.nx() {
            return Err(ApiError::Field {
                field,
                reason: format!(
                    "has {} coordinates but the model has {} ({}); give {} numbers",
                    v.len(),
                    self.nx(),
                    self.state_names().join(", "),
                    self.nx()
                ),
            });
        }
        if let Some(x) = v.iter().find(|x| !x.is_finite()) {
            return Err(ApiError::Field {
                field,
                reason: format!("contains {x}, which is not finite; give finite numbers"),
            });
        }
        if let Some(x) = v.iter().find(|x| x.abs() > 1e100) {
            return Err(ApiError::Field {
                field,
                reason: format!("contains {x:e}, too large to be a state (|q| ≤ 1e100)"),
            });
        }
        if field == "goal" {
            return Ok(());
        }
        self.check_defined(field, v)
    }

    /// Check f and G are finite at `q` (a model file's `1/x` at x = 0 is not):
    /// the point a request uses, not the file's own task start.
    fn check_defined(&self, field: &'static str, q: &[f64]) -> Result<()> {
        if let registry::Model::File(fm) = &self.system {
            return fm.check_defined_at(q).map_err(|e| ApiError::Field {
                field,
                reason: format!("{q:?} is a point where the model is not defined: {e}"),
            });
        }
        let (n, m) = (self.nx(), self.nu());
        let (mut f, mut g) = (vec![0.0_f64; n], vec![0.0_f64; n * m]);
        self.system.fields(q, &mut f, &mut g);
        let bad = f
            .iter()
            .enumerate()
            .map(|(i, v)| (format!("f[{}]", i + 1), *v))
            .chain(
                g.iter()
                    .enumerate()
                    .map(|(k, v)| (format!("g{}[{}]", k % m + 1, k / m + 1), *v)),
            )
            .find(|(_, v)| !v.is_finite());
        match bad {
            Some((entry, v)) => Err(ApiError::Field {
                field,
                reason: format!(
                    "{q:?} is a point where the model is not defined: {entry} = {v}; choose another point"
                ),
            }),
            None => Ok(()),
        }
    }
}

/// `base` parameters overridden by `user`, in order.
fn merge(base: &[(String, f64)], user: &[(String, f64)]) -> Vec<(String, f64)> {
    let mut params = base.to_vec();
    for (k, v) in user {
        match params.iter_mut().find(|(n, _)| n == k) {
            Some(slot) => slot.1 = *v,
            None => params.push((k.clone(), *v)),
        }
    }
    params
}

/// The loosest integrator tolerance accepted: looser ones cannot give end
/// points worth calling converged (issue 14: `--rtol 1e300` claimed a goal
/// missed by 2e-3).
pub const MAX_RTOL: f64 = 1e-6;

/// The loosest goal tolerance accepted by the iterative planners.
pub const MAX_TOL: f64 = 1e-3;

/// The tightest integrator tolerance accepted (f64 cannot honour tighter).
pub const MIN_RTOL: f64 = 1e-15;

/// The most trajectory samples an outcome returns.
pub const MAX_SAMPLES: usize = 1_000_000;

/// The most frames of an animation.
pub const MAX_FRAMES: usize = 2_000;

/// The most points of a σ-grid.
pub const MAX_GRID_POINTS: usize = 1_000_000;

/// The longest maneuver horizon (s): the paper's maneuvers last 0.1–4π s, and
/// the exact planner integrates the full dynamics with sensitivities over it.
pub const MAX_MANEUVER_HORIZON: f64 = 200.0;

/// The largest contact displacement of a maneuver, in ball radii.
pub const MAX_MANEUVER_RADII: f64 = 1_000.0;

/// Largest roll |xf| (in ball radii) of one exact (Jacobian) Chaplygin plan:
/// its cost grows fast with the distance (sphere, 16 harmonics: 2 radii
/// 56 ms, 5 radii 0.28 s, 10 radii 3.1 s; 999 radii ran 2 minutes and failed).
pub const MAX_EXACT_MANEUVER_RADII: f64 = 20.0;

/// Check a count lies in 1 ..= `max`.
fn count_ok(field: &'static str, v: usize, max: usize) -> Result<()> {
    if v == 0 {
        Err(ApiError::field(field, "must be at least 1"))
    } else if v > max {
        Err(ApiError::field(
            field,
            format!("{v} is more than the {max} supported"),
        ))
    } else {
        Ok(())
    }
}

/// Check an integrator tolerance lies in [`MIN_RTOL`, `MAX_RTOL`].
fn rtol_ok(rtol: f64) -> Result<()> {
    if rtol.is_finite() && (MIN_RTOL..=MAX_RTOL).contains(&rtol) {
        Ok(())
    } else {
        Err(ApiError::field(
            "rtol",
            format!(
                "{rtol} cannot be honoured: give an integrator tolerance between {MIN_RTOL:e} and {MAX_RTOL:e}"
            ),
        ))
    }
}

/// Check a goal tolerance lies in (0, [`MAX_TOL`]].
fn tol_ok(tol: f64) -> Result<()> {
    if tol.is_finite() && tol > 0.0 && tol <= MAX_TOL {
        Ok(())
    } else {
        Err(ApiError::field(
            "tol",
            format!(
                "{tol} must be a number > 0 and at most {MAX_TOL:e} (a looser goal is not reached in any useful sense)"
            ),
        ))
    }
}

/// Check a scalar option is finite and > 0.
fn positive(field: &'static str, v: f64) -> Result<()> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(ApiError::Field {
            field,
            reason: format!("{v} must be a finite number > 0"),
        })
    }
}
