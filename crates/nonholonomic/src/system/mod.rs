//! Control-affine systems q' = f(q) + G(q) u (seed 001, eq. (1)).
//!
//! A model implements [`ControlAffine::fields`] once, generically over the
//! [`Scalar`]; the same code then gives values (`f64`), exact Jacobians
//! (`Dual64`) and, nested, the higher derivatives needed by Lie brackets.

mod cascade;
mod eval;
mod state_space;

pub use cascade::{Cascade, detect_cascade, is_triangular, triangular_depth};
pub use eval::{
    Evaluator, velocity_jacobian_fd, velocity_jacobian_tangent, velocity_jacobian_tangent_fd,
};
pub use state_space::{Block, StateSpace};

use num_dual::DualNum;

/// Scalars a model can be evaluated with: `f64`, `Dual64`, nested duals, ...
///
/// Bounded by `DualNum` rather than nalgebra's `RealField` because nested duals
/// do not implement `RealField`.
pub trait Scalar: DualNum<Primitive = f64> + Copy + Send + Sync {}
impl<T: DualNum<Primitive = f64> + Copy + Send + Sync> Scalar for T {}

/// A control-affine system q' = f(q) + Σⱼ gⱼ(q) uⱼ, q ∈ ℝⁿ, u ∈ ℝᵐ.
///
/// Some coordinates may be angles ([`ControlAffine::is_angle`]); goals on them
/// are reached modulo 2π by the planners unless lifting is asked for.
///
/// ```
/// use nonholonomic::system::{ControlAffine, Scalar};
/// /// The unicycle x' = v cos θ, y' = v sin θ, θ' = ω.
/// struct Unicycle;
/// impl ControlAffine for Unicycle {
///     fn nx(&self) -> usize { 3 }
///     fn nu(&self) -> usize { 2 }
///     fn fields<S: Scalar>(&self, q: &[S], f: &mut [S], g: &mut [S]) {
///         f.iter_mut().for_each(|v| *v = S::from(0.0));
///         g[0] = q[2].cos(); g[1] = S::from(0.0);
///         g[2] = q[2].sin(); g[3] = S::from(0.0);
///         g[4] = S::from(0.0); g[5] = S::from(1.0);
///     }
///     fn is_angle(&self, i: usize) -> bool { i == 2 }
/// }
/// let (mut f, mut g) = ([0.0; 3], [0.0; 6]);
/// Unicycle.fields(&[0.0, 0.0, 0.0_f64], &mut f, &mut g);
/// assert_eq!(g[0], 1.0);
/// ```
pub trait ControlAffine: Sync {
    /// Dimension n of the state.
    fn nx(&self) -> usize;
    /// Number m of inputs.
    fn nu(&self) -> usize;
    /// Evaluate the drift f(q) into `f` (n entries) and the input matrix G(q)
    /// into `g`, row-major n × m: `g[i * m + j]` = Gᵢⱼ = i-th entry of gⱼ(q).
    fn fields<S: Scalar>(&self, q: &[S], f: &mut [S], g: &mut [S]);
    /// Whether coordinate `i` is an angle (defined modulo 2π).
    fn is_angle(&self, _i: usize) -> bool {
        false
    }
    /// Whether the drift vanishes identically (a driftless system).
    fn is_driftless(&self) -> bool {
        false
    }
    /// Names of the state coordinates.
    fn state_names(&self) -> Vec<String> {
        (1..=self.nx()).map(|i| format!("q{i}")).collect()
    }
    /// Names of the inputs.
    fn input_names(&self) -> Vec<String> {
        (1..=self.nu()).map(|i| format!("u{i}")).collect()
    }
    /// Whether f or G may depend on coordinate `i` (default: yes). A model
    /// that declares `false` for coordinates its fields do not read saves one
    /// forward-mode pass per such coordinate in every Jacobian; the
    /// declaration is checked against AD in each model's tests.
    fn depends_on(&self, _i: usize) -> bool {
        true
    }
    /// The coordinate that input `j` drives directly (qₖ' = uⱼ), if any; used
    /// by the default initial guess of the planners (a straight line in those
    /// coordinates).
    fn direct_input(&self, _j: usize) -> Option<usize> {
        None
    }
    /// The geometry of the state ([`StateSpace`]): by default ℝⁿ with the
    /// coordinates flagged by [`ControlAffine::is_angle`] as angles
    /// (consecutive non-angles merge into one Euclidean block). Models with
    /// a quaternion attitude override it; rank tests, goal errors and
    /// finite-difference twins then work in the tangent space.
    fn state_space(&self) -> StateSpace {
        let flags: Vec<bool> = (0..self.nx()).map(|i| self.is_angle(i)).collect();
        StateSpace::from_angle_flags(&flags)
    }
}

/// Wrap an angle difference to (−π, π].
pub fn wrap_angle(x: f64) -> f64 {
    let y = x.sin().atan2(x.cos());
    if y <= -std::f64::consts::PI {
        y + 2.0 * std::f64::consts::PI
    } else {
        y
    }
}

/// The error e = q ⊖ q_d of a state against a goal in the tangent space of
/// [`ControlAffine::state_space`] (integrate(q_d, e) = q): q − q_d with angle
/// coordinates wrapped to (−π, π] unless `lift` is true, and 2 log(q_d* ⊗ q)
/// on quaternion blocks; k = tangent_dim entries (n for Euclidean/angle-only
/// models). Entries are NaN when q or q_d is not a valid state (wrong length,
/// non-finite, zero quaternion); [`try_state_error`] says why.
pub fn state_error<M: ControlAffine + ?Sized>(
    sys: &M,
    q: &[f64],
    qd: &[f64],
    lift: bool,
) -> Vec<f64> {
    try_state_error(sys, q, qd, lift)
        .unwrap_or_else(|_| vec![f64::NAN; sys.state_space().tangent_dim()])
}

/// [`state_error`] with a typed error for an invalid state or goal.
pub fn try_state_error<M: ControlAffine + ?Sized>(
    sys: &M,
    q: &[f64],
    qd: &[f64],
    lift: bool,
) -> crate::error::Result<Vec<f64>> {
    let space = sys.state_space();
    if lift {
        space.lifted().difference(q, qd)
    } else {
        space.difference(q, qd)
    }
}
