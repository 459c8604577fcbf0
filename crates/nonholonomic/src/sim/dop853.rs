//! An allocation-free Dormand–Prince 8(5,3) integrator with Hairer's step-size
//! control (the DOP853 code of Hairer, Nørsett & Wanner), with its order-7
//! dense output (`contd8`) for states between steps.
//!
//! Why our own and not a crate: `ode_solvers` 0.6.2 (the light-weight choice)
//! has c₁₂ = 0 in its DOP853 tableau, so every non-autonomous problem is
//! integrated wrongly (y' = t gives y(1) ≈ 2e27; see
//! `tests::non_autonomous_polynomial_is_exact`); its steps also allocate a
//! dozen vectors each. This kernel works in place on slices with scratch
//! buffers allocated once per integrator.

use super::IntegratorOptions;
use super::dop853_tableau::{A, B, BHH, C, DENSE_A, DENSE_C, DENSE_D, E};

/// The nonzero entries (j, aₛⱼ) of each row of A, built at compile time.
pub(super) const NONZERO: [&[(usize, f64)]; 11] = {
    const fn count(s: usize) -> usize {
        let (mut j, mut k) = (0, 0);
        while j < 11 {
            if A[s][j] != 0.0 {
                k += 1;
            }
            j += 1;
        }
        k
    }
    const fn row<const K: usize>(s: usize) -> [(usize, f64); K] {
        let mut out = [(0, 0.0); K];
        let (mut j, mut k) = (0, 0);
        while j < 11 {
            if A[s][j] != 0.0 {
                out[k] = (j, A[s][j]);
                k += 1;
            }
            j += 1;
        }
        out
    }
    const R0: [(usize, f64); count(0)] = row(0);
    const R1: [(usize, f64); count(1)] = row(1);
    const R2: [(usize, f64); count(2)] = row(2);
    const R3: [(usize, f64); count(3)] = row(3);
    const R4: [(usize, f64); count(4)] = row(4);
    const R5: [(usize, f64); count(5)] = row(5);
    const R6: [(usize, f64); count(6)] = row(6);
    const R7: [(usize, f64); count(7)] = row(7);
    const R8: [(usize, f64); count(8)] = row(8);
    const R9: [(usize, f64); count(9)] = row(9);
    const R10: [(usize, f64); count(10)] = row(10);
    [&R0, &R1, &R2, &R3, &R4, &R5, &R6, &R7, &R8, &R9, &R10]
};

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

/// What an evaluation of the right-hand side is for, as
/// [`Dop853::integrate_tagged`] reports it: enough for a caller that records
/// the linearization at every stage of the accepted steps (the discrete
/// adjoint of [`crate::plan::JacobianMethod::Adjoint`]) to tell them from
/// the evaluations it must ignore.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Call {
    /// f(t₀, y₀) at the start of the integration: stage 1 of the first step.
    Start,
    /// The initial step-size guess's trial evaluation (not part of any step).
    Trial,
    /// Stage s (1 ≤ s ≤ 11, 0-based: k_{s+1}) of the step being attempted;
    /// a rejected attempt's stages are overwritten by the next attempt's.
    Stage(usize),
    /// f(t + h, y₁) after the step of size `h` was accepted: that step is
    /// final, and this evaluation is stage 1 of the next step (FSAL).
    Accepted(f64),
    /// An extra stage of the dense output (not part of the solution).
    Dense,
}

/// Scratch space of the integrator for states of one dimension.
#[derive(Debug, Clone)]
pub struct Dop853 {
    /// Stage derivatives k₁ … k₁₆, stored row after row (16 × dim; the
    /// last three only for dense output).
    k: Vec<f64>,
    /// Coefficients of the dense output of the last step (8 × dim).
    cont: Vec<f64>,
    ystage: Vec<f64>,
    ynew: Vec<f64>,
    inc: Vec<f64>,
    err5: Vec<f64>,
    dim: usize,
}

