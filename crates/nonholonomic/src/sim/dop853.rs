//! An allocation-free Dormand–Prince 8(5,3) integrator with Hairer's step-size
//! control (the DOP853 code of Hairer, Nørsett & Wanner, without dense output).
//!
//! Why our own and not a crate: `ode_solvers` 0.6.2 (the light-weight choice)
//! has c₁₂ = 0 in its DOP853 tableau, so every non-autonomous problem is
//! integrated wrongly (y' = t gives y(1) ≈ 2e27; see
//! `tests::non_autonomous_polynomial_is_exact`); its steps also allocate a
//! dozen vectors each. This kernel works in place on slices with scratch
//! buffers allocated once per integrator.

use super::dop853_tableau::{A, B, BHH, C, E};

/// Step-size controller constants of DOP853.
const SAFE: f64 = 0.9;
const FAC1: f64 = 0.333;
const FAC2: f64 = 6.0;
const EXPO1: f64 = 1.0 / 8.0;

/// Why an integration stopped early.
#[derive(Debug, Clone, PartialEq)]
pub enum StepFailure {
    /// More than the allowed number of steps.
    TooManySteps {
        /// Time reached.
        t: f64,
    },
    /// The step size fell below the rounding level of t.
    StepSizeUnderflow {
        /// Time reached.
        t: f64,
    },
    /// The state became NaN or infinite.
    NonFinite {
        /// Time reached.
        t: f64,
    },
}

/// Counters of one integration.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Stats {
    /// Right-hand-side evaluations.
    pub evaluations: u64,
    /// Accepted steps.
    pub accepted: u64,
    /// Rejected steps.
    pub rejected: u64,
}

/// Scratch space of the integrator for states of one dimension.
#[derive(Debug, Clone)]
pub struct Dop853 {
    k: Vec<Vec<f64>>,
    ystage: Vec<f64>,
    ynew: Vec<f64>,
}

impl Dop853 {
    /// Integrator for states of dimension `dim`.
    pub fn new(dim: usize) -> Self {
        Self {
            k: vec![vec![0.0; dim]; 13],
            ystage: vec![0.0; dim],
            ynew: vec![0.0; dim],
        }
    }

    /// Integrate y' = f(t, y) from `t0` to `t1` in place, with local error
    /// control |errᵢ| ≤ atol + rtol·|yᵢ|. `f(t, y, dy)` writes y' into `dy`.
    pub fn integrate<F>(
        &mut self,
        mut f: F,
        t0: f64,
        t1: f64,
        y: &mut [f64],
        rtol: f64,
        atol: f64,
        max_steps: u32,
    ) -> Result<Stats, StepFailure>
    where
        F: FnMut(f64, &[f64], &mut [f64]),
    {
        let n = y.len();
        let mut stats = Stats::default();
        if t1 == t0 {
            return Ok(stats);
        }
        let dir = (t1 - t0).signum();
        let h_max = (t1 - t0).abs();
        let mut t = t0;
        f(t, y, &mut self.k[0]);
        stats.evaluations += 1;
        let mut h = self.initial_step(&mut f, t, y, dir, h_max, rtol, atol);
        stats.evaluations += 1;
        let mut reject = false;
        let mut last = false;
        loop {
            if stats.accepted + stats.rejected >= u64::from(max_steps) {
                return Err(StepFailure::TooManySteps { t });
            }
            if 0.1 * h.abs() <= f64::EPSILON * t.abs() {
                return Err(StepFailure::StepSizeUnderflow { t });
            }
            if (t + 1.01 * h - t1) * dir > 0.0 {
                h = t1 - t;
                last = true;
            }
            // Stages 2..=12.
            for s in 1..12 {
                let row = &A[s - 1];
                for i in 0..n {
                    let mut acc = 0.0;
                    for (j, a) in row.iter().enumerate().take(s) {
                        if *a != 0.0 {
                            acc += a * self.k[j][i];
                        }
                    }
                    self.ystage[i] = y[i] + h * acc;
                }
                f(t + C[s] * h, &self.ystage, &mut self.k[s]);
            }
            stats.evaluations += 11;
            // 8th-order solution and the two error estimates.
            let (mut err, mut err2) = (0.0, 0.0);
            for i in 0..n {
                let mut inc = 0.0;
                let mut e5 = 0.0;
                for j in 0..12 {
                    let kj = self.k[j][i];
                    inc += B[j] * kj;
                    e5 += E[j] * kj;
                }
                let e3 =
                    inc - BHH[0] * self.k[0][i] - BHH[1] * self.k[8][i] - BHH[2] * self.k[11][i];
                self.ynew[i] = y[i] + h * inc;
                let sc = atol + rtol * y[i].abs().max(self.ynew[i].abs());
                err += (e5 / sc) * (e5 / sc);
                err2 += (e3 / sc) * (e3 / sc);
            }
            let mut deno = err + 0.01 * err2;
            if deno <= 0.0 {
                deno = 1.0;
            }
            let err = h.abs() * err * (1.0 / (deno * n as f64)).sqrt();
            if !err.is_finite() {
                return Err(StepFailure::NonFinite { t });
            }
            let fac11 = err.powf(EXPO1);
            let fac = (fac11 / SAFE).clamp(1.0 / FAC2, 1.0 / FAC1);
            let mut h_new = h / fac;
            if err <= 1.0 {
                stats.accepted += 1;
                // FSAL: k₁ of the next step is f(t + h, y_new).
                f(t + h, &self.ynew, &mut self.k[12]);
                stats.evaluations += 1;
                self.k.swap(0, 12);
                y.copy_from_slice(&self.ynew);
                t += h;
                if last {
                    return Ok(stats);
                }
                if h_new.abs() > h_max {
                    h_new = dir * h_max;
                }
                if reject {
                    h_new = dir * h_new.abs().min(h.abs());
                }
                reject = false;
            } else {
                h_new = h / (1.0 / FAC1).min(fac11 / SAFE);
                reject = true;
                last = false;
                if stats.accepted >= 1 {
                    stats.rejected += 1;
                }
            }
            h = h_new;
        }
    }

