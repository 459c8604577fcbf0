//! Feedback equivalence of the SRC manipulator to its normal forms (31)–(34)
//! of seed 001 (Theorem 1) at a point, by the corrected transformations
//! (37)–(48), with the eq. (18) residual.

use std::fmt;

use nonholonomic::analysis::{Composed, FeedbackTransform, equivalence_residual, to_eq17};
use serde::{Deserialize, Serialize};

use super::{ApiError, Model, Params, Result};
use crate::registry;
use crate::src_normal_forms::{
    AbsoluteToReduced, Branch, NormalFormSystem, ReducedToRegular, ReducedToSingular,
    RelativeToRegular, RelativeToSingular,
};
use crate::{SrcForm, SrcManipulator};

/// Where to transform, and into which form.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct NormalFormRequest {
    /// The point in the model's coordinates (default: T01's start, form (27)).
    pub at: Option<Vec<f64>>,
    /// Force a normal form (31, 32, 33 or 34) instead of Theorem 1's.
    pub form: Option<u32>,
}

/// The feedback transformation at a point (`normal-form --json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct NormalFormOutcome {
    /// Model name.
    pub model: String,
    /// Parameter overrides.
    pub params: Params,
    /// The angular momentum p3.
    pub p3: f64,
    /// The point.
    pub at: Vec<f64>,
    /// The normal form ("31" .. "34").
    pub normal_form: String,
    /// The paper's equations of the transformation.
    pub transformation: String,
    /// The branch of a singular chart ("theta2 = 0" or "theta2 = pi").
    pub branch: Option<String>,
    /// z = Φ(q).
    pub z: Vec<f64>,
    /// v = α'(q) + β'(q)u.
    pub feedback_new_from_old: Feedback,
    /// u = α(q) + β(q)v (eq. (17)).
    pub feedback_eq17: Feedback,
    /// max |eq. (18) residual|.
    pub residual: f64,
}

/// A feedback α, β (β row-major 2 × 2).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Feedback {
    /// α.
    pub alpha: Vec<f64>,
    /// β.
    pub beta: Vec<f64>,
}

/// What a transformation gives at a point.
struct Evaluated {
    z: Vec<f64>,
    alpha_new: Vec<f64>,
    beta_new: Vec<f64>,
    residual: f64,
    equations: &'static str,
}

fn evaluate<T: FeedbackTransform>(
    m: &SrcManipulator,
    t: &T,
    target: &NormalFormSystem,
    q: &[f64],
    eqs: &'static str,
) -> Result<Evaluated> {
    let mut z = vec![0.0; 3];
    t.state_map(q, &mut z);
    let (mut a, mut b) = (vec![0.0; 2], vec![0.0; 4]);
    t.feedback(q, &mut a, &mut b);
    let residual = equivalence_residual(m, target, t, q)?.max();
    Ok(Evaluated {
        z,
        alpha_new: a,
        beta_new: b,
        residual,
        equations: eqs,
    })
}

