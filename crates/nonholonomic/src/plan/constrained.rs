//! Plans that respect limits (issue 13): state bounds, input bounds and path
//! constraints γ(t, λ) ≥ 0 ([`super::constraints`]) on top of the
//! pseudoinverse and minimum-energy planners.
//!
//! # Method
//!
//! The unconstrained pseudoinverse plan is computed first; if it satisfies
//! every constraint on the dense check grid, the pseudoinverse planner
//! returns it. Otherwise (and always for the minimum-energy planner, which
//! then minimises on the constrained problem from the constrained
//! pseudoinverse plan) the constraints are *sampled* at times
//! t₁ < … < t_N — N = [`PLAN_SAMPLES`] + 1 equally spaced times and
//! *moving samples* that follow the near-active local minima of the
//! constraints (below) — and the planner works on the finite problem
//!
//! ```text
//! c(λ) = e(K(λ)) = 0,    γᵣ(tₖ, λ) ≥ 0 (all rows r, samples k),
//! ```
//!
//! with exact first derivatives: ∂K/∂λ and ∂q(tₖ)/∂λ from one integration
//! of the forward sensitivities sampled by its dense output — or, for a
//! cascade system under the quadrature map, from the end point's own rule,
//! the samples' states by integrating the interpolant of the integrand at
//! the nodes of their panel (`EndpointMap::quadrature_flows_at`,
//! `sim::cascade::Stops`) — ∇h by AD, ∂u/∂λ = φ. The unconstrained plan is
//! screened the same way ([`Sampler::screen`]) before any dense check. The
//! dense check and the verification of the end point always integrate
//! (DOP853), independently of the quadrature.
//!
//! - **Feasibility (the pseudoinverse planner)**: the Newton method for
//!   systems of equations and inequalities (Robinson 1972, Daniel 1973) —
//!   the minimum-norm step
//!   d = argmin |d|² s.t. c + J d = 0, γ + G d ≥ 0 (for no inequality this
//!   is exactly the pseudoinverse step −J⁺c of eq. (14)), with a
//!   backtracking line search on the ℓ1 infeasibility
//!   θ(λ) = ‖c‖₁ + Σ max(0, −γ). Near a regular feasible point it converges
//!   quadratically.
//! - **Minimum energy**: SQP from that feasible plan on
//!   min |λ|² s.t. the same constraints, the QP
//!   min ½dᵀHd + 2λᵀd s.t. c + Jd = 0, γ + Gd ≥ 0 with H from the exact
//!   Lagrangian Hessian W = 2I + Σ μᵢ∇²cᵢ − Σ πₖ∇²γₖ (second-order
//!   sensitivities, as in [`super::sqp`], stopped at the times of the
//!   active samples for the path-constraint curvature), made positive
//!   definite by `convexify` — an inertia correction of the reduced Hessian
//!   on the tangent space of the goal and the active rows, plus ρ times the
//!   projector on their row space (which leaves the QP's solution
//!   unchanged) — and a proximal term τI raised after a step that the line
//!   search cut below ½ and relaxed after full steps (τ → 0 near the
//!   solution, so it changes the path, not the KKT point). Steps are
//!   accepted by an Armijo line search on the exact ℓ1 merit |λ|² + ρθ(λ)
//!   (ρ > the largest multiplier) with a second-order correction of a
//!   rejected full step; the result is polished by the feasibility
//!   iteration.
//! - Each QP is solved exactly by [`super::qp`] (Lawson–Hanson LDP/NNLS,
//!   by constraint generation on the nearly active rows).
//! - **Local reduction (moving samples)**: a semi-infinite constraint
//!   γ(t, λ) ≥ 0 ∀t is, near a solution, the finite one
//!   g(λ) = min_t γ(t, λ) = γ(t*(λ), λ) ≥ 0 at each touching point t*
//!   (the reduction approach of semi-infinite programming; Hettich &
//!   Kortanek, SIAM Review 35, 1993). After every accepted step a moving
//!   sample takes a Newton step toward the minimum of its most active row
//!   (the vertex of the parabola through t and t ± δ, δ = 10⁻⁴T), and a new
//!   one starts at each near-active minimum over the samples that none
//!   follows (`Sampler::follow`); grid samples within half an interval of
//!   a moving one are left out. At the minimizer ∇g = ∂γ/∂λ (envelope
//!   theorem) and ∇²g = ∇²γ − γ_tλγ_tλᵀ/γ_tt, since t* moves by
//!   dt*/dλ = −γ_tλ/γ_tt; the second term, with γ_tλ and γ_tt by central
//!   differences in t of the exact values and gradients on the stencil,
//!   enters W as +π γ_tλγ_tλᵀ/γ_tt. Fixed samples alone pin the plan at two
//!   samples with the limit broken between them; samples added where the
//!   check finds the dip converge linearly (the gap halves per iteration);
//!   moving samples without the curvature term roll the touching point
//!   along the limit. With both, T02's SQP converges superlinearly in one
//!   check round (10 iterations, was 23 in five rounds). The basis's
//!   breakpoints (piecewise bases), where γ(t) has a kink and a stencil's
//!   parabola means nothing, are fixed samples instead, and a moving sample
//!   that comes within δ of one ends there (T02 on 10 constant pieces: a
//!   KKT point at residual 6e-12 with θ2 touching its limit on a
//!   breakpoint; it had stalled at residual 0.8 with 1.5% more energy).
//! - **Cycling**: where γ(t) is nearly flat along a limit (a path that
//!   hugs an obstacle), its minima come and go as λ moves and a moving
//!   sample can chase them for ever (the disc with 10 grid intervals cycled
//!   with period 8). When the KKT residual has not fallen tenfold in
//!   [`STALL_WINDOW`] iterations the moving samples become fixed ones for
//!   the rest of that SQP ([`Sampler::freeze`]), which then converges on a
//!   fixed finite problem; the check below guards the gaps.
//! - **Semi-infinite check (exchange)**: the result is checked on the dense
//!   grid ([`super::constraints::check`]: ≥ 1000 points and every integrator
//!   step, each near-active local minimum located exactly between its
//!   neighbours by Brent's search on the integrated trajectory;
//!   screened first on 250 points); a moving sample is started at each
//!   minimum of a violated constraint (a cluster of fixed samples where one
//!   already sits there) and the iteration resumes (the SQP from where it
//!   stopped), up to [`MAX_ROUNDS`] times.
//!
//! # Guarantees
//!
//! A plan is `Converged` only if its end point meets `tol` in the 100×
//! tighter verification integration and the worst violation on the dense
//! grid is at most [`super::constraints::VIOLATION_TOL`]; anything else is
//! `Infeasible`, with the worst violation, its constraint and its time. The
//! method is local: an `Infeasible` status says that no plan was found from
//! the unconstrained one, not that none exists (a different horizon, basis
//! or guess may succeed). The minimum-energy plan is a KKT point of the
//! sampled problem (its KKT residual is reported), not certified globally.

use nalgebra::{DMatrix, DVector};

use super::constraints::{
    CHECK_POINTS, Checked, ConstraintReport, Constraints, Row, VIOLATION_TOL, as_margin, check_grid,
};
use super::linalg::{Svd, norm};
use super::qp;
use super::solver::{Iterate, Solver};
use super::sqp::{HESSIAN_RTOL, HESSIAN_RTOL_FAR, MAX_SECOND_ORDER_DIM};
use super::{
    DerivativeMethod, EndpointMethod, EnergyRefinement, IterationRecord, PlanReport, PlanStatus,
    RefinementMethod, SqpIteration, Verification,
};
use crate::param::Parametrization;
use crate::sim::cascade::Order;
use crate::sim::{self, second_order_dim};
use crate::system::ControlAffine;

/// Equally spaced intervals of the planner's initial sample grid: every
/// pass costs in proportion to its times (20 → 15: T02 with three bounds
/// −7 %, the doorway −8 % instructions); with 10 the disc's touching points
/// cycled (the freeze of [`Solver::minimize`] ends that, at 0.1 % more
/// energy there).
pub const PLAN_SAMPLES: usize = 15;
/// Largest number of check-and-resample rounds.
pub const MAX_ROUNDS: usize = 8;
/// Largest number of feasibility (Newton) iterations per round.
const MAX_FEASIBILITY_ITER: usize = 80;
/// Largest number of SQP iterations per round.
const MAX_SQP_ITER: usize = 60;
/// Sampled constraints count as satisfied at γ ≥ −SAMPLE_TOL.
const SAMPLE_TOL: f64 = 1e-9;
/// Iterations over which the feasibility iteration must make 1% progress,
/// and the constrained SQP a tenfold one before its moving samples freeze.
const STALL_WINDOW: usize = 8;
/// Intervals of the coarse check that screens candidates before the full
/// one.
const COARSE_POINTS: usize = 250;
/// Intervals of the quadrature screen of the unconstrained plan
/// ([`Sampler::screen`]).
const SCREEN_POINTS: usize = 100;
/// Half-width (in samples) of the cluster added around a violated minimum.
const CLUSTER: i32 = 2;
/// Sampled minima below this fraction of the constraints' scale get a
/// moving sample ([`Sampler::follow`]).
const TRACK_NEAR: f64 = 1e-3;
/// Half-width of a moving sample's stencil, as a fraction of T. The
/// parabola's vertex is off the minimum by O(δ²), which the SQP's last
/// iterates polish away at a linear rate: 1e-4 (was 1e-3) took T02 with
/// three bounds 9 → 8 SQP iterations, the disc 12 → 11, with the second
/// differences' rounding (~1e-16/δ² ≈ 1e-8 relative) still far below the
/// Hessian model's needs.
const TRACK_STEP: f64 = 1e-4;
/// The constrained SQP stops at a QP step d with stationarity residual
/// ‖2λ + Jᵀμ − Gᵀπ‖∞ and ‖d‖∞ both at most KKT_TOL·max(1, ‖2λ‖∞): the
/// energy is then within ~KKT_TOL² of the sampled problem's minimum, and the
/// last iterates converge with a ratio ~1e-2 (the moving samples' curvature
/// is O(δ²) accurate), so 1e-9 had cost an extra iteration whenever rounding
/// put the residual just above it (T02: 9 iterations or 8).
const KKT_TOL: f64 = 1e-8;
/// Armijo constant.
const ARMIJO: f64 = 1e-4;
/// Step halvings per line search.
const MAX_HALVINGS: usize = 30;

