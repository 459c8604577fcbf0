//! Issue 13: plans that respect limits through the facade (built-in and
//! file models), each re-checked by an independent integration (the core's
//! `simulate` at rtol 1e-13 on 4000 intervals, finer than the planner's
//! 1000-point check) with the constraints written out here in closed form.

use nonholonomic::param::BasisSpec;
use nonholonomic::plan::{ConstraintKind, PathConstraint, PlanStatus};
use nonholonomic::sim::{self, IntegratorOptions};
use nonholonomic::system::ControlAffine;
use nonholonomic_models::api::{ApiError, BoundsSpec, Model, PlanOutcome, PlanRequest, TaskPlan};
use nonholonomic_models::file_model::{FileModel, StateExpression};

fn example(name: &str) -> String {
    format!(
        "{}/../../examples/models/{name}",
        env!("CARGO_MANIFEST_DIR")
    )
}

fn task_plan(o: PlanOutcome) -> TaskPlan {
    match o {
        PlanOutcome::Task(p) => p,
        PlanOutcome::Maneuver(_) => panic!("a task plan was expected"),
    }
}

/// A constraint γ(q, u) ≥ 0 written independently of the library.
type Check = Box<dyn Fn(&[f64], &[f64]) -> f64>;

/// Re-integrate the plan's control at rtol 1e-13 on 4000 intervals: the end
/// point must be the goal (angles modulo 2π) and every check ≥ −1e-6.
/// Returns the smallest margin.
fn recheck(model: &Model, p: &TaskPlan, checks: &[Check]) -> f64 {
    let sys = model.system();
    let param = p.control.validate(sys.nu()).expect("a valid control");
    let opts = IntegratorOptions {
        rtol: 1e-13,
        atol: 1e-13,
        ..IntegratorOptions::default()
    };
    let traj =
        sim::simulate(sys, &param, &p.control.lambda(), &p.start, 4000, &opts).expect("simulates");
    let end = traj.final_state();
    for (i, (a, b)) in end.iter().zip(&p.goal).enumerate() {
        let mut d = a - b;
        if sys.is_angle(i) {
            d = (d + std::f64::consts::PI).rem_euclid(2.0 * std::f64::consts::PI)
                - std::f64::consts::PI;
        }
        assert!(d.abs() < 1e-8, "q{i}(T) = {a} misses the goal {b}");
    }
    let mut worst = f64::INFINITY;
    for (q, u) in traj.q.iter().zip(&traj.u) {
        for c in checks {
            worst = worst.min(c(q, u));
        }
    }
    assert!(worst >= -1e-6, "a constraint is violated by {:e}", -worst);
    worst
}

fn bounds(items: &[(&str, Option<f64>, Option<f64>)]) -> BoundsSpec {
    items
        .iter()
        .map(|(n, lo, hi)| (n.to_string(), [*lo, *hi]))
        .collect()
}

fn src_limits() -> BoundsSpec {
    bounds(&[
        ("theta2", Some(0.3), Some(2.8)),
        ("s1", Some(-5.5), Some(5.5)),
        ("s2", Some(-5.5), Some(5.5)),
    ])
}

fn src_checks() -> Vec<Check> {
    vec![
        Box::new(|q, _| q[1] - 0.3),
        Box::new(|q, _| 2.8 - q[1]),
        Box::new(|_, u| 5.5 - u[0].abs()),
        Box::new(|_, u| 5.5 - u[1].abs()),
    ]
}

