//! `nonholonomic._native`: the Python extension module over the library
//! facade [`nonholonomic_models::api`].
//!
//! Requests arrive as Python dictionaries in the facade's serde shape
//! (converted by `pythonize`, so NaN and infinities reach the facade's own
//! checks); outcomes leave as their `serde_json` text, which is what the
//! command line prints for `--json`. The pure-Python package `nonholonomic`
//! wraps these functions in the documented API. Every call that computes
//! releases the GIL and turns a Rust panic into a Python `RuntimeError`.

use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::Path;
use std::sync::Arc;
use std::time::Instant;

use nonholonomic::param::Control;
use nonholonomic::plan::Task;
use nonholonomic::system::ControlAffine;
use nonholonomic_models::api::{
    self, AnalyzeRequest, ApiError, GridRequest, NormalFormRequest, PlanOutcome, PlanRequest,
    Sampled, SimulateRequest, SingularityRequest,
};
use nonholonomic_models::file_model::FileModelError;
use nonholonomic_models::registry::{self, ModelError};
use pyo3::exceptions::{PyFileNotFoundError, PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict};
use rayon::prelude::*;
use serde::Serialize;

/// mimalloc for the Rust side's allocations, as in the CLI (whose docs give
/// the measured gain); Python's own objects keep Python's allocator.
#[global_allocator]
static GLOBAL: mimalloc::MiMalloc = mimalloc::MiMalloc;

/// Why a native call failed: a facade error, or a Rust panic (a bug).
enum Failure {
    Api(ApiError),
    Panic(String),
    Other(String),
}

impl From<ApiError> for Failure {
    fn from(e: ApiError) -> Self {
        Self::Api(e)
    }
}

/// The Python keyword argument of a request field, where they differ.
fn kwarg(field: &str) -> &str {
    match field {
        "guess" => "initial",
        other => other,
    }
}

/// A request message with the fields it names in backticks spelled as
/// keyword arguments ("give `zf` and `xf`" → "give zf and xf").
fn kwargs_for_fields(msg: &str) -> String {
    msg.split('`')
        .enumerate()
        .map(|(i, part)| if i % 2 == 1 { kwarg(part) } else { part })
        .collect()
}

/// A facade error as the Python exception carrying the command line's message
/// (a request field named by its keyword argument instead of its flag).
fn api_err(e: ApiError) -> PyErr {
    match e {
        ApiError::Field { field, reason } => {
            PyValueError::new_err(format!("{} {reason}", kwarg(field)))
        }
        ApiError::Request(msg) => PyValueError::new_err(kwargs_for_fields(&msg)),
        ApiError::Model(ModelError::File(FileModelError::Io { ref message, .. }))
            if message.contains("os error 2") =>
        {
            PyFileNotFoundError::new_err(e.to_string())
        }
        other => PyValueError::new_err(other.to_string()),
    }
}

fn to_py(f: Failure) -> PyErr {
    match f {
        Failure::Api(e) => api_err(e),
        Failure::Panic(msg) => PyRuntimeError::new_err(format!(
            "internal error in nonholonomic (a bug: please report it with the call that caused it): {msg}"
        )),
        Failure::Other(msg) => PyValueError::new_err(msg),
    }
}

/// Run `f` with the GIL released, catching panics.
fn compute<T: Send>(py: Python<'_>, f: impl FnOnce() -> Result<T, Failure> + Send) -> PyResult<T> {
    py.detach(|| guard(f)).map_err(to_py)
}

/// Run `f`, turning a panic into a [`Failure::Panic`].
fn guard<T>(f: impl FnOnce() -> Result<T, Failure>) -> Result<T, Failure> {
    match catch_unwind(AssertUnwindSafe(f)) {
        Ok(r) => r,
        Err(payload) => {
            let msg = payload
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| payload.downcast_ref::<String>().cloned())
                .unwrap_or_else(|| "a panic without a message".into());
            Err(Failure::Panic(msg))
        }
    }
}

