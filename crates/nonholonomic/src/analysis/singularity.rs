//! Configuration singularities (seed 001, §5): controls at which the Gramian
//! M of eq. (7) is rank deficient, and the singular extremal behind them.
//!
//! A control u is singular iff M has a null vector p(T); then p(t) with
//! p(t)ᵀ = p(T)ᵀ Φ(T, t) solves the adjoint equation of the Hamiltonian
//! system (15)/(16), and (u, q, p) is a singular extremal:
//! p(t)ᵀ G(q(t)) = 0 and H = p(t)ᵀ f(q(t)) = const along it.

use nalgebra::{DMatrix, SymmetricEigen};
use serde::Serialize;

use crate::error::{Error, Result};
use crate::param::Parametrization;
use crate::plan::EndpointMap;
use crate::sim::{self, IntegratorOptions};
use crate::system::{ControlAffine, Evaluator};

/// Options of [`configuration_singularity`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, serde::Deserialize)]
pub struct SingularityOptions {
    /// The control is singular when λ_min(M)/λ_max(M) < `rank_tol` (default 1e-10).
    pub rank_tol: f64,
    /// Sample times for the extremal check (default 64).
    pub samples: usize,
    /// Integrator tolerances.
    pub integrator: IntegratorOptions,
}

impl Default for SingularityOptions {
    fn default() -> Self {
        Self {
            rank_tol: 1e-10,
            samples: 64,
            integrator: IntegratorOptions::default(),
        }
    }
}

/// The extremal conditions checked along the adjoint.
#[derive(Debug, Clone, PartialEq, Serialize, serde::Deserialize)]
pub struct ExtremalCheck {
    /// max over t of |p(t)ᵀ G(q(t))| / (|p(t)| ‖G(q(t))‖): 0 on a singular extremal.
    pub max_p_g: f64,
    /// max over t of |p(t)ᵀ f(q(t)) − p(0)ᵀ f(q₀)| / max(|p||f|, 1e-300): the
    /// Hamiltonian is constant on a singular extremal.
    pub hamiltonian_variation: f64,
    /// |p(T) from the Hamiltonian integration − the Gramian's null vector|.
    pub adjoint_consistency: f64,
}

/// The Gramian's spectrum along a control, and the adjoint when singular.
#[derive(Debug, Clone, PartialEq, Serialize, serde::Deserialize)]
pub struct SingularityReport {
    /// Eigenvalues (= singular values) of the Gramian M, decreasing; with a
    /// quaternion block, of its tangent form P M Pᵀ, P = E(q(T))⁺ (k of
    /// them: the conserved |q| is no null direction).
    pub gramian_singular_values: Vec<f64>,
    /// λ_min/λ_max.
    pub ratio: f64,
    /// Whether `ratio` < `rank_tol`.
    pub singular: bool,
    /// The unit null vector p(T) of M (when singular).
    pub adjoint_final: Option<Vec<f64>>,
    /// p(0) = Φ(T, 0)ᵀ p(T) (when singular).
    pub adjoint_initial: Option<Vec<f64>>,
    /// The extremal conditions along (q, p) (when singular).
    pub extremal: Option<ExtremalCheck>,
}

