//! The second-order minimum-energy planner (issue 12): a local solution of
//!
//! ```text
//! min |λ|²  s.t.  c(λ) = e(K(λ)) = 0        (c ∈ ℝᵏ, λ ∈ ℝᵖ)
//! ```
//!
//! (|λ|² = ∫|u|² dt for the orthonormal bases of seed 001's Galerkin form)
//! by sequential quadratic programming with the exact Lagrangian Hessian
//!
//! ```text
//! L(λ, μ) = |λ|² + μᵀc(λ),
//! W = 2I + Jₖᵀ(Σᵢ μᵢ∇²eᵢ)Jₖ + Σⱼ (Dₑᵀμ)ⱼ ∇²Kⱼ,
//! ```
//!
//! J = Dₑ Jₖ, Jₖ = ∂K/∂λ, Dₑ = ∂e/∂q, the curvature Σⱼ wⱼ∇²Kⱼ from the
//! quadrature map, the second-order discrete adjoint of the integrator
//! ([`crate::sim::curvature`]) or forward-over-forward sensitivities
//! ([`crate::sim::second_order`]), and ∇²eᵢ from
//! [`Goal::weighted_hessian`](super::Goal::weighted_hessian).
//!
//! Each iteration, from a QR factorization Jᵀ = [Y Z][R; 0]:
//! - μ = −R⁻¹Yᵀg (g = 2λ), the least-squares multiplier; the KKT residual
//!   is ‖g + Jᵀμ‖∞;
//! - the null-space step d = Y a + Z b with Rᵀa = −c and
//!   (ZᵀWZ + δI) b = −Zᵀ(g + WYa), where δ = 0 when the reduced Hessian
//!   ZᵀWZ is positive definite and otherwise the shift making its smallest
//!   eigenvalue max(|λ_min|, 1e-4·max(2, ‖ZᵀWZ‖)) (inertia correction: a
//!   mirrored spectrum), plus a minimum step along the eigenvector of a
//!   negative λ_min so that saddle points are left;
//! - a line search on the ℓ1 merit φ(λ) = |λ|² + ρ‖c(λ)‖₁ (ρ ≥ 1.1‖μ⁺‖∞,
//!   μ⁺ the QP multiplier) with the Armijo test φ(λ + αd) ≤ φ(λ) + ηαDφ,
//!   Dφ = gᵀd − ρ‖c‖₁, and one second-order correction
//!   d̂ = −Y R⁻ᵀ c(λ + d) of a rejected full step against the Maratos
//!   effect (Nocedal & Wright, §15.5 and §18.3).
//!
//! It stops when ‖g + Jᵀμ‖∞ ≤ 1e-10·max(1, ‖g‖∞) and ‖c‖ ≤ tol, and
//! certifies a strict local minimum when the unshifted ZᵀWZ is positive
//! definite there (second-order sufficient conditions). It starts from the
//! pseudoinverse iterate, which the Newton loop hands over once the goal
//! error is 1 % of the initial guess's (the merit function takes the rest
//! of the way to the goal), and converges quadratically near the solution
//! (4–17 iterations on the SRC tasks T01–T12).

use nalgebra::{DMatrix, DVector};

use super::linalg::{Svd, norm};
use super::solver::{Iterate, Solver};
use super::{DerivativeMethod, EndpointMethod, EnergyRefinement, RefinementMethod, SqpIteration};
use crate::sim::second_order_dim;
use crate::system::ControlAffine;

