//! Control parametrizations u(t) = Φ(t) λ on [0, T] (the Galerkin view of
//! seed 001, eq. (14)).
//!
//! Every basis here is **orthonormal in L²(0, T)**, so the control energy
//! ∫₀ᵀ |u|² dt equals |λ|² and the Galerkin Gramian J Jᵀ is the projection of
//! the function-space Gramian M of eq. (7) onto the span of the basis.
//! Each input uses the same scalar basis; λ is stored input by input:
//! λ = [coefficients of u₁, coefficients of u₂, ...].

mod control;
mod fourier;
mod legendre;
mod piecewise;

pub use control::Control;
pub use fourier::Fourier;
pub use legendre::Legendre;
pub use piecewise::{PiecewiseConstant, PiecewiseLinear};

use std::sync::Arc;

use crate::error::{Error, Result};

/// The most basis functions per input a [`BasisSpec`] may have (1000
/// harmonics, degree 2000, 2000 segments): planning integrates one
/// sensitivity column per function and input.
pub const MAX_BASIS_FUNCTIONS: usize = 2001;

/// A scalar orthonormal basis φ₀ … φ_{p−1} of functions on [0, T].
pub trait Basis: Send + Sync + std::fmt::Debug {
    /// Short name, e.g. `"fourier"`.
    fn name(&self) -> &'static str;
    /// Number p of basis functions.
    fn len(&self) -> usize;
    /// Whether the basis is empty (never, for a valid basis).
    fn is_empty(&self) -> bool {
        self.len() == 0
    }
    /// The horizon T.
    fn horizon(&self) -> f64;
    /// Values φ₀(t) … φ_{p−1}(t) into `out`.
    fn eval(&self, t: f64, out: &mut [f64]);
    /// Interior times where the basis functions are not smooth; integrators
    /// stop there so their error control stays valid.
    fn breakpoints(&self) -> Vec<f64> {
        Vec::new()
    }
    /// A key that identifies these functions exactly (equal keys ⇒ equal
    /// φₖ on [0, T]), under which tabulations of the basis (the quadrature
    /// rules of the cascade end-point map) are shared between plans; `None`,
    /// the default, shares nothing. The built-in bases are identified by
    /// their name, size and horizon ([`builtin_key`]).
    fn cache_key(&self) -> Option<String> {
        None
    }
    /// The integrals ∫₀ᵗ φₖ(s) ds, k = 0 … p−1, into `out`: what the
    /// quadrature end-point map of a cascade needs for the integrator states
    /// (θ(t) = θ₀ + Σₖ λₖ ∫₀ᵗ φₖ). The built-in bases answer in closed form;
    /// the default integrates numerically (8-point Gauss–Legendre on 8 cells
    /// of each smooth piece of [0, t]).
    fn integral(&self, t: f64, out: &mut [f64]) {
        out.iter_mut().for_each(|v| *v = 0.0);
        let mut edges: Vec<f64> = std::iter::once(0.0)
            .chain(
                self.breakpoints()
                    .into_iter()
                    .filter(|b| *b > 0.0 && *b < t),
            )
            .chain(std::iter::once(t))
            .collect();
        edges.dedup();
        let (nodes, weights) = crate::quadrature::gauss_legendre_8();
        let mut phi = vec![0.0; out.len()];
        let cells = 8;
        for w in edges.windows(2) {
            let h = (w[1] - w[0]) / cells as f64;
            for c in 0..cells {
                for (x, wq) in nodes.iter().zip(weights) {
                    self.eval(w[0] + (c as f64 + 0.5 * (x + 1.0)) * h, &mut phi);
                    for (o, f) in out.iter_mut().zip(&phi) {
                        *o += 0.5 * wq * h * f;
                    }
                }
            }
        }
    }
}

/// Which basis, with its size: the user-facing description of a parametrization.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(tag = "basis", rename_all = "kebab-case")]
pub enum BasisSpec {
    /// Orthonormal Fourier basis with `harmonics` harmonics (2·nh + 1 functions).
    Fourier {
        /// Number of harmonics nh.
        harmonics: usize,
    },
    /// Orthonormal shifted Legendre polynomials of degree 0..=`degree`.
    Legendre {
        /// Highest degree.
        degree: usize,
    },
    /// Piecewise constant on `segments` equal intervals.
    PiecewiseConstant {
        /// Number of intervals.
        segments: usize,
    },
    /// Continuous piecewise linear on `segments` equal intervals (orthonormalized hats).
    PiecewiseLinear {
        /// Number of intervals.
        segments: usize,
    },
}

