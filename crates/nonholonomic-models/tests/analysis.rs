//! Lie brackets, growth vectors and Theorem 1's classification against closed
//! forms (design note src-manipulator.md §2) and Lie-algebra identities.

use nonholonomic::analysis::{AnalysisOptions, Field, NormalForm, analyze, eval_field};
use nonholonomic::system::{ControlAffine, Scalar};
use nonholonomic_models::registry::build;
use nonholonomic_models::{SrcForm, SrcManipulator, SrcParams};

fn g(j: usize) -> Field {
    Field::Input(j)
}

fn br(a: Field, b: Field) -> Field {
    Field::bracket(a, b)
}

fn close(a: &[f64], b: &[f64], tol: f64) {
    for (i, (x, y)) in a.iter().zip(b).enumerate() {
        assert!(
            (x - y).abs() <= tol * (1.0 + y.abs()),
            "entry {i}: {x} vs {y}"
        );
    }
}

fn src(p3: f64, form: SrcForm) -> SrcManipulator {
    SrcManipulator::new(
        SrcParams {
            p3,
            ..SrcParams::default()
        },
        form,
    )
}

#[test]
fn unicycle_and_brockett_brackets_have_their_closed_forms() {
    let uni = build("unicycle", &[]).expect("model");
    for th in [0.0, 0.4, -2.0] {
        let v = eval_field(&uni, &br(g(0), g(1)), &[0.3, -0.2, th]).expect("eval");
        close(&v, &[th.sin(), -th.cos(), 0.0], 1e-15);
    }
    let a = analyze(&uni, &[0.0, 0.0, 0.5], &AnalysisOptions::default()).expect("analysis");
    assert_eq!(a.growth_vector, vec![2, 3]);
    assert!(a.bracket_generating && a.accessible);
    let bro = build("brockett", &[]).expect("model");
    let v = eval_field(&bro, &br(g(0), g(1)), &[0.7, -1.1, 3.0]).expect("eval");
    close(&v, &[0.0, 0.0, 2.0], 1e-15);
    // Degree-3 brackets vanish for Brockett's integrator (step-2 nilpotent).
    for b in [br(g(0), br(g(0), g(1))), br(g(1), br(g(0), g(1)))] {
        close(
            &eval_field(&bro, &b, &[0.7, -1.1, 3.0]).expect("eval"),
            &[0.0; 3],
            1e-15,
        );
    }
}

#[test]
fn chained_form_and_car_grow_to_full_rank() {
    let ch = build("chained-form", &[]).expect("model");
    let a = analyze(&ch, &[0.1, 0.2, 0.3, 0.4], &AnalysisOptions::default()).expect("analysis");
    assert_eq!(a.growth_vector, vec![2, 3, 4]);
    let car = build("kinematic-car", &[]).expect("model");
    let a = analyze(&car, &[0.0, 0.0, 0.3, 0.2], &AnalysisOptions::default()).expect("analysis");
    assert_eq!(a.growth_vector, vec![2, 3, 4]);
    assert!(a.bracket_generating);
    assert!(a.singular_sets.is_none() && a.normal_form.is_none());
}

#[test]
fn src_brackets_match_the_design_note() {
    for p3 in [0.0, 0.2, -0.3] {
        let m = src(p3, SrcForm::Relative);
        let c = m.coefficients();
        for th2 in [0.3_f64, 1.0, 2.271, 3.0, -1.2] {
            let q = [0.4, th2, -0.7];
            let (f_, _, _) = m.fgh(th2);
            let f2 = f_ * f_;
            let a_prime = 2.0 * p3 * c.d * th2.sin() / f2;
            let b_prime = 2.0 * c.d * c.i * th2.sin() / f2;
            let g12 = eval_field(&m, &br(g(0), g(1)), &q).expect("eval");
            // g1 = (1, 0, b), g2 = (0, 1, c), b and c functions of θ2 only:
            // [g1, g2] = Dg2·g1 − Dg1·g2 = (0, 0, c'·0 − b'·1) = (0, 0, −b').
            close(&g12, &[0.0, 0.0, -b_prime], 1e-13);
            close(
                &eval_field(&m, &br(g(0), br(g(0), g(1))), &q).expect("eval"),
                &[0.0; 3],
                1e-13,
            );
            close(
                &eval_field(&m, &br(Field::Drift, g(0)), &q).expect("eval"),
                &[0.0; 3],
                1e-13,
            );
            close(
                &eval_field(&m, &br(Field::Drift, g(1)), &q).expect("eval"),
                &[0.0, 0.0, -a_prime],
                1e-13,
            );
            let s = nonholonomic::analysis::singular_sets(&m, &q, 1e-10)
                .expect("ok")
                .expect("3 × 2");
            assert!(
                (s.det_s + b_prime).abs() < 1e-13,
                "det(g1, g2, [g1, g2]) = {} vs −b' = {}",
                s.det_s,
                -b_prime
            );
            assert!((s.det_e - m.abc(th2).0).abs() < 1e-13, "det(f, g1, g2) = a");
        }
        // Form (29): the drift commutes with both input fields.
        let m29 = src(p3, SrcForm::Absolute);
        for b in [br(Field::Drift, g(0)), br(Field::Drift, g(1))] {
            close(
                &eval_field(&m29, &b, &[0.2, 1.3, 0.5]).expect("eval"),
                &[0.0; 3],
                1e-13,
            );
        }
    }
}

