//! `nonholonomic report`: one self-contained HTML page (images embedded as
//! data URIs, no network) with the task, the results, the time-response plot,
//! the animation and the command that reproduces it.

use std::fmt::Write as _;

use anyhow::{Context, Result};
use base64::Engine;
use nonholonomic::param::BasisSpec;
use nonholonomic::plan::{self, PlannerOptions};
use nonholonomic::sim::{self, IntegratorOptions};
use nonholonomic::system::ControlAffine;
use nonholonomic_models::registry;

use super::legacy::{parametrization, resolve_model};
use crate::Outcome;
use crate::args::ReportArgs;
use crate::plot::{self, PlotSpec};

pub(super) fn escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

pub(super) fn vec_str(v: &[f64]) -> String {
    let items: Vec<String> = v.iter().map(|x| format!("{x:.6}")).collect();
    format!("({})", items.join(", "))
}

/// The bytes of `p` as base64 (for data URIs).
pub(super) fn b64(p: &std::path::Path) -> Result<String> {
    let bytes = std::fs::read(p).with_context(|| format!("cannot read '{}'", p.display()))?;
    Ok(base64::engine::general_purpose::STANDARD.encode(bytes))
}

/// A self-contained page around `body`: the style, and an onload check that
/// sets `data-images="ok"` on the body when every image decoded (tested in a
/// headless browser).
pub(super) fn html_page(title: &str, body: &str) -> String {
    format!(
        r#"<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>{title}</title>
<style>body{{font-family:sans-serif;max-width:1050px;margin:2em auto;color:#222}}
table{{border-collapse:collapse;margin:1em 0}}td,th{{border:1px solid #bbb;padding:4px 10px;text-align:left}}
code{{background:#f3f3f3;padding:2px 5px}}img{{max-width:100%;border:1px solid #ddd}}</style></head>
<body data-images="pending">
{body}
<script>
window.addEventListener("load", function () {{
  var imgs = Array.prototype.slice.call(document.images);
  var ok = imgs.length > 0 && imgs.every(function (i) {{ return i.complete && i.naturalWidth > 0; }});
  document.body.setAttribute("data-images", ok ? "ok" : "broken");
}});
</script>
</body></html>
"#,
        title = escape(title),
    )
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
    let (states, inputs) = (resolved.model.state_names(), resolved.model.input_names());
    let plot_path = a.output.join("plan.png");
    let title = format!(
        "{} — task {} — {:?}",
        resolved.name, bt.task.name, report.status
    );
    plot::write(
        &plot_path,
        &traj,
        &PlotSpec {
            title: title.clone(),
            states: &states,
            inputs: &inputs,
            goal: Some(&bt.task.goal),
        },
    )?;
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
    let mut html = String::new();
    let _ = write!(
        html,
        r#"<h1>Motion plan: task {task} on {model}</h1>
<h2>Task</h2>
<table><tr><th>model</th><td>{model} ({params})</td></tr>
<tr><th>state</th><td>{names}</td></tr>
<tr><th>start</th><td>{start}</td></tr><tr><th>goal</th><td>{goal}</td></tr>
<tr><th>horizon</th><td>{horizon} s</td></tr><tr><th>control</th><td>Fourier basis, {nh} harmonics, {np} coefficients</td></tr></table>
<h2>Result</h2><table>"#,
        task = escape(&bt.task.name),
        model = escape(&resolved.name),
        params = escape(&params.join(", ")),
        names = escape(&states.join(", ")),
        start = vec_str(&bt.task.start),
        goal = vec_str(&bt.task.goal),
        horizon = bt.task.horizon,
        nh = harmonics,
        np = param.n_params(),
    );
    for (k, v) in rows {
        let _ = write!(
            html,
            "<tr><th>{}</th><td>{}</td></tr>",
            escape(k),
            escape(&v)
        );
    }
    let _ = write!(
        html,
        r#"</table>
<h2>Time responses</h2><img id="plot" alt="states and controls against time" src="data:image/png;base64,{plot}">
<h2>Motion</h2><img id="animation" alt="animation of the motion" src="data:image/gif;base64,{anim}">
<h2>Reproduce</h2><p><code>{command}</code></p>
"#,
        plot = b64(&plot_path)?,
        anim = b64(&anim_path)?,
        command = escape(&command),
    );
    let html = html_page(&format!("nonholonomic report: {}", bt.task.name), &html);
    let page = a.output.join("index.html");
    std::fs::write(&page, html).with_context(|| format!("cannot write '{}'", page.display()))?;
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
