//! `nonholonomic animate`.

use anyhow::Result;
use nonholonomic_models::api::{self, AnimateRequest, PlanMethod, PlanRequest};
use nonholonomic_viz::Format;

use super::{CliResult, maneuver_spec};
use crate::Outcome;
use crate::args::{AnimateArgs, MethodArg};
use crate::input;

pub fn run(a: &AnimateArgs) -> Result<Outcome> {
    crate::output::check_output("--output", &a.output, &[Format::Gif, Format::Svg])?;
    let user = input::params(&a.model.params)?;
    let name = a.model.model.as_deref().unwrap_or("src-manipulator");
    let (model, task) = match &a.task {
        Some(t) => {
            let (m, task) = api::Model::for_task_on(a.model.model.as_deref(), t, &user).cli()?;
            (m, Some(task))
        }
        None => match api::Model::default_task(name, &user).cli()? {
            Some((m, task)) => (m, Some(task)),
            None => (api::Model::new(name, &user).cli()?, None),
        },
    };
    let plan = match &task {
        Some(t) => PlanRequest {
            start: a
                .start
                .as_deref()
                .map(|s| input::vector("--start", s))
                .transpose()?
                .or_else(|| Some(t.start.clone())),
            ..PlanRequest::for_task(t)
        },
        None => PlanRequest {
            start: a
                .start
                .as_deref()
                .map(|s| input::vector("--start", s))
                .transpose()?,
            task: a.task.clone(),
            maneuver: maneuver_spec(&a.maneuver)?,
            ..PlanRequest::default()
        },
    };
    let req = AnimateRequest {
        plan: PlanRequest {
            maneuver: maneuver_spec(&a.maneuver)?,
            bounds: super::plan::bounds(&a.limits.bounds)?,
            constraints: a.limits.constraints.clone(),
            ..plan
        },
        control: a.control.as_deref().map(crate::control::read).transpose()?,
        method: a.method.map(|m| match m {
            MethodArg::Pinv => PlanMethod::Pinv,
            MethodArg::Damped => PlanMethod::Damped,
            MethodArg::Jacobian => PlanMethod::Jacobian,
            MethodArg::Perturbation => PlanMethod::Perturbation,
        }),
        frames: a.frames,
    };
    let anim = {
        let _spinner = crate::progress::Spinner::start("planning the motion");
        model.animate(&req).cli()?
    };
    let mut what = String::new();
    crate::output::write_atomically(&a.output, |tmp| {
        what = nonholonomic_viz::write_animation(tmp, &anim)?;
        Ok(())
    })?;
    match &anim.note {
        Some(note) => crate::outln!(
            "wrote {what} of {} to {} ({note})",
            anim.title,
            a.output.display()
        )?,
        None => crate::outln!("wrote {what} of {} to {}", anim.title, a.output.display())?,
    }
    Ok(if anim.succeeded() {
        Outcome::Success
    } else {
        Outcome::NotConverged
    })
}
