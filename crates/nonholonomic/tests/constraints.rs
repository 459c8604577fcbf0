//! Issue 13: plans that respect state bounds, input bounds and path
//! constraints, re-checked by an independent integration on a grid finer
//! than the planner's.

use std::sync::Arc;

use nonholonomic::param::{BasisSpec, Parametrization};
use nonholonomic::plan::{
    self, Bound, Constraints, PathConstraint, PathLimit, PlanReport, PlanStatus, PlannerOptions,
    Task,
};
use nonholonomic::sim::{self, IntegratorOptions};
use nonholonomic::system::{ControlAffine, Scalar};

/// x' = v cos θ, y' = v sin θ, θ' = ω.
struct Unicycle;
impl ControlAffine for Unicycle {
    fn nx(&self) -> usize {
        3
    }
    fn nu(&self) -> usize {
        2
    }
    fn fields<S: Scalar>(&self, q: &[S], f: &mut [S], g: &mut [S]) {
        f.iter_mut().for_each(|v| *v = S::from(0.0));
        g[0] = q[2].cos();
        g[1] = S::from(0.0);
        g[2] = q[2].sin();
        g[3] = S::from(0.0);
        g[4] = S::from(0.0);
        g[5] = S::from(1.0);
    }
    fn is_angle(&self, i: usize) -> bool {
        i == 2
    }
}

/// Brockett's integrator x' = u₁, y' = u₂, z' = x u₂ − y u₁.
struct Brockett;
impl ControlAffine for Brockett {
    fn nx(&self) -> usize {
        3
    }
    fn nu(&self) -> usize {
        2
    }
    fn fields<S: Scalar>(&self, q: &[S], f: &mut [S], g: &mut [S]) {
        f.iter_mut().for_each(|v| *v = S::from(0.0));
        g[0] = S::from(1.0);
        g[1] = S::from(0.0);
        g[2] = S::from(0.0);
        g[3] = S::from(1.0);
        g[4] = -q[1];
        g[5] = q[0];
    }
}

/// Outside the disc of centre (a, b) and radius r: (x − a)² + (y − b)² − r² ≥ 0.
struct OutsideDisc(f64, f64, f64);
impl PathConstraint for OutsideDisc {
    fn value(&self, q: &[f64]) -> f64 {
        (q[0] - self.0).powi(2) + (q[1] - self.1).powi(2) - self.2 * self.2
    }
    fn value_gradient(&self, q: &[f64], grad: &mut [f64]) -> f64 {
        grad.fill(0.0);
        grad[0] = 2.0 * (q[0] - self.0);
        grad[1] = 2.0 * (q[1] - self.1);
        self.value(q)
    }
}

fn fourier(harmonics: usize, nu: usize, horizon: f64) -> Parametrization {
    Parametrization::new(
        BasisSpec::Fourier { harmonics }
            .build(horizon)
            .expect("basis"),
        nu,
    )
}

fn task(start: &[f64], goal: &[f64], horizon: f64) -> Task {
    Task {
        name: "t".into(),
        start: start.to_vec(),
        goal: goal.to_vec(),
        horizon,
    }
}

/// The independent check: simulate at rtol 1e-13 on 4000 intervals (finer
/// than the planner's 1000-point check), the end point and every constraint.
fn recheck<M: ControlAffine>(
    sys: &M,
    t: &Task,
    p: &Parametrization,
    r: &PlanReport,
    c: &Constraints,
) -> f64 {
    let opts = IntegratorOptions {
        rtol: 1e-13,
        atol: 1e-13,
        ..IntegratorOptions::default()
    };
    let traj = sim::simulate(sys, p, &r.lambda, &t.start, 4000, &opts).expect("simulate");
    let end = traj.final_state();
    let err: f64 = end
        .iter()
        .zip(&t.goal)
        .map(|(a, b)| (a - b).powi(2))
        .sum::<f64>()
        .sqrt();
    assert!(err < 1e-8, "end point {end:?} misses the goal by {err:e}");
    let mut worst = f64::INFINITY;
    for (q, u) in traj.q.iter().zip(&traj.u) {
        for b in &c.state_bounds {
            worst = worst.min(b.lower.map_or(f64::INFINITY, |lo| q[b.index] - lo));
            worst = worst.min(b.upper.map_or(f64::INFINITY, |hi| hi - q[b.index]));
        }
        for b in &c.input_bounds {
            worst = worst.min(b.lower.map_or(f64::INFINITY, |lo| u[b.index] - lo));
            worst = worst.min(b.upper.map_or(f64::INFINITY, |hi| hi - u[b.index]));
        }
        for l in &c.path {
            worst = worst.min(l.h.value(q));
        }
    }
    assert!(worst >= -1e-6, "a constraint is violated by {:e}", -worst);
    worst
}

fn disc(name: &str, a: f64, b: f64, r: f64) -> PathLimit {
    PathLimit {
        name: name.into(),
        text: format!("(x - {a})^2 + (y - {b})^2 - {r}^2"),
        h: Arc::new(OutsideDisc(a, b, r)),
    }
}

