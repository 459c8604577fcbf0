//! Integration of a control-affine system under a parametrized control, with
//! the forward sensitivity ∂q(T)/∂λ and the controllability Gramian.
//!
//! All integration uses the Dormand–Prince 8(5,3) method ([`Dop853`]) with
//! error control on the whole (augmented) state, restarted at the control's
//! breakpoints so that the error estimate stays valid there. The
//! default tolerances rtol = atol = 1e-12 make the end point that of the
//! continuous system to ≈1e-12, not only of a fixed discretisation (see the
//! design note src-manipulator.md §4 for how a fixed rule fakes convergence near
//! singular controls).

pub(crate) mod adjoint;
mod augmented;
pub mod cascade;
pub mod collocation;
pub(crate) mod curvature;
mod dop853;
mod dop853_tableau;
mod second_order;

pub use augmented::Mode;
pub use dop853::{Call, Dop853, Stats, StepFailure};
pub use second_order::{SecondOrderFlow, second_order, second_order_at, second_order_dim};

use nalgebra::DMatrix;

use crate::error::{Error, Result, check_finite, check_vector};
use crate::param::Parametrization;
use crate::system::ControlAffine;
use augmented::Augmented;

/// Tolerances of the adaptive integrator.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct IntegratorOptions {
    /// Relative tolerance.
    pub rtol: f64,
    /// Absolute tolerance.
    pub atol: f64,
    /// Largest number of steps per integration segment.
    pub max_steps: u32,
}

impl Default for IntegratorOptions {
    fn default() -> Self {
        Self {
            rtol: 1e-12,
            atol: 1e-12,
            max_steps: 20_000,
        }
    }
}

impl IntegratorOptions {
    /// The same options with both tolerances multiplied by `factor`, floored at
    /// 1e-15 (the limit of double precision).
    pub fn tightened(&self, factor: f64) -> Self {
        Self {
            rtol: (self.rtol * factor).max(1e-15),
            atol: (self.atol * factor).max(1e-15),
            max_steps: self.max_steps,
        }
    }
}

/// A sampled trajectory: times, states and controls.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Trajectory {
    /// Sample times.
    pub t: Vec<f64>,
    /// States q(tₖ).
    pub q: Vec<Vec<f64>>,
    /// Controls u(tₖ).
    pub u: Vec<Vec<f64>>,
}

impl Trajectory {
    /// The final state.
    pub fn final_state(&self) -> &[f64] {
        self.q.last().map_or(&[], Vec::as_slice)
    }
}

/// Result of an integration in one of the [`Mode`]s.
#[derive(Debug, Clone)]
pub struct Flow {
    /// q(T).
    pub state: Vec<f64>,
    /// ∂q(T)/∂λ (n × m·p) in [`Mode::Sensitivity`].
    pub jacobian: Option<DMatrix<f64>>,
    /// The Gramian M of eq. (7) in [`Mode::Gramian`].
    pub gramian: Option<DMatrix<f64>>,
    /// The fundamental matrix Φ(T, 0) in [`Mode::Fundamental`].
    pub fundamental: Option<DMatrix<f64>>,
    /// Right-hand-side evaluations used.
    pub evaluations: u64,
}

fn validate<M: ControlAffine + ?Sized>(
    sys: &M,
    param: &Parametrization,
    lambda: &[f64],
    q0: &[f64],
) -> Result<()> {
    check_vector("start state", q0, sys.nx())?;
    check_vector("control coefficients", lambda, param.n_params())?;
    if param.nu() != sys.nu() {
        return Err(Error::Dimension {
            what: "control parametrization inputs".into(),
            expected: sys.nu(),
            got: param.nu(),
        });
    }
    Ok(())
}

