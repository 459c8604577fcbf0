"""The :class:`Model`: a built-in model, a model file, or a model from SymPy
expressions or Pfaffian constraints, with a method for every command."""

from __future__ import annotations

import json
import os
from typing import Any, Mapping, Sequence

import numpy as np

from . import _native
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

__all__ = ["Model"]

_METHODS = ("pinv", "damped", "jacobian", "perturbation")
_BASES = ("fourier", "legendre", "piecewise-constant", "piecewise-linear")
_FAMILIES = ("sphere", "top")
_ENDPOINTS = ("auto", "integrator", "quadrature", "collocation")
_JACOBIANS = ("auto", "forward", "adjoint")
_MANEUVER_INITIAL = ("auto", "zero", "perturbative")


def _vector(name: str, v: Any) -> list[float]:
    a = np.asarray(v, dtype=float)
    if a.ndim != 1:
        raise ValueError(f"{name} must be a vector (one number per coordinate), got shape {a.shape}")
    return a.tolist()  # type: ignore[no-any-return]


def _fixed(name: str, v: Any, n: int) -> list[float]:
    a = _vector(name, v)
    if len(a) != n:
        raise ValueError(f"{name} has {len(a)} entries but {n} are needed; give {n} numbers")
    return a


def _params(params: Mapping[str, float] | None) -> list[tuple[str, float]]:
    if params is None:
        return []
    if not isinstance(params, Mapping):
        raise TypeError("params must be a dict of parameter names to numbers, e.g. {'p3': 0.2}")
    return [(str(getattr(k, "name", k)), float(v)) for k, v in params.items()]


def _limits(bounds: Any, constraints: Any) -> dict[str, Any]:
    """The plan limits of a request (issue 13): ``bounds`` maps a state or
    input name to ``(lo, hi)`` (``None`` for an open side); ``constraints``
    are expressions h with h(q(t)) >= 0."""
    out: dict[str, Any] = {}
    if bounds:
        b: dict[str, list[float | None]] = {}
        for name, pair in dict(bounds).items():
            try:
                lo, hi = pair
            except (TypeError, ValueError):
                raise ValueError(f"bounds {name}: give (lo, hi), None for an open side") from None
            b[str(name)] = [None if lo is None else float(lo), None if hi is None else float(hi)]
        out["bounds"] = b
    if constraints:
        if isinstance(constraints, str):
            constraints = [constraints]
        out["constraints"] = [str(c) for c in constraints]
    return out


def _basis(basis: str, harmonics: int | None, degree: int, segments: int) -> dict[str, Any] | None:
    if basis == "fourier":
        return None if harmonics is None else {"basis": "fourier", "harmonics": int(harmonics)}
    if basis == "legendre":
        return {"basis": "legendre", "degree": int(degree)}
    if basis in ("piecewise-constant", "piecewise-linear"):
        return {"basis": basis, "segments": int(segments)}
    raise ValueError(f"basis '{basis}' is not one of {', '.join(_BASES)}")


