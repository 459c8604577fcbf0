//! Refinement of a solution toward minimum control energy on the goal manifold.
//!
//! The pseudoinverse iteration stops at the first λ with K(λ) = q_d, which is
//! not the minimum of |λ|² on {K = q_d}. Each refinement step is a feasible
//! descent step: the target μ = J⁺(Jλ − e) solves the linearised problem
//! min |μ|² s.t. K(λ) + J(μ − λ) = q_d (its fixed points satisfy λ = Jᵀν, the
//! first-order condition of minimum energy); the trial λ + α(μ − λ) is brought
//! back to the goal manifold by chord steps λ ← λ − J⁺e (J fixed, state-only
//! integrations), and accepted when it is back (‖e‖ ≤ 1e-8) with less energy;
//! otherwise α is halved. The energy therefore decreases monotonically along
//! (nearly) feasible controls. A local SQP phase on an exact penalty then
//! finishes where the feasible path converges slowly ([`merit_phase`]).

use super::linalg::{Svd, norm};
use super::solver::{Iterate, Solver};
use super::{EnergyRefinement, RefinementMethod};
use crate::system::ControlAffine;

const MAX_REFINE: usize = 300;
const MAX_HALVINGS: usize = 12;
const MAX_EXPANSIONS: usize = 6;
/// Chord steps allowed to return a trial to the goal manifold.
const MAX_RESTORE: usize = 5;
/// Goal error below which a trial counts as back on the manifold.
const RESTORED: f64 = 1e-8;
/// Most trial integrations of one refinement (bounds the work on hard
/// problems, e.g. the parallel-parking car, where steps stay short).
const MAX_TRIALS: usize = 2000;

fn energy(lambda: &[f64]) -> f64 {
    lambda.iter().map(|l| l * l).sum()
}

pub(super) fn null_residual(it: &Iterate, cutoff: f64) -> f64 {
    // (I − J⁺J) λ = λ − J⁺(Jλ).
    let jl: Vec<f64> = (&it.jacobian * nalgebra::DVector::from_column_slice(&it.lambda))
        .as_slice()
        .to_vec();
    let proj = it.svd.solve(&jl, 0.0, cutoff);
    let r: Vec<f64> = it.lambda.iter().zip(&proj).map(|(l, p)| l - p).collect();
    norm(&r) / norm(&it.lambda).max(f64::MIN_POSITIVE)
}

pub(super) fn refine_energy<M: ControlAffine + ?Sized>(
    solver: &mut Solver<'_, M>,
    start: Iterate,
) -> (Iterate, EnergyRefinement) {
    let cutoff = solver.opts.singular_tol;
    let energy_before = energy(&start.lambda);
    let mut it = start;
    let mut iterations = 0;
    let mut trials = 0;
    while iterations < MAX_REFINE && trials < MAX_TRIALS {
        let jl: Vec<f64> = (&it.jacobian * nalgebra::DVector::from_column_slice(&it.lambda))
            .as_slice()
            .to_vec();
        let rhs: Vec<f64> = jl.iter().zip(&it.error).map(|(a, e)| a - e).collect();
        let target = it.svd.solve(&rhs, 0.0, cutoff);
        let d: Vec<f64> = target.iter().zip(&it.lambda).map(|(m, l)| m - l).collect();
        if norm(&d) <= 1e-10 * norm(&it.lambda).max(1.0) {
            break;
        }
        let e0 = energy(&it.lambda);
        // The restored trial λ + αd, or None when it fails or cannot be restored.
        let restored = |alpha: f64, trials: &mut usize| -> Option<Vec<f64>> {
            let mut trial: Vec<f64> = it
                .lambda
                .iter()
                .zip(&d)
                .map(|(l, s)| l + alpha * s)
                .collect();
            for _ in 0..=MAX_RESTORE {
                *trials += 1;
                let (_, e) = solver.state_error_at(&trial).ok()?;
                if norm(&e) <= RESTORED {
                    return Some(trial);
                }
                let c = it.svd.solve(&e, 0.0, cutoff);
                trial.iter_mut().zip(&c).for_each(|(l, ci)| *l -= ci);
            }
            None
        };
        // Backtrack from α = 1 to the first restored trial with less energy;
        // from an accepted full step, expand α while the energy keeps falling
        // (the Gauss–Newton step ignores the curvature of the goal manifold
        // and can be much too short, e.g. on the Brockett lift).
        let mut best: Option<(Vec<f64>, f64)> = None;
        let mut alpha = 1.0;
        for _ in 0..MAX_HALVINGS {
            if let Some(t) = restored(alpha, &mut trials)
                && energy(&t) < e0
            {
                let e = energy(&t);
                best = Some((t, e));
                break;
            }
            alpha *= 0.5;
        }
        if alpha == 1.0 && best.is_some() {
            for _ in 0..MAX_EXPANSIONS {
                alpha *= 2.0;
                match restored(alpha, &mut trials) {
                    Some(t) if best.as_ref().is_some_and(|(_, eb)| energy(&t) < *eb) => {
                        let e = energy(&t);
                        best = Some((t, e));
                    }
                    _ => break,
                }
            }
        }
        let accepted = best.and_then(|(t, _)| solver.evaluate(t).ok());
        match accepted {
            Some(t) => {
                let decrease = e0 - energy(&t.lambda);
                it = t;
                iterations += 1;
                if decrease < 1e-13 * e0 {
                    break;
                }
            }
            None => break,
        }
    }
    let it = merit_phase(
        solver,
        it,
        cutoff,
        MAX_TRIALS.saturating_sub(trials).max(MAX_TRIALS / 4),
    );
    let summary = EnergyRefinement {
        energy_before,
        energy_after: energy(&it.lambda),
        iterations,
        null_space_residual: null_residual(&it, cutoff),
        kept_original: false,
        method: RefinementMethod::FeasiblePath,
        kkt_residual: f64::NAN,
        reduced_hessian_pd: None,
        reduced_hessian_min_eigenvalue: None,
        multipliers: Vec::new(),
        message: "feasible-path refinement".into(),
        log: Vec::new(),
    };
    (it, summary)
}

