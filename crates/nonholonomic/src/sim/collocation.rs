//! The end-point map by Gauss–Legendre collocation, with its Jacobian by the
//! method's exact discrete adjoint (issue 12, item 2: a method that beats
//! adaptive DOP853 on smooth controls).
//!
//! On each panel [t₀, t₀ + h] of a fixed grid, the s-stage Gauss method
//! (order 2s; Hairer, Nørsett & Wanner I, §II.7)
//!
//! Yᵢ = y₀ + h Σⱼ aᵢⱼ Kⱼ,  Kᵢ = F(tᵢ, Yᵢ),  y₁ = y₀ + h Σᵢ bᵢ Kᵢ,
//!
//! with F = f(q) + G(q)u(t), is solved for its stage derivatives Kᵢ by
//! Gauss–Seidel fixed-point sweeps (no Jacobian, no linear algebra: the
//! contraction factor is about h‖∂F/∂q‖ρ(a) per sweep). For a row vector
//! ȳ₁ = ∂L/∂y₁ the panel's adjoint is
//!
//! k̄ᵢ = h (bᵢ ȳ₁ + Σₗ aₗᵢ k̄ₗ Aₗ),  ȳ₀ = ȳ₁ + Σₗ k̄ₗ Aₗ,  ∂L/∂u(tᵢ) = k̄ᵢ Gᵢ,
//!
//! with Aₗ = ∂F/∂q at stage l, again solved by fixed-point sweeps; swept
//! over the panels backwards from ȳ(T) = C, it gives C·∂K_h/∂λ, the exact
//! derivative of the discrete end point K_h (the same matrix the method's
//! forward sensitivities would give, at k rows instead of m·p columns).
//!
//! The first sweep of a panel starts from K = 0 with every Yᵢ = y₀, so it
//! takes one field evaluation (Kᵢ = f(y₀) + G(y₀)u(tᵢ)) instead of s.
//! On a cascade (fields strictly triangular in the state, such as SRC form
//! (27), the unicycle or the chained forms) the sweeps are exact after as
//! many sweeps as levels; otherwise they contract geometrically, and a
//! panel whose sweeps do not contract is reported, so that the caller
//! integrates instead.
//!
//! A fixed grid is only as accurate as the controls it was sized for
//! (design note performance.md: a 4×16 collocation was off by 3e-4 at
//! |λ|² ≈ 1000). So every collocation comes with an error estimate
//! ([`Collocated::estimate`]) by which the end-point map sizes and refines
//! its grids, and the planners verify a converged plan by the adaptive
//! integrator before they report it (see
//! [`crate::plan::EndpointMethod::Collocation`]).
//!
//! Measured (lackey instructions per feasibility plan, `bench/collocation.md`):
//! SRC T01–T12 median 4.48 M by DOP853, 1.97 M by collocation; the chained
//! form 19.2 → 7.0 M.

use nalgebra::DMatrix;

use crate::error::{Error, Result};
use crate::param::{Parametrization, inputs_from};
use crate::system::{ControlAffine, Evaluator};

/// The s-stage Gauss–Legendre collocation method on [0, 1]: nodes cᵢ,
/// weights bᵢ and aᵢⱼ = ∫₀^{cᵢ} ℓⱼ (ℓⱼ the Lagrange polynomials of the
/// nodes), row-major.
#[derive(Debug, Clone)]
pub(crate) struct Gauss {
    pub s: usize,
    pub c: Vec<f64>,
    pub b: Vec<f64>,
    pub a: Vec<f64>,
    /// The weights of the last Legendre mode of the stage derivatives'
    /// interpolant: Σᵢ tᵢKᵢ = c_{s−1}/√(2s − 1), its share of the panel's
    /// root mean square ([`Collocated::estimate`]).
    pub tail: Vec<f64>,
}

impl Gauss {
    /// The `s`-stage method (s ≥ 1).
    pub fn new(s: usize) -> Self {
        let (x, w) = crate::quadrature::gauss_legendre(s);
        let c: Vec<f64> = x.iter().map(|x| 0.5 * (x + 1.0)).collect();
        let b: Vec<f64> = w.iter().map(|w| 0.5 * w).collect();
        // ∫₀^{cᵢ} ℓⱼ by the s-point rule on [0, cᵢ] (exact: deg ℓⱼ = s − 1).
        let lagrange = |j: usize, t: f64| {
            (0..s)
                .filter(|&k| k != j)
                .map(|k| (t - c[k]) / (c[j] - c[k]))
                .product::<f64>()
        };
        let mut a = vec![0.0; s * s];
        for i in 0..s {
            for j in 0..s {
                a[i * s + j] = c
                    .iter()
                    .zip(&b)
                    .map(|(ck, bk)| c[i] * bk * lagrange(j, c[i] * ck))
                    .sum();
            }
        }
        // c_{s−1} = (2s − 1) Σᵢ bᵢ P_{s−1}(xᵢ) Kᵢ (the rule is exact on the
        // interpolant, of degree s − 1).
        let norm = ((2 * s - 1) as f64).sqrt();
        let mut p = vec![0.0; s];
        let tail = x
            .iter()
            .zip(&b)
            .map(|(xi, bi)| {
                crate::quadrature::legendre_values(*xi, &mut p);
                norm * bi * p[s - 1]
            })
            .collect();
        Self { s, c, b, a, tail }
    }
}

