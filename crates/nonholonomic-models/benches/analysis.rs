//! Lie brackets of degree 1–5 and one Gramian evaluation on the SRC model.
//!
//! `cargo bench -p nonholonomic-models --bench analysis`

use criterion::{Criterion, black_box, criterion_group, criterion_main};
use nonholonomic::analysis::{AnalysisOptions, Field, analyze, eval_field};
use nonholonomic::param::{BasisSpec, Parametrization};
use nonholonomic::plan::EndpointMap;
use nonholonomic::sim::IntegratorOptions;
use nonholonomic_models::{SrcForm, SrcManipulator, SrcParams};

fn brackets(c: &mut Criterion) {
    let m = SrcManipulator::new(
        SrcParams {
            p3: 0.2,
            ..SrcParams::default()
        },
        SrcForm::Relative,
    );
    let q = [0.3, 1.1, -0.4];
    let mut field = Field::Input(1);
    for degree in 1..=5 {
        let f = field.clone();
        c.bench_function(&format!("bracket/degree{degree}"), |b| {
            b.iter(|| eval_field(black_box(&m), &f, black_box(&q)).expect("eval"))
        });
        field = Field::bracket(
            if degree % 2 == 1 {
                Field::Input(0)
            } else {
                Field::Drift
            },
            field,
        );
    }
    c.bench_function("analyze/depth4", |b| {
        b.iter(|| {
            analyze(black_box(&m), black_box(&q), &AnalysisOptions::default()).expect("analysis")
        })
    });
}

fn gramian(c: &mut Criterion) {
    let m = SrcManipulator::new(SrcParams::default(), SrcForm::Relative);
    let p = Parametrization::new(
        BasisSpec::Fourier { harmonics: 2 }
            .build(1.0)
            .expect("basis"),
        2,
    );
    let map = EndpointMap::new(
        &m,
        &p,
        &[0.0, std::f64::consts::FRAC_PI_2, 0.0],
        IntegratorOptions::default(),
    )
    .expect("map");
    let lambda = [0.3, 2.2, -0.1, 0.05, 0.0, -0.4, 0.0, 2.25, 0.1, -0.2];
    c.bench_function("gramian/eq7", |b| {
        b.iter(|| map.gramian(black_box(&lambda)).expect("gramian"))
    });
}

criterion_group!(benches, brackets, gramian);
criterion_main!(benches);
