//! Control-affine models q' = f(q) + G(q) u read from TOML files.
//!
//! The expressions of a file are parsed with [`exmex`] into a value type
//! [`Ad`] that wraps the AD scalar, so that a file model is evaluated with the
//! same scalars as a compiled one (`f64`, `Dual64`, nested duals for Lie
//! brackets): Jacobians, brackets and planning work on it unchanged.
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
//! too). Expressions know `+ - * / ^`, unary `-`, parentheses, the functions
//! `sin cos tan exp ln log sqrt abs sinh cosh tanh asin acos atan`, the
//! constant `pi` and number literals such as `2`, `0.5`, `1e-3`.
//!
//! Two caveats of the expression syntax (inherited from exmex): unary minus
//! binds tighter than `^`, so `-x^2` is `(-x)^2` (write `-(x^2)`); and the
//! exponent of `^` is taken as a constant: an integer exponent uses `powi`,
//! others `powf`, and a derivative with respect to the exponent is not
//! propagated (write `exp(b*ln(a))` for a state-dependent exponent).
//!
//! # Design
//!
//! exmex parses a text into a `FlatEx<T, _>` for one value type `T`; the
//! literals and operators are typed at parse time. `fields::<S>` is generic
//! over the scalar `S`, so each expression is parsed once per scalar type on
//! first use and cached in a map keyed by `TypeId::of::<S>()` (the texts were
//! validated once at load with `f64`).

use std::any::{Any, TypeId};
use std::collections::HashMap;
use std::fmt;
use std::marker::PhantomData;
use std::path::Path;
use std::str::FromStr;
use std::sync::{Arc, LazyLock, OnceLock, RwLock};

use exmex::prelude::*;
use exmex::{BinOp, MakeOperators, MatchLiteral, Operator};
use nonholonomic::plan::{PathConstraint, Task};
use nonholonomic::system::{ControlAffine, Scalar};
use num_dual::Dual64;
use serde::Deserialize;
use thiserror::Error;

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

/// A scalar of the AD type `S` as an exmex value.
#[derive(Clone, Copy, Debug)]
pub struct Ad<S>(pub S);

impl<S: Scalar> Default for Ad<S> {
    fn default() -> Self {
        Ad(S::from(0.0))
    }
}

impl<S: Scalar> FromStr for Ad<S> {
    type Err = std::num::ParseFloatError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        s.parse::<f64>().map(|v| Ad(S::from(v)))
    }
}

/// The operators of model expressions over [`Ad<S>`].
pub struct AdOps<S>(PhantomData<S>);

impl<S> Clone for AdOps<S> {
    fn clone(&self) -> Self {
        AdOps(PhantomData)
    }
}

impl<S> fmt::Debug for AdOps<S> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("AdOps")
    }
}

/// `a^b` with `b` taken as a constant: `powi` for integer `b`, else `powf`.
fn pow<S: Scalar>(a: Ad<S>, b: Ad<S>) -> Ad<S> {
    let e = b.0.re();
    if e.fract() == 0.0 && e.abs() <= f64::from(i32::MAX) {
        Ad(a.0.powi(e as i32))
    } else {
        Ad(a.0.powf(e))
    }
}

/// Names of the functions and constants of the expression language.
pub const RESERVED: &[&str] = &[
    "sin", "cos", "tan", "exp", "ln", "log", "sqrt", "abs", "sinh", "cosh", "tanh", "asin", "acos",
    "atan", "pi",
];

