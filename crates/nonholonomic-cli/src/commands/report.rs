//! `nonholonomic report`: one self-contained HTML page (images embedded as
//! data URIs, no network) with the task, the results, the time-response plot,
//! the animation and the command that reproduces it.

use std::fmt::Write as _;

use anyhow::{Context, Result};
use nonholonomic::param::BasisSpec;
use nonholonomic::plan::{self, PlannerOptions};
use nonholonomic::sim::{self, IntegratorOptions};
use nonholonomic::system::ControlAffine;
use nonholonomic_models::registry;
use nonholonomic_viz::{Page, PlotSpec};

use super::legacy::{parametrization, resolve_model};
use crate::Outcome;
use crate::args::ReportArgs;

pub(super) fn vec_str(v: &[f64]) -> String {
    let items: Vec<String> = v.iter().map(|x| format!("{x:.6}")).collect();
    format!("({})", items.join(", "))
}

pub fn run(a: &ReportArgs) -> Result<Outcome> {
    if super::legacy::is_chaplygin(a.model.as_deref()) {
        return super::chaplygin_report::run(a);
    }
    if let Some(m) = &a.model {
        anyhow::bail!(
            "report --model is for the Chaplygin models; for '{m}' give a built-in task with --task"
        );
    }
    super::legacy::reject_maneuver_args(&a.maneuver)?;
    let harmonics = a.harmonics.unwrap_or(2);
    let bt = registry::builtin_task(&a.task)?;
    let resolved = resolve_model(&bt.model, &bt.params, &a.params)?;
    let spec = BasisSpec::Fourier { harmonics };
    let param = parametrization(spec, bt.task.horizon, &resolved.model)?;
    let clock = std::time::Instant::now();
    let report = plan::plan(
        &resolved.model,
        &bt.task,
        &param,
        &PlannerOptions::default(),
    )?;
    let wall = clock.elapsed().as_secs_f64();
    let traj = sim::simulate(
        &resolved.model,
        &param,
        &report.lambda,
        &bt.task.start,
        200,
        &IntegratorOptions::default(),
    )
    .context("cannot simulate the planned control")?;
    std::fs::create_dir_all(&a.output)
        .with_context(|| format!("cannot create the folder '{}'", a.output.display()))?;
    let states = resolved.model.state_names();
    let plot_path = a.output.join("plan.png");
    let title = format!(
        "{} — task {} — {:?}",
        resolved.name, bt.task.name, report.status
    );
    let spec = PlotSpec::for_system(title, &resolved.model).with_goal(&bt.task.goal);
    nonholonomic_viz::write_plot(&plot_path, &traj, &spec)?;
    let anim_traj = sim::simulate(
        &resolved.model,
        &param,
        &report.lambda,
        &bt.task.start,
        47,
        &IntegratorOptions::default(),
    )
    .context("cannot simulate the planned control")?;
    let anim_path = a.output.join("animation.gif");
    super::animate::write_animation(
        &resolved.model,
        &anim_traj,
        &format!("{} — task {}", resolved.name, bt.task.name),
        &anim_path,
    )?;
    let params: Vec<String> = resolved
        .params
        .iter()
        .map(|(k, v)| format!("{k}={v}"))
        .collect();
    let mut command = format!(
        "nonholonomic report --task {} --harmonics {}",
        bt.task.name, harmonics
    );
    for p in &a.params {
        let _ = write!(command, " --param {p}");
    }
    let _ = write!(command, " --output {}", a.output.display());
    let rows = [
        (
            "status",
            format!("{:?} — {}", report.status, report.message),
        ),
        ("iterations", report.iterations.to_string()),
        ("end-point error", format!("{:.3e}", report.endpoint_error)),
        ("final state", vec_str(&report.final_state)),
        ("control energy", format!("{:.6}", report.control_energy)),
        (
            "σ(J) min / max",
            format!("{:.4e} / {:.4e}", report.sigma_min, report.sigma_max),
        ),
        ("planning time", format!("{:.3} ms", wall * 1e3)),
    ];
    let task_rows = [
        (
            "model",
            format!("{} ({})", resolved.name, params.join(", ")),
        ),
        ("state", states.join(", ")),
        ("start", vec_str(&bt.task.start)),
        ("goal", vec_str(&bt.task.goal)),
        ("horizon", format!("{} s", bt.task.horizon)),
        (
            "control",
            format!(
                "Fourier basis, {harmonics} harmonics, {} coefficients",
                param.n_params()
            ),
        ),
    ];
    let mut html = Page::new(format!("nonholonomic report: {}", bt.task.name));
    html.heading(
        1,
        &format!("Motion plan: task {} on {}", bt.task.name, resolved.name),
    )
    .heading(2, "Task")
    .table(&task_rows)
    .heading(2, "Result")
    .table(&rows)
    .heading(2, "Time responses");
    html.image_file("plot", "states and controls against time", &plot_path)?
        .heading(2, "Motion");
    html.image_file("animation", "animation of the motion", &anim_path)?
        .heading(2, "Reproduce")
        .command(&command);
    let page = a.output.join("index.html");
    html.write(&page)?;
    println!(
        "wrote {} ({:?}, error {:.2e})",
        page.display(),
        report.status,
        report.endpoint_error
    );
    Ok(if report.status.is_success() {
        Outcome::Success
    } else {
        Outcome::NotConverged
    })
}
