//! The corrected transformations (37)–(48) of seed 001 bring the SRC
//! manipulator into the normal forms (31)–(34): eq. (18) residuals at random
//! points of each region, Corollary 1 against the compositions, no fold
//! across S, and Proposition 1 on a singular extremal.

use std::f64::consts::{FRAC_PI_2, PI};

use nonholonomic::analysis::{
    Composed, FeedbackTransform, SingularityOptions, configuration_singularity,
    equivalence_residual, jacobian,
};
use nonholonomic::param::{BasisSpec, Parametrization};
use nonholonomic::sim::{IntegratorOptions, hamiltonian, simulate};
use nonholonomic::system::ControlAffine;
use nonholonomic_models::src_normal_forms::{
    AbsoluteToReduced, Branch, NormalFormSystem, ReducedToRegular, ReducedToSingular,
    RelativeToAbsolute, RelativeToRegular, RelativeToSingular,
};
use nonholonomic_models::{SingularFamily, SrcForm, SrcManipulator, SrcParams};

fn src(p3: f64, form: SrcForm) -> SrcManipulator {
    SrcManipulator::new(
        SrcParams {
            p3,
            ..SrcParams::default()
        },
        form,
    )
}

/// Deterministic uniform samples in [lo, hi).
struct Lcg(u64);
impl Lcg {
    fn next(&mut self, lo: f64, hi: f64) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1_442_695_040_888_963_407);
        lo + (hi - lo) * ((self.0 >> 11) as f64 / (1u64 << 53) as f64)
    }
}

fn map<T: FeedbackTransform>(t: &T, q: &[f64]) -> Vec<f64> {
    let mut z = vec![0.0; 3];
    t.state_map(q, &mut z);
    z
}

/// Max eq. (18) residual over `points` (form-(27) coordinates) for the chains
/// from (27), (29) and (30) and the direct map from (27).
fn max_residual<TR: FeedbackTransform + Copy, TD: FeedbackTransform>(
    p3: f64,
    to_reduced: &TR,
    direct: &TD,
    target: &NormalFormSystem,
    points: &[[f64; 3]],
) -> f64 {
    let (m27, m29, m30) = (
        src(p3, SrcForm::Relative),
        src(p3, SrcForm::Absolute),
        src(p3, SrcForm::Reduced),
    );
    let t37 = RelativeToAbsolute(m27);
    let t39 = AbsoluteToReduced(m27);
    let mut worst = 0.0_f64;
    for q in points {
        let q29 = map(&t37, q);
        let q30 = map(&t39, &q29);
        let r = [
            equivalence_residual(&m27, target, &Composed(t37, Composed(t39, *to_reduced)), q),
            equivalence_residual(&m29, target, &Composed(t39, *to_reduced), &q29),
            equivalence_residual(&m30, target, to_reduced, &q30),
            equivalence_residual(&m27, target, direct, q),
            // The intermediate steps (27) → (29) → (30) themselves.
            equivalence_residual(&m27, &m29, &t37, q),
            equivalence_residual(&m29, &m30, &t39, &q29),
        ];
        for x in r {
            worst = worst.max(x.expect("valid point").max());
        }
    }
    worst
}

