//! `nonholonomic singularity`.

use std::io::Write;

use anyhow::{Context, Result, bail};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use nonholonomic::analysis::{SingularityOptions, configuration_singularity};
use nonholonomic::param::Parametrization;
use nonholonomic::system::ControlAffine;
use nonholonomic_models::SingularFamily;
use nonholonomic_models::registry::{self, Model};
use rayon::prelude::*;
use serde_json::json;

use super::{basis_spec, check_state, parametrization, resolve_model};
use crate::Outcome;
use crate::args::SingularityArgs;
use crate::input;

/// The control coefficients for `--control` / `--family` on `model`.
fn control(a: &SingularityArgs, model: &Model, param: &Parametrization) -> Result<Vec<f64>> {
    if let Some(path) = &a.control {
        let c = crate::control::read(path)?;
        if c.spec != basis_spec(&a.basis) || (c.horizon - a.horizon).abs() > 1e-12 * a.horizon {
            bail!(
                "the control in '{}' is a {} control on [0, {}]; pass the matching --basis/--harmonics/--horizon",
                path.display(),
                c.spec.name(),
                c.horizon
            );
        }
        let l = c.coefficients.concat();
        if l.len() != param.n_params() {
            bail!(
                "the control has {} coefficients but the model needs {}",
                l.len(),
                param.n_params()
            );
        }
        return Ok(l);
    }
    let family = a.family.as_deref().unwrap_or("zero");
    let f = match family {
        "zero" => return Ok(vec![0.0; param.n_params()]),
        "loop" => {
            // A generic control: input 2k follows √2 sin(2πt/T), input 2k+1 √2 cos(2πt/T).
            let t_end = param.horizon();
            return Ok(param.project(|t, u| {
                let w = 2.0 * std::f64::consts::PI * t / t_end;
                for (j, uj) in u.iter_mut().enumerate() {
                    *uj = std::f64::consts::SQRT_2 * if j % 2 == 0 { w.sin() } else { w.cos() };
                }
            }));
        }
        "corollary2-case1" => SingularFamily::Case1,
        "corollary2-case2" => SingularFamily::Case2,
        other => bail!(
            "unknown control family '{other}'; use zero, loop, corollary2-case1 or corollary2-case2"
        ),
    };
    match model {
        Model::Src(m) => m.singular_control(f, param).with_context(|| {
            format!("family '{family}' is defined for form (27), model src-manipulator")
        }),
        _ => bail!("family '{family}' is defined for model src-manipulator only"),
    }
}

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

fn points(from: f64, to: f64, n: usize) -> Vec<f64> {
    if n == 1 {
        return vec![from];
    }
    (0..n)
        .map(|i| from + (to - from) * i as f64 / (n - 1) as f64)
        .collect()
}

pub fn run(a: &SingularityArgs) -> Result<Outcome> {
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
        (Some(text), _) => input::vector("--start", text)?,
        (None, Some(t)) => t.task.start.clone(),
        (None, None) => bail!("model '{name}' has no default start; give --start"),
    };
    check_state("--start", &start, &resolved.model)?;
    if !(a.horizon.is_finite() && a.horizon > 0.0) {
        bail!(
            "--horizon {} must be a finite number > 0 (seconds)",
            a.horizon
        );
    }
    if !(a.rank_tol > 0.0 && a.rank_tol < 1.0) {
        bail!("--rank-tol {} must be in (0, 1)", a.rank_tol);
    }
    let param = parametrization(basis_spec(&a.basis), a.horizon, &resolved.model)?;
    let opts = SingularityOptions {
        rank_tol: a.rank_tol,
        ..SingularityOptions::default()
    };
    if a.grid {
        return grid(a, &resolved.params, &name, &start, &param, &opts);
    }
    let lambda = control(a, &resolved.model, &param)?;
    let r = configuration_singularity(&resolved.model, &param, &lambda, &start, &opts)?;
    if a.json {
        let v = json!({
            "model": resolved.name,
            "start": start,
            "horizon": a.horizon,
            "family": a.family.as_deref().unwrap_or(if a.control.is_some() { "file" } else { "zero" }),
            "gramian_singular_values": r.gramian_singular_values,
            "ratio": r.ratio,
            "rank_tol": a.rank_tol,
            "singular": r.singular,
            "adjoint_final": r.adjoint_final,
            "adjoint_initial": r.adjoint_initial,
            "extremal": r.extremal,
        });
        println!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        let sv: Vec<String> = r
            .gramian_singular_values
            .iter()
            .map(|x| format!("{x:.4e}"))
            .collect();
        println!(
            "nonholonomic singularity: {} from {:?}, T = {}",
            resolved.name, start, a.horizon
        );
        println!(
            "  Gramian (7) singular values: [{}]; λ_min/λ_max = {:.3e}",
            sv.join(", "),
            r.ratio
        );
        println!(
            "  {} (tolerance {:.0e})",
            if r.singular {
                "singular control (configuration singularity)"
            } else {
                "regular control"
            },
            a.rank_tol
        );
        if let (Some(p), Some(x)) = (&r.adjoint_final, &r.extremal) {
            println!("  adjoint p(T) = {p:?}");
            println!(
                "  singular extremal: max |pᵀG| = {:.1e}, H = pᵀf varies by {:.1e}",
                x.max_p_g, x.hamiltonian_variation
            );
        }
    }
    Ok(Outcome::Success)
}