/// Most stages per panel ([`GridSize::stages`] is clamped to 1..=8).
pub const MAX_STAGES: usize = 8;

/// One value per stage of a panel, zero-padded to [`MAX_STAGES`]: the
/// sweeps' sums over the stages are then fixed-width dot products the
/// compiler unrolls. On SRC T05 (n = 3, 8 stages) the loops over the
/// stages with the coordinates innermost spent ~800 instructions per stage
/// evaluation in loop overhead (callgrind), more than the fields.
type Lane = [f64; MAX_STAGES];

/// Σₖ xₖyₖ over a lane, summed pairwise.
#[inline(always)]
fn dot(x: &Lane, y: &Lane) -> f64 {
    let p: [f64; MAX_STAGES] = std::array::from_fn(|k| x[k] * y[k]);
    ((p[0] + p[4]) + (p[1] + p[5])) + ((p[2] + p[6]) + (p[3] + p[7]))
}

/// A [`Gauss`] tableau in lanes: `rows[i][j]` = aᵢⱼ, `cols[i][l]` = aₗᵢ.
#[derive(Debug, Clone)]
struct Lanes {
    s: usize,
    rows: [Lane; MAX_STAGES],
    cols: [Lane; MAX_STAGES],
    b: Lane,
    tail: Lane,
}

impl Lanes {
    /// The tableau of `g` (g.s ≤ [`MAX_STAGES`]; larger entries are cut).
    fn new(g: &Gauss) -> Self {
        let s = g.s.min(MAX_STAGES);
        let lane = |f: &dyn Fn(usize) -> f64| -> Lane {
            std::array::from_fn(|k| if k < s { f(k) } else { 0.0 })
        };
        Self {
            s,
            rows: std::array::from_fn(|i| lane(&|j| if i < s { g.a[i * g.s + j] } else { 0.0 })),
            cols: std::array::from_fn(|i| lane(&|l| if i < s { g.a[l * g.s + i] } else { 0.0 })),
            b: lane(&|i| g.b[i]),
            tail: lane(&|i| g.tail[i]),
        }
    }
}

/// The size of a collocation grid: panels per smooth piece of the basis and
/// stages per panel.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct GridSize {
    /// Panels per smooth piece.
    pub panels: usize,
    /// Gauss stages per panel (1 to [`MAX_STAGES`]).
    pub stages: usize,
}

impl GridSize {
    /// The size of 8-stage panels at `density`
    /// ([`CollocationGrid::density`]) for `phase` radians and an estimate
    /// of `limit` (relative), with 10 % to spare, and no more than
    /// 6 radians per panel; above 8 panels, the count
    /// is rounded up to an even one, so that nearby controls and
    /// tolerances share a grid.
    pub fn for_density(density: f64, phase: f64, limit: f64) -> Self {
        let stages = STAGES;
        let limit = limit.clamp(1e-15, 1e-3);
        let panels = (1.1 * density * phase * limit.powf(-0.5 / stages as f64))
            .max(phase / MAX_PHASE_PER_PANEL);
        GridSize {
            panels: round_panels(panels.min(2.0 * MAX_PANELS as f64).ceil() as usize),
            stages,
        }
    }
}

/// A collocation grid on [0, T] aligned with the basis' breakpoints, with
/// the basis values at every stage time tabulated.
#[derive(Debug, Clone)]
pub struct CollocationGrid {
    /// Its size (the stages clamped to 1..=[`MAX_STAGES`]).
    pub size: GridSize,
    gauss: Lanes,
    /// The panels (t₀, h), in order.
    panels: Vec<(f64, f64)>,
    /// φₖ(tᵢ) at the stage times, panel-major, one row of the basis length
    /// per stage.
    phi: Vec<f64>,
    pb: usize,
}

impl CollocationGrid {
    /// The grid of `size` for `param`'s basis.
    pub fn new(param: &Parametrization, size: GridSize) -> Self {
        let size = GridSize {
            stages: size.stages.clamp(1, MAX_STAGES),
            ..size
        };
        let full = Gauss::new(size.stages);
        let gauss = Lanes::new(&full);
        let pb = param.basis().len();
        let grid = super::segment_grid(param);
        let mut panels = Vec::new();
        for w in grid.windows(2) {
            let h = (w[1] - w[0]) / size.panels as f64;
            for k in 0..size.panels {
                panels.push((w[0] + k as f64 * h, h));
            }
        }
        let s = gauss.s;
        let mut phi = vec![0.0; panels.len() * s * pb];
        for (p, (t0, h)) in panels.iter().enumerate() {
            for (i, ci) in full.c.iter().enumerate() {
                let row = (p * s + i) * pb;
                param.basis().eval(t0 + ci * h, &mut phi[row..row + pb]);
            }
        }
        Self {
            size,
            gauss,
            panels,
            phi,
            pb,
        }
    }

    /// The phase of a control whose inputs stay below `u_max` in
    /// magnitude over one smooth piece of the basis: the basis' bandwidth
    /// (for a single piece) plus the largest input rate, times the piece's
    /// length, in radians.
    pub fn phase(param: &Parametrization, u_max: f64) -> f64 {
        let (piece, omega) = param.piece_and_bandwidth();
        piece * (omega + u_max.min(1e6))
    }

