//! Command-line syntax (clap). Values are validated into library types in
//! `commands`; nothing here panics on user input.

use std::path::PathBuf;

use clap::{Args, Parser, Subcommand, ValueEnum};

/// Analysis and motion planning of nonholonomic systems.
#[derive(Debug, Parser)]
#[command(name = "nonholonomic", version, about, long_about = None)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// List the built-in models with their parameters, and the built-in tasks.
    Models {
        /// Print JSON instead of a table.
        #[arg(long)]
        json: bool,
    },
    /// Plan a motion with the Jacobian pseudoinverse algorithm (default: task T01);
    /// Chaplygin models: --method perturbation|jacobian with --zf/--xf.
    Plan(PlanArgs),
    /// Simulate a model under a given control.
    Simulate(SimulateArgs),
    /// Lie brackets, growth vector, controllability (LARC) and, for 3-state
    /// 2-input systems, the sets E, S and the normal form of Theorem 1 at a point.
    Analyze(AnalyzeArgs),
    /// Configuration singularities: the Gramian (7) along a control, its rank,
    /// the adjoint of the singular extremal; `--grid` maps σ_min over a grid.
    Singularity(SingularityArgs),
    /// The SRC manipulator's feedback transformation into its normal form
    /// (31)–(34) at a point, with the eq. (18) residual.
    NormalForm(NormalFormArgs),
    /// Animate a planned (or given) motion: the SRC manipulator's base and links
    /// in the barycentric frame, a planar robot's ground track, a Chaplygin
    /// sphere/top maneuver (magnified body axes, ground track, z(t)) (GIF or SVG).
    Animate(AnimateArgs),
    /// Plan a task and write one self-contained HTML report (task, results,
    /// time-response plot, animation, and the command that reproduces it).
    Report(ReportArgs),
    /// Validate a model file and print a summary (dimensions, parameters,
    /// drift, growth vector at the default start).
    CheckModel {
        /// The model file (.toml).
        file: PathBuf,
        /// Parameter override NAME=VALUE (repeatable).
        #[arg(long = "param", short = 'p', value_name = "NAME=VALUE")]
        params: Vec<String>,
        /// Print one JSON object instead of a summary.
        #[arg(long)]
        json: bool,
    },
}

#[derive(Debug, Args)]
pub struct ReportArgs {
    /// Built-in task (default: T01).
    #[arg(long, default_value = "T01")]
    pub task: String,
    /// A Chaplygin model (chaplygin-sphere, chaplygin-top, ...): report a
    /// maneuver, planned perturbatively and exactly, instead of a task.
    #[arg(long, short = 'm')]
    pub model: Option<String>,
    /// Parameter override NAME=VALUE (repeatable).
    #[arg(long = "param", short = 'p', value_name = "NAME=VALUE")]
    pub params: Vec<String>,
    /// Number of Fourier harmonics (default 2; 8 for the Chaplygin models).
    #[arg(long, value_parser = whole)]
    pub harmonics: Option<usize>,
    #[command(flatten)]
    pub maneuver: ManeuverArgs,
    /// Output folder (created if needed); the page is DIR/index.html.
    #[arg(long, short = 'o', value_name = "DIR", default_value = "report")]
    pub output: PathBuf,
}

#[derive(Debug, Args)]
pub struct AnimateArgs {
    #[command(flatten)]
    pub model: ModelArgs,
    /// Built-in task to plan and animate (default: the model's default task).
    #[arg(long)]
    pub task: Option<String>,
    /// Animate this control (JSON as printed by `plan --json`) instead of planning.
    #[arg(long, value_name = "FILE.json")]
    pub control: Option<PathBuf>,
    /// Start state when animating a control file (default: the task's start).
    #[arg(long, allow_hyphen_values = true)]
    pub start: Option<String>,
    /// Output: FILE.gif (animation) or FILE.svg (stroboscopic picture); obstacles
    /// (constraints on the two drawn states) are filled light red.
    #[arg(
        long,
        short = 'o',
        value_name = "FILE.gif|FILE.svg",
        default_value = "animation.gif"
    )]
    pub output: PathBuf,
    /// Number of frames.
    #[arg(long, default_value_t = 60, value_parser = whole)]
    pub frames: usize,
    /// Chaplygin models: the planner of the animated maneuver (default:
    /// perturbation; jacobian plans exactly on the full dynamics, as `plan`).
    #[arg(long, value_enum)]
    pub method: Option<MethodArg>,
    /// The plan's limits (drawn: obstacles and bounds on the ground track).
    #[command(flatten)]
    pub limits: LimitArgs,
    // Chaplygin models: the maneuver (default: the one `plan` uses).
    #[command(flatten)]
    pub maneuver: ManeuverArgs,
}

