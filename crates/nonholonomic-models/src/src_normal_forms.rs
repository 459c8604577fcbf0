//! The feedback transformations of seed 001, §7.1 (eqs. (37)–(48)) bringing
//! the SRC manipulator's forms (27) → (29) → (30) → the normal forms
//! (31)–(34) of Theorem 1, with the corrections of the design note
//! (`src-manipulator.md` §3). Every feedback is "new from old",
//! v = α'(q) + β'(q) u, as printed in the paper.

use nonholonomic::analysis::FeedbackTransform;
use nonholonomic::system::{ControlAffine, Scalar};

use crate::src_manipulator::{SrcCoefficients, SrcManipulator};

/// The normal forms (31)–(34): ż₁ = v₁, ż₂ = v₂, ż₃ = d + z₁ᵏ v₂ with
/// (d, k) = (1, 1), (1, 2), (0, 1), (0, 2).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct NormalFormSystem {
    /// Drift d ∈ {0, 1} of ż₃.
    pub drift: bool,
    /// Power k ∈ {1, 2} of z₁.
    pub power: u32,
}

impl NormalFormSystem {
    /// (31), (32), (33) or (34) by its number.
    pub fn by_number(n: u32) -> Option<Self> {
        match n {
            31 => Some(Self {
                drift: true,
                power: 1,
            }),
            32 => Some(Self {
                drift: true,
                power: 2,
            }),
            33 => Some(Self {
                drift: false,
                power: 1,
            }),
            34 => Some(Self {
                drift: false,
                power: 2,
            }),
            _ => None,
        }
    }
}

impl ControlAffine for NormalFormSystem {
    fn nx(&self) -> usize {
        3
    }
    fn nu(&self) -> usize {
        2
    }
    fn fields<S: Scalar>(&self, z: &[S], f: &mut [S], g: &mut [S]) {
        let (zero, one) = (S::from(0.0), S::from(1.0));
        f[0] = zero;
        f[1] = zero;
        f[2] = if self.drift { one } else { zero };
        let zk = if self.power == 1 { z[0] } else { z[0] * z[0] };
        g.copy_from_slice(&[one, zero, zero, one, zero, zk]);
    }
    fn is_driftless(&self) -> bool {
        !self.drift
    }
}

/// p̂ = p₃, or 1 in the driftless case ("p₃ replaced by one" applies to the
/// explicit p₃ of Φ and β'; the drift a = p₃/F stays 0).
fn p_hat(m: &SrcManipulator) -> f64 {
    if m.params.p3 == 0.0 { 1.0 } else { m.params.p3 }
}

/// (37)–(38): (θ₁, θ₂, φ) ↦ (ϕ, ψ, φ) = (φ + θ₁, φ + θ₁ + θ₂, φ), with
/// w₁ = a + (b+1)s₁ + c s₂, w₂ = a + (b+1)s₁ + (c+1)s₂ (printed as
/// (1/F)(p₃, p₃) + (1/F)[[F−G, −H], [F−G, F−H]] s).
#[derive(Debug, Clone, Copy)]
pub struct RelativeToAbsolute(pub SrcManipulator);

impl FeedbackTransform for RelativeToAbsolute {
    fn nx(&self) -> usize {
        3
    }
    fn nu(&self) -> usize {
        2
    }
    fn state_map<S: Scalar>(&self, q: &[S], z: &mut [S]) {
        z[0] = q[2] + q[0];
        z[1] = q[2] + q[0] + q[1];
        z[2] = q[2];
    }
    fn feedback(&self, q: &[f64], alpha: &mut [f64], beta: &mut [f64]) {
        let (a, b, c) = self.0.abc(q[1]);
        alpha.copy_from_slice(&[a, a]);
        beta.copy_from_slice(&[b + 1.0, c, b + 1.0, c + 1.0]);
    }
}

/// (39)–(40): (ϕ, ψ, φ) ↦ (α, β, γ) = (ψ − ϕ, ψ + ϕ, Iφ + Bϕ + Cψ).
/// Correction (40): the feedback is u = [[−1, 1], [1, 1]] w (new from old);
/// the other reading w = [[−1, 1], [1, 1]] u is off by a factor of 2.
#[derive(Debug, Clone, Copy)]
pub struct AbsoluteToReduced(pub SrcManipulator);

