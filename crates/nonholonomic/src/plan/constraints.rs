//! Limits a plan must respect on the whole horizon t ∈ [0, T] (issue 13):
//!
//! ```text
//! state bounds   lo ≤ qᵢ(t) ≤ hi,
//! input bounds   lo ≤ uⱼ(t) ≤ hi,       u(t) = Φ(t)λ (linear in λ),
//! path limits    h(q(t)) ≥ 0            (obstacles, workspaces, ...),
//! ```
//!
//! as data ([`Constraints`]), each split into scalar functions
//! γ(t, λ) ≥ 0 (qᵢ − lo, hi − qᵢ, uⱼ − lo, hi − uⱼ, h(q)) whose λ-gradients are
//! exact: ∇λ qᵢ(t) is row i of the sensitivity S(t) = ∂q(t)/∂λ
//! ([`crate::sim::sensitivities_at`]), ∇λ uⱼ(t) = φ(t) on input j's block
//! of λ, and ∇λ h(q(t)) = ∇h(q)ᵀ S(t) with ∇h from the
//! [`PathConstraint`] (exact AD in the model crate's expression language).
//!
//! [`check`] evaluates every constraint on a dense grid (at least
//! [`CHECK_POINTS`] + 1 equally spaced times and every step the integrator
//! takes) and reports the smallest margin of each with its time: a plan is
//! converged only if the worst violation there is at most
//! [`VIOLATION_TOL`].

use std::fmt;
use std::sync::Arc;

use nalgebra::DMatrix;
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::param::Parametrization;
use crate::sim::{self, IntegratorOptions};
use crate::system::ControlAffine;

/// Largest violation max(0, −γ) on the dense check grid of a plan reported
/// converged.
pub const VIOLATION_TOL: f64 = 1e-6;
/// Equally spaced intervals of the dense check grid (the integrator's steps
/// are added to it).
pub const CHECK_POINTS: usize = 1000;

/// A path constraint h(q) ≥ 0 on the state, with its exact gradient.
///
/// The model crate implements it for expressions of the model-file
/// language; any closed form works:
///
/// ```
/// use nonholonomic::plan::PathConstraint;
/// /// Stay outside the unit disc: x² + y² − 1 ≥ 0.
/// struct OutsideDisc;
/// impl PathConstraint for OutsideDisc {
///     fn value(&self, q: &[f64]) -> f64 { q[0] * q[0] + q[1] * q[1] - 1.0 }
///     fn value_gradient(&self, q: &[f64], grad: &mut [f64]) -> f64 {
///         grad.fill(0.0);
///         grad[0] = 2.0 * q[0];
///         grad[1] = 2.0 * q[1];
///         self.value(q)
///     }
/// }
/// assert_eq!(OutsideDisc.value(&[2.0, 0.0, 0.0]), 3.0);
/// ```
pub trait PathConstraint: Send + Sync {
    /// h(q).
    fn value(&self, q: &[f64]) -> f64;
    /// h(q), writing ∇h(q) (n entries) into `grad`.
    fn value_gradient(&self, q: &[f64], grad: &mut [f64]) -> f64;
    /// ∇²h(q) (n × n), used only in the Lagrangian Hessian of the
    /// minimum-energy SQP: it affects the convergence rate, never the
    /// feasibility or the reported KKT residual. The default is central
    /// differences of the exact gradient (step 1e-6·max(1, |qₖ|),
    /// symmetrized).
    fn hessian(&self, q: &[f64]) -> DMatrix<f64> {
        let n = q.len();
        let mut h = DMatrix::zeros(n, n);
        let mut x = q.to_vec();
        let (mut gp, mut gm) = (vec![0.0; n], vec![0.0; n]);
        for k in 0..n {
            let step = 1e-6 * q[k].abs().max(1.0);
            x[k] = q[k] + step;
            self.value_gradient(&x, &mut gp);
            x[k] = q[k] - step;
            self.value_gradient(&x, &mut gm);
            x[k] = q[k];
            for i in 0..n {
                h[(i, k)] = (gp[i] - gm[i]) / (2.0 * step);
            }
        }
        (&h + h.transpose()) * 0.5
    }
    /// The state coordinates h reads (indices into q), if known; `None`
    /// (the default) means unknown. Pictures use it: a constraint that
    /// reads only the two coordinates of a ground-track drawing is drawn
    /// there as an obstacle (its region h < 0).
    fn reads(&self) -> Option<Vec<usize>> {
        None
    }
}

