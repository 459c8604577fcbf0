//! The entry points [`plan`] and [`plan_to_goal`]: validate the input, take
//! the initial guess λ⁰, handle a singular start, run the Newton loop of
//! eqs. (11)–(14) to K(λ) = q_d, optionally refine toward minimum energy on
//! the goal manifold, and report (the verification happens in the loop).

use super::constrained::enforce;
use super::constraints::Constraints;
use super::failure::IterationFailure;
use super::goal::{Goal, StateGoal};
use super::guess::initial_guess;
use super::newton::Outcome;
use super::refine::{null_residual, refine_energy};
use super::solver::{Iterate, Solver};
use super::sqp::kkt;
use super::validate::{validate, validate_goal};

/// Goal error ‖e‖, relative to the initial guess's, at which the Newton
/// loop hands its iterate to the minimum-energy SQP (`refine_energy`),
/// which converges to the goal tolerance itself. SRC T01–T12 on the
/// integrator (initial errors 0.005–0.09) reach the same minima with the
/// hand-over at 1e-6, 1e-3 or 1e-2 absolute; at 1e-1 four of them end
/// elsewhere.
const HANDOVER_RATIO: f64 = 1e-2;
use super::{
    EndpointMap, EndpointMethod, EnergyRefinement, PlanReport, PlanStatus, PlannerOptions,
    SingularStart, Task, Verification,
};
use crate::error::{Error, Result};
use crate::param::Parametrization;
use crate::system::ControlAffine;

/// Plan a motion for `task` with controls in `param` (see the module docs).
///
/// Returns `Err` only for invalid input; every outcome of the iteration,
/// including failure to converge, is a [`PlanReport`] with its [`PlanStatus`].
pub fn plan<M: ControlAffine + ?Sized>(
    sys: &M,
    task: &Task,
    param: &Parametrization,
    opts: &PlannerOptions,
) -> Result<PlanReport> {
    validate(sys, task, param, opts)?;
    let goal = StateGoal::new(sys, &task.goal, opts.lift_angles)?;
    run_plan(sys, task, &goal, param, opts)
}

/// Plan a motion that drives an output of the end point to its target:
/// `goal.error(q(T)) = 0` (for example the attitude error, the position and
/// the velocities of a mechanical system, leaving other coordinates free).
///
/// The iteration is that of [`plan`] on the composed map e ∘ K, with the
/// Jacobian (∂e/∂q)·J; `opts.lift_angles` is not used (the goal decides how
/// it measures angles).
pub fn plan_to_goal<M: ControlAffine + ?Sized>(
    sys: &M,
    start: &[f64],
    horizon: f64,
    goal: &dyn Goal,
    param: &Parametrization,
    opts: &PlannerOptions,
) -> Result<PlanReport> {
    plan_to_goal_with_constraints(
        sys,
        start,
        horizon,
        goal,
        param,
        opts,
        &Constraints::default(),
    )
}

/// [`plan_to_goal`] with limits: state bounds, input bounds and path
/// constraints on all of [0, T], with the method and the guarantees of
/// [`plan_with_constraints`] (for instance the Chaplygin sphere's contact
/// point kept out of an obstacle while its rotor torques stay within their
/// limits). The start must satisfy every state constraint; the goal is an
/// output, so it is not checked against them.
pub fn plan_to_goal_with_constraints<M: ControlAffine + ?Sized>(
    sys: &M,
    start: &[f64],
    horizon: f64,
    goal: &dyn Goal,
    param: &Parametrization,
    opts: &PlannerOptions,
    constraints: &Constraints,
) -> Result<PlanReport> {
    let task = Task {
        name: "goal".into(),
        start: start.to_vec(),
        goal: start.to_vec(),
        horizon,
    };
    validate(sys, &task, param, opts)?;
    validate_goal(goal)?;
    constraints.validate(sys, start, None)?;
    run_constrained(sys, &task, goal, param, opts, constraints)
}

/// [`plan`] with limits: state bounds, input bounds and path constraints
/// h(q(t)) ≥ 0 on all of [0, T] (issue 13; the method and its guarantees
/// are in the docs of `plan/constrained.rs`, summarized here).
///
/// The unconstrained plan (pseudoinverse, refined to minimum energy when
/// `opts.refine_energy`) is computed first and kept if it satisfies every
/// constraint on the dense check grid ([`super::constraints::check`]);
/// otherwise the constraints are sampled in time and the plan is corrected
/// by minimum-norm Newton steps under the linearized constraints (the
/// pseudoinverse step with inequalities) and, for minimum energy, by SQP
/// with inequality QPs; the dense check then adds the local minima of
/// violated constraints to the samples until it passes. The status is
/// `Converged` only if the goal is reached (verified) and every constraint
/// holds within [`super::constraints::VIOLATION_TOL`] on the dense grid,
/// else `Infeasible` with the worst violation in the message and in
/// [`PlanReport::constraints`].
///
/// Bad constraints (an index out of range, lo > hi, a start — or a goal,
/// on coordinates that are not angles — violating a state constraint) are
/// `Err`. With no constraints this is [`plan`].
pub fn plan_with_constraints<M: ControlAffine + ?Sized>(
    sys: &M,
    task: &Task,
    param: &Parametrization,
    opts: &PlannerOptions,
    constraints: &Constraints,
) -> Result<PlanReport> {
    validate(sys, task, param, opts)?;
    constraints.validate(sys, &task.start, Some(&task.goal))?;
    let goal = StateGoal::new(sys, &task.goal, opts.lift_angles)?;
    run_constrained(sys, task, &goal, param, opts, constraints)
}

