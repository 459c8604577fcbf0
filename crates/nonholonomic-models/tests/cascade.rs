//! The quadrature end-point map of cascade systems (issue 12) against the
//! adaptive integrator: detection, K, J and ∇²K, and whole plans.

use nonholonomic::param::{BasisSpec, Parametrization};
use nonholonomic::plan::{EndpointMap, EndpointMethod, PlanStatus, PlannerOptions, plan};
use nonholonomic::sim::IntegratorOptions;
use nonholonomic::system::{ControlAffine, detect_cascade};
use nonholonomic_models::reference::{Brockett, ChainedForm, KinematicCar, Unicycle};
use nonholonomic_models::registry::{build, src_tasks};
use proptest::prelude::*;

fn param(spec: BasisSpec, nu: usize) -> Parametrization {
    Parametrization::new(spec.build(1.0).expect("basis"), nu)
}

const BASES: [BasisSpec; 4] = [
    BasisSpec::Fourier { harmonics: 2 },
    BasisSpec::Legendre { degree: 4 },
    BasisSpec::PiecewiseConstant { segments: 4 },
    BasisSpec::PiecewiseLinear { segments: 4 },
];

fn tight() -> IntegratorOptions {
    IntegratorOptions {
        rtol: 1e-14,
        atol: 1e-14,
        ..IntegratorOptions::default()
    }
}

/// Largest |a − b| / max(1, |b|) entry by entry.
fn rel(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs() / y.abs().max(1.0))
        .fold(0.0, f64::max)
}

/// K and J by quadrature and by DOP853 at 1e-14 at `lambda`: the largest
/// relative differences.
fn compare<M: ControlAffine>(m: &M, p: &Parametrization, q0: &[f64], lambda: &[f64]) -> (f64, f64) {
    let quad = EndpointMap::new(m, p, q0, IntegratorOptions::default())
        .expect("map")
        .with_method(EndpointMethod::Quadrature)
        .expect("a cascade");
    let dop = EndpointMap::new(m, p, q0, tight()).expect("map");
    let (kq, jq) = quad.eval_jacobian(lambda).expect("quadrature");
    let (kd, jd) = dop.eval_jacobian(lambda).expect("integrator");
    assert_eq!(quad.eval(lambda).expect("value"), kq);
    (rel(&kq, &kd), rel(jq.as_slice(), jd.as_slice()))
}

#[test]
fn detection_finds_single_level_cascades_only() {
    let src = build("src-manipulator", &[]).expect("model");
    let c = detect_cascade(&src).expect("SRC (27) is a cascade");
    assert_eq!(c.integrators, vec![(0, 0), (1, 1)]);
    assert_eq!(c.quadratures, vec![2]);
    assert_eq!(c.active, vec![1]);
    let drift = build("src-manipulator", &[("p3".into(), 0.2)]).expect("model");
    assert_eq!(detect_cascade(&drift).map(|c| c.quadratures), Some(vec![2]));
    let u = detect_cascade(&Unicycle).expect("the unicycle is a cascade");
    assert_eq!((u.integrators, u.quadratures), (vec![(2, 1)], vec![0, 1]));
    assert!(detect_cascade(&Brockett).is_some());
    // Two levels (θ depends on the steering angle, x on θ): not handled.
    assert!(detect_cascade(&KinematicCar::default()).is_none());
    assert!(detect_cascade(&ChainedForm).is_none());
    // Form (29) reads both integrators; form (30) has p3 as drift on γ only.
    assert!(detect_cascade(&build("src-manipulator-29", &[]).expect("model")).is_some());
    for name in [
        "chaplygin-sphere",
        "chaplygin-top",
        "chaplygin-sphere-2rotors",
    ] {
        let m = build(name, &[]).expect("model");
        assert!(detect_cascade(&m).is_none(), "{name}");
        let p = param(BasisSpec::Fourier { harmonics: 1 }, m.nu());
        let q0 = vec![0.0; m.nx()];
        let map = EndpointMap::new(&m, &p, &q0, IntegratorOptions::default()).expect("map");
        // Quaternion states: the map cannot be built, whatever q0.
        let auto = EndpointMap::new(&m, &p, &q0, IntegratorOptions::default())
            .expect("map")
            .with_method(EndpointMethod::Auto)
            .expect("auto falls back");
        assert_eq!(auto.method(), EndpointMethod::Integrator);
        assert!(
            map.with_method(EndpointMethod::Quadrature).is_err(),
            "{name}"
        );
    }
}