/// Largest number of SQP iterations.
const MAX_SQP: usize = 100;
/// Largest augmented state of the second-order sensitivities
/// n(1 + p + p(p+1)/2); beyond it the feasible-path method is used.
pub(super) const MAX_SECOND_ORDER_DIM: usize = 25_000;
/// Armijo constant of the merit line search.
const ARMIJO: f64 = 1e-4;
/// Step halvings of one line search.
const MAX_HALVINGS: usize = 30;
/// Relative size |λ_min| ≤ PD_TOL·max(2, ‖ZᵀWZ‖) of an eigenvalue of the
/// reduced Hessian treated as zero by the second-order test.
const PD_TOL: f64 = 1e-7;
/// Tightest integrator tolerance of the second-order sensitivities (the
/// Hessian), used near the solution.
pub(super) const HESSIAN_RTOL: f64 = 1e-6;
/// Loosest one, used far from it.
pub(super) const HESSIAN_RTOL_FAR: f64 = 1e-5;
/// Largest ratio of the Hessian's tolerance to K's at which one recorded
/// integration at K's tolerance gives both (DOP853's steps grow like
/// tol^(−1/8), so the sweep then covers at most 100^(1/8) ≈ 1.8× the stages
/// of a separate looser integration, which would cost about as much as the
/// sweep itself).
const SINGLE_PASS_RATIO: f64 = 100.0;
/// Step length below which an accepted step counts as short.
const SHORT_STEP: f64 = 1.0 / 64.0;
/// Consecutive short steps after which SQP hands over to the fallback.
const MAX_SHORT_STEPS: usize = 12;
/// Relative stationarity tolerance ‖g + Jᵀμ‖∞ ≤ KKT_TOL·max(1, ‖g‖∞).
const KKT_TOL: f64 = 1e-10;

fn energy(lambda: &[f64]) -> f64 {
    lambda.iter().map(|l| l * l).sum()
}

fn inf_norm(v: &[f64]) -> f64 {
    v.iter().fold(0.0_f64, |a, x| a.max(x.abs()))
}

/// The least-squares multiplier and the KKT residual at an iterate:
/// μ = argmin ‖2λ + Jᵀμ‖ (singular values below `cutoff`·σ_max dropped).
pub(super) fn kkt(it: &Iterate, cutoff: f64) -> (Vec<f64>, f64) {
    let g: Vec<f64> = it.lambda.iter().map(|l| 2.0 * l).collect();
    // μ = −(Jᵀ)⁺ 2λ by Householder QR of Jᵀ where it has full column rank
    // (as accurate as the SQP's own multiplier: nalgebra's SVD left 2e-9 on
    // the Brockett lift where QR gives 4e-13), else by the SVD with the
    // singular values below `cutoff`·σ_max dropped.
    let jt = it.jacobian.transpose();
    let by_qr = (jt.nrows() >= jt.ncols()).then(|| {
        let qr = jt.clone().qr();
        let r = qr.r();
        let d: Vec<f64> = (0..r.nrows()).map(|i| r[(i, i)].abs()).collect();
        let dmax = d.iter().copied().fold(0.0, f64::max);
        if dmax == 0.0 || d.iter().any(|v| *v <= cutoff * dmax) {
            return None;
        }
        let qtg = qr.q().transpose() * DVector::from_column_slice(&g);
        r.solve_upper_triangular(&qtg)
            .map(|m| m.iter().map(|v| -v).collect::<Vec<f64>>())
    });
    let mu: Vec<f64> = match by_qr.flatten() {
        Some(mu) => mu,
        None => {
            // μ = −(Jᵀ)⁺ 2λ = −2 U Σ⁻¹ Vᵀ λ.
            let svd_t = Svd::new(&jt);
            svd_t.solve(&g, 0.0, cutoff).iter().map(|v| -v).collect()
        }
    };
    let r =
        DVector::from_column_slice(&g) + it.jacobian.transpose() * DVector::from_column_slice(&mu);
    (mu, inf_norm(r.as_slice()))
}

/// A point of the SQP iteration with its first and second derivatives.
struct Point {
    /// The integrator's relative tolerance of K and J here.
    rtol: f64,
    /// The integrator's relative tolerance of the curvature data.
    hessian_rtol: f64,
    lambda: Vec<f64>,
    endpoint: Vec<f64>,
    c: Vec<f64>,
    /// J = Dₑ Jₖ (k × p).
    j: DMatrix<f64>,
    /// Jₖ = ∂K/∂λ (n × p).
    jk: DMatrix<f64>,
    /// Dₑ (k × n), `None` for the identity.
    de: Option<DMatrix<f64>>,
    hessians: Curvature,
}

