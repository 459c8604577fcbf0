//! Issue 13, pictures: the facade hands the drawings a plan's limits — the
//! bounds in its `Sampled` (for the time plots), the obstacles {h < 0} and
//! the bounds of the drawn plane in its animation's scene data.

use nonholonomic::param::BasisSpec;
use nonholonomic::plan::Bound;
use nonholonomic_models::api::{AnimateRequest, Model, Picture, PlanRequest, Sampled};
use nonholonomic_models::obstacles::extent_points;
use nonholonomic_models::scene::Scene;

fn example(name: &str) -> String {
    format!(
        "{}/../../examples/models/{name}",
        env!("CARGO_MANIFEST_DIR")
    )
}

fn request() -> PlanRequest {
    PlanRequest {
        basis: Some(BasisSpec::Fourier { harmonics: 3 }),
        trajectory: true,
        ..PlanRequest::default()
    }
}

fn scene(model: &Model, plan: PlanRequest) -> Scene {
    let anim = model
        .animate(&AnimateRequest {
            plan,
            frames: 30,
            ..AnimateRequest::default()
        })
        .expect("animates");
    match anim.picture {
        Picture::Scene(s) => s,
        Picture::Maneuver(_) => panic!("a planar scene was expected"),
    }
}

#[test]
fn the_doorway_plan_carries_its_speed_bound_and_its_jambs_as_obstacles() {
    let model = Model::new(&example("unicycle-doorway.toml"), &[]).expect("loads");
    let plan = model.plan(&request()).expect("plans");
    let s = plan.sampled().expect("sampled");
    assert!(s.state_limits.is_empty(), "{:?}", s.state_limits);
    assert_eq!(
        s.input_limits,
        vec![Bound {
            name: "v".into(),
            index: 0,
            lower: Some(-4.0),
            upper: Some(4.0),
        }]
    );
    // Files written before the limits existed still load.
    let mut json = serde_json::to_value(s).expect("json");
    let obj = json.as_object_mut().expect("object");
    obj.remove("state_limits");
    obj.remove("input_limits");
    let old: Sampled = serde_json::from_value(json).expect("old json loads");
    assert!(old.input_limits.is_empty());

    let sc = scene(&model, request());
    let names: Vec<&str> = sc.obstacles.iter().map(|o| o.name.as_str()).collect();
    assert_eq!(names, ["upper jamb", "lower jamb"]);
    // Each jamb is one ring on its circle (centre (1, ±1.2), radius 1),
    // within a sampling cell.
    for (o, cy) in sc.obstacles.iter().zip([1.2, -1.2]) {
        assert_eq!(o.polygons.len(), 1, "{}", o.name);
        let cell = (o.window[1] - o.window[0]) / nonholonomic_models::obstacles::GRID as f64;
        for p in &o.polygons[0] {
            let d = ((p[0] - 1.0).hypot(p[1] - cy) - 1.0).abs();
            assert!(d < cell, "{}: {p:?} is {d} off its circle", o.name);
        }
    }
    // Both are whole and near the path: the drawing shows them in full
    // (y from -2.2 to 2.2, beyond the path's own range).
    let pts = extent_points(&sc.obstacles, &sc.trace);
    let (lo, hi) = pts
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| {
            (a.min(p[1]), b.max(p[1]))
        });
    assert!(
        (lo + 2.2).abs() < 0.05 && (hi - 2.2).abs() < 0.05,
        "{lo} {hi}"
    );
    assert!(sc.bounds.is_empty(), "{:?}", sc.bounds);
}

#[test]
fn the_parking_plan_carries_its_steering_bound_and_a_bound_on_the_drawn_plane() {
    let model = Model::new(&example("car-parallel-parking.toml"), &[]).expect("loads");
    let plan = PlanRequest {
        bounds: [("x".to_string(), [Some(-3.0), Some(3.0)])].into(),
        ..request()
    };
    let outcome = model.plan(&plan).expect("plans");
    let s = outcome.sampled().expect("sampled");
    let steer = s
        .state_limits
        .iter()
        .find(|b| b.name == "steer")
        .expect("steer");
    assert_eq!(
        (steer.index, steer.lower, steer.upper),
        (3, Some(-0.6), Some(0.6))
    );
    let sc = scene(&model, plan);
    assert_eq!(sc.obstacles.len(), 2);
    // x is drawn horizontally (index 0); steer is not drawn in the plane.
    assert_eq!(
        sc.bounds,
        vec![Bound {
            name: "x".into(),
            index: 0,
            lower: Some(-3.0),
            upper: Some(3.0),
        }]
    );
    // Old scene data (without obstacles or bounds) still loads.
    let mut json = serde_json::to_value(&sc).expect("json");
    let obj = json.as_object_mut().expect("object");
    obj.remove("obstacles");
    obj.remove("bounds");
    let old: Scene = serde_json::from_value(json).expect("old json loads");
    assert!(old.obstacles.is_empty() && old.bounds.is_empty());
}

#[test]
fn a_chaplygin_maneuver_view_carries_the_obstacle_of_its_contact_point() {
    let model = Model::new("chaplygin-sphere", &[]).expect("model");
    let mut plan = PlanRequest {
        bounds: [
            ("u1".to_string(), [Some(-0.3), Some(0.3)]),
            ("x2".to_string(), [None, Some(0.13)]),
        ]
        .into(),
        constraints: vec![
            "(x1-0.05)^2 + (x2-0.1)^2 - 0.02^2".into(),
            // Reads the attitude: not drawn on the ground track.
            "q0 + 2".into(),
        ],
        ..PlanRequest::default()
    };
    plan.maneuver.xf = Some([0.02, 0.0]);
    let anim = model
        .animate(&AnimateRequest {
            plan,
            frames: 6,
            ..AnimateRequest::default()
        })
        .expect("animates");
    let Picture::Maneuver(v) = anim.picture else {
        panic!("a maneuver view was expected");
    };
    assert_eq!(v.obstacles.len(), 1, "{:?}", v.obstacles);
    let o = &v.obstacles[0];
    assert_eq!(o.polygons.len(), 1);
    // In metres, as the contact point x(t): the disc of radius 0.02 at
    // (0.05, 0.1).
    for p in &o.polygons[0] {
        let d = ((p[0] - 0.05).hypot(p[1] - 0.1) - 0.02).abs();
        assert!(d < 2e-3, "{p:?} is {d} off the circle");
    }
    assert_eq!(
        v.bounds,
        vec![Bound {
            name: "x2".into(),
            index: 1,
            lower: None,
            upper: Some(0.13),
        }]
    );
}
