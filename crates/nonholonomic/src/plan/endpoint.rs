//! The end-point map K(λ) = q(T; q₀, Φλ) and its exact Jacobian.

use nalgebra::DMatrix;

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};

use crate::error::{Error, Result, check_vector};
use crate::param::Parametrization;
use crate::sim::cascade::{
    MAX_TABLE, Order, QuadratureRule, RuleSize, Stops, cascade_endpoint, cascade_flows_at,
    cascade_flows_masked,
};
use crate::sim::collocation::{
    Collocated, CollocationGrid, GridSize, MAX_PANELS, collocate_with, collocation_adjoint,
};
use crate::sim::{self, IntegratorOptions, Mode};
use crate::system::{Cascade, ControlAffine, detect_cascade, triangular_depth};

use super::goal::{Goal, output_jacobian};
use super::{DerivativeMethod, Derivatives, EndpointMethod, JacobianMethod};

/// The quadrature state of a cascade end-point map: the structure, the
/// a-priori rule of the basis and the last larger rule a control needed.
struct Quadrature {
    cascade: Cascade,
    base: Arc<QuadratureRule>,
    /// The last few larger rules controls needed, newest last.
    larger: RuleCache<()>,
    /// The last few sample stops, with their times and rule size, newest
    /// last: a constrained planner asks for the same samples on every
    /// iterate of a round.
    stopped: Cache<(Vec<f64>, RuleSize), Stops>,
    /// The last few rules with sample times as panel edges, with their
    /// stops (for second-order flows, [`QuadratureRule::with_edges`]).
    edged: Cache<EdgedKey, (QuadratureRule, Stops)>,
}

/// The collocation state of an end-point map: the a-priori grid of the
/// basis, the last larger grids controls needed, and whether a collocation
/// failed to contract (the map integrates from then on).
struct Collocation {
    base: Arc<CollocationGrid>,
    larger: Cache<(), CollocationGrid>,
    failed: AtomicBool,
    /// The panel density the last collocation showed
    /// ([`CollocationGrid::density`]): the next control's grid is sized by
    /// it (the iterates of a plan change little), the first by the
    /// a-priori rule.
    density: Mutex<Option<f64>>,
    /// The last collocation, with its coefficients and working rtol: the
    /// planners ask for K again at the point whose K and J they have.
    last: Mutex<Option<LastCollocation>>,
    /// The levels of triangular fields ([`triangular_depth`]): so many
    /// sweeps are exact.
    depth: Option<usize>,
}

/// A collocation with what it was for (λ, the working rtol) and its grid.
type LastCollocation = (Vec<f64>, f64, Arc<CollocationGrid>, Arc<Collocated>);

/// A collocation is accepted when its error estimate is within this many
/// times the working rtol (of the state's size): the estimate exceeded
/// the true error 6- to 800-fold on the SRC tasks T01–T12 at 4–16 panels.
const ESTIMATE_PER_RTOL: f64 = 10.0;
/// Most refinements of a collocation grid per evaluation.
const REFINEMENTS: usize = 3;

/// Keep at most this many grids in a map's collocation cache (sizes follow
/// the controls and the working tolerance).
const CACHED_GRIDS: usize = 8;

/// The a-priori rules shared between plans, by their basis'
/// [`crate::param::Basis::cache_key`] and size, newest last: tabulating the
/// rule was 9 % of a T02 pseudoinverse plan (callgrind), paid again by
/// every plan of a batch on the same basis.
static SHARED_RULES: RuleCache<(String, RuleSize)> = Mutex::new(Vec::new());

/// Values with their keys, newest last ([`cached`]).
type Cache<K, V> = Mutex<Vec<(K, Arc<V>)>>;
/// Rules with their keys.
type RuleCache<K> = Cache<K, QuadratureRule>;
/// An edged rule's key: its edges, its stops' times and its size.
type EdgedKey = (Vec<f64>, Vec<f64>, RuleSize);

/// Keep at most this many shared rules.
const MAX_SHARED_RULES: usize = 16;

/// The collocation grids shared between plans, like [`SHARED_RULES`].
static SHARED_GRIDS: Cache<(String, GridSize), CollocationGrid> = Mutex::new(Vec::new());

/// The collocation grid of `size` for `param`'s basis, shared when the
/// basis has a cache key.
fn shared_grid(param: &Parametrization, size: GridSize) -> Arc<CollocationGrid> {
    shared(&SHARED_GRIDS, param, size, CollocationGrid::new)
}

/// The a-priori rule of `size` for `param`'s basis, shared when the basis
/// has a cache key.
fn shared_rule(param: &Parametrization, size: RuleSize) -> Arc<QuadratureRule> {
    shared(&SHARED_RULES, param, size, QuadratureRule::new)
}

