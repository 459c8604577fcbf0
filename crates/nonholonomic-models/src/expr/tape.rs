//! A flat SSA instruction tape, evaluated for any [`Scalar`].

use nonholonomic::system::Scalar;

use super::Func;
use super::graph::{Bin, Graph, Node, pow};

/// One instruction; its result is the next slot. `u32` operands are slots,
/// `f64` operands constants folded at compile time. The variants are flat
/// (one dispatch per instruction).
#[derive(Debug, Clone, Copy, PartialEq)]
enum Instr {
    Const(f64),
    Add(u32, u32),
    Sub(u32, u32),
    Mul(u32, u32),
    Div(u32, u32),
    AddC(u32, f64),
    /// `a - c`.
    SubC(u32, f64),
    MulC(u32, f64),
    /// `a / c`.
    DivC(u32, f64),
    /// `c - a`.
    CSub(f64, u32),
    /// `c / a`.
    CDiv(f64, u32),
    /// `a * c + d` (two roundings, as written).
    MulAddC(u32, f64, f64),
    Neg(u32),
    PowI(u32, i32),
    PowF(u32, f64),
    /// `a^b` with a variable exponent (taken as a constant: its real part).
    Pow(u32, u32),
    Sin(u32),
    Cos(u32),
    Tan(u32),
    Exp(u32),
    Ln(u32),
    Sqrt(u32),
    Abs(u32),
    Sinh(u32),
    Cosh(u32),
    Tanh(u32),
    Asin(u32),
    Acos(u32),
    Atan(u32),
}

/// Where an output is found after [`Tape::eval_into`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum Output {
    /// In this slot.
    Slot(u32),
    /// A constant.
    Const(f64),
}

/// Instructions computing some outputs from the n state coordinates: slots
/// `0..n` hold the states, slot `n + k` the result of instruction `k`.
#[derive(Debug, Clone, PartialEq, Default)]
pub(crate) struct Tape {
    n_states: usize,
    code: Vec<Instr>,
    outputs: Vec<Output>,
}