    /// The a-priori size for a control whose inputs stay below `u_max` in
    /// magnitude, for an [`Collocated::estimate`] of about `limit`
    /// (relative to the state's size): panels of at most φ radians of
    /// [`CollocationGrid::phase`], φ = φ₀ (limit/ε₀)^{1/2s} for the Gauss
    /// method's order 2s, with φ₀ = 2.5 rad and ε₀ = 1e-10, the largest
    /// estimate on the SRC tasks T01–T12 at their solutions with 8 stages
    /// (their true errors were at most 5e-12 there). That is
    /// [`GridSize::for_density`] at the density ε₀^{1/2s}/φ₀.
    pub fn size_for(param: &Parametrization, u_max: f64, limit: f64) -> GridSize {
        let density = PANEL_ESTIMATE.powf(0.5 / STAGES as f64) / PHASE_PER_PANEL;
        GridSize::for_density(density, Self::phase(param, u_max), limit)
    }

    /// The panel density this grid showed: a collocation on it of
    /// `estimate` (relative to the state's size) at `phase` says that
    /// P·estimate^{1/2s}/phase panels per radian reach an estimate of 1
    /// (floored at 1e-15, where round-off hides the estimate).
    pub fn density(&self, estimate: f64, phase: f64) -> f64 {
        let s = self.size.stages as f64;
        self.size.panels as f64 * estimate.max(1e-15).powf(0.5 / s) / phase.max(1e-3)
    }

    /// The size after a collocation on this grid whose estimate was
    /// `estimate` against `limit` (relative): panels enough for the
    /// estimate to fall to half the limit at the method's order (at least
    /// 1.25× as many), or twice as many for an estimate above
    /// 1e-6 (a coarse grid's estimate does not follow the
    /// order yet).
    pub fn refined(&self, estimate: f64, limit: f64) -> GridSize {
        let s = self.size.stages;
        let factor = if estimate > ASYMPTOTIC_BELOW {
            2.0
        } else {
            (2.0 * estimate / limit).powf(0.5 / s as f64).max(1.25)
        };
        let panels = (self.size.panels as f64 * factor).ceil();
        GridSize {
            panels: round_panels(panels.min(2.0 * MAX_PANELS as f64) as usize),
            stages: s,
        }
    }

    /// The largest |uⱼ(tᵢ)| over the stage times for coefficients `lambda`.
    pub fn max_input(&self, lambda: &[f64], nu: usize) -> f64 {
        crate::param::largest_input(&self.phi, self.pb, lambda, nu)
    }

    /// Number of stage times.
    pub fn len(&self) -> usize {
        self.panels.len() * self.gauss.s
    }

    /// Whether the grid has no stages (never).
    pub fn is_empty(&self) -> bool {
        self.panels.is_empty()
    }
}

/// Stages per panel of the a-priori grid.
const STAGES: usize = 8;
/// Most panels per smooth piece: beyond, the map integrates.
pub const MAX_PANELS: usize = 4096;

/// `panels` (at least 1), above 8 rounded up to an even count.
fn round_panels(panels: usize) -> usize {
    match panels {
        0 => 1,
        1..=8 => panels,
        _ => panels.div_ceil(2) * 2,
    }
}
/// Phase (rad) per panel at which the largest estimate of the calibration
/// was [`PANEL_ESTIMATE`] ([`CollocationGrid::size_for`]).
const PHASE_PER_PANEL: f64 = 2.5;
/// The most phase (rad) per panel of any grid: coarser panels are not in
/// the asymptotic regime of the method's order, where a density predicts
/// the estimate.
const MAX_PHASE_PER_PANEL: f64 = 6.0;
/// Relative estimates below this follow the method's order as the panels
/// shrink ([`CollocationGrid::refined`]).
const ASYMPTOTIC_BELOW: f64 = 1e-6;
/// The largest estimate of the calibration at [`PHASE_PER_PANEL`].
const PANEL_ESTIMATE: f64 = 1e-10;
/// Most fixed-point sweeps per panel before the stage equations count as
/// not contracting.
const MAX_SWEEPS: usize = 60;
/// Sweeps stop when the last one changed h·K by at most this, relative to
/// the state's size (at least 1).
const SWEEP_TOL: f64 = 1e-15;

/// The converged collocation: every panel's stage values Yᵢ and inputs
/// u(tᵢ), and the end state.
#[derive(Debug, Clone)]
pub struct Collocated {
    /// Stage states, panel-major, n per stage.
    y: Vec<f64>,
    /// Stage inputs, m per stage.
    u: Vec<f64>,
    /// q(T).
    pub state: Vec<f64>,
    /// Field evaluations used.
    pub evaluations: u64,
    /// An estimate of the end point's error: Σ over the panels of
    /// h·τ²/ρ per coordinate (the largest), τ the last Legendre mode of
    /// the stage derivatives' interpolant and ρ their root mean square
    /// over the panel: a resolved panel's modes decay geometrically, and
    /// the Gauss method's error is of the order of the square of the
    /// last one's relative size.
    pub estimate: f64,
    /// The stage Jacobians (A on the read coordinates, n × nd, and G,
    /// n × m, per stage) from the last sweep, when it was known to be the
    /// last (triangular fields) and they were asked for.
    lin: Option<(Vec<f64>, Vec<f64>)>,
}

/// Why a collocation could not be used: its stage equations did not
/// contract on a panel (the caller integrates instead).
fn not_contracting(t: f64) -> Error {
    Error::Integration {
        t,
        reason: "the collocation's stage equations did not contract (the panel is too long for these fields)".into(),
    }
}

