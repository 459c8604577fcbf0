//! Plan limits (issue 13): the request's `bounds` and `constraints` joined
//! with a model file's `[bounds]` and `[[constraint]]`, as the core's
//! [`Constraints`]. One meaning for every front end:
//!
//! - `bounds`: name → [lo, hi] (either may be null) on a state or an input:
//!   lo ≤ qᵢ(t) ≤ hi or lo ≤ uⱼ(t) ≤ hi for all t ∈ [0, T]; a request's
//!   bound replaces the file's bound on the same name;
//! - `constraints`: expressions h in the model-file language over the state
//!   names (and a file model's params), meaning h(q(t)) ≥ 0 for all t; they
//!   are added to the file's.

use std::collections::BTreeMap;
use std::sync::Arc;

use nonholonomic::plan::{Bound, Constraints, PathLimit};

use super::{ApiError, Model, Result};
use crate::file_model::StateExpression;
use crate::registry;

/// The bounds of a request: name → [lo, hi], null for an open side.
pub type BoundsSpec = BTreeMap<String, [Option<f64>; 2]>;

impl Model {
    /// The limits a model file declares: its `[bounds]` and its
    /// `[[constraint]]` (name, expression), Chaplygin files included; empty
    /// for built-in models.
    #[allow(clippy::type_complexity)]
    pub fn declared_limits(
        &self,
    ) -> (
        Vec<(String, Option<f64>, Option<f64>)>,
        Vec<(String, String)>,
    ) {
        match &self.system {
            registry::Model::File(fm) => (fm.bounds().to_vec(), fm.path_constraints().to_vec()),
            registry::Model::Chaplygin(robot) => {
                let l = robot.declared_limits();
                (l.bounds.clone(), l.constraints.clone())
            }
            _ => (Vec::new(), Vec::new()),
        }
    }

    /// A path constraint h(q) ≥ 0 of this model from its expression text.
    fn path_expression(&self, text: &str) -> std::result::Result<StateExpression, String> {
        match &self.system {
            registry::Model::File(fm) => fm.state_expression(text),
            _ => StateExpression::new(text, &self.state_names(), &[]),
        }
    }

    /// The constraints of a plan: the model file's, extended (and, for a
    /// bound on the same name, overridden) by the request's.
    pub fn constraints(&self, bounds: &BoundsSpec, constraints: &[String]) -> Result<Constraints> {
        let states = self.state_names();
        let inputs = self.input_names();
        let (mut declared, mut exprs) = self.declared_limits();
        for (name, [lo, hi]) in bounds {
            for v in [lo, hi].into_iter().flatten() {
                if !v.is_finite() {
                    return Err(ApiError::field(
                        "bounds",
                        format!(
                            "{name}: {v} is not a finite number (leave the side out for no limit)"
                        ),
                    ));
                }
            }
            if lo.is_none() && hi.is_none() {
                return Err(ApiError::field(
                    "bounds",
                    format!("{name}: give a lower or an upper limit (NAME=LO..HI)"),
                ));
            }
            declared.retain(|(n, _, _)| n != name);
            declared.push((name.clone(), *lo, *hi));
        }
        let mut out = Constraints::default();
        for (name, lo, hi) in declared {
            if let (Some(l), Some(h)) = (lo, hi)
                && l > h
            {
                return Err(ApiError::field(
                    "bounds",
                    format!("{name}: the lower limit {l} exceeds the upper limit {h}"),
                ));
            }
            let bound = |index| Bound {
                name: name.clone(),
                index,
                lower: lo,
                upper: hi,
            };
            if let Some(i) = states.iter().position(|s| *s == name) {
                out.state_bounds.push(bound(i));
            } else if let Some(j) = inputs.iter().position(|s| *s == name) {
                out.input_bounds.push(bound(j));
            } else {
                return Err(ApiError::field(
                    "bounds",
                    format!(
                        "{name}: not a state or an input of {}; states: {}; inputs: {}",
                        self.name,
                        states.join(", "),
                        inputs.join(", ")
                    ),
                ));
            }
        }
        exprs.extend(
            constraints
                .iter()
                .map(|t| (t.trim().to_string(), t.clone())),
        );
        for (name, text) in exprs {
            if text.trim().is_empty() {
                return Err(ApiError::field("constraints", "is an empty expression"));
            }
            let h = self
                .path_expression(&text)
                .map_err(|e| ApiError::field("constraints", format!("\"{text}\": {e}")))?;
            out.path.push(PathLimit {
                name,
                text: text.trim().to_string(),
                h: Arc::new(h),
            });
        }
        Ok(out)
    }
}