#[derive(Debug, Args)]
pub struct NormalFormArgs {
    #[command(flatten)]
    pub model: ModelArgs,
    /// The point q in the model's coordinates (default: T01's start).
    #[arg(long, allow_hyphen_values = true)]
    pub at: Option<String>,
    /// Force a normal form (31, 32, 33 or 34) instead of the one Theorem 1 assigns.
    #[arg(long)]
    pub form: Option<u32>,
    /// Print one JSON object instead of a summary.
    #[arg(long)]
    pub json: bool,
}

#[derive(Debug, Args)]
pub struct SingularityArgs {
    #[command(flatten)]
    pub model: ModelArgs,
    /// Start state, comma separated (default: the model's default task start).
    #[arg(long, allow_hyphen_values = true)]
    pub start: Option<String>,
    /// Horizon T > 0 [s].
    #[arg(long, default_value_t = 1.0, allow_hyphen_values = true)]
    pub horizon: f64,
    /// Control JSON file (as printed by `plan --json`).
    #[arg(long, value_name = "FILE.json", conflicts_with = "family")]
    pub control: Option<PathBuf>,
    /// Control family: zero, loop (a generic loop in the inputs), corollary2-case1,
    /// corollary2-case2 (the last two: src-manipulator).
    #[arg(long)]
    pub family: Option<String>,
    #[command(flatten)]
    pub basis: BasisArgs,
    /// Singular when λ_min/λ_max of the Gramian is below this.
    #[arg(long, default_value_t = 1e-10, allow_hyphen_values = true)]
    pub rank_tol: f64,
    /// Sweep a grid instead: σ_min of the Gramian over a state coordinate and a parameter.
    #[arg(long)]
    pub grid: bool,
    /// Grid: index of the state coordinate swept (default 1, θ2 of the SRC model).
    #[arg(long, default_value_t = 1, value_parser = whole)]
    pub grid_coordinate: usize,
    /// Grid: FROM:TO:N for the coordinate.
    #[arg(
        long,
        default_value = "0:6.283185307179586:100",
        allow_hyphen_values = true
    )]
    pub grid_range: String,
    /// Grid: the parameter swept (default p3).
    #[arg(long, default_value = "p3")]
    pub grid_param: String,
    /// Grid: FROM:TO:N for the parameter.
    #[arg(long, default_value = "-0.5:0.5:100", allow_hyphen_values = true)]
    pub grid_param_range: String,
    /// Grid: CSV output file.
    #[arg(long, value_name = "FILE.csv", default_value = "sigma_map.csv")]
    pub output: PathBuf,
    /// Grid: also draw the map of log10(λ_min/λ_max) as a heat map (.svg or .png),
    /// with the singular set S (sin θ2 = 0) drawn over it for the SRC model.
    #[arg(long, value_name = "FILE.svg|FILE.png")]
    pub plot: Option<PathBuf>,
    /// Hide the progress bar.
    #[arg(long)]
    pub quiet: bool,
    /// Print one JSON object instead of a summary.
    #[arg(long)]
    pub json: bool,
}

#[derive(Debug, Args)]
pub struct AnalyzeArgs {
    #[command(flatten)]
    pub model: ModelArgs,
    /// The point q, comma separated (default: the model's default task start).
    #[arg(long, allow_hyphen_values = true)]
    pub at: Option<String>,
    /// Highest bracket degree (1..=6).
    #[arg(long, default_value_t = 4, value_parser = whole)]
    pub depth: usize,
    /// Relative rank tolerance on singular values.
    #[arg(long, default_value_t = 1e-10, allow_hyphen_values = true)]
    pub rank_tol: f64,
    /// Chaplygin models: the internal actuators analysed (Sec. 5): the model's
    /// own, or the paper's cases two-rotors, one-slider, two-sliders.
    #[arg(long, value_enum, default_value = "model")]
    pub actuators: ActuatorsArg,
    /// Chaplygin models, one slider: its axis ν (default 1,2,2; 0,0,1 is the
    /// vertical axis that passes Lemma A.1).
    #[arg(long, allow_hyphen_values = true)]
    pub slider_axis: Option<String>,
    /// Chaplygin models: the equilibrium Γe = Rᵀe3 (default 0,0,1).
    #[arg(long, allow_hyphen_values = true)]
    pub gamma_e: Option<String>,
    /// Print one JSON object instead of a summary.
    #[arg(long)]
    pub json: bool,
}

