//! `nonholonomic simulate`.

use anyhow::{Result, bail};
use nonholonomic::param::Control;
use nonholonomic_models::api::{self, SimulateRequest};

use super::{CliResult, basis_spec, maneuver_spec, model_with_defaults, print};
use crate::Outcome;
use crate::args::SimulateArgs;
use crate::control::PlannedControl;
use crate::input;
use crate::output;

/// The control of `--control FILE` or `--coefficients`, if any.
fn control(a: &SimulateArgs, planned: Option<&PlannedControl>) -> Result<Option<Control>> {
    Ok(match (planned, &a.coefficients) {
        (Some(p), _) => {
            let c = p.control.clone();
            if let Some(flag) = a.basis.first_given() {
                bail!(
                    "the control file fixes the basis ({}); drop {flag}",
                    c.spec.name()
                );
            }
            if let Some(h) = a.horizon
                && (h - c.horizon).abs() > 1e-12 * h
            {
                bail!(
                    "--horizon {h} differs from the control file's horizon {}; drop --horizon",
                    c.horizon
                );
            }
            Some(c)
        }
        (None, Some(text)) => {
            let coefficients = text
                .split(';')
                .map(|row| input::vector("--coefficients", row))
                .collect::<Result<Vec<_>>>()?;
            Some(Control::new(
                basis_spec(&a.basis)?,
                a.horizon.unwrap_or(1.0),
                coefficients,
            ))
        }
        (None, None) => None,
    })
}

/// The model to simulate on: the one a plan file names (with its parameters),
/// which `--model`/`--param` may repeat but not contradict; else `--model`.
fn model(a: &SimulateArgs, planned: Option<&PlannedControl>) -> Result<api::Model> {
    let Some(PlannedControl {
        model: Some(name),
        params,
        ..
    }) = planned
    else {
        return model_with_defaults(&a.model);
    };
    let file = a
        .control
        .as_deref()
        .map_or_else(String::new, |p| p.display().to_string());
    if let Some(given) = &a.model.model
        && given != name
    {
        bail!(
            "the control in '{file}' was planned on model '{name}', not '{given}'; drop --model (or plan again on '{given}')"
        );
    }
    let params = params.clone().unwrap_or_default();
    let planned_on = api::Model::new(name, &params).cli()?;
    for (k, v) in input::params(&a.model.params)? {
        let with = api::Model::new(name, &[(k.clone(), v)]).cli()?;
        let file_value = params.iter().find(|(n, _)| *n == k).map(|(_, x)| *x);
        let same = match file_value {
            Some(x) => x == v,
            // Not overridden in the file: the default, which `with` changes
            // unless v is the default itself.
            None => api::Model::new(name, &[]).cli()?.system() == with.system(),
        };
        if !same {
            bail!(
                "the control in '{file}' was planned with {k} = {}; drop --param {k}={v} (or plan again with it)",
                file_value.map_or_else(|| "its default".to_string(), |x| x.to_string())
            );
        }
    }
    Ok(planned_on)
}

pub fn run(a: &SimulateArgs) -> Result<Outcome> {
    super::plan::check_outputs(a.trajectory.as_deref(), a.plot.as_deref())?;
    let planned = a
        .control
        .as_deref()
        .map(crate::control::read_planned)
        .transpose()?;
    let model = model(a, planned.as_ref())?;
    let start = match (&a.start, &planned) {
        (Some(t), _) => Some(input::vector("--start", t)?),
        // A task plan's start (a Chaplygin maneuver starts at rest).
        (None, Some(p)) if model.capabilities().tasks => p.start.clone(),
        _ => None,
    };
    let req = SimulateRequest {
        start,
        control: control(a, planned.as_ref())?,
        maneuver: maneuver_spec(&a.maneuver)?,
        rtol: a.rtol,
        samples: a.samples,
        times: None,
        trajectory: a.trajectory.is_some() || a.plot.is_some(),
    };
    let outcome = {
        let _spinner = crate::progress::Spinner::start("simulating");
        model.simulate(&req).cli()?
    };
    if let Some(s) = outcome.sampled() {
        output::write_sampled(s, a.trajectory.as_deref(), a.plot.as_deref())?;
    }
    print(&outcome, a.json)?;
    Ok(Outcome::Success)
}
