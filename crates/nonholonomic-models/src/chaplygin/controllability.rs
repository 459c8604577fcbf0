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

use std::fmt;

use nonholonomic::analysis::{Field, RankTest, eval_field, hall_basis, rank_test};
use nonholonomic::system::{ControlAffine, Scalar};
use num_dual::Dual;
use serde::Serialize;

use super::{
    Actuators, ChaplyginError, ChaplyginParams, ChaplyginRobot, OMEGA, POS, SHAPE, rotation,
};

// ---------------------------------------------------------------------------
// Analysis instances
// ---------------------------------------------------------------------------

/// The paper's parameters (a = 1, m_T = 2, J = 5 I) with the first two of its
/// three rotors: M₁₂ columns (1, 0.1, 0.1) and (0.1, 1, 0.1), rotor inertias 1
/// (so J − M₁₂M₂₂⁻¹M₂₁ ≻ 0). Appendix 8.2 notation: Δ₁₂ = J₁₂J₂₁ − J₁₁J₂₂ =
/// −0.99 ≠ 0, hence locally fibre configuration controllable at Γ_e = e₃.
pub fn two_rotor_sphere() -> ChaplyginParams {
    let mut p = ChaplyginParams::paper_sphere();
    p.actuators = Actuators::Rotors {
        columns: vec![[1.0, 0.1, 0.1], [0.1, 1.0, 0.1]],
        inertias: vec![1.0; 2],
    };
    p
}

/// [`two_rotor_sphere`] with the paper's top centre of mass ρ_c = (0, 0, −0.1)
/// and g = 9.81 (equilibrium Γ_e = e₃). Lemma 5.2's J Γ_e·(M₁₂(1) × M₁₂(2)) =
/// 5·0.99 = 4.95 ≠ 0.
pub fn two_rotor_top() -> ChaplyginParams {
    ChaplyginParams {
        com: [0.0, 0.0, -0.1],
        ..two_rotor_sphere()
    }
}

/// The slider body: the paper's top (a = 1, m_T = 2 with the sliders, ρ_c =
/// (0, 0, −0.1) at r = 0, g = 9.81) with its J = 5 I made slightly
/// anisotropic, J = [[4.5, 0.2, 0], [0.2, 5, 0], [0, 0, 5.5]] (about C, the
/// sliders at r = 0 included). With a horizontally isotropic M₁₁(Γ_e) the
/// Krylov space of Lemma A.1 is degenerate: 𝒜Y is then an eigenvector of 𝒜
/// on the horizontal directions, and the rank drops from 3 to 2.
fn slider_body(actuators: Actuators) -> ChaplyginParams {
    ChaplyginParams {
        inertia: [[4.5, 0.2, 0.0], [0.2, 5.0, 0.0], [0.0, 0.0, 5.5]],
        actuators,
        ..ChaplyginParams::paper_top()
    }
}

/// The slider body (see `slider_body`: the paper's top with J slightly
/// anisotropic) with one slider of mass 0.2 on the axis `axis` (normalised)
/// through ρ₁₀ = (0.3, 0.2, −0.4). The equilibrium is Γ_e = e₃ at r = 0. A
/// generic axis violates Lemma A.1; `axis = e₃` (ν ∥ Γ_e) satisfies it.
pub fn one_slider_top(axis: [f64; 3]) -> ChaplyginParams {
    slider_body(Actuators::Sliders {
        axes: vec![axis],
        offsets: vec![[0.3, 0.2, -0.4]],
        masses: vec![0.2],
    })
}

/// The slider body with two sliders of mass 0.2: axes (1, 0, 0.3) and
/// (0, 1, 0.3) (normalised) through (0.2, 0.1, −0.3) and (−0.1, 0.2, −0.3).
/// Equilibrium Γ_e = e₃ at r = 0; the Aᵢ are not collinear with Γ_e, so the
/// sufficient condition of Sec. 5.3 (Case 2) fails.
pub fn two_slider_top() -> ChaplyginParams {
    slider_body(Actuators::Sliders {
        axes: vec![[1.0, 0.0, 0.3], [0.0, 1.0, 0.3]],
        offsets: vec![[0.2, 0.1, -0.3], [-0.1, 0.2, -0.3]],
        masses: vec![0.2, 0.2],
    })
}

// ---------------------------------------------------------------------------
// Equilibrium attitude
// ---------------------------------------------------------------------------

/// A unit quaternion with R(q)ᵀ e₃ = Γ (the shortest rotation taking Γ to e₃).
pub fn attitude_for(gamma: &[f64; 3]) -> [f64; 4] {
    let g = normalized(gamma);
    // Γ × e₃ = (Γ₂, −Γ₁, 0).
    let axis = [g[1], -g[0], 0.0];
    let s = norm(&axis);
    if s < 1e-300 {
        let z = if g[2] > 0.0 {
            [0.0; 3]
        } else {
            [std::f64::consts::PI, 0.0, 0.0]
        };
        return rotation::quat_exp(&z);
    }
    let angle = s.atan2(g[2]);
    rotation::quat_exp(&[axis[0] * angle / s, axis[1] * angle / s, 0.0])
}

// ---------------------------------------------------------------------------
// The mechanical system and its symmetric products
// ---------------------------------------------------------------------------

/// A configuration vector field of the mechanical system, in quasi-velocity
/// components (ω, ṙ), built from the inputs and gravity by symmetric products.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub enum SymField {
    /// Yᵢ = [−Aᵢ; eᵢ] (0-based index).
    Input(usize),
    /// Y_g = M⁻¹[m_T g Γ × ρ_c; 0].
    Gravity,
    /// The symmetric product ⟨X : Y⟩.
    Product(Box<SymField>, Box<SymField>),
}

