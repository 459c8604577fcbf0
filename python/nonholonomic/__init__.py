"""nonholonomic: analysis and motion planning of nonholonomic robots.

The Rust toolkit from Python::

    import nonholonomic as nh
    m = nh.Model("src-manipulator")
    r = m.plan()                       # task T01 by the Jacobian pseudoinverse
    r.status, r.final_state, r.coefficients
    batch = m.plan_many(starts, goals)  # in parallel, the GIL released

Every result's ``to_dict()`` equals the command line's ``--json`` output;
bad input raises ``ValueError`` with the command line's message.
"""

from __future__ import annotations

import json
import os
from typing import Any

from . import _native
from ._model import Model
from ._results import (
    AnalysisResult,
    BatchResult,
    CheckResult,
    Control,
    GridResult,
    NormalFormResult,
    PlanResult,
    SimulationResult,
    SingularityResult,
)

__version__ = "0.1.0"

__all__ = [
    "Model",
    "Control",
    "PlanResult",
    "BatchResult",
    "SimulationResult",
    "AnalysisResult",
    "SingularityResult",
    "GridResult",
    "NormalFormResult",
    "CheckResult",
    "catalog",
    "check_model",
    "report",
    "models",
    "tasks",
    "__version__",
]


def catalog() -> dict[str, Any]:
    """Every built-in model (parameters, states, inputs, angles) and task,
    as ``nonholonomic models --json`` prints them."""
    return json.loads(_native.catalog_json())  # type: ignore[no-any-return]


def report(
    task: str = "T01",
    output: str | os.PathLike[str] = "report",
    *,
    harmonics: int | None = None,
    params: dict[str, float] | None = None,
) -> str:
    """Write the HTML report of a built-in task (``nonholonomic report
    --task``): one self-contained page (images embedded, no network) with the
    task, the result, the time-response plot, the animation and the command
    that reproduces it, in the folder ``output``. Returns the page's path."""
    page, _status = _native.report(
        str(task), os.fspath(output), harmonics, [(str(k), float(v)) for k, v in (params or {}).items()]
    )
    return page


def check_model(path: str | os.PathLike[str], params: dict[str, float] | None = None) -> CheckResult:
    """Check a model file (``nonholonomic check-model FILE --json``): that it
    loads, with its states, inputs, parameters, expressions, default task and
    the growth vector at the task's start. Bad files raise ``ValueError``
    with the loader's message (line and column)."""
    name = os.fspath(path)
    if not name.endswith(".toml"):
        raise ValueError(f"'{name}' is not a model file; give a path ending in .toml")
    return Model(name, params).check()


def models() -> list[str]:
    """The names of the built-in models."""
    return [m["name"] for m in catalog()["models"]]


def tasks() -> list[str]:
    """The names of the built-in tasks (T01–T12 and the reference tasks)."""
    return [t["name"] for t in catalog()["tasks"]]