/// A bound lo ≤ v ≤ hi on one state or input coordinate (either side may be
/// absent).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Bound {
    /// The coordinate's name (for reports).
    pub name: String,
    /// Its index among the states (or inputs).
    pub index: usize,
    /// Lower bound.
    pub lower: Option<f64>,
    /// Upper bound.
    pub upper: Option<f64>,
}

impl Bound {
    fn describe(&self) -> String {
        match (self.lower, self.upper) {
            (Some(lo), Some(hi)) => format!("{lo} <= {} <= {hi}", self.name),
            (Some(lo), None) => format!("{} >= {lo}", self.name),
            (None, Some(hi)) => format!("{} <= {hi}", self.name),
            (None, None) => format!("{} free", self.name),
        }
    }
}

/// A named path constraint h(q) ≥ 0.
#[derive(Clone)]
pub struct PathLimit {
    /// Its name (for reports).
    pub name: String,
    /// The text of h (for reports), e.g. the expression.
    pub text: String,
    /// h with its gradient.
    pub h: Arc<dyn PathConstraint>,
}

impl fmt::Debug for PathLimit {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "PathLimit({}: {} >= 0)", self.name, self.text)
    }
}

/// Every limit of a plan. Empty (the default): an unconstrained plan.
#[derive(Debug, Clone, Default)]
pub struct Constraints {
    /// lo ≤ qᵢ(t) ≤ hi.
    pub state_bounds: Vec<Bound>,
    /// lo ≤ uⱼ(t) ≤ hi.
    pub input_bounds: Vec<Bound>,
    /// h(q(t)) ≥ 0.
    pub path: Vec<PathLimit>,
}

/// What a constraint limits.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ConstraintKind {
    /// A state bound.
    StateBound,
    /// An input bound.
    InputBound,
    /// A path constraint h(q) ≥ 0.
    Path,
}

impl ConstraintKind {
    /// The serialized name.
    pub fn as_str(self) -> &'static str {
        match self {
            ConstraintKind::StateBound => "state_bound",
            ConstraintKind::InputBound => "input_bound",
            ConstraintKind::Path => "path",
        }
    }
}

/// The smallest margin of one constraint on the check grid.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ConstraintMargin {
    /// The constraint's name (the coordinate of a bound).
    pub name: String,
    /// What it limits.
    pub kind: ConstraintKind,
    /// The constraint written out, e.g. `0.3 <= theta2 <= 2.8`.
    pub description: String,
    /// min over the grid of the margin (qᵢ − lo, hi − qᵢ, h(q), ...):
    /// negative where violated.
    pub margin: f64,
    /// Where it is attained (s).
    pub t: f64,
}

/// The constraints of a plan checked on the dense grid (`plan --json`'s
/// `constraints` and `max_constraint_violation`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ConstraintReport {
    /// Per constraint, in the order state bounds, input bounds, path limits.
    pub constraints: Vec<ConstraintMargin>,
    /// max(0, −min margin) over all constraints.
    pub max_constraint_violation: f64,
    /// Time points checked (grid + integrator steps).
    pub checked_points: usize,
    /// The largest violation a converged plan may have.
    pub tolerance: f64,
    /// Sample times the planner enforced the constraints at (0 when the
    /// unconstrained plan satisfied them already).
    pub planner_samples: usize,
}

