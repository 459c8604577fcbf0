//! `nonholonomic check-model FILE`.

use std::path::Path;

use anyhow::{Result, bail};
use nonholonomic_models::api;

use super::{CliResult, print};
use crate::Outcome;
use crate::input;

pub fn run(file: &Path, params: &[String], as_json: bool) -> Result<Outcome> {
    let Some(name) = file.to_str() else {
        bail!("the file name '{}' is not valid UTF-8", file.display());
    };
    if !name.ends_with(".toml") {
        bail!("'{name}' is not a model file; give a path ending in .toml");
    }
    let overrides = input::params(params)?;
    let model = api::Model::new(name, &overrides).cli()?;
    print(&model.check().cli()?, as_json)?;
    Ok(Outcome::Success)
}
