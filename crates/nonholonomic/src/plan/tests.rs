//! Outcomes of the planner on small systems with known behaviour.

use super::*;
use crate::param::{BasisSpec, Parametrization};
use crate::system::{ControlAffine, Scalar};

/// x' = x² u: finite-time blow-up for large controls.
struct Riccati;
impl ControlAffine for Riccati {
    fn nx(&self) -> usize {
        1
    }
    fn nu(&self) -> usize {
        1
    }
    fn fields<S: Scalar>(&self, q: &[S], f: &mut [S], g: &mut [S]) {
        f[0] = S::from(0.0);
        g[0] = q[0] * q[0];
    }
}

/// x' = u, y' = 0: y cannot be steered.
struct HalfControllable;
impl ControlAffine for HalfControllable {
    fn nx(&self) -> usize {
        2
    }
    fn nu(&self) -> usize {
        1
    }
    fn fields<S: Scalar>(&self, _q: &[S], f: &mut [S], g: &mut [S]) {
        f[0] = S::from(0.0);
        f[1] = S::from(0.0);
        g[0] = S::from(1.0);
        g[1] = S::from(0.0);
    }
}

fn task(start: &[f64], goal: &[f64]) -> Task {
    Task {
        name: "t".into(),
        start: start.to_vec(),
        goal: goal.to_vec(),
        horizon: 1.0,
    }
}

/// The plans of `t` with `opts` and with the same options on the
/// integrator.
fn plan_and_integrate<M: ControlAffine>(
    sys: &M,
    t: &Task,
    p: &Parametrization,
    opts: &PlannerOptions,
) -> (PlanReport, PlanReport) {
    let integrated = PlannerOptions {
        endpoint: EndpointMethod::Integrator,
        ..opts.clone()
    };
    (
        plan(sys, t, p, opts).expect("valid"),
        plan(sys, t, p, &integrated).expect("valid"),
    )
}

/// |q(T) − goal| of `lambda` from the task's start by an integration 100×
/// tighter than the default: the independent check of a converged plan.
fn independent_error<M: ControlAffine>(
    sys: &M,
    p: &Parametrization,
    lambda: &[f64],
    t: &Task,
) -> f64 {
    let opts = crate::sim::IntegratorOptions::default().tightened(1e-2);
    let q = crate::sim::endpoint(sys, p, lambda, &t.start, &opts).expect("integrated");
    q.iter()
        .zip(&t.goal)
        .map(|(a, b)| (a - b).powi(2))
        .sum::<f64>()
        .sqrt()
}

fn fourier(nu: usize) -> Parametrization {
    Parametrization::new(
        BasisSpec::Fourier { harmonics: 1 }
            .build(1.0)
            .expect("basis"),
        nu,
    )
}

#[test]
fn a_control_that_blows_up_is_diverged_not_an_error() {
    let opts = PlannerOptions {
        guess: InitialGuess::Given(vec![50.0, 0.0, 0.0]),
        ..PlannerOptions::default()
    };
    let r = plan(&Riccati, &task(&[1.0], &[2.0]), &fourier(1), &opts).expect("valid input");
    assert_eq!(r.status, PlanStatus::Diverged, "{}", r.message);
    assert!(r.message.contains("cannot be integrated"), "{}", r.message);
}

#[test]
fn reachable_riccati_goal_converges() {
    // x(T) = 1/(1/x0 − ∫u): reachable for moderate controls. (The default
    // loop guess would bring x near its blow-up and J does not see the loop.)
    let opts = PlannerOptions {
        guess: InitialGuess::Zero,
        ..PlannerOptions::default()
    };
    let r = plan(&Riccati, &task(&[1.0], &[2.0]), &fourier(1), &opts).expect("valid");
    assert_eq!(r.status, PlanStatus::Converged, "{}", r.message);
    assert!((r.final_state[0] - 2.0).abs() < 1e-10);
}

#[test]
fn an_uncontrollable_direction_is_singular() {
    let r = plan(
        &HalfControllable,
        &task(&[0.0, 0.0], &[1.0, 1.0]),
        &fourier(1),
        &PlannerOptions::default(),
    )
    .expect("valid input");
    assert_eq!(r.status, PlanStatus::Singular, "{}", r.message);
    assert!(r.sigma_min.abs() < 1e-12);
}

#[test]
fn unit_directions_are_deterministic_and_normalized() {
    let a = guess::unit_direction(10, 3);
    let b = guess::unit_direction(10, 3);
    let c = guess::unit_direction(10, 4);
    assert_eq!(a, b);
    assert_ne!(a, c);
    assert!((linalg::norm(&a) - 1.0).abs() < 1e-15);
}

