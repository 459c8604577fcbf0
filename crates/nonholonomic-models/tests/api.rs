//! The library facade (`nonholonomic_models::api`): every model through one
//! door, outcomes that serialize to the CLI's JSON and back, errors that name
//! the request field, capabilities that tell front ends what a model has.

use nonholonomic::param::{BasisSpec, Control};
use nonholonomic::plan::PlanStatus;
use nonholonomic_models::api::{
    self, AnalyzeOutcome, AnalyzeRequest, ApiError, ControlFamily, GridRequest, Guess,
    ManeuverSpec, Model, PlanMethod, PlanOutcome, PlanRequest, Problem, SimulateOutcome,
    SimulateRequest, SingularityRequest,
};

fn field_of(e: ApiError) -> &'static str {
    match e {
        ApiError::Field { field, .. } => field,
        other => panic!("expected a field error, got {other}"),
    }
}

#[test]
fn a_task_plan_serializes_with_the_cli_keys_and_round_trips() {
    let (model, task) = Model::for_task("T07", &[]).expect("T07");
    assert_eq!(model.name(), "src-manipulator");
    assert_eq!(model.params().get("p3"), Some(0.2));
    let outcome = model
        .plan(&PlanRequest {
            trajectory: true,
            samples: 50,
            ..PlanRequest::for_task(&task)
        })
        .expect("plans");
    assert!(outcome.converged() && outcome.succeeded());
    assert!(outcome.endpoint_error() <= 1e-10);
    let v = serde_json::to_value(&outcome).expect("json");
    for key in [
        "model",
        "params",
        "task",
        "start",
        "goal",
        "horizon",
        "state_names",
        "status",
        "message",
        "iterations",
        "endpoint_error",
        "final_state",
        "sigma_min",
        "sigma_max",
        "control_energy",
        "wall_time_s",
        "singular_start",
        "refinement",
        "verification",
        "control",
        "history",
    ] {
        assert!(v.get(key).is_some(), "missing key {key}");
    }
    assert_eq!(v["task"], "T07");
    assert_eq!(v["control"]["basis"], "fourier");
    // The sampled motion is not serialized but comes with the outcome.
    let s = outcome.sampled().expect("sampled");
    assert_eq!(s.trajectory.t.len(), 51);
    assert_eq!(s.goals.len(), 3);
    let back: PlanOutcome = serde_json::from_value(v).expect("round trip");
    match (&back, &outcome) {
        (PlanOutcome::Task(a), PlanOutcome::Task(b)) => {
            assert_eq!(a.final_state, b.final_state);
            assert_eq!(a.control, b.control);
            assert_eq!(a.iterations, b.iterations);
        }
        _ => panic!("a task plan reads back as a task plan"),
    }
    // Its control re-simulates to the goal.
    let sim = model
        .simulate(&SimulateRequest {
            start: Some(task.start.clone()),
            control: outcome.control().cloned(),
            ..SimulateRequest::default()
        })
        .expect("simulates");
    let err: f64 = sim
        .final_state()
        .iter()
        .zip(&task.goal)
        .map(|(a, b)| (nonholonomic::system::wrap_angle(a - b)).powi(2))
        .sum::<f64>()
        .sqrt();
    assert!(err < 1e-9, "re-simulated end point misses by {err}");
    // Sampled at chosen times: exactly those samples, and still q(T).
    let at = model
        .simulate(&SimulateRequest {
            start: Some(task.start.clone()),
            control: outcome.control().cloned(),
            times: Some(vec![0.0, 0.3, 0.3, 0.7]),
            trajectory: true,
            ..SimulateRequest::default()
        })
        .expect("simulates at times");
    // (other integrator stops: the same q(T) to the integrator's accuracy)
    let gap = at
        .final_state()
        .iter()
        .zip(sim.final_state())
        .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
    assert!(gap < 1e-10, "q(T) differs by {gap}");
    let s = at.sampled().expect("sampled");
    assert_eq!(s.trajectory.t, vec![0.0, 0.3, 0.3, 0.7]);
    assert_eq!(s.trajectory.q[0], task.start);
    assert_eq!(s.trajectory.q[1], s.trajectory.q[2]);
    for bad in [vec![0.5, 0.1], vec![0.0, 2.0], vec![f64::NAN]] {
        let e = model
            .simulate(&SimulateRequest {
                control: outcome.control().cloned(),
                times: Some(bad.clone()),
                ..SimulateRequest::default()
            })
            .expect_err("bad times");
        assert!(e.to_string().contains("times"), "{bad:?}: {e}");
    }
}

