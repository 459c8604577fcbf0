//! Planning on every built-in task, checked by an independent integrator.

use nonholonomic::param::{BasisSpec, Parametrization};
use nonholonomic::plan::{
    EndpointMap, InitialGuess, Method, PlanReport, PlanStatus, PlannerOptions, RefinementMethod,
    plan,
};
use nonholonomic::sim::IntegratorOptions;
use nonholonomic::system::{ControlAffine, Evaluator, state_error};
use nonholonomic_models::registry::{BuiltinTask, build, models, reference_tasks, src_tasks};
use nonholonomic_models::{SrcForm, SrcManipulator, SrcParams};

fn fourier(nh: usize, t: f64, nu: usize) -> Parametrization {
    Parametrization::new(
        BasisSpec::Fourier { harmonics: nh }
            .build(t)
            .expect("basis"),
        nu,
    )
}

/// Classical fixed-step RK4 with `steps` steps: an integrator independent of
/// the library's adaptive DOP853, for re-checking end points. The control
/// is evaluated just inside each step at its ends (one-sided limits), so a
/// piecewise basis whose breakpoints fall on steps is integrated piece by
/// piece.
fn rk4_endpoint<M: ControlAffine>(
    m: &M,
    p: &Parametrization,
    lambda: &[f64],
    q0: &[f64],
    steps: usize,
) -> Vec<f64> {
    let ev = Evaluator::new(m);
    let n = m.nx();
    let h = p.horizon() / steps as f64;
    let mut phi = vec![0.0; p.basis().len()];
    let mut u = vec![0.0; m.nu()];
    let mut f = |t: f64, q: &[f64], out: &mut [f64]| {
        p.eval(t, lambda, &mut phi, &mut u);
        ev.velocity(q, &u, out, None);
    };
    let mut q = q0.to_vec();
    let (mut k1, mut k2, mut k3, mut k4, mut tmp) = (
        vec![0.0; n],
        vec![0.0; n],
        vec![0.0; n],
        vec![0.0; n],
        vec![0.0; n],
    );
    let inside = 1e-9 * h;
    for s in 0..steps {
        let t = s as f64 * h;
        f(t + inside, &q, &mut k1);
        tmp.iter_mut()
            .enumerate()
            .for_each(|(i, v)| *v = q[i] + 0.5 * h * k1[i]);
        f(t + 0.5 * h, &tmp, &mut k2);
        tmp.iter_mut()
            .enumerate()
            .for_each(|(i, v)| *v = q[i] + 0.5 * h * k2[i]);
        f(t + 0.5 * h, &tmp, &mut k3);
        tmp.iter_mut()
            .enumerate()
            .for_each(|(i, v)| *v = q[i] + h * k3[i]);
        f(t + h - inside, &tmp, &mut k4);
        for i in 0..n {
            q[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
        }
    }
    q
}

fn norm(v: &[f64]) -> f64 {
    v.iter().map(|x| x * x).sum::<f64>().sqrt()
}

fn check_task(bt: &BuiltinTask, nh: usize, opts: &PlannerOptions) -> (usize, f64) {
    let m = build(&bt.model, &bt.params).expect("model");
    let p = fourier(nh, bt.task.horizon, m.nu());
    let r = plan(&m, &bt.task, &p, opts).expect("valid input");
    assert_eq!(
        r.status,
        PlanStatus::Converged,
        "{}: {}",
        bt.task.name,
        r.message
    );
    assert!(
        r.endpoint_error <= 1e-10,
        "{}: error {:e}",
        bt.task.name,
        r.endpoint_error
    );
    let k = rk4_endpoint(&m, &p, &r.lambda, &bt.task.start, 20_000);
    let e = norm(&state_error(&m, &k, &bt.task.goal, false));
    assert!(
        e <= 1e-9,
        "{}: independent RK4 re-check error {e:e}",
        bt.task.name
    );
    assert!((r.control_energy - norm(&r.lambda).powi(2)).abs() < 1e-9 * r.control_energy.max(1.0));
    (r.iterations, r.control_energy)
}

#[test]
fn every_src_task_converges_and_is_confirmed_independently() {
    for bt in src_tasks() {
        let (it, _) = check_task(&bt, 2, &PlannerOptions::default());
        assert!(it <= 12, "{}: {it} iterations", bt.task.name);
    }
}

#[test]
fn src_tasks_converge_with_the_damped_method_and_more_harmonics() {
    let opts = PlannerOptions {
        method: Method::Damped,
        ..PlannerOptions::default()
    };
    for bt in src_tasks().iter().step_by(3) {
        check_task(bt, 4, &opts);
    }
}

#[test]
fn reference_tasks_converge() {
    for bt in reference_tasks() {
        check_task(&bt, 2, &PlannerOptions::default());
    }
}

#[test]
fn energy_refinement_keeps_the_goal_and_lowers_the_energy() {
    for bt in src_tasks().iter().take(4) {
        let base = check_task(bt, 2, &PlannerOptions::default()).1;
        let opts = PlannerOptions {
            refine_energy: true,
            ..PlannerOptions::default()
        };
        let m = build(&bt.model, &bt.params).expect("model");
        let p = fourier(2, 1.0, 2);
        let r = plan(&m, &bt.task, &p, &opts).expect("valid");
        assert_eq!(r.status, PlanStatus::Converged, "{}", r.message);
        let refinement = r.refinement.expect("refined");
        assert!(
            refinement.energy_after < base,
            "{}: {} vs {base}",
            bt.task.name,
            refinement.energy_after
        );
        assert!(!refinement.kept_original);
        assert!(
            refinement.null_space_residual < 1e-3,
            "{}: {:e}",
            bt.task.name,
            refinement.null_space_residual
        );
        assert!((r.control_energy - refinement.energy_after).abs() < 1e-6 * base);
    }
}

#[test]
fn singular_start_at_zero_control_is_detected_and_handled() {
    // u = 0 with p3 = 0 is a singular control (Prop. 4): J has rank 2.
    let bt = &src_tasks()[0];
    let m = build(&bt.model, &bt.params).expect("model");
    let p = fourier(2, 1.0, 2);
    let opts = PlannerOptions {
        guess: InitialGuess::Zero,
        ..PlannerOptions::default()
    };
    let r = plan(&m, &bt.task, &p, &opts).expect("valid");
    let s = r.singular_start.as_ref().expect("singular start reported");
    assert!(s.sigma_ratio < 1e-12, "{s:?}");
    assert!(s.sigma_ratio_after >= opts.singular_tol);
    assert_eq!(r.status, PlanStatus::Converged, "{}", r.message);
    assert!(r.control_energy < 1e3, "energy {}", r.control_energy);
    let k = rk4_endpoint(&m, &p, &r.lambda, &bt.task.start, 20_000);
    assert!(norm(&state_error(&m, &k, &bt.task.goal, false)) <= 1e-9);
}

#[test]
fn singular_start_on_the_case1_curve_with_drift_is_handled() {
    // s = (−p3/I, 0): the singular control of Corollary 2, case 1, p3 ≠ 0.
    let p3 = 0.2;
    let m = SrcManipulator::new(
        SrcParams {
            p3,
            ..SrcParams::default()
        },
        SrcForm::Relative,
    );
    let bt = &src_tasks()[6]; // T07, p3 = 0.2
    let p = fourier(2, 1.0, 2);
    let mut lambda = vec![0.0; 10];
    lambda[0] = -p3 / SrcParams::default().base_inertia; // × √T, T = 1
    // The control is singular: σ_min/σ_max of J at machine-precision level.
    let map = EndpointMap::new(&m, &p, &bt.task.start, IntegratorOptions::default()).expect("map");
    let (_, j) = map.eval_jacobian(&lambda).expect("jacobian");
    let s = nonholonomic::plan::singular_values(&j);
    assert!(s[2] / s[0] < 1e-12, "{s:?}");
    let opts = PlannerOptions {
        guess: InitialGuess::Given(lambda),
        ..PlannerOptions::default()
    };
    let r = plan(&m, &bt.task, &p, &opts).expect("valid");
    assert!(r.singular_start.is_some());
    assert_eq!(r.status, PlanStatus::Converged, "{}", r.message);
    assert!(r.control_energy < 1e3, "energy {}", r.control_energy);
}

#[test]
fn lifted_angle_goals_are_reached_literally() {
    // T01 with the goal shifted by 2π in φ: modulo 2π it is the same task; lifted it is not.
    let mut bt = src_tasks()[0].clone();
    bt.task.goal[2] += 2.0 * std::f64::consts::PI;
    let m = build(&bt.model, &bt.params).expect("model");
    let p = fourier(2, 1.0, 2);
    let wrapped = plan(&m, &bt.task, &p, &PlannerOptions::default()).expect("valid");
    assert_eq!(wrapped.status, PlanStatus::Converged);
    assert!(wrapped.final_state[2] < 0.0, "{:?}", wrapped.final_state);
    let opts = PlannerOptions {
        lift_angles: true,
        max_iter: 200,
        ..PlannerOptions::default()
    };
    let lifted = plan(&m, &bt.task, &p, &opts).expect("valid");
    if lifted.status == PlanStatus::Converged {
        assert!(
            (lifted.final_state[2] - bt.task.goal[2]).abs() < 1e-9,
            "{:?}",
            lifted.final_state
        );
    } else {
        assert_ne!(lifted.status, PlanStatus::Diverged, "{}", lifted.message);
    }
}

#[test]
fn endpoint_jacobian_by_ad_matches_finite_differences_on_every_model() {
    for info in models() {
        let m = build(info.name, &[]).expect("model");
        let n = m.nx();
        let p = fourier(2, 1.0, m.nu());
        let q0: Vec<f64> = (0..n).map(|i| 0.3 + 0.2 * i as f64).collect();
        let lambda: Vec<f64> = (0..p.n_params())
            .map(|k| 0.4 * ((k as f64) * 1.7).sin())
            .collect();
        let map = EndpointMap::new(&m, &p, &q0, IntegratorOptions::default()).expect("map");
        let (_, j) = map.eval_jacobian(&lambda).expect("jacobian");
        let fd = map.jacobian_fd(&lambda, 1e-5).expect("fd");
        let err = (&j - &fd).abs().max();
        assert!(err < 1e-7, "{}: max |J_AD − J_FD| = {err:e}", info.name);
    }
}

#[test]
fn bad_planner_input_is_an_error_not_a_panic() {
    let bt = &src_tasks()[0];
    let m = build(&bt.model, &bt.params).expect("model");
    let p = fourier(2, 1.0, 2);
    let mut t = bt.task.clone();
    t.goal = vec![0.0, 1.0];
    assert!(plan(&m, &t, &p, &PlannerOptions::default()).is_err());
    let mut t = bt.task.clone();
    t.start[1] = f64::INFINITY;
    assert!(plan(&m, &t, &p, &PlannerOptions::default()).is_err());
    let opts = PlannerOptions {
        tol: 0.0,
        ..PlannerOptions::default()
    };
    assert!(plan(&m, &bt.task, &p, &opts).is_err());
    let opts = PlannerOptions {
        guess: InitialGuess::Given(vec![0.0; 3]),
        ..PlannerOptions::default()
    };
    assert!(plan(&m, &bt.task, &p, &opts).is_err());
}

#[test]
fn an_unreachable_request_is_a_status_not_a_crash() {
    // One iteration cannot reach T06: the report says so and keeps the best iterate.
    let bt = &src_tasks()[5];
    let m = build(&bt.model, &bt.params).expect("model");
    let p = fourier(2, 1.0, 2);
    let opts = PlannerOptions {
        max_iter: 1,
        ..PlannerOptions::default()
    };
    let r = plan(&m, &bt.task, &p, &opts).expect("valid");
    assert_eq!(r.status, PlanStatus::MaxIterations);
    assert!(r.endpoint_error.is_finite() && r.endpoint_error > 1e-10);
}

proptest::proptest! {
    /// Every model's `depends_on` declaration is true: the AD Jacobian of the
    /// fields has zero columns for the coordinates declared independent, and the
    /// velocity agrees with a full evaluation.
    #[test]
    fn declared_field_sparsity_is_true(seed in proptest::array::uniform8(-3.0f64..3.0)) {
        for info in models() {
            let m = build(info.name, &[("p3".into(), 0.3)]).or_else(|_| build(info.name, &[])).expect("model");
            if info.name.starts_with("chaplygin-") {
                continue; // 15 states, 3 inputs: checked in tests/chaplygin_dynamics.rs
            }
            let n = m.nx();
            let q = &seed[..n];
            let u = &seed[6..8];
            // Full Jacobian by one dual pass per coordinate, ignoring the declaration.
            for k in 0..n {
                let qd: Vec<num_dual::Dual64> =
                    (0..n).map(|i| num_dual::Dual64::new(q[i], if i == k { 1.0 } else { 0.0 })).collect();
                let mut f = vec![num_dual::Dual64::from(0.0); n];
                let mut g = vec![num_dual::Dual64::from(0.0); n * 2];
                m.fields(&qd, &mut f, &mut g);
                let column_nonzero = f.iter().chain(&g).any(|d| d.eps != 0.0);
                proptest::prop_assert!(m.depends_on(k) || !column_nonzero, "{}: column {k}", info.name);
            }
            let ev = Evaluator::new(&m);
            let (mut v1, mut v2, mut a) = (vec![0.0; n], vec![0.0; n], vec![0.0; n * n]);
            ev.velocity(q, u, &mut v1, None);
            ev.velocity_and_jacobian(q, u, Some(&mut v2), None, &mut a);
            for (a, b) in v1.iter().zip(&v2) {
                proptest::prop_assert!((a - b).abs() <= 1e-14 * a.abs().max(1.0), "{}: {a} vs {b}", info.name);
            }
        }
    }
}

#[test]
fn refinement_finds_the_known_minimum_energy_of_the_brockett_lift() {
    // Reaching (0, 0, 1) from 0 in T = 1: the optimal controls trace a circle of
    // area 1/2, with energy 2π|z|/T = 2π (the isoperimetric problem).
    let bt = reference_tasks()
        .into_iter()
        .find(|t| t.task.name == "brockett-lift")
        .expect("task");
    let m = build(&bt.model, &bt.params).expect("model");
    let p = fourier(2, 1.0, 2);
    let opts = PlannerOptions {
        refine_energy: true,
        ..PlannerOptions::default()
    };
    let r = plan(&m, &bt.task, &p, &opts).expect("valid");
    assert_eq!(r.status, PlanStatus::Converged, "{}", r.message);
    let two_pi = 2.0 * std::f64::consts::PI;
    assert!(
        (r.control_energy - two_pi).abs() < 1e-6,
        "energy {} vs 2π",
        r.control_energy
    );
}

/// Minimum energies of T01–T12 (Fourier nh = 2, T = 1): CasADi + IPOPT with
/// an exact Hessian found the first nine (the tasks with a unique optimum)
/// to 6 decimals; T08, T10 and T11 have several local minima and the values
/// are the prototype's (design note performance.md), never above IPOPT's.
const SRC_MIN_ENERGY: [(&str, f64); 12] = [
    ("T01", 9.000932),
    ("T02", 25.555196),
    ("T03", 29.599068),
    ("T04", 12.683267),
    ("T05", 14.355626),
    ("T06", 20.572791),
    ("T07", 6.439134),
    ("T08", 30.055079),
    ("T09", 1.401389),
    ("T10", 24.047206),
    ("T11", 26.479465),
    ("T12", 45.309964),
];

/// Energies of the first-order refinement this one replaces (README table).
const FEASIBLE_PATH_ENERGY: [f64; 12] = [
    9.0009, 25.5552, 29.5991, 12.6833, 14.3556, 20.5728, 6.4391, 30.0551, 1.4014, 24.0472, 26.4830,
    45.3100,
];

fn refined(m: &impl ControlAffine, bt: &BuiltinTask, p: &Parametrization) -> PlanReport {
    refined_checked(m, bt, p, true)
}

/// The refined plan, converged and verified; `rk4`: also re-checked by the
/// fixed-step RK4 (not for discontinuous controls, which it does not resolve).
fn refined_checked(
    m: &impl ControlAffine,
    bt: &BuiltinTask,
    p: &Parametrization,
    rk4: bool,
) -> PlanReport {
    let opts = PlannerOptions {
        refine_energy: true,
        ..PlannerOptions::default()
    };
    let r = plan(m, &bt.task, p, &opts).expect("valid");
    assert_eq!(
        r.status,
        PlanStatus::Converged,
        "{}: {}",
        bt.task.name,
        r.message
    );
    assert!(
        r.endpoint_error <= 1e-10,
        "{}: {:e}",
        bt.task.name,
        r.endpoint_error
    );
    if rk4 {
        let k = rk4_endpoint(m, p, &r.lambda, &bt.task.start, 20_000);
        let e = norm(&state_error(m, &k, &bt.task.goal, false));
        assert!(
            e <= 1e-9,
            "{} ({}): independent RK4 re-check error {e:e}",
            bt.task.name,
            p.basis().name()
        );
    }
    r
}

#[test]
fn sqp_reaches_the_minimum_energies_of_the_src_task_set() {
    for (i, bt) in src_tasks().iter().enumerate() {
        let m = build(&bt.model, &bt.params).expect("model");
        let p = fourier(2, 1.0, 2);
        let r = refined(&m, bt, &p);
        let f = r.refinement.as_ref().expect("refined");
        let (name, want) = SRC_MIN_ENERGY[i];
        assert_eq!(name, bt.task.name);
        assert_eq!(f.method, RefinementMethod::Sqp, "{name}: {}", f.message);
        assert!(!f.kept_original);
        assert_eq!(f.reduced_hessian_pd, Some(true), "{name}: {}", f.message);
        assert!(
            f.iterations <= 20,
            "{name}: {} SQP iterations",
            f.iterations
        );
        assert!(
            f.kkt_residual <= 1e-9,
            "{name}: KKT residual {:e}",
            f.kkt_residual
        );
        assert_eq!(f.log.len(), f.iterations);
        assert!(
            (r.control_energy - want).abs() <= 1e-6 * want,
            "{name}: energy {} vs {want}",
            r.control_energy
        );
        assert!(r.control_energy <= FEASIBLE_PATH_ENERGY[i] + 1e-4);
        assert!((f.energy_after - r.control_energy).abs() <= 1e-12 * want);
    }
}

/// The SQP's Lagrangian Hessians on the integrator by the second-order
/// discrete adjoint (`JacobianMethod::Auto`: a recorded forward-sensitivity
/// integration swept backward) and by the forward second-order
/// sensitivities (`Forward`) give the same minima, certified, on T01–T12
/// and on the drift task T07 with 4 harmonics and a piecewise basis.
#[test]
fn sqp_hessians_by_the_adjoint_reach_the_forward_sensitivities_minima() {
    use nonholonomic::plan::{DerivativeMethod, EndpointMethod, JacobianMethod};
    let cases: Vec<(BuiltinTask, Parametrization)> = src_tasks()
        .into_iter()
        .map(|bt| (bt, fourier(2, 1.0, 2)))
        .chain([
            (src_tasks()[6].clone(), fourier(4, 1.0, 2)),
            (
                src_tasks()[6].clone(),
                Parametrization::new(
                    BasisSpec::PiecewiseLinear { segments: 3 }
                        .build(1.0)
                        .expect("basis"),
                    2,
                ),
            ),
        ])
        .collect();
    for (bt, p) in &cases {
        let m = build(&bt.model, &bt.params).expect("model");
        let run = |jacobian| {
            let opts = PlannerOptions {
                refine_energy: true,
                endpoint: EndpointMethod::Integrator,
                jacobian,
                ..PlannerOptions::default()
            };
            plan(&m, &bt.task, p, &opts).expect("valid")
        };
        let (a, f) = (run(JacobianMethod::Auto), run(JacobianMethod::Forward));
        assert_eq!(a.derivatives.hessian, Some(DerivativeMethod::Adjoint));
        assert_eq!(f.derivatives.hessian, Some(DerivativeMethod::Forward));
        let name = format!(
            "{} ({}, {} coefficients)",
            bt.task.name,
            p.basis().name(),
            p.n_params()
        );
        for r in [&a, &f] {
            assert_eq!(r.status, PlanStatus::Converged, "{name}: {}", r.message);
            let s = r.refinement.as_ref().expect("refined");
            assert_eq!(s.method, RefinementMethod::Sqp, "{name}: {}", s.message);
            assert!(s.kkt_residual <= 1e-9, "{name}: KKT {:e}", s.kkt_residual);
            assert_eq!(s.reduced_hessian_pd, Some(true), "{name}: {}", s.message);
        }
        assert!(
            (a.control_energy - f.control_energy).abs() <= 1e-9 * f.control_energy,
            "{name}: {} vs {}",
            a.control_energy,
            f.control_energy
        );
    }
}

#[test]
fn sqp_refines_with_every_basis_and_more_harmonics() {
    let bt = &src_tasks()[6]; // T07, with drift
    let m = build(&bt.model, &bt.params).expect("model");
    for spec in [
        BasisSpec::Legendre { degree: 3 },
        BasisSpec::PiecewiseConstant { segments: 4 },
        BasisSpec::PiecewiseLinear { segments: 3 },
        BasisSpec::Fourier { harmonics: 4 },
    ] {
        let p = Parametrization::new(spec.build(1.0).expect("basis"), 2);
        let smooth = !matches!(spec, BasisSpec::PiecewiseConstant { .. });
        let r = refined_checked(&m, bt, &p, smooth);
        let f = r.refinement.as_ref().expect("refined");
        assert_eq!(f.method, RefinementMethod::Sqp, "{spec:?}: {}", f.message);
        assert!(f.kkt_residual <= 1e-9, "{spec:?}: {:e}", f.kkt_residual);
        assert!(r.control_energy < f.energy_before, "{spec:?}");
    }
    // More harmonics can only lower the minimum (nested bases).
    let p4 = fourier(4, 1.0, 2);
    let e4 = refined(&m, bt, &p4).control_energy;
    assert!(e4 <= SRC_MIN_ENERGY[6].1 + 1e-8, "nh = 4: {e4}");
}

#[test]
fn sqp_refines_a_file_model_like_the_compiled_one() {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../examples/models/src-manipulator.toml"
    );
    let file = build(path, &[]).expect("file model");
    let bt = &src_tasks()[0];
    let p = fourier(2, 1.0, 2);
    let r = refined(&file, bt, &p);
    let f = r.refinement.as_ref().expect("refined");
    assert_eq!(f.method, RefinementMethod::Sqp, "{}", f.message);
    assert!((r.control_energy - SRC_MIN_ENERGY[0].1).abs() <= 1e-6 * SRC_MIN_ENERGY[0].1);
}