#[test]
fn src_growth_vectors_and_normal_forms_of_theorem_1() {
    let opts = AnalysisOptions::default();
    let cases = [
        (0.2, 1.0, vec![2, 3], NormalForm::N31),
        (0.2, 0.0, vec![2, 2, 3], NormalForm::N32),
        (0.2, std::f64::consts::PI, vec![2, 2, 3], NormalForm::N32),
        (0.0, 1.0, vec![2, 3], NormalForm::N33),
        (0.0, 0.0, vec![2, 2, 3], NormalForm::N34),
        (0.0, std::f64::consts::PI, vec![2, 2, 3], NormalForm::N34),
    ];
    for (p3, th2, growth, nf) in cases {
        let m = src(p3, SrcForm::Relative);
        let a = analyze(&m, &[0.3, th2, -0.4], &opts).expect("analysis");
        assert_eq!(a.growth_vector, growth, "p3 = {p3}, θ2 = {th2}");
        assert!(a.bracket_generating && a.accessible);
        assert_eq!(a.normal_form, Some(nf), "p3 = {p3}, θ2 = {th2}");
        let s = a.singular_sets.expect("3 × 2");
        assert_eq!(s.in_e, p3 == 0.0);
        assert_eq!(s.in_s, th2.sin().abs() < 1e-12);
    }
    // On S the third direction is [g2, [g1, g2]]: det −0.0408 at θ2 = 0, +0.229 at π.
    let m = src(0.0, SrcForm::Relative);
    for (th2, want) in [(0.0, -0.0408), (std::f64::consts::PI, 0.229)] {
        let q = [0.0, th2, 0.0];
        let v = |f: Field| eval_field(&m, &f, &q).expect("eval");
        let (g1, g2, h) = (v(g(0)), v(g(1)), v(br(g(1), br(g(0), g(1)))));
        let det = g1[0] * (g2[1] * h[2] - g2[2] * h[1]) - g1[1] * (g2[0] * h[2] - g2[2] * h[0])
            + g1[2] * (g2[0] * h[1] - g2[1] * h[0]);
        assert!((det - want).abs() < 1e-3, "θ2 = {th2}: {det}");
    }
}

#[test]
fn a_depth_three_bracket_agrees_with_finite_differences() {
    // [g1, [g1, g2]] on the car = D[g1,g2]·g1 − Dg1·[g1,g2], with the inner
    // bracket's Jacobian by central differences.
    let car = build("kinematic-car", &[]).expect("model");
    let q = [0.1, -0.2, 0.7, 0.3];
    let inner = br(g(0), g(1));
    let ad = eval_field(&car, &br(g(0), inner.clone()), &q).expect("eval");
    let g1 = eval_field(&car, &g(0), &q).expect("eval");
    let b = eval_field(&car, &inner, &q).expect("eval");
    let h = 1e-6;
    let dir = |f: &Field, v: &[f64]| -> Vec<f64> {
        let qp: Vec<f64> = q.iter().zip(v).map(|(a, d)| a + h * d).collect();
        let qm: Vec<f64> = q.iter().zip(v).map(|(a, d)| a - h * d).collect();
        let (p, m) = (
            eval_field(&car, f, &qp).expect("eval"),
            eval_field(&car, f, &qm).expect("eval"),
        );
        p.iter().zip(&m).map(|(a, b)| (a - b) / (2.0 * h)).collect()
    };
    let fd: Vec<f64> = dir(&inner, &g1)
        .iter()
        .zip(dir(&g(0), &b))
        .map(|(a, b)| a - b)
        .collect();
    close(&ad, &fd, 1e-7);
}

