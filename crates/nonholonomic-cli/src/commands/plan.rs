//! `nonholonomic plan`.

use std::path::Path;

use anyhow::Result;
use nonholonomic::plan::{EndpointMethod, JacobianMethod};
use nonholonomic_models::api::{self, Guess, PlanMethod, PlanRequest};
use nonholonomic_viz::Format;

use super::{CliResult, basis_request, maneuver_spec, print};
use crate::Outcome;
use crate::args::{EndpointArg, JacobianArg, MethodArg, PlanArgs};
use crate::input;
use crate::output;

/// The model and (if any) task: `--task`, the model's default task, or
/// none (a start and goal, or a Chaplygin maneuver).
fn resolve(a: &PlanArgs) -> Result<(api::Model, Option<nonholonomic::plan::Task>)> {
    let user = input::params(&a.model.params)?;
    let name = a.model.model.as_deref().unwrap_or("src-manipulator");
    Ok(match &a.task {
        Some(t) => {
            let (m, task) = api::Model::for_task_on(a.model.model.as_deref(), t, &user).cli()?;
            (m, Some(task))
        }
        None if a.start.is_none() && a.goal.is_none() => {
            match api::Model::default_task(name, &user).cli()? {
                Some((m, task)) => (m, Some(task)),
                None => (api::Model::new(name, &user).cli()?, None),
            }
        }
        None => (api::Model::new(name, &user).cli()?, None),
    })
}

/// The plan request of the command line.
pub fn request(a: &PlanArgs, task: Option<&nonholonomic::plan::Task>) -> Result<PlanRequest> {
    let vector = |flag: &str, text: &Option<String>, default: Option<&Vec<f64>>| {
        text.as_deref()
            .map(|t| input::vector(flag, t))
            .transpose()
            .map(|v| v.or_else(|| default.cloned()))
    };
    Ok(PlanRequest {
        task: task.map(|t| t.name.clone()),
        start: vector("--start", &a.start, task.map(|t| &t.start))?,
        goal: vector("--goal", &a.goal, task.map(|t| &t.goal))?,
        horizon: a.horizon.or(task.map(|t| t.horizon)),
        basis: basis_request(&a.basis)?,
        method: match a.method {
            MethodArg::Pinv => PlanMethod::Pinv,
            MethodArg::Damped => PlanMethod::Damped,
            MethodArg::Jacobian => PlanMethod::Jacobian,
            MethodArg::Perturbation => PlanMethod::Perturbation,
        },
        tol: a.tol,
        max_iter: a.max_iter,
        gamma: a.gamma,
        lift_angles: a.lift_angles,
        refine_energy: a.refine_energy,
        perturbation: a.perturbation,
        rtol: a.rtol,
        guess: match a.guess.as_str() {
            "default" => Guess::Default,
            "zero" => Guess::Zero,
            path => Guess::Control(crate::control::read(std::path::Path::new(path))?),
        },
        maneuver: maneuver_spec(&a.maneuver)?,
        samples: a.samples,
        trajectory: a.trajectory.is_some() || a.plot.is_some(),
        repeat: a.repeat,
        bounds: bounds(&a.limits.bounds)?,
        constraints: a.limits.constraints.clone(),
        endpoint: match a.endpoint {
            EndpointArg::Auto => EndpointMethod::Auto,
            EndpointArg::Integrator => EndpointMethod::Integrator,
            EndpointArg::Quadrature => EndpointMethod::Quadrature,
            EndpointArg::Collocation => EndpointMethod::Collocation,
        },
        jacobian: match a.jacobian {
            JacobianArg::Auto => JacobianMethod::Auto,
            JacobianArg::Forward => JacobianMethod::Forward,
            JacobianArg::Adjoint => JacobianMethod::Adjoint,
        },
    })
}

/// `--bound NAME=LO..HI` (either side may be omitted) → name → [lo, hi].
pub(super) fn bounds(texts: &[String]) -> Result<api::BoundsSpec> {
    let mut out = api::BoundsSpec::new();
    for text in texts {
        let bad = |why: &str| {
            anyhow::anyhow!(
                "--bound {text}: {why} (give NAME=LO..HI, e.g. theta2=0.3..2.8 or s1=..2)"
            )
        };
        let (name, range) = text.split_once('=').ok_or_else(|| bad("no '='"))?;
        let (lo, hi) = range
            .split_once("..")
            .ok_or_else(|| bad("no '..' between the limits"))?;
        let side = |v: &str| -> Result<Option<f64>> {
            let v = v.trim();
            if v.is_empty() {
                return Ok(None);
            }
            input::number("--bound", v).map(Some)
        };
        let name = name.trim();
        if name.is_empty() {
            return Err(bad("no name"));
        }
        if out
            .insert(name.to_string(), [side(lo)?, side(hi)?])
            .is_some()
        {
            return Err(bad("the name is bounded twice"));
        }
    }
    Ok(out)
}

/// Check the output files before planning.
pub fn check_outputs(trajectory: Option<&Path>, plot: Option<&Path>) -> Result<()> {
    if let Some(p) = trajectory {
        output::check_output("--trajectory", p, &[])?;
    }
    if let Some(p) = plot {
        output::check_output("--plot", p, &[Format::Svg, Format::Png])?;
    }
    Ok(())
}

pub fn run(a: &PlanArgs) -> Result<Outcome> {
    check_outputs(a.trajectory.as_deref(), a.plot.as_deref())?;
    let (model, task) = resolve(a)?;
    let req = request(a, task.as_ref())?;
    let outcome = {
        let _spinner = crate::progress::Spinner::start("planning");
        model.plan(&req).cli()?
    };
    if let Some(s) = outcome.sampled() {
        output::write_sampled(s, a.trajectory.as_deref(), a.plot.as_deref())?;
    }
    print(&outcome, a.json)?;
    Ok(if outcome.succeeded() {
        Outcome::Success
    } else {
        Outcome::NotConverged
    })
}
