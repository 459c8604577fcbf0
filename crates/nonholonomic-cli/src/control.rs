//! Reading control files: the `control` object of `plan --json`
//! ([`nonholonomic::param::Control`]), alone or inside a whole plan output.

use std::path::Path;

use anyhow::{Context, Result};
use nonholonomic::param::Control;

/// Read a control file: either a control object or a whole `plan --json`
/// output with a `control` field.
pub fn read(path: &Path) -> Result<Control> {
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("cannot read control file '{}'", path.display()))?;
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
