//! Control-affine models q' = f(q) + G(q) u read from TOML files.
//!
//! The expressions of a file are compiled into an instruction tape that is
//! evaluated with the same scalars as a compiled model (`f64`, `Dual64`,
//! nested duals for Lie brackets): Jacobians, brackets and planning work on
//! it unchanged.
//!
//! # Format
//!
//! ```toml
//! name = "unicycle"
//! description = "x' = v cos(theta), y' = v sin(theta), theta' = omega"
//!
//! [[state]]              # the state coordinates, in order
//! name = "x"
//! [[state]]
//! name = "y"
//! [[state]]
//! name = "theta"
//! angle = true           # optional (default false): defined modulo 2 pi
//!
//! [[input]]              # the inputs, in order
//! name = "v"
//! [[input]]
//! name = "omega"
//!
//! [params]               # optional: name = default value (--param name=value)
//! L = 1.0
//!
//! [expressions]          # optional: named intermediates, in order; each may
//! c = "cos(theta)"       # use states, params and the expressions above it
//!
//! [fields]
//! f = ["0", "0", "0"]    # optional drift, n entries (absent: driftless)
//! g = [["c", "0"], ["sin(theta)", "0"], ["0", "1"]]   # n rows of m entries G_ij
//!
//! [task]                 # optional default task
//! name = "sideways"      # optional
//! start = [0, 0, 0]
//! goal = [0, 1, 0]
//! horizon = 1.0          # optional, default 1
//! ```
//!
//! Instead of `[fields]`, a model may give **affine Pfaffian constraints**
//! A(q) q' = b(q) (seed 001, §2) and name the velocities that are the inputs;
//! the loader solves them for the other velocities (Cramer's rule, 1–3
//! constraints), exactly as (27) follows from (21), and reports an error where
//! the coefficient block of the other velocities is singular at the task start:
//!
//! ```toml
//! [constraints]
//! a = [["G", "H", "F"]]           # k rows of n coefficients of q'
//! b = ["p3"]                      # optional right-hand sides (absent: 0)
//! controls = ["theta1", "theta2"] # u_j = q'_(controls[j])
//! ```
//!
//! Entries of `f` and `g` are expression strings (plain numbers are accepted
//! too). Expressions know `+ - * / ^`, unary `-` and `+`, parentheses, the
//! functions `sin cos tan exp ln log sqrt abs sinh cosh tanh asin acos atan`
//! (`sin x` without parentheses applies to the next operand), the constant
//! `pi` and number literals such as `2`, `0.5`, `.5`, `1e-3`.
//!
//! Precedence, loosest first: `+ -`, then `* /` (both left-associative), then
//! a sign, then `^`, so `-x^2` is `-(x^2)` and `2^-x` is `2^(-x)`. Two rules
//! to know: `^` is left-associative, `a^b^c` = `(a^b)^c` (write `a^(b^c)`);
//! and the exponent of `^` is taken as a constant: an integer exponent uses
//! an exact integer power, others a real power, and a derivative with
//! respect to the exponent is not propagated (write `exp(b*ln(a))` for a
//! state-dependent exponent).
//!
//! # Design
//!
//! All expressions of a file are compiled once into one DAG (common
//! subexpressions shared across the named expressions, f and G) and, per
//! parameter set, into a flat instruction tape with the parameters folded
//! as constants ([`crate::expr`]); `fields::<S>` runs the tape for any AD
//! scalar `S`.

use std::collections::HashMap;
use std::fmt;
use std::path::Path;
use std::sync::Arc;

use nonholonomic::plan::{PathConstraint, Task};
use nonholonomic::system::{ControlAffine, Scalar};
use num_dual::{Dual64, HyperDual64};
use serde::Deserialize;
use thiserror::Error;

use crate::declared_limits::{DeclaredLimits, PathConstraintSpec};
pub use crate::expr::RESERVED;
use crate::expr::{ErrorKind, Program, Tape};

