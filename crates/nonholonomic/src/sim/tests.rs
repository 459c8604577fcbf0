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

#[test]
fn gramian_ode_equals_equation_7_by_quadrature() {
    // M = ∫₀ᵀ Φ(T,t) B(t) B(t)ᵀ Φ(T,t)ᵀ dt with Φ(T,t) = Φ(T,0) Φ(t,0)⁻¹, by
    // composite Gauss–Legendre quadrature, against the Lyapunov ODE of Mode::Gramian.
    struct Pendulum;
    impl ControlAffine for Pendulum {
        fn nx(&self) -> usize {
            2
        }
        fn nu(&self) -> usize {
            1
        }
        fn fields<S: Scalar>(&self, q: &[S], f: &mut [S], g: &mut [S]) {
            f[0] = q[1];
            f[1] = -q[0].sin();
            g[0] = S::from(0.0);
            g[1] = q[0].cos() + 2.0;
        }
    }
    let t_end = 1.5;
    let p = param(BasisSpec::Fourier { harmonics: 2 }, t_end);
    let lambda = [0.4, -0.3, 0.2, 0.1, 0.5];
    let q0 = [0.3, -0.2];
    let opts = IntegratorOptions::default();
    let m = flow(&Pendulum, &p, &lambda, &q0, Mode::Gramian, &opts)
        .expect("gramian")
        .gramian
        .expect("gramian");
    let (x, w) = crate::quadrature::gauss_legendre_8();
    let cells = 16;
    let h = t_end / cells as f64;
    let mut times = Vec::new();
    let mut weights = Vec::new();
    for c in 0..cells {
        for (xi, wi) in x.iter().zip(w) {
            times.push((c as f64 + 0.5 * (xi + 1.0)) * h);
            weights.push(0.5 * h * wi);
        }
    }
    times.push(t_end);
    let phis =
        fundamental_matrices(&Pendulum, &p, &lambda, &q0, &times, &opts).expect("fundamental");
    let states = sample(&Pendulum, &p, &lambda, &q0, Mode::State, &times, &opts).expect("states");
    let phi_t = phis.last().expect("Φ(T,0)").clone();
    let mut quad = DMatrix::<f64>::zeros(2, 2);
    for k in 0..weights.len() {
        let b = nalgebra::DVector::from_vec(vec![0.0, states[k][0].cos() + 2.0]);
        let pb = &phi_t * phis[k].clone().try_inverse().expect("invertible") * b;
        quad += &pb * pb.transpose() * weights[k];
    }
    assert!(
        (&quad - &m).abs().max() < 1e-10,
        "quadrature {quad} vs ODE {m}"
    );
}

#[test]
fn sample_times_end_exactly_at_the_horizon() {
    // T·k/k rounds above T for some k (T = 4π, k = 47): the last sample must
    // still be T, not an "outside [0, T]" error.
    let t_end = 4.0 * std::f64::consts::PI;
    assert!(
        t_end * 47.0 / 47.0 > t_end,
        "the rounding this test is about"
    );
    let p = param(BasisSpec::Fourier { harmonics: 1 }, t_end);
    let opts = IntegratorOptions::default();
    let tr = simulate(&Oscillator, &p, &[0.0; 3], &[1.0, 0.0], 47, &opts).expect("simulate");
    assert_eq!(tr.t.last().copied(), Some(t_end));
    let law = |_t: f64, _q: &[f64], u: &mut [f64]| u[0] = 0.0;
    let tr = simulate_law(&Oscillator, &[1.0, 0.0], t_end, law, &[], 47, &opts).expect("law");
    assert_eq!(tr.t.len(), 48);
    assert_eq!(tr.t.last().copied(), Some(t_end));
}

/// A nonlinear system with drift and state-dependent inputs: every term of
/// the second-order sensitivity equation is non-zero.
pub(super) struct Curved;
impl ControlAffine for Curved {
    fn nx(&self) -> usize {
        3
    }
    fn nu(&self) -> usize {
        2
    }
    fn fields<S: Scalar>(&self, q: &[S], f: &mut [S], g: &mut [S]) {
        f[0] = q[1] * S::from(0.3);
        f[1] = -q[0].sin() * S::from(0.5);
        f[2] = q[0] * q[1] * S::from(0.1);
        g[0] = q[2].cos();
        g[1] = S::from(0.0);
        g[2] = S::from(0.2) * q[0];
        g[3] = S::from(1.0);
        g[4] = -q[1];
        g[5] = q[0] * q[0] * S::from(0.5);
    }
}

/// The exact second-order sensitivities agree with central differences of
/// the (exact, first-order) Jacobian, for a smooth and a piecewise basis.
#[test]
fn second_order_sensitivities_match_finite_differences() {
    let opts = IntegratorOptions {
        rtol: 1e-13,
        atol: 1e-13,
        max_steps: 100_000,
    };
    for spec in [
        BasisSpec::Fourier { harmonics: 1 },
        BasisSpec::PiecewiseLinear { segments: 2 },
    ] {
        let p = Parametrization::new(spec.build(1.2).expect("basis"), 2);
        let np = p.n_params();
        let lambda: Vec<f64> = (0..np).map(|k| 0.4 * ((k as f64) * 1.7).sin()).collect();
        let q0 = [0.2, -0.1, 0.3];
        let so = second_order(&Curved, &p, &lambda, &q0, &opts).expect("second order");
        let first = flow(&Curved, &p, &lambda, &q0, Mode::Sensitivity, &opts).expect("flow");
        assert!(
            (&so.jacobian - first.jacobian.as_ref().expect("J")).amax() < 1e-11,
            "{spec:?}: Jacobians differ"
        );
        let h = 1e-4;
        let mut worst = 0.0_f64;
        for c in 0..np {
            let mut lp = lambda.clone();
            let mut lm = lambda.clone();
            lp[c] += h;
            lm[c] -= h;
            let jp = flow(&Curved, &p, &lp, &q0, Mode::Sensitivity, &opts)
                .expect("flow")
                .jacobian
                .expect("J");
            let jm = flow(&Curved, &p, &lm, &q0, Mode::Sensitivity, &opts)
                .expect("flow")
                .jacobian
                .expect("J");
            for i in 0..3 {
                for a in 0..np {
                    let fd = (jp[(i, a)] - jm[(i, a)]) / (2.0 * h);
                    worst = worst.max((so.hessians[i][(a, c)] - fd).abs());
                }
            }
        }
        assert!(
            worst < 1e-7,
            "{spec:?}: Hessian vs finite differences {worst:e}"
        );
        let scale = so.hessians.iter().map(|m| m.amax()).fold(0.0, f64::max);
        assert!(scale > 1e-2, "{spec:?}: the test system must be curved");
        let w = [0.5, -1.0, 2.0];
        let hw = so.contract(&w);
        let direct = &so.hessians[0] * 0.5 - &so.hessians[1] + &so.hessians[2] * 2.0;
        assert!((hw - direct).amax() < 1e-14);
    }
}
