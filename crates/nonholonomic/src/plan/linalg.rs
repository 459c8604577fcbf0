//! Dense linear algebra of the iteration: the Euclidean norm and a thin SVD
//! J = U Σ Vᵀ giving the Moore–Penrose step J⁺e of eq. (14), the damped
//! (singularity-robust) step Jᵀ(JJᵀ + μ²I)⁻¹e, σ_min/σ_max and the part of
//! an error outside the range of J. Imports nothing from the planner.

use nalgebra::{DMatrix, DVector};

/// The Euclidean norm ‖v‖.
pub(crate) fn norm(v: &[f64]) -> f64 {
    v.iter().map(|x| x * x).sum::<f64>().sqrt()
}

/// The factor an SVD divides its matrix by: max|jᵢⱼ| when that is outside
/// [1e-100, 1e100] (where squares of entries would overflow or underflow and
/// nalgebra's iteration may not terminate), else 1, so that ordinary
/// matrices are factored bit for bit as before.
pub fn svd_scale(j: &DMatrix<f64>) -> f64 {
    let m = j.iter().fold(0.0_f64, |m, x| m.max(x.abs()));
    if m.is_finite() && m > 0.0 && !(1e-100..=1e100).contains(&m) {
        m
    } else {
        1.0
    }
}

/// A thin SVD J = U Σ Vᵀ, computed once per matrix and reused for every step.
#[derive(Clone)]
pub(crate) struct Svd {
    u: DMatrix<f64>,
    s: Vec<f64>,
    vt: DMatrix<f64>,
}

impl Svd {
    /// The SVD of `j`, computed on j/max|jᵢⱼ| when its entries are extreme
    /// (see [`svd_scale`]) so that no intermediate overflows (callers pass finite matrices: `Solver::evaluate` refuses
    /// non-finite Jacobians, on which nalgebra's SVD would panic).
    pub fn new(j: &DMatrix<f64>) -> Self {
        let scale = svd_scale(j);
        let svd = (j / scale).svd(true, true);
        let k = svd.singular_values.len();
        let u = svd.u.unwrap_or_else(|| DMatrix::zeros(j.nrows(), k));
        let vt = svd.v_t.unwrap_or_else(|| DMatrix::zeros(k, j.ncols()));
        Self {
            u,
            s: svd.singular_values.iter().map(|v| v * scale).collect(),
            vt,
        }
    }
    /// Singular values, decreasing.
    pub fn sigmas(&self) -> Vec<f64> {
        let mut s = self.s.clone();
        s.sort_by(|a, b| b.total_cmp(a));
        s
    }
    pub fn max(&self) -> f64 {
        self.s.iter().copied().fold(0.0, f64::max)
    }
    /// σ_min/σ_max (0 for a zero matrix).
    pub fn ratio(&self) -> f64 {
        let max = self.max();
        let min = self.s.iter().copied().fold(f64::INFINITY, f64::min);
        if max > 0.0 { min / max } else { 0.0 }
    }
    /// ‖e − J J⁺ e‖ / ‖e‖: the part of `e` outside the range of J (its
    /// singular values below `cutoff`·σ_max dropped).
    pub fn range_residual(&self, e: &[f64], cutoff: f64) -> f64 {
        let smax = self.max();
        let ev = DVector::from_column_slice(e);
        let mut proj = DVector::zeros(e.len());
        for (i, &si) in self.s.iter().enumerate() {
            if si > cutoff * smax {
                let col = self.u.column(i);
                proj += col * col.dot(&ev);
            }
        }
        let en = ev.norm();
        if en > 0.0 {
            (ev - proj).norm() / en
        } else {
            0.0
        }
    }
    /// Jᵀ(JJᵀ + μ²I)⁻¹ e (μ = 0: J⁺ e with singular values below
    /// `cutoff`·σ_max dropped).
    pub fn solve(&self, e: &[f64], mu: f64, cutoff: f64) -> Vec<f64> {
        let smax = self.max();
        let ue = self.u.transpose() * DVector::from_column_slice(e);
        let w = DVector::from_iterator(
            self.s.len(),
            self.s.iter().enumerate().map(|(i, &si)| {
                if mu > 0.0 {
                    si / (si * si + mu * mu) * ue[i]
                } else if si > cutoff * smax {
                    ue[i] / si
                } else {
                    0.0
                }
            }),
        );
        (self.vt.transpose() * w).as_slice().to_vec()
    }
}
