//! The output Jacobian C·∂q(T)/∂λ by the discrete adjoint of DOP853: one
//! forward integration of the state that records the linearization of every
//! stage of its accepted steps, then one backward sweep through those steps
//! with the k rows of C (issue 12: the Chaplygin planner's goal has k = 8 or
//! 11 outputs against 51 coefficients, so carrying k adjoint rows is cheaper
//! than carrying 51 sensitivity columns).
//!
//! An explicit Runge–Kutta step y₁ = y₀ + h Σₛ bₛ kₛ, kₛ = F(tₛ, Yₛ),
//! Yₛ = y₀ + h Σⱼ aₛⱼ kⱼ has, for a row vector ȳ₁ = ∂L/∂y₁, the adjoint
//! (Hairer, Nørsett & Wanner; Sandu, "On the properties of Runge–Kutta
//! discrete adjoints", 2006)
//!
//! k̄ₛ = h (bₛ ȳ₁ + Σ_{l>s} aₗₛ Ȳₗ),  Ȳₛ = k̄ₛ Aₛ,  ȳ₀ = ȳ₁ + Σₛ Ȳₛ,
//!
//! with Aₛ = ∂(f + Gu)/∂q at stage s, and the control's part of ∂L/∂λ is
//! Σₛ k̄ₛ Gₛ ∂u/∂λ(tₛ) (block j of ∂u/∂λ is φ(tₛ)ᵀ on input j). Swept from
//! ȳ(T) = C over the steps in reverse, Σ gives C·∂K_h/∂λ exactly: the
//! derivative of the integrator's own end point K_h (steps held fixed), the
//! same matrix the forward sensitivities integrated on these steps give.

use nalgebra::DMatrix;

use super::augmented::{Augmented, Mode};
use super::dop853::{Call, Dop853, NONZERO};
use super::dop853_tableau::B;
use super::{IntegratorOptions, segment_grid, step_error, validate};
use crate::error::{Error, Result, check_finite};
use crate::param::Parametrization;
use crate::system::ControlAffine;

/// Stages of a DOP853 step that enter its solution.
pub(super) const STAGES: usize = 12;

/// For each stage s the later stages l that read kₛ, with aₗₛ: the sum
/// Σ_{l>s} aₗₛ Ȳₗ of the adjoint sweeps.
pub(super) fn stage_readers() -> Vec<Vec<(usize, f64)>> {
    (0..STAGES)
        .map(|s| {
            (1..STAGES)
                .filter_map(|l| {
                    NONZERO[l - 1]
                        .iter()
                        .find(|(j, _)| *j == s)
                        .map(|&(_, a)| (l, a))
                })
                .collect()
        })
        .collect()
}

/// Largest recording, in f64 entries (64 MiB): beyond it the caller is told
/// to use the forward sensitivities instead.
pub(crate) const MAX_RECORDING: usize = 8 << 20;

/// An end point with the Jacobian of an output of it.
#[derive(Debug, Clone)]
pub(crate) struct OutputSensitivity {
    /// q(T).
    pub state: Vec<f64>,
    /// C·∂q(T)/∂λ (k × m·p), C = `rows(q(T))`.
    pub jacobian: DMatrix<f64>,
}

/// The recording of the forward pass: per accepted step its size h and, for
/// each of its [`STAGES`] stages, φ(tₛ), the columns of Aₛ of the
/// coordinates the fields read (n × nd, row-major: the other columns of A
/// are zero) and Gₛ (n × m, row-major). The step being attempted is an open region of
/// [`STAGES`] records at the end of `steps`, written in place by the
/// evaluations (a rejected attempt's stages are overwritten by the next
/// attempt's); its slot 0 is stage 1 (the start, or the last accepted
/// step's FSAL evaluation).
struct Recording {
    record: usize,
    pb: usize,
    n: usize,
    m: usize,
    /// The coordinates the fields read (A's recorded columns).
    dependent: Vec<usize>,
    steps: Vec<f64>,
    sizes: Vec<f64>,
    /// Most entries of `steps`.
    limit: usize,
    overflow: bool,
}

impl Recording {
    fn new(n: usize, m: usize, pb: usize, dependent: Vec<usize>, limit: usize) -> Self {
        let record = pb + n * dependent.len() + n * m;
        let mut steps = Vec::with_capacity(64 * STAGES * record);
        steps.resize(STAGES * record, 0.0);
        Self {
            record,
            pb,
            n,
            m,
            dependent,
            steps,
            sizes: Vec::new(),
            limit,
            overflow: false,
        }
    }