/// The sampled problem at one λ: the goal error with J, the sampled
/// constraints γ with G = ∂γ/∂λ.
#[derive(Clone)]
struct Lin {
    lambda: Vec<f64>,
    endpoint: Vec<f64>,
    c: Vec<f64>,
    jk: DMatrix<f64>,
    j: DMatrix<f64>,
    g: Vec<f64>,
    gj: DMatrix<f64>,
    /// For the rows i of the moving samples inside (0, T): (i, γ_tλ, γ_tt),
    /// the data of the local reduction's curvature term
    /// ([`Solver::lagrangian_hessian`]).
    reduction: Vec<(usize, DVector<f64>, f64)>,
    /// The second-order flows for the Lagrangian Hessian, when the
    /// linearization computed them ([`Sampler::linearize_curved`]).
    curved: Option<Curved>,
}

/// Second-order flows at λ from the linearization's pass: at `times` (the
/// samples whose rows had a positive multiplier), then at T (last).
#[derive(Clone)]
struct Curved {
    times: Vec<f64>,
    flows: Vec<sim::SecondOrderFlow>,
}

/// The evaluation points of a [`Sampler`]: the samples, then for each
/// moving sample inside (δ, T − δ) its stencil t − δ, t + δ.
struct Evaluation {
    /// The points, sorted.
    times: Vec<f64>,
    /// Each point's place in `times`, in the order samples, stencils.
    place: Vec<usize>,
    /// How many of the points are samples.
    samples: usize,
    /// The sample indices of the moving samples with a stencil.
    moving: Vec<usize>,
}

/// The values of the sampled problem at one λ ([`Sampler::values`]).
struct Sampled {
    /// The goal error.
    c: Vec<f64>,
    /// γ at the samples (row-major by sample).
    g: Vec<f64>,
    /// The moving samples with a stencil, and every row's values at its
    /// t − δ and t + δ.
    moving: Vec<usize>,
    stencils: Vec<(Vec<f64>, Vec<f64>)>,
}

fn theta(c: &[f64], g: &[f64]) -> f64 {
    c.iter().map(|v| v.abs()).sum::<f64>() + g.iter().map(|v| (-v).max(0.0)).sum::<f64>()
}

fn worst(g: &[f64]) -> f64 {
    g.iter().fold(f64::INFINITY, |a, v| a.min(*v))
}

fn energy(l: &[f64]) -> f64 {
    l.iter().map(|v| v * v).sum()
}

/// The sample grid and the rows of the constraints.
struct Sampler<'c> {
    constraints: &'c Constraints,
    rows: Vec<(Row, usize)>,
    /// The equally spaced grid (its last time T); those within half an
    /// interval of a moving sample are left out of `times` (but T), which
    /// would otherwise pin the trajectory at two samples with the minimum
    /// between them.
    grid: Vec<f64>,
    /// Clusters of fixed samples added where a moving sample failed
    /// ([`Sampler::track`]).
    fixed: Vec<f64>,
    /// Moving samples, each following a near-active local minimum of the
    /// constraints ([`Sampler::follow`]).
    tracked: Vec<f64>,
    /// The basis's breakpoints inside (0, T), where γ(t) has a kink (the
    /// inputs of a piecewise basis jump or bend there): fixed samples, and
    /// no moving sample's stencil may straddle one ([`Sampler::at_kink`]).
    kinks: Vec<f64>,
    /// Every sample time, sorted, the last one T: the union of the grid,
    /// the fixed and the moving samples and the kinks.
    times: Vec<f64>,
    horizon: f64,
}

impl<'c> Sampler<'c> {
    fn new(constraints: &'c Constraints, horizon: f64, kinks: Vec<f64>) -> Self {
        let grid = (0..=PLAN_SAMPLES)
            .map(|k| (horizon * k as f64 / PLAN_SAMPLES as f64).min(horizon))
            .collect();
        let mut kinks: Vec<f64> = kinks
            .into_iter()
            .filter(|b| *b > 0.0 && *b < horizon)
            .collect();
        kinks.sort_by(f64::total_cmp);
        let mut s = Self {
            constraints,
            rows: constraints.rows(),
            grid,
            fixed: Vec::new(),
            tracked: Vec::new(),
            kinks,
            times: Vec::new(),
            horizon,
        };
        s.merge();
        s
    }

    /// `times` from the grid, fixed and tracked samples (those within
    /// 1e-12·T of another are one).
    fn merge(&mut self) {
        let half = 0.5 * self.horizon / PLAN_SAMPLES as f64;
        let n = self.grid.len();
        let grid =
            self.grid.iter().enumerate().filter(|(k, t)| {
                *k + 1 == n || self.tracked.iter().all(|s| (*s - **t).abs() >= half)
            });
        let mut all: Vec<f64> = grid
            .map(|(_, t)| *t)
            .chain(self.fixed.iter().copied())
            .chain(self.kinks.iter().copied())
            .chain(self.tracked.iter().copied())
            .collect();
        all.sort_by(f64::total_cmp);
        let tol = 1e-12 * self.horizon;
        all.dedup_by(|b, a| (*b - *a).abs() <= tol);
        self.times = all;
    }

    /// The kink whose distance to t is at most the stencil's half-width
    /// δ = [`TRACK_STEP`]·T, if any: a moving sample there would take its
    /// curvature (the parabola's vertex and the reduction's γ_tt) across the
    /// kink, which is meaningless; the kink's own fixed sample holds a
    /// minimum there instead (exactly where the minimum is the kink, to
    /// O(γ_tt δ²) where it is a smooth one closer than δ).
    fn at_kink(&self, t: f64) -> Option<f64> {
        let delta = TRACK_STEP * self.horizon;
        let k = self.kinks.partition_point(|b| *b < t - delta);
        self.kinks
            .get(k)
            .copied()
            .filter(|b| (b - t).abs() <= delta)
    }

    /// The index of the sample time nearest to t.
    fn index_of(&self, t: f64) -> usize {
        let k = self.times.partition_point(|s| *s < t);
        match (k.checked_sub(1), self.times.get(k)) {
            (Some(j), Some(s)) if (t - self.times[j]).abs() < (s - t).abs() => j,
            (Some(j), None) => j,
            _ => k,
        }
    }

    /// Track the local minima at `ts` (those of violated constraints found
    /// by the dense check): a moving sample at each, or, where one already
    /// sits within [`TRACK_STEP`]·T (it did not find the minimum), a
    /// cluster of fixed samples t + kδ (k = −CLUSTER..=CLUSTER,
    /// δ = T/(2·CHECK_POINTS)); returns how many samples were added (the
    /// grid times a new moving sample displaces are not subtracted).
    fn track(&mut self, ts: &[f64]) -> usize {
        let mut added = 0;
        let near = TRACK_STEP * self.horizon;
        let delta = self.horizon / (2.0 * CHECK_POINTS as f64);
        for &t in ts {
            let t = t.clamp(0.0, self.horizon);
            if self.tracked.iter().any(|s| (s - t).abs() <= near) || self.at_kink(t).is_some() {
                for k in -CLUSTER..=CLUSTER {
                    let c = (t + k as f64 * delta).clamp(0.0, self.horizon);
                    if self
                        .fixed
                        .iter()
                        .all(|f| (f - c).abs() > 1e-9 * self.horizon)
                    {
                        self.fixed.push(c);
                        added += 1;
                    }
                }
                self.fixed.sort_by(f64::total_cmp);
            } else {
                self.tracked.push(t);
                added += 1;
            }
        }
        self.merge();
        added
    }