#[test]
fn reports_round_trip_through_json() {
    let opts = PlannerOptions {
        guess: InitialGuess::Zero,
        ..PlannerOptions::default()
    };
    let converged = plan(&Riccati, &task(&[1.0], &[2.0]), &fourier(1), &opts).expect("valid");
    let json = serde_json::to_string(&converged).expect("serializable");
    let back: PlanReport = serde_json::from_str(&json).expect("deserializable");
    assert_eq!(back, converged);
    // A report without an iterate has NaN errors, written as null.
    let opts = PlannerOptions {
        guess: InitialGuess::Given(vec![50.0, 0.0, 0.0]),
        ..PlannerOptions::default()
    };
    let diverged = plan(&Riccati, &task(&[1.0], &[2.0]), &fourier(1), &opts).expect("valid");
    let json = serde_json::to_string(&diverged).expect("serializable");
    let back: PlanReport = serde_json::from_str(&json).expect("deserializable");
    assert!(back.endpoint_error.is_nan() && back.sigma_min.is_nan());
    assert_eq!(serde_json::to_string(&back).expect("serializable"), json);
    let opts_json = serde_json::to_string(&opts).expect("serializable");
    let opts_back: PlannerOptions = serde_json::from_str(&opts_json).expect("deserializable");
    assert_eq!(opts_back, opts);
    let partial: PlannerOptions = serde_json::from_str(r#"{"tol": 1e-8}"#).expect("defaults");
    assert_eq!(partial.tol, 1e-8);
    assert_eq!(partial.max_iter, PlannerOptions::default().max_iter);
}

#[test]
fn status_names_are_the_serialized_ones() {
    for s in [
        PlanStatus::Converged,
        PlanStatus::MaxIterations,
        PlanStatus::Stalled,
        PlanStatus::Singular,
        PlanStatus::Diverged,
        PlanStatus::Approximate,
        PlanStatus::Inaccurate,
    ] {
        let json = serde_json::to_string(&s).expect("serializable");
        assert_eq!(json, format!("\"{}\"", s.as_str()));
        let back: PlanStatus = serde_json::from_str(&json).expect("deserializable");
        assert_eq!(back, s);
    }
}

#[test]
fn failures_keep_their_status_and_message() {
    use failure::IterationFailure;
    let f = IterationFailure::MaxIterations {
        max_iter: 7,
        error: 0.0123,
    };
    assert_eq!(f.status(), PlanStatus::MaxIterations);
    assert_eq!(
        f.to_string(),
        "7 iterations did not reach the goal (error 1.230e-2)"
    );
    let f = IterationFailure::Unverifiable {
        error: 2e-10,
        tol: 1e-10,
        rtol: 1e-15,
    };
    assert_eq!(f.status(), PlanStatus::Stalled);
    assert_eq!(
        f.to_string(),
        "the error 2.000e-10 cannot be verified below the tolerance 1e-10 at integration tolerance 1e-15"
    );
    let f = IterationFailure::SingularStart {
        ratio: 0.0,
        perturbations: 8,
        size: 0.5,
    };
    assert_eq!(f.status(), PlanStatus::Singular);
    assert!(f.to_string().starts_with(
        "the initial control is singular (sigma_min/sigma_max = 0.000e0) and 8 perturbations of size 0.5 did not"
    ));
}

/// Brockett's integrator x' = u1, y' = u2, z' = x u2 − y u1.
struct Brockett;
impl ControlAffine for Brockett {
    fn nx(&self) -> usize {
        3
    }
    fn nu(&self) -> usize {
        2
    }
    fn fields<S: Scalar>(&self, q: &[S], f: &mut [S], g: &mut [S]) {
        let (zero, one) = (S::from(0.0), S::from(1.0));
        f.iter_mut().for_each(|v| *v = zero);
        g.copy_from_slice(&[one, zero, zero, one, -q[1], q[0]]);
    }
    fn is_driftless(&self) -> bool {
        true
    }
}

/// Reach z = 1 anywhere on the circle x² + y² = r²: a curved output goal
/// (k = 2 < n = 3), with or without its exact Hessian.
struct LiftOntoCircle {
    r: f64,
    exact: bool,
}
impl Goal for LiftOntoCircle {
    fn dim(&self) -> usize {
        2
    }
    fn error(&self, q: &[f64]) -> Vec<f64> {
        vec![q[2] - 1.0, q[0] * q[0] + q[1] * q[1] - self.r * self.r]
    }
    fn jacobian(&self, q: &[f64]) -> Option<nalgebra::DMatrix<f64>> {
        Some(nalgebra::DMatrix::from_row_slice(
            2,
            3,
            &[0.0, 0.0, 1.0, 2.0 * q[0], 2.0 * q[1], 0.0],
        ))
    }
    fn weighted_hessian(&self, q: &[f64], w: &[f64]) -> Option<nalgebra::DMatrix<f64>> {
        if !self.exact {
            // The trait's default: central differences of the Jacobian.
            struct Plain<'a>(&'a LiftOntoCircle);
            impl Goal for Plain<'_> {
                fn dim(&self) -> usize {
                    2
                }
                fn error(&self, q: &[f64]) -> Vec<f64> {
                    self.0.error(q)
                }
                fn jacobian(&self, q: &[f64]) -> Option<nalgebra::DMatrix<f64>> {
                    self.0.jacobian(q)
                }
            }
            return Plain(self).weighted_hessian(q, w);
        }
        let mut h = nalgebra::DMatrix::zeros(3, 3);
        h[(0, 0)] = 2.0 * w[1];
        h[(1, 1)] = 2.0 * w[1];
        Some(h)
    }
}