/// Integrate from `q0` over [0, T] under u = Φλ, in `mode`.
pub fn flow<M: ControlAffine + ?Sized>(
    sys: &M,
    param: &Parametrization,
    lambda: &[f64],
    q0: &[f64],
    mode: Mode,
    opts: &IntegratorOptions,
) -> Result<Flow> {
    validate(sys, param, lambda, q0)?;
    let n = sys.nx();
    let aug = Augmented::new(sys, param, lambda, mode);
    let mut y = aug.initial(q0);
    let mut ig = Dop853::new(y.len());
    let mut evaluations = 0u64;
    let grid = segment_grid(param);
    for w in grid.windows(2) {
        evaluations += integrate_segment(&aug, &mut ig, w[0], w[1], &mut y, opts)?;
    }
    check_finite("integrated state", &y).map_err(|_| Error::Integration {
        t: param.horizon(),
        reason: "the state became non-finite".into(),
    })?;
    let state = y.as_slice()[..n].to_vec();
    let tail = |cols: usize| DMatrix::from_row_slice(n, cols, &y[n..n + n * cols]);
    Ok(Flow {
        state,
        jacobian: (mode == Mode::Sensitivity).then(|| tail(param.n_params())),
        gramian: (mode == Mode::Gramian).then(|| tail(n)),
        fundamental: (mode == Mode::Fundamental).then(|| tail(n)),
        evaluations,
    })
}

/// The end point q(T) of the system from `q0` under u = Φλ.
pub fn endpoint<M: ControlAffine + ?Sized>(
    sys: &M,
    param: &Parametrization,
    lambda: &[f64],
    q0: &[f64],
    opts: &IntegratorOptions,
) -> Result<Vec<f64>> {
    flow(sys, param, lambda, q0, Mode::State, opts).map(|f| f.state)
}

/// Simulate and sample the trajectory at `samples + 1` equally spaced times
/// (each sample is an exact stop of the integrator, not an interpolation).
pub fn simulate<M: ControlAffine + ?Sized>(
    sys: &M,
    param: &Parametrization,
    lambda: &[f64],
    q0: &[f64],
    samples: usize,
    opts: &IntegratorOptions,
) -> Result<Trajectory> {
    let times = uniform_times(param.horizon(), samples);
    simulate_at(sys, param, lambda, q0, &times, opts)
}

/// `samples + 1` (at least 2) equally spaced times 0, …, `t_end`.
pub fn uniform_times(t_end: f64, samples: usize) -> Vec<f64> {
    let samples = samples.max(1);
    (0..=samples)
        .map(|k| (t_end * k as f64 / samples as f64).min(t_end))
        .collect()
}

/// Simulate and sample the trajectory at the given `times` (non-decreasing,
/// within [0, T]); each sample is an exact stop of the integrator.
///
/// ```
/// use nonholonomic::param::{BasisSpec, Parametrization};
/// use nonholonomic::sim::{simulate_at, IntegratorOptions};
/// use nonholonomic::system::{ControlAffine, Scalar};
/// /// x' = u.
/// struct Integrator;
/// impl ControlAffine for Integrator {
///     fn nx(&self) -> usize { 1 }
///     fn nu(&self) -> usize { 1 }
///     fn fields<S: Scalar>(&self, _q: &[S], f: &mut [S], g: &mut [S]) {
///         f[0] = S::from(0.0);
///         g[0] = S::from(1.0);
///     }
/// }
/// // u = λ₀/√T (one constant piece, orthonormal), T = 2: x(t) = t for λ₀ = √2.
/// let p = Parametrization::new(BasisSpec::PiecewiseConstant { segments: 1 }.build(2.0)?, 1);
/// let opts = IntegratorOptions::default();
/// let tr = simulate_at(&Integrator, &p, &[2f64.sqrt()], &[0.0], &[0.5, 1.25], &opts)?;
/// assert_eq!(tr.t, vec![0.5, 1.25]);
/// assert!((tr.q[1][0] - 1.25).abs() < 1e-12);
/// # Ok::<(), nonholonomic::Error>(())
/// ```
pub fn simulate_at<M: ControlAffine + ?Sized>(
    sys: &M,
    param: &Parametrization,
    lambda: &[f64],
    q0: &[f64],
    times: &[f64],
    opts: &IntegratorOptions,
) -> Result<Trajectory> {
    let states = sample(sys, param, lambda, q0, Mode::State, times, opts)?;
    let mut phi = vec![0.0; param.basis().len()];
    let u = times
        .iter()
        .map(|&t| {
            let mut u = vec![0.0; sys.nu()];
            param.eval(t, lambda, &mut phi, &mut u);
            u
        })
        .collect();
    Ok(Trajectory {
        t: times.to_vec(),
        q: states,
        u,
    })
}

