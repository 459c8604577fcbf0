//! The Jacobian pseudoinverse iteration and its singularity-robust variant.

use nalgebra::{DMatrix, DVector};

use super::refine::refine_energy;
use super::{
    EndpointMap, InitialGuess, IterationRecord, Method, PlanReport, PlanStatus, PlannerOptions,
    SingularStart, Task, Verification,
};
use crate::error::{Error, Result, check_positive, check_vector};
use crate::param::Parametrization;
use crate::sim::{self, IntegratorOptions};
use crate::system::{ControlAffine, state_error};

use super::goal::{Goal, StateGoal};

/// Most perturbations tried on a singular start before reporting `Singular`.
const MAX_PERTURBATIONS: usize = 8;
/// Relative size of the error outside the range of J below which a singular
/// start is iterated on without perturbation.
const IN_RANGE: f64 = 1e-6;
/// Most damping increases tried in one iteration before reporting `Stalled`.
const MAX_DAMPING_TRIES: usize = 14;

/// Plan a motion for `task` with controls in `param` (see the module docs).
///
/// Returns `Err` only for invalid input; every outcome of the iteration,
/// including failure to converge, is a [`PlanReport`] with its [`PlanStatus`].
pub fn plan<M: ControlAffine + ?Sized>(
    sys: &M,
    task: &Task,
    param: &Parametrization,
    opts: &PlannerOptions,
) -> Result<PlanReport> {
    validate(sys, task, param, opts)?;
    let goal = StateGoal::new(sys, &task.goal, opts.lift_angles)?;
    run_plan(sys, task, &goal, param, opts)
}

/// Plan a motion that drives an output of the end point to its target:
/// `goal.error(q(T)) = 0` (for example the attitude error, the position and
/// the velocities of a mechanical system, leaving other coordinates free).
///
/// The iteration is that of [`plan`] on the composed map e ∘ K, with the
/// Jacobian (∂e/∂q)·J; `opts.lift_angles` is not used (the goal decides how
/// it measures angles).
pub fn plan_to_goal<M: ControlAffine + ?Sized>(
    sys: &M,
    start: &[f64],
    horizon: f64,
    goal: &dyn Goal,
    param: &Parametrization,
    opts: &PlannerOptions,
) -> Result<PlanReport> {
    let task = Task {
        name: "goal".into(),
        start: start.to_vec(),
        goal: start.to_vec(),
        horizon,
    };
    validate(sys, &task, param, opts)?;
    if goal.dim() == 0 {
        return Err(Error::InvalidOption {
            what: "goal".into(),
            reason: "it has no outputs".into(),
        });
    }
    run_plan(sys, &task, goal, param, opts)
}

fn run_plan<M: ControlAffine + ?Sized>(
    sys: &M,
    task: &Task,
    goal: &dyn Goal,
    param: &Parametrization,
    opts: &PlannerOptions,
) -> Result<PlanReport> {
    let lambda = initial_guess(sys, task, param, &opts.guess)?;
    let mut solver = Solver {
        map: EndpointMap::new(sys, param, &task.start, opts.integrator)?,
        goal,
        opts: opts.clone(),
        history: Vec::new(),
        iterations: 0,
        base: opts.integrator,
        verification: None,
    };
    solver.run(lambda)
}

