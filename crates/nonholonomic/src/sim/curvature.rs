//! The curvature Σᵢ wᵢ∇²qᵢ(T) of the end-point map by the second-order
//! discrete adjoint of DOP853 (issue 12): the Hessian of the SQP's
//! Lagrangian at the cost of one forward-sensitivity integration and one
//! backward sweep, instead of integrating the n·p(p+1)/2 second-order
//! sensitivities ([`super::second_order`]).
//!
//! The forward pass integrates q and S = ∂q/∂λ exactly as the Jacobian's
//! integration does (same steps, same K and J bit for bit) and records, at
//! each of the 12 stages of every accepted step, the stage state Yₛ, its
//! sensitivity Zₛ = ∂Yₛ/∂λ (n × p), φ(tₛ) and u(tₛ). The gradient of
//! L = wᵀq(T) by the discrete adjoint ([`super::adjoint`]) is
//!
//! ```text
//! k̄ₛ = h (bₛ ȳ + Σ_{l>s} aₗₛ Ȳₗ),  Ȳₛ = Aₛᵀ k̄ₛ,  ȳ ← ȳ + Σₛ Ȳₛ,
//! ∂L/∂λ₍ⱼ,b₎ += (gⱼ(Yₛ)·k̄ₛ) φ_b(tₛ),                 ȳ(T) = w,
//! ```
//!
//! and its derivative along λ (the tangent-linear sweep, all p directions
//! at once: n × p matrices K̇ₛ, Ẏₛ, Ẏ with Ẏ(T) = 0) is
//!
//! ```text
//! K̇ₛ = h (bₛ Ẏ + Σ_{l>s} aₗₛ Ẏₗ),
//! Ẏₛ = Aₛᵀ K̇ₛ + Hₛ Zₛ + Mₛ Φᵤ(tₛ),       Hₛ = ∇²_q(k̄ₛ·v),  Mₛ = [∇_q(k̄ₛ·gⱼ)]ⱼ,
//! ∇²L₍ⱼ,b₎,· += φ_b(tₛ) (Gₛᵀ K̇ₛ + Mₛᵀ Zₛ)ⱼ,·,
//! ```
//!
//! with v = f + G u (affine in u, so no ∂²/∂u² term) and Hₛ, Mₛ from
//! hyper-dual passes at (Yₛ, uₛ). The result is the exact Hessian of the
//! integrator's own end point (steps held fixed): the derivative of the
//! same discrete map whose J the planner uses, symmetric up to rounding.

use nalgebra::{DMatrix, DMatrixView};

use super::adjoint::{STAGES, stage_readers};
use super::augmented::{Augmented, Mode};
use super::dop853::{Call, Dop853};
use super::dop853_tableau::B;
use super::second_order::FieldDerivatives;
use super::{IntegratorOptions, check_times, sampled_segments, step_error, validate};
use crate::error::{Error, Result, check_finite};
use crate::param::Parametrization;
use crate::system::ControlAffine;

/// q(T), J = ∂q(T)/∂λ and the stage record from which
/// [`RecordedFlow::curvature`] sweeps Σᵢ wᵢ∇²qᵢ(T).
#[derive(Debug, Clone)]
pub struct RecordedFlow {
    /// q(T).
    pub state: Vec<f64>,
    /// ∂q(T)/∂λ (n × p).
    pub jacobian: DMatrix<f64>,
    n: usize,
    m: usize,
    pb: usize,
    /// Per accepted step, [`STAGES`] records of (Yₛ, Zₛ row-major, φ(tₛ),
    /// u(tₛ)); the open (unaccepted) step's records at the end.
    steps: Vec<f64>,
    sizes: Vec<f64>,
    /// The sample stops of [`recorded_flow_at`], in the order of its times.
    pub stops: Vec<Stop>,
}

/// The flow at a sample time: q(tₖ), ∂q(tₖ)/∂λ and how many accepted steps
/// lie before tₖ (the integration stops there exactly).
#[derive(Debug, Clone)]
pub struct Stop {
    /// q(tₖ).
    pub state: Vec<f64>,
    /// ∂q(tₖ)/∂λ (n × p).
    pub jacobian: DMatrix<f64>,
    steps: usize,
}

impl RecordedFlow {
    fn record(&self) -> usize {
        let p = self.m * self.pb;
        self.n + self.n * p + self.pb + self.m
    }