fn func(f: Func, a: u32) -> Instr {
    match f {
        Func::Sin => Instr::Sin(a),
        Func::Cos => Instr::Cos(a),
        Func::Tan => Instr::Tan(a),
        Func::Exp => Instr::Exp(a),
        Func::Ln => Instr::Ln(a),
        Func::Sqrt => Instr::Sqrt(a),
        Func::Abs => Instr::Abs(a),
        Func::Sinh => Instr::Sinh(a),
        Func::Cosh => Instr::Cosh(a),
        Func::Tanh => Instr::Tanh(a),
        Func::Asin => Instr::Asin(a),
        Func::Acos => Instr::Acos(a),
        Func::Atan => Instr::Atan(a),
    }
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
        // Liveness and uses; a constant operand of an arithmetic instruction
        // is an immediate, not a slot, and a constant output needs no slot.
        let mut uses = vec![0u32; nodes.len()];
        for &r in roots {
            if konst(r).is_none() {
                uses[r as usize] += 1;
            }
        }
        for i in (0..nodes.len()).rev() {
            if uses[i] == 0 {
                continue;
            }
            let mut mark = |id: u32| uses[id as usize] += 1;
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
        let mut code: Vec<Instr> = Vec::new();
        let mut at = vec![usize::MAX; nodes.len()];
        for (i, node) in nodes.iter().enumerate() {
            if uses[i] == 0 {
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
                Node::Func(f, a) => func(f, s(a)),
                Node::Pow(a, b) => match konst(b) {
                    Some(e) if e.fract() == 0.0 && e.abs() <= f64::from(i32::MAX) => {
                        Instr::PowI(s(a), e as i32)
                    }
                    Some(e) => Instr::PowF(s(a), e),
                    None => Instr::Pow(s(a), s(b)),
                },
                Node::Bin(op, a, b) => match (op, konst(a), konst(b)) {
                    (Bin::Add, _, Some(c)) | (Bin::Add, Some(c), _) => {
                        let x = if konst(b).is_some() { a } else { b };
                        // x * c1 + c2, where x * c1 is used only here.
                        let k = at[x as usize];
                        match code.get(k) {
                            Some(&Instr::MulC(y, c1))
                                if uses[x as usize] == 1 && k + 1 == code.len() =>
                            {
                                code.pop();
                                Instr::MulAddC(y, c1, c)
                            }
                            _ => Instr::AddC(s(x), c),
                        }
                    }
                    (Bin::Mul, _, Some(c)) => Instr::MulC(s(a), c),
                    (Bin::Mul, Some(c), _) => Instr::MulC(s(b), c),
                    (Bin::Sub, _, Some(c)) => Instr::SubC(s(a), c),
                    (Bin::Sub, Some(c), _) => Instr::CSub(c, s(b)),
                    (Bin::Div, _, Some(c)) => Instr::DivC(s(a), c),
                    (Bin::Div, Some(c), _) => Instr::CDiv(c, s(b)),
                    (Bin::Add, None, None) => Instr::Add(s(a), s(b)),
                    (Bin::Sub, None, None) => Instr::Sub(s(a), s(b)),
                    (Bin::Mul, None, None) => Instr::Mul(s(a), s(b)),
                    (Bin::Div, None, None) => Instr::Div(s(a), s(b)),
                },
            };
            at[i] = code.len();
            slot[i] = u32::try_from(n_states + code.len()).unwrap_or(u32::MAX);
            code.push(instr);
        }
        let outputs = roots
            .iter()
            .map(|&r| match konst(r) {
                Some(c) => Output::Const(c),
                None => Output::Slot(slot[r as usize]),
            })
            .collect();
        Tape {
            n_states,
            code,
            outputs,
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
        match self.outputs[k] {
            Output::Const(v) => Some(v),
            Output::Slot(_) => None,
        }
    }

    /// Output `k` of an evaluation into `slots`.
    #[inline]
    pub(crate) fn output<S: Scalar>(&self, slots: &[S], k: usize) -> S {
        match self.outputs[k] {
            Output::Slot(s) => slots[s as usize],
            Output::Const(c) => S::from(c),
        }
    }

    /// Number of slots an evaluation fills (states and instructions).
    pub(crate) fn n_slots(&self) -> usize {
        self.n_states + self.code.len()
    }

    /// Evaluate at the states `q` into `slots` (resized to [`Tape::n_slots`]).
    pub(crate) fn eval<S: Scalar>(&self, q: &[S], slots: &mut Vec<S>) {
        slots.clear();
        slots.resize(self.n_slots(), S::from(0.0));
        self.eval_into(q, slots);
    }

    /// Evaluate at the states `q` into `slots`, which has at least
    /// [`Tape::n_slots`] entries; read the results with [`Tape::output`].
    #[inline]
    pub(crate) fn eval_into<S: Scalar>(&self, q: &[S], slots: &mut [S]) {
        let n = self.n_states;
        slots[..n].copy_from_slice(&q[..n]);
        let slots = &mut slots[..n + self.code.len()];
        for (k, instr) in self.code.iter().enumerate() {
            let v = |i: u32| slots[i as usize];
            slots[n + k] = match *instr {
                Instr::Const(c) => S::from(c),
                Instr::Add(a, b) => v(a) + v(b),
                Instr::Sub(a, b) => v(a) - v(b),
                Instr::Mul(a, b) => v(a) * v(b),
                Instr::Div(a, b) => v(a) / v(b),
                Instr::AddC(a, c) => v(a) + c,
                Instr::SubC(a, c) => v(a) - c,
                Instr::MulC(a, c) => v(a) * c,
                Instr::DivC(a, c) => v(a) / c,
                Instr::CSub(c, a) => S::from(c) - v(a),
                Instr::CDiv(c, a) => S::from(c) / v(a),
                Instr::MulAddC(a, c, d) => v(a) * c + d,
                Instr::Neg(a) => -v(a),
                Instr::PowI(a, n) => v(a).powi(n),
                Instr::PowF(a, e) => v(a).powf(e),
                Instr::Pow(a, b) => pow(v(a), v(b).re()),
                Instr::Sin(a) => v(a).sin(),
                Instr::Cos(a) => v(a).cos(),
                Instr::Tan(a) => v(a).tan(),
                Instr::Exp(a) => v(a).exp(),
                Instr::Ln(a) => v(a).ln(),
                Instr::Sqrt(a) => v(a).sqrt(),
                Instr::Abs(a) => v(a).abs(),
                Instr::Sinh(a) => v(a).sinh(),
                Instr::Cosh(a) => v(a).cosh(),
                Instr::Tanh(a) => v(a).tanh(),
                Instr::Asin(a) => v(a).asin(),
                Instr::Acos(a) => v(a).acos(),
                Instr::Atan(a) => v(a).atan(),
            };
        }
    }
}
