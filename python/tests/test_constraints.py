"""Plan limits (issue 13) as keyword arguments: the same meaning as the CLI's
--bound / --constraint and a model file's [bounds] / [[constraint]]."""

from __future__ import annotations

import math

import pytest

import nonholonomic as nh

START = [0.0, math.pi / 2, 0.0]
T02_GOAL = [0.0, math.pi / 2, 0.2]
LIMITS = {"theta2": (0.3, 2.8), "s1": (-5.5, 5.5), "s2": (None, 5.5)}


def test_bounds_are_respected_and_reported():
    m = nh.Model("src-manipulator")
    r = m.plan(START, T02_GOAL, refine_energy=True, bounds=LIMITS)
    d = r.to_dict()
    assert d["status"] == "converged"
    # State bounds first, then input bounds, then path constraints.
    assert [c["name"] for c in d["constraints"]] == ["theta2", "s1", "s2"]
    assert d["max_constraint_violation"] <= 1e-6
    free = m.plan(START, T02_GOAL, refine_energy=True).to_dict()
    assert "constraints" not in free
    assert d["control_energy"] > free["control_energy"]


def test_path_constraints_and_plan_many():
    m = nh.Model("unicycle")
    disc = "(x - 1)^2 + (y - 0.05)^2 - 0.3^2"
    r = m.plan([0, 0, 0], [2, 0, 0], harmonics=3, constraints=[disc]).to_dict()
    assert r["status"] == "converged"
    assert r["constraints"][0]["kind"] == "path"
    b = m.plan_many([0, 0, 0], [[2, 0, 0], [2, 0.1, 0]], harmonics=3, constraints=disc)
    assert list(b.converged) == [True, True]


def test_infeasible_limits_are_a_status():
    m = nh.Model("src-manipulator")
    r = m.plan(START, T02_GOAL, bounds={"s1": (-1, 1), "s2": (-1, 1)})
    assert r.to_dict()["status"] == "infeasible"


@pytest.mark.parametrize(
    "kwargs, needle",
    [
        ({"bounds": {"nope": (0, 1)}}, "not a state or an input"),
        ({"bounds": {"theta2": (2, 1)}}, "exceeds the upper limit"),
        ({"bounds": {"theta2": 1.0}}, "give (lo, hi)"),
        ({"constraints": ["theta2 +"]}, "does not parse"),
        ({"bounds": {"theta2": (1.6, 2.0)}}, "the start has theta2"),
    ],
)
def test_bad_limits_raise_value_error(kwargs, needle):
    m = nh.Model("src-manipulator")
    with pytest.raises(ValueError) as e:
        m.plan(START, T02_GOAL, **kwargs)
    assert needle in str(e.value)


def test_chaplygin_maneuvers_honour_limits_and_the_plan_says_its_map():
    sphere = nh.Model("chaplygin-sphere")
    disc = "(x1 + 0.01)^2 + (x2 + 0.09)^2 - 0.02^2"
    torques = {f"u{j}": (-0.18, 0.18) for j in (1, 2, 3)}
    r = sphere.plan(xf=[0.02, 0.0], method="jacobian", bounds=torques, constraints=[disc])
    assert r.converged, r.message
    assert r.max_constraint_violation is not None and r.max_constraint_violation <= 1e-6
    assert [c["name"] for c in r.to_dict()["constraints"]] == ["u1", "u2", "u3", disc]
    assert r.endpoint_method is None
    # The simulated torques stay within the bounds (to the check's 1e-6).
    _, u = r.trajectory(2001)
    assert abs(u).max() <= 0.18 + 1e-6
    free = nh.Model("src-manipulator").plan(START, T02_GOAL)
    assert free.endpoint_method == "quadrature" and free.max_constraint_violation is None
    assert nh.Model("kinematic-car").plan().endpoint_method == "integrator"


def test_animations_draw_the_obstacles(tmp_path):
    m = nh.Model("unicycle")
    out = tmp_path / "door.svg"
    jambs = ["(x-1)^2 + (y-1.2)^2 - 1", "(x-1)^2 + (y+1.2)^2 - 1"]
    m.animate(out, frames=10)
    assert "obstacle (h &lt; 0)" not in out.read_text() and "obstacle (h < 0)" not in out.read_text()
    m.animate(out, frames=10, constraints=jambs)
    text = out.read_text()
    assert "obstacle (h &lt; 0)" in text or "obstacle (h < 0)" in text
