//! The end-point map K(λ) = q(T; q₀, Φλ) and its exact Jacobian.

use nalgebra::DMatrix;

use crate::error::{Result, check_vector};
use crate::param::Parametrization;
use crate::sim::{self, IntegratorOptions, Mode};
use crate::system::ControlAffine;

/// The end-point map of a system from a fixed start under a parametrized
/// control: the object planners iterate on (seed 001, §3).
///
/// The Jacobian J = ∂K/∂λ is the forward sensitivity of the linear
/// approximation (5) integrated with the state, with A = ∂(f + Gu)/∂q by
/// forward-mode AD: exact up to the integration tolerance.
pub struct EndpointMap<'a, M: ?Sized> {
    sys: &'a M,
    param: &'a Parametrization,
    q0: Vec<f64>,
    opts: IntegratorOptions,
}

impl<'a, M: ControlAffine + ?Sized> EndpointMap<'a, M> {
    /// The end-point map of `sys` from `q0` under `param`.
    pub fn new(
        sys: &'a M,
        param: &'a Parametrization,
        q0: &[f64],
        opts: IntegratorOptions,
    ) -> Result<Self> {
        check_vector("start state", q0, sys.nx())?;
        Ok(Self {
            sys,
            param,
            q0: q0.to_vec(),
            opts,
        })
    }
    /// The system.
    pub fn system(&self) -> &'a M {
        self.sys
    }
    /// The parametrization.
    pub fn param(&self) -> &'a Parametrization {
        self.param
    }
    /// The start state.
    pub fn start(&self) -> &[f64] {
        &self.q0
    }
    /// The integrator options.
    pub fn options(&self) -> &IntegratorOptions {
        &self.opts
    }
    /// Replace the integrator options.
    pub fn set_options(&mut self, opts: IntegratorOptions) {
        self.opts = opts;
    }
    /// K(λ).
    pub fn eval(&self, lambda: &[f64]) -> Result<Vec<f64>> {
        sim::endpoint(self.sys, self.param, lambda, &self.q0, &self.opts)
    }
    /// K(λ) and J(λ) = ∂K/∂λ (n × m·p).
    pub fn eval_jacobian(&self, lambda: &[f64]) -> Result<(Vec<f64>, DMatrix<f64>)> {
        let f = sim::flow(
            self.sys,
            self.param,
            lambda,
            &self.q0,
            Mode::Sensitivity,
            &self.opts,
        )?;
        let j = f
            .jacobian
            .unwrap_or_else(|| DMatrix::zeros(self.sys.nx(), self.param.n_params()));
        Ok((f.state, j))
    }
    /// K(λ), J(λ) and the Hessians ∇²Kᵢ(λ) (p × p each) by forward-over-
    /// forward sensitivities ([`sim::second_order`]): what the SQP
    /// minimum-energy planner needs for its exact Lagrangian Hessian.
    pub fn eval_second_order(&self, lambda: &[f64]) -> Result<sim::SecondOrderFlow> {
        sim::second_order(self.sys, self.param, lambda, &self.q0, &self.opts)
    }
    /// The function-space controllability Gramian M of eq. (7) along u = Φλ.
    pub fn gramian(&self, lambda: &[f64]) -> Result<DMatrix<f64>> {
        let f = sim::flow(
            self.sys,
            self.param,
            lambda,
            &self.q0,
            Mode::Gramian,
            &self.opts,
        )?;
        Ok(f.gramian
            .unwrap_or_else(|| DMatrix::zeros(self.sys.nx(), self.sys.nx())))
    }
    /// Central finite-difference twin of the Jacobian (tests only; step `h`).
    pub fn jacobian_fd(&self, lambda: &[f64], h: f64) -> Result<DMatrix<f64>> {
        let n = self.sys.nx();
        let p = lambda.len();
        let mut j = DMatrix::zeros(n, p);
        let mut l = lambda.to_vec();
        for k in 0..p {
            l[k] = lambda[k] + h;
            let kp = self.eval(&l)?;
            l[k] = lambda[k] - h;
            let km = self.eval(&l)?;
            l[k] = lambda[k];
            for i in 0..n {
                j[(i, k)] = (kp[i] - km[i]) / (2.0 * h);
            }
        }
        Ok(j)
    }
}

/// Singular values of `j`, in decreasing order. A matrix with extreme
/// entries is scaled by its largest |entry| first, so that no intermediate of the SVD overflows
/// (nalgebra's iteration does not terminate on entries near f64::MAX); a
/// matrix with a non-finite entry has NaN singular values (nalgebra's SVD
/// would panic), which callers report.
pub fn singular_values(j: &DMatrix<f64>) -> Vec<f64> {
    if j.iter().any(|x| !x.is_finite()) {
        return vec![f64::NAN; j.nrows().min(j.ncols())];
    }
    let scale = super::linalg::svd_scale(j);
    let mut s: Vec<f64> = (j / scale)
        .singular_values()
        .iter()
        .map(|v| v * scale)
        .collect();
    s.sort_by(|a, b| b.total_cmp(a));
    s
}