/// Simulate q' = f(q) + G(q) u under a control *law* u = k(t, q) (open loop
/// in t, state feedback, or both), sampled at `samples + 1` equally spaced
/// times in [0, `t_end`] (exact integrator stops). The integration restarts
/// at `breakpoints` (times where the law is not smooth), so that the error
/// control stays valid. Returns the trajectory with the applied u(tₖ).
///
/// ```
/// use nonholonomic::sim::{simulate_law, IntegratorOptions};
/// use nonholonomic::system::{ControlAffine, Scalar};
/// /// x' = u.
/// struct Integrator;
/// impl ControlAffine for Integrator {
///     fn nx(&self) -> usize { 1 }
///     fn nu(&self) -> usize { 1 }
///     fn fields<S: Scalar>(&self, _q: &[S], f: &mut [S], g: &mut [S]) {
///         f[0] = S::from(0.0);
///         g[0] = S::from(1.0);
///     }
/// }
/// // The feedback u = −x decays like e^(−t).
/// let law = |_t: f64, q: &[f64], u: &mut [f64]| u[0] = -q[0];
/// let tr = simulate_law(&Integrator, &[1.0], 1.0, law, &[], 4, &IntegratorOptions::default())?;
/// assert!((tr.final_state()[0] - (-1.0f64).exp()).abs() < 1e-11);
/// # Ok::<(), nonholonomic::Error>(())
/// ```
pub fn simulate_law<M, L>(
    sys: &M,
    q0: &[f64],
    t_end: f64,
    law: L,
    breakpoints: &[f64],
    samples: usize,
    opts: &IntegratorOptions,
) -> Result<Trajectory>
where
    M: ControlAffine + ?Sized,
    L: Fn(f64, &[f64], &mut [f64]),
{
    crate::error::check_positive("horizon", t_end)?;
    let times = uniform_times(t_end, samples);
    simulate_law_at(sys, q0, t_end, law, breakpoints, &times, opts)
}

/// [`simulate_law`] sampled at the given `times` (non-decreasing, within
/// [0, `t_end`]; exact integrator stops) instead of equally spaced ones.
pub fn simulate_law_at<M, L>(
    sys: &M,
    q0: &[f64],
    t_end: f64,
    law: L,
    breakpoints: &[f64],
    times: &[f64],
    opts: &IntegratorOptions,
) -> Result<Trajectory>
where
    M: ControlAffine + ?Sized,
    L: Fn(f64, &[f64], &mut [f64]),
{
    check_vector("start state", q0, sys.nx())?;
    crate::error::check_positive("horizon", t_end)?;
    check_finite("breakpoints", breakpoints)?;
    check_times(times, t_end)?;
    let (n, m) = (sys.nx(), sys.nu());
    let last = times.last().copied().unwrap_or(0.0);
    let mut grid: Vec<f64> = std::iter::once(0.0)
        .chain(times.iter().copied())
        .chain(
            breakpoints
                .iter()
                .copied()
                .filter(|t| *t > 0.0 && *t < last),
        )
        .collect();
    grid.sort_by(f64::total_cmp);
    grid.dedup_by(|a, b| (*a - *b).abs() <= 1e-12 * t_end);
    let eval = crate::system::Evaluator::new(sys);
    let mut u = vec![0.0; m];
    let mut rhs = |t: f64, y: &[f64], dy: &mut [f64]| {
        law(t, y, &mut u);
        eval.velocity(y, &u, dy, None);
    };
    let mut y = q0.to_vec();
    let mut ig = Dop853::new(n);
    let mut out = Trajectory::default();
    let mut record = |t: f64, y: &[f64]| {
        let mut uk = vec![0.0; m];
        law(t, y, &mut uk);
        out.t.push(t);
        out.q.push(y.to_vec());
        out.u.push(uk);
    };
    let tol = 1e-12 * t_end;
    let mut next = 0;
    while next < times.len() && times[next] <= tol {
        record(times[next], &y);
        next += 1;
    }
    for w in grid.windows(2) {
        ig.integrate(&mut rhs, w[0], w[1], &mut y, opts)
            .map_err(|e| step_error(e, opts))?;
        while next < times.len() && (w[1] - times[next]).abs() <= tol {
            record(times[next], &y);
            next += 1;
        }
    }
    check_finite("integrated state", &y).map_err(|_| Error::Integration {
        t: last,
        reason: "the state became non-finite".into(),
    })?;
    Ok(out)
}

