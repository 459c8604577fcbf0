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


def test_model_from_text_pickles_without_its_file():
    m = nh.Model.from_text((MODELS / "unicycle.toml").read_text(), name="uni")
    assert m.name == "uni" and m.plan().to_dict()["model"] == "uni"
    want = m.plan().to_dict()["control"]
    m2 = pickle.loads(pickle.dumps(m))
    assert m2.name == "uni"
    assert m2.plan().to_dict()["control"] == want


def test_file_model_pickles_when_its_file_is_gone(tmp_path):
    f = tmp_path / "uni.toml"
    f.write_text((MODELS / "unicycle.toml").read_text())
    m = nh.Model(str(f))
    want = m.plan().to_dict()
    data = pickle.dumps(m)
    f.unlink()  # as on another machine: the file is not there
    m2 = pickle.loads(data)
    assert m2.name == str(f)
    got = m2.plan().to_dict()
    assert got["control"] == want["control"] and got["model"] == want["model"]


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


def test_simulate_at_times_and_maneuver_trajectories():
    m = nh.Model("src-manipulator")
    r = m.plan()
    t = np.array([0.0, 0.25, 0.6])
    s = m.simulate(r, times=t)
    assert np.array_equal(s.times, t)
    assert s.states.shape == (3, 3) and s.inputs.shape == (3, 2)
    # final_state is q(T) even when the samples end earlier
    assert np.allclose(s.final_state, r.final_state, atol=1e-9)
    q, _ = r.trajectory(t)
    assert np.allclose(q, s.states, atol=1e-12)
    full = m.simulate(r, times=10)
    assert full.times.shape == (11,) and np.allclose(full.states[-1], r.final_state, atol=1e-9)
    with pytest.raises(ValueError, match="times must be sorted"):
        m.simulate(r, times=[0.5, 0.1])

    sphere = nh.Model("chaplygin-sphere")
    for method in ("perturbation", "jacobian"):
        p = sphere.plan(method=method, zf=[0.1, 0.0, 0.0], xf=[0.0, 0.0])
        T = p.horizon
        q, u = p.trajectory([0.0, 0.5 * T, T])
        assert q.shape == (3, sphere.nx) and u.shape == (3, sphere.nu)
        # the attitude quaternion stays unit along the motion
        assert np.allclose(np.linalg.norm(q[:, :4], axis=1), 1.0, atol=1e-9)
        assert np.allclose(q[-1], p.simulate(5).final_state, atol=1e-9)
