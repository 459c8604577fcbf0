//! Chaplygin's sphere and top driven by internal rotors or sliders (seed 000,
//! Shen, Schneider & Bloch 2008; the model itself is reconstructed in the
//! design note `chaplygin.md` §1–§4, since the seed text starts in Sec. 5).
//!
//! A ball of radius a rolls without slipping on the horizontal plane. Its
//! attitude R ∈ SO(3) maps body to spatial coordinates, Ṙ = R ω̂, and
//! Γ = Rᵀe₃ is the vertical seen in the body (Γ̇ = Γ × ω). The geometric
//! centre C moves with ċ = −a e₃ × Rω (rolling). The whole system has mass
//! m_T, locked inertia J about C and centre of mass ρ_c relative to C
//! (ρ_c = 0: Chaplygin's sphere; ρ_c ≠ 0: Chaplygin's top, under gravity g).
//! Internal actuators change a shape r ∈ ℝⁿ: rotors (M₁₂ = [J₁b₁ … Jₙbₙ],
//! M₂₂ = diag Jᵢ) or sliders (point masses mᵢ on axes νᵢ through ρᵢ₀).
//!
//! With ξ = (ω, ṙ) the constrained kinetic energy is ½ ξᵀ M(Γ, r) ξ with
//! (design note §2)
//!
//! - M₁₁ = J(r) − m_T a (ρ̂_c Γ̂ + Γ̂ ρ̂_c) − m_T a² Γ̂ Γ̂ (inertia about the contact point),
//! - M₁₂ = B_r (rotors) or [mᵢ (ρᵢ + aΓ) × νᵢ] (sliders), M₂₂ = diag(Jᵢ) or diag(mᵢ),
//!
//! and the reduced equations (§3) are the angular momentum balance about the
//! moving contact point and the actuator equations:
//!
//! - K̇ = K × ω + m_T a ((ρ_c × Γ)·ω) ω − a (ω × Γ) × (E ṙ) + m_T g Γ × ρ_c,  K = M₁₁ ω + M₁₂ ṙ,
//! - M₂₁ ω̇ + M₂₂ r̈ = u − [mᵢ νᵢ·(ω × (ω × ρᵢ)) + g mᵢ νᵢ·Γ]ᵢ (the bracket for sliders only),
//!
//! with E = [mᵢ νᵢ] (zero for rotors). The state is
//! q = (quaternion (4), contact position x (2), ω (3), r (n), ṙ (n)); the
//! attitude is the normalised quaternion, whose kinematics
//! q̇ = ½ q ⊗ (0, ω) keep |q| constant, so R(q/|q|) is a rotation to rounding
//! at every step. The inputs are the actuator torques (forces) u, or, with
//! [`ChaplyginRobot::with_shape_inputs`], the paper's ũ with u = Δ(Γ) ũ, whose
//! control fields are Yᵢ = [−Aᵢ(Γ); eᵢ] (§4).
//!
//! # Choices where the seed is silent or garbled (design note [?] items)
//!
//! - **Gravity torque** m_T g Γ × ρ_c (the torque of m_T g about the contact
//!   point; the seed's "m_T a g Γ × ρ_c" is not a torque unless a = 1). The
//!   paper's top results need a torque coefficient m_T g = 1 (g = 0.5 with
//!   m_T = 2); the physical default here is g = 9.81.
//! - **Rolling sign** ċ = −a e₃ × Rω as in Sec. 6 (a positive spin about the
//!   spatial x-axis moves the ball towards −y); Appendix 8.2's "+a e₃ × Rω" is
//!   inconsistent with it and changes no rank or determinant.
//! - **Sliders' locked inertia** sums over the base body *and* the sliders,
//!   M₁₁ = J₀ − Σ_{k=0..n} m_k (ρ_k + aΓ)^(ρ_k + aΓ)^ (the seed's sum leaves out
//!   the base's aΓ terms); checked against an independent Newton–Euler
//!   formulation with a contact-force multiplier to 1e-14
//!   (`tests/chaplygin_dynamics.rs`).
//! - **J is about the centre C**, not about the centre of mass: only that
//!   reading reproduces the paper's top amplitudes.

// Index loops mirror the matrix formulas they implement (rows, columns,
// actuators); iterator chains would hide them.
#![allow(clippy::needless_range_loop)]

pub mod controllability;
pub mod exact;
pub mod file;
mod linalg;
pub mod perturbation;
pub mod rotation;

use nonholonomic::system::{Block, ControlAffine, Scalar, StateSpace};
use serde::Serialize;

use crate::declared_limits::DeclaredLimits;

pub use linalg::MAX_ACTUATORS as MAX_INTERNAL_ACTUATORS;
use linalg::{
    MAX_ACTUATORS, MAX_DIM, V3, add, cholesky_solve, cross, dot, hat_hat, mat_vec, scale, sub, v3,
    zero3,
};

