//! `nonholonomic report`: one self-contained HTML page (images embedded as
//! data URIs, no network) with the problem, the results of every planner
//! the model has (a Chaplygin model: the perturbative plan of Sec. 6 and the
//! exact plan side by side), their time responses, the animation and the
//! command that reproduces it.

use std::fmt::Write as _;

use anyhow::{Context, Result, bail};
use nonholonomic::param::BasisSpec;
use nonholonomic_models::api::{self, PlanRequest};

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
    let base = PlanRequest {
        basis: a
            .harmonics
            .map(|harmonics| BasisSpec::Fourier { harmonics }),
        maneuver: maneuver_spec(&a.maneuver)?,
        ..task
            .as_ref()
            .map_or_else(PlanRequest::default, PlanRequest::for_task)
    };
    let what = task
        .as_ref()
        .map_or_else(|| model.name().to_string(), |t| t.name.clone());
    let spinner = crate::progress::Spinner::start("planning and drawing the report");
    let report = nonholonomic_viz::write_report(&model, &base, &what, &a.output, &command(a))
        .map_err(|e| match e {
            nonholonomic_viz::ReportError::Api(e) => super::cli_error(e),
            other => anyhow::Error::new(other),
        })?;
    drop(spinner);
    let last = report.last().context("no plan")?;
    crate::outln!(
        "wrote {} ({}, error {:.2e})",
        report.page.display(),
        last.label(),
        last.endpoint_error()
    )?;
    Ok(if last.succeeded() {
        Outcome::Success
    } else {
        Outcome::NotConverged
    })
}