    /// Σᵢ wᵢ∇²qᵢ(T) (p × p, symmetrized) by the backward sweep of the
    /// module docs; `sys` must be the system the flow was recorded for.
    pub fn curvature<M: ControlAffine + ?Sized>(&self, sys: &M, w: &[f64]) -> DMatrix<f64> {
        self.curvature_with(sys, w, &[])
    }

    /// ∇²(wᵀq(T) + Σₖ vₖᵀq(tₖ)) for weights `at_stops[k]` = vₖ on the
    /// stops (fewer than the stops: the others weigh nothing): the sweep's
    /// adjoint ȳ jumps by vₖ where it crosses tₖ.
    pub fn curvature_with<M: ControlAffine + ?Sized>(
        &self,
        sys: &M,
        w: &[f64],
        at_stops: &[Vec<f64>],
    ) -> DMatrix<f64> {
        let (n, m, pb) = (self.n, self.m, self.pb);
        // Jumps by the number of steps before them (q(0) does not depend
        // on λ: a stop at the start weighs nothing).
        let jumps: Vec<(usize, &[f64])> = self
            .stops
            .iter()
            .zip(at_stops)
            .filter(|(st, _)| st.steps > 0)
            .map(|(st, v)| (st.steps, v.as_slice()))
            .collect();
        let p = m * pb;
        let record = self.record();
        let readers = stage_readers();
        let mut fd = FieldDerivatives::new(sys);
        let mut ybar = w.to_vec();
        let mut ydot = vec![0.0; n * p];
        let mut stage_bar = vec![0.0; STAGES * n];
        let mut stage_dot = vec![0.0; STAGES * n * p];
        let mut kbar = vec![0.0; n];
        let mut kdot = vec![0.0; n * p];
        let mut hk = vec![0.0; n * n];
        let mut mk = vec![0.0; n * m];
        let mut x = vec![0.0; m * p];
        // φ(tₛ) and Xₛ of every stage, summed by one product at the end.
        let used = self.sizes.len() * STAGES * record;
        let stages = self.sizes.len() * STAGES;
        let mut phis = Vec::with_capacity(stages * pb);
        let mut xs = Vec::with_capacity(stages * m * p);
        for (index, (step, &h)) in self.steps[..used]
            .chunks_exact(STAGES * record)
            .zip(&self.sizes)
            .enumerate()
            .rev()
        {
            for (_, v) in jumps.iter().filter(|(k, _)| *k == index + 1) {
                ybar.iter_mut().zip(v.iter()).for_each(|(y, d)| *y += d);
            }
            for s in (0..STAGES).rev() {
                let data = &step[s * record..(s + 1) * record];
                let (y, rest) = data.split_at(n);
                let (z, rest) = rest.split_at(n * p);
                let (phi, u) = rest.split_at(pb);
                fd.eval(y, u);
                // k̄ₛ and K̇ₛ.
                let hb = h * B[s];
                kbar.iter_mut().zip(&ybar).for_each(|(k, v)| *k = hb * v);
                kdot.iter_mut().zip(&ydot).for_each(|(k, v)| *k = hb * v);
                for &(l, al) in &readers[s] {
                    let ha = h * al;
                    let yl = &stage_bar[l * n..(l + 1) * n];
                    kbar.iter_mut().zip(yl).for_each(|(k, v)| *k += ha * v);
                    let dl = &stage_dot[l * n * p..(l + 1) * n * p];
                    kdot.iter_mut().zip(dl).for_each(|(k, v)| *k += ha * v);
                }
                // Hₛ = Σᵢ k̄ᵢ∇²vᵢ and Mₛ[k][j] = Σᵢ k̄ᵢ ∂Gᵢⱼ/∂qₖ (only the
                // coordinates the fields read).
                hk.iter_mut().for_each(|v| *v = 0.0);
                mk.iter_mut().for_each(|v| *v = 0.0);
                for (i, &ki) in kbar.iter().enumerate() {
                    if ki == 0.0 {
                        continue;
                    }
                    for &k in &fd.dep {
                        for &l in &fd.dep {
                            hk[k * n + l] += ki * fd.t2[(i * n + k) * n + l];
                        }
                        for j in 0..m {
                            mk[k * m + j] += ki * fd.dg[(i * m + j) * n + k];
                        }
                    }
                }
                // Ȳₛ = Aₛᵀk̄ₛ; Ẏₛ = AₛᵀK̇ₛ + HₛZₛ + MₛΦᵤ.
                let ys = &mut stage_bar[s * n..(s + 1) * n];
                let yd = &mut stage_dot[s * n * p..(s + 1) * n * p];
                ys.iter_mut().for_each(|v| *v = 0.0);
                yd.iter_mut().for_each(|v| *v = 0.0);
                // (A's nonzero columns are the coordinates the fields read.)
                for i in 0..n {
                    let (ki, krow) = (kbar[i], &kdot[i * p..(i + 1) * p]);
                    for &k in &fd.dep {
                        let aik = fd.a[i * n + k];
                        if aik != 0.0 {
                            ys[k] += aik * ki;
                            let row = &mut yd[k * p..(k + 1) * p];
                            row.iter_mut().zip(krow).for_each(|(r, v)| *r += aik * v);
                        }
                    }
                }
                for &k in &fd.dep {
                    let row = &mut yd[k * p..(k + 1) * p];
                    for &l in &fd.dep {
                        let c = hk[k * n + l];
                        if c != 0.0 {
                            let zl = &z[l * p..(l + 1) * p];
                            row.iter_mut().zip(zl).for_each(|(r, v)| *r += c * v);
                        }
                    }
                    for j in 0..m {
                        let c = mk[k * m + j];
                        if c != 0.0 {
                            let block = &mut row[j * pb..(j + 1) * pb];
                            block.iter_mut().zip(phi).for_each(|(r, f)| *r += c * f);
                        }
                    }
                }
                // X = GₛᵀK̇ₛ + MₛᵀZₛ (m × p); ∇²L rows (j, b) += φ_b Xⱼ.
                x.iter_mut().for_each(|v| *v = 0.0);
                for i in 0..n {
                    let krow = &kdot[i * p..(i + 1) * p];
                    for j in 0..m {
                        let gij = fd.g[i * m + j];
                        if gij != 0.0 {
                            let xj = &mut x[j * p..(j + 1) * p];
                            xj.iter_mut().zip(krow).for_each(|(r, v)| *r += gij * v);
                        }
                    }
                }
                for &k in &fd.dep {
                    let zk = &z[k * p..(k + 1) * p];
                    for j in 0..m {
                        let c = mk[k * m + j];
                        if c != 0.0 {
                            let xj = &mut x[j * p..(j + 1) * p];
                            xj.iter_mut().zip(zk).for_each(|(r, v)| *r += c * v);
                        }
                    }
                }
                phis.extend_from_slice(phi);
                xs.extend_from_slice(&x);
            }
            for s in 0..STAGES {
                let sb = &stage_bar[s * n..(s + 1) * n];
                ybar.iter_mut().zip(sb).for_each(|(v, d)| *v += d);
                let sd = &stage_dot[s * n * p..(s + 1) * n * p];
                ydot.iter_mut().zip(sd).for_each(|(v, d)| *v += d);
            }
        }
        // Σₛ Xₛᵀ φ(tₛ)ᵀ: entry (j·p + c, b) is ∇²L at row (j, b), column c.
        let sum = DMatrixView::from_slice(&xs, m * p, stages)
            * DMatrixView::from_slice(&phis, pb, stages).transpose();
        let hess = DMatrix::from_fn(p, p, |r, c| sum[((r / pb) * p + c, r % pb)]);
        (&hess + hess.transpose()) * 0.5
    }
}

