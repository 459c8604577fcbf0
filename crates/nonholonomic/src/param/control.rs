//! A control as data: basis, horizon and coefficients, with serde.
//!
//! The JSON form is the `control` object of `nonholonomic plan --json`:
//!
//! ```json
//! {"basis": "fourier", "horizon": 1.0, "harmonics": 2,
//!  "coefficients": [[λ for input 1], [λ for input 2]]}
//! ```
//!
//! Coefficients are in the orthonormal bases of [`crate::param`] (Fourier:
//! φ₀ = 1/√T, φ₂ⱼ₋₁ = √(2/T) sin(2πjt/T), φ₂ⱼ = √(2/T) cos(2πjt/T)), so the
//! control energy ∫₀ᵀ|u|²dt is the sum of their squares and anyone can
//! re-simulate a plan.

use serde::{Deserialize, Serialize};

use super::{BasisSpec, Parametrization};
use crate::error::{Error, Result};

/// A control u(t) = Φ(t)λ on [0, T]: which basis, the horizon, and the
/// coefficients of each input.
///
/// ```
/// use nonholonomic::param::{BasisSpec, Control};
/// let c = Control::new(BasisSpec::Fourier { harmonics: 1 }, 2.0, vec![vec![1.0, 0.0, 2.0]]);
/// assert_eq!(c.energy(), 5.0);
/// let text = serde_json::to_string(&c).unwrap();
/// assert_eq!(text, r#"{"basis":"fourier","horizon":2.0,"harmonics":1,"coefficients":[[1.0,0.0,2.0]]}"#);
/// let back: Control = serde_json::from_str(&text).unwrap();
/// assert_eq!(back, c);
/// assert!(back.validate(1).is_ok());
/// assert!(back.validate(2).is_err()); // one list of coefficients per input
/// ```
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "ControlWire", into = "ControlWire")]
pub struct Control {
    /// The basis and its size.
    pub spec: BasisSpec,
    /// Horizon T \[s\].
    pub horizon: f64,
    /// Coefficients, one list per input.
    pub coefficients: Vec<Vec<f64>>,
}

impl Control {
    /// A control of `spec` on [0, `horizon`] with `coefficients` per input
    /// (not validated: see [`Control::validate`]).
    pub fn new(spec: BasisSpec, horizon: f64, coefficients: Vec<Vec<f64>>) -> Self {
        Self {
            spec,
            horizon,
            coefficients,
        }
    }

    /// The control of stacked coefficients `lambda` (input after input) in
    /// `param`, whose basis is `spec`.
    pub fn from_lambda(spec: BasisSpec, param: &Parametrization, lambda: &[f64]) -> Self {
        Self::new(spec, param.horizon(), param.split(lambda))
    }

    /// The coefficients stacked input after input (the planners' λ).
    pub fn lambda(&self) -> Vec<f64> {
        self.coefficients.concat()
    }

    /// Number of inputs.
    pub fn n_inputs(&self) -> usize {
        self.coefficients.len()
    }

    /// The control energy ∫₀ᵀ|u|²dt = |λ|² (orthonormal bases).
    pub fn energy(&self) -> f64 {
        self.coefficients.iter().flatten().map(|v| v * v).sum()
    }

    /// Its parametrization (basis on [0, T] for every input).
    pub fn parametrization(&self) -> Result<Parametrization> {
        let basis = self.spec.build(self.horizon)?;
        Ok(Parametrization::new(basis, self.coefficients.len().max(1)))
    }

    /// Check the control fits a system with `nu` inputs: a finite horizon
    /// T > 0, `nu` lists of as many coefficients as the basis has functions,
    /// all finite. Returns its parametrization.
    pub fn validate(&self, nu: usize) -> Result<Parametrization> {
        let basis = self.spec.build(self.horizon)?;
        let p = basis.len();
        if self.coefficients.len() != nu || self.coefficients.iter().any(|c| c.len() != p) {
            let got: Vec<String> = self
                .coefficients
                .iter()
                .map(|c| c.len().to_string())
                .collect();
            return Err(Error::InvalidOption {
                what: "control".into(),
                reason: format!(
                    "the control needs {nu} lists of {p} coefficients ({nu} inputs, {p} basis functions) but has lists of length [{}]",
                    got.join(", ")
                ),
            });
        }
        if let Some(v) = self.coefficients.iter().flatten().find(|v| !v.is_finite()) {
            return Err(Error::NonFinite {
                what: "the control coefficients".into(),
                value: *v,
            });
        }
        Ok(Parametrization::new(basis, nu))
    }
}