    /// Local reduction between iterates, at the new λ with its sampled
    /// values ([`Sampled`], at the current times and stencils):
    ///
    /// 1. a near-active local minimum over the samples (γ no larger than at
    ///    its neighbours and below [`TRACK_NEAR`]·(1 + max|γ|)) with no
    ///    moving sample within one grid interval gets one, at the vertex of
    ///    the parabola through its three samples;
    /// 2. each moving sample inside (δ, T − δ) takes one Newton step toward
    ///    the minimum of its most active row, from that row's values at t
    ///    and t ± δ (δ = [`TRACK_STEP`]·T; a parabola's vertex, so the step
    ///    is exact to O(δ²) and a sample at the minimum stays there); one
    ///    whose row has no minimum there (γ concave or linear on the
    ///    stencil) and is not near the limit is dropped (it had walked a
    ///    grid interval per iterate displacing the grid samples: T02 with
    ///    three bounds carried one for six iterates; the doorway 14 → 13
    ///    SQP iterations).
    ///
    /// Samples that follow the touching points keep the sampled problem's
    /// constraint equal to the semi-infinite one, min_t γ(t, λ) ≥ 0, whose
    /// gradient at the minimizer is ∂γ/∂λ there (envelope theorem), so the
    /// SQP converges to the plan that touches the limit instead of one
    /// pinned at two samples with a dip between (which had cost up to five
    /// check rounds, or, adding samples, a halving of the gap per
    /// iteration). Returns the previous times, each at its new place (for
    /// [`Sampler::remap`]), when any sample moved or was added.
    fn follow(&mut self, at: &Sampled) -> Option<Vec<f64>> {
        let g = &at.g;
        let r = self.rows.len();
        let n = self.times.len();
        if r == 0 || g.len() != r * n || at.stencils.len() != at.moving.len() {
            return None;
        }
        let spacing = self.horizon / PLAN_SAMPLES as f64;
        let near = TRACK_NEAR * (1.0 + g.iter().fold(0.0_f64, |a, v| a.max(v.abs())));
        let mut moved: Vec<f64> = self.times.clone();
        let mut changed = false;
        // 1. New near-active minima.
        for row in 0..r {
            let at = |k: usize| g[k * r + row];
            for k in 1..n.saturating_sub(1) {
                let (gl, gk, gr) = (at(k - 1), at(k), at(k + 1));
                if !(gk <= gl && gk <= gr && gk < near) {
                    continue;
                }
                let (tl, tk, tr) = (self.times[k - 1], self.times[k], self.times[k + 1]);
                if self.tracked.iter().any(|s| (s - tk).abs() < spacing) {
                    continue;
                }
                // The vertex from the divided differences:
                // t* = (tl + tk)/2 − d1/(2 d2).
                let d1 = (gk - gl) / (tk - tl);
                let d2 = ((gr - gk) / (tr - tk) - d1) / (tr - tl);
                let t = if d2 > 0.0 {
                    (0.5 * (tl + tk) - d1 / (2.0 * d2)).clamp(tl, tr)
                } else {
                    tk
                };
                if self.at_kink(t).is_some() {
                    continue;
                }
                self.tracked.push(t);
                changed = true;
            }
        }
        // 2. Newton steps of the moving samples.
        let delta = TRACK_STEP * self.horizon;
        for (&k, (lo, hi)) in at.moving.iter().zip(&at.stencils) {
            let c = self.times[k];
            let g0 = &g[k * r..(k + 1) * r];
            let Some(row) = (0..r).min_by(|a, b| g0[*a].total_cmp(&g0[*b])) else {
                continue;
            };
            let curvature = lo[row] - 2.0 * g0[row] + hi[row];
            if curvature <= 0.0 && g0[row] >= near {
                // No minimum here and nothing near the limit: the sample
                // lost its minimum (the constraint lifted off). It would
                // walk by a grid interval per iterate, displacing the grid
                // samples; the grid takes over, and a new sample starts
                // where a minimum comes near the limit again.
                if let Some(j) = self.tracked.iter().position(|s| *s == c) {
                    self.tracked.remove(j);
                    changed = true;
                }
                continue;
            }
            let step = if curvature > 0.0 {
                delta * (lo[row] - hi[row]) / (2.0 * curvature)
            } else if lo[row] < hi[row] {
                -spacing
            } else {
                spacing
            };
            let t = (c + step.clamp(-spacing, spacing)).clamp(0.0, self.horizon);
            if t != c
                && let Some(j) = self.tracked.iter().position(|s| *s == c)
            {
                // A sample that reaches a kink ends there: its multiplier
                // goes to the kink's fixed sample.
                if let Some(b) = self.at_kink(t) {
                    moved[k] = b;
                    self.tracked.remove(j);
                } else {
                    moved[k] = t;
                    self.tracked[j] = t;
                }
                changed = true;
            }
        }
        // Moving samples that met (two stencils overlap) are one.
        self.tracked.sort_by(f64::total_cmp);
        self.tracked.dedup_by(|b, a| (*b - *a).abs() <= 2.0 * delta);
        if !changed {
            return None;
        }
        self.merge();
        Some(moved)
    }

    /// The sample times (sorted, each once) with a row whose multiplier in
    /// `pi` (one per sample row) is positive: where the Lagrangian Hessian
    /// needs the constraints' curvature.
    fn active_times(&self, pi: &[f64]) -> Vec<f64> {
        let r = self.rows.len().max(1);
        let mut t: Vec<f64> = (0..pi.len().min(self.m()))
            .filter(|&i| pi[i] > 0.0)
            .map(|i| self.times[i / r])
            .collect();
        t.dedup();
        t
    }

    /// The moving samples as fixed ones (with the grid times they had
    /// displaced back); returns the previous times at their places (for
    /// [`Sampler::remap`]).
    fn freeze(&mut self) -> Vec<f64> {
        let moved = self.times.clone();
        self.fixed.append(&mut self.tracked);
        self.fixed.sort_by(f64::total_cmp);
        self.merge();
        moved
    }

    /// Sample-indexed values (multipliers) carried from the previous times
    /// to the current ones: `moved` holds each previous time at its new
    /// place ([`Sampler::follow`]); new samples start at zero.
    fn remap(&self, moved: &[f64], values: &[f64]) -> Vec<f64> {
        let r = self.rows.len();
        let mut out = vec![0.0; self.m()];
        for (j, t) in moved.iter().enumerate() {
            let k = self.index_of(*t);
            for row in 0..r {
                if let Some(v) = values.get(j * r + row) {
                    out[k * r + row] += *v;
                }
            }
        }
        out
    }

    fn m(&self) -> usize {
        self.rows.len() * self.times.len()
    }

    /// Where the planner evaluates: the samples and the stencils t ± δ of
    /// the moving samples inside (δ, T − δ), in one sorted list, so that
    /// the linearization, the line search's values and the moving samples'
    /// steps share one quadrature rule (the rule of a new list of times
    /// costs about as much as the evaluation).
    fn plan_evaluation(&self) -> Evaluation {
        let delta = TRACK_STEP * self.horizon;
        let n = self.times.len();
        let moving: Vec<usize> = (0..n)
            .filter(|&k| {
                let t = self.times[k];
                t > delta && t < self.horizon - delta && self.tracked.contains(&t)
            })
            .collect();
        let mut points: Vec<f64> = self.times.clone();
        for &k in &moving {
            points.push(self.times[k] - delta);
            points.push(self.times[k] + delta);
        }
        let mut order: Vec<usize> = (0..points.len()).collect();
        order.sort_by(|a, b| points[*a].total_cmp(&points[*b]));
        let mut place = vec![0; points.len()];
        for (sorted, &i) in order.iter().enumerate() {
            place[i] = sorted;
        }
        Evaluation {
            times: order.iter().map(|&i| points[i]).collect(),
            place,
            samples: n,
            moving,
        }
    }

    /// The states at the evaluation's times under λ, by the quadrature map
    /// or the integrator, then q(T).
    fn states_at<M: ControlAffine + ?Sized>(
        solver: &Solver<'_, M>,
        lambda: &[f64],
        times: &[f64],
    ) -> Option<Vec<Vec<f64>>> {
        let map = &solver.map;
        match map.quadrature_flows_at(lambda, times, Order::Value) {
            Some(flows) => Some(flows.ok()?.into_iter().map(|f| f.state).collect()),
            None => {
                let mut with_end = times.to_vec();
                with_end.push(map.param().horizon());
                sim::states_at(
                    map.system(),
                    map.param(),
                    lambda,
                    map.start(),
                    &with_end,
                    &solver.base_integrator(),
                )
                .ok()
            }
        }
    }

    /// Every row's value at the state q and time t under λ into `out`
    /// (`phi` and `u` hold the basis and the inputs there).
    #[allow(clippy::too_many_arguments)]
    fn rows_into(
        &self,
        param: &Parametrization,
        lambda: &[f64],
        t: f64,
        q: &[f64],
        phi: &mut [f64],
        u: &mut [f64],
        out: &mut [f64],
    ) {
        param.eval(t, lambda, phi, u);
        for ((row, _), o) in self.rows.iter().zip(out.iter_mut()) {
            *o = self.constraints.value(*row, q, u);
        }
    }

    /// The first look at a plan's constraints by the quadrature map: γ at
    /// [`SCREEN_POINTS`] + 1 equally spaced times (one evaluation of the
    /// quadrature states, no integration), the smallest margins found there
    /// and the violated local minima, each at the vertex of the parabola
    /// through its neighbours (where the planner starts moving samples);
    /// `None` when the map integrates.
    fn screen<M: ControlAffine + ?Sized>(
        &self,
        solver: &Solver<'_, M>,
        lambda: &[f64],
    ) -> Option<Checked> {
        let t_end = self.horizon;
        let times: Vec<f64> = (0..=SCREEN_POINTS)
            .map(|k| (t_end * k as f64 / SCREEN_POINTS as f64).min(t_end))
            .collect();
        let states = solver.map.quadrature_states_at(lambda, &times)?.ok()?;
        let param = solver.map.param();
        let (mut phi, mut u) = (vec![0.0; param.basis().len()], vec![0.0; param.nu()]);
        let values: Vec<Vec<f64>> = times
            .iter()
            .zip(&states)
            .map(|(t, q)| {
                let mut v = vec![0.0; self.rows.len()];
                self.rows_into(param, lambda, *t, q, &mut phi, &mut u, &mut v);
                v.iter_mut().for_each(|x| *x = as_margin(*x));
                v
            })
            .collect();
        let mut margins = self.constraints.margins_template();
        let mut low_times = Vec::new();
        let last = times.len() - 1;
        for (r, (_, k)) in self.rows.iter().enumerate() {
            let at = |i: usize| values[i][r];
            for i in 0..=last {
                let v = at(i);
                if v < margins[*k].margin {
                    margins[*k].margin = v;
                    margins[*k].t = times[i];
                }
                let left = if i > 0 { at(i - 1) } else { f64::INFINITY };
                let right = if i < last { at(i + 1) } else { f64::INFINITY };
                if !(v <= left && v < right && v < 0.0) {
                    continue;
                }
                let t = if i > 0 && i < last {
                    let h = times[i + 1] - times[i];
                    let curvature = left - 2.0 * v + right;
                    if curvature > 0.0 && curvature.is_finite() {
                        (times[i] + 0.5 * h * (left - right) / curvature)
                            .clamp(times[i - 1], times[i + 1])
                    } else {
                        times[i]
                    }
                } else {
                    times[i]
                };
                low_times.push(t);
            }
        }
        Some(Checked {
            report: ConstraintReport::from_margins(margins, times.len()),
            low_times,
            end: None,
        })
    }

