//! Static feedback equivalence (seed 001, eqs. (17)–(18)).
//!
//! A transform is a state map z = Φ(q) with a feedback. Following the
//! paper's printed transformations it gives the **new control from the old
//! one**, v = α'(q) + β'(q) u; eq. (17) writes the inverse, u = α(q) + β(q) v
//! with α = −β'⁻¹α', β = β'⁻¹ ([`to_eq17`]). A system q' = f + G u is then
//! transformed into z' = f̃(z) + G̃(z) v with, at z = Φ(q),
//! f̃ = DΦ·(f − G β'⁻¹ α') and G̃ = DΦ·G·β'⁻¹, and eq. (18) reads
//! DΦ·f = f̃∘Φ + G̃∘Φ·α', DΦ·G = G̃∘Φ·β'. DΦ is exact (forward-mode AD).

use num_dual::Dual64;
use serde::Serialize;

use crate::error::{Error, Result, check_vector};
use crate::system::{ControlAffine, Scalar};

/// A state map z = Φ(q) with a new-from-old feedback v = α'(q) + β'(q) u.
pub trait FeedbackTransform {
    /// State dimension n (of q and z).
    fn nx(&self) -> usize;
    /// Number m of inputs.
    fn nu(&self) -> usize;
    /// z = Φ(q), generic so that DΦ is exact.
    fn state_map<S: Scalar>(&self, q: &[S], z: &mut [S]);
    /// α'(q) (m entries) and β'(q) (m × m, row-major) of v = α' + β' u.
    fn feedback(&self, q: &[f64], alpha: &mut [f64], beta: &mut [f64]);
}

/// Solve the small dense system `a x = b` (Gaussian elimination with partial
/// pivoting); `None` when `a` is singular.
fn solve(a: &[f64], b: &[f64], m: usize) -> Option<Vec<f64>> {
    let mut a = a.to_vec();
    let mut x = b.to_vec();
    for c in 0..m {
        let p = (c..m).max_by(|&i, &j| a[i * m + c].abs().total_cmp(&a[j * m + c].abs()))?;
        if a[p * m + c].abs() <= 1e-300 {
            return None;
        }
        for k in 0..m {
            a.swap(c * m + k, p * m + k);
        }
        x.swap(c, p);
        for r in (c + 1)..m {
            let f = a[r * m + c] / a[c * m + c];
            for k in c..m {
                a[r * m + k] -= f * a[c * m + k];
            }
            x[r] -= f * x[c];
        }
    }
    for c in (0..m).rev() {
        let s: f64 = ((c + 1)..m).map(|k| a[c * m + k] * x[k]).sum();
        x[c] = (x[c] - s) / a[c * m + c];
    }
    Some(x)
}

/// The inverse of β' (row-major), or `None` where it is singular.
fn inverse(beta: &[f64], m: usize) -> Option<Vec<f64>> {
    let mut inv = vec![0.0; m * m];
    for j in 0..m {
        let e: Vec<f64> = (0..m).map(|i| if i == j { 1.0 } else { 0.0 }).collect();
        let col = solve(beta, &e, m)?;
        for i in 0..m {
            inv[i * m + j] = col[i];
        }
    }
    Some(inv)
}

/// Eq. (17)'s form u = α + β v of a new-from-old feedback v = α' + β' u.
pub fn to_eq17(alpha_new: &[f64], beta_new: &[f64]) -> Result<(Vec<f64>, Vec<f64>)> {
    let m = alpha_new.len();
    let binv = inverse(beta_new, m).ok_or_else(|| Error::InvalidOption {
        what: "feedback".into(),
        reason: "β' is singular here, so the feedback is not invertible".into(),
    })?;
    let alpha = (0..m)
        .map(|i| -(0..m).map(|k| binv[i * m + k] * alpha_new[k]).sum::<f64>())
        .collect();
    Ok((alpha, binv))
}