/// Sample times must be finite, non-decreasing and within [0, `t_end`].
pub(super) fn check_times(times: &[f64], t_end: f64) -> Result<()> {
    check_finite("sample times", times)?;
    if times.windows(2).any(|w| w[1] < w[0]) || times.iter().any(|t| !(0.0..=t_end).contains(t)) {
        return Err(Error::InvalidOption {
            what: "sample times".into(),
            reason: format!("they must be non-decreasing and within [0, {t_end}]"),
        });
    }
    Ok(())
}

/// The fundamental matrices Φ(tₖ, 0) of the linear approximation (5) along
/// u = Φλ (X' = A(t) X, X(0) = I), at the given times in [0, T]. With them,
/// Φ(T, t) = Φ(T, 0) Φ(t, 0)⁻¹ and the Gramian of eq. (7) can be formed
/// directly; [`Mode::Gramian`] integrates it as an ODE instead.
pub fn fundamental_matrices<M: ControlAffine + ?Sized>(
    sys: &M,
    param: &Parametrization,
    lambda: &[f64],
    q0: &[f64],
    times: &[f64],
    opts: &IntegratorOptions,
) -> Result<Vec<DMatrix<f64>>> {
    let n = sys.nx();
    let states = sample(sys, param, lambda, q0, Mode::Fundamental, times, opts)?;
    Ok(states
        .iter()
        .map(|y| DMatrix::from_row_slice(n, n, &y[n..n + n * n]))
        .collect())
}

/// Solutions (q(tₖ), p(tₖ)) of the Hamiltonian system (15)/(16) of
/// H = pᵀ(f + Gu) from (q₀, p₀) at the given times: q' = f + Gu,
/// p' = −(∂(f + Gu)/∂q)ᵀ p.
pub fn hamiltonian<M: ControlAffine + ?Sized>(
    sys: &M,
    param: &Parametrization,
    lambda: &[f64],
    q0: &[f64],
    p0: &[f64],
    times: &[f64],
    opts: &IntegratorOptions,
) -> Result<Vec<(Vec<f64>, Vec<f64>)>> {
    check_vector("initial adjoint", p0, sys.nx())?;
    let n = sys.nx();
    let states = sample_from(
        sys,
        param,
        lambda,
        q0,
        Some(p0),
        Mode::Hamiltonian,
        times,
        opts,
    )?;
    Ok(states
        .into_iter()
        .map(|y| (y[..n].to_vec(), y[n..2 * n].to_vec()))
        .collect())
}

/// The states q(tₖ) and their sensitivities Sₖ = ∂q(tₖ)/∂λ (n × m·p) at
/// the given times (non-decreasing, within [0, T]; by the integrator's
/// order-7 dense output, so the steps — and q(T) — are those of the
/// unsampled integration): the linearization of a path constraint sampled
/// at tₖ.
pub fn sensitivities_at<M: ControlAffine + ?Sized>(
    sys: &M,
    param: &Parametrization,
    lambda: &[f64],
    q0: &[f64],
    times: &[f64],
    opts: &IntegratorOptions,
) -> Result<Vec<(Vec<f64>, DMatrix<f64>)>> {
    let n = sys.nx();
    let p = param.n_params();
    let states = sample(sys, param, lambda, q0, Mode::Sensitivity, times, opts)?;
    Ok(states
        .into_iter()
        .map(|y| {
            (
                y[..n].to_vec(),
                DMatrix::from_row_slice(n, p, &y[n..n + n * p]),
            )
        })
        .collect())
}

/// The states q(tₖ) at the given times (non-decreasing, within [0, T]; by
/// the integrator's dense output, as in [`sensitivities_at`]).
pub fn states_at<M: ControlAffine + ?Sized>(
    sys: &M,
    param: &Parametrization,
    lambda: &[f64],
    q0: &[f64],
    times: &[f64],
    opts: &IntegratorOptions,
) -> Result<Vec<Vec<f64>>> {
    sample(sys, param, lambda, q0, Mode::State, times, opts)
}

