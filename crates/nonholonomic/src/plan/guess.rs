//! The initial control λ⁰ (the flow (11) of seed 001 starts from it) and the
//! deterministic directions that perturb a singular start.
//!
//! The default guess projects on the basis the straight line uⱼ = Δqₖ/T in
//! each directly actuated coordinate plus a loop (design note
//! src-manipulator.md §6).

use super::{InitialGuess, Task};
use crate::error::{Result, check_vector};
use crate::param::Parametrization;
use crate::system::ControlAffine;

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