impl Model {
    /// The SRC manipulator's feedback transformation into the normal form
    /// Theorem 1 assigns at `req.at` (or the one forced), with the eq. (18)
    /// residual. Other models: an error saying the normal forms are the SRC
    /// manipulator's ([`super::Capabilities::normal_form`]).
    pub fn normal_form(&self, req: &NormalFormRequest) -> Result<NormalFormOutcome> {
        let registry::Model::Src(m) = &self.system else {
            return Err(ApiError::Request(format!(
                "normal-form is defined for the SRC manipulator (models src-manipulator, src-manipulator-29, src-manipulator-30), not '{}'",
                self.name
            )));
        };
        let m = *m;
        let q = match &req.at {
            Some(q) => q.clone(),
            None if m.form == SrcForm::Relative => vec![0.0, std::f64::consts::FRAC_PI_2, 0.0],
            None => {
                return Err(ApiError::field(
                    "at",
                    format!("is needed in the coordinates of {}", self.name),
                ));
            }
        };
        self.check_state("at", &q)?;
        let theta2 = match m.form {
            SrcForm::Relative => q[1],
            SrcForm::Absolute => q[1] - q[0],
            SrcForm::Reduced => q[0],
        };
        let drift = m.params.p3 != 0.0;
        let on_s = theta2.sin().abs() < 1e-10;
        let form = match req.form {
            Some(f @ 31..=34) => f,
            Some(f) => {
                return Err(ApiError::field(
                    "form",
                    format!("{f}: the normal forms are 31, 32, 33 and 34"),
                ));
            }
            None => match (drift, on_s) {
                (true, false) => 31,
                (true, true) => 32,
                (false, false) => 33,
                (false, true) => 34,
            },
        };
        if (form == 31 || form == 32) != drift {
            return Err(ApiError::Request(format!(
                "normal form ({form}) does not apply with p3 = {}: use {} (Theorem 1)",
                m.params.p3,
                if drift { "31 or 32" } else { "33 or 34" }
            )));
        }
        let target =
            NormalFormSystem::by_number(form).unwrap_or(NormalFormSystem { drift, power: 1 });
        let regular = form == 31 || form == 33;
        if regular && on_s {
            return Err(ApiError::Request(format!(
                "normal form ({form}) does not apply on S (sin theta2 = 0): use {}",
                if drift { 32 } else { 34 }
            )));
        }
        let branch = if theta2.cos() > 1e-12 {
            Branch::Zero
        } else if theta2.cos() < -1e-12 {
            Branch::Pi
        } else if regular {
            Branch::Zero
        } else {
            return Err(ApiError::Request(format!(
                "normal form ({form}) does not apply at cos theta2 = 0: its charts are |theta2| < pi/2 and |theta2 - pi| < pi/2"
            )));
        };
        let e = match (m.form, regular) {
            (SrcForm::Relative, true) => {
                evaluate(&m, &RelativeToRegular(m), &target, &q, "(45)-(46)")?
            }
            (SrcForm::Relative, false) => {
                evaluate(&m, &RelativeToSingular(m, branch), &target, &q, "(47)-(48)")?
            }
            (SrcForm::Absolute, true) => evaluate(
                &m,
                &Composed(AbsoluteToReduced(m), ReducedToRegular(m)),
                &target,
                &q,
                "(39)-(40), (41)-(42)",
            )?,
            (SrcForm::Absolute, false) => evaluate(
                &m,
                &Composed(AbsoluteToReduced(m), ReducedToSingular(m, branch)),
                &target,
                &q,
                "(39)-(40), (43)-(44)",
            )?,
            (SrcForm::Reduced, true) => {
                evaluate(&m, &ReducedToRegular(m), &target, &q, "(41)-(42)")?
            }
            (SrcForm::Reduced, false) => {
                evaluate(&m, &ReducedToSingular(m, branch), &target, &q, "(43)-(44)")?
            }
        };
        let (alpha, beta) = to_eq17(&e.alpha_new, &e.beta_new)?;
        Ok(NormalFormOutcome {
            model: self.name.clone(),
            params: self.params.clone(),
            p3: m.params.p3,
            at: q,
            normal_form: form.to_string(),
            transformation: e.equations.to_string(),
            branch: (!regular).then(|| {
                if branch == Branch::Zero {
                    "theta2 = 0".to_string()
                } else {
                    "theta2 = pi".to_string()
                }
            }),
            z: e.z,
            feedback_new_from_old: Feedback {
                alpha: e.alpha_new,
                beta: e.beta_new,
            },
            feedback_eq17: Feedback { alpha, beta },
            residual: e.residual,
        })
    }
}

impl fmt::Display for NormalFormOutcome {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(
            f,
            "nonholonomic normal-form: {} (p3 = {}) at {:?}",
            self.model, self.p3, self.at
        )?;
        writeln!(
            f,
            "  normal form ({}) by the transformation {}",
            self.normal_form, self.transformation
        )?;
        writeln!(f, "  z = phi(q) = {:?}", self.z)?;
        writeln!(
            f,
            "  feedback v = alpha' + beta' u: alpha' = {:?}, beta' = {:?}",
            self.feedback_new_from_old.alpha, self.feedback_new_from_old.beta
        )?;
        writeln!(
            f,
            "  eq. (17) form u = alpha + beta v: alpha = {:?}, beta = {:?}",
            self.feedback_eq17.alpha, self.feedback_eq17.beta
        )?;
        write!(f, "  eq. (18) residual = {:.2e}", self.residual)
    }
}
