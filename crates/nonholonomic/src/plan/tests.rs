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
    let a = newton::unit_direction(10, 3);
    let b = newton::unit_direction(10, 3);
    let c = newton::unit_direction(10, 4);
    assert_eq!(a, b);
    assert_ne!(a, c);
    assert!((newton::norm(&a) - 1.0).abs() < 1e-15);
}
