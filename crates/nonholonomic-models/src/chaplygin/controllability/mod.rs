//! Controllability of the multibody Chaplygin sphere/top at an equilibrium
//! (seed 000, Sec. 5 and Appendix 8; design note `chaplygin.md` §4 and §8).
//!
//! # The mechanical system
//!
//! With quasi-velocities ξ = (ω, ṙ) on Q = SO(3) × ℝ² × ℝⁿ the reduced
//! dynamics are those of a simple mechanical system with (nonholonomic)
//! connection, potential and inputs ũ (u = Δ(Γ) ũ):
//!
//! ξ̇ = F(q, ξ) + Y_g(q) + Σᵢ Yᵢ(q) ũᵢ, F quadratic in ξ,
//!
//! - Yᵢ = [−Aᵢ(Γ, r); eᵢ] = M⁻¹[0; Δᵢ] (the paper's control fields, §4),
//! - Y_g = M⁻¹(Γ, r) [m_T g Γ × ρ_c(r); 0] (gravity; the sliders' own weight
//!   g mₖ νₖ·Γ is held by their actuators, as in the paper's equilibrium
//!   manifold {Γ_e × ρ_c(r_e) = 0}).
//!
//! [`MechanicalSystem`] is this system as a first-order control-affine system
//! on the robot's state (quaternion, x, ω, r, ṙ): the drift Z (the spray F
//! and the configuration kinematics, gravity included) and the vertical lifts
//! Y₁^lift … Yₙ^lift, Y_g^lift as its n + 1 input fields. The symmetric
//! product of two configuration fields is then the exact identity
//!
//! ⟨X : Y⟩^lift = [X^lift, [Z, Y^lift]]
//!
//! (valid at every velocity, since F is quadratic), evaluated by nested
//! forward-mode AD with [`nonholonomic::analysis::eval_field`]: no finite
//! differences. In quasi-velocities it reads ⟨X:Y⟩ = X(Y) + Y(X) −
//! [F(X+Y) − F(X) − F(Y)] with X(Y) = ∂Y/∂Γ (Γ × X_ω) + ∂Y/∂r X_r (§4).
//!
//! # The kinematic fields
//!
//! [`KinematicSystem`] is the driftless system on (quaternion, x, r) with the
//! fields Y^A_i: ω = −Aᵢ(Γ, r), ṙ = eᵢ, ẋ from rolling (ẋ = [−a e₃ × Rω]₁,₂,
//! the physical sign; Appendix 8.2 prints +a e₃ × Rω, which changes no rank
//! or determinant). Its Lie brackets give local fibre configuration
//! accessibility: the fibre components (Ω, x) ∈ ℝ⁵ of the brackets at q_e
//! (Ω the body angular velocity of the quaternion part) must span ℝ⁵.
//!
//! # The tests of Sec. 5 ([`analyze`])
//!
//! - good/bad symmetric products (Bullo–Lewis), degree 2: every bad product
//!   ⟨Yᵢ:Yᵢ⟩(q_e) must lie in span{Yⱼ(q_e)} (the good products of degree 1);
//! - three rotors: A(Γ) nonsingular (smallest singular value over random
//!   attitudes);
//! - two rotors: Lemma 5.2's Γ_e·(A₁ × A₂) = JΓ_e·(M₁₂(1) × M₁₂(2))/det M₁₁, and
//!   for the sphere the Appendix 8.2 fibre determinant (corrected closed form,
//!   design note §8.4, [`appendix_determinant`]);
//! - one actuator: Lemma A.1's necessary condition ⟨Y:Y⟩(q_e) ∈
//!   span{Y, 𝒜Y, …, 𝒜^{N−1}Y}, 𝒜 = ∂Y_g/∂q(q_e), N = 3 + n, and for a slider
//!   the seed's scalar (ν·Γ_e)(A·Γ_e) − ν·A;
//! - two or more sliders (Sec. 5.3, Case 2): (νᵢ·Γ_e)Aᵢ = (νᵢ·Aᵢ)Γ_e for every
//!   i and the union of the products' M-top blocks spanning ℝ³.

mod checks;
mod conclusion;
mod instances;
mod kinematic;
mod mechanical;
mod numerics;
mod report;

use nonholonomic::analysis::rank_test;
use serde::Serialize;

use super::{ChaplyginError, ChaplyginRobot};
use numerics::{cross, norm, normalized};

