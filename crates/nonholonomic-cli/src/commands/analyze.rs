//! `nonholonomic analyze`.

use anyhow::Result;
use nonholonomic_models::api::{ActuatorCase, AnalyzeRequest};

use super::{CliResult, fixed_opt, model_with_defaults, print};
use crate::Outcome;
use crate::args::{ActuatorsArg, AnalyzeArgs};
use crate::input;

pub fn run(a: &AnalyzeArgs) -> Result<Outcome> {
    let model = model_with_defaults(&a.model)?;
    let req = AnalyzeRequest {
        at: a
            .at
            .as_deref()
            .map(|t| input::vector("--at", t))
            .transpose()?,
        depth: a.depth,
        rank_tol: a.rank_tol,
        actuators: match a.actuators {
            ActuatorsArg::Model => ActuatorCase::Model,
            ActuatorsArg::TwoRotors => ActuatorCase::TwoRotors,
            ActuatorsArg::OneSlider => ActuatorCase::OneSlider,
            ActuatorsArg::TwoSliders => ActuatorCase::TwoSliders,
        },
        slider_axis: fixed_opt::<3>("--slider-axis", &a.slider_axis)?,
        gamma_e: fixed_opt::<3>("--gamma-e", &a.gamma_e)?,
    };
    print(&model.analyze(&req).cli()?, a.json)?;
    Ok(Outcome::Success)
}