/// Errors in reading a model file.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum FileModelError {
    /// The file could not be read.
    #[error("cannot read model file '{origin}': {message}")]
    Io {
        /// The file.
        origin: String,
        /// Why.
        message: String,
    },
    /// The TOML is malformed or does not have the expected shape.
    #[error("{origin}:{line}:{column}: {message} (in: {text})")]
    Syntax {
        /// The file.
        origin: String,
        /// 1-based line of the error.
        line: usize,
        /// 1-based column of the error.
        column: usize,
        /// The TOML parser's message.
        message: String,
        /// The offending line of the file.
        text: String,
    },
    /// The content is well-formed TOML but not a valid model.
    #[error("{origin}: {message}")]
    Invalid {
        /// The file.
        origin: String,
        /// What is wrong and how to fix it.
        message: String,
    },
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct StateSpec {
    name: String,
    #[serde(default)]
    angle: bool,
    /// Optional documentation (not used by the model).
    #[serde(default)]
    #[allow(dead_code)]
    unit: Option<String>,
    #[serde(default)]
    #[allow(dead_code)]
    description: Option<String>,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct InputSpec {
    name: String,
    /// Optional documentation (not used by the model).
    #[serde(default)]
    #[allow(dead_code)]
    unit: Option<String>,
    #[serde(default)]
    #[allow(dead_code)]
    description: Option<String>,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(untagged)]
enum Entry {
    Text(String),
    Number(f64),
}

impl Entry {
    fn text(&self) -> String {
        match self {
            Entry::Text(t) => t.clone(),
            // `{:?}` keeps a decimal point or exponent, which the literal matcher reads.
            Entry::Number(v) => format!("({v:?})"),
        }
    }
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct FieldsSpec {
    f: Option<Vec<Entry>>,
    g: Vec<Vec<Entry>>,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct TaskSpec {
    name: Option<String>,
    start: Vec<f64>,
    goal: Vec<f64>,
    horizon: Option<f64>,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct Spec {
    name: String,
    #[serde(default)]
    description: String,
    state: Vec<StateSpec>,
    input: Vec<InputSpec>,
    #[serde(default)]
    params: toml::Table,
    #[serde(default)]
    expressions: toml::Table,
    fields: Option<FieldsSpec>,
    constraints: Option<ConstraintsSpec>,
    task: Option<TaskSpec>,
    /// Plan limits (issue 13): `name = [lo, hi]` on states and inputs.
    #[serde(default)]
    bounds: toml::Table,
    /// Plan limits (issue 13): path constraints `expr >= 0`.
    #[serde(default)]
    constraint: Vec<PathConstraintSpec>,
}

/// Affine Pfaffian constraints A(q) q' = b(q) with named control velocities.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct ConstraintsSpec {
    /// k rows of n coefficients (one per state velocity).
    a: Vec<Vec<Entry>>,
    /// k right-hand sides (absent: zero).
    b: Option<Vec<Entry>>,
    /// The states whose velocities are the inputs, in input order.
    controls: Vec<String>,
}

/// Name of the named expression holding det of the constraint block.
pub const CONSTRAINT_DET: &str = "constraint_det";

/// The determinant of a k × k matrix of expression strings (Laplace expansion, k ≤ 3).
fn det_text(m: &[Vec<String>]) -> String {
    match m.len() {
        1 => format!("({})", m[0][0]),
        2 => format!(
            "(({})*({}) - ({})*({}))",
            m[0][0], m[1][1], m[0][1], m[1][0]
        ),
        _ => {
            let minor = |c: usize| -> Vec<Vec<String>> {
                m[1..]
                    .iter()
                    .map(|row| {
                        row.iter()
                            .enumerate()
                            .filter(|(j, _)| *j != c)
                            .map(|(_, e)| e.clone())
                            .collect()
                    })
                    .collect()
            };
            let terms: Vec<String> = (0..m.len())
                .map(|c| {
                    format!(
                        "{}({})*{}",
                        if c % 2 == 0 { "+" } else { "-" },
                        m[0][c],
                        det_text(&minor(c))
                    )
                })
                .collect();
            format!("(0{})", terms.join(""))
        }
    }
}

/// Solve the constraints for the non-control velocities by Cramer's rule:
/// with r the other states, q'_r = A_r⁻¹ b − A_r⁻¹ A_c u, so f_r = A_r⁻¹ b,
/// g_r = −A_r⁻¹ A_c, and f_c = 0, g_c = I. This is how (27) follows from (21).
fn pfaffian_to_fields(
    c: &ConstraintsSpec,
    states: &[StateSpec],
    m: usize,
) -> Result<(FieldsSpec, String), String> {
    let n = states.len();
    let k = c.a.len();
    if c.controls.len() != m {
        return Err(format!(
            "constraints.controls names {} velocities but the model has {m} inputs",
            c.controls.len()
        ));
    }
    let mut ctrl = Vec::with_capacity(m);
    for name in &c.controls {
        let Some(i) = states.iter().position(|s| &s.name == name) else {
            let known: Vec<&str> = states.iter().map(|s| s.name.as_str()).collect();
            return Err(format!(
                "constraints.controls: '{name}' is not a state; states: {}",
                known.join(", ")
            ));
        };
        if ctrl.contains(&i) {
            return Err(format!("constraints.controls names '{name}' twice"));
        }
        ctrl.push(i);
    }
    if k + m != n {
        return Err(format!(
            "{k} constraint(s) and {m} control velocities do not determine the {n} velocities: need {} constraint rows",
            n - m
        ));
    }
    if !(1..=3).contains(&k) {
        return Err(format!("{k} constraints: between 1 and 3 are supported"));
    }
    for (i, row) in c.a.iter().enumerate() {
        if row.len() != n {
            return Err(format!(
                "constraints.a row {i} has {} entries but the model has {n} states",
                row.len()
            ));
        }
    }
    let b: Vec<String> = match &c.b {
        Some(b) if b.len() != k => {
            return Err(format!(
                "constraints.b has {} entries but there are {k} constraints",
                b.len()
            ));
        }
        Some(b) => b.iter().map(Entry::text).collect(),
        None => vec!["0".to_string(); k],
    };
    let rest: Vec<usize> = (0..n).filter(|i| !ctrl.contains(i)).collect();
    let a: Vec<Vec<String>> =
        c.a.iter()
            .map(|row| row.iter().map(Entry::text).collect())
            .collect();
    let block: Vec<Vec<String>> = a
        .iter()
        .map(|row| rest.iter().map(|&j| row[j].clone()).collect())
        .collect();
    let det = det_text(&block);
    // x_i = det(block with column i replaced by v) / det.
    let cramer = |v: &[String], i: usize| -> String {
        let replaced: Vec<Vec<String>> = block
            .iter()
            .zip(v)
            .map(|(row, vi)| {
                row.iter()
                    .enumerate()
                    .map(|(j, e)| if j == i { vi.clone() } else { e.clone() })
                    .collect()
            })
            .collect();
        format!("{}/{CONSTRAINT_DET}", det_text(&replaced))
    };
    let mut f = vec![Entry::Text("0".into()); n];
    let mut g = vec![vec![Entry::Text("0".into()); m]; n];
    for (j, &cj) in ctrl.iter().enumerate() {
        g[cj][j] = Entry::Text("1".into());
    }
    for (i, &ri) in rest.iter().enumerate() {
        f[ri] = Entry::Text(cramer(&b, i));
        for (j, &cj) in ctrl.iter().enumerate() {
            let col: Vec<String> = a.iter().map(|row| row[cj].clone()).collect();
            g[ri][j] = Entry::Text(format!("-({})", cramer(&col, i)));
        }
    }
    let f = if c.b.is_some() { Some(f) } else { None };
    Ok((FieldsSpec { f, g }, det))
}

/// A control-affine model defined by a TOML file (see the [module](self) docs).
#[derive(Clone)]
pub struct FileModel {
    name: String,
    description: String,
    origin: String,
    states: Vec<String>,
    angles: Vec<bool>,
    inputs: Vec<String>,
    param_names: Vec<String>,
    params: Vec<f64>,
    /// The texts of the named expressions, then f (n entries, if any), then
    /// G (n·m, row-major).
    texts: Arc<Vec<String>>,
    /// The same expressions compiled into one DAG.
    program: Arc<Program>,
    n_named: usize,
    expr_names: Vec<String>,
    has_drift: bool,
    /// Which states f and G read.
    depends: Vec<bool>,
    /// Whether f vanishes (derived from the current parameters).
    driftless: bool,
    /// The coordinate each input drives directly (derived from the current parameters).
    direct: Vec<Option<usize>>,
    /// Every expression at the current parameters (for checks).
    all: Arc<Tape>,
    /// f (if any) and G at the current parameters (for [`ControlAffine::fields`]).
    fields: Arc<Tape>,
    task: Option<Task>,
    /// The plan limits of `[bounds]` and `[[constraint]]` (issue 13).
    limits: DeclaredLimits,
}

impl PartialEq for FileModel {
    fn eq(&self, other: &Self) -> bool {
        self.name == other.name
            && self.states == other.states
            && self.angles == other.angles
            && self.inputs == other.inputs
            && self.param_names == other.param_names
            && self.params == other.params
            && self.expr_names == other.expr_names
            && self.texts == other.texts
            && self.has_drift == other.has_drift
    }
}

impl fmt::Debug for FileModel {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("FileModel")
            .field("name", &self.name)
            .field("origin", &self.origin)
            .field("states", &self.states)
            .field("inputs", &self.inputs)
            .field(
                "params",
                &self
                    .param_names
                    .iter()
                    .zip(&self.params)
                    .collect::<Vec<_>>(),
            )
            .finish_non_exhaustive()
    }
}

/// Whether `name` can be used as a variable of an expression.
fn valid_name(name: &str) -> bool {
    let mut chars = name.chars();
    chars
        .next()
        .is_some_and(|c| c.is_ascii_alphabetic() || c == '_')
        && chars.all(|c| c.is_ascii_alphanumeric() || c == '_')
}

/// Largest model file accepted (bytes).
pub const MAX_FILE_BYTES: usize = 1 << 20;
/// Deepest parenthesis nesting accepted in an expression.
pub const MAX_NESTING: usize = 64;

/// Bounds on the input so that no file can make the loader recurse or
/// allocate without limit.
fn check_limits(text: &str, origin: &str) -> Result<(), FileModelError> {
    let invalid = |message: String| FileModelError::Invalid {
        origin: origin.to_string(),
        message,
    };
    if text.len() > MAX_FILE_BYTES {
        return Err(invalid(format!(
            "the file has {} bytes; model files are limited to {MAX_FILE_BYTES}",
            text.len()
        )));
    }
    let (mut depth, mut max, mut line) = (0usize, 0usize, 1usize);
    let mut worst_line = 1;
    for ch in text.chars() {
        match ch {
            '(' => {
                depth += 1;
                if depth > max {
                    max = depth;
                    worst_line = line;
                }
            }
            ')' => depth = depth.saturating_sub(1),
            '\n' => line += 1,
            _ => {}
        }
    }
    if max > MAX_NESTING {
        return Err(invalid(format!(
            "line {worst_line}: parentheses nested {max} deep; expressions are limited to {MAX_NESTING} levels"
        )));
    }
    Ok(())
}

impl FileModel {
    /// Read the model file at `path`.
    pub fn load(path: impl AsRef<Path>) -> Result<FileModel, FileModelError> {
        let path = path.as_ref();
        let origin = path.display().to_string();
        let text = crate::read_limited::read_text(path, MAX_FILE_BYTES).map_err(|message| {
            FileModelError::Io {
                origin: origin.clone(),
                message,
            }
        })?;
        Self::from_str(&text, &origin)
    }

    /// Parse a model from TOML `text`; `origin` names it in error messages.
    pub fn from_str(text: &str, origin: &str) -> Result<FileModel, FileModelError> {
        check_limits(text, origin)?;
        let spec: Spec = toml::from_str(text).map_err(|e| {
            let (line, column) = e.span().map_or((1, 1), |span| {
                crate::toml_error::line_column(text, span.start)
            });
            FileModelError::Syntax {
                origin: origin.to_string(),
                line,
                column,
                message: e.message().trim().to_string(),
                text: text
                    .lines()
                    .nth(line.saturating_sub(1))
                    .unwrap_or("")
                    .trim()
                    .chars()
                    .take(120)
                    .collect(),
            }
        })?;
        Self::from_spec(spec, origin)
    }

    fn from_spec(spec: Spec, origin: &str) -> Result<FileModel, FileModelError> {
        let invalid = |message: String| FileModelError::Invalid {
            origin: origin.to_string(),
            message,
        };
        let mut spec = spec;
        match (&spec.fields, &spec.constraints) {
            (Some(_), None) => {}
            (None, Some(c)) => {
                let (fields, det) =
                    pfaffian_to_fields(c, &spec.state, spec.input.len()).map_err(&invalid)?;
                spec.fields = Some(fields);
                spec.expressions
                    .insert(CONSTRAINT_DET.to_string(), toml::Value::String(det));
            }
            (Some(_), Some(_)) => {
                return Err(invalid(
                    "give either [fields] or [constraints], not both".into(),
                ));
            }
            (None, None) => {
                return Err(invalid(
                    "missing [fields] (drift f and input fields g) or [constraints] (A q' = b with the control velocities)".into(),
                ));
            }
        };
        let fields_spec = spec
            .fields
            .clone()
            .unwrap_or(FieldsSpec { f: None, g: vec![] });
        let n = spec.state.len();
        let m = spec.input.len();
        if n == 0 {
            return Err(invalid("the model has no [[state]] entries".into()));
        }
        if m == 0 {
            return Err(invalid("the model has no [[input]] entries".into()));
        }
        // Names: states, params, expressions share one namespace; inputs must
        // be distinct among themselves and from it.
        let mut seen: HashMap<String, &str> = HashMap::new();
        let mut declare = |name: &str, what: &'static str| -> Result<(), FileModelError> {
            if !valid_name(name) {
                return Err(invalid(format!(
                    "{what} name '{name}' is not a valid identifier (letters, digits, '_', not starting with a digit)"
                )));
            }
            if RESERVED.contains(&name) {
                return Err(invalid(format!(
                    "{what} name '{name}' is reserved for a function or constant ({})",
                    RESERVED.join(", ")
                )));
            }
            if let Some(prev) = seen.insert(name.to_string(), what) {
                return Err(invalid(format!(
                    "duplicate name '{name}': used for a {prev} and a {what}"
                )));
            }
            Ok(())
        };
        for s in &spec.state {
            declare(&s.name, "state")?;
        }
        let mut param_names = Vec::new();
        let mut params = Vec::new();
        for (k, v) in &spec.params {
            declare(k, "parameter")?;
            let value = match v {
                toml::Value::Float(x) => *x,
                toml::Value::Integer(i) => *i as f64,
                other => {
                    return Err(invalid(format!(
                        "parameter '{k}' must be a number, not {}",
                        other.type_str()
                    )));
                }
            };
            if !value.is_finite() {
                return Err(invalid(format!(
                    "parameter '{k}' = {value} is not finite; give a finite number"
                )));
            }
            param_names.push(k.clone());
            params.push(value);
        }
        for s in &spec.input {
            declare(&s.name, "input")?;
        }
        let mut compiler = Compiler::new(
            spec.state.iter().map(|s| s.name.as_str()),
            &param_names,
            spec.input.iter().map(|s| s.name.clone()).collect(),
            origin,
        );
        let mut named = Vec::new();
        for (k, v) in &spec.expressions {
            declare(k, "expression")?;
            let toml::Value::String(text) = v else {
                return Err(invalid(format!(
                    "expression '{k}' must be a string, not {}",
                    v.type_str()
                )));
            };
            compiler.add(text, &format!("expression '{k}'"), Some(k))?;
            named.push(k.clone());
        }
        let n_named = named.len();
        let has_drift = fields_spec.f.is_some();
        if let Some(f) = &fields_spec.f {
            if f.len() != n {
                return Err(invalid(format!(
                    "fields.f has {} entries but the model has {n} states ({})",
                    f.len(),
                    compiler.known[..n].join(", ")
                )));
            }
            for (i, e) in f.iter().enumerate() {
                compiler.add(&e.text(), &format!("fields.f[{i}]"), None)?;
            }
        }
        let g = &fields_spec.g;
        if g.len() != n {
            return Err(invalid(format!(
                "fields.g has {} rows but the model has {n} states; give one row per state",
                g.len()
            )));
        }
        for (i, row) in g.iter().enumerate() {
            if row.len() != m {
                return Err(invalid(format!(
                    "fields.g row {i} (state '{}') has {} entries but the model has {m} inputs",
                    spec.state[i].name,
                    row.len()
                )));
            }
            for (j, e) in row.iter().enumerate() {
                compiler.add(&e.text(), &format!("fields.g[{i}][{j}]"), None)?;
            }
        }
        let Compiler {
            mut program, texts, ..
        } = compiler;
        program.freeze();
        // Which states the fields depend on, through the expressions.
        let depends = program.reads(n_named..program.len());
        let names: Vec<&str> = spec
            .state
            .iter()
            .map(|s| s.name.as_str())
            .chain(spec.input.iter().map(|s| s.name.as_str()))
            .collect();
        let limits = DeclaredLimits::parse(
            &spec.bounds,
            &spec.constraint,
            &names,
            |message| FileModelError::Invalid {
                origin: origin.to_string(),
                message,
            },
            |expr, what| {
                // Checked here (parse, names); compiled per parameter set by
                // `FileModel::state_expression`.
                let mut compiler = Compiler::new(
                    spec.state.iter().map(|s| s.name.as_str()),
                    &param_names,
                    spec.input.iter().map(|s| s.name.clone()).collect(),
                    origin,
                );
                compiler.add(expr, what, None).map(|_| ())
            },
        )?;
        let task = match spec.task {
            None => None,
            Some(t) => {
                for (what, v) in [("start", &t.start), ("goal", &t.goal)] {
                    if v.len() != n {
                        return Err(invalid(format!(
                            "task.{what} has {} entries but the model has {n} states",
                            v.len()
                        )));
                    }
                    if v.iter().any(|x| !x.is_finite()) {
                        return Err(invalid(format!("task.{what} has a non-finite entry")));
                    }
                }
                let horizon = t.horizon.unwrap_or(1.0);
                if !(horizon.is_finite() && horizon > 0.0) {
                    return Err(invalid(format!(
                        "task.horizon = {horizon} must be a finite number > 0"
                    )));
                }
                Some(Task {
                    name: t.name.unwrap_or_else(|| format!("{}-default", spec.name)),
                    start: t.start,
                    goal: t.goal,
                    horizon,
                })
            }
        };
        let mut model = FileModel {
            name: spec.name,
            description: spec.description,
            origin: origin.to_string(),
            states: spec.state.iter().map(|s| s.name.clone()).collect(),
            angles: spec.state.iter().map(|s| s.angle).collect(),
            inputs: spec.input.iter().map(|s| s.name.clone()).collect(),
            param_names,
            params,
            texts: Arc::new(texts),
            program: Arc::new(program),
            n_named,
            expr_names: named,
            has_drift,
            depends,
            driftless: false,
            direct: vec![None; m],
            all: Arc::default(),
            fields: Arc::default(),
            task,
            limits,
        };
        model.derive_flags();
        model.check_finite_at_start()?;
        Ok(model)
    }

    /// Check the constraint block is solvable at the task start (if there is
    /// a task and constraints).
    fn check_finite_at_start(&self) -> Result<(), FileModelError> {
        let Some(task) = &self.task else {
            return Ok(());
        };
        let values = self.values::<f64>(&task.start);
        if let Some(k) = self.expr_names.iter().position(|e| e == CONSTRAINT_DET)
            && (values[k].abs() <= 1e-12 || !values[k].is_finite())
        {
            return Err(FileModelError::Invalid {
                origin: self.origin.clone(),
                message: format!(
                    "the constraints cannot be solved for the non-control velocities at the task start {:?}: \
                     their coefficient block is singular (det = {:e}); name other velocities in constraints.controls",
                    task.start, values[k]
                ),
            });
        }
        // Finite values are checked where the model is used (the facade's
        // start or point, [`FileModel::check_defined_at`]), not here: a start
        // elsewhere may be regular.
        Ok(())
    }

    /// Check every expression is finite at `q`, naming the first that is not
    /// (`fields.g[1][0] = "sqrt(x - 1)" evaluates to NaN at [0.0, 0.0]`).
    pub fn check_defined_at(&self, q: &[f64]) -> Result<(), FileModelError> {
        let values = self.values::<f64>(q);
        let n_f = if self.has_drift { self.nx() } else { 0 };
        for (k, v) in values.iter().enumerate() {
            if !v.is_finite() {
                let what = if k < self.n_named {
                    format!(
                        "expression '{}'",
                        self.expr_names.get(k).map_or("?", |s| s.as_str())
                    )
                } else if k < self.n_named + n_f {
                    format!("fields.f[{}]", k - self.n_named)
                } else {
                    let e = k - self.n_named - n_f;
                    format!("fields.g[{}][{}]", e / self.nu(), e % self.nu())
                };
                return Err(FileModelError::Invalid {
                    origin: self.origin.clone(),
                    message: format!("{what} = \"{}\" evaluates to {v} at {q:?}", self.texts[k]),
                });
            }
        }
        Ok(())
    }

    /// Derive [`ControlAffine::is_driftless`] and [`ControlAffine::direct_input`]
    /// from the expressions at the current parameter values: the drift is
    /// taken as absent when every entry of f is exactly 0 at a few sample
    /// points, and input j drives coordinate k directly when row k of G is the
    /// constant unit vector e_j and f_k is the constant 0.
    fn derive_flags(&mut self) {
        let (n, m) = (self.nx(), self.nu());
        let total = self.program.len();
        let mut tapes = self
            .program
            .tapes(&self.params, &[0..total, self.n_named..total]);
        self.fields = Arc::new(tapes.pop().unwrap_or_default());
        self.all = Arc::new(tapes.pop().unwrap_or_default());
        let n_f = if self.has_drift { n } else { 0 };
        let mut points: Vec<Vec<f64>> = vec![
            vec![0.0; n],
            (0..n).map(|i| 0.3 + 0.7 * i as f64).collect(),
            (0..n).map(|i| -1.1 + 0.37 * i as f64).collect(),
        ];
        if let Some(t) = &self.task {
            points.push(t.start.clone());
        }
        let tape = &self.fields;
        let mut slots = Vec::new();
        self.driftless = !self.has_drift
            || points.iter().all(|q| {
                tape.eval(q, &mut slots);
                (0..n).all(|k| tape.output(&slots, k) == 0.0)
            });
        // A constant entry is a folded one: no algebraic simplification
        // happens, so an entry that reads a state is never constant.
        let is = |k: usize, v: f64| tape.constant(k) == Some(v);
        self.direct = (0..m)
            .map(|j| {
                (0..n).find(|&k| {
                    (n_f == 0 || is(k, 0.0))
                        && (0..m).all(|l| is(n_f + k * m + l, if l == j { 1.0 } else { 0.0 }))
                })
            })
            .collect();
    }

    /// The model with parameter `overrides` applied (`name=value`).
    pub fn with_params(&self, overrides: &[(String, f64)]) -> Result<FileModel, FileModelError> {
        let mut out = self.clone();
        for (k, v) in overrides {
            let Some(idx) = self.param_names.iter().position(|p| p == k) else {
                return Err(FileModelError::Invalid {
                    origin: self.origin.clone(),
                    message: format!(
                        "model '{}' has no parameter '{k}'; its parameters are: {}",
                        self.name,
                        if self.param_names.is_empty() {
                            "(none)".to_string()
                        } else {
                            self.param_names.join(", ")
                        }
                    ),
                });
            };
            if !v.is_finite() {
                return Err(FileModelError::Invalid {
                    origin: self.origin.clone(),
                    message: format!("parameter '{k}' = {v} is invalid: give a finite number"),
                });
            }
            out.params[idx] = *v;
        }
        out.derive_flags();
        out.check_finite_at_start()?;
        Ok(out)
    }

    /// The model's name (the file's `name`).
    pub fn name(&self) -> &str {
        &self.name
    }
    /// The model's description.
    pub fn description(&self) -> &str {
        &self.description
    }
    /// Where the model was read from.
    pub fn origin(&self) -> &str {
        &self.origin
    }
    /// The parameters with their current values.
    pub fn params(&self) -> Vec<(String, f64)> {
        self.param_names
            .iter()
            .cloned()
            .zip(self.params.iter().copied())
            .collect()
    }
    /// The default task of the file's `[task]` table.
    pub fn task(&self) -> Option<&Task> {
        self.task.as_ref()
    }
    /// Names of the named expressions, in order.
    pub fn expression_names(&self) -> Vec<String> {
        self.expr_names.clone()
    }

    /// Number of instructions of the tape that evaluates f and G (linear in
    /// the size of the expressions; common subexpressions count once).
    pub fn instruction_count(&self) -> usize {
        self.fields.len()
    }

    /// The values of all expressions (named, then f, then G) at `q`.
    fn values<S: Scalar>(&self, q: &[S]) -> Vec<S> {
        let mut slots = Vec::new();
        self.all.eval(q, &mut slots);
        (0..self.all.n_outputs())
            .map(|k| self.all.output(&slots, k))
            .collect()
    }
}

/// Compiles the expressions of a file in order, with the names in scope.
struct Compiler<'a> {
    program: Program,
    /// Name → node: states, parameters, then the named expressions so far.
    scope: HashMap<String, u32>,
    /// The same names in order (for messages).
    known: Vec<String>,
    inputs: Vec<String>,
    texts: Vec<String>,
    origin: &'a str,
}

