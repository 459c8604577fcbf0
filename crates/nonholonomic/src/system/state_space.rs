//! State spaces that know their geometry: a product of blocks (Euclidean
//! spaces, angles, unit quaternions), each with its configuration dimension
//! (coordinates stored) and tangent dimension (directions of motion).
//!
//! For a state q ∈ M (n coordinates) with tangent space T_qM ≅ ℝᵏ:
//!
//! - [`StateSpace::integrate`]: q ⊕ v, the point reached from q along v ∈ ℝᵏ;
//! - [`StateSpace::difference`]: q₁ ⊖ q₀ = v with q₀ ⊕ v = q₁;
//! - [`StateSpace::tangent_basis`]: E(q) (n × k) with q̇ = E(q) v;
//! - [`StateSpace::to_tangent`]: its left inverse, v = E(q)⁺ q̇.
//!
//! Quaternion blocks use the body-frame convention of the Chaplygin
//! kinematics q̇ = ½ q ⊗ (0, ω): q ⊕ v = q ⊗ exp(v/2), q₁ ⊖ q₀ =
//! 2 log(q₀* ⊗ q₁) (the shorter of the two rotations, q and −q being the
//! same attitude), E(q) v = ½ q ⊗ (0, v) and v = 2 Im(q* ⊗ q̇) / |q|².

use nalgebra::DMatrix;
use num_dual::Dual64;
use serde::{Deserialize, Serialize};

use super::{Scalar, wrap_angle};
use crate::error::{Error, Result, check_vector};

/// One factor of a [`StateSpace`].
#[non_exhaustive]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Block {
    /// ℝᵈ: d coordinates, d tangent directions, q ⊕ v = q + v.
    Euclidean(usize),
    /// An angle θ (mod 2π): 1 coordinate, q ⊕ v = θ + v, q₁ ⊖ q₀ =
    /// wrap(θ₁ − θ₀) ∈ (−π, π].
    Angle,
    /// A unit quaternion (w, x, y, z) ∈ S³: 4 coordinates, 3 tangent
    /// directions (the body angular velocity ω, q̇ = ½ q ⊗ (0, ω)).
    UnitQuaternion,
}

impl Block {
    /// Number of coordinates the block stores.
    pub fn config_dim(self) -> usize {
        match self {
            Block::Euclidean(d) => d,
            Block::Angle => 1,
            Block::UnitQuaternion => 4,
        }
    }
    /// Dimension of its tangent space.
    pub fn tangent_dim(self) -> usize {
        match self {
            Block::Euclidean(d) => d,
            Block::Angle => 1,
            Block::UnitQuaternion => 3,
        }
    }
}

/// A product M = B₁ × B₂ × … of [`Block`]s; the state stores the blocks'
/// coordinates one after the other, and so does a tangent vector.
///
/// ```
/// use nonholonomic::system::{Block, StateSpace};
/// // S³ × ℝ² × ℝ³: the attitude, contact position and angular velocity of a ball.
/// let s = StateSpace::new([Block::UnitQuaternion, Block::Euclidean(5)]);
/// assert_eq!((s.config_dim(), s.tangent_dim()), (9, 8));
/// let q0 = [1.0, 0.0, 0.0, 0.0, 1.0, 2.0, 0.0, 0.0, 0.0];
/// let v = [0.0, 0.0, 0.3, 0.1, 0.0, 0.0, 0.0, 0.0];
/// let q1 = s.integrate(&q0, &v)?;
/// assert!((q1[0] - 0.15f64.cos()).abs() < 1e-15 && (q1[3] - 0.15f64.sin()).abs() < 1e-15);
/// let back = s.difference(&q1, &q0)?;
/// assert!(back.iter().zip(&v).all(|(a, b)| (a - b).abs() < 1e-15));
/// # Ok::<(), nonholonomic::Error>(())
/// ```
#[derive(Debug, Clone, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct StateSpace {
    blocks: Vec<Block>,
}

/// sin(θ/2)/θ, with its Taylor series near 0.
fn sinc_half(th: f64) -> f64 {
    if th < 1e-4 {
        0.5 - th * th / 48.0
    } else {
        (0.5 * th).sin() / th
    }
}

