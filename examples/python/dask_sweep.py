"""Monte-Carlo study of many goals over a dask.distributed cluster.

Goals around task T01 of the SRC manipulator are drawn at random, split in
chunks, and each chunk is planned by ``Model.plan_many`` (in parallel in
Rust) on a Dask worker: the model pickles as its specification, so it
travels to the workers. The result equals the serial run row for row.

    pip install "./python[dask]"
    python examples/python/dask_sweep.py --goals 2000 --chunk 250 --workers 2
"""

from __future__ import annotations

import argparse
import time

import numpy as np

import nonholonomic as nh


def sample_goals(n: int, seed: int = 0, spread: float = 0.5) -> np.ndarray:
    """``n`` goals scattered uniformly (±``spread`` rad) around T01's goal."""
    rng = np.random.default_rng(seed)
    center = np.array([np.pi / 2, np.pi / 4, -1.07])
    return center + rng.uniform(-spread, spread, size=(n, 3))


def plan_chunk(model: nh.Model, start: np.ndarray, goals: np.ndarray, threads: int | None = None) -> nh.BatchResult:
    """Plan one chunk of goals (runs on a worker)."""
    return model.plan_many(start, goals, threads=threads)


def sweep(client, model: nh.Model, start: np.ndarray, goals: np.ndarray, chunk: int, threads: int | None = None) -> nh.BatchResult:
    """Plan ``goals`` in chunks of ``chunk`` over the cluster of ``client``."""
    chunks = [goals[i : i + chunk] for i in range(0, len(goals), chunk)]
    model_f = client.scatter(model, broadcast=True)
    futures = client.map(plan_chunk, [model_f] * len(chunks), [start] * len(chunks), chunks, [threads] * len(chunks))
    return nh.BatchResult.concatenate(client.gather(futures))


def main() -> None:
    from dask.distributed import Client, LocalCluster

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--goals", type=int, default=2000)
    p.add_argument("--chunk", type=int, default=250)
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--seed", type=int, default=0)
    a = p.parse_args()

    model = nh.Model("src-manipulator")
    start = np.array(model.default_task["start"])
    goals = sample_goals(a.goals, a.seed)
    with LocalCluster(n_workers=a.workers, threads_per_worker=1, processes=True) as cluster, Client(cluster) as client:
        t = time.perf_counter()
        batch = sweep(client, model, start, goals, a.chunk, threads=1)
        wall = time.perf_counter() - t
    print(f"{len(batch)} plans on {a.workers} Dask workers in {wall:.2f} s: "
          f"{int(batch.converged.sum())} converged, median error {np.median(batch.endpoint_error):.2e}, "
          f"median energy {np.median(batch.control_energy):.3f}")
    for status in sorted(set(batch.status)):
        print(f"  {status}: {int(np.sum(batch.status == status))}")


if __name__ == "__main__":
    main()