/// How many names a message lists before "and N more".
const LISTED: usize = 24;

impl<'a> Compiler<'a> {
    fn new<'n>(
        states: impl Iterator<Item = &'n str>,
        params: &[String],
        inputs: Vec<String>,
        origin: &'a str,
    ) -> Self {
        let known: Vec<String> = states
            .map(str::to_string)
            .chain(params.iter().cloned())
            .collect();
        let n = known.len() - params.len();
        let program = Program::new(n, params.len());
        let scope = known
            .iter()
            .enumerate()
            .map(|(i, name)| {
                let node = if i < n {
                    program.state(i)
                } else {
                    program.param(i - n)
                };
                (name.clone(), node)
            })
            .collect();
        Compiler {
            program,
            scope,
            known,
            inputs,
            texts: Vec::new(),
            origin,
        }
    }

    /// Compile `text` (named `what` in messages); a named expression enters
    /// the scope as `name`.
    fn add(&mut self, text: &str, what: &str, name: Option<&str>) -> Result<(), FileModelError> {
        let scope = &self.scope;
        let node = self
            .program
            .add(text, |v| scope.get(v).copied())
            .map_err(|e| FileModelError::Invalid {
                origin: self.origin.to_string(),
                message: match &e.kind {
                    ErrorKind::UnknownName(v) => format!(
                        "{what} = \"{}\" uses unknown symbol '{v}' (column {}); known symbols here: {}{}; functions: {}",
                        excerpt(text, e.column),
                        e.column,
                        listing(&self.known),
                        if self.inputs.iter().any(|u| u == v) {
                            format!(
                                "; '{v}' is an input, and inputs ({}) are not variables: G multiplies them",
                                self.inputs.join(", ")
                            )
                        } else {
                            String::new()
                        },
                        RESERVED.join(", ")
                    ),
                    _ => format!(
                        "{what} = \"{}\" does not parse: {e}",
                        excerpt(text, e.column)
                    ),
                },
            })?;
        if let Some(name) = name {
            self.scope.insert(name.to_string(), node);
            self.known.push(name.to_string());
        }
        self.texts.push(text.to_string());
        Ok(())
    }
}