/// p ⊗ q (Hamilton product), generic.
fn qmul<S: Scalar>(p: &[S; 4], q: &[S; 4]) -> [S; 4] {
    [
        p[0] * q[0] - p[1] * q[1] - p[2] * q[2] - p[3] * q[3],
        p[0] * q[1] + p[1] * q[0] + p[2] * q[3] - p[3] * q[2],
        p[0] * q[2] - p[1] * q[3] + p[2] * q[0] + p[3] * q[1],
        p[0] * q[3] + p[1] * q[2] - p[2] * q[1] + p[3] * q[0],
    ]
}

fn quat(q: &[f64]) -> [f64; 4] {
    [q[0], q[1], q[2], q[3]]
}

fn conj<S: Scalar>(q: &[S; 4]) -> [S; 4] {
    [q[0], -q[1], -q[2], -q[3]]
}

/// 2 log(p / |p|) for p ≠ 0, taking the sign of p with w ≥ 0 (rotation
/// angle ≤ π): z = 2 atan2(|v|, w) v/|v|, with the series
/// 2/w (1 − t²/3 + t⁴/5), t = |v|/w, near v = 0 (exact derivatives there).
fn log2<S: Scalar>(p: &[S; 4]) -> [S; 3] {
    let sign = S::from(if p[0].re() < 0.0 { -1.0 } else { 1.0 });
    let w = p[0] * sign;
    let v = [p[1] * sign, p[2] * sign, p[3] * sign];
    let s2 = v[0] * v[0] + v[1] * v[1] + v[2] * v[2];
    // The norm |p| cancels in atan2(|v|, w) and in v/|v|, and in the series
    // through t = |v|/w; only the factor 1/w carries it, so keep it exact.
    let factor = if s2.re() < 1e-12 * (w.re() * w.re()) {
        let t2 = s2 / (w * w);
        S::from(2.0) / w * (S::from(1.0) - t2 / S::from(3.0) + t2 * t2 / S::from(5.0))
    } else {
        let s = s2.sqrt();
        S::from(2.0) * s.atan2(w) / s
    };
    [factor * v[0], factor * v[1], factor * v[2]]
}

impl StateSpace {
    /// The product of `blocks` (empty Euclidean blocks are dropped).
    pub fn new(blocks: impl IntoIterator<Item = Block>) -> Self {
        Self {
            blocks: blocks
                .into_iter()
                .filter(|b| *b != Block::Euclidean(0))
                .collect(),
        }
    }

    /// ℝⁿ.
    pub fn euclidean(n: usize) -> Self {
        Self::new([Block::Euclidean(n)])
    }

    /// The space of n coordinates, coordinate i an [`Block::Angle`] where
    /// `is_angle[i]`; consecutive non-angles merge into one Euclidean block.
    pub fn from_angle_flags(is_angle: &[bool]) -> Self {
        let mut blocks = Vec::new();
        let mut run = 0;
        for &a in is_angle {
            if a {
                if run > 0 {
                    blocks.push(Block::Euclidean(run));
                    run = 0;
                }
                blocks.push(Block::Angle);
            } else {
                run += 1;
            }
        }
        if run > 0 {
            blocks.push(Block::Euclidean(run));
        }
        Self { blocks }
    }

    /// The blocks, in state order.
    pub fn blocks(&self) -> &[Block] {
        &self.blocks
    }

    /// Number n of coordinates, Σ config_dim(Bᵢ).
    pub fn config_dim(&self) -> usize {
        self.blocks.iter().map(|b| b.config_dim()).sum()
    }

    /// Dimension k of the tangent space, Σ tangent_dim(Bᵢ).
    pub fn tangent_dim(&self) -> usize {
        self.blocks.iter().map(|b| b.tangent_dim()).sum()
    }

    /// Whether the coordinates are the tangent coordinates (no quaternion
    /// block): then E(q) = I, q ⊕ v = q + v and q₁ ⊖ q₀ = q₁ − q₀ up to
    /// angle wrapping.
    pub fn is_flat(&self) -> bool {
        !self.blocks.contains(&Block::UnitQuaternion)
    }