/// Offsets of the state blocks.
pub const QUAT: usize = 0;
/// Contact position (x₁, x₂).
pub const POS: usize = 4;
/// Body angular velocity ω.
pub const OMEGA: usize = 6;
/// Shape r (then ṙ at `SHAPE + n`).
pub const SHAPE: usize = 9;

/// The internal actuators.
#[derive(Debug, Clone, PartialEq, Serialize, serde::Deserialize)]
pub enum Actuators {
    /// Rotors: M₁₂ = [c₁ … cₙ] (cᵢ = Jᵢ bᵢ, the columns), M₂₂ = diag(inertias).
    Rotors {
        /// Columns of M₁₂ (body frame).
        columns: Vec<[f64; 3]>,
        /// Rotor axial inertias (the diagonal of M₂₂).
        inertias: Vec<f64>,
    },
    /// Sliders: point masses mᵢ at ρᵢ(r) = ρᵢ₀ + rᵢ νᵢ.
    Sliders {
        /// Unit axes νᵢ (normalised on construction).
        axes: Vec<[f64; 3]>,
        /// Positions ρᵢ₀ at r = 0, relative to C.
        offsets: Vec<[f64; 3]>,
        /// Masses mᵢ.
        masses: Vec<f64>,
    },
}

impl Actuators {
    /// Number of actuators.
    pub fn len(&self) -> usize {
        match self {
            Actuators::Rotors { columns, .. } => columns.len(),
            Actuators::Sliders { axes, .. } => axes.len(),
        }
    }
    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// Physical parameters of a multibody Chaplygin sphere/top.
#[derive(Debug, Clone, PartialEq, Serialize, serde::Deserialize)]
pub struct ChaplyginParams {
    /// Radius a of the ball.
    pub radius: f64,
    /// Total mass m_T (sliders included).
    pub mass: f64,
    /// Locked inertia J of the whole system about the centre C (body frame;
    /// with the sliders at r = 0).
    pub inertia: [[f64; 3]; 3],
    /// Centre of mass ρ_c of the whole system relative to C (at r = 0).
    pub com: [f64; 3],
    /// Gravity g (acts only through ρ_c).
    pub gravity: f64,
    /// The internal actuators.
    pub actuators: Actuators,
}

/// The paper's J = diag(5, 5, 5).
const PAPER_J: [[f64; 3]; 3] = [[5.0, 0.0, 0.0], [0.0, 5.0, 0.0], [0.0, 0.0, 5.0]];
/// The paper's M₁₂ (symmetric: its columns are its rows).
const PAPER_M12: [[f64; 3]; 3] = [[1.0, 0.1, 0.1], [0.1, 1.0, 0.1], [0.1, 0.1, 1.0]];

impl ChaplyginParams {
    /// The paper's sphere with three rotors (Sec. 6.1 example): J = 5 I,
    /// M₁₂ as printed, M₂₂ = I, m_T = 2, a = 1, ρ_c = 0.
    pub fn paper_sphere() -> Self {
        Self {
            radius: 1.0,
            mass: 2.0,
            inertia: PAPER_J,
            com: [0.0; 3],
            gravity: 9.81,
            actuators: Actuators::Rotors {
                columns: PAPER_M12.to_vec(),
                inertias: vec![1.0; 3],
            },
        }
    }
    /// The paper's top (Sec. 6.2 example): the sphere's parameters with
    /// ρ_c = (0, 0, −0.1) and g = 9.81. The paper's printed top results need a
    /// gravity torque coefficient m_T g = 1, i.e. g = 0.5 (design note §7.3).
    pub fn paper_top() -> Self {
        Self {
            com: [0.0, 0.0, -0.1],
            ..Self::paper_sphere()
        }
    }
}

/// Why a parameter set is rejected.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ChaplyginError {
    /// A value is NaN or infinite.
    #[error("the Chaplygin parameter {what} is not finite ({value}); give finite numbers")]
    NonFinite {
        /// Which parameter.
        what: String,
        /// Its value.
        value: f64,
    },
    /// A parameter is out of range.
    #[error("invalid Chaplygin parameter {what}: {reason}")]
    Invalid {
        /// Which parameter.
        what: String,
        /// Why and how to fix it.
        reason: String,
    },
}

/// What a Chaplygin body conserves under internal torques
/// ([`ChaplyginRobot::conserved_quantities`]).
#[derive(Debug, Clone, PartialEq, Serialize, serde::Deserialize)]
pub struct ConservedQuantities {
    /// One name per conserved scalar.
    pub names: Vec<String>,
    /// What they are and why (or why nothing is conserved).
    pub description: String,
}