/// DΦ(q), row-major n × n, by forward-mode AD.
pub fn jacobian<T: FeedbackTransform + ?Sized>(t: &T, q: &[f64]) -> Vec<f64> {
    let n = t.nx();
    let mut d = vec![0.0; n * n];
    let mut z = vec![Dual64::from(0.0); n];
    for k in 0..n {
        let qd: Vec<Dual64> = (0..n)
            .map(|i| Dual64::new(q[i], if i == k { 1.0 } else { 0.0 }))
            .collect();
        t.state_map(&qd, &mut z);
        for i in 0..n {
            d[i * n + k] = z[i].eps;
        }
    }
    d
}

/// The transformed system at z = Φ(q): (z, f̃(z), G̃(z) row-major n × m).
pub fn transformed_at<M: ControlAffine + ?Sized, T: FeedbackTransform + ?Sized>(
    sys: &M,
    t: &T,
    q: &[f64],
) -> Result<(Vec<f64>, Vec<f64>, Vec<f64>)> {
    let (n, m) = (sys.nx(), sys.nu());
    check_vector("point", q, n)?;
    if t.nx() != n || t.nu() != m {
        return Err(Error::Dimension {
            what: "transform".into(),
            expected: n,
            got: t.nx(),
        });
    }
    let (mut f, mut g) = (vec![0.0; n], vec![0.0; n * m]);
    sys.fields(q, &mut f, &mut g);
    let (mut a, mut b) = (vec![0.0; m], vec![0.0; m * m]);
    t.feedback(q, &mut a, &mut b);
    let (alpha, beta) = to_eq17(&a, &b)?;
    let d = jacobian(t, q);
    let mut z = vec![0.0; n];
    t.state_map(q, &mut z);
    // f̃ = DΦ(f + G α), G̃ = DΦ G β (eq. (17) form u = α + β v).
    let drift: Vec<f64> = (0..n)
        .map(|i| f[i] + (0..m).map(|j| g[i * m + j] * alpha[j]).sum::<f64>())
        .collect();
    let ft: Vec<f64> = (0..n)
        .map(|i| (0..n).map(|k| d[i * n + k] * drift[k]).sum())
        .collect();
    let mut gt = vec![0.0; n * m];
    for i in 0..n {
        for j in 0..m {
            gt[i * m + j] = (0..n)
                .map(|k| d[i * n + k] * (0..m).map(|l| g[k * m + l] * beta[l * m + j]).sum::<f64>())
                .sum();
        }
    }
    Ok((z, ft, gt))
}

/// The residual of eq. (18) at one point.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, serde::Deserialize)]
pub struct EquivalenceResidual {
    /// max |DΦ·f − f̃∘Φ − G̃∘Φ·α'| relative to max(1, |DΦ·f|).
    pub drift: f64,
    /// max |DΦ·G − G̃∘Φ·β'| relative to max(1, |DΦ·G|).
    pub inputs: f64,
}

impl EquivalenceResidual {
    /// The larger of the two.
    pub fn max(&self) -> f64 {
        self.drift.max(self.inputs)
    }
}

