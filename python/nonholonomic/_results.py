"""Result objects: each keeps the command line's ``--json`` output
(``to_dict()``) and offers its numbers as attributes and numpy arrays."""

from __future__ import annotations

import base64
import copy
import html
import json
import os
import tempfile
from typing import TYPE_CHECKING, Any, Iterator

import numpy as np

if TYPE_CHECKING:
    from ._model import Model

__all__ = [
    "Control",
    "PlanResult",
    "BatchResult",
    "CheckResult",
    "SimulationResult",
    "AnalysisResult",
    "SingularityResult",
    "GridResult",
    "NormalFormResult",
]

_SUCCESS = {"converged"}


def _rust_e17(v: float) -> str:
    """``v`` as Rust's ``{:.17e}`` writes it (``1.5e-5``, ``NaN``, ``inf``)."""
    if v != v:
        return "NaN"
    if v in (float("inf"), float("-inf")):
        return "inf" if v > 0 else "-inf"
    mantissa, exp = f"{v:.17e}".split("e")
    return f"{mantissa}e{int(exp)}"


def _nan(v: Any) -> float:
    return float("nan") if v is None else float(v)


class Control:
    """A control u(t) = Σ λᵢ φᵢ(t) in a basis on [0, T]: the core's control
    object (``"control"`` of ``plan --json``), one row of coefficients per input.

    ``Control(basis, horizon, coefficients, **size)``, e.g.
    ``Control("fourier", 1.0, [[...], [...]], harmonics=2)``.
    """

    def __init__(self, basis: str, horizon: float, coefficients: Any, **size: int) -> None:
        self.basis = str(basis)
        self.horizon = float(horizon)
        self.coefficients = np.array(coefficients, dtype=float)
        if self.coefficients.ndim != 2:
            raise ValueError(
                "coefficients must be a table: one list of coefficients per input"
            )
        self.size = {k: int(v) for k, v in size.items()}

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> "Control":
        """The control of a ``"control"`` JSON object (or of a whole plan output)."""
        d = d.get("control", d)
        size = {k: v for k, v in d.items() if k not in ("basis", "horizon", "coefficients")}
        return cls(d["basis"], d["horizon"], d["coefficients"], **size)

    def to_dict(self) -> dict[str, Any]:
        """The control object as the command line writes it."""
        out: dict[str, Any] = {"basis": self.basis, "horizon": self.horizon}
        out.update(self.size)
        out["coefficients"] = self.coefficients.tolist()
        return out

    @property
    def energy(self) -> float:
        """∫₀ᵀ|u|²dt = |λ|² (orthonormal bases)."""
        return float(np.sum(self.coefficients**2))

    def __eq__(self, other: object) -> bool:
        return isinstance(other, Control) and self.to_dict() == other.to_dict()

    def __repr__(self) -> str:
        size = ", ".join(f"{k}={v}" for k, v in self.size.items())
        return (
            f"Control({self.basis!r}, horizon={self.horizon}, {size}, "
            f"coefficients shape {self.coefficients.shape})"
        )


class _Result:
    """A command's outcome: ``to_dict()`` is its ``--json`` output."""

    _d: dict[str, Any]

    def __init__(self, d: dict[str, Any], model: "Model | None" = None) -> None:
        self._d = d
        self._model = model

    def to_dict(self) -> dict[str, Any]:
        """The outcome as the command line's ``--json`` prints it (a copy)."""
        return copy.deepcopy(self._d)

    def __getitem__(self, key: str) -> Any:
        return self._d[key]

    def keys(self) -> Any:
        """The keys of :meth:`to_dict`."""
        return self._d.keys()

    @property
    def model_name(self) -> str:
        """The model's name (or file path)."""
        return str(self._d.get("model", ""))

    def __repr__(self) -> str:
        return f"{type(self).__name__}({json.dumps(self._d)[:200]}...)"

    def __eq__(self, other: object) -> bool:
        return type(other) is type(self) and self._d == other._d


def _png_of(write: Any) -> bytes:
    fd, path = tempfile.mkstemp(suffix=".png")
    os.close(fd)
    try:
        write(path)
        with open(path, "rb") as f:
            return f.read()
    finally:
        os.unlink(path)