/// Where a point's curvature Σᵢ wᵢ∇²Kᵢ comes from.
enum Curvature {
    /// Every ∇²Kᵢ, from the quadrature map or the forward second-order
    /// sensitivities.
    Hessians(crate::sim::SecondOrderFlow),
    /// The stage record of the forward sensitivities, swept backward for
    /// each weight vector (the second-order discrete adjoint).
    Recorded(crate::sim::curvature::RecordedFlow),
}

/// The factorization Jᵀ = [Y Z][R; 0].
struct NullSpace {
    y: DMatrix<f64>,
    z: DMatrix<f64>,
    r: DMatrix<f64>,
}

impl NullSpace {
    fn new(j: &DMatrix<f64>) -> Option<Self> {
        let (k, p) = j.shape();
        let qr = j.transpose().qr();
        let r = qr.r();
        let mut qt = DMatrix::identity(p, p);
        qr.q_tr_mul(&mut qt);
        let q = qt.transpose();
        let diag = r.diagonal();
        let rmax = diag.iter().fold(0.0_f64, |a, v| a.max(v.abs()));
        let rmin = diag.iter().fold(f64::INFINITY, |a, v| a.min(v.abs()));
        if !(rmax > 0.0 && rmin > 1e-12 * rmax) {
            return None;
        }
        Some(Self {
            y: q.columns(0, k).into_owned(),
            z: q.columns(k, p - k).into_owned(),
            r,
        })
    }
    /// a with Rᵀ a = v.
    fn solve_rt(&self, v: &DVector<f64>) -> Option<DVector<f64>> {
        self.r.transpose().solve_lower_triangular(v)
    }
    /// μ with R μ = v.
    fn solve_r(&self, v: &DVector<f64>) -> Option<DVector<f64>> {
        self.r.solve_upper_triangular(v)
    }
}

/// The result of a successful SQP run.
pub(super) struct SqpResult {
    pub it: Iterate,
    pub summary: EnergyRefinement,
}