impl Dop853 {
    /// Integrator for states of dimension `dim`.
    pub fn new(dim: usize) -> Self {
        Self {
            k: vec![0.0; 16 * dim],
            cont: vec![0.0; 8 * dim],
            ystage: vec![0.0; dim],
            ynew: vec![0.0; dim],
            inc: vec![0.0; dim],
            err5: vec![0.0; dim],
            dim,
        }
    }

    /// Integrate y' = f(t, y) from `t0` to `t1` in place, with local error
    /// control |errᵢ| ≤ atol + rtol·|yᵢ| and at most `max_steps` steps.
    /// `f(t, y, dy)` writes y' into `dy`.
    pub fn integrate<F>(
        &mut self,
        f: F,
        t0: f64,
        t1: f64,
        y: &mut [f64],
        opts: &IntegratorOptions,
    ) -> Result<Stats, StepFailure>
    where
        F: FnMut(f64, &[f64], &mut [f64]),
    {
        self.integrate_observed(f, t0, t1, y, opts, |_, _| {})
    }

    /// [`Dop853::integrate`], calling `observe(t, y)` after every accepted
    /// step (the last one at `t1`): the integrator's own grid, at which
    /// path constraints are checked.
    pub fn integrate_observed<F, O>(
        &mut self,
        f: F,
        t0: f64,
        t1: f64,
        y: &mut [f64],
        opts: &IntegratorOptions,
        observe: O,
    ) -> Result<Stats, StepFailure>
    where
        F: FnMut(f64, &[f64], &mut [f64]),
        O: FnMut(f64, &[f64]),
    {
        self.integrate_dense(f, t0, t1, y, opts, &[], |_, _| {}, observe)
    }

    /// [`Dop853::integrate_observed`] that also reports the solution at the
    /// given `times` (ordered from t₀ to t₁, within that interval) without stopping
    /// there: `at(i, y(timesᵢ))` from the order-7 continuous extension of
    /// the step that contains timesᵢ (Hairer, Nørsett & Wanner, §II.6,
    /// DOP853's `contd8`; three extra stages on the steps that contain a
    /// time), the exact step end at t₁ and y₀ at t₀. The steps are those
    /// of [`Dop853::integrate`]: sampling does not change the solution.
    #[allow(clippy::too_many_arguments)]
    pub fn integrate_dense<F, O, S>(
        &mut self,
        mut f: F,
        t0: f64,
        t1: f64,
        y: &mut [f64],
        opts: &IntegratorOptions,
        times: &[f64],
        at: S,
        observe: O,
    ) -> Result<Stats, StepFailure>
    where
        F: FnMut(f64, &[f64], &mut [f64]),
        O: FnMut(f64, &[f64]),
        S: FnMut(usize, &[f64]),
    {
        self.integrate_tagged(
            |_, t, y, dy| f(t, y, dy),
            t0,
            t1,
            y,
            opts,
            times,
            at,
            observe,
        )
    }