#[test]
fn sqp_minimises_the_energy_to_a_curved_output_goal() {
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
    let mut energies = Vec::new();
    for exact in [true, false] {
        let goal = LiftOntoCircle { r: 0.5, exact };
        let r = plan_to_goal(&Brockett, &[0.0; 3], 1.0, &goal, &p, &opts).expect("valid");
        assert_eq!(r.status, PlanStatus::Converged, "{}", r.message);
        assert!(r.endpoint_error <= 1e-10);
        let f = r.refinement.as_ref().expect("refined");
        assert_eq!(f.method, RefinementMethod::Sqp, "{}", f.message);
        assert!(f.kkt_residual <= 1e-9, "KKT {:e}", f.kkt_residual);
        assert!(r.control_energy < f.energy_before);
        assert_eq!(f.multipliers.len(), 2);
        let q = &r.final_state;
        assert!((q[0] * q[0] + q[1] * q[1] - 0.25).abs() <= 1e-10 && (q[2] - 1.0).abs() <= 1e-10);
        energies.push(r.control_energy);
    }
    assert!((energies[0] - energies[1]).abs() <= 1e-9 * energies[0]);
    // The default (finite-difference) curvature matches the exact one.
    let q = [0.3, -0.7, 0.2];
    let w = [0.4, -1.3];
    let exact = LiftOntoCircle {
        r: 0.5,
        exact: true,
    }
    .weighted_hessian(&q, &w)
    .expect("curved");
    let fd = LiftOntoCircle {
        r: 0.5,
        exact: false,
    }
    .weighted_hessian(&q, &w)
    .expect("curved");
    assert!((exact - fd).amax() < 1e-8);
}

#[test]
fn refinement_reports_round_trip_and_old_ones_still_parse() {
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
    let r = plan(&Brockett, &task(&[0.0; 3], &[0.0, 0.0, 1.0]), &p, &opts).expect("valid");
    let f = r.refinement.clone().expect("refined");
    assert!(!f.log.is_empty());
    let json = serde_json::to_string(&f).expect("serializable");
    for key in [
        "\"method\":\"sqp\"",
        "kkt_residual",
        "reduced_hessian_pd",
        "\"log\"",
    ] {
        assert!(json.contains(key), "{key} missing in {json}");
    }
    let back: EnergyRefinement = serde_json::from_str(&json).expect("parses");
    assert_eq!(back.method, RefinementMethod::Sqp);
    assert_eq!(back.log.len(), f.log.len());
    // A report written before the SQP fields existed.
    let old = r#"{"energy_before":2.0,"energy_after":1.0,"iterations":3,
        "null_space_residual":1e-9,"kept_original":false}"#;
    let old: EnergyRefinement = serde_json::from_str(old).expect("old report parses");
    assert_eq!(old.method, RefinementMethod::FeasiblePath);
    assert!(old.kkt_residual.is_nan() && old.reduced_hessian_pd.is_none());
}