#[test]
fn src_t02_keeps_theta2_and_the_joint_rates_within_their_limits() {
    let (model, task) = Model::for_task("T02", &[]).expect("T02");
    for refine in [false, true] {
        let free = PlanRequest {
            refine_energy: refine,
            ..PlanRequest::for_task(&task)
        };
        let free = task_plan(model.plan(&free).expect("plans"));
        assert!(free.status.is_success());
        assert!(free.constraints.is_none() && free.max_constraint_violation.is_none());
        let req = PlanRequest {
            bounds: src_limits(),
            ..free_request(&task, refine)
        };
        let p = task_plan(model.plan(&req).expect("plans"));
        assert_eq!(p.status, PlanStatus::Converged, "{}", p.message);
        let cs = p.constraints.as_ref().expect("the constraint report");
        assert_eq!(cs.len(), 3);
        assert_eq!(cs[0].kind, ConstraintKind::StateBound);
        assert_eq!(cs[1].kind, ConstraintKind::InputBound);
        assert!(p.max_constraint_violation.expect("reported") <= 1e-6);
        assert!(p.constraint_check_points.expect("reported") > 1000);
        recheck(&model, &p, &src_checks());
        if refine {
            // The unconstrained minimum leaves the limits (θ2 up to 2.875,
            // s1 up to 5.45); the constrained one costs more energy and
            // touches the θ2 limit.
            let free_margin = recheck_free_margin(&model, &free);
            assert!(free_margin < -1e-3, "{free_margin}");
            assert!(p.control_energy > free.control_energy);
            let r = p.refinement.as_ref().expect("a refinement");
            assert!(r.kkt_residual < 1e-6, "{r:?}");
            assert!(cs[0].margin < 1e-6, "{cs:?}");
        }
    }
}

#[test]
fn src_t02_on_piecewise_bases_touches_the_limit_at_a_kink_and_is_a_kkt_point() {
    // θ2 = π/2 + ∫ s2 is piecewise linear under the piecewise-constant basis:
    // its maximum sits on a breakpoint, a kink of γ(t) where a moving
    // sample's parabola means nothing. The breakpoints are fixed samples,
    // so the SQP converges to a KKT point there (it stalled at KKT residual
    // 0.8, 1.5% more energy, before).
    let (model, task) = Model::for_task("T02", &[]).expect("T02");
    for basis in [
        BasisSpec::PiecewiseConstant { segments: 10 },
        BasisSpec::PiecewiseLinear { segments: 10 },
    ] {
        let req = PlanRequest {
            bounds: src_limits(),
            basis: Some(basis),
            ..free_request(&task, true)
        };
        let p = task_plan(model.plan(&req).expect("plans"));
        assert_eq!(p.status, PlanStatus::Converged, "{basis:?}: {}", p.message);
        recheck(&model, &p, &src_checks());
        let r = p.refinement.as_ref().expect("a refinement");
        assert!(r.kkt_residual < 1e-6, "{basis:?}: {r:?}");
        assert!(r.energy_after < r.energy_before, "{basis:?}: {r:?}");
        let cs = p.constraints.as_ref().expect("the constraint report");
        assert!(cs[0].margin < 1e-6, "{basis:?}: {cs:?}");
        if matches!(basis, BasisSpec::PiecewiseConstant { .. }) {
            assert!((cs[0].t - 0.3).abs() < 1e-6, "{cs:?}");
        }
    }
}

fn free_request(task: &nonholonomic::plan::Task, refine: bool) -> PlanRequest {
    PlanRequest {
        refine_energy: refine,
        ..PlanRequest::for_task(task)
    }
}

/// The smallest margin of the SRC limits along an unconstrained plan.
fn recheck_free_margin(model: &Model, p: &TaskPlan) -> f64 {
    let sys = model.system();
    let param = p.control.validate(sys.nu()).expect("a valid control");
    let traj = sim::simulate(
        sys,
        &param,
        &p.control.lambda(),
        &p.start,
        4000,
        &IntegratorOptions::default(),
    )
    .expect("simulates");
    let checks = src_checks();
    traj.q
        .iter()
        .zip(&traj.u)
        .flat_map(|(q, u)| checks.iter().map(|c| c(q, u)).collect::<Vec<_>>())
        .fold(f64::INFINITY, f64::min)
}

