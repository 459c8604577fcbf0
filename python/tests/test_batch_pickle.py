"""plan_many rows are bit-identical to single plans; every public object pickles."""

from __future__ import annotations

import pickle

import numpy as np
import pytest

import nonholonomic as nh

from conftest import MODELS


def goals(n: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    g = np.tile([np.pi / 2, np.pi / 4, -1.07], (n, 1))
    return g + rng.uniform(-0.3, 0.3, size=(n, 3))


START = np.array([0.0, np.pi / 2, 0.0])


@pytest.mark.parametrize("threads", [None, 1, 2])
def test_plan_many_rows_equal_single_plans(threads):
    m = nh.Model("src-manipulator")
    g = goals(12)
    b = m.plan_many(START, g, threads=threads, harmonics=2)
    assert len(b) == 12
    assert b.final_state.shape == (12, 3) and b.coefficients.shape == (12, 2, 5)
    assert b.status.shape == b.converged.shape == b.endpoint_error.shape == b.wall_time_s.shape == (12,)
    assert b.converged.dtype == bool
    for k in range(12):
        r = m.plan(START, g[k], harmonics=2)
        assert b.status[k] == r.status
        assert b.converged[k] == r.converged
        assert b.iterations[k] == r.iterations
        # bit-identical
        assert b.endpoint_error[k].tobytes() == np.float64(r.endpoint_error).tobytes()
        assert b.final_state[k].tobytes() == r.final_state.tobytes()
        assert b.coefficients[k].tobytes() == r.coefficients.tobytes()
        assert b.control_energy[k] == r.control_energy


def test_plan_many_options_and_statuses():
    m = nh.Model("src-manipulator", {"p3": 0.05})
    g = goals(4, seed=3)
    b = m.plan_many(np.tile(START, (4, 1)), g, method="damped", max_iter=3, tol=1e-14)
    for k in range(4):
        r = m.plan(START, g[k], method="damped", max_iter=3, tol=1e-14)
        assert (b.status[k], b.iterations[k]) == (r.status, r.iterations)
        assert np.array_equal(b.coefficients[k], r.coefficients)
    assert set(b.status) <= {"converged", "max_iterations", "stalled", "singular", "diverged"}


def test_batch_concatenate_and_rows():
    m = nh.Model("unicycle")
    g = np.array([[0, 1, 0], [1, 0, 0], [0.5, 0.5, 1]])
    whole = m.plan_many([0, 0, 0], g)
    parts = nh.BatchResult.concatenate([m.plan_many([0, 0, 0], g[:1]), m.plan_many([0, 0, 0], g[1:])])
    assert whole == parts
    assert whole.row(2)["status"] == whole.status[2]
    assert len(list(whole)) == 3


def roundtrip(x):
    return pickle.loads(pickle.dumps(x))


@pytest.mark.parametrize(
    "make",
    [
        lambda: nh.Model("src-manipulator", {"p3": 0.1}),
        lambda: nh.Model.for_task("T07"),
        lambda: nh.Model(str(MODELS / "kinematic-car.toml"), {"L": 2.0}),
        lambda: nh.Model("chaplygin-sphere"),
    ],
)
def test_model_pickles(make):
    m = make()
    m2 = roundtrip(m)
    assert (m2.name, m2.state_names, m2.input_names, m2.params) == (m.name, m.state_names, m.input_names, m.params)
    if not m.is_chaplygin:
        a, b = m.plan(), m2.plan()
        assert a.to_dict()["control"] == b.to_dict()["control"]


def test_model_from_text_pickles_without_its_file(tmp_path, monkeypatch):
    m = nh.Model.from_text((MODELS / "unicycle.toml").read_text(), name="uni")
    want = m.plan().to_dict()["control"]
    data = pickle.dumps(m)
    monkeypatch.setenv("NONHOLONOMIC_MODEL_DIR", str(tmp_path / "elsewhere"))
    import os

    os.unlink(m.name)  # as on another machine: the file is gone
    m2 = pickle.loads(data)
    assert m2.name.startswith(str(tmp_path / "elsewhere"))
    assert m2.plan().to_dict()["control"] == want


def test_results_pickle():
    m = nh.Model("src-manipulator")
    r = m.plan()
    r2 = roundtrip(r)
    assert r2.to_dict() == r.to_dict()
    for attr in ("status", "converged", "iterations", "endpoint_error", "control_energy", "sigma_min", "wall_time_s", "kind"):
        assert getattr(r2, attr) == getattr(r, attr), attr
    assert np.array_equal(r2.final_state, r.final_state)
    assert np.array_equal(r2.coefficients, r.coefficients)
    assert r2.control == r.control
    q, u = r2.trajectory(5)  # re-plans behind the scenes
    assert np.allclose(q[-1], r.final_state, atol=1e-9)
    b = m.plan_many(START, goals(3))
    assert roundtrip(b) == b
    assert roundtrip(r.control) == r.control
    for res in (m.analyze(), m.simulate(r), m.singularity(), m.normal_form(),
                m.singularity_grid(coordinate_range=(0, 1, 2), param_range=(0, 0.1, 2))):
        assert roundtrip(res).to_dict() == res.to_dict()
    s = nh.Model("chaplygin-sphere").plan(method="perturbation")
    s2 = roundtrip(s)
    assert s2.to_dict() == s.to_dict() and s2.status == "approximate" and s2.coefficients is None


def test_control_round_trip_and_initial():
    m = nh.Model("src-manipulator")
    r = m.plan()
    c = nh.Control.from_dict(r.to_dict())
    assert c == r.control and c.coefficients.shape == (2, 5)
    assert abs(c.energy - r.control_energy) < 1e-12
    # warm start from the converged control: converges at once
    r2 = m.plan(initial=r)
    assert r2.converged and r2.iterations <= 2 < r.iterations


def test_trajectory():
    m = nh.Model("src-manipulator")
    r = m.plan()
    q, u = r.trajectory()
    assert q.shape == (201, 3) and u.shape == (201, 2)
    assert np.allclose(q[0], m.default_task["start"])
    assert np.allclose(q[-1], r.final_state, atol=1e-9)
    t = np.array([0.0, 0.13, 0.5, 0.77, 1.0])
    q2, u2 = r.trajectory(t)
    assert q2.shape == (5, 3)
    assert np.allclose(q2[-1], r.final_state, atol=1e-9)
    qa, _ = r.trajectory(2)  # t = 0, 0.5, 1
    assert np.allclose(qa[1], q2[2], atol=1e-9)


def test_plan_many_releases_the_gil():
    import threading
    import time

    m = nh.Model("src-manipulator")
    g = goals(600, seed=5)
    done = threading.Event()

    def work():
        m.plan_many(START, g, threads=1)
        done.set()

    t = threading.Thread(target=work)
    t0 = time.perf_counter()
    t.start()
    ticks = 0
    while not done.is_set():
        ticks += 1  # pure Python: runs only while the batch does not hold the GIL
        time.sleep(0.001)
    t.join()
    elapsed = time.perf_counter() - t0
    assert elapsed > 0.02
    # with the GIL held for the whole batch, the loop could not tick at all
    assert ticks >= 10, (ticks, elapsed)


def test_plan_many_on_a_task_model_equals_its_single_plans():
    m = nh.Model.for_task("T07")  # p3 = 0.2: with drift
    start = np.array(m.default_task["start"])
    g = np.array(m.default_task["goal"]) + np.random.default_rng(2).uniform(-0.2, 0.2, (5, 3))
    b = m.plan_many(start, g)
    for k in range(5):
        r = m.plan(start, g[k])
        assert r.to_dict()["task"] == "T07" and r.to_dict()["params"] == {"p3": 0.2}
        assert b.coefficients[k].tobytes() == r.coefficients.tobytes()
