//! The quadrature end-point map of a cascade system (issue 12): K(λ), its
//! Jacobian and its Hessians without a stepping ODE solver.
//!
//! For a [`Cascade`] the integrator states are θᵢ(t) = θ₀ᵢ + Σₖ λ_{j(i)k}
//! ∫₀ᵗφₖ, known in closed form ([`Basis::integral`]),
//! and each quadrature state is
//!
//! ```text
//! φ(T) = φ₀ + ∫₀ᵀ v(θ(t), u(t)) dt,   v = f(θ) + G(θ) u,
//! ```
//!
//! computed by composite Gauss–Legendre on panels inside each smooth piece of
//! the basis (between its breakpoints). The Jacobian and the Hessians are
//! those of the discrete sum, differentiated under the integral with
//! forward-mode duals seeded on the integrator states the fields read (one
//! `Dual64` pass per such state, one `HyperDual64` pass per pair for the
//! second order); θ and u are linear in λ, so
//!
//! ```text
//! ∂v/∂λ₍ⱼₖ₎        = G₍:ⱼ₎ φₖ + cⱼ Φₖ,                    cⱼ = Σ_{i: j(i)=j} ∂v/∂θᵢ,
//! ∂²v/∂λ₍ⱼₖ₎∂λ₍ⱼ'ₖ'₎ = Hⱼⱼ' Φₖ Φₖ' + Eⱼⱼ' φₖ Φₖ' + Eⱼ'ⱼ Φₖ φₖ',
//! ```
//!
//! with Φₖ(t) = ∫₀ᵗφₖ, Hⱼⱼ' = Σ ∂²v/∂θᵢ∂θₗ over i, l driven by j, j' and
//! Eⱼⱼ' = Σ_{l: j(l)=j'} ∂G₍:ⱼ₎/∂θₗ.
//!
//! **Accuracy.** The rule is sized per call from the basis and the control:
//! each smooth piece of length L carries the phase L(ω + U), split into
//! panels of Gauss–Legendre rules with ≈ 2.3 nodes per unit of phase, with ω
//! the basis' bandwidth (π·p/T for a smooth basis of p functions, 0 inside the
//! pieces of a piecewise basis) and U the largest |uⱼ| at the nodes of the
//! a-priori rule. A fixed rule can still be wrong where the integrand is far
//! from what it was sized for; the planners therefore verify every converged
//! end point with the adaptive integrator ([`crate::sim::endpoint`]) and fall
//! back to it when the two disagree.

use nalgebra::DMatrix;
use num_dual::{Dual64, HyperDual64};

use super::SecondOrderFlow;
use crate::error::{Error, Result, check_finite};
use crate::param::{Basis, Parametrization};
use crate::system::{Cascade, ControlAffine};

/// Gauss–Legendre nodes per panel: the fewest and the most.
const MIN_NODES: usize = 16;
const MAX_NODES: usize = 96;
/// Nodes per unit of the basis' phase Lω and per radian of the
/// integrators' travel L·U (calibrated on T01–T12 against a much finer
/// rule: the smallest single panel reaching 2e-15 needed about 2.3 nodes
/// per unit of Lω plus 1.5–1.8 per unit of L·U; the travel gets more margin
/// because the fields' singularities in the complex θ-plane, not the basis,
/// set the rate there; see `bench/cascade.md`).
const NODES_PER_PHASE: f64 = 2.3;
const NODES_PER_RADIAN: f64 = 3.0;
/// The largest table (nodes × basis functions) the quadrature map builds;
/// bigger problems (thousands of piecewise segments) use the integrator.
pub const MAX_TABLE: usize = 1 << 20;

/// Nodes and weights of a Gauss–Legendre rule.
type Rule = std::sync::Arc<(Vec<f64>, Vec<f64>)>;

/// Values computed once per node count n.
type PerNodes<T> = std::sync::OnceLock<std::sync::Mutex<Vec<Option<std::sync::Arc<T>>>>>;

/// The value of `cache` for n, built by `build` the first time.
fn per_nodes<T>(cache: &PerNodes<T>, n: usize, build: impl FnOnce() -> T) -> std::sync::Arc<T> {
    let tables = cache.get_or_init(|| std::sync::Mutex::new(Vec::new()));
    let mut tables = tables.lock().unwrap_or_else(|e| e.into_inner());
    if n >= tables.len() {
        tables.resize_with(n + 1, || None);
    }
    tables[n]
        .get_or_insert_with(|| std::sync::Arc::new(build()))
        .clone()
}

/// The n-point Gauss–Legendre rule, computed once per n.
fn gauss_legendre(n: usize) -> Rule {
    static RULES: PerNodes<(Vec<f64>, Vec<f64>)> = PerNodes::new();
    per_nodes(&RULES, n, || crate::quadrature::gauss_legendre(n))
}

/// The size of a composite rule: panels per smooth piece of the basis and
/// Gauss–Legendre nodes per panel.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RuleSize {
    /// Panels per smooth piece.
    pub panels: usize,
    /// Nodes per panel.
    pub nodes: usize,
}