#[test]
fn the_model_file_limits_mean_what_the_request_limits_mean() {
    // examples/models/src-manipulator-limits.toml declares T02's limits in
    // [bounds]; the built-in model with the same request bounds gives the
    // same plan.
    let file = Model::new(&example("src-manipulator-limits.toml"), &[]).expect("loads");
    let p_file = task_plan(file.plan(&PlanRequest::default()).expect("plans"));
    let (model, task) = Model::for_task("T02", &[]).expect("T02");
    let req = PlanRequest {
        bounds: src_limits(),
        ..PlanRequest::for_task(&task)
    };
    let p_req = task_plan(model.plan(&req).expect("plans"));
    assert_eq!(p_file.status, PlanStatus::Converged, "{}", p_file.message);
    let d: f64 = p_file
        .control
        .lambda()
        .iter()
        .zip(p_req.control.lambda())
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    assert!(d < 1e-6, "the plans differ by {d:e}");
    // A request bound on the same name replaces the file's.
    let wider = PlanRequest {
        bounds: bounds(&[("theta2", Some(0.1), None)]),
        ..PlanRequest::default()
    };
    let p = task_plan(file.plan(&wider).expect("plans"));
    let cs = p.constraints.expect("report");
    let theta2 = cs.iter().find(|c| c.name == "theta2").expect("theta2");
    assert_eq!(theta2.description, "theta2 >= 0.1");
}

fn disc(a: f64, b: f64, r: f64) -> Check {
    Box::new(move |q, _| (q[0] - a).powi(2) + (q[1] - b).powi(2) - r * r)
}

#[test]
fn the_car_parallel_parks_between_two_parked_cars_with_bounded_steering() {
    let model = Model::new(&example("car-parallel-parking.toml"), &[]).expect("loads");
    let checks: Vec<Check> = vec![
        Box::new(|q, _| 0.6 - q[3].abs()),
        disc(-1.5, 1.0, 0.75),
        disc(1.5, 1.0, 0.75),
    ];
    let mut energies = Vec::new();
    for refine in [false, true] {
        let req = PlanRequest {
            basis: Some(nonholonomic::param::BasisSpec::Fourier { harmonics: 3 }),
            refine_energy: refine,
            ..PlanRequest::default()
        };
        let p = task_plan(model.plan(&req).expect("plans"));
        assert_eq!(p.status, PlanStatus::Converged, "{}", p.message);
        let cs = p.constraints.as_ref().expect("report");
        assert_eq!(
            cs.iter().map(|c| c.name.as_str()).collect::<Vec<_>>(),
            ["steer", "car behind", "car ahead"]
        );
        recheck(&model, &p, &checks);
        energies.push(p.control_energy);
    }
    assert!(energies[1] < energies[0], "{energies:?}");
}

#[test]
fn the_unicycle_passes_through_the_doorway() {
    let model = Model::new(&example("unicycle-doorway.toml"), &[]).expect("loads");
    let checks: Vec<Check> = vec![
        Box::new(|_, u| 4.0 - u[0].abs()),
        disc(1.0, 1.2, 1.0),
        disc(1.0, -1.2, 1.0),
    ];
    for refine in [false, true] {
        let req = PlanRequest {
            basis: Some(nonholonomic::param::BasisSpec::Fourier { harmonics: 3 }),
            refine_energy: refine,
            trajectory: true,
            samples: 1000,
            ..PlanRequest::default()
        };
        let p = task_plan(model.plan(&req).expect("plans"));
        assert_eq!(p.status, PlanStatus::Converged, "{}", p.message);
        recheck(&model, &p, &checks);
        // It goes through the door: |y| < 0.2 where it crosses x = 1.
        let s = p.sampled.as_ref().expect("sampled");
        let crossing = s
            .trajectory
            .q
            .iter()
            .position(|q| q[0] >= 1.0)
            .expect("crosses x = 1");
        assert!(
            s.trajectory.q[crossing][1].abs() < 0.2 + 1e-4,
            "{:?}",
            s.trajectory.q[crossing]
        );
    }
}

#[test]
fn impossible_limits_are_infeasible_not_converged() {
    let (model, task) = Model::for_task("T02", &[]).expect("T02");
    let req = PlanRequest {
        bounds: bounds(&[("s1", Some(-1.0), Some(1.0)), ("s2", Some(-1.0), Some(1.0))]),
        ..PlanRequest::for_task(&task)
    };
    let p = task_plan(model.plan(&req).expect("plans"));
    assert_eq!(p.status, PlanStatus::Infeasible, "{}", p.message);
    assert!(p.message.contains("no plan satisfying every constraint"));
    let json = serde_json::to_value(&p).expect("serializes");
    assert_eq!(json["status"], "infeasible");
    assert!(json["constraints"].is_array());
    assert!(json["max_constraint_violation"].is_number());
}

