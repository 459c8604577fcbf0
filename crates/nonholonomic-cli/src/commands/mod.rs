//! The subcommands, each turning validated arguments into library calls.

mod analyze;
mod animate;
mod chaplygin;
mod chaplygin_report;
mod check_model;
mod models;
mod normal_form;
mod plan;
mod report;
mod simulate;
mod singularity;

use anyhow::{Context, Result};
use nonholonomic::param::{BasisSpec, Parametrization};
use nonholonomic::system::ControlAffine;
use nonholonomic_models::registry::{self, Model};

use crate::Outcome;
use crate::args::{BasisArg, BasisArgs, Cli, Command};
use crate::input;

/// Run the parsed command line.
pub fn run(cli: Cli) -> Result<Outcome> {
    match cli.command {
        Command::Models { json } => models::run(json),
        Command::Plan(a) => plan::run(&a),
        Command::Simulate(a) => simulate::run(&a),
        Command::Analyze(a) => analyze::run(&a),
        Command::Singularity(a) => singularity::run(&a),
        Command::NormalForm(a) => normal_form::run(&a),
        Command::Animate(a) => animate::run(&a),
        Command::Report(a) => report::run(&a),
        Command::CheckModel { file, params, json } => check_model::run(&file, &params, json),
    }
}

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

/// The basis chosen on the command line.
pub fn basis_spec(b: &BasisArgs) -> BasisSpec {
    match b.basis {
        BasisArg::Fourier => BasisSpec::Fourier {
            harmonics: b.harmonics.unwrap_or(2),
        },
        BasisArg::Legendre => BasisSpec::Legendre { degree: b.degree },
        BasisArg::PiecewiseConstant => BasisSpec::PiecewiseConstant {
            segments: b.segments,
        },
        BasisArg::PiecewiseLinear => BasisSpec::PiecewiseLinear {
            segments: b.segments,
        },
    }
}

/// The parametrization of `spec` on [0, `horizon`] for `model`'s inputs.
pub fn parametrization(spec: BasisSpec, horizon: f64, model: &Model) -> Result<Parametrization> {
    let basis = spec.build(horizon).context("invalid control basis")?;
    Ok(Parametrization::new(basis, model.nu()))
}

/// Check the state vector `v` has the model's dimension.
pub fn check_state(what: &str, v: &[f64], model: &Model) -> Result<()> {
    if v.len() != model.nx() {
        anyhow::bail!(
            "{what} has {} coordinates but the model has {} ({}); give {} comma-separated numbers",
            v.len(),
            model.nx(),
            model.state_names().join(", "),
            model.nx()
        );
    }
    Ok(())
}
