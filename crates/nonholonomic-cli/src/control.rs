//! The control file format: the `control` object of `plan --json`.
//!
//! ```json
//! {"basis": "fourier", "horizon": 1.0, "harmonics": 2,
//!  "coefficients": [[λ for input 1], [λ for input 2]]}
//! ```
//! Coefficients are in the orthonormal basis of `nonholonomic::param`
//! (Fourier: φ₀ = 1/√T, φ₂ⱼ₋₁ = √(2/T) sin(2πjt/T), φ₂ⱼ = √(2/T) cos(2πjt/T)),
//! so the control energy is the sum of their squares.

use std::path::Path;

use anyhow::{Context, Result, bail};
use nonholonomic::param::BasisSpec;
use serde::{Deserialize, Serialize};

/// A control: basis, horizon and coefficients per input.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ControlFile {
    /// `fourier`, `legendre`, `piecewise-constant` or `piecewise-linear`.
    pub basis: String,
    /// Horizon T [s].
    pub horizon: f64,
    /// Fourier harmonics.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub harmonics: Option<usize>,
    /// Legendre degree.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub degree: Option<usize>,
    /// Piecewise segments.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub segments: Option<usize>,
    /// Coefficients, one list per input.
    pub coefficients: Vec<Vec<f64>>,
}

impl ControlFile {
    /// Describe coefficients `lambda` (input after input) in `spec` on [0, `horizon`].
    pub fn new(spec: BasisSpec, horizon: f64, coefficients: Vec<Vec<f64>>) -> Self {
        let (basis, harmonics, degree, segments) = match spec {
            BasisSpec::Fourier { harmonics } => ("fourier", Some(harmonics), None, None),
            BasisSpec::Legendre { degree } => ("legendre", None, Some(degree), None),
            BasisSpec::PiecewiseConstant { segments } => {
                ("piecewise-constant", None, None, Some(segments))
            }
            BasisSpec::PiecewiseLinear { segments } => {
                ("piecewise-linear", None, None, Some(segments))
            }
        };
        Self {
            basis: basis.to_string(),
            horizon,
            harmonics,
            degree,
            segments,
            coefficients,
        }
    }

    /// The basis it names.
    pub fn spec(&self) -> Result<BasisSpec> {
        let need = |v: Option<usize>, key: &str| {
            v.with_context(|| format!("a '{}' control needs the field \"{key}\"", self.basis))
        };
        Ok(match self.basis.as_str() {
            "fourier" => BasisSpec::Fourier {
                harmonics: need(self.harmonics, "harmonics")?,
            },
            "legendre" => BasisSpec::Legendre {
                degree: need(self.degree, "degree")?,
            },
            "piecewise-constant" => BasisSpec::PiecewiseConstant {
                segments: need(self.segments, "segments")?,
            },
            "piecewise-linear" => BasisSpec::PiecewiseLinear {
                segments: need(self.segments, "segments")?,
            },
            other => bail!(
                "unknown basis '{other}'; use fourier, legendre, piecewise-constant or piecewise-linear"
            ),
        })
    }

    /// Read a control file: either a control object or a whole `plan --json`
    /// output with a `control` field.
    pub fn read(path: &Path) -> Result<Self> {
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
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_and_plan_output_are_accepted() {
        let c = ControlFile::new(
            BasisSpec::Fourier { harmonics: 1 },
            2.0,
            vec![vec![1.0, 2.0, 3.0]],
        );
        let dir = std::env::temp_dir().join(format!("nh-control-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("temp dir");
        let p = dir.join("c.json");
        std::fs::write(&p, serde_json::to_string(&c).expect("json")).expect("write");
        assert_eq!(ControlFile::read(&p).expect("reads"), c);
        let wrapped = serde_json::json!({"status": "converged", "control": c});
        std::fs::write(&p, wrapped.to_string()).expect("write");
        assert_eq!(ControlFile::read(&p).expect("reads"), c);
        std::fs::write(&p, "{not json").expect("write");
        assert!(ControlFile::read(&p).is_err());
        assert!(ControlFile::read(&dir.join("missing.json")).is_err());
    }
}
