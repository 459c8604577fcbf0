//! Cascade (triangular) structure of a control-affine system (issue 12).
//!
//! Many kinematic models split into *integrator* states θᵢ' = u_{j(i)} (no
//! drift, a constant unit row of G) and *quadrature* states whose rows of f
//! and G depend on the integrator states only (SRC form (27):
//! φ' = a(θ₂) + b(θ₂)s₁ + c(θ₂)s₂; the unicycle: x' = v cos θ). Along a
//! parametrized control the integrators are then known in closed form,
//! θ(t) = θ₀ + Σₖ λₖ∫₀ᵗφₖ, and the quadrature states are plain integrals
//! of known functions of t: the end point needs no stepping ODE solver
//! ([`crate::sim::cascade`]). Multi-level cascades (the kinematic car, chained
//! forms: a quadrature state feeding another) are not handled: detection
//! answers `None` for them, and the planners use the general method.

use num_dual::Dual64;

use super::ControlAffine;

/// The cascade structure of a system: which states integrate which inputs,
/// which states are quadratures of functions of the integrators.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Cascade {
    /// (state i, input j) with qᵢ' = uⱼ, in increasing i.
    pub integrators: Vec<(usize, usize)>,
    /// The other states, in increasing order: their rows of f and G depend
    /// on integrator states only.
    pub quadratures: Vec<usize>,
    /// The integrator states some quadrature row depends on (the forward-
    /// mode passes of the Jacobian), in increasing order.
    pub active: Vec<usize>,
}

/// Sample points for reading the dependency pattern: generic values (no
/// integer multiples of π/2 or other special points) so that a structural
/// dependence does not vanish by coincidence at all of them.
const SAMPLES: [[f64; 4]; 3] = [
    [0.2917, -0.6183, 1.1759, 0.4726],
    [-1.0391, 0.3562, -0.2249, 0.9137],
    [0.7813, 1.2291, 0.1372, -0.5564],
];

fn sample(s: usize, i: usize) -> f64 {
    let row = SAMPLES[s % SAMPLES.len()];
    row[i % 4] + 0.113 * (i / 4) as f64
}

/// The cascade structure of `sys`, or `None` when it has none that the
/// quadrature end-point map can use: a quaternion block, a state that is
/// neither an integrator (f = 0, constant unit row of G) nor a quadrature
/// of integrator states only (drift or G depending on a non-integrator
/// state, feedback between states, multi-level cascades), or fields that
/// are not finite at the sample points.
///
/// The pattern is read by forward-mode AD at three generic sample points
/// (coordinates for which [`ControlAffine::depends_on`] is false are taken
/// as not read); a dependence that vanishes at all three would be missed,
/// which is why every plan's end point is verified by an independent
/// error-controlled integration before it is reported converged.
///
/// ```
/// use nonholonomic::system::{ControlAffine, Scalar, detect_cascade};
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
/// }
/// let c = detect_cascade(&Unicycle).expect("a cascade");
/// assert_eq!(c.integrators, vec![(2, 1)]);
/// assert_eq!(c.quadratures, vec![0, 1]);
/// ```
pub fn detect_cascade<M: ControlAffine + ?Sized>(sys: &M) -> Option<Cascade> {
    let n = sys.nx();
    if sys.state_space().tangent_dim() != n {
        return None;
    }
    let Pattern { dep, unit } = dependency_pattern(sys)?;
    let is_integrator = |i: usize| unit[i].is_some() && !dep[i].iter().any(|d| *d);
    let integrators: Vec<(usize, usize)> = (0..n)
        .filter(|&i| is_integrator(i))
        .map(|i| (i, unit[i].unwrap_or(0)))
        .collect();
    let quadratures: Vec<usize> = (0..n).filter(|&i| !is_integrator(i)).collect();
    for &i in &quadratures {
        if (0..n).any(|k| dep[i][k] && !is_integrator(k)) {
            return None;
        }
    }
    let active = integrators
        .iter()
        .map(|&(i, _)| i)
        .filter(|&k| quadratures.iter().any(|&i| dep[i][k]))
        .collect();
    Some(Cascade {
        integrators,
        quadratures,
        active,
    })
}

/// The dependency pattern of a system's fields at the sample points:
/// `dep[i][k]` says row i of f or G depends on q_k, `unit[i]` = Some(j)
/// when row i is qᵢ' = uⱼ at every sample.
struct Pattern {
    dep: Vec<Vec<bool>>,
    unit: Vec<Option<usize>>,
}