#[test]
fn bad_limits_are_one_line_errors_naming_the_field() {
    let (model, task) = Model::for_task("T02", &[]).expect("T02");
    let with = |b: BoundsSpec, c: Vec<String>| {
        model.plan(&PlanRequest {
            bounds: b,
            constraints: c,
            ..PlanRequest::for_task(&task)
        })
    };
    let field = |e: ApiError| match e {
        ApiError::Field { field, reason } => {
            assert!(!reason.contains('\n'), "{reason}");
            field
        }
        ApiError::Core(c) => {
            assert!(!c.to_string().contains('\n'));
            "core"
        }
        other => panic!("unexpected {other:?}"),
    };
    let e = with(bounds(&[("nope", Some(0.0), Some(1.0))]), vec![]).expect_err("unknown");
    assert_eq!(field(e), "bounds");
    let e = with(bounds(&[("theta2", Some(2.0), Some(1.0))]), vec![]).expect_err("lo > hi");
    assert_eq!(field(e), "bounds");
    let e = with(bounds(&[("theta2", None, None)]), vec![]).expect_err("no side");
    assert_eq!(field(e), "bounds");
    let e = with(bounds(&[("s1", Some(f64::NAN), None)]), vec![]).expect_err("NaN");
    assert_eq!(field(e), "bounds");
    // The start has θ2 = π/2.
    let e = with(bounds(&[("theta2", Some(1.6), Some(2.0))]), vec![]).expect_err("start");
    assert_eq!(field(e), "core");
    let e = with(BoundsSpec::new(), vec!["theta2 +".into()]).expect_err("parse");
    assert_eq!(field(e), "constraints");
    let e = with(BoundsSpec::new(), vec!["x - 1".into()]).expect_err("unknown symbol");
    assert_eq!(field(e), "constraints");
    let e = with(BoundsSpec::new(), vec!["1 - theta2".into()]).expect_err("start violates");
    assert_eq!(field(e), "core");
    // A Chaplygin maneuver's limits need the exact planner, and a start
    // (at rest, x = 0) inside an obstacle is refused.
    let sphere = Model::new("chaplygin-sphere", &[]).expect("sphere");
    let e = sphere
        .plan(&PlanRequest {
            method: nonholonomic_models::api::PlanMethod::Perturbation,
            bounds: bounds(&[("u1", Some(-1.0), Some(1.0))]),
            ..PlanRequest::default()
        })
        .expect_err("the perturbative planner has no limits");
    assert!(e.to_string().contains("exact planner only"), "{e}");
    let e = sphere
        .plan(&PlanRequest {
            constraints: vec!["x1^2 + x2^2 - 0.01".into()],
            ..PlanRequest::default()
        })
        .expect_err("the start violates it");
    assert_eq!(field(e), "core");
    let e = sphere
        .plan(&PlanRequest {
            bounds: bounds(&[("u9", Some(-1.0), Some(1.0))]),
            ..PlanRequest::default()
        })
        .expect_err("no such input");
    assert_eq!(field(e), "bounds");
}

#[test]
fn bad_limits_in_a_model_file_are_load_errors() {
    let base = std::fs::read_to_string(example("unicycle.toml")).expect("reads");
    for (extra, needle) in [
        ("[bounds]\nz = [0, 1]\n", "not a state or input"),
        ("[bounds]\nx = [2, 1]\n", "lo <= hi"),
        ("[bounds]\nx = [1]\n", "give [lo, hi]"),
        ("[[constraint]]\nexpr = \"x +\"\n", "does not parse"),
        ("[[constraint]]\nexpr = \"q - 1\"\n", "unknown symbol 'q'"),
    ] {
        let text = format!("{base}\n{extra}");
        let e = FileModel::from_str(&text, "limits.toml").expect_err(extra);
        let msg = e.to_string();
        assert!(msg.contains(needle), "{msg}");
        assert!(!msg.contains('\n'), "{msg}");
    }
    let ok = format!("{base}\n[bounds]\nx = [-inf, 3]\nv = [-2, 2]\n");
    let m = FileModel::from_str(&ok, "limits.toml").expect("loads");
    let mut got = m.bounds().to_vec();
    got.sort_by(|a, b| a.0.cmp(&b.0));
    assert_eq!(
        got,
        [
            ("v".to_string(), Some(-2.0), Some(2.0)),
            ("x".to_string(), None, Some(3.0))
        ]
    );
}