impl ConservedQuantities {
    /// How many scalars are conserved: the codimension of the level sets
    /// every motion stays in, hence a lower bound on tangent_dim − rank of
    /// the accessibility distribution.
    pub fn count(&self) -> usize {
        self.names.len()
    }
}

/// A multibody Chaplygin sphere/top as a control-affine system (see the
/// module docs for the equations and the state layout).
///
/// ```
/// use nonholonomic::system::ControlAffine;
/// use nonholonomic_models::chaplygin::{ChaplyginParams, ChaplyginRobot};
/// let sphere = ChaplyginRobot::new(ChaplyginParams::paper_sphere())?;
/// assert_eq!((sphere.nx(), sphere.nu()), (15, 3));
/// // At rest nothing moves: the drift vanishes.
/// let q = sphere.rest_state(&[0.0; 3], &[0.0; 2]);
/// let (mut f, mut g) = (vec![0.0; 15], vec![0.0; 45]);
/// sphere.fields(&q, &mut f, &mut g);
/// assert!(f.iter().all(|v| v.abs() < 1e-15));
/// # Ok::<(), nonholonomic_models::chaplygin::ChaplyginError>(())
/// ```
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ChaplyginRobot {
    params: ChaplyginParams,
    n: usize,
    shape_inputs: bool,
    /// The plan limits of its model file (none for the built-in models).
    #[serde(skip)]
    limits: DeclaredLimits,
}

/// The blocks of M(Γ, r) and what the dynamics need besides.
struct Blocks<S> {
    m11: [[S; 3]; 3],
    /// Columns of M₁₂.
    m12: [V3<S>; MAX_ACTUATORS],
    m22: [S; MAX_ACTUATORS],
    /// m_T ρ_c(r).
    mrc: V3<S>,
    /// Slider positions ρᵢ(r) (sliders only).
    rho: [V3<S>; MAX_ACTUATORS],
}

impl ChaplyginRobot {
    /// Validate the parameters and build the model (inputs: actuator torques).
    pub fn new(mut params: ChaplyginParams) -> Result<Self, ChaplyginError> {
        validate(&mut params)?;
        let n = params.actuators.len();
        let robot = Self {
            params,
            n,
            shape_inputs: false,
            limits: DeclaredLimits::default(),
        };
        robot.check_mass_matrix()?;
        Ok(robot)
    }

    /// The same robot with the plan limits of its model file.
    pub fn with_declared_limits(mut self, limits: DeclaredLimits) -> Self {
        self.limits = limits;
        self
    }

    /// The plan limits its model file declares (`[bounds]`, `[[constraint]]`).
    pub fn declared_limits(&self) -> &DeclaredLimits {
        &self.limits
    }

    /// The same robot with the paper's inputs ũ, u = Δ(Γ) ũ (Sec. 4): the
    /// control fields become Yᵢ = [−Aᵢ(Γ); eᵢ] in (ω̇, r̈).
    pub fn with_shape_inputs(&self) -> Self {
        Self {
            shape_inputs: true,
            ..self.clone()
        }
    }

    /// Whether the inputs are ũ (true) or the actuator torques u (false).
    pub fn has_shape_inputs(&self) -> bool {
        self.shape_inputs
    }

    /// The parameters.
    pub fn params(&self) -> &ChaplyginParams {
        &self.params
    }

    /// Number n of actuators.
    pub fn actuators(&self) -> usize {
        self.n
    }

    /// Whether the actuators are rotors.
    pub fn has_rotors(&self) -> bool {
        matches!(self.params.actuators, Actuators::Rotors { .. })
    }

    /// Whether ρ_c = 0 and no slider moves it (Chaplygin's sphere).
    pub fn is_sphere(&self) -> bool {
        self.params.com == [0.0; 3] && self.has_rotors()
    }

    /// The state at rest with attitude exp(ẑ) and contact position `x`
    /// (shape r = 0).
    pub fn rest_state(&self, z: &[f64; 3], x: &[f64; 2]) -> Vec<f64> {
        let mut q = vec![0.0; self.nx()];
        q[..4].copy_from_slice(&rotation::quat_exp(z));
        q[POS..POS + 2].copy_from_slice(x);
        q
    }

    /// Index of ṙ₁ in the state.
    pub fn rate_offset(&self) -> usize {
        SHAPE + self.n
    }

    /// Γ = Rᵀe₃ of a state (generic).
    pub fn gamma<S: Scalar>(&self, q: &[S]) -> V3<S> {
        let r = rotation::quat_to_matrix(&q[..4]);
        r[2]
    }