impl ConstraintReport {
    /// The constraint with the smallest margin.
    pub fn worst(&self) -> Option<&ConstraintMargin> {
        self.constraints
            .iter()
            .min_by(|a, b| a.margin.total_cmp(&b.margin))
    }
    /// Whether every constraint holds within the tolerance.
    pub fn satisfied(&self) -> bool {
        self.max_constraint_violation <= self.tolerance
    }
    /// "worst violation 3.1e-2 of 'theta2' (state_bound 0.3 <= theta2 <= 2.8) at t = 0.41 s".
    pub fn violation_sentence(&self) -> String {
        match self.worst() {
            Some(w) => format!(
                "worst violation {:.2e} of '{}' ({} {}) at t = {:.4} s",
                -w.margin,
                w.name,
                w.kind.as_str(),
                w.description,
                w.t
            ),
            None => "no constraints".into(),
        }
    }
}

/// One scalar function γ ≥ 0 of a constraint.
#[derive(Debug, Clone, Copy)]
pub(crate) enum Row {
    StateLower(usize, f64),
    StateUpper(usize, f64),
    InputLower(usize, f64),
    InputUpper(usize, f64),
    Path(usize),
}

impl Constraints {
    /// Whether there is no constraint.
    pub fn is_empty(&self) -> bool {
        self.state_bounds.is_empty() && self.input_bounds.is_empty() && self.path.is_empty()
    }

    /// Number of constraints (a two-sided bound counts once).
    pub fn len(&self) -> usize {
        self.state_bounds.len() + self.input_bounds.len() + self.path.len()
    }

    /// Check the constraints against the system and the task: indices in
    /// range, finite bounds with lo ≤ hi, and a start (and, on coordinates
    /// that are not angles, a goal) that satisfies every state constraint.
    pub fn validate<M: ControlAffine + ?Sized>(
        &self,
        sys: &M,
        start: &[f64],
        goal: Option<&[f64]>,
    ) -> Result<()> {
        let bad = |what: String, reason: String| Error::InvalidOption { what, reason };
        for (bounds, size, kind) in [
            (&self.state_bounds, sys.nx(), "state"),
            (&self.input_bounds, sys.nu(), "input"),
        ] {
            for b in bounds {
                let what = format!("bound on {kind} '{}'", b.name);
                if b.index >= size {
                    return Err(bad(what, format!("index {} is out of range", b.index)));
                }
                if b.lower.is_none() && b.upper.is_none() {
                    return Err(bad(what, "gives neither a lower nor an upper limit".into()));
                }
                for v in [b.lower, b.upper].into_iter().flatten() {
                    if !v.is_finite() {
                        return Err(bad(what, format!("{v} is not a finite number")));
                    }
                }
                if let (Some(lo), Some(hi)) = (b.lower, b.upper)
                    && lo > hi
                {
                    return Err(bad(
                        what,
                        format!("the lower limit {lo} exceeds the upper {hi}"),
                    ));
                }
            }
        }
        let mut points = vec![("start", start)];
        if let Some(g) = goal {
            points.push(("goal", g));
        }
        for (which, q) in points {
            for b in &self.state_bounds {
                if which == "goal" && sys.is_angle(b.index) {
                    continue;
                }
                let v = q[b.index];
                if b.lower.is_some_and(|lo| v < lo) || b.upper.is_some_and(|hi| v > hi) {
                    return Err(bad(
                        format!("bound on state '{}'", b.name),
                        format!("the {which} has {} = {v}, outside {}", b.name, b.describe()),
                    ));
                }
            }
            for c in &self.path {
                let v = c.h.value(q);
                if v.is_nan() || v < 0.0 {
                    return Err(bad(
                        format!("constraint '{}'", c.name),
                        format!("the {which} violates {} >= 0 (value {v:.6e})", c.text),
                    ));
                }
            }
        }
        Ok(())
    }

