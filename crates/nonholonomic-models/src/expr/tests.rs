//! The tape against a direct recursive interpretation, AD against finite
//! differences, the grammar's precedence, and the error messages.

use nonholonomic::system::Scalar;
use num_dual::Dual64;
use proptest::prelude::*;

use super::graph::pow;
use super::{ErrorKind, ExprError, Func, MAX_DEPTH, Program, Tape};

const STATES: [&str; 3] = ["x", "y", "z"];
const PARAMS: [(&str, f64); 2] = [("k", 0.75), ("p", -1.25)];

/// The tape of `texts` over the states x, y, z and the parameters k, p.
fn compile(texts: &[&str]) -> Result<Tape, ExprError> {
    let mut prog = Program::new(STATES.len(), PARAMS.len());
    for text in texts {
        prog.add(text, |name| {
            STATES
                .iter()
                .position(|s| *s == name)
                .map(|i| i as u32)
                .or_else(|| {
                    PARAMS
                        .iter()
                        .position(|(p, _)| *p == name)
                        .map(|i| (STATES.len() + i) as u32)
                })
        })?;
    }
    let params: Vec<f64> = PARAMS.iter().map(|p| p.1).collect();
    let all = 0..texts.len();
    Ok(prog
        .tapes(&params, std::slice::from_ref(&all))
        .pop()
        .expect("one tape"))
}

fn eval<S: Scalar>(tape: &Tape, q: &[S]) -> Vec<S> {
    let mut slots = Vec::new();
    tape.eval(q, &mut slots);
    (0..tape.n_outputs())
        .map(|k| tape.output(&slots, k))
        .collect()
}

fn value(text: &str) -> f64 {
    let tape = compile(&[text]).unwrap_or_else(|e| panic!("{text}: {e}"));
    eval(&tape, &[2.0, 3.0, 5.0])[0]
}

fn error(text: &str) -> ExprError {
    compile(&[text]).expect_err(text)
}

#[test]
fn precedence_and_associativity() {
    // (text, value at x = 2, y = 3, z = 5)
    let cases: &[(&str, f64)] = &[
        ("x+y*z", 17.0),
        ("x-y-z", -6.0),
        ("x-y+z", 4.0),
        ("x/y/z", 2.0 / 3.0 / 5.0),
        ("x/y*z", 2.0 / 3.0 * 5.0),
        ("x*y/z", 2.0 * 3.0 / 5.0),
        // `^` binds tighter than a sign, and is left-associative.
        ("-x^2", -4.0),
        ("-2^2", -4.0),
        ("x^y^z", 32768.0),
        ("x^2^3", 64.0),
        ("2^-1", 0.5),
        ("x^-1", 0.5),
        ("2^-2^2", 0.0625),
        ("x^-y^2", 0.015625),
        ("x*-y", -6.0),
        ("x*-y^2", -18.0),
        ("x--y", 5.0),
        ("x+-y", -1.0),
        ("x-+y", -1.0),
        ("x---x", 0.0),
        ("--x", 2.0),
        ("+x^2", 4.0),
        ("x^+2", 4.0),
        ("x^--2", 4.0),
        ("-x^-x", -0.25),
        ("-(x)^2", -4.0),
        ("(-x)^2", 4.0),
        // Functions apply to the next operand; `sin(x)^2` is sin²x.
        ("sin x", 2f64.sin()),
        ("sin(x)^2", 2f64.sin().powi(2)),
        ("sin x^2", 2f64.sin().powi(2)),
        ("-sin(x)^2", -(2f64.sin().powi(2))),
        ("sin(-x)^2", 2f64.sin().powi(2)),
        ("abs -3", 3.0),
        ("-sin -x", 2f64.sin()),
        ("log(x) - ln(x)", 0.0),
        ("2*pi*x", 4.0 * std::f64::consts::PI),
        ("1. + .5 + 1e3 + 1E+3 + 1.e3 + 2.5e-1", 3001.75),
        ("k*x + p", 0.25),
        ("0^0", 1.0),
        ("x^1.5", 2f64.powf(1.5)),
        ("x^y", 8.0),
        ("x^(y - 0.5)", 2f64.powf(2.5)),
    ];
    for (text, want) in cases {
        let got = value(text);
        assert!(
            (got - want).abs() <= 1e-15 * want.abs().max(1.0),
            "{text}: {got} vs {want}"
        );
    }
    assert!(value("(-8)^(1/3)").is_nan());
}