pub use checks::{
    bad_products, connection_check, fibre_accessibility, min_singular_value, single_input_check,
    slider_check, slider_scalar, two_actuator_check,
};
pub use instances::{
    attitude_for, one_slider_top, two_rotor_sphere, two_rotor_top, two_slider_top,
};
pub use kinematic::{
    KinematicSystem, appendix_columns, appendix_determinant, appendix_fields, fibre_components,
    fibre_determinant,
};
pub use mechanical::{MechanicalSystem, Products, SymField, products};
pub use numerics::{determinant, random_unit, span_residual};
pub use report::{
    ConnectionCheck, ControllabilityReport, FibreAccessibility, FibreDeterminant, FieldValue,
    SingleInputCheck, SliderCheck, SpanCheck, TwoActuatorCheck, Verdict,
};

/// Options of [`analyze`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, serde::Deserialize)]
pub struct ControllabilityOptions {
    /// Relative rank tolerance (singular values ≤ `rank_tol`·σ_max are zero);
    /// default 1e-10.
    pub rank_tol: f64,
    /// A vector b is in a span when its distance from it is ≤
    /// `span_tol`·max(|b|, largest spanning vector); default 1e-8.
    pub span_tol: f64,
    /// Highest degree of the kinematic Lie brackets (1 ..= 5); default 3.
    pub bracket_degree: usize,
    /// Random attitudes for the three-rotor nonsingularity of A(Γ); default 50.
    pub samples: usize,
    /// Seed of those attitudes.
    pub seed: u64,
    /// Γ_e is an equilibrium when |Γ_e × ρ_c| ≤ `equilibrium_tol`·|ρ_c|;
    /// default 1e-9.
    pub equilibrium_tol: f64,
}

impl Default for ControllabilityOptions {
    fn default() -> Self {
        Self {
            rank_tol: 1e-10,
            span_tol: 1e-8,
            bracket_degree: 3,
            samples: 50,
            seed: 1,
            equilibrium_tol: 1e-9,
        }
    }
}