/// θ' = u₁, φ' = cos(kθ) u₂: a cascade whose quadrature integrand
/// oscillates faster than the a-priori rule (sized from |u| and the basis,
/// assuming fields of moderate frequency in θ) is made for.
pub(super) struct FastCascade(pub(super) f64);
impl ControlAffine for FastCascade {
    fn nx(&self) -> usize {
        2
    }
    fn nu(&self) -> usize {
        2
    }
    fn fields<S: Scalar>(&self, q: &[S], f: &mut [S], g: &mut [S]) {
        let zero = S::from(0.0);
        f[0] = zero;
        f[1] = zero;
        g[0] = S::from(1.0);
        g[1] = zero;
        g[2] = zero;
        g[3] = (q[0] * self.0).cos();
    }
}

#[test]
fn a_wrong_quadrature_is_never_reported_converged() {
    let p = fourier(2);
    let t = task(&[0.0, 0.0], &[0.5, 0.3]);
    for k in [6.0, 10.0, 14.0, 20.0, 30.0, 40.0] {
        let sys = FastCascade(k);
        let map = EndpointMap::new(
            &sys,
            &p,
            &[0.0, 0.0],
            crate::sim::IntegratorOptions::default(),
        )
        .expect("map")
        .with_method(EndpointMethod::Auto)
        .expect("auto");
        assert_eq!(map.method(), EndpointMethod::Quadrature);
        let guess = vec![3.0, 1.0, -2.0, 0.5, 1.0, 0.2];
        let kq = map.eval(&guess).expect("quadrature");
        let kd = map.eval_integrated(&guess).expect("integrator");
        // Refined too: the pseudoinverse plan of a refinement is verified
        // only at the end, with the plan that is kept.
        for refine_energy in [false, true] {
            let opts = PlannerOptions {
                guess: InitialGuess::Given(guess.clone()),
                refine_energy,
                ..PlannerOptions::default()
            };
            let (r, ri) = plan_and_integrate(&sys, &t, &p, &opts);
            // The rule is too coarse from k ≈ 20 on (3.6e-4 at k = 30, 4e-2 at 40).
            if k >= 30.0 {
                assert!((kq[1] - kd[1]).abs() > 1e-6, "k {k}");
            }
            // `auto` converges wherever the integrator does (on k = 40 by a rerun
            // on the integrator after the quadrature plan failed).
            assert_eq!(r.status, ri.status, "k {k}");
            if r.status == PlanStatus::Converged {
                let err = independent_error(&sys, &p, &r.lambda, &t);
                assert!(err <= 1e-10, "k {k}: {err:e}");
                assert!(r.verification.as_ref().is_some_and(|v| v.rtol <= 1e-12));
            }
        }
    }
}

#[test]
fn a_kept_pseudoinverse_plan_is_verified_too() {
    // Refining the minimum-energy plan again finds nothing better: the
    // pseudoinverse plan (the guess itself) is kept, and it is the one
    // verified by integration.
    let p = Parametrization::new(
        BasisSpec::Fourier { harmonics: 2 }
            .build(1.0)
            .expect("basis"),
        2,
    );
    let goal = LiftOntoCircle {
        r: 0.5,
        exact: true,
    };
    let opts = PlannerOptions {
        refine_energy: true,
        ..PlannerOptions::default()
    };
    let first = plan_to_goal(&Brockett, &[0.0; 3], 1.0, &goal, &p, &opts).expect("valid");
    assert_eq!(first.status, PlanStatus::Converged, "{}", first.message);
    let again = PlannerOptions {
        guess: InitialGuess::Given(first.lambda.clone()),
        ..opts
    };
    let r = plan_to_goal(&Brockett, &[0.0; 3], 1.0, &goal, &p, &again).expect("valid");
    assert_eq!(r.status, PlanStatus::Converged, "{}", r.message);
    let f = r.refinement.as_ref().expect("refined");
    assert!(f.kept_original, "{}", f.message);
    assert_eq!(r.lambda, first.lambda);
    let v = r.verification.as_ref().expect("verified");
    assert!(v.rtol <= 1e-12, "{v:?}");
}