impl BasisSpec {
    /// The name used in control files and on the command line: `fourier`,
    /// `legendre`, `piecewise-constant` or `piecewise-linear`.
    pub fn name(&self) -> &'static str {
        match self {
            Self::Fourier { .. } => "fourier",
            Self::Legendre { .. } => "legendre",
            Self::PiecewiseConstant { .. } => "piecewise-constant",
            Self::PiecewiseLinear { .. } => "piecewise-linear",
        }
    }

    /// Build the basis on [0, `horizon`].
    pub fn build(&self, horizon: f64) -> Result<Arc<dyn Basis>> {
        crate::error::check_positive("horizon", horizon)?;
        let nonzero = |what: &str, v: usize| {
            if v == 0 {
                Err(Error::InvalidOption {
                    what: what.into(),
                    reason: "must be at least 1".into(),
                })
            } else {
                Ok(())
            }
        };
        let (what, size, functions) = match *self {
            BasisSpec::Fourier { harmonics } => {
                ("number of harmonics", harmonics, 2 * harmonics + 1)
            }
            BasisSpec::Legendre { degree } => ("Legendre degree", degree, degree + 1),
            BasisSpec::PiecewiseConstant { segments } => ("number of segments", segments, segments),
            BasisSpec::PiecewiseLinear { segments } => {
                ("number of segments", segments, segments + 1)
            }
        };
        if functions > MAX_BASIS_FUNCTIONS {
            return Err(Error::InvalidOption {
                what: what.into(),
                reason: format!(
                    "{size} gives {functions} basis functions per input; at most {MAX_BASIS_FUNCTIONS} are supported (every function adds a sensitivity column to each integration)"
                ),
            });
        }
        Ok(match *self {
            BasisSpec::Fourier { harmonics } => {
                nonzero("number of harmonics", harmonics)?;
                Arc::new(Fourier::new(horizon, harmonics))
            }
            BasisSpec::Legendre { degree } => Arc::new(Legendre::new(horizon, degree)),
            BasisSpec::PiecewiseConstant { segments } => {
                nonzero("number of segments", segments)?;
                Arc::new(PiecewiseConstant::new(horizon, segments))
            }
            BasisSpec::PiecewiseLinear { segments } => {
                nonzero("number of segments", segments)?;
                Arc::new(PiecewiseLinear::new(horizon, segments))
            }
        })
    }
}

/// A control parametrization: `nu` inputs, each expanded in the same basis.
#[derive(Debug, Clone)]
pub struct Parametrization {
    basis: Arc<dyn Basis>,
    nu: usize,
}