/// The converged controls of T01–T12 (integrator path).
fn solutions() -> Vec<(nonholonomic_models::registry::BuiltinTask, Vec<f64>)> {
    let opts = PlannerOptions {
        endpoint: EndpointMethod::Integrator,
        ..PlannerOptions::default()
    };
    src_tasks()
        .into_iter()
        .map(|bt| {
            let m = build(&bt.model, &bt.params).expect("model");
            let r = plan(&m, &bt.task, &param(BASES[0], 2), &opts).expect("valid");
            assert_eq!(r.status, PlanStatus::Converged, "{}", bt.task.name);
            (bt, r.lambda)
        })
        .collect()
}

#[test]
fn quadrature_matches_the_integrator_at_the_task_solutions() {
    for (bt, lambda) in solutions() {
        let m = build(&bt.model, &bt.params).expect("model");
        let (ek, ej) = compare(&m, &param(BASES[0], 2), &bt.task.start, &lambda);
        assert!(
            ek < 1e-13 && ej < 1e-12,
            "{}: K {ek:.1e}, J {ej:.1e}",
            bt.task.name
        );
    }
}

#[test]
fn jacobian_and_hessians_match_finite_differences() {
    let m = build("src-manipulator", &[("p3".into(), 0.2)]).expect("model");
    let q0 = [0.3, 1.2, -0.4];
    for spec in BASES {
        let p = param(spec, 2);
        let lambda: Vec<f64> = (0..p.n_params())
            .map(|k| 0.7 * ((k as f64) * 1.3).sin())
            .collect();
        let map = EndpointMap::new(&m, &p, &q0, IntegratorOptions::default())
            .expect("map")
            .with_method(EndpointMethod::Quadrature)
            .expect("cascade");
        let (_, j) = map.eval_jacobian(&lambda).expect("jacobian");
        let fd = map.jacobian_fd(&lambda, 1e-6).expect("fd");
        assert!(rel(j.as_slice(), fd.as_slice()) < 1e-8, "{spec:?}");
        let so = map.eval_second_order(&lambda).expect("second order");
        assert!(rel(so.jacobian.as_slice(), j.as_slice()) < 1e-15);
        // Hessian of K₃ by central differences of J.
        let h = 1e-5;
        let mut l = lambda.clone();
        for a in 0..p.n_params() {
            l[a] = lambda[a] + h;
            let (_, jp) = map.eval_jacobian(&l).expect("jacobian");
            l[a] = lambda[a] - h;
            let (_, jm) = map.eval_jacobian(&l).expect("jacobian");
            l[a] = lambda[a];
            for c in 0..p.n_params() {
                let want = (jp[(2, c)] - jm[(2, c)]) / (2.0 * h);
                let got = so.hessians[2][(a, c)];
                assert!(
                    (got - want).abs() < 1e-7 * want.abs().max(1.0),
                    "{spec:?} H[{a},{c}]: {got} vs {want}"
                );
            }
        }
        // …and against the integrator's second-order sensitivities.
        let dop = EndpointMap::new(&m, &p, &q0, tight()).expect("map");
        let sd = dop.eval_second_order(&lambda).expect("second order");
        assert!(
            rel(so.hessians[2].as_slice(), sd.hessians[2].as_slice()) < 1e-10,
            "{spec:?}"
        );
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(24))]
    #[test]
    fn quadrature_matches_the_integrator_at_random_controls(
        basis in 0usize..4,
        p3 in prop_oneof![Just(0.0), -0.5..0.5f64],
        seed in proptest::collection::vec(-2.0..2.0f64, 10),
        q0 in proptest::collection::vec(-3.0..3.0f64, 3),
    ) {
        let m = build("src-manipulator", &[("p3".into(), p3)]).expect("model");
        let p = param(BASES[basis], 2);
        let lambda: Vec<f64> = (0..p.n_params()).map(|k| seed[k % 10] * (1.0 + 0.1 * (k / 10) as f64)).collect();
        let (ek, ej) = compare(&m, &p, &q0, &lambda);
        // The reference's own error at rtol 1e-14 reaches ~1e-13 in K and
        // ~1e-12 in J (Legendre controls gave 1.6e-13 and 1.1e-12: the
        // regression file's cases).
        prop_assert!(ek < 1e-12 && ej < 5e-12, "{:?}: K {:.1e}, J {:.1e}", BASES[basis], ek, ej);
    }

    #[test]
    fn unicycle_quadrature_matches_the_integrator(
        seed in proptest::collection::vec(-2.0..2.0f64, 10),
    ) {
        let p = param(BASES[0], 2);
        let (ek, ej) = compare(&Unicycle, &p, &[0.1, -0.2, 0.3], &seed);
        prop_assert!(ek < 1e-13 && ej < 1e-12, "K {:.1e}, J {:.1e}", ek, ej);
    }
}