#[test]
fn collocation_plans_converge_where_the_integrators_do_and_verify() {
    let p = fourier(2);
    let t = task(&[0.0, 0.0], &[0.5, 0.3]);
    for k in [1.0, 6.0, 20.0, 40.0] {
        let sys = FastCascade(k);
        for refine_energy in [false, true] {
            let opts = PlannerOptions {
                guess: InitialGuess::Given(vec![3.0, 1.0, -2.0, 0.5, 1.0, 0.2]),
                refine_energy,
                endpoint: EndpointMethod::Collocation,
                ..PlannerOptions::default()
            };
            let (r, ri) = plan_and_integrate(&sys, &t, &p, &opts);
            assert_eq!(r.status, ri.status, "k {k}: {}", r.message);
            if r.status != PlanStatus::Converged {
                continue;
            }
            let err = independent_error(&sys, &p, &r.lambda, &t);
            assert!(err <= 1e-10, "k {k}: {err:e}");
            assert!(r.verification.as_ref().is_some_and(|v| v.rtol <= 1e-12));
            if r.endpoint_method == EndpointMethod::Collocation {
                // The fixed rule's end point against the verification's.
                assert!(
                    r.verification
                        .as_ref()
                        .and_then(|v| v.discrepancy)
                        .is_some_and(|d| d <= 0.1 * opts.tol),
                    "k {k}: {:?}",
                    r.verification
                );
            }
            if refine_energy {
                let (e, ei) = (r.control_energy, ri.control_energy);
                assert!((e - ei).abs() <= 1e-8 * ei, "k {k}: {e} vs {ei}");
            }
        }
    }
    // x' = x²u (no cascade: the sweeps contract geometrically).
    let t = task(&[1.0], &[1.5]);
    let opts = PlannerOptions {
        endpoint: EndpointMethod::Collocation,
        guess: InitialGuess::Given(vec![0.2, 0.0, 0.0]),
        ..PlannerOptions::default()
    };
    let r = plan(&Riccati, &t, &fourier(1), &opts).expect("valid");
    assert_eq!(r.status, PlanStatus::Converged, "{}", r.message);
    assert_eq!(r.endpoint_method, EndpointMethod::Collocation);
    assert!(
        r.verification
            .as_ref()
            .is_some_and(|v| v.rtol <= 1e-12 && v.discrepancy.is_some_and(|d| d <= 0.1 * opts.tol))
    );
    let err = independent_error(&Riccati, &fourier(1), &r.lambda, &t);
    assert!(err <= 1e-10, "{err:e}");
}

#[test]
fn a_collocation_that_cannot_resolve_the_fields_gives_way_to_the_integrator() {
    // x' = x²u from x = 1 under a large control blows up near t = 1/3:
    // no grid resolves it, and the map integrates (which reports the
    // blow-up) instead of returning a wrong end point.
    let p = fourier(1);
    let map = EndpointMap::new(
        &Riccati,
        &p,
        &[1.0],
        crate::sim::IntegratorOptions::default(),
    )
    .expect("map")
    .with_method(EndpointMethod::Collocation)
    .expect("collocation");
    assert_eq!(map.method(), EndpointMethod::Collocation);
    let gentle = map.eval(&[0.3, 0.0, 0.0]).expect("collocated");
    let exact = 1.0 / (1.0 - 0.3);
    assert!((gentle[0] - exact).abs() < 1e-12, "{gentle:?}");
    assert_eq!(map.method(), EndpointMethod::Collocation);
    assert!(map.eval(&[2.9, 0.0, 0.0]).is_err(), "beyond the blow-up");
    assert_eq!(map.method(), EndpointMethod::Integrator);
}

#[test]
fn auto_collocates_triangular_fields_that_are_no_cascade() {
    /// x₁' = u₁, x₂' = u₂, x₃' = x₂u₁, x₄' = x₃u₁ (three levels).
    struct Chained;
    impl ControlAffine for Chained {
        fn nx(&self) -> usize {
            4
        }
        fn nu(&self) -> usize {
            2
        }
        fn fields<S: Scalar>(&self, q: &[S], f: &mut [S], g: &mut [S]) {
            f.iter_mut().for_each(|v| *v = S::from(0.0));
            let (zero, one) = (S::from(0.0), S::from(1.0));
            g.copy_from_slice(&[one, zero, zero, one, q[1], zero, q[2], zero]);
        }
    }
    let p = fourier(2);
    let map = EndpointMap::new(
        &Chained,
        &p,
        &[0.0; 4],
        crate::sim::IntegratorOptions::default(),
    )
    .expect("map")
    .with_method(EndpointMethod::Auto)
    .expect("auto");
    assert_eq!(map.method(), EndpointMethod::Collocation);
    let t = task(&[0.0; 4], &[0.3, -0.2, 0.1, 0.05]);
    let r = plan(&Chained, &t, &p, &PlannerOptions::default()).expect("valid");
    assert_eq!(r.status, PlanStatus::Converged, "{}", r.message);
    assert_eq!(r.endpoint_method, EndpointMethod::Collocation);
    let err = independent_error(&Chained, &p, &r.lambda, &t);
    assert!(err <= 1e-10, "{err:e}");
}