/// The convergence test of one panel's fixed-point sweeps (the state's
/// and the adjoint's).
struct Sweeps {
    /// Triangular fields' levels: so many sweeps are exact.
    depth: Option<usize>,
    /// A sweep that changes the unknowns by at most this has converged.
    tol: f64,
    /// The last sweep's change.
    last: f64,
    /// The panel's start, for the error.
    t0: f64,
}

impl Sweeps {
    fn new(depth: Option<usize>, tol: f64, t0: f64) -> Self {
        Self {
            depth,
            tol,
            last: f64::INFINITY,
            t0,
        }
    }

    /// Whether the sweeps have converged after sweep number `sweep`
    /// changed the unknowns by `change`: after `depth` sweeps or at a
    /// change within the tolerance; an error when the change is not
    /// finite, or from the fourth sweep on did not halve.
    fn converged(&mut self, sweep: usize, change: f64) -> Result<bool> {
        if !change.is_finite() {
            return Err(not_contracting(self.t0));
        }
        if self.depth == Some(sweep + 1) || change <= self.tol {
            return Ok(true);
        }
        if sweep >= 3 && change > 0.5 * self.last {
            return Err(not_contracting(self.t0));
        }
        self.last = change;
        Ok(false)
    }
}

/// The collocation end point of `sys` from `q0` under u = Φλ on `grid`.
/// With `depth` = Some(d), the fields are triangular of d levels
/// ([`crate::system::triangular_depth`]) and d sweeps per panel are exact
/// (after sweep r the stage derivatives of the rows of level ≤ r are);
/// otherwise the sweeps go on until they no longer change h·K.
///
/// ```
/// use nalgebra::DMatrix;
/// use nonholonomic::param::{BasisSpec, Parametrization};
/// use nonholonomic::sim::collocation::{CollocationGrid, GridSize, collocate, collocation_adjoint};
/// use nonholonomic::sim::{IntegratorOptions, Mode, flow};
/// use nonholonomic::system::{ControlAffine, Scalar, triangular_depth};
/// /// The unicycle x' = v cos θ, y' = v sin θ, θ' = ω (two levels).
/// struct Unicycle;
/// impl ControlAffine for Unicycle {
///     fn nx(&self) -> usize { 3 }
///     fn nu(&self) -> usize { 2 }
///     fn fields<S: Scalar>(&self, q: &[S], f: &mut [S], g: &mut [S]) {
///         f.iter_mut().for_each(|v| *v = S::from(0.0));
///         let (zero, one) = (S::from(0.0), S::from(1.0));
///         g.copy_from_slice(&[q[2].cos(), zero, q[2].sin(), zero, zero, one]);
///     }
/// }
/// let p = Parametrization::new(BasisSpec::Fourier { harmonics: 2 }.build(1.0)?, 2);
/// let lambda = [1.0, 0.2, -0.3, 0.1, 0.0, 0.5, 1.0, -0.4, 0.2, 0.3];
/// let grid = CollocationGrid::new(&p, GridSize { panels: 4, stages: 8 });
/// let depth = triangular_depth(&Unicycle);
/// assert_eq!(depth, Some(2));
/// let col = collocate(&Unicycle, &p, &grid, &lambda, &[0.0; 3], depth)?;
/// let j = collocation_adjoint(&Unicycle, &grid, &col, &DMatrix::identity(3, 3), depth)?;
/// // The adaptive integrator's end point and forward sensitivities agree.
/// let f = flow(&Unicycle, &p, &lambda, &[0.0; 3], Mode::Sensitivity, &IntegratorOptions::default())?;
/// let err = col.state.iter().zip(&f.state).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
/// assert!(err < 1e-11 && err <= col.estimate, "{err:e} {:e}", col.estimate);
/// assert!((&j - f.jacobian.expect("sensitivities")).abs().max() < 1e-10);
/// # Ok::<(), nonholonomic::Error>(())
/// ```
pub fn collocate<M: ControlAffine + ?Sized>(
    sys: &M,
    param: &Parametrization,
    grid: &CollocationGrid,
    lambda: &[f64],
    q0: &[f64],
    depth: Option<usize>,
) -> Result<Collocated> {
    collocate_with(sys, param, grid, lambda, q0, depth, false)
}