impl RuleSize {
    /// Whether a rule of this size has at least the resolution of `other`.
    pub fn covers(&self, other: &RuleSize) -> bool {
        self.panels * self.nodes >= other.panels * other.nodes
            && self.nodes >= other.nodes.min(MAX_NODES)
    }
}

/// A composite Gauss–Legendre rule on [0, T] aligned with the basis'
/// breakpoints, with the basis values φₖ(tₙ) and integrals Φₖ(tₙ) tabulated.
#[derive(Debug, Clone)]
pub struct QuadratureRule {
    /// Its size.
    pub size: RuleSize,
    weights: Vec<f64>,
    /// φₖ(tₙ), row n.
    phi: Vec<f64>,
    /// ∫₀^{tₙ} φₖ, row n.
    int: Vec<f64>,
    /// ∫₀ᵀ φₖ.
    int_end: Vec<f64>,
    /// The panels, in order.
    panels: Vec<Panel>,
}

/// One panel of a [`QuadratureRule`]: `nodes` Gauss–Legendre nodes on
/// [a, b] from node `start` on.
#[derive(Debug, Clone, Copy)]
struct Panel {
    start: usize,
    nodes: usize,
    a: f64,
    b: f64,
}

/// Sample times of a [`QuadratureRule`] ([`cascade_flows_at`]): at each, the
/// quadrature states are the sum over the panels before its panel plus the
/// integral of the interpolant of the integrand at the nodes of its own
/// panel (the weights Wᵢ(t) = ∫ₐᵗ ℓᵢ of its Lagrange polynomials), so the
/// samples cost no field evaluations beyond the rule's own and the end point
/// stays the rule's.
#[derive(Debug, Clone, Default)]
pub struct Stops {
    list: Vec<Stop>,
}

/// One sample time of [`Stops`].
#[derive(Debug, Clone)]
struct Stop {
    time: f64,
    /// Nodes wholly before the time (those of the earlier panels).
    before: usize,
    /// Nodes of the panel holding the time (0 at a panel edge).
    nodes: usize,
    /// The weights Wᵢ(t) of those nodes ([`Stops::new`]), or empty.
    partial: Vec<f64>,
    /// Else h·d(x) of [`crate::quadrature::legendre_integrals`]
    /// ([`Stops::shapes`]): the weights are diag(w/2)·P·shape.
    shape: Vec<f64>,
    /// ∫₀ᵗφₖ.
    int: Vec<f64>,
    /// The ends of the panel holding the time (when `nodes` > 0): a stop at
    /// the same time in a panel with the same ends and nodes, in any rule,
    /// has the same weights.
    panel: (f64, f64),
}

impl Stops {
    /// The stops of `rule` at `times` (non-decreasing, within [0, T]; times
    /// within 1e-12·T of a panel edge stop there), taking those at the times
    /// of `earlier` from it where their panels are the same (stops of the
    /// same rule, or of a rule with other edges elsewhere,
    /// [`QuadratureRule::with_edges`]): a constrained planner's samples
    /// mostly stay where they were between iterates, and the weights of a
    /// stop cost O(n²) for an n-node panel.
    pub fn new(
        param: &Parametrization,
        rule: &QuadratureRule,
        times: &[f64],
        earlier: Option<&Stops>,
    ) -> Self {
        let basis = param.basis();
        let t_end = param.horizon();
        let tol = 1e-12 * t_end;
        let earlier = earlier.map_or(&[][..], |e| &e.list[..]);
        let mut from = 0;
        // The stops, and for those inside a panel without an earlier one
        // (index, panel, x ∈ (−1, 1)) to get their weights.
        let mut todo: Vec<(usize, usize, f64)> = Vec::new();
        let mut list: Vec<Stop> = Vec::with_capacity(times.len());
        for &time in times {
            // Both lists are sorted: walk the earlier one along.
            from += earlier[from..].partition_point(|s| s.time < time);
            if let Some(s) = earlier.get(from)
                && s.time == time
                && let Some(before) = s.start_in(rule, tol)
            {
                list.push(Stop {
                    before,
                    ..s.clone()
                });
                continue;
            }
            let (stop, inside) = Stop::at(basis, rule, time, tol);
            if let Some((k, x)) = inside {
                todo.push((list.len(), k, x));
            }
            list.push(stop);
        }
        // The weights, one matrix product per panel.
        let mut rest = &todo[..];
        while let Some(&(_, k, _)) = rest.first() {
            let same = rest.partition_point(|(_, kk, _)| *kk == k);
            let (group, tail) = rest.split_at(same);
            rest = tail;
            let pn = rule.panels[k];
            let xs: Vec<f64> = group.iter().map(|(_, _, x)| *x).collect();
            let w = crate::quadrature::partial_weights(
                &gauss_legendre(pn.nodes).1,
                &legendre_table(pn.nodes),
                &xs,
            );
            let h = 0.5 * (pn.b - pn.a);
            for (c, (i, _, _)) in group.iter().enumerate() {
                list[*i].partial = w.column(c).iter().map(|v| v * h).collect();
            }
        }
        Self { list }
    }