/// Local SQP phase from the feasible-path result: Gauss–Newton SQP steps with
/// a backtracking line search on the exact penalty |λ|² + ρ‖e‖₁
/// (ρ = 4‖ν‖∞ + 1e-8, ν = (J⁺)ᵀλ) and a second-order correction of the full
/// step against the Maratos effect (Nocedal & Wright, §15.5). It converges
/// where the feasible path stalls (a nearly singular reduced Hessian, as on
/// the Brockett lift), and its result is kept only if, restored to the goal
/// manifold, it has less energy.
fn merit_phase<M: ControlAffine + ?Sized>(
    solver: &mut Solver<'_, M>,
    start: Iterate,
    cutoff: f64,
    budget: usize,
) -> Iterate {
    let mut it = start.clone();
    let mut trials = 0;
    for _ in 0..MAX_REFINE {
        if trials >= budget {
            break;
        }
        let jl: Vec<f64> = (&it.jacobian * nalgebra::DVector::from_column_slice(&it.lambda))
            .as_slice()
            .to_vec();
        let rhs: Vec<f64> = jl.iter().zip(&it.error).map(|(a, e)| a - e).collect();
        let target = it.svd.solve(&rhs, 0.0, cutoff);
        let d: Vec<f64> = target.iter().zip(&it.lambda).map(|(m, l)| m - l).collect();
        if norm(&d) <= 1e-12 * norm(&it.lambda).max(1.0) {
            break;
        }
        let nu = Svd::new(&it.jacobian.transpose()).solve(&it.lambda, 0.0, cutoff);
        let rho = 4.0 * nu.iter().fold(0.0_f64, |a, v| a.max(v.abs())) + 1e-8;
        let merit = |lambda: &[f64], e: &[f64]| {
            energy(lambda) + rho * e.iter().map(|v| v.abs()).sum::<f64>()
        };
        let m0 = merit(&it.lambda, &it.error);
        let mut alpha = 1.0;
        let mut accepted = None;
        for _ in 0..MAX_HALVINGS {
            let trial: Vec<f64> = it
                .lambda
                .iter()
                .zip(&d)
                .map(|(l, s)| l + alpha * s)
                .collect();
            trials += 2;
            if let Ok((_, e)) = solver.state_error_at(&trial) {
                if merit(&trial, &e) < m0 {
                    accepted = Some(trial);
                    break;
                }
                if alpha == 1.0 {
                    let c = it.svd.solve(&e, 0.0, cutoff);
                    let soc: Vec<f64> = trial.iter().zip(&c).map(|(l, ci)| l - ci).collect();
                    if let Ok((_, e2)) = solver.state_error_at(&soc)
                        && merit(&soc, &e2) < m0
                    {
                        accepted = Some(soc);
                        break;
                    }
                }
            }
            alpha *= 0.5;
        }
        match accepted.and_then(|t| solver.evaluate(t).ok()) {
            Some(t) => it = t,
            None => break,
        }
    }
    // Restore to the manifold with chord steps, then keep the better one.
    let mut lambda = it.lambda.clone();
    for _ in 0..=MAX_RESTORE {
        let Ok((_, e)) = solver.state_error_at(&lambda) else {
            return start;
        };
        if norm(&e) <= RESTORED {
            return match solver.evaluate(lambda) {
                Ok(t) if energy(&t.lambda) < energy(&start.lambda) => t,
                _ => start,
            };
        }
        let c = it.svd.solve(&e, 0.0, cutoff);
        lambda.iter_mut().zip(&c).for_each(|(l, ci)| *l -= ci);
    }
    start
}