/// A Python dictionary (or other object) as a request of the facade.
fn request<T: serde::de::DeserializeOwned>(what: &str, obj: &Bound<'_, PyAny>) -> PyResult<T> {
    pythonize::depythonize(obj).map_err(|e| PyValueError::new_err(format!("{what}: {e}")))
}

/// An outcome as JSON text, exactly as `--json` serializes it.
fn json<T: Serialize>(v: &T) -> Result<String, Failure> {
    serde_json::to_value(v)
        .and_then(|v| serde_json::to_string(&v))
        .map_err(|e| Failure::Other(format!("cannot serialize the outcome: {e}")))
}

/// A model of the facade, resolved the way each command of the command line
/// resolves it: `plain` (`Model::new`, for plans between given states and the
/// normal form), `defaults` (`Model::with_default_params`, for the analyses,
/// simulation, singularity tests and default-task plans).
#[pyclass(frozen, module = "nonholonomic._native", name = "Model")]
struct PyModel {
    plain: Arc<api::Model>,
    defaults: Arc<api::Model>,
    /// The default task (or the task the model was made for).
    task: Option<Task>,
    /// Made for a named task: plans always start from it.
    for_task: bool,
}

impl PyModel {
    /// The model and the request a plan uses, as `nonholonomic plan` resolves
    /// them: a named task fills what the request leaves out; without start
    /// and goal, the default task does.
    fn resolve(&self, mut req: PlanRequest) -> (Arc<api::Model>, PlanRequest) {
        let use_task = self.for_task || (req.start.is_none() && req.goal.is_none());
        match (&self.task, use_task) {
            (Some(t), true) => {
                req.task = Some(t.name.clone());
                req.start = req.start.or_else(|| Some(t.start.clone()));
                req.goal = req.goal.or_else(|| Some(t.goal.clone()));
                req.horizon = req.horizon.or(Some(t.horizon));
                (self.defaults.clone(), req)
            }
            _ if self.for_task => (self.defaults.clone(), req),
            _ => (self.plain.clone(), req),
        }
    }
}

#[pymethods]
impl PyModel {
    /// The model `name` (built in or a `.toml` path) with parameter overrides.
    #[new]
    fn new(py: Python<'_>, name: String, params: Vec<(String, f64)>) -> PyResult<Self> {
        compute(py, move || {
            let plain = api::Model::new(&name, &params)?;
            let defaults = api::Model::with_default_params(&name, &params)?;
            let task = api::Model::default_task(&name, &params)?.map(|(_, t)| t);
            Ok(Self {
                plain: Arc::new(plain),
                defaults: Arc::new(defaults),
                task,
                for_task: false,
            })
        })
    }

    /// A model from the text of a model file, called `name`, with
    /// parameter overrides; its default task is the text's `[task]`.
    #[staticmethod]
    fn from_text(
        py: Python<'_>,
        text: String,
        name: String,
        params: Vec<(String, f64)>,
    ) -> PyResult<Self> {
        compute(py, move || {
            let m = Arc::new(api::Model::from_text(&text, &name, &params)?);
            Ok(Self {
                plain: m.clone(),
                task: m.own_default_task(),
                defaults: m,
                for_task: false,
            })
        })
    }

    /// Check a model file (`nonholonomic check-model --json`): its
    /// declarations, default task and growth vector there.
    fn check(&self, py: Python<'_>) -> PyResult<String> {
        let model = self.plain.clone();
        compute(py, move || json(&model.check()?))
    }

    /// The model a built-in task is posed on, with the task's parameters and
    /// then `params`.
    #[staticmethod]
    fn for_task(py: Python<'_>, task: String, params: Vec<(String, f64)>) -> PyResult<Self> {
        compute(py, move || {
            let (m, t) = api::Model::for_task(&task, &params)?;
            let m = Arc::new(m);
            Ok(Self {
                plain: m.clone(),
                defaults: m,
                task: Some(t),
                for_task: true,
            })
        })
    }