    fn blocks<S: Scalar>(&self, gamma: &V3<S>, shape: &[S]) -> Blocks<S> {
        let p = &self.params;
        let (a, mt) = (S::from(p.radius), S::from(p.mass));
        let mut j = [[S::from(0.0); 3]; 3];
        for (row, prow) in j.iter_mut().zip(&p.inertia) {
            for (v, pv) in row.iter_mut().zip(prow) {
                *v = S::from(*pv);
            }
        }
        let mut mrc = scale(mt, &v3(&p.com));
        let mut m12 = [zero3(); MAX_ACTUATORS];
        let mut m22 = [S::from(0.0); MAX_ACTUATORS];
        let mut rho = [zero3(); MAX_ACTUATORS];
        match &p.actuators {
            Actuators::Rotors { columns, inertias } => {
                for i in 0..self.n {
                    m12[i] = v3(&columns[i]);
                    m22[i] = S::from(inertias[i]);
                }
            }
            Actuators::Sliders {
                axes,
                offsets,
                masses,
            } => {
                let ag = scale(a, gamma);
                for i in 0..self.n {
                    let (nu, r0, mi) = (v3(&axes[i]), v3(&offsets[i]), S::from(masses[i]));
                    let ri = add(&r0, &scale(shape[i], &nu));
                    // J(r) = J(0) − Σ mᵢ (ρ̂ᵢρ̂ᵢ − ρ̂ᵢ₀ρ̂ᵢ₀).
                    let (h, h0) = (hat_hat(&ri, &ri), hat_hat(&r0, &r0));
                    for (r, c) in (0..3).flat_map(|r| (0..3).map(move |c| (r, c))) {
                        j[r][c] -= mi * (h[r][c] - h0[r][c]);
                    }
                    mrc = add(&mrc, &scale(mi * shape[i], &nu));
                    m12[i] = scale(mi, &cross(&add(&ri, &ag), &nu));
                    m22[i] = mi;
                    rho[i] = ri;
                }
            }
        }
        // M₁₁ = J − a (m̂ρ_c Γ̂ + Γ̂ m̂ρ_c) − m_T a² Γ̂Γ̂.
        let (h1, h2, gg) = (
            hat_hat(&mrc, gamma),
            hat_hat(gamma, &mrc),
            hat_hat(gamma, gamma),
        );
        let mut m11 = j;
        for (r, c) in (0..3).flat_map(|r| (0..3).map(move |c| (r, c))) {
            m11[r][c] -= a * (h1[r][c] + h2[r][c]) + mt * a * a * gg[r][c];
        }
        Blocks {
            m11,
            m12,
            m22,
            mrc,
            rho,
        }
    }

    /// The full mass matrix M(Γ, r) ((3+n) × (3+n)), row-major.
    pub fn mass_matrix(&self, gamma: &[f64; 3], shape: &[f64]) -> Vec<f64> {
        let b = self.blocks(gamma, shape);
        let d = 3 + self.n;
        let mut m = vec![0.0; d * d];
        fill_mass(&b, self.n, |r, c, v| m[r * d + c] = v);
        m
    }

    /// The mechanical connection A = M₁₁⁻¹M₁₂ (columns Aᵢ) and the Schur
    /// complement Δ = M₂₂ − M₂₁ M₁₁⁻¹ M₁₂ (n × n, row-major) at (Γ, r),
    /// generic over the scalar (design note §2).
    pub fn connection<S: Scalar>(&self, gamma: &V3<S>, shape: &[S]) -> (Vec<V3<S>>, Vec<S>) {
        let b = self.blocks(gamma, shape);
        let n = self.n;
        let mut m = [[S::from(0.0); MAX_DIM]; MAX_DIM];
        for r in 0..3 {
            for c in 0..3 {
                m[r][c] = b.m11[r][c];
            }
        }
        let mut rhs = [[S::from(0.0); MAX_DIM]; MAX_ACTUATORS];
        for i in 0..n {
            rhs[i][..3].copy_from_slice(&b.m12[i]);
        }
        let ok = cholesky_solve(&mut m, 3, &mut rhs, n);
        let nan = S::from(f64::NAN);
        let a: Vec<V3<S>> = (0..n)
            .map(|i| {
                if ok {
                    [rhs[i][0], rhs[i][1], rhs[i][2]]
                } else {
                    [nan; 3]
                }
            })
            .collect();
        let mut delta = vec![S::from(0.0); n * n];
        for i in 0..n {
            for k in 0..n {
                let d0 = if i == k { b.m22[i] } else { S::from(0.0) };
                delta[i * n + k] = d0 - dot(&b.m12[i], &a[k]);
            }
        }
        (a, delta)
    }