/// `names` joined, at most [`LISTED`] of them.
fn listing(names: &[String]) -> String {
    if names.is_empty() {
        return "(none)".to_string();
    }
    let shown = names[..names.len().min(LISTED)].join(", ");
    match names.len().checked_sub(LISTED) {
        Some(more) if more > 0 => format!("{shown}, ... and {more} more"),
        _ => shown,
    }
}

/// `text` on one line (control characters escaped); a long text is cut to
/// the part around 1-based character `column`.
fn excerpt(text: &str, column: usize) -> String {
    const HALF: usize = 40;
    let chars: Vec<char> = text.chars().collect();
    let (from, to) = if chars.len() <= 2 * HALF + 20 {
        (0, chars.len())
    } else {
        let c = column.saturating_sub(1).min(chars.len());
        (c.saturating_sub(HALF), (c + HALF).min(chars.len()))
    };
    let mut out = String::new();
    if from > 0 {
        out.push_str("...");
    }
    for ch in &chars[from..to] {
        if ch.is_control() {
            out.extend(ch.escape_default());
        } else {
            out.push(*ch);
        }
    }
    if to < chars.len() {
        out.push_str("...");
    }
    out
}

impl ControlAffine for FileModel {
    fn nx(&self) -> usize {
        self.states.len()
    }
    fn nu(&self) -> usize {
        self.inputs.len()
    }
    fn fields<S: Scalar>(&self, q: &[S], f: &mut [S], g: &mut [S]) {
        let tape = &self.fields;
        let write = |slots: &[S], f: &mut [S], g: &mut [S]| {
            let n_f = if self.has_drift { f.len() } else { 0 };
            for (k, fk) in f.iter_mut().enumerate().take(n_f) {
                *fk = tape.output(slots, k);
            }
            for (k, gk) in g.iter_mut().enumerate() {
                *gk = tape.output(slots, n_f + k);
            }
        };
        if !self.has_drift {
            f.iter_mut().for_each(|v| *v = S::from(0.0));
        }
        // Small tapes of small scalars run on the stack.
        let small = std::mem::size_of::<S>() <= 64;
        let len = tape.n_slots();
        if small && len <= 16 {
            let mut slots = [S::from(0.0); 16];
            tape.eval_into(q, &mut slots);
            write(&slots, f, g);
        } else if small && len <= 64 {
            let mut slots = [S::from(0.0); 64];
            tape.eval_into(q, &mut slots);
            write(&slots, f, g);
        } else {
            let mut slots = Vec::new();
            tape.eval(q, &mut slots);
            write(&slots, f, g);
        }
    }
    fn is_angle(&self, i: usize) -> bool {
        self.angles.get(i).copied().unwrap_or(false)
    }
    fn is_driftless(&self) -> bool {
        self.driftless
    }
    fn state_names(&self) -> Vec<String> {
        self.states.clone()
    }
    fn input_names(&self) -> Vec<String> {
        self.inputs.clone()
    }
    fn depends_on(&self, i: usize) -> bool {
        self.depends.get(i).copied().unwrap_or(true)
    }
    fn direct_input(&self, j: usize) -> Option<usize> {
        self.direct.get(j).copied().flatten()
    }
}