    /// (e, γ) at λ from a state-only evaluation, with the values on the
    /// moving samples' stencils; `None` on failure.
    fn values<M: ControlAffine + ?Sized>(
        &self,
        solver: &Solver<'_, M>,
        lambda: &[f64],
    ) -> Option<Sampled> {
        let ev = self.plan_evaluation();
        let qs = Self::states_at(solver, lambda, &ev.times)?;
        let c = solver.goal.error(qs.last()?);
        let param = solver.map.param();
        let r = self.rows.len();
        let (mut phi, mut u) = (vec![0.0; param.basis().len()], vec![0.0; param.nu()]);
        let mut at = |i: usize, out: &mut [f64]| {
            let k = ev.place[i];
            self.rows_into(param, lambda, ev.times[k], &qs[k], &mut phi, &mut u, out);
        };
        let mut g = vec![0.0; ev.samples * r];
        for (i, out) in g.chunks_exact_mut(r.max(1)).enumerate() {
            at(i, out);
        }
        let stencils: Vec<(Vec<f64>, Vec<f64>)> = (0..ev.moving.len())
            .map(|j| {
                let (mut lo, mut hi) = (vec![0.0; r], vec![0.0; r]);
                at(ev.samples + 2 * j, &mut lo);
                at(ev.samples + 2 * j + 1, &mut hi);
                (lo, hi)
            })
            .collect();
        let finite = c
            .iter()
            .chain(&g)
            .chain(stencils.iter().flat_map(|(a, b)| a.iter().chain(b)))
            .all(|v| v.is_finite());
        finite.then_some(Sampled {
            c,
            g,
            moving: ev.moving,
            stencils,
        })
    }

    /// The linearization at λ (one sensitivity integration).
    fn linearize<M: ControlAffine + ?Sized>(
        &self,
        solver: &Solver<'_, M>,
        lambda: Vec<f64>,
    ) -> Result<Lin, String> {
        self.linearize_curved(solver, lambda, None)
    }

    /// [`Sampler::linearize`], and where the map is a quadrature and `pi`
    /// (multipliers of the samples' rows) is given, in the same pass the
    /// second-order flows at the samples with a positive multiplier and at
    /// T ([`Curved`]: the Lagrangian Hessian at the new λ with the last
    /// QP's multipliers, which [`Solver::lagrangian_hessian`] would
    /// otherwise compute by a second pass; T02 with three bounds −17 %).
    fn linearize_curved<M: ControlAffine + ?Sized>(
        &self,
        solver: &Solver<'_, M>,
        lambda: Vec<f64>,
        pi: Option<&[f64]>,
    ) -> Result<Lin, String> {
        let map = &solver.map;
        let param = map.param();
        let ev = self.plan_evaluation();
        let delta = TRACK_STEP * self.horizon;
        let moving = &ev.moving;
        let times = &ev.times;
        let curved_times = pi.map_or_else(Vec::new, |pi| self.active_times(pi));
        let mut curved = None;
        let flows = match pi {
            Some(_) => {
                let mask: Vec<bool> = times
                    .iter()
                    .map(|t| curved_times.binary_search_by(|c| c.total_cmp(t)).is_ok())
                    .collect();
                map.quadrature_flows_with_hessians_at(&lambda, times, &mask)
                    .map(|f| f.map(|f| (f, mask)))
            }
            None => map
                .quadrature_flows_at(&lambda, times, Order::Jacobian)
                .map(|f| f.map(|f| (f, Vec::new()))),
        };
        let sens: Vec<(Vec<f64>, DMatrix<f64>)> = match flows {
            Some(flows) => {
                let (mut flows, mask) = flows.map_err(|e| e.to_string())?;
                let end = flows.pop();
                let mut with_hessians = Vec::new();
                let mut sens = Vec::with_capacity(flows.len());
                for (k, f) in flows.into_iter().enumerate() {
                    if mask.get(k).copied().unwrap_or(false) {
                        sens.push((f.state.clone(), f.jacobian.clone()));
                        with_hessians.push(f);
                    } else {
                        sens.push((f.state, f.jacobian));
                    }
                }
                if let Some(end) = end.filter(|_| pi.is_some()) {
                    with_hessians.push(end);
                    curved = Some(Curved {
                        times: curved_times,
                        flows: with_hessians,
                    });
                }
                sens
            }
            None => sim::sensitivities_at(
                map.system(),
                param,
                &lambda,
                map.start(),
                times,
                &solver.base_integrator(),
            )
            .map_err(|e| e.to_string())?,
        };
        let by_eval: Vec<Option<&(Vec<f64>, DMatrix<f64>)>> =
            ev.place.iter().map(|&k| sens.get(k)).collect();
        let (endpoint, jk) = by_eval[self.times.len() - 1].cloned().ok_or("no samples")?;
        let c = solver.goal.error(&endpoint);
        let j = match solver.goal.jacobian(&endpoint) {
            Some(d) => d * &jk,
            None => jk.clone(),
        };
        let p = lambda.len();
        let n = endpoint.len();
        let r = self.rows.len();
        let mut phi = vec![0.0; param.basis().len()];
        let mut u = vec![0.0; param.nu()];
        let mut scratch = vec![0.0; n];
        // Every row's value and gradient (row-major) at eval point i.
        let mut linearize_at = |i: usize, values: &mut [f64], grads: &mut [f64]| -> Option<()> {
            let (q, s) = by_eval[i]?;
            param.eval(times[ev.place[i]], &lambda, &mut phi, &mut u);
            for (((row, _), v), grad) in self
                .rows
                .iter()
                .zip(values.iter_mut())
                .zip(grads.chunks_exact_mut(p))
            {
                *v = self
                    .constraints
                    .linearize(*row, q, s, &u, &phi, grad, &mut scratch);
            }
            Some(())
        };
        let samples = self.times.len();
        let mut g = vec![0.0; self.m()];
        let mut grads = vec![0.0; self.m() * p];
        for k in 0..samples {
            linearize_at(
                k,
                &mut g[k * r..(k + 1) * r],
                &mut grads[k * r * p..(k + 1) * r * p],
            )
            .ok_or("no samples")?;
        }
        let gj = DMatrix::from_row_slice(self.m(), p, &grads);
        // The local reduction's curvature data of the moving samples:
        // γ_tλ and γ_tt by central differences in t of the exact values
        // and gradients at t ± δ (errors O(δ²) ~ 1e-8 relative, in the
        // Hessian model only).
        let mut reduction = Vec::new();
        let (mut lo, mut hi) = (vec![0.0; r], vec![0.0; r]);
        let (mut lo_grads, mut hi_grads) = (vec![0.0; r * p], vec![0.0; r * p]);
        for (jm, &k) in moving.iter().enumerate() {
            linearize_at(samples + 2 * jm, &mut lo, &mut lo_grads).ok_or("no samples")?;
            linearize_at(samples + 2 * jm + 1, &mut hi, &mut hi_grads).ok_or("no samples")?;
            for row in 0..r {
                let i = k * r + row;
                let g_tt = (lo[row] - 2.0 * g[i] + hi[row]) / (delta * delta);
                let g_tl = DVector::from_iterator(
                    p,
                    lo_grads[row * p..(row + 1) * p]
                        .iter()
                        .zip(&hi_grads[row * p..(row + 1) * p])
                        .map(|(a, b)| (b - a) / (2.0 * delta)),
                );
                reduction.push((i, g_tl, g_tt));
            }
        }
        if c.iter().chain(&g).any(|v| !v.is_finite()) || j.iter().any(|v| !v.is_finite()) {
            return Err("the trajectory or a constraint is not finite".into());
        }
        Ok(Lin {
            lambda,
            endpoint,
            c,
            jk,
            j,
            g,
            gj,
            reduction,
            curved,
        })
    }
}

