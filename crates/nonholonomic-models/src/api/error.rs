//! Errors of the facade: bad requests, named by the request field, and the
//! errors of the layers below.

use thiserror::Error;

use crate::chaplygin::ChaplyginError;
use crate::chaplygin::controllability::ControllabilityError;
use crate::chaplygin::perturbation::PerturbationError;
use crate::registry::ModelError;

/// Why a request cannot be carried out. Non-convergence is not an error: it
/// is the status of an outcome.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum ApiError {
    /// A request field has a bad value. `field` is the request's field name
    /// (`horizon`, `rank_tol`, `zf`, ...); front ends map it to their own
    /// spelling (the CLI: `--horizon`, `--rank-tol`, `--zf`).
    #[error("{field} {reason}")]
    Field {
        /// The request field.
        field: &'static str,
        /// What is wrong with it and how to fix it, starting with the value
        /// or a verb ("0 must be > 0", "has 2 coordinates but ...").
        reason: String,
    },
    /// A request that does not fit the model or contradicts itself; request
    /// fields it names are in backticks (`zf`), for front ends to respell.
    #[error("{0}")]
    Request(String),
    /// The model (name, file, parameters) is invalid.
    #[error(transparent)]
    Model(#[from] ModelError),
    /// The core library refused an input or its numerics failed.
    #[error(transparent)]
    Core(#[from] nonholonomic::Error),
    /// Chaplygin body parameters that do not describe a body.
    #[error(transparent)]
    Chaplygin(#[from] ChaplyginError),
    /// The perturbative or exact maneuver planner cannot plan.
    #[error(transparent)]
    Perturbation(#[from] PerturbationError),
    /// A drawing cannot be built from the motion.
    #[error(transparent)]
    Scene(#[from] crate::scene::SceneError),
    /// The Sec. 5 controllability analysis cannot run.
    #[error(transparent)]
    Controllability(#[from] ControllabilityError),
}

impl ApiError {
    /// A bad value of request field `field`.
    pub(crate) fn field(field: &'static str, reason: impl Into<String>) -> Self {
        Self::Field {
            field,
            reason: reason.into(),
        }
    }
}