#[test]
fn sqp_finds_the_brockett_circle_and_reports_its_degeneracy() {
    // The minimum 2π is attained on a circle of controls (the phase of the
    // circle is free): the reduced Hessian is singular there, so SQP reports
    // a KKT point it cannot certify as a strict minimum.
    let bt = reference_tasks()
        .into_iter()
        .find(|t| t.task.name == "brockett-lift")
        .expect("task");
    let m = build(&bt.model, &bt.params).expect("model");
    let r = refined(&m, &bt, &fourier(2, 1.0, 2));
    let f = r.refinement.as_ref().expect("refined");
    assert_eq!(f.method, RefinementMethod::Sqp, "{}", f.message);
    assert!((r.control_energy - 2.0 * std::f64::consts::PI).abs() < 1e-9);
    assert!(f.kkt_residual <= 1e-9);
    let lmin = f.reduced_hessian_min_eigenvalue.expect("computed");
    assert!(lmin.abs() < 1e-6, "smallest reduced eigenvalue {lmin:e}");
    assert_eq!(f.reduced_hessian_pd, Some(false), "{}", f.message);
    assert!(f.message.contains("singular"), "{}", f.message);
}

proptest::proptest! {
    #![proptest_config(proptest::prelude::ProptestConfig::with_cases(32))]
    /// `auto` (quadrature, collocation or the integrator, by the fields'
    /// structure) plans wherever the integrator does: random starts and
    /// goals on every planar built-in model with every basis. A fixed rule
    /// that cannot resolve a control gives way to the integrator instead of
    /// failing, and a failed fixed-rule plan is planned again on the
    /// integrator. Every converged plan, `auto`'s and a forced
    /// `collocation`'s, reaches the goal by an independent fixed-step RK4
    /// integration. (A forced fixed rule is not planned again: on far goals
    /// the Newton iterates can wander, with energies ~6e4 on
    /// src-manipulator (−0.67, 0.11, −0.74) → (0.43, −0.22, 0.12), and the
    /// integrator's slightly different path converged in 29 iterations
    /// where the rule's did not in 100.)
    #[test]
    fn auto_plans_wherever_the_integrator_does(
        model in 0usize..7,
        basis in 0usize..5,
        scale in proptest::prop_oneof![proptest::strategy::Just(0.3), proptest::strategy::Just(1.0)],
        start in proptest::collection::vec(-1.0..1.0f64, 4),
        goal in proptest::collection::vec(-1.0..1.0f64, 4),
    ) {
        use nonholonomic::plan::{EndpointMethod, Task};
        let name = ["src-manipulator", "src-manipulator-29", "src-manipulator-30", "unicycle",
            "kinematic-car", "brockett", "chained-form"][model];
        let spec = [
            BasisSpec::Fourier { harmonics: 2 },
            BasisSpec::Fourier { harmonics: 4 },
            BasisSpec::Legendre { degree: 4 },
            BasisSpec::PiecewiseLinear { segments: 6 },
            BasisSpec::PiecewiseConstant { segments: 8 },
        ][basis];
        let m = build(name, &[]).expect("model");
        let n = m.nx();
        // The car's steering angle stays well inside (−π/2, π/2).
        let point = |v: &[f64]| -> Vec<f64> {
            (0..n).map(|i| if name == "kinematic-car" && i == 3 { 0.4 * v[i] } else { scale * v[i] }).collect()
        };
        let task = Task { name: "random".into(), start: point(&start), goal: point(&goal), horizon: 1.0 };
        let p = Parametrization::new(spec.build(1.0).expect("basis"), m.nu());
        let run = |endpoint| {
            let opts = PlannerOptions { endpoint, ..PlannerOptions::default() };
            plan(&m, &task, &p, &opts).expect("valid")
        };
        let reference = run(EndpointMethod::Integrator);
        if reference.status != PlanStatus::Converged {
            return Ok(());
        }
        for endpoint in [EndpointMethod::Auto, EndpointMethod::Collocation] {
            let r = run(endpoint);
            if endpoint == EndpointMethod::Collocation && r.status != PlanStatus::Converged {
                continue;
            }
            proptest::prop_assert_eq!(r.status, PlanStatus::Converged, "{} {:?} {:?}: {}", name, spec, endpoint, r.message);
            proptest::prop_assert!(r.endpoint_error <= 1e-10);
            // 24 000 steps: the breakpoints of 6 and 8 pieces fall on steps.
            let k = rk4_endpoint(&m, &p, &r.lambda, &task.start, 24_000);
            let e = norm(&state_error(&m, &k, &task.goal, false));
            proptest::prop_assert!(e <= 1e-8, "{} {:?} {:?}: RK4 re-check {:e}", name, spec, endpoint, e);
        }
    }
}

