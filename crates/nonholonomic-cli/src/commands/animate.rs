//! `nonholonomic animate`.

use std::path::Path;

use anyhow::{Context, Result, bail};
use nonholonomic::plan::{self, Method, PlannerOptions};
use nonholonomic::sim::{self, IntegratorOptions, Trajectory};
use nonholonomic_models::chaplygin::exact::{ExactOptions, plan_exact, torque_basis};
use nonholonomic_models::chaplygin::perturbation::{
    maneuver_result, plan_perturbative, simulate_plan,
};
use nonholonomic_models::registry::{self, Model};
use nonholonomic_models::scene::{self, ManeuverGoal};
use nonholonomic_viz::{Format, format_of as format};

use super::legacy::{self as chaplygin, check_state, parametrization, resolve_model};
use crate::Outcome;
use crate::args::{AnimateArgs, MethodArg};
use crate::input;

pub fn run(a: &AnimateArgs) -> Result<Outcome> {
    format(&a.output, &[Format::Gif, Format::Svg])?;
    if a.frames < 2 {
        bail!("--frames must be at least 2");
    }
    if chaplygin::is_chaplygin(a.model.model.as_deref()) {
        return run_chaplygin(a);
    }
    chaplygin::reject_maneuver_args(&a.maneuver)?;
    if a.method.is_some() {
        bail!(
            "--method is an option of the Chaplygin models (--model chaplygin-sphere|chaplygin-top)"
        );
    }
    let bt = match &a.task {
        Some(t) => registry::builtin_task(t)?,
        None => {
            let name = a.model.model.as_deref().unwrap_or("src-manipulator");
            registry::build(name, &[])?;
            registry::default_task(name)
                .with_context(|| format!("model '{name}' has no default task; give --task"))?
        }
    };
    if let Some(m) = &a.model.model
        && *m != bt.model
    {
        bail!(
            "task {} is posed on model '{}', not '{m}'",
            bt.task.name,
            bt.model
        );
    }
    let resolved = resolve_model(&bt.model, &bt.params, &a.model.params)?;
    let opts = IntegratorOptions::default();
    let (param, lambda, start, label) = match &a.control {
        Some(path) => {
            let c = crate::control::read(path)?;
            let param = parametrization(c.spec, c.horizon, &resolved.model)?;
            let start = match &a.start {
                Some(t) => input::vector("--start", t)?,
                None => bt.task.start.clone(),
            };
            check_state("--start", &start, &resolved.model)?;
            let lambda = c.coefficients.concat();
            if lambda.len() != param.n_params() {
                bail!(
                    "the control has {} coefficients but the model needs {}",
                    lambda.len(),
                    param.n_params()
                );
            }
            (param, lambda, start, "given control".to_string())
        }
        None => {
            let spec = nonholonomic::param::BasisSpec::Fourier { harmonics: 2 };
            let param = parametrization(spec, bt.task.horizon, &resolved.model)?;
            let r = plan::plan(
                &resolved.model,
                &bt.task,
                &param,
                &PlannerOptions::default(),
            )?;
            (
                param,
                r.lambda,
                bt.task.start.clone(),
                format!("task {} ({:?})", bt.task.name, r.status),
            )
        }
    };
    let traj = sim::simulate(
        &resolved.model,
        &param,
        &lambda,
        &start,
        a.frames - 1,
        &opts,
    )
    .context("cannot simulate the control")?;
    let title = format!("{} — {label}", resolved.name);
    let frames = write_animation(&resolved.model, &traj, &title, &a.output)?;
    println!("wrote {frames} frames of {title} to {}", a.output.display());
    Ok(Outcome::Success)
}

/// Draw the motion `traj` of `model` into `path` (.gif: one frame per sample;
/// .svg: a stroboscopic picture); returns the number of frames.
pub fn write_animation(
    model: &Model,
    traj: &Trajectory,
    title: &str,
    path: &Path,
) -> Result<usize> {
    format(path, &[Format::Gif, Format::Svg])?;
    if let Model::Chaplygin(robot) = model {
        let start = traj
            .q
            .first()
            .and_then(|q| q.get(..4))
            .map(|q| [q[0], q[1], q[2], q[3]])
            .context("the trajectory is empty")?;
        let mut view = scene::chaplygin_view(robot, traj, start, None, 1)?;
        view.title = title.to_string();
        return Ok(nonholonomic_viz::write_maneuver(path, &view)?);
    }
    let frames = match model {
        Model::Src(m) => scene::src_frames(m, traj)?,
        _ => scene::planar_frames(traj)?,
    };
    Ok(nonholonomic_viz::write_scene(path, &frames.titled(title))?)
}

