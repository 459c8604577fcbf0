//! The SRC manipulator against the reference values of the design note
//! (src-manipulator.md §1 and §5), and its invariants.

use std::f64::consts::{FRAC_PI_2, PI};

use nonholonomic::param::{BasisSpec, Parametrization};
use nonholonomic::plan::EndpointMap;
use nonholonomic::sim::{self, IntegratorOptions};
use nonholonomic::system::Evaluator;
use nonholonomic_models::{SrcForm, SrcManipulator, SrcParams};

fn src(p3: f64, form: SrcForm) -> SrcManipulator {
    SrcManipulator::new(
        SrcParams {
            p3,
            ..SrcParams::default()
        },
        form,
    )
}

fn fourier(nh: usize, t: f64) -> Parametrization {
    Parametrization::new(
        BasisSpec::Fourier { harmonics: nh }
            .build(t)
            .expect("basis"),
        2,
    )
}

const LAMBDA_A: [f64; 10] = [0.3, 0.2, -0.1, 0.05, 0.0, -0.4, 0.0, 0.25, 0.1, -0.2];
const LAMBDA_B: [f64; 10] = [-1.0, 0.5, 0.5, -0.3, 0.2, 1.2, -0.6, 0.1, 0.4, 0.0];

fn close(a: &[f64], b: &[f64], tol: f64) {
    for (i, (x, y)) in a.iter().zip(b).enumerate() {
        assert!(
            (x - y).abs() <= tol,
            "entry {i}: {x} vs {y} (|diff| = {:e})",
            (x - y).abs()
        );
    }
}

#[test]
fn coefficients_match_the_design_note() {
    let c = SrcParams::default().coefficients();
    assert!((c.a - 18.9).abs() < 1e-14);
    assert!((c.b - 0.726_630_095_238_095).abs() < 1e-14);
    assert!((c.c - 0.113_747_666_666_667).abs() < 1e-14);
    assert!((c.d - 0.213_247_833_333_333).abs() < 1e-14);
    let m = src(1.0, SrcForm::Relative);
    let cases = [
        (
            0.0,
            [0.678_024_283_730, -0.858_970_948_984, -0.221_710_889_671],
        ),
        (
            FRAC_PI_2,
            [0.953_854_646_996, -0.801_598_233_425, -0.108_498_740_435],
        ),
        (
            PI,
            [1.608_021_854_395, -0.665_531_454_286, 0.159_998_442_516],
        ),
    ];
    for (theta2, want) in cases {
        let (a, b, cc) = m.abc(theta2);
        close(&[a, b, cc], &want, 1e-12);
    }
}

#[test]
fn reference_end_points() {
    let p = fourier(2, 1.0);
    let opts = IntegratorOptions::default();
    // (p3, q0, λ, K(λ))
    type Case<'a> = (f64, [f64; 3], &'a [f64; 10], [f64; 3]);
    let cases: [Case; 4] = [
        (
            0.0,
            [0.0, FRAC_PI_2, 0.0],
            &LAMBDA_A,
            [0.3, 1.170_796_326_794_897, -0.187_872_662_215_814],
        ),
        (
            0.2,
            [0.0, FRAC_PI_2, 0.0],
            &LAMBDA_A,
            [0.3, 1.170_796_326_794_897, -0.009_987_921_535_891],
        ),
        (
            0.5,
            [1.0, 1.0, 1.0],
            &LAMBDA_B,
            [0.0, 2.2, 2.159_809_057_265_528],
        ),
        (
            -0.3,
            [0.0, 2.6, 0.2],
            &LAMBDA_B,
            [-1.0, 3.8, 0.570_213_121_103_682],
        ),
    ];
    for (p3, q0, lambda, want) in cases {
        let k =
            sim::endpoint(&src(p3, SrcForm::Relative), &p, lambda, &q0, &opts).expect("integrates");
        close(&k, &want, 1e-12);
    }
}

#[test]
fn reference_jacobian_row_and_galerkin_gramian() {
    let m = src(0.0, SrcForm::Relative);
    let p = fourier(2, 1.0);
    let map = EndpointMap::new(&m, &p, &[0.0, FRAC_PI_2, 0.0], IntegratorOptions::default())
        .expect("map");
    let (_, j) = map.eval_jacobian(&LAMBDA_A).expect("jacobian");
    let want = [
        -0.814_999_869_692_88,
        0.008_928_496_315_17,
        0.000_330_511_914_18,
        0.001_987_701_803_33,
        -0.000_614_327_667_65,
        -0.154_957_622_698_90,
        0.006_006_907_952_46,
        0.002_570_102_144_21,
        0.002_592_636_428_77,
        0.000_260_438_005_52,
    ];
    let row: Vec<f64> = (0..10).map(|k| j[(2, k)]).collect();
    close(&row, &want, 1e-12);
    // The design note labels this row "Galerkin Gramian JJᵀ", but its values
    // are those of the function-space Gramian M of eq. (7): the (3,3) entry of
    // JJᵀ is |J₃|² = 0.688370286 (its own J row gives that), while M₃₃ =
    // 0.688394922 is the limit of JJᵀ as the basis grows (next test).
    let gram = map.gramian(&LAMBDA_A).expect("gramian");
    let row: Vec<f64> = (0..3).map(|k| gram[(2, k)]).collect();
    close(
        &row,
        &[
            -0.814_999_869_692_881,
            -0.154_957_622_698_901,
            0.688_394_922_270_683,
        ],
        1e-12,
    );
    let jjt = &j * j.transpose();
    let j3_sq: f64 = want.iter().map(|v| v * v).sum();
    assert!((jjt[(2, 2)] - j3_sq).abs() < 1e-12);
    assert!(
        (jjt[(2, 0)] - gram[(2, 0)]).abs() < 1e-12 && (jjt[(2, 1)] - gram[(2, 1)]).abs() < 1e-12
    );
}

