"""The Dask example: a sweep over LocalCluster(n_workers=2, processes=True)
equals the serial run."""

from __future__ import annotations

import sys

import numpy as np
import pytest

import nonholonomic as nh

from conftest import ROOT, optional

distributed = optional("dask.distributed", 'dask[distributed] is not installed (pip install "./python[dask]")')
sys.path.insert(0, str(ROOT / "examples" / "python"))
import dask_sweep  # noqa: E402


def test_dask_sweep_equals_serial_run():
    model = nh.Model("src-manipulator")
    start = np.array(model.default_task["start"])
    goals = dask_sweep.sample_goals(60, seed=1)
    serial = model.plan_many(start, goals)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        with distributed.Client(cluster) as client:
            batch = dask_sweep.sweep(client, model, start, goals, chunk=15, threads=1)
            # also a single plan through the cluster: results pickle back
            r = client.submit(lambda m: m.plan(), model).result()
    assert batch == serial
    assert np.array_equal(batch.coefficients, serial.coefficients)
    assert r.to_dict()["control"] == model.plan().to_dict()["control"]