/// The case the property test above found: a far goal on which the
/// quadrature's Newton iterates wander for 100 iterations, while the
/// integrator's slightly different path converges (in 29). `auto` plans it
/// again on the integrator and converges.
#[test]
fn auto_plans_a_wandering_quadrature_task_again_on_the_integrator() {
    use nonholonomic::plan::{EndpointMethod, Task};
    let m = build("src-manipulator", &[]).expect("model");
    let task = Task {
        name: "far".into(),
        start: vec![
            -0.6713480898288128,
            0.11153112575019773,
            -0.7415779546487858,
        ],
        goal: vec![
            0.43159639499686964,
            -0.21985476320470596,
            0.12131760257502096,
        ],
        horizon: 1.0,
    };
    let p = fourier(2, 1.0, 2);
    let run = |endpoint| {
        let opts = PlannerOptions {
            endpoint,
            ..PlannerOptions::default()
        };
        plan(&m, &task, &p, &opts).expect("valid")
    };
    let forced = run(EndpointMethod::Quadrature);
    let r = run(EndpointMethod::Auto);
    assert_eq!(r.status, PlanStatus::Converged, "{}", r.message);
    if forced.status != PlanStatus::Converged {
        // (MaxIterations today.)
        assert_eq!(r.endpoint_method, EndpointMethod::Integrator);
    }
    let k = rk4_endpoint(&m, &p, &r.lambda, &task.start, 20_000);
    let e = norm(&state_error(&m, &k, &task.goal, false));
    assert!(e <= 1e-8, "RK4 re-check {e:e}");
}