impl SymField {
    /// ⟨a : b⟩.
    pub fn product(a: SymField, b: SymField) -> SymField {
        SymField::Product(Box::new(a), Box::new(b))
    }

    /// The vertical lift as a bracket of the first-order system's fields
    /// (inputs 0..n are Yᵢ^lift, input n is Y_g^lift):
    /// ⟨X:Y⟩^lift = [X^lift, [Z, Y^lift]].
    pub fn lifted(&self, n: usize) -> Field {
        match self {
            SymField::Input(i) => Field::Input(*i),
            SymField::Gravity => Field::Input(n),
            SymField::Product(x, y) => {
                Field::bracket(x.lifted(n), Field::bracket(Field::Drift, y.lifted(n)))
            }
        }
    }
}

impl fmt::Display for SymField {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            SymField::Input(i) => write!(f, "Y{}", i + 1),
            SymField::Gravity => write!(f, "Yg"),
            SymField::Product(a, b) => write!(f, "<{a}:{b}>"),
        }
    }
}

/// The robot as a first-order mechanical control system (module docs): drift
/// Z = robot drift with the sliders' weight held by their actuators, input
/// fields Y₁^lift … Yₙ^lift and Y_g^lift (input n). State layout as the
/// robot's.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MechanicalSystem {
    torque: ChaplyginRobot,
    shaped: ChaplyginRobot,
    n: usize,
}

impl MechanicalSystem {
    /// Build it from a robot (either input convention).
    pub fn new(robot: &ChaplyginRobot) -> Result<Self, ChaplyginError> {
        let torque = ChaplyginRobot::new(robot.params().clone())?;
        let shaped = torque.with_shape_inputs();
        Ok(Self {
            n: torque.actuators(),
            torque,
            shaped,
        })
    }

    /// The robot (torque inputs).
    pub fn robot(&self) -> &ChaplyginRobot {
        &self.torque
    }

    /// Dimension 3 + n of the quasi-velocity ξ = (ω, ṙ).
    pub fn velocity_dim(&self) -> usize {
        3 + self.n
    }

    /// The state at rest with Γ = `gamma` (normalised), x = 0, r = 0.
    pub fn rest_state(&self, gamma: &[f64; 3]) -> Vec<f64> {
        let mut q = vec![0.0; self.nx()];
        q[..4].copy_from_slice(&attitude_for(gamma));
        q
    }

    /// The (ω, ṙ) rows of a state-space vector.
    pub fn velocity_part<S: Copy>(&self, v: &[S]) -> Vec<S> {
        let rate = SHAPE + self.n;
        v[OMEGA..OMEGA + 3]
            .iter()
            .chain(&v[rate..rate + self.n])
            .copied()
            .collect()
    }

    /// The field `field` at the state `q` in quasi-velocity components
    /// (exact: nested forward-mode AD of the lifted brackets).
    pub fn eval(&self, field: &SymField, q: &[f64]) -> nonholonomic::Result<Vec<f64>> {
        let v = eval_field(self, &field.lifted(self.n), q)?;
        Ok(self.velocity_part(&v))
    }

    /// 𝒜 = ∂Y_g/∂q at `q` as a map on quasi-velocities (columns 𝒜eₖ):
    /// 𝒜X = d/dε Y_g(q + ε q̇(X)), q̇(X) the configuration rates of the
    /// velocity X. At an equilibrium (Y_g(q) = 0), ⟨Y_g : X⟩(q) = 𝒜 X(q).
    pub fn gravity_jacobian(&self, q: &[f64]) -> Vec<Vec<f64>> {
        (0..self.velocity_dim())
            .map(|k| {
                let rates = self.configuration_rates(q, k);
                let qd: Vec<Dual<f64>> = q
                    .iter()
                    .zip(&rates)
                    .map(|(a, b)| Dual::new(*a, *b))
                    .collect();
                self.velocity_part(&self.gravity(&qd))
                    .iter()
                    .map(|d| d.eps)
                    .collect()
            })
            .collect()
    }

    /// Configuration rates (velocity rows zero) of the unit quasi-velocity eₖ
    /// at the configuration of `q`.
    fn configuration_rates(&self, q: &[f64], k: usize) -> Vec<f64> {
        let mut state = self.at_rest(q);
        let row = if k < 3 {
            OMEGA + k
        } else {
            SHAPE + self.n + k - 3
        };
        state[row] = 1.0;
        let mut f = vec![0.0; self.nx()];
        let mut g = vec![0.0; self.nx() * self.n];
        self.torque.fields(&state, &mut f, &mut g);
        for v in self.velocity_part_indices() {
            f[v] = 0.0;
        }
        f
    }

    fn velocity_part_indices(&self) -> impl Iterator<Item = usize> {
        (OMEGA..OMEGA + 3).chain(SHAPE + self.n..SHAPE + 2 * self.n)
    }

    /// `q` with the velocity rows set to zero.
    fn at_rest<S: Scalar>(&self, q: &[S]) -> Vec<S> {
        let mut s = q.to_vec();
        for v in self.velocity_part_indices() {
            s[v] = S::from(0.0);
        }
        s
    }

    /// Drift with the sliders' weight held: f + Σₖ gₖ^torque · g mₖ νₖ·Γ.
    fn drift<S: Scalar>(&self, q: &[S], f: &mut [S]) {
        let (nx, n) = (self.nx(), self.n);
        let mut g = vec![S::from(0.0); nx * n];
        self.torque.fields(q, f, &mut g);
        let hold = self.slider_hold(q);
        for (row, fr) in f.iter_mut().enumerate() {
            for (k, h) in hold.iter().enumerate() {
                *fr += g[row * n + k] * *h;
            }
        }
    }

