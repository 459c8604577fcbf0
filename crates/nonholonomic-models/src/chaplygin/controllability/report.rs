//! The result types of [`analyze`](super::analyze): the verdict, the report
//! and the check records it is made of, each with the numbers behind it.

use nonholonomic::analysis::RankTest;
use serde::Serialize;

/// What the analysis concludes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Verdict {
    /// A sufficient condition holds: small-time locally (fibre) configuration
    /// controllable at the equilibrium.
    Controllable,
    /// A necessary condition fails: not small-time locally configuration
    /// controllable.
    NotControllable,
    /// The sufficient condition fails and no tested necessary condition does:
    /// no conclusion.
    Inconclusive,
}

/// A named field value at q_e (quasi-velocity components (ω, ṙ)).
#[derive(Debug, Clone, PartialEq, Serialize, serde::Deserialize)]
pub struct FieldValue {
    /// E.g. "<Y1:Y2>".
    pub name: String,
    /// (ω, ṙ) components.
    pub value: Vec<f64>,
}

/// Whether a vector lies in a span.
#[derive(Debug, Clone, PartialEq, Serialize, serde::Deserialize)]
pub struct SpanCheck {
    /// What is tested, e.g. "<Y1:Y1> in span{Y}".
    pub name: String,
    /// |b|.
    pub norm: f64,
    /// Distance of b from the span.
    pub residual: f64,
    /// residual/|b| (0 when b = 0).
    pub relative: f64,
    /// residual ≤ span_tol·max(|b|, largest spanning vector).
    pub in_span: bool,
}

/// A(Γ) and its singular values.
#[derive(Debug, Clone, PartialEq, Serialize, serde::Deserialize)]
pub struct ConnectionCheck {
    /// The columns Aᵢ(Γ_e) (body frame).
    pub columns: Vec<[f64; 3]>,
    /// Singular values of the 3 × n matrix A(Γ_e), decreasing.
    pub singular_values: Vec<f64>,
    /// n ≥ 3: min over `samples` random attitudes Γ (r = 0) of σ₃(A(Γ)).
    pub sampled_min_singular_value: Option<f64>,
    /// How many attitudes were sampled.
    pub samples: usize,
}

/// Local fibre configuration accessibility from the kinematic Lie brackets.
#[derive(Debug, Clone, PartialEq, Serialize, serde::Deserialize)]
pub struct FibreAccessibility {
    /// Highest bracket degree used.
    pub degree: usize,
    /// The Hall brackets of Y^A_i evaluated.
    pub brackets: Vec<String>,
    /// Rank test of their fibre components (Ω, x) ∈ ℝ⁵.
    pub rank: RankTest,
    /// rank = 5.
    pub accessible: bool,
}

/// Two actuators: the identity in the proof of Lemma 5.2.
#[derive(Debug, Clone, PartialEq, Serialize, serde::Deserialize)]
pub struct TwoActuatorCheck {
    /// Γ_e·(A₁ × A₂).
    pub gamma_dot_a1_a2: f64,
    /// JΓ_e·(M₁₂(1) × M₁₂(2)).
    pub j_gamma_dot_m12: f64,
    /// det M₁₁(Γ_e).
    pub det_m11: f64,
    /// |Γ_e·(A₁ × A₂) − JΓ_e·(M₁₂(1) × M₁₂(2))/det M₁₁|.
    pub identity_residual: f64,
    /// |A₁ × A₂ − M₁₁(M₁₂(1) × M₁₂(2))/det M₁₁| (the cofactor identity).
    pub cofactor_residual: f64,
    /// |M₁₁(Γ_e)Γ_e − JΓ_e| (equilibrium identity).
    pub m11_gamma_residual: f64,
    /// {A₁, A₂, Γ_e} independent: |Γ_e·(A₁ × A₂)| > rank_tol·|A₁||A₂|.
    pub independent: bool,
}