#[test]
fn path_constraint_gradients_are_exact() {
    let names: Vec<String> = ["x", "y", "theta"].iter().map(|s| s.to_string()).collect();
    let h = StateExpression::new(
        "(x - a)^2 + sin(theta)*y^3 - exp(-(y^2)) * cos(x*theta)",
        &names,
        &[("a".to_string(), 0.7)],
    )
    .expect("parses");
    let q = [0.3, -0.8, 1.1];
    let mut g = [0.0; 3];
    let v = h.value_gradient(&q, &mut g);
    assert!((v - h.value(&q)).abs() < 1e-15);
    for k in 0..3 {
        let step = 1e-6;
        let (mut qp, mut qm) = (q, q);
        qp[k] += step;
        qm[k] -= step;
        let fd = (h.value(&qp) - h.value(&qm)) / (2.0 * step);
        assert!((fd - g[k]).abs() < 1e-8, "∂{k}: AD {} vs FD {fd}", g[k]);
    }
    // The Hessian (hyper-duals) against differences of the exact gradient.
    let hq = h.hessian(&q);
    for k in 0..3 {
        let step = 1e-6;
        let (mut qp, mut qm) = (q, q);
        qp[k] += step;
        qm[k] -= step;
        let (mut gp, mut gm) = ([0.0; 3], [0.0; 3]);
        h.value_gradient(&qp, &mut gp);
        h.value_gradient(&qm, &mut gm);
        for i in 0..3 {
            let fd = (gp[i] - gm[i]) / (2.0 * step);
            assert!(
                (hq[(i, k)] - fd).abs() < 1e-7,
                "H[{i},{k}] = {} vs {fd}",
                hq[(i, k)]
            );
        }
    }
    // Exact: against the closed form.
    let (x, y, t) = (q[0], q[1], q[2]);
    let dx = 2.0 * (x - 0.7) + (-(y * y)).exp() * (x * t).sin() * t;
    assert!((g[0] - dx).abs() < 1e-14);
}