    /// Total energy E = ½ ξᵀ M ξ + m_T g ρ_c(r)·Γ of a state (§3.1).
    pub fn energy(&self, q: &[f64]) -> f64 {
        let n = self.n;
        let gamma = self.gamma(q);
        let shape = &q[SHAPE..SHAPE + n];
        let xi: Vec<f64> = q[OMEGA..OMEGA + 3]
            .iter()
            .chain(&q[SHAPE + n..SHAPE + 2 * n])
            .copied()
            .collect();
        let m = self.mass_matrix(&gamma, shape);
        let d = 3 + n;
        let kinetic: f64 = (0..d)
            .map(|r| (0..d).map(|c| xi[r] * m[r * d + c] * xi[c]).sum::<f64>())
            .sum::<f64>()
            * 0.5;
        let b = self.blocks(&gamma, shape);
        kinetic + self.params.gravity * dot(&b.mrc, &gamma)
    }

    /// The angular momentum K = M₁₁ω + M₁₂ṙ about the contact point (body frame).
    pub fn momentum(&self, q: &[f64]) -> [f64; 3] {
        let n = self.n;
        let gamma = self.gamma(q);
        let b = self.blocks(&gamma, &q[SHAPE..SHAPE + n]);
        let omega = [q[OMEGA], q[OMEGA + 1], q[OMEGA + 2]];
        let mut k = mat_vec(&b.m11, &omega);
        for i in 0..n {
            k = add(&k, &scale(q[SHAPE + n + i], &b.m12[i]));
        }
        k
    }

    /// The rotation matrix R of a state.
    pub fn attitude(&self, q: &[f64]) -> [[f64; 3]; 3] {
        rotation::quat_to_matrix(&q[..4])
    }

    /// Exponential coordinates z = log(Reᵀ R) of a state relative to the
    /// attitude with quaternion `qe`.
    pub fn exponential_coordinates(&self, q: &[f64], qe: &[f64; 4]) -> [f64; 3] {
        let qn = [q[0], q[1], q[2], q[3]];
        rotation::quat_log(&rotation::quat_mul(&rotation::quat_conj(qe), &qn))
    }

    /// The functions of the state that stay constant along every motion
    /// under arbitrary internal torques (forces) u — first integrals of
    /// q̇ = f(q) + G(q) u for every u(t), which no choice of controls can
    /// change.
    ///
    /// In spatial coordinates the momentum balance (module docs) reads
    /// d(RK)/dt = R [m_T a ((ρ_c × Γ)·ω) ω − a (ω × Γ) × (E ṙ) + m_T g Γ × ρ_c]
    /// (the internal torques do not appear). For Chaplygin's sphere with
    /// rotors (ρ_c = 0, E = 0) the right side vanishes: the three components
    /// of the spatial angular momentum about the contact point, R K, are
    /// conserved. For a top (ρ_c ≠ 0) gravity turns RK about the horizontal
    /// and the term m_T a ((ρ_c × Γ)·ω)(Γ·ω) changes its vertical component
    /// Γ·K = e₃·RK (`tests/chaplygin_dynamics.rs`, "top_vertical_momentum");
    /// sliders move ρ_c (E ≠ 0) and likewise. The energy is not conserved
    /// once torques act. So the list is R K for the sphere and empty
    /// otherwise (checked by simulation in `tests/chaplygin_geometry.rs`).
    pub fn conserved_quantities(&self) -> ConservedQuantities {
        if self.is_sphere() {
            ConservedQuantities {
                names: vec!["(RK)_x".into(), "(RK)_y".into(), "(RK)_z".into()],
                description: "spatial angular momentum about the contact point, R K \
                              (K = M₁₁ω + M₁₂ṙ): no external torque about it when \
                              ρ_c = 0"
                    .into(),
            }
        } else {
            ConservedQuantities {
                names: vec![],
                description: if self.has_rotors() {
                    "none: gravity and the offset centre of mass ρ_c change R K, its \
                     vertical component Γ·K included"
                        .into()
                } else {
                    "none: the sliders move the centre of mass (ρ_c(r), E ṙ ≠ 0), so \
                     R K changes, its vertical component Γ·K included"
                        .into()
                },
            }
        }
    }

    /// The values of [`ChaplyginRobot::conserved_quantities`] at a state, in
    /// the same order (R K for the sphere, nothing otherwise).
    pub fn conserved_values(&self, q: &[f64]) -> Vec<f64> {
        if !self.is_sphere() {
            return vec![];
        }
        let (r, k) = (self.attitude(q), self.momentum(q));
        mat_vec(&r, &k).to_vec()
    }

