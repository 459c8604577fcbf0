//! The analysis instances of Sec. 5 (the paper's sphere/top with two rotors,
//! one or two sliders; design note `chaplygin.md` §8) and the equilibrium
//! attitude of a vertical Γ_e.

use super::numerics::{norm, normalized};
use crate::chaplygin::{Actuators, ChaplyginParams, rotation};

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