class PlanResult:
    """The outcome of :meth:`Model.plan`: a task plan (start → goal) or a
    Chaplygin maneuver. Non-convergence is a ``status``, not an exception.

    ``to_dict()`` equals the command line's ``plan --json`` output."""

    def __init__(self, native: Any, model: "Model", request: dict[str, Any]) -> None:
        self._native = native
        self._model = model
        self._request = request
        self._dict: dict[str, Any] | None = None

    # Pickling: the model, the request and the JSON outcome; a restored
    # result answers from the JSON (pictures and trajectories re-plan).
    def __getstate__(self) -> dict[str, Any]:
        return {"model": self._model, "request": self._request, "dict": self.to_dict()}

    def __setstate__(self, state: dict[str, Any]) -> None:
        self._native = None
        self._model = state["model"]
        self._request = state["request"]
        self._dict = state["dict"]

    def _ensure_native(self) -> Any:
        if self._native is None:
            self._native = self._model._native.plan(self._request)
        return self._native

    def to_dict(self) -> dict[str, Any]:
        """The outcome as ``nonholonomic plan --json`` prints it (a copy)."""
        if self._dict is None:
            self._dict = json.loads(self._native.to_json())
        return copy.deepcopy(self._dict)

    @property
    def _d(self) -> dict[str, Any]:
        if self._dict is None:
            self._dict = json.loads(self._native.to_json())
        return self._dict

    @property
    def kind(self) -> str:
        """``"task"`` (point to point) or ``"maneuver"`` (Chaplygin)."""
        if self._native is not None:
            return str(self._native.kind)
        return "task" if "final_state" in self._d else "maneuver"

    @property
    def status(self) -> str:
        """How the run ended: ``converged``, ``max_iterations``, ``stalled``,
        ``singular``, ``diverged`` or ``approximate`` (the CLI's strings)."""
        if self._native is not None:
            return str(self._native.status)
        return str(self._d["status"])

    @property
    def converged(self) -> bool:
        """Whether the goal was reached within the tolerance."""
        if self._native is not None:
            return bool(self._native.converged)
        return self.status in _SUCCESS

    @property
    def succeeded(self) -> bool:
        """Converged, or the perturbative planner's approximate plan (the
        command line exits with success on it)."""
        return self.converged or self.status == "approximate"

    @property
    def message(self) -> str:
        """A sentence on the outcome."""
        return str(self._d["message"])

    @property
    def iterations(self) -> int | None:
        """Iterations of the planner (None for the perturbative planner)."""
        if self._native is not None:
            return self._native.iterations  # type: ignore[no-any-return]
        v = self._d.get("iterations")
        return None if v is None else int(v)

    @property
    def endpoint_error(self) -> float:
        """‖K(λ) − q_d‖ at the verified end point (maneuvers: the error of
        the exact planner, else the output error)."""
        if self._native is not None:
            return float(self._native.endpoint_error)
        d = self._d
        if "final_state" in d:
            return _nan(d["endpoint_error"])
        return _nan(d.get("endpoint_error", d.get("output_error")))

    @property
    def final_state(self) -> np.ndarray:
        """K(λ), shape (n,) (maneuvers: the final outputs z, x, shape (5,))."""
        if self._native is not None:
            return np.array(self._native.final_state, dtype=float)
        d = self._d
        if "final_state" in d:
            return np.array(d["final_state"], dtype=float)
        return np.array(list(d["z_final"]) + list(d["x_final"]), dtype=float)

    @property
    def coefficients(self) -> np.ndarray | None:
        """The coefficients λ, shape (m, N) (None for the perturbative planner)."""
        if self._native is not None:
            c = self._native.coefficients
        else:
            ctl = self._d.get("control")
            c = None if ctl is None else ctl["coefficients"]
        return None if c is None else np.array(c, dtype=float)

    @property
    def control_energy(self) -> float:
        """∫₀ᵀ|u|²dt."""
        if self._native is not None:
            return float(self._native.control_energy)
        return float(self._d["control_energy"])

    @property
    def sigma_min(self) -> float:
        """σ_min of the end-point Jacobian at the result (NaN if not reported)."""
        if self._native is not None:
            return float(self._native.sigma_min)
        return _nan(self._d.get("sigma_min"))

    @property
    def endpoint_method(self) -> str | None:
        """The end-point map the plan used: ``"integrator"``,
        ``"quadrature"`` (a cascade's) or ``"collocation"`` (what
        ``endpoint="auto"`` chose, or the integrator where a fixed rule gave
        way to it), None for a Chaplygin maneuver."""
        v = self._d.get("endpoint_method")
        return None if v is None else str(v)

    @property
    def derivatives(self) -> dict[str, str | None] | None:
        """How the plan's derivatives were computed: ``{"jacobian": ...,
        "hessian": ...}`` with ``"quadrature"``, ``"forward"`` (sensitivities),
        ``"adjoint"`` or ``"collocation"`` (the collocation's discrete
        adjoint) (the goal's Jacobian in the last iteration phase;
        the minimum-energy SQP's Hessians, None without refinement)."""
        v = self._d.get("derivatives")
        if not isinstance(v, dict):
            return None
        return {k: (None if v.get(k) is None else str(v.get(k))) for k in ("jacobian", "hessian")}

    @property
    def max_constraint_violation(self) -> float | None:
        """The worst violation of the plan's limits on the dense check grid
        (None for a plan without limits); ``to_dict()["constraints"]`` has
        each limit's smallest margin and where."""
        v = self._d.get("max_constraint_violation")
        return None if v is None else float(v)

    @property
    def wall_time_s(self) -> float:
        """Wall time of the Rust planner [s]."""
        if self._native is not None:
            return float(self._native.wall_time_s)
        return float(self._d["wall_time_s"])

    @property
    def horizon(self) -> float:
        """The horizon T [s]."""
        return float(self._d["horizon"])

    @property
    def control(self) -> Control | None:
        """The control (a :class:`Control`; None for the perturbative planner),
        for :meth:`Model.simulate` or as ``initial=`` of another plan."""
        if self._native is not None:
            c = json.loads(self._native.control_json())
        else:
            c = self._d.get("control")
        return None if c is None else Control.from_dict(c)

    def trajectory(self, times: Any = None) -> tuple[np.ndarray, np.ndarray]:
        """States (k, n) in the model's coordinates and controls (k, m) at
        ``times`` (sorted, in [0, T]; an int N: N + 1 equally spaced times;
        default 201), integrated from the start with an exact integrator stop
        at every time. Chaplygin maneuvers too: the exact planner's torques,
        or the perturbative plan."""
        sim = self.simulate(times)
        return sim.states, sim.inputs

    def simulate(self, times: Any = None) -> "SimulationResult":
        """Re-simulate this plan's control from its start
        (:meth:`Model.simulate`), sampled at ``times`` (as in
        :meth:`trajectory`), at the plan's integrator tolerance."""
        rtol = float(self._request.get("rtol", 1e-12))
        if times is None:
            times = 200
        c = self.control
        if c is not None:
            start = self._d.get("start")
            return self._model.simulate(c, start, times, rtol=rtol)
        # A perturbative maneuver: its plan is simulated from the maneuver.
        req: dict[str, Any] = {"rtol": rtol, "maneuver": dict(self._request.get("maneuver", {}))}
        req["maneuver"].pop("initial", None)
        return self._model._simulate(req, times)

    def plot(self, path: str | os.PathLike[str] | None = None, *, samples: int = 200) -> Any:
        """Draw the time response as the command line's ``plan --plot`` does
        (.png or .svg, by the extension); without a path, return PNG bytes."""
        native = self._ensure_native()
        if path is None:
            return _png_of(lambda p: native.write_files(p, None, samples))
        native.write_files(os.fspath(path), None, samples)
        return os.fspath(path)

    def animate(self, path: str | os.PathLike[str] = "animation.gif", *, frames: int = 60) -> int:
        """Animate this plan's motion (``nonholonomic animate --control``):
        .gif frames or a stroboscopic .svg; returns the number of frames."""
        return self._model.animate(path, self, frames=frames)

    def to_csv(self, path: str | os.PathLike[str], *, samples: int = 200) -> str:
        """Write t, states and controls as CSV (``plan --trajectory``)."""
        self._ensure_native().write_files(None, os.fspath(path), samples)
        return os.fspath(path)

    def figure(self, times: Any = None) -> Any:
        """A matplotlib Figure of states and controls (needs matplotlib)."""
        import matplotlib.pyplot as plt  # type: ignore[import-not-found, unused-ignore]

        q, u = self.trajectory(times)
        t = np.linspace(0.0, self.horizon, q.shape[0]) if times is None or isinstance(times, int) else np.asarray(times)
        fig, (a, b) = plt.subplots(2, 1, sharex=True)
        for k, name in enumerate(self._model.state_names):
            a.plot(t, q[:, k], label=name)
        for j, name in enumerate(self._model.input_names):
            b.plot(t, u[:, j], label=name)
        a.legend()
        b.legend()
        b.set_xlabel("t [s]")
        return fig

    def summary(self) -> str:
        """The command line's text summary."""
        return str(self._ensure_native().summary())

    def __repr__(self) -> str:
        return (
            f"<PlanResult {self.status} on {self._d.get('model')}: {self.iterations} iterations, "
            f"endpoint error {self.endpoint_error:.3e}, energy {self.control_energy:.6g}>"
        )

    def _repr_png_(self) -> bytes | None:
        try:
            return self.plot()  # type: ignore[no-any-return]
        except Exception:
            return None

    def _repr_html_(self) -> str:
        png = self._repr_png_()
        img = (
            f'<img src="data:image/png;base64,{base64.b64encode(png).decode()}" style="max-width:100%"/>'
            if png
            else ""
        )
        return f"<pre>{html.escape(self.summary())}</pre>{img}"