    /// [`Dop853::integrate_dense`] with every evaluation tagged by what it
    /// is for ([`Call`]): `f(call, t, y, dy)`.
    #[allow(clippy::too_many_arguments)]
    pub fn integrate_tagged<F, O, S>(
        &mut self,
        mut f: F,
        t0: f64,
        t1: f64,
        y: &mut [f64],
        opts: &IntegratorOptions,
        times: &[f64],
        mut at: S,
        mut observe: O,
    ) -> Result<Stats, StepFailure>
    where
        F: FnMut(Call, f64, &[f64], &mut [f64]),
        O: FnMut(f64, &[f64]),
        S: FnMut(usize, &[f64]),
    {
        let IntegratorOptions {
            rtol,
            atol,
            max_steps,
        } = *opts;
        let n = y.len();
        if n != self.dim {
            *self = Self::new(n);
        }
        let mut stats = Stats::default();
        let mut next = 0;
        let slack = 1e-14 * t0.abs().max(t1.abs()).max(1.0);
        while next < times.len() && (times[next] - t0).abs() <= slack {
            at(next, y);
            next += 1;
        }
        if t1 == t0 {
            for i in next..times.len() {
                at(i, y);
            }
            return Ok(stats);
        }
        let dir = (t1 - t0).signum();
        let h_max = (t1 - t0).abs();
        let mut t = t0;
        f(Call::Start, t, y, &mut self.k[..n]);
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
            // Stages 2..=12: yₛ = y + h Σⱼ aₛⱼ kⱼ over the nonzero aₛⱼ, two
            // stages per pass over the state (fewer loads and stores).
            for s in 1..12 {
                let (done, rest) = self.k.split_at_mut(s * n);
                let nz = NONZERO[s - 1];
                let (j0, a0) = nz[0];
                let k0 = &done[j0 * n..(j0 + 1) * n];
                for ((ys, yi), kv) in self.ystage.iter_mut().zip(y.iter()).zip(k0) {
                    *ys = yi + h * a0 * kv;
                }
                for pair in nz[1..].chunks(2) {
                    match *pair {
                        [(ja, aa), (jb, ab)] => {
                            let (ka, kb) =
                                (&done[ja * n..(ja + 1) * n], &done[jb * n..(jb + 1) * n]);
                            let (ha, hb) = (h * aa, h * ab);
                            for ((ys, va), vb) in self.ystage.iter_mut().zip(ka).zip(kb) {
                                *ys += ha * va + hb * vb;
                            }
                        }
                        [(ja, aa)] => {
                            let ka = &done[ja * n..(ja + 1) * n];
                            let ha = h * aa;
                            for (ys, va) in self.ystage.iter_mut().zip(ka) {
                                *ys += ha * va;
                            }
                        }
                        _ => {}
                    }
                }
                f(Call::Stage(s), t + C[s] * h, &self.ystage, &mut rest[..n]);
            }
            stats.evaluations += 11;
            // 8th-order increment Σ bⱼkⱼ and 5th-order error Σ eⱼkⱼ over the
            // stages 1, 6..=12 (b and e vanish on 2..=5), two stages per pass.
            {
                let k = &self.k;
                let (k1, k6) = (&k[..n], &k[5 * n..6 * n]);
                for (i, (iv, ev)) in self.inc.iter_mut().zip(self.err5.iter_mut()).enumerate() {
                    *iv = B[0] * k1[i] + B[5] * k6[i];
                    *ev = E[0] * k1[i] + E[5] * k6[i];
                }
                for j in [6usize, 8, 10] {
                    let (ka, kb) = (&k[j * n..(j + 1) * n], &k[(j + 1) * n..(j + 2) * n]);
                    let (ba, bb, ea, eb) = (B[j], B[j + 1], E[j], E[j + 1]);
                    for (((iv, ev), va), vb) in self
                        .inc
                        .iter_mut()
                        .zip(self.err5.iter_mut())
                        .zip(ka)
                        .zip(kb)
                    {
                        *iv += ba * va + bb * vb;
                        *ev += ea * va + eb * vb;
                    }
                }
            }
            let (mut err, mut err2) = (0.0, 0.0);
            let k1 = &self.k[..n];
            let k9 = &self.k[8 * n..9 * n];
            let k12 = &self.k[11 * n..12 * n];
            for i in 0..n {
                let inc = self.inc[i];
                let e3 = inc - BHH[0] * k1[i] - BHH[1] * k9[i] - BHH[2] * k12[i];
                self.ynew[i] = y[i] + h * inc;
                let sc = atol + rtol * y[i].abs().max(self.ynew[i].abs());
                let e5 = self.err5[i];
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
                // FSAL: k₁ of the next step is k₁₃ = f(t + h, y_new).
                f(
                    Call::Accepted(h),
                    t + h,
                    &self.ynew,
                    &mut self.k[12 * n..13 * n],
                );
                stats.evaluations += 1;
                let t_end = if last { t1 } else { t + h };
                let mut prepared = false;
                while next < times.len() && ((times[next] - t_end) * dir <= slack || last) {
                    if (times[next] - t_end) * dir >= -slack {
                        at(next, &self.ynew);
                    } else {
                        if !prepared {
                            self.prepare_dense(&mut f, t, h, y);
                            stats.evaluations += 3;
                            prepared = true;
                        }
                        self.interpolate((times[next] - t) / h);
                        at(next, &self.ystage);
                    }
                    next += 1;
                }
                self.k.copy_within(12 * n..13 * n, 0);
                y.copy_from_slice(&self.ynew);
                t += h;
                observe(if last { t1 } else { t }, y);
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

    /// The dense output of the accepted step from (t, y) of size h (y₁ in
    /// `ynew`, k₁₃ in row 12): the extra stages k₁₄ … k₁₆ and the
    /// coefficients r₁ … r₈ of
    /// y(t + θh) = r₁ + θ(r₂ + θ'(r₃ + θ(r₄ + θ'(r₅ + θ(r₆ + θ'(r₇ + θr₈)))))),
    /// θ' = 1 − θ (DOP853's `contd8`).
    fn prepare_dense<F>(&mut self, f: &mut F, t: f64, h: f64, y: &[f64])
    where
        F: FnMut(Call, f64, &[f64], &mut [f64]),
    {
        let n = self.dim;
        for (e, row) in DENSE_A.iter().enumerate() {
            let s = 13 + e;
            let (done, rest) = self.k.split_at_mut(s * n);
            self.ystage.copy_from_slice(y);
            for (j, a) in row.iter().enumerate().take(s) {
                if *a != 0.0 {
                    let ha = h * a;
                    for (ys, kv) in self.ystage.iter_mut().zip(&done[j * n..(j + 1) * n]) {
                        *ys += ha * kv;
                    }
                }
            }
            f(
                Call::Dense,
                t + DENSE_C[e] * h,
                &self.ystage,
                &mut rest[..n],
            );
        }
        let (k, cont) = (&self.k, &mut self.cont);
        for i in 0..n {
            let dy = self.ynew[i] - y[i];
            let bspl = h * k[i] - dy;
            cont[i] = y[i];
            cont[n + i] = dy;
            cont[2 * n + i] = bspl;
            cont[3 * n + i] = dy - h * k[12 * n + i] - bspl;
        }
        for (r, d) in DENSE_D.iter().enumerate() {
            let row = &mut cont[(4 + r) * n..(5 + r) * n];
            row.fill(0.0);
            for (j, dj) in d.iter().enumerate() {
                if *dj != 0.0 {
                    for (c, kv) in row.iter_mut().zip(&k[j * n..(j + 1) * n]) {
                        *c += dj * kv;
                    }
                }
            }
            for c in row.iter_mut() {
                *c *= h;
            }
        }
    }

    /// The dense output at t + θh into `ystage` (after `prepare_dense`).
    fn interpolate(&mut self, theta: f64) {
        let n = self.dim;
        let t1 = 1.0 - theta;
        let c = &self.cont;
        for (i, out) in self.ystage.iter_mut().enumerate() {
            let par =
                c[4 * n + i] + theta * (c[5 * n + i] + t1 * (c[6 * n + i] + theta * c[7 * n + i]));
            *out =
                c[i] + theta * (c[n + i] + t1 * (c[2 * n + i] + theta * (c[3 * n + i] + t1 * par)));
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
        F: FnMut(Call, f64, &[f64], &mut [f64]),
    {
        let n = y.len() as f64;
        let (mut dnf, mut dny) = (0.0, 0.0);
        let dim = y.len();
        for (yi, fi) in y.iter().zip(&self.k[..dim]) {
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
            *ys = y[i] + h * self.k[i];
        }
        let (k1, rest) = self.k.split_at_mut(dim);
        f(Call::Trial, t + h, &self.ystage, &mut rest[..dim]);
        let mut der2 = 0.0;
        for (i, yi) in y.iter().enumerate() {
            let sk = atol + rtol * yi.abs();
            let d = (rest[i] - k1[i]) / sk;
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

    fn opts(tol: f64, max_steps: u32) -> IntegratorOptions {
        IntegratorOptions {
            rtol: tol,
            atol: tol,
            max_steps,
        }
    }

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
        // The stepper skips stages 2..=5 in the weighted sums: b and e vanish there.
        assert!(B[1..5].iter().chain(&E[1..5]).all(|v| *v == 0.0));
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
            &opts(1e-12, 1000),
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
                &opts(1e-12, 100_000),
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
            &opts(1e-12, 100_000),
        )
        .expect("integrates");
        assert!((y[0] - 1.0).abs() < 1e-10 && y[1].abs() < 1e-10);
    }

    /// The chain yₖ' = (k + 1) yₖ₋₁ (y₀' = 1) has the solution yₖ = t^(k+1):
    /// polynomials of degree ≤ 7, which the order-7 dense output reproduces
    /// to rounding between steps (a wrong coefficient of the extra stages
    /// or of the interpolant breaks this).
    #[test]
    fn dense_output_is_exact_for_degree_7_solutions() {
        let f = |_t: f64, y: &[f64], dy: &mut [f64]| {
            dy[0] = 1.0;
            for k in 1..7 {
                dy[k] = (k + 1) as f64 * y[k - 1];
            }
        };
        let times: Vec<f64> = (0..=40).map(|i| 0.1 + 1.9 * i as f64 / 40.0).collect();
        let mut got = vec![Vec::new(); times.len()];
        let mut ig = Dop853::new(7);
        let mut y = [0.1, 0.01, 1e-3, 1e-4, 1e-5, 1e-6, 1e-7];
        let mut steps = 0;
        ig.integrate_dense(
            f,
            0.1,
            2.0,
            &mut y,
            &opts(1e-3, 10_000),
            &times,
            |i, v| got[i] = v.to_vec(),
            |_, _| steps += 1,
        )
        .expect("integrates");
        assert!(steps >= 3, "{steps} steps: too few to test between them");
        for (t, v) in times.iter().zip(&got) {
            for (k, vk) in v.iter().enumerate() {
                let exact = t.powi(k as i32 + 1);
                assert!(
                    (vk - exact).abs() <= 1e-12 * exact.max(1.0),
                    "t = {t}, y{k}: {vk} vs {exact}"
                );
            }
        }
    }

    /// Between steps of the oscillator the dense output is as accurate as
    /// the steps, and sampling leaves the steps (and the end point) as they
    /// were.
    #[test]
    fn dense_output_samples_without_changing_the_solution() {
        let f = |_t: f64, y: &[f64], dy: &mut [f64]| {
            dy[0] = y[1];
            dy[1] = -y[0];
        };
        let o = opts(1e-12, 100_000);
        let mut plain = [1.0, 0.0];
        Dop853::new(2)
            .integrate(f, 0.0, 10.0, &mut plain, &o)
            .expect("integrates");
        let times: Vec<f64> = (0..=500).map(|i| 10.0 * i as f64 / 500.0).collect();
        let mut worst: f64 = 0.0;
        let mut y = [1.0, 0.0];
        let mut seen = 0;
        Dop853::new(2)
            .integrate_dense(
                f,
                0.0,
                10.0,
                &mut y,
                &o,
                &times,
                |i, v| {
                    assert_eq!(i, seen);
                    seen += 1;
                    let t = times[i];
                    worst = worst
                        .max((v[0] - t.cos()).abs())
                        .max((v[1] + t.sin()).abs());
                },
                |_, _| {},
            )
            .expect("integrates");
        assert_eq!(seen, times.len());
        assert!(worst < 1e-10, "{worst:e}");
        assert_eq!(y, plain);
        // Backwards, too.
        let back: Vec<f64> = times.iter().rev().copied().collect();
        let mut worst_back: f64 = 0.0;
        Dop853::new(2)
            .integrate_dense(
                f,
                10.0,
                0.0,
                &mut y,
                &o,
                &back,
                |i, v| {
                    let t = back[i];
                    worst_back = worst_back.max((v[0] - t.cos()).abs());
                },
                |_, _| {},
            )
            .expect("integrates");
        assert!(worst_back < 1e-9, "{worst_back:e}");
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
            &opts(1e-10, 10_000),
        );
        assert!(r.is_err(), "{r:?} {y:?}");
    }
}
