//! Reading control files: the `control` object of `plan --json`
//! ([`nonholonomic::param::Control`]), alone or inside a whole plan output.

use std::fmt;
use std::path::Path;

use anyhow::{Context, Result};
use nonholonomic::param::Control;
use serde::de::{Deserialize, Deserializer, Error as _, MapAccess, SeqAccess, Visitor};

/// Largest control file read (a `plan --json` output with its history is a
/// few kB; 16 MiB leaves room for any basis the planners accept).
pub const MAX_CONTROL_BYTES: usize = 16 << 20;

/// Read a control file: either a control object or a whole `plan --json`
/// output with a `control` field.
pub fn read(path: &Path) -> Result<Control> {
    control_of(path, &json_file(path)?)
}

fn control_of(path: &Path, value: &serde_json::Value) -> Result<Control> {
    let obj = value.get("control").unwrap_or(value).clone();
    serde_json::from_value(obj).with_context(|| {
        format!(
            "control file '{}' is not a control object {{\"basis\", \"horizon\", \"harmonics\"|\"degree\"|\"segments\", \"coefficients\"}}",
            path.display()
        )
    })
}

/// The JSON of a control file, read within [`MAX_CONTROL_BYTES`], with a
/// key given twice in one object refused (a plain JSON reader keeps the
/// last silently).
fn json_file(path: &Path) -> Result<serde_json::Value> {
    let text = nonholonomic_models::read_limited::read_text(path, MAX_CONTROL_BYTES)
        .map_err(|e| anyhow::anyhow!("cannot read control file '{}': {e}", path.display()))?;
    let Strict(value) = serde_json::from_str(&text)
        .with_context(|| format!("control file '{}' is not valid JSON", path.display()))?;
    Ok(value)
}

/// A JSON value whose objects have distinct keys.
struct Strict(serde_json::Value);

impl<'de> Deserialize<'de> for Strict {
    fn deserialize<D: Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        d.deserialize_any(StrictVisitor).map(Strict)
    }
}

struct StrictVisitor;

impl<'de> Visitor<'de> for StrictVisitor {
    type Value = serde_json::Value;

    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        f.write_str("a JSON value")
    }
    fn visit_bool<E>(self, v: bool) -> std::result::Result<Self::Value, E> {
        Ok(v.into())
    }
    fn visit_i64<E>(self, v: i64) -> std::result::Result<Self::Value, E> {
        Ok(v.into())
    }
    fn visit_u64<E>(self, v: u64) -> std::result::Result<Self::Value, E> {
        Ok(v.into())
    }
    fn visit_f64<E>(self, v: f64) -> std::result::Result<Self::Value, E> {
        Ok(serde_json::Number::from_f64(v).map_or(serde_json::Value::Null, Into::into))
    }
    fn visit_str<E>(self, v: &str) -> std::result::Result<Self::Value, E> {
        Ok(v.into())
    }
    fn visit_unit<E>(self) -> std::result::Result<Self::Value, E> {
        Ok(serde_json::Value::Null)
    }
    fn visit_seq<A: SeqAccess<'de>>(
        self,
        mut seq: A,
    ) -> std::result::Result<Self::Value, A::Error> {
        let mut out = Vec::new();
        while let Some(Strict(v)) = seq.next_element()? {
            out.push(v);
        }
        Ok(out.into())
    }
    fn visit_map<A: MapAccess<'de>>(
        self,
        mut map: A,
    ) -> std::result::Result<Self::Value, A::Error> {
        let mut out = serde_json::Map::new();
        while let Some(key) = map.next_key::<String>()? {
            if out.contains_key(&key) {
                return Err(A::Error::custom(format!(
                    "the key \"{key}\" is given twice; keep one"
                )));
            }
            let Strict(v) = map.next_value()?;
            out.insert(key, v);
        }
        Ok(out.into())
    }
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
    let value = json_file(path)?;
    let control = control_of(path, &value)?;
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