/// The Chaplygin sphere of `chaplygin-sphere-obstacle.toml` rolls 2 cm
/// along x1 and back to its start attitude, at rest, with its rotor torques
/// within ±0.18 and its contact point out of the disc |x − (−0.01, −0.09)| <
/// 0.02 — limits that the unconstrained plans break (the feasibility plan's
/// torques reach 0.24, the minimum-energy plan crosses the disc). Each plan
/// is re-integrated at rtol 1e-13 on 4000 intervals from rest.
#[test]
fn the_chaplygin_sphere_rolls_around_a_disc_with_bounded_rotor_torques() {
    use nonholonomic_models::api::{ManeuverPlan, ManeuverSpec, PlanMethod};
    let model = Model::new(&example("chaplygin-sphere-obstacle.toml"), &[]).expect("loads");
    let (bounds, exprs) = model.declared_limits();
    assert_eq!(bounds.len(), 3);
    assert_eq!(exprs[0].0, "disc");
    let u_max = 0.18;
    let disc = |q: &[f64]| (q[4] + 0.01).powi(2) + (q[5] + 0.09).powi(2) - 0.02f64.powi(2);
    let maneuver = |o: PlanOutcome| match o {
        PlanOutcome::Maneuver(p) => p,
        PlanOutcome::Task(_) => panic!("a maneuver was expected"),
    };
    // Re-simulate a plan; the smallest torque margin and disc margin.
    let recheck = |p: &ManeuverPlan| -> (f64, f64) {
        let sys = model.system();
        let c = p.control.as_ref().expect("torques");
        let param = c.validate(sys.nu()).expect("a valid control");
        let opts = IntegratorOptions {
            rtol: 1e-13,
            atol: 1e-13,
            max_steps: 1_000_000,
        };
        let mut q0 = vec![0.0; sys.nx()];
        q0[0] = 1.0;
        let traj = sim::simulate(sys, &param, &c.lambda(), &q0, 4000, &opts).expect("simulates");
        let end = traj.final_state();
        // Back to the start attitude (q = ±1), at x = (0.02, 0), at rest.
        assert!(end[1..4].iter().all(|v| v.abs() < 1e-8), "{end:?}");
        assert!(
            (end[4] - 0.02).abs() < 1e-8 && end[5].abs() < 1e-8,
            "{end:?}"
        );
        assert!(
            end[6..9].iter().chain(&end[12..]).all(|v| v.abs() < 1e-7),
            "{end:?}"
        );
        let torque = traj
            .u
            .iter()
            .flatten()
            .fold(f64::INFINITY, |m, u| m.min(u_max - u.abs()));
        let clear = traj.q.iter().fold(f64::INFINITY, |m, q| m.min(disc(q)));
        (torque, clear)
    };
    let free_model = Model::new("chaplygin-sphere", &[]).expect("built in");
    for refine in [false, true] {
        let req = PlanRequest {
            method: PlanMethod::Jacobian,
            refine_energy: refine,
            maneuver: ManeuverSpec {
                xf: Some([0.02, 0.0]),
                ..ManeuverSpec::default()
            },
            ..PlanRequest::default()
        };
        let free = maneuver(free_model.plan(&req).expect("plans"));
        assert!(free.status.is_success(), "{}", free.message);
        assert!(free.constraints.is_none());
        let (free_torque, free_clear) = recheck(&free);
        let p = maneuver(model.plan(&req).expect("plans"));
        assert_eq!(p.status, PlanStatus::Converged, "{}", p.message);
        assert!(p.max_constraint_violation.expect("reported") <= 1e-6);
        let names: Vec<&str> = p
            .constraints
            .as_ref()
            .expect("the constraint report")
            .iter()
            .map(|c| c.name.as_str())
            .collect();
        assert_eq!(names, ["u1", "u2", "u3", "disc"]);
        let (torque, clear) = recheck(&p);
        assert!(torque >= -1e-6 && clear >= -1e-6, "{torque:e} {clear:e}");
        if refine {
            // The free minimum crosses the disc; the constrained one goes
            // round it, touching it, for more energy.
            assert!(free_clear < -1e-4, "{free_clear}");
            assert!(clear < 1e-5, "{clear}");
            assert!(p.control_energy > free.control_energy);
            // A KKT point of the sampled problem (the QP's multipliers of
            // the Lagrangian model, not those the convexification inflates).
            let r = p.refinement.as_ref().expect("a refinement");
            assert!(r.kkt_residual < 1e-6, "{r:?}");
        } else {
            assert!(free_torque < -0.05, "{free_torque}");
        }
    }
    // The perturbative planner cannot honour limits: a clear error.
    let err = model
        .plan(&PlanRequest {
            method: PlanMethod::Perturbation,
            ..PlanRequest::default()
        })
        .expect_err("limits need the exact planner");
    assert!(err.to_string().contains("jacobian"), "{err}");
}

/// The example's own maneuver (`plan --model
/// examples/models/chaplygin-sphere-obstacle.toml --refine-energy`) refined
/// to a KKT point of the sampled problem: with the QP's multipliers (which
/// carry the convexification's ρPd) the SQP had stopped after 6 iterations
/// at a KKT residual of 6.3e-2 with 3.3 % more energy.
#[test]
fn the_chaplygin_sphere_example_refines_to_a_kkt_point() {
    use nonholonomic_models::api::PlanMethod;
    let model = Model::new(&example("chaplygin-sphere-obstacle.toml"), &[]).expect("loads");
    let req = PlanRequest {
        method: PlanMethod::Jacobian,
        refine_energy: true,
        ..PlanRequest::default()
    };
    let p = match model.plan(&req).expect("plans") {
        PlanOutcome::Maneuver(p) => p,
        PlanOutcome::Task(_) => panic!("a maneuver was expected"),
    };
    assert_eq!(p.status, PlanStatus::Converged, "{}", p.message);
    assert!(p.max_constraint_violation.expect("reported") <= 1e-6);
    let r = p.refinement.as_ref().expect("a refinement");
    assert!(r.kkt_residual < 1e-6, "{r:?}");
    assert!(r.energy_after < 0.0740, "{r:?}");
}