#[test]
fn plans_by_quadrature_equal_plans_by_integration() {
    for refine in [false, true] {
        for (i, bt) in src_tasks().into_iter().enumerate() {
            let m = build(&bt.model, &bt.params).expect("model");
            let p = param(BASES[0], 2);
            let run = |endpoint| {
                let opts = PlannerOptions {
                    endpoint,
                    refine_energy: refine,
                    ..PlannerOptions::default()
                };
                plan(&m, &bt.task, &p, &opts).expect("valid")
            };
            let (a, b) = (run(EndpointMethod::Integrator), run(EndpointMethod::Auto));
            let name = &bt.task.name;
            assert_eq!(a.status, b.status, "{name} refine {refine}");
            // The integrator path integrates its first iterates loosely
            // (inexact Newton), the quadrature is exact at every iterate: it
            // never needs more iterations (one fewer on T02, T03), and its
            // pseudoinverse plan is another point of the goal manifold
            // nearby. The minimum-energy plan is the same point.
            assert!(
                b.iterations <= a.iterations,
                "{name}: {} vs {}",
                b.iterations,
                a.iterations
            );
            let dl = rel(&b.lambda, &a.lambda);
            if refine {
                assert!(dl < 1e-8, "{name} Δλ {dl:.1e}");
                let de = (b.control_energy - a.control_energy).abs() / a.control_energy;
                assert!(
                    de < 1e-9,
                    "{name} energy {} vs {}",
                    b.control_energy,
                    a.control_energy
                );
            } else {
                assert!(dl < 1e-3, "{name} Δλ {dl:.1e}");
            }
            let _ = i;
            assert!(b.endpoint_error <= 1e-10);
        }
    }
}

#[test]
fn a_wrong_quadrature_is_never_reported_converged() {
    // A huge-amplitude control: the a-priori rule is sized from |u| at its
    // nodes, so it still agrees with DOP853 …
    let m = build("src-manipulator", &[]).expect("model");
    let p = param(BASES[0], 2);
    let q0 = [0.0, 1.0, 0.0];
    let lambda: Vec<f64> = (0..10).map(|k| 40.0 * ((k as f64) * 0.7).cos()).collect();
    let (ek, _) = compare(&m, &p, &q0, &lambda);
    assert!(ek < 1e-12, "K {ek:.1e}");
    // … and a plan to that end point, started there, is verified by the
    // integrator (the iterate is not marked verified by the quadrature).
    let goal = EndpointMap::new(&m, &p, &q0, tight())
        .expect("map")
        .eval(&lambda)
        .expect("goal");
    let task = nonholonomic::plan::Task {
        name: "huge".into(),
        start: q0.to_vec(),
        goal,
        horizon: 1.0,
    };
    let opts = PlannerOptions {
        guess: nonholonomic::plan::InitialGuess::Given(lambda.clone()),
        ..PlannerOptions::default()
    };
    let r = plan(&m, &task, &p, &opts).expect("valid");
    assert_eq!(r.status, PlanStatus::Converged, "{}", r.message);
    let v = r.verification.expect("verified");
    assert!(v.rtol <= 1e-12);
    // The quadrature's own end point, against the verification's (the
    // reported end point is the verification's).
    assert!(v.discrepancy.is_some_and(|d| d <= opts.tol), "{v:?}");
    let check = EndpointMap::new(&m, &p, &q0, tight())
        .expect("map")
        .eval(&r.lambda)
        .expect("k");
    assert!(rel(&check, &task.goal) < 1e-10);
}