    /// The same space with every angle unwrapped (an angle block becomes
    /// ℝ¹): for goals reached without reduction modulo 2π.
    pub fn lifted(&self) -> Self {
        Self::new(self.blocks.iter().map(|b| match b {
            Block::Angle => Block::Euclidean(1),
            other => *other,
        }))
    }

    /// (block, coordinate offset, tangent offset) of every block.
    fn layout(&self) -> impl Iterator<Item = (Block, usize, usize)> + '_ {
        self.blocks.iter().scan((0, 0), |(c, t), b| {
            let item = (*b, *c, *t);
            *c += b.config_dim();
            *t += b.tangent_dim();
            Some(item)
        })
    }

    fn check_point(&self, what: &str, q: &[f64]) -> Result<()> {
        check_vector(what, q, self.config_dim())?;
        for (b, c, _) in self.layout() {
            if b == Block::UnitQuaternion {
                let n2: f64 = q[c..c + 4].iter().map(|x| x * x).sum();
                if n2 < 1e-300 {
                    return Err(Error::InvalidOption {
                        what: format!("{what} (quaternion at coordinates {}..{})", c, c + 4),
                        reason: "it is zero; a quaternion state needs |q| > 0 (normally 1)".into(),
                    });
                }
            }
        }
        Ok(())
    }

    /// q ⊕ v: Euclidean and angle blocks q + v; quaternion blocks
    /// q ⊗ exp(v/2), exp(v/2) = (cos(|v|/2), sin(|v|/2) v/|v|), which keeps
    /// |q|. Errors on wrong lengths, non-finite entries or a zero quaternion.
    pub fn integrate(&self, q: &[f64], v: &[f64]) -> Result<Vec<f64>> {
        self.check_point("state", q)?;
        check_vector("tangent vector", v, self.tangent_dim())?;
        let mut out = q.to_vec();
        for (b, c, t) in self.layout() {
            match b {
                Block::UnitQuaternion => {
                    let w = [v[t], v[t + 1], v[t + 2]];
                    let th = (w[0] * w[0] + w[1] * w[1] + w[2] * w[2]).sqrt();
                    let s = sinc_half(th);
                    let e = [(0.5 * th).cos(), s * w[0], s * w[1], s * w[2]];
                    out[c..c + 4].copy_from_slice(&qmul(&quat(&q[c..]), &e));
                }
                _ => {
                    for i in 0..b.tangent_dim() {
                        out[c + i] = q[c + i] + v[t + i];
                    }
                }
            }
        }
        Ok(out)
    }

    /// q₁ ⊖ q₀: the tangent vector v at q₀ with q₀ ⊕ v = q₁ — Euclidean
    /// blocks q₁ − q₀, angles wrap(q₁ − q₀) ∈ (−π, π], quaternion blocks
    /// 2 log(q₀* ⊗ q₁ / |q₀* ⊗ q₁|) with |v| ≤ π (the short way: ±q₁ give the
    /// same v).
    pub fn difference(&self, q1: &[f64], q0: &[f64]) -> Result<Vec<f64>> {
        self.check_point("state", q1)?;
        self.check_point("reference state", q0)?;
        Ok(self.difference_generic(q1, q0))
    }

    /// [`StateSpace::difference`] generic in q₁ (inputs not checked).
    fn difference_generic<S: Scalar>(&self, q1: &[S], q0: &[f64]) -> Vec<S> {
        let mut out = vec![S::from(0.0); self.tangent_dim()];
        for (b, c, t) in self.layout() {
            match b {
                Block::UnitQuaternion => {
                    let a = conj(&quat(&q0[c..]).map(S::from));
                    let p = qmul(&a, &[q1[c], q1[c + 1], q1[c + 2], q1[c + 3]]);
                    out[t..t + 3].copy_from_slice(&log2(&p));
                }
                Block::Angle => {
                    let d = q1[c] - S::from(q0[c]);
                    // wrap(d) = d − 2πk: the derivative is that of d.
                    out[t] = d + S::from(wrap_angle(d.re()) - d.re());
                }
                _ => {
                    for i in 0..b.tangent_dim() {
                        out[t + i] = q1[c + i] - S::from(q0[c + i]);
                    }
                }
            }
        }
        out
    }

    /// ∂(q₁ ⊖ q₀)/∂q₁ (k × n), exact by forward-mode AD: the Jacobian of a
    /// goal error e(q) = q ⊖ q_d.
    pub fn difference_jacobian(&self, q1: &[f64], q0: &[f64]) -> Result<DMatrix<f64>> {
        self.check_point("state", q1)?;
        self.check_point("reference state", q0)?;
        let (n, k) = (self.config_dim(), self.tangent_dim());
        let mut d = DMatrix::zeros(k, n);
        for j in 0..n {
            let qd: Vec<Dual64> = q1
                .iter()
                .enumerate()
                .map(|(i, x)| Dual64::new(*x, if i == j { 1.0 } else { 0.0 }))
                .collect();
            for (i, e) in self.difference_generic(&qd, q0).iter().enumerate() {
                d[(i, j)] = e.eps;
            }
        }
        Ok(d)
    }

    /// Σᵢ wᵢ ∂²(q₁ ⊖ q₀)ᵢ/∂q₁² (n × n), exact by nested forward-mode AD
    /// (hyper-dual numbers): the curvature of a goal error e(q) = q ⊖ q_d
    /// weighted by the multipliers of a constrained problem.
    pub fn difference_hessian(&self, q1: &[f64], q0: &[f64], w: &[f64]) -> Result<DMatrix<f64>> {
        self.check_point("state", q1)?;
        self.check_point("reference state", q0)?;
        crate::error::check_vector("weights", w, self.tangent_dim())?;
        let n = self.config_dim();
        let mut h = DMatrix::zeros(n, n);
        for k in 0..n {
            for l in k..n {
                let qh: Vec<num_dual::HyperDual64> = q1
                    .iter()
                    .enumerate()
                    .map(|(i, x)| {
                        num_dual::HyperDual64::new(
                            *x,
                            if i == k { 1.0 } else { 0.0 },
                            if i == l { 1.0 } else { 0.0 },
                            0.0,
                        )
                    })
                    .collect();
                let v: f64 = self
                    .difference_generic(&qh, q0)
                    .iter()
                    .zip(w)
                    .map(|(e, wi)| e.eps1eps2 * wi)
                    .sum();
                h[(k, l)] = v;
                h[(l, k)] = v;
            }
        }
        Ok(h)
    }

    /// E(q) (n × k) with q̇ = E(q) v: identity on Euclidean and angle blocks;
    /// on a quaternion block the columns ½ q ⊗ (0, eⱼ), j = 1, 2, 3
    /// (q̇ = ½ q ⊗ (0, ω)).
    pub fn tangent_basis(&self, q: &[f64]) -> Result<DMatrix<f64>> {
        self.check_point("state", q)?;
        let mut e = DMatrix::zeros(self.config_dim(), self.tangent_dim());
        for (b, c, t) in self.layout() {
            match b {
                Block::UnitQuaternion => {
                    let qq = quat(&q[c..]);
                    for j in 0..3 {
                        let mut ej = [0.0; 4];
                        ej[1 + j] = 0.5;
                        let col = qmul(&qq, &ej);
                        for (i, x) in col.iter().enumerate() {
                            e[(c + i, t + j)] = *x;
                        }
                    }
                }
                _ => {
                    for i in 0..b.tangent_dim() {
                        e[(c + i, t + i)] = 1.0;
                    }
                }
            }
        }
        Ok(e)
    }

    /// The tangent coordinates v of a velocity q̇ at q, the left inverse of
    /// [`StateSpace::tangent_basis`] (v = E(q)⁺ q̇): identity on Euclidean and
    /// angle blocks; on a quaternion block ω = 2 Im(q* ⊗ q̇) / |q|² (= 2
    /// Im(q* ⊗ q̇) for unit q; the radial part q·q̇ is dropped).
    pub fn to_tangent(&self, q: &[f64], qdot: &[f64]) -> Result<Vec<f64>> {
        self.check_point("state", q)?;
        check_vector("velocity", qdot, self.config_dim())?;
        let mut v = vec![0.0; self.tangent_dim()];
        for (b, c, t) in self.layout() {
            match b {
                Block::UnitQuaternion => {
                    let qq = quat(&q[c..]);
                    let n2: f64 = qq.iter().map(|x| x * x).sum();
                    let p = qmul(&conj(&qq), &quat(&qdot[c..]));
                    for j in 0..3 {
                        v[t + j] = 2.0 * p[1 + j] / n2;
                    }
                }
                _ => v[t..t + b.tangent_dim()].copy_from_slice(&qdot[c..c + b.tangent_dim()]),
            }
        }
        Ok(v)
    }

    /// The matrix E(q)⁺ (k × n) of [`StateSpace::to_tangent`]: v = E(q)⁺ q̇,
    /// E(q)⁺ E(q) = I; a covector p on the tangent space pulls back to the
    /// coordinates as E(q)⁺ᵀ p.
    pub fn to_tangent_matrix(&self, q: &[f64]) -> Result<DMatrix<f64>> {
        let n = self.config_dim();
        let mut p = DMatrix::zeros(self.tangent_dim(), n);
        let mut e = vec![0.0; n];
        for j in 0..n {
            e[j] = 1.0;
            for (i, v) in self.to_tangent(q, &e)?.into_iter().enumerate() {
                p[(i, j)] = v;
            }
            e[j] = 0.0;
        }
        Ok(p)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;
    use std::f64::consts::PI;

    fn chaplygin_like() -> StateSpace {
        StateSpace::new([
            Block::UnitQuaternion,
            Block::Euclidean(2),
            Block::Angle,
            Block::Euclidean(1),
        ])
    }

    fn unit(q: [f64; 4]) -> [f64; 4] {
        let n = q.iter().map(|x| x * x).sum::<f64>().sqrt();
        q.map(|x| x / n)
    }

    #[test]
    fn dimensions_and_flags() {
        let s = StateSpace::from_angle_flags(&[false, false, true, true, false]);
        assert_eq!(
            s.blocks(),
            &[
                Block::Euclidean(2),
                Block::Angle,
                Block::Angle,
                Block::Euclidean(1)
            ]
        );
        assert_eq!((s.config_dim(), s.tangent_dim()), (5, 5));
        assert!(s.is_flat());
        let c = chaplygin_like();
        assert_eq!((c.config_dim(), c.tangent_dim()), (8, 7));
        assert!(!c.is_flat());
        assert_eq!(
            c.lifted().blocks(),
            &[
                Block::UnitQuaternion,
                Block::Euclidean(2),
                Block::Euclidean(1),
                Block::Euclidean(1)
            ]
        );
        assert_eq!(StateSpace::new([Block::Euclidean(0)]).config_dim(), 0);
    }

    #[test]
    fn serde_round_trip() {
        let c = chaplygin_like();
        let j = serde_json::to_string(&c).expect("serialize");
        assert_eq!(
            j,
            r#"{"blocks":["UnitQuaternion",{"Euclidean":2},"Angle",{"Euclidean":1}]}"#
        );
        let back: StateSpace = serde_json::from_str(&j).expect("deserialize");
        assert_eq!(back, c);
    }

    #[test]
    fn bad_input_is_a_typed_error() {
        let c = chaplygin_like();
        assert!(matches!(
            c.integrate(&[1.0; 7], &[0.0; 7]),
            Err(Error::Dimension { .. })
        ));
        assert!(matches!(
            c.integrate(&[1.0; 8], &[0.0; 8]),
            Err(Error::Dimension { .. })
        ));
        let zero = [0.0, 0.0, 0.0, 0.0, 1.0, 2.0, 3.0, 4.0];
        assert!(matches!(
            c.to_tangent(&zero, &[0.0; 8]),
            Err(Error::InvalidOption { .. })
        ));
        let mut nan = [1.0, 0.0, 0.0, 0.0, 1.0, 2.0, 3.0, 4.0];
        nan[5] = f64::NAN;
        assert!(matches!(
            c.difference(&nan, &nan),
            Err(Error::NonFinite { .. })
        ));
    }

    #[test]
    fn difference_hessian_matches_finite_differences_of_the_jacobian() {
        let c = chaplygin_like();
        let q0 = unit([0.9, 0.1, -0.3, 0.2]);
        let q1 = unit([0.7, -0.4, 0.5, 0.1]);
        let mut x: Vec<f64> = q1.to_vec();
        x.extend([0.3, -1.2, 0.4, 2.0]);
        let mut r: Vec<f64> = q0.to_vec();
        r.extend([0.0, 0.5, 0.1, 1.0]);
        let w: Vec<f64> = (0..c.tangent_dim()).map(|i| 0.3 * i as f64 - 0.7).collect();
        let h = c.difference_hessian(&x, &r, &w).expect("hessian");
        let n = x.len();
        let step = 1e-6;
        for k in 0..n {
            let mut xp = x.clone();
            let mut xm = x.clone();
            xp[k] += step;
            xm[k] -= step;
            let dp = c.difference_jacobian(&xp, &r).expect("jacobian");
            let dm = c.difference_jacobian(&xm, &r).expect("jacobian");
            for l in 0..n {
                let fd: f64 = (0..w.len())
                    .map(|i| w[i] * (dp[(i, l)] - dm[(i, l)]) / (2.0 * step))
                    .sum();
                assert!(
                    (h[(l, k)] - fd).abs() < 1e-7,
                    "({l}, {k}): {} vs {fd}",
                    h[(l, k)]
                );
            }
        }
        assert!(h.amax() > 0.1, "the quaternion block is curved");
        assert!(matches!(
            c.difference_hessian(&x, &r, &[0.0; 2]),
            Err(Error::Dimension { .. })
        ));
    }

    #[test]
    fn angles_wrap_and_quaternions_take_the_short_way() {
        let s = StateSpace::new([Block::Angle]);
        let d = s.difference(&[PI - 0.1], &[-PI + 0.1]).expect("diff");
        assert!((d[0] + 0.2).abs() < 1e-14, "{d:?}");
        let d = s.difference(&[3.0 * PI], &[0.0]).expect("diff");
        assert!((d[0] - PI).abs() < 1e-12, "wrapped to (−π, π]: {d:?}");
        let q = StateSpace::new([Block::UnitQuaternion]);
        let q0 = [1.0, 0.0, 0.0, 0.0];
        let q1 = [(0.2f64).cos(), 0.0, (0.2f64).sin(), 0.0];
        let minus = q1.map(|x| -x);
        let a = q.difference(&q1, &q0).expect("diff");
        let b = q.difference(&minus, &q0).expect("diff");
        assert!((a[1] - 0.4).abs() < 1e-15 && a[0] == 0.0 && a[2] == 0.0);
        assert_eq!(a, b);
        // Non-unit input: the same attitude.
        let c = q.difference(&q1.map(|x| 3.0 * x), &q0).expect("diff");
        assert!((c[1] - 0.4).abs() < 1e-15);
    }

    #[test]
    fn difference_jacobian_matches_finite_differences() {
        let c = chaplygin_like();
        let q0 = [0.5, 0.5, -0.5, 0.5, 1.0, 2.0, 3.0, 4.0];
        for q1 in [
            [0.6, 0.4, -0.3, 0.62, 1.1, 2.0, -3.0, 0.0],
            [0.5, 0.5, -0.5, 0.5, 1.0, 2.0, 3.0, 4.0], // at q₀ (series branch)
        ] {
            let d = c.difference_jacobian(&q1, &q0).expect("jac");
            let h = 1e-6;
            for j in 0..8 {
                let (mut p, mut m) = (q1, q1);
                p[j] += h;
                m[j] -= h;
                let (ep, em) = (
                    c.difference(&p, &q0).expect("p"),
                    c.difference(&m, &q0).expect("m"),
                );
                for i in 0..7 {
                    let fd = (ep[i] - em[i]) / (2.0 * h);
                    assert!(
                        (fd - d[(i, j)]).abs() < 1e-8,
                        "({i},{j}) {fd} vs {}",
                        d[(i, j)]
                    );
                }
            }
        }
        // Flat spaces: the identity.
        let f = StateSpace::from_angle_flags(&[false, true]);
        let d = f
            .difference_jacobian(&[1.0, 2.0], &[0.0, -3.0])
            .expect("jac");
        assert_eq!(d, DMatrix::identity(2, 2));
    }

    fn state() -> impl Strategy<Value = Vec<f64>> {
        (
            prop::array::uniform4(-1.0f64..1.0),
            prop::collection::vec(-10.0f64..10.0, 4),
        )
            .prop_filter("nonzero quaternion", |(q, _)| {
                q.iter().map(|x| x * x).sum::<f64>() > 0.01
            })
            .prop_map(|(q, rest)| unit(q).iter().chain(&rest).copied().collect())
    }

    fn tangent(max_rot: f64) -> impl Strategy<Value = Vec<f64>> {
        (
            prop::array::uniform3(-1.0f64..1.0),
            0.0..max_rot,
            prop::collection::vec(-3.0f64..3.0, 4),
        )
            .prop_map(|(axis, angle, rest)| {
                let n = axis.iter().map(|x| x * x).sum::<f64>().sqrt().max(1e-12);
                axis.iter()
                    .map(|x| x / n * angle)
                    .chain(rest)
                    .collect::<Vec<f64>>()
            })
    }

    proptest! {
        #[test]
        fn difference_inverts_integrate(q in state(), v in tangent(3.1)) {
            let c = chaplygin_like();
            let q1 = c.integrate(&q, &v).expect("integrate");
            let back = c.difference(&q1, &q).expect("difference");
            for i in 0..7 {
                // The angle (tangent index 5) comes back wrapped; |v₅| < π here.
                prop_assert!((back[i] - v[i]).abs() < 1e-9, "{i}: {} vs {}", back[i], v[i]);
            }
        }

        #[test]
        fn integrate_inverts_difference(q0 in state(), q1 in state()) {
            let c = chaplygin_like();
            let v = c.difference(&q1, &q0).expect("difference");
            prop_assert!(v[..3].iter().map(|x| x * x).sum::<f64>().sqrt() <= PI + 1e-12);
            prop_assert!(v[5].abs() <= PI);
            let q2 = c.integrate(&q0, &v).expect("integrate");
            // The same attitude (±q), the same angle mod 2π, the same rest.
            let dot: f64 = (0..4).map(|i| q1[i] * q2[i]).sum();
            prop_assert!((dot.abs() - 1.0).abs() < 1e-12);
            prop_assert!(wrap_angle(q2[6] - q1[6]).abs() < 1e-12);
            for i in [4, 5, 7] {
                prop_assert!((q2[i] - q1[i]).abs() < 1e-12);
            }
        }

        #[test]
        fn quaternions_stay_unit(q in state(), v in tangent(50.0)) {
            let c = chaplygin_like();
            let q1 = c.integrate(&q, &v).expect("integrate");
            let n: f64 = q1[..4].iter().map(|x| x * x).sum();
            prop_assert!((n - 1.0).abs() < 1e-14);
        }

        #[test]
        fn tangent_basis_is_the_derivative_of_integrate(q in state(), v in tangent(3.0)) {
            let c = chaplygin_like();
            let e = c.tangent_basis(&q).expect("basis");
            let h = 1e-6;
            for j in 0..7 {
                let mut dv = vec![0.0; 7];
                dv[j] = h;
                let p = c.integrate(&q, &dv).expect("p");
                dv[j] = -h;
                let m = c.integrate(&q, &dv).expect("m");
                for i in 0..8 {
                    let fd = (p[i] - m[i]) / (2.0 * h);
                    prop_assert!((fd - e[(i, j)]).abs() < 1e-9, "({i},{j})");
                }
            }
            let p = c.to_tangent_matrix(&q).expect("E⁺");
            let pe = &p * &e;
            prop_assert!((pe - DMatrix::<f64>::identity(7, 7)).abs().max() < 1e-14);
            // to_tangent is a left inverse of E(q).
            let qdot: Vec<f64> = (0..8).map(|i| (0..7).map(|j| e[(i, j)] * v[j]).sum()).collect();
            let back = c.to_tangent(&q, &qdot).expect("to_tangent");
            for j in 0..7 {
                prop_assert!((back[j] - v[j]).abs() < 1e-12);
            }
        }
    }
}