    /// Name (or file path).
    #[getter]
    fn name(&self) -> String {
        self.defaults.name().to_string()
    }

    /// State names.
    #[getter]
    fn state_names(&self) -> Vec<String> {
        self.defaults.state_names()
    }

    /// Input names.
    #[getter]
    fn input_names(&self) -> Vec<String> {
        self.defaults.input_names()
    }

    /// Which states are angles.
    #[getter]
    fn angles(&self) -> Vec<bool> {
        let s = self.defaults.system();
        (0..s.nx()).map(|i| s.is_angle(i)).collect()
    }

    /// Dimension of the state.
    #[getter]
    fn nx(&self) -> usize {
        self.defaults.nx()
    }

    /// Number of inputs.
    #[getter]
    fn nu(&self) -> usize {
        self.defaults.nu()
    }

    /// The parameter overrides in effect for plans of the default problem
    /// (the default task's, then the user's), in order.
    #[getter]
    fn overrides(&self) -> Vec<(String, f64)> {
        self.defaults.params().pairs().to_vec()
    }

    /// Every parameter with the value in effect (built-in models and model
    /// files; overrides only for Chaplygin files).
    #[getter]
    fn param_values(&self) -> Vec<(String, f64)> {
        let mut out: Vec<(String, f64)> = match self.defaults.system() {
            registry::Model::File(f) => f.params(),
            _ => api::catalog()
                .models
                .into_iter()
                .find(|m| m.name == self.defaults.name())
                .map(|m| {
                    m.params
                        .iter()
                        .map(|p| (p.name.to_string(), p.default))
                        .collect()
                })
                .unwrap_or_default(),
        };
        for (k, v) in self.defaults.params().pairs() {
            match out.iter_mut().find(|(n, _)| n == k) {
                Some(slot) => slot.1 = *v,
                None => out.push((k.clone(), *v)),
            }
        }
        out
    }

    /// The default task as JSON (`null` if none).
    fn task_json(&self) -> PyResult<String> {
        json(&self.task).map_err(to_py)
    }

    /// What the model supports, as JSON.
    fn capabilities_json(&self) -> PyResult<String> {
        json(&self.defaults.capabilities()).map_err(to_py)
    }

    /// The default problem, as JSON.
    fn default_problem_json(&self) -> PyResult<String> {
        json(&self.defaults.default_problem()).map_err(to_py)
    }

    /// Plan (`nonholonomic plan`).
    fn plan(&self, py: Python<'_>, req: &Bound<'_, PyAny>) -> PyResult<PyPlan> {
        let req: PlanRequest = request("plan", req)?;
        let (model, req) = self.resolve(req);
        compute(py, move || {
            let outcome = model.plan(&req)?;
            Ok(PyPlan {
                outcome,
                model,
                req,
            })
        })
    }