// ---------------------------------------------------------------------------
// Plan limits (issue 13): `[bounds]`, `[[constraint]]` and path-constraint
// expressions h(q) ≥ 0 on the file model's expression machinery.
// ---------------------------------------------------------------------------

impl FileModel {
    /// The `[bounds]` of the file: (state or input name, lower, upper).
    pub fn bounds(&self) -> &[(String, Option<f64>, Option<f64>)] {
        &self.limits.bounds
    }

    /// The `[[constraint]]` tables of the file: (name, expression h with
    /// h(q) ≥ 0).
    pub fn path_constraints(&self) -> &[(String, String)] {
        &self.limits.constraints
    }

    /// A path constraint over this model's states with its params at their
    /// current values.
    pub fn state_expression(&self, text: &str) -> Result<StateExpression, String> {
        let consts: Vec<(String, f64)> = self
            .param_names
            .iter()
            .cloned()
            .zip(self.params.iter().copied())
            .collect();
        StateExpression::new(text, &self.states, &consts)
    }
}

/// An expression h(q) over named states (and named constants) in the
/// model-file language, as a [`PathConstraint`]: compiled once into a tape
/// (constants folded), h(q) by `f64`, ∇h(q) exactly by forward-mode AD (one
/// `Dual64` pass per state it reads), ∇²h(q) by hyper-duals.
#[derive(Clone)]
pub struct StateExpression {
    text: String,
    n: usize,
    /// The states the expression reads.
    reads: Vec<usize>,
    tape: Arc<Tape>,
}

