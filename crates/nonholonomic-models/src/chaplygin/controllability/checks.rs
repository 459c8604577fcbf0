//! The individual tests of Sec. 5 at the equilibrium q_e: the degree-2
//! good/bad symmetric products (Bullo–Lewis), the connection A(Γ) (Sec. 5.1),
//! the kinematic fibre accessibility, Lemma 5.2's two-actuator identity,
//! Lemma A.1 for one actuator (Appendix 8.1) and the slider condition of
//! Sec. 5.3, Case 2.

use nalgebra::{DVector, Matrix3, Vector3};
use nonholonomic::analysis::{Field, eval_field, hall_basis, rank_test};
use nonholonomic::system::ControlAffine;

use super::kinematic::{KinematicSystem, fibre_components};
use super::mechanical::{MechanicalSystem, Products, m11, top_block, two_columns};
use super::numerics::{column_matrix, cross, dot, norm, random_unit, span_residual};
use super::{
    ConnectionCheck, ControllabilityOptions, FibreAccessibility, SingleInputCheck, SliderCheck,
    SpanCheck, TwoActuatorCheck,
};
use crate::chaplygin::{Actuators, ChaplyginRobot, rotation};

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
    let det_m11 = m.determinant();
    let j = robot.params().inertia;
    let j = Matrix3::from_fn(|r, k| j[r][k]);
    let g = Vector3::from(*gamma_e);
    let (a1, a2) = (Vector3::from(a[0]), Vector3::from(a[1]));
    let axa = a1.cross(&a2);
    let cxc = Vector3::from(c[0]).cross(&Vector3::from(c[1]));
    let jg = j * g;
    let gamma_dot_a1_a2 = g.dot(&axa);
    let j_gamma_dot_m12 = jg.dot(&cxc);
    TwoActuatorCheck {
        gamma_dot_a1_a2,
        j_gamma_dot_m12,
        det_m11,
        identity_residual: (gamma_dot_a1_a2 - j_gamma_dot_m12 / det_m11).abs(),
        cofactor_residual: (axa - m * cxc / det_m11).norm(),
        m11_gamma_residual: (m * g - jg).norm(),
        independent: gamma_dot_a1_a2.abs() > rank_tol * a1.norm() * a2.norm(),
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
    let dim = mech.velocity_dim();
    let a = column_matrix(&mech.gravity_jacobian(q), dim);
    let mut v = DVector::from_column_slice(&p.y[0]);
    let mut krylov = vec![p.y[0].clone()];
    for _ in 1..dim {
        v = &a * v;
        krylov.push(v.as_slice().to_vec());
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