impl<S: Scalar> MakeOperators<Ad<S>> for AdOps<S> {
    fn make<'a>() -> Vec<Operator<'a, Ad<S>>> {
        let bin = |apply: fn(Ad<S>, Ad<S>) -> Ad<S>, prio, is_commutative| BinOp {
            apply,
            prio,
            is_commutative,
        };
        vec![
            Operator::make_bin("^", bin(pow, 4, false)),
            Operator::make_bin("*", bin(|a, b| Ad(a.0 * b.0), 2, true)),
            Operator::make_bin("/", bin(|a, b| Ad(a.0 / b.0), 3, false)),
            Operator::make_bin_unary("+", bin(|a, b| Ad(a.0 + b.0), 0, true), |a| a),
            Operator::make_bin_unary("-", bin(|a, b| Ad(a.0 - b.0), 1, false), |a| Ad(-a.0)),
            Operator::make_unary("sin", |a| Ad(a.0.sin())),
            Operator::make_unary("cos", |a| Ad(a.0.cos())),
            Operator::make_unary("tan", |a| Ad(a.0.tan())),
            Operator::make_unary("exp", |a| Ad(a.0.exp())),
            Operator::make_unary("ln", |a| Ad(a.0.ln())),
            Operator::make_unary("log", |a| Ad(a.0.ln())),
            Operator::make_unary("sqrt", |a| Ad(a.0.sqrt())),
            Operator::make_unary("abs", |a| Ad(a.0.abs())),
            Operator::make_unary("sinh", |a| Ad(a.0.sinh())),
            Operator::make_unary("cosh", |a| Ad(a.0.cosh())),
            Operator::make_unary("tanh", |a| Ad(a.0.tanh())),
            Operator::make_unary("asin", |a| Ad(a.0.asin())),
            Operator::make_unary("acos", |a| Ad(a.0.acos())),
            Operator::make_unary("atan", |a| Ad(a.0.atan())),
            Operator::make_constant("pi", Ad(S::from(std::f64::consts::PI))),
        ]
    }
}

/// Number literals, with optional fraction and exponent (`2`, `.5`, `1.5e-3`).
#[derive(Clone, Debug)]
pub struct NumberLiteral;

static NUMBER: LazyLock<exmex::regex::Regex> = LazyLock::new(|| {
    exmex::regex::Regex::new(r"^([0-9]+(\.[0-9]*)?|\.[0-9]+)([eE][+-]?[0-9]+)?")
        .expect("the number pattern is a valid regex")
});

impl MatchLiteral for NumberLiteral {
    fn is_literal(text: &str) -> Option<&str> {
        NUMBER.find(text).map(|m| m.as_str())
    }
}

type Expr<S> = FlatEx<Ad<S>, AdOps<S>, NumberLiteral>;

/// One expression: its text and, for each of exmex's variables (in exmex's
/// alphabetical order), the slot of the environment it reads.
#[derive(Debug, Clone, PartialEq)]
struct Compiled {
    text: String,
    slots: Vec<usize>,
    /// The slot, when the expression is a bare variable.
    var: Option<usize>,
}

