//! `nonholonomic singularity`.

use std::io::Write;

use anyhow::{Context, Result, bail};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use nonholonomic_models::api::{ControlFamily, GridRequest, SingularityRequest};
use serde_json::json;

use super::{CliResult, basis_request, model_with_defaults, print};
use crate::Outcome;
use crate::args::SingularityArgs;
use crate::input;
use crate::output;
use nonholonomic_viz::Format;

fn range(flag: &str, text: &str) -> Result<(f64, f64, usize)> {
    let parts: Vec<&str> = text.split(':').collect();
    if parts.len() != 3 {
        bail!("{flag} '{text}' must be FROM:TO:N, e.g. 0:6.283:100");
    }
    let from = input::number(flag, parts[0])?;
    let to = input::number(flag, parts[1])?;
    let n: usize = parts[2]
        .trim()
        .parse()
        .ok()
        .filter(|&n: &usize| n >= 1)
        .with_context(|| format!("{flag}: N = '{}' must be a whole number ≥ 1", parts[2]))?;
    Ok((from, to, n))
}

pub fn run(a: &SingularityArgs) -> Result<Outcome> {
    let model = model_with_defaults(&a.model)?;
    let req = SingularityRequest {
        start: a
            .start
            .as_deref()
            .map(|t| input::vector("--start", t))
            .transpose()?,
        horizon: a.horizon,
        basis: basis_request(&a.basis)?,
        control: a.control.as_deref().map(crate::control::read).transpose()?,
        family: a
            .family
            .as_deref()
            .map(ControlFamily::parse)
            .transpose()
            .cli()?,
        rank_tol: a.rank_tol,
    };
    if !a.grid {
        print(&model.singularity(&req).cli()?, a.json)?;
        return Ok(Outcome::Success);
    }
    output::check_output("--output", &a.output, &[])?;
    if let Some(p) = &a.plot {
        output::check_output("--plot", p, &[Format::Svg, Format::Png])?;
    }
    let grid = GridRequest {
        coordinate_range: range("--grid-range", &a.grid_range)?,
        param_range: range("--grid-param-range", &a.grid_param_range)?,
        coordinate: a.grid_coordinate,
        param: a.grid_param.clone(),
        control: req,
    };
    let n = grid.coordinate_range.2 * grid.param_range.2;
    let bar = ProgressBar::new(n as u64);
    if a.quiet || a.json {
        bar.set_draw_target(ProgressDrawTarget::hidden());
    }
    bar.set_style(
        ProgressStyle::with_template("{bar:40} {pos}/{len} grid points ({eta} left)")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    let map = model.singularity_grid(&grid, &|| bar.inc(1)).cli()?;
    bar.finish_and_clear();
    output::write_atomically(&a.output, |tmp| {
        let file = std::fs::File::create(tmp)
            .with_context(|| format!("cannot create '{}'", a.output.display()))?;
        let mut w = std::io::BufWriter::new(file);
        writeln!(
            w,
            "{},{},gramian_sigma_min,ratio",
            map.coordinate_name, map.param
        )?;
        for c in &map.cells {
            writeln!(
                w,
                "{:.17e},{:.17e},{:.17e},{:.17e}",
                c.coordinate, c.param, c.sigma_min, c.ratio
            )?;
        }
        w.flush()
            .with_context(|| format!("cannot write '{}'", a.output.display()))
    })?;
    if let Some(plot) = &a.plot {
        output::write_atomically(plot, |tmp| {
            Ok(nonholonomic_viz::write_sigma_map(tmp, &map)?)
        })?;
    }
    if a.json {
        crate::outln!(
            "{}",
            json!({"grid_points": map.grid_points, "singular_points": map.singular_points, "output": a.output})
        )?;
    } else {
        crate::outln!(
            "wrote {} grid points ({} singular) to {}",
            map.grid_points,
            map.singular_points,
            a.output.display()
        )?;
    }
    Ok(Outcome::Success)
}