    /// Plan one task per row of `starts` and `goals` in parallel (rayon, the
    /// GIL released); `threads` limits the pool. `starts` and `goals` are
    /// the native-endian bytes of C-contiguous float64 arrays of shape (B, n);
    /// returns a dict of lists and float64 bytes.
    #[pyo3(signature = (starts, goals, req, threads=None))]
    fn plan_many<'py>(
        &self,
        py: Python<'py>,
        starts: &[u8],
        goals: &[u8],
        req: &Bound<'py, PyAny>,
        threads: Option<usize>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let base: PlanRequest = request("plan_many", req)?;
        let nx0 = self.defaults.nx();
        let rows = |what: &str, bytes: &[u8]| -> PyResult<Vec<Vec<f64>>> {
            if !bytes.len().is_multiple_of(8 * nx0.max(1)) {
                return Err(PyValueError::new_err(format!(
                    "{what} must have shape (B, {nx0}): one row of {nx0} numbers per task"
                )));
            }
            Ok(bytes
                .chunks_exact(8 * nx0.max(1))
                .map(|row| {
                    row.chunks_exact(8)
                        .map(|b| {
                            let mut a = [0u8; 8];
                            a.copy_from_slice(b);
                            f64::from_ne_bytes(a)
                        })
                        .collect()
                })
                .collect())
        };
        let (s, g) = (rows("starts", starts)?, rows("goals", goals)?);
        if s.len() != g.len() {
            return Err(PyValueError::new_err(format!(
                "starts has {} rows but goals has {}; give one start per goal (or one start for all)",
                s.len(),
                g.len()
            )));
        }
        if threads == Some(0) {
            return Err(PyValueError::new_err(
                "threads 0 must be at least 1 (or None for all cores)",
            ));
        }
        let mut first = base.clone();
        first.start = Some(vec![]);
        first.goal = Some(vec![]);
        let (model, base) = self.resolve(first);
        if model.capabilities().maneuvers {
            return Err(PyValueError::new_err(format!(
                "plan_many plans point-to-point tasks; model '{}' plans Chaplygin maneuvers from rest: call plan() per maneuver",
                model.name()
            )));
        }
        let nx = model.nx();
        let b = s.len();
        let out = compute(py, move || {
            for (k, (a, z)) in s.iter().zip(&g).enumerate() {
                model
                    .check_state("start", a)
                    .and_then(|_| model.check_state("goal", z))
                    .map_err(|e| Failure::Other(format!("row {k}: {}", api_err_text(e))))?;
            }
            let one = |k: usize| -> Result<api::TaskPlan, Failure> {
                let mut r = base.clone();
                r.start = Some(s[k].clone());
                r.goal = Some(g[k].clone());
                guard(|| match model.plan(&r) {
                    Ok(PlanOutcome::Task(p)) => Ok(p),
                    Ok(PlanOutcome::Maneuver(_)) => {
                        Err(Failure::Other("a maneuver in a batch of tasks".into()))
                    }
                    Err(e) => Err(Failure::Other(format!("row {k}: {}", api_err_text(e)))),
                })
            };
            let run = || -> Result<Vec<api::TaskPlan>, Failure> {
                (0..b).into_par_iter().map(one).collect()
            };
            match threads {
                Some(n) => rayon::ThreadPoolBuilder::new()
                    .num_threads(n)
                    .build()
                    .map_err(|e| Failure::Other(format!("cannot start {n} threads: {e}")))?
                    .install(run),
                None => run(),
            }
        })?;
        let m = out.first().map_or(0, |p| p.control.coefficients.len());
        let n = out
            .first()
            .and_then(|p| p.control.coefficients.first())
            .map_or(0, Vec::len);
        let d = PyDict::new(py);
        let status: Vec<&'static str> = out.iter().map(|p| p.status.as_str()).collect();
        d.set_item("status", status)?;
        let converged: Vec<bool> = out.iter().map(|p| p.status.is_success()).collect();
        d.set_item("converged", converged)?;
        let iterations: Vec<usize> = out.iter().map(|p| p.iterations).collect();
        d.set_item("iterations", iterations)?;
        let bytes = |v: Vec<f64>| -> Bound<'py, PyBytes> {
            let raw: Vec<u8> = v.iter().flat_map(|x| x.to_ne_bytes()).collect();
            PyBytes::new(py, &raw)
        };
        let col = |f: &dyn Fn(&api::TaskPlan) -> f64| out.iter().map(f).collect::<Vec<f64>>();
        d.set_item("endpoint_error", bytes(col(&|p| p.endpoint_error)))?;
        d.set_item("control_energy", bytes(col(&|p| p.control_energy)))?;
        d.set_item("sigma_min", bytes(col(&|p| p.sigma_min)))?;
        d.set_item("wall_time_s", bytes(col(&|p| p.wall_time_s)))?;
        let finals: Vec<f64> = out
            .iter()
            .flat_map(|p| {
                let mut v = p.final_state.clone();
                v.resize(nx, f64::NAN);
                v
            })
            .collect();
        d.set_item("final_state", bytes(finals))?;
        let coefs: Vec<f64> = out
            .iter()
            .flat_map(|p| p.control.coefficients.concat())
            .collect();
        d.set_item("coefficients", bytes(coefs))?;
        d.set_item("shape", (b, nx, m, n))?;
        Ok(d)
    }

    /// Simulate (`nonholonomic simulate`): the outcome as JSON and the
    /// sampled motion in the model's coordinates (times, states, inputs).
    fn simulate(&self, py: Python<'_>, req: &Bound<'_, PyAny>) -> PyResult<(String, Motion)> {
        let mut req: SimulateRequest = request("simulate", req)?;
        req.trajectory = true;
        let model = self.defaults.clone();
        compute(py, move || {
            let out = model.simulate(&req)?;
            let motion = match out.sampled() {
                Some(s) => {
                    let tr = s.model_trajectory.as_ref().unwrap_or(&s.trajectory);
                    (tr.t.clone(), tr.q.clone(), tr.u.clone())
                }
                None => Default::default(),
            };
            Ok((json(&out)?, motion))
        })
    }

    /// Analyze (`nonholonomic analyze`); the outcome as JSON.
    fn analyze(&self, py: Python<'_>, req: &Bound<'_, PyAny>) -> PyResult<String> {
        let req: AnalyzeRequest = request("analyze", req)?;
        let model = self.defaults.clone();
        compute(py, move || json(&model.analyze(&req)?))
    }

    /// The singularity tests (`nonholonomic singularity`); JSON.
    fn singularity(&self, py: Python<'_>, req: &Bound<'_, PyAny>) -> PyResult<String> {
        let req: SingularityRequest = request("singularity", req)?;
        let model = self.defaults.clone();
        compute(py, move || json(&model.singularity(&req)?))
    }

    /// The σ-map sweep (`nonholonomic singularity --grid`); JSON.
    fn singularity_grid(&self, py: Python<'_>, req: &Bound<'_, PyAny>) -> PyResult<String> {
        let req: GridRequest = request("singularity_grid", req)?;
        let model = self.defaults.clone();
        compute(py, move || json(&model.singularity_grid(&req, &|| {})?))
    }

    /// Draw a σ-map (the JSON of a grid outcome) as the command line's heat
    /// map (`.svg` or `.png`).
    fn plot_grid(&self, py: Python<'_>, grid_json: String, path: String) -> PyResult<()> {
        compute(py, move || {
            let map: api::GridOutcome = serde_json::from_str(&grid_json)
                .map_err(|e| Failure::Other(format!("not a grid outcome: {e}")))?;
            nonholonomic_viz::write_sigma_map(Path::new(&path), &map)
                .map_err(|e| Failure::Other(e.to_string()))
        })
    }

    /// The normal form (`nonholonomic normal-form`); JSON.
    fn normal_form(&self, py: Python<'_>, req: &Bound<'_, PyAny>) -> PyResult<String> {
        let req: NormalFormRequest = request("normal_form", req)?;
        let model = self.plain.clone();
        compute(py, move || json(&model.normal_form(&req)?))
    }

    /// Animate a motion as `nonholonomic animate` does (.gif: one frame per
    /// sample; .svg: a stroboscopic picture): the given control from `start`
    /// (default: the task's start), or else the default task planned as the
    /// command line plans it. Returns the number of frames.
    #[pyo3(signature = (path, frames, control_json=None, start=None, limits_json=None))]
    fn animate(
        &self,
        py: Python<'_>,
        path: String,
        frames: usize,
        control_json: Option<String>,
        start: Option<Vec<f64>>,
        limits_json: Option<String>,
    ) -> PyResult<usize> {
        let model = self.defaults.clone();
        let task = self.task.clone();
        compute(py, move || {
            use nonholonomic_viz::{Format, format_of};
            let out = Path::new(&path);
            format_of(out, &[Format::Gif, Format::Svg])
                .map_err(|e| Failure::Other(e.to_string()))?;
            let control = match control_json {
                Some(text) => Some(serde_json::from_str::<Control>(&text).map_err(|e| {
                    Failure::Other(format!("control is not a control object: {e}"))
                })?),
                None => None,
            };
            // As `nonholonomic animate`: the default task (its start, unless
            // given), or a Chaplygin model's default maneuver.
            let plan = match &task {
                Some(t) if model.capabilities().tasks => PlanRequest {
                    start: start.clone().or_else(|| Some(t.start.clone())),
                    ..PlanRequest::for_task(t)
                },
                _ => PlanRequest {
                    start,
                    ..PlanRequest::default()
                },
            };
            // The plan's limits ({"bounds": ..., "constraints": [...]}).
            let plan = match limits_json {
                Some(text) => {
                    let limits: PlanRequest = serde_json::from_str(&text)
                        .map_err(|e| Failure::Other(format!("bounds/constraints: {e}")))?;
                    PlanRequest {
                        bounds: limits.bounds,
                        constraints: limits.constraints,
                        ..plan
                    }
                }
                None => plan,
            };
            let anim = model.animate(&api::AnimateRequest {
                plan,
                control,
                method: None,
                frames,
            })?;
            nonholonomic_viz::write_animation(out, &anim)
                .map_err(|e| Failure::Other(e.to_string()))?;
            Ok(match &anim.picture {
                api::Picture::Scene(s) => s.frames.len(),
                api::Picture::Maneuver(v) => v.frames.len(),
            })
        })
    }

    /// Simulate `control_json` from the plan defaults and write the plot
    /// (`simulate --plot`).
    #[pyo3(signature = (req, path, csv=None))]
    fn plot_simulation(
        &self,
        py: Python<'_>,
        req: &Bound<'_, PyAny>,
        path: Option<String>,
        csv: Option<String>,
    ) -> PyResult<()> {
        let mut req: SimulateRequest = request("simulate", req)?;
        req.trajectory = true;
        let model = self.defaults.clone();
        compute(py, move || {
            let out = model.simulate(&req)?;
            match out.sampled() {
                Some(s) => write_sampled(s, csv.as_deref(), path.as_deref()),
                None => Err(Failure::Other("the simulation has no samples".into())),
            }
        })
    }
}

