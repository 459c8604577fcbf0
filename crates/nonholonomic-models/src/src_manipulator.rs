//! The SRC free-floating space manipulator (seed 001, §7; design note
//! `src-manipulator.md`): a base with a planar two-link arm, conserving angular
//! momentum p₃, in the three global forms (27), (29) and (30).

use nonholonomic::param::Parametrization;
use nonholonomic::system::{ControlAffine, Scalar};

/// Physical parameters (seed 001, §7; the defaults are the paper's).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct SrcParams {
    /// Mass of link 1 \[kg\].
    pub m1: f64,
    /// Mass of link 2 \[kg\].
    pub m2: f64,
    /// Length of link 1 \[m\].
    pub l1: f64,
    /// Length of link 2 \[m\]. The dynamics do not depend on it (link 2's mass
    /// sits at its centre of mass, `d2` from joint 2); it places the end
    /// effector in drawings ([`crate::scene::src_frames`]). Default 0.6 m,
    /// the paper's value, which is the length drawn before this parameter
    /// existed.
    pub l2: f64,
    /// Distance of link 1's centre of mass from joint 1 \[m\].
    pub d1: f64,
    /// Distance of link 2's centre of mass from joint 2 \[m\].
    pub d2: f64,
    /// Mass of the base \[kg\].
    pub base_mass: f64,
    /// Moment of inertia of the base [kg m²].
    pub base_inertia: f64,
    /// Angular momentum p₃ [kg m²/s]; 0 gives a driftless system.
    pub p3: f64,
}

impl Default for SrcParams {
    fn default() -> Self {
        Self {
            m1: 4.5,
            m2: 1.5,
            l1: 0.619,
            l2: 0.6,
            d1: 0.313,
            d2: 0.287,
            base_mass: 12.9,
            base_inertia: 0.208,
            p3: 0.0,
        }
    }
}

/// Constant coefficients of the Lagrangian (20): A, B, C, D and the base inertia I.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct SrcCoefficients {
    /// A = M + m₁ + m₂.
    pub a: f64,
    /// B = [M(m₁d₁² + m₂l₁²) + m₁m₂(l₁ − d₁)²]/(M + m₁₂).
    pub b: f64,
    /// C = (M + m₁) m₂ d₂²/(M + m₁₂).
    pub c: f64,
    /// D = m₂ d₂ [M l₁ + m₁(l₁ − d₁)]/(M + m₁₂).
    pub d: f64,
    /// I, the base inertia.
    pub i: f64,
}

impl SrcParams {
    /// The coefficients of the Lagrangian (20) (design note §1).
    pub fn coefficients(&self) -> SrcCoefficients {
        let SrcParams {
            m1,
            m2,
            l1,
            d1,
            d2,
            base_mass: mb,
            base_inertia,
            ..
        } = *self;
        let total = mb + m1 + m2;
        SrcCoefficients {
            a: total,
            b: (mb * (m1 * d1 * d1 + m2 * l1 * l1) + m1 * m2 * (l1 - d1).powi(2)) / total,
            c: (mb + m1) * m2 * d2 * d2 / total,
            d: m2 * d2 * (mb * l1 + m1 * (l1 - d1)) / total,
            i: base_inertia,
        }
    }
}

/// Which of the paper's global forms.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub enum SrcForm {
    /// (27): q = (θ₁, θ₂, φ), s = (θ₁', θ₂'), φ' = a + b s₁ + c s₂.
    Relative,
    /// (29): q = (ϕ, ψ, φ) absolute angles ϕ = φ + θ₁, ψ = ϕ + θ₂, w = (ϕ', ψ'),
    /// I φ' = p₃ − B w₁ − C w₂ − (w₁ + w₂) D cos(ψ − ϕ).
    Absolute,
    /// (30): q = (α, β, γ) = (ψ − ϕ, ψ + ϕ, Iφ + Bϕ + Cψ), u = (α', β'),
    /// γ' = p₃ − u₂ D cos α.
    Reduced,
}

/// The SRC manipulator in one of its forms.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SrcManipulator {
    /// Physical parameters.
    pub params: SrcParams,
    /// The form.
    pub form: SrcForm,
    coef: SrcCoefficients,
}