impl<M: ControlAffine + ?Sized> Solver<'_, M> {
    /// c, J and the second-order data at λ, K and J at the map's current
    /// options.
    ///
    /// K and J decide feasibility and the KKT residual; the Hessians, from
    /// an integration at `hessian_rtol` (no tighter than K's), only steer
    /// the step: a relative error ε in W makes the local rate ε instead of
    /// quadratic. Where the two tolerances are within `SINGLE_PASS_RATIO`,
    /// one recorded forward-sensitivity integration at K's tolerance gives
    /// K, J and the curvature's record; otherwise the record comes from a
    /// second, looser integration, which costs less than sweeping the
    /// tighter one's stages.
    fn sqp_point(&mut self, lambda: Vec<f64>, hessian_rtol: f64) -> Result<Point, String> {
        let opts = *self.map.options();
        let hessian_rtol = hessian_rtol.max(opts.rtol);
        let (endpoint, jk, so) = if self.map.method() == EndpointMethod::Quadrature {
            // One quadrature pass gives K, J and the Hessians at full accuracy.
            let so = self
                .map
                .eval_second_order(&lambda)
                .map_err(|e| e.to_string())?;
            self.map.note_jacobian(DerivativeMethod::Quadrature);
            self.map.note_hessian(DerivativeMethod::Quadrature);
            (
                so.state.clone(),
                so.jacobian.clone(),
                Curvature::Hessians(so),
            )
        } else if let Some(rec) = (hessian_rtol <= SINGLE_PASS_RATIO * opts.rtol)
            .then(|| self.map.eval_recorded(&lambda))
            .transpose()
            .map_err(|e| e.to_string())?
            .flatten()
        {
            self.map.note_jacobian(DerivativeMethod::Forward);
            self.map.note_hessian(DerivativeMethod::Adjoint);
            (
                rec.state.clone(),
                rec.jacobian.clone(),
                Curvature::Recorded(rec),
            )
        } else {
            let (endpoint, jk) = self.map.eval_jacobian(&lambda).map_err(|e| e.to_string())?;
            self.map.note_jacobian(self.map.jacobian_method());
            let so = self.curvature_with_tolerance(&lambda, hessian_rtol)?;
            (endpoint, jk, so)
        };
        self.point(lambda, endpoint, jk, so, (opts.rtol, hessian_rtol))
    }

    /// The point at λ from its end point K, Jₖ and curvature data,
    /// integrated at `tolerances` = (K's and J's rtol, the curvature's).
    fn point(
        &self,
        lambda: Vec<f64>,
        endpoint: Vec<f64>,
        jk: DMatrix<f64>,
        hessians: Curvature,
        (rtol, hessian_rtol): (f64, f64),
    ) -> Result<Point, String> {
        let c = self.goal.error(&endpoint);
        if c.iter().any(|v| !v.is_finite()) {
            return Err("the end point is not finite".into());
        }
        let de = self.goal.jacobian(&endpoint);
        let j = match &de {
            Some(d) => d * &jk,
            None => jk.clone(),
        };
        Ok(Point {
            rtol,
            hessian_rtol,
            lambda,
            endpoint,
            c,
            j,
            jk,
            de,
            hessians,
        })
    }

    /// The curvature data at λ integrated at `rtol` (and the map's options
    /// otherwise).
    fn curvature_with_tolerance(&mut self, lambda: &[f64], rtol: f64) -> Result<Curvature, String> {
        let opts = *self.map.options();
        self.map.set_options(crate::sim::IntegratorOptions {
            rtol: opts.rtol.max(rtol),
            atol: opts.atol.max(rtol),
            ..opts
        });
        let so = self.curvature_at(lambda);
        self.map.set_options(opts);
        so
    }

    /// `pt` again at the full accuracy (where the inexact iteration looks
    /// converged or stops making progress): K and J integrated at the base
    /// tolerance; the curvature data kept where they were integrated at
    /// [`HESSIAN_RTOL`] already (the final certificate needs no more).
    fn sqp_point_at_base(&mut self, pt: Point) -> Result<Point, String> {
        let base = self.base_integrator();
        self.map.set_options(base);
        if pt.hessian_rtol > HESSIAN_RTOL {
            return self.sqp_point(pt.lambda, HESSIAN_RTOL);
        }
        let Point {
            lambda,
            hessians,
            hessian_rtol,
            ..
        } = pt;
        let (endpoint, jk) = self.map.eval_jacobian(&lambda).map_err(|e| e.to_string())?;
        self.map.note_jacobian(self.map.jacobian_method());
        self.point(lambda, endpoint, jk, hessians, (base.rtol, hessian_rtol))
    }

    /// The integrator's curvature data at λ (at the map's current options):
    /// the stage record of a forward-sensitivity integration for the
    /// second-order adjoint sweep, or (with `JacobianMethod::Forward`, or a
    /// record too large) the second-order forward sensitivities.
    fn curvature_at(&self, lambda: &[f64]) -> Result<Curvature, String> {
        if let Some(rec) = self.map.eval_recorded(lambda).map_err(|e| e.to_string())? {
            self.map.note_hessian(DerivativeMethod::Adjoint);
            return Ok(Curvature::Recorded(rec));
        }
        let (n, p) = (self.map.system().nx(), lambda.len());
        let dim = second_order_dim(n, p);
        if dim > MAX_SECOND_ORDER_DIM {
            return Err(format!(
                "the second-order sensitivities would have {dim} states (limit {MAX_SECOND_ORDER_DIM})"
            ));
        }
        self.map.note_hessian(DerivativeMethod::Forward);
        self.map
            .eval_second_order(lambda)
            .map(Curvature::Hessians)
            .map_err(|e| e.to_string())
    }

    /// Σᵢ μᵢ∇²cᵢ = Jₖᵀ(Σ μᵢ∇²eᵢ)Jₖ + Σⱼ (Dₑᵀμ)ⱼ ∇²Kⱼ.
    fn constraint_curvature(&self, pt: &Point, mu: &[f64]) -> DMatrix<f64> {
        let w: Vec<f64> = match &pt.de {
            Some(d) => (d.transpose() * DVector::from_column_slice(mu))
                .as_slice()
                .to_vec(),
            None => mu.to_vec(),
        };
        let mut h = match &pt.hessians {
            Curvature::Hessians(so) => so.contract(&w),
            Curvature::Recorded(rec) => rec.curvature(self.map.system(), &w),
        };
        if let Some(he) = self.goal.weighted_hessian(&pt.endpoint, mu) {
            h += pt.jk.transpose() * he * &pt.jk;
        }
        h
    }

    /// The error at a trial point (state-only integration), `None` on failure.
    fn trial_error(&self, lambda: &[f64]) -> Option<Vec<f64>> {
        self.state_error_at(lambda).ok().map(|(_, e)| e)
    }

    /// The SQP iteration from the feasible plan `start` (see the module
    /// docs). `Err` says why it could not be used or stopped; the caller then
    /// falls back to the feasible-path refinement.
    pub(super) fn minimum_energy_sqp(
        &mut self,
        start: &Iterate,
    ) -> Result<SqpResult, (String, Vec<SqpIteration>)> {
        let mut log = Vec::new();
        self.sqp_iterate(start, &mut log)
            .map_err(|reason| (reason, log))
    }

    fn sqp_iterate(
        &mut self,
        start: &Iterate,
        log: &mut Vec<SqpIteration>,
    ) -> Result<SqpResult, String> {
        let p = start.lambda.len();
        let k = start.error.len();
        if k >= p {
            return Err(format!(
                "{k} goal components and {p} parameters leave no freedom to minimise"
            ));
        }
        let tol = self.opts.tol;
        let energy_before = energy(&start.lambda);
        // Inexact SQP on the integrator and the collocation (whose grids
        // follow the tolerance): far from the solution K, J and the line
        // search's trials are computed at the working tolerance of the
        // Newton iteration (1e-4·r², r the larger of the relative KKT
        // residual and the goal error, clamped to [rtol, 1e-6]), where one
        // recorded integration gives K, J and the curvature together; a
        // point that looks converged, or where no step makes progress, is
        // evaluated again at the full accuracy before it is taken. (SRC
        // T01–T12 on the collocation: median 13.3 → 11.2 M instructions.)
        let base = self.base_integrator();
        let inexact = self.map.method() != EndpointMethod::Quadrature;
        self.map.set_options(if inexact {
            self.working_options(1.0)
        } else {
            base
        });
        let mut pt = self.sqp_point(start.lambda.clone(), HESSIAN_RTOL_FAR)?;
        let mut short_steps = 0usize;
        for iter in 0..=MAX_SQP {
            let ns = NullSpace::new(&pt.j).ok_or_else(|| {
                "the goal Jacobian lost rank (no constraint qualification)".to_string()
            })?;
            let g = DVector::from_iterator(p, pt.lambda.iter().map(|l| 2.0 * l));
            let c = DVector::from_column_slice(&pt.c);
            let mu = ns
                .solve_r(&(-(ns.y.transpose() * &g)))
                .ok_or("a singular triangular factor")?;
            let kkt_res = inf_norm((&g + pt.j.transpose() * &mu).as_slice());
            let cnorm = norm(&pt.c);
            let w = DMatrix::identity(p, p) * 2.0 + self.constraint_curvature(&pt, mu.as_slice());
            let w = (&w + w.transpose()) * 0.5;
            if w.iter().any(|v| !v.is_finite()) {
                return Err("the Lagrangian Hessian is not finite".into());
            }
            let hr = ns.z.transpose() * &w * &ns.z;
            let hr = (&hr + hr.transpose()) * 0.5;
            let eig = hr.clone().symmetric_eigen();
            let lmin = eig
                .eigenvalues
                .iter()
                .copied()
                .fold(f64::INFINITY, f64::min);
            let lmax = eig.eigenvalues.iter().fold(0.0_f64, |a, v| a.max(v.abs()));
            if !lmin.is_finite() {
                return Err("the reduced Hessian is not finite".into());
            }
            let converged = kkt_res <= KKT_TOL * inf_norm(g.as_slice()).max(1.0) && cnorm <= tol;
            if converged && pt.rtol > base.rtol {
                pt = self.sqp_point_at_base(pt)?;
                continue;
            }
            if converged || iter == MAX_SQP {
                if !converged {
                    return Err(format!(
                        "no KKT point within {MAX_SQP} iterations (KKT residual {kkt_res:.1e})"
                    ));
                }
                return Ok(self.sqp_result(
                    pt,
                    energy_before,
                    iter,
                    kkt_res,
                    (lmin, lmax),
                    mu,
                    std::mem::take(log),
                ));
            }
            // Null-space step with inertia correction.
            let scale = lmax.max(2.0);
            // Inertia correction: mirror a negative spectrum (the shifted
            // smallest eigenvalue is max(|λ_min|, 1e-4·scale)), so that a
            // direction of negative curvature gets a step of the size a
            // positive curvature of the same magnitude would give.
            let shift = if lmin > 1e-8 * scale {
                0.0
            } else {
                lmin.abs().max(1e-4 * scale) - lmin
            };
            let a = ns.solve_rt(&(-&c)).ok_or("a singular triangular factor")?;
            let dy = &ns.y * &a;
            let rhs = -(ns.z.transpose() * (&g + &w * &dy));
            let vt_rhs = eig.eigenvectors.transpose() * rhs;
            let scaled = DVector::from_iterator(
                vt_rhs.len(),
                vt_rhs
                    .iter()
                    .zip(eig.eigenvalues.iter())
                    .map(|(v, e)| v / (e + shift)),
            );
            let mut scaled = scaled;
            // Negative curvature: the component of b along the eigenvector of
            // λ_min is at least τ = 0.1·max(1, ‖λ‖)·|λ_min|/scale, so that the
            // iteration leaves a saddle point (where Zᵀg → 0) instead of
            // creeping away from it; its sign makes gᵀd no larger.
            if lmin < -1e-8 * scale {
                let imin = eig.eigenvalues.iter().enumerate().fold(0, |best, (i, v)| {
                    if *v < eig.eigenvalues[best] { i } else { best }
                });
                let tau = 0.1 * norm(&pt.lambda).max(1.0) * lmin.abs() / scale;
                if scaled[imin].abs() < tau {
                    let v = &ns.z * eig.eigenvectors.column(imin);
                    let sign = if scaled[imin] != 0.0 {
                        scaled[imin].signum()
                    } else if g.dot(&v) > 0.0 {
                        -1.0
                    } else {
                        1.0
                    };
                    scaled[imin] = sign * tau;
                }
            }
            let b = &eig.eigenvectors * scaled;
            let d = dy + &ns.z * b;
            let dnorm = d.norm();
            // The QP multiplier and the penalty parameter.
            let mu_qp = ns
                .solve_r(&(-(ns.y.transpose() * (&g + &w * &d))))
                .ok_or("a singular triangular factor")?;
            let c1: f64 = pt.c.iter().map(|v| v.abs()).sum();
            // ρ ≥ 1.1‖μ⁺‖∞ (exactness) and ρ ≥ (gᵀd + ½ max(dᵀWd, 0))/(0.9‖c‖₁),
            // which makes d a descent direction of the merit with a
            // predicted decrease (Nocedal & Wright, eq. (18.36)).
            let curv = d.dot(&(&w * &d)).max(0.0);
            let needed = if c1 > 0.0 {
                (g.dot(&d) + 0.5 * curv) / (0.9 * c1)
            } else {
                0.0
            };
            let rho = (1.1 * inf_norm(mu_qp.as_slice()) + 1e-8).max(needed);
            let e0 = energy(&pt.lambda);
            let merit0 = e0 + rho * c1;
            let slope = g.dot(&d) - rho * c1;
            // At the limit of the integration accuracy the step no longer
            // changes anything measurable: stop where the last point is.
            // Where no step makes progress: the current point, if it meets
            // the goal, else the reason.
            if pt.rtol > base.rtol && (dnorm <= 1e-13 * norm(&pt.lambda).max(1.0) || slope >= 0.0) {
                pt = self.sqp_point_at_base(pt)?;
                continue;
            }
            let stop_here = |pt: Point, log: &mut Vec<SqpIteration>, why: String| {
                if cnorm <= tol {
                    Ok(self.sqp_result(
                        pt,
                        energy_before,
                        iter,
                        kkt_res,
                        (lmin, lmax),
                        mu.clone(),
                        std::mem::take(log),
                    ))
                } else {
                    Err(why)
                }
            };
            if dnorm <= 1e-13 * norm(&pt.lambda).max(1.0) || slope >= 0.0 {
                return stop_here(
                    pt,
                    log,
                    format!(
                        "no descent direction at KKT residual {kkt_res:.1e}, error {cnorm:.1e}"
                    ),
                );
            }
            // The merit's noise: rounding of the energy and the end point's
            // integration error (≈ atol + rtol·|q(T)| per component) times ρ,
            // so that near the solution, where the predicted decrease falls
            // below what the integrator resolves, a Newton step is not
            // rejected for noise (T10 on the integrator had stopped at KKT
            // 2.6e-6 that way).
            let acc = self.map.options();
            let qmax = inf_norm(&pt.endpoint).max(1.0);
            let c_noise = pt.c.len() as f64 * (acc.atol + acc.rtol * qmax);
            let noise = 16.0 * f64::EPSILON * merit0 + rho * c_noise;
            let merit = |lambda: &[f64], e: &[f64]| {
                energy(lambda) + rho * e.iter().map(|v| v.abs()).sum::<f64>()
            };
            let at = |alpha: f64| -> Vec<f64> {
                pt.lambda
                    .iter()
                    .zip(d.iter())
                    .map(|(l, s)| l + alpha * s)
                    .collect()
            };
            // Backtracking on α; each rejected trial also gets a
            // second-order correction d̂ = −Y R⁻ᵀ c(λ + αd) (a chord step
            // back toward the goal manifold), tried against the same test.
            let mut accepted: Option<(Vec<f64>, f64, bool)> = None;
            let mut alpha = 1.0;
            for _ in 0..=MAX_HALVINGS {
                let trial = at(alpha);
                let bound = merit0 + ARMIJO * alpha * slope + noise;
                if let Some(e) = self.trial_error(&trial) {
                    if merit(&trial, &e) <= bound {
                        accepted = Some((trial, alpha, false));
                        break;
                    }
                    let ct = DVector::from_column_slice(&e);
                    if let Some(a2) = ns.solve_rt(&(-ct)) {
                        let corr = &ns.y * a2;
                        let soc: Vec<f64> =
                            trial.iter().zip(corr.iter()).map(|(l, s)| l + s).collect();
                        if let Some(e2) = self.trial_error(&soc)
                            && merit(&soc, &e2) <= bound
                        {
                            accepted = Some((soc, alpha, true));
                            break;
                        }
                    }
                }
                alpha *= 0.5;
            }
            if accepted.is_none() && pt.rtol > base.rtol {
                pt = self.sqp_point_at_base(pt)?;
                continue;
            }
            let Some((lambda, alpha, soc)) = accepted else {
                return stop_here(
                    pt,
                    log,
                    format!("the merit line search failed at KKT residual {kkt_res:.1e}"),
                );
            };
            // A line search that keeps cutting the step makes no progress
            // the fallback could not make faster (a strongly curved or nearly
            // degenerate goal manifold, e.g. the parallel-parking car).
            short_steps = if alpha < SHORT_STEP {
                short_steps + 1
            } else {
                0
            };
            if short_steps >= MAX_SHORT_STEPS {
                return Err(format!(
                    "{MAX_SHORT_STEPS} consecutive steps shorter than {SHORT_STEP} at KKT residual {kkt_res:.1e}"
                ));
            }
            let step_norm = norm(
                &lambda
                    .iter()
                    .zip(&pt.lambda)
                    .map(|(a, b)| a - b)
                    .collect::<Vec<_>>(),
            );
            log.push(SqpIteration {
                energy: e0,
                constraint_violation: cnorm,
                kkt_residual: kkt_res,
                reduced_hessian_min_eigenvalue: lmin,
                hessian_shift: shift,
                penalty: rho,
                step_norm,
                step_length: alpha,
                second_order_correction: soc,
            });
            // Inexact Hessians far from the solution: the tolerance follows
            // the relative KKT residual, 1e-3·r clamped to [HESSIAN_RTOL, HESSIAN_RTOL_FAR].
            let relative = kkt_res / inf_norm(g.as_slice()).max(1.0);
            let hessian_rtol = (1e-3 * relative).clamp(HESSIAN_RTOL, HESSIAN_RTOL_FAR);
            if inexact {
                self.map
                    .set_options(self.working_options(relative.max(cnorm)));
            }
            pt = self.sqp_point(lambda, hessian_rtol)?;
        }
        Err(format!("no KKT point within {MAX_SQP} iterations"))
    }

    #[allow(clippy::too_many_arguments)]
    fn sqp_result(
        &self,
        pt: Point,
        energy_before: f64,
        iterations: usize,
        kkt_residual: f64,
        (lmin, lmax): (f64, f64),
        mu: DVector<f64>,
        log: Vec<SqpIteration>,
    ) -> SqpResult {
        // Second-order test relative to the size of the reduced Hessian: an
        // eigenvalue within PD_TOL of zero is rounding, not curvature.
        let zero = PD_TOL * lmax.max(2.0);
        let pd = lmin > zero;
        let target = KKT_TOL * (2.0 * inf_norm(&pt.lambda)).max(1.0);
        let stopped = if kkt_residual > target {
            format!(
                "SQP: stopped where no step decreases the merit beyond the integration's \
                 accuracy, at KKT residual {kkt_residual:.1e} (target {target:.1e}); "
            )
        } else {
            String::new()
        };
        let message = if pd {
            format!(
                "SQP: strict local minimum (KKT residual {kkt_residual:.1e}, reduced Hessian \
                 positive definite, smallest eigenvalue {lmin:.3e})"
            )
        } else if lmin >= -zero {
            format!(
                "SQP: KKT point (residual {kkt_residual:.1e}) with a singular reduced Hessian \
                 (smallest eigenvalue {lmin:.1e}): the second-order test is inconclusive, e.g. a \
                 minimum that is not isolated (a family of optimal controls)"
            )
        } else {
            format!(
                "SQP: KKT point (residual {kkt_residual:.1e}) whose reduced Hessian has a \
                 negative eigenvalue ({lmin:.3e}): a saddle point, not a local minimum"
            )
        };
        let message = if stopped.is_empty() {
            message
        } else {
            format!("{stopped}{}", message.trim_start_matches("SQP: "))
        };
        let it = Iterate {
            lambda: pt.lambda.clone(),
            endpoint: pt.endpoint,
            svd: Svd::new(&pt.j),
            jacobian: pt.j,
            error: pt.c,
            rtol: self.map.options().rtol,
            verified: false,
            discrepancy: None,
        };
        let summary = EnergyRefinement {
            energy_before,
            energy_after: energy(&pt.lambda),
            iterations,
            null_space_residual: f64::NAN,
            kept_original: false,
            method: RefinementMethod::Sqp,
            kkt_residual,
            reduced_hessian_pd: Some(pd),
            reduced_hessian_min_eigenvalue: Some(lmin),
            multipliers: mu.as_slice().to_vec(),
            message,
            log,
        };
        SqpResult { it, summary }
    }
}