/// A step when the linearized constraints are inconsistent: damped
/// Gauss–Newton on the violated rows and the goal,
/// d = −Bᵀ(BBᵀ + ν²I)⁻¹r, B = [J; G_violated], r = [c; γ_violated].
fn least_squares_step(lin: &Lin) -> DVector<f64> {
    let p = lin.lambda.len();
    let viol: Vec<usize> = (0..lin.g.len()).filter(|&i| lin.g[i] < 0.0).collect();
    let k = lin.c.len();
    let mut b = DMatrix::zeros(k + viol.len(), p);
    let mut r = DVector::zeros(k + viol.len());
    b.view_mut((0, 0), (k, p)).copy_from(&lin.j);
    for i in 0..k {
        r[i] = lin.c[i];
    }
    for (a, &i) in viol.iter().enumerate() {
        b.set_row(k + a, &lin.gj.row(i));
        r[k + a] = lin.g[i];
    }
    let svd = Svd::new(&b);
    let nu = 1e-3 * svd.max();
    let d = svd.solve(r.as_slice(), nu, 1e-12);
    DVector::from_iterator(p, d.iter().map(|v| -v))
}

/// H = W made positive definite, changing the QP's solution as little as
/// possible. With P = VVᵀ the projector on the row space of A (the goal
/// Jacobian and the constraint rows active in the last QP, fixed along the
/// QP's feasible set) and Z an orthonormal basis of its complement:
///
/// H = W + δ ZZᵀ + ρP,
///
/// where δ = 0 when the reduced Hessian ZᵀWZ is positive definite (then H
/// has the same ZᵀHZ and ZᵀHY, hence the same QP step while the active set
/// holds) and otherwise the inertia correction of [`super::sqp`]: the shift
/// that mirrors ZᵀWZ's smallest eigenvalue to max(|λ_min|, 1e-4·scale); ρ
/// is the smallest of a few that makes H positive definite. Mirroring the
/// spectrum of W as a whole (the fallback) would mix the goal's row space
/// into the tangent directions, and gave steps along near-flat directions
/// that the line search cut to 1e-4 on every other iteration (the sphere
/// around a disc: 60 iterations to a KKT residual of 7e-3).
fn convexify(w: &DMatrix<f64>, a: &DMatrix<f64>) -> (DMatrix<f64>, Option<DMatrix<f64>>) {
    if w.clone().cholesky().is_some() {
        return (w.clone(), None);
    }
    let p = w.nrows();
    if a.nrows() > 0 && a.iter().all(|v| v.is_finite()) {
        let z = null_space(a);
        let proj = DMatrix::identity(p, p) - &z * z.transpose();
        let scale = w.amax().max(2.0);
        let mut base = w.clone();
        if z.ncols() > 0 {
            let reduced = z.transpose() * w * &z;
            let lmin = reduced.symmetric_eigen().eigenvalues.min();
            if lmin.is_finite() && lmin <= 1e-8 * scale {
                let delta = lmin.abs().max(1e-4 * scale) - lmin;
                base += &z * z.transpose() * delta;
            }
        }
        for f in [0.0, 1.0, 10.0, 100.0, 1e3, 1e4] {
            let extra = &proj * (f * scale);
            let h = &base + &extra;
            if h.clone().cholesky().is_some() {
                return (h, (f > 0.0).then_some(extra));
            }
        }
    }
    let eig = w.clone().symmetric_eigen();
    let lmax = eig.eigenvalues.amax().max(2.0);
    let d = eig.eigenvalues.map(|v| v.abs().max(1e-4 * lmax));
    (
        &eig.eigenvectors * DMatrix::from_diagonal(&d) * eig.eigenvectors.transpose(),
        None,
    )
}

/// The multipliers (μ, π) of the QP's solution d for the Lagrangian model
/// H − E itself, E = ρP the term [`convexify`] added on a row space (which
/// leaves d unchanged but not the QP's multipliers: they carry ρPd, large
/// while the step restores feasibility): the least-squares solution of
/// Jᵀμ − G_Aᵀπ_A = −((H − E)d + g) on the QP's active rows A, π kept ≥ 0.
/// On the Chaplygin sphere around a disc the QP's own μ had reached 1e5
/// (against ~7), inflating the next Lagrangian Hessian and the merit
/// function's penalty: the SQP stopped after 6 iterations at a KKT residual
/// of 6e-2 with energy 0.07413, and now reaches a KKT point (6.5e-9) with
/// 0.07174 in 18.
fn model_multipliers(
    sol: &qp::QpSolution,
    extra: &DMatrix<f64>,
    j: &DMatrix<f64>,
    gj: &DMatrix<f64>,
) -> (DVector<f64>, DVector<f64>) {
    let (k, p) = (j.nrows(), j.ncols());
    let active: Vec<usize> = (0..sol.pi.len()).filter(|&i| sol.pi[i] > 0.0).collect();
    // B = [Jᵀ, −G_Aᵀ]; B x = −(Hd + g) + E d = Jᵀμ − G_Aᵀπ_A + E d.
    let mut b = DMatrix::zeros(p, k + active.len());
    b.columns_mut(0, k).copy_from(&j.transpose());
    for (a, &i) in active.iter().enumerate() {
        b.set_column(k + a, &(-gj.row(i).transpose()));
    }
    let rhs = b.columns(0, k) * &sol.mu
        - active.iter().fold(DVector::zeros(p), |acc, &i| {
            acc + gj.row(i).transpose() * sol.pi[i]
        })
        + extra * &sol.d;
    // The normal equations (a few unknowns; these are estimates), the SVD
    // where B is (nearly) rank deficient.
    let bt = b.transpose();
    let x = match (&bt * &b).cholesky() {
        Some(ch) => ch.solve(&(&bt * &rhs)),
        None => match b.svd(true, true).solve(&rhs, 1e-12) {
            Ok(x) => x,
            Err(_) => return (sol.mu.clone(), sol.pi.clone()),
        },
    };
    let mu = DVector::from_iterator(k, x.iter().take(k).copied());
    let mut pi = DVector::zeros(sol.pi.len());
    for (a, &i) in active.iter().enumerate() {
        pi[i] = x[k + a].max(0.0);
    }
    (mu, pi)
}

/// An orthonormal basis Z (p × (p − r)) of the complement of the row space
/// of `a` (k × p, numerical rank r: |Rᵢᵢ| > 10⁻¹⁰|R₀₀|), the last p − r
/// columns of the full Q of a column-pivoted Householder QR of aᵀ. O(p²k):
/// it replaced an SVD of `a` and an eigendecomposition of I − P, which were
/// most of [`convexify`]'s cost (the same Z up to a rotation, and
/// everything `convexify` does is invariant under it).
fn null_space(a: &DMatrix<f64>) -> DMatrix<f64> {
    let p = a.ncols();
    let qr = a.transpose().col_piv_qr();
    let r = qr.r();
    let n = r.nrows().min(r.ncols());
    let top = if n > 0 { r[(0, 0)].abs() } else { 0.0 };
    let rank = (0..n)
        .filter(|&i| r[(i, i)].abs() > 1e-10 * top && top > 0.0)
        .count();
    let mut qt = DMatrix::identity(p, p);
    qr.q_tr_mul(&mut qt);
    qt.rows(rank, p - rank).transpose()
}

/// Minimum-energy data of a run.
struct SqpOutcome {
    /// False when the first QP already failed (inconsistent linearization).
    qp_ok: bool,
    lin: Lin,
    iterations: usize,
    kkt_residual: f64,
    mu: Vec<f64>,
    message: String,
    log: Vec<SqpIteration>,
}