/// The text of a facade error as Python shows it.
fn api_err_text(e: ApiError) -> String {
    match e {
        ApiError::Field { field, reason } => format!("{} {reason}", kwarg(field)),
        ApiError::Request(msg) => kwargs_for_fields(&msg),
        other => other.to_string(),
    }
}

/// A plan's outcome, with the model and request that made it (for its
/// trajectory and pictures).
#[pyclass(frozen, module = "nonholonomic._native", name = "Plan")]
struct PyPlan {
    outcome: PlanOutcome,
    model: Arc<api::Model>,
    req: PlanRequest,
}

#[pymethods]
impl PyPlan {
    /// The command line's status string.
    #[getter]
    fn status(&self) -> &'static str {
        self.outcome.status().as_str()
    }

    /// Whether the goal was reached within the tolerance.
    #[getter]
    fn converged(&self) -> bool {
        self.outcome.converged()
    }

    /// Whether the planner did what it promises (converged, or its approximate plan).
    #[getter]
    fn succeeded(&self) -> bool {
        self.outcome.succeeded()
    }

    /// `"task"` or `"maneuver"`.
    #[getter]
    fn kind(&self) -> &'static str {
        match self.outcome {
            PlanOutcome::Task(_) => "task",
            PlanOutcome::Maneuver(_) => "maneuver",
        }
    }

    /// Iterations (None for the perturbative planner).
    #[getter]
    fn iterations(&self) -> Option<usize> {
        match &self.outcome {
            PlanOutcome::Task(p) => Some(p.iterations),
            PlanOutcome::Maneuver(p) => p.iterations,
        }
    }

    /// The end-point (or output) error.
    #[getter]
    fn endpoint_error(&self) -> f64 {
        self.outcome.endpoint_error()
    }

    /// The final state (tasks) or the final outputs z, x (maneuvers).
    #[getter]
    fn final_state(&self) -> Vec<f64> {
        match &self.outcome {
            PlanOutcome::Task(p) => p.final_state.clone(),
            PlanOutcome::Maneuver(p) => p.z_final.iter().chain(&p.x_final).copied().collect(),
        }
    }

    /// Coefficients, one list per input (None for the perturbative planner).
    #[getter]
    fn coefficients(&self) -> Option<Vec<Vec<f64>>> {
        self.outcome.control().map(|c| c.coefficients.clone())
    }

    /// ∫|u|²dt.
    #[getter]
    fn control_energy(&self) -> f64 {
        self.outcome.control_energy()
    }

    /// σ_min of the Jacobian at the result (NaN where not reported).
    #[getter]
    fn sigma_min(&self) -> f64 {
        match &self.outcome {
            PlanOutcome::Task(p) => p.sigma_min,
            PlanOutcome::Maneuver(p) => p.sigma_min.unwrap_or(f64::NAN),
        }
    }

    /// Wall time of the planner [s].
    #[getter]
    fn wall_time_s(&self) -> f64 {
        match &self.outcome {
            PlanOutcome::Task(p) => p.wall_time_s,
            PlanOutcome::Maneuver(p) => p.wall_time_s,
        }
    }

    /// The start state of a task plan.
    #[getter]
    fn start(&self) -> Option<Vec<f64>> {
        match &self.outcome {
            PlanOutcome::Task(p) => Some(p.start.clone()),
            PlanOutcome::Maneuver(_) => None,
        }
    }

    /// The control as JSON (`null` for the perturbative planner).
    fn control_json(&self) -> PyResult<String> {
        json(&self.outcome.control()).map_err(to_py)
    }

    /// The outcome as JSON, as `plan --json` prints it.
    fn to_json(&self) -> PyResult<String> {
        json(&self.outcome).map_err(to_py)
    }

    /// The command line's summary.
    fn summary(&self) -> String {
        self.outcome.to_string()
    }

    /// Write the plot (`plan --plot`: .png or .svg) and/or the CSV
    /// (`plan --trajectory`) of this plan, re-planned with the samples.
    #[pyo3(signature = (path=None, csv=None, samples=None))]
    fn write_files(
        &self,
        py: Python<'_>,
        path: Option<String>,
        csv: Option<String>,
        samples: Option<usize>,
    ) -> PyResult<()> {
        let mut req = self.req.clone();
        req.trajectory = true;
        req.repeat = 1;
        if let Some(s) = samples {
            req.samples = s;
        }
        let model = self.model.clone();
        compute(py, move || {
            let out = model.plan(&req)?;
            match out.sampled() {
                Some(s) => write_sampled(s, csv.as_deref(), path.as_deref()),
                None => Err(Failure::Other("the plan has no samples".into())),
            }
        })
    }
}

