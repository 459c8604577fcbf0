//! `nonholonomic report`: one self-contained HTML page (images embedded as
//! data URIs, no network) with the problem, the results of every planner
//! the model has (a Chaplygin model: the perturbative plan of Sec. 6 and the
//! exact plan side by side), their time responses, the animation and the
//! command that reproduces it.

use std::fmt::Write as _;

use anyhow::{Context, Result, bail};
use nonholonomic::param::BasisSpec;
use nonholonomic_models::api::{self, AnimateRequest, PlanMethod, PlanRequest};
use nonholonomic_viz::Page;

use super::{CliResult, maneuver_spec};
use crate::Outcome;
use crate::args::ReportArgs;
use crate::input;

/// The command that reproduces the page, from the arguments given.
fn command(a: &ReportArgs) -> String {
    let mut c = String::from("nonholonomic report");
    match &a.model {
        Some(m) => {
            let _ = write!(c, " --model {m}");
        }
        None => {
            let _ = write!(c, " --task {}", a.task);
        }
    }
    if let Some(h) = a.harmonics {
        let _ = write!(c, " --harmonics {h}");
    }
    for p in &a.params {
        let _ = write!(c, " --param {p}");
    }
    let m = &a.maneuver;
    for (flag, v) in [
        ("--zf", &m.zf),
        ("--xf", &m.xf),
        ("--x-tilde-3", &m.x_tilde_3),
        ("--k", &m.k),
        ("--omega-v", &m.omega_v),
        ("--omega-tilde", &m.omega_tilde),
    ] {
        if let Some(v) = v {
            let _ = write!(c, " {flag}={v}");
        }
    }
    let _ = write!(c, " --output {}", a.output.display());
    c
}

pub fn run(a: &ReportArgs) -> Result<Outcome> {
    std::fs::create_dir_all(&a.output)
        .with_context(|| format!("cannot create the folder '{}'", a.output.display()))?;
    let user = input::params(&a.params)?;
    let (model, task) = match &a.model {
        Some(m) => {
            let model = api::Model::new(m, &user).cli()?;
            if !model.capabilities().maneuvers {
                bail!(
                    "report --model is for the Chaplygin models; for '{m}' give a built-in task with --task"
                );
            }
            (model, None)
        }
        None => {
            let (m, t) = api::Model::for_task(&a.task, &user).cli()?;
            (m, Some(t))
        }
    };
    let caps = model.capabilities();
    let base = PlanRequest {
        basis: a
            .harmonics
            .map(|harmonics| BasisSpec::Fourier { harmonics }),
        maneuver: maneuver_spec(&a.maneuver)?,
        trajectory: true,
        samples: 400,
        ..task
            .as_ref()
            .map_or_else(PlanRequest::default, PlanRequest::for_task)
    };
    let methods = if caps.perturbative_planner {
        vec![PlanMethod::Perturbation, PlanMethod::Jacobian]
    } else if caps.maneuvers {
        vec![PlanMethod::Jacobian]
    } else {
        vec![PlanMethod::Pinv]
    };
    let mut outcomes = Vec::new();
    let mut plots = Vec::new();
    for (i, &method) in methods.iter().enumerate() {
        let outcome = model
            .plan(&PlanRequest {
                method,
                ..base.clone()
            })
            .cli()?;
        let path = a.output.join(format!("plan{i}.png"));
        if let Some(s) = outcome.sampled() {
            crate::output::write_sampled(s, None, Some(&path))?;
            plots.push((outcome.label(), path));
        }
        outcomes.push(outcome);
    }
    let last = outcomes.last().context("no plan")?;
    let anim_path = a.output.join("animation.gif");
    let anim = model
        .animate(&AnimateRequest {
            plan: PlanRequest {
                trajectory: false,
                ..base.clone()
            },
            method: caps.maneuvers.then(|| methods[methods.len() - 1]),
            frames: 48,
            ..AnimateRequest::default()
        })
        .cli()?;
    super::animate::write(&anim, &anim_path)?;
    let names: Vec<String> = outcomes.iter().map(api::PlanOutcome::label).collect();
    let rows: Vec<(String, Vec<String>)> = last
        .result_rows()
        .into_iter()
        .enumerate()
        .map(|(k, (label, _))| {
            let cells = outcomes
                .iter()
                .map(|o| {
                    o.result_rows()
                        .get(k)
                        .map(|r| r.1.clone())
                        .unwrap_or_default()
                })
                .collect();
            (label, cells)
        })
        .collect();
    let what = task
        .as_ref()
        .map_or_else(|| model.name().to_string(), |t| t.name.clone());
    let mut html = Page::new(format!("nonholonomic report: {what}"));
    html.heading(1, &format!("Motion plan: {what} on {}", model.name()))
        .heading(2, "Problem")
        .table(&last.problem_rows())
        .heading(2, "Results")
        .column_table(&names, &rows)
        .heading(2, "Time responses");
    for (i, (caption, path)) in plots.iter().enumerate() {
        html.heading(3, caption);
        html.image_file(&format!("plot{i}"), caption, path)?;
    }
    html.heading(2, &format!("Motion ({})", anim.title));
    html.image_file("animation", "animation of the motion", &anim_path)?
        .heading(2, "Reproduce")
        .command(&command(a));
    let page = a.output.join("index.html");
    crate::output::write_atomically(&page, |tmp| Ok(html.write(tmp)?))?;
    crate::outln!(
        "wrote {} ({}, error {:.2e})",
        page.display(),
        last.label(),
        last.endpoint_error()
    )?;
    Ok(if last.succeeded() {
        Outcome::Success
    } else {
        Outcome::NotConverged
    })
}