    /// The scalar rows γ ≥ 0, with the constraint each belongs to.
    pub(crate) fn rows(&self) -> Vec<(Row, usize)> {
        let mut out = Vec::new();
        let mut k = 0;
        for b in &self.state_bounds {
            if let Some(lo) = b.lower {
                out.push((Row::StateLower(b.index, lo), k));
            }
            if let Some(hi) = b.upper {
                out.push((Row::StateUpper(b.index, hi), k));
            }
            k += 1;
        }
        for b in &self.input_bounds {
            if let Some(lo) = b.lower {
                out.push((Row::InputLower(b.index, lo), k));
            }
            if let Some(hi) = b.upper {
                out.push((Row::InputUpper(b.index, hi), k));
            }
            k += 1;
        }
        for i in 0..self.path.len() {
            out.push((Row::Path(i), k));
            k += 1;
        }
        out
    }

    /// γ of `row` at (q, u) as a margin: a value that cannot be computed
    /// (NaN, e.g. a path expression outside its domain) counts as an
    /// unbounded violation, −∞, so that a check never passes it.
    pub(crate) fn margin(&self, row: Row, q: &[f64], u: &[f64]) -> f64 {
        as_margin(self.value(row, q, u))
    }

    /// γ of `row` at (q, u).
    pub(crate) fn value(&self, row: Row, q: &[f64], u: &[f64]) -> f64 {
        match row {
            Row::StateLower(i, lo) => q[i] - lo,
            Row::StateUpper(i, hi) => hi - q[i],
            Row::InputLower(j, lo) => u[j] - lo,
            Row::InputUpper(j, hi) => hi - u[j],
            Row::Path(c) => self.path[c].h.value(q),
        }
    }

    /// γ of `row` at time t and its λ-gradient, from q(t), S(t) = ∂q/∂λ,
    /// u(t) and the basis values φ(t) (p per input).
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn linearize(
        &self,
        row: Row,
        q: &[f64],
        s: &DMatrix<f64>,
        u: &[f64],
        phi: &[f64],
        grad: &mut [f64],
        scratch: &mut [f64],
    ) -> f64 {
        grad.fill(0.0);
        let nb = phi.len();
        match row {
            Row::StateLower(i, _) | Row::StateUpper(i, _) => {
                let sign = if matches!(row, Row::StateLower(..)) {
                    1.0
                } else {
                    -1.0
                };
                for (g, v) in grad.iter_mut().zip(s.row(i).iter()) {
                    *g = sign * v;
                }
            }
            Row::InputLower(j, _) | Row::InputUpper(j, _) => {
                let sign = if matches!(row, Row::InputLower(..)) {
                    1.0
                } else {
                    -1.0
                };
                for (g, f) in grad[j * nb..(j + 1) * nb].iter_mut().zip(phi) {
                    *g = sign * f;
                }
            }
            Row::Path(c) => {
                let v = self.path[c].h.value_gradient(q, scratch);
                for (k, g) in grad.iter_mut().enumerate() {
                    *g = (0..q.len()).map(|i| scratch[i] * s[(i, k)]).sum();
                }
                return v;
            }
        }
        self.value(row, q, u)
    }

    /// ∇²γ of `row` (p × p) at a sample with the second-order flow there
    /// (q, S and ∇²qᵢ): ±∇²qᵢ for a state bound, 0 for an input bound,
    /// Sᵀ∇²h S + Σᵢ ∂ᵢh ∇²qᵢ for a path constraint.
    pub(crate) fn curvature(&self, row: Row, so: &sim::SecondOrderFlow) -> Option<DMatrix<f64>> {
        let (w, explicit) = self.curvature_parts(row, &so.state, &so.jacobian)?;
        let mut out = so.contract(&w);
        if let Some(e) = explicit {
            out += e;
        }
        Some(out)
    }