/// The actuators of a Chaplygin analysis.
#[derive(Debug, Clone, Copy, ValueEnum, PartialEq, Eq)]
pub enum ActuatorsArg {
    Model,
    TwoRotors,
    OneSlider,
    TwoSliders,
}

/// Which model, with which parameters.
#[derive(Debug, Args)]
pub struct ModelArgs {
    /// Built-in model (see `nonholonomic models`), or a model file: a path ending in `.toml` or containing `/` (format: examples/models/README.md).
    #[arg(long, short = 'm')]
    pub model: Option<String>,
    /// Parameter override NAME=VALUE (repeatable), e.g. --param p3=0.2.
    #[arg(long = "param", short = 'p', value_name = "NAME=VALUE")]
    pub params: Vec<String>,
}

#[derive(Debug, Clone, Copy, ValueEnum, PartialEq, Eq)]
pub enum BasisArg {
    Fourier,
    Legendre,
    PiecewiseConstant,
    PiecewiseLinear,
}

/// The control parametrization.
#[derive(Debug, Args)]
pub struct BasisArgs {
    /// Control basis (orthonormal on [0, T], so energy = |coefficients|²;
    /// default fourier).
    #[arg(long, value_enum)]
    pub basis: Option<BasisArg>,
    /// Number of harmonics of the Fourier basis (default 2; 8 for the Chaplygin models).
    #[arg(long, value_parser = whole)]
    pub harmonics: Option<usize>,
    /// Highest degree of the Legendre basis (default 4).
    #[arg(long, value_parser = whole)]
    pub degree: Option<usize>,
    /// Number of intervals of the piecewise bases (default 10).
    #[arg(long, value_parser = whole)]
    pub segments: Option<usize>,
}

impl BasisArgs {
    /// The first basis option given on the command line, if any.
    pub fn first_given(&self) -> Option<&'static str> {
        [
            ("--basis", self.basis.is_some()),
            ("--harmonics", self.harmonics.is_some()),
            ("--degree", self.degree.is_some()),
            ("--segments", self.segments.is_some()),
        ]
        .into_iter()
        .find_map(|(name, given)| given.then_some(name))
    }
}

#[derive(Debug, Clone, Copy, ValueEnum, PartialEq, Eq)]
pub enum MethodArg {
    /// Jacobian pseudoinverse (Gauss–Newton) steps.
    Pinv,
    /// Damped least squares with adaptive damping (singularity robust).
    Damped,
    /// The Jacobian pseudoinverse planner (the same as `pinv`; the name used
    /// for the Chaplygin models' exact planning).
    Jacobian,
    /// The perturbative two-stage planner of Shen–Schneider–Bloch Sec. 6
    /// (Chaplygin models with three rotors only).
    Perturbation,
}

/// The stage-1 family of the perturbative planner.
#[derive(Debug, Clone, Copy, ValueEnum, PartialEq, Eq)]
pub enum FamilyArg {
    Sphere,
    Top,
}

/// The initial control of the Chaplygin models' exact planner.
#[derive(Debug, Clone, Copy, ValueEnum, PartialEq, Eq)]
pub enum InitialArg {
    Auto,
    Zero,
    Perturbative,
}