class BatchResult:
    """The outcome of :meth:`Model.plan_many`: one row per task, as arrays.
    Row k is bit-identical to ``model.plan(starts[k], goals[k], ...)``.

    Attributes (B rows, n states, m inputs, N basis functions):
    ``status`` (B,) the CLI's status strings; ``converged`` (B,) bool;
    ``iterations`` (B,) int; ``endpoint_error`` (B,); ``final_state`` (B, n);
    ``coefficients`` (B, m, N); ``control_energy`` (B,); ``sigma_min`` (B,);
    ``wall_time_s`` (B,) the Rust planner's wall time of each row."""

    status: np.ndarray
    converged: np.ndarray
    iterations: np.ndarray
    endpoint_error: np.ndarray
    final_state: np.ndarray
    coefficients: np.ndarray
    control_energy: np.ndarray
    sigma_min: np.ndarray
    wall_time_s: np.ndarray

    def __init__(self, arrays: dict[str, Any]) -> None:
        b, n, m, N = arrays["shape"]

        def f64(key: str) -> np.ndarray:
            return np.frombuffer(arrays[key], dtype=np.float64).copy()

        self.status = np.array(arrays["status"], dtype=object)
        self.converged = np.asarray(arrays["converged"], dtype=bool)
        self.iterations = np.asarray(arrays["iterations"], dtype=np.int64)
        self.endpoint_error = f64("endpoint_error")
        self.final_state = f64("final_state").reshape(b, n)
        self.coefficients = f64("coefficients").reshape(b, m, N)
        self.control_energy = f64("control_energy")
        self.sigma_min = f64("sigma_min")
        self.wall_time_s = f64("wall_time_s")

    _FIELDS = (
        "status", "converged", "iterations", "endpoint_error", "final_state",
        "coefficients", "control_energy", "sigma_min", "wall_time_s",
    )

    def __len__(self) -> int:
        return int(self.status.shape[0])

    def row(self, k: int) -> dict[str, Any]:
        """Row ``k`` as a dict of its values."""
        return {f: getattr(self, f)[k] for f in self._FIELDS}

    def __iter__(self) -> Iterator[dict[str, Any]]:
        return (self.row(k) for k in range(len(self)))

    def to_dict(self) -> dict[str, Any]:
        """The arrays as lists (JSON-ready)."""
        return {f: getattr(self, f).tolist() for f in self._FIELDS}

    @classmethod
    def concatenate(cls, parts: list["BatchResult"]) -> "BatchResult":
        """Join batches (e.g. the chunks of a Dask sweep) in order."""
        out = cls.__new__(cls)
        for f in cls._FIELDS:
            setattr(out, f, np.concatenate([getattr(p, f) for p in parts]))
        return out

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, BatchResult):
            return False
        return all(
            np.array_equal(getattr(self, f), getattr(other, f), equal_nan=f not in ("status",))
            if f != "status"
            else bool(np.all(self.status == other.status))
            for f in self._FIELDS
            if f != "wall_time_s"
        )

    def __repr__(self) -> str:
        return f"<BatchResult {len(self)} plans, {int(self.converged.sum())} converged>"