    /// ∇²γ of `row` at a sample as Σᵢ wᵢ∇²qᵢ plus an explicit part, from q
    /// and S = ∂q/∂λ there: (±eᵢ, none) for a state bound, (∇h, Sᵀ∇²h S) for
    /// a path constraint, `None` for an input bound (linear in λ).
    pub(crate) fn curvature_parts(
        &self,
        row: Row,
        q: &[f64],
        s: &DMatrix<f64>,
    ) -> Option<(Vec<f64>, Option<DMatrix<f64>>)> {
        let unit = |i: usize, sign: f64| {
            let mut w = vec![0.0; q.len()];
            w[i] = sign;
            w
        };
        match row {
            Row::StateLower(i, _) => Some((unit(i, 1.0), None)),
            Row::StateUpper(i, _) => Some((unit(i, -1.0), None)),
            Row::InputLower(..) | Row::InputUpper(..) => None,
            Row::Path(c) => {
                let h = &self.path[c].h;
                let mut grad = vec![0.0; q.len()];
                h.value_gradient(q, &mut grad);
                let hq = h.hessian(q);
                Some((grad, Some(s.transpose() * hq * s)))
            }
        }
    }

    pub(crate) fn margins_template(&self) -> Vec<ConstraintMargin> {
        let mut out = Vec::new();
        for (bounds, kind) in [
            (&self.state_bounds, ConstraintKind::StateBound),
            (&self.input_bounds, ConstraintKind::InputBound),
        ] {
            for b in bounds {
                out.push(ConstraintMargin {
                    name: b.name.clone(),
                    kind,
                    description: b.describe(),
                    margin: f64::INFINITY,
                    t: 0.0,
                });
            }
        }
        for c in &self.path {
            out.push(ConstraintMargin {
                name: c.name.clone(),
                kind: ConstraintKind::Path,
                description: format!("{} >= 0", c.text),
                margin: f64::INFINITY,
                t: 0.0,
            });
        }
        out
    }
}

/// Local minima of a constraint on the check grid below this value are
/// located exactly between their neighbours.
const REFINE_BELOW: f64 = 1e-2;

/// Largest number of function evaluations of that search.
const SEARCH_EVALS: usize = 40;

/// A constraint value as a margin: NaN (not computable) is −∞, a violation
/// without bound.
pub(crate) fn as_margin(v: f64) -> f64 {
    if v.is_nan() { f64::NEG_INFINITY } else { v }
}

/// The minimum of f on [a, b] by Brent's method (successive parabolic
/// interpolation safeguarded by golden-section steps; Brent 1973, ch. 5),
/// started from the known point `best` (the grid's minimum) and stopped
/// when the bracket is within 2·(2e-8·|t| + 1e-12) of it; returns the best
/// point seen. On the smooth γ(t) between two check points it needs 5–10
/// evaluations where the golden-section search it replaces took 32 (each a
/// short integration; the searches were a quarter of the dense check).
fn brent_minimum(
    mut f: impl FnMut(f64) -> Result<f64>,
    a: f64,
    b: f64,
    best: (f64, f64),
) -> Result<(f64, f64)> {
    if b <= a || b.is_nan() || a.is_nan() {
        return Ok(best);
    }
    const CGOLD: f64 = 0.381_966_011_250_105;
    let (mut a, mut b) = (a, b);
    let (mut x, mut fx) = best;
    if !(x > a && x < b) {
        x = a + CGOLD * (b - a);
        fx = f(x)?;
    }
    let (mut w, mut fw, mut v, mut fv) = (x, fx, x, fx);
    let (mut d, mut e) = (0.0_f64, 0.0_f64);
    let mut found = if fx < best.1 { (x, fx) } else { best };
    for _ in 0..SEARCH_EVALS {
        let xm = 0.5 * (a + b);
        let tol1 = 2e-8 * x.abs() + 1e-12;
        let tol2 = 2.0 * tol1;
        if (x - xm).abs() <= tol2 - 0.5 * (b - a) {
            break;
        }
        let golden = |x: f64| {
            let e = if x >= xm { a - x } else { b - x };
            (CGOLD * e, e)
        };
        if e.abs() > tol1 && fx.is_finite() && fw.is_finite() && fv.is_finite() {
            let r = (x - w) * (fx - fv);
            let mut q = (x - v) * (fx - fw);
            let mut p = (x - v) * q - (x - w) * r;
            q = 2.0 * (q - r);
            if q > 0.0 {
                p = -p;
            }
            q = q.abs();
            let etemp = e;
            e = d;
            if p.abs() >= (0.5 * q * etemp).abs() || p <= q * (a - x) || p >= q * (b - x) {
                (d, e) = golden(x);
            } else {
                d = p / q;
                let u = x + d;
                if u - a < tol2 || b - u < tol2 {
                    d = tol1.copysign(xm - x);
                }
            }
        } else {
            (d, e) = golden(x);
        }
        let u = if d.abs() >= tol1 {
            x + d
        } else {
            x + tol1.copysign(d)
        };
        let fu = f(u)?;
        if fu < found.1 {
            found = (u, fu);
        }
        if fu <= fx {
            if u >= x {
                a = x;
            } else {
                b = x;
            }
            (v, fv, w, fw, x, fx) = (w, fw, x, fx, u, fu);
        } else {
            if u < x {
                a = u;
            } else {
                b = u;
            }
            if fu <= fw || w == x {
                (v, fv, w, fw) = (w, fw, u, fu);
            } else if fu <= fv || v == x || v == w {
                (v, fv) = (u, fu);
            }
        }
    }
    Ok(found)
}