#[test]
fn bad_analysis_input_is_an_error() {
    let m = src(0.0, SrcForm::Relative);
    assert!(analyze(&m, &[0.0, 1.0], &AnalysisOptions::default()).is_err());
    assert!(analyze(&m, &[0.0, f64::NAN, 0.0], &AnalysisOptions::default()).is_err());
    let zero = AnalysisOptions {
        depth: 0,
        ..AnalysisOptions::default()
    };
    assert!(analyze(&m, &[0.0, 1.0, 0.0], &zero).is_err());
    assert!(eval_field(&m, &br(g(0), g(5)), &[0.0; 3]).is_err());
    let deep = (0..7).fold(g(1), |acc, _| br(g(0), acc));
    assert!(eval_field(&m, &deep, &[0.0; 3]).is_err());
}

/// Random smooth fields on ℝ³ with three inputs, g₃ = φ·g₂ (φ = sin q₀ + q₁²),
/// for the Lie-algebra identities.
struct Random {
    c: [f64; 12],
}

impl ControlAffine for Random {
    fn nx(&self) -> usize {
        3
    }
    fn nu(&self) -> usize {
        3
    }
    fn fields<S: Scalar>(&self, q: &[S], f: &mut [S], g: &mut [S]) {
        let c = &self.c;
        f[0] = (q[1] * c[0]).sin() + q[2] * c[1];
        f[1] = q[0] * q[2] * c[2];
        f[2] = (q[0] * c[3]).cos() * c[4];
        let g1 = [
            (q[2] * c[5]).cos(),
            q[0] * c[6] + q[1] * q[1] * c[7],
            S::from(1.0),
        ];
        let g2 = [
            q[1] * c[8],
            (q[0] * c[9]).sin(),
            q[0] * q[1] * c[10] + c[11],
        ];
        let phi = q[0].sin() + q[1] * q[1];
        for i in 0..3 {
            g[i * 3] = g1[i];
            g[i * 3 + 1] = g2[i];
            g[i * 3 + 2] = g2[i] * phi;
        }
    }
}

proptest::proptest! {
    #[test]
    fn antisymmetry_jacobi_and_leibniz(
        c in proptest::array::uniform12(-1.5f64..1.5),
        q in proptest::array::uniform3(-1.0f64..1.0),
    ) {
        let sys = Random { c };
        let v = |f: Field| eval_field(&sys, &f, &q).expect("eval");
        let (x, y, z) = (Field::Drift, g(0), g(1));
        let tol = 1e-11;
        // [X, Y] = −[Y, X].
        let a = v(br(x.clone(), y.clone()));
        let b = v(br(y.clone(), x.clone()));
        for i in 0..3 { proptest::prop_assert!((a[i] + b[i]).abs() < tol); }
        // Jacobi.
        let j1 = v(br(x.clone(), br(y.clone(), z.clone())));
        let j2 = v(br(y.clone(), br(z.clone(), x.clone())));
        let j3 = v(br(z.clone(), br(x.clone(), y.clone())));
        for i in 0..3 { proptest::prop_assert!((j1[i] + j2[i] + j3[i]).abs() < 1e-10, "Jacobi {i}"); }
        // Leibniz: [X, φY] = φ[X, Y] + (Xφ) Y with φY = g3, Y = g2.
        let phi = q[0].sin() + q[1] * q[1];
        let xv = v(x.clone());
        let x_phi = q[0].cos() * xv[0] + 2.0 * q[1] * xv[1];
        let lhs = v(br(x.clone(), g(2)));
        let xy = v(br(x, z.clone()));
        let yv = v(z);
        for i in 0..3 {
            let rhs = phi * xy[i] + x_phi * yv[i];
            proptest::prop_assert!((lhs[i] - rhs).abs() < 1e-11 * (1.0 + rhs.abs()), "Leibniz {i}");
        }
    }
}