    /// Hairer's initial step guess (DOP853 `hinit`), with k[0] = f(t, y).
    #[allow(clippy::too_many_arguments)]
    fn initial_step<F>(
        &mut self,
        f: &mut F,
        t: f64,
        y: &[f64],
        dir: f64,
        h_max: f64,
        rtol: f64,
        atol: f64,
    ) -> f64
    where
        F: FnMut(f64, &[f64], &mut [f64]),
    {
        let n = y.len() as f64;
        let (mut dnf, mut dny) = (0.0, 0.0);
        for (yi, fi) in y.iter().zip(&self.k[0]) {
            let sk = atol + rtol * yi.abs();
            dnf += (fi / sk) * (fi / sk);
            dny += (yi / sk) * (yi / sk);
        }
        let mut h = if dnf <= 1e-10 || dny <= 1e-10 {
            1e-6
        } else {
            (dny / dnf).sqrt() * 0.01
        };
        h = h.min(h_max) * dir;
        for (i, ys) in self.ystage.iter_mut().enumerate() {
            *ys = y[i] + h * self.k[0][i];
        }
        f(t + h, &self.ystage, &mut self.k[1]);
        let mut der2 = 0.0;
        for (i, yi) in y.iter().enumerate() {
            let sk = atol + rtol * yi.abs();
            let d = (self.k[1][i] - self.k[0][i]) / sk;
            der2 += d * d;
        }
        let der2 = der2.sqrt() / h.abs();
        let der12 = der2.max((dnf / n).sqrt().max(dnf.sqrt() / n.sqrt()));
        let h1 = if der12 <= 1e-15 {
            1e-6_f64.max(h.abs() * 1e-3)
        } else {
            (0.01 / der12).powf(1.0 / 8.0)
        };
        dir * (100.0 * h.abs()).min(h1).min(h_max)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tableau_is_consistent() {
        for (s, row) in A.iter().enumerate() {
            let sum: f64 = row.iter().sum();
            assert!(
                (sum - C[s + 1]).abs() < 1e-13,
                "row {}: {sum} vs c = {}",
                s + 2,
                C[s + 1]
            );
        }
        assert!((B.iter().sum::<f64>() - 1.0).abs() < 1e-14);
        // The 8th-order weights integrate tᵏ exactly for k ≤ 7: Σ bᵢ cᵢᵏ = 1/(k+1).
        for k in 0..8 {
            let s: f64 = B.iter().zip(C).map(|(b, c)| b * c.powi(k)).sum();
            assert!((s - 1.0 / f64::from(k + 1)).abs() < 1e-12, "k = {k}: {s}");
        }
    }

    #[test]
    fn non_autonomous_polynomial_is_exact() {
        let mut ig = Dop853::new(1);
        let mut y = [0.0];
        ig.integrate(
            |t, _y, dy| dy[0] = 8.0 * t.powi(7),
            0.0,
            1.0,
            &mut y,
            1e-12,
            1e-12,
            1000,
        )
        .expect("integrates");
        assert!((y[0] - 1.0).abs() < 1e-13, "{}", y[0]);
    }

    #[test]
    fn harmonic_oscillator_to_tolerance() {
        let mut ig = Dop853::new(2);
        let mut y = [1.0, 0.0];
        let st = ig
            .integrate(
                |_t, y, dy| {
                    dy[0] = y[1];
                    dy[1] = -y[0];
                },
                0.0,
                10.0,
                &mut y,
                1e-12,
                1e-12,
                100_000,
            )
            .expect("integrates");
        assert!((y[0] - 10f64.cos()).abs() < 1e-10 && (y[1] + 10f64.sin()).abs() < 1e-10);
        assert!(st.accepted < 200, "{st:?}");
        // Backwards in time returns to the start.
        ig.integrate(
            |_t, y, dy| {
                dy[0] = y[1];
                dy[1] = -y[0];
            },
            10.0,
            0.0,
            &mut y,
            1e-12,
            1e-12,
            100_000,
        )
        .expect("integrates");
        assert!((y[0] - 1.0).abs() < 1e-10 && y[1].abs() < 1e-10);
    }

    #[test]
    fn blow_up_is_reported_not_panicking() {
        let mut ig = Dop853::new(1);
        let mut y = [1.0];
        let r = ig.integrate(
            |_t, y, dy| dy[0] = y[0] * y[0],
            0.0,
            2.0,
            &mut y,
            1e-10,
            1e-10,
            10_000,
        );
        assert!(r.is_err(), "{r:?} {y:?}");
    }
}