/// Sphere with two rotors: the Appendix 8.2 fibre determinant.
#[derive(Debug, Clone, PartialEq, Serialize, serde::Deserialize)]
pub struct FibreDeterminant {
    /// det of the fibre components of `[Y₁, Y₂, [Y₁,Y₂], [Y₁,[Y₁,Y₂]], [Y₂,[Y₁,Y₂]]]`.
    pub numeric: f64,
    /// The corrected closed form (design note §8.4), when J is diagonal and
    /// Γ_e = e₃ (the appendix's frame R_e = I).
    pub closed_form: Option<f64>,
    /// |numeric − closed_form|/|closed_form|.
    pub relative_error: Option<f64>,
    /// Δ₁₂ = −Γ_e·(M₁₂(1) × M₁₂(2)) (= J₁₂J₂₁ − J₁₁J₂₂ at Γ_e = e₃).
    pub delta12: f64,
    /// `|Y₁||Y₂||[Y₁,Y₂]||[Y₁,[Y₁,Y₂]]||[Y₂,[Y₁,Y₂]]|` (fibre parts): the
    /// Hadamard bound, to judge "zero".
    pub hadamard_bound: f64,
}

/// One actuator: the necessary condition of Lemma A.1 (Appendix 8.1).
#[derive(Debug, Clone, PartialEq, Serialize, serde::Deserialize)]
pub struct SingleInputCheck {
    /// N = dim of the quasi-velocity (3 + n).
    pub dimension: usize,
    /// Rank test of the Krylov vectors Y, 𝒜Y, …, 𝒜^{N−1}Y.
    pub krylov: RankTest,
    /// ⟨Y:Y⟩(q_e) ∈ span of them.
    pub span: SpanCheck,
    /// |⟨Y_g:Y⟩ − 𝒜Y| (the symmetric product against the Jacobian; ≈ 0).
    pub product_vs_jacobian: f64,
    /// Slider: the seed's scalar (ν·Γ_e)(A·Γ_e) − ν·A (0 ⟺ the condition).
    pub seed_scalar: Option<f64>,
    /// Whether the necessary condition holds.
    pub holds: bool,
}

/// Two or more sliders: the sufficient condition of Sec. 5.3, Case 2.
#[derive(Debug, Clone, PartialEq, Serialize, serde::Deserialize)]
pub struct SliderCheck {
    /// |(νᵢ·Γ_e)Aᵢ − (νᵢ·Aᵢ)Γ_e| per slider.
    pub identity_residuals: Vec<f64>,
    /// |Aᵢ × Γ_e|/|Aᵢ| per slider (sine of the angle to Γ_e).
    pub collinearity: Vec<f64>,
    /// Rank of the top blocks of M⟨Y_g:Yₖ⟩ and M⟨Yᵢ:Yⱼ⟩ (i ≠ j) in ℝ³.
    pub union_span: RankTest,
    /// All identities hold (to span_tol) and the union spans ℝ³.
    pub holds: bool,
}

/// The result of [`analyze`](super::analyze).
#[derive(Debug, Clone, PartialEq, Serialize, serde::Deserialize)]
pub struct ControllabilityReport {
    /// E.g. "top with 2 rotors".
    pub case: String,
    /// Γ_e (normalised).
    pub gamma_e: [f64; 3],
    /// |Γ_e × ρ_c(0)|.
    pub equilibrium_residual: f64,
    /// |Y_g(q_e)| (0 at an equilibrium).
    pub gravity_at_equilibrium: f64,
    /// The conclusion.
    pub verdict: Verdict,
    /// The theorem or lemma it comes from.
    pub source: String,
    /// Why, with the deciding numbers.
    pub reason: String,
    /// A(Γ_e) and its singular values.
    pub connection: ConnectionCheck,
    /// Yᵢ, ⟨Yᵢ:Yⱼ⟩ (i ≤ j) and ⟨Y_g:Yᵢ⟩ at q_e.
    pub products: Vec<FieldValue>,
    /// The bad products ⟨Yᵢ:Yᵢ⟩ against span{Yⱼ} (degree-2 good/bad test).
    pub bad_products: Vec<SpanCheck>,
    /// Rank of {Yᵢ, ⟨Yᵢ:Yⱼ⟩, ⟨Y_g:Yᵢ⟩} in ℝ^{3+n}.
    pub symmetric_span: RankTest,
    /// Kinematic Lie brackets: fibre accessibility.
    pub fibre_accessibility: FibreAccessibility,
    /// Two actuators: Lemma 5.2's identity.
    pub two_actuators: Option<TwoActuatorCheck>,
    /// Sphere with two rotors: the Appendix 8.2 determinant.
    pub fibre_determinant: Option<FibreDeterminant>,
    /// One actuator: Lemma A.1.
    pub single_input: Option<SingleInputCheck>,
    /// Two or more sliders: Sec. 5.3, Case 2.
    pub sliders: Option<SliderCheck>,
}