    /// The stops of `rule` at `times` (as in [`Stops::new`]) without their
    /// weights: each keeps the O(n) vector d(x) of its panel instead, and
    /// [`cascade_flows_at`] sums its panel's terms through their Legendre
    /// coefficients (one n × n product per panel for all its stops, against
    /// one per stop for the weights). For many new times evaluated once (the
    /// constrained planner's quadrature screen: 101 times in a 64-node
    /// panel), where computing the weights would cost more than the pass.
    pub fn shapes(param: &Parametrization, rule: &QuadratureRule, times: &[f64]) -> Self {
        let basis = param.basis();
        let tol = 1e-12 * param.horizon();
        let list = times
            .iter()
            .map(|&time| {
                let (mut stop, inside) = Stop::at(basis, rule, time, tol);
                if let Some((k, x)) = inside {
                    let pn = rule.panels[k];
                    stop.shape = vec![0.0; pn.nodes];
                    crate::quadrature::legendre_integrals(x, &mut stop.shape);
                    let h = 0.5 * (pn.b - pn.a);
                    stop.shape.iter_mut().for_each(|v| *v *= h);
                }
                stop
            })
            .collect();
        Self { list }
    }

    /// These stops with the weights of those that have only their shapes.
    fn weighted(&self) -> Self {
        let mut out = self.clone();
        for s in out.list.iter_mut().filter(|s| !s.shape.is_empty()) {
            let a = shape_weights(s.nodes);
            s.partial = (&*a * nalgebra::DVector::from_column_slice(&s.shape))
                .as_slice()
                .to_vec();
            s.shape.clear();
        }
        out
    }

    /// How many times.
    pub fn len(&self) -> usize {
        self.list.len()
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.list.is_empty()
    }
}

impl Stop {
    /// The stop of `rule` at `time` without weights, with (panel, x ∈ (−1, 1))
    /// when the time is inside a panel (within `tol` of an edge it is at the
    /// edge).
    fn at(
        basis: &dyn crate::param::Basis,
        rule: &QuadratureRule,
        time: f64,
        tol: f64,
    ) -> (Self, Option<(usize, f64)>) {
        let t = time.clamp(0.0, basis.horizon());
        let mut int = vec![0.0; basis.len()];
        basis.integral(t, &mut int);
        let k = rule.panels.partition_point(|pn| pn.b <= t + tol);
        let (before, inside) = match rule.panels.get(k) {
            Some(pn) if t > pn.a + tol => {
                let x = 2.0 * (t - pn.a) / (pn.b - pn.a) - 1.0;
                (pn.start, Some((k, x)))
            }
            Some(pn) => (pn.start, None),
            None => (rule.len(), None),
        };
        let nodes = inside.map_or(0, |(k, _)| rule.panels[k].nodes);
        let panel = inside.map_or((t, t), |(k, _)| (rule.panels[k].a, rule.panels[k].b));
        let stop = Stop {
            time,
            before,
            nodes,
            partial: Vec::new(),
            shape: Vec::new(),
            int,
            panel,
        };
        (stop, inside)
    }

    /// The node index where this stop's panel starts in `rule`, if `rule`
    /// holds the stop's time in a panel with the same ends and nodes (at an
    /// edge of it when the stop is at an edge): the stop is then also
    /// `rule`'s, with that `before`.
    fn start_in(&self, rule: &QuadratureRule, tol: f64) -> Option<usize> {
        let t = self
            .time
            .clamp(0.0, rule.panels.last().map_or(0.0, |pn| pn.b));
        let k = rule.panels.partition_point(|pn| pn.b <= t + tol);
        match rule.panels.get(k) {
            Some(pn) if t > pn.a + tol => {
                (self.nodes == pn.nodes && self.panel == (pn.a, pn.b)).then_some(pn.start)
            }
            Some(pn) => (self.nodes == 0).then_some(pn.start),
            None => (self.nodes == 0).then_some(rule.len()),
        }
    }
}

/// diag(w/2)·P of the n-point Gauss–Legendre rule, computed once per n: the
/// weights of a stop from its shape, and the Legendre coefficients of a
/// panel's terms.
fn shape_weights(n: usize) -> std::sync::Arc<DMatrix<f64>> {
    static TABLES: PerNodes<DMatrix<f64>> = PerNodes::new();
    per_nodes(&TABLES, n, || {
        crate::quadrature::weights_of_shapes(&gauss_legendre(n).1, &legendre_table(n))
    })
}

/// P_k(x_i) of the n-point Gauss–Legendre nodes, computed once per n.
fn legendre_table(n: usize) -> std::sync::Arc<DMatrix<f64>> {
    static TABLES: PerNodes<DMatrix<f64>> = PerNodes::new();
    per_nodes(&TABLES, n, || {
        crate::quadrature::legendre_table(&gauss_legendre(n).0)
    })
}

impl QuadratureRule {
    /// The rule of `size` on each smooth piece of the basis of `param`.
    pub fn new(param: &Parametrization, size: RuleSize) -> Self {
        let mut rule = Self::empty(param, size);
        let basis = param.basis();
        for e in super::segment_grid(param).windows(2) {
            rule.push_panels(basis, (e[0], e[1]), size.panels, size.nodes);
        }
        rule
    }