#[test]
fn bad_requests_name_their_field() {
    let m = Model::with_default_params("src-manipulator", &[]).expect("model");
    let req = |f: &dyn Fn(&mut PlanRequest)| {
        let mut r = PlanRequest::default();
        f(&mut r);
        m.plan(&r).expect_err("bad request")
    };
    assert_eq!(field_of(req(&|r| r.horizon = Some(0.0))), "horizon");
    assert_eq!(field_of(req(&|r| r.tol = -1.0)), "tol");
    assert_eq!(field_of(req(&|r| r.gamma = 1.5)), "gamma");
    assert_eq!(
        field_of(req(&|r| {
            r.start = Some(vec![0.0, 1.0]);
            r.goal = Some(vec![0.0; 3]);
        })),
        "start"
    );
    assert_eq!(field_of(req(&|r| r.start = Some(vec![0.0; 3]))), "goal");
    assert_eq!(
        field_of(req(&|r| r.maneuver.zf = Some([0.0, 0.0, 0.1]))),
        "zf"
    );
    assert_eq!(
        field_of(req(&|r| r.method = PlanMethod::Perturbation)),
        "method"
    );
    let wrong = Control::new(
        BasisSpec::Fourier { harmonics: 3 },
        1.0,
        vec![vec![0.0; 7]; 2],
    );
    assert_eq!(
        field_of(req(&|r| r.guess = Guess::Control(wrong.clone()))),
        "guess"
    );
    let e = m
        .analyze(&AnalyzeRequest {
            depth: 0,
            ..AnalyzeRequest::default()
        })
        .expect_err("depth 0");
    assert_eq!(field_of(e), "depth");
    let e = m
        .simulate(&SimulateRequest::default())
        .expect_err("no control");
    assert_eq!(field_of(e), "control");
    assert!(matches!(
        Model::new("no-such-model", &[]),
        Err(ApiError::Model(_))
    ));
}

#[test]
fn capabilities_tell_what_each_model_has() {
    let src = Model::new("src-manipulator", &[])
        .expect("src")
        .capabilities();
    assert!(src.tasks && src.normal_form && src.corollary2_families && !src.maneuvers);
    assert_eq!(src.analysis, "lie");
    assert_eq!(src.scene.as_deref(), Some("mechanism"));
    let car = Model::new("kinematic-car", &[])
        .expect("car")
        .capabilities();
    assert!(car.tasks && !car.normal_form);
    assert_eq!(car.scene.as_deref(), Some("ground-track"));
    let sphere = Model::new("chaplygin-sphere", &[]).expect("sphere");
    let caps = sphere.capabilities();
    assert!(caps.maneuvers && caps.perturbative_planner && !caps.tasks);
    assert_eq!(caps.analysis, "mechanical");
    let two = Model::new("chaplygin-sphere-2rotors", &[]).expect("2 rotors");
    assert!(!two.capabilities().perturbative_planner);
    match sphere.default_problem() {
        Some(Problem::Maneuver(m)) => assert_eq!(m.zf, [0.006, -0.006, 0.006]),
        other => panic!("the sphere's default problem is the paper's rotation, not {other:?}"),
    }
    let e = Model::new("unicycle", &[])
        .expect("unicycle")
        .normal_form(&Default::default())
        .expect_err("no normal form");
    assert!(e.to_string().contains("SRC manipulator"), "{e}");
}

#[test]
fn the_perturbative_planner_reports_an_approximate_status() {
    let sphere = Model::new("chaplygin-sphere", &[]).expect("sphere");
    let outcome = sphere
        .plan(&PlanRequest {
            method: PlanMethod::Perturbation,
            maneuver: ManeuverSpec {
                x_tilde_3: Some(0.0),
                ..ManeuverSpec::default()
            },
            trajectory: true,
            ..PlanRequest::default()
        })
        .expect("plans");
    assert_eq!(outcome.status(), PlanStatus::Approximate);
    assert!(outcome.succeeded() && !outcome.converged());
    let v = serde_json::to_value(&outcome).expect("json");
    assert_eq!(v["status"], "approximate");
    assert_eq!(v["method"], "perturbation");
    // The design note's reference row: ‖ω(T)‖∞ = 1.212e-5.
    let w = v["omega_final_inf"].as_f64().expect("number");
    assert!((w - 1.212e-5).abs() < 5e-9, "{w}");
    let s = outcome.sampled().expect("sampled");
    assert_eq!(s.panels.len(), 5);
    assert_eq!(s.names[..5], ["z1", "z2", "z3", "x1", "x2"]);
    // A task request on a Chaplygin model is refused.
    let e = sphere
        .plan(&PlanRequest {
            start: Some(vec![0.0; 15]),
            ..PlanRequest::default()
        })
        .expect_err("no tasks");
    assert!(e.to_string().contains("from rest"), "{e}");
    // The exact planner validates `repeat` like the task planner (it had
    // ignored it, planning once whatever the request).
    let e = sphere
        .plan(&PlanRequest {
            method: PlanMethod::Jacobian,
            repeat: 0,
            ..PlanRequest::default()
        })
        .expect_err("repeat 0");
    assert_eq!(field_of(e), "repeat");
    // The simulation of the perturbative plan is the same motion.
    let sim = sphere
        .simulate(&SimulateRequest {
            maneuver: ManeuverSpec {
                x_tilde_3: Some(0.0),
                ..ManeuverSpec::default()
            },
            ..SimulateRequest::default()
        })
        .expect("simulates");
    let SimulateOutcome::Maneuver(m) = sim else {
        panic!("a Chaplygin simulation");
    };
    assert!((m.omega_final_inf - w).abs() < 1e-12);
}