/// Eq. (18) for `from` → `to` under `t` at `q`: how far `t` is from bringing
/// `from` into `to` there.
pub fn equivalence_residual<A, B, T>(
    from: &A,
    to: &B,
    t: &T,
    q: &[f64],
) -> Result<EquivalenceResidual>
where
    A: ControlAffine + ?Sized,
    B: ControlAffine + ?Sized,
    T: FeedbackTransform + ?Sized,
{
    let (n, m) = (from.nx(), from.nu());
    check_vector("point", q, n)?;
    if to.nx() != n || to.nu() != m || t.nx() != n || t.nu() != m {
        return Err(Error::Dimension {
            what: "target system or transform".into(),
            expected: n,
            got: to.nx(),
        });
    }
    let (mut f, mut g) = (vec![0.0; n], vec![0.0; n * m]);
    from.fields(q, &mut f, &mut g);
    let mut z = vec![0.0; n];
    t.state_map(q, &mut z);
    let (mut ft, mut gt) = (vec![0.0; n], vec![0.0; n * m]);
    to.fields(&z, &mut ft, &mut gt);
    let (mut a, mut b) = (vec![0.0; m], vec![0.0; m * m]);
    t.feedback(q, &mut a, &mut b);
    let d = jacobian(t, q);
    let (mut rd, mut sd, mut ri, mut si) = (0.0_f64, 1.0_f64, 0.0_f64, 1.0_f64);
    for i in 0..n {
        let dphi_f: f64 = (0..n).map(|k| d[i * n + k] * f[k]).sum();
        let rhs = ft[i] + (0..m).map(|j| gt[i * m + j] * a[j]).sum::<f64>();
        rd = rd.max((dphi_f - rhs).abs());
        sd = sd.max(dphi_f.abs());
        for j in 0..m {
            let dphi_g: f64 = (0..n).map(|k| d[i * n + k] * g[k * m + j]).sum();
            let rhs: f64 = (0..m).map(|l| gt[i * m + l] * b[l * m + j]).sum();
            ri = ri.max((dphi_g - rhs).abs());
            si = si.max(dphi_g.abs());
        }
    }
    Ok(EquivalenceResidual {
        drift: rd / sd,
        inputs: ri / si,
    })
}

/// Φ₂ ∘ Φ₁ with the composed feedback v = α₂'(Φ₁q) + β₂'(Φ₁q)(α₁'(q) + β₁'(q)u).
#[derive(Debug, Clone, Copy)]
pub struct Composed<T1, T2>(pub T1, pub T2);

impl<T1: FeedbackTransform, T2: FeedbackTransform> FeedbackTransform for Composed<T1, T2> {
    fn nx(&self) -> usize {
        self.0.nx()
    }
    fn nu(&self) -> usize {
        self.0.nu()
    }
    fn state_map<S: Scalar>(&self, q: &[S], z: &mut [S]) {
        let mut mid = vec![S::from(0.0); self.0.nx()];
        self.0.state_map(q, &mut mid);
        self.1.state_map(&mid, z);
    }
    fn feedback(&self, q: &[f64], alpha: &mut [f64], beta: &mut [f64]) {
        let m = self.nu();
        let mut mid = vec![0.0; self.0.nx()];
        self.0.state_map(q, &mut mid);
        let (mut a1, mut b1) = (vec![0.0; m], vec![0.0; m * m]);
        let (mut a2, mut b2) = (vec![0.0; m], vec![0.0; m * m]);
        self.0.feedback(q, &mut a1, &mut b1);
        self.1.feedback(&mid, &mut a2, &mut b2);
        for i in 0..m {
            alpha[i] = a2[i] + (0..m).map(|k| b2[i * m + k] * a1[k]).sum::<f64>();
            for j in 0..m {
                beta[i * m + j] = (0..m).map(|k| b2[i * m + k] * b1[k * m + j]).sum();
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn eq17_inverts_the_feedback() {
        let (a, b) = ([0.3, -1.0], [2.0, 1.0, -1.0, 3.0]);
        let (alpha, beta) = to_eq17(&a, &b).expect("invertible");
        // v = a + b u and u = alpha + beta v compose to the identity.
        let u = [0.7, -0.2];
        let v: Vec<f64> = (0..2)
            .map(|i| a[i] + b[i * 2] * u[0] + b[i * 2 + 1] * u[1])
            .collect();
        let back: Vec<f64> = (0..2)
            .map(|i| alpha[i] + beta[i * 2] * v[0] + beta[i * 2 + 1] * v[1])
            .collect();
        assert!((back[0] - u[0]).abs() < 1e-14 && (back[1] - u[1]).abs() < 1e-14);
        assert!(to_eq17(&a, &[1.0, 2.0, 2.0, 4.0]).is_err());
    }
}