#[test]
fn normal_forms_hold_on_their_regions_to_1e_12() {
    let mut rng = Lcg(2018);
    let n = 1000;
    for p3 in [0.0, 0.2, -0.3] {
        let m = src(p3, SrcForm::Relative);
        let (regular, singular) = if p3 == 0.0 { (33, 34) } else { (31, 32) };
        // Item 1: off S.
        let pts: Vec<[f64; 3]> = (0..n)
            .map(|k| {
                let th2 = if k % 2 == 0 {
                    rng.next(0.05, PI - 0.05)
                } else {
                    rng.next(PI + 0.05, 2.0 * PI - 0.05)
                };
                [rng.next(-PI, PI), th2, rng.next(-PI, PI)]
            })
            .collect();
        let target = NormalFormSystem::by_number(regular).expect("form");
        let r = max_residual(
            p3,
            &ReducedToRegular(m),
            &RelativeToRegular(m),
            &target,
            &pts,
        );
        eprintln!("p3 = {p3}, ({regular}): max residual {r:e}");
        assert!(r <= 1e-12, "p3 = {p3}, ({regular}): residual {r:e}");
        // Item 2: around θ2 = 0 and θ2 = π, S itself included.
        for (branch, lo, hi, centre) in [
            (Branch::Zero, -FRAC_PI_2, FRAC_PI_2, 0.0),
            (Branch::Pi, FRAC_PI_2, 1.5 * PI, PI),
        ] {
            let mut pts: Vec<[f64; 3]> = (0..n)
                .map(|_| {
                    [
                        rng.next(-PI, PI),
                        rng.next(lo + 0.05, hi - 0.05),
                        rng.next(-PI, PI),
                    ]
                })
                .collect();
            pts.push([0.3, centre, -0.2]);
            pts.push([0.3, centre + 1e-9, -0.2]);
            let target = NormalFormSystem::by_number(singular).expect("form");
            let r = max_residual(
                p3,
                &ReducedToSingular(m, branch),
                &RelativeToSingular(m, branch),
                &target,
                &pts,
            );
            eprintln!("p3 = {p3}, ({singular}) {branch:?}: max residual {r:e}");
            assert!(
                r <= 1e-12,
                "p3 = {p3}, ({singular}) {branch:?}: residual {r:e}"
            );
        }
    }
}

fn assert_same_transform<A: FeedbackTransform, B: FeedbackTransform>(a: &A, b: &B, q: &[f64]) {
    let (za, zb) = (map(a, q), map(b, q));
    let (mut aa, mut ba, mut ab, mut bb) = ([0.0; 2], [0.0; 4], [0.0; 2], [0.0; 4]);
    a.feedback(q, &mut aa, &mut ba);
    b.feedback(q, &mut ab, &mut bb);
    for (x, y) in za
        .iter()
        .chain(&aa)
        .chain(&ba)
        .zip(zb.iter().chain(&ab).chain(&bb))
    {
        assert!(
            (x - y).abs() <= 1e-13 * (1.0 + y.abs()),
            "{x} vs {y} at {q:?}"
        );
    }
}

#[test]
fn corollary_1_direct_maps_equal_the_compositions() {
    let mut rng = Lcg(45);
    for p3 in [0.0, 0.2] {
        let m = src(p3, SrcForm::Relative);
        fn chain<T: FeedbackTransform>(m: SrcManipulator, last: T) -> impl FeedbackTransform {
            Composed(RelativeToAbsolute(m), Composed(AbsoluteToReduced(m), last))
        }
        for _ in 0..200 {
            let q = [
                rng.next(-PI, PI),
                rng.next(0.05, PI - 0.05),
                rng.next(-PI, PI),
            ];
            assert_same_transform(&RelativeToRegular(m), &chain(m, ReducedToRegular(m)), &q);
            let q0 = [q[0], rng.next(-1.5, 1.5), q[2]];
            let s0 = ReducedToSingular(m, Branch::Zero);
            assert_same_transform(&RelativeToSingular(m, Branch::Zero), &chain(m, s0), &q0);
            let qpi = [q[0], rng.next(FRAC_PI_2 + 0.05, 1.5 * PI - 0.05), q[2]];
            let spi = ReducedToSingular(m, Branch::Pi);
            assert_same_transform(&RelativeToSingular(m, Branch::Pi), &chain(m, spi), &qpi);
        }
    }
}