#[test]
fn unicycle_goes_around_a_disc_obstacle() {
    // Straight ahead from (0, 0, 0) to (2, 0, 0) with a disc of radius 0.3
    // on the way, slightly off the axis.
    let t = task(&[0.0, 0.0, 0.0], &[2.0, 0.0, 0.0], 1.0);
    let p = fourier(3, 2, 1.0);
    let c = Constraints {
        path: vec![disc("obstacle", 1.0, 0.05, 0.3)],
        ..Constraints::default()
    };
    for refine in [false, true] {
        let opts = PlannerOptions {
            refine_energy: refine,
            ..PlannerOptions::default()
        };
        let free = plan::plan(&Unicycle, &t, &p, &opts).expect("plan");
        let r = plan::plan_with_constraints(&Unicycle, &t, &p, &opts, &c).expect("plan");
        assert_eq!(r.status, PlanStatus::Converged, "{}", r.message);
        let report = r.constraints.as_ref().expect("a constraint report");
        assert!(report.satisfied() && report.checked_points > 1000);
        recheck(&Unicycle, &t, &p, &r, &c);
        // The unconstrained plan went through the disc.
        let checked = plan::constraints::check(
            &Unicycle,
            &p,
            &free.lambda,
            &t.start,
            &c,
            &IntegratorOptions::default(),
        )
        .expect("check");
        assert!(checked.max_constraint_violation > 1e-3, "{checked:?}");
        if refine {
            let rf = r.refinement.as_ref().expect("refinement");
            assert!(rf.energy_after <= rf.energy_before + 1e-9, "{rf:?}");
            assert!(rf.kkt_residual < 1e-6, "{rf:?}");
            // The obstacle is active at the minimum: the margin is ~0.
            assert!(report.constraints[0].margin < 1e-6, "{report:?}");
        }
    }
}

#[test]
fn brockett_integrator_with_input_and_state_bounds() {
    // (0, 0, 0) → (0, 0, 1): a loop of area 1/2; bound |u| and keep y ≥ −0.25.
    let t = task(&[0.0, 0.0, 0.0], &[0.0, 0.0, 1.0], 1.0);
    let p = fourier(3, 2, 1.0);
    let c = Constraints {
        state_bounds: vec![Bound {
            name: "y".into(),
            index: 1,
            lower: Some(-0.25),
            upper: None,
        }],
        input_bounds: vec![
            Bound {
                name: "u1".into(),
                index: 0,
                lower: Some(-4.0),
                upper: Some(4.0),
            },
            Bound {
                name: "u2".into(),
                index: 1,
                lower: Some(-4.0),
                upper: Some(4.0),
            },
        ],
        ..Constraints::default()
    };
    let opts = PlannerOptions {
        refine_energy: true,
        ..PlannerOptions::default()
    };
    let free = plan::plan(&Brockett, &t, &p, &opts).expect("plan");
    assert_eq!(free.status, PlanStatus::Converged);
    let r = plan::plan_with_constraints(&Brockett, &t, &p, &opts, &c).expect("plan");
    assert_eq!(r.status, PlanStatus::Converged, "{}", r.message);
    recheck(&Brockett, &t, &p, &r, &c);
    assert!(r.control_energy >= free.control_energy - 1e-9);
}

#[test]
fn impossible_limits_are_infeasible_with_the_worst_violation() {
    // Reaching x = 2 in 1 s needs |v| ≥ 2 somewhere: |v| ≤ 1 is infeasible.
    let t = task(&[0.0, 0.0, 0.0], &[2.0, 0.0, 0.0], 1.0);
    let p = fourier(2, 2, 1.0);
    let c = Constraints {
        input_bounds: vec![Bound {
            name: "v".into(),
            index: 0,
            lower: Some(-1.0),
            upper: Some(1.0),
        }],
        ..Constraints::default()
    };
    let r = plan::plan_with_constraints(&Unicycle, &t, &p, &PlannerOptions::default(), &c)
        .expect("plan");
    assert_eq!(r.status, PlanStatus::Infeasible, "{}", r.message);
    eprintln!("{} iterations: {}", r.iterations, r.message);
    let report = r.constraints.expect("report");
    assert!(report.max_constraint_violation > 1e-6 || r.endpoint_error > 1e-10);
}

#[test]
fn bad_constraints_are_errors() {
    let t = task(&[0.0, 0.0, 0.0], &[2.0, 0.0, 0.0], 1.0);
    let p = fourier(2, 2, 1.0);
    let opts = PlannerOptions::default();
    let bound = |lower, upper| Constraints {
        state_bounds: vec![Bound {
            name: "x".into(),
            index: 0,
            lower,
            upper,
        }],
        ..Constraints::default()
    };
    for c in [
        bound(Some(1.0), Some(0.0)),
        bound(Some(0.5), None),
        bound(None, Some(1.0)),
        bound(None, None),
        bound(Some(f64::NAN), None),
        Constraints {
            path: vec![disc("on the start", 0.0, 0.0, 0.1)],
            ..Constraints::default()
        },
    ] {
        let e = plan::plan_with_constraints(&Unicycle, &t, &p, &opts, &c);
        assert!(e.is_err(), "{c:?}");
    }
}