#[test]
fn common_subexpressions_are_computed_once_and_constants_folded() {
    let tape = compile(&["sin(x)*sin(x) + sin(x)", "sin(x) + cos(y)", "y*x + x*y"]).expect("ok");
    // sin x, sin² x, + ; cos y, + ; x y, +.
    assert_eq!(tape.len(), 7);
    // Parameters and literals fold: one instruction.
    let tape = compile(&["(k^2 + sqrt(2)*p)*x"]).expect("ok");
    assert_eq!(tape.len(), 1);
    let tape = compile(&["k*p - 3", "2"]).expect("ok");
    assert_eq!(tape.len(), 0);
    assert_eq!(tape.constant(0), Some(0.75 * -1.25 - 3.0));
    assert_eq!(tape.constant(1), Some(2.0));
}

#[test]
fn powers_keep_their_rules_for_ad_scalars() {
    // x^2 at 0: an exact integer power with derivative 0; x^0.5 at 0 has
    // an infinite (or undefined) derivative, which the model reports.
    let tape = compile(&["x^2", "x^0.5", "sqrt(x)", "x^y", "0^x"]).expect("ok");
    let q = [Dual64::new(0.0, 1.0), Dual64::from(2.0), Dual64::from(0.0)];
    let v = eval(&tape, &q);
    assert_eq!((v[0].re, v[0].eps), (0.0, 0.0));
    assert!(!(v[1].re.is_finite() && v[1].eps.is_finite()), "{:?}", v[1]);
    assert!(!v[2].eps.is_finite(), "{:?}", v[2]);
    // The exponent is a constant: no derivative through it.
    let q = [Dual64::from(2.0), Dual64::new(3.0, 1.0), Dual64::from(0.0)];
    let v = eval(&tape, &q);
    assert_eq!((v[3].re, v[3].eps), (8.0, 0.0));
    assert_eq!(v[4].re, 0.0);
}

fn message(text: &str) -> String {
    error(text).to_string()
}

#[test]
fn errors_name_the_column_what_was_found_and_what_was_expected() {
    let e = message("cos(theta) +* 2");
    assert!(e.contains("unknown symbol 'theta'"), "{e}");
    let e = message("cos(x) +* 2");
    assert_eq!(
        e,
        "column 9: found '*', expected a number, a name, a function, '(' or a sign"
    );
    let e = message("foo(x)");
    assert!(
        e.starts_with("column 1: unknown function 'foo'; the functions are sin, cos"),
        "{e}"
    );
    assert!(!e.contains("pi"), "{e}");
    let e = message("x(y)");
    assert!(e.contains("'x' is a variable, not a function"), "{e}");
    assert_eq!(message("x + w"), "column 5: unknown symbol 'w'");
    let e = message("(x + 1");
    assert_eq!(e, "column 1: found '(' without a matching ')'");
    let e = message("x + 1)");
    assert_eq!(e, "column 6: found ')' without a matching '('");
    assert_eq!(
        message("()"),
        "column 2: found ')', expected a number, a name, a function, '(' or a sign"
    );
    assert!(message("").contains("empty"), "{}", message(""));
    assert!(message("  \t").contains("empty"));
    assert_eq!(
        message("x +"),
        "column 4: found the end of the expression, expected a number, a name, a function, '(' or a sign"
    );
    assert_eq!(
        message("2x"),
        "column 2: found the name 'x', expected an operator (+ - * / ^) or the end"
    );
    assert_eq!(
        message("(x y)"),
        "column 4: found the name 'y', expected an operator (+ - * / ^) or ')'"
    );
    assert!(message("x # y").contains("column 3: found the character '#'"));
    assert!(message("x = 1").contains("'='"));
    assert!(message("1e999").contains("out of range"));
    assert!(message("sin").contains("argument"));
    assert!(
        message("x + é").contains("column 5"),
        "{}",
        message("x + é")
    );
    // One line, always.
    for text in ["cos(x) +* 2", "foo(x)", "(x", "x\n+", ""] {
        assert!(!message(text).contains('\n'), "{text}");
    }
}

