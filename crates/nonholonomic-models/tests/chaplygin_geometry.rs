//! The Chaplygin state S³ × ℝ² × ℝ³ × ℝⁿ × ℝⁿ in its tangent space: the
//! library's `analyze` compares against tangent_dim = 8 + 2n (14 for three
//! rotors, not the 15 coordinates), the tangent-space finite-difference twin
//! matches the exact A·E(q), the conserved quantities under internal torques
//! (the sphere's spatial momentum R K) hold along simulations, and the
//! accessibility rank deficiency tangent_dim − rank is compared with their
//! number.
//!
//! Run with `--release -- --nocapture` to see the figures.

use nonholonomic::analysis::{AnalysisOptions, Field, analyze, eval_field, hall_basis, rank_test};
use nonholonomic::sim::{IntegratorOptions, simulate_law};
use nonholonomic::system::{
    Block, ControlAffine, StateSpace, velocity_jacobian_tangent, velocity_jacobian_tangent_fd,
};
use nonholonomic_models::chaplygin::{ChaplyginParams, ChaplyginRobot, OMEGA, SHAPE};
use nonholonomic_models::registry::{Model, build};

fn builtin(name: &str) -> ChaplyginRobot {
    match build(name, &[]).expect("built-in model") {
        Model::Chaplygin(r) => *r,
        _ => panic!("{name} is not a Chaplygin model"),
    }
}

/// A moving state: attitude exp(ẑ), x, ω, r, ṙ all nonzero.
fn moving(robot: &ChaplyginRobot) -> Vec<f64> {
    let n = robot.actuators();
    let mut q = robot.rest_state(&[0.3, -0.2, 0.5], &[0.1, 0.2]);
    q[OMEGA..OMEGA + 3].copy_from_slice(&[0.4, -0.3, 0.2]);
    for i in 0..n {
        q[SHAPE + i] = 0.1 * (i as f64 + 1.0);
        q[SHAPE + n + i] = 0.2 - 0.15 * i as f64;
    }
    q
}

#[test]
fn builtin_sphere_is_analysed_in_14_tangent_directions() {
    let m = build("chaplygin-sphere", &[]).expect("model");
    assert_eq!(m.nx(), 15);
    let space = m.state_space();
    assert_eq!(
        space.blocks(),
        &[
            Block::UnitQuaternion,
            Block::Euclidean(5),
            Block::Angle,
            Block::Angle,
            Block::Angle,
            Block::Euclidean(3)
        ]
    );
    assert_eq!((space.config_dim(), space.tangent_dim()), (15, 14));
    let robot = builtin("chaplygin-sphere");
    let a = analyze(
        &m,
        &robot.rest_state(&[0.3, -0.2, 0.5], &[0.1, 0.2]),
        &AnalysisOptions::default(),
    )
    .expect("analysis");
    assert_eq!(a.tangent_dim, 14);
    assert_eq!(a.state_space, space);
    assert_eq!(
        a.brackets[0].1.len(),
        15,
        "bracket values stay in coordinates"
    );
    assert_eq!(a.accessibility_rank.singular_values.len(), 14);
    println!(
        "chaplygin-sphere at rest: growth vector {:?} (of 14), accessibility rank {} of 14",
        a.growth_vector, a.accessibility_rank.rank
    );
    assert!(!a.accessible);
}

#[test]
fn tangent_fd_twin_matches_exact_a_times_e() {
    let mut sliders = nonholonomic_models::chaplygin::controllability::two_slider_top();
    sliders.gravity = 9.81;
    for (label, robot) in [
        ("sphere", builtin("chaplygin-sphere")),
        ("top", builtin("chaplygin-top")),
        ("2 sliders", ChaplyginRobot::new(sliders).expect("sliders")),
        (
            "sphere, ũ inputs",
            builtin("chaplygin-sphere").with_shape_inputs(),
        ),
    ] {
        let q = moving(&robot);
        let u: Vec<f64> = (0..robot.nu()).map(|j| 0.5 - 0.4 * j as f64).collect();
        let exact = velocity_jacobian_tangent(&robot, &q, &u).expect("exact");
        let fd = velocity_jacobian_tangent_fd(&robot, &q, &u, 1e-6).expect("fd");
        let k = robot.state_space().tangent_dim();
        assert_eq!(exact.len(), robot.nx() * k);
        let scale = exact.iter().fold(1.0f64, |m, v| m.max(v.abs()));
        let worst = exact
            .iter()
            .zip(&fd)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max)
            / scale;
        println!(
            "{label}: max |A·E − fd| / max |A·E| = {worst:.2e} ({} × {k})",
            robot.nx()
        );
        assert!(worst < 1e-7, "{label}: {worst:e}");
    }
}

