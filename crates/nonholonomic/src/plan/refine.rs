//! Refinement of a solution toward minimum control energy on the goal manifold.
//!
//! The pseudoinverse iteration stops at the first λ with K(λ) = q_d, which is
//! not the minimum of |λ|² on {K = q_d}. Each refinement step solves the
//! linearised problem min |μ|² s.t. K(λ) + J(μ − λ) = q_d, i.e.
//! μ = J⁺(Jλ − e) (a Gauss–Newton SQP step; its fixed points satisfy
//! λ = Jᵀν, the first-order condition of minimum energy), with a backtracking
//! line search on the exact penalty |λ|² + ρ‖e‖₁, ρ = 4‖ν‖∞ + 1e-8.

use super::EnergyRefinement;
use super::newton::{Iterate, Solver, Svd, norm};
use crate::system::ControlAffine;

const MAX_REFINE: usize = 300;
const MAX_HALVINGS: usize = 30;

fn null_residual(it: &Iterate, cutoff: f64) -> f64 {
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
    let energy = |it: &Iterate| it.lambda.iter().map(|l| l * l).sum::<f64>();
    let energy_before = energy(&start);
    let mut it = start;
    let mut iterations = 0;
    while iterations < MAX_REFINE {
        let jl: Vec<f64> = (&it.jacobian * nalgebra::DVector::from_column_slice(&it.lambda))
            .as_slice()
            .to_vec();
        let rhs: Vec<f64> = jl.iter().zip(&it.error).map(|(a, e)| a - e).collect();
        let target = it.svd.solve(&rhs, 0.0, cutoff);
        let d: Vec<f64> = target.iter().zip(&it.lambda).map(|(m, l)| m - l).collect();
        if norm(&d) <= 1e-12 * norm(&it.lambda).max(1.0) {
            break;
        }
        // Multipliers ν = (J⁺)ᵀ λ, for the penalty weight.
        let nu = Svd::new(&it.jacobian.transpose()).solve(&it.lambda, 0.0, cutoff);
        let rho = 4.0 * nu.iter().fold(0.0_f64, |a, v| a.max(v.abs())) + 1e-8;
        let merit = |t: &Iterate| energy(t) + rho * t.error.iter().map(|v| v.abs()).sum::<f64>();
        let m0 = merit(&it);
        let mut alpha = 1.0;
        let mut accepted = None;
        for _ in 0..MAX_HALVINGS {
            let trial: Vec<f64> = it
                .lambda
                .iter()
                .zip(&d)
                .map(|(l, s)| l + alpha * s)
                .collect();
            if let Ok(t) = solver.evaluate(trial)
                && merit(&t) < m0
            {
                accepted = Some(t);
                break;
            }
            alpha *= 0.5;
        }
        match accepted {
            Some(t) => it = t,
            None => break,
        }
        iterations += 1;
    }
    let summary = EnergyRefinement {
        energy_before,
        energy_after: energy(&it),
        iterations,
        null_space_residual: null_residual(&it, cutoff),
    };
    (it, summary)
}