fn grid(
    a: &SingularityArgs,
    base_params: &[(String, f64)],
    name: &str,
    start: &[f64],
    param: &Parametrization,
    opts: &SingularityOptions,
) -> Result<Outcome> {
    let (c0, c1, nc) = range("--grid-range", &a.grid_range)?;
    let (p0, p1, np) = range("--grid-param-range", &a.grid_param_range)?;
    if a.grid_coordinate >= start.len() {
        bail!(
            "--grid-coordinate {} must be below the state dimension {}",
            a.grid_coordinate,
            start.len()
        );
    }
    // Validate the parameter name once.
    let mut probe = base_params.to_vec();
    probe.retain(|(k, _)| *k != a.grid_param);
    probe.push((a.grid_param.clone(), p0));
    let probe_model = registry::build(name, &probe)?;
    control(a, &probe_model, param)?;
    let cells: Vec<(f64, f64)> = points(p0, p1, np)
        .into_iter()
        .flat_map(|pv| points(c0, c1, nc).into_iter().map(move |cv| (pv, cv)))
        .collect();
    let bar = ProgressBar::new(cells.len() as u64);
    if a.quiet || a.json {
        bar.set_draw_target(ProgressDrawTarget::hidden());
    }
    bar.set_style(
        ProgressStyle::with_template("{bar:40} {pos}/{len} grid points ({eta} left)")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    let results: Vec<Result<(f64, f64, f64, f64)>> = cells
        .par_iter()
        .map(|&(pv, cv)| {
            let mut params = base_params.to_vec();
            params.retain(|(k, _)| *k != a.grid_param);
            params.push((a.grid_param.clone(), pv));
            let model = registry::build(name, &params)?;
            let mut q = start.to_vec();
            q[a.grid_coordinate] = cv;
            let lambda = control(a, &model, param)?;
            let quick = SingularityOptions {
                samples: 2,
                ..*opts
            };
            let r = configuration_singularity(&model, param, &lambda, &q, &quick)?;
            bar.inc(1);
            let smin = r.gramian_singular_values.last().copied().unwrap_or(0.0);
            Ok((cv, pv, smin, r.ratio))
        })
        .collect();
    bar.finish_and_clear();
    let file = std::fs::File::create(&a.output)
        .with_context(|| format!("cannot create '{}'", a.output.display()))?;
    let mut w = std::io::BufWriter::new(file);
    let coord = registry::build(name, base_params)?.state_names()[a.grid_coordinate].clone();
    writeln!(w, "{coord},{},gramian_sigma_min,ratio", a.grid_param)?;
    let (mut n_singular, mut n) = (0usize, 0usize);
    let mut cells_out = Vec::with_capacity(results.len());
    for r in results {
        let (cv, pv, smin, ratio) = r?;
        cells_out.push((cv, pv, ratio));
        n += 1;
        if ratio < opts.rank_tol {
            n_singular += 1;
        }
        writeln!(w, "{cv:.17e},{pv:.17e},{smin:.17e},{ratio:.17e}")?;
    }
    w.flush()?;
    if let Some(plot) = &a.plot {
        let on_src = name.starts_with("src-manipulator") && a.grid_coordinate == 1;
        let built = registry::build(name, base_params)?;
        let x_label = if built.is_angle(a.grid_coordinate) {
            format!("{coord} [rad]")
        } else {
            coord.clone()
        };
        let y_label = registry::models()
            .iter()
            .find(|m| m.name == name)
            .and_then(|m| m.params.iter().find(|p| p.name == a.grid_param))
            .and_then(|p| unit_of(p.description))
            .map_or(a.grid_param.clone(), |u| format!("{} [{u}]", a.grid_param));
        nonholonomic_viz::write_heat_map(
            plot,
            &nonholonomic_viz::HeatMap {
                title: format!(
                    "log10 λmin/λmax of the Gramian (7) — {name}, family {}",
                    a.family.as_deref().unwrap_or("zero")
                ),
                x_label,
                y_label,
                value_label: "log10 λmin/λmax".into(),
                cells: &cells_out,
                grid: (nc, np),
                log10: true,
                lines: on_src.then(|| nonholonomic_viz::VerticalLines {
                    period: std::f64::consts::PI,
                    label: "the singular set S = {sin θ2 = 0}".into(),
                }),
            },
        )?;
    }
    let summary = format!(
        "wrote {} grid points ({} singular) to {}",
        n,
        n_singular,
        a.output.display()
    );
    if a.json {
        println!(
            "{}",
            json!({"grid_points": n, "singular_points": n_singular, "output": a.output})
        );
    } else {
        println!("{summary}");
    }
    Ok(Outcome::Success)
}

/// The unit in a parameter description ("angular momentum [kg m^2/s] …"
/// gives "kg m²/s"), for axis labels.
fn unit_of(description: &str) -> Option<String> {
    let start = description.find('[')? + 1;
    let end = start + description[start..].find(']')?;
    Some(description[start..end].replace("^2", "²"))
}