fn integ() -> IntegratorOptions {
    IntegratorOptions {
        rtol: 1e-13,
        atol: 1e-13,
        max_steps: 200_000,
    }
}

fn torque(n: usize) -> impl Fn(f64, &[f64], &mut [f64]) {
    move |t, _q, u| {
        for (j, uj) in u.iter_mut().enumerate().take(n) {
            let k = j as f64;
            *uj = ((0.7 + 0.3 * k) * t + 0.4 * k).sin() + 0.3 * (1.9 * t - k).cos();
        }
    }
}

/// max over a torque-driven simulation of |c(t) − c(0)| for each scalar of
/// the spatial momentum R K, relative to |RK(0)|.
fn momentum_drift(robot: &ChaplyginRobot, q0: &[f64]) -> [f64; 3] {
    let tr = simulate_law(robot, q0, 8.0, torque(robot.nu()), &[], 200, &integ()).expect("sim");
    let rk = |q: &[f64]| -> [f64; 3] {
        let (r, k) = (robot.attitude(q), robot.momentum(q));
        [0, 1, 2].map(|i| (0..3).map(|j| r[i][j] * k[j]).sum())
    };
    let c0 = rk(q0);
    let n0 = c0.iter().map(|v| v * v).sum::<f64>().sqrt();
    let mut worst = [0.0f64; 3];
    for q in &tr.q {
        let c = rk(q);
        for i in 0..3 {
            worst[i] = worst[i].max((c[i] - c0[i]).abs() / n0);
        }
    }
    worst
}

#[test]
fn conserved_quantities_hold_under_torques_and_nothing_else_does() {
    let sphere = builtin("chaplygin-sphere");
    let c = sphere.conserved_quantities();
    assert_eq!(c.count(), 3);
    assert_eq!(c.names, vec!["(RK)_x", "(RK)_y", "(RK)_z"]);
    let q0 = moving(&sphere);
    let tr = simulate_law(&sphere, &q0, 8.0, torque(3), &[], 200, &integ()).expect("sim");
    let v0 = sphere.conserved_values(&q0);
    let scale = v0.iter().map(|v| v * v).sum::<f64>().sqrt();
    let drift =
        tr.q.iter()
            .map(|q| {
                sphere
                    .conserved_values(q)
                    .iter()
                    .zip(&v0)
                    .map(|(a, b)| (a - b).abs())
                    .fold(0.0, f64::max)
            })
            .fold(0.0, f64::max)
            / scale;
    println!("sphere: max |RK(t) − RK(0)| / |RK(0)| = {drift:.2e} under torques, t ≤ 8");
    assert!(drift < 1e-10, "{drift:e}");
    assert_eq!(
        builtin("chaplygin-sphere-2rotors")
            .conserved_quantities()
            .count(),
        3
    );
    // The top and the sliders: every component of R K changes (none of the
    // candidates is conserved), vertical one included.
    let mut sliders = nonholonomic_models::chaplygin::controllability::two_slider_top();
    sliders.gravity = 9.81;
    let mut top = ChaplyginParams::paper_top();
    top.gravity = 9.81;
    for (label, robot) in [
        ("top", ChaplyginRobot::new(top).expect("top")),
        ("2 sliders", ChaplyginRobot::new(sliders).expect("sliders")),
    ] {
        assert_eq!(robot.conserved_quantities().count(), 0, "{label}");
        assert!(robot.conserved_values(&q0[..robot.nx()]).is_empty());
        let d = momentum_drift(&robot, &moving(&robot));
        println!(
            "{label}: max |Δ(RK)_i| / |RK(0)| = {:.2e}, {:.2e}, {:.2e} (x, y, z)",
            d[0], d[1], d[2]
        );
        assert!(d.iter().all(|v| *v > 1e-3), "{label}: {d:?}");
    }
}