/// Why an analysis could not run.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ControllabilityError {
    /// Γ_e is not an equilibrium.
    #[error(
        "Γe = ({:.4}, {:.4}, {:.4}) is not an equilibrium: |Γe × ρc| = {residual:.3e}; the top rests only \
         with ρc ∥ Γe, so use Γe = ±ρc/|ρc|",
        gamma[0], gamma[1], gamma[2]
    )]
    NotEquilibrium {
        /// The (normalised) Γ_e.
        gamma: [f64; 3],
        /// |Γ_e × ρ_c|.
        residual: f64,
    },
    /// An option is out of range.
    #[error("invalid controllability option {what}: {reason}")]
    InvalidOption {
        /// The option.
        what: String,
        /// Why and how to fix it.
        reason: String,
    },
    /// The model rejected its parameters.
    #[error(transparent)]
    Model(#[from] ChaplyginError),
    /// A bracket evaluation failed.
    #[error(transparent)]
    Analysis(#[from] nonholonomic::Error),
}

/// Run the tests of Sec. 5 for `robot` at the rest equilibrium with vertical
/// Γ_e (body frame; normalised) and r = 0, and conclude (module docs).
///
/// ```
/// use nonholonomic_models::chaplygin::ChaplyginRobot;
/// use nonholonomic_models::chaplygin::controllability::{
///     ControllabilityOptions, Verdict, analyze, one_slider_top, two_rotor_top,
/// };
/// let opts = ControllabilityOptions::default();
/// let top = ChaplyginRobot::new(two_rotor_top())?;
/// let r = analyze(&top, [0.0, 0.0, 1.0], &opts)?;
/// assert_eq!((r.verdict, r.source.as_str()), (Verdict::Controllable, "Lemma 5.2 and Prop. 5.3(1)"));
/// // One slider on a generic axis violates the necessary condition of Lemma A.1.
/// let slider = ChaplyginRobot::new(one_slider_top([1.0, 2.0, 2.0]))?;
/// let r = analyze(&slider, [0.0, 0.0, 1.0], &opts)?;
/// assert_eq!(r.verdict, Verdict::NotControllable);
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
pub fn analyze(
    robot: &ChaplyginRobot,
    gamma_e: [f64; 3],
    opts: &ControllabilityOptions,
) -> Result<ControllabilityReport, ControllabilityError> {
    check_options(opts)?;
    let gamma = equilibrium(robot, gamma_e, opts)?;
    let mech = MechanicalSystem::new(robot)?;
    let robot = mech.robot();
    let q = mech.rest_state(&gamma);
    let p = products(&mech, &q)?;
    let kin = KinematicSystem::new(robot);
    let fibre = fibre_accessibility(&kin, &kin.point(&gamma), opts.bracket_degree, opts.rank_tol)?;
    let n = robot.actuators();
    let mut report = ControllabilityReport {
        case: case_name(robot),
        gamma_e: gamma,
        equilibrium_residual: norm(&cross(&gamma, &robot.params().com)),
        gravity_at_equilibrium: norm(&p.yg),
        verdict: Verdict::Inconclusive,
        source: String::new(),
        reason: String::new(),
        connection: connection_check(robot, &gamma, opts),
        products: named_products(&p),
        bad_products: bad_products(&p, opts),
        symmetric_span: rank_test(&symmetric_vectors(&p), 3 + n, opts.rank_tol),
        fibre_accessibility: fibre,
        two_actuators: (n == 2).then(|| two_actuator_check(robot, &gamma, opts.rank_tol)),
        fibre_determinant: None,
        single_input: (n == 1).then(|| single_input_check(&mech, &q, &p, opts)),
        sliders: if n >= 2 {
            slider_check(robot, &gamma, &p, opts)
        } else {
            None
        },
    };
    if n == 2 && robot.is_sphere() {
        report.fibre_determinant = Some(fibre_determinant(robot, &gamma)?);
    }
    let (verdict, source, reason) = conclusion::conclude(robot, &report);
    report.verdict = verdict;
    report.source = source;
    report.reason = reason;
    Ok(report)
}

fn check_options(opts: &ControllabilityOptions) -> Result<(), ControllabilityError> {
    let bad = |what: &str, reason: String| {
        Err(ControllabilityError::InvalidOption {
            what: what.into(),
            reason,
        })
    };
    if !(opts.rank_tol > 0.0 && opts.rank_tol < 1.0) {
        return bad("rank_tol", format!("{} must be in (0, 1)", opts.rank_tol));
    }
    if !(opts.span_tol > 0.0 && opts.span_tol < 1.0) {
        return bad("span_tol", format!("{} must be in (0, 1)", opts.span_tol));
    }
    if !(1..=5).contains(&opts.bracket_degree) {
        return bad(
            "bracket_degree",
            format!("{} must be 1 ..= 5", opts.bracket_degree),
        );
    }
    if opts.equilibrium_tol.is_nan() || opts.equilibrium_tol < 0.0 {
        return bad(
            "equilibrium_tol",
            format!("{} must be ≥ 0", opts.equilibrium_tol),
        );
    }
    Ok(())
}

/// Normalise Γ_e and check Γ_e × ρ_c(0) = 0.
fn equilibrium(
    robot: &ChaplyginRobot,
    gamma_e: [f64; 3],
    opts: &ControllabilityOptions,
) -> Result<[f64; 3], ControllabilityError> {
    let l = norm(&gamma_e);
    if !(l.is_finite() && l > 0.0) {
        return Err(ControllabilityError::InvalidOption {
            what: "gamma_e".into(),
            reason: format!("{gamma_e:?} must be a finite nonzero vector"),
        });
    }
    let gamma = normalized(&gamma_e);
    let rc = robot.params().com;
    let residual = norm(&cross(&gamma, &rc));
    if residual > opts.equilibrium_tol * norm(&rc) {
        return Err(ControllabilityError::NotEquilibrium { gamma, residual });
    }
    Ok(gamma)
}

fn case_name(robot: &ChaplyginRobot) -> String {
    let body = if robot.params().com == [0.0; 3] {
        "sphere"
    } else {
        "top"
    };
    let n = robot.actuators();
    let kind = if robot.has_rotors() {
        "rotor"
    } else {
        "slider"
    };
    let plural = if n == 1 { "" } else { "s" };
    format!("{body} with {n} {kind}{plural}")
}

fn named_products(p: &Products) -> Vec<FieldValue> {
    let n = p.y.len();
    let mut out: Vec<FieldValue> = (0..n)
        .map(|i| FieldValue {
            name: format!("Y{}", i + 1),
            value: p.y[i].clone(),
        })
        .collect();
    for i in 0..n {
        for j in i..n {
            out.push(FieldValue {
                name: format!("<Y{}:Y{}>", i + 1, j + 1),
                value: p.yy[i][j].clone(),
            });
        }
    }
    out.extend((0..n).map(|i| FieldValue {
        name: format!("<Yg:Y{}>", i + 1),
        value: p.gy[i].clone(),
    }));
    out
}

fn symmetric_vectors(p: &Products) -> Vec<Vec<f64>> {
    let n = p.y.len();
    let mut v = p.y.clone();
    for i in 0..n {
        for j in i..n {
            v.push(p.yy[i][j].clone());
        }
    }
    v.extend(p.gy.iter().cloned());
    v
}