class Model:
    """A control-affine model q' = f(q) + G(q)u, ready for every command.

    ``Model(name_or_path, params=None)``: a built-in model by name (see
    :func:`nonholonomic.catalog`) or a model file (``.toml``), with parameter
    overrides ``params`` (a dict, e.g. ``{"p3": 0.2}``). Unset parameters take
    the model's default task's values (the SRC manipulator's T01), as on the
    command line. Models pickle as their specification (name or file text)
    and parameters.
    """

    def __init__(self, name_or_path: str | os.PathLike[str], params: Mapping[str, float] | None = None) -> None:
        name = os.fspath(name_or_path)
        user = _params(params)
        text = None
        native = _native.Model(name, user)
        if _native_is_file(name):
            with open(name, encoding="utf-8") as f:
                text = f.read()
        self._setup(native, name, text, user, None)

    def _setup(self, native: Any, name: str, text: str | None, user: list[tuple[str, float]], task: str | None) -> None:
        self._native = native
        self._name = name
        self._text = text
        self._user = user
        self._task = task
        self._maneuvers: bool | None = None

    @classmethod
    def for_task(cls, task: str, params: Mapping[str, float] | None = None) -> "Model":
        """The model a built-in task (``"T01"`` ... ``"T12"``, the reference
        tasks) is posed on, with the task's parameters then ``params``; its
        plans default to the task (``plan --task``)."""
        user = _params(params)
        native = _native.Model.for_task(str(task), user)
        m = cls.__new__(cls)
        m._setup(native, native.name, None, user, str(task))
        return m

    @classmethod
    def from_text(cls, text: str, params: Mapping[str, float] | None = None, *, name: str | None = None) -> "Model":
        """A model from the text of a model file (the format of
        ``examples/models/README.md``), loaded by the same loader as files and
        called ``name`` (default ``"model"``) in outputs and errors; its
        default task is the text's ``[task]``."""
        nm = name or "model"
        user = _params(params)
        m = cls.__new__(cls)
        m._setup(_native.Model.from_text(str(text), nm, user), nm, str(text), user, None)
        return m

    def with_params(self, params: Mapping[str, float] | None) -> "Model":
        """The same model with other parameter overrides ``params`` (in place
        of this model's)."""
        if self._task is not None:
            return Model.for_task(self._task, params)
        if self._text is not None and not _same_file(self._name, self._text):
            return Model.from_text(self._text, params, name=self._name)
        return Model(self._name, params)

    def check(self) -> "CheckResult":
        """Check a model file (``nonholonomic check-model FILE --json``): its
        states, inputs, parameters, expressions, default task and growth
        vector there (a ``[chaplygin]`` body: its connection at rest).
        Raises ``ValueError`` for a built-in model."""
        return CheckResult(json.loads(self._native.check()), self)

    @classmethod
    def from_sympy(
        cls,
        states: Sequence[Any],
        inputs: Sequence[Any],
        G: Any,
        f: Any = None,
        params: Mapping[Any, float] | None = None,
        angles: Sequence[Any] = (),
        name: str | None = None,
        *,
        task: Mapping[str, Any] | None = None,
    ) -> "Model":
        """A model q' = f(q) + G(q)u from SymPy expressions.

        ``states``/``inputs``: SymPy symbols or names; ``G``: an n×m SymPy
        Matrix (or nested lists of expressions); ``f``: the drift (n
        expressions, default zero); ``params``: symbol-or-name → default
        value; ``angles``: the states that are angles; ``task``: an optional
        default task ``{"start", "goal", "horizon", "name"}``. The expressions
        are converted once into the model-file language and evaluated in Rust
        with automatic differentiation; a function that cannot be translated
        raises ``ValueError`` naming it."""
        from ._sympy import model_toml, symbol_name, to_expression

        s_names = [symbol_name(s) for s in states]
        u_names = [symbol_name(u) for u in inputs]
        p = {symbol_name(k): float(v) for k, v in (params or {}).items()}
        rows = _matrix_rows(G)
        if len(rows) != len(s_names) or any(len(r) != len(u_names) for r in rows):
            raise ValueError(
                f"G must be {len(s_names)}×{len(u_names)} (states × inputs), got "
                f"{len(rows)} rows of lengths {[len(r) for r in rows]}"
            )
        g = [[_checked(to_expression(e), e, s_names, p, "G") for e in r] for r in rows]
        fx = None
        if f is not None:
            fl = [e for r in _matrix_rows(f) for e in r]
            if len(fl) != len(s_names):
                raise ValueError(f"f must have {len(s_names)} entries (one per state), got {len(fl)}")
            fx = [_checked(to_expression(e), e, s_names, p, "f") for e in fl]
        nm = name or "sympy-model"
        text = model_toml(
            nm, s_names, u_names, p, [symbol_name(a) for a in angles],
            description="from SymPy", fields=(fx, g), task=task,
        )
        return cls.from_text(text, name=nm)

    @classmethod
    def from_pfaffian(
        cls,
        states: Sequence[Any],
        A: Any,
        b: Any = None,
        controls: Sequence[Any] = (),
        inputs: Sequence[Any] | None = None,
        params: Mapping[Any, float] | None = None,
        angles: Sequence[Any] = (),
        name: str | None = None,
        *,
        expressions: Mapping[Any, Any] | None = None,
        task: Mapping[str, Any] | None = None,
    ) -> "Model":
        """A model from affine Pfaffian constraints A(q) q' = b(q) (k × n,
        1 ≤ k ≤ 3), mirroring a model file's ``[constraints]`` table: the
        velocities of ``controls`` (state names) are the inputs (named
        ``inputs``, default ``s1, s2, ...``); the loader solves for the others.
        ``expressions``: named intermediates (name → SymPy expression), e.g.
        the inertia terms; ``b`` defaults to zero."""
        from ._sympy import model_toml, symbol_name, to_expression, toml_string

        s_names = [symbol_name(s) for s in states]
        c_names = [symbol_name(c) for c in controls]
        u_names = [symbol_name(u) for u in inputs] if inputs is not None else [f"s{i + 1}" for i in range(len(c_names))]
        p = {symbol_name(k): float(v) for k, v in (params or {}).items()}
        ex = {symbol_name(k): to_expression(v) for k, v in (expressions or {}).items()}
        known = s_names + list(ex)
        a_rows = [[_checked(to_expression(e), e, known, p, "A") for e in r] for r in _matrix_rows(A)]
        b_list = ["0"] * len(a_rows) if b is None else [
            _checked(to_expression(e), e, known, p, "b") for r in _matrix_rows(b) for e in r
        ]
        nm = name or "pfaffian-model"
        text = model_toml(
            nm, s_names, u_names, p, [symbol_name(a) for a in angles],
            description="from Pfaffian constraints", constraints=(a_rows, b_list, c_names), task=task,
        )
        if ex:
            block = "\n[expressions]\n" + "\n".join(f"{k} = {toml_string(v)}" for k, v in ex.items()) + "\n"
            head, sep, tail = text.partition("\n[constraints]")
            text = head + "\n" + block + sep + tail
        return cls.from_text(text, name=nm)

    # --- pickling: the specification text (or name) and the parameters ---
    def __reduce__(self) -> tuple[Any, ...]:
        return (_restore, (self._name, self._text, self._user, self._task))

    # --- properties ---
    @property
    def name(self) -> str:
        """The model's name or file path (as outputs report it)."""
        return str(self._native.name)

    @property
    def state_names(self) -> list[str]:
        """Names of the state coordinates."""
        return list(self._native.state_names)

    @property
    def input_names(self) -> list[str]:
        """Names of the inputs."""
        return list(self._native.input_names)

    @property
    def angles(self) -> list[bool]:
        """Which states are angles (defined modulo 2π)."""
        return list(self._native.angles)

    @property
    def nx(self) -> int:
        """Dimension n of the state."""
        return int(self._native.nx)

    @property
    def nu(self) -> int:
        """Number m of inputs."""
        return int(self._native.nu)

    @property
    def params(self) -> dict[str, float]:
        """Every parameter with the value in effect."""
        return dict(self._native.param_values)

    @property
    def overrides(self) -> dict[str, float]:
        """The parameter overrides in effect (the default task's, then yours),
        as outputs report them under ``"params"``."""
        return dict(self._native.overrides)

    @property
    def text(self) -> str | None:
        """The model file's text (None for a built-in model)."""
        return self._text

    @property
    def default_task(self) -> dict[str, Any] | None:
        """The default task (``name``, ``start``, ``goal``, ``horizon``) or None."""
        return json.loads(self._native.task_json())  # type: ignore[no-any-return]

    def capabilities(self) -> dict[str, Any]:
        """What the model supports (tasks, maneuvers, normal form, analysis kind, scene)."""
        return json.loads(self._native.capabilities_json())  # type: ignore[no-any-return]

    def default_problem(self) -> dict[str, Any] | None:
        """The default problem: a task, or the paper's maneuver (Chaplygin)."""
        return json.loads(self._native.default_problem_json())  # type: ignore[no-any-return]

    @property
    def is_chaplygin(self) -> bool:
        """Whether the model plans Chaplygin maneuvers (not tasks)."""
        if self._maneuvers is None:
            self._maneuvers = bool(self.capabilities()["maneuvers"])
        return self._maneuvers

    def __repr__(self) -> str:
        return f"Model({self.name!r}, nx={self.nx}, nu={self.nu}, overrides={self.overrides})"

    # --- planning ---
    def _plan_request(
        self, start: Any, goal: Any, horizon: float | None, basis: str, harmonics: int | None,
        degree: int, segments: int, method: str, refine_energy: bool, tol: float, initial: Any,
        max_iter: int, gamma: float, lift_angles: bool, perturbation: float, rtol: float,
        samples: int, repeat: int, maneuver: dict[str, Any],
    ) -> dict[str, Any]:
        if method not in _METHODS:
            raise ValueError(f"method '{method}' is not one of {', '.join(_METHODS)}")
        req: dict[str, Any] = {
            "method": method, "tol": float(tol), "max_iter": int(max_iter), "gamma": float(gamma),
            "lift_angles": bool(lift_angles), "refine_energy": bool(refine_energy),
            "perturbation": float(perturbation), "rtol": float(rtol), "samples": int(samples),
            "repeat": int(repeat),
        }
        if start is not None:
            req["start"] = _vector("start", start)
        if goal is not None:
            req["goal"] = _vector("goal", goal)
        if horizon is not None:
            req["horizon"] = float(horizon)
        b = _basis(basis, harmonics, degree, segments)
        if b is not None:
            req["basis"] = b
        m = {k: v for k, v in maneuver.items() if v is not None}
        if initial is not None:
            if isinstance(initial, PlanResult):
                initial = initial.control
            if isinstance(initial, Control):
                req["guess"] = {"control": initial.to_dict()}
            elif isinstance(initial, dict):
                req["guess"] = {"control": Control.from_dict(initial).to_dict()}
            elif initial in _MANEUVER_INITIAL and self.is_chaplygin:
                m["initial"] = initial
            elif initial in ("default", "zero"):
                req["guess"] = initial
            else:
                raise ValueError(
                    f"initial {initial!r} must be 'default', 'zero', a Control or a PlanResult "
                    "(Chaplygin models: 'auto', 'zero' or 'perturbative')"
                )
        if "zf" in m:
            m["zf"] = _fixed("zf", m["zf"], 3)
        if "xf" in m:
            m["xf"] = _fixed("xf", m["xf"], 2)
        if "k" in m:
            kk = np.asarray(m["k"], dtype=float).ravel()
            if kk.shape != (4,) or np.any(kk != np.round(kk)) or np.any(kk < 2) or np.any(kk > 1e6):
                raise ValueError(f"k {m['k']}: give four integers greater than one, e.g. 4,3,2,2")
            m["k"] = [int(x) for x in kk]
        if "family" in m and m["family"] not in _FAMILIES:
            raise ValueError(f"family '{m['family']}' is not one of {', '.join(_FAMILIES)}")
        for key in ("x_tilde_3", "omega_v", "omega_tilde"):
            if key in m:
                m[key] = float(m[key])
        if m:
            req["maneuver"] = m
        return req

    def plan(
        self,
        start: Any = None,
        goal: Any = None,
        *,
        horizon: float | None = None,
        basis: str = "fourier",
        harmonics: int | None = None,
        method: str = "pinv",
        refine_energy: bool = False,
        tol: float = 1e-10,
        initial: Any = None,
        degree: int = 4,
        segments: int = 10,
        max_iter: int = 100,
        gamma: float = 1.0,
        lift_angles: bool = False,
        perturbation: float = 0.5,
        rtol: float = 1e-12,
        samples: int = 200,
        repeat: int = 1,
        zf: Any = None,
        xf: Any = None,
        family: str | None = None,
        k: Any = None,
        x_tilde_3: float | None = None,
        omega_v: float | None = None,
        omega_tilde: float | None = None,
        bounds: Any = None,
        constraints: Any = None,
        endpoint: str = "auto",
        jacobian: str = "auto",
    ) -> PlanResult:
        """Plan (``nonholonomic plan``): steer from ``start`` to ``goal`` in
        time ``horizon`` by the Jacobian pseudoinverse iteration (``method``
        ``"pinv"`` or ``"damped"``), over a control ``basis`` (``harmonics``
        for Fourier: default 2, 8 for Chaplygin maneuvers; ``degree`` for
        Legendre; ``segments`` for the piecewise bases). Unset ``start``,
        ``goal`` and ``horizon`` come from the model's default task.

        Chaplygin models plan maneuvers from rest: ``method="perturbation"``
        or ``"jacobian"`` with ``zf``, ``xf``, ``family``, ``k``,
        ``x_tilde_3``, ``omega_v``, ``omega_tilde`` and ``initial`` (``"auto"``,
        ``"zero"``, ``"perturbative"``). ``initial`` of a task plan is
        ``"default"``, ``"zero"``, a :class:`Control` or a previous result.

        Limits (issue 13): ``bounds={"theta2": (0.3, 2.8), "s1": (None, 5)}``
        on states and inputs, ``constraints=["(x-1)^2 + (y-0.4)^2 - 0.3^2"]``
        (each h(q(t)) >= 0), added to a model file's ``[bounds]`` and
        ``[[constraint]]``; the result's ``to_dict()`` then has
        ``constraints`` and ``max_constraint_violation``, and a plan that
        cannot respect them has status ``"infeasible"``.

        ``endpoint``: how K(λ) and its derivatives are computed — ``"auto"``
        (quadrature where the system is a cascade, collocation where its
        fields are otherwise triangular, else the integrator),
        ``"integrator"``, ``"quadrature"`` or ``"collocation"``
        (``plan --endpoint``).
        ``jacobian``: how the integrator computes the goal's Jacobian —
        ``"auto"`` (the adjoint for goals with few outputs against many
        coefficients, such as the Chaplygin maneuvers), ``"forward"``
        (sensitivities) or ``"adjoint"`` (``plan --jacobian``); with
        ``refine_energy`` also the SQP's Hessians: by the second-order
        adjoint, or with ``"forward"`` by the second-order sensitivities.

        Non-convergence is the result's ``status``; bad input raises
        ``ValueError`` with the command line's message."""
        req = self._plan_request(
            start, goal, horizon, basis, harmonics, degree, segments, method, refine_energy, tol,
            initial, max_iter, gamma, lift_angles, perturbation, rtol, samples, repeat,
            {"zf": zf, "xf": xf, "family": family, "k": k, "x_tilde_3": x_tilde_3,
             "omega_v": omega_v, "omega_tilde": omega_tilde},
        )
        req.update(_limits(bounds, constraints))
        req["endpoint"] = _endpoint(endpoint)
        req["jacobian"] = _jacobian(jacobian)
        return PlanResult(self._native.plan(req), self, req)

    def plan_many(
        self,
        starts: Any,
        goals: Any,
        *,
        threads: int | None = None,
        horizon: float | None = None,
        basis: str = "fourier",
        harmonics: int | None = None,
        method: str = "pinv",
        refine_energy: bool = False,
        tol: float = 1e-10,
        initial: Any = None,
        degree: int = 4,
        segments: int = 10,
        max_iter: int = 100,
        gamma: float = 1.0,
        lift_angles: bool = False,
        perturbation: float = 0.5,
        rtol: float = 1e-12,
        repeat: int = 1,
        bounds: Any = None,
        constraints: Any = None,
        endpoint: str = "auto",
        jacobian: str = "auto",
    ) -> BatchResult:
        """Plan B tasks in parallel in Rust (rayon, the GIL released):
        ``starts``/``goals`` of shape (B, n), or one start (or goal) of shape
        (n,) for all. Takes :meth:`plan`'s options; ``threads`` limits the
        pool (default: all cores). Row k is bit-identical to
        ``plan(starts[k], goals[k], ...)``."""
        if self.is_chaplygin:
            raise ValueError(
                f"plan_many plans point-to-point tasks; model '{self.name}' plans Chaplygin "
                "maneuvers from rest: call plan() per maneuver"
            )
        g = np.asarray(goals, dtype=float)
        s = np.asarray(starts, dtype=float)
        if g.ndim == 1:
            g = g[None, :]
        if s.ndim == 1:
            s = s[None, :]
        if s.ndim != 2 or g.ndim != 2:
            raise ValueError("starts and goals must have shape (B, n) (or (n,) for one state for all)")
        if s.shape[0] == 1 and g.shape[0] > 1:
            s = np.repeat(s, g.shape[0], axis=0)
        if g.shape[0] == 1 and s.shape[0] > 1:
            g = np.repeat(g, s.shape[0], axis=0)
        req = self._plan_request(
            None, None, horizon, basis, harmonics, degree, segments, method, refine_energy, tol,
            initial, max_iter, gamma, lift_angles, perturbation, rtol, 200, repeat, {},
        )
        req.update(_limits(bounds, constraints))
        req["endpoint"] = _endpoint(endpoint)
        req["jacobian"] = _jacobian(jacobian)
        if threads is not None:
            threads = int(threads)
            if threads < 1:
                raise ValueError(f"threads {threads} must be at least 1 (or None for all cores)")
        if s.shape[1] != self.nx or g.shape[1] != self.nx:
            bad, arr = ("starts", s) if s.shape[1] != self.nx else ("goals", g)
            raise ValueError(
                f"{bad} has {arr.shape[1]} columns but the model has {self.nx} "
                f"({', '.join(self.state_names)}); give arrays of shape (B, {self.nx})"
            )
        out = self._native.plan_many(
            np.ascontiguousarray(s, dtype=np.float64).tobytes(),
            np.ascontiguousarray(g, dtype=np.float64).tobytes(),
            req,
            threads,
        )
        return BatchResult(out)

    # --- the other commands ---
    def simulate(
        self,
        control: Any = None,
        start: Any = None,
        times: Any = None,
        *,
        rtol: float = 1e-12,
        zf: Any = None,
        xf: Any = None,
        family: str | None = None,
        k: Any = None,
        x_tilde_3: float | None = None,
        omega_v: float | None = None,
        omega_tilde: float | None = None,
    ) -> SimulationResult:
        """Simulate a control (``nonholonomic simulate``): a :class:`Control`,
        a :class:`PlanResult`, or a control dict, from ``start`` (default: the
        default task's start). ``times``: the number of samples (an int,
        default 200: equally spaced) or an array of times in [0, T] (sorted;
        exact integrator stops); the result's ``times``, ``states`` and
        ``inputs`` hold the samples, ``final_state`` is q(T). Chaplygin
        models without a control simulate the perturbative plan of
        the maneuver given by ``zf``, ``xf``, ...."""
        req: dict[str, Any] = {"rtol": float(rtol)}
        if isinstance(control, PlanResult):
            control = control.control
        if isinstance(control, Control):
            req["control"] = control.to_dict()
        elif isinstance(control, dict):
            req["control"] = Control.from_dict(control).to_dict()
        elif control is not None:
            raise TypeError("control must be a Control, a PlanResult or a control dict")
        if start is not None:
            req["start"] = _vector("start", start)
        maneuver = self._plan_request(
            None, None, None, "fourier", None, 4, 10, "pinv", False, 1e-10, None, 100, 1.0,
            False, 0.5, 1e-12, 200, 1,
            {"zf": zf, "xf": xf, "family": family, "k": k, "x_tilde_3": x_tilde_3,
             "omega_v": omega_v, "omega_tilde": omega_tilde},
        ).get("maneuver")
        if maneuver:
            req["maneuver"] = maneuver
        return self._simulate(req, times)

    def _simulate(self, req: dict[str, Any], times: Any) -> SimulationResult:
        if times is None:
            pass
        elif isinstance(times, (bool, np.bool_)):
            raise TypeError("times must be a number of samples (an int) or an array of times")
        elif isinstance(times, (int, np.integer)):
            if times < 1:
                raise ValueError(f"times {times} must be at least 1 (or an array of times)")
            req["samples"] = int(times)
        else:
            req["times"] = [float(x) for x in np.asarray(times, dtype=float).ravel()]
        out, motion = self._native.simulate(req)
        return SimulationResult(json.loads(out), self, req, motion)

    def analyze(
        self,
        at: Any = None,
        depth: int = 4,
        *,
        rank_tol: float = 1e-10,
        actuators: str = "model",
        slider_axis: Any = None,
        gamma_e: Any = None,
    ) -> AnalysisResult:
        """Analyze (``nonholonomic analyze``): Lie brackets to ``depth``, the
        growth vector, LARC and the sets E and S at ``at`` (default: the
        default task's start); Chaplygin models: configuration
        controllability (``actuators``: ``"model"``, ``"two-rotors"``,
        ``"one-slider"``, ``"two-sliders"``)."""
        req: dict[str, Any] = {"depth": int(depth), "rank_tol": float(rank_tol)}
        acts = ("model", "two-rotors", "one-slider", "two-sliders")
        if actuators not in acts:
            raise ValueError(f"actuators '{actuators}' is not one of {', '.join(acts)}")
        req["actuators"] = actuators
        if at is not None:
            req["at"] = _vector("at", at)
        if slider_axis is not None:
            req["slider_axis"] = _fixed("slider_axis", slider_axis, 3)
        if gamma_e is not None:
            req["gamma_e"] = _fixed("gamma_e", gamma_e, 3)
        return AnalysisResult(json.loads(self._native.analyze(req)), self)

    def _singularity_request(
        self, start: Any, horizon: float, basis: str, harmonics: int | None, degree: int,
        segments: int, control: Any, family: str | None, rank_tol: float,
    ) -> dict[str, Any]:
        req: dict[str, Any] = {"horizon": float(horizon), "rank_tol": float(rank_tol)}
        if start is not None:
            req["start"] = _vector("start", start)
        b = _basis(basis, harmonics, degree, segments)
        if b is not None:
            req["basis"] = b
        if isinstance(control, PlanResult):
            control = control.control
        if isinstance(control, Control):
            req["control"] = control.to_dict()
        elif isinstance(control, dict):
            req["control"] = Control.from_dict(control).to_dict()
        if control is not None and family is not None:
            raise ValueError("control and family exclude each other; give one")
        if family is not None:
            req["family"] = _family(family)
        return req

    def singularity(
        self,
        start: Any = None,
        *,
        horizon: float = 1.0,
        control: Any = None,
        family: str | None = None,
        basis: str = "fourier",
        harmonics: int | None = None,
        degree: int = 4,
        segments: int = 10,
        rank_tol: float = 1e-10,
    ) -> SingularityResult:
        """The singularity tests (``nonholonomic singularity``): the Gramian
        of a control (``control``, or a ``family``: ``"zero"``, ``"loop"``,
        ``"corollary2-case1"``, ``"corollary2-case2"``) from ``start``."""
        req = self._singularity_request(start, horizon, basis, harmonics, degree, segments, control, family, rank_tol)
        return SingularityResult(json.loads(self._native.singularity(req)), self)

    def singularity_grid(
        self,
        start: Any = None,
        *,
        coordinate: int = 1,
        coordinate_range: tuple[float, float, int] = (0.0, 6.283185307179586, 100),
        param: str = "p3",
        param_range: tuple[float, float, int] = (-0.5, 0.5, 100),
        horizon: float = 1.0,
        control: Any = None,
        family: str | None = None,
        basis: str = "fourier",
        harmonics: int | None = None,
        degree: int = 4,
        segments: int = 10,
        rank_tol: float = 1e-10,
    ) -> GridResult:
        """The σ-map (``nonholonomic singularity --grid``): λ_min/λ_max of the
        Gramian over state ``coordinate`` in ``coordinate_range`` (from, to, n)
        and parameter ``param`` in ``param_range``; the map as numpy arrays."""
        ctl = self._singularity_request(start, horizon, basis, harmonics, degree, segments, control, family, rank_tol)
        req = {
            "control": ctl,
            "coordinate": int(coordinate),
            "coordinate_range": _range("coordinate_range", coordinate_range),
            "param": str(param),
            "param_range": _range("param_range", param_range),
        }
        return GridResult(json.loads(self._native.singularity_grid(req)), self)

    def animate(
        self,
        path: str | os.PathLike[str] = "animation.gif",
        control: Any = None,
        start: Any = None,
        *,
        frames: int = 60,
        bounds: Any = None,
        constraints: Any = None,
    ) -> int:
        """Animate a motion as ``nonholonomic animate`` does (``.gif``: one
        frame per sample; ``.svg``: one stroboscopic picture): ``control`` (a
        :class:`Control` or :class:`PlanResult`) from ``start`` (default: the
        default task's start), or else the default task as the command line
        plans it (a Chaplygin model: its default maneuver's perturbative
        plan, or its exact plan when there are limits). ``bounds`` and
        ``constraints`` (as in :meth:`plan`) are planned with and drawn:
        obstacles {h < 0} on the ground track, bounds on its coordinates.
        Returns the number of frames."""
        if isinstance(control, PlanResult):
            if start is None and control.kind == "task":
                start = control.to_dict()["start"]
            control = control.control
        if isinstance(control, dict):
            control = Control.from_dict(control)
        text = None if control is None else json.dumps(control.to_dict())
        st = None if start is None else _vector("start", start)
        limits = _limits(bounds, constraints)
        lim = json.dumps(limits) if limits else None
        return int(self._native.animate(os.fspath(path), int(frames), text, st, lim))

    def normal_form(self, at: Any = None, *, form: int | None = None) -> NormalFormResult:
        """The feedback transformation to the normal forms (31)–(34)
        (``nonholonomic normal-form``) at ``at``, with its eq. (18) residual;
        ``form`` forces one of 31, 32, 33, 34."""
        req: dict[str, Any] = {}
        if at is not None:
            req["at"] = _vector("at", at)
        if form is not None:
            req["form"] = int(form)
        return NormalFormResult(json.loads(self._native.normal_form(req)), self)