fn run_plan<M: ControlAffine + ?Sized>(
    sys: &M,
    task: &Task,
    goal: &dyn Goal,
    param: &Parametrization,
    opts: &PlannerOptions,
) -> Result<PlanReport> {
    run_constrained(sys, task, goal, param, opts, &Constraints::default())
}

fn run_constrained<M: ControlAffine + ?Sized>(
    sys: &M,
    task: &Task,
    goal: &dyn Goal,
    param: &Parametrization,
    opts: &PlannerOptions,
    constraints: &Constraints,
) -> Result<PlanReport> {
    let lambda = initial_guess(sys, task, param, &opts.guess)?;
    // `auto` uses the quadrature map of a cascade, for the constrained
    // planner's samples too (`EndpointMap::quadrature_flows_at`); the dense
    // check of the constraints and the verification integrate.
    let map = EndpointMap::new(sys, param, &task.start, opts.integrator)?
        .with_method(opts.endpoint)?
        .with_jacobian(opts.jacobian);
    let quadrature = map.is_fixed_rule();
    let mut solver = Solver {
        map,
        goal,
        opts: opts.clone(),
        history: Vec::new(),
        iterations: 0,
        base: opts.integrator,
        verification: None,
        handover: None,
    };
    let report = solve(&mut solver, lambda.clone(), constraints)?;
    if report.status.is_success() || !quadrature || opts.endpoint != EndpointMethod::Auto {
        return Ok(report);
    }
    // A plan on the quadrature map that failed (possibly after falling back
    // to the integrator mid-way, where the rule was too coarse for the
    // fields) is run again on the integrator: `auto` converges wherever the
    // integrator does.
    let mut solver = Solver {
        map: EndpointMap::new(sys, param, &task.start, opts.integrator)?
            .with_jacobian(opts.jacobian),
        goal,
        opts: opts.clone(),
        history: Vec::new(),
        iterations: 0,
        base: opts.integrator,
        verification: None,
        handover: None,
    };
    solve(&mut solver, lambda, constraints)
}

/// Plan from `lambda` with `solver`, enforcing `constraints` if any.
fn solve<M: ControlAffine + ?Sized>(
    solver: &mut Solver<'_, M>,
    lambda: Vec<f64>,
    constraints: &Constraints,
) -> Result<PlanReport> {
    if constraints.is_empty() {
        return run(solver, lambda);
    }
    // With limits, the minimum-energy SQP runs on the constrained problem
    // from the constrained pseudoinverse plan (see `enforce`); that plan is
    // only its starting point, and the SQP's plan is verified, so the
    // pseudoinverse plan's own verification is skipped there. (Starting from
    // the free minimum-energy plan instead took fewer SQP iterations on SRC
    // T02 and the unicycle, 5.8–8.7× the free plan's instructions against
    // 6.1–10.3×, but led the Chaplygin sphere around a disc to another local
    // minimum, 1.2 % higher: bench/constraints.md.)
    let (refine, verify) = (solver.opts.refine_energy, solver.opts.verify);
    solver.opts.refine_energy = false;
    solver.opts.verify = verify && !refine;
    // (Handing this plan over to the constrained planner before it has
    // converged, as the unconstrained refinement does, cost SRC T02 with its
    // 3 bounds 5 % and the doorway 2 % more instructions.)
    let report = run(solver, lambda);
    solver.opts.refine_energy = refine;
    solver.opts.verify = verify;
    Ok(enforce(solver, report?, constraints))
}

/// The report of a run that stopped with `failure` at `it`: its status and
/// its message (the failure's `Display`).
fn failed<M: ControlAffine + ?Sized>(
    solver: &Solver<'_, M>,
    failure: &IterationFailure,
    it: Option<&Iterate>,
    initial: &[f64],
    singular_start: Option<SingularStart>,
) -> PlanReport {
    solver.report(
        failure.status(),
        failure.to_string(),
        it,
        initial,
        singular_start,
        None,
        None,
    )
}

