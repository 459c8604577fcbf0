//! What a planner drives to zero: an error e(q(T)) of the end point.

use nalgebra::DMatrix;

use crate::error::{Result, check_vector};
use crate::system::{ControlAffine, StateSpace};

/// An output error e(q) ∈ ℝᵏ of the end point q = q(T) that a planner drives
/// to zero, with its exact Jacobian ∂e/∂q.
///
/// [`StateGoal`] is e = q ⊖ q_d (q − q_d with angles wrapped, 2 log(q_d* ⊗ q)
/// on quaternion blocks); a mechanical system's goal is
/// usually a function of part of the state (attitude error, position,
/// velocities) with the rest left free.
///
/// ```
/// use nalgebra::DMatrix;
/// use nonholonomic::plan::Goal;
/// /// Reach x = 1 and leave y free.
/// struct FirstCoordinate;
/// impl Goal for FirstCoordinate {
///     fn dim(&self) -> usize { 1 }
///     fn error(&self, q: &[f64]) -> Vec<f64> { vec![q[0] - 1.0] }
///     fn jacobian(&self, q: &[f64]) -> Option<DMatrix<f64>> {
///         let mut d = DMatrix::zeros(1, q.len());
///         d[(0, 0)] = 1.0;
///         Some(d)
///     }
/// }
/// assert_eq!(FirstCoordinate.error(&[3.0, 7.0]), vec![2.0]);
/// ```
pub trait Goal: Sync {
    /// Number k of outputs.
    fn dim(&self) -> usize;
    /// e(q), k entries.
    fn error(&self, q: &[f64]) -> Vec<f64>;
    /// ∂e/∂q (k × n); `None` means the identity (e = q − q_d up to angle
    /// wrapping), which saves a matrix product per iteration.
    fn jacobian(&self, q: &[f64]) -> Option<DMatrix<f64>>;
    /// The curvature of the weighted error, Σᵢ wᵢ ∇²eᵢ(q) (n × n), used by
    /// the second-order (SQP) minimum-energy planner (issue 12) in the
    /// Lagrangian Hessian W = 2I + Jₖᵀ(Σ μᵢ∇²eᵢ)Jₖ + Σⱼ (Dₑᵀμ)ⱼ ∇²Kⱼ.
    /// `None` means zero (an error affine in q).
    ///
    /// The default is `None` when [`Goal::jacobian`] is `None` (the
    /// identity), and otherwise central differences of the exact Jacobian
    /// (step 1e-6·max(1, |qₖ|), symmetrized): a fallback for user goals,
    /// which affects only the convergence rate of the SQP iteration, never
    /// the feasibility or the reported KKT residual; override it with an
    /// exact Hessian (nested duals) where it matters.
    fn weighted_hessian(&self, q: &[f64], w: &[f64]) -> Option<DMatrix<f64>> {
        self.jacobian(q)?;
        let n = q.len();
        let wv = nalgebra::DVector::from_column_slice(w);
        let mut h = DMatrix::zeros(n, n);
        let mut x = q.to_vec();
        for k in 0..n {
            let step = 1e-6 * q[k].abs().max(1.0);
            x[k] = q[k] + step;
            let dp = self.jacobian(&x)?;
            x[k] = q[k] - step;
            let dm = self.jacobian(&x)?;
            x[k] = q[k];
            let col = (dp - dm).transpose() * &wv / (2.0 * step);
            h.set_column(k, &col);
        }
        Some((&h + h.transpose()) * 0.5)
    }
}

/// The Jacobian of `goal`'s error at the end point q from the end point's
/// Jacobian J = ∂K/∂λ: (∂e/∂q)·J, or J itself when ∂e/∂q is the identity.
pub(crate) fn output_jacobian(goal: &dyn Goal, q: &[f64], j: DMatrix<f64>) -> DMatrix<f64> {
    match goal.jacobian(q) {
        Some(d) => d * j,
        None => j,
    }
}

/// The goal q(T) = q_d, with angles reached modulo 2π unless lifted, in the
/// tangent space of the model's [`ControlAffine::state_space`]:
/// e(q) = q ⊖ q_d ([`StateSpace::difference`], k = tangent_dim entries).
///
/// On a flat space (Euclidean and angle blocks) ∂e/∂q = I and
/// [`Goal::jacobian`] is `None`, exactly as before; with a quaternion block
/// it is the exact k × n Jacobian ∂(q ⊖ q_d)/∂q (forward-mode AD), so a
/// 15-coordinate Chaplygin state has a 14-entry error.
pub struct StateGoal<'a, M: ?Sized> {
    sys: &'a M,
    space: StateSpace,
    target: Vec<f64>,
}

impl<'a, M: ControlAffine + ?Sized> StateGoal<'a, M> {
    /// The goal q(T) = `target` for `sys` (errors: wrong length, non-finite
    /// entries, a zero quaternion).
    pub fn new(sys: &'a M, target: &[f64], lift: bool) -> Result<Self> {
        check_vector("goal state", target, sys.nx())?;
        let space = sys.state_space();
        let space = if lift { space.lifted() } else { space };
        // Validates the target against the geometry (a zero quaternion, a
        // state space whose size is not nx).
        space.difference(target, target)?;
        Ok(Self {
            sys,
            space,
            target: target.to_vec(),
        })
    }

    /// The system.
    pub fn system(&self) -> &'a M {
        self.sys
    }
}

impl<M: ControlAffine + ?Sized> Goal for StateGoal<'_, M> {
    fn dim(&self) -> usize {
        self.space.tangent_dim()
    }
    /// q ⊖ q_d; NaN entries for an invalid end point (the planner reports
    /// a non-finite end point).
    fn error(&self, q: &[f64]) -> Vec<f64> {
        self.space
            .difference(q, &self.target)
            .unwrap_or_else(|_| vec![f64::NAN; self.dim()])
    }
    /// `None` (identity) on a flat space; ∂(q ⊖ q_d)/∂q otherwise (NaN for
    /// an invalid end point).
    fn jacobian(&self, q: &[f64]) -> Option<DMatrix<f64>> {
        if self.space.is_flat() {
            return None;
        }
        Some(
            self.space
                .difference_jacobian(q, &self.target)
                .unwrap_or_else(|_| DMatrix::from_element(self.dim(), q.len(), f64::NAN)),
        )
    }
    /// `None` (zero) on a flat space; Σᵢ wᵢ ∇²(q ⊖ q_d)ᵢ exactly (nested
    /// duals through the quaternion log) otherwise.
    fn weighted_hessian(&self, q: &[f64], w: &[f64]) -> Option<DMatrix<f64>> {
        if self.space.is_flat() {
            return None;
        }
        Some(
            self.space
                .difference_hessian(q, &self.target, w)
                .unwrap_or_else(|_| DMatrix::from_element(q.len(), q.len(), f64::NAN)),
        )
    }
}