def _endpoint(name: str) -> str:
    if name not in _ENDPOINTS:
        raise ValueError(f"endpoint '{name}' is not one of {', '.join(_ENDPOINTS)}")
    return name


def _jacobian(name: str) -> str:
    if name not in _JACOBIANS:
        raise ValueError(f"jacobian '{name}' is not one of {', '.join(_JACOBIANS)}")
    return name


def _family(name: str) -> Any:
    if name not in ("zero", "loop", "corollary2-case1", "corollary2-case2"):
        raise ValueError(
            f"family '{name}': unknown control family '{name}'; use zero, loop, corollary2-case1 or corollary2-case2"
        )
    return name


def _range(name: str, r: Any) -> list[Any]:
    try:
        a, b, n = r
    except (TypeError, ValueError):
        raise ValueError(f"{name} {r!r} must be (from, to, n), e.g. (0, 6.283, 100)") from None
    if int(n) != n or n < 1:
        raise ValueError(f"{name}: N = '{n}' must be a whole number ≥ 1")
    return [float(a), float(b), int(n)]


def _matrix_rows(G: Any) -> list[list[Any]]:
    if hasattr(G, "tolist") and hasattr(G, "shape"):
        rows = G.tolist()
    else:
        rows = list(G)
    return [list(r) if isinstance(r, (list, tuple)) else [r] for r in rows]


