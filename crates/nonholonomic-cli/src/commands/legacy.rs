//! Helpers of the commands not yet moved onto the facade (animate, report):
//! resolved models and the Chaplygin maneuver options.
// TODO(issue 10): animate and report call `api::Model::plan` instead; then
// this module goes.

use std::path::Path;

use anyhow::{Context, Result, bail};
use nonholonomic::param::{BasisSpec, Parametrization};
use nonholonomic::sim::{IntegratorOptions, Trajectory};
use nonholonomic::system::ControlAffine;
use nonholonomic_models::chaplygin::ChaplyginRobot;
use nonholonomic_models::chaplygin::exact::InitialControl;
use nonholonomic_models::chaplygin::perturbation::PerturbationOptions;
use nonholonomic_models::registry::{self, Model};

use super::{CliResult, maneuver_spec};
use crate::args::{InitialArg, ManeuverArgs};
use crate::input;

/// A resolved model: its name, parameter overrides and the model itself.
pub struct Resolved {
    pub name: String,
    pub params: Vec<(String, f64)>,
    pub model: Model,
}

/// Build model `name` with the task's parameters, then the user's overrides.
pub fn resolve_model(
    name: &str,
    task_params: &[(String, f64)],
    user: &[String],
) -> Result<Resolved> {
    let mut params = task_params.to_vec();
    for (k, v) in input::params(user)? {
        match params.iter_mut().find(|(n, _)| *n == k) {
            Some(slot) => slot.1 = v,
            None => params.push((k, v)),
        }
    }
    let model = registry::build(name, &params)?;
    Ok(Resolved {
        name: name.to_string(),
        params,
        model,
    })
}

/// The parametrization of `spec` on [0, `horizon`] for `model`'s inputs.
pub fn parametrization(spec: BasisSpec, horizon: f64, model: &Model) -> Result<Parametrization> {
    let basis = spec.build(horizon).context("invalid control basis")?;
    Ok(Parametrization::new(basis, model.nu()))
}

/// Check the state vector `v` has the model's dimension.
pub fn check_state(what: &str, v: &[f64], model: &Model) -> Result<()> {
    if v.len() != model.nx() {
        bail!(
            "{what} has {} coordinates but the model has {} ({}); give {} comma-separated numbers",
            v.len(),
            model.nx(),
            model.state_names().join(", "),
            model.nx()
        );
    }
    Ok(())
}

/// Whether `--model` names a Chaplygin model.
pub fn is_chaplygin(name: Option<&str>) -> bool {
    name.is_some_and(|n| {
        nonholonomic_models::api::Model::new(n, &[]).is_ok_and(|m| m.capabilities().maneuvers)
    })
}

/// Reject the Chaplygin maneuver options on other models.
pub fn reject_maneuver_args(m: &ManeuverArgs) -> Result<()> {
    if let Some(field) = maneuver_spec(m)?.first_given() {
        bail!(
            "--{} is an option of the Chaplygin models (--model chaplygin-sphere|chaplygin-top)",
            field.replace('_', "-")
        );
    }
    Ok(())
}

pub fn robot(r: &Resolved) -> Result<&ChaplyginRobot> {
    match &r.model {
        Model::Chaplygin(b) => Ok(b),
        _ => bail!("model '{}' is not a Chaplygin model", r.name),
    }
}

/// The maneuver and perturbative-planner options from the command line.
pub fn maneuver(m: &ManeuverArgs, robot: &ChaplyginRobot) -> Result<PerturbationOptions> {
    let spec = maneuver_spec(m)?;
    Ok(nonholonomic_models::api::Maneuver::resolve(robot, &spec)
        .cli()?
        .perturbation_options())
}

pub fn integrator(rtol: f64) -> Result<IntegratorOptions> {
    if !(rtol.is_finite() && rtol > 0.0) {
        bail!("--rtol {rtol} must be a finite number > 0");
    }
    Ok(IntegratorOptions {
        rtol,
        atol: rtol,
        max_steps: 200_000,
    })
}

/// The exact planner's initial control named by `--initial` (default auto).
pub fn initial_from(arg: Option<InitialArg>) -> InitialControl {
    match arg {
        None | Some(InitialArg::Auto) => InitialControl::Auto,
        Some(InitialArg::Zero) => InitialControl::Zero,
        Some(InitialArg::Perturbative) => InitialControl::Perturbative,
    }
}

pub fn write_outputs(
    robot: &ChaplyginRobot,
    tr: &Trajectory,
    title: String,
    goal: Option<(&[f64; 3], &[f64; 2])>,
    csv: Option<&Path>,
    plot: Option<&Path>,
) -> Result<()> {
    let s = nonholonomic_models::api::paper_sampled(robot, tr, title, goal);
    crate::output::write_sampled(&s, csv, plot)
}