/// Sampled states and controls (one row per time).
/// Sampled times, states and inputs.
type Motion = (Vec<f64>, Vec<Vec<f64>>, Vec<Vec<f64>>);

/// Write a sampled motion as CSV and/or a plot, as the command line does.
fn write_sampled(s: &Sampled, csv: Option<&str>, plot: Option<&str>) -> Result<(), Failure> {
    let tr = &s.trajectory;
    if let Some(path) = csv {
        let mut text = String::new();
        let header: Vec<String> = std::iter::once("t".to_string())
            .chain(s.names.iter().cloned())
            .chain(s.inputs.iter().cloned())
            .collect();
        text.push_str(&header.join(","));
        text.push('\n');
        for k in 0..tr.t.len() {
            let row: Vec<String> = std::iter::once(tr.t[k])
                .chain(tr.q[k].iter().copied())
                .chain(tr.u[k].iter().copied())
                .map(|v| format!("{v:.17e}"))
                .collect();
            text.push_str(&row.join(","));
            text.push('\n');
        }
        std::fs::write(path, text)
            .map_err(|e| Failure::Other(format!("cannot write '{path}': {e}")))?;
    }
    let Some(path) = plot else {
        return Ok(());
    };
    nonholonomic_viz::write_sampled(Path::new(path), s).map_err(|e| Failure::Other(e.to_string()))
}