/// The value `build` makes for `param`'s basis and `size`, kept in `cache`
/// by the basis' cache key and the size (at most [`MAX_SHARED_RULES`]), or
/// built afresh for a basis without a key.
fn shared<S: Copy + PartialEq, V>(
    cache: &Cache<(String, S), V>,
    param: &Parametrization,
    size: S,
    build: impl FnOnce(&Parametrization, S) -> V,
) -> Arc<V> {
    let Some(key) = param.basis().cache_key() else {
        return Arc::new(build(param, size));
    };
    cached(
        cache,
        MAX_SHARED_RULES,
        |(k, s), _| *k == key && *s == size,
        || ((key.clone(), size), build(param, size)),
    )
}

/// Keep at most this many rules in each of [`Quadrature`]'s caches.
const CACHED_RULES: usize = 4;

/// The cached value (a rule) that `matches`, or a new one from `build`
/// (built without the lock, so that other threads' plans go on meanwhile),
/// kept as the newest of at most `capacity`.
fn cached<K, V>(
    cache: &Cache<K, V>,
    capacity: usize,
    matches: impl Fn(&K, &V) -> bool,
    build: impl FnOnce() -> (K, V),
) -> Arc<V> {
    cached_arc(cache, capacity, matches, || {
        let (key, value) = build();
        (key, Arc::new(value))
    })
}

/// [`cached`] with a value `build` shares already.
fn cached_arc<K, V>(
    cache: &Cache<K, V>,
    capacity: usize,
    matches: impl Fn(&K, &V) -> bool,
    build: impl FnOnce() -> (K, Arc<V>),
) -> Arc<V> {
    let find = |rules: &Vec<(K, Arc<V>)>| {
        rules
            .iter()
            .find(|(k, r)| matches(k, r))
            .map(|(_, r)| r.clone())
    };
    if let Some(r) = find(&cache.lock().unwrap_or_else(|e| e.into_inner())) {
        return r;
    }
    let (key, rule) = build();
    let mut rules = cache.lock().unwrap_or_else(|e| e.into_inner());
    if let Some(r) = find(&rules) {
        return r;
    }
    if rules.len() >= capacity {
        rules.remove(0);
    }
    rules.push((key, rule.clone()));
    rule
}

/// Whether [`JacobianMethod::Auto`] takes the adjoint for a goal of k
/// outputs of an n-state system under p coefficients: when 2k ≤ p and the
/// forward sensitivities would add n·p ≥ 200 states. Measured (lackey
/// instructions per plan, adjoint against forward): the Chaplygin sphere
/// (n = 15, k = 8) with 3, 4, 8 and 12 harmonics (p = 21 … 75) −4, −4, −13
/// and −24 %, the top (k = 11, p = 51) −6 %; the SRC manipulator's T02 on
/// the integrator (n = 5, k = 5) with 2, 8 and 16 harmonics (p = 10, 34, 66)
/// +25, +2 and −9 % (there the fields are cheap, and the recording and the
/// sweep cost what the sensitivity products save).
pub(crate) fn adjoint_pays(n: usize, k: usize, p: usize) -> bool {
    2 * k <= p && n * p >= 200
}

/// The end-point map of a system from a fixed start under a parametrized
/// control: the object planners iterate on (seed 001, §3).
///
/// The Jacobian J = ∂K/∂λ is the forward sensitivity of the linear
/// approximation (5) integrated with the state, with A = ∂(f + Gu)/∂q by
/// forward-mode AD: exact up to the integration tolerance.
pub struct EndpointMap<'a, M: ?Sized> {
    sys: &'a M,
    param: &'a Parametrization,
    q0: Vec<f64>,
    opts: IntegratorOptions,
    quadrature: Option<Quadrature>,
    collocation: Option<Collocation>,
    jacobian: JacobianMethod,
    /// The methods of the last Jacobian and Hessian evaluations.
    used: Mutex<Derivatives>,
}

