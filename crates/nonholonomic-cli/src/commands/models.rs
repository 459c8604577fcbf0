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
        let settings: Vec<String> = m
            .params
            .iter()
            .map(|p| format!("--param {}={}", p.name, p.default))
            .collect();
        let width = settings
            .iter()
            .map(|s| s.chars().count())
            .max()
            .unwrap_or(0);
        for (s, p) in settings.iter().zip(&m.params) {
            crate::outln!("    {s:<width$}  {}", p.description)?;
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
