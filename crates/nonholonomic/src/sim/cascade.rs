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

/// The n-point Gauss–Legendre rule, computed once per n.
fn gauss_legendre(n: usize) -> Rule {
    use std::sync::{Arc, Mutex, OnceLock};
    static RULES: OnceLock<Mutex<Vec<Option<Rule>>>> = OnceLock::new();
    let rules = RULES.get_or_init(|| Mutex::new(vec![None; MAX_NODES + 1]));
    let mut rules = rules.lock().unwrap_or_else(|e| e.into_inner());
    if n >= rules.len() {
        rules.resize(n + 1, None);
    }
    rules[n]
        .get_or_insert_with(|| Arc::new(crate::quadrature::gauss_legendre(n)))
        .clone()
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
    /// Sample times of [`QuadratureRule::with_stops`]: (nodes before the
    /// time, ∫₀ᵗφₖ), in order, one per requested time.
    stops: Vec<(usize, Vec<f64>)>,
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
    /// [0, T]) as panel edges, so that the partial sums at each time are
    /// the states there ([`cascade_flows_at`]). Each interval between edges
    /// gets the nodes of its share of its piece's rule plus 4 (Gauss–Legendre
    /// of n nodes is exact to degree 2n − 1, and the interval's phase is its
    /// share of the piece's), split into panels of at most 96.
    pub fn with_stops(param: &Parametrization, size: RuleSize, times: &[f64]) -> Self {
        let basis = param.basis();
        let p = basis.len();
        let t_end = param.horizon();
        let tol = 1e-12 * t_end;
        let per_piece = (size.panels * size.nodes) as f64;
        let mut rule = Self::empty(param, size);
        let mut next = 0;
        // The stops at the times up to `upto`, after the nodes so far.
        let push_stops = |rule: &mut Self, upto: f64, next: &mut usize| {
            while *next < times.len() && times[*next] <= upto + tol {
                let mut int = vec![0.0; p];
                basis.integral(times[*next].clamp(0.0, t_end), &mut int);
                rule.stops.push((rule.weights.len(), int));
                *next += 1;
            }
        };
        push_stops(&mut rule, 0.0, &mut next);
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
            for e in edges.windows(2) {
                let share = (e[1] - e[0]) / (b0 - a0);
                let need = (per_piece * share).ceil() as usize + 4;
                let panels = need.div_ceil(MAX_NODES - 8).max(1);
                let nodes = need.div_ceil(panels).clamp(4, MAX_NODES);
                rule.push_panels(basis, (e[0], e[1]), panels, nodes);
                push_stops(&mut rule, e[1], &mut next);
            }
        }
        // Times past T (by rounding) stop at T.
        push_stops(&mut rule, f64::INFINITY, &mut next);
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
            stops: Vec::new(),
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
        let basis = param.basis();
        let t_end = param.horizon();
        let pieces = basis.breakpoints().len() + 1;
        let piece = t_end / pieces as f64;
        let omega = if pieces == 1 {
            std::f64::consts::PI * basis.len() as f64 / t_end
        } else {
            0.0
        };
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
        let p = self.int_end.len();
        let mut umax: f64 = 0.0;
        for n in 0..self.len() {
            let phi = &self.phi[n * p..(n + 1) * p];
            for j in 0..nu {
                let u: f64 = lambda[j * p..(j + 1) * p]
                    .iter()
                    .zip(phi)
                    .map(|(l, f)| l * f)
                    .sum();
                umax = umax.max(u.abs());
            }
        }
        umax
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
    let mut flows = cascade_flows_at(sys, cascade, param, rule, lambda, q0, order)?;
    flows.pop().ok_or_else(|| Error::Integration {
        t: param.horizon(),
        reason: "the quadrature produced no end point".into(),
    })
}

