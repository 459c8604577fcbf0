"""Benchmark of the Python package (not a timed test).

1. Call overhead: for each built-in task T01–T12, the wall time of the Python
   ``Model.plan`` call against the Rust planner's own wall time
   (``result.wall_time_s``, measured around the planner inside the facade).
   Target: Python ≤ 1.10 × Rust + 30 µs.
2. Batch throughput: ``plan_many`` of B SRC tasks (T01's start, goals drawn
   around T01's goal) against a Python loop of single ``plan`` calls, and with
   one thread (per-core rate). Targets: ≥ 1.7× the loop, ≥ 2000 plans/s/core.

    python bench/python/bench_python.py [--batch 2000] [--reps 200] [--json out.json]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import statistics
import time

import numpy as np

import nonholonomic as nh


def overhead(reps: int) -> list[dict[str, float | str | bool]]:
    rows = []
    for k in range(1, 13):
        task = f"T{k:02d}"
        m = nh.Model.for_task(task)
        for _ in range(5):
            m.plan()
        py, rust = [], []
        for _ in range(reps):
            t = time.perf_counter()
            r = m.plan()
            py.append(time.perf_counter() - t)
            rust.append(r.wall_time_s)
        p, q = statistics.median(py), statistics.median(rust)
        limit = 1.10 * q + 30e-6
        rows.append({"task": task, "status": r.status, "python_us": p * 1e6, "rust_us": q * 1e6,
                     "overhead_us": (p - q) * 1e6, "limit_us": limit * 1e6, "ok": p <= limit})
    return rows


def batch(b: int, seed: int = 0, spread: float = 0.3) -> dict[str, float | int]:
    m = nh.Model("src-manipulator")
    start = np.array(m.default_task["start"])
    goals = np.array(m.default_task["goal"]) + np.random.default_rng(seed).uniform(-spread, spread, (b, 3))
    m.plan_many(start, goals[:50])

    def timed(f):  # wall and CPU seconds (all threads) of f()
        r0, t = resource.getrusage(resource.RUSAGE_SELF), time.perf_counter()
        v = f()
        w, r1 = time.perf_counter() - t, resource.getrusage(resource.RUSAGE_SELF)
        return v, w, (r1.ru_utime + r1.ru_stime) - (r0.ru_utime + r0.ru_stime)

    singles, loop, loop_cpu = timed(lambda: [m.plan(start, g) for g in goals])
    out, par, par_cpu = timed(lambda: m.plan_many(start, goals))
    _, seq, seq_cpu = timed(lambda: m.plan_many(start, goals, threads=1))
    same = all(
        out.coefficients[k].tobytes() == singles[k].coefficients.tobytes() and out.status[k] == singles[k].status
        for k in range(b)
    )
    return {
        "batch": b, "cores": os.cpu_count() or 1, "converged": int(out.converged.sum()),
        "loop_s": loop, "plan_many_s": par, "plan_many_1thread_s": seq,
        "loop_plans_per_s": b / loop, "plan_many_plans_per_s": b / par,
        "speedup_vs_loop": loop / par, "plans_per_s_per_core_1thread": b / seq,
        "plans_per_s_per_core": b / par / (os.cpu_count() or 1),
        "rows_bit_identical": same, "loop_cpu_s": loop_cpu, "plan_many_cpu_s": par_cpu,
        "plan_many_1thread_cpu_s": seq_cpu, "plans_per_cpu_s": b / par_cpu,
        "load_average_1min": os.getloadavg()[0], "median_iterations": float(np.median(out.iterations)),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--batch", type=int, default=2000)
    ap.add_argument("--reps", type=int, default=200)
    ap.add_argument("--json", help="write the figures to this file")
    a = ap.parse_args()
    rows = overhead(a.reps)
    print(f"{'task':5} {'status':10} {'python µs':>10} {'rust µs':>9} {'overhead µs':>12} {'limit µs':>9}  ok")
    for r in rows:
        print(f"{r['task']:5} {r['status']:10} {r['python_us']:10.1f} {r['rust_us']:9.1f} "
              f"{r['overhead_us']:12.1f} {r['limit_us']:9.1f}  {'yes' if r['ok'] else 'NO'}")
    bt = batch(a.batch)
    print(f"\nplan_many of {bt['batch']} SRC tasks on {bt['cores']} cores ({bt['converged']} converged, "
          f"median {bt['median_iterations']:.0f} iterations):")
    print(f"  Python loop of plan():   {bt['loop_s']:.3f} s  ({bt['loop_plans_per_s']:.0f} plans/s)")
    print(f"  plan_many (all cores):   {bt['plan_many_s']:.3f} s  ({bt['plan_many_plans_per_s']:.0f} plans/s, "
          f"{bt['speedup_vs_loop']:.2f}× the loop, {bt['plans_per_s_per_core']:.0f} plans/s/core)")
    print(f"  plan_many (threads=1):   {bt['plan_many_1thread_s']:.3f} s  ({bt['plans_per_s_per_core_1thread']:.0f} plans/s on one core)")
    print(f"  CPU seconds: loop {bt['loop_cpu_s']:.3f}, plan_many {bt['plan_many_cpu_s']:.3f} "
          f"({bt['plans_per_cpu_s']:.0f} plans per CPU-second), threads=1 {bt['plan_many_1thread_cpu_s']:.3f}")
    print(f"  rows bit-identical to single plans: {bt['rows_bit_identical']}; "
          f"load average {bt['load_average_1min']:.2f} (other processes share the cores)")
    if a.json:
        with open(a.json, "w") as f:
            json.dump({"machine": platform.platform(), "processor": platform.processor(),
                       "overhead": rows, "batch": bt}, f, indent=2)


if __name__ == "__main__":
    main()