fn validate<M: ControlAffine + ?Sized>(
    sys: &M,
    task: &Task,
    param: &Parametrization,
    opts: &PlannerOptions,
) -> Result<()> {
    check_vector("start state", &task.start, sys.nx())?;
    check_vector("goal state", &task.goal, sys.nx())?;
    check_positive("horizon", task.horizon)?;
    if (task.horizon - param.horizon()).abs() > 1e-12 * task.horizon {
        return Err(Error::InvalidOption {
            what: "horizon".into(),
            reason: format!(
                "the task's horizon {} differs from the control basis horizon {}",
                task.horizon,
                param.horizon()
            ),
        });
    }
    check_positive("tolerance", opts.tol)?;
    check_positive("integrator rtol", opts.integrator.rtol)?;
    check_positive("integrator atol", opts.integrator.atol)?;
    check_positive("perturbation", opts.perturbation)?;
    if !(opts.gamma > 0.0 && opts.gamma <= 1.0) {
        return Err(Error::InvalidOption {
            what: "step length gamma".into(),
            reason: format!("{} must be in (0, 1]", opts.gamma),
        });
    }
    if !(opts.singular_tol > 0.0 && opts.singular_tol < 1.0) {
        return Err(Error::InvalidOption {
            what: "singular tolerance".into(),
            reason: format!("{} must be in (0, 1)", opts.singular_tol),
        });
    }
    if opts.max_iter == 0 {
        return Err(Error::InvalidOption {
            what: "maximum number of iterations".into(),
            reason: "must be at least 1".into(),
        });
    }
    Ok(())
}

/// The initial control coefficients for `guess`.
pub(crate) fn initial_guess<M: ControlAffine + ?Sized>(
    sys: &M,
    task: &Task,
    param: &Parametrization,
    guess: &InitialGuess,
) -> Result<Vec<f64>> {
    let mut lambda = vec![0.0; param.n_params()];
    match guess {
        InitialGuess::Zero => {}
        InitialGuess::Given(l) => {
            check_vector("initial control coefficients", l, param.n_params())?;
            lambda.clone_from(l);
        }
        InitialGuess::Default { loop_amplitude } => {
            // The straight line uⱼ = Δqₖ / T plus the loop, projected on the basis.
            let t_end = param.horizon();
            let amp = loop_amplitude * (2.0 / t_end).sqrt();
            lambda = param.project(|t, u| {
                let arg = 2.0 * std::f64::consts::PI * t / t_end;
                for (j, uj) in u.iter_mut().enumerate() {
                    let line = sys
                        .direct_input(j)
                        .map_or(0.0, |k| (task.goal[k] - task.start[k]) / t_end);
                    *uj = line
                        + if j % 2 == 0 {
                            amp * arg.sin()
                        } else {
                            amp * arg.cos()
                        };
                }
            });
        }
    }
    Ok(lambda)
}