impl FeedbackTransform for AbsoluteToReduced {
    fn nx(&self) -> usize {
        3
    }
    fn nu(&self) -> usize {
        2
    }
    fn state_map<S: Scalar>(&self, q: &[S], z: &mut [S]) {
        let SrcCoefficients { b, c, i, .. } = self.0.coefficients();
        z[0] = q[1] - q[0];
        z[1] = q[1] + q[0];
        z[2] = q[2] * i + q[0] * b + q[1] * c;
    }
    fn feedback(&self, _q: &[f64], alpha: &mut [f64], beta: &mut [f64]) {
        alpha.copy_from_slice(&[0.0, 0.0]);
        beta.copy_from_slice(&[-1.0, 1.0, 1.0, 1.0]);
    }
}

/// Proposition 3, item 1 (off S, α ≠ 0, π): (α, β, γ) ↦
/// (cos α, −(D/p̂)β, γ/p̂), v₁ = −sin α u₁, v₂ = −(D/p̂) u₂: into (31)
/// (p₃ ≠ 0) or (33) (p₃ = 0).
#[derive(Debug, Clone, Copy)]
pub struct ReducedToRegular(pub SrcManipulator);

impl FeedbackTransform for ReducedToRegular {
    fn nx(&self) -> usize {
        3
    }
    fn nu(&self) -> usize {
        2
    }
    fn state_map<S: Scalar>(&self, q: &[S], z: &mut [S]) {
        let d = self.0.coefficients().d;
        let p = p_hat(&self.0);
        z[0] = q[0].cos();
        z[1] = q[1] * (-d / p);
        z[2] = q[2] / p;
    }
    fn feedback(&self, q: &[f64], alpha: &mut [f64], beta: &mut [f64]) {
        let d = self.0.coefficients().d;
        alpha.copy_from_slice(&[0.0, 0.0]);
        beta.copy_from_slice(&[-q[0].sin(), 0.0, 0.0, -d / p_hat(&self.0)]);
    }
}

/// Which singular torus S = {θ₂ = 0} ∪ {θ₂ = π} a chart is centred on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Branch {
    /// θ₂₀ = 0 (upper signs), valid on θ₂ ∈ (−π/2, π/2).
    Zero,
    /// θ₂₀ = π (lower signs), valid on θ₂ ∈ (π/2, 3π/2).
    Pi,
}

impl Branch {
    fn sign(self) -> f64 {
        match self {
            Branch::Zero => 1.0,
            Branch::Pi => -1.0,
        }
    }
    /// z₁ = sgn(sin α)(1 ∓ cos α)^½ in its smooth, cancellation-free form:
    /// √2 sin(α/2) (upper) or √2 cos(α/2) (lower). Correction (43): as printed,
    /// z₁ = (1 ∓ cos α)^½ ≥ 0 folds the map on S exactly where the normal
    /// form should hold; and the literal square root loses all accuracy at
    /// α ~ 1e-8.
    fn z1<S: Scalar>(self, alpha: S) -> S {
        let half = alpha * 0.5;
        match self {
            Branch::Zero => half.sin() * std::f64::consts::SQRT_2,
            Branch::Pi => half.cos() * std::f64::consts::SQRT_2,
        }
    }
    /// dz₁/dα: cos(α/2)/√2 (upper), −sin(α/2)/√2 (lower) — the gain
    /// ±sgn(sin α) sin α / (2(1 ∓ cos α)^½) of (44)/(48), corrected.
    fn gain(self, alpha: f64) -> f64 {
        match self {
            Branch::Zero => (0.5 * alpha).cos() / std::f64::consts::SQRT_2,
            Branch::Pi => -(0.5 * alpha).sin() / std::f64::consts::SQRT_2,
        }
    }
}

/// Proposition 3, item 2 (around S): (α, β, γ) ↦ (z₁(α), ±(D/p̂)β,
/// (γ ± Dβ)/p̂), v₁ = z₁'(α) u₁, v₂ = ±(D/p̂) u₂: into (32) (p₃ ≠ 0) or
/// (34) (p₃ = 0).
#[derive(Debug, Clone, Copy)]
pub struct ReducedToSingular(pub SrcManipulator, pub Branch);