    /// The rule of `size` with the sample `times` (non-decreasing, within
    /// [0, T]) as panel edges, so that [`Stops`] there are partial sums of
    /// whole panels: for second-order flows at a few times, where summing a
    /// stop's Hessian node by node would double the cost of its panel. Each
    /// interval between edges gets the nodes of its share of its piece's
    /// rule plus 4 (Gauss–Legendre of n nodes is exact to degree 2n − 1,
    /// and the interval's phase is its share of the piece's), split into
    /// panels of at most 96.
    pub fn with_edges(param: &Parametrization, size: RuleSize, times: &[f64]) -> Self {
        let basis = param.basis();
        let tol = 1e-12 * param.horizon();
        let per_piece = (size.panels * size.nodes) as f64;
        let mut rule = Self::empty(param, size);
        for piece in super::segment_grid(param).windows(2) {
            let (a0, b0) = (piece[0], piece[1]);
            let mut edges = vec![a0];
            edges.extend(
                times
                    .iter()
                    .copied()
                    .filter(|t| *t > a0 + tol && *t < b0 - tol),
            );
            edges.push(b0);
            edges.dedup_by(|b, a| *b - *a <= tol);
            for e in edges.windows(2) {
                let share = (e[1] - e[0]) / (b0 - a0);
                let need = (per_piece * share).ceil() as usize + 4;
                let panels = need.div_ceil(MAX_NODES - 8).max(1);
                let nodes = need.div_ceil(panels).clamp(4, MAX_NODES);
                rule.push_panels(basis, (e[0], e[1]), panels, nodes);
            }
        }
        rule
    }

    /// A rule of `size` without nodes yet (∫₀ᵀφ tabulated).
    fn empty(param: &Parametrization, size: RuleSize) -> Self {
        let p = param.basis().len();
        let mut int_end = vec![0.0; p];
        param.basis().integral(param.horizon(), &mut int_end);
        Self {
            size,
            weights: Vec::new(),
            phi: Vec::new(),
            int: Vec::new(),
            int_end,
            panels: Vec::new(),
        }
    }

    /// Append `panels` equal panels of the `nodes`-point Gauss–Legendre rule
    /// on [a, b], with φ and its integral tabulated at the nodes.
    fn push_panels(&mut self, basis: &dyn Basis, (a, b): (f64, f64), panels: usize, nodes: usize) {
        let p = basis.len();
        let gl = gauss_legendre(nodes);
        let h = (b - a) / panels as f64;
        let start = self.weights.len();
        self.weights.reserve(panels * nodes);
        self.phi.resize((start + panels * nodes) * p, 0.0);
        self.int.resize((start + panels * nodes) * p, 0.0);
        let mut n = start;
        for c in 0..panels {
            let left = a + c as f64 * h;
            self.panels.push(Panel {
                start: n,
                nodes,
                a: left,
                b: if c + 1 == panels { b } else { left + h },
            });
            for (xi, wi) in gl.0.iter().zip(&gl.1) {
                let t = left + 0.5 * (xi + 1.0) * h;
                self.weights.push(0.5 * wi * h);
                basis.eval(t, &mut self.phi[n * p..(n + 1) * p]);
                basis.integral(t, &mut self.int[n * p..(n + 1) * p]);
                n += 1;
            }
        }
    }

    /// The a-priori size of the rule for a control whose inputs stay below
    /// `u_max` in magnitude: each smooth piece of length L gets
    /// 2.3·Lω + 3·L·U nodes (ω the basis' bandwidth), split into panels of
    /// at most 96 (+4 each, rounded up to a multiple of 8 so that nearby
    /// controls share a rule; at least 16).
    pub fn size_for(param: &Parametrization, u_max: f64) -> RuleSize {
        let (piece, omega) = param.piece_and_bandwidth();
        let need = piece * (NODES_PER_PHASE * omega + NODES_PER_RADIAN * u_max.min(1e6));
        let panels = ((need / (MAX_NODES - 8) as f64).ceil() as usize).clamp(1, 4096);
        let nodes = ((need / panels as f64 + 4.0).ceil() as usize)
            .div_ceil(8)
            .saturating_mul(8)
            .clamp(MIN_NODES, MAX_NODES);
        RuleSize { panels, nodes }
    }

    /// Number of nodes.
    pub fn len(&self) -> usize {
        self.weights.len()
    }

    /// Whether the rule has no nodes (never).
    pub fn is_empty(&self) -> bool {
        self.weights.is_empty()
    }

    /// The largest |uⱼ(tₙ)| over the nodes for coefficients `lambda`.
    pub fn max_input(&self, lambda: &[f64], nu: usize) -> f64 {
        crate::param::largest_input(&self.phi, self.int_end.len(), lambda, nu)
    }
}

/// What [`cascade_endpoint`] computes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Order {
    /// K(λ) only.
    Value,
    /// K and J.
    Jacobian,
    /// K, J and the Hessians ∇²Kᵢ.
    Hessian,
}

/// Rule-independent per-node evaluation of the fields with duals.
struct Fields<'a, M: ?Sized> {
    sys: &'a M,
    n: usize,
    m: usize,
    f: Vec<f64>,
    g: Vec<f64>,
    qd: Vec<Dual64>,
    fd: Vec<Dual64>,
    gd: Vec<Dual64>,
    qh: Vec<HyperDual64>,
    fh: Vec<HyperDual64>,
    gh: Vec<HyperDual64>,
}

