//! `nonholonomic simulate`.

use anyhow::{Context, Result, bail};
use nonholonomic::sim::{self, IntegratorOptions};
use nonholonomic::system::ControlAffine;
use nonholonomic_models::registry;

use super::{basis_spec, check_state, parametrization, resolve_model};
use crate::Outcome;
use crate::args::SimulateArgs;
use crate::input;
use crate::output;
use nonholonomic::param::Control;

pub fn run(a: &SimulateArgs) -> Result<Outcome> {
    if super::chaplygin::is_chaplygin(a.model.model.as_deref()) {
        return super::chaplygin::simulate(a);
    }
    super::chaplygin::reject_maneuver_args(&a.maneuver)?;
    let name = a
        .model
        .model
        .clone()
        .unwrap_or_else(|| "src-manipulator".into());
    registry::build(&name, &[])?;
    let default = registry::default_task(&name);
    let task_params = default
        .as_ref()
        .map(|t| t.params.clone())
        .unwrap_or_default();
    let resolved = resolve_model(&name, &task_params, &a.model.params)?;
    let start = match (&a.start, &default) {
        (Some(text), _) => input::vector("start", text)?,
        (None, Some(t)) => t.task.start.clone(),
        (None, None) => bail!("model '{name}' has no default start; give --start"),
    };
    check_state("--start", &start, &resolved.model)?;
    if !(a.rtol.is_finite() && a.rtol > 0.0) {
        bail!("--rtol {} must be a finite number > 0", a.rtol);
    }
    if a.samples == 0 {
        bail!("--samples must be at least 1");
    }
    let control = match (&a.control, &a.coefficients) {
        (Some(path), _) => {
            let c = crate::control::read(path)?;
            if let Some(h) = a.horizon
                && (h - c.horizon).abs() > 1e-12 * h
            {
                bail!(
                    "--horizon {h} differs from the control file's horizon {}; drop --horizon",
                    c.horizon
                );
            }
            c
        }
        (None, Some(text)) => {
            let coefficients = text
                .split(';')
                .map(|row| input::vector("--coefficients", row))
                .collect::<Result<Vec<_>>>()?;
            Control::new(basis_spec(&a.basis), a.horizon.unwrap_or(1.0), coefficients)
        }
        (None, None) => {
            bail!("give the control: --control FILE.json or --coefficients \"a,b,...;c,d,...\"")
        }
    };
    if !(control.horizon.is_finite() && control.horizon > 0.0) {
        bail!(
            "the horizon {} must be a finite number > 0 (seconds)",
            control.horizon
        );
    }
    let spec = control.spec;
    let param = parametrization(spec, control.horizon, &resolved.model)?;
    let m = resolved.model.nu();
    let p = param.basis().len();
    if control.coefficients.len() != m || control.coefficients.iter().any(|c| c.len() != p) {
        let got: Vec<String> = control
            .coefficients
            .iter()
            .map(|c| c.len().to_string())
            .collect();
        bail!(
            "the control needs {m} lists of {p} coefficients ({} inputs, {} basis functions) but has lists of length [{}]",
            m,
            p,
            got.join(", ")
        );
    }
    let lambda = control.coefficients.concat();
    if let Some(v) = lambda.iter().find(|v| !v.is_finite()) {
        bail!("the control coefficients contain a non-finite value ({v})");
    }
    let opts = IntegratorOptions {
        rtol: a.rtol,
        atol: a.rtol,
        ..IntegratorOptions::default()
    };
    let traj = sim::simulate(&resolved.model, &param, &lambda, &start, a.samples, &opts)
        .context("the simulation failed")?;
    if let Some(path) = &a.trajectory {
        output::write_csv(path, &resolved.model, &traj)?;
    }
    if let Some(path) = &a.plot {
        let title = format!(
            "{} — simulation over [0, {}] s",
            resolved.name, control.horizon
        );
        let spec = nonholonomic_viz::PlotSpec::for_system(title, &resolved.model);
        nonholonomic_viz::write_plot(path, &traj, &spec)?;
    }
    let energy = param.energy(&lambda);
    if a.json {
        output::print_simulate_json(&resolved, &start, &control, &traj, energy)?;
    } else {
        output::print_simulate_summary(&resolved, &start, &control, &traj, energy);
    }
    Ok(Outcome::Success)
}