impl<'a, M: ControlAffine + ?Sized> EndpointMap<'a, M> {
    /// The end-point map of `sys` from `q0` under `param`.
    pub fn new(
        sys: &'a M,
        param: &'a Parametrization,
        q0: &[f64],
        opts: IntegratorOptions,
    ) -> Result<Self> {
        check_vector("start state", q0, sys.nx())?;
        Ok(Self {
            sys,
            param,
            q0: q0.to_vec(),
            opts,
            quadrature: None,
            collocation: None,
            jacobian: JacobianMethod::Auto,
            used: Mutex::new(Derivatives::default()),
        })
    }
    /// Choose how the integrator computes an output's Jacobian in
    /// [`EndpointMap::eval_output_jacobian`] ([`JacobianMethod`]).
    pub fn with_jacobian(mut self, jacobian: JacobianMethod) -> Self {
        self.jacobian = jacobian;
        self
    }
    /// Choose how K, J and the Hessians are computed ([`EndpointMethod`]):
    /// `Auto` uses the quadrature map of a detected cascade
    /// ([`detect_cascade`]), the collocation for other triangular fields
    /// ([`crate::system::is_triangular`]: the kinematic car, chained forms) and the
    /// integrator otherwise; `Quadrature` on a system without a cascade (or
    /// a basis too large to tabulate) is an error; `Collocation` collocates
    /// any system; `Integrator` always integrates.
    pub fn with_method(mut self, method: EndpointMethod) -> Result<Self> {
        self.quadrature = None;
        self.collocation = None;
        if method == EndpointMethod::Integrator {
            return Ok(self);
        }
        if method == EndpointMethod::Collocation {
            let depth = triangular_depth(self.sys);
            return Ok(self.collocating(depth));
        }
        let cascade = detect_cascade(self.sys).filter(|c| !c.quadratures.is_empty());
        let base = QuadratureRule::size_for(self.param, 0.0);
        let pieces = self.param.basis().breakpoints().len() + 1;
        let table = pieces * base.panels * base.nodes * self.param.basis().len();
        match cascade {
            Some(cascade) if table <= MAX_TABLE => {
                self.quadrature = Some(Quadrature {
                    cascade,
                    base: shared_rule(self.param, base),
                    larger: Mutex::new(Vec::new()),
                    stopped: Mutex::new(Vec::new()),
                    edged: Mutex::new(Vec::new()),
                });
                Ok(self)
            }
            _ if method == EndpointMethod::Auto => Ok(match triangular_depth(self.sys) {
                Some(depth) => self.collocating(Some(depth)),
                None => self,
            }),
            Some(_) => Err(Error::InvalidOption {
                what: "endpoint".into(),
                reason: format!(
                    "the quadrature end-point map would tabulate {table} basis values (at most {MAX_TABLE}); use the integrator"
                ),
            }),
            None => Err(Error::InvalidOption {
                what: "endpoint".into(),
                reason:
                    "the system has no cascade structure (integrator states driven by the inputs, \
                         the others quadratures of them): use the integrator"
                        .into(),
            }),
        }
    }
    /// The map collocating fields of `depth` levels
    /// ([`triangular_depth`]).
    fn collocating(mut self, depth: Option<usize>) -> Self {
        let size = CollocationGrid::size_for(self.param, 0.0, ESTIMATE_PER_RTOL * self.opts.rtol);
        self.collocation = Some(Collocation {
            base: shared_grid(self.param, size),
            larger: Mutex::new(Vec::new()),
            failed: AtomicBool::new(false),
            density: Mutex::new(None),
            last: Mutex::new(None),
            depth,
        });
        self
    }
    /// The method in use: `Quadrature`, `Collocation` or `Integrator`
    /// (never `Auto`).
    pub fn method(&self) -> EndpointMethod {
        if self.quadrature.is_some() {
            EndpointMethod::Quadrature
        } else if self.collocation_grid_state().is_some() {
            EndpointMethod::Collocation
        } else {
            EndpointMethod::Integrator
        }
    }
    /// Whether the map's end point comes from a rule on a grid (quadrature
    /// or collocation) rather than the error-controlled integrator: the
    /// planners verify it by the integrator before a plan is reported.
    pub fn is_fixed_rule(&self) -> bool {
        self.method().is_fixed_rule()
    }
    /// How [`EndpointMap::eval_jacobian`] computes J now.
    pub(crate) fn jacobian_method(&self) -> DerivativeMethod {
        match self.method() {
            EndpointMethod::Quadrature => DerivativeMethod::Quadrature,
            EndpointMethod::Collocation => DerivativeMethod::Collocation,
            _ => DerivativeMethod::Forward,
        }
    }
    /// The collocation state, unless the map does not collocate or a
    /// collocation failed to contract.
    fn collocation_grid_state(&self) -> Option<&Collocation> {
        self.collocation
            .as_ref()
            .filter(|c| !c.failed.load(Ordering::Relaxed))
    }
    /// The collocation of λ on a grid sized for it: by the panel density
    /// of the last collocation (a priori for the first, from its largest
    /// input at the a-priori grid's stage times), for the working
    /// tolerance, then refined (at most [`REFINEMENTS`] times) until the
    /// collocation's error estimate is within [`ESTIMATE_PER_RTOL`]·rtol
    /// of the state's size (at least 1). `None` when the map does not
    /// collocate; when the collocation did not contract, or refining the
    /// grid did not bring the estimate within the limit (halving it at
    /// least at each refinement, with at most [`MAX_PANELS`] panels), the
    /// map gives up collocating and integrates from now on. The last
    /// collocation is returned again for the same λ and tolerance. With
    /// `linearize` (for the adjoint, on triangular fields) a new
    /// collocation also records the stage Jacobians of its last sweep.
    fn collocation_at(
        &self,
        lambda: &[f64],
        linearize: bool,
    ) -> Option<(Arc<CollocationGrid>, Arc<Collocated>)> {
        let c = self.collocation_grid_state()?;
        if lambda.len() != self.param.n_params() {
            return None;
        }
        let rtol = self.opts.rtol;
        if let Some((l, r, grid, col)) = &*c.last.lock().unwrap_or_else(|e| e.into_inner())
            && l.as_slice() == lambda
            && *r == rtol
        {
            // (Without the stage Jacobians, the adjoint evaluates them.)
            return Some((grid.clone(), col.clone()));
        }
        let u_max = c.base.max_input(lambda, self.param.nu());
        let phase = CollocationGrid::phase(self.param, u_max);
        let limit = ESTIMATE_PER_RTOL * rtol;
        let density = *c.density.lock().unwrap_or_else(|e| e.into_inner());
        let mut size = match density {
            Some(d) => GridSize::for_density(d, phase, limit),
            None => CollocationGrid::size_for(self.param, u_max, limit),
        };
        let mut last = f64::INFINITY;
        for _ in 0..=REFINEMENTS {
            if size.panels > MAX_PANELS {
                break;
            }
            let grid = if c.base.size == size {
                c.base.clone()
            } else {
                cached_arc(
                    &c.larger,
                    CACHED_GRIDS,
                    |_, g| g.size == size,
                    || ((), shared_grid(self.param, size)),
                )
            };
            let Ok(col) = collocate_with(
                self.sys, self.param, &grid, lambda, &self.q0, c.depth, linearize,
            ) else {
                c.failed.store(true, Ordering::Relaxed);
                return None;
            };
            let scale = col.state.iter().fold(1.0f64, |a, v| a.max(v.abs()));
            let estimate = col.estimate / scale;
            *c.density.lock().unwrap_or_else(|e| e.into_inner()) =
                Some(grid.density(estimate, phase));
            if estimate <= limit {
                let col = Arc::new(col);
                *c.last.lock().unwrap_or_else(|e| e.into_inner()) =
                    Some((lambda.to_vec(), rtol, grid.clone(), col.clone()));
                return Some((grid, col));
            }
            if estimate > 0.5 * last {
                // Finer panels did not help: the solution is not smooth at
                // this resolution (a near-singular field, a blow-up).
                break;
            }
            last = estimate;
            size = grid.refined(estimate, limit);
        }
        c.failed.store(true, Ordering::Relaxed);
        None
    }
    /// K(λ) and C·∂K/∂λ by collocation and its discrete adjoint, C =
    /// `rows(K)` (`None`: the identity).
    fn collocation_jacobian(
        &self,
        lambda: &[f64],
        rows: impl FnOnce(&[f64]) -> Option<DMatrix<f64>>,
    ) -> Option<(Vec<f64>, DMatrix<f64>)> {
        let (grid, col) = self.collocation_at(lambda, true)?;
        let c = rows(&col.state).unwrap_or_else(|| DMatrix::identity(self.sys.nx(), self.sys.nx()));
        let depth = self.collocation.as_ref().and_then(|c| c.depth);
        match collocation_adjoint(self.sys, &grid, &col, &c, depth) {
            Ok(j) => Some((col.state.clone(), j)),
            Err(_) => {
                if let Some(c) = &self.collocation {
                    c.failed.store(true, Ordering::Relaxed);
                }
                None
            }
        }
    }
    /// The cascade structure the map uses, if it uses quadrature.
    pub fn cascade(&self) -> Option<&Cascade> {
        self.quadrature.as_ref().map(|q| &q.cascade)
    }
    /// Give up the quadrature map for the integrator (after a verification
    /// that disagreed with it). Returns whether the method changed.
    pub fn fall_back_to_integrator(&mut self) -> bool {
        let collocated = self.collocation_grid_state().is_some();
        self.collocation = None;
        self.quadrature.take().is_some() || collocated
    }
    /// The quadrature state and the rule size the control λ needs (sized
    /// by its largest input at the a-priori rule's nodes); `None` when the
    /// map integrates, `Err` for coefficients of the wrong length.
    fn quadrature_size(&self, lambda: &[f64]) -> Option<Result<(&Quadrature, RuleSize)>> {
        let q = self.quadrature.as_ref()?;
        if lambda.len() != self.param.n_params() {
            return Some(Err(Error::Dimension {
                what: "control coefficients".into(),
                expected: self.param.n_params(),
                got: lambda.len(),
            }));
        }
        let u_max = q.base.max_input(lambda, self.param.nu());
        Some(Ok((q, QuadratureRule::size_for(self.param, u_max))))
    }
    /// The rule of `size` for the map `q`: its a-priori rule when that
    /// covers the size, else a larger one, shared between plans where the
    /// basis allows it (the larger rules of a plan's first iterates, sized
    /// for its largest inputs, come back in every plan of a batch), else
    /// kept by this map.
    fn rule_of(&self, q: &Quadrature, size: RuleSize) -> Arc<QuadratureRule> {
        if q.base.size.covers(&size) {
            return q.base.clone();
        }
        // This map's own cache first: the shared one is keyed by the
        // basis' cache key, a string built on every lookup (with the lock
        // and the comparisons 5 % of a minimum-energy plan on the
        // quadrature, SRC T05, callgrind).
        cached_arc(
            &q.larger,
            CACHED_RULES,
            |_, r| r.size == size,
            || ((), shared_rule(self.param, size)),
        )
    }
    /// The quadrature evaluation at λ, with the rule sized for this control.
    fn quadrature_eval(
        &self,
        lambda: &[f64],
        order: Order,
    ) -> Option<Result<sim::SecondOrderFlow>> {
        let (q, size) = match self.quadrature_size(lambda)? {
            Ok(qs) => qs,
            Err(e) => return Some(Err(e)),
        };
        let rule = self.rule_of(q, size);
        Some(cascade_endpoint(
            self.sys, &q.cascade, self.param, &rule, lambda, &self.q0, order,
        ))
    }
    /// The quadrature flows (q, and J, ∇²q as asked by `order`) at each of
    /// `times` (non-decreasing, within [0, T]), then at T, from the rule
    /// sized for this control like the end point's, the states at the times
    /// from its node values ([`Stops`],
    /// [`crate::sim::cascade::cascade_flows_at`]); `None` when the map
    /// integrates.
    pub fn quadrature_flows_at(
        &self,
        lambda: &[f64],
        times: &[f64],
        order: Order,
    ) -> Option<Result<Vec<sim::SecondOrderFlow>>> {
        let (q, size) = match self.quadrature_size(lambda)? {
            Ok(qs) => qs,
            Err(e) => return Some(Err(e)),
        };
        let rule = self.rule_of(q, size);
        let size = rule.size;
        if order == Order::Hessian {
            return Some(self.flows_on_edges(q, size, times, times, lambda, &[]));
        }
        self.flows_on_rule(q, &rule, lambda, times, order, &[])
    }