impl<M: ControlAffine + ?Sized> Solver<'_, M> {
    /// The feasibility iteration from λ (module docs): a point of the
    /// sampled problem with ‖c‖ ≤ tol and γ ≥ −SAMPLE_TOL.
    fn restore(
        &mut self,
        s: &mut Sampler<'_>,
        lambda: Vec<f64>,
    ) -> Result<Lin, (String, Vec<f64>)> {
        let lin = s.linearize(self, lambda.clone()).map_err(|e| (e, lambda))?;
        self.restore_from(s, lin)
    }

    /// [`Solver::restore`] from the linearization `lin` at the samples'
    /// current times (the SQP's last, which the polish after it reuses).
    fn restore_from(&mut self, s: &mut Sampler<'_>, lin: Lin) -> Result<Lin, (String, Vec<f64>)> {
        let tol = self.opts.tol;
        // A linearization from before the samples last moved (an SQP that
        // stopped on a failed linearization) is redone at the current ones.
        let mut lin = if lin.g.len() == s.m() {
            lin
        } else {
            let lambda = lin.lambda;
            s.linearize(self, lambda.clone()).map_err(|e| (e, lambda))?
        };
        let mut thetas: Vec<f64> = Vec::new();
        for _ in 0..MAX_FEASIBILITY_ITER {
            let cn = norm(&lin.c);
            let th = theta(&lin.c, &lin.g);
            if cn <= tol && worst(&lin.g) >= -SAMPLE_TOL {
                return Ok(lin);
            }
            // Stagnation: less than 1% progress in the infeasibility over
            // STALL_WINDOW iterations (a locally infeasible problem).
            thetas.push(th);
            if thetas.len() > STALL_WINDOW && th > 0.99 * thetas[thetas.len() - 1 - STALL_WINDOW] {
                return Err((
                    format!(
                        "the feasibility iteration stagnated (error {cn:.2e}, worst sampled margin {:.2e}): the limits may be incompatible with the goal in this horizon and basis",
                        worst(&lin.g)
                    ),
                    lin.lambda,
                ));
            }
            let neg_c = DVector::from_iterator(lin.c.len(), lin.c.iter().map(|v| -v));
            // The minimum-norm step to the linearized constraints, or, when
            // they are inconsistent, to a fraction τ of the way
            // (c + Jd = (1 − τ)c, γ + Gd ≥ (1 − τ)min(γ, 0), feasible at
            // τ = 0 with d = 0): the largest τ = 2⁻ᵏ that works; failing
            // all, a least-squares step on the violations.
            let mut step = None;
            let mut tau = 1.0;
            for _ in 0..8 {
                let rc = &neg_c * tau;
                let rg = DVector::from_iterator(
                    lin.g.len(),
                    lin.g.iter().map(|v| -v + (1.0 - tau) * v.min(0.0)),
                );
                if let Ok(sol) = qp::least_norm(&lin.j, &rc, &lin.gj, &rg) {
                    step = Some(sol.d);
                    break;
                }
                tau *= 0.5;
            }
            let (d, damping, tau) = match step {
                Some(d) => (d, 1.0 - tau, tau),
                None => (least_squares_step(&lin), 1.0, 1.0),
            };
            let mut alpha = 1.0;
            let mut accepted = None;
            for _ in 0..MAX_HALVINGS {
                let trial: Vec<f64> = lin
                    .lambda
                    .iter()
                    .zip(d.iter())
                    .map(|(l, dv)| l + alpha * dv)
                    .collect();
                if let Some(v) = s.values(self, &trial)
                    && theta(&v.c, &v.g) <= (1.0 - ARMIJO * alpha * tau) * th
                {
                    accepted = Some((trial, v));
                    break;
                }
                alpha *= 0.5;
            }
            let Some((trial, at_trial)) = accepted else {
                // At the limit of the arithmetic (nearly dependent rows of
                // close samples): a point within 100·SAMPLE_TOL is kept.
                if cn <= tol && worst(&lin.g) >= -100.0 * SAMPLE_TOL {
                    return Ok(lin);
                }
                return Err((
                    format!(
                        "the feasibility iteration stalled (error {cn:.2e}, worst sampled margin {:.2e})",
                        worst(&lin.g)
                    ),
                    lin.lambda,
                ));
            };
            self.iterations += 1;
            self.history.push(IterationRecord {
                error: cn,
                sigma_ratio: Svd::new(&lin.j).ratio(),
                step_norm: alpha * d.norm(),
                damping,
            });
            let keep = lin.lambda.clone();
            s.follow(&at_trial);
            lin = s.linearize(self, trial).map_err(|e| (e, keep))?;
        }
        Err((
            format!(
                "no plan meeting the goal and the sampled constraints within {MAX_FEASIBILITY_ITER} iterations (error {:.2e}, worst sampled margin {:.2e})",
                norm(&lin.c),
                worst(&lin.g)
            ),
            lin.lambda,
        ))
    }

    /// W = 2I + Σ μᵢ∇²cᵢ − Σ πₖ∇²γₖ at `lin`, the curvature of the active
    /// sampled constraints (πₖ > 0) from one second-order integration
    /// sampled at their times (or the quadrature's); 2I when the second-order sensitivities would
    /// be too large or fail.
    fn lagrangian_hessian(
        &mut self,
        s: &Sampler<'_>,
        lin: &Lin,
        mu: &[f64],
        pi: &[f64],
        hessian_rtol: f64,
    ) -> DMatrix<f64> {
        let p = lin.lambda.len();
        let n = lin.endpoint.len();
        let identity = DMatrix::identity(p, p) * 2.0;
        let active: Vec<usize> = (0..pi.len()).filter(|&i| pi[i] > 0.0).collect();
        if mu.iter().all(|v| *v == 0.0) && active.is_empty() {
            return identity;
        }
        let r = s.rows.len().max(1);
        let times = s.active_times(pi);
        let full = self.base_integrator();
        let loose = crate::sim::IntegratorOptions {
            rtol: full.rtol.max(hessian_rtol),
            atol: full.atol.max(hessian_rtol),
            ..full
        };
        let map = &self.map;
        let de = self.goal.jacobian(&lin.endpoint);
        let wk: Vec<f64> = match &de {
            Some(d) => (d.transpose() * DVector::from_column_slice(mu))
                .as_slice()
                .to_vec(),
            None => mu.to_vec(),
        };
        let goal_curvature = |w: &mut DMatrix<f64>| {
            if let Some(he) = self.goal.weighted_hessian(&lin.endpoint, mu) {
                *w += lin.jk.transpose() * he * &lin.jk;
            }
        };
        // On the integrator: the second-order adjoint of one forward-
        // sensitivity integration stopped at the active times, its adjoint
        // jumping by −πₖ∂γₖ/∂q there (sim::curvature).
        if let Ok(Some(rec)) = map.recorded_at(&lin.lambda, &times, &loose) {
            map.note_hessian(DerivativeMethod::Adjoint);
            let mut w = identity.clone();
            goal_curvature(&mut w);
            let mut jumps = vec![vec![0.0; n]; times.len()];
            for &i in &active {
                let t = s.times[i / r];
                let Some(k) = times.iter().position(|x| *x == t) else {
                    continue;
                };
                let stop = &rec.stops[k];
                if let Some((wq, explicit)) =
                    s.constraints
                        .curvature_parts(s.rows[i % r].0, &stop.state, &stop.jacobian)
                {
                    jumps[k]
                        .iter_mut()
                        .zip(&wq)
                        .for_each(|(j, v)| *j -= pi[i] * v);
                    if let Some(e) = explicit {
                        w -= e * pi[i];
                    }
                }
            }
            w += rec.curvature_with(map.system(), &wk, &jumps);
            return with_reduction(w, lin, pi, identity);
        }
        if second_order_dim(n, p) > MAX_SECOND_ORDER_DIM {
            return identity;
        }
        let precomputed = lin
            .curved
            .as_ref()
            .filter(|c| c.times == times)
            .map(|c| &c.flows);
        let computed;
        let flows = match precomputed {
            Some(flows) => flows,
            None => {
                let flows = match map.quadrature_flows_at(&lin.lambda, &times, Order::Hessian) {
                    Some(flows) => flows,
                    None => {
                        map.note_hessian(DerivativeMethod::Forward);
                        sim::second_order_at(
                            map.system(),
                            map.param(),
                            &lin.lambda,
                            map.start(),
                            &times,
                            &loose,
                        )
                    }
                };
                let Ok(flows) = flows else { return identity };
                computed = flows;
                &computed
            }
        };
        let Some(end) = flows.last() else {
            return identity;
        };
        if map.method() == EndpointMethod::Quadrature {
            map.note_hessian(DerivativeMethod::Quadrature);
        }
        let mut w = identity.clone();
        w += end.contract(&wk);
        goal_curvature(&mut w);
        for &i in &active {
            let t = s.times[i / r];
            let Some(k) = times.iter().position(|x| *x == t) else {
                continue;
            };
            if let Some(c) = s.constraints.curvature(s.rows[i % r].0, &flows[k]) {
                w -= c * pi[i];
            }
        }
        with_reduction(w, lin, pi, identity)
    }

    /// SQP on min |λ|² over the sampled problem from the feasible `lin`.
    fn minimize(&mut self, s: &mut Sampler<'_>, start: Lin) -> SqpOutcome {
        let mut frozen = None;
        let mut out = self.minimize_from(s, start, &mut frozen);
        if let Some(k) = frozen {
            out.message.push_str(&format!(
                "; the touching points cycled, so the moving samples were fixed after iteration {k} (a KKT point of the problem on fixed samples)"
            ));
        }
        out
    }

    /// [`Solver::minimize`], with the iteration at which the moving samples
    /// were frozen into `frozen`.
    fn minimize_from(
        &mut self,
        s: &mut Sampler<'_>,
        start: Lin,
        frozen: &mut Option<usize>,
    ) -> SqpOutcome {
        let p = start.lambda.len();
        let mut lin = start;
        // Least-squares goal multipliers to start with.
        let g0 = DVector::from_iterator(p, lin.lambda.iter().map(|l| 2.0 * l));
        let mut mu: Vec<f64> = Svd::new(&lin.j.transpose())
            .solve(g0.as_slice(), 0.0, 1e-10)
            .iter()
            .map(|v| -v)
            .collect();
        let mut rho = 0.0_f64;
        let mut log = Vec::new();
        let mut kkt_res = f64::NAN;
        let mut hessian_rtol = HESSIAN_RTOL_FAR;
        let mut pi: Vec<f64> = Vec::new();
        let mut damping = 0.0_f64;
        // The best KKT residual so far (by tenfold steps) and the iteration
        // that reached it: no new one in STALL_WINDOW iterations freezes
        // the moving samples (below).
        let mut best = (f64::INFINITY, 0usize);
        for iter in 0..=MAX_SQP_ITER {
            let w = self.lagrangian_hessian(s, &lin, &mu, &pi, hessian_rtol);
            // The equality rows and the rows active in the last QP: W is
            // convexified on their complement only (the QP's solution is
            // unchanged while that active set holds).
            let active: Vec<usize> = (0..pi.len().min(lin.g.len()))
                .filter(|&i| pi[i] > 0.0)
                .collect();
            let mut rows = DMatrix::zeros(lin.j.nrows() + active.len(), p);
            rows.view_mut((0, 0), (lin.j.nrows(), p)).copy_from(&lin.j);
            for (a, &i) in active.iter().enumerate() {
                rows.set_row(lin.j.nrows() + a, &lin.gj.row(i));
            }
            let (mut h, extra) = convexify(&w, &rows);
            for k in 0..p {
                h[(k, k)] += damping;
            }
            let g = DVector::from_iterator(p, lin.lambda.iter().map(|l| 2.0 * l));
            let neg_c = DVector::from_iterator(lin.c.len(), lin.c.iter().map(|v| -v));
            let neg_g = DVector::from_iterator(lin.g.len(), lin.g.iter().map(|v| -v));
            let sol = match qp::solve(&h, &g, &lin.j, &neg_c, &lin.gj, &neg_g) {
                Ok(sol) => sol,
                Err(e) => {
                    return SqpOutcome {
                        qp_ok: iter > 0,
                        lin,
                        iterations: iter,
                        kkt_residual: kkt_res,
                        mu,
                        message: format!("constrained SQP stopped: the QP failed ({e:?})"),
                        log,
                    };
                }
            };
            let (sol_mu, sol_pi) = match &extra {
                Some(e) => model_multipliers(&sol, e, &lin.j, &lin.gj),
                None => (sol.mu.clone(), sol.pi.clone()),
            };
            let stationarity = &g + lin.j.transpose() * &sol_mu - lin.gj.transpose() * &sol_pi;
            kkt_res = stationarity.amax();
            mu = sol_mu.as_slice().to_vec();
            pi = sol_pi.as_slice().to_vec();
            let gnorm = g.amax().max(1.0);
            let th = theta(&lin.c, &lin.g);
            let dnorm = sol.d.amax();
            if dnorm <= 1e-12 * gnorm || (kkt_res <= KKT_TOL * gnorm && dnorm <= KKT_TOL * gnorm) {
                return SqpOutcome {
                    qp_ok: true,
                    lin,
                    iterations: iter,
                    kkt_residual: kkt_res,
                    mu,
                    message: format!(
                        "constrained SQP: KKT point of the sampled problem (residual {kkt_res:.1e}, {} sampled constraints active)",
                        sol_pi.iter().filter(|v| **v > 0.0).count()
                    ),
                    log,
                };
            }
            if iter == MAX_SQP_ITER {
                break;
            }
            rho = rho.max(1.1 * sol_mu.amax().max(sol_pi.amax()) + 1e-8);
            let e0 = energy(&lin.lambda);
            let merit0 = e0 + rho * th;
            let slope = g.dot(&sol.d) - rho * th;
            let mut alpha = 1.0;
            let mut accepted = None;
            // A predicted decrease below the rounding level of the merit
            // (and of the integration) cannot be measured: stop there.
            let measurable = -slope > 1e-13 * merit0.abs().max(1.0);
            if slope < 0.0 && measurable {
                for _ in 0..MAX_HALVINGS {
                    if alpha * dnorm <= 1e-12 * gnorm {
                        break;
                    }
                    let trial: Vec<f64> = lin
                        .lambda
                        .iter()
                        .zip(sol.d.iter())
                        .map(|(l, dv)| l + alpha * dv)
                        .collect();
                    let Some(v) = s.values(self, &trial) else {
                        alpha *= 0.5;
                        continue;
                    };
                    let (c, gv) = (&v.c, &v.g);
                    if energy(&trial) + rho * theta(c, gv) <= merit0 + ARMIJO * alpha * slope {
                        accepted = Some((trial, false, v));
                        break;
                    }
                    // Second-order correction of a rejected full step (the
                    // Maratos effect): the minimum-norm d̂ with
                    // c(λ+d) + J d̂ = 0, γ(λ+d) + G d̂ ≥ 0.
                    if alpha == 1.0 {
                        let rc = DVector::from_iterator(c.len(), c.iter().map(|v| -v));
                        let rg = DVector::from_iterator(gv.len(), gv.iter().map(|v| -v));
                        if let Ok(corr) = qp::least_norm(&lin.j, &rc, &lin.gj, &rg) {
                            let soc: Vec<f64> = trial
                                .iter()
                                .zip(corr.d.iter())
                                .map(|(l, v)| l + v)
                                .collect();
                            if let Some(v2) = s.values(self, &soc)
                                && energy(&soc) + rho * theta(&v2.c, &v2.g)
                                    <= merit0 + ARMIJO * slope
                            {
                                accepted = Some((soc, true, v2));
                                break;
                            }
                        }
                    }
                    alpha *= 0.5;
                }
            }
            let Some((trial, soc, at_trial)) = accepted else {
                return SqpOutcome {
                    qp_ok: true,
                    lin,
                    iterations: iter,
                    kkt_residual: kkt_res,
                    mu,
                    message: format!(
                        "constrained SQP: no further descent at KKT residual {kkt_res:.1e} (the limit of the integration accuracy)"
                    ),
                    log,
                };
            };
            log.push(SqpIteration {
                energy: e0,
                constraint_violation: norm(&lin.c),
                kkt_residual: kkt_res,
                reduced_hessian_min_eigenvalue: f64::NAN,
                hessian_shift: 0.0,
                penalty: rho,
                step_norm: alpha * sol.d.norm(),
                step_length: alpha,
                second_order_correction: soc,
            });
            // Proximal damping τI: raised after a step the line search cut
            // below 1/2 (the QP model was trusted too far — the reduced
            // Hessian is nearly singular along a direction that runs into
            // a constraint), relaxed after full steps; it vanishes at a
            // KKT point (d = 0), so it changes the path, not the result.
            damping = if alpha < 0.5 {
                (4.0 * damping).max(2.0)
            } else if damping > 1e-6 {
                damping / 4.0
            } else {
                0.0
            };
            hessian_rtol = (1e-3 * kkt_res / gnorm).clamp(HESSIAN_RTOL, HESSIAN_RTOL_FAR);
            if kkt_res < 0.1 * best.0 {
                best = (kkt_res, iter);
            }
            if frozen.is_none() && iter >= best.1 + STALL_WINDOW {
                // No tenfold progress in STALL_WINDOW iterations: the
                // touching points cycle (a nearly flat γ(t), where minima
                // come and go as λ moves: the disc with 10 samples cycled
                // with period 8 for 60 iterations). The moving samples
                // become fixed ones for the rest of this SQP, which then
                // converges on a fixed finite problem; the dense check and
                // its resampling take over between the samples.
                *frozen = Some(iter + 1);
                let moved = s.freeze();
                pi = s.remap(&moved, &pi);
            } else if frozen.is_none()
                && let Some(moved) = s.follow(&at_trial)
            {
                pi = s.remap(&moved, &pi);
            }
            let lz = s.linearize_curved(self, trial, Some(&pi));
            match lz {
                Ok(l) => lin = l,
                Err(e) => {
                    return SqpOutcome {
                        qp_ok: iter > 0,
                        lin,
                        iterations: iter,
                        kkt_residual: kkt_res,
                        mu,
                        message: format!("constrained SQP stopped: {e}"),
                        log,
                    };
                }
            }
        }
        SqpOutcome {
            qp_ok: true,
            lin,
            iterations: MAX_SQP_ITER,
            kkt_residual: kkt_res,
            mu,
            message: format!(
                "constrained SQP: stopped after {MAX_SQP_ITER} iterations at KKT residual {kkt_res:.1e}"
            ),
            log,
        }
    }

    fn iterate_of(&self, lin: &Lin) -> Iterate {
        Iterate {
            lambda: lin.lambda.clone(),
            endpoint: lin.endpoint.clone(),
            svd: Svd::new(&lin.j),
            jacobian: lin.j.clone(),
            error: lin.c.clone(),
            rtol: self.map.options().rtol,
            verified: false,
            discrepancy: None,
        }
    }

    /// The check on `points` + 1 equally spaced times and the integrator's
    /// steps, at the working tolerance (its error, ~1e-12, is far below
    /// the constraint tolerance 1e-6).
    fn dense_check(
        &self,
        constraints: &Constraints,
        lambda: &[f64],
        points: usize,
    ) -> crate::error::Result<super::constraints::Checked> {
        let map = &self.map;
        check_grid(
            map.system(),
            map.param(),
            lambda,
            map.start(),
            constraints,
            &self.base_integrator(),
            0.0,
            points,
        )
    }

    /// The coarse check ([`COARSE_POINTS`]) and, if it passes, the full one
    /// ([`CHECK_POINTS`]): the full grid's cost is paid only by a candidate.
    fn staged_check(
        &self,
        constraints: &Constraints,
        lambda: &[f64],
    ) -> crate::error::Result<super::constraints::Checked> {
        let coarse = self.dense_check(constraints, lambda, COARSE_POINTS)?;
        if !coarse.report.satisfied() {
            return Ok(coarse);
        }
        self.dense_check(constraints, lambda, CHECK_POINTS)
    }
}

