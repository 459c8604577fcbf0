//! `nonholonomic plan`.

use std::time::Instant;

use anyhow::{Context, Result, bail};
use nonholonomic::plan::{self, InitialGuess, Method, PlanReport, PlannerOptions, Task};
use nonholonomic::sim::IntegratorOptions;
use nonholonomic_models::registry;

use super::{Resolved, basis_spec, check_state, parametrization, resolve_model};
use crate::Outcome;
use crate::args::{MethodArg, PlanArgs};
use crate::input;
use crate::output;
use nonholonomic::param::Control;

/// The task to plan: from `--task`, the model's default task, or
/// `--start`/`--goal`/`--horizon`.
fn resolve_task(a: &PlanArgs) -> Result<(Resolved, Task)> {
    let builtin = match &a.task {
        Some(name) => {
            let bt = registry::builtin_task(name)?;
            if let Some(m) = &a.model.model
                && *m != bt.model
            {
                bail!(
                    "task {} is posed on model '{}', not '{m}'; drop --model or give --start/--goal instead of --task",
                    bt.task.name,
                    bt.model
                );
            }
            Some(bt)
        }
        None if a.start.is_none() && a.goal.is_none() => {
            let name = a.model.model.as_deref().unwrap_or("src-manipulator");
            registry::build(name, &[])?;
            Some(registry::default_task(name).with_context(|| {
                format!("model '{name}' has no default task; give --start and --goal (or --task)")
            })?)
        }
        None => None,
    };
    let model_name = builtin.as_ref().map_or_else(
        || {
            a.model
                .model
                .clone()
                .unwrap_or_else(|| "src-manipulator".into())
        },
        |b| b.model.to_string(),
    );
    let task_params = builtin
        .as_ref()
        .map(|b| b.params.clone())
        .unwrap_or_default();
    let resolved = resolve_model(&model_name, &task_params, &a.model.params)?;
    let pick =
        |flag: &Option<String>, what: &str, default: Option<&Vec<f64>>| -> Result<Vec<f64>> {
            match (flag, default) {
                (Some(text), _) => input::vector(what, text),
                (None, Some(v)) => Ok(v.clone()),
                (None, None) => bail!(
                    "give --{what} as well (both --start and --goal are needed without --task)"
                ),
            }
        };
    let start = pick(&a.start, "start", builtin.as_ref().map(|b| &b.task.start))?;
    let goal = pick(&a.goal, "goal", builtin.as_ref().map(|b| &b.task.goal))?;
    check_state("--start", &start, &resolved.model)?;
    check_state("--goal", &goal, &resolved.model)?;
    let horizon = a
        .horizon
        .or(builtin.as_ref().map(|b| b.task.horizon))
        .unwrap_or(1.0);
    if !(horizon.is_finite() && horizon > 0.0) {
        bail!("--horizon {horizon} must be a finite number > 0 (seconds)");
    }
    let name = builtin.map_or_else(|| "custom".to_string(), |b| b.task.name);
    Ok((
        resolved,
        Task {
            name,
            start,
            goal,
            horizon,
        },
    ))
}

fn check_positive(flag: &str, v: f64) -> Result<()> {
    if !(v.is_finite() && v > 0.0) {
        bail!("{flag} {v} must be a finite number > 0");
    }
    Ok(())
}

pub fn run(a: &PlanArgs) -> Result<Outcome> {
    if super::chaplygin::is_chaplygin(a.model.model.as_deref()) {
        return super::chaplygin::plan(a);
    }
    super::chaplygin::reject_maneuver_args(&a.maneuver)?;
    if a.method == MethodArg::Perturbation {
        bail!(
            "--method perturbation is the planner of the Chaplygin models (--model chaplygin-sphere|chaplygin-top); use pinv or damped"
        );
    }
    let (resolved, task) = resolve_task(a)?;
    check_positive("--tol", a.tol)?;
    check_positive("--rtol", a.rtol)?;
    check_positive("--perturbation", a.perturbation)?;
    if !(a.gamma > 0.0 && a.gamma <= 1.0) {
        bail!("--gamma {} must be in (0, 1]", a.gamma);
    }
    if a.max_iter == 0 {
        bail!("--max-iter must be at least 1");
    }
    if a.samples == 0 {
        bail!("--samples must be at least 1");
    }
    let spec = basis_spec(&a.basis);
    let param = parametrization(spec, task.horizon, &resolved.model)?;
    let guess = match a.guess.as_str() {
        "default" => InitialGuess::Default {
            loop_amplitude: 2.0,
        },
        "zero" => InitialGuess::Zero,
        path => {
            let c = crate::control::read(std::path::Path::new(path))?;
            if c.spec != spec || (c.horizon - task.horizon).abs() > 1e-12 * task.horizon {
                bail!(
                    "the initial control in '{path}' is a {} control on [0, {}] but the plan uses {:?} on [0, {}]; \
                     pass the matching --basis/--harmonics/--horizon",
                    c.spec.name(),
                    c.horizon,
                    spec,
                    task.horizon
                );
            }
            InitialGuess::Given(c.coefficients.concat())
        }
    };
    let opts = PlannerOptions {
        tol: a.tol,
        max_iter: a.max_iter,
        gamma: a.gamma,
        method: match a.method {
            MethodArg::Pinv | MethodArg::Jacobian | MethodArg::Perturbation => {
                Method::Pseudoinverse
            }
            MethodArg::Damped => Method::Damped,
        },
        lift_angles: a.lift_angles,
        perturbation: a.perturbation,
        refine_energy: a.refine_energy,
        integrator: IntegratorOptions {
            rtol: a.rtol,
            atol: a.rtol,
            ..IntegratorOptions::default()
        },
        guess,
        ..PlannerOptions::default()
    };
    if a.repeat == 0 {
        bail!("--repeat must be at least 1");
    }
    let mut times = Vec::with_capacity(a.repeat);
    let mut report: Option<PlanReport> = None;
    for _ in 0..a.repeat {
        let clock = Instant::now();
        report = Some(plan::plan(&resolved.model, &task, &param, &opts)?);
        times.push(clock.elapsed().as_secs_f64());
    }
    let report = report.context("no planning run")?;
    times.sort_by(f64::total_cmp);
    let wall = times[times.len() / 2];
    if a.trajectory.is_some() || a.plot.is_some() {
        let traj = nonholonomic::sim::simulate(
            &resolved.model,
            &param,
            &report.lambda,
            &task.start,
            a.samples,
            &opts.integrator,
        )
        .context("cannot simulate the planned control for --trajectory/--plot")?;
        if let Some(path) = &a.trajectory {
            output::write_csv(path, &resolved.model, &traj)?;
        }
        if let Some(path) = &a.plot {
            let title = format!(
                "{} — task {} — {:?}",
                resolved.name, task.name, report.status
            );
            let spec = nonholonomic_viz::PlotSpec::for_system(title, &resolved.model)
                .with_goal(&task.goal);
            nonholonomic_viz::write_plot(path, &traj, &spec)?;
        }
    }
    let control = Control::new(spec, task.horizon, param.split(&report.lambda));
    if a.json {
        output::print_plan_json(&resolved, &task, &report, &control, wall)?;
    } else {
        output::print_plan_summary(&resolved, &task, &report, &control, wall);
    }
    Ok(if report.status.is_success() {
        Outcome::Success
    } else {
        Outcome::NotConverged
    })
}
