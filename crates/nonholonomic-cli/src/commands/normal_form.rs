//! `nonholonomic normal-form`.

use anyhow::{Result, bail};
use nonholonomic::analysis::{Composed, FeedbackTransform, equivalence_residual, to_eq17};
use nonholonomic_models::registry::{self, Model};
use nonholonomic_models::src_normal_forms::{
    AbsoluteToReduced, Branch, NormalFormSystem, ReducedToRegular, ReducedToSingular,
    RelativeToRegular, RelativeToSingular,
};
use nonholonomic_models::{SrcForm, SrcManipulator};
use serde_json::json;

use super::{check_state, resolve_model};
use crate::Outcome;
use crate::args::NormalFormArgs;
use crate::input;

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

pub fn run(a: &NormalFormArgs) -> Result<Outcome> {
    let name = a
        .model
        .model
        .clone()
        .unwrap_or_else(|| "src-manipulator".into());
    registry::build(&name, &[])?;
    let resolved = resolve_model(&name, &[], &a.model.params)?;
    let Model::Src(m) = resolved.model else {
        bail!(
            "normal-form is defined for the SRC manipulator (models src-manipulator, src-manipulator-29, src-manipulator-30), not '{name}'"
        );
    };
    let q = match &a.at {
        Some(text) => input::vector("--at", text)?,
        None if m.form == SrcForm::Relative => vec![0.0, std::f64::consts::FRAC_PI_2, 0.0],
        None => bail!("give --at in the coordinates of {name}"),
    };
    check_state("--at", &q, &resolved.model)?;
    let theta2 = match m.form {
        SrcForm::Relative => q[1],
        SrcForm::Absolute => q[1] - q[0],
        SrcForm::Reduced => q[0],
    };
    let drift = m.params.p3 != 0.0;
    let on_s = theta2.sin().abs() < 1e-10;
    let form = match a.form {
        Some(f @ 31..=34) => f,
        Some(f) => bail!("--form {f}: the normal forms are 31, 32, 33 and 34"),
        None => match (drift, on_s) {
            (true, false) => 31,
            (true, true) => 32,
            (false, false) => 33,
            (false, true) => 34,
        },
    };
    if (form == 31 || form == 32) != drift {
        bail!(
            "normal form ({form}) does not apply with p3 = {}: use {} (Theorem 1)",
            m.params.p3,
            if drift { "31 or 32" } else { "33 or 34" }
        );
    }
    let target = NormalFormSystem::by_number(form).unwrap_or(NormalFormSystem { drift, power: 1 });
    let regular = form == 31 || form == 33;
    if regular && on_s {
        bail!(
            "normal form ({form}) does not apply on S (sin theta2 = 0): use {}",
            if drift { 32 } else { 34 }
        );
    }
    let branch = if theta2.cos() > 1e-12 {
        Branch::Zero
    } else if theta2.cos() < -1e-12 {
        Branch::Pi
    } else if regular {
        Branch::Zero
    } else {
        bail!(
            "normal form ({form}) does not apply at cos theta2 = 0: its charts are |theta2| < pi/2 and |theta2 - pi| < pi/2"
        );
    };
    let e = match (m.form, regular) {
        (SrcForm::Relative, true) => evaluate(&m, &RelativeToRegular(m), &target, &q, "(45)-(46)")?,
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
        (SrcForm::Reduced, true) => evaluate(&m, &ReducedToRegular(m), &target, &q, "(41)-(42)")?,
        (SrcForm::Reduced, false) => {
            evaluate(&m, &ReducedToSingular(m, branch), &target, &q, "(43)-(44)")?
        }
    };
    let (alpha, beta) = to_eq17(&e.alpha_new, &e.beta_new)?;
    if a.json {
        let v = json!({
            "model": name,
            "p3": m.params.p3,
            "at": q,
            "normal_form": form.to_string(),
            "transformation": e.equations,
            "branch": if regular { serde_json::Value::Null } else { json!(if branch == Branch::Zero { "theta2 = 0" } else { "theta2 = pi" }) },
            "z": e.z,
            "feedback_new_from_old": {"alpha": e.alpha_new, "beta": e.beta_new},
            "feedback_eq17": {"alpha": alpha, "beta": beta},
            "residual": e.residual,
        });
        println!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        println!(
            "nonholonomic normal-form: {name} (p3 = {}) at {:?}",
            m.params.p3, q
        );
        println!(
            "  normal form ({form}) by the transformation {}",
            e.equations
        );
        println!("  z = phi(q) = {:?}", e.z);
        println!(
            "  feedback v = alpha' + beta' u: alpha' = {:?}, beta' = {:?}",
            e.alpha_new, e.beta_new
        );
        println!("  eq. (17) form u = alpha + beta v: alpha = {alpha:?}, beta = {beta:?}");
        println!("  eq. (18) residual = {:.2e}", e.residual);
    }
    Ok(Outcome::Success)
}