/// Enforce `constraints` on the result of the unconstrained run `report`
/// (see the module docs); the returned report carries the dense check.
pub(super) fn enforce<M: ControlAffine + ?Sized>(
    solver: &mut Solver<'_, M>,
    report: PlanReport,
    constraints: &Constraints,
) -> PlanReport {
    let initial = report.lambda.clone();
    let with_check = |mut r: PlanReport, c: ConstraintReport| {
        r.constraints = Some(c);
        r
    };
    let param = solver.map.param();
    let mut s = Sampler::new(constraints, param.horizon(), param.basis().breakpoints());
    // The quadrature screen first: a plan that breaks a limit there by more
    // than the tolerance goes to the constrained planner without the dense
    // check (which only a plan that may be returned as it is needs).
    let screened = s
        .screen(solver, &report.lambda)
        .filter(|c| solver.opts.refine_energy || c.report.max_constraint_violation > VIOLATION_TOL);
    let first = match screened {
        Some(c) => c,
        None => match solver.staged_check(constraints, &report.lambda) {
            Ok(c) => c,
            Err(_) => {
                // The unconstrained plan cannot even be integrated densely;
                // its own status stands.
                return report;
            }
        },
    };
    if report.status == PlanStatus::Converged
        && first.report.satisfied()
        && !solver.opts.refine_energy
    {
        return with_check(report, first.report);
    }
    s.track(&first.low_times);
    let mut lambda = report.lambda.clone();
    let mut last_check = first;
    let mut refinement: Option<EnergyRefinement> = None;
    let mut failure: Option<String> = None;
    let mut energy_before = None;
    for round in 0..MAX_ROUNDS {
        // After the first round the minimum-energy SQP resumes from the
        // previous plan directly (its merit function handles the small
        // violations at the new samples); the feasibility iteration comes
        // first where the QP is infeasible there, and always in round 0.
        let resumed = if solver.opts.refine_energy && round > 0 {
            s.linearize(solver, lambda.clone())
                .ok()
                .map(|l| solver.minimize(&mut s, l))
                .filter(|out| out.qp_ok)
        } else {
            None
        };
        // Ok: a minimum-energy result; Err: a feasible plan (pseudoinverse).
        let out: Result<SqpOutcome, Lin> = match resumed {
            Some(out) => Ok(out),
            None => {
                let lin = match solver.restore(&mut s, lambda.clone()) {
                    Ok(l) => l,
                    Err((why, best)) => {
                        lambda = best;
                        failure = Some(why);
                        break;
                    }
                };
                let feasible_energy = energy(&lin.lambda);
                energy_before.get_or_insert(feasible_energy);
                if solver.opts.refine_energy {
                    Ok(solver.minimize(&mut s, lin))
                } else {
                    Err(lin)
                }
            }
        };
        let lin = match out {
            Ok(out) => {
                let feasible_energy = energy_before.unwrap_or(f64::NAN);
                let polished = match solver.restore_from(&mut s, out.lin) {
                    Ok(l) => l,
                    Err((why, best)) => {
                        lambda = best;
                        failure = Some(why);
                        break;
                    }
                };
                refinement = Some(EnergyRefinement {
                    energy_before: energy_before.unwrap_or(feasible_energy),
                    energy_after: energy(&polished.lambda),
                    iterations: refinement.as_ref().map_or(0, |r| r.iterations) + out.iterations,
                    null_space_residual: f64::NAN,
                    kept_original: false,
                    method: RefinementMethod::ConstrainedSqp,
                    kkt_residual: out.kkt_residual,
                    reduced_hessian_pd: None,
                    reduced_hessian_min_eigenvalue: None,
                    multipliers: out.mu,
                    message: out.message,
                    log: out.log,
                });
                polished
            }
            Err(lin) => lin,
        };
        lambda = lin.lambda.clone();
        let mut it = solver.iterate_of(&lin);
        // The full check at once: with the moving samples a round's plan
        // nearly always passes, and the coarse screen would only add its
        // own cost (a quarter of the full check's). Where its integration
        // is the verification's (the quadrature map's, at the default
        // tolerance), its end point verifies the plan: one integration
        // instead of two (−0.5 M instructions on T02).
        let shared = solver.opts.verify
            && !it.verified
            && solver.verification_integrator() == solver.base_integrator();
        let checked = match solver.dense_check(constraints, &lambda, CHECK_POINTS) {
            Ok(c) => c,
            Err(e) => {
                failure = Some(e.to_string());
                break;
            }
        };
        if checked.report.satisfied() {
            let verified = match checked.end.clone() {
                Some(k) if shared => solver.accept_verified(&mut it, k),
                _ => solver.verify(&mut it),
            };
            match verified {
                Ok(true) => {}
                Ok(false) => continue,
                Err(f) => {
                    failure = Some(f.to_string());
                    break;
                }
            }
            let mut c = checked.report;
            c.planner_samples = s.times.len();
            let verification = Verification {
                rtol: 0.0,
                discrepancy: None,
            };
            let r = solver.report(
                PlanStatus::Converged,
                format!(
                    "reached the goal within {:e}, every constraint within {:.0e} on {} points",
                    solver.opts.tol, c.tolerance, c.checked_points
                ),
                Some(&it),
                &initial,
                report.singular_start.clone(),
                refinement,
                solver.opts.verify.then_some(verification),
            );
            return with_check(r, c);
        }
        let added = s.track(&checked.low_times);
        last_check = checked;
        if added == 0 {
            failure = Some("resampling the constraints added no new times".into());
            break;
        }
    }
    // Infeasible: report the last λ with its dense check.
    let checked = solver
        .dense_check(constraints, &lambda, CHECK_POINTS)
        .map(|c| c.report)
        .unwrap_or_else(|_| last_check.report.clone());
    let mut c = checked;
    c.planner_samples = s.times.len();
    let why = failure.unwrap_or_else(|| {
        format!("the constraints still failed the dense check after {MAX_ROUNDS} resampling rounds")
    });
    let status = PlanStatus::Infeasible;
    let it = s.linearize(solver, lambda.clone()).ok();
    let it = it.as_ref().map(|l| solver.iterate_of(l));
    let violation = if c.satisfied() {
        format!(
            "the constraints hold but the goal is missed by {:.2e}",
            it.as_ref().map_or(f64::NAN, Iterate::error_norm)
        )
    } else {
        c.violation_sentence()
    };
    let message = if report.status == PlanStatus::Converged {
        format!("no plan satisfying every constraint was found: {violation}; {why}")
    } else {
        format!(
            "no plan satisfying every constraint was found (the unconstrained planner: {}, {}): {violation}; {why}",
            report.status.as_str(),
            report.message,
        )
    };
    let r = solver.report(
        status,
        message,
        it.as_ref(),
        &initial,
        report.singular_start.clone(),
        refinement,
        None,
    );
    with_check(r, c)
}

