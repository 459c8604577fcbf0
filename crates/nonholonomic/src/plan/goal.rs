//! What a planner drives to zero: an error e(q(T)) of the end point.

use nalgebra::DMatrix;

use crate::error::{Result, check_vector};
use crate::system::{ControlAffine, state_error};

/// An output error e(q) ∈ ℝᵏ of the end point q = q(T) that a planner drives
/// to zero, with its exact Jacobian ∂e/∂q.
///
/// [`StateGoal`] is e = q − q_d (angles wrapped); a mechanical system's goal is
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
}

/// The goal q(T) = q_d, with angles reached modulo 2π unless lifted.
pub struct StateGoal<'a, M: ?Sized> {
    sys: &'a M,
    target: Vec<f64>,
    lift: bool,
}

impl<'a, M: ControlAffine + ?Sized> StateGoal<'a, M> {
    /// The goal q(T) = `target` for `sys`.
    pub fn new(sys: &'a M, target: &[f64], lift: bool) -> Result<Self> {
        check_vector("goal state", target, sys.nx())?;
        Ok(Self {
            sys,
            target: target.to_vec(),
            lift,
        })
    }
}

impl<M: ControlAffine + ?Sized> Goal for StateGoal<'_, M> {
    fn dim(&self) -> usize {
        self.target.len()
    }
    fn error(&self, q: &[f64]) -> Vec<f64> {
        state_error(self.sys, q, &self.target, self.lift)
    }
    fn jacobian(&self, _q: &[f64]) -> Option<DMatrix<f64>> {
        None
    }
}