def _checked(text: str, e: Any, names: Sequence[str], params: Mapping[str, float], where: str) -> str:
    free: set[Any] = getattr(e, "free_symbols", set())
    unknown = sorted(s.name for s in free if s.name not in names and s.name not in params)
    if unknown:
        raise ValueError(
            f"{where} entry {e} uses {', '.join(unknown)}, which are neither states nor params; "
            f"states: {', '.join(names)}; params: {', '.join(params) or '(none)'}"
        )
    return text


def _native_is_file(name: str) -> bool:
    return name.endswith(".toml") or "/" in name or os.sep in name


def _restore(name: str, text: str | None, user: list[tuple[str, float]], task: str | None) -> Model:
    """Rebuild a pickled model."""
    if task is not None:
        return Model.for_task(task, dict(user))
    if text is not None and not _same_file(name, text):
        # Made from text, or its file changed or is absent (another machine).
        return Model.from_text(text, dict(user), name=name)
    m = Model.__new__(Model)
    m._setup(_native.Model(name, user), name, text, user, None)
    return m


def _same_file(name: str, text: str) -> bool:
    """Whether ``name`` is a model file holding ``text``."""
    if not _native_is_file(name):
        return False
    try:
        with open(name, encoding="utf-8") as f:
            return f.read() == text
    except OSError:
        return False