impl SrcManipulator {
    /// The manipulator with `params` in `form`.
    pub fn new(params: SrcParams, form: SrcForm) -> Self {
        Self {
            params,
            form,
            coef: params.coefficients(),
        }
    }
    /// The coefficients A, B, C, D, I.
    pub fn coefficients(&self) -> SrcCoefficients {
        self.coef
    }
    /// (F, G, H)(θ₂): F = I + B + C + 2D cos θ₂, G = B + C + 2D cos θ₂,
    /// H = C + D cos θ₂ (design note §1; the inertia block is
    /// [[F, G, H], [G, G, H], [H, H, C]]).
    pub fn fgh<S: Scalar>(&self, theta2: S) -> (S, S, S) {
        let SrcCoefficients { b, c, d, i, .. } = self.coef;
        let dc = theta2.cos() * d;
        let g = dc * 2.0 + (b + c);
        (g + i, g, dc + c)
    }
    /// (a, b, c)(θ₂) of (28): a = p₃/F, b = −G/F, c = −H/F.
    pub fn abc<S: Scalar>(&self, theta2: S) -> (S, S, S) {
        let (f, g, h) = self.fgh(theta2);
        let inv = f.recip();
        (inv * self.params.p3, -g * inv, -h * inv)
    }
    /// The absolute angles (φ, ϕ, ψ) of the base, link 1 and link 2 from the
    /// coordinates `q` of this manipulator's form: (27) ϕ = φ + θ₁,
    /// ψ = ϕ + θ₂; (29) as given; (30) ϕ = (β − α)/2, ψ = (β + α)/2,
    /// φ = (γ − Bϕ − Cψ)/I. `None` when `q` has fewer than three entries.
    pub fn absolute_angles(&self, q: &[f64]) -> Option<[f64; 3]> {
        let (a, b, c) = (*q.first()?, *q.get(1)?, *q.get(2)?);
        Some(match self.form {
            SrcForm::Relative => [c, c + a, c + a + b],
            SrcForm::Absolute => [c, a, b],
            SrcForm::Reduced => {
                let (varphi, psi) = ((b - a) / 2.0, (b + a) / 2.0);
                let k = self.coef;
                [(c - k.b * varphi - k.c * psi) / k.i, varphi, psi]
            }
        })
    }
    /// Angular momentum (21) F φ' + G θ₁' + H θ₂' from form-(27) coordinates
    /// and velocities; equals p₃ along every motion.
    pub fn angular_momentum(&self, q: &[f64], qdot: &[f64]) -> f64 {
        let (f, g, h) = self.fgh(q[1]);
        f * qdot[2] + g * qdot[0] + h * qdot[1]
    }
}

/// The singular controls of Corollary 2 (seed 001), for form (27).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SingularFamily {
    /// u = 0 (singular for p₃ = 0: the system does not move).
    Zero,
    /// Case 1 (sin θ₂₀ ≠ 0): s = (−a/(b+1), 0) = (−p₃/I, 0).
    Case1,
    /// Case 2 (sin θ₂₀ = 0): s₂ = 0, s₁ arbitrary; here s₁(t) = 0.8 + 0.5 sin(2πt/T).
    Case2,
}

impl SrcManipulator {
    /// The coefficients of a singular control of `family` in `param` (form
    /// (27) only; `None` for the other forms).
    pub fn singular_control(
        &self,
        family: SingularFamily,
        param: &Parametrization,
    ) -> Option<Vec<f64>> {
        if self.form != SrcForm::Relative || param.nu() != 2 {
            return None;
        }
        let s1 = -self.params.p3 / self.params.base_inertia;
        let t_end = param.horizon();
        Some(param.project(|t, u| {
            u[1] = 0.0;
            u[0] = match family {
                SingularFamily::Zero => 0.0,
                SingularFamily::Case1 => s1,
                SingularFamily::Case2 => 0.8 + 0.5 * (2.0 * std::f64::consts::PI * t / t_end).sin(),
            };
        }))
    }
}

impl ControlAffine for SrcManipulator {
    fn nx(&self) -> usize {
        3
    }
    fn nu(&self) -> usize {
        2
    }
    fn fields<S: Scalar>(&self, q: &[S], f: &mut [S], g: &mut [S]) {
        let (zero, one) = (S::from(0.0), S::from(1.0));
        let SrcCoefficients { b, c, d, i, .. } = self.coef;
        let p3 = self.params.p3;
        let (drift, g1, g2) = match self.form {
            SrcForm::Relative => {
                let (a, bb, cc) = self.abc(q[1]);
                (a, bb, cc)
            }
            SrcForm::Absolute => {
                let dc = (q[1] - q[0]).cos() * d;
                (S::from(p3 / i), -(dc + b) / i, -(dc + c) / i)
            }
            SrcForm::Reduced => (S::from(p3), zero, -(q[0].cos() * d)),
        };
        f[0] = zero;
        f[1] = zero;
        f[2] = drift;
        g.copy_from_slice(&[one, zero, zero, one, g1, g2]);
    }
    fn is_angle(&self, i: usize) -> bool {
        // In (30), β = ψ + ϕ and γ are not separately periodic (a 2π turn of ϕ
        // shifts α and β together), so goals are taken literally there.
        self.form != SrcForm::Reduced && i < 3
    }
    fn depends_on(&self, i: usize) -> bool {
        match self.form {
            SrcForm::Relative => i == 1,
            SrcForm::Absolute => i < 2,
            SrcForm::Reduced => i == 0,
        }
    }
    fn is_driftless(&self) -> bool {
        self.params.p3 == 0.0
    }
    fn state_names(&self) -> Vec<String> {
        let names: [&str; 3] = match self.form {
            SrcForm::Relative => ["theta1", "theta2", "phi"],
            SrcForm::Absolute => ["varphi", "psi", "phi"],
            SrcForm::Reduced => ["alpha", "beta", "gamma"],
        };
        names.iter().map(|s| s.to_string()).collect()
    }
    fn input_names(&self) -> Vec<String> {
        let names: [&str; 2] = match self.form {
            SrcForm::Relative => ["s1", "s2"],
            SrcForm::Absolute => ["w1", "w2"],
            SrcForm::Reduced => ["u1", "u2"],
        };
        names.iter().map(|s| s.to_string()).collect()
    }
    fn direct_input(&self, j: usize) -> Option<usize> {
        (j < 2).then_some(j)
    }
}