/// A maneuver of a Chaplygin sphere/top (`--model chaplygin-sphere|chaplygin-top`):
/// from rest at R = I, x = 0 to (R = expm(zf^), xf) at rest.
#[derive(Debug, Args, Clone, Default)]
pub struct ManeuverArgs {
    /// Final exponential coordinates z = log(R(0)ᵀ R(T)), "z1,z2,z3" (default: the
    /// paper's rotation maneuver when neither --zf nor --xf is given).
    #[arg(long, allow_hyphen_values = true)]
    pub zf: Option<String>,
    /// Final contact position "x1,x2" [m] (default 0,0).
    #[arg(long, allow_hyphen_values = true)]
    pub xf: Option<String>,
    /// Perturbative planner: the free third component of x̃ (default: the value
    /// that minimises a1² + a2² + a31² + a32²).
    #[arg(long = "x-tilde-3", allow_hyphen_values = true)]
    pub x_tilde_3: Option<String>,
    /// Perturbative planner: the integers k1,k2,k31,k32 of the sphere's
    /// stage-1 family (default 4,3,2,2).
    #[arg(long)]
    pub k: Option<String>,
    /// Perturbative planner: stage-1 frequency ω_v, T1 = 2π/ω_v (default: 1 for
    /// the sphere, 5*pi for the top).
    #[arg(long, allow_hyphen_values = true)]
    pub omega_v: Option<String>,
    /// Perturbative planner: stage-2 frequency ω̃, stage 2 lasts 2π/ω̃ (default:
    /// 1 for the sphere, 20*pi for the top).
    #[arg(long, allow_hyphen_values = true)]
    pub omega_tilde: Option<String>,
    /// Perturbative planner: the stage-1 control family, sphere (Sec. 6.1.2)
    /// or top (Sec. 6.2, also v⁽³⁾, v⁽⁴⁾ = 0 at T1) (default: sphere for ρc = 0).
    #[arg(long, value_enum)]
    pub family: Option<FamilyArg>,
    /// Jacobian planner: the initial torque: auto (zero, falling back to the
    /// perturbative plan if that does not converge in 30 iterations), zero, or
    /// perturbative (the perturbative plan projected on the basis).
    #[arg(long, value_enum)]
    pub initial: Option<InitialArg>,
}

/// The limits of a plan (issue 13), for `plan` and `animate`.
#[derive(Debug, Args)]
pub struct LimitArgs {
    /// Bound on a state or input for all t: NAME=LO..HI (either side may be
    /// omitted: theta2=0.3.., s1=..2); repeatable; extends the model file's [bounds].
    #[arg(long = "bound", value_name = "NAME=LO..HI", allow_hyphen_values = true)]
    pub bounds: Vec<String>,
    /// Path constraint EXPR >= 0 for all t, in the model-file expression
    /// language over the state names, e.g. "(x-1)^2 + (y-0.4)^2 - 0.3^2"; repeatable.
    #[arg(long = "constraint", value_name = "EXPR", allow_hyphen_values = true)]
    pub constraints: Vec<String>,
}

#[derive(Debug, Args)]
pub struct PlanArgs {
    #[command(flatten)]
    pub model: ModelArgs,
    /// Built-in task (T01..T12, unicycle-sideways, ...); sets model, parameters, start, goal, horizon.
    #[arg(long)]
    pub task: Option<String>,
    /// Start state, comma separated (numbers, or pi, pi/2, -3*pi/4, ...).
    #[arg(long, allow_hyphen_values = true)]
    pub start: Option<String>,
    /// Goal state, comma separated.
    #[arg(long, allow_hyphen_values = true)]
    pub goal: Option<String>,
    /// Horizon T > 0 [s].
    #[arg(long, allow_hyphen_values = true)]
    pub horizon: Option<f64>,
    #[command(flatten)]
    pub basis: BasisArgs,
    /// Update rule of the iteration.
    #[arg(long, value_enum, default_value = "pinv")]
    pub method: MethodArg,
    /// Stop when the end-point error is at most this.
    #[arg(long, default_value_t = 1e-10, allow_hyphen_values = true)]
    pub tol: f64,
    /// Largest number of iterations.
    #[arg(long, default_value_t = 100, value_parser = whole)]
    pub max_iter: usize,
    /// Step length gamma in (0, 1].
    #[arg(long, default_value_t = 1.0, allow_hyphen_values = true)]
    pub gamma: f64,
    /// Reach angle goals literally instead of modulo 2π.
    #[arg(long)]
    pub lift_angles: bool,
    /// Refine the solution toward minimum control energy, keeping the goal.
    #[arg(long)]
    pub refine_energy: bool,
    /// Size of the perturbation applied to a singular initial control.
    #[arg(long, default_value_t = 0.5, allow_hyphen_values = true)]
    pub perturbation: f64,
    /// Relative and absolute tolerance of the integrator.
    #[arg(long, default_value_t = 1e-12, allow_hyphen_values = true)]
    pub rtol: f64,
    /// Initial control: `default` (straight line plus a loop), `zero`, or a control JSON file.
    #[arg(long, default_value = "default")]
    pub guess: String,
    /// Print one JSON object instead of a summary.
    #[arg(long)]
    pub json: bool,
    /// Write the planned trajectory (t, states, controls) as CSV.
    #[arg(long, value_name = "FILE.csv")]
    pub trajectory: Option<PathBuf>,
    /// Plot states and controls against time, goal marked, outside of bounds shaded (.svg or .png).
    #[arg(long, value_name = "FILE.svg")]
    pub plot: Option<PathBuf>,
    /// Number of trajectory samples.
    #[arg(long, default_value_t = 200, value_parser = whole)]
    pub samples: usize,
    /// Plan this many times and report the median wall time (for benchmarks;
    /// the closed-form perturbative Chaplygin plan is computed once).
    #[arg(long, default_value_t = 1, value_parser = whole)]
    pub repeat: usize,
    #[command(flatten)]
    pub limits: LimitArgs,
    #[command(flatten)]
    pub maneuver: ManeuverArgs,
    /// End-point map: auto (quadrature for a cascade system such as the SRC
    /// manipulator, collocation for other triangular fields such as the
    /// kinematic car, the integrator otherwise), integrator, quadrature, or
    /// collocation (Gauss–Legendre, any system).
    #[arg(long, value_enum, default_value = "auto")]
    pub endpoint: EndpointArg,
    /// Jacobian of the goal on the integrator: auto (the adjoint for goals
    /// with few outputs against many coefficients, such as the Chaplygin
    /// maneuvers), forward (sensitivities), or adjoint; with
    /// --refine-energy also the SQP's Hessians (the second-order adjoint,
    /// or with forward the second-order sensitivities).
    #[arg(long, value_enum, default_value = "auto")]
    pub jacobian: JacobianArg,
}