class SimulationResult(_Result):
    """The outcome of :meth:`Model.simulate` (``simulate --json``), with the
    sampled motion: ``times`` (k,), ``states`` (k, n) in the model's
    coordinates, ``inputs`` (k, m)."""

    def __init__(
        self, d: dict[str, Any], model: "Model", request: dict[str, Any], motion: Any = None
    ) -> None:
        super().__init__(d, model)
        self._request = request
        t, q, u = motion if motion is not None else ([], [], [])
        n, m = model.nx, model.nu
        self.times: np.ndarray = np.array(t, dtype=float)
        """Sample times (k,)."""
        self.states: np.ndarray = np.array(q, dtype=float).reshape(len(t), n)
        """States at the sample times (k, n), in the model's coordinates."""
        self.inputs: np.ndarray = np.array(u, dtype=float).reshape(len(t), m)
        """Inputs at the sample times (k, m)."""

    @property
    def final_state(self) -> np.ndarray:
        """q(T)."""
        return np.array(self._d["final_state"], dtype=float)

    @property
    def start(self) -> np.ndarray | None:
        """The start state (None for a Chaplygin maneuver)."""
        s = self._d.get("start")
        return None if s is None else np.array(s, dtype=float)

    @property
    def control_energy(self) -> float:
        """∫|u|²dt."""
        return float(self._d["control_energy"])

    def plot(self, path: str | os.PathLike[str] | None = None) -> Any:
        """Draw the time response (``simulate --plot``: .png or .svg); without
        a path, return PNG bytes."""
        assert self._model is not None
        native = self._model._native
        if path is None:
            return _png_of(lambda p: native.plot_simulation(self._request, p, None))
        native.plot_simulation(self._request, os.fspath(path), None)
        return os.fspath(path)

    def to_csv(self, path: str | os.PathLike[str]) -> str:
        """Write t, states and controls as CSV (``simulate --trajectory``)."""
        assert self._model is not None
        self._model._native.plot_simulation(self._request, None, os.fspath(path))
        return os.fspath(path)

    def _repr_png_(self) -> bytes | None:
        try:
            return self.plot()  # type: ignore[no-any-return]
        except Exception:
            return None


