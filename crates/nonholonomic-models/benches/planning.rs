//! One planning run per SRC task T01–T12 (Fourier, nh = 2, default options),
//! the minimum-energy plans (`refine/T01..T12`: pseudoinverse plan, then the
//! SQP refinement of issue 12), plus the end-point map with and without its
//! Jacobian and with its second-order sensitivities, and the SRC file model
//! against the compiled one (`model/{compiled,file}/T01..T12`).
//!
//! `cargo bench -p nonholonomic-models --bench planning [-- refine/]`

use criterion::{Criterion, black_box, criterion_group, criterion_main};
use nonholonomic::param::{BasisSpec, Parametrization};
use nonholonomic::plan::{EndpointMap, PlannerOptions, plan};
use nonholonomic::sim::IntegratorOptions;
use nonholonomic_models::registry::{build, src_tasks};

fn planning(c: &mut Criterion) {
    let mut group = c.benchmark_group("plan");
    for bt in src_tasks() {
        let m = build(&bt.model, &bt.params).expect("model");
        let p = Parametrization::new(
            BasisSpec::Fourier { harmonics: 2 }
                .build(1.0)
                .expect("basis"),
            2,
        );
        let opts = PlannerOptions::default();
        group.bench_function(bt.task.name.as_str(), |b| {
            b.iter(|| plan(black_box(&m), black_box(&bt.task), &p, &opts).expect("plans"));
        });
    }
    group.finish();
}

/// Full minimum-energy plans: `plan` with `refine_energy` (SQP, issue 12).
fn refined(c: &mut Criterion) {
    let mut group = c.benchmark_group("refine");
    for bt in src_tasks() {
        let m = build(&bt.model, &bt.params).expect("model");
        let p = Parametrization::new(
            BasisSpec::Fourier { harmonics: 2 }
                .build(1.0)
                .expect("basis"),
            2,
        );
        let opts = PlannerOptions {
            refine_energy: true,
            ..PlannerOptions::default()
        };
        group.bench_function(bt.task.name.as_str(), |b| {
            b.iter(|| plan(black_box(&m), black_box(&bt.task), &p, &opts).expect("plans"));
        });
    }
    group.finish();
}

/// T01–T12 with the compiled SRC model and with
/// `examples/models/src-manipulator.toml` (issue 12's target: the file model
/// within 1.5× of the compiled one; `-- model/`).
fn file_model(c: &mut Criterion) {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../examples/models/src-manipulator.toml"
    );
    let p = Parametrization::new(
        BasisSpec::Fourier { harmonics: 2 }
            .build(1.0)
            .expect("basis"),
        2,
    );
    let opts = PlannerOptions::default();
    let mut group = c.benchmark_group("model");
    for bt in src_tasks() {
        let Ok(file) = build(path, &bt.params) else {
            return;
        };
        let compiled = build(&bt.model, &bt.params).expect("model");
        let name = bt.task.name.as_str();
        group.bench_function(format!("compiled/{name}"), |b| {
            b.iter(|| plan(black_box(&compiled), &bt.task, &p, &opts).expect("plans"))
        });
        group.bench_function(format!("file/{name}"), |b| {
            b.iter(|| plan(black_box(&file), &bt.task, &p, &opts).expect("plans"))
        });
    }
    group.finish();
}

fn endpoint_map(c: &mut Criterion) {
    let bt = &src_tasks()[0];
    let m = build(&bt.model, &bt.params).expect("model");
    let p = Parametrization::new(
        BasisSpec::Fourier { harmonics: 2 }
            .build(1.0)
            .expect("basis"),
        2,
    );
    let map = EndpointMap::new(&m, &p, &bt.task.start, IntegratorOptions::default()).expect("map");
    let lambda = [0.3, 2.2, -0.1, 0.05, 0.0, -0.4, 0.0, 2.25, 0.1, -0.2];
    c.bench_function("endpoint/state", |b| {
        b.iter(|| map.eval(black_box(&lambda)).expect("integrates"))
    });
    c.bench_function("endpoint/jacobian", |b| {
        b.iter(|| map.eval_jacobian(black_box(&lambda)).expect("integrates"))
    });
    c.bench_function("endpoint/second-order", |b| {
        b.iter(|| {
            map.eval_second_order(black_box(&lambda))
                .expect("integrates")
        })
    });
    // The same map by cascade quadrature (issue 12; bench/cascade.md).
    let quad = EndpointMap::new(&m, &p, &bt.task.start, IntegratorOptions::default())
        .expect("map")
        .with_method(nonholonomic::plan::EndpointMethod::Quadrature)
        .expect("SRC (27) is a cascade");
    c.bench_function("endpoint-quadrature/state", |b| {
        b.iter(|| quad.eval(black_box(&lambda)).expect("quadrature"))
    });
    c.bench_function("endpoint-quadrature/jacobian", |b| {
        b.iter(|| quad.eval_jacobian(black_box(&lambda)).expect("quadrature"))
    });
    c.bench_function("endpoint-quadrature/second-order", |b| {
        b.iter(|| {
            quad.eval_second_order(black_box(&lambda))
                .expect("quadrature")
        })
    });
}

criterion_group!(benches, planning, refined, endpoint_map, file_model);
criterion_main!(benches);
