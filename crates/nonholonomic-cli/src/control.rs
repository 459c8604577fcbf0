//! Reading control files: the `control` object of `plan --json`
//! ([`nonholonomic::param::Control`]), alone or inside a whole plan output.

use std::path::Path;

use anyhow::{Context, Result};
use nonholonomic::param::Control;

/// Largest control file read (a `plan --json` output with its history is a
/// few kB; 16 MiB leaves room for any basis the planners accept).
pub const MAX_CONTROL_BYTES: usize = 16 << 20;

/// Read a control file: either a control object or a whole `plan --json`
/// output with a `control` field.
pub fn read(path: &Path) -> Result<Control> {
    let text = nonholonomic_models::read_limited::read_text(path, MAX_CONTROL_BYTES)
        .map_err(|e| anyhow::anyhow!("cannot read control file '{}': {e}", path.display()))?;
    let value: serde_json::Value = serde_json::from_str(&text)
        .with_context(|| format!("control file '{}' is not valid JSON", path.display()))?;
    let obj = value.get("control").cloned().unwrap_or(value);
    serde_json::from_value(obj).with_context(|| {
        format!(
            "control file '{}' is not a control object {{\"basis\", \"horizon\", \"harmonics\"|\"degree\"|\"segments\", \"coefficients\"}}",
            path.display()
        )
    })
}

/// A control file with what it says about its origin: a whole `plan --json`
/// output names the model, its parameter overrides and the start.
pub struct PlannedControl {
    /// The control.
    pub control: Control,
    /// The model it was planned on, if the file says.
    pub model: Option<String>,
    /// Its parameter overrides, if the file says.
    pub params: Option<Vec<(String, f64)>>,
    /// The start state, if the file says.
    pub start: Option<Vec<f64>>,
}

/// Read a control file and, for a whole plan output, its model, parameters
/// and start.
pub fn read_planned(path: &Path) -> Result<PlannedControl> {
    let control = read(path)?;
    // `read` has parsed the file; parse again for the origin fields.
    let text = nonholonomic_models::read_limited::read_text(path, MAX_CONTROL_BYTES)
        .map_err(|e| anyhow::anyhow!("cannot read control file '{}': {e}", path.display()))?;
    let value: serde_json::Value = serde_json::from_str(&text)
        .with_context(|| format!("control file '{}' is not valid JSON", path.display()))?;
    let model = value
        .get("model")
        .and_then(|m| m.as_str())
        .map(String::from);
    let params = value.get("params").and_then(|p| p.as_object()).map(|o| {
        o.iter()
            .filter_map(|(k, v)| v.as_f64().map(|x| (k.clone(), x)))
            .collect()
    });
    let start = value
        .get("start")
        .and_then(|s| serde_json::from_value::<Vec<f64>>(s.clone()).ok());
    Ok(PlannedControl {
        control,
        model,
        params,
        start,
    })
}