#[test]
fn galerkin_gramian_converges_to_the_function_space_gramian() {
    // With an orthonormal basis, J Jᵀ is the Gramian M of eq. (7) projected on
    // the span; the gap shrinks as the basis grows.
    let m = src(0.2, SrcForm::Relative);
    let q0 = [0.0, FRAC_PI_2, 0.0];
    let coarse = fourier(2, 1.0);
    let map = EndpointMap::new(&m, &coarse, &q0, IntegratorOptions::default()).expect("map");
    let gram = map.gramian(&LAMBDA_A).expect("gramian");
    let mut gaps = Vec::new();
    for nh in [2usize, 8, 32] {
        let fine = fourier(nh, 1.0);
        // The same control, embedded in the larger basis (the first harmonics).
        let mut lambda = vec![0.0; 2 * (2 * nh + 1)];
        for i in 0..2 {
            lambda[i * (2 * nh + 1)..i * (2 * nh + 1) + 5]
                .copy_from_slice(&LAMBDA_A[i * 5..i * 5 + 5]);
        }
        let map = EndpointMap::new(&m, &fine, &q0, IntegratorOptions::default()).expect("map");
        let (_, j) = map.eval_jacobian(&lambda).expect("jacobian");
        gaps.push((&j * j.transpose() - &gram).norm() / gram.norm());
    }
    assert!(gaps[0] > gaps[1] && gaps[1] > gaps[2], "{gaps:?}");
    assert!(gaps[2] < 1e-3, "{gaps:?}");
}

#[test]
fn angular_momentum_is_conserved_along_trajectories() {
    for p3 in [0.0, 0.2, -0.3] {
        let m = src(p3, SrcForm::Relative);
        let p = fourier(2, 1.0);
        let traj = sim::simulate(
            &m,
            &p,
            &LAMBDA_B,
            &[0.0, 2.6, 0.2],
            50,
            &IntegratorOptions::default(),
        )
        .expect("integrates");
        let ev = Evaluator::new(&m);
        let mut qdot = [0.0; 3];
        for (q, u) in traj.q.iter().zip(&traj.u) {
            ev.velocity(q, u, &mut qdot, None);
            let l = m.angular_momentum(q, &qdot);
            assert!((l - p3).abs() <= 1e-10, "p3 = {p3}: momentum {l}");
        }
    }
}

#[test]
fn the_three_forms_describe_the_same_motion() {
    // (27) → (29): ϕ = φ + θ₁, ψ = ϕ + θ₂; (29) → (30): α = ψ − ϕ, β = ψ + ϕ,
    // γ = Iφ + Bϕ + Cψ. Velocities must correspond at random points.
    let mut seed = 12345u64;
    let mut rnd = || {
        seed = seed
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1_442_695_040_888_963_407);
        (seed >> 11) as f64 / (1u64 << 53) as f64 * 6.0 - 3.0
    };
    for _ in 0..200 {
        let p3 = rnd() * 0.2;
        let (m27, m29, m30) = (
            src(p3, SrcForm::Relative),
            src(p3, SrcForm::Absolute),
            src(p3, SrcForm::Reduced),
        );
        let c = m27.coefficients();
        let q = [rnd(), rnd(), rnd()];
        let s = [rnd(), rnd()];
        let mut v27 = [0.0; 3];
        Evaluator::new(&m27).velocity(&q, &s, &mut v27, None);
        let q29 = [q[2] + q[0], q[2] + q[0] + q[1], q[2]];
        let w = [v27[2] + v27[0], v27[2] + v27[0] + v27[1]];
        let mut v29 = [0.0; 3];
        Evaluator::new(&m29).velocity(&q29, &w, &mut v29, None);
        assert!(
            (v29[2] - v27[2]).abs() < 1e-13,
            "(29) phi' {} vs {}",
            v29[2],
            v27[2]
        );
        let q30 = [
            q29[1] - q29[0],
            q29[1] + q29[0],
            c.i * q29[2] + c.b * q29[0] + c.c * q29[1],
        ];
        let u = [w[1] - w[0], w[1] + w[0]];
        let mut v30 = [0.0; 3];
        Evaluator::new(&m30).velocity(&q30, &u, &mut v30, None);
        let gamma_dot = c.i * v29[2] + c.b * w[0] + c.c * w[1];
        assert!(
            (v30[2] - gamma_dot).abs() < 1e-12,
            "(30) gamma' {} vs {gamma_dot}",
            v30[2]
        );
    }
}

#[test]
fn state_jacobian_by_ad_matches_finite_differences() {
    for form in [SrcForm::Relative, SrcForm::Absolute, SrcForm::Reduced] {
        let m = src(0.3, form);
        let (q, u) = ([0.4, 1.1, -0.7], [0.8, -1.3]);
        let mut a = [0.0; 9];
        Evaluator::new(&m).velocity_jacobian(&q, &u, &mut a);
        let fd = nonholonomic::system::velocity_jacobian_fd(&m, &q, &u, 1e-6);
        close(&a, &fd, 1e-8);
    }
}
