//! Human summaries, JSON objects and CSV files.

use std::io::Write;
use std::path::Path;

use anyhow::{Context, Result};
use nonholonomic::plan::{PlanReport, PlanStatus, Task};
use nonholonomic::sim::Trajectory;
use nonholonomic::system::ControlAffine;
use nonholonomic_models::registry::Model;
use serde_json::json;

use crate::commands::Resolved;
use nonholonomic::param::Control;

pub fn status_name(s: PlanStatus) -> &'static str {
    match s {
        PlanStatus::Converged => "converged",
        PlanStatus::MaxIterations => "max_iterations",
        PlanStatus::Stalled => "stalled",
        PlanStatus::Singular => "singular",
        PlanStatus::Diverged => "diverged",
        PlanStatus::Approximate => "approximate",
    }
}

pub fn params_json(r: &Resolved) -> serde_json::Value {
    serde_json::Value::Object(
        r.params
            .iter()
            .map(|(k, v)| (k.clone(), json!(v)))
            .collect(),
    )
}

fn fmt_vec(v: &[f64]) -> String {
    let items: Vec<String> = v.iter().map(|x| format!("{x:.6}")).collect();
    format!("({})", items.join(", "))
}

fn finite_or_null(x: f64) -> serde_json::Value {
    if x.is_finite() {
        json!(x)
    } else {
        serde_json::Value::Null
    }
}

pub fn print_plan_json(
    r: &Resolved,
    task: &Task,
    rep: &PlanReport,
    control: &Control,
    wall: f64,
) -> Result<()> {
    let v = json!({
        "model": r.name,
        "params": params_json(r),
        "task": task.name,
        "start": task.start,
        "goal": task.goal,
        "horizon": task.horizon,
        "state_names": r.model.state_names(),
        "status": status_name(rep.status),
        "message": rep.message,
        "iterations": rep.iterations,
        "endpoint_error": finite_or_null(rep.endpoint_error),
        "final_state": rep.final_state,
        "sigma_min": finite_or_null(rep.sigma_min),
        "sigma_max": finite_or_null(rep.sigma_max),
        "control_energy": rep.control_energy,
        "wall_time_s": wall,
        "singular_start": rep.singular_start,
        "refinement": rep.refinement,
        "verification": rep.verification,
        "control": control,
        "history": rep.history,
    });
    println!("{}", serde_json::to_string_pretty(&v)?);
    Ok(())
}

pub fn print_plan_summary(
    r: &Resolved,
    task: &Task,
    rep: &PlanReport,
    control: &Control,
    wall: f64,
) {
    let params: Vec<String> = r.params.iter().map(|(k, v)| format!("{k} = {v}")).collect();
    let names = r.model.state_names().join(", ");
    println!(
        "nonholonomic plan: task {} on {}{}",
        task.name,
        r.name,
        if params.is_empty() {
            String::new()
        } else {
            format!(" ({})", params.join(", "))
        }
    );
    println!("  start ({names}) = {}", fmt_vec(&task.start));
    println!("  goal  ({names}) = {}", fmt_vec(&task.goal));
    let n: usize = control.coefficients.iter().map(Vec::len).sum();
    println!(
        "  control: {} basis, {} coefficients, T = {} s",
        control.spec.name(),
        n,
        task.horizon
    );
    if let Some(s) = &rep.singular_start {
        println!(
            "  the initial control was singular (sigma_min/sigma_max = {:.2e}); {} perturbation(s) made it regular ({:.2e})",
            s.sigma_ratio, s.perturbations, s.sigma_ratio_after
        );
    }
    println!(
        "  status: {} after {} iterations in {:.3} ms — {}",
        status_name(rep.status),
        rep.iterations,
        wall * 1e3,
        rep.message
    );
    if !rep.final_state.is_empty() {
        println!("  final state      = {}", fmt_vec(&rep.final_state));
        println!("  end-point error  = {:.3e}", rep.endpoint_error);
    }
    if let Some(v) = &rep.verification {
        match v.discrepancy {
            Some(d) => println!(
                "  end point verified by integration at rtol {:.0e} (discrepancy to the iteration's {d:.1e})",
                v.rtol
            ),
            None => println!("  end point verified by integration at rtol {:.0e}", v.rtol),
        }
    }
    println!("  control energy   = {:.6}", rep.control_energy);
    if let Some(f) = &rep.refinement {
        println!(
            "  energy refinement: {:.6} -> {:.6} in {} iterations (null-space residual {:.1e})",
            f.energy_before, f.energy_after, f.iterations, f.null_space_residual
        );
    }
    println!(
        "  sigma(J)         = [{:.4e}, {:.4e}] (min, max)",
        rep.sigma_min, rep.sigma_max
    );
    for (name, c) in r.model.input_names().iter().zip(&control.coefficients) {
        println!("  {name} coefficients = {}", fmt_vec(c));
    }
}

pub fn print_simulate_json(
    r: &Resolved,
    start: &[f64],
    c: &Control,
    t: &Trajectory,
    energy: f64,
) -> Result<()> {
    let v = json!({
        "model": r.name,
        "params": params_json(r),
        "start": start,
        "horizon": c.horizon,
        "state_names": r.model.state_names(),
        "final_state": t.final_state(),
        "control_energy": energy,
        "control": c,
    });
    println!("{}", serde_json::to_string_pretty(&v)?);
    Ok(())
}

pub fn print_simulate_summary(
    r: &Resolved,
    start: &[f64],
    c: &Control,
    t: &Trajectory,
    energy: f64,
) {
    let names = r.model.state_names().join(", ");
    println!(
        "nonholonomic simulate: {} under a {} control on [0, {}] s",
        r.name,
        c.spec.name(),
        c.horizon
    );
    println!("  start ({names}) = {}", fmt_vec(start));
    println!("  final ({names}) = {}", fmt_vec(t.final_state()));
    println!("  control energy = {energy:.6}");
}

/// Write t, states and controls as CSV with a header of their names.
pub fn write_csv(path: &Path, model: &Model, t: &Trajectory) -> Result<()> {
    write_csv_named(path, &model.state_names(), &model.input_names(), t)
}

/// Write t, states and controls as CSV with the given column names.
pub fn write_csv_named(
    path: &Path,
    states: &[String],
    inputs: &[String],
    t: &Trajectory,
) -> Result<()> {
    let file = std::fs::File::create(path)
        .with_context(|| format!("cannot create '{}'", path.display()))?;
    let mut w = std::io::BufWriter::new(file);
    let header: Vec<String> = std::iter::once("t".to_string())
        .chain(states.iter().cloned())
        .chain(inputs.iter().cloned())
        .collect();
    writeln!(w, "{}", header.join(","))?;
    for k in 0..t.t.len() {
        let row: Vec<String> = std::iter::once(t.t[k])
            .chain(t.q[k].iter().copied())
            .chain(t.u[k].iter().copied())
            .map(|v| format!("{v:.17e}"))
            .collect();
        writeln!(w, "{}", row.join(","))?;
    }
    w.flush()
        .with_context(|| format!("cannot write '{}'", path.display()))?;
    Ok(())
}