    /// Second-order flows at `times` by the rule of `size` with `edges` as
    /// panel edges ([`QuadratureRule::with_edges`]), ∇²q where `hessian_at`
    /// says (at the edges, where it costs no node-by-node sums).
    #[allow(clippy::too_many_arguments)]
    fn flows_on_edges(
        &self,
        q: &Quadrature,
        size: RuleSize,
        edges: &[f64],
        times: &[f64],
        lambda: &[f64],
        hessian_at: &[bool],
    ) -> Result<Vec<sim::SecondOrderFlow>> {
        let edged = cached(
            &q.edged,
            CACHED_RULES,
            |(e, t, s), _| *s == size && e.as_slice() == edges && t.as_slice() == times,
            || {
                let rule = QuadratureRule::with_edges(self.param, size, edges);
                // The newest stops of an edged rule of this size: those in
                // the panels that the edges that moved leave unchanged are
                // this rule's too.
                let edged = q.edged.lock().unwrap_or_else(|e| e.into_inner());
                let earlier = edged
                    .iter()
                    .rev()
                    .find(|((_, _, s), _)| *s == size)
                    .map(|(_, e)| e.clone());
                drop(edged);
                let stops = Stops::new(self.param, &rule, times, earlier.as_ref().map(|e| &e.1));
                ((edges.to_vec(), times.to_vec(), size), (rule, stops))
            },
        );
        let (rule, stops) = &*edged;
        cascade_flows_masked(
            self.sys,
            &q.cascade,
            self.param,
            rule,
            stops,
            lambda,
            &self.q0,
            Order::Hessian,
            hessian_at,
        )
    }