/// The HTML report of a built-in task (`nonholonomic report --task`): one
/// self-contained page with the task, the result, the time-response plot and
/// the animation, in the folder `output` (with `plan0.png` and
/// `animation.gif`), drawn by the pictures crate exactly as the command line
/// draws it. Returns the page's path and the status of the last plan.
#[pyfunction]
#[pyo3(signature = (task, output, harmonics=None, params=Vec::new()))]
fn report(
    py: Python<'_>,
    task: String,
    output: String,
    harmonics: Option<usize>,
    params: Vec<(String, f64)>,
) -> PyResult<(String, &'static str)> {
    compute(py, move || {
        let (model, t) = api::Model::for_task(&task, &params).map_err(Failure::Api)?;
        let mut command = format!("nonholonomic report --task {task}");
        if let Some(h) = harmonics {
            command.push_str(&format!(" --harmonics {h}"));
        }
        for (k, v) in &params {
            command.push_str(&format!(" --param {k}={v}"));
        }
        command.push_str(&format!(" --output {output}"));
        let base = PlanRequest {
            basis: harmonics.map(|harmonics| nonholonomic::param::BasisSpec::Fourier { harmonics }),
            ..PlanRequest::for_task(&t)
        };
        let report =
            nonholonomic_viz::write_report(&model, &base, &t.name, Path::new(&output), &command)
                .map_err(|e| match e {
                    nonholonomic_viz::ReportError::Api(e) => Failure::Api(e),
                    other => Failure::Other(other.to_string()),
                })?;
        let status = report.last().map_or("diverged", |p| p.status().as_str());
        Ok((report.page.display().to_string(), status))
    })
}

