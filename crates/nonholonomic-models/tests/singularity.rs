//! Configuration singularities of the SRC manipulator: Proposition 4 and
//! Corollary 2 of seed 001, numerically.

use nonholonomic::analysis::{SingularityOptions, configuration_singularity};
use nonholonomic::param::{BasisSpec, Parametrization};
use nonholonomic_models::{SingularFamily, SrcForm, SrcManipulator, SrcParams};

fn src(p3: f64) -> SrcManipulator {
    SrcManipulator::new(
        SrcParams {
            p3,
            ..SrcParams::default()
        },
        SrcForm::Relative,
    )
}

fn fourier() -> Parametrization {
    Parametrization::new(
        BasisSpec::Fourier { harmonics: 2 }
            .build(1.0)
            .expect("basis"),
        2,
    )
}

#[test]
fn corollary_2_controls_are_singular_with_singular_extremals() {
    let p = fourier();
    let opts = SingularityOptions::default();
    let cases = [
        (SingularFamily::Case1, 1.1),
        (SingularFamily::Case1, 2.5),
        (SingularFamily::Case2, 0.0),
        (SingularFamily::Case2, std::f64::consts::PI),
    ];
    for p3 in [0.0, 0.2, -0.3] {
        let m = src(p3);
        for (family, th20) in cases {
            let lambda = m.singular_control(family, &p).expect("form 27");
            let r = configuration_singularity(&m, &p, &lambda, &[0.3, th20, -0.2], &opts)
                .expect("report");
            assert!(
                r.singular && r.ratio <= 1e-12,
                "p3 = {p3}, {family:?}, θ20 = {th20}: ratio {:e}",
                r.ratio
            );
            let x = r.extremal.expect("extremal");
            assert!(x.max_p_g < 1e-9, "{family:?}: pᵀG = {:e}", x.max_p_g);
            assert!(
                x.hamiltonian_variation < 1e-9,
                "{family:?}: H varies by {:e}",
                x.hamiltonian_variation
            );
            assert!(
                x.adjoint_consistency < 1e-9,
                "{family:?}: {:e}",
                x.adjoint_consistency
            );
            assert_eq!(r.gramian_singular_values.len(), 3);
        }
    }
    // u = 0 is singular for p3 = 0 (the manipulator stays put).
    let m = src(0.0);
    let zero = m
        .singular_control(SingularFamily::Zero, &p)
        .expect("form 27");
    let r = configuration_singularity(&m, &p, &zero, &[0.0, 1.0, 0.0], &opts).expect("report");
    assert!(r.singular);
}

#[test]
fn generic_controls_are_regular_and_near_singular_ones_scale_like_eps_squared() {
    let p = fourier();
    let opts = SingularityOptions::default();
    let lambda_a = [0.3, 0.2, -0.1, 0.05, 0.0, -0.4, 0.0, 0.25, 0.1, -0.2];
    for p3 in [0.0, 0.2] {
        let r = configuration_singularity(
            &src(p3),
            &p,
            &lambda_a,
            &[0.0, std::f64::consts::FRAC_PI_2, 0.0],
            &opts,
        )
        .expect("report");
        assert!(
            !r.singular && r.ratio > 1e-9,
            "p3 = {p3}: ratio {:e}",
            r.ratio
        );
        assert!(r.adjoint_final.is_none());
    }
    // λ_min(M) ∝ ε² near the case-1 singular control.
    let m = src(0.2);
    let base = m
        .singular_control(SingularFamily::Case1, &p)
        .expect("form 27");
    let v = [0.0, 0.3, -0.2, 0.5, 0.1, 0.2, 0.4, -0.1, 0.3, 0.2];
    let ratio_at = |eps: f64| {
        let l: Vec<f64> = base.iter().zip(&v).map(|(b, d)| b + eps * d).collect();
        configuration_singularity(&m, &p, &l, &[0.0, 1.2, 0.0], &opts)
            .expect("report")
            .ratio
    };
    let (r1, r2) = (ratio_at(1e-2), ratio_at(1e-3));
    let slope = (r1 / r2).log10();
    assert!(
        (slope - 2.0).abs() < 0.1,
        "λ_min ratio scales like ε^{slope}"
    );
}