    /// The flows at `times` by the rule sized for this control with stops
    /// cached per list of times, ∇²q where `hessian_at` says
    /// ([`crate::sim::cascade::cascade_flows_masked`]).
    fn flows_on_rule(
        &self,
        q: &Quadrature,
        rule: &QuadratureRule,
        lambda: &[f64],
        times: &[f64],
        order: Order,
        hessian_at: &[bool],
    ) -> Option<Result<Vec<sim::SecondOrderFlow>>> {
        let size = rule.size;
        let stops = cached(
            &q.stopped,
            CACHED_RULES,
            |(t, s), _| *s == size && t.as_slice() == times,
            || {
                let stopped = q.stopped.lock().unwrap_or_else(|e| e.into_inner());
                // The newest: the samples of the last iterate, most of
                // which stay where they were.
                let earlier = stopped.iter().rev().find(|((_, s), _)| *s == size);
                let earlier = earlier.map(|(_, e)| e.clone());
                drop(stopped);
                let stops = Stops::new(self.param, rule, times, earlier.as_deref());
                ((times.to_vec(), size), stops)
            },
        );
        Some(cascade_flows_masked(
            self.sys, &q.cascade, self.param, rule, &stops, lambda, &self.q0, order, hessian_at,
        ))
    }

    /// The quadrature flows at `times` (non-decreasing, within [0, T]), then
    /// at T, like [`EndpointMap::quadrature_flows_at`] with [`Order::Jacobian`],
    /// plus ∇²q at the times where `hessian_at` (one flag per time) is true
    /// and at T, in one pass of the rule sized for this control with those
    /// times as panel edges (the constrained SQP's linearization and
    /// Lagrangian curvature together); `None` when the map integrates.
    pub fn quadrature_flows_with_hessians_at(
        &self,
        lambda: &[f64],
        times: &[f64],
        hessian_at: &[bool],
    ) -> Option<Result<Vec<sim::SecondOrderFlow>>> {
        let (q, size) = match self.quadrature_size(lambda)? {
            Ok(qs) => qs,
            Err(e) => return Some(Err(e)),
        };
        let rule = self.rule_of(q, size);
        let edges: Vec<f64> = times
            .iter()
            .zip(hessian_at)
            .filter(|(_, h)| **h)
            .map(|(t, _)| *t)
            .collect();
        Some(self.flows_on_edges(q, rule.size, &edges, times, lambda, hessian_at))
    }
    /// The quadrature states at each of `times` (non-decreasing, within
    /// [0, T]), then at T, like [`EndpointMap::quadrature_flows_at`] with
    /// [`Order::Value`] but through [`Stops::shapes`], uncached: for many
    /// times evaluated once (the constrained planner's screen of a plan),
    /// whose stops' weights would cost more than the pass. `None` when the
    /// map integrates.
    pub fn quadrature_states_at(
        &self,
        lambda: &[f64],
        times: &[f64],
    ) -> Option<Result<Vec<Vec<f64>>>> {
        let (q, size) = match self.quadrature_size(lambda)? {
            Ok(qs) => qs,
            Err(e) => return Some(Err(e)),
        };
        let rule = self.rule_of(q, size);
        let stops = Stops::shapes(self.param, &rule, times);
        Some(
            cascade_flows_at(
                self.sys,
                &q.cascade,
                self.param,
                &rule,
                &stops,
                lambda,
                &self.q0,
                Order::Value,
            )
            .map(|flows| flows.into_iter().map(|f| f.state).collect()),
        )
    }
    /// K(λ) by the adaptive integrator at the current options, whatever the
    /// method: the independent check of a quadrature end point.
    pub fn eval_integrated(&self, lambda: &[f64]) -> Result<Vec<f64>> {
        sim::endpoint(self.sys, self.param, lambda, &self.q0, &self.opts)
    }
    /// The system.
    pub fn system(&self) -> &'a M {
        self.sys
    }
    /// The parametrization.
    pub fn param(&self) -> &'a Parametrization {
        self.param
    }
    /// The start state.
    pub fn start(&self) -> &[f64] {
        &self.q0
    }
    /// The integrator options.
    pub fn options(&self) -> &IntegratorOptions {
        &self.opts
    }
    /// Replace the integrator options.
    pub fn set_options(&mut self, opts: IntegratorOptions) {
        self.opts = opts;
    }
    /// K(λ) (by quadrature when the map uses it; [`EndpointMap::eval_integrated`]
    /// always integrates).
    pub fn eval(&self, lambda: &[f64]) -> Result<Vec<f64>> {
        if let Some(r) = self.quadrature_eval(lambda, Order::Value) {
            return r.map(|f| f.state);
        }
        if let Some((_, col)) = self.collocation_at(lambda, false) {
            return Ok(col.state.clone());
        }
        sim::endpoint(self.sys, self.param, lambda, &self.q0, &self.opts)
    }
    /// K(λ) and J(λ) = ∂K/∂λ (n × m·p).
    pub fn eval_jacobian(&self, lambda: &[f64]) -> Result<(Vec<f64>, DMatrix<f64>)> {
        if let Some(r) = self.quadrature_eval(lambda, Order::Jacobian) {
            return r.map(|f| (f.state, f.jacobian));
        }
        if let Some(kj) = self.collocation_jacobian(lambda, |_| None) {
            return Ok(kj);
        }
        let f = sim::flow(
            self.sys,
            self.param,
            lambda,
            &self.q0,
            Mode::Sensitivity,
            &self.opts,
        )?;
        let j = f
            .jacobian
            .unwrap_or_else(|| DMatrix::zeros(self.sys.nx(), self.param.n_params()));
        Ok((f.state, j))
    }
    /// K(λ) and the Jacobian (∂e/∂q)·∂K/∂λ (k × m·p) of the error e of
    /// `goal`: by the quadrature map or the forward sensitivities
    /// composed with ∂e/∂q, or by the discrete adjoint of the state's
    /// integration (k backward rows instead of m·p forward columns; see
    /// [`JacobianMethod`]).
    pub fn eval_output_jacobian(
        &self,
        lambda: &[f64],
        goal: &dyn Goal,
    ) -> Result<(Vec<f64>, DMatrix<f64>)> {
        if let Some(kj) = self.collocation_jacobian(lambda, |k| goal.jacobian(k)) {
            self.note_jacobian(DerivativeMethod::Collocation);
            return Ok(kj);
        }
        if self.adjoint_for(goal) && self.quadrature.is_none() {
            let recorded = sim::adjoint::output_sensitivity(
                self.sys,
                self.param,
                lambda,
                &self.q0,
                &self.opts,
                |q| goal.jacobian(q),
                sim::adjoint::MAX_RECORDING,
            )?;
            if let Some(r) = recorded {
                self.note_jacobian(DerivativeMethod::Adjoint);
                return Ok((r.state, r.jacobian));
            }
        }
        self.note_jacobian(if self.quadrature.is_some() {
            DerivativeMethod::Quadrature
        } else {
            DerivativeMethod::Forward
        });
        let (k, j) = self.eval_jacobian(lambda)?;
        let j = output_jacobian(goal, &k, j);
        Ok((k, j))
    }
    /// Whether J for `goal` is to be taken by the discrete adjoint of the
    /// integrator (the option, or for `Auto` [`adjoint_pays`]).
    fn adjoint_for(&self, goal: &dyn Goal) -> bool {
        match self.jacobian {
            JacobianMethod::Forward => false,
            JacobianMethod::Adjoint => true,
            JacobianMethod::Auto => adjoint_pays(self.sys.nx(), goal.dim(), self.param.n_params()),
        }
    }
    /// Whether [`EndpointMap::eval_output_jacobian`] takes J for `goal` by
    /// the discrete adjoint of the integrator, whose forward pass records
    /// every stage's state Jacobian: a K + J evaluation then costs several
    /// state-only integrations (the exact Chaplygin planner).
    pub(crate) fn output_jacobian_by_adjoint(&self, goal: &dyn Goal) -> bool {
        self.method() == EndpointMethod::Integrator && self.adjoint_for(goal)
    }
    /// K(λ), J(λ) and the Hessians ∇²Kᵢ(λ) (p × p each) by forward-over-
    /// forward sensitivities ([`sim::second_order`]): what the SQP
    /// minimum-energy planner needs for its exact Lagrangian Hessian.
    pub fn eval_second_order(&self, lambda: &[f64]) -> Result<sim::SecondOrderFlow> {
        if let Some(r) = self.quadrature_eval(lambda, Order::Hessian) {
            return r;
        }
        sim::second_order(self.sys, self.param, lambda, &self.q0, &self.opts)
    }
    /// K(λ) and J(λ) by the integrator's forward sensitivities with the
    /// stage record from which the curvature Σᵢ wᵢ∇²Kᵢ follows by the
    /// second-order discrete adjoint ([`sim::curvature`]): `None` on the
    /// quadrature map, with [`JacobianMethod::Forward`] (which keeps the
    /// forward second-order sensitivities) and when the record would exceed
    /// [`sim::adjoint::MAX_RECORDING`] entries.
    pub(crate) fn eval_recorded(
        &self,
        lambda: &[f64],
    ) -> Result<Option<sim::curvature::RecordedFlow>> {
        self.recorded_at(lambda, &[], &self.opts)
    }
    /// [`EndpointMap::eval_recorded`] stopping at the sample `times`
    /// (non-decreasing, within [0, T]) and integrated at `opts`.
    pub(crate) fn recorded_at(
        &self,
        lambda: &[f64],
        times: &[f64],
        opts: &IntegratorOptions,
    ) -> Result<Option<sim::curvature::RecordedFlow>> {
        if self.quadrature.is_some() || self.jacobian == JacobianMethod::Forward {
            return Ok(None);
        }
        sim::curvature::recorded_flow_at(
            self.sys,
            self.param,
            lambda,
            &self.q0,
            times,
            opts,
            sim::adjoint::MAX_RECORDING,
        )
    }
    /// How the last Jacobian and the last SQP Hessian were computed.
    pub fn derivatives(&self) -> Derivatives {
        *self.used.lock().unwrap_or_else(|e| e.into_inner())
    }
    pub(crate) fn note_jacobian(&self, m: DerivativeMethod) {
        self.used.lock().unwrap_or_else(|e| e.into_inner()).jacobian = Some(m);
    }
    /// Record how an SQP Hessian was computed.
    pub(crate) fn note_hessian(&self, m: DerivativeMethod) {
        self.used.lock().unwrap_or_else(|e| e.into_inner()).hessian = Some(m);
    }
    /// The function-space controllability Gramian M of eq. (7) along u = Φλ.
    pub fn gramian(&self, lambda: &[f64]) -> Result<DMatrix<f64>> {
        let f = sim::flow(
            self.sys,
            self.param,
            lambda,
            &self.q0,
            Mode::Gramian,
            &self.opts,
        )?;
        Ok(f.gramian
            .unwrap_or_else(|| DMatrix::zeros(self.sys.nx(), self.sys.nx())))
    }
    /// Central finite-difference twin of the Jacobian (tests only; step `h`).
    pub fn jacobian_fd(&self, lambda: &[f64], h: f64) -> Result<DMatrix<f64>> {
        let n = self.sys.nx();
        let p = lambda.len();
        let mut j = DMatrix::zeros(n, p);
        let mut l = lambda.to_vec();
        for k in 0..p {
            l[k] = lambda[k] + h;
            let kp = self.eval(&l)?;
            l[k] = lambda[k] - h;
            let km = self.eval(&l)?;
            l[k] = lambda[k];
            for i in 0..n {
                j[(i, k)] = (kp[i] - km[i]) / (2.0 * h);
            }
        }
        Ok(j)
    }
}