/// Calibration (not a check): K by the a-priori rule against a much finer
/// rule and DOP853 at 1e-14, and the smallest single panel reaching 2e-15.
#[test]
#[ignore]
fn calibration() {
    use nonholonomic::sim::cascade::{Order, QuadratureRule, RuleSize, cascade_endpoint};
    for (bt, lambda) in solutions() {
        let m = build(&bt.model, &bt.params).expect("model");
        let p = param(BASES[0], 2);
        let c = detect_cascade(&m).expect("cascade");
        let base = QuadratureRule::new(&p, QuadratureRule::size_for(&p, 0.0));
        let umax = base.max_input(&lambda, 2);
        let size = QuadratureRule::size_for(&p, umax);
        let k = |size: RuleSize| {
            cascade_endpoint(
                &m,
                &c,
                &p,
                &QuadratureRule::new(&p, size),
                &lambda,
                &bt.task.start,
                Order::Value,
            )
            .expect("k")
            .state
        };
        let fine = k(RuleSize {
            panels: 8,
            nodes: 64,
        });
        let smallest = (8..=96)
            .find(|&nodes| rel(&k(RuleSize { panels: 1, nodes }), &fine) < 2e-15)
            .unwrap_or(0);
        let d = nonholonomic::sim::endpoint(&m, &p, &lambda, &bt.task.start, &tight()).expect("d");
        eprintln!(
            "{}: |u| {umax:.1} phase {:.1} rule {size:?}: vs fine {:.1e}, 8 nodes fewer {:.1e}, DOP853 1e-14 vs fine {:.1e}; smallest single panel {smallest}",
            bt.task.name,
            std::f64::consts::PI * 5.0 + umax,
            rel(&k(size), &fine),
            rel(
                &k(RuleSize {
                    nodes: size.nodes - 8,
                    ..size
                }),
                &fine
            ),
            rel(&d, &fine),
        );
    }
}

/// Timing of the pieces (not a check).
#[test]
#[ignore]
fn timing() {
    let (bt, lambda) = solutions().remove(0);
    let m = build(&bt.model, &bt.params).expect("model");
    let p = param(BASES[0], 2);
    let quad = EndpointMap::new(&m, &p, &bt.task.start, IntegratorOptions::default())
        .expect("map")
        .with_method(EndpointMethod::Quadrature)
        .expect("a cascade");
    let time = |what: &str, f: &dyn Fn()| {
        let n = 2000;
        let t = std::time::Instant::now();
        for _ in 0..n {
            f();
        }
        eprintln!(
            "{what}: {:.2} µs",
            t.elapsed().as_secs_f64() / n as f64 * 1e6
        );
    };
    time("quadrature K", &|| {
        quad.eval(&lambda).expect("k");
    });
    time("quadrature K+J", &|| {
        quad.eval_jacobian(&lambda).expect("k");
    });
    time("quadrature K+J+H", &|| {
        quad.eval_second_order(&lambda).expect("k");
    });
    for r in [1e-12, 1e-14] {
        let o = IntegratorOptions {
            rtol: r,
            atol: r,
            ..IntegratorOptions::default()
        };
        time(&format!("DOP853 K at {r:e}"), &|| {
            nonholonomic::sim::endpoint(&m, &p, &lambda, &bt.task.start, &o).expect("k");
        });
        let map = EndpointMap::new(&m, &p, &bt.task.start, o).expect("map");
        time(&format!("DOP853 K+J at {r:e}"), &|| {
            map.eval_jacobian(&lambda).expect("k");
        });
    }
    time("map construction (auto)", &|| {
        let _ = EndpointMap::new(&m, &p, &bt.task.start, IntegratorOptions::default())
            .expect("map")
            .with_method(EndpointMethod::Auto)
            .expect("auto");
    });
    time("plan auto", &|| {
        plan(&m, &bt.task, &p, &PlannerOptions::default()).expect("plan");
    });
    let nv = PlannerOptions {
        verify: false,
        ..PlannerOptions::default()
    };
    time("plan auto, no verification", &|| {
        plan(&m, &bt.task, &p, &nv).expect("plan");
    });
}

#[test]
fn second_order_quadrature_with_two_active_integrators() {
    // Brockett: z' = x u₂ − y u₁ reads both integrators.
    let p = param(BASES[0], 2);
    let q0 = [0.2, -0.1, 0.3];
    let lambda: Vec<f64> = (0..10).map(|k| 0.9 * ((k as f64) * 0.77).sin()).collect();
    let quad = EndpointMap::new(&Brockett, &p, &q0, IntegratorOptions::default())
        .expect("map")
        .with_method(EndpointMethod::Quadrature)
        .expect("cascade");
    let so = quad.eval_second_order(&lambda).expect("second order");
    let (k, j) = quad.eval_jacobian(&lambda).expect("jacobian");
    assert!(rel(&so.state, &k) < 1e-15 && rel(so.jacobian.as_slice(), j.as_slice()) < 1e-15);
    let sd = EndpointMap::new(&Brockett, &p, &q0, tight())
        .expect("map")
        .eval_second_order(&lambda)
        .expect("second order");
    assert!(rel(so.jacobian.as_slice(), sd.jacobian.as_slice()) < 1e-12);
    for i in 0..3 {
        assert!(
            rel(so.hessians[i].as_slice(), sd.hessians[i].as_slice()) < 1e-10,
            "H{i}"
        );
    }
}

