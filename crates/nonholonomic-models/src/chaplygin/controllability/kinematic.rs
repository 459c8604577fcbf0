//! The kinematic fields Y^A_i of the module docs (Appendix 8.2): the
//! driftless system on (quaternion, x, r), the fibre components (Ω, x) ∈ ℝ⁵
//! of its tangent vectors, and the Appendix 8.2 fields, their determinant and
//! its corrected closed form (design note §8.4).

use nonholonomic::analysis::{Field, eval_field};
use nonholonomic::system::{ControlAffine, Scalar};
use serde::Serialize;

use super::FibreDeterminant;
use super::instances::attitude_for;
use super::mechanical::two_columns;
use super::numerics::{cross, determinant, dot, norm};
use crate::chaplygin::{Actuators, ChaplyginParams, ChaplyginRobot, POS, rotation};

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