/// The expressions parsed for one scalar type.
struct Parsed<S: Scalar> {
    exprs: Vec<Option<Expr<S>>>,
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
pub struct FileModel {
    name: String,
    description: String,
    origin: String,
    states: Vec<String>,
    angles: Vec<bool>,
    inputs: Vec<String>,
    param_names: Vec<String>,
    params: Vec<f64>,
    /// The named expressions, then f (n entries, if any), then G (n·m, row-major).
    compiled: Arc<Vec<Compiled>>,
    n_named: usize,
    expr_names: Vec<String>,
    has_drift: bool,
    /// For each compiled expression, which states it reads (through named ones).
    reads: Arc<Vec<Vec<bool>>>,
    depends: Vec<bool>,
    /// Whether f vanishes (derived from the current parameters).
    driftless: bool,
    /// The coordinate each input drives directly (derived from the current parameters).
    direct: Vec<Option<usize>>,
    /// The value of each state-independent expression at the current parameters.
    consts: Vec<Option<f64>>,
    /// The most variables any expression reads.
    max_slots: usize,
    task: Option<Task>,
    /// The plan limits of `[bounds]` and `[[constraint]]` (issue 13).
    limits: FileLimits,
    /// Lock-free slots for the two scalars planning uses most.
    parsed_f64: OnceLock<Arc<Parsed<f64>>>,
    parsed_dual: OnceLock<Arc<Parsed<Dual64>>>,
    /// The other scalars (nested duals of the Lie brackets), by type.
    cache: RwLock<HashMap<TypeId, Arc<dyn Any + Send + Sync>>>,
}

impl Clone for FileModel {
    fn clone(&self) -> Self {
        Self {
            name: self.name.clone(),
            description: self.description.clone(),
            origin: self.origin.clone(),
            states: self.states.clone(),
            angles: self.angles.clone(),
            inputs: self.inputs.clone(),
            param_names: self.param_names.clone(),
            params: self.params.clone(),
            compiled: Arc::clone(&self.compiled),
            n_named: self.n_named,
            expr_names: self.expr_names.clone(),
            has_drift: self.has_drift,
            reads: Arc::clone(&self.reads),
            depends: self.depends.clone(),
            driftless: self.driftless,
            direct: self.direct.clone(),
            consts: self.consts.clone(),
            max_slots: self.max_slots,
            task: self.task.clone(),
            limits: self.limits.clone(),
            parsed_f64: self.parsed_f64.clone(),
            parsed_dual: self.parsed_dual.clone(),
            cache: RwLock::new(self.cache.read().map(|c| c.clone()).unwrap_or_default()),
        }
    }
}

impl PartialEq for FileModel {
    fn eq(&self, other: &Self) -> bool {
        self.name == other.name
            && self.states == other.states
            && self.angles == other.angles
            && self.inputs == other.inputs
            && self.param_names == other.param_names
            && self.params == other.params
            && self.compiled == other.compiled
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

/// 1-based line and column of byte `offset` in `text`.
fn line_column(text: &str, offset: usize) -> (usize, usize) {
    let before = text.get(..offset).unwrap_or(text);
    let line = before.matches('\n').count() + 1;
    let column = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
    (line, column)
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
            let (line, column) = e
                .span()
                .map_or((1, 1), |span| line_column(text, span.start));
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
        let mut env_names: Vec<String> = spec.state.iter().map(|s| s.name.clone()).collect();
        env_names.extend(param_names.iter().cloned());
        let mut compiled = Vec::new();
        let mut named = Vec::new();
        for (k, v) in &spec.expressions {
            declare(k, "expression")?;
            let toml::Value::String(text) = v else {
                return Err(invalid(format!(
                    "expression '{k}' must be a string, not {}",
                    v.type_str()
                )));
            };
            compiled.push(compile(
                text,
                &env_names,
                &format!("expression '{k}'"),
                origin,
            )?);
            env_names.push(k.clone());
            named.push(k.clone());
        }
        let n_named = named.len();
        let has_drift = fields_spec.f.is_some();
        if let Some(f) = &fields_spec.f {
            if f.len() != n {
                return Err(invalid(format!(
                    "fields.f has {} entries but the model has {n} states ({})",
                    f.len(),
                    env_names[..n].join(", ")
                )));
            }
            for (i, e) in f.iter().enumerate() {
                compiled.push(compile(
                    &e.text(),
                    &env_names,
                    &format!("fields.f[{i}]"),
                    origin,
                )?);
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
                compiled.push(compile(
                    &e.text(),
                    &env_names,
                    &format!("fields.g[{i}][{j}]"),
                    origin,
                )?);
            }
        }
        // Which states the fields depend on, through the expressions.
        let mut reads: Vec<Vec<bool>> = Vec::with_capacity(compiled.len());
        for c in &compiled {
            let mut r = vec![false; n];
            for &s in &c.slots {
                if s < n {
                    r[s] = true;
                } else if s >= n + params.len() {
                    let k = s - n - params.len();
                    for (ri, di) in r.iter_mut().zip(&reads[k]) {
                        *ri |= *di;
                    }
                }
            }
            reads.push(r);
        }
        let mut depends = vec![false; n];
        for r in &reads[n_named..] {
            for (d, x) in depends.iter_mut().zip(r) {
                *d |= *x;
            }
        }
        let limits = FileLimits::parse(&spec, &param_names, origin)?;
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
        let max_slots = compiled.iter().map(|c| c.slots.len()).max().unwrap_or(0);
        let mut model = FileModel {
            name: spec.name,
            description: spec.description,
            origin: origin.to_string(),
            states: spec.state.iter().map(|s| s.name.clone()).collect(),
            angles: spec.state.iter().map(|s| s.angle).collect(),
            inputs: spec.input.iter().map(|s| s.name.clone()).collect(),
            param_names,
            params,
            compiled: Arc::new(compiled),
            n_named,
            expr_names: named,
            has_drift,
            reads: Arc::new(reads),
            depends,
            driftless: false,
            direct: vec![None; m],
            consts: Vec::new(),
            max_slots,
            task,
            limits,
            parsed_f64: OnceLock::new(),
            parsed_dual: OnceLock::new(),
            cache: RwLock::new(HashMap::new()),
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
                    message: format!(
                        "{what} = \"{}\" evaluates to {v} at {q:?}",
                        self.compiled[k].text
                    ),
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
        self.consts = vec![None; self.compiled.len()];
        let at_zero = self.values::<f64>(&vec![0.0; n]);
        self.consts = (0..self.compiled.len())
            .map(|k| (!self.reads[k].iter().any(|r| *r)).then_some(at_zero[k]))
            .collect();
        let mut points: Vec<Vec<f64>> = vec![
            vec![0.0; n],
            (0..n).map(|i| 0.3 + 0.7 * i as f64).collect(),
            (0..n).map(|i| -1.1 + 0.37 * i as f64).collect(),
        ];
        if let Some(t) = &self.task {
            points.push(t.start.clone());
        }
        let n_f = if self.has_drift { n } else { 0 };
        let base = self.n_named;
        let values: Vec<Vec<f64>> = points.iter().map(|q| self.values::<f64>(q)).collect();
        self.driftless = !self.has_drift
            || values
                .iter()
                .all(|v| v[base..base + n].iter().all(|x| *x == 0.0));
        let constant = |k: usize| !self.reads[k].iter().any(|r| *r);
        let v0 = &values[0];
        self.direct = (0..m)
            .map(|j| {
                (0..n).find(|&k| {
                    let drift_ok = n_f == 0 || (constant(base + k) && v0[base + k] == 0.0);
                    drift_ok
                        && (0..m).all(|l| {
                            let e = base + n_f + k * m + l;
                            constant(e) && v0[e] == if l == j { 1.0 } else { 0.0 }
                        })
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

    /// The expressions parsed for scalar type `S` (parsed on first use).
    fn parsed<S: Scalar>(&self) -> Arc<Parsed<S>> {
        if let Some(slot) =
            (&self.parsed_f64 as &dyn Any).downcast_ref::<OnceLock<Arc<Parsed<S>>>>()
        {
            return Arc::clone(slot.get_or_init(|| self.parse_all()));
        }
        if let Some(slot) =
            (&self.parsed_dual as &dyn Any).downcast_ref::<OnceLock<Arc<Parsed<S>>>>()
        {
            return Arc::clone(slot.get_or_init(|| self.parse_all()));
        }
        let key = TypeId::of::<S>();
        if let Ok(cache) = self.cache.read()
            && let Some(p) = cache.get(&key)
            && let Ok(p) = Arc::clone(p).downcast::<Parsed<S>>()
        {
            return p;
        }
        let p = self.parse_all::<S>();
        if let Ok(mut cache) = self.cache.write() {
            cache.insert(key, Arc::clone(&p) as Arc<dyn Any + Send + Sync>);
        }
        p
    }

    /// Parse every expression for scalar type `S`.
    fn parse_all<S: Scalar>(&self) -> Arc<Parsed<S>> {
        let exprs = self
            .compiled
            .iter()
            // The texts were parsed with the same operators at load, so this
            // does not fail; if it did, the expression would give NaN.
            .map(|c| Expr::<S>::parse(&c.text).ok())
            .collect();
        Arc::new(Parsed { exprs })
    }

    /// The values of all expressions (named, then f, then G) at `q`.
    fn values<S: Scalar>(&self, q: &[S]) -> Vec<S> {
        let mut out = Vec::with_capacity(self.compiled.len());
        self.eval(q, |_, v| out.push(v));
        out
    }

    /// Evaluate every expression at `q` in order, handing `(index, value)` to
    /// `sink`. State-independent expressions are constants (evaluated once
    /// per parameter set), a bare variable is a copy; the others go through
    /// exmex.
    fn eval<S: Scalar>(&self, q: &[S], mut sink: impl FnMut(usize, S)) {
        let parsed = self.parsed::<S>();
        let n = self.states.len();
        let mut env: Vec<S> = Vec::with_capacity(n + self.params.len() + self.n_named);
        env.extend_from_slice(&q[..n]);
        env.extend(self.params.iter().map(|&p| S::from(p)));
        let mut vars: Vec<Ad<S>> = Vec::with_capacity(self.max_slots);
        for (k, (c, e)) in self.compiled.iter().zip(&parsed.exprs).enumerate() {
            let v = if let Some(x) = self.consts[k] {
                S::from(x)
            } else if let Some(slot) = c.var {
                env[slot]
            } else {
                vars.clear();
                vars.extend(c.slots.iter().map(|&s| Ad(env[s])));
                e.as_ref()
                    .and_then(|e| e.eval(&vars).ok())
                    .map_or(S::from(f64::NAN), |a| a.0)
            };
            if k < self.n_named {
                env.push(v);
            }
            sink(k, v);
        }
    }
}

/// Check `text` parses and uses only `known` names; record the slots it reads.
fn compile(
    text: &str,
    known: &[String],
    what: &str,
    origin: &str,
) -> Result<Compiled, FileModelError> {
    let invalid = |message: String| FileModelError::Invalid {
        origin: origin.to_string(),
        message,
    };
    let ex = Expr::<f64>::parse(text)
        .map_err(|e| invalid(format!("{what} = \"{text}\" does not parse: {e}")))?;
    let mut slots = Vec::new();
    for v in ex.var_names() {
        match known.iter().position(|k| k == v) {
            Some(s) => slots.push(s),
            None => {
                return Err(invalid(format!(
                    "{what} = \"{text}\" uses unknown symbol '{v}'; known symbols here: {}; functions: {}",
                    if known.is_empty() {
                        "(none)".to_string()
                    } else {
                        known.join(", ")
                    },
                    RESERVED.join(", ")
                )));
            }
        }
    }
    let var = (slots.len() == 1 && ex.var_names()[0] == text.trim()).then(|| slots[0]);
    Ok(Compiled {
        text: text.to_string(),
        slots,
        var,
    })
}

impl ControlAffine for FileModel {
    fn nx(&self) -> usize {
        self.states.len()
    }
    fn nu(&self) -> usize {
        self.inputs.len()
    }
    fn fields<S: Scalar>(&self, q: &[S], f: &mut [S], g: &mut [S]) {
        let base = self.n_named;
        let n_f = if self.has_drift { self.nx() } else { 0 };
        if !self.has_drift {
            f.iter_mut().for_each(|v| *v = S::from(0.0));
        }
        self.eval(q, |k, v| {
            if k >= base + n_f {
                g[k - base - n_f] = v;
            } else if k >= base {
                f[k - base] = v;
            }
        });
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

/// One `[[constraint]]` table: `expr >= 0` along the whole plan.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct PathConstraintSpec {
    /// Its name in reports (default `constraint <k>`).
    name: Option<String>,
    /// h(q), in the expression language, over states and params.
    expr: String,
}

/// The limits a model file declares for its plans.
#[derive(Debug, Clone, Default, PartialEq)]
struct FileLimits {
    /// (state or input name, lower, upper); an infinite side is absent.
    bounds: Vec<(String, Option<f64>, Option<f64>)>,
    /// (name, expression text).
    constraints: Vec<(String, String)>,
}

impl FileLimits {
    /// Read `[bounds]` (`name = [lo, hi]`, `-inf`/`inf` for an open side)
    /// and `[[constraint]]` (`name`, `expr`), checking names, lo ≤ hi and
    /// that each expression parses over the states and params.
    fn parse(spec: &Spec, params: &[String], origin: &str) -> Result<Self, FileModelError> {
        let invalid = |message: String| FileModelError::Invalid {
            origin: origin.to_string(),
            message,
        };
        let names: Vec<&str> = spec
            .state
            .iter()
            .map(|s| s.name.as_str())
            .chain(spec.input.iter().map(|s| s.name.as_str()))
            .collect();
        let mut bounds = Vec::new();
        for (name, value) in &spec.bounds {
            if !names.contains(&name.as_str()) {
                return Err(invalid(format!(
                    "[bounds] {name}: not a state or input; known: {}",
                    names.join(", ")
                )));
            }
            let pair = value
                .as_array()
                .filter(|a| a.len() == 2)
                .and_then(|a| {
                    let num = |v: &toml::Value| v.as_float().or(v.as_integer().map(|i| i as f64));
                    Some((num(&a[0])?, num(&a[1])?))
                })
                .ok_or_else(|| {
                    invalid(format!(
                        "[bounds] {name} = {value}: give [lo, hi] (numbers; -inf or inf for an open side)"
                    ))
                })?;
            let (lo, hi) = pair;
            if lo.is_nan()
                || hi.is_nan()
                || lo > hi
                || lo == f64::INFINITY
                || hi == f64::NEG_INFINITY
            {
                return Err(invalid(format!(
                    "[bounds] {name} = [{lo}, {hi}]: needs lo <= hi"
                )));
            }
            bounds.push((
                name.clone(),
                lo.is_finite().then_some(lo),
                hi.is_finite().then_some(hi),
            ));
        }
        let mut known: Vec<String> = spec.state.iter().map(|s| s.name.clone()).collect();
        known.extend(params.iter().cloned());
        let mut constraints = Vec::new();
        for (k, c) in spec.constraint.iter().enumerate() {
            let name = c
                .name
                .clone()
                .unwrap_or_else(|| format!("constraint {}", k + 1));
            compile(
                &c.expr,
                &known,
                &format!("[[constraint]] {name}: expr"),
                origin,
            )?;
            constraints.push((name, c.expr.clone()));
        }
        Ok(Self {
            bounds,
            constraints,
        })
    }
}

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
/// model-file language, as a [`PathConstraint`]: h(q) by `f64`, ∇h(q)
/// exactly by forward-mode AD (one `Dual64` pass per state it reads).
pub struct StateExpression {
    text: String,
    /// For each exmex variable, the slot of the environment [q; constants].
    slots: Vec<usize>,
    n: usize,
    constants: Vec<f64>,
    value: Expr<f64>,
    dual: Expr<Dual64>,
}

impl fmt::Debug for StateExpression {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "StateExpression({})", self.text)
    }
}

impl StateExpression {
    /// Parse `text` over `states` and `constants`; the error is one line
    /// (does not parse, or an unknown symbol with the known ones).
    pub fn new(text: &str, states: &[String], constants: &[(String, f64)]) -> Result<Self, String> {
        let mut known: Vec<String> = states.to_vec();
        known.extend(constants.iter().map(|(n, _)| n.clone()));
        let compiled = compile(text, &known, "constraint", "expression").map_err(|e| match e {
            FileModelError::Invalid { message, .. } => message,
            other => other.to_string(),
        })?;
        let value = Expr::<f64>::parse(text)
            .map_err(|e| format!("constraint \"{text}\" does not parse: {e}"))?;
        let dual = Expr::<Dual64>::parse(text)
            .map_err(|e| format!("constraint \"{text}\" does not parse: {e}"))?;
        Ok(Self {
            text: text.to_string(),
            slots: compiled.slots,
            n: states.len(),
            constants: constants.iter().map(|(_, v)| *v).collect(),
            value,
            dual,
        })
    }

    /// The expression's text.
    pub fn text(&self) -> &str {
        &self.text
    }

    fn env<S: Scalar>(&self, q: &[S], slot: usize) -> S {
        if slot < self.n {
            q[slot]
        } else {
            S::from(self.constants[slot - self.n])
        }
    }
}

impl PathConstraint for StateExpression {
    fn value(&self, q: &[f64]) -> f64 {
        let vars: Vec<Ad<f64>> = self.slots.iter().map(|&s| Ad(self.env(q, s))).collect();
        self.value.eval(&vars).map_or(f64::NAN, |a| a.0)
    }

    fn value_gradient(&self, q: &[f64], grad: &mut [f64]) -> f64 {
        grad.fill(0.0);
        let qd: Vec<Dual64> = q.iter().map(|&v| Dual64::from(v)).collect();
        let mut value = f64::NAN;
        let mut seen = vec![false; self.n];
        for &slot in &self.slots {
            if slot >= self.n || seen[slot] {
                continue;
            }
            seen[slot] = true;
            let mut qs = qd.clone();
            qs[slot] = Dual64::new(q[slot], 1.0);
            let vars: Vec<Ad<Dual64>> = self.slots.iter().map(|&s| Ad(self.env(&qs, s))).collect();
            match self.dual.eval(&vars) {
                Ok(a) => {
                    value = a.0.re;
                    grad[slot] = a.0.eps;
                }
                Err(_) => return f64::NAN,
            }
        }
        if seen.iter().all(|s| !s) {
            value = self.value(q);
        }
        value
    }
}