class AnalysisResult(_Result):
    """The outcome of :meth:`Model.analyze` (``analyze --json``): the Lie
    analysis of a kinematic model, or the configuration controllability of a
    Chaplygin model (``kind == "mechanical"``) with its verdict."""

    @property
    def kind(self) -> str:
        """``"lie"`` or ``"mechanical"``."""
        return "lie" if "growth_vector" in self._d else "mechanical"

    def _lie(self) -> dict[str, Any]:
        if "growth_vector" in self._d:
            return self._d
        for v in self._d.values():
            if isinstance(v, dict) and "growth_vector" in v:
                return v
        raise AttributeError("this analysis has no Lie-algebraic part")

    @property
    def verdict(self) -> str | None:
        """Chaplygin models: the configuration-controllability verdict of Sec. 5
        (e.g. ``"controllable"``); None for the Lie analysis of a kinematic model."""
        v = self._d.get("verdict")
        return None if v is None else str(v)

    @property
    def reason(self) -> str | None:
        """Chaplygin models: why the verdict holds."""
        v = self._d.get("reason")
        return None if v is None else str(v)

    @property
    def growth_vector(self) -> list[int]:
        """Dimensions of the distributions Δ₁ ⊂ Δ₂ ⊂ ... ."""
        return list(self._lie()["growth_vector"])

    @property
    def accessible(self) -> bool:
        """The accessibility rank condition holds."""
        return bool(self._lie()["accessible"])

    @property
    def bracket_generating(self) -> bool:
        """The brackets of the input fields span the tangent space (LARC)."""
        return bool(self._lie()["bracket_generating"])

    @property
    def in_E(self) -> bool | None:
        """Whether the point lies in the set E of the paper (None if not defined)."""
        return self._lie().get("in_e")

    @property
    def in_S(self) -> bool | None:
        """Whether the point lies in the singular set S (None if not defined)."""
        return self._lie().get("in_s")

    @property
    def brackets(self) -> dict[str, np.ndarray]:
        """Each bracket's value at the point, by its name (``[g1,g2]`` ...)."""
        return {b["bracket"]: np.array(b["value"], dtype=float) for b in self._lie()["brackets"]}

    @property
    def singular_values(self) -> np.ndarray:
        """Singular values of the bracket matrix."""
        return np.array(self._lie()["singular_values"], dtype=float)