/// W plus the local reduction's terms, symmetrized; `identity` (2I) where
/// W is not finite.
fn with_reduction(
    mut w: DMatrix<f64>,
    lin: &Lin,
    pi: &[f64],
    identity: DMatrix<f64>,
) -> DMatrix<f64> {
    // The local reduction (module docs): an active moving sample stands
    // for g(λ) = min_t γ(t, λ), whose Hessian is
    // ∇²γ − γ_tλ γ_tλᵀ / γ_tt at the minimizer (t* moves with λ by
    // dt*/dλ = −γ_tλ/γ_tt); in W = ... − π∇²g this adds
    // π γ_tλ γ_tλᵀ / γ_tt ⪰ 0, the stiffness against rolling the
    // touching point along the limit.
    for (i, g_tl, g_tt) in &lin.reduction {
        if let Some(&pk) = pi.get(*i)
            && pk > 0.0
            && *g_tt > 0.0
        {
            w += g_tl * g_tl.transpose() * (pk / g_tt);
        }
    }
    let w = (&w + w.transpose()) * 0.5;
    if w.iter().all(|v| v.is_finite()) {
        w
    } else {
        identity
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::plan::constraints::Bound;

    fn one_bound() -> Constraints {
        Constraints {
            state_bounds: vec![Bound {
                name: "x".into(),
                index: 0,
                lower: Some(0.0),
                upper: None,
            }],
            ..Constraints::default()
        }
    }

    #[test]
    fn moving_samples_carry_their_multipliers() {
        let c = one_bound();
        let mut s = Sampler::new(&c, 1.0, Vec::new());
        assert_eq!(s.times.len(), PLAN_SAMPLES + 1);
        assert_eq!(s.times.last(), Some(&1.0));
        assert_eq!(s.track(&[0.4321]), 1);
        assert_eq!(s.tracked, vec![0.4321]);
        // A second failure at the same place adds a fixed cluster instead.
        assert_eq!(s.track(&[0.4322]), 2 * CLUSTER as usize + 1);
        let pi: Vec<f64> = s
            .times
            .iter()
            .map(|t| if *t == 0.4321 { 3.0 } else { 0.0 })
            .collect();
        // The moving sample goes to 0.43; the multiplier goes with it.
        let mut moved = s.times.clone();
        let k = s.index_of(0.4321);
        moved[k] = 0.43;
        s.tracked = vec![0.43];
        s.merge();
        let carried = s.remap(&moved, &pi);
        assert_eq!(carried[s.index_of(0.43)], 3.0);
        assert_eq!(carried.iter().sum::<f64>(), 3.0);
        assert_eq!(s.index_of(0.4300000001), s.index_of(0.43));
    }

    #[test]
    fn frozen_samples_stay_with_their_multipliers_and_free_the_grid() {
        let c = one_bound();
        let mut s = Sampler::new(&c, 1.0, Vec::new());
        let spacing = 1.0 / PLAN_SAMPLES as f64;
        // A moving sample next to a grid time displaces it.
        let grid_time = 6.0 * spacing;
        let t = grid_time + 0.2 * spacing;
        assert_eq!(s.track(&[t]), 1);
        assert!(!s.times.contains(&grid_time));
        let pi: Vec<f64> = s
            .times
            .iter()
            .map(|x| if *x == t { 2.5 } else { 0.0 })
            .collect();
        let moved = s.freeze();
        // Fixed where it was, with its multiplier; the grid time is back,
        // and nothing moves any more.
        assert!(s.tracked.is_empty());
        assert!(s.fixed.contains(&t) && s.times.contains(&t));
        assert!(s.times.contains(&grid_time));
        assert_eq!(s.times.len(), PLAN_SAMPLES + 2);
        let carried = s.remap(&moved, &pi);
        assert_eq!(carried[s.index_of(t)], 2.5);
        assert_eq!(carried.iter().sum::<f64>(), 2.5);
    }
}