impl Parametrization {
    /// `nu` inputs in `basis`.
    pub fn new(basis: Arc<dyn Basis>, nu: usize) -> Self {
        Self { basis, nu }
    }
    /// The scalar basis.
    pub fn basis(&self) -> &dyn Basis {
        &*self.basis
    }
    /// Number of inputs.
    pub fn nu(&self) -> usize {
        self.nu
    }
    /// The horizon T.
    pub fn horizon(&self) -> f64 {
        self.basis.horizon()
    }
    /// Total number of parameters m·p.
    pub fn n_params(&self) -> usize {
        self.nu * self.basis.len()
    }
    /// u(t) for parameters λ, into `u` (needs `phi` scratch of the basis length).
    pub fn eval(&self, t: f64, lambda: &[f64], phi: &mut [f64], u: &mut [f64]) {
        self.basis.eval(t, phi);
        inputs_from(phi, lambda, u);
    }
    /// The length of one smooth piece of the basis (the horizon over the
    /// pieces between breakpoints) and its bandwidth ω = πp/T for a single
    /// piece of p functions (0 for a piecewise basis, whose pieces are
    /// low-degree polynomials): what sizes a rule or grid on it.
    pub(crate) fn piece_and_bandwidth(&self) -> (f64, f64) {
        let t_end = self.horizon();
        let pieces = self.basis.breakpoints().len() + 1;
        let omega = if pieces == 1 {
            std::f64::consts::PI * self.basis.len() as f64 / t_end
        } else {
            0.0
        };
        (t_end / pieces as f64, omega)
    }
    /// Control energy ∫₀ᵀ |u|² dt = |λ|² (orthonormal basis).
    pub fn energy(&self, lambda: &[f64]) -> f64 {
        lambda.iter().map(|l| l * l).sum()
    }
    /// The coefficients of the L²-projection of the control `u(t, out)` onto
    /// the basis (exact for controls in the span), by 8-point Gauss–Legendre
    /// quadrature on 16 cells per breakpoint interval.
    ///
    /// ```
    /// use nonholonomic::param::{BasisSpec, Parametrization};
    /// let p = Parametrization::new(BasisSpec::Fourier { harmonics: 1 }.build(2.0)?, 1);
    /// let l = p.project(|_t, u| u[0] = 3.0); // a constant is 3√T φ₀
    /// assert!((l[0] - 3.0 * 2f64.sqrt()).abs() < 1e-13 && l[1].abs() < 1e-13);
    /// # Ok::<(), nonholonomic::Error>(())
    /// ```
    pub fn project(&self, mut u: impl FnMut(f64, &mut [f64])) -> Vec<f64> {
        let pb = self.basis.len();
        let mut lambda = vec![0.0; self.n_params()];
        let mut phi = vec![0.0; pb];
        let mut uv = vec![0.0; self.nu];
        let (nodes, weights) = crate::quadrature::gauss_legendre_8();
        let mut edges: Vec<f64> = std::iter::once(0.0)
            .chain(self.basis.breakpoints())
            .chain(std::iter::once(self.horizon()))
            .collect();
        edges.dedup();
        let cells = 16;
        for w in edges.windows(2) {
            let h = (w[1] - w[0]) / cells as f64;
            for c in 0..cells {
                for (x, wq) in nodes.iter().zip(weights) {
                    let t = w[0] + (c as f64 + 0.5 * (x + 1.0)) * h;
                    let wt = 0.5 * wq * h;
                    self.basis.eval(t, &mut phi);
                    u(t, &mut uv);
                    for (j, uj) in uv.iter().enumerate() {
                        for (l, f) in lambda[j * pb..(j + 1) * pb].iter_mut().zip(&phi) {
                            *l += wt * uj * f;
                        }
                    }
                }
            }
        }
        lambda
    }

    /// Coefficients split per input.
    pub fn split(&self, lambda: &[f64]) -> Vec<Vec<f64>> {
        lambda
            .chunks(self.basis.len())
            .map(<[f64]>::to_vec)
            .collect()
    }
}

/// u = Φλ at one time from the basis values `phi` there: uⱼ = Σₖ
/// λ_{j·p+k} φₖ (p = `phi.len()`), one entry of `u` per input.
#[inline]
pub(crate) fn inputs_from(phi: &[f64], lambda: &[f64], u: &mut [f64]) {
    let p = phi.len();
    for (uj, lj) in u.iter_mut().zip(lambda.chunks_exact(p)) {
        *uj = lj.iter().zip(phi).map(|(l, f)| l * f).sum();
    }
}

/// The largest |uⱼ| of u = Φλ over the rows of basis values `phis` (`p`
/// per row, one row per time) for `nu` inputs.
pub(crate) fn largest_input(phis: &[f64], p: usize, lambda: &[f64], nu: usize) -> f64 {
    let mut u = vec![0.0; nu];
    phis.chunks_exact(p).fold(0.0, |umax: f64, phi| {
        inputs_from(phi, lambda, &mut u);
        u.iter().fold(umax, |a, v| a.max(v.abs()))
    })
}

