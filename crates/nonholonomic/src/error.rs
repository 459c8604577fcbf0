//! Typed errors of the library: misuse and broken numerics only.
//!
//! Outcomes of algorithms (a planner that did not converge, a singular control)
//! are *values* ([`crate::plan::PlanStatus`]), not errors.

use thiserror::Error;

/// Errors raised by the library for invalid input or failed numerics.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum Error {
    /// A vector has the wrong number of entries.
    #[error("{what} has {got} entries but {expected} are needed")]
    Dimension {
        /// What the vector is (e.g. "start state").
        what: String,
        /// Number of entries expected.
        expected: usize,
        /// Number of entries given.
        got: usize,
    },
    /// A value is NaN or infinite.
    #[error("{what} contains a non-finite value ({value}); give finite numbers")]
    NonFinite {
        /// What the value is.
        what: String,
        /// The offending value.
        value: f64,
    },
    /// An option has a value outside its admissible range.
    #[error("invalid {what}: {reason}")]
    InvalidOption {
        /// The option.
        what: String,
        /// Why it is invalid and how to fix it.
        reason: String,
    },
    /// A quantity is not defined at a point (a singular point of the model):
    /// a result to report, with where and what.
    #[error("{what} is not defined at q = {at:?}: {detail}")]
    Undefined {
        /// What (e.g. "the field \[g1,g2\]").
        what: String,
        /// The point.
        at: Vec<f64>,
        /// Which entry and why.
        detail: String,
    },
    /// The ODE integrator failed (step size underflow, too many steps, non-finite state).
    #[error("integration failed at t = {t}: {reason}")]
    Integration {
        /// Time reached.
        t: f64,
        /// Why.
        reason: String,
    },
}

/// Result alias of the library.
pub type Result<T> = std::result::Result<T, Error>;

/// Check that `v` has `expected` finite entries.
pub fn check_vector(what: &str, v: &[f64], expected: usize) -> Result<()> {
    if v.len() != expected {
        return Err(Error::Dimension {
            what: what.to_string(),
            expected,
            got: v.len(),
        });
    }
    check_finite(what, v)
}

/// Check that every entry of `v` is finite.
pub fn check_finite(what: &str, v: &[f64]) -> Result<()> {
    match v.iter().find(|x| !x.is_finite()) {
        Some(&value) => Err(Error::NonFinite {
            what: what.to_string(),
            value,
        }),
        None => Ok(()),
    }
}

/// Check that `value` is finite and strictly positive.
pub fn check_positive(what: &str, value: f64) -> Result<()> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(Error::InvalidOption {
            what: what.to_string(),
            reason: format!("{value} must be a finite number > 0"),
        })
    }
}
