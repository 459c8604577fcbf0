//! The expressions of a model as one DAG of nodes, hash-consed (a common
//! subexpression is one node, across all expressions) and constant-folded.

use std::collections::HashMap;

use nonholonomic::system::Scalar;

use super::Func;

/// A binary arithmetic operator.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub(crate) enum Bin {
    Add,
    Sub,
    Mul,
    Div,
}

/// One node; operands are indices of earlier nodes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum Node {
    Const(f64),
    /// State coordinate i.
    State(u32),
    /// Parameter i (a constant once the parameter values are known).
    Param(u32),
    Neg(u32),
    Bin(Bin, u32, u32),
    /// `a^b` with b taken as a constant ([`pow`]).
    Pow(u32, u32),
    Func(Func, u32),
}

impl Node {
    /// A hashable identity (constants by their bits).
    fn key(&self) -> (u8, u64, u64) {
        match *self {
            Node::Const(v) => (0, v.to_bits(), 0),
            Node::State(i) => (1, u64::from(i), 0),
            Node::Param(i) => (2, u64::from(i), 0),
            Node::Neg(a) => (3, u64::from(a), 0),
            Node::Bin(op, a, b) => (4 + op as u8, u64::from(a), u64::from(b)),
            Node::Pow(a, b) => (8, u64::from(a), u64::from(b)),
            Node::Func(f, a) => (16 + f as u8, u64::from(a), 0),
        }
    }

    /// The nodes it reads.
    pub(crate) fn operands(&self) -> (Option<u32>, Option<u32>) {
        match *self {
            Node::Const(_) | Node::State(_) | Node::Param(_) => (None, None),
            Node::Neg(a) | Node::Func(_, a) => (Some(a), None),
            Node::Bin(_, a, b) | Node::Pow(a, b) => (Some(a), Some(b)),
        }
    }
}

/// `a^b` with `b` taken as a constant: `powi` for an integer `b`, else
/// `powf` (no derivative with respect to the exponent).
pub(crate) fn pow<S: Scalar>(a: S, e: f64) -> S {
    if e.fract() == 0.0 && e.abs() <= f64::from(i32::MAX) {
        a.powi(e as i32)
    } else {
        a.powf(e)
    }
}

/// `op(a, b)`.
#[inline(always)]
pub(crate) fn bin<S: Scalar>(op: Bin, a: S, b: S) -> S {
    match op {
        Bin::Add => a + b,
        Bin::Sub => a - b,
        Bin::Mul => a * b,
        Bin::Div => a / b,
    }
}

/// A DAG of expression nodes in topological order.
#[derive(Debug, Default)]
pub(crate) struct Graph {
    nodes: Vec<Node>,
    index: HashMap<(u8, u64, u64), u32>,
    /// When set, parameters are folded as these constants.
    params: Option<Vec<f64>>,
}

impl Graph {
    /// An empty graph; parameters stay symbolic.
    pub(crate) fn new() -> Self {
        Self::default()
    }

    /// An empty graph that folds parameter i as `params[i]`.
    pub(crate) fn with_params(params: &[f64]) -> Self {
        Self {
            params: Some(params.to_vec()),
            ..Self::default()
        }
    }

    /// The nodes, in topological order.
    pub(crate) fn nodes(&self) -> &[Node] {
        &self.nodes
    }

    fn constant(&self, id: u32) -> Option<f64> {
        match self.nodes[id as usize] {
            Node::Const(v) => Some(v),
            _ => None,
        }
    }

    /// Add `node` (folded if its operands are constants; an existing equal
    /// node is reused) and return its index.
    pub(crate) fn push(&mut self, node: Node) -> u32 {
        let c = |id| self.constant(id);
        let node = match node {
            Node::Param(i) => match &self.params {
                Some(p) => Node::Const(p[i as usize]),
                None => node,
            },
            Node::Neg(a) => c(a).map_or(node, |a| Node::Const(-a)),
            Node::Func(f, a) => c(a).map_or(node, |a| Node::Const(f.apply(a))),
            Node::Pow(a, b) => match (c(a), c(b)) {
                (Some(a), Some(b)) => Node::Const(pow(a, b)),
                _ => node,
            },
            Node::Bin(op, a, b) => match (c(a), c(b)) {
                (Some(x), Some(y)) => Node::Const(bin(op, x, y)),
                // a + b = b + a and a b = b a exactly: one order.
                _ if matches!(op, Bin::Add | Bin::Mul) && a > b => Node::Bin(op, b, a),
                _ => node,
            },
            Node::Const(_) | Node::State(_) => node,
        };
        let key = node.key();
        if let Some(&id) = self.index.get(&key) {
            return id;
        }
        let id = u32::try_from(self.nodes.len()).unwrap_or(u32::MAX);
        self.nodes.push(node);
        self.index.insert(key, id);
        id
    }

    /// Drop the index of equal nodes (no more nodes will be added).
    pub(crate) fn freeze(&mut self) {
        self.index = HashMap::new();
    }

    /// Copy the nodes of `roots` from `self` into `out` (which may fold the
    /// parameters); returns the new indices of the roots.
    pub(crate) fn rebuild(&self, out: &mut Graph, roots: &[u32]) -> Vec<u32> {
        let mut map = vec![u32::MAX; self.nodes.len()];
        for (i, node) in self.nodes.iter().enumerate() {
            let m = |id: u32| map[id as usize];
            let new = match *node {
                Node::Neg(a) => Node::Neg(m(a)),
                Node::Bin(op, a, b) => Node::Bin(op, m(a), m(b)),
                Node::Pow(a, b) => Node::Pow(m(a), m(b)),
                Node::Func(f, a) => Node::Func(f, m(a)),
                leaf => leaf,
            };
            map[i] = out.push(new);
        }
        roots.iter().map(|&r| map[r as usize]).collect()
    }

    /// Which nodes `roots` read, directly or not.
    pub(crate) fn reachable(&self, roots: &[u32]) -> Vec<bool> {
        let mut live = vec![false; self.nodes.len()];
        for &r in roots {
            live[r as usize] = true;
        }
        for i in (0..self.nodes.len()).rev() {
            if live[i] {
                let (a, b) = self.nodes[i].operands();
                for o in a.into_iter().chain(b) {
                    live[o as usize] = true;
                }
            }
        }
        live
    }
}