/// [`cascade_endpoint`] at the sample times of a rule built by
/// [`QuadratureRule::with_stops`]: the flow (q, and J, ∇²q as asked by
/// `order`) at each time, then the one at T (last) — the partial sums of the
/// same rule, so a constraint sampled at tₖ and the goal come from one
/// quadrature.
pub fn cascade_flows_at<M: ControlAffine + ?Sized>(
    sys: &M,
    cascade: &Cascade,
    param: &Parametrization,
    rule: &QuadratureRule,
    lambda: &[f64],
    q0: &[f64],
    order: Order,
) -> Result<Vec<SecondOrderFlow>> {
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
    let mut state = q0.to_vec();
    let mut jac = DMatrix::zeros(n, np);
    let mut hess: Vec<DMatrix<f64>> = if order == Order::Hessian {
        vec![DMatrix::zeros(np, np); n]
    } else {
        Vec::new()
    };
    // Integrator states at T.
    for &(i, j) in &cascade.integrators {
        let lj = &lambda[j * p..(j + 1) * p];
        state[i] = q0[i]
            + lj.iter()
                .zip(&rule.int_end)
                .map(|(l, c)| l * c)
                .sum::<f64>();
        if order >= Order::Jacobian {
            for k in 0..p {
                jac[(i, j * p + k)] = rule.int_end[k];
            }
        }
    }
    let mut q = q0.to_vec();
    let mut u = vec![0.0; m];
    // Per node: v (nq), D = ∂v/∂θ_a (nq × na), ∂G/∂θ_a (nq × m × na),
    // ∂²v/∂θ_a∂θ_b (nq × na × na).
    let mut v = vec![0.0; nq];
    let mut dv = vec![0.0; nq * na];
    let mut dg = vec![0.0; nq * m * na];
    let mut d2v = vec![0.0; nq * na * na];
    // Per node and quadrature state: c_j (m), E_{jj'} (m × m), H_{jj'} (m × m).
    let mut cj = vec![0.0; m];
    let mut ejj = vec![0.0; m * m];
    let mut hjj = vec![0.0; m * m];
    let mut evaluations = 0u64;
    let mut flows = Vec::with_capacity(rule.stops.len() + 1);
    // The flow at a stop: the quadrature rows summed so far, the
    // integrator rows at the stop's time.
    let snapshot = |state: &[f64],
                    jac: &DMatrix<f64>,
                    hess: &[DMatrix<f64>],
                    int: &[f64],
                    evaluations: u64| {
        let mut st = state.to_vec();
        let mut jc = jac.clone();
        for &(i, j) in &cascade.integrators {
            st[i] = q0[i]
                + lambda[j * p..(j + 1) * p]
                    .iter()
                    .zip(int)
                    .map(|(l, c)| l * c)
                    .sum::<f64>();
            if order >= Order::Jacobian {
                for k in 0..p {
                    jc[(i, j * p + k)] = int[k];
                }
            }
        }
        let mut hs = hess.to_vec();
        for h in &mut hs {
            mirror_blocks(h, m, p);
        }
        SecondOrderFlow {
            state: st,
            jacobian: jc,
            hessians: hs,
            evaluations,
        }
    };
    let mut stop = 0;
    while stop < rule.stops.len() && rule.stops[stop].0 == 0 {
        flows.push(snapshot(&state, &jac, &hess, &rule.stops[stop].1, 0));
        stop += 1;
    }
    for nn in 0..rule.len() {
        let w = rule.weights[nn];
        let phi = &rule.phi[nn * p..(nn + 1) * p];
        let int = &rule.int[nn * p..(nn + 1) * p];
        for (j, uj) in u.iter_mut().enumerate() {
            *uj = lambda[j * p..(j + 1) * p]
                .iter()
                .zip(phi)
                .map(|(l, f)| l * f)
                .sum();
        }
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
        for (r, &qi) in quads.iter().enumerate() {
            state[qi] += w * v[r];
            if order == Order::Value {
                continue;
            }
            cj.iter_mut().for_each(|c| *c = 0.0);
            for (a, &j) in input_of.iter().enumerate() {
                cj[j] += dv[r * na + a];
            }
            for (j, c) in cj.iter().enumerate() {
                let gw = w * fl.g[qi * m + j];
                let cw = w * c;
                let row = j * p;
                for k in 0..p {
                    jac[(qi, row + k)] += gw * phi[k] + cw * int[k];
                }
            }
            if order != Order::Hessian {
                continue;
            }
            ejj.iter_mut().for_each(|c| *c = 0.0);
            hjj.iter_mut().for_each(|c| *c = 0.0);
            for (b, &jb) in input_of.iter().enumerate() {
                for j in 0..m {
                    ejj[j * m + jb] += dg[(r * m + j) * na + b];
                }
                for (a, &ja) in input_of.iter().enumerate() {
                    hjj[ja * m + jb] += d2v[(r * na + a) * na + b];
                }
            }
            // Blocks (j, j2) with j ≤ j2 only (∇²K is symmetric; the lower
            // blocks are mirrored after the sum), on the raw column-major
            // storage.
            let h = hess[qi].as_mut_slice();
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
                        // Column (j2, k2): rows (j, k) get
                        // hh Φₖ Φₖ₂ + e1 φₖ Φₖ₂ + e2 Φₖ φₖ₂.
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
        while stop < rule.stops.len() && rule.stops[stop].0 == nn + 1 {
            flows.push(snapshot(
                &state,
                &jac,
                &hess,
                &rule.stops[stop].1,
                evaluations,
            ));
            stop += 1;
        }
    }
    for h in &mut hess {
        mirror_blocks(h, m, p);
    }
    check_finite("integrated state", &state).map_err(|_| Error::Integration {
        t: param.horizon(),
        reason: "the state became non-finite".into(),
    })?;
    flows.push(SecondOrderFlow {
        state,
        jacobian: jac,
        hessians: hess,
        evaluations,
    });
    Ok(flows)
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