/// The Gramian of eq. (7) along u = Φλ from `q0`, its rank decision and,
/// when singular, the adjoint direction with the singular-extremal checks.
pub fn configuration_singularity<M: ControlAffine + ?Sized>(
    sys: &M,
    param: &Parametrization,
    lambda: &[f64],
    q0: &[f64],
    opts: &SingularityOptions,
) -> Result<SingularityReport> {
    if !(opts.rank_tol > 0.0 && opts.rank_tol < 1.0) {
        return Err(Error::InvalidOption {
            what: "rank tolerance".into(),
            reason: format!("{} must be in (0, 1)", opts.rank_tol),
        });
    }
    let n = sys.nx();
    let map = EndpointMap::new(sys, param, q0, opts.integrator)?;
    let mut m = map.gramian(lambda)?;
    // On a state space with a quaternion block the Gramian is taken in the
    // tangent space at q(T): M_T = P M Pᵀ with P = E(q(T))⁺ (k × n), so that
    // the conserved |q| is not a spurious null direction; P = I otherwise.
    let space = sys.state_space();
    let tangent_map = if space.is_flat() {
        None
    } else {
        let qt = map.eval(lambda)?;
        let p = space.to_tangent_matrix(&qt)?;
        m = &p * m * p.transpose();
        Some(p)
    };
    let kdim = m.nrows();
    let sym = (&m + m.transpose()) * 0.5;
    let eig = SymmetricEigen::new(sym);
    let mut order: Vec<usize> = (0..kdim).collect();
    order.sort_by(|&a, &b| eig.eigenvalues[b].total_cmp(&eig.eigenvalues[a]));
    let values: Vec<f64> = order.iter().map(|&i| eig.eigenvalues[i].max(0.0)).collect();
    let max = values.first().copied().unwrap_or(0.0);
    let min = values.last().copied().unwrap_or(0.0);
    let ratio = if max > 0.0 { min / max } else { 0.0 };
    let singular = ratio < opts.rank_tol;
    let mut report = SingularityReport {
        gramian_singular_values: values,
        ratio,
        singular,
        adjoint_final: None,
        adjoint_initial: None,
        extremal: None,
    };
    if !singular {
        return Ok(report);
    }
    let k = order[kdim - 1];
    let p_t: Vec<f64> = match &tangent_map {
        // The tangent covector pulled back to the coordinates, Pᵀ p_T.
        Some(p) => {
            let v = p.transpose() * eig.eigenvectors.column(k);
            let len = v.norm();
            v.iter().map(|x| x / len).collect()
        }
        None => eig.eigenvectors.column(k).iter().copied().collect(),
    };
    let t_end = param.horizon();
    let phi = sim::fundamental_matrices(sys, param, lambda, q0, &[t_end], &opts.integrator)?;
    let phi_t: &DMatrix<f64> = &phi[0];
    let p0: Vec<f64> = (phi_t.transpose() * nalgebra::DVector::from_column_slice(&p_t))
        .iter()
        .copied()
        .collect();
    let samples = opts.samples.max(2);
    let times: Vec<f64> = (0..=samples)
        .map(|i| t_end * i as f64 / samples as f64)
        .collect();
    let path = sim::hamiltonian(sys, param, lambda, q0, &p0, &times, &opts.integrator)?;
    let ev = Evaluator::new(sys);
    let mm = sys.nu();
    let (mut f, mut g) = (vec![0.0; n], vec![0.0; n * mm]);
    let zero_u = vec![0.0; mm];
    let (mut max_pg, mut h_var) = (0.0_f64, 0.0_f64);
    let mut h0 = None;
    for (q, p) in &path {
        ev.velocity(q, &zero_u, &mut f, Some(&mut g));
        let pn = p.iter().map(|x| x * x).sum::<f64>().sqrt();
        let gn = g.iter().map(|x| x * x).sum::<f64>().sqrt();
        for j in 0..mm {
            let pg: f64 = (0..n).map(|i| p[i] * g[i * mm + j]).sum();
            max_pg = max_pg.max(pg.abs() / (pn * gn).max(f64::MIN_POSITIVE));
        }
        let h: f64 = p.iter().zip(&f).map(|(a, b)| a * b).sum();
        let fnorm = f.iter().map(|x| x * x).sum::<f64>().sqrt();
        let h_ref = *h0.get_or_insert(h);
        h_var = h_var.max((h - h_ref).abs() / (pn * fnorm).max(1e-300).max(f64::MIN_POSITIVE));
    }
    let p_end = &path[path.len() - 1].1;
    let consistency = p_end
        .iter()
        .zip(&p_t)
        .map(|(a, b)| (a - b).powi(2))
        .sum::<f64>()
        .sqrt();
    report.adjoint_final = Some(p_t);
    report.adjoint_initial = Some(p0);
    report.extremal = Some(ExtremalCheck {
        max_p_g: max_pg,
        hamiltonian_variation: if h_var.is_finite() { h_var } else { 0.0 },
        adjoint_consistency: consistency,
    });
    Ok(report)
}