#[test]
fn deep_nesting_is_an_error_not_a_stack_overflow() {
    for text in [
        format!("{}x{}", "(".repeat(100_000), ")".repeat(100_000)),
        format!("{}x", "-".repeat(100_000)),
        format!("{}x", "sin ".repeat(100_000)),
        format!("x^{}x", "-".repeat(100_000)),
    ] {
        let e = error(&text);
        assert_eq!(e.kind, ErrorKind::TooDeep, "{e}");
    }
    let ok = format!(
        "{}x{}",
        "(".repeat(MAX_DEPTH - 1),
        ")".repeat(MAX_DEPTH - 1)
    );
    assert_eq!(value(&ok), 2.0);
    // Long flat expressions are loops, not recursion.
    let long = vec!["x"; 200_000].join("+");
    assert_eq!(value(&long), 400_000.0);
    let power = format!("x{}", "^1".repeat(100_000));
    assert_eq!(value(&power), 2.0);
}

/// A random expression tree.
#[derive(Debug, Clone)]
enum E {
    Num(f64),
    Var(usize),
    Param(usize),
    Neg(Box<E>),
    Bin(char, Box<E>, Box<E>),
    Pow(Box<E>, f64),
    Func(Func, Box<E>),
}

const FUNCS: [(Func, &str); 14] = [
    (Func::Sin, "sin"),
    (Func::Cos, "cos"),
    (Func::Tan, "tan"),
    (Func::Exp, "exp"),
    (Func::Ln, "ln"),
    (Func::Ln, "log"),
    (Func::Sqrt, "sqrt"),
    (Func::Abs, "abs"),
    (Func::Sinh, "sinh"),
    (Func::Cosh, "cosh"),
    (Func::Tanh, "tanh"),
    (Func::Asin, "asin"),
    (Func::Acos, "acos"),
    (Func::Atan, "atan"),
];

impl E {
    /// Fully parenthesized text, written with the grammar's spellings.
    fn text(&self) -> String {
        match self {
            E::Num(v) => format!("{v:?}"),
            E::Var(i) => STATES[*i].to_string(),
            E::Param(i) => PARAMS[*i].0.to_string(),
            E::Neg(a) => format!("-({})", a.text()),
            E::Bin(op, a, b) => format!("({}) {op} ({})", a.text(), b.text()),
            E::Pow(a, e) => format!("({})^{e:?}", a.text()),
            E::Func(f, a) => {
                let name = FUNCS.iter().find(|(g, _)| g == f).map_or("?", |p| p.1);
                format!("{name}({})", a.text())
            }
        }
    }

    /// Direct recursive interpretation.
    fn eval<S: Scalar>(&self, q: &[S]) -> S {
        match self {
            E::Num(v) => S::from(*v),
            E::Var(i) => q[*i],
            E::Param(i) => S::from(PARAMS[*i].1),
            E::Neg(a) => -a.eval(q),
            E::Bin(op, a, b) => {
                let (a, b) = (a.eval(q), b.eval(q));
                match op {
                    '+' => a + b,
                    '-' => a - b,
                    '*' => a * b,
                    _ => a / b,
                }
            }
            E::Pow(a, e) => pow(a.eval(q), *e),
            E::Func(f, a) => f.apply(a.eval(q)),
        }
    }

