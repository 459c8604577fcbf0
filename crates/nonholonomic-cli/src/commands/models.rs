//! `nonholonomic models`.

use anyhow::Result;
use nonholonomic::system::ControlAffine;
use nonholonomic_models::registry::{self, build};

use crate::Outcome;

pub fn run(json: bool) -> Result<Outcome> {
    let infos = registry::models();
    let tasks: Vec<_> = registry::src_tasks()
        .into_iter()
        .chain(registry::reference_tasks())
        .collect();
    if json {
        let models: Vec<serde_json::Value> = infos
            .iter()
            .map(|i| {
                let m = build(i.name, &[]);
                let (states, inputs, angles) = m.map_or((vec![], vec![], vec![]), |m| {
                    (
                        m.state_names(),
                        m.input_names(),
                        (0..m.nx()).map(|k| m.is_angle(k)).collect(),
                    )
                });
                serde_json::json!({"name": i.name, "description": i.description, "params": i.params,
                    "states": states, "inputs": inputs, "angles": angles})
            })
            .collect();
        let tasks: Vec<serde_json::Value> = tasks
            .iter()
            .map(|t| serde_json::json!({"name": t.task.name, "model": t.model, "params": t.params,
                "start": t.task.start, "goal": t.task.goal, "horizon": t.task.horizon, "feature": t.feature}))
            .collect();
        println!(
            "{}",
            serde_json::to_string_pretty(&serde_json::json!({"models": models, "tasks": tasks}))?
        );
        return Ok(Outcome::Success);
    }
    println!("Built-in models (use with --model NAME, parameters with --param NAME=VALUE):\n");
    for i in &infos {
        println!("{}\n    {}", i.name, i.description);
        if let Ok(m) = build(i.name, &[]) {
            let states: Vec<String> = (0..m.nx())
                .map(|k| {
                    let n = &m.state_names()[k];
                    if m.is_angle(k) {
                        format!("{n} (angle)")
                    } else {
                        n.clone()
                    }
                })
                .collect();
            println!(
                "    states: {}; inputs: {}",
                states.join(", "),
                m.input_names().join(", ")
            );
        }
        for p in &i.params {
            println!("    --param {}={:<10} {}", p.name, p.default, p.description);
        }
        println!();
    }
    println!("Built-in tasks (use with --task NAME; T = 1 s):\n");
    for t in &tasks {
        let params: Vec<String> = t.params.iter().map(|(k, v)| format!("{k}={v}")).collect();
        println!(
            "  {:<18} {:<16} {:<8} {}",
            t.task.name,
            t.model,
            params.join(","),
            t.feature
        );
    }
    Ok(Outcome::Success)
}