/// The [`Basis::cache_key`] of a built-in basis: its name, size and
/// horizon, which determine its functions.
pub fn builtin_key(basis: &dyn Basis) -> Option<String> {
    Some(format!(
        "{}/{}/{:016x}",
        basis.name(),
        basis.len(),
        basis.horizon().to_bits()
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Gram matrix ∫ φᵢ φⱼ dt by composite Gauss–Legendre quadrature on a fine grid.
    fn gram(b: &dyn Basis) -> Vec<Vec<f64>> {
        let p = b.len();
        let t_end = b.horizon();
        // 5-point Gauss–Legendre nodes and weights on [-1, 1].
        let xg = [
            0.0,
            -0.538_469_310_105_683_1,
            0.538_469_310_105_683_1,
            -0.906_179_845_938_664,
            0.906_179_845_938_664,
        ];
        let wg = [
            0.568_888_888_888_888_9,
            0.478_628_670_499_366_5,
            0.478_628_670_499_366_5,
            0.236_926_885_056_189_1,
            0.236_926_885_056_189_1,
        ];
        // Cells aligned with every breakpoint candidate (multiples of T/240).
        let cells = 240;
        let h = t_end / cells as f64;
        let mut g = vec![vec![0.0; p]; p];
        let mut phi = vec![0.0; p];
        for c in 0..cells {
            for (x, w) in xg.iter().zip(wg) {
                let t = (c as f64 + 0.5 * (x + 1.0)) * h;
                b.eval(t, &mut phi);
                for i in 0..p {
                    for j in 0..p {
                        g[i][j] += 0.5 * h * w * phi[i] * phi[j];
                    }
                }
            }
        }
        g
    }

    #[test]
    fn every_basis_is_orthonormal() {
        let specs = [
            BasisSpec::Fourier { harmonics: 3 },
            BasisSpec::Legendre { degree: 6 },
            BasisSpec::PiecewiseConstant { segments: 8 },
            BasisSpec::PiecewiseLinear { segments: 6 },
        ];
        for spec in specs {
            let b = spec.build(1.7).expect("valid basis");
            let g = gram(&*b);
            for (i, row) in g.iter().enumerate() {
                for (j, v) in row.iter().enumerate() {
                    let want = if i == j { 1.0 } else { 0.0 };
                    assert!((v - want).abs() < 1e-9, "{spec:?}: G[{i}][{j}] = {v}");
                }
            }
        }
    }

    /// The numeric default of `Basis::integral`, for comparison.
    #[derive(Debug)]
    struct Numeric<'a>(&'a dyn Basis);
    impl Basis for Numeric<'_> {
        fn name(&self) -> &'static str {
            "numeric"
        }
        fn len(&self) -> usize {
            self.0.len()
        }
        fn horizon(&self) -> f64 {
            self.0.horizon()
        }
        fn eval(&self, t: f64, out: &mut [f64]) {
            self.0.eval(t, out)
        }
        fn breakpoints(&self) -> Vec<f64> {
            self.0.breakpoints()
        }
    }

    #[test]
    fn closed_form_integrals_match_quadrature() {
        let specs = [
            BasisSpec::Fourier { harmonics: 4 },
            BasisSpec::Legendre { degree: 7 },
            BasisSpec::PiecewiseConstant { segments: 5 },
            BasisSpec::PiecewiseLinear { segments: 4 },
        ];
        for spec in specs {
            let b = spec.build(1.3).expect("valid basis");
            let p = b.len();
            let (mut a, mut n) = (vec![0.0; p], vec![0.0; p]);
            for t in [0.0, 0.1, 0.37, 0.65, 0.9999, 1.3] {
                b.integral(t, &mut a);
                Numeric(&*b).integral(t, &mut n);
                for k in 0..p {
                    assert!(
                        (a[k] - n[k]).abs() < 1e-14,
                        "{spec:?} t = {t} k = {k}: {} vs {}",
                        a[k],
                        n[k]
                    );
                }
            }
        }
    }

    #[test]
    fn invalid_sizes_are_errors() {
        assert!(BasisSpec::Fourier { harmonics: 0 }.build(1.0).is_err());
        assert!(
            BasisSpec::PiecewiseConstant { segments: 0 }
                .build(1.0)
                .is_err()
        );
        assert!(BasisSpec::Fourier { harmonics: 2 }.build(0.0).is_err());
        assert!(BasisSpec::Fourier { harmonics: 2 }.build(f64::NAN).is_err());
    }
}
