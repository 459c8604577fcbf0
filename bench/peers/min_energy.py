#!/usr/bin/env python3
"""Minimum-energy plans, side by side: `nonholonomic plan --refine-energy`
against CasADi + IPOPT on the *same* finite-dimensional problem

    min |lambda|^2  s.t.  K(lambda) = q_d,

lambda = the 2(2H+1) Fourier coefficients of (s1, s2) (orthonormal basis on
[0, T], so |lambda|^2 is the control energy), K = the end point of the SRC
manipulator's system (27) from q0, for the tasks T01-T12 and H = 2, 4, 8
harmonics (issue 12, item 4).

  ours   -- `plan --task Txx --harmonics H --refine-energy --json --repeat R`:
            the pseudoinverse plan refined by SQP with the exact Lagrangian
            Hessian; time = its `wall_time_s` (median of R warm runs in one
            process, the pseudoinverse phase included).
  ipopt  -- single shooting: K(lambda) by fixed-step RK4 (400 steps, an SX
            graph, so IPOPT gets exact first and second derivatives; the exact
            Hessian of the Lagrangian is IPOPT's default), IPOPT tol 1e-10,
            started from the same straight-line-plus-loop guess as
            `compare.py`. Build time (graph + nlpsol) and solve time (median
            of `--repeats` solves) are reported apart.

Both controls are re-integrated with SciPy DOP853 at rtol = atol = 1e-13 and
their end-point errors reported; energies are |lambda|^2 of the returned
coefficients. Set-up: as README.md (numpy, scipy, casadi in a venv), then

    cargo build --release -p nonholonomic-cli
    /tmp/peers-venv/bin/python bench/peers/min_energy.py --repeats 5

(`--harmonics 2,4,8`, `--tasks T01,T05`, `--out FILE`, `--cpu N` to pin).
"""
import argparse
import json
import math
import os
import statistics
import subprocess
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from compare import (B_, C_, D_, I, TASKS, basis, err_norm, fms, initial_guess,  # noqa: E402
                     machine_facts, simulate_fourier)

T_HOR = 1.0
RK4_STEPS = 400


def ours(bin_path, task, harmonics, repeat):
    cmd = [bin_path, "plan", "--task", task, "--harmonics", str(harmonics),
           "--refine-energy", "--json", "--repeat", str(repeat)]
    p = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    js = json.loads(p.stdout)
    lam = np.array(js["control"]["coefficients"], float).ravel()
    ref = js.get("refinement") or {}
    return dict(lam=lam, t=js["wall_time_s"], E=float(lam @ lam), status=js["status"],
                kkt=ref.get("kkt_residual"), pd=ref.get("reduced_hessian_pd"),
                it=ref.get("iterations"))


def ipopt_build(p3, q0, qd, harmonics):
    import casadi as ca
    n1 = 2 * harmonics + 1
    lam = ca.SX.sym("lam", 2 * n1)
    h = T_HOR / RK4_STEPS

    def phi(t):
        w = [2 * math.pi * k * t / T_HOR for k in range(1, harmonics + 1)]
        out = [1 / math.sqrt(T_HOR)]
        for wk in w:
            out += [math.sqrt(2 / T_HOR) * math.sin(wk), math.sqrt(2 / T_HOR) * math.cos(wk)]
        return ca.DM(out)

    def u(t):
        ph = phi(t)
        return ca.dot(lam[:n1], ph), ca.dot(lam[n1:], ph)

    def f(x, s1, s2):
        cs = ca.cos(x[1])
        F_, G_, H_ = I + B_ + C_ + 2 * D_ * cs, B_ + C_ + 2 * D_ * cs, C_ + D_ * cs
        return ca.vertcat(s1, s2, (p3 - G_ * s1 - H_ * s2) / F_)

    x = ca.DM(q0)
    for k in range(RK4_STEPS):
        t = k * h
        ua, um, ub = u(t), u(t + h / 2), u(t + h)
        k1 = f(x, *ua)
        k2 = f(x + h / 2 * k1, *um)
        k3 = f(x + h / 2 * k2, *um)
        k4 = f(x + h * k3, *ub)
        x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    opts = {"ipopt.tol": 1e-10, "ipopt.print_level": 0, "print_time": False,
            "ipopt.sb": "yes", "ipopt.max_iter": 500}
    solver = ca.nlpsol("S", "ipopt", {"x": lam, "f": ca.sumsqr(lam), "g": x - ca.DM(qd)}, opts)
    x0 = initial_guess(q0, qd, T_HOR, harmonics)
    return solver, dict(x0=x0, lbg=0, ubg=0)