// ---------------------------------------------------------------------------
// Chaplygin sphere/top maneuvers.

/// At least this many trajectory intervals are simulated, so that trails
/// and curves are smooth whatever the number of frames.
const FINE_INTERVALS: usize = 480;

/// `animate --model chaplygin-*`: plan the maneuver (perturbative plan by
/// default, or exact planning on the full dynamics) and draw it.
fn run_chaplygin(a: &AnimateArgs) -> Result<Outcome> {
    if a.task.is_some() || a.control.is_some() || a.start.is_some() {
        bail!(
            "the Chaplygin models animate a maneuver from rest: give --zf and --xf (not --task/--control/--start)"
        );
    }
    let name = a.model.model.clone().unwrap_or_default();
    let resolved = resolve_model(&name, &[], &a.model.params)?;
    let robot = chaplygin::robot(&resolved)?;
    let mopts = chaplygin::maneuver(&a.maneuver, robot)?;
    let integ = chaplygin::integrator(1e-12)?;
    let method = a.method.unwrap_or(MethodArg::Perturbation);
    if !(robot.has_rotors() && robot.actuators() == 3) {
        bail!(
            "animate takes the maneuver's horizon from the perturbative plan, which needs three rotors (this model has {} actuators)",
            robot.actuators()
        );
    }
    if method == MethodArg::Perturbation && a.maneuver.initial.is_some() {
        bail!("--initial is an option of --method jacobian");
    }
    let intervals = a.frames - 1;
    let step = FINE_INTERVALS.div_ceil(intervals);
    let p = plan_perturbative(robot, &mopts)?;
    let (tr, label, outcome) = match method {
        MethodArg::Perturbation => {
            let tr = simulate_plan(robot, &p, &mopts.start, intervals * step, &integ)?;
            (
                tr,
                "perturbative plan (Sec. 6), simulated on the full dynamics".to_string(),
                Outcome::Success,
            )
        }
        MethodArg::Jacobian | MethodArg::Pinv | MethodArg::Damped => {
            // The defaults of `plan --method jacobian`.
            let mut opts = ExactOptions::new(robot, mopts.zf, mopts.xf, p.horizon);
            opts.start = mopts.start;
            opts.initial = chaplygin::initial_from(a.maneuver.initial);
            if method == MethodArg::Damped {
                opts.planner.method = Method::Damped;
            }
            let harmonics = opts.harmonics;
            let warm = Some(&p);
            let ex = plan_exact(robot, &opts, warm)?;
            let param = torque_basis(robot, p.horizon, harmonics)?;
            let mut q0 = robot.rest_state(&[0.0; 3], &[0.0; 2]);
            q0[..4].copy_from_slice(&mopts.start);
            let tr = sim::simulate(
                robot,
                &param,
                &ex.report.lambda,
                &q0,
                intervals * step,
                &integ.tightened(1e-2),
            )
            .context("re-simulating the plan failed")?;
            let status = ex.report.status;
            (
                tr,
                format!("exact plan ({status:?}, Jacobian pseudoinverse, {harmonics} harmonics)"),
                if status.is_success() {
                    Outcome::Success
                } else {
                    Outcome::NotConverged
                },
            )
        }
    };
    let r = maneuver_result(robot, &tr, &mopts.start, &mopts.zf, &mopts.xf, &tr.u);
    let params: Vec<String> = resolved
        .params
        .iter()
        .map(|(k, v)| format!("{k}={v}"))
        .collect();
    let title = format!(
        "{name}{} — {label}",
        if params.is_empty() {
            String::new()
        } else {
            format!(" ({})", params.join(", "))
        }
    );
    let goal_line = format!(
        "maneuver from rest: zf = ({}, {}, {}) rad, xf = ({}, {}) m; reached |(z, x)(T) − (zf, xf)| = {:.2e}",
        mopts.zf[0], mopts.zf[1], mopts.zf[2], mopts.xf[0], mopts.xf[1], r.configuration_error
    );
    let goal = ManeuverGoal {
        z: mopts.zf,
        x: mopts.xf,
    };
    let mut view = scene::chaplygin_view(robot, &tr, mopts.start, Some(goal), step)?;
    view.title = title.clone();
    view.subtitle = goal_line;
    let frames = nonholonomic_viz::write_maneuver(&a.output, &view)?;
    let what = if format(&a.output, &[Format::Gif]).is_ok() {
        format!("{frames} frames")
    } else {
        "one picture of the whole motion".to_string()
    };
    println!(
        "wrote {what} of {title} to {} (rotation drawn magnified ×{}; end error {:.2e})",
        a.output.display(),
        view.magnification,
        r.configuration_error
    );
    Ok(outcome)
}
