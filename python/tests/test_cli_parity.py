"""Every result's to_dict() equals the CLI's --json output of the same command
(timings aside)."""

from __future__ import annotations

import json

import numpy as np
import pytest

import nonholonomic as nh

from conftest import MODELS, strip_timing


def same(py: dict, cli: dict) -> None:
    assert strip_timing(py) == strip_timing(cli)


@pytest.mark.parametrize(
    "kwargs,args",
    [
        ({}, []),
        ({"method": "damped", "refine_energy": True, "harmonics": 3}, ["--method", "damped", "--refine-energy", "--harmonics", "3"]),
        ({"start": [0, 1, 0], "goal": [0.5, 1.2, -0.3], "horizon": 2.0, "basis": "legendre", "degree": 3},
         ["--start", "0,1,0", "--goal", "0.5,1.2,-0.3", "--horizon", "2", "--basis", "legendre", "--degree", "3"]),
        ({"tol": 1e-6, "max_iter": 2, "initial": "zero"}, ["--tol", "1e-6", "--max-iter", "2", "--guess", "zero"]),
    ],
)
def test_plan_src(cli, kwargs, args):
    r = nh.Model("src-manipulator").plan(**kwargs)
    rc, out, _ = cli("plan", "--json", *args)
    same(r.to_dict(), out)
    assert r.status == out["status"]
    assert r.converged == (out["status"] == "converged")
    assert r.iterations == out["iterations"]
    assert np.array_equal(r.final_state, out["final_state"])
    assert r.coefficients.shape == (2, len(out["control"]["coefficients"][0]))
    assert np.array_equal(r.coefficients, out["control"]["coefficients"])
    assert r.control_energy == out["control_energy"]
    assert r.endpoint_error == out["endpoint_error"]


def test_plan_task_and_params(cli):
    r = nh.Model.for_task("T07").plan()
    _, out, _ = cli("plan", "--task", "T07", "--json")
    same(r.to_dict(), out)
    r = nh.Model("src-manipulator", {"p3": 0.1}).plan()
    _, out, _ = cli("plan", "--param", "p3=0.1", "--json")
    same(r.to_dict(), out)
    assert r.to_dict()["params"] == {"p3": 0.1}


@pytest.mark.parametrize("model", ["unicycle", "kinematic-car", "brockett", "chained-form", str(MODELS / "unicycle.toml")])
def test_plan_other_models(cli, model):
    r = nh.Model(model).plan()
    _, out, _ = cli("plan", "--model", model, "--json")
    same(r.to_dict(), out)


def test_plan_chaplygin(cli):
    sphere = nh.Model("chaplygin-sphere")
    r = sphere.plan(method="jacobian", xf=[-0.0025, 0.0025])
    _, out, _ = cli("plan", "--model", "chaplygin-sphere", "--method", "jacobian", "--xf=-0.0025,0.0025", "--json")
    same(r.to_dict(), out)
    assert r.converged and r.kind == "maneuver"
    r = sphere.plan(method="perturbation")
    _, out, _ = cli("plan", "--model", "chaplygin-sphere", "--method", "perturbation", "--json")
    same(r.to_dict(), out)
    assert r.status == "approximate" and r.succeeded and r.coefficients is None


def test_simulate(cli, tmp_path):
    m = nh.Model("src-manipulator")
    r = m.plan()
    s = m.simulate(r.control)
    f = tmp_path / "plan.json"
    f.write_text(json.dumps(r.to_dict()))
    _, out, _ = cli("simulate", "--control", str(f), "--json")
    same(s.to_dict(), out)
    assert np.allclose(s.final_state, r.final_state, atol=1e-9)
    # the plan object itself is accepted, and a given start
    s2 = m.simulate(r, start=[0.1, 1.5, 0.0], times=50)
    _, out2, _ = cli("simulate", "--control", str(f), "--start", "0.1,1.5,0", "--samples", "50", "--json")
    same(s2.to_dict(), out2)


@pytest.mark.parametrize("model,args", [("src-manipulator", []), ("unicycle", ["--at", "0,0,1"]), ("chaplygin-sphere", [])])
def test_analyze(cli, model, args):
    m = nh.Model(model)
    at = [0, 0, 1] if args else None
    a = m.analyze(at=at)
    _, out, _ = cli("analyze", "--model", model, "--json", *args)
    same(a.to_dict(), out)
    if a.kind == "lie":
        assert a.growth_vector == out["growth_vector"]
        assert a.accessible == out["accessible"]
        assert a.bracket_generating == out["bracket_generating"]
        assert a.in_E == out.get("in_e") and a.in_S == out.get("in_s")
        assert all(isinstance(v, np.ndarray) for v in a.brackets.values())
        assert a.verdict is None
    else:
        assert a.verdict == out["verdict"] and a.reason == out["reason"]
        assert a.growth_vector == out["lie"]["growth_vector"]


def test_analyze_depth(cli):
    a = nh.Model("src-manipulator").analyze(depth=2)
    _, out, _ = cli("analyze", "--depth", "2", "--json")
    same(a.to_dict(), out)


@pytest.mark.parametrize("family", ["zero", "loop", "corollary2-case1"])
def test_singularity(cli, family):
    s = nh.Model("src-manipulator").singularity(family=family)
    _, out, _ = cli("singularity", "--family", family, "--json")
    same(s.to_dict(), out)