/// How the integrator computes the goal's Jacobian.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum JacobianArg {
    Auto,
    Forward,
    Adjoint,
}

/// How the planner computes the end point and its derivatives.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum EndpointArg {
    Auto,
    Integrator,
    Quadrature,
    Collocation,
}

#[derive(Debug, Args)]
pub struct SimulateArgs {
    #[command(flatten)]
    pub maneuver: ManeuverArgs,
    #[command(flatten)]
    pub model: ModelArgs,
    /// Start state, comma separated (default: the model's default task start).
    #[arg(long, allow_hyphen_values = true)]
    pub start: Option<String>,
    /// Control JSON file: a `control` object as printed by `plan --json`, or that whole output.
    #[arg(long, value_name = "FILE.json", conflicts_with = "coefficients")]
    pub control: Option<PathBuf>,
    /// Inline coefficients, inputs separated by ';', e.g. "0.3,0.2,-0.1,0.05,0;-0.4,0,0.25,0.1,-0.2".
    #[arg(long, allow_hyphen_values = true)]
    pub coefficients: Option<String>,
    /// Horizon T > 0 [s] (default: the control file's, else 1).
    #[arg(long, allow_hyphen_values = true)]
    pub horizon: Option<f64>,
    #[command(flatten)]
    pub basis: BasisArgs,
    /// Relative and absolute tolerance of the integrator.
    #[arg(long, default_value_t = 1e-12, allow_hyphen_values = true)]
    pub rtol: f64,
    /// Print one JSON object instead of a summary.
    #[arg(long)]
    pub json: bool,
    /// Write the trajectory (t, states, controls) as CSV.
    #[arg(long, value_name = "FILE.csv")]
    pub trajectory: Option<PathBuf>,
    /// Plot states and controls against time, outside of a model file's bounds shaded (.svg or .png).
    #[arg(long, value_name = "FILE.svg")]
    pub plot: Option<PathBuf>,
    /// Number of trajectory samples.
    #[arg(long, default_value_t = 200, value_parser = whole)]
    pub samples: usize,
}

/// A count or an index: a whole number ≥ 0, with a message that says so
/// (the command then checks its range, e.g. "must be at least 1").
fn whole(text: &str) -> Result<usize, String> {
    let t = text.trim();
    if let Ok(v) = t.parse::<usize>() {
        return Ok(v);
    }
    match t.parse::<f64>() {
        Ok(v) if v < 0.0 => Err(format!(
            "{t} is negative; give a whole number (0, 1, 2, ...)"
        )),
        Ok(v) if v.is_finite() && v.fract() == 0.0 => {
            Err(format!("{t} is too large; give a smaller whole number"))
        }
        Ok(_) => Err(format!("{t} is not a whole number; give 0, 1, 2, ...")),
        Err(_) => Err(format!(
            "'{t}' is not a number; give a whole number (0, 1, 2, ...)"
        )),
    }
}