class SingularityResult(_Result):
    """The outcome of :meth:`Model.singularity` (``singularity --json``)."""


class GridResult(_Result):
    """The σ-map of :meth:`Model.singularity_grid`: λ_min/λ_max of the Gramian
    over a state coordinate and a parameter. ``to_dict()`` is the library's
    grid outcome (the command line writes its cells as CSV and prints
    ``grid_points``/``singular_points``)."""

    @property
    def shape(self) -> tuple[int, int]:
        """(coordinate points, parameter points)."""
        a, b = self._d["shape"]
        return int(a), int(b)

    def _map(self, key: str) -> np.ndarray:
        nc, npar = self.shape
        return np.array([_nan(c[key]) for c in self._d["cells"]], dtype=float).reshape(npar, nc)

    @property
    def coordinates(self) -> np.ndarray:
        """The swept coordinate's values, shape (nc,)."""
        nc, _ = self.shape
        return np.array([c["coordinate"] for c in self._d["cells"][:nc]], dtype=float)

    @property
    def param_values(self) -> np.ndarray:
        """The swept parameter's values, shape (np,)."""
        nc, _ = self.shape
        return np.array([c["param"] for c in self._d["cells"][::nc]], dtype=float)

    @property
    def sigma_map(self) -> np.ndarray:
        """σ_min of the Gramian, shape (np, nc): row i is parameter value i."""
        return self._map("sigma_min")

    @property
    def ratio_map(self) -> np.ndarray:
        """λ_min/λ_max of the Gramian, shape (np, nc)."""
        return self._map("ratio")

    @property
    def grid_points(self) -> int:
        """Number of points."""
        return int(self._d["grid_points"])

    @property
    def singular_points(self) -> int:
        """Points below the rank tolerance."""
        return int(self._d["singular_points"])

    def to_csv(self, path: str | os.PathLike[str]) -> str:
        """Write the cells as the command line's CSV."""
        d = self._d
        with open(path, "w", encoding="utf-8") as f:
            f.write(f"{d['coordinate_name']},{d['param']},gramian_sigma_min,ratio\n")
            for c in d["cells"]:
                vals = [_nan(c["coordinate"]), _nan(c["param"]), _nan(c["sigma_min"]), _nan(c["ratio"])]
                f.write(",".join(_rust_e17(v) for v in vals) + "\n")
        return os.fspath(path)

    def plot(self, path: str | os.PathLike[str] | None = None) -> Any:
        """Draw the heat map of log10 λ_min/λ_max as ``singularity --grid
        --plot`` does (.svg or .png); without a path, return PNG bytes."""
        assert self._model is not None
        native = self._model._native
        text = json.dumps(self._d)
        if path is None:
            return _png_of(lambda p: native.plot_grid(text, p))
        native.plot_grid(text, os.fspath(path))
        return os.fspath(path)

    def _repr_png_(self) -> bytes | None:
        try:
            return self.plot()  # type: ignore[no-any-return]
        except Exception:
            return None


class NormalFormResult(_Result):
    """The outcome of :meth:`Model.normal_form` (``normal-form --json``)."""

    @property
    def residual(self) -> float:
        """The residual of eq. (18) of the feedback transformation."""
        return float(self._d["residual"])

    @property
    def normal_form(self) -> str:
        """Which normal form (31)–(34)."""
        return str(self._d["normal_form"])

    @property
    def z(self) -> np.ndarray:
        """The point in the normal form's coordinates."""
        return np.array(self._d["z"], dtype=float)


class CheckResult(_Result):
    """The outcome of :meth:`Model.check` (``check-model --json``)."""

    @property
    def states(self) -> list[str]:
        """State names."""
        return list(self._d["states"])

    @property
    def inputs(self) -> list[str]:
        """Input names."""
        return list(self._d["inputs"])

    @property
    def growth_vector(self) -> list[int] | None:
        """The growth vector at the default task's start (None without a task
        or for a Chaplygin body)."""
        g = self._d.get("growth_vector")
        return None if g is None else [int(x) for x in g]

    @property
    def bracket_generating(self) -> bool | None:
        """Whether the fields are bracket generating at the default task's
        start (None without a task or for a Chaplygin body)."""
        b = self._d.get("bracket_generating")
        return None if b is None else bool(b)