/// Singular values of `j`, in decreasing order. A matrix with extreme
/// entries is scaled by its largest |entry| first, so that no intermediate of the SVD overflows
/// (nalgebra's iteration does not terminate on entries near f64::MAX); a
/// matrix with a non-finite entry has NaN singular values (nalgebra's SVD
/// would panic), which callers report.
pub fn singular_values(j: &DMatrix<f64>) -> Vec<f64> {
    if j.iter().any(|x| !x.is_finite()) {
        return vec![f64::NAN; j.nrows().min(j.ncols())];
    }
    let scale = super::linalg::svd_scale(j);
    let mut s: Vec<f64> = (j / scale)
        .singular_values()
        .iter()
        .map(|v| v * scale)
        .collect();
    s.sort_by(|a, b| b.total_cmp(a));
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::param::BasisSpec;
    use crate::plan::tests::FastCascade;

    fn param(horizon: f64) -> Parametrization {
        Parametrization::new(
            BasisSpec::Fourier { harmonics: 3 }
                .build(horizon)
                .expect("basis"),
            2,
        )
    }

    /// θ' = u₁, φ' = cos(θ) u₂: a two-level cascade.
    const CASCADE: FastCascade = FastCascade(1.0);

    #[test]
    fn maps_on_equal_bases_share_their_rules_and_agree() {
        let (p1, p2, p3) = (param(1.0), param(1.0), param(1.5));
        let map = |p| {
            EndpointMap::new(&CASCADE, p, &[0.0, 0.0], IntegratorOptions::default())
                .expect("map")
                .with_method(EndpointMethod::Quadrature)
                .expect("a cascade")
        };
        let (m1, m2, m3) = (map(&p1), map(&p2), map(&p3));
        let base = |m: &EndpointMap<'_, FastCascade>| {
            m.quadrature
                .as_ref()
                .map(|q| q.base.clone())
                .expect("quadrature")
        };
        assert!(Arc::ptr_eq(&base(&m1), &base(&m2)));
        assert!(
            !Arc::ptr_eq(&base(&m1), &base(&m3)),
            "another horizon, another rule"
        );
        // Large inputs take a larger rule, shared too, and the quadrature
        // agrees with the integrator on both maps.
        let lambda: Vec<f64> = (0..14).map(|k| 3.0 * ((k as f64) * 0.7).sin()).collect();
        let (k1, k2) = (m1.eval(&lambda).expect("k"), m2.eval(&lambda).expect("k"));
        assert_eq!(k1, k2);
        let ki = m1.eval_integrated(&lambda).expect("integrated");
        assert!((k1[1] - ki[1]).abs() < 1e-10, "{k1:?} {ki:?}");
        assert_eq!(
            p1.basis().cache_key(),
            Some(format!("fourier/7/{:016x}", 1.0f64.to_bits()))
        );
    }
}