/// The constrained planner's samples by quadrature (the rule with the
/// sample times as panel edges) equal the integrator's states, sensitivities
/// and second-order sensitivities there, for every basis, with sample times
/// on and between the breakpoints, clustered and repeated.
#[test]
fn quadrature_samples_match_the_integrator() {
    use nonholonomic::sim::cascade::Order;
    let m = build("src-manipulator", &[("p3".into(), 0.2)]).expect("model");
    let q0 = [0.3, 1.2, -0.4];
    let mut times: Vec<f64> = (0..=20).map(|k| k as f64 / 20.0).collect();
    times.extend([0.3701, 0.3702, 0.3702, 0.2500001, 0.999]);
    times.sort_by(f64::total_cmp);
    for spec in BASES {
        let p = param(spec, 2);
        let lambda: Vec<f64> = (0..p.n_params())
            .map(|k| 1.3 * ((k as f64) * 0.7 + 0.2).sin())
            .collect();
        let map = EndpointMap::new(&m, &p, &q0, IntegratorOptions::default())
            .expect("map")
            .with_method(EndpointMethod::Quadrature)
            .expect("cascade");
        let flows = map
            .quadrature_flows_at(&lambda, &times, Order::Hessian)
            .expect("a quadrature map")
            .expect("flows");
        assert_eq!(flows.len(), times.len() + 1, "{spec:?}");
        let sens = nonholonomic::sim::sensitivities_at(&m, &p, &lambda, &q0, &times, &tight())
            .expect("integrated");
        let second = nonholonomic::sim::second_order_at(&m, &p, &lambda, &q0, &times, &tight())
            .expect("integrated");
        for (k, (f, (q, s))) in flows.iter().zip(&sens).enumerate() {
            assert!(
                rel(&f.state, q) < 1e-12,
                "{spec:?} t = {}: {:?} vs {q:?}",
                times[k],
                f.state
            );
            assert!(
                rel(f.jacobian.as_slice(), s.as_slice()) < 1e-11,
                "{spec:?} t = {}",
                times[k]
            );
            for (h, hd) in f.hessians.iter().zip(&second[k].hessians) {
                assert!(
                    rel(h.as_slice(), hd.as_slice()) < 1e-9,
                    "{spec:?} t = {}",
                    times[k]
                );
            }
        }
        // The end point is the map's.
        let end = flows.last().expect("end");
        let (k_end, j_end) = map.eval_jacobian(&lambda).expect("end point");
        assert!(
            rel(&end.state, &k_end) < 1e-13
                && rel(end.jacobian.as_slice(), j_end.as_slice()) < 1e-12
        );
        // First order and values only (the rule of the end point, the
        // states at the times from its node values): the integrator's too,
        // and the same states in both.
        let first = map
            .quadrature_flows_at(&lambda, &times, Order::Jacobian)
            .expect("a quadrature map")
            .expect("flows");
        let values = map
            .quadrature_flows_at(&lambda, &times, Order::Value)
            .expect("a quadrature map")
            .expect("flows");
        assert_eq!(first.len(), times.len() + 1, "{spec:?}");
        for (k, (f, (q, s))) in first.iter().zip(&sens).enumerate() {
            let t = times[k];
            assert!(
                rel(&f.state, q) < 1e-12,
                "{spec:?} t = {t}: {:?} vs {q:?}",
                f.state
            );
            assert!(
                rel(f.jacobian.as_slice(), s.as_slice()) < 1e-11,
                "{spec:?} t = {t}"
            );
        }
        for (a, b) in values.iter().zip(&first) {
            assert!(rel(&a.state, &b.state) < 1e-15);
        }
        // Second order at times inside the panels (the planner asks the
        // Hessians at panel edges, `QuadratureRule::with_edges`; the stops'
        // own node-by-node sums are checked here).
        use nonholonomic::sim::cascade::{QuadratureRule, RuleSize, Stops, cascade_flows_at};
        let cascade = detect_cascade(&m).expect("a cascade");
        let rule = QuadratureRule::new(
            &p,
            RuleSize {
                panels: 2,
                nodes: 48,
            },
        );
        let stops = Stops::new(&p, &rule, &times, None);
        let inside = cascade_flows_at(
            &m,
            &cascade,
            &p,
            &rule,
            &stops,
            &lambda,
            &q0,
            Order::Hessian,
        )
        .expect("flows");
        for (k, (f, s2)) in inside.iter().zip(&second).take(times.len()).enumerate() {
            let t = times[k];
            assert!(rel(&f.state, &s2.state) < 1e-12, "{spec:?} t = {t}");
            assert!(
                rel(f.jacobian.as_slice(), s2.jacobian.as_slice()) < 1e-11,
                "{spec:?} t = {t}"
            );
            for (h, hd) in f.hessians.iter().zip(&s2.hessians) {
                assert!(rel(h.as_slice(), hd.as_slice()) < 1e-9, "{spec:?} t = {t}");
            }
        }
        // The stops without weights (their panels' terms summed through
        // Legendre coefficients): the same states and J, and the same
        // second-order sums (weighted on the fly); the map's screen path too.
        let shaped = Stops::shapes(&p, &rule, &times);
        for order in [Order::Value, Order::Jacobian, Order::Hessian] {
            let by_shapes = cascade_flows_at(&m, &cascade, &p, &rule, &shaped, &lambda, &q0, order)
                .expect("flows");
            let by_weights = cascade_flows_at(&m, &cascade, &p, &rule, &stops, &lambda, &q0, order)
                .expect("flows");
            assert_eq!(by_shapes.len(), times.len() + 1);
            for (k, (a, b)) in by_shapes.iter().zip(&by_weights).enumerate() {
                let t = times[k.min(times.len() - 1)];
                assert!(
                    rel(&a.state, &b.state) < 1e-14,
                    "{spec:?} {order:?} t = {t}"
                );
                assert!(
                    rel(a.jacobian.as_slice(), b.jacobian.as_slice()) < 1e-13,
                    "{spec:?} {order:?} t = {t}"
                );
                for (h, hb) in a.hessians.iter().zip(&b.hessians) {
                    assert!(rel(h.as_slice(), hb.as_slice()) < 1e-13, "{spec:?} t = {t}");
                }
            }
        }
        let screened = map
            .quadrature_states_at(&lambda, &times)
            .expect("a quadrature map")
            .expect("states");
        for (q, f) in screened.iter().zip(&values) {
            assert!(rel(q, &f.state) < 1e-14, "{spec:?}");
        }
        let end = first.last().expect("end");
        assert!(
            rel(&end.state, &k_end) < 1e-15
                && rel(end.jacobian.as_slice(), j_end.as_slice()) < 1e-15
        );
        // One pass with ∇²q only at some times (the constrained SQP's
        // linearization with the curvature of its active samples), twice
        // with other flagged times (the second pass reuses the first's
        // stops where their panels are the same): J everywhere and ∇²q
        // where flagged, the integrator's; no Hessians elsewhere; the end
        // point with its Hessian.
        for flagged in [[3usize, 9, 17], [3, 10, 17]] {
            let mask: Vec<bool> = (0..times.len()).map(|k| flagged.contains(&k)).collect();
            let masked = map
                .quadrature_flows_with_hessians_at(&lambda, &times, &mask)
                .expect("a quadrature map")
                .expect("flows");
            assert_eq!(masked.len(), times.len() + 1, "{spec:?}");
            for (k, f) in masked.iter().take(times.len()).enumerate() {
                let t = times[k];
                assert!(rel(&f.state, &sens[k].0) < 1e-12, "{spec:?} t = {t}");
                assert!(
                    rel(f.jacobian.as_slice(), sens[k].1.as_slice()) < 1e-11,
                    "{spec:?} t = {t}"
                );
                if mask[k] {
                    assert_eq!(f.hessians.len(), q0.len(), "{spec:?} t = {t}");
                    for (h, hd) in f.hessians.iter().zip(&second[k].hessians) {
                        assert!(rel(h.as_slice(), hd.as_slice()) < 1e-9, "{spec:?} t = {t}");
                    }
                } else {
                    assert!(f.hessians.is_empty(), "{spec:?} t = {t}");
                }
            }
            let end = masked.last().expect("end");
            let full_end = flows.last().expect("end");
            assert!(rel(&end.state, &k_end) < 1e-13, "{spec:?}");
            assert_eq!(end.hessians.len(), q0.len(), "{spec:?}");
            for (h, hf) in end.hessians.iter().zip(&full_end.hessians) {
                assert!(rel(h.as_slice(), hf.as_slice()) < 1e-12, "{spec:?}");
            }
        }
    }
}