/// [`collocate`]; with `linearize` and triangular fields of two or more
/// levels, the last sweep's evaluations also give the stage Jacobians
/// [`collocation_adjoint`] needs (one AD pass per stage instead of a value
/// pass here and an AD pass there).
pub(crate) fn collocate_with<M: ControlAffine + ?Sized>(
    sys: &M,
    param: &Parametrization,
    grid: &CollocationGrid,
    lambda: &[f64],
    q0: &[f64],
    depth: Option<usize>,
    linearize: bool,
) -> Result<Collocated> {
    let (n, m, pb) = (sys.nx(), sys.nu(), grid.pb);
    let g = &grid.gauss;
    let s = g.s;
    debug_assert_eq!(param.n_params(), m * pb);
    let ev = Evaluator::new(sys);
    let stages = grid.len();
    let mut y = vec![0.0; stages * n];
    let mut u = vec![0.0; stages * m];
    // The stage derivatives Kᵢ, one lane per coordinate.
    let mut k = vec![[0.0; MAX_STAGES]; n];
    let mut y0 = q0.to_vec();
    let mut yi = vec![0.0; n];
    let mut ki = vec![0.0; n];
    let mut g0 = vec![0.0; n * m];
    let last = depth.filter(|&d| linearize && d >= 2);
    let nd = ev.dependent().len();
    let mut lin = last.map(|_| (vec![0.0; stages * n * nd], vec![0.0; stages * n * m]));
    let mut evaluations = 0u64;
    let mut estimate = 0.0;
    for (p, &(t0, h)) in grid.panels.iter().enumerate() {
        let base = p * s;
        for i in 0..s {
            let phi = &grid.phi[(base + i) * pb..(base + i + 1) * pb];
            inputs_from(phi, lambda, &mut u[(base + i) * m..(base + i + 1) * m]);
        }
        let scale = y0.iter().fold(1.0f64, |a, v| a.max(v.abs()));
        let mut sweeps = Sweeps::new(depth, SWEEP_TOL * scale, t0);
        let mut converged = false;
        for sweep in 0..MAX_SWEEPS {
            let mut change: f64 = 0.0;
            if sweep == 0 {
                // The first sweep from K = 0, Jacobi-style: every Yᵢ = y₀, so
                // Kᵢ = f(y₀) + G(y₀)uᵢ from one field evaluation (control
                // affine) instead of s. It leaves the rows of the first level
                // of triangular fields exact, as a Gauss–Seidel sweep would.
                let u0 = &u[base * m..(base + 1) * m];
                ev.velocity(&y0, u0, &mut ki, Some(&mut g0));
                for i in 0..s {
                    let ui = &u[(base + i) * m..(base + i + 1) * m];
                    for (c, kc) in k.iter_mut().enumerate() {
                        let du: f64 = g0[c * m..(c + 1) * m]
                            .iter()
                            .zip(ui.iter().zip(u0))
                            .map(|(g, (a, b))| g * (a - b))
                            .sum();
                        kc[i] = ki[c] + du;
                        change = change.max(kc[i].abs());
                    }
                    y[(base + i) * n..(base + i + 1) * n].copy_from_slice(&y0);
                }
                evaluations += 1;
            } else {
                for i in 0..s {
                    // Yᵢ = y₀ + h Σⱼ aᵢⱼ Kⱼ, with the Kⱼ of this sweep for j < i.
                    let row = &g.rows[i];
                    for ((v, kc), y) in yi.iter_mut().zip(&k).zip(&y0) {
                        *v = y + h * dot(row, kc);
                    }
                    let ui = &u[(base + i) * m..(base + i + 1) * m];
                    match &mut lin {
                        Some((a, g)) if last == Some(sweep + 1) => {
                            let st = base + i;
                            ev.dependent_jacobian(
                                &yi,
                                ui,
                                Some(&mut ki),
                                &mut g[st * n * m..(st + 1) * n * m],
                                &mut a[st * n * nd..(st + 1) * n * nd],
                            );
                        }
                        _ => ev.velocity(&yi, ui, &mut ki, None),
                    }
                    for (kc, new) in k.iter_mut().zip(&ki) {
                        change = change.max((new - kc[i]).abs());
                        kc[i] = *new;
                    }
                    y[(base + i) * n..(base + i + 1) * n].copy_from_slice(&yi);
                }
                evaluations += s as u64;
            }
            if sweeps.converged(sweep, h * change)? {
                converged = true;
                break;
            }
        }
        if !converged {
            return Err(not_contracting(t0));
        }
        let mut panel_estimate: f64 = 0.0;
        for (y, kc) in y0.iter_mut().zip(&k) {
            let square: Lane = std::array::from_fn(|i| kc[i] * kc[i]);
            let (tail, square) = (dot(&g.tail, kc), dot(&g.b, &square));
            *y += h * dot(&g.b, kc);
            if square > 0.0 {
                panel_estimate = panel_estimate.max(h * tail * tail / square.sqrt());
            }
        }
        estimate += panel_estimate;
    }
    if y0.iter().any(|v| !v.is_finite()) {
        return Err(Error::Integration {
            t: param.horizon(),
            reason: "the state became non-finite".into(),
        });
    }
    Ok(Collocated {
        y,
        u,
        state: y0,
        evaluations,
        estimate,
        lin,
    })
}