/// K(λ) (and J, ∇²K as asked by `order`) of a cascade system from `q0`
/// under u = Φλ by the quadrature `rule` (see the module docs). The
/// `evaluations` of the result count field evaluations (one per pass and
/// node).
pub fn cascade_endpoint<M: ControlAffine + ?Sized>(
    sys: &M,
    cascade: &Cascade,
    param: &Parametrization,
    rule: &QuadratureRule,
    lambda: &[f64],
    q0: &[f64],
    order: Order,
) -> Result<SecondOrderFlow> {
    let none = Stops::default();
    let mut flows = cascade_flows_at(sys, cascade, param, rule, &none, lambda, q0, order)?;
    flows.pop().ok_or_else(|| Error::Integration {
        t: param.horizon(),
        reason: "the quadrature produced no end point".into(),
    })
}

/// [`cascade_endpoint`] at the sample times `stops` of `rule`: the flow (q,
/// and J, ∇²q as asked by `order`) at each time, then the one at T (last) —
/// partial sums of the same rule, so a constraint sampled at tₖ and the goal
/// come from one quadrature (the integrator rows in closed form at tₖ).
#[allow(clippy::too_many_arguments)]
pub fn cascade_flows_at<M: ControlAffine + ?Sized>(
    sys: &M,
    cascade: &Cascade,
    param: &Parametrization,
    rule: &QuadratureRule,
    stops: &Stops,
    lambda: &[f64],
    q0: &[f64],
    order: Order,
) -> Result<Vec<SecondOrderFlow>> {
    cascade_flows_masked(sys, cascade, param, rule, stops, lambda, q0, order, &[])
}