/// The [`Pattern`] of `sys`, `None` without states or inputs or when the
/// fields or their derivatives are not finite at a sample point.
fn dependency_pattern<M: ControlAffine + ?Sized>(sys: &M) -> Option<Pattern> {
    let (n, m) = (sys.nx(), sys.nu());
    if n == 0 || m == 0 {
        return None;
    }
    // dep[i][k]: row i of f or G depends on q_k; unit[i]: Some(j) while row i
    // looks like an integrator of input j.
    let mut dep = vec![vec![false; n]; n];
    let mut unit: Vec<Option<usize>> = vec![None; n];
    let (mut f, mut g) = (vec![0.0; n], vec![0.0; n * m]);
    let (mut fd, mut gd) = (vec![Dual64::from(0.0); n], vec![Dual64::from(0.0); n * m]);
    for s in 0..SAMPLES.len() {
        let q: Vec<f64> = (0..n).map(|i| sample(s, i)).collect();
        sys.fields(&q, &mut f, &mut g);
        if f.iter().chain(&g).any(|v| !v.is_finite()) {
            return None;
        }
        for i in 0..n {
            let row = &g[i * m..(i + 1) * m];
            let is_unit = f[i] == 0.0
                && row.iter().filter(|v| **v == 1.0).count() == 1
                && row.iter().filter(|v| **v == 0.0).count() == m - 1;
            let j = row.iter().position(|v| *v == 1.0);
            unit[i] = match (s, is_unit) {
                (_, false) => None,
                (0, true) => j,
                (_, true) if unit[i] == j => j,
                _ => None,
            };
        }
        for k in (0..n).filter(|&k| sys.depends_on(k)) {
            let qd: Vec<Dual64> = q
                .iter()
                .enumerate()
                .map(|(i, x)| Dual64::new(*x, if i == k { 1.0 } else { 0.0 }))
                .collect();
            sys.fields(&qd, &mut fd, &mut gd);
            for i in 0..n {
                let moved = fd[i].eps != 0.0 || gd[i * m..(i + 1) * m].iter().any(|v| v.eps != 0.0);
                let bad = !fd[i].eps.is_finite()
                    || gd[i * m..(i + 1) * m].iter().any(|v| !v.eps.is_finite());
                if bad {
                    return None;
                }
                dep[i][k] |= moved;
            }
        }
    }
    Some(Pattern { dep, unit })
}

/// Whether the fields of `sys` are triangular in the state: no chain of
/// dependencies qᵢ' ← q_k ← … leads back to qᵢ (their dependency graph, read
/// like [`detect_cascade`]'s, is acyclic). Then the state along a given
/// control follows level by level, and fixed-point sweeps on a
/// collocation's stage equations are exact after as many sweeps as levels
/// ([`crate::sim::collocation`]): the kinematic car, chained forms and
/// every cascade are triangular, systems with feedback between states
/// (a rolling sphere's dynamics) are not.
///
/// ```
/// use nonholonomic::system::{ControlAffine, Scalar, is_triangular};
/// /// x₁' = u₁, x₂' = u₂, x₃' = x₂u₁, x₄' = x₃u₁ (a chained form).
/// struct Chained;
/// impl ControlAffine for Chained {
///     fn nx(&self) -> usize { 4 }
///     fn nu(&self) -> usize { 2 }
///     fn fields<S: Scalar>(&self, q: &[S], f: &mut [S], g: &mut [S]) {
///         f.iter_mut().for_each(|v| *v = S::from(0.0));
///         let (zero, one) = (S::from(0.0), S::from(1.0));
///         g.copy_from_slice(&[one, zero, zero, one, q[1], zero, q[2], zero]);
///     }
/// }
/// assert!(is_triangular(&Chained));
/// ```
pub fn is_triangular<M: ControlAffine + ?Sized>(sys: &M) -> bool {
    triangular_depth(sys).is_some()
}

/// The number of levels of triangular fields ([`is_triangular`]): level 0
/// the rows that read no state, level r the rows that read states of lower
/// levels only; `None` for fields with a loop of dependencies (or fields
/// not finite at the sample points). Along a given control, fixed-point
/// sweeps on collocation stage equations are exact after this many.
pub fn triangular_depth<M: ControlAffine + ?Sized>(sys: &M) -> Option<usize> {
    let Pattern { dep, .. } = dependency_pattern(sys)?;
    // Peel off rows that depend on no remaining state until none is left
    // (acyclic) or none can be peeled (a cycle).
    let n = dep.len();
    let mut left: Vec<bool> = vec![true; n];
    for level in 0..n {
        let free: Vec<usize> = (0..n)
            .filter(|&i| left[i] && !(0..n).any(|k| left[k] && dep[i][k]))
            .collect();
        if free.is_empty() {
            return None;
        }
        free.into_iter().for_each(|i| left[i] = false);
        if !left.iter().any(|l| *l) {
            return Some(level + 1);
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::system::Scalar;

    /// x' = u₁, y' = x u₂ + k·z, z' = y u₁: triangular for k = 0, a cycle
    /// y ↔ z otherwise.
    struct Loop(f64);
    impl ControlAffine for Loop {
        fn nx(&self) -> usize {
            3
        }
        fn nu(&self) -> usize {
            2
        }
        fn fields<S: Scalar>(&self, q: &[S], f: &mut [S], g: &mut [S]) {
            let (zero, one) = (S::from(0.0), S::from(1.0));
            f[0] = zero;
            f[1] = q[2] * S::from(self.0);
            f[2] = zero;
            g.copy_from_slice(&[one, zero, zero, q[0], q[1], zero]);
        }
    }

    #[test]
    fn triangular_fields_are_told_from_fields_with_feedback() {
        assert!(is_triangular(&Loop(0.0)));
        assert!(!is_triangular(&Loop(0.5)));
        // x (level 0) → y (1) → z (2).
        assert_eq!(triangular_depth(&Loop(0.0)), Some(3));
        // Three levels: triangular, but not a cascade the quadrature can use.
        assert!(detect_cascade(&Loop(0.0)).is_none());
    }
}
