//! Checks of a task, its control basis and the planner options before any
//! integration: every violation is an [`Error`] for the caller, never a
//! [`super::PlanStatus`].

use super::PlannerOptions;
use super::Task;
use super::goal::Goal;
use crate::error::{Error, Result, check_positive, check_vector};
use crate::param::Parametrization;
use crate::system::ControlAffine;

/// Check the start, goal and horizon of `task` against `sys` and `param`,
/// and the admissible ranges of `opts`.
pub(super) fn validate<M: ControlAffine + ?Sized>(
    sys: &M,
    task: &Task,
    param: &Parametrization,
    opts: &PlannerOptions,
) -> Result<()> {
    check_vector("start state", &task.start, sys.nx())?;
    check_vector("goal state", &task.goal, sys.nx())?;
    check_positive("horizon", task.horizon)?;
    if (task.horizon - param.horizon()).abs() > 1e-12 * task.horizon {
        return Err(Error::InvalidOption {
            what: "horizon".into(),
            reason: format!(
                "the task's horizon {} differs from the control basis horizon {}",
                task.horizon,
                param.horizon()
            ),
        });
    }
    check_positive("tolerance", opts.tol)?;
    check_positive("integrator rtol", opts.integrator.rtol)?;
    check_positive("integrator atol", opts.integrator.atol)?;
    check_positive("perturbation", opts.perturbation)?;
    if !(opts.gamma > 0.0 && opts.gamma <= 1.0) {
        return Err(Error::InvalidOption {
            what: "step length gamma".into(),
            reason: format!("{} must be in (0, 1]", opts.gamma),
        });
    }
    if !(opts.singular_tol > 0.0 && opts.singular_tol < 1.0) {
        return Err(Error::InvalidOption {
            what: "singular tolerance".into(),
            reason: format!("{} must be in (0, 1)", opts.singular_tol),
        });
    }
    if opts.max_iter == 0 {
        return Err(Error::InvalidOption {
            what: "maximum number of iterations".into(),
            reason: "must be at least 1".into(),
        });
    }
    Ok(())
}

/// Check that an output goal has at least one output.
pub(super) fn validate_goal(goal: &dyn Goal) -> Result<()> {
    if goal.dim() == 0 {
        return Err(Error::InvalidOption {
            what: "goal".into(),
            reason: "it has no outputs".into(),
        });
    }
    Ok(())
}