/// C·∂K_h/∂λ (k × m·p) of a converged collocation, C = `rows` (k × n), by
/// the discrete adjoint (module docs). Only the columns of Aₗ of the
/// coordinates the fields read ([`ControlAffine::depends_on`]) are
/// nonzero, so Ȳₗ = k̄ₗAₗ is carried on those columns alone. With `depth`
/// = Some(d) (triangular fields), d sweeps per panel are exact: every
/// product of d stage Jacobians vanishes.
pub fn collocation_adjoint<M: ControlAffine + ?Sized>(
    sys: &M,
    grid: &CollocationGrid,
    col: &Collocated,
    rows: &DMatrix<f64>,
    depth: Option<usize>,
) -> Result<DMatrix<f64>> {
    let (n, m, pb) = (sys.nx(), sys.nu(), grid.pb);
    let g = &grid.gauss;
    let s = g.s;
    let kr = rows.nrows();
    let ev = Evaluator::new(sys);
    let dep = ev.dependent();
    let nd = dep.len();
    // ȳ, row-major k × n.
    let mut ybar: Vec<f64> = (0..kr)
        .flat_map(|r| (0..n).map(move |c| (r, c)))
        .map(|(r, c)| rows[(r, c)])
        .collect();
    // ∂L/∂λ, input-major then basis function, one row per output.
    let mut jac = vec![0.0; kr * m * pb];
    // Aₗ on the dependent columns, row-major n × nd, and Gₗ, per stage of
    // a panel (when the collocation did not record them).
    let mut a_panel = vec![0.0; s * n * nd];
    let mut g_panel = vec![0.0; s * n * m];
    // Ȳₗ on the dependent columns: one lane over the stages l per entry
    // of the k × nd block.
    let mut ybar_st = vec![[0.0; MAX_STAGES]; kr * nd];
    // k̄ᵢ, k × n per stage, from the last sweep.
    let mut kbar_st = vec![0.0; s * kr * n];
    for (p, &(t0, h)) in grid.panels.iter().enumerate().rev() {
        let base = p * s;
        let (a_st, g_st): (&[f64], &[f64]) = match &col.lin {
            Some((a, g)) if a.len() == col.y.len() * nd => (
                &a[base * n * nd..(base + s) * n * nd],
                &g[base * n * m..(base + s) * n * m],
            ),
            _ => {
                for i in 0..s {
                    let yi = &col.y[(base + i) * n..(base + i + 1) * n];
                    let ui = &col.u[(base + i) * m..(base + i + 1) * m];
                    ev.dependent_jacobian(
                        yi,
                        ui,
                        None,
                        &mut g_panel[i * n * m..(i + 1) * n * m],
                        &mut a_panel[i * n * nd..(i + 1) * n * nd],
                    );
                }
                (&a_panel, &g_panel)
            }
        };
        // Start from Ȳ = 0 (the first sweep gives k̄ᵢ = h bᵢ ȳ₁).
        ybar_st.iter_mut().for_each(|v| *v = [0.0; MAX_STAGES]);
        let scale = ybar.iter().fold(f64::MIN_POSITIVE, |a, v| a.max(v.abs()));
        let mut sweeps = Sweeps::new(depth, SWEEP_TOL * scale, t0);
        // Fields that read no coordinate: k̄ᵢ = h bᵢ ȳ₁, no sweeps.
        let mut converged = nd == 0;
        let most = if converged { 0 } else { MAX_SWEEPS };
        for sweep in 0..most {
            let mut change: f64 = 0.0;
            for i in 0..s {
                // k̄ᵢ = h (bᵢ ȳ₁ + Σₗ aₗᵢ Ȳₗ), then Ȳᵢ = k̄ᵢ Aᵢ (Gauss–Seidel).
                let kbar = &mut kbar_st[i * kr * n..(i + 1) * kr * n];
                adjoint_stage(g, i, h, n, &ybar, &ybar_st, dep, kbar);
                let ai = &a_st[i * n * nd..(i + 1) * n * nd];
                for (kb, ybr) in kbar.chunks_exact(n).zip(ybar_st.chunks_exact_mut(nd)) {
                    for (cd, lane) in ybr.iter_mut().enumerate() {
                        let acc: f64 = kb
                            .iter()
                            .zip(ai.chunks_exact(nd))
                            .map(|(k, a)| k * a[cd])
                            .sum();
                        change = change.max((acc - lane[i]).abs());
                        lane[i] = acc;
                    }
                }
            }
            if sweeps.converged(sweep, change)? {
                converged = true;
                break;
            }
        }
        if !converged {
            return Err(not_contracting(t0));
        }
        if nd == 0 {
            for i in 0..s {
                let kbar = &mut kbar_st[i * kr * n..(i + 1) * kr * n];
                adjoint_stage(g, i, h, n, &ybar, &ybar_st, dep, kbar);
            }
        }
        // ∂L/∂λ += Σᵢ (k̄ᵢ Gᵢ) ⊗ φ(tᵢ), with the k̄ᵢ of the last sweep
        // (within round-off of the converged Ȳ's); then ȳ₀ = ȳ₁ + Σₗ Ȳₗ.
        for i in 0..s {
            let kbar = &kbar_st[i * kr * n..(i + 1) * kr * n];
            let gi = &g_st[i * n * m..(i + 1) * n * m];
            let phi = &grid.phi[(base + i) * pb..(base + i + 1) * pb];
            for r in 0..kr {
                let kb = &kbar[r * n..(r + 1) * n];
                for j in 0..m {
                    let w: f64 = kb.iter().enumerate().map(|(d, k)| k * gi[d * m + j]).sum();
                    if w == 0.0 {
                        continue;
                    }
                    let out = &mut jac[(r * m + j) * pb..(r * m + j + 1) * pb];
                    out.iter_mut().zip(phi).for_each(|(o, f)| *o += w * f);
                }
            }
        }
        for (row, lanes) in ybar
            .chunks_exact_mut(n)
            .zip(ybar_st.chunks_exact(nd.max(1)))
        {
            for (&c, lane) in dep.iter().zip(lanes) {
                row[c] += lane.iter().sum::<f64>();
            }
        }
    }
    Ok(DMatrix::from_row_slice(kr, m * pb, &jac))
}