def test_grid(cli, tmp_path):
    g = nh.Model("src-manipulator").singularity_grid(coordinate_range=(0, 3.0, 4), param_range=(-0.2, 0.2, 3))
    csv = tmp_path / "map.csv"
    _, out, _ = cli("singularity", "--grid", "--grid-range", "0:3:4", "--grid-param-range=-0.2:0.2:3",
                    "--output", str(csv), "--json")
    assert out["grid_points"] == g.grid_points == 12
    assert out["singular_points"] == g.singular_points
    mine = tmp_path / "mine.csv"
    g.to_csv(mine)
    assert mine.read_text() == csv.read_text()
    assert g.sigma_map.shape == (3, 4) and g.ratio_map.shape == (3, 4)
    assert np.allclose(g.coordinates, [0, 1, 2, 3]) and np.allclose(g.param_values, [-0.2, 0, 0.2])


def test_normal_form(cli):
    n = nh.Model("src-manipulator").normal_form()
    _, out, _ = cli("normal-form", "--json")
    same(n.to_dict(), out)
    assert n.residual == out["residual"] and n.residual < 1e-9
    n = nh.Model("src-manipulator", {"p3": 0.2}).normal_form(at=[0.1, 1.0, 0.0])
    _, out, _ = cli("normal-form", "--param", "p3=0.2", "--at", "0.1,1,0", "--json")
    same(n.to_dict(), out)


def test_catalog(cli):
    _, out, _ = cli("models", "--json")
    assert nh.catalog() == out
    assert "src-manipulator" in nh.models() and "T01" in nh.tasks()


@pytest.mark.parametrize("name", ["unicycle.toml", "kinematic-car.toml", "chaplygin-top.toml"])
def test_check_model(cli, name):
    path = str(MODELS / name)
    c = nh.check_model(path)
    _, out, _ = cli("check-model", path, "--json")
    assert c.to_dict() == out
    assert c.states == out["states"]
    if "growth_vector" in out and out["growth_vector"] is not None:
        assert c.growth_vector == out["growth_vector"]
        assert c.bracket_generating is True
    # the method on a model is the same check
    assert nh.Model(path).check().to_dict() == out


def test_check_model_refuses_what_the_cli_refuses(tmp_path):
    with pytest.raises(ValueError, match="is not a model file"):
        nh.check_model("src-manipulator")
    with pytest.raises(ValueError, match="is a built-in model, not a model file"):
        nh.Model("src-manipulator").check()
    bad = tmp_path / "bad.toml"
    bad.write_text("[model\nname = 1\n")
    with pytest.raises(ValueError, match="bad.toml"):
        nh.check_model(bad)
    with pytest.raises(FileNotFoundError):
        nh.check_model(tmp_path / "missing.toml")


@pytest.mark.parametrize("endpoint", ["integrator", "quadrature", "collocation"])
def test_plan_endpoint_methods(cli, endpoint):
    m = nh.Model("src-manipulator")
    r = m.plan(endpoint=endpoint, refine_energy=True)
    _, out, _ = cli("plan", "--json", "--refine-energy", "--endpoint", endpoint)
    same(r.to_dict(), out)
    assert r.converged
    assert r.endpoint_method == endpoint
    auto = m.plan(refine_energy=True)
    # the same minimum-energy plan whichever map computed it
    assert abs(auto.control_energy - r.control_energy) < 1e-8 * r.control_energy
    b = m.plan_many(m.default_task["start"], [m.default_task["goal"]], endpoint=endpoint)
    assert b.converged.all()
    with pytest.raises(ValueError, match="endpoint 'fast' is not one of"):
        m.plan(endpoint="fast")
    with pytest.raises(ValueError, match="endpoint applies to task plans"):
        nh.Model("chaplygin-sphere").plan(endpoint=endpoint)


@pytest.mark.parametrize("jacobian", ["forward", "auto"])
def test_refined_plan_hessians_on_the_integrator(cli, jacobian):
    # The SQP's Hessians on the integrator: the second-order adjoint (auto)
    # or the forward second-order sensitivities reach the same certified
    # minimum, as the CLI does.
    m = nh.Model("src-manipulator")
    r = m.plan(endpoint="integrator", refine_energy=True, harmonics=4, jacobian=jacobian)
    _, out, _ = cli(
        "plan", "--json", "--refine-energy", "--endpoint", "integrator", "--harmonics", "4",
        "--jacobian", jacobian,
    )
    same(r.to_dict(), out)
    assert r.converged
    refinement = r.to_dict()["refinement"]
    assert refinement["reduced_hessian_pd"] and refinement["kkt_residual"] <= 1e-9
    assert r.derivatives == {
        "jacobian": "forward",
        "hessian": "adjoint" if jacobian == "auto" else "forward",
    }
    assert m.plan().derivatives == {"jacobian": "quadrature", "hessian": None}
    quadrature = m.plan(refine_energy=True, harmonics=4)
    assert abs(quadrature.control_energy - r.control_energy) < 1e-8 * r.control_energy


@pytest.mark.parametrize("jacobian", ["forward", "adjoint"])
def test_plan_jacobian_methods(cli, jacobian):
    # The Chaplygin sphere's maneuver (8 outputs, 51 coefficients): `auto`
    # takes the adjoint; both methods reach the same plan, as the CLI does.
    m = nh.Model("chaplygin-sphere")
    r = m.plan(jacobian=jacobian)
    _, out, _ = cli("plan", "--model", "chaplygin-sphere", "--json", "--jacobian", jacobian)
    same(r.to_dict(), out)
    assert r.converged and r.endpoint_error <= 1e-10
    auto = m.plan()
    assert abs(auto.control_energy - r.control_energy) < 1e-6 * r.control_energy
    with pytest.raises(ValueError, match="jacobian 'reverse' is not one of"):
        m.plan(jacobian="reverse")
