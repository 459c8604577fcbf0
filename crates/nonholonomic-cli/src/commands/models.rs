//! `nonholonomic models`.

use anyhow::Result;
use nonholonomic_models::api;

use crate::Outcome;

pub fn run(json: bool) -> Result<Outcome> {
    let catalog = api::catalog();
    if json {
        crate::outln!(
            "{}",
            serde_json::to_string_pretty(&serde_json::to_value(&catalog)?)?
        )?;
        return Ok(Outcome::Success);
    }
    crate::outln!(
        "Built-in models (use with --model NAME, parameters with --param NAME=VALUE):\n"
    )?;
    for m in &catalog.models {
        crate::outln!("{}\n    {}", m.name, m.description)?;
        if !m.states.is_empty() {
            let states: Vec<String> = m
                .states
                .iter()
                .zip(&m.angles)
                .map(|(n, &angle)| {
                    if angle {
                        format!("{n} (angle)")
                    } else {
                        n.clone()
                    }
                })
                .collect();
            crate::outln!(
                "    states: {}; inputs: {}",
                states.join(", "),
                m.inputs.join(", ")
            )?;
        }
        for p in &m.params {
            crate::outln!("    --param {}={:<10} {}", p.name, p.default, p.description)?;
        }
        crate::outln!()?;
    }
    crate::outln!("Built-in tasks (use with --task NAME; T = 1 s):\n")?;
    for t in &catalog.tasks {
        let params: Vec<String> = t.params.iter().map(|(k, v)| format!("{k}={v}")).collect();
        crate::outln!(
            "  {:<18} {:<16} {:<8} {}",
            t.name,
            t.model,
            params.join(","),
            t.feature
        )?;
    }
    Ok(Outcome::Success)
}