/// A deterministic unit vector of dimension `dim` (SplitMix64, seed `seed`),
/// used to perturb singular starts reproducibly.
pub(crate) fn unit_direction(dim: usize, seed: u64) -> Vec<f64> {
    let mut s = seed.wrapping_add(0x9E37_79B9_7F4A_7C15);
    let mut next = || {
        s = s.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = s;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^= z >> 31;
        (z >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    };
    let v: Vec<f64> = (0..dim).map(|_| next()).collect();
    let norm = v
        .iter()
        .map(|x| x * x)
        .sum::<f64>()
        .sqrt()
        .max(f64::MIN_POSITIVE);
    v.into_iter().map(|x| x / norm).collect()
}

pub(crate) fn norm(v: &[f64]) -> f64 {
    v.iter().map(|x| x * x).sum::<f64>().sqrt()
}

/// A thin SVD J = U Σ Vᵀ, computed once per matrix and reused for every step.
#[derive(Clone)]
pub(crate) struct Svd {
    u: DMatrix<f64>,
    s: Vec<f64>,
    vt: DMatrix<f64>,
}

impl Svd {
    pub fn new(j: &DMatrix<f64>) -> Self {
        let svd = j.clone().svd(true, true);
        let k = svd.singular_values.len();
        let u = svd.u.unwrap_or_else(|| DMatrix::zeros(j.nrows(), k));
        let vt = svd.v_t.unwrap_or_else(|| DMatrix::zeros(k, j.ncols()));
        Self {
            u,
            s: svd.singular_values.iter().copied().collect(),
            vt,
        }
    }
    /// Singular values, decreasing.
    pub fn sigmas(&self) -> Vec<f64> {
        let mut s = self.s.clone();
        s.sort_by(|a, b| b.total_cmp(a));
        s
    }
    pub fn max(&self) -> f64 {
        self.s.iter().copied().fold(0.0, f64::max)
    }
    /// σ_min/σ_max (0 for a zero matrix).
    pub fn ratio(&self) -> f64 {
        let max = self.max();
        let min = self.s.iter().copied().fold(f64::INFINITY, f64::min);
        if max > 0.0 { min / max } else { 0.0 }
    }
    /// ‖e − J J⁺ e‖ / ‖e‖: the part of `e` outside the range of J (its
    /// singular values below `cutoff`·σ_max dropped).
    pub fn range_residual(&self, e: &[f64], cutoff: f64) -> f64 {
        let smax = self.max();
        let ev = DVector::from_column_slice(e);
        let mut proj = DVector::zeros(e.len());
        for (i, &si) in self.s.iter().enumerate() {
            if si > cutoff * smax {
                let col = self.u.column(i);
                proj += col * col.dot(&ev);
            }
        }
        let en = ev.norm();
        if en > 0.0 {
            (ev - proj).norm() / en
        } else {
            0.0
        }
    }
    /// Jᵀ(JJᵀ + μ²I)⁻¹ e (μ = 0: J⁺ e with singular values below
    /// `cutoff`·σ_max dropped).
    pub fn solve(&self, e: &[f64], mu: f64, cutoff: f64) -> Vec<f64> {
        let smax = self.max();
        let ue = self.u.transpose() * DVector::from_column_slice(e);
        let w = DVector::from_iterator(
            self.s.len(),
            self.s.iter().enumerate().map(|(i, &si)| {
                if mu > 0.0 {
                    si / (si * si + mu * mu) * ue[i]
                } else if si > cutoff * smax {
                    ue[i] / si
                } else {
                    0.0
                }
            }),
        );
        (self.vt.transpose() * w).as_slice().to_vec()
    }
}

/// An evaluated iterate: λ, K(λ), J(λ) with its SVD, and the error e = K − q_d.
#[derive(Clone)]
pub(crate) struct Iterate {
    pub lambda: Vec<f64>,
    pub endpoint: Vec<f64>,
    pub jacobian: DMatrix<f64>,
    pub svd: Svd,
    pub error: Vec<f64>,
    /// Integrator tolerance of `endpoint`.
    pub rtol: f64,
    /// Whether `endpoint` comes from the verification integration already.
    pub verified: bool,
}

impl Iterate {
    pub fn error_norm(&self) -> f64 {
        norm(&self.error)
    }
    pub fn sigma_ratio(&self) -> f64 {
        self.svd.ratio()
    }
}

pub(crate) struct Solver<'a, M: ?Sized> {
    pub map: EndpointMap<'a, M>,
    pub goal: &'a dyn Goal,
    pub opts: PlannerOptions,
    pub history: Vec<IterationRecord>,
    pub iterations: usize,
    /// Full-accuracy integrator options (tightened if verification fails).
    pub base: IntegratorOptions,
    pub verification: Option<Verification>,
}

/// How a loop ended.
pub(crate) enum Outcome {
    Done(Iterate),
    Failed(PlanStatus, String, Option<Iterate>),
}