/// The outcome of [`check`]: the report and, per scalar row, the times of
/// the local minima of γ below `threshold` (where the planner's grid needs
/// more samples).
pub(crate) struct Checked {
    pub report: ConstraintReport,
    pub low_times: Vec<f64>,
    /// The integrated state at T (`None` from a check that did not
    /// integrate).
    pub end: Option<Vec<f64>>,
}

/// Check every constraint along u = Φλ on the dense grid: [`CHECK_POINTS`]
/// plus one equally spaced times, the basis breakpoints and every step the
/// integrator takes (at `opts`), with each near-active local minimum
/// located exactly between its neighbours (Brent's search on the
/// integrated trajectory).
pub fn check<M: ControlAffine + ?Sized>(
    sys: &M,
    param: &Parametrization,
    lambda: &[f64],
    q0: &[f64],
    constraints: &Constraints,
    opts: &IntegratorOptions,
) -> Result<ConstraintReport> {
    check_grid(sys, param, lambda, q0, constraints, opts, 0.0, CHECK_POINTS).map(|c| c.report)
}

#[allow(clippy::too_many_arguments)]
pub(crate) fn check_grid<M: ControlAffine + ?Sized>(
    sys: &M,
    param: &Parametrization,
    lambda: &[f64],
    q0: &[f64],
    constraints: &Constraints,
    opts: &IntegratorOptions,
    threshold: f64,
    points: usize,
) -> Result<Checked> {
    let t_end = param.horizon();
    let times: Vec<f64> = (0..=points)
        .map(|k| (t_end * k as f64 / points as f64).min(t_end))
        .collect();
    let (ts, qs) = sim::sample_with_steps(sys, param, lambda, q0, &times, opts)?;
    let rows = constraints.rows();
    let mut margins = constraints.margins_template();
    let mut phi = vec![0.0; param.basis().len()];
    let mut u = vec![0.0; sys.nu()];
    let mut values = vec![vec![0.0; ts.len()]; rows.len()];
    // The inputs only for input bounds (state bounds and path constraints
    // read q alone): the disc example's check −0.44 M of 2.7 M instructions.
    let inputs = rows
        .iter()
        .any(|(r, _)| matches!(r, Row::InputLower(..) | Row::InputUpper(..)));
    for (i, (t, q)) in ts.iter().zip(&qs).enumerate() {
        if inputs {
            param.eval(*t, lambda, &mut phi, &mut u);
        }
        for (r, (row, k)) in rows.iter().enumerate() {
            let v = constraints.margin(*row, q, &u);
            values[r][i] = v;
            if v < margins[*k].margin {
                margins[*k].margin = v;
                margins[*k].t = *t;
            }
        }
    }
    // Each local minimum below REFINE_BELOW is located between its two
    // neighbours by Brent's search on the exact γ(t) (u(t) from the
    // basis, q(t) by integrating from the left neighbour), so that a dip
    // between check points is measured, not missed.
    let mut low_times = Vec::new();
    let last = ts.len().saturating_sub(1);
    for (r, vals) in values.iter().enumerate() {
        let (row, k) = rows[r];
        for i in 0..vals.len() {
            let left = if i > 0 { vals[i - 1] } else { f64::INFINITY };
            let right = if i < last { vals[i + 1] } else { f64::INFINITY };
            if !(vals[i] <= left && vals[i] < right) || vals[i] >= REFINE_BELOW {
                continue;
            }
            let (ia, ib) = (i.saturating_sub(1), (i + 1).min(last));
            let gamma = |t: f64| -> Result<f64> {
                let mut pu = vec![0.0; phi.len()];
                let mut uu = vec![0.0; u.len()];
                if inputs {
                    param.eval(t, lambda, &mut pu, &mut uu);
                }
                let q = match row {
                    Row::InputLower(..) | Row::InputUpper(..) => qs[i].clone(),
                    _ => sim::state_between(sys, param, lambda, (ts[ia], &qs[ia]), t, opts)?,
                };
                Ok(constraints.margin(row, &q, &uu))
            };
            let (tm, vm) = brent_minimum(gamma, ts[ia], ts[ib], (ts[i], vals[i]))?;
            if vm < margins[k].margin {
                margins[k].margin = vm;
                margins[k].t = tm;
            }
            if vm < threshold {
                low_times.push(tm);
            }
        }
    }
    Ok(Checked {
        report: ConstraintReport::from_margins(margins, ts.len()),
        low_times,
        end: qs
            .last()
            .filter(|_| {
                ts.last()
                    .is_some_and(|t| (t - t_end).abs() <= 1e-14 * t_end.max(1.0))
            })
            .cloned(),
    })
}