    /// The (φ, A, G) buffers of stage s of the open step.
    fn slot(&mut self, s: usize) -> (&mut [f64], &mut [f64], &mut [f64]) {
        let (r, pb, na) = (self.record, self.pb, self.n * self.dependent.len());
        let open = self.sizes.len() * STAGES * r;
        let (phi, rest) = self.steps[open + s * r..open + (s + 1) * r].split_at_mut(pb);
        let (a, g) = rest.split_at_mut(na);
        (phi, a, g)
    }

    /// Close the open step (accepted, of size h) and open the next one.
    fn accept(&mut self, h: f64) {
        let size = STAGES * self.record;
        if self.steps.len() + size > self.limit {
            // Keep recording into the same region (the result is dropped).
            self.overflow = true;
            return;
        }
        self.sizes.push(h);
        self.steps.resize(self.steps.len() + size, 0.0);
    }
}

/// q(T) and C·∂q(T)/∂λ, C = `rows(q(T))` (k × n; `None`: the identity), by
/// the discrete adjoint (module docs). `Ok(None)` when the recording would
/// exceed `limit` entries ([`MAX_RECORDING`] for the planners: very many
/// steps): use the forward sensitivities then. The steps are those of a
/// state-only integration at `opts`.
pub(crate) fn output_sensitivity<M, R>(
    sys: &M,
    param: &Parametrization,
    lambda: &[f64],
    q0: &[f64],
    opts: &IntegratorOptions,
    rows: R,
    limit: usize,
) -> Result<Option<OutputSensitivity>>
where
    M: ControlAffine + ?Sized,
    R: FnOnce(&[f64]) -> Option<DMatrix<f64>>,
{
    validate(sys, param, lambda, q0)?;
    let (n, m, pb) = (sys.nx(), sys.nu(), param.basis().len());
    let aug = Augmented::new(sys, param, lambda, Mode::State);
    let mut rec = Recording::new(n, m, pb, aug.dependent().to_vec(), limit);
    // The state, and z' = φ(t): the sensitivities' source term G·φ is not
    // seen by the state's error control (at rest under a zero control the
    // state is constant and DOP853 would cross the horizon in one step), so
    // the basis' integrals ride along in it and the steps resolve the
    // control's frequencies as the forward sensitivities' do.
    let mut y = q0.to_vec();
    y.resize(n + pb, 0.0);
    let mut ig = Dop853::new(n + pb);
    for w in segment_grid(param).windows(2) {
        aug.set_window(w[0], w[1]);
        ig.integrate_tagged(
            |call, t, y, dy| {
                let (q, (dq, dz)) = (&y[..n], dy.split_at_mut(n));
                match call {
                    Call::Start | Call::Stage(_) | Call::Accepted(_) => {
                        let s = match call {
                            Call::Stage(s) => s,
                            Call::Accepted(h) => {
                                rec.accept(h);
                                0
                            }
                            _ => 0,
                        };
                        let (phi, a, g) = rec.slot(s);
                        aug.rhs_linearized(t, q, dq, phi, a, g);
                        dz.copy_from_slice(phi);
                    }
                    Call::Trial | Call::Dense => {
                        aug.rhs(t, q, dq);
                        aug.basis_at(t, dz);
                    }
                }
            },
            w[0],
            w[1],
            &mut y,
            opts,
            &[],
            |_, _| {},
            |_, _| {},
        )
        .map_err(|e| step_error(e, opts))?;
        if rec.overflow {
            return Ok(None);
        }
    }
    y.truncate(n);
    check_finite("integrated state", &y).map_err(|_| Error::Integration {
        t: param.horizon(),
        reason: "the state became non-finite".into(),
    })?;
    let c = rows(&y).unwrap_or_else(|| DMatrix::identity(n, n));
    let jacobian = sweep(&rec, &c);
    Ok(Some(OutputSensitivity { state: y, jacobian }))
}

