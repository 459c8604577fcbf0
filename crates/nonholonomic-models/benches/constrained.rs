//! Issue 13: the cost of plans that respect limits against the same plans
//! without them. SRC task T02 (its unconstrained plans swing θ2 past 2.8)
//! with θ2 ∈ [0.3, 2.8] and |s₁|, |s₂| ≤ 5.5, and the unicycle from (0, 0, 0)
//! to (2, 0, 0) around the disc (x − 1)² + (y − 0.05)² ≥ 0.3²; each with the
//! pseudoinverse planner (`pinv`) and the minimum-energy planner (`refine`),
//! plus the dense constraint check alone.
//!
//! `cargo bench -p nonholonomic-models --bench constrained`

use std::sync::Arc;

use criterion::{Criterion, black_box, criterion_group, criterion_main};
use nonholonomic::param::{BasisSpec, Parametrization};
use nonholonomic::plan::{
    Bound, Constraints, PathLimit, PlannerOptions, Task, constraints::check, plan_with_constraints,
};
use nonholonomic::sim::IntegratorOptions;
use nonholonomic_models::file_model::StateExpression;
use nonholonomic_models::registry::{build, src_tasks};

fn bound(name: &str, index: usize, lo: f64, hi: f64) -> Bound {
    Bound {
        name: name.into(),
        index,
        lower: Some(lo),
        upper: Some(hi),
    }
}

/// T02 with θ2 ∈ [0.3, 2.8] and |s_j| ≤ 5.5.
fn src_limits() -> Constraints {
    Constraints {
        state_bounds: vec![bound("theta2", 1, 0.3, 2.8)],
        input_bounds: vec![bound("s1", 0, -5.5, 5.5), bound("s2", 1, -5.5, 5.5)],
        ..Constraints::default()
    }
}

fn bench_case<M: nonholonomic::system::ControlAffine>(
    c: &mut Criterion,
    label: &str,
    m: &M,
    task: &Task,
    p: &Parametrization,
    limits: &Constraints,
) {
    let mut group = c.benchmark_group(format!("constrained/{label}"));
    for refine in [false, true] {
        let opts = PlannerOptions {
            refine_energy: refine,
            ..PlannerOptions::default()
        };
        let kind = if refine { "refine" } else { "pinv" };
        let none = Constraints::default();
        group.bench_function(format!("{kind}-free"), |b| {
            b.iter(|| plan_with_constraints(black_box(m), task, p, &opts, &none).expect("plans"))
        });
        group.bench_function(format!("{kind}-limits"), |b| {
            b.iter(|| {
                let r = plan_with_constraints(black_box(m), task, p, &opts, limits).expect("plans");
                assert!(r.status.is_success(), "{}", r.message);
                r
            })
        });
    }
    let r = plan_with_constraints(m, task, p, &PlannerOptions::default(), limits).expect("plans");
    group.bench_function("dense-check", |b| {
        b.iter(|| {
            check(
                m,
                p,
                black_box(&r.lambda),
                &task.start,
                limits,
                &IntegratorOptions::default(),
            )
        })
    });
    group.finish();
}

fn constrained(c: &mut Criterion) {
    let bt = src_tasks()
        .into_iter()
        .find(|t| t.task.name == "T02")
        .expect("T02");
    let m = build(&bt.model, &bt.params).expect("model");
    let p = Parametrization::new(
        BasisSpec::Fourier { harmonics: 2 }
            .build(1.0)
            .expect("basis"),
        2,
    );
    bench_case(c, "T02", &m, &bt.task, &p, &src_limits());

    let unicycle = build("unicycle", &[]).expect("unicycle");
    let task = Task {
        name: "around-a-disc".into(),
        start: vec![0.0, 0.0, 0.0],
        goal: vec![2.0, 0.0, 0.0],
        horizon: 1.0,
    };
    let p3 = Parametrization::new(
        BasisSpec::Fourier { harmonics: 3 }
            .build(1.0)
            .expect("basis"),
        2,
    );
    let names: Vec<String> = ["x", "y", "theta"].iter().map(|s| s.to_string()).collect();
    let text = "(x - 1)^2 + (y - 0.05)^2 - 0.3^2";
    let disc = Constraints {
        path: vec![PathLimit {
            name: "disc".into(),
            text: text.into(),
            h: Arc::new(StateExpression::new(text, &names, &[]).expect("parses")),
        }],
        ..Constraints::default()
    };
    bench_case(c, "unicycle-disc", &unicycle, &task, &p3, &disc);
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(20);
    targets = constrained
}
criterion_main!(benches);
