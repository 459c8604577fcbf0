//! `nonholonomic check-model FILE`.

use std::path::Path;

use anyhow::{Result, bail};
use nonholonomic::analysis::{AnalysisOptions, analyze};
use nonholonomic::system::ControlAffine;
use nonholonomic_models::registry::{self, Model};
use serde_json::json;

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
    let model = registry::build(name, &overrides)?;
    if let Model::Chaplygin(robot) = &model {
        return chaplygin_summary(name, robot, as_json);
    }
    let Model::File(fm) = &model else {
        bail!("'{name}' did not load as a model file");
    };
    let task = registry::default_task(name);
    let growth = match &task {
        Some(t) => Some(analyze(&model, &t.task.start, &AnalysisOptions::default())?),
        None => None,
    };
    let states: Vec<String> = (0..model.nx())
        .map(|i| {
            let n = &model.state_names()[i];
            if model.is_angle(i) {
                format!("{n} (angle)")
            } else {
                n.clone()
            }
        })
        .collect();
    if as_json {
        let v = json!({
            "file": name,
            "name": fm.name(),
            "description": fm.description(),
            "states": model.state_names(),
            "angles": (0..model.nx()).map(|i| model.is_angle(i)).collect::<Vec<_>>(),
            "inputs": model.input_names(),
            "params": fm.params().into_iter().map(|(k, v)| (k, json!(v))).collect::<serde_json::Map<_, _>>(),
            "expressions": fm.expression_names(),
            "driftless": model.is_driftless(),
            "task": task.as_ref().map(|t| json!({"name": t.task.name, "start": t.task.start, "goal": t.task.goal, "horizon": t.task.horizon})),
            "growth_vector": growth.as_ref().map(|g| g.growth_vector.clone()),
            "bracket_generating": growth.as_ref().map(|g| g.bracket_generating),
        });
        println!("{}", serde_json::to_string_pretty(&v)?);
        return Ok(Outcome::Success);
    }
    println!("{name}: model '{}' is valid", fm.name());
    if !fm.description().is_empty() {
        println!("  {}", fm.description());
    }
    println!("  {} states: {}", model.nx(), states.join(", "));
    println!(
        "  {} inputs: {}",
        model.nu(),
        model.input_names().join(", ")
    );
    let p: Vec<String> = fm
        .params()
        .iter()
        .map(|(k, v)| format!("{k} = {v}"))
        .collect();
    println!(
        "  parameters: {}",
        if p.is_empty() {
            "(none)".to_string()
        } else {
            p.join(", ")
        }
    );
    let e = fm.expression_names();
    if !e.is_empty() {
        println!("  expressions: {}", e.join(", "));
    }
    println!(
        "  drift: {}",
        if model.is_driftless() {
            "vanishes (driftless)"
        } else {
            "present"
        }
    );
    match (&task, &growth) {
        (Some(t), Some(g)) => println!(
            "  default task {}: start {:?}, goal {:?}, T = {}; growth vector at the start {:?} ({})",
            t.task.name,
            t.task.start,
            t.task.goal,
            t.task.horizon,
            g.growth_vector,
            if g.bracket_generating {
                "bracket generating"
            } else {
                "not bracket generating"
            }
        ),
        _ => println!("  no default task ([task] table)"),
    }
    Ok(Outcome::Success)
}

/// A `[chaplygin]` file: the body, its actuators, and the connection at rest
/// with Γ = e₃ (the model's constructor has checked that M(Γ) is positive
/// definite).
fn chaplygin_summary(
    name: &str,
    robot: &nonholonomic_models::chaplygin::ChaplyginRobot,
    as_json: bool,
) -> Result<Outcome> {
    let p = robot.params();
    let (a, delta) = robot.connection(&[0.0, 0.0, 1.0], &vec![0.0; robot.actuators()]);
    let kind = if robot.has_rotors() {
        "rotors"
    } else {
        "sliders"
    };
    if as_json {
        let v = json!({
            "file": name,
            "kind": "chaplygin",
            "params": p,
            "states": robot.state_names(),
            "inputs": robot.input_names(),
            "connection_at_e3": a,
            "delta_at_e3": delta,
        });
        println!("{}", serde_json::to_string_pretty(&v)?);
        return Ok(Outcome::Success);
    }
    println!(
        "{name}: Chaplygin {} with {} {kind} is valid (M(Γ) positive definite)",
        if p.com == [0.0; 3] { "sphere" } else { "top" },
        robot.actuators()
    );
    println!(
        "  radius {}, mass {}, centre of mass {:?}, gravity {}",
        p.radius, p.mass, p.com, p.gravity
    );
    println!("  J = {:?}", p.inertia);
    println!(
        "  {} states: {}",
        robot.nx(),
        robot.state_names().join(", ")
    );
    println!("  A(e3) columns: {a:?}");
    println!("  plan, simulate, analyze, animate and report take it with --model {name}");
    Ok(Outcome::Success)
}
