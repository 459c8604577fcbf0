//! `nonholonomic simulate`.

use anyhow::{Result, bail};
use nonholonomic::param::Control;
use nonholonomic_models::api::SimulateRequest;

use super::{CliResult, basis_spec, maneuver_spec, model_with_defaults, print};
use crate::Outcome;
use crate::args::SimulateArgs;
use crate::input;
use crate::output;

/// The control of `--control FILE` or `--coefficients`, if any.
fn control(a: &SimulateArgs) -> Result<Option<Control>> {
    Ok(match (&a.control, &a.coefficients) {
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
            Some(c)
        }
        (None, Some(text)) => {
            let coefficients = text
                .split(';')
                .map(|row| input::vector("--coefficients", row))
                .collect::<Result<Vec<_>>>()?;
            Some(Control::new(
                basis_spec(&a.basis),
                a.horizon.unwrap_or(1.0),
                coefficients,
            ))
        }
        (None, None) => None,
    })
}

pub fn run(a: &SimulateArgs) -> Result<Outcome> {
    let model = model_with_defaults(&a.model)?;
    let req = SimulateRequest {
        start: a
            .start
            .as_deref()
            .map(|t| input::vector("--start", t))
            .transpose()?,
        control: control(a)?,
        maneuver: maneuver_spec(&a.maneuver)?,
        rtol: a.rtol,
        samples: a.samples,
        trajectory: a.trajectory.is_some() || a.plot.is_some(),
    };
    let outcome = model.simulate(&req).cli()?;
    if let Some(s) = outcome.sampled() {
        output::write_sampled(s, a.trajectory.as_deref(), a.plot.as_deref())?;
    }
    print(&outcome, a.json)?;
    Ok(Outcome::Success)
}
