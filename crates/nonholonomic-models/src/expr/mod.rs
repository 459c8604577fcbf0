//! Model-file expressions compiled into one flat instruction tape.
//!
//! The texts of a model (named expressions, f, G) are lexed (`lex`),
//! parsed by recursive descent with a depth limit (`parse`) straight into
//! one DAG for the whole model (`graph`): equal subexpressions are one
//! node across all expressions, and constant subtrees are folded. For each
//! parameter set the DAG is specialized (parameters folded as constants,
//! dead nodes dropped) into an SSA tape (`tape`) that is evaluated for any
//! AD scalar into one buffer: one pass, no parsing or lookup per call.
//!
//! Why our own parser instead of the `exmex` crate used before (measured on
//! the 2-core development machine): exmex keeps one parsed `FlatEx` per
//! expression and scalar type, evaluated operator by operator with a fresh
//! variable vector per call; the SRC manipulator file model planned T01–T12
//! 3.0–3.4× slower than the compiled model (median 3.07×), a file of 40 000
//! chained named expressions took 0.8 GB to check and 1.6 GB to plan, and
//! parse errors printed exmex's internal structs with function pointers
//! ("wlog a number/variable cannot be on the right of a closing
//! parenthesis" for an unknown function). After: 1.26× (median), 46 MB;
//! figures and commands in `bench/file-models.md`.

mod graph;
mod lex;
mod parse;
mod tape;
#[cfg(test)]
mod tests;

use std::fmt;

use nonholonomic::system::Scalar;
use thiserror::Error;

pub(crate) use graph::{Graph, Node};
pub(crate) use tape::Tape;

/// Deepest nesting (parentheses, signs and function applications) the
/// parser accepts.
pub const MAX_DEPTH: usize = 256;

/// The functions of the expression language, and `pi`.
pub const RESERVED: &[&str] = &[
    "sin", "cos", "tan", "exp", "ln", "log", "sqrt", "abs", "sinh", "cosh", "tanh", "asin", "acos",
    "atan", "pi",
];

/// A function of one argument.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub(crate) enum Func {
    Sin,
    Cos,
    Tan,
    Exp,
    Ln,
    Sqrt,
    Abs,
    Sinh,
    Cosh,
    Tanh,
    Asin,
    Acos,
    Atan,
}

impl Func {
    /// The function called `name` (`log` is `ln`).
    pub(crate) fn from_name(name: &str) -> Option<Func> {
        Some(match name {
            "sin" => Func::Sin,
            "cos" => Func::Cos,
            "tan" => Func::Tan,
            "exp" => Func::Exp,
            "ln" | "log" => Func::Ln,
            "sqrt" => Func::Sqrt,
            "abs" => Func::Abs,
            "sinh" => Func::Sinh,
            "cosh" => Func::Cosh,
            "tanh" => Func::Tanh,
            "asin" => Func::Asin,
            "acos" => Func::Acos,
            "atan" => Func::Atan,
            _ => return None,
        })
    }

    /// The function at `x`.
    #[inline]
    pub(crate) fn apply<S: Scalar>(self, x: S) -> S {
        match self {
            Func::Sin => x.sin(),
            Func::Cos => x.cos(),
            Func::Tan => x.tan(),
            Func::Exp => x.exp(),
            Func::Ln => x.ln(),
            Func::Sqrt => x.sqrt(),
            Func::Abs => x.abs(),
            Func::Sinh => x.sinh(),
            Func::Cosh => x.cosh(),
            Func::Tanh => x.tanh(),
            Func::Asin => x.asin(),
            Func::Acos => x.acos(),
            Func::Atan => x.atan(),
        }
    }
}

/// What is wrong with an expression.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum ErrorKind {
    /// The expression is empty (or only blanks).
    Empty,
    /// A character that is not part of the language.
    Char(char),
    /// A number literal that is not a finite number.
    Number(String),
    /// Something other than what the grammar allows here.
    Unexpected {
        /// What was found.
        found: String,
        /// What would have been accepted.
        expected: &'static str,
    },
    /// A name followed by `(` that is not a function.
    UnknownFunction(String),
    /// A variable followed by `(`.
    NotAFunction(String),
    /// A name that is neither a function nor a variable in scope.
    UnknownName(String),
    /// A `(` without its `)`.
    Unclosed,
    /// A `)` without its `(`.
    Unmatched,
    /// Nesting deeper than [`MAX_DEPTH`].
    TooDeep,
}