/// The built-in models and tasks (`nonholonomic models --json`), as JSON.
#[pyfunction]
fn catalog_json() -> PyResult<String> {
    json(&api::catalog()).map_err(to_py)
}

/// Panic on purpose (tests: a Rust panic surfaces as RuntimeError).
#[pyfunction]
fn _panic_for_test(py: Python<'_>) -> PyResult<()> {
    compute(py, || -> Result<(), Failure> {
        let v: Vec<u8> = Vec::new();
        let i = std::hint::black_box(v.len() + 1);
        let tail = &v[i..];
        Err(Failure::Other(format!("unreachable: {}", tail.len())))
    })
}

/// Seconds of a wall clock, for the benchmark of the call overhead.
#[pyfunction]
fn _rust_plan_seconds(py: Python<'_>, model: &PyModel, req: &Bound<'_, PyAny>) -> PyResult<f64> {
    let req: PlanRequest = request("plan", req)?;
    let (m, req) = model.resolve(req);
    compute(py, move || {
        let t = Instant::now();
        let _ = m.plan(&req)?;
        Ok(t.elapsed().as_secs_f64())
    })
}

/// The extension module.
#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyModel>()?;
    m.add_class::<PyPlan>()?;
    m.add_function(wrap_pyfunction!(catalog_json, m)?)?;
    m.add_function(wrap_pyfunction!(report, m)?)?;
    m.add_function(wrap_pyfunction!(_panic_for_test, m)?)?;
    m.add_function(wrap_pyfunction!(_rust_plan_seconds, m)?)?;
    Ok(())
}