/// Tangent vectors of the accessibility brackets (Hall words in f, g₁, …)
/// up to `depth`, and their rank against tangent_dim.
fn accessibility(robot: &ChaplyginRobot, q: &[f64], depth: usize) -> (Vec<Vec<f64>>, usize) {
    let space = robot.state_space();
    let gens: Vec<Field> = std::iter::once(Field::Drift)
        .chain((0..robot.nu()).map(Field::Input))
        .collect();
    let v: Vec<Vec<f64>> = hall_basis(&gens, depth)
        .iter()
        .map(|b| {
            let x = eval_field(robot, b, q).expect("bracket");
            space.to_tangent(q, &x).expect("tangent")
        })
        .collect();
    let r = rank_test(&v, space.tangent_dim(), 1e-10).rank;
    (v, r)
}

/// d c / d v (count × k) of the conserved values along the tangent
/// directions, by central differences on the manifold.
fn conserved_gradient(robot: &ChaplyginRobot, q: &[f64], space: &StateSpace) -> Vec<Vec<f64>> {
    let k = space.tangent_dim();
    let h = 1e-6;
    let mut rows = vec![vec![0.0; k]; robot.conserved_quantities().count()];
    for j in 0..k {
        let mut dv = vec![0.0; k];
        dv[j] = h;
        let p = robot.conserved_values(&space.integrate(q, &dv).expect("p"));
        dv[j] = -h;
        let m = robot.conserved_values(&space.integrate(q, &dv).expect("m"));
        for (i, row) in rows.iter_mut().enumerate() {
            row[j] = (p[i] - m[i]) / (2.0 * h);
        }
    }
    rows
}

/// Brackets [[f, gᵢ], [[f, gⱼ], [f, gₖ]]] (degree 6): at rest they are the
/// lifts of the kinematic brackets [Yᵢ, [Yⱼ, Yₖ]] of the motion from rest.
fn degree6_from_rest(robot: &ChaplyginRobot, q: &[f64]) -> Vec<Vec<f64>> {
    let space = robot.state_space();
    let fg = |i: usize| Field::bracket(Field::Drift, Field::Input(i));
    let n = robot.nu();
    let mut out = Vec::new();
    for i in 0..n {
        for j in 0..n {
            for k in (j + 1)..n {
                let b = Field::bracket(fg(i), Field::bracket(fg(j), fg(k)));
                let x = eval_field(robot, &b, q).expect("bracket");
                out.push(space.to_tangent(q, &x).expect("tangent"));
            }
        }
    }
    out
}

