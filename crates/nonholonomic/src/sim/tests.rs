use super::*;
use crate::param::BasisSpec;
use crate::system::{ControlAffine, Scalar};

/// q' = A q + B u with A = [[0, 1], [-1, 0]] (a rotation), B = [0, 1]ᵀ: the
/// flow and Gramian have closed forms.
struct Oscillator;
impl ControlAffine for Oscillator {
    fn nx(&self) -> usize {
        2
    }
    fn nu(&self) -> usize {
        1
    }
    fn fields<S: Scalar>(&self, q: &[S], f: &mut [S], g: &mut [S]) {
        f[0] = q[1];
        f[1] = -q[0];
        g[0] = S::from(0.0);
        g[1] = S::from(1.0);
    }
}

fn param(spec: BasisSpec, t: f64) -> Parametrization {
    Parametrization::new(spec.build(t).expect("basis"), 1)
}

#[test]
fn free_flow_is_a_rotation() {
    let p = param(BasisSpec::Fourier { harmonics: 1 }, 2.0);
    let q = endpoint(
        &Oscillator,
        &p,
        &[0.0; 3],
        &[1.0, 0.0],
        &IntegratorOptions::default(),
    )
    .expect("flow");
    assert!(
        (q[0] - 2f64.cos()).abs() < 1e-11 && (q[1] + 2f64.sin()).abs() < 1e-11,
        "{q:?}"
    );
}

#[test]
fn gramian_matches_closed_form() {
    // Φ(T,t) B = (sin(T−t), cos(T−t)); M = ∫₀ᵀ [[s², sc], [sc, c²]] dt.
    let t_end = 1.3;
    let p = param(BasisSpec::Fourier { harmonics: 1 }, t_end);
    let f = flow(
        &Oscillator,
        &p,
        &[0.0; 3],
        &[0.2, 0.1],
        Mode::Gramian,
        &IntegratorOptions::default(),
    )
    .expect("flow");
    let m = f.gramian.expect("gramian");
    let m00 = t_end / 2.0 - (2.0 * t_end).sin() / 4.0;
    let m01 = t_end.sin().powi(2) / 2.0;
    let m11 = t_end / 2.0 + (2.0 * t_end).sin() / 4.0;
    assert!((m[(0, 0)] - m00).abs() < 1e-11);
    assert!((m[(0, 1)] - m01).abs() < 1e-11 && (m[(1, 0)] - m01).abs() < 1e-11);
    assert!((m[(1, 1)] - m11).abs() < 1e-11);
}

#[test]
fn piecewise_constant_control_is_integrated_exactly_across_breakpoints() {
    // With u constant per segment the linear system has a closed form; here
    // check against a composition of exact segment flows instead.
    let t_end = 1.0;
    let p = param(BasisSpec::PiecewiseConstant { segments: 4 }, t_end);
    let lambda = [1.0, -2.0, 0.5, 3.0];
    let q = endpoint(
        &Oscillator,
        &p,
        &lambda,
        &[0.0, 0.0],
        &IntegratorOptions::default(),
    )
    .expect("flow");
    let mut x = [0.0_f64, 0.0];
    let h: f64 = 0.25;
    for l in lambda {
        let u = l / h.sqrt();
        // Exact flow of x' = y, y' = −x + u over h: shift by the equilibrium (u, 0).
        let (c, s) = (h.cos(), h.sin());
        let (a, b) = (x[0] - u, x[1]);
        x = [u + a * c + b * s, -a * s + b * c];
    }
    assert!(
        (q[0] - x[0]).abs() < 1e-11 && (q[1] - x[1]).abs() < 1e-11,
        "{q:?} vs {x:?}"
    );
}

#[test]
fn sensitivity_equals_finite_differences() {
    let p = param(BasisSpec::Legendre { degree: 3 }, 1.0);
    let lambda = [0.3, -0.2, 0.4, 0.1];
    let opts = IntegratorOptions::default();
    let f = flow(
        &Oscillator,
        &p,
        &lambda,
        &[0.5, -0.1],
        Mode::Sensitivity,
        &opts,
    )
    .expect("flow");
    let j = f.jacobian.expect("jacobian");
    for k in 0..4 {
        let mut lp = lambda;
        let mut lm = lambda;
        lp[k] += 1e-5;
        lm[k] -= 1e-5;
        let qp = endpoint(&Oscillator, &p, &lp, &[0.5, -0.1], &opts).expect("flow");
        let qm = endpoint(&Oscillator, &p, &lm, &[0.5, -0.1], &opts).expect("flow");
        for i in 0..2 {
            let fd = (qp[i] - qm[i]) / 2e-5;
            assert!(
                (j[(i, k)] - fd).abs() < 1e-8,
                "J[{i},{k}] = {} vs {fd}",
                j[(i, k)]
            );
        }
    }
}

#[test]
fn bad_dimensions_are_errors() {
    let p = param(BasisSpec::Fourier { harmonics: 1 }, 1.0);
    let opts = IntegratorOptions::default();
    assert!(matches!(
        endpoint(&Oscillator, &p, &[0.0; 3], &[0.0], &opts),
        Err(Error::Dimension { .. })
    ));
    assert!(matches!(
        endpoint(&Oscillator, &p, &[0.0; 2], &[0.0, 0.0], &opts),
        Err(Error::Dimension { .. })
    ));
    assert!(matches!(
        endpoint(&Oscillator, &p, &[f64::NAN, 0.0, 0.0], &[0.0, 0.0], &opts),
        Err(Error::NonFinite { .. })
    ));
}