/// [`cascade_flows_at`] with [`Order::Hessian`] asked only where
/// `hessian_at` is true (one flag per stop; the end point always has its
/// ∇²q; empty: every stop): the other stops' flows have q and J and no
/// Hessians. One pass gives a constrained planner's linearization at every
/// sample and the Lagrangian's curvature at the active ones (a Jacobian
/// pass plus a Hessian pass cost ~1.8× as much, T02 with three bounds).
#[allow(clippy::too_many_arguments)]
pub fn cascade_flows_masked<M: ControlAffine + ?Sized>(
    sys: &M,
    cascade: &Cascade,
    param: &Parametrization,
    rule: &QuadratureRule,
    stops: &Stops,
    lambda: &[f64],
    q0: &[f64],
    order: Order,
    hessian_at: &[bool],
) -> Result<Vec<SecondOrderFlow>> {
    let wants_hessian =
        |s: usize| order == Order::Hessian && hessian_at.get(s).copied().unwrap_or(true);
    super::validate(sys, param, lambda, q0)?;
    let (n, m) = (sys.nx(), sys.nu());
    let p = param.basis().len();
    let np = m * p;
    let active = &cascade.active;
    let na = active.len();
    // Input driving each active integrator.
    let input_of: Vec<usize> = active
        .iter()
        .map(|k| {
            cascade
                .integrators
                .iter()
                .find(|(i, _)| i == k)
                .map_or(0, |(_, j)| *j)
        })
        .collect();
    let mut fl = Fields {
        sys,
        n,
        m,
        f: vec![0.0; n],
        g: vec![0.0; n * m],
        qd: vec![Dual64::from(0.0); n],
        fd: vec![Dual64::from(0.0); n],
        gd: vec![Dual64::from(0.0); n * m],
        qh: vec![HyperDual64::from(0.0); n],
        fh: vec![HyperDual64::from(0.0); n],
        gh: vec![HyperDual64::from(0.0); n * m],
    };
    let quads = &cascade.quadratures;
    let nq = quads.len();
    // Per quadrature row: its state, then (order ≥ Jacobian) its J row.
    let width = if order == Order::Value { 1 } else { 1 + np };
    let mut total = Sums {
        rows: vec![0.0; nq * width],
        hess: if order == Order::Hessian {
            vec![DMatrix::zeros(np, np); nq]
        } else {
            Vec::new()
        },
    };
    for (r, &qi) in quads.iter().enumerate() {
        total.rows[r * width] = q0[qi];
    }
    let mut q = q0.to_vec();
    let mut u = vec![0.0; m];
    // Per node: v (nq), D = ∂v/∂θ_a (nq × na), ∂G/∂θ_a (nq × m × na),
    // ∂²v/∂θ_a∂θ_b (nq × na × na).
    let mut v = vec![0.0; nq];
    let mut dv = vec![0.0; nq * na];
    let mut dg = vec![0.0; nq * m * na];
    let mut d2v = vec![0.0; nq * na * na];
    // Per node and quadrature row: c_j (m), E_{jj'} (m × m), H_{jj'} (m × m),
    // and the integrand of the rows of `Sums` (v and ∂v/∂λ).
    let mut cj = vec![0.0; m];
    let mut ejj = vec![0.0; nq * m * m];
    let mut hjj = vec![0.0; nq * m * m];
    let mut terms = vec![0.0; nq * width];
    let mut evaluations = 0u64;
    // Second-order sums inside a panel go node by node with the weights.
    let weighted;
    let stops = if (0..stops.len()).any(|s| wants_hessian(s) && !stops.list[s].shape.is_empty()) {
        weighted = stops.weighted();
        &weighted.list
    } else {
        &stops.list
    };
    let mut flows = Vec::with_capacity(stops.len() + 1);
    // The flow of `sums` at a time with ∫₀ᵗφ = `int`.
    let finish = |sums: Sums, int: &[f64], evaluations: u64| {
        let mut state = q0.to_vec();
        let mut jacobian = DMatrix::zeros(n, np);
        for (r, &qi) in quads.iter().enumerate() {
            state[qi] = sums.rows[r * width];
            if order >= Order::Jacobian {
                for c in 0..np {
                    jacobian[(qi, c)] = sums.rows[r * width + 1 + c];
                }
            }
        }
        for &(i, j) in &cascade.integrators {
            state[i] = q0[i]
                + lambda[j * p..(j + 1) * p]
                    .iter()
                    .zip(int)
                    .map(|(l, c)| l * c)
                    .sum::<f64>();
            if order >= Order::Jacobian {
                for k in 0..p {
                    jacobian[(i, j * p + k)] = int[k];
                }
            }
        }
        let mut hessians = Vec::new();
        if order == Order::Hessian && !sums.hess.is_empty() {
            hessians = vec![DMatrix::zeros(np, np); n];
            for (mut h, &qi) in sums.hess.into_iter().zip(quads) {
                mirror_blocks(&mut h, m, p);
                hessians[qi] = h;
            }
        }
        SecondOrderFlow {
            state,
            jacobian,
            hessians,
            evaluations,
        }
    };
    // Stops whose panel is under way (in order), with the sums before it,
    // and the rows' terms at the panel's nodes so far (all open stops share
    // the panel): a stop's rows are its sums plus Σᵢ Wᵢ·(terms at node i),
    // its Hessians (few stops ask for them) are summed node by node.
    let mut open: std::collections::VecDeque<(usize, Sums)> = Default::default();
    let mut panel_terms: Vec<f64> = Vec::new();
    let mut next = 0;
    for nn in 0..=rule.len() {
        // Twice: the stops inside the panel that ends here, then (after the
        // stops that start here are opened) those at this edge.
        for pass in 0..2 {
            if pass == 1 {
                if open.is_empty() {
                    panel_terms.clear();
                }
                while next < stops.len() && stops[next].before == nn {
                    let sums = if wants_hessian(next) || total.hess.is_empty() {
                        total.clone()
                    } else {
                        Sums {
                            rows: total.rows.clone(),
                            hess: Vec::new(),
                        }
                    };
                    open.push_back((next, sums));
                    next += 1;
                }
            }
            // The stops that end here: those at this edge and those inside the
            // panel that ends here, whose rows get Σᵢ Wᵢ·(terms at node i) by
            // one matrix product (terms × weights).
            let ending = open
                .iter()
                .take_while(|(s, _)| stops[*s].before + stops[*s].nodes == nn)
                .count();
            if ending > 0 {
                let (inside, shaped): (Vec<usize>, Vec<usize>) = (0..ending)
                    .filter(|&i| stops[open[i].0].nodes > 0)
                    .partition(|&i| stops[open[i].0].shape.is_empty());
                let len = inside
                    .first()
                    .or(shaped.first())
                    .map_or(0, |&i| stops[open[i].0].nodes);
                let rows = nq * width;
                let terms_here = &panel_terms[..rows * len];
                if !inside.is_empty() && rows <= NAIVE_ROWS {
                    for &i in &inside {
                        let (s, sums) = &mut open[i];
                        add_product(terms_here, rows, &stops[*s].partial, &mut sums.rows);
                    }
                } else if !inside.is_empty() {
                    // One matrix product (matrixmultiply's kernel: faster
                    // than `add_product` here, doorway +13 % with it).
                    let t = DMatrix::from_column_slice(rows, len, terms_here);
                    let mut w = DMatrix::zeros(len, inside.len());
                    for (c, &i) in inside.iter().enumerate() {
                        w.column_mut(c).copy_from_slice(&stops[open[i].0].partial);
                    }
                    let add = t * w;
                    for (c, &i) in inside.iter().enumerate() {
                        for (a, b) in open[i].1.rows.iter_mut().zip(add.column(c).iter()) {
                            *a += b;
                        }
                    }
                }
                if !shaped.is_empty() {
                    // Through the Legendre coefficients of the terms.
                    let mut coefficients = vec![0.0; rows * len];
                    add_product(
                        terms_here,
                        rows,
                        shape_weights(len).as_slice(),
                        &mut coefficients,
                    );
                    for &i in &shaped {
                        let (s, sums) = &mut open[i];
                        add_product(&coefficients, rows, &stops[*s].shape, &mut sums.rows);
                    }
                }
                for (s, sums) in open.drain(..ending) {
                    flows.push(finish(sums, &stops[s].int, evaluations));
                }
            }
        }
        if nn == rule.len() {
            break;
        }
        let phi = &rule.phi[nn * p..(nn + 1) * p];
        let int = &rule.int[nn * p..(nn + 1) * p];
        crate::param::inputs_from(phi, lambda, &mut u);
        for &(i, j) in &cascade.integrators {
            q[i] = q0[i]
                + lambda[j * p..(j + 1) * p]
                    .iter()
                    .zip(int)
                    .map(|(l, c)| l * c)
                    .sum::<f64>();
        }
        evaluations += fl.node(
            &q, &u, quads, active, order, &mut v, &mut dv, &mut dg, &mut d2v,
        );
        // ∂v/∂λ₍ⱼₖ₎ = G₍:ⱼ₎ φₖ + cⱼ Φₖ.
        for (r, &qi) in quads.iter().enumerate() {
            let t = &mut terms[r * width..(r + 1) * width];
            t[0] = v[r];
            if order == Order::Value {
                continue;
            }
            cj.iter_mut().for_each(|c| *c = 0.0);
            for (a, &j) in input_of.iter().enumerate() {
                cj[j] += dv[r * na + a];
            }
            for j in 0..m {
                let (gj, c) = (fl.g[qi * m + j], cj[j]);
                for k in 0..p {
                    t[1 + j * p + k] = gj * phi[k] + c * int[k];
                }
            }
        }
        if order == Order::Hessian {
            ejj.iter_mut().for_each(|c| *c = 0.0);
            hjj.iter_mut().for_each(|c| *c = 0.0);
            for r in 0..nq {
                let (e, h) = (&mut ejj[r * m * m..], &mut hjj[r * m * m..]);
                for (b, &jb) in input_of.iter().enumerate() {
                    for j in 0..m {
                        e[j * m + jb] += dg[(r * m + j) * na + b];
                    }
                    for (a, &ja) in input_of.iter().enumerate() {
                        h[ja * m + jb] += d2v[(r * na + a) * na + b];
                    }
                }
            }
        }
        let node = NodeTerms {
            m,
            p,
            ejj: &ejj,
            hjj: &hjj,
            phi,
            int,
        };
        let w = rule.weights[nn];
        for (a, b) in total.rows.iter_mut().zip(&terms) {
            *a += w * b;
        }
        node.add_hessian(&mut total.hess, w);
        if !open.is_empty() {
            panel_terms.extend_from_slice(&terms);
            if order == Order::Hessian {
                for (s, sums) in open.iter_mut().filter(|(_, sums)| !sums.hess.is_empty()) {
                    let stop = &stops[*s];
                    node.add_hessian(&mut sums.hess, stop.partial[nn - stop.before]);
                }
            }
        }
    }
    let end = finish(total, &rule.int_end, evaluations);
    check_finite("integrated state", &end.state).map_err(|_| Error::Integration {
        t: param.horizon(),
        reason: "the state became non-finite".into(),
    })?;
    flows.push(end);
    Ok(flows)
}