impl ConstraintReport {
    /// The report of the smallest `margins` found on `points` time points.
    pub(crate) fn from_margins(margins: Vec<ConstraintMargin>, points: usize) -> Self {
        let worst = margins
            .iter()
            .map(|m| m.margin)
            .fold(f64::INFINITY, f64::min);
        Self {
            constraints: margins,
            max_constraint_violation: if worst.is_finite() {
                (-worst).max(0.0)
            } else if worst == f64::NEG_INFINITY {
                f64::INFINITY
            } else {
                0.0
            },
            checked_points: points,
            tolerance: VIOLATION_TOL,
            planner_samples: 0,
        }
    }
}

#[cfg(test)]
mod search_tests {
    use super::*;

    #[test]
    fn brents_search_finds_the_minimum_in_few_evaluations() {
        // γ(t) = (t − 0.3)² + 0.5 (t − 0.3)³ − 1e-7 on [0.29, 0.312]: minimum
        // −1e-7 at t = 0.3, from the grid point 0.301.
        let g = |t: f64| (t - 0.3).powi(2) + 0.5 * (t - 0.3).powi(3) - 1e-7;
        let mut evals = 0;
        let (t, v) = brent_minimum(
            |t| {
                evals += 1;
                Ok(g(t))
            },
            0.29,
            0.312,
            (0.301, g(0.301)),
        )
        .expect("finite");
        assert!((t - 0.3).abs() < 1e-7, "{t}");
        assert!((v + 1e-7).abs() < 1e-14, "{v:e}");
        assert!(evals <= 12, "{evals} evaluations");
        // A minimum at the bracket's end, a start at the end, and a −∞.
        let (t, _) = brent_minimum(Ok, 0.0, 1.0, (1.0, 1.0)).expect("finite");
        assert!(t < 1e-6, "{t}");
        let (_, v) = brent_minimum(
            |t| {
                Ok(if (t - 0.5).abs() < 0.3 {
                    f64::NEG_INFINITY
                } else {
                    1.0
                })
            },
            0.0,
            1.0,
            (0.0, 1.0),
        )
        .expect("finite");
        assert_eq!(v, f64::NEG_INFINITY);
    }
}
