//! State spaces with a quaternion block through the library: analysis ranks
//! in the tangent space, goal errors and their exact Jacobian, the planner
//! on S³, and the tangent-space finite-difference twin.

use nonholonomic::analysis::{AnalysisOptions, analyze};
use nonholonomic::param::{BasisSpec, Parametrization};
use nonholonomic::plan::{Goal, PlannerOptions, StateGoal, Task, plan};
use nonholonomic::system::{
    Block, ControlAffine, Scalar, StateSpace, state_error, velocity_jacobian_fd,
    velocity_jacobian_tangent, velocity_jacobian_tangent_fd,
};

/// Attitude kinematics q̇ = ½ q ⊗ (0, ω) with ω = (u₁, u₂, c) (c: a constant
/// spin about the body z-axis, the drift).
struct Attitude {
    spin: f64,
}

impl ControlAffine for Attitude {
    fn nx(&self) -> usize {
        4
    }
    fn nu(&self) -> usize {
        2
    }
    fn fields<S: Scalar>(&self, q: &[S], f: &mut [S], g: &mut [S]) {
        let h = S::from(0.5);
        // ½ q ⊗ (0, e_j): columns of E(q).
        let col = |j: usize| -> [S; 4] {
            let (w, x, y, z) = (q[0], q[1], q[2], q[3]);
            match j {
                0 => [-x * h, w * h, z * h, -y * h],
                1 => [-y * h, -z * h, w * h, x * h],
                _ => [-z * h, y * h, -x * h, w * h],
            }
        };
        let (c0, c1, c2) = (col(0), col(1), col(2));
        for i in 0..4 {
            f[i] = c2[i] * S::from(self.spin);
            g[i * 2] = c0[i];
            g[i * 2 + 1] = c1[i];
        }
    }
    fn is_driftless(&self) -> bool {
        self.spin == 0.0
    }
    fn state_space(&self) -> StateSpace {
        StateSpace::new([Block::UnitQuaternion])
    }
}

fn rot(axis: [f64; 3], angle: f64) -> Vec<f64> {
    let (s, c) = (0.5 * angle).sin_cos();
    vec![c, s * axis[0], s * axis[1], s * axis[2]]
}

#[test]
fn analysis_compares_with_the_tangent_dimension() {
    let q = rot([0.6, 0.0, 0.8], 0.7);
    let a = analyze(&Attitude { spin: 0.0 }, &q, &AnalysisOptions::default()).expect("analysis");
    assert_eq!(a.tangent_dim, 3);
    assert_eq!(a.state_space, StateSpace::new([Block::UnitQuaternion]));
    // g₁, g₂, [g₁, g₂] span T S³: bracket generating in 3, where the four
    // coordinates could never be spanned by fields tangent to |q| = 1.
    assert_eq!(a.growth_vector, vec![2, 3]);
    assert!(a.bracket_generating && a.accessible);
    assert_eq!(
        a.brackets[0].1.len(),
        4,
        "bracket values stay in coordinates"
    );
    // With drift: accessible as well (f, g₁, g₂ already span).
    let a = analyze(&Attitude { spin: 0.3 }, &q, &AnalysisOptions::default()).expect("analysis");
    assert!(a.accessible);
    assert_eq!(a.accessibility_rank.rank, 3);
}

#[test]
fn goal_error_lives_in_the_tangent_space_with_its_exact_jacobian() {
    let sys = Attitude { spin: 0.0 };
    let target = rot([0.0, 0.0, 1.0], 0.5);
    let goal = StateGoal::new(&sys, &target, false).expect("goal");
    assert_eq!(goal.dim(), 3);
    let q = rot([1.0, 0.0, 0.0], 0.2);
    let e = goal.error(&q);
    assert_eq!(e, state_error(&sys, &q, &target, false));
    // -q is the same attitude: the same error.
    let minus: Vec<f64> = q.iter().map(|x| -x).collect();
    assert_eq!(goal.error(&minus), e);
    let d = goal.jacobian(&q).expect("a quaternion goal has a Jacobian");
    assert_eq!(d.shape(), (3, 4));
    let h = 1e-6;
    for j in 0..4 {
        let (mut p, mut m) = (q.clone(), q.clone());
        p[j] += h;
        m[j] -= h;
        let (ep, em) = (goal.error(&p), goal.error(&m));
        for i in 0..3 {
            let fd = (ep[i] - em[i]) / (2.0 * h);
            assert!(
                (fd - d[(i, j)]).abs() < 1e-8,
                "({i},{j}): {fd} vs {}",
                d[(i, j)]
            );
        }
    }
    assert!(
        StateGoal::new(&sys, &[0.0; 4], false).is_err(),
        "zero quaternion"
    );
}