/// nalgebra multiplies by its naive loops when a dimension is at most 5
/// (matrixmultiply's kernel only above): the weighted stops' sums of that
/// few rows (a value pass's, one per quadrature row) go by [`add_product`].
const NAIVE_ROWS: usize = 5;

/// out += a·b for column-major a (`rows` rows), b and out: the shaped stops'
/// sums, a value pass's few rows. By hand: nalgebra's product of a one-row
/// matrix by a 64 × 64 one took ~18 instructions per multiply-add
/// (callgrind, the screen of T02's plan), these loops ~2; for the weighted
/// stops' wider products matrixmultiply's kernel (through nalgebra) is the
/// faster.
fn add_product(a: &[f64], rows: usize, b: &[f64], out: &mut [f64]) {
    let inner = a.len() / rows.max(1);
    if inner == 0 {
        return;
    }
    for (bc, oc) in b.chunks_exact(inner).zip(out.chunks_exact_mut(rows)) {
        for (ac, bv) in a.chunks_exact(rows).zip(bc) {
            for (o, av) in oc.iter_mut().zip(ac) {
                *o += av * bv;
            }
        }
    }
}

/// Running sums of a quadrature, per quadrature row: its state and J row
/// (`rows`, row after row) and the upper blocks of its ∇²q.
#[derive(Clone)]
struct Sums {
    rows: Vec<f64>,
    hess: Vec<DMatrix<f64>>,
}

/// One node's second-order terms (module docs): per quadrature row Eⱼⱼ'
/// and Hⱼⱼ', with φ and Φ at the node.
struct NodeTerms<'a> {
    m: usize,
    p: usize,
    ejj: &'a [f64],
    hjj: &'a [f64],
    phi: &'a [f64],
    int: &'a [f64],
}