    /// The actuator forces g mₖ νₖ·Γ that hold the sliders (empty for rotors).
    fn slider_hold<S: Scalar>(&self, q: &[S]) -> Vec<S> {
        let p = self.torque.params();
        let Actuators::Sliders { axes, masses, .. } = &p.actuators else {
            return Vec::new();
        };
        let gamma = self.torque.gamma(q);
        axes.iter()
            .zip(masses)
            .map(|(nu, m)| {
                let d = gamma[0] * S::from(nu[0])
                    + gamma[1] * S::from(nu[1])
                    + gamma[2] * S::from(nu[2]);
                d * S::from(p.gravity * m)
            })
            .collect()
    }

    /// Y_g^lift at the configuration of `q`: the drift at zero velocity.
    fn gravity<S: Scalar>(&self, q: &[S]) -> Vec<S> {
        let rest = self.at_rest(q);
        let mut f = vec![S::from(0.0); self.nx()];
        self.drift(&rest, &mut f);
        f
    }
}

impl ControlAffine for MechanicalSystem {
    fn nx(&self) -> usize {
        self.torque.nx()
    }
    fn nu(&self) -> usize {
        self.n + 1
    }
    fn fields<S: Scalar>(&self, q: &[S], f: &mut [S], g: &mut [S]) {
        let (nx, n, m) = (self.nx(), self.n, self.n + 1);
        self.drift(q, f);
        let mut scratch = vec![S::from(0.0); nx];
        let mut y = vec![S::from(0.0); nx * n];
        self.shaped.fields(q, &mut scratch, &mut y);
        let yg = self.gravity(q);
        for row in 0..nx {
            g[row * m..row * m + n].copy_from_slice(&y[row * n..row * n + n]);
            g[row * m + n] = yg[row];
        }
    }
    fn state_names(&self) -> Vec<String> {
        self.torque.state_names()
    }
    fn input_names(&self) -> Vec<String> {
        let mut v: Vec<String> = (1..=self.n).map(|i| format!("Y{i}")).collect();
        v.push("Yg".into());
        v
    }
}

// ---------------------------------------------------------------------------
// The kinematic fields Y^A_i
// ---------------------------------------------------------------------------

/// The driftless system of the kinematic fields Y^A_i on (quaternion (4),
/// x (2), r (n)): q̇ = ½ q ⊗ (0, ω), ω = −Aᵢ(Γ, r), ẋ = [−a e₃ × Rω]₁,₂,
/// ṙ = eᵢ (module docs).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct KinematicSystem {
    robot: ChaplyginRobot,
}

impl KinematicSystem {
    /// The kinematic fields of `robot`.
    pub fn new(robot: &ChaplyginRobot) -> Self {
        Self {
            robot: robot.clone(),
        }
    }

    /// The point with Γ = `gamma`, x = 0, r = 0.
    pub fn point(&self, gamma: &[f64; 3]) -> Vec<f64> {
        let mut q = vec![0.0; self.nx()];
        q[..4].copy_from_slice(&attitude_for(gamma));
        q
    }
}

impl ControlAffine for KinematicSystem {
    fn nx(&self) -> usize {
        6 + self.robot.actuators()
    }
    fn nu(&self) -> usize {
        self.robot.actuators()
    }
    fn is_driftless(&self) -> bool {
        true
    }
    fn fields<S: Scalar>(&self, q: &[S], f: &mut [S], g: &mut [S]) {
        let n = self.nu();
        let zero = S::from(0.0);
        f.iter_mut().for_each(|v| *v = zero);
        g.iter_mut().for_each(|v| *v = zero);
        let rot = rotation::quat_to_matrix(&q[..4]);
        let (a, _) = self.robot.connection(&rot[2], &q[6..6 + n]);
        let radius = S::from(self.robot.params().radius);
        let half = S::from(0.5);
        for (i, ai) in a.iter().enumerate() {
            let w = [-ai[0], -ai[1], -ai[2]];
            let v = [q[1], q[2], q[3]];
            let vxw = [
                v[1] * w[2] - v[2] * w[1],
                v[2] * w[0] - v[0] * w[2],
                v[0] * w[1] - v[1] * w[0],
            ];
            g[i] = -half * (v[0] * w[0] + v[1] * w[1] + v[2] * w[2]);
            for k in 0..3 {
                g[(1 + k) * n + i] = half * (q[0] * w[k] + vxw[k]);
            }
            let rw: Vec<S> = (0..3)
                .map(|r| rot[r][0] * w[0] + rot[r][1] * w[1] + rot[r][2] * w[2])
                .collect();
            g[4 * n + i] = radius * rw[1];
            g[5 * n + i] = -radius * rw[0];
            g[(6 + i) * n + i] = S::from(1.0);
        }
    }
    fn state_names(&self) -> Vec<String> {
        let mut v: Vec<String> = ["q0", "q1", "q2", "q3", "x1", "x2"]
            .iter()
            .map(|s| s.to_string())
            .collect();
        v.extend((1..=self.nu()).map(|i| format!("r{i}")));
        v
    }
}

/// The fibre components (Ω₁, Ω₂, Ω₃, x₁, x₂) of a tangent vector `v` of the
/// kinematic system at `q`: Ω = 2 vec(q̄ ⊗ v_q)/|q|² (body angular velocity).
pub fn fibre_components(q: &[f64], v: &[f64]) -> [f64; 5] {
    let n2 = q[..4].iter().map(|c| c * c).sum::<f64>();
    let conj = [q[0], -q[1], -q[2], -q[3]];
    let p = rotation::quat_mul(&conj, &[v[0], v[1], v[2], v[3]]);
    let s = 2.0 / n2;
    [s * p[1], s * p[2], s * p[3], v[POS], v[POS + 1]]
}

