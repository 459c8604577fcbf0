//! `nonholonomic normal-form`.

use anyhow::Result;
use nonholonomic_models::api::{self, NormalFormRequest};

use super::{CliResult, print};
use crate::Outcome;
use crate::args::NormalFormArgs;
use crate::input;

pub fn run(a: &NormalFormArgs) -> Result<Outcome> {
    let user = input::params(&a.model.params)?;
    let name = a.model.model.as_deref().unwrap_or("src-manipulator");
    let model = api::Model::new(name, &user).cli()?;
    let req = NormalFormRequest {
        at: a
            .at
            .as_deref()
            .map(|t| input::vector("--at", t))
            .transpose()?,
        form: a.form,
    };
    print(&model.normal_form(&req).cli()?, a.json)?;
    Ok(Outcome::Success)
}