/// The backward sweep of the module docs from ȳ(T) = C through the
/// recorded steps: C·∂K_h/∂λ (k × m·pb).
///
/// The adjoints are k × n row-major, i.e. their transposes n × k
/// column-major, so that Ȳₛᵀ = Aₛᵀ k̄ₛᵀ (on the read coordinates) and
/// (k̄ₛGₛ)ᵀ = Gₛᵀ k̄ₛᵀ are plain matrix products of column-major views of
/// the recorded row-major Aₛ, Gₛ.
fn sweep(rec: &Recording, c: &DMatrix<f64>) -> DMatrix<f64> {
    use nalgebra::{DMatrixView, DMatrixViewMut};
    let (n, m, pb, record) = (rec.n, rec.m, rec.pb, rec.record);
    let dep = &rec.dependent;
    let nd = dep.len();
    let k = c.nrows();
    let kn = k * n;
    let mut ybar = c.transpose().as_slice().to_vec();
    // Ȳₛᵀ (n × k): only the rows of the coordinates the fields read are
    // ever nonzero; they are computed into `yd` (nd × k) and scattered.
    let mut stage_bar = vec![0.0; STAGES * kn];
    let mut yd = DMatrix::<f64>::zeros(nd, k);
    let mut kbar = vec![0.0; kn];
    // wᵀ = Gₛᵀ k̄ₛᵀ (m × k) and the gradient's transpose (m·pb × k).
    let mut w = DMatrix::<f64>::zeros(m, k);
    let mut grad_t = DMatrix::<f64>::zeros(m * pb, k);
    let readers = stage_readers();
    for (step, &h) in rec
        .steps
        .chunks_exact(STAGES * record)
        .zip(&rec.sizes)
        .rev()
    {
        for s in (0..STAGES).rev() {
            let data = &step[s * record..(s + 1) * record];
            let (phi, rest) = data.split_at(pb);
            let (a, g) = rest.split_at(n * nd);
            // k̄ₛ = h (bₛ ȳ₁ + Σ_{l>s} aₗₛ Ȳₗ)
            let hb = h * B[s];
            for (kb, yb) in kbar.iter_mut().zip(&ybar) {
                *kb = hb * yb;
            }
            for &(l, al) in &readers[s] {
                let ha = h * al;
                for (kb, yl) in kbar.iter_mut().zip(&stage_bar[l * kn..(l + 1) * kn]) {
                    *kb += ha * yl;
                }
            }
            let kt = DMatrixView::from_slice(&kbar, n, k);
            // Ȳₛᵀ = Aₛᵀ k̄ₛᵀ on the read coordinates (the recorded n × nd
            // row-major Aₛ is Aₛᵀ column-major), scattered to their rows.
            yd.gemm(1.0, &DMatrixView::from_slice(a, nd, n), &kt, 0.0);
            let mut ys = DMatrixViewMut::from_slice(&mut stage_bar[s * kn..(s + 1) * kn], n, k);
            for (r, &kd) in dep.iter().enumerate() {
                ys.row_mut(kd).copy_from(&yd.row(r));
            }
            // The control's share: block j of the gradient gets
            // φ(tₛ) (k̄ₛGₛ)[:, j]ᵀ.
            w.gemm(1.0, &DMatrixView::from_slice(g, m, n), &kt, 0.0);
            for j in 0..m {
                grad_t.rows_mut(j * pb, pb).ger(
                    1.0,
                    &nalgebra::DVectorView::from_slice(phi, pb),
                    &w.row(j).transpose(),
                    1.0,
                );
            }
        }
        for s in 0..STAGES {
            for (yb, v) in ybar.iter_mut().zip(&stage_bar[s * kn..(s + 1) * kn]) {
                *yb += v;
            }
        }
    }
    grad_t.transpose()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::param::BasisSpec;
    use crate::sim::{Mode, flow};

    /// x' = v cos θ, y' = v sin θ, θ' = ω with a drift term on x (so that
    /// A has a column the inputs do not explain).
    struct Unicycle;
    impl ControlAffine for Unicycle {
        fn nx(&self) -> usize {
            3
        }
        fn nu(&self) -> usize {
            2
        }
        fn fields<S: crate::system::Scalar>(&self, q: &[S], f: &mut [S], g: &mut [S]) {
            f[0] = q[1] * S::from(0.3);
            f[1] = S::from(0.0);
            f[2] = q[0].sin() * S::from(0.1);
            g[0] = q[2].cos();
            g[1] = S::from(0.0);
            g[2] = q[2].sin();
            g[3] = S::from(0.0);
            g[4] = S::from(0.0);
            g[5] = S::from(1.0);
        }
    }

    /// The unicycle after an odometer d' = v + xθ, a coordinate the fields
    /// never read (A's first column is zero and is not recorded, so the
    /// recorded columns are not the first ones).
    struct Odometer;
    impl ControlAffine for Odometer {
        fn nx(&self) -> usize {
            4
        }
        fn nu(&self) -> usize {
            2
        }
        fn fields<S: crate::system::Scalar>(&self, q: &[S], f: &mut [S], g: &mut [S]) {
            Unicycle.fields(&q[1..], &mut f[1..], &mut g[2..]);
            f[0] = q[1] * q[3];
            g[0] = S::from(1.0);
            g[1] = S::from(0.0);
        }
        fn depends_on(&self, i: usize) -> bool {
            i > 0
        }
    }

    fn check(spec: BasisSpec) {
        let c = DMatrix::from_row_slice(2, 3, &[1.0, -2.0, 0.5, 0.0, 1.0, 3.0]);
        check_on(&Unicycle, spec, &[0.1, -0.2, 0.3], c);
        let c = DMatrix::from_row_slice(2, 4, &[1.0, -2.0, 0.5, 0.7, 0.0, 1.0, 3.0, -1.1]);
        check_on(&Odometer, spec, &[0.05, 0.1, -0.2, 0.3], c);
    }

    fn check_on<M: ControlAffine>(sys: &M, spec: BasisSpec, q0: &[f64], c: DMatrix<f64>) {
        let param = Parametrization::new(spec.build(2.0).expect("basis"), 2);
        let p = param.n_params();
        let n = q0.len();
        let lambda: Vec<f64> = (0..p).map(|i| 0.7 * ((i as f64) * 1.3).sin()).collect();
        let opts = IntegratorOptions::default();
        let adj = output_sensitivity(
            sys,
            &param,
            &lambda,
            q0,
            &opts,
            |_| Some(c.clone()),
            MAX_RECORDING,
        )
        .expect("adjoint")
        .expect("recorded");
        let fwd = flow(sys, &param, &lambda, q0, Mode::Sensitivity, &opts).expect("flow");
        let state = flow(sys, &param, &lambda, q0, Mode::State, &opts).expect("flow");
        assert!((0..n).all(|i| (adj.state[i] - state.state[i]).abs() < 1e-11));
        let cj = &c * fwd.jacobian.expect("jacobian");
        let diff = (&adj.jacobian - &cj).abs().max();
        assert!(
            diff < 1e-9 * cj.abs().max(),
            "{diff:e}\n{}\n{cj}",
            adj.jacobian
        );
        // Against central differences of the end point (tight integration).
        let tight = IntegratorOptions {
            rtol: 1e-14,
            atol: 1e-14,
            ..opts
        };
        let h = 1e-6;
        for col in [0, p / 2, p - 1] {
            let mut l = lambda.clone();
            l[col] += h;
            let kp = flow(sys, &param, &l, q0, Mode::State, &tight).expect("flow");
            l[col] -= 2.0 * h;
            let km = flow(sys, &param, &l, q0, Mode::State, &tight).expect("flow");
            for r in 0..2 {
                let fd: f64 = (0..n)
                    .map(|i| c[(r, i)] * (kp.state[i] - km.state[i]) / (2.0 * h))
                    .sum();
                assert!(
                    (fd - adj.jacobian[(r, col)]).abs() < 1e-7,
                    "{fd} {}",
                    adj.jacobian[(r, col)]
                );
            }
        }
    }

    #[test]
    fn adjoint_output_jacobian_matches_forward_sensitivities_and_differences() {
        check(BasisSpec::Fourier { harmonics: 2 });
    }

    /// A recording beyond its limit is reported (`None`: the caller takes the
    /// forward sensitivities), not truncated.
    #[test]
    fn an_oversized_recording_is_refused() {
        let param = Parametrization::new(
            BasisSpec::Fourier { harmonics: 2 }
                .build(2.0)
                .expect("basis"),
            2,
        );
        let lambda = vec![0.3; param.n_params()];
        let opts = IntegratorOptions::default();
        let run = |limit| {
            output_sensitivity(
                &Unicycle,
                &param,
                &lambda,
                &[0.0; 3],
                &opts,
                |_| None,
                limit,
            )
            .expect("integrates")
        };
        // Stage records of 5 basis values, A (3 × 3) and G (3 × 2): 20 each.
        assert!(run(3 * STAGES * 20).is_none());
        let full = run(MAX_RECORDING).expect("recorded");
        assert_eq!(full.jacobian.shape(), (3, param.n_params()));
    }

    /// Several smooth segments: the adjoint runs through their joints.
    #[test]
    fn adjoint_runs_through_the_segments_of_a_piecewise_basis() {
        check(BasisSpec::PiecewiseLinear { segments: 4 });
    }
}