def main():
    root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--bin", default=os.path.join(root, "target/release/nonholonomic"))
    ap.add_argument("--tasks", default=",".join(TASKS))
    ap.add_argument("--harmonics", default="2,4,8")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--out", default=os.path.join(os.path.dirname(os.path.abspath(__file__)),
                                                  "min_energy_results.md"))
    ap.add_argument("--cpu", type=int, default=None, help="pin this process and ours to one CPU")
    a = ap.parse_args()
    if a.cpu is not None:
        os.sched_setaffinity(0, {a.cpu})
    lines = ["# Minimum energy: ours (SQP, exact Hessian) vs CasADi + IPOPT, same parametrization", ""]
    lines += machine_facts(a.bin) + [f"- command: {' '.join(sys.argv)}", ""]
    summary = []
    for H in [int(h) for h in a.harmonics.split(",")]:
        lines += [f"## {H} harmonics ({2 * (2 * H + 1)} coefficients)", "",
                  "| task | ours E | ipopt E | ΔE/E | ours err | ipopt err | ours ms | ipopt ms (solve) | ipopt build s | ours certified |",
                  "|---|---:|---:|---:|---:|---:|---:|---:|---:|---|"]
        t_ours, t_ip, ratios = [], [], []
        for task in a.tasks.split(","):
            p3, q0, qd = TASKS[task]
            o = ours(a.bin, task, H, max(20, 10 * a.repeats))
            o_err = err_norm(simulate_fourier(o["lam"], q0, p3, T_HOR, H), qd)
            t0 = time.perf_counter()
            solver, args = ipopt_build(p3, q0, qd, H)
            build = time.perf_counter() - t0
            ts, sol = [], None
            for _ in range(a.repeats):
                t0 = time.perf_counter()
                sol = solver(**args)
                ts.append(time.perf_counter() - t0)
            ok = solver.stats()["success"]
            lam = np.array(sol["x"]).ravel()
            E = float(lam @ lam)
            i_err = err_norm(simulate_fourier(lam, q0, p3, T_HOR, H), qd)
            t_ip.append(statistics.median(ts))
            t_ours.append(o["t"])
            ratios.append(t_ip[-1] / o["t"])
            rel = (o["E"] - E) / E
            cert = "strict local min" if o["pd"] else ("not certified" if o["pd"] is False else "–")
            lines.append(
                f"| {task} | {o['E']:.8f} | {E:.8f}{'' if ok else ' ✗'} | {rel:+.1e} | {o_err:.1e} | "
                f"{i_err:.1e} | {fms(o['t'])} | {fms(t_ip[-1])} | {build:.2f} | {o['status']}, {cert} |")
            print(lines[-1], flush=True)
        med_o, med_i = statistics.median(t_ours), statistics.median(t_ip)
        lines += ["", f"Median solve time: ours {fms(med_o)} ms, IPOPT {fms(med_i)} ms "
                  f"(IPOPT / ours: median ratio {statistics.median(ratios):.1f}×).", ""]
        summary.append((H, med_o, med_i, statistics.median(ratios)))
    lines += ["## Summary", "", "| harmonics | ours median ms | IPOPT median ms | ratio |", "|---|---:|---:|---:|"]
    lines += [f"| {H} | {fms(o)} | {fms(i)} | {r:.1f}× |" for H, o, i, r in summary]
    with open(a.out, "w") as fh:
        fh.write("\n".join(lines) + "\n")
    print("\n".join(lines[-(len(summary) + 4):]))
    print(f"written to {a.out}")


if __name__ == "__main__":
    main()