/// The accessibility rank deficiency tangent_dim − rank against the number
/// of conserved quantities, at a moving state and at rest.
///
/// Measured (`cargo test --release -p nonholonomic-models --test
/// chaplygin_geometry -- --nocapture`): at a moving state the deficiency is
/// exactly the number of conserved quantities — 3 for the sphere (rank 11 of
/// 14) and the two-rotor sphere (9 of 12), 0 for the top (14 of 14) — and
/// every bracket is tangent to the level sets of R K (dc·v = 0 to 1e-11).
/// At rest the drift vanishes and brackets up to degree 5 give only 9 of 14
/// (sphere) and 5 of 12 (two rotors): the configuration directions from rest
/// appear at degree 2·(kinematic bracket depth); the sphere's degree-6
/// brackets [[f, gᵢ], [[f, gⱼ], [f, gₖ]]] restore rank 11 = 14 − 3, the two-
/// rotor sphere reaches only 7 with them (deficiency 5; its next kinematic
/// level is degree 8, beyond `MAX_DEGREE`). The top has no conserved
/// quantity and is accessible (14) at rest off equilibrium and moving; at
/// its upright equilibrium degree ≤ 4 gives 13 and degree 5 gives 14.
#[test]
fn accessibility_deficiency_against_conserved_quantities() {
    let mut sphere_rest_with_degree6 = None;
    for name in [
        "chaplygin-sphere",
        "chaplygin-sphere-2rotors",
        "chaplygin-top",
    ] {
        let robot = builtin(name);
        let space = robot.state_space();
        let k = space.tangent_dim();
        let count = robot.conserved_quantities().count();
        let mut states = vec![
            ("rest", robot.rest_state(&[0.3, -0.2, 0.5], &[0.1, 0.2])),
            ("moving", moving(&robot)),
        ];
        if !robot.is_sphere() {
            states.push((
                "upright rest (equilibrium)",
                robot.rest_state(&[0.0; 3], &[0.0; 2]),
            ));
        }
        for (state, q) in states {
            let a = analyze(&robot, &q, &AnalysisOptions::default()).expect("analysis");
            assert_eq!(a.tangent_dim, k);
            let (_, r4) = accessibility(&robot, &q, 4);
            assert_eq!(
                r4, a.accessibility_rank.rank,
                "{name}: the same rank as analyze"
            );
            let (mut vectors, r5) = accessibility(&robot, &q, 5);
            vectors.extend(degree6_from_rest(&robot, &q));
            let r6 = rank_test(&vectors, k, 1e-10).rank;
            // Every bracket is tangent to the level sets of the conserved
            // quantities: dc·v = 0.
            let grad = conserved_gradient(&robot, &q, &space);
            let nv = vectors
                .iter()
                .map(|v| v.iter().map(|x| x * x).sum::<f64>().sqrt())
                .fold(0.0, f64::max);
            let mut worst = 0.0f64;
            for v in &vectors {
                for row in &grad {
                    let ng = row.iter().map(|x| x * x).sum::<f64>().sqrt();
                    let d: f64 = row.iter().zip(v).map(|(a, b)| a * b).sum();
                    worst = worst.max(d.abs() / (ng * nv));
                }
            }
            let line = format!(
                "{name} ({state}): tangent {k}, growth {:?}, accessibility rank {} (degree ≤ 4) / \
                 {r5} (≤ 5) / {r6} (+ [[f,gᵢ],[[f,gⱼ],[f,gₖ]]]), deficiency {}; conserved {count}; \
                 max |dc·v|/(|dc| max|v|) = {worst:.1e}; σ at the cut (degree ≤ 4): {:?}",
                a.growth_vector,
                a.accessibility_rank.rank,
                k - r6,
                a.accessibility_rank
                    .singular_values
                    .iter()
                    .skip(a.accessibility_rank.rank.saturating_sub(1))
                    .take(2)
                    .map(|s| format!("{s:.2e}"))
                    .collect::<Vec<_>>()
            );
            println!("{line}");
            assert!(worst < 1e-9, "{line}");
            assert!(
                k - r6 >= count,
                "{line}: fewer missing directions than conserved quantities"
            );
            if state == "moving" {
                assert_eq!(k - r4, count, "{line}");
                assert!(a.accessibility_rank.margin_kept > 1e3, "{line}");
            }
            if name == "chaplygin-sphere" && state == "rest" {
                sphere_rest_with_degree6 = Some((r5, r6));
            }
            if name == "chaplygin-top" {
                assert_eq!(r5, 14, "{line}");
            }
        }
    }
    assert_eq!(sphere_rest_with_degree6, Some((9, 11)));
}

#[test]
fn state_goal_error_has_14_entries_and_an_exact_jacobian() {
    use nonholonomic::plan::{Goal, StateGoal};
    let sphere = builtin("chaplygin-sphere");
    let target = sphere.rest_state(&[0.1, 0.4, -0.3], &[1.0, -0.5]);
    let goal = StateGoal::new(&sphere, &target, false).expect("goal");
    assert_eq!(goal.dim(), 14);
    let q = moving(&sphere);
    let space = sphere.state_space();
    let d = goal.jacobian(&q).expect("a quaternion state has ∂e/∂q");
    assert_eq!(d.shape(), (14, 15));
    // (∂e/∂q)·E(q) against central differences of e along q ⊕ (±h eⱼ).
    let de = &d * space.tangent_basis(&q).expect("E");
    let h = 1e-6;
    let mut worst = 0.0f64;
    for j in 0..14 {
        let mut dv = vec![0.0; 14];
        dv[j] = h;
        let ep = goal.error(&space.integrate(&q, &dv).expect("p"));
        dv[j] = -h;
        let em = goal.error(&space.integrate(&q, &dv).expect("m"));
        for i in 0..14 {
            worst = worst.max(((ep[i] - em[i]) / (2.0 * h) - de[(i, j)]).abs());
        }
    }
    println!("chaplygin-sphere goal: max |(∂e/∂q)·E − fd| = {worst:.1e}");
    assert!(worst < 1e-8, "{worst:e}");
    // At the goal the error vanishes, and its Jacobian along the tangent
    // directions is the identity (e = q ⊖ q_d, d(q_d ⊕ v ⊖ q_d)/dv = I).
    assert!(goal.error(&target).iter().all(|v| v.abs() < 1e-15));
    let at = goal.jacobian(&target).expect("jacobian") * space.tangent_basis(&target).expect("E");
    assert!(
        (at - nalgebra::DMatrix::<f64>::identity(14, 14))
            .abs()
            .max()
            < 1e-14
    );
}