// ---------------------------------------------------------------------------
// Small numerics (no nalgebra in this crate's library)
// ---------------------------------------------------------------------------

fn norm(v: &[f64]) -> f64 {
    v.iter().map(|x| x * x).sum::<f64>().sqrt()
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

fn cross(a: &[f64; 3], b: &[f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

fn normalized(v: &[f64; 3]) -> [f64; 3] {
    let l = norm(v);
    [v[0] / l, v[1] / l, v[2] / l]
}

/// Determinant of a square matrix given by its columns (LU with partial
/// pivoting).
pub fn determinant(columns: &[Vec<f64>]) -> f64 {
    let d = columns.len();
    let mut m: Vec<Vec<f64>> = (0..d)
        .map(|r| (0..d).map(|c| columns[c][r]).collect())
        .collect();
    let mut det = 1.0;
    for k in 0..d {
        let p = (k..d)
            .max_by(|&a, &b| m[a][k].abs().total_cmp(&m[b][k].abs()))
            .unwrap_or(k);
        if m[p][k] == 0.0 {
            return 0.0;
        }
        if p != k {
            m.swap(p, k);
            det = -det;
        }
        det *= m[k][k];
        for r in k + 1..d {
            let l = m[r][k] / m[k][k];
            for c in k..d {
                m[r][c] -= l * m[k][c];
            }
        }
    }
    det
}

/// Euclidean distance of `b` from span(`vectors`): pivoted modified
/// Gram–Schmidt (twice), dropping directions whose remaining norm is ≤
/// `rank_tol`·(largest vector norm).
pub fn span_residual(vectors: &[Vec<f64>], b: &[f64], rank_tol: f64) -> f64 {
    let scale = vectors.iter().map(|v| norm(v)).fold(0.0, f64::max);
    let mut rest: Vec<Vec<f64>> = vectors.to_vec();
    let mut basis: Vec<Vec<f64>> = Vec::new();
    while let Some((idx, nrm)) = rest
        .iter()
        .map(|v| norm(v))
        .enumerate()
        .max_by(|a, b| a.1.total_cmp(&b.1))
    {
        if nrm <= rank_tol * scale || nrm == 0.0 {
            break;
        }
        let e: Vec<f64> = rest.swap_remove(idx).iter().map(|x| x / nrm).collect();
        for v in rest.iter_mut() {
            project_out(v, &e);
        }
        basis.push(e);
    }
    let mut r = b.to_vec();
    for _ in 0..2 {
        for e in &basis {
            project_out(&mut r, e);
        }
    }
    norm(&r)
}

fn project_out(v: &mut [f64], e: &[f64]) {
    let c = dot(v, e);
    v.iter_mut().zip(e).for_each(|(x, y)| *x -= c * y);
}

/// A deterministic uniform generator (splitmix64) for the attitude samples.
fn uniform(state: &mut u64) -> f64 {
    *state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
    let mut z = *state;
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^= z >> 31;
    (z >> 11) as f64 / (1u64 << 53) as f64
}

/// A random unit vector (rejection sampling in the unit ball).
pub fn random_unit(state: &mut u64) -> [f64; 3] {
    loop {
        let v = [
            2.0 * uniform(state) - 1.0,
            2.0 * uniform(state) - 1.0,
            2.0 * uniform(state) - 1.0,
        ];
        let l = norm(&v);
        if l > 1e-3 && l <= 1.0 {
            return [v[0] / l, v[1] / l, v[2] / l];
        }
    }
}

// ---------------------------------------------------------------------------
// Options, report, errors
// ---------------------------------------------------------------------------

/// Options of [`analyze`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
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

/// What the analysis concludes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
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

/// A named field value at q_e (quasi-velocity components (ω, ṙ)).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FieldValue {
    /// E.g. "<Y1:Y2>".
    pub name: String,
    /// (ω, ṙ) components.
    pub value: Vec<f64>,
}

/// Whether a vector lies in a span.
#[derive(Debug, Clone, PartialEq, Serialize)]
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
#[derive(Debug, Clone, PartialEq, Serialize)]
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
#[derive(Debug, Clone, PartialEq, Serialize)]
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
#[derive(Debug, Clone, PartialEq, Serialize)]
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
#[derive(Debug, Clone, PartialEq, Serialize)]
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
#[derive(Debug, Clone, PartialEq, Serialize)]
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
#[derive(Debug, Clone, PartialEq, Serialize)]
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

/// The result of [`analyze`].
#[derive(Debug, Clone, PartialEq, Serialize)]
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

// ---------------------------------------------------------------------------
// The individual tests
// ---------------------------------------------------------------------------

/// The symmetric products at q_e: Yᵢ, ⟨Yᵢ:Yⱼ⟩ (i ≤ j, row-major) and ⟨Y_g:Yᵢ⟩.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Products {
    /// Yᵢ(q_e).
    pub y: Vec<Vec<f64>>,
    /// ⟨Yᵢ:Yⱼ⟩(q_e), `yy[i][j]` (symmetric).
    pub yy: Vec<Vec<Vec<f64>>>,
    /// ⟨Y_g:Yᵢ⟩(q_e).
    pub gy: Vec<Vec<f64>>,
    /// Y_g(q_e).
    pub yg: Vec<f64>,
}

/// Evaluate [`Products`] at the state `q`.
pub fn products(mech: &MechanicalSystem, q: &[f64]) -> nonholonomic::Result<Products> {
    let n = mech.robot().actuators();
    let inp = SymField::Input;
    let y = (0..n)
        .map(|i| mech.eval(&inp(i), q))
        .collect::<Result<_, _>>()?;
    let mut yy = vec![vec![Vec::new(); n]; n];
    for i in 0..n {
        for j in i..n {
            let v = mech.eval(&SymField::product(inp(i), inp(j)), q)?;
            yy[j][i] = v.clone();
            yy[i][j] = v;
        }
    }
    let gy = (0..n)
        .map(|i| mech.eval(&SymField::product(SymField::Gravity, inp(i)), q))
        .collect::<Result<_, _>>()?;
    let yg = mech.eval(&SymField::Gravity, q)?;
    Ok(Products { y, yy, gy, yg })
}

fn span_check(
    name: String,
    vectors: &[Vec<f64>],
    b: &[f64],
    opts: &ControllabilityOptions,
) -> SpanCheck {
    let nb = norm(b);
    let residual = span_residual(vectors, b, opts.rank_tol);
    let scale = vectors.iter().map(|v| norm(v)).fold(nb, f64::max);
    SpanCheck {
        name,
        norm: nb,
        residual,
        relative: if nb > 0.0 { residual / nb } else { 0.0 },
        in_span: residual <= opts.span_tol * scale,
    }
}

/// The degree-2 good/bad test: ⟨Yᵢ:Yᵢ⟩(q_e) ∈ span{Yⱼ(q_e)} for every i.
pub fn bad_products(p: &Products, opts: &ControllabilityOptions) -> Vec<SpanCheck> {
    (0..p.y.len())
        .map(|i| {
            let name = format!("<Y{0}:Y{0}> in span{{Y}}", i + 1);
            span_check(name, &p.y, &p.yy[i][i], opts)
        })
        .collect()
}

/// A(Γ_e), its singular values and (n ≥ 3) the smallest σ₃(A(Γ)) over random Γ.
pub fn connection_check(
    robot: &ChaplyginRobot,
    gamma_e: &[f64; 3],
    opts: &ControllabilityOptions,
) -> ConnectionCheck {
    let n = robot.actuators();
    let (a, _) = robot.connection(gamma_e, &vec![0.0; n]);
    let cols: Vec<Vec<f64>> = a.iter().map(|c| c.to_vec()).collect();
    let sampled = (n >= 3).then(|| {
        let mut state = opts.seed;
        (0..opts.samples)
            .map(|_| min_singular_value(robot, &random_unit(&mut state)))
            .fold(f64::INFINITY, f64::min)
    });
    ConnectionCheck {
        columns: a,
        singular_values: rank_test(&cols, 3, opts.rank_tol).singular_values,
        sampled_min_singular_value: sampled,
        samples: if n >= 3 { opts.samples } else { 0 },
    }
}

/// σ₃ of A(Γ) (r = 0): the smallest singular value of a 3 × n, n ≥ 3, A.
pub fn min_singular_value(robot: &ChaplyginRobot, gamma: &[f64; 3]) -> f64 {
    let n = robot.actuators();
    let (a, _) = robot.connection(gamma, &vec![0.0; n]);
    let cols: Vec<Vec<f64>> = a.iter().map(|c| c.to_vec()).collect();
    let s = rank_test(&cols, 3, 1e-10).singular_values;
    s.get(2).copied().unwrap_or(0.0)
}

/// Hall brackets of Y^A_i up to `degree` and the rank of their fibre parts.
pub fn fibre_accessibility(
    kin: &KinematicSystem,
    q: &[f64],
    degree: usize,
    rank_tol: f64,
) -> nonholonomic::Result<FibreAccessibility> {
    let gens: Vec<Field> = (0..kin.nu()).map(Field::Input).collect();
    let basis = hall_basis(&gens, degree);
    let mut vectors = Vec::new();
    for b in &basis {
        vectors.push(fibre_components(q, &eval_field(kin, b, q)?).to_vec());
    }
    let rank = rank_test(&vectors, 5, rank_tol);
    Ok(FibreAccessibility {
        degree,
        brackets: basis.iter().map(|b| b.to_string()).collect(),
        accessible: rank.rank == 5,
        rank,
    })
}

/// The five fields of Appendix 8.2 (two inputs): `Y₁, Y₂, [Y₁,Y₂],
/// [Y₁,[Y₁,Y₂]], [Y₂,[Y₁,Y₂]]`.
pub fn appendix_fields() -> [Field; 5] {
    let (y1, y2) = (Field::Input(0), Field::Input(1));
    let b12 = Field::bracket(y1.clone(), y2.clone());
    [
        y1.clone(),
        y2.clone(),
        b12.clone(),
        Field::bracket(y1, b12.clone()),
        Field::bracket(y2, b12),
    ]
}

/// Their fibre components at `q` (columns of the Appendix 8.2 matrix).
pub fn appendix_columns(kin: &KinematicSystem, q: &[f64]) -> nonholonomic::Result<Vec<Vec<f64>>> {
    appendix_fields()
        .iter()
        .map(|f| Ok(fibre_components(q, &eval_field(kin, f, q)?).to_vec()))
        .collect()
}

/// The corrected closed form of the Appendix 8.2 determinant (design note
/// §8.4; sphere, two rotors, R_e = I, J = diag(J01, J02, J03), M₁₂ = [J₁ J₂],
/// M = m_T a²):
///
/// det = −a² Δ₁₂ L₁ L₂ / (J03⁵ (J01+M)⁵ (J02+M)⁵),
/// L₁ = J03(2J03+3M)Δ₁₂² + (J02+M)(2J02+M)Δ₁₃² + (J01+M)(2J01+M)Δ₂₃²,
/// L₂ = J03(2J03+3M)(J03+2M)Δ₁₂² + (J02+M)[J03(2J02+M) + 4J02M]Δ₁₃²
///      + (J01+M)[J03(2J01+M) + 4J01M]Δ₂₃²,
///
/// Δ₁₂ = J₁₂J₂₁ − J₁₁J₂₂, Δ₁₃ = J₁₃J₂₁ − J₁₁J₂₃, Δ₂₃ = J₁₃J₂₂ − J₁₂J₂₃.
/// (The seed prints other bracketed factors, 3–5 times too small.)
pub fn appendix_determinant(
    j0: [f64; 3],
    j1: [f64; 3],
    j2: [f64; 3],
    mass: f64,
    radius: f64,
) -> f64 {
    let m = mass * radius * radius;
    let [a1, a2, a3] = j0;
    let d12 = j1[1] * j2[0] - j1[0] * j2[1];
    let d13 = j1[2] * j2[0] - j1[0] * j2[2];
    let d23 = j1[2] * j2[1] - j1[1] * j2[2];
    let (s12, s13, s23) = (d12 * d12, d13 * d13, d23 * d23);
    let l1 = a3 * (2.0 * a3 + 3.0 * m) * s12
        + (a2 + m) * (2.0 * a2 + m) * s13
        + (a1 + m) * (2.0 * a1 + m) * s23;
    let l2 = a3 * (2.0 * a3 + 3.0 * m) * (a3 + 2.0 * m) * s12
        + (a2 + m) * (a3 * (2.0 * a2 + m) + 4.0 * a2 * m) * s13
        + (a1 + m) * (a3 * (2.0 * a1 + m) + 4.0 * a1 * m) * s23;
    let den = a3.powi(5) * (a1 + m).powi(5) * (a2 + m).powi(5);
    -radius * radius * d12 * l1 * l2 / den
}

/// The Appendix 8.2 determinant of a two-rotor robot at Γ_e, with the closed
/// form when it applies (rotors, ρ_c = 0, J diagonal, Γ_e = e₃).
pub fn fibre_determinant(
    robot: &ChaplyginRobot,
    gamma_e: &[f64; 3],
) -> nonholonomic::Result<FibreDeterminant> {
    let kin = KinematicSystem::new(robot);
    let q = kin.point(gamma_e);
    let cols = appendix_columns(&kin, &q)?;
    let numeric = determinant(&cols);
    let p = robot.params();
    let closed_form = match &p.actuators {
        Actuators::Rotors { columns, .. } if closed_form_applies(p, gamma_e) => {
            let j = &p.inertia;
            Some(appendix_determinant(
                [j[0][0], j[1][1], j[2][2]],
                columns[0],
                columns[1],
                p.mass,
                p.radius,
            ))
        }
        _ => None,
    };
    let c = two_columns(robot, gamma_e);
    Ok(FibreDeterminant {
        numeric,
        relative_error: closed_form.map(|c| (numeric - c).abs() / c.abs()),
        closed_form,
        delta12: -dot(gamma_e, &cross(&c[0], &c[1])),
        hadamard_bound: cols.iter().map(|v| norm(v)).product(),
    })
}

fn closed_form_applies(p: &ChaplyginParams, gamma_e: &[f64; 3]) -> bool {
    let j = &p.inertia;
    let diagonal = j[0][1] == 0.0 && j[0][2] == 0.0 && j[1][2] == 0.0;
    let upright = gamma_e[0].abs() < 1e-14 && gamma_e[1].abs() < 1e-14 && gamma_e[2] > 0.0;
    diagonal && upright && p.com == [0.0; 3]
}

/// The columns M₁₂(1), M₁₂(2) of M(Γ_e, 0).
fn two_columns(robot: &ChaplyginRobot, gamma_e: &[f64; 3]) -> [[f64; 3]; 2] {
    let n = robot.actuators();
    let m = robot.mass_matrix(gamma_e, &vec![0.0; n]);
    let d = 3 + n;
    let col = |i: usize| [m[3 + i], m[d + 3 + i], m[2 * d + 3 + i]];
    [col(0), col(1)]
}

fn m11(robot: &ChaplyginRobot, gamma_e: &[f64; 3]) -> [[f64; 3]; 3] {
    let n = robot.actuators();
    let m = robot.mass_matrix(gamma_e, &vec![0.0; n]);
    let d = 3 + n;
    let mut out = [[0.0; 3]; 3];
    for (r, row) in out.iter_mut().enumerate() {
        row.copy_from_slice(&m[r * d..r * d + 3]);
    }
    out
}

fn mat_vec(m: &[[f64; 3]; 3], v: &[f64; 3]) -> [f64; 3] {
    [dot(&m[0], v), dot(&m[1], v), dot(&m[2], v)]
}

fn det3(m: &[[f64; 3]; 3]) -> f64 {
    dot(&m[0], &cross(&m[1], &m[2]))
}

/// Lemma 5.2 (proof): A₁ × A₂ = M₁₁(M₁₂(1) × M₁₂(2))/det M₁₁ and, with
/// M₁₁(Γ_e)Γ_e = JΓ_e at an equilibrium, Γ_e·(A₁ × A₂) =
/// JΓ_e·(M₁₂(1) × M₁₂(2))/det M₁₁; {A₁, A₂, Γ_e} are independent iff it is ≠ 0.
pub fn two_actuator_check(
    robot: &ChaplyginRobot,
    gamma_e: &[f64; 3],
    rank_tol: f64,
) -> TwoActuatorCheck {
    let (a, _) = robot.connection(gamma_e, &[0.0, 0.0]);
    let c = two_columns(robot, gamma_e);
    let m = m11(robot, gamma_e);
    let det_m11 = det3(&m);
    let (axa, cxc) = (cross(&a[0], &a[1]), cross(&c[0], &c[1]));
    let j = robot.params().inertia;
    let jg = mat_vec(&j, gamma_e);
    let gamma_dot_a1_a2 = dot(gamma_e, &axa);
    let j_gamma_dot_m12 = dot(&jg, &cxc);
    let mc = mat_vec(&m, &cxc);
    let cof: Vec<f64> = (0..3).map(|k| axa[k] - mc[k] / det_m11).collect();
    let mg = mat_vec(&m, gamma_e);
    TwoActuatorCheck {
        gamma_dot_a1_a2,
        j_gamma_dot_m12,
        det_m11,
        identity_residual: (gamma_dot_a1_a2 - j_gamma_dot_m12 / det_m11).abs(),
        cofactor_residual: norm(&cof),
        m11_gamma_residual: norm(&[mg[0] - jg[0], mg[1] - jg[1], mg[2] - jg[2]]),
        independent: gamma_dot_a1_a2.abs() > rank_tol * norm(&a[0]) * norm(&a[1]),
    }
}

/// Lemma A.1 (Appendix 8.1) for a single input Y at q_e:
/// ⟨Y:Y⟩(q_e) ∈ span{Y, 𝒜Y, …, 𝒜^{N−1}Y}(q_e), 𝒜 = ∂Y_g/∂q(q_e), N = 3 + n.
pub fn single_input_check(
    mech: &MechanicalSystem,
    q: &[f64],
    p: &Products,
    opts: &ControllabilityOptions,
) -> SingleInputCheck {
    let a = mech.gravity_jacobian(q);
    let dim = mech.velocity_dim();
    let mut krylov = vec![p.y[0].clone()];
    for _ in 1..dim {
        let last = krylov.last().cloned().unwrap_or_default();
        krylov.push(apply(&a, &last));
    }
    let ay = &krylov[1];
    let diff: Vec<f64> = ay.iter().zip(&p.gy[0]).map(|(x, y)| x - y).collect();
    let span = span_check(
        "<Y1:Y1> in span{Y, AY, ...}".into(),
        &krylov,
        &p.yy[0][0],
        opts,
    );
    SingleInputCheck {
        dimension: dim,
        krylov: rank_test(&krylov, dim, opts.rank_tol),
        product_vs_jacobian: norm(&diff),
        seed_scalar: slider_scalar(mech.robot(), &quat_gamma(q)),
        holds: span.in_span,
        span,
    }
}

fn apply(columns: &[Vec<f64>], x: &[f64]) -> Vec<f64> {
    let mut out = vec![0.0; columns.first().map_or(0, Vec::len)];
    for (c, xi) in columns.iter().zip(x) {
        out.iter_mut().zip(c).for_each(|(o, ci)| *o += ci * xi);
    }
    out
}

fn quat_gamma(q: &[f64]) -> [f64; 3] {
    rotation::quat_to_matrix(&q[..4])[2]
}

/// The seed's scalar (ν·Γ_e)(A·Γ_e) − ν·A for a single slider.
pub fn slider_scalar(robot: &ChaplyginRobot, gamma_e: &[f64; 3]) -> Option<f64> {
    let Actuators::Sliders { axes, .. } = &robot.params().actuators else {
        return None;
    };
    let (a, _) = robot.connection(gamma_e, &vec![0.0; axes.len()]);
    let nu = &axes[0];
    Some(dot(nu, gamma_e) * dot(&a[0], gamma_e) - dot(nu, &a[0]))
}

/// Sec. 5.3, Case 2: (νᵢ·Γ_e)Aᵢ = (νᵢ·Aᵢ)Γ_e for all i, and the top blocks of
/// M⟨Y_g:Yₖ⟩, M⟨Yᵢ:Yⱼ⟩ (i ≠ j) span ℝ³.
pub fn slider_check(
    robot: &ChaplyginRobot,
    gamma_e: &[f64; 3],
    p: &Products,
    opts: &ControllabilityOptions,
) -> Option<SliderCheck> {
    let Actuators::Sliders { axes, .. } = &robot.params().actuators else {
        return None;
    };
    let n = axes.len();
    let (a, _) = robot.connection(gamma_e, &vec![0.0; n]);
    let identity_residuals: Vec<f64> = (0..n)
        .map(|i| {
            let (c1, c2) = (dot(&axes[i], gamma_e), dot(&axes[i], &a[i]));
            norm(
                &(0..3)
                    .map(|k| c1 * a[i][k] - c2 * gamma_e[k])
                    .collect::<Vec<_>>(),
            )
        })
        .collect();
    let collinearity = a
        .iter()
        .map(|ai| norm(&cross(ai, gamma_e)) / norm(ai))
        .collect();
    let mut union: Vec<Vec<f64>> = p.gy.iter().map(|v| top_block(robot, gamma_e, v)).collect();
    for i in 0..n {
        for j in i + 1..n {
            union.push(top_block(robot, gamma_e, &p.yy[i][j]));
        }
    }
    let union_span = rank_test(&union, 3, opts.rank_tol);
    let scale = a.iter().map(|ai| norm(ai)).fold(1.0, f64::max);
    let holds = identity_residuals
        .iter()
        .all(|r| *r <= opts.span_tol * scale)
        && union_span.rank == 3;
    Some(SliderCheck {
        identity_residuals,
        collinearity,
        union_span,
        holds,
    })
}

/// The top three rows of M(Γ_e, 0) v.
fn top_block(robot: &ChaplyginRobot, gamma_e: &[f64; 3], v: &[f64]) -> Vec<f64> {
    let n = robot.actuators();
    let m = robot.mass_matrix(gamma_e, &vec![0.0; n]);
    let d = 3 + n;
    (0..3).map(|r| dot(&m[r * d..(r + 1) * d], v)).collect()
}

// ---------------------------------------------------------------------------
// The analysis
// ---------------------------------------------------------------------------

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
    let (verdict, source, reason) = conclude(robot, &report);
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

type Conclusion = (Verdict, String, String);

fn conclude(robot: &ChaplyginRobot, r: &ControllabilityReport) -> Conclusion {
    if let Some(c) = r.single_input.as_ref().filter(|c| !c.holds) {
        return (
            Verdict::NotControllable,
            "Lemma A.1 (Appendix 8.1); Sec. 5.3, Case 1".into(),
            format!(
                "the necessary condition fails: <Y:Y> is {:.3e} (relative {:.3e}) away from the Krylov span \
                 (rank {} of {}){}",
                c.span.residual,
                c.span.relative,
                c.krylov.rank,
                c.dimension,
                c.seed_scalar
                    .map(|s| format!("; (ν·Γe)(A·Γe) − ν·A = {s:.3e}"))
                    .unwrap_or_default()
            ),
        );
    }
    if let Some(c) = &r.sliders {
        return conclude_sliders(r, c);
    }
    if !robot.has_rotors() {
        return conclude_single_slider(r);
    }
    if !r.fibre_accessibility.accessible {
        let f = &r.fibre_accessibility;
        return (
            Verdict::Inconclusive,
            "local fibre configuration accessibility (Lie brackets of Y^A_i)".into(),
            format!(
                "the brackets up to degree {} give fibre rank {} < 5",
                f.degree, f.rank.rank
            ),
        );
    }
    if let Some(b) = r.bad_products.iter().find(|b| !b.in_span) {
        return (
            Verdict::Inconclusive,
            "good/bad symmetric product condition (Bullo–Lewis), degree 2".into(),
            format!(
                "{} fails: residual {:.3e} (relative {:.3e})",
                b.name, b.residual, b.relative
            ),
        );
    }
    conclude_rotors(robot, r)
}

fn conclude_sliders(r: &ControllabilityReport, c: &SliderCheck) -> Conclusion {
    let source = "Sec. 5.3, Case 2 (sufficient condition)".to_string();
    if c.holds && r.fibre_accessibility.accessible {
        return (
            Verdict::Controllable,
            source,
            "every (νi·Γe)Ai = (νi·Ai)Γe, the products span R³ and the fibre is accessible".into(),
        );
    }
    let worst = c.identity_residuals.iter().copied().fold(0.0, f64::max);
    (
        Verdict::Inconclusive,
        source,
        format!(
            "the sufficient condition fails: max |(νi·Γe)Ai − (νi·Ai)Γe| = {worst:.3e} (Ai not collinear with \
             Γe: sines {:?}), union rank {} of 3, fibre rank {} of 5",
            c.collinearity, c.union_span.rank, r.fibre_accessibility.rank.rank
        ),
    )
}

fn conclude_single_slider(r: &ControllabilityReport) -> Conclusion {
    let b = &r.bad_products[0];
    (
        Verdict::Inconclusive,
        "Lemma A.1 (Appendix 8.1); Sec. 5.3, Case 1".into(),
        format!(
            "the necessary condition holds; no sufficient condition of Sec. 5 covers one slider ({}: \
             residual {:.3e}, fibre rank {} of 5)",
            b.name, b.residual, r.fibre_accessibility.rank.rank
        ),
    )
}

fn conclude_rotors(robot: &ChaplyginRobot, r: &ControllabilityReport) -> Conclusion {
    let n = robot.actuators();
    let sphere = robot.is_sphere();
    let fibre_rank = r.fibre_accessibility.rank.rank;
    if let Some(t) = r.two_actuators.as_ref().filter(|_| !sphere) {
        return if t.independent {
            (
                Verdict::Controllable,
                "Lemma 5.2 and Prop. 5.3(1)".into(),
                format!(
                    "fibre rank {fibre_rank}, bad products in span{{Y}}, Γe·(A1×A2) = {:.4e} = JΓe·(M12(1)×M12(2))/det M11 ≠ 0",
                    t.gamma_dot_a1_a2
                ),
            )
        } else {
            (
                Verdict::Inconclusive,
                "Lemma 5.2".into(),
                format!(
                    "{{A1, A2, Γe}} dependent: Γe·(A1×A2) = {:.3e}",
                    t.gamma_dot_a1_a2
                ),
            )
        };
    }
    let s = &r.connection.singular_values;
    let (source, what) = match (sphere, n) {
        (true, 2) => (
            "Sec. 5.2.1 and Appendix 8.2",
            format!(
                "fibre determinant {:.4e} ≠ 0",
                r.fibre_determinant.as_ref().map_or(f64::NAN, |d| d.numeric)
            ),
        ),
        (false, n) if n >= 3 => (
            "Prop. 5.3(2)",
            format!(
                "three independent rotors: σ3(A(Γe)) = {:.4e}",
                s.get(2).copied().unwrap_or(0.0)
            ),
        ),
        (true, n) if n >= 3 => (
            "Sec. 5.1 (three rotors: A(Γ) nonsingular)",
            format!(
                "σ3(A(Γe)) = {:.4e}, min over sampled Γ {:.4e}",
                s.get(2).copied().unwrap_or(0.0),
                r.connection.sampled_min_singular_value.unwrap_or(f64::NAN)
            ),
        ),
        _ => {
            return (
                Verdict::Inconclusive,
                "good/bad symmetric product condition (Bullo–Lewis), degree 2".into(),
                format!(
                    "fibre rank {fibre_rank} and the degree-2 test pass, but no result of Sec. 5 covers \
                     the higher degrees for this case"
                ),
            );
        }
    };
    (
        Verdict::Controllable,
        source.into(),
        format!("fibre rank {fibre_rank} of 5, bad products <Yi:Yi> in span{{Y}}; {what}"),
    )
}