impl fmt::Debug for StateExpression {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "StateExpression({})", self.text)
    }
}

impl StateExpression {
    /// Parse `text` over `states` and `constants`; the error is one line
    /// (where it does not parse, or an unknown symbol with the known ones).
    pub fn new(text: &str, states: &[String], constants: &[(String, f64)]) -> Result<Self, String> {
        let names: Vec<String> = constants.iter().map(|(n, _)| n.clone()).collect();
        let values: Vec<f64> = constants.iter().map(|(_, v)| *v).collect();
        let mut compiler = Compiler::new(states.iter().map(String::as_str), &names, Vec::new(), "");
        compiler
            .add(text, "constraint", None)
            .map_err(|e| match e {
                FileModelError::Invalid { message, .. } => message,
                other => other.to_string(),
            })?;
        let Compiler { mut program, .. } = compiler;
        program.freeze();
        let reads = program
            .reads(0..1)
            .iter()
            .enumerate()
            .filter_map(|(i, r)| r.then_some(i))
            .collect();
        let one = std::slice::from_ref(&(0..1));
        let tape = program
            .tapes(&values, one)
            .pop()
            .ok_or_else(|| format!("constraint \"{text}\" compiled to nothing"))?;
        Ok(Self {
            text: text.to_string(),
            n: states.len(),
            reads,
            tape: Arc::new(tape),
        })
    }