    fn check_mass_matrix(&self) -> Result<(), ChaplyginError> {
        // M(Γ, 0) must be positive definite on the sphere of directions; test a
        // set of 26 directions (faces, edges and corners of the cube).
        let d = 3 + self.n;
        for i in -1i32..=1 {
            for j in -1i32..=1 {
                for k in -1i32..=1 {
                    if (i, j, k) == (0, 0, 0) {
                        continue;
                    }
                    let g = [f64::from(i), f64::from(j), f64::from(k)];
                    let nrm = (g[0] * g[0] + g[1] * g[1] + g[2] * g[2]).sqrt();
                    let gamma = [g[0] / nrm, g[1] / nrm, g[2] / nrm];
                    let b = self.blocks(&gamma, &vec![0.0; self.n]);
                    let mut m = [[0.0; MAX_DIM]; MAX_DIM];
                    fill_mass(&b, self.n, |r, c, v| m[r][c] = v);
                    let mut none = [[0.0; MAX_DIM]; 1];
                    if !cholesky_solve(&mut m, d, &mut none, 0) {
                        return Err(ChaplyginError::Invalid {
                            what: "inertia".into(),
                            reason: format!(
                                "the constrained mass matrix M(Γ) is not positive definite at Γ = \
                                 ({:.3}, {:.3}, {:.3}); J, the actuator inertias and ρ_c do not describe \
                                 a physical body (J must exceed the rotors' share M₁₂ M₂₂⁻¹ M₂₁)",
                                gamma[0], gamma[1], gamma[2]
                            ),
                        });
                    }
                }
            }
        }
        Ok(())
    }
}

fn fill_mass<S: Scalar>(b: &Blocks<S>, n: usize, mut set: impl FnMut(usize, usize, S)) {
    for r in 0..3 {
        for c in 0..3 {
            set(r, c, b.m11[r][c]);
        }
    }
    for i in 0..n {
        for r in 0..3 {
            set(r, 3 + i, b.m12[i][r]);
            set(3 + i, r, b.m12[i][r]);
        }
        for k in 0..n {
            set(3 + i, 3 + k, if i == k { b.m22[i] } else { S::from(0.0) });
        }
    }
}

fn validate(p: &mut ChaplyginParams) -> Result<(), ChaplyginError> {
    let finite = |what: &str, v: &[f64]| -> Result<(), ChaplyginError> {
        match v.iter().find(|x| !x.is_finite()) {
            Some(&value) => Err(ChaplyginError::NonFinite {
                what: what.into(),
                value,
            }),
            None => Ok(()),
        }
    };
    let invalid = |what: &str, reason: String| ChaplyginError::Invalid {
        what: what.into(),
        reason,
    };
    finite("radius", &[p.radius])?;
    finite("mass", &[p.mass])?;
    finite("gravity", &[p.gravity])?;
    finite("inertia", p.inertia.as_flattened())?;
    finite("centre of mass", &p.com)?;
    if p.radius <= 0.0 {
        return Err(invalid("radius", format!("{} must be > 0", p.radius)));
    }
    if p.mass <= 0.0 {
        return Err(invalid("mass", format!("{} must be > 0", p.mass)));
    }
    let jm = &p.inertia;
    for (r, c) in [(0, 1), (0, 2), (1, 2)] {
        if (jm[r][c] - jm[c][r]).abs() > 1e-12 * (jm[r][c].abs() + jm[c][r].abs()).max(1.0) {
            return Err(invalid(
                "inertia",
                format!(
                    "J is not symmetric (J{}{} = {} but J{}{} = {})",
                    r + 1,
                    c + 1,
                    jm[r][c],
                    c + 1,
                    r + 1,
                    jm[c][r]
                ),
            ));
        }
    }
    let minors = [
        jm[0][0],
        jm[0][0] * jm[1][1] - jm[0][1] * jm[1][0],
        jm[0][0] * (jm[1][1] * jm[2][2] - jm[1][2] * jm[2][1])
            - jm[0][1] * (jm[1][0] * jm[2][2] - jm[1][2] * jm[2][0])
            + jm[0][2] * (jm[1][0] * jm[2][1] - jm[1][1] * jm[2][0]),
    ];
    if minors.iter().any(|m| *m <= 0.0) {
        return Err(invalid(
            "inertia",
            format!(
                "J is not positive definite (leading minors {minors:?}); an inertia matrix needs all of them > 0"
            ),
        ));
    }
    let n = p.actuators.len();
    if n == 0 || n > MAX_ACTUATORS {
        return Err(invalid(
            "actuators",
            format!("{n} given; between 1 and {MAX_ACTUATORS} are supported"),
        ));
    }
    match &mut p.actuators {
        Actuators::Rotors { columns, inertias } => {
            if inertias.len() != n {
                return Err(invalid(
                    "rotor inertias",
                    format!(
                        "{} given for {n} rotors (M₂₂ is n × n diagonal)",
                        inertias.len()
                    ),
                ));
            }
            finite("M12", columns.as_flattened())?;
            finite("rotor inertias", inertias)?;
            if let Some(v) = inertias.iter().find(|v| **v <= 0.0) {
                return Err(invalid("rotor inertias", format!("{v} must be > 0")));
            }
        }
        Actuators::Sliders {
            axes,
            offsets,
            masses,
        } => {
            if offsets.len() != n || masses.len() != n {
                return Err(invalid(
                    "sliders",
                    format!(
                        "{n} axes but {} offsets and {} masses; give one of each per slider",
                        offsets.len(),
                        masses.len()
                    ),
                ));
            }
            finite("slider axes", axes.as_flattened())?;
            finite("slider offsets", offsets.as_flattened())?;
            finite("slider masses", masses)?;
            if let Some(v) = masses.iter().find(|v| **v <= 0.0) {
                return Err(invalid("slider masses", format!("{v} must be > 0")));
            }
            if masses.iter().sum::<f64>() >= p.mass {
                return Err(invalid(
                    "slider masses",
                    format!("their sum must be below the total mass {}", p.mass),
                ));
            }
            for (i, ax) in axes.iter_mut().enumerate() {
                let l = (ax[0] * ax[0] + ax[1] * ax[1] + ax[2] * ax[2]).sqrt();
                if l <= 1e-12 {
                    return Err(invalid("slider axes", format!("axis {} is zero", i + 1)));
                }
                ax.iter_mut().for_each(|c| *c /= l);
            }
        }
    }
    Ok(())
}