impl<M: ControlAffine + ?Sized> Solver<'_, M> {
    pub fn evaluate(&self, lambda: Vec<f64>) -> Result<Iterate> {
        let (endpoint, jacobian) = self.map.eval_jacobian(&lambda)?;
        let error = self.goal.error(&endpoint);
        let jacobian = self.output_jacobian(&endpoint, jacobian);
        if error.iter().any(|v| !v.is_finite()) {
            return Err(Error::Integration {
                t: self.map.param().horizon(),
                reason: "the end point is not finite".into(),
            });
        }
        Ok(Iterate {
            lambda,
            endpoint,
            svd: Svd::new(&jacobian),
            jacobian,
            error,
            rtol: self.map.options().rtol,
            verified: false,
        })
    }

    /// The Jacobian of the goal's error, (∂e/∂q)·J.
    fn output_jacobian(&self, endpoint: &[f64], j: DMatrix<f64>) -> DMatrix<f64> {
        match self.goal.jacobian(endpoint) {
            Some(d) => d * j,
            None => j,
        }
    }

    /// The error at `lambda` from a state-only integration.
    pub fn state_error_at(&self, lambda: &[f64]) -> Result<(Vec<f64>, Vec<f64>)> {
        let k = self.map.eval(lambda)?;
        let e = self.goal.error(&k);
        if e.iter().any(|v| !v.is_finite()) {
            return Err(Error::Integration {
                t: self.map.param().horizon(),
                reason: "the end point is not finite".into(),
            });
        }
        Ok((k, e))
    }

    /// Evaluate a trial that is expected to reach the goal: its end point by a
    /// state-only integration at the verification tolerance first (several
    /// times cheaper than with sensitivities). If it meets `tol`, it is
    /// verified already, and J is only needed for the report (σ_min), so it is
    /// taken from an integration at rtol 1e-6; if the trial is rejected, J is
    /// not needed at all; otherwise the trial is evaluated as usual.
    fn evaluate_final_trial(&mut self, lambda: Vec<f64>, accept_below: f64) -> Option<Iterate> {
        let work = *self.map.options();
        let check = if self.opts.verify {
            work.tightened(1e-2)
        } else {
            work
        };
        self.map.set_options(check);
        let state = self.state_error_at(&lambda);
        self.map.set_options(work);
        let (endpoint, error) = state.ok()?;
        let en = norm(&error);
        if en >= accept_below {
            return None;
        }
        if en > self.opts.tol {
            return self.evaluate(lambda).ok();
        }
        let loose = IntegratorOptions {
            rtol: work.rtol.max(1e-6),
            atol: work.atol.max(1e-6),
            ..work
        };
        self.map.set_options(loose);
        let j = self.map.eval_jacobian(&lambda);
        self.map.set_options(work);
        let (_, jacobian) = j.ok()?;
        let jacobian = self.output_jacobian(&endpoint, jacobian);
        Some(Iterate {
            lambda,
            endpoint,
            svd: Svd::new(&jacobian),
            jacobian,
            error,
            rtol: check.rtol,
            verified: self.opts.verify,
        })
    }

    fn run(&mut self, lambda: Vec<f64>) -> Result<PlanReport> {
        // The first iterates are far from the goal: integrate them loosely.
        self.map.set_options(self.working_options(f64::INFINITY));
        let mut it = match self.evaluate(lambda.clone()) {
            Ok(it) => it,
            Err(e @ Error::Integration { .. }) => {
                return Ok(self.report(
                    PlanStatus::Diverged,
                    format!("the initial control cannot be integrated: {e}"),
                    None,
                    &lambda,
                    None,
                    None,
                    None,
                ));
            }
            Err(e) => return Err(e),
        };
        let singular_start = match self.desingularize(&mut it) {
            Ok(s) => s,
            Err(msg) => {
                return Ok(self.report(
                    PlanStatus::Singular,
                    msg,
                    Some(&it),
                    &lambda,
                    None,
                    None,
                    None,
                ));
            }
        };
        let max_iter = self.opts.max_iter;
        let mut it = match self.newton_loop(it, max_iter) {
            Outcome::Done(it) => it,
            Outcome::Failed(status, msg, best) => {
                return Ok(self.report(
                    status,
                    msg,
                    best.as_ref(),
                    &lambda,
                    singular_start,
                    None,
                    None,
                ));
            }
        };
        let mut refinement = None;
        if self.opts.refine_energy {
            // Keep the pseudoinverse solution unless the refined and polished
            // one reaches the goal with less energy.
            let original = it.clone();
            let original_verification = self.verification.clone();
            let (refined, mut summary) = refine_energy(self, it);
            let polished = match self.newton_loop(refined, max_iter) {
                Outcome::Done(p)
                    if p.lambda.iter().map(|l| l * l).sum::<f64>() < summary.energy_before =>
                {
                    Some(p)
                }
                _ => None,
            };
            it = match polished {
                Some(p) => {
                    summary.energy_after = p.lambda.iter().map(|l| l * l).sum();
                    p
                }
                None => {
                    self.verification = original_verification;
                    summary.energy_after = summary.energy_before;
                    summary.kept_original = true;
                    original
                }
            };
            refinement = Some(summary);
        }
        let verification = Verification {
            rtol: 0.0,
            discrepancy: None,
        };
        Ok(self.report(
            PlanStatus::Converged,
            format!("reached the goal within {:e}", self.opts.tol),
            Some(&it),
            &lambda,
            singular_start,
            refinement,
            self.opts.verify.then_some(verification),
        ))
    }

    /// Perturb a singular start by δ·v (v a deterministic unit vector, δ =
    /// `perturbation`) until σ_min/σ_max ≥ `singular_tol`, instead of taking a
    /// 1/σ step.
    fn desingularize(
        &self,
        it: &mut Iterate,
    ) -> std::result::Result<Option<SingularStart>, String> {
        let ratio = it.sigma_ratio();
        if ratio >= self.opts.singular_tol {
            return Ok(None);
        }
        let sigma_min0 = it.svd.sigmas().last().copied().unwrap_or(0.0);
        // A singular control is harmless when the error lies in the range of
        // J (e.g. a symmetric maneuver that stays in an invariant set): the
        // pseudoinverse steps then work in that range without a perturbation.
        if it.svd.range_residual(&it.error, self.opts.singular_tol) <= IN_RANGE {
            return Ok(Some(SingularStart {
                sigma_ratio: ratio,
                gramian_min_eigenvalue: sigma_min0 * sigma_min0,
                perturbations: 0,
                sigma_ratio_after: ratio,
            }));
        }
        let base = it.lambda.clone();
        for k in 1..=MAX_PERTURBATIONS {
            let v = unit_direction(base.len(), k as u64);
            let trial: Vec<f64> = base
                .iter()
                .zip(&v)
                .map(|(l, d)| l + self.opts.perturbation * d)
                .collect();
            if let Ok(t) = self.evaluate(trial) {
                let after = t.sigma_ratio();
                if after >= self.opts.singular_tol {
                    *it = t;
                    return Ok(Some(SingularStart {
                        sigma_ratio: ratio,
                        gramian_min_eigenvalue: sigma_min0 * sigma_min0,
                        perturbations: k,
                        sigma_ratio_after: after,
                    }));
                }
            }
        }
        Err(format!(
            "the initial control is singular (sigma_min/sigma_max = {ratio:.3e}) and {MAX_PERTURBATIONS} \
             perturbations of size {} did not make it regular; try another initial guess or a larger --perturbation",
            self.opts.perturbation
        ))
    }

    /// Integrator tolerances for an iterate with error `err` (inexact Newton,
    /// in the spirit of Dembo–Eisenstat–Steihaug): while the error is large
    /// the end point and Jacobian need not be accurate to 1e-12, so the
    /// tolerance is 1e-4·‖e‖², clamped to [`integrator.rtol`, 1e-6]. The goal
    /// test and the verification always use the full accuracy.
    fn working_options(&self, err: f64) -> IntegratorOptions {
        let base = self.base_integrator();
        let tol = (1e-4 * err * err).clamp(base.rtol, 1e-6_f64.max(base.rtol));
        let scale = tol / base.rtol;
        IntegratorOptions {
            rtol: base.rtol * scale,
            atol: base.atol * scale,
            max_steps: base.max_steps,
        }
    }

    fn base_integrator(&self) -> IntegratorOptions {
        self.base
    }

    /// Re-evaluate `it` with the integrator options `opts` when they differ
    /// from the current ones.
    fn reevaluate(&mut self, it: Iterate, opts: IntegratorOptions) -> Result<Iterate> {
        self.map.set_options(opts);
        self.evaluate(it.lambda)
    }

    /// Iterate until ‖e‖ ≤ tol (verified) or a failure.
    pub fn newton_loop(&mut self, mut it: Iterate, max_iter: usize) -> Outcome {
        let tol = self.opts.tol;
        let mut mu = 0.0_f64;
        // Full pseudoinverse steps that increase the error (by < 10×) are
        // accepted a few times per run: Gauss–Newton is not monotone, and
        // forcing monotonicity turns 6 quadratic steps into 20 damped ones
        // (T10); allowing 100× lets it cycle (brockett-lift: 22 iterations
        // instead of 8).
        let mut nonmonotone_left = 5usize;
        let mut prev_en: Option<f64> = None;
        loop {
            let en = it.error_norm();
            if en <= tol {
                let full = self.base_integrator();
                if it.rtol > full.rtol {
                    match self.reevaluate(it.clone(), full) {
                        Ok(t) => {
                            it = t;
                            continue;
                        }
                        Err(e) => {
                            return Outcome::Failed(PlanStatus::Diverged, e.to_string(), Some(it));
                        }
                    }
                }
                match self.verify(&mut it) {
                    Ok(true) => return Outcome::Done(it),
                    Ok(false) => continue,
                    Err(msg) => return Outcome::Failed(PlanStatus::Stalled, msg, Some(it)),
                }
            }
            if self.iterations >= max_iter {
                return Outcome::Failed(
                    PlanStatus::MaxIterations,
                    format!("{max_iter} iterations did not reach the goal (error {en:.3e})"),
                    Some(it),
                );
            }
            // The step uses the Jacobian of the current iterate; the trial is
            // integrated at the accuracy its smaller error calls for.
            let work = self.working_options(en);
            self.map.set_options(work);
            self.iterations += 1;
            let smax = it.svd.max();
            let ratio = it.sigma_ratio();
            if smax == 0.0 {
                return Outcome::Failed(
                    PlanStatus::Singular,
                    "the Jacobian vanishes".into(),
                    Some(it),
                );
            }
            let gamma = self.opts.gamma;
            // At full accuracy, and when the observed quadratic rate predicts
            // e_next ≈ C e² ≤ tol/10 (C = e/e_prev²), the trial is likely the last.
            let predicted = prev_en.map_or(f64::INFINITY, |p: f64| en / (p * p) * en * en);
            let final_phase = work.rtol <= self.base.rtol && predicted <= 0.1 * tol;
            let try_step =
                |solver: &mut Self, mu: f64, accept_up_to: f64| -> Option<(Iterate, f64)> {
                    let d = it.svd.solve(&it.error, mu, solver.opts.singular_tol);
                    let trial: Vec<f64> = it
                        .lambda
                        .iter()
                        .zip(&d)
                        .map(|(l, s)| l - gamma * s)
                        .collect();
                    let t = if final_phase {
                        solver.evaluate_final_trial(trial, accept_up_to)?
                    } else {
                        solver.evaluate(trial).ok()?
                    };
                    (t.error_norm() < accept_up_to).then(|| (t, gamma * norm(&d)))
                };
            // Pseudoinverse method: the pure step (unless the control is nearly
            // singular or the last step needed damping), then damped steps with
            // growing μ; back to pure steps once μ < 1e-6 σ_max. Damped method:
            // adaptive μ throughout, never below 1e-12 σ_max.
            let mut accepted = None;
            let pseudo = self.opts.method == Method::Pseudoinverse;
            if pseudo && mu == 0.0 && ratio >= self.opts.singular_tol {
                let bound = if nonmonotone_left > 0 { 10.0 * en } else { en };
                accepted = try_step(self, 0.0, bound).map(|(t, s)| (t, s, 0.0));
                if let Some((t, _, _)) = &accepted
                    && t.error_norm() >= en
                {
                    nonmonotone_left -= 1;
                }
            }
            if accepted.is_none() {
                if mu == 0.0 {
                    mu = 1e-3 * smax;
                }
                for _ in 0..MAX_DAMPING_TRIES {
                    if let Some((t, s)) = try_step(self, mu, en) {
                        accepted = Some((t, s, mu));
                        mu /= 10.0;
                        break;
                    }
                    mu *= 10.0;
                }
                if pseudo && mu < 1e-6 * smax {
                    mu = 0.0;
                } else if !pseudo {
                    mu = mu.max(1e-12 * smax);
                }
            }
            match accepted {
                Some((t, step_norm, damping)) => {
                    prev_en = Some(en);
                    self.history.push(IterationRecord {
                        error: en,
                        sigma_ratio: ratio,
                        step_norm,
                        damping,
                    });
                    it = t;
                }
                None => {
                    return Outcome::Failed(
                        PlanStatus::Stalled,
                        format!(
                            "no step reduced the error {en:.3e} (sigma_min/sigma_max = {ratio:.3e}); the goal may be \
                             unreachable in this basis, or the tolerance below the integration accuracy"
                        ),
                        Some(it),
                    );
                }
            }
        }
    }

    /// Re-integrate the iterate with 100× tighter tolerances. `Ok(true)`: the
    /// verified end point meets `tol` and replaces the iterate's; `Ok(false)`:
    /// it does not, the working tolerances were tightened and the iterate
    /// re-evaluated; `Err`: nothing tighter is possible.
    fn verify(&mut self, it: &mut Iterate) -> std::result::Result<bool, String> {
        if !self.opts.verify {
            return Ok(true);
        }
        if it.verified {
            self.verification = Some(Verification {
                rtol: it.rtol,
                discrepancy: None,
            });
            return Ok(true);
        }
        let work = *self.map.options();
        let tight = work.tightened(1e-2);
        let sys = self.map.system();
        let k = sim::endpoint(sys, self.map.param(), &it.lambda, self.map.start(), &tight)
            .map_err(|e| format!("verification failed: {e}"))?;
        let e = self.goal.error(&k);
        if norm(&e) <= self.opts.tol {
            self.verification = Some(Verification {
                rtol: tight.rtol,
                discrepancy: Some(norm(&state_error(sys, &k, &it.endpoint, true))),
            });
            it.endpoint = k;
            it.error = e;
            return Ok(true);
        }
        if work.rtol <= 1e-14 {
            return Err(format!(
                "the error {:.3e} cannot be verified below the tolerance {:e} at integration tolerance {:e}",
                norm(&e),
                self.opts.tol,
                tight.rtol
            ));
        }
        self.base = tight;
        self.map.set_options(tight);
        *it = self
            .evaluate(it.lambda.clone())
            .map_err(|e| e.to_string())?;
        Ok(false)
    }

    #[allow(clippy::too_many_arguments)]
    fn report(
        &self,
        status: PlanStatus,
        message: String,
        it: Option<&Iterate>,
        initial: &[f64],
        singular_start: Option<SingularStart>,
        refinement: Option<super::EnergyRefinement>,
        verification: Option<Verification>,
    ) -> PlanReport {
        let (lambda, final_state, endpoint_error, sigmas) = match it {
            Some(it) => (
                it.lambda.clone(),
                it.endpoint.clone(),
                it.error_norm(),
                it.svd.sigmas(),
            ),
            None => (initial.to_vec(), Vec::new(), f64::NAN, Vec::new()),
        };
        let verification = verification.and(self.verification.clone());
        PlanReport {
            status,
            message,
            iterations: self.iterations,
            control_energy: self.map.param().energy(&lambda),
            lambda,
            final_state,
            endpoint_error,
            sigma_min: sigmas.last().copied().unwrap_or(f64::NAN),
            sigma_max: sigmas.first().copied().unwrap_or(f64::NAN),
            singular_start,
            refinement,
            verification,
            history: self.history.clone(),
        }
    }
}
