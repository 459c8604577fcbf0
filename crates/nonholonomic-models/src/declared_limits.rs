//! The plan limits a model file declares (issue 13): `[bounds]`
//! (`name = [lo, hi]` on a state or an input, `-inf`/`inf` for an open side)
//! and `[[constraint]]` tables (`name`, `expr`, meaning expr ≥ 0 along the
//! whole plan), read the same way by the expression model files
//! ([`crate::file_model`]) and the Chaplygin files ([`crate::chaplygin::file`]).
//! They are used by default by every plan of the model and extended by the
//! request's (see `api::limits`).
//!
//! ```toml
//! [bounds]
//! theta2 = [0.3, 2.8]
//! s1 = [-5.5, 5.5]
//!
//! [[constraint]]
//! name = "obstacle"
//! expr = "(x - 1)^2 + (y - 0.4)^2 - 0.3^2"
//! ```

use serde::Deserialize;

/// One `[[constraint]]` table: `expr >= 0` along the whole plan.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct PathConstraintSpec {
    /// Its name in reports (default `constraint <k>`).
    name: Option<String>,
    /// h(q), in the expression language.
    expr: String,
}

/// The limits a model file declares for its plans.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct DeclaredLimits {
    /// (state or input name, lower, upper); an infinite side is absent.
    pub bounds: Vec<(String, Option<f64>, Option<f64>)>,
    /// (name, expression text).
    pub constraints: Vec<(String, String)>,
}

impl DeclaredLimits {
    /// Read `bounds` and `constraints` over the state and input `names`,
    /// checking names and lo ≤ hi; `check(expr, what)` checks that an
    /// expression parses (its error is returned as is), `invalid` makes the
    /// error of a bad bound.
    pub(crate) fn parse<E>(
        bounds: &toml::Table,
        constraints: &[PathConstraintSpec],
        names: &[&str],
        invalid: impl Fn(String) -> E,
        mut check: impl FnMut(&str, &str) -> Result<(), E>,
    ) -> Result<Self, E> {
        let mut out = Self::default();
        for (name, value) in bounds {
            if !names.contains(&name.as_str()) {
                return Err(invalid(format!(
                    "[bounds] {name}: not a state or input; known: {}",
                    names.join(", ")
                )));
            }
            let (lo, hi) = value
                .as_array()
                .filter(|a| a.len() == 2)
                .and_then(|a| {
                    let num = |v: &toml::Value| v.as_float().or(v.as_integer().map(|i| i as f64));
                    Some((num(&a[0])?, num(&a[1])?))
                })
                .ok_or_else(|| {
                    invalid(format!(
                        "[bounds] {name} = {value}: give [lo, hi] (numbers; -inf or inf for an open side)"
                    ))
                })?;
            if lo.is_nan()
                || hi.is_nan()
                || lo > hi
                || lo == f64::INFINITY
                || hi == f64::NEG_INFINITY
            {
                return Err(invalid(format!(
                    "[bounds] {name} = [{lo}, {hi}]: needs lo <= hi"
                )));
            }
            out.bounds.push((
                name.clone(),
                lo.is_finite().then_some(lo),
                hi.is_finite().then_some(hi),
            ));
        }
        for (k, c) in constraints.iter().enumerate() {
            let name = c
                .name
                .clone()
                .unwrap_or_else(|| format!("constraint {}", k + 1));
            check(&c.expr, &format!("[[constraint]] '{name}' expr"))?;
            out.constraints.push((name, c.expr.clone()));
        }
        Ok(out)
    }
}