/// The state q(t₁) from q(t₀) = `q0` under u = Φλ, for 0 ≤ t₀ ≤ t₁ ≤ T
/// (restarting at the basis breakpoints in between): a short exact
/// integration, used to locate the minimum of a path constraint between
/// two check points.
pub fn state_between<M: ControlAffine + ?Sized>(
    sys: &M,
    param: &Parametrization,
    lambda: &[f64],
    (t0, q0): (f64, &[f64]),
    t1: f64,
    opts: &IntegratorOptions,
) -> Result<Vec<f64>> {
    validate(sys, param, lambda, q0)?;
    let t_end = param.horizon();
    if !(0.0 <= t0 && t0 <= t1 && t1 <= t_end) {
        return Err(Error::InvalidOption {
            what: "integration interval".into(),
            reason: format!("[{t0}, {t1}] is not within [0, {t_end}]"),
        });
    }
    let aug = Augmented::new(sys, param, lambda, Mode::State);
    let mut y = q0.to_vec();
    let mut ig = Dop853::new(y.len());
    let mut grid: Vec<f64> = std::iter::once(t0)
        .chain(
            param
                .basis()
                .breakpoints()
                .into_iter()
                .filter(|b| *b > t0 && *b < t1),
        )
        .chain(std::iter::once(t1))
        .collect();
    grid.sort_by(f64::total_cmp);
    for w in grid.windows(2) {
        if w[1] > w[0] {
            integrate_segment(&aug, &mut ig, w[0], w[1], &mut y, opts)?;
        }
    }
    Ok(y)
}

/// The trajectory at the given times (non-decreasing, within [0, T]) and at
/// every step the integrator takes between them, sorted by time: the dense
/// grid on which a plan's path constraints are checked. The samples come
/// from the dense output (no stops), the steps are those of the unsampled
/// integration. Returns (tᵢ, q(tᵢ)).
pub fn sample_with_steps<M: ControlAffine + ?Sized>(
    sys: &M,
    param: &Parametrization,
    lambda: &[f64],
    q0: &[f64],
    times: &[f64],
    opts: &IntegratorOptions,
) -> Result<(Vec<f64>, Vec<Vec<f64>>)> {
    validate(sys, param, lambda, q0)?;
    let t_end = param.horizon();
    check_times(times, t_end)?;
    let aug = Augmented::new(sys, param, lambda, Mode::State);
    let mut y = aug.initial(q0);
    let mut ts = vec![0.0];
    let mut qs = vec![y.clone()];
    // Samples and step ends in time order; a sample at a step's end once.
    dense_segments(&aug, param, &mut y, times, opts, |t, q, _| {
        if ts
            .last()
            .is_some_and(|l| (t - l).abs() <= 1e-14 * t_end.max(1.0))
        {
            return;
        }
        ts.push(t);
        qs.push(q.to_vec());
    })?;
    check_finite("integrated state", &y).map_err(|_| Error::Integration {
        t: t_end,
        reason: "the state became non-finite".into(),
    })?;
    Ok((ts, qs))
}

/// The augmented state at each of `times` (non-decreasing, within [0, T]).
fn sample<M: ControlAffine + ?Sized>(
    sys: &M,
    param: &Parametrization,
    lambda: &[f64],
    q0: &[f64],
    mode: Mode,
    times: &[f64],
    opts: &IntegratorOptions,
) -> Result<Vec<Vec<f64>>> {
    sample_from(sys, param, lambda, q0, None, mode, times, opts)
}

/// [`sample`] with the extra (non-state) part of the initial condition given.
#[allow(clippy::too_many_arguments)]
fn sample_from<M: ControlAffine + ?Sized>(
    sys: &M,
    param: &Parametrization,
    lambda: &[f64],
    q0: &[f64],
    extra0: Option<&[f64]>,
    mode: Mode,
    times: &[f64],
    opts: &IntegratorOptions,
) -> Result<Vec<Vec<f64>>> {
    validate(sys, param, lambda, q0)?;
    let t_end = param.horizon();
    check_times(times, t_end)?;
    let aug = Augmented::new(sys, param, lambda, mode);
    let mut y = aug.initial(q0);
    if let Some(e) = extra0 {
        y[q0.len()..q0.len() + e.len()].copy_from_slice(e);
    }
    let mut out = Vec::with_capacity(times.len());
    dense_segments(&aug, param, &mut y, times, opts, |_, v, sample| {
        if sample {
            out.push(v.to_vec());
        }
    })?;
    Ok(out)
}