    /// Direct recursive interpretation in which a subtree that reads no
    /// state is a number (evaluated in f64), as in the language.
    fn eval_ad<S: Scalar>(&self, q: &[S]) -> S {
        if !self.reads_state() {
            return S::from(self.eval::<f64>(&[]));
        }
        match self {
            E::Var(i) => q[*i],
            E::Neg(a) => -a.eval_ad(q),
            // A constant operand is a number (`S op f64`).
            E::Bin(op, a, b) if !b.reads_state() => {
                let (a, c) = (a.eval_ad(q), b.eval::<f64>(&[]));
                match op {
                    '+' => a + c,
                    '-' => a - c,
                    '*' => a * c,
                    _ => a / c,
                }
            }
            E::Bin(op @ ('+' | '*'), a, b) if !a.reads_state() => {
                let (c, b) = (a.eval::<f64>(&[]), b.eval_ad(q));
                if *op == '+' { b + c } else { b * c }
            }
            E::Bin(op, a, b) => {
                let (a, b) = (a.eval_ad(q), b.eval_ad(q));
                match op {
                    '+' => a + b,
                    '-' => a - b,
                    '*' => a * b,
                    _ => a / b,
                }
            }
            E::Pow(a, e) => pow(a.eval_ad(q), *e),
            E::Func(f, a) => f.apply(a.eval_ad(q)),
            E::Num(_) | E::Param(_) => unreachable!("constants read no state"),
        }
    }

    /// Whether the tree reads a state.
    fn reads_state(&self) -> bool {
        match self {
            E::Num(_) | E::Param(_) => false,
            E::Var(_) => true,
            E::Neg(a) | E::Pow(a, _) | E::Func(_, a) => a.reads_state(),
            E::Bin(_, a, b) => a.reads_state() || b.reads_state(),
        }
    }
}

/// Trees over every operation and function.
fn any_tree() -> impl Strategy<Value = E> {
    let leaf = prop_oneof![
        (-3.0..3.0f64).prop_map(E::Num),
        (0usize..3).prop_map(E::Var),
        (0usize..2).prop_map(E::Param),
    ];
    leaf.prop_recursive(5, 40, 2, |inner| {
        prop_oneof![
            inner.clone().prop_map(|a| E::Neg(Box::new(a))),
            (
                prop::sample::select(vec!['+', '-', '*', '/']),
                inner.clone(),
                inner.clone()
            )
                .prop_map(|(op, a, b)| E::Bin(op, Box::new(a), Box::new(b))),
            (
                inner.clone(),
                prop::sample::select(vec![2.0, 3.0, -1.0, 0.5, 1.5, 0.0])
            )
                .prop_map(|(a, e)| E::Pow(Box::new(a), e)),
            (0usize..FUNCS.len(), inner).prop_map(|(f, a)| E::Func(FUNCS[f].0, Box::new(a))),
        ]
    })
}

/// Trees of smooth, bounded functions (for finite differences).
fn smooth_tree() -> impl Strategy<Value = E> {
    let leaf = prop_oneof![
        (-2.0..2.0f64).prop_map(E::Num),
        (0usize..3).prop_map(E::Var),
        (0usize..2).prop_map(E::Param),
    ];
    leaf.prop_recursive(4, 24, 2, |inner| {
        prop_oneof![
            inner.clone().prop_map(|a| E::Neg(Box::new(a))),
            (
                prop::sample::select(vec!['+', '-', '*']),
                inner.clone(),
                inner.clone()
            )
                .prop_map(|(op, a, b)| E::Bin(op, Box::new(a), Box::new(b))),
            // a / (2 + sin b) and tanh/atan keep everything smooth and bounded.
            (inner.clone(), inner.clone()).prop_map(|(a, b)| E::Bin(
                '/',
                Box::new(a),
                Box::new(E::Bin(
                    '+',
                    Box::new(E::Num(2.0)),
                    Box::new(E::Func(Func::Sin, Box::new(b)))
                ))
            )),
            (inner.clone(), prop::sample::select(vec![2.0, 3.0]))
                .prop_map(|(a, e)| E::Pow(Box::new(a), e)),
            (
                prop::sample::select(vec![Func::Sin, Func::Cos, Func::Tanh, Func::Atan]),
                inner
            )
                .prop_map(|(f, a)| E::Func(f, Box::new(a))),
        ]
    })
}