#[test]
fn planner_reaches_an_attitude_with_two_inputs() {
    let sys = Attitude { spin: 0.0 };
    let task = Task {
        name: "yaw".into(),
        start: rot([1.0, 0.0, 0.0], 0.0),
        goal: rot([0.0, 0.0, 1.0], 0.5),
        horizon: 1.0,
    };
    let param = Parametrization::new(
        BasisSpec::Fourier { harmonics: 2 }
            .build(1.0)
            .expect("basis"),
        2,
    );
    let r = plan(&sys, &task, &param, &PlannerOptions::default()).expect("plan");
    assert!(r.status.is_success(), "{:?}", r.status);
    assert!(r.endpoint_error <= 1e-8, "{}", r.endpoint_error);
    let e = state_error(&sys, &r.final_state, &task.goal, false);
    assert!(e.iter().map(|x| x * x).sum::<f64>().sqrt() <= 1e-8, "{e:?}");
    let n: f64 = r.final_state.iter().map(|x| x * x).sum();
    assert!((n - 1.0).abs() < 1e-10, "the end point stays on S³");
}

#[test]
fn tangent_fd_twin_matches_a_times_e() {
    let sys = Attitude { spin: 0.4 };
    let q = rot([0.0, 0.6, 0.8], 2.0);
    let u = [0.3, -0.7];
    let exact = velocity_jacobian_tangent(&sys, &q, &u).expect("exact");
    let fd = velocity_jacobian_tangent_fd(&sys, &q, &u, 1e-6).expect("fd");
    assert_eq!(exact.len(), 12);
    let worst = exact
        .iter()
        .zip(&fd)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    assert!(worst < 1e-9, "{worst:e}");
    assert!(velocity_jacobian_tangent_fd(&sys, &q, &[0.0], 1e-6).is_err());
    assert!(velocity_jacobian_tangent_fd(&sys, &q, &u, 0.0).is_err());
}

/// The unicycle: a flat space (ℝ² × angle) where nothing changes.
struct Unicycle;
impl ControlAffine for Unicycle {
    fn nx(&self) -> usize {
        3
    }
    fn nu(&self) -> usize {
        2
    }
    fn fields<S: Scalar>(&self, q: &[S], f: &mut [S], g: &mut [S]) {
        let z = S::from(0.0);
        f.iter_mut().for_each(|v| *v = z);
        g.copy_from_slice(&[q[2].cos(), z, q[2].sin(), z, z, S::from(1.0)]);
    }
    fn is_angle(&self, i: usize) -> bool {
        i == 2
    }
    fn is_driftless(&self) -> bool {
        true
    }
}

#[test]
fn flat_models_are_unchanged() {
    assert_eq!(
        Unicycle.state_space().blocks(),
        &[Block::Euclidean(2), Block::Angle]
    );
    let (q, qd) = ([1.0, 2.0, 3.0], [0.5, -1.0, -3.0]);
    let e = state_error(&Unicycle, &q, &qd, false);
    assert_eq!(e[..2], [0.5, 3.0]);
    assert!((e[2] - (6.0 - 2.0 * std::f64::consts::PI)).abs() < 1e-15);
    assert_eq!(state_error(&Unicycle, &q, &qd, true), vec![0.5, 3.0, 6.0]);
    let goal = StateGoal::new(&Unicycle, &qd, false).expect("goal");
    assert!(goal.jacobian(&q).is_none(), "identity, as before");
    let a = analyze(&Unicycle, &q, &AnalysisOptions::default()).expect("analysis");
    assert_eq!((a.tangent_dim, a.growth_vector.clone()), (3, vec![2, 3]));
    let u = [0.4, 0.9];
    let fd = velocity_jacobian_fd(&Unicycle, &q, &u, 1e-6);
    let tfd = velocity_jacobian_tangent_fd(&Unicycle, &q, &u, 1e-6).expect("fd");
    assert_eq!(fd, tfd, "on a flat space the two twins coincide");
}

#[test]
fn gramian_is_taken_in_the_tangent_space() {
    use nonholonomic::analysis::{SingularityOptions, configuration_singularity};
    let param = Parametrization::new(
        BasisSpec::Fourier { harmonics: 1 }
            .build(1.0)
            .expect("basis"),
        2,
    );
    let q0 = rot([0.0, 0.6, 0.8], 0.4);
    let opts = SingularityOptions::default();
    // A generic control: two inputs and their bracket reach all of T S³.
    let lambda: Vec<f64> = (0..param.n_params())
        .map(|i| 0.3 + 0.1 * i as f64)
        .collect();
    let r = configuration_singularity(&Attitude { spin: 0.0 }, &param, &lambda, &q0, &opts)
        .expect("gramian");
    assert_eq!(
        r.gramian_singular_values.len(),
        3,
        "k = 3, not the 4 coordinates"
    );
    assert!(!r.singular, "ratio {}", r.ratio);
    // u ≡ 0: first-order variations reach only the body x and y rotations,
    // a genuine singularity (rank 2 of 3); the null covector pulled back to
    // the coordinates is a unit vector annihilating g₁, g₂.
    let lam = vec![0.0; param.n_params()];
    let r = configuration_singularity(&Attitude { spin: 0.0 }, &param, &lam, &q0, &opts)
        .expect("gramian");
    assert!(r.singular, "ratio {}", r.ratio);
    let p = r.adjoint_final.expect("adjoint");
    assert_eq!(p.len(), 4);
    assert!((p.iter().map(|x| x * x).sum::<f64>() - 1.0).abs() < 1e-12);
    let x = r.extremal.expect("extremal check");
    assert!(x.max_p_g < 1e-8, "{x:?}");
}
