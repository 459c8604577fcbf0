//! `nonholonomic analyze`.

use anyhow::{Result, bail};
use nonholonomic::analysis::{self, AnalysisOptions};
use nonholonomic::system::ControlAffine;
use nonholonomic_models::registry;
use serde_json::json;

use super::{check_state, resolve_model};
use crate::Outcome;
use crate::args::AnalyzeArgs;
use crate::input;

pub fn run(a: &AnalyzeArgs) -> Result<Outcome> {
    if super::chaplygin::is_chaplygin(a.model.model.as_deref()) {
        return super::chaplygin::analyze(a);
    }
    if a.actuators != crate::args::ActuatorsArg::Model
        || a.slider_axis.is_some()
        || a.gamma_e.is_some()
    {
        bail!(
            "--actuators, --slider-axis and --gamma-e are options of the Chaplygin models (--model chaplygin-sphere|chaplygin-top)"
        );
    }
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
    let q = match (&a.at, &default) {
        (Some(text), _) => input::vector("--at", text)?,
        (None, Some(t)) => t.task.start.clone(),
        (None, None) => bail!("model '{name}' has no default point; give --at"),
    };
    check_state("--at", &q, &resolved.model)?;
    if a.depth == 0 || a.depth > analysis::MAX_DEGREE {
        bail!(
            "--depth {} must be between 1 and {}",
            a.depth,
            analysis::MAX_DEGREE
        );
    }
    if !(a.rank_tol > 0.0 && a.rank_tol < 1.0) {
        bail!("--rank-tol {} must be in (0, 1)", a.rank_tol);
    }
    let opts = AnalysisOptions {
        depth: a.depth,
        rank_tol: a.rank_tol,
    };
    let r = analysis::analyze(&resolved.model, &q, &opts)?;
    let s = r.singular_sets.as_ref();
    if a.json {
        let v = json!({
            "model": resolved.name,
            "params": serde_json::Value::Object(resolved.params.iter().map(|(k, v)| (k.clone(), json!(v))).collect()),
            "at": q,
            "state_names": resolved.model.state_names(),
            "depth": a.depth,
            "rank_tol": a.rank_tol,
            "brackets": r.brackets.iter().map(|(n, v)| json!({"bracket": n, "value": v})).collect::<Vec<_>>(),
            "growth_vector": r.growth_vector,
            "bracket_generating": r.bracket_generating,
            "singular_values": r.rank.singular_values,
            "rank": r.rank,
            "accessible": r.accessible,
            "accessibility_rank": r.accessibility_rank,
            "in_E": s.map(|s| s.in_e),
            "in_S": s.map(|s| s.in_s),
            "det_f_g1_g2": s.map(|s| s.det_e),
            "det_g1_g2_g12": s.map(|s| s.det_s),
            "normal_form": r.normal_form.map(|n| n.as_str()),
        });
        println!("{}", serde_json::to_string_pretty(&v)?);
        return Ok(Outcome::Success);
    }
    let params: Vec<String> = resolved
        .params
        .iter()
        .map(|(k, v)| format!("{k} = {v}"))
        .collect();
    println!(
        "nonholonomic analyze: {}{} at ({}) = {:?}",
        resolved.name,
        if params.is_empty() {
            String::new()
        } else {
            format!(" ({})", params.join(", "))
        },
        resolved.model.state_names().join(", "),
        q
    );
    println!("  brackets (convention [X, Y] = DY·X − DX·Y):");
    for (n, v) in &r.brackets {
        let vals: Vec<String> = v.iter().map(|x| format!("{x:.6e}")).collect();
        println!("    {n:<24} = ({})", vals.join(", "));
    }
    let sv: Vec<String> = r
        .rank
        .singular_values
        .iter()
        .map(|x| format!("{x:.3e}"))
        .collect();
    println!(
        "  growth vector {:?}; bracket generating: {} (singular values [{}], threshold {:.1e})",
        r.growth_vector,
        if r.bracket_generating { "yes" } else { "no" },
        sv.join(", "),
        r.rank.threshold
    );
    println!(
        "  accessible (brackets with the drift): {}",
        if r.accessible { "yes" } else { "no" }
    );
    if let Some(s) = s {
        println!(
            "  det(f, g1, g2) = {:.6e} ({} E); det(g1, g2, [g1, g2]) = {:.6e} ({} S)",
            s.det_e,
            if s.in_e { "in" } else { "not in" },
            s.det_s,
            if s.in_s { "in" } else { "not in" }
        );
        match r.normal_form {
            Some(n) => println!("  normal form ({}) of Theorem 1 applies", n.as_str()),
            None => println!("  no normal form of Theorem 1 applies here"),
        }
    }
    Ok(Outcome::Success)
}