#[test]
fn the_corrected_maps_do_not_fold_across_s() {
    let m = src(0.2, SrcForm::Relative);
    for (branch, centre) in [(Branch::Zero, 0.0), (Branch::Pi, PI)] {
        let t = RelativeToSingular(m, branch);
        let d = jacobian(&t, &[0.3, centre, -0.2]);
        let det = d[0] * (d[4] * d[8] - d[5] * d[7]) - d[1] * (d[3] * d[8] - d[5] * d[6])
            + d[2] * (d[3] * d[7] - d[4] * d[6]);
        assert!(det.abs() > 1e-3, "{branch:?}: det DΦ = {det} on S");
        // z1 changes sign across S (a local diffeomorphism, not a fold) …
        let below = map(&t, &[0.3, centre - 1e-3, -0.2])[0];
        let above = map(&t, &[0.3, centre + 1e-3, -0.2])[0];
        assert!(below * above < 0.0, "{branch:?}: z1 = {below}, {above}");
    }
    // … while the printed z1 = (1 − cos θ2)^½ takes the same value on both sides: a fold.
    let printed = |th2: f64| (1.0 - th2.cos()).sqrt();
    assert_eq!(printed(1e-3), printed(-1e-3));
}

#[test]
fn proposition_1_maps_a_singular_extremal_to_one_of_the_normal_form() {
    // The case-1 singular extremal of (27) (p3 = 0.2, θ20 = 1.1, off S) mapped by
    // (45)–(46) is a singular extremal of (31): p̃ᵀ G̃ = 0 along it, with
    // p̃ᵀ = pᵀ DΦ⁻¹, and the mapped control ṽ = α' + β' s is the normal form's
    // singular control v = 0 (z(t) = (z10, z20, t + z30)).
    let m = src(0.2, SrcForm::Relative);
    let p = Parametrization::new(
        BasisSpec::Fourier { harmonics: 2 }
            .build(1.0)
            .expect("basis"),
        2,
    );
    let lambda = m
        .singular_control(SingularFamily::Case1, &p)
        .expect("form 27");
    let q0 = [0.3, 1.1, -0.2];
    let rep = configuration_singularity(&m, &p, &lambda, &q0, &SingularityOptions::default())
        .expect("report");
    let p0 = rep.adjoint_initial.expect("singular");
    let times: Vec<f64> = (0..=20).map(|k| k as f64 / 20.0).collect();
    let opts = IntegratorOptions::default();
    let path = hamiltonian(&m, &p, &lambda, &q0, &p0, &times, &opts).expect("extremal");
    let traj = simulate(&m, &p, &lambda, &q0, 20, &opts).expect("trajectory");
    let t = RelativeToRegular(m);
    let nf = NormalFormSystem::by_number(31).expect("form");
    let z0 = map(&t, &q0);
    for (k, (q, pq)) in path.iter().enumerate() {
        let d = nalgebra::Matrix3::from_row_slice(&jacobian(&t, q));
        let dinv = d.try_inverse().expect("local diffeomorphism");
        let pt = dinv.transpose() * nalgebra::Vector3::from_column_slice(pq);
        let z = map(&t, q);
        let (mut f, mut g) = ([0.0; 3], [0.0; 6]);
        nf.fields(&z, &mut f, &mut g);
        for j in 0..2 {
            let pg: f64 = (0..3).map(|i| pt[i] * g[i * 2 + j]).sum();
            assert!(
                pg.abs() < 1e-10 * pt.norm(),
                "t = {}: p̃ᵀg{} = {pg:e}",
                times[k],
                j + 1
            );
        }
        let (mut a, mut b) = ([0.0; 2], [0.0; 4]);
        t.feedback(q, &mut a, &mut b);
        let s = &traj.u[k];
        let v = [
            a[0] + b[0] * s[0] + b[1] * s[1],
            a[1] + b[2] * s[0] + b[3] * s[1],
        ];
        assert!(v[0].abs() < 1e-12 && v[1].abs() < 1e-12, "ṽ = {v:?}");
        assert!(
            (z[0] - z0[0]).abs() < 1e-10 && (z[1] - z0[1]).abs() < 1e-10,
            "z = {z:?}"
        );
        assert!(
            (z[2] - z0[2] - times[k]).abs() < 1e-9,
            "z3 = {} at t = {}",
            z[2],
            times[k]
        );
    }
}