/// The serialized form: flat keys, as `plan --json` has always printed them.
#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct ControlWire {
    basis: String,
    horizon: f64,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    harmonics: Option<usize>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    degree: Option<usize>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    segments: Option<usize>,
    coefficients: Vec<Vec<f64>>,
}

impl From<Control> for ControlWire {
    fn from(c: Control) -> Self {
        let (basis, harmonics, degree, segments) = match c.spec {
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
            horizon: c.horizon,
            harmonics,
            degree,
            segments,
            coefficients: c.coefficients,
        }
    }
}

impl TryFrom<ControlWire> for Control {
    type Error = String;
    fn try_from(w: ControlWire) -> std::result::Result<Self, String> {
        let need = |v: Option<usize>, key: &str| {
            v.ok_or_else(|| format!("a '{}' control needs the field \"{key}\"", w.basis))
        };
        let spec = match w.basis.as_str() {
            "fourier" => BasisSpec::Fourier {
                harmonics: need(w.harmonics, "harmonics")?,
            },
            "legendre" => BasisSpec::Legendre {
                degree: need(w.degree, "degree")?,
            },
            "piecewise-constant" => BasisSpec::PiecewiseConstant {
                segments: need(w.segments, "segments")?,
            },
            "piecewise-linear" => BasisSpec::PiecewiseLinear {
                segments: need(w.segments, "segments")?,
            },
            other => {
                return Err(format!(
                    "unknown basis '{other}'; use fourier, legendre, piecewise-constant or piecewise-linear"
                ));
            }
        };
        Ok(Self::new(spec, w.horizon, w.coefficients))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_basis_round_trips_and_bad_objects_are_refused() {
        for spec in [
            BasisSpec::Fourier { harmonics: 1 },
            BasisSpec::Legendre { degree: 2 },
            BasisSpec::PiecewiseConstant { segments: 3 },
            BasisSpec::PiecewiseLinear { segments: 2 },
        ] {
            let c = Control::new(spec, 2.0, vec![vec![1.0, 2.0, 3.0]]);
            let text = serde_json::to_string(&c).expect("serializes");
            let back: Control = serde_json::from_str(&text).expect("parses");
            assert_eq!(back, c);
            assert!(c.validate(1).is_ok());
        }
        let err = serde_json::from_str::<Control>(
            r#"{"basis":"fourier","horizon":1,"coefficients":[[1]]}"#,
        )
        .expect_err("no harmonics");
        assert!(
            err.to_string().contains("needs the field \"harmonics\""),
            "{err}"
        );
        assert!(
            serde_json::from_str::<Control>(r#"{"basis":"x","horizon":1,"coefficients":[]}"#)
                .is_err()
        );
        assert!(
            serde_json::from_str::<Control>(
                r#"{"basis":"fourier","harmonics":1,"horizon":1,"coefficients":[[1,2,3]],"extra":1}"#
            )
            .is_err()
        );
        let bad = Control::new(
            BasisSpec::Fourier { harmonics: 1 },
            1.0,
            vec![vec![1.0, f64::NAN, 0.0]],
        );
        assert!(bad.validate(1).is_err());
        let short = Control::new(BasisSpec::Fourier { harmonics: 1 }, 1.0, vec![vec![1.0]]);
        assert!(
            short
                .validate(1)
                .expect_err("too short")
                .to_string()
                .contains("lists of length [1]")
        );
        let t0 = Control::new(BasisSpec::Fourier { harmonics: 1 }, 0.0, vec![vec![1.0; 3]]);
        assert!(t0.validate(1).is_err());
    }
}