/// Accepted steps the record has room for before it first grows.
const INITIAL_STEPS: usize = 24;

/// q(T) and J by the forward sensitivities (the integration of
/// [`super::flow`] in [`Mode::Sensitivity`]; without sample `times` step
/// for step the same), recording the stages for the backward sweeps of
/// [`RecordedFlow::curvature`]. The integration stops exactly at the
/// `times` (non-decreasing, within [0, T]), where it keeps the flow
/// ([`RecordedFlow::stops`], in order) for the weights of
/// [`RecordedFlow::curvature_with`]. `Ok(None)` when the record would
/// exceed `limit` entries: use the second-order sensitivities then.
pub fn recorded_flow_at<M: ControlAffine + ?Sized>(
    sys: &M,
    param: &Parametrization,
    lambda: &[f64],
    q0: &[f64],
    times: &[f64],
    opts: &IntegratorOptions,
    limit: usize,
) -> Result<Option<RecordedFlow>> {
    validate(sys, param, lambda, q0)?;
    let t_end = param.horizon();
    check_times(times, t_end)?;
    let (n, m, pb) = (sys.nx(), sys.nu(), param.basis().len());
    let p = m * pb;
    let aug = Augmented::new(sys, param, lambda, Mode::Sensitivity);
    let mut out = RecordedFlow {
        state: Vec::new(),
        jacobian: DMatrix::zeros(n, p),
        n,
        m,
        pb,
        steps: Vec::new(),
        sizes: Vec::new(),
        stops: Vec::with_capacity(times.len()),
    };
    let record = out.record();
    // Room for the steps of a typical plan's integration up front (SRC at
    // 2 harmonics: 8–20 steps), then the record grows by appending: a
    // record grown by `resize` from empty was zero-filled and copied by its
    // reallocations, 4.7 % of a minimum-energy plan on the integrator (T05).
    out.steps
        .reserve((INITIAL_STEPS * STAGES * record).min(limit));
    let mut overflow = false;
    let mut y = aug.initial(q0);
    let mut ig = Dop853::new(y.len());
    let tol = 1e-12 * t_end;
    let stop = |y: &[f64], steps: usize| Stop {
        state: y[..n].to_vec(),
        jacobian: DMatrix::from_row_slice(n, p, &y[n..n + n * p]),
        steps,
    };
    for (t0, t1, local) in sampled_segments(param, times) {
        aug.set_window(t0, t1);
        let mut a = t0;
        let ends = local
            .iter()
            .map(|&b| (b, true))
            .chain(std::iter::once((t1, false)));
        for (b, sample) in ends {
            if b > a + tol {
                ig.integrate_tagged(
                    |call, t, y, dy| {
                        aug.rhs(t, y, dy);
                        let s = match call {
                            Call::Start => 0,
                            Call::Stage(s) => s,
                            Call::Accepted(h) => {
                                if (out.sizes.len() + 2) * STAGES * record > limit {
                                    overflow = true;
                                } else {
                                    out.sizes.push(h);
                                }
                                0
                            }
                            Call::Trial | Call::Dense => return,
                        };
                        // Stage s of the open step (a rejected step's
                        // stages are written again from stage 1).
                        let at = (out.sizes.len() * STAGES + s) * record;
                        out.steps.truncate(at);
                        out.steps.extend_from_slice(y);
                        out.steps.resize(at + record, 0.0);
                        let (phi, u) = out.steps[at + n + n * p..].split_at_mut(pb);
                        aug.last_control(phi, u);
                    },
                    a,
                    b,
                    &mut y,
                    opts,
                    &[],
                    |_, _| {},
                    |_, _| {},
                )
                .map_err(|e| step_error(e, opts))?;
                if overflow {
                    return Ok(None);
                }
                a = b;
            }
            if sample {
                out.stops.push(stop(&y, out.sizes.len()));
            }
        }
    }
    check_finite("integrated state", &y).map_err(|_| Error::Integration {
        t: param.horizon(),
        reason: "the state became non-finite".into(),
    })?;
    out.state = y[..n].to_vec();
    out.jacobian = DMatrix::from_row_slice(n, p, &y[n..n + n * p]);
    Ok(Some(out))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::param::BasisSpec;
    use crate::sim::{Mode, flow, second_order};

    /// A drift system whose fields are curved in two coordinates and whose
    /// inputs enter through state-dependent columns.
    struct Curved;
    impl ControlAffine for Curved {
        fn nx(&self) -> usize {
            3
        }
        fn nu(&self) -> usize {
            2
        }
        fn fields<S: crate::system::Scalar>(&self, q: &[S], f: &mut [S], g: &mut [S]) {
            f[0] = q[1] * q[1] * S::from(0.3);
            f[1] = S::from(0.0);
            f[2] = q[0].sin() * S::from(0.1);
            g[0] = q[2].cos();
            g[1] = q[0] * S::from(0.2);
            g[2] = q[2].sin();
            g[3] = S::from(0.0);
            g[4] = S::from(0.0);
            g[5] = S::from(1.0) + q[1] * q[0] * S::from(0.1);
        }
    }

    fn check(spec: BasisSpec) {
        let param = Parametrization::new(spec.build(2.0).expect("basis"), 2);
        let p = param.n_params();
        let lambda: Vec<f64> = (0..p).map(|i| 0.6 * ((i as f64) * 1.7).cos()).collect();
        let q0 = [0.1, -0.2, 0.3];
        let opts = IntegratorOptions {
            rtol: 1e-12,
            atol: 1e-12,
            ..IntegratorOptions::default()
        };
        let rec = recorded_flow_at(&Curved, &param, &lambda, &q0, &[], &opts, usize::MAX)
            .expect("integrates")
            .expect("recorded");
        // K and J are those of the plain forward sensitivities, bit for bit.
        let fwd = flow(&Curved, &param, &lambda, &q0, Mode::Sensitivity, &opts).expect("flow");
        assert_eq!(rec.state, fwd.state);
        assert_eq!(Some(&rec.jacobian), fwd.jacobian.as_ref());
        // The curvature against the second-order forward sensitivities.
        let w = [0.7, -1.3, 2.1];
        let so = second_order(&Curved, &param, &lambda, &q0, &opts).expect("second order");
        let reference = so.contract(&w);
        let hess = rec.curvature(&Curved, &w);
        let scale = reference.abs().max();
        let diff = (&hess - &reference).abs().max();
        assert!(scale > 1e-2, "a curvature to compare: {scale}");
        assert!(
            diff < 1e-8 * scale,
            "{diff:e} of {scale}\n{hess}\n{reference}"
        );
    }

    #[test]
    fn the_adjoint_curvature_matches_the_second_order_sensitivities() {
        check(BasisSpec::Fourier { harmonics: 2 });
    }

    #[test]
    fn the_adjoint_curvature_runs_through_the_segments_of_a_piecewise_basis() {
        check(BasisSpec::PiecewiseLinear { segments: 4 });
    }

    /// Weights on the states at sample times (inside segments, on a
    /// breakpoint, at 0, at T, repeated) make the adjoint jump there: the
    /// curvature equals the sum of the second-order flows' contractions.
    #[test]
    fn stop_weights_match_the_second_order_flows_at_the_samples() {
        use crate::sim::second_order_at;
        for spec in [
            BasisSpec::Fourier { harmonics: 2 },
            BasisSpec::PiecewiseLinear { segments: 4 },
        ] {
            let param = Parametrization::new(spec.build(2.0).expect("basis"), 2);
            let p = param.n_params();
            let lambda: Vec<f64> = (0..p).map(|i| 0.5 * ((i as f64) * 0.9).sin()).collect();
            let q0 = [0.2, 0.1, -0.3];
            let opts = IntegratorOptions {
                rtol: 1e-12,
                atol: 1e-12,
                ..IntegratorOptions::default()
            };
            let times = [0.0, 0.37, 0.5, 0.5, 1.21, 2.0];
            let rec = recorded_flow_at(&Curved, &param, &lambda, &q0, &times, &opts, usize::MAX)
                .expect("integrates")
                .expect("recorded");
            let flows =
                second_order_at(&Curved, &param, &lambda, &q0, &times, &opts).expect("flows");
            assert_eq!(rec.stops.len(), times.len());
            for (st, f) in rec.stops.iter().zip(&flows) {
                let ds = st
                    .state
                    .iter()
                    .zip(&f.state)
                    .map(|(a, b)| (a - b).abs())
                    .fold(0.0, f64::max);
                assert!(ds < 1e-10, "state {ds:e}");
                assert!((&st.jacobian - &f.jacobian).abs().max() < 1e-9);
            }
            let w = [0.4, 1.1, -0.6];
            let v: Vec<Vec<f64>> = (0..times.len())
                .map(|k| (0..3).map(|i| ((k * 3 + i) as f64 * 0.7).cos()).collect())
                .collect();
            let mut reference = flows[times.len()].contract(&w);
            for (f, vk) in flows.iter().zip(&v) {
                reference += f.contract(vk);
            }
            let hess = rec.curvature_with(&Curved, &w, &v);
            let scale = reference.abs().max();
            let diff = (&hess - &reference).abs().max();
            assert!(diff < 1e-8 * scale, "{spec:?}: {diff:e} of {scale}");
        }
    }

    /// A record beyond its limit is reported (`None`), not truncated.
    #[test]
    fn an_oversized_record_is_refused() {
        let param = Parametrization::new(
            BasisSpec::Fourier { harmonics: 1 }
                .build(1.0)
                .expect("basis"),
            2,
        );
        let lambda = vec![0.3; param.n_params()];
        let opts = IntegratorOptions::default();
        let run = |limit| {
            recorded_flow_at(&Curved, &param, &lambda, &[0.0; 3], &[], &opts, limit)
                .expect("integrates")
        };
        assert!(run(100).is_none());
        assert!(run(usize::MAX).is_some());
    }
}