impl FeedbackTransform for ReducedToSingular {
    fn nx(&self) -> usize {
        3
    }
    fn nu(&self) -> usize {
        2
    }
    fn state_map<S: Scalar>(&self, q: &[S], z: &mut [S]) {
        let d = self.0.coefficients().d;
        let (p, s) = (p_hat(&self.0), self.1.sign());
        z[0] = self.1.z1(q[0]);
        z[1] = q[1] * (s * d / p);
        z[2] = (q[2] + q[1] * (s * d)) / p;
    }
    fn feedback(&self, q: &[f64], alpha: &mut [f64], beta: &mut [f64]) {
        let d = self.0.coefficients().d;
        alpha.copy_from_slice(&[0.0, 0.0]);
        beta.copy_from_slice(&[
            self.1.gain(q[0]),
            0.0,
            0.0,
            self.1.sign() * d / p_hat(&self.0),
        ]);
    }
}

/// Corollary 1, item 1 ((45)–(46)): (27) directly into (31)/(33):
/// z = (cos θ₂, −(D/p̂)(2φ + 2θ₁ + θ₂), ((I+B+C)φ + (B+C)θ₁ + Cθ₂)/p̂),
/// v = (0, −2aD/p̂) + [[0, −sin θ₂], [−(2D/p̂)(b+1), −(2D/p̂)(c + ½)]] s.
#[derive(Debug, Clone, Copy)]
pub struct RelativeToRegular(pub SrcManipulator);

impl FeedbackTransform for RelativeToRegular {
    fn nx(&self) -> usize {
        3
    }
    fn nu(&self) -> usize {
        2
    }
    fn state_map<S: Scalar>(&self, q: &[S], z: &mut [S]) {
        let SrcCoefficients { b, c, d, i, .. } = self.0.coefficients();
        let p = p_hat(&self.0);
        z[0] = q[1].cos();
        z[1] = (q[2] * 2.0 + q[0] * 2.0 + q[1]) * (-d / p);
        z[2] = (q[2] * (i + b + c) + q[0] * (b + c) + q[1] * c) / p;
    }
    fn feedback(&self, q: &[f64], alpha: &mut [f64], beta: &mut [f64]) {
        let d = self.0.coefficients().d;
        let p = p_hat(&self.0);
        let (a, b, c) = self.0.abc(q[1]);
        alpha.copy_from_slice(&[0.0, -2.0 * a * d / p]);
        beta.copy_from_slice(&[
            0.0,
            -q[1].sin(),
            -2.0 * d / p * (b + 1.0),
            -2.0 * d / p * (c + 0.5),
        ]);
    }
}

/// Corollary 1, item 2 ((47)–(48), corrected): (27) directly into (32)/(34):
/// z = (z₁(θ₂), ±(D/p̂)(2φ + 2θ₁ + θ₂), (γ ± Dβ)/p̂) with β, γ of (39),
/// v = (0, ±2aD/p̂) + [[0, z₁'(θ₂)], [±(2D/p̂)(b+1), ±(2D/p̂)(c + ½)]] s.
/// Correction (47)–(48): "sgn θ₂" must be sgn(sin θ₂) (on the chart
/// (π/2, 3π/2), sgn θ₂ ≡ 1 folds the map at π); the smooth forms of z₁ are used.
#[derive(Debug, Clone, Copy)]
pub struct RelativeToSingular(pub SrcManipulator, pub Branch);

impl FeedbackTransform for RelativeToSingular {
    fn nx(&self) -> usize {
        3
    }
    fn nu(&self) -> usize {
        2
    }
    fn state_map<S: Scalar>(&self, q: &[S], z: &mut [S]) {
        let SrcCoefficients { b, c, d, i, .. } = self.0.coefficients();
        let (p, s) = (p_hat(&self.0), self.1.sign());
        let beta = q[2] * 2.0 + q[0] * 2.0 + q[1];
        let gamma = q[2] * (i + b + c) + q[0] * (b + c) + q[1] * c;
        z[0] = self.1.z1(q[1]);
        z[1] = beta * (s * d / p);
        z[2] = (gamma + beta * (s * d)) / p;
    }
    fn feedback(&self, q: &[f64], alpha: &mut [f64], beta: &mut [f64]) {
        let d = self.0.coefficients().d;
        let (p, s) = (p_hat(&self.0), self.1.sign());
        let (a, b, c) = self.0.abc(q[1]);
        alpha.copy_from_slice(&[0.0, s * 2.0 * a * d / p]);
        beta.copy_from_slice(&[
            0.0,
            self.1.gain(q[1]),
            s * 2.0 * d / p * (b + 1.0),
            s * 2.0 * d / p * (c + 0.5),
        ]);
    }
}