fn close(a: f64, b: f64, tol: f64) -> bool {
    (a.is_nan() && b.is_nan()) || a == b || (a - b).abs() <= tol * a.abs().max(b.abs()).max(1.0)
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 500, ..ProptestConfig::default() })]

    /// The tape (hash-consed, folded, fused) computes what the tree says,
    /// in f64 to the last bit and in Dual64 to rounding.
    #[test]
    fn tape_agrees_with_direct_interpretation(
        trees in prop::collection::vec(any_tree(), 1..4),
        q in prop::array::uniform3(-2.0..2.0f64),
    ) {
        let texts: Vec<String> = trees.iter().map(E::text).collect();
        let refs: Vec<&str> = texts.iter().map(String::as_str).collect();
        let tape = compile(&refs).map_err(|e| TestCaseError::fail(format!("{texts:?}: {e}")))?;
        let got = eval(&tape, &q);
        for (k, t) in trees.iter().enumerate() {
            let want = t.eval(&q);
            prop_assert!(
                got[k] == want || (got[k].is_nan() && want.is_nan()),
                "{}: {} vs {}", texts[k], got[k], want
            );
            prop_assert_eq!(tape.constant(k).is_some(), !t.reads_state(), "{}", &texts[k]);
        }
        for i in 0..3 {
            let qd: Vec<Dual64> = (0..3)
                .map(|j| Dual64::new(q[j], if i == j { 1.0 } else { 0.0 }))
                .collect();
            let got = eval(&tape, &qd);
            for (k, t) in trees.iter().enumerate() {
                let want = t.eval_ad(&qd);
                prop_assert!(close(got[k].re, want.re, 1e-15), "{}: {:?} vs {:?}", texts[k], got[k], want);
                // A folded constant has derivative 0 where the recursive
                // interpretation may give 0·∞ = NaN.
                if want.eps.is_finite() {
                    prop_assert!(close(got[k].eps, want.eps, 1e-12), "{}: d/dq{} {:?} vs {:?}", texts[k], i, got[k], want);
                }
            }
        }
    }

    /// Exact derivatives from the tape agree with central differences.
    #[test]
    fn tape_derivatives_agree_with_finite_differences(
        tree in smooth_tree(),
        q in prop::array::uniform3(-1.5..1.5f64),
    ) {
        let text = tree.text();
        let tape = compile(&[&text]).map_err(|e| TestCaseError::fail(format!("{text}: {e}")))?;
        for i in 0..3 {
            let qd: Vec<Dual64> = (0..3)
                .map(|j| Dual64::new(q[j], if i == j { 1.0 } else { 0.0 }))
                .collect();
            let d = eval(&tape, &qd)[0].eps;
            let central = |h: f64| {
                let (mut qp, mut qm) = (q, q);
                qp[i] += h;
                qm[i] -= h;
                (eval(&tape, &qp)[0] - eval(&tape, &qm)[0]) / (2.0 * h)
            };
            // Richardson-extrapolated central differences, with their own
            // error estimate in the tolerance.
            let (coarse, fine) = (central(2e-4), central(1e-4));
            let fd = (4.0 * fine - coarse) / 3.0;
            let scale = eval(&tape, &q)[0].abs().max(d.abs()).max(1.0);
            prop_assert!(
                (d - fd).abs() <= 1e-6 * scale + (fine - coarse).abs(),
                "{text}: d/dq{i} {d} vs {fd} ({coarse}, {fine})"
            );
        }
    }
}