    /// The expression's text.
    pub fn text(&self) -> &str {
        &self.text
    }

    fn eval<S: Scalar>(&self, q: &[S]) -> S {
        let mut slots = Vec::new();
        self.tape.eval(q, &mut slots);
        self.tape.output(&slots, 0)
    }
}

impl PathConstraint for StateExpression {
    fn value(&self, q: &[f64]) -> f64 {
        self.eval(&q[..self.n])
    }

    fn value_gradient(&self, q: &[f64], grad: &mut [f64]) -> f64 {
        grad.fill(0.0);
        if self.reads.is_empty() {
            return self.value(q);
        }
        let mut qd: Vec<Dual64> = q[..self.n].iter().map(|&v| Dual64::from(v)).collect();
        let mut value = f64::NAN;
        for &i in &self.reads {
            qd[i] = Dual64::new(q[i], 1.0);
            let v = self.eval(&qd);
            qd[i] = Dual64::from(q[i]);
            value = v.re;
            grad[i] = v.eps;
        }
        value
    }

    /// Exact: one hyper-dual pass per pair of states the expression reads.
    fn hessian(&self, q: &[f64]) -> nalgebra::DMatrix<f64> {
        let n = q.len();
        let mut h = nalgebra::DMatrix::zeros(n, n);
        let mut qh: Vec<HyperDual64> = q[..self.n].iter().map(|&v| HyperDual64::from(v)).collect();
        for (a, &k) in self.reads.iter().enumerate() {
            for &l in &self.reads[a..] {
                qh[k].eps1 = 1.0;
                qh[l].eps2 = 1.0;
                let v = self.eval(&qh);
                qh[k].eps1 = 0.0;
                qh[l].eps2 = 0.0;
                h[(k, l)] = v.eps1eps2;
                h[(l, k)] = v.eps1eps2;
            }
        }
        h
    }

    fn reads(&self) -> Option<Vec<usize>> {
        Some(self.reads.clone())
    }
}