impl ControlAffine for ChaplyginRobot {
    fn nx(&self) -> usize {
        SHAPE + 2 * self.n
    }
    fn nu(&self) -> usize {
        self.n
    }
    fn fields<S: Scalar>(&self, q: &[S], f: &mut [S], g: &mut [S]) {
        let n = self.n;
        let p = &self.params;
        let (a, mt, grav) = (S::from(p.radius), S::from(p.mass), S::from(p.gravity));
        let zero = S::from(0.0);
        let rot = rotation::quat_to_matrix(&q[..4]);
        let gamma = rot[2];
        let omega = [q[OMEGA], q[OMEGA + 1], q[OMEGA + 2]];
        let shape = &q[SHAPE..SHAPE + n];
        let rate = &q[SHAPE + n..SHAPE + 2 * n];
        // Kinematics: q̇ = ½ q ⊗ (0, ω), ẋ = [−a e₃ × Rω]₁,₂.
        let half = S::from(0.5);
        let (w, v) = (q[0], [q[1], q[2], q[3]]);
        let vxw = cross(&v, &omega);
        f[0] = -half * dot(&v, &omega);
        for k in 0..3 {
            f[1 + k] = half * (w * omega[k] + vxw[k]);
        }
        let rw = mat_vec(&rot, &omega);
        f[POS] = a * rw[1];
        f[POS + 1] = -a * rw[0];
        f[SHAPE..SHAPE + n].copy_from_slice(rate);

        let b = self.blocks(&gamma, shape);
        let gdot = cross(&gamma, &omega);
        // K and the momentum balance about the contact point.
        let mut k = mat_vec(&b.m11, &omega);
        let mut e = zero3::<S>(); // E ṙ = m_T ρ̇_c
        for i in 0..n {
            k = add(&k, &scale(rate[i], &b.m12[i]));
        }
        let mut shape_force = [zero; MAX_ACTUATORS];
        let mut m11dot_w;
        let mut m12dot_r = zero3::<S>();
        // Ṁ₁₁ω from Γ̇ and ṙ (see the module docs; (û v̂) w = u × (v × w)).
        m11dot_w = scale(
            -a,
            &add(
                &cross(&b.mrc, &cross(&gdot, &omega)),
                &cross(&gdot, &cross(&b.mrc, &omega)),
            ),
        );
        m11dot_w = sub(
            &m11dot_w,
            &scale(
                mt * a * a,
                &add(
                    &cross(&gdot, &cross(&gamma, &omega)),
                    &cross(&gamma, &cross(&gdot, &omega)),
                ),
            ),
        );
        if let Actuators::Sliders { axes, masses, .. } = &p.actuators {
            for i in 0..n {
                let (nu, mi) = (v3(&axes[i]), S::from(masses[i]));
                let ri = b.rho[i];
                e = add(&e, &scale(mi * rate[i], &nu));
                // J̇ω = −Σ mᵢ ṙᵢ (ν × (ρ × ω) + ρ × (ν × ω)).
                m11dot_w = sub(
                    &m11dot_w,
                    &scale(
                        mi * rate[i],
                        &add(
                            &cross(&nu, &cross(&ri, &omega)),
                            &cross(&ri, &cross(&nu, &omega)),
                        ),
                    ),
                );
                m12dot_r = add(&m12dot_r, &scale(mi * a * rate[i], &cross(&gdot, &nu)));
                shape_force[i] =
                    -mi * (dot(&nu, &cross(&omega, &cross(&omega, &ri))) + grav * dot(&nu, &gamma));
            }
            m11dot_w = sub(
                &m11dot_w,
                &scale(
                    a,
                    &add(
                        &cross(&e, &cross(&gamma, &omega)),
                        &cross(&gamma, &cross(&e, &omega)),
                    ),
                ),
            );
        }
        let rc_term = scale(a * dot(&cross(&b.mrc, &gamma), &omega), &omega);
        let mut f1 = add(&cross(&k, &omega), &rc_term);
        f1 = sub(&f1, &scale(a, &cross(&cross(&omega, &gamma), &e)));
        f1 = add(&f1, &scale(grav, &cross(&gamma, &b.mrc)));
        f1 = sub(&sub(&f1, &m11dot_w), &m12dot_r);

        // Solve M [ω̇; r̈] = [f1; shape forces] and M X = [0; I] with one
        // factorisation: X's columns are the torque fields.
        let d = 3 + n;
        let mut m = [[zero; MAX_DIM]; MAX_DIM];
        fill_mass(&b, n, |r, c, v| m[r][c] = v);
        let mut rhs = [[zero; MAX_DIM]; 1 + MAX_ACTUATORS];
        rhs[0][..3].copy_from_slice(&f1);
        rhs[0][3..d].copy_from_slice(&shape_force[..n]);
        let cols = if self.shape_inputs {
            1
        } else {
            for i in 0..n {
                rhs[1 + i][3 + i] = S::from(1.0);
            }
            1 + n
        };
        if !cholesky_solve(&mut m, d, &mut rhs, cols) {
            // Not positive definite (validated at construction, so only for
            // a state far off the model's domain): poison the result so the
            // integrator reports it instead of returning nonsense.
            f.iter_mut().for_each(|v| *v = S::from(f64::NAN));
            return;
        }
        f[OMEGA..OMEGA + 3].copy_from_slice(&rhs[0][..3]);
        f[SHAPE + n..SHAPE + 2 * n].copy_from_slice(&rhs[0][3..d]);
        g.iter_mut().for_each(|v| *v = zero);
        if self.shape_inputs {
            // Yᵢ = M⁻¹[0; Δᵢ] = [−Aᵢ; eᵢ] with Aᵢ = M₁₁⁻¹ M₁₂ᵢ (design note §4).
            let mut m11 = [[zero; MAX_DIM]; MAX_DIM];
            for r in 0..3 {
                m11[r][..3].copy_from_slice(&b.m11[r]);
            }
            let mut acols = [[zero; MAX_DIM]; MAX_ACTUATORS];
            for i in 0..n {
                acols[i][..3].copy_from_slice(&b.m12[i]);
            }
            if !cholesky_solve(&mut m11, 3, &mut acols, n) {
                f.iter_mut().for_each(|v| *v = S::from(f64::NAN));
                return;
            }
            for i in 0..n {
                for r in 0..3 {
                    g[(OMEGA + r) * n + i] = -acols[i][r];
                }
                g[(SHAPE + n + i) * n + i] = S::from(1.0);
            }
        } else {
            for i in 0..n {
                for r in 0..d {
                    let row = if r < 3 { OMEGA + r } else { SHAPE + n + r - 3 };
                    g[row * n + i] = rhs[1 + i][r];
                }
            }
        }
    }
    fn is_angle(&self, i: usize) -> bool {
        self.has_rotors() && (SHAPE..SHAPE + self.n).contains(&i)
    }
    /// S³ × ℝ⁵ × (rotor angles or slider positions) × ℝⁿ: the attitude
    /// quaternion (4 coordinates, 3 tangent directions ω), then x, ω, r, ṙ;
    /// rotor angles are [`Block::Angle`]s, so goal errors wrap them as
    /// [`ControlAffine::is_angle`] says. Tangent dimension 8 + 2n = nx − 1
    /// (14 for three actuators).
    fn state_space(&self) -> StateSpace {
        let flags: Vec<bool> = (POS..self.nx()).map(|i| self.is_angle(i)).collect();
        let rest = StateSpace::from_angle_flags(&flags);
        StateSpace::new(std::iter::once(Block::UnitQuaternion).chain(rest.blocks().iter().copied()))
    }
    fn depends_on(&self, i: usize) -> bool {
        // The fields never read x; rotor angles do not enter M either.
        !(i == POS || i == POS + 1 || (self.has_rotors() && (SHAPE..SHAPE + self.n).contains(&i)))
    }
    fn state_names(&self) -> Vec<String> {
        let mut v: Vec<String> = ["q0", "q1", "q2", "q3", "x1", "x2", "w1", "w2", "w3"]
            .iter()
            .map(|s| s.to_string())
            .collect();
        v.extend((1..=self.n).map(|i| format!("r{i}")));
        v.extend((1..=self.n).map(|i| format!("rdot{i}")));
        v
    }
    fn input_names(&self) -> Vec<String> {
        let p = if self.shape_inputs { "ut" } else { "u" };
        (1..=self.n).map(|i| format!("{p}{i}")).collect()
    }
}