#[test]
fn the_chaplygin_analysis_is_configuration_controllability() {
    let sphere = Model::new("chaplygin-sphere", &[]).expect("sphere");
    let AnalyzeOutcome::Mechanical(m) = sphere
        .analyze(&AnalyzeRequest::default())
        .expect("analyzes")
    else {
        panic!("a mechanical analysis");
    };
    let v = serde_json::to_value(&m).expect("json");
    assert_eq!(v["verdict"], "controllable");
    assert!(v["source"].as_str().expect("source").contains("Sec. 5.1"));
    let lie = m
        .lie
        .as_ref()
        .expect("the Lie figures come as supporting data");
    assert_eq!(lie.tangent_dim, 14, "S³ × ℝ² × ℝ³ × ℝ³ × ℝ³");
    assert_eq!(m.conserved_quantities.count(), 3, "R K");
    assert_eq!(
        v["conserved_quantities"]["names"].as_array().map(Vec::len),
        Some(3)
    );
    let unicycle = Model::new("unicycle", &[]).expect("unicycle");
    let AnalyzeOutcome::Lie(l) = unicycle
        .analyze(&AnalyzeRequest::default())
        .expect("analyzes")
    else {
        panic!("a Lie analysis");
    };
    assert_eq!(l.growth_vector, vec![2, 3]);
    assert!(l.bracket_generating);
    let v = serde_json::to_value(&l).expect("json");
    let back: AnalyzeOutcome = serde_json::from_value(v).expect("round trip");
    assert!(matches!(back, AnalyzeOutcome::Lie(b) if b.growth_vector == l.growth_vector));
}

#[test]
fn the_grid_sweep_agrees_with_single_singularity_tests() {
    let m = Model::with_default_params("src-manipulator", &[]).expect("model");
    let control = SingularityRequest {
        family: Some(ControlFamily::Loop),
        ..SingularityRequest::default()
    };
    let calls = std::sync::atomic::AtomicUsize::new(0);
    let map = m
        .singularity_grid(
            &GridRequest {
                control: control.clone(),
                coordinate_range: (0.0, std::f64::consts::PI, 3),
                param_range: (0.0, 0.2, 2),
                ..GridRequest::default()
            },
            &|| {
                calls.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
            },
        )
        .expect("grid");
    assert_eq!(map.grid_points, 6);
    assert_eq!(calls.into_inner(), 6);
    assert_eq!(map.coordinate_name, "theta2");
    assert_eq!(map.singular_set_at.len(), 2, "θ2 = 0 and π");
    let cell = map.cells[4]; // p3 = 0.2, θ2 = π/2
    let one = Model::new("src-manipulator", &[("p3".into(), cell.param)])
        .expect("model")
        .singularity(&SingularityRequest {
            start: Some(vec![0.0, cell.coordinate, 0.0]),
            ..control
        })
        .expect("singularity");
    assert!(
        (one.ratio - cell.ratio).abs() <= 1e-6 * one.ratio,
        "{} vs {}",
        one.ratio,
        cell.ratio
    );
}

#[test]
fn the_catalog_lists_every_model_with_its_states() {
    let c = api::catalog();
    let src = c
        .models
        .iter()
        .find(|m| m.name == "src-manipulator")
        .expect("src");
    assert_eq!(src.states, ["theta1", "theta2", "phi"]);
    assert!(c.tasks.iter().any(|t| t.name == "T12"));
    let v = serde_json::to_value(&c).expect("json");
    assert_eq!(v["tasks"][6]["params"]["p3"], 0.2);
}

/// The exact planner's summary of the final state comes from its verified
/// end point when no samples are asked for, and from a simulation at the
/// same tolerance when they are: the same numbers.
#[test]
fn the_exact_maneuver_summary_is_the_simulated_one() {
    let sphere = Model::new("chaplygin-sphere", &[]).expect("sphere");
    let run = |trajectory| {
        let outcome = sphere
            .plan(&PlanRequest {
                method: PlanMethod::Jacobian,
                trajectory,
                ..PlanRequest::default()
            })
            .expect("plans");
        assert!(outcome.converged());
        assert_eq!(outcome.sampled().is_some(), trajectory);
        serde_json::to_value(&outcome).expect("json")
    };
    let (bare, sampled) = (run(false), run(true));
    for key in [
        "omega_final_inf",
        "rdot_final_inf",
        "configuration_error",
        "output_error",
    ] {
        let (a, b) = (
            bare[key].as_f64().expect(key),
            sampled[key].as_f64().expect(key),
        );
        assert!((a - b).abs() <= 1e-12, "{key}: {a} vs {b}");
    }
    for key in ["z_final", "x_final"] {
        let (a, b) = (
            bare[key].as_array().expect(key),
            sampled[key].as_array().expect(key),
        );
        for (x, y) in a.iter().zip(b) {
            let (x, y) = (x.as_f64().expect(key), y.as_f64().expect(key));
            assert!((x - y).abs() <= 1e-12, "{key}: {x} vs {y}");
        }
    }
}