impl NodeTerms<'_> {
    /// hess += w · (the node's ∂²v/∂λ², upper blocks) for each quadrature
    /// row (nothing when `hess` is empty).
    fn add_hessian(&self, hess: &mut [DMatrix<f64>], w: f64) {
        let (m, p) = (self.m, self.p);
        let np = m * p;
        let (phi, int) = (self.phi, self.int);
        for (r, hr) in hess.iter_mut().enumerate() {
            let (ejj, hjj) = (&self.ejj[r * m * m..], &self.hjj[r * m * m..]);
            // Blocks (j, j2) with j ≤ j2 only (∇²K is symmetric; the lower
            // blocks are mirrored after the sum), on the raw column-major
            // storage: ∂²v/∂λ₍ⱼₖ₎∂λ₍ⱼ₂ₖ₂₎ = Hⱼⱼ₂ ΦₖΦₖ₂ + Eⱼⱼ₂ φₖΦₖ₂ + Eⱼ₂ⱼ Φₖφₖ₂.
            let h = hr.as_mut_slice();
            for j in 0..m {
                for j2 in j..m {
                    let (hh, e1, e2) = (
                        w * hjj[j * m + j2],
                        w * ejj[j * m + j2],
                        w * ejj[j2 * m + j],
                    );
                    if hh == 0.0 && e1 == 0.0 && e2 == 0.0 {
                        continue;
                    }
                    for k2 in 0..p {
                        let (a, b) = (hh * int[k2] + e2 * phi[k2], e1 * int[k2]);
                        let col =
                            &mut h[(j2 * p + k2) * np + j * p..(j2 * p + k2) * np + j * p + p];
                        for ((hv, ik), pk) in col.iter_mut().zip(int).zip(phi) {
                            *hv += a * ik + b * pk;
                        }
                    }
                }
            }
        }
    }
}

/// Copy the upper blocks (j ≤ j2) of a Hessian summed blockwise onto the
/// lower ones (∇²K is symmetric).
fn mirror_blocks(h: &mut DMatrix<f64>, m: usize, p: usize) {
    for j in 0..m {
        for j2 in j + 1..m {
            for k in 0..p {
                for k2 in 0..p {
                    h[(j2 * p + k2, j * p + k)] = h[(j * p + k, j2 * p + k2)];
                }
            }
        }
    }
}

impl<M: ControlAffine + ?Sized> Fields<'_, M> {
    /// v, ∂v/∂θ, ∂G/∂θ and ∂²v/∂θ² of the quadrature rows at one node;
    /// returns the number of field evaluations. `self.g` holds G(q) after.
    #[allow(clippy::too_many_arguments)]
    fn node(
        &mut self,
        q: &[f64],
        u: &[f64],
        quads: &[usize],
        active: &[usize],
        order: Order,
        v: &mut [f64],
        dv: &mut [f64],
        dg: &mut [f64],
        d2v: &mut [f64],
    ) -> u64 {
        let (n, m, na) = (self.n, self.m, active.len());
        let velocity = |f: f64, g: &[f64]| f + g.iter().zip(u).map(|(g, u)| g * u).sum::<f64>();
        if order == Order::Value || na == 0 {
            self.sys.fields(q, &mut self.f, &mut self.g);
            for (r, &i) in quads.iter().enumerate() {
                v[r] = velocity(self.f[i], &self.g[i * m..(i + 1) * m]);
            }
            return 1;
        }
        if order == Order::Jacobian {
            for (a, &k) in active.iter().enumerate() {
                for (i, x) in self.qd.iter_mut().enumerate() {
                    *x = Dual64::new(q[i], if i == k { 1.0 } else { 0.0 });
                }
                self.sys.fields(&self.qd, &mut self.fd, &mut self.gd);
                for (r, &i) in quads.iter().enumerate() {
                    let row = &self.gd[i * m..(i + 1) * m];
                    dv[r * na + a] =
                        self.fd[i].eps + row.iter().zip(u).map(|(g, u)| g.eps * u).sum::<f64>();
                }
            }
            for i in 0..n {
                self.f[i] = self.fd[i].re;
            }
            for (g, gd) in self.g.iter_mut().zip(&self.gd) {
                *g = gd.re;
            }
            for (r, &i) in quads.iter().enumerate() {
                v[r] = velocity(self.f[i], &self.g[i * m..(i + 1) * m]);
            }
            return na as u64;
        }
        let mut passes = 0;
        for a in 0..na {
            for b in a..na {
                let (ka, kb) = (active[a], active[b]);
                for (i, x) in self.qh.iter_mut().enumerate() {
                    *x = HyperDual64::new(
                        q[i],
                        if i == ka { 1.0 } else { 0.0 },
                        if i == kb { 1.0 } else { 0.0 },
                        0.0,
                    );
                }
                self.sys.fields(&self.qh, &mut self.fh, &mut self.gh);
                passes += 1;
                for (r, &i) in quads.iter().enumerate() {
                    let row = &self.gh[i * m..(i + 1) * m];
                    let second = self.fh[i].eps1eps2
                        + row.iter().zip(u).map(|(g, u)| g.eps1eps2 * u).sum::<f64>();
                    d2v[(r * na + a) * na + b] = second;
                    d2v[(r * na + b) * na + a] = second;
                    if a == b {
                        dv[r * na + a] = self.fh[i].eps1
                            + row.iter().zip(u).map(|(g, u)| g.eps1 * u).sum::<f64>();
                        for (j, gj) in row.iter().enumerate() {
                            dg[(r * m + j) * na + a] = gj.eps1;
                        }
                    }
                }
            }
        }
        for i in 0..n {
            self.f[i] = self.fh[i].re;
        }
        for (g, gh) in self.g.iter_mut().zip(&self.gh) {
            *g = gh.re;
        }
        for (r, &i) in quads.iter().enumerate() {
            v[r] = velocity(self.f[i], &self.g[i * m..(i + 1) * m]);
        }
        passes
    }
}
