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