impl fmt::Display for ErrorKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ErrorKind::Empty => {
                write!(f, "the expression is empty; expected a number or a formula")
            }
            ErrorKind::Char(c) => write!(
                f,
                "found the character '{}', expected a number, a name, + - * / ^ or parentheses",
                c.escape_default()
            ),
            ErrorKind::Number(s) => write!(f, "the number {s} is out of range (not finite)"),
            ErrorKind::Unexpected { found, expected } => {
                write!(f, "found {found}, expected {expected}")
            }
            ErrorKind::UnknownFunction(name) => write!(
                f,
                "unknown function '{name}'; the functions are {}",
                RESERVED[..RESERVED.len() - 1].join(", ")
            ),
            ErrorKind::NotAFunction(name) => write!(
                f,
                "'{name}' is a variable, not a function; write {name}*(...) for a product"
            ),
            ErrorKind::UnknownName(name) => write!(f, "unknown symbol '{name}'"),
            ErrorKind::Unclosed => write!(f, "found '(' without a matching ')'"),
            ErrorKind::Unmatched => write!(f, "found ')' without a matching '('"),
            ErrorKind::TooDeep => write!(
                f,
                "nested more than {MAX_DEPTH} levels deep (parentheses, signs, functions)"
            ),
        }
    }
}

/// A parse error at a column of the expression.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
#[error("column {column}: {kind}")]
pub struct ExprError {
    /// 1-based column (in characters) of the offending token.
    pub column: usize,
    /// What is wrong.
    pub kind: ErrorKind,
}

impl ExprError {
    fn new(text: &str, offset: usize, kind: ErrorKind) -> Self {
        let column = text.get(..offset).map_or(offset, |s| s.chars().count()) + 1;
        ExprError { column, kind }
    }
}

/// The expressions of one model over n states and some parameters: one
/// hash-consed DAG and the root of each expression, in the order added.
#[derive(Debug)]
pub(crate) struct Program {
    graph: Graph,
    roots: Vec<u32>,
    n_states: usize,
    n_params: usize,
}

impl Program {
    /// An empty program over `n_states` states and `n_params` parameters.
    pub(crate) fn new(n_states: usize, n_params: usize) -> Self {
        let mut graph = Graph::new();
        for i in 0..n_states {
            graph.push(Node::State(i as u32));
        }
        for i in 0..n_params {
            graph.push(Node::Param(i as u32));
        }
        Program {
            graph,
            roots: Vec::new(),
            n_states,
            n_params,
        }
    }

    /// The node of state `i`.
    pub(crate) fn state(&self, i: usize) -> u32 {
        i as u32
    }

    /// The node of parameter `i`.
    pub(crate) fn param(&self, i: usize) -> u32 {
        (self.n_states + i) as u32
    }

    /// Parse `text` as the next expression; `resolve` maps the other names
    /// to nodes. Returns the expression's node (the next output).
    pub(crate) fn add(
        &mut self,
        text: &str,
        resolve: impl FnMut(&str) -> Option<u32>,
    ) -> Result<u32, ExprError> {
        let root = parse::parse(text, &mut self.graph, resolve)?;
        self.roots.push(root);
        Ok(root)
    }

    /// Release what only adding expressions needs.
    pub(crate) fn freeze(&mut self) {
        self.graph.freeze();
    }

    /// Number of expressions.
    pub(crate) fn len(&self) -> usize {
        self.roots.len()
    }

    /// Which states the expressions `outputs` read (structurally: `0*x` reads x).
    pub(crate) fn reads(&self, outputs: std::ops::Range<usize>) -> Vec<bool> {
        let live = self.graph.reachable(&self.roots[outputs]);
        (0..self.n_states)
            .map(|i| live[self.state(i) as usize])
            .collect()
    }

    /// One tape per range of expressions in `outputs`, at the parameter
    /// values `params`.
    pub(crate) fn tapes(&self, params: &[f64], outputs: &[std::ops::Range<usize>]) -> Vec<Tape> {
        debug_assert_eq!(params.len(), self.n_params);
        let mut folded = Graph::with_params(params);
        let roots = self.graph.rebuild(&mut folded, &self.roots);
        outputs
            .iter()
            .map(|r| Tape::compile(&folded, &roots[r.clone()], self.n_states))
            .collect()
    }
}
