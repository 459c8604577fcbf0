//! A flat SSA instruction tape, evaluated for any [`Scalar`].

use nonholonomic::system::Scalar;

use super::Func;
use super::graph::{Bin, Graph, Node, bin, pow};

/// One instruction; its result is the next slot. Operands are slots;
/// `f64` operands are constants folded at compile time.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Instr {
    Const(f64),
    Bin(Bin, u32, u32),
    /// `a op c`.
    BinC(Bin, u32, f64),
    /// `c op a` (only `-` and `/`; `+` and `*` commute into [`Instr::BinC`]).
    CBin(Bin, f64, u32),
    Neg(u32),
    PowI(u32, i32),
    PowF(u32, f64),
    /// `a^b` with a variable exponent (taken as a constant: its real part).
    Pow(u32, u32),
    Func(Func, u32),
}

/// Instructions computing some outputs from the n state coordinates: slots
/// `0..n` hold the states, slot `n + k` the result of instruction `k`.
#[derive(Debug, Clone, PartialEq, Default)]
pub(crate) struct Tape {
    n_states: usize,
    code: Vec<Instr>,
    /// The slot of each output.
    outputs: Vec<u32>,
}

impl Tape {
    /// Compile the nodes `roots` of `graph` (whose parameters are folded)
    /// into a tape with one output per root; only what they read is kept.
    pub(crate) fn compile(graph: &Graph, roots: &[u32], n_states: usize) -> Tape {
        let nodes = graph.nodes();
        let konst = |id: u32| match nodes[id as usize] {
            Node::Const(v) => Some(v),
            _ => None,
        };
        // Liveness; a constant operand of an arithmetic instruction is an
        // immediate, not a slot.
        let mut live = vec![false; nodes.len()];
        for &r in roots {
            live[r as usize] = true;
        }
        for i in (0..nodes.len()).rev() {
            if !live[i] {
                continue;
            }
            let mut mark = |id: u32| live[id as usize] = true;
            match nodes[i] {
                Node::Bin(_, a, b) => {
                    for o in [a, b] {
                        if konst(o).is_none() {
                            mark(o);
                        }
                    }
                }
                Node::Pow(a, b) => {
                    mark(a);
                    if konst(b).is_none() {
                        mark(b);
                    }
                }
                Node::Neg(a) | Node::Func(_, a) => mark(a),
                Node::Const(_) | Node::State(_) | Node::Param(_) => {}
            }
        }
        let mut slot = vec![u32::MAX; nodes.len()];
        let mut code = Vec::new();
        let next = |code: &Vec<Instr>| u32::try_from(n_states + code.len()).unwrap_or(u32::MAX);
        for (i, node) in nodes.iter().enumerate() {
            if !live[i] {
                continue;
            }
            let s = |id: u32| slot[id as usize];
            let instr = match *node {
                Node::State(k) => {
                    slot[i] = k;
                    continue;
                }
                // Parameters are folded before compiling; an unfolded one reads as NaN.
                Node::Param(_) => Instr::Const(f64::NAN),
                Node::Const(v) => Instr::Const(v),
                Node::Neg(a) => Instr::Neg(s(a)),
                Node::Func(f, a) => Instr::Func(f, s(a)),
                Node::Pow(a, b) => match konst(b) {
                    Some(e) if e.fract() == 0.0 && e.abs() <= f64::from(i32::MAX) => {
                        Instr::PowI(s(a), e as i32)
                    }
                    Some(e) => Instr::PowF(s(a), e),
                    None => Instr::Pow(s(a), s(b)),
                },
                Node::Bin(op, a, b) => match (konst(a), konst(b)) {
                    (_, Some(c)) => Instr::BinC(op, s(a), c),
                    (Some(c), _) if matches!(op, Bin::Add | Bin::Mul) => Instr::BinC(op, s(b), c),
                    (Some(c), _) => Instr::CBin(op, c, s(b)),
                    (None, None) => Instr::Bin(op, s(a), s(b)),
                },
            };
            slot[i] = next(&code);
            code.push(instr);
        }
        Tape {
            n_states,
            outputs: roots.iter().map(|&r| slot[r as usize]).collect(),
            code,
        }
    }

    /// Number of instructions.
    pub(crate) fn len(&self) -> usize {
        self.code.len()
    }

    /// Number of outputs.
    pub(crate) fn n_outputs(&self) -> usize {
        self.outputs.len()
    }

    /// The value of output `k` when it is a constant.
    pub(crate) fn constant(&self, k: usize) -> Option<f64> {
        let s = self.outputs[k] as usize;
        match s.checked_sub(self.n_states).map(|i| self.code[i]) {
            Some(Instr::Const(v)) => Some(v),
            _ => None,
        }
    }

    /// The slot of output `k` (see [`Tape::eval`]).
    pub(crate) fn output(&self, k: usize) -> usize {
        self.outputs[k] as usize
    }

    /// Evaluate at the states `q` into `slots` (cleared first): afterwards
    /// output k is `slots[self.output(k)]`.
    pub(crate) fn eval<S: Scalar>(&self, q: &[S], slots: &mut Vec<S>) {
        slots.clear();
        slots.reserve(self.n_states + self.code.len());
        slots.extend_from_slice(&q[..self.n_states]);
        for instr in &self.code {
            let v = |i: u32| slots[i as usize];
            let value = match *instr {
                Instr::Const(c) => S::from(c),
                Instr::Bin(op, a, b) => bin(op, v(a), v(b)),
                Instr::BinC(op, a, c) => match op {
                    Bin::Add => v(a) + c,
                    Bin::Sub => v(a) - c,
                    Bin::Mul => v(a) * c,
                    Bin::Div => v(a) / c,
                },
                Instr::CBin(op, c, a) => bin(op, S::from(c), v(a)),
                Instr::Neg(a) => -v(a),
                Instr::PowI(a, n) => v(a).powi(n),
                Instr::PowF(a, e) => v(a).powf(e),
                Instr::Pow(a, b) => pow(v(a), v(b).re()),
                Instr::Func(f, a) => f.apply(v(a)),
            };
            slots.push(value);
        }
    }
}