/// Evaluate λ⁰, handle a singular start, iterate, refine, and report.
fn run<M: ControlAffine + ?Sized>(
    solver: &mut Solver<'_, M>,
    lambda: Vec<f64>,
) -> Result<PlanReport> {
    // The first iterates are far from the goal: integrate them loosely.
    solver
        .map
        .set_options(solver.working_options(f64::INFINITY));
    let mut it = match solver.evaluate(lambda.clone()) {
        Ok(it) => it,
        Err(e @ Error::Integration { .. }) => {
            let failure = IterationFailure::InitialIntegration(e);
            return Ok(failed(solver, &failure, None, &lambda, None));
        }
        Err(e) => return Err(e),
    };
    let singular_start = match solver.desingularize(&mut it) {
        Ok(s) => s,
        Err(failure) => return Ok(failed(solver, &failure, Some(&it), &lambda, None)),
    };
    let max_iter = solver.opts.max_iter;
    // A plan that will be refined is verified once, at the end (`refine`
    // verifies whichever plan it keeps): the verification integration of
    // the pseudoinverse plan was 15 % of a minimum-energy plan (T02, perf).
    let verify = solver.opts.verify;
    // The SQP also takes the last steps to the goal, from an unverified
    // iterate near it (the Newton loop's last iteration and the
    // full-accuracy re-evaluation were ~15 % of a minimum-energy plan on
    // the integrator).
    solver.opts.verify = verify && !solver.opts.refine_energy;
    solver.handover = solver
        .opts
        .refine_energy
        .then_some((HANDOVER_RATIO * it.error_norm()).max(solver.opts.tol));
    let outcome = solver.newton_loop(it, max_iter);
    solver.opts.verify = verify;
    solver.handover = None;
    let done = match outcome {
        Outcome::Done(it) if solver.opts.refine_energy => {
            refine(solver, it, max_iter).map(|(it, summary)| (it, Some(summary)))
        }
        Outcome::Done(it) => Ok((it, None)),
        Outcome::Failed(failure, best) => Err(Box::new((failure, best))),
    };
    let (it, refinement) = match done {
        Ok(done) => done,
        Err(boxed) => {
            let (failure, best) = *boxed;
            return Ok(failed(
                solver,
                &failure,
                best.as_ref(),
                &lambda,
                singular_start,
            ));
        }
    };
    let verification = Verification {
        rtol: 0.0,
        discrepancy: None,
    };
    Ok(solver.report(
        PlanStatus::Converged,
        format!("reached the goal within {:e}", solver.opts.tol),
        Some(&it),
        &lambda,
        singular_start,
        refinement,
        solver.opts.verify.then_some(verification),
    ))
}

/// A failure with the best iterate so far.
type Stopped = (IterationFailure, Option<Iterate>);

/// Minimum-energy refinement of the converged plan `it`: SQP with the exact
/// Lagrangian Hessian ([`super::sqp`]), or, where it cannot be used or
/// stops, the feasible-path method ([`super::refine`]); the result is
/// polished by the Newton loop (which verifies it) and kept only if it
/// reaches the goal with less energy than the pseudoinverse plan `it`
/// (not verified yet: it is verified here when it is kept, and a failure
/// of that verification is the run's).
fn refine<M: ControlAffine + ?Sized>(
    solver: &mut Solver<'_, M>,
    it: Iterate,
    max_iter: usize,
) -> std::result::Result<(Iterate, EnergyRefinement), Box<Stopped>> {
    let energy = |l: &[f64]| l.iter().map(|v| v * v).sum::<f64>();
    let cutoff = solver.opts.singular_tol;
    let original = it.clone();
    let (refined, mut summary) = match solver.minimum_energy_sqp(&it) {
        Ok(r) => (r.it, r.summary),
        Err((reason, log)) => {
            let (r, mut s) = refine_energy(solver, it);
            s.message = format!("SQP not used ({reason}); feasible-path refinement");
            s.log = log;
            (r, s)
        }
    };
    let polished = match solver.newton_loop(refined, max_iter) {
        Outcome::Done(p) if energy(&p.lambda) < summary.energy_before => Some(p),
        _ => None,
    };
    let it = match polished {
        Some(p) => {
            summary.energy_after = energy(&p.lambda);
            p
        }
        None => {
            let original = match solver.newton_loop(original, max_iter) {
                Outcome::Done(p) => p,
                Outcome::Failed(failure, best) => return Err(Box::new((failure, best))),
            };
            summary.energy_after = summary.energy_before;
            summary.kept_original = true;
            summary.reduced_hessian_pd = None;
            summary.reduced_hessian_min_eigenvalue = None;
            summary.message = format!(
                "{}; the result did not improve on the pseudoinverse plan, which was kept",
                summary.message
            );
            original
        }
    };
    let (mu, residual) = kkt(&it, cutoff);
    summary.kkt_residual = residual;
    summary.multipliers = mu;
    summary.null_space_residual = null_residual(&it, cutoff);
    Ok((it, summary))
}