/// k̄ᵢ = h (bᵢ ȳ₁ + Σₗ aₗᵢ Ȳₗ) into `kbar` (k × `n`), Ȳ on the `dep`
/// columns (one lane per entry of the k × nd block).
#[allow(clippy::too_many_arguments)]
fn adjoint_stage(
    g: &Lanes,
    i: usize,
    h: f64,
    n: usize,
    ybar: &[f64],
    ybar_st: &[Lane],
    dep: &[usize],
    kbar: &mut [f64],
) {
    let hb = h * g.b[i];
    kbar.iter_mut().zip(ybar).for_each(|(k, y)| *k = hb * y);
    if dep.is_empty() {
        return;
    }
    let col = &g.cols[i];
    for (row, lanes) in kbar
        .chunks_exact_mut(n)
        .zip(ybar_st.chunks_exact(dep.len()))
    {
        for (&c, lane) in dep.iter().zip(lanes) {
            row[c] += h * dot(col, lane);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::param::BasisSpec;
    use crate::sim::{IntegratorOptions, Mode, flow};
    use crate::system::Scalar;

    /// Drift, state-dependent inputs and feedback between the coordinates
    /// (not triangular): the sweeps contract only geometrically.
    use crate::sim::tests::Curved;

    /// q' = −k q + u: stiff for large k.
    struct Stiff(f64);
    impl ControlAffine for Stiff {
        fn nx(&self) -> usize {
            1
        }
        fn nu(&self) -> usize {
            1
        }
        fn fields<S: Scalar>(&self, q: &[S], f: &mut [S], g: &mut [S]) {
            f[0] = -q[0] * S::from(self.0);
            g[0] = S::from(1.0);
        }
    }

    const Q0: [f64; 3] = [0.1, -0.2, 0.3];

    fn setup(spec: BasisSpec) -> (Parametrization, Vec<f64>) {
        let p = Parametrization::new(spec.build(1.2).expect("basis"), 2);
        let lambda = (0..p.n_params())
            .map(|k| 1.5 * ((k as f64) * 1.3 + 0.4).sin())
            .collect();
        (p, lambda)
    }

    fn tight() -> IntegratorOptions {
        IntegratorOptions {
            rtol: 1e-14,
            atol: 1e-14,
            max_steps: 100_000,
        }
    }

    fn size(panels: usize) -> GridSize {
        GridSize { panels, stages: 8 }
    }

    #[test]
    fn gauss_tableau_has_order_2s_and_stage_order_s() {
        for s in 1..=10 {
            let g = Gauss::new(s);
            for k in 0..2 * s {
                let q: f64 =
                    g.b.iter()
                        .zip(&g.c)
                        .map(|(b, c)| b * c.powi(k as i32))
                        .sum();
                assert!((q - 1.0 / (k + 1) as f64).abs() < 1e-13, "s={s} B({k})");
            }
            for i in 0..s {
                for k in 0..s {
                    let q: f64 = (0..s).map(|j| g.a[i * s + j] * g.c[j].powi(k as i32)).sum();
                    let want = g.c[i].powi(k as i32 + 1) / (k + 1) as f64;
                    assert!((q - want).abs() < 1e-12, "s={s} C({k}) row {i}");
                }
            }
        }
    }

    #[test]
    fn end_point_converges_to_the_integrators_and_the_estimate_bounds_its_error() {
        assert_eq!(crate::system::triangular_depth(&Curved), None);
        for spec in [
            BasisSpec::Fourier { harmonics: 2 },
            BasisSpec::PiecewiseLinear { segments: 3 },
        ] {
            let (p, lambda) = setup(spec);
            let reference = flow(&Curved, &p, &lambda, &Q0, Mode::State, &tight())
                .expect("integrates")
                .state;
            let mut last = f64::INFINITY;
            for panels in [2, 4, 8] {
                let grid = CollocationGrid::new(&p, size(panels));
                let col = collocate(&Curved, &p, &grid, &lambda, &Q0, None).expect("contracts");
                let err = col
                    .state
                    .iter()
                    .zip(&reference)
                    .map(|(a, b)| (a - b).abs())
                    .fold(0.0, f64::max);
                assert!(
                    err <= col.estimate.max(1e-13),
                    "{panels} panels: error {err:.1e} above the estimate {:.1e}",
                    col.estimate
                );
                assert!(col.estimate < last, "the estimate falls with the panels");
                last = col.estimate;
                if panels == 8 {
                    assert!(err < 1e-12, "8×8 error {err:.1e}");
                }
            }
        }
    }

    #[test]
    fn adjoint_is_the_exact_derivative_of_the_discrete_map() {
        let rows = DMatrix::from_row_slice(2, 3, &[1.0, -0.5, 0.25, 0.0, 2.0, 1.0]);
        for spec in [
            BasisSpec::Fourier { harmonics: 2 },
            BasisSpec::PiecewiseLinear { segments: 3 },
        ] {
            let (p, lambda) = setup(spec);
            // A coarse grid: the discrete map differs from the flow, its
            // derivative must still be exact.
            let grid = CollocationGrid::new(&p, size(2));
            let col = collocate(&Curved, &p, &grid, &lambda, &Q0, None).expect("contracts");
            let j = collocation_adjoint(&Curved, &grid, &col, &rows, None).expect("contracts");
            let step = 1e-6;
            for k in 0..p.n_params() {
                let mut l = lambda.clone();
                l[k] += step;
                let plus = collocate(&Curved, &p, &grid, &l, &Q0, None).expect("contracts");
                l[k] -= 2.0 * step;
                let minus = collocate(&Curved, &p, &grid, &l, &Q0, None).expect("contracts");
                for r in 0..2 {
                    let fd: f64 = (0..3)
                        .map(|c| rows[(r, c)] * (plus.state[c] - minus.state[c]) / (2.0 * step))
                        .sum();
                    assert!(
                        (fd - j[(r, k)]).abs() < 1e-8 * (1.0 + fd.abs()),
                        "row {r} column {k}: {fd} vs {}",
                        j[(r, k)]
                    );
                }
            }
            // On a fine grid it is the flow's Jacobian too.
            let grid = CollocationGrid::new(&p, size(8));
            let col = collocate(&Curved, &p, &grid, &lambda, &Q0, None).expect("contracts");
            let j = collocation_adjoint(&Curved, &grid, &col, &DMatrix::identity(3, 3), None)
                .expect("contracts");
            let forward = flow(&Curved, &p, &lambda, &Q0, Mode::Sensitivity, &tight())
                .expect("integrates")
                .jacobian
                .expect("sensitivities");
            assert!((&j - &forward).abs().max() < 1e-11, "{j} vs {forward}");
        }
    }

    /// x₁' = u₁, x₂' = u₂, x₃' = sin(x₂)u₁, x₄' = x₃²u₁ + x₁: three levels.
    struct Chained;
    impl ControlAffine for Chained {
        fn nx(&self) -> usize {
            4
        }
        fn nu(&self) -> usize {
            2
        }
        fn fields<S: Scalar>(&self, q: &[S], f: &mut [S], g: &mut [S]) {
            let (zero, one) = (S::from(0.0), S::from(1.0));
            f.iter_mut().for_each(|v| *v = zero);
            f[3] = q[0];
            g.copy_from_slice(&[one, zero, zero, one, q[1].sin(), zero, q[2] * q[2], zero]);
        }
    }

    #[test]
    fn triangular_fields_take_as_many_sweeps_as_levels() {
        let depth = crate::system::triangular_depth(&Chained);
        assert_eq!(depth, Some(3));
        let (p, lambda) = setup(BasisSpec::Fourier { harmonics: 2 });
        let q0 = [0.1, 0.2, -0.1, 0.3];
        let grid = CollocationGrid::new(&p, size(6));
        let full = collocate(&Chained, &p, &grid, &lambda, &q0, None).expect("contracts");
        let exact = collocate(&Chained, &p, &grid, &lambda, &q0, depth).expect("sweeps");
        // One evaluation for the first sweep of a panel, s for the others.
        assert_eq!(exact.evaluations, (1 + 2 * 8) * 6);
        assert!(full.evaluations > exact.evaluations);
        for (a, b) in full.state.iter().zip(&exact.state) {
            assert!((a - b).abs() < 1e-14, "{a} vs {b}");
        }
        let rows = DMatrix::identity(4, 4);
        let j_full = collocation_adjoint(&Chained, &grid, &full, &rows, None).expect("contracts");
        let j = collocation_adjoint(&Chained, &grid, &exact, &rows, depth).expect("sweeps");
        assert!((&j - &j_full).abs().max() < 1e-13);
        // The stage Jacobians recorded by the last sweep give the same
        // adjoint as those the adjoint evaluates itself.
        let lin = collocate_with(&Chained, &p, &grid, &lambda, &q0, depth, true).expect("sweeps");
        assert!(lin.lin.is_some() && exact.lin.is_none());
        for (a, b) in lin.state.iter().zip(&exact.state) {
            assert!((a - b).abs() < 1e-15, "{a} vs {b}");
        }
        assert_eq!(lin.evaluations, exact.evaluations);
        let j_lin = collocation_adjoint(&Chained, &grid, &lin, &rows, depth).expect("sweeps");
        assert!((&j_lin - &j).abs().max() < 1e-14, "{j_lin} vs {j}");
        let forward = flow(&Chained, &p, &lambda, &q0, Mode::Sensitivity, &tight())
            .expect("integrates")
            .jacobian
            .expect("sensitivities");
        assert!((&j - &forward).abs().max() < 1e-10, "{j} vs {forward}");
    }

    #[test]
    fn stiff_fields_are_reported_as_not_contracting() {
        let p = Parametrization::new(
            BasisSpec::Fourier { harmonics: 1 }
                .build(1.0)
                .expect("basis"),
            1,
        );
        let lambda = [1.0, 0.5, -0.5];
        let grid = CollocationGrid::new(&p, size(1));
        let err = collocate(&Stiff(1e4), &p, &grid, &lambda, &[1.0], None).expect_err("too stiff");
        assert!(err.to_string().contains("did not contract"), "{err}");
        // A mild rate contracts on the same grid.
        collocate(&Stiff(2.0), &p, &grid, &lambda, &[1.0], None).expect("contracts");
    }

    #[test]
    fn a_priori_sizes_grow_with_the_inputs_and_the_accuracy() {
        let (p, _) = setup(BasisSpec::Fourier { harmonics: 2 });
        let base = CollocationGrid::size_for(&p, 0.0, 1e-11);
        let fast = CollocationGrid::size_for(&p, 20.0, 1e-11);
        let loose = CollocationGrid::size_for(&p, 20.0, 1e-5);
        assert!(fast.panels > base.panels && loose.panels < fast.panels);
        assert!(
            [base, fast, loose]
                .iter()
                .all(|s| s.panels <= 8 || s.panels % 2 == 0)
        );
        let grid = CollocationGrid::new(&p, fast);
        let finer = grid.refined(1e-4, 1e-11);
        assert!(finer.panels >= 2 * fast.panels);
        let finer = grid.refined(1e-9, 1e-11);
        let factor = finer.panels as f64 / fast.panels as f64;
        assert!((1.25..1.6).contains(&factor), "{factor}");
    }
}