/// Integrate the augmented state `y` over [0, T], segment by segment
/// between the basis breakpoints (where the control may have a kink), and
/// report in time order each sample of `times` (non-decreasing, within
/// [0, T]; by the integrator's dense output, so that sampling does not
/// change the steps: `visit(t, y(t), true)`) and each step's end
/// (`visit(t, y, false)`).
fn dense_segments<M: ControlAffine + ?Sized>(
    aug: &Augmented<'_, M>,
    param: &Parametrization,
    y: &mut [f64],
    times: &[f64],
    opts: &IntegratorOptions,
    visit: impl FnMut(f64, &[f64], bool),
) -> Result<()> {
    // Two callbacks of the integrator share `visit` (never at once).
    let visit = std::cell::RefCell::new(visit);
    let mut ig = Dop853::new(y.len());
    for (t0, t1, local) in sampled_segments(param, times) {
        aug.set_window(t0, t1);
        ig.integrate_dense(
            |t, y, dy| aug.rhs(t, y, dy),
            t0,
            t1,
            y,
            opts,
            &local,
            |i, v| (visit.borrow_mut())(local[i], v, true),
            |t, v| (visit.borrow_mut())(t, v, false),
        )
        .map_err(|e| step_error(e, opts))?;
    }
    Ok(())
}

/// Sorted, deduplicated times 0 = t₀ < … < T: the basis breakpoints, the
/// edges of the control's smooth segments.
pub(crate) fn segment_grid(param: &Parametrization) -> Vec<f64> {
    let t_end = param.horizon();
    let mut g: Vec<f64> = std::iter::once(0.0)
        .chain(param.basis().breakpoints())
        .chain(std::iter::once(t_end))
        .filter(|t| (0.0..=t_end).contains(t))
        .collect();
    g.sort_by(f64::total_cmp);
    g.dedup_by(|a, b| (*a - *b).abs() <= 1e-12 * t_end);
    if let Some(last) = g.last_mut() {
        *last = t_end;
    }
    g
}

/// The smooth segments [t₀, t₁] of the control, each with the sample
/// `times` (non-decreasing, within [0, T]) it holds, clamped into it (a time
/// within 1e-12·T past a segment's end belongs to it; the last segment
/// takes any left), in order.
pub(crate) fn sampled_segments(
    param: &Parametrization,
    times: &[f64],
) -> Vec<(f64, f64, Vec<f64>)> {
    let tol = 1e-12 * param.horizon();
    let grid = segment_grid(param);
    let segments = grid.len().saturating_sub(1);
    let mut next = 0;
    let mut out = Vec::with_capacity(segments);
    for (s, w) in grid.windows(2).enumerate() {
        let (t0, t1) = (w[0], w[1]);
        let end = if s + 1 == segments {
            times.len()
        } else {
            next + times[next..].iter().take_while(|t| **t <= t1 + tol).count()
        };
        out.push((
            t0,
            t1,
            times[next..end].iter().map(|t| t.clamp(t0, t1)).collect(),
        ));
        next = end;
    }
    out
}

fn integrate_segment<M: ControlAffine + ?Sized>(
    aug: &Augmented<'_, M>,
    ig: &mut Dop853,
    t0: f64,
    t1: f64,
    y: &mut [f64],
    opts: &IntegratorOptions,
) -> Result<u64> {
    aug.set_window(t0, t1);
    let stats = ig
        .integrate(|t, y, dy| aug.rhs(t, y, dy), t0, t1, y, opts)
        .map_err(|e| step_error(e, opts))?;
    Ok(stats.evaluations)
}

fn step_error(e: StepFailure, opts: &IntegratorOptions) -> Error {
    match e {
        StepFailure::TooManySteps { t } => Error::Integration {
            t,
            reason: format!(
                "more than {} steps were needed; the control may be too large",
                opts.max_steps
            ),
        },
        StepFailure::StepSizeUnderflow { t } => Error::Integration {
            t,
            reason: "the step size underflowed (the solution may blow up)".into(),
        },
        StepFailure::NonFinite { t } => Error::Integration {
            t,
            reason: "the state became non-finite".into(),
        },
    }
}

#[cfg(test)]
mod tests;
