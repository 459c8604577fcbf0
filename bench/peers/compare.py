#!/usr/bin/env python3
"""Peer comparison for `nonholonomic`: planning tasks T01-T12 on the SRC
free-floating space manipulator (system (27)), solved by

  ours   -- the Rust binary (`nonholonomic plan --task Txx --json --repeat R`,
            R = max(20, 10 * repeats); its `wall_time_s` is then the median
            in-process planning time over R warm runs in one process),
  scipy  -- the same algorithm (Gauss-Newton / Jacobian pseudoinverse on
            Fourier coefficients, forward sensitivities, DOP853),
  casadi -- minimum-energy multiple shooting solved by IPOPT.

Every returned control is re-integrated independently with scipy DOP853 at
rtol = atol = 1e-13 and the end-point error is computed from that re-run.
See README.md for set-up.
"""
import argparse
import json
import math
import os
import platform
import statistics
import subprocess
import sys
import time

import numpy as np
from scipy.integrate import solve_ivp

# ----------------------------------------------------------------- the model
m1, m2, l1, d1, d2, M, I = 4.5, 1.5, 0.619, 0.313, 0.287, 12.9, 0.208
m12 = m1 + m2
A_ = M + m12
B_ = (M * (m1 * d1**2 + m2 * l1**2) + m1 * m2 * (l1 - d1) ** 2) / (M + m12)
C_ = (M + m1) * m2 * d2**2 / (M + m12)
D_ = m2 * d2 * (M * l1 + m1 * (l1 - d1)) / (M + m12)


def coeffs(th2, p3):
    """a, b, c of phi' = a + b s1 + c s2 and their derivatives w.r.t. theta2."""
    cs, sn = math.cos(th2), math.sin(th2)
    F = I + B_ + C_ + 2 * D_ * cs
    G = B_ + C_ + 2 * D_ * cs
    H = C_ + D_ * cs
    F2 = F * F
    return (p3 / F, -G / F, -H / F,
            2 * p3 * D_ * sn / F2, 2 * D_ * I * sn / F2, D_ * sn * (F - 2 * H) / F2)


# ------------------------------------------------- Fourier control basis
def basis(t, T, nh):
    """[phi_0 .. phi_2nh](t): 1/sqrt(T), then sqrt(2/T) sin, cos pairs."""
    w = 2 * math.pi * np.arange(1, nh + 1) * t / T
    out = np.empty(2 * nh + 1)
    out[0] = 1 / math.sqrt(T)
    out[1::2] = math.sqrt(2 / T) * np.sin(w)
    out[2::2] = math.sqrt(2 / T) * np.cos(w)
    return out


def fourier_rhs(lam, p3, T, nh):
    """q' for the Fourier control lam = [s1 block, s2 block]."""
    n1 = 2 * nh + 1
    L = np.asarray(lam, float).reshape(2, n1)

    def f(t, q):
        s1, s2 = L @ basis(t, T, nh)
        a, b, c = coeffs(q[1], p3)[:3]
        return [s1, s2, a + b * s1 + c * s2]
    return f


def simulate_fourier(lam, q0, p3, T, nh, tol=1e-13):
    sol = solve_ivp(fourier_rhs(lam, p3, T, nh), (0, T), q0, method="DOP853",
                    rtol=tol, atol=tol)
    return sol.y[:, -1]


def simulate_pwc(U, q0, p3, T, tol=1e-13):
    """Re-integrate piecewise-constant controls U (N x 2), interval by interval."""
    q, dt = np.asarray(q0, float), T / len(U)

    for k, (s1, s2) in enumerate(U):
        def f(t, x):
            a, b, c = coeffs(x[1], p3)[:3]
            return [s1, s2, a + b * s1 + c * s2]
        q = solve_ivp(f, (k * dt, (k + 1) * dt), q, method="DOP853",
                      rtol=tol, atol=tol).y[:, -1]
    return q


def wrap(d):
    d = np.asarray(d, float)
    return np.arctan2(np.sin(d), np.cos(d))


def err_norm(q, qd):
    return float(np.linalg.norm(wrap(np.asarray(q) - np.asarray(qd))))


# ------------------------------------------------------------------ tasks
PI = math.pi
TASKS = {  # name: (p3, q0, qd)
    "T01": (0.0, (0, PI / 2, 0), (PI / 2, PI / 4, -1.07)),
    "T02": (0.0, (0, PI / 2, 0), (0, PI / 2, 0.2)),
    "T03": (0.0, (0, 0.5, 0), (0.3, -0.5, -0.14)),
    "T04": (0.0, (0, 2.6, 0), (-0.4, 3.7, 0.52)),
    "T05": (0.0, (0, 0, 0), (1.0, 0, -0.81)),
    "T06": (0.0, (0, 0.3, 0), (2.0, -2.5, -1.05)),
    "T07": (0.2, (0, PI / 2, 0), (PI / 2, PI / 4, -0.91)),
    "T08": (0.2, (0, PI / 2, 0), (0, PI / 2, 0)),
    "T09": (0.2, (0, 0.5, 0), (0.3, -0.5, 0.1)),
    "T10": (-0.3, (0, 2.6, 0.2), (-0.4, 3.7, 0.06)),
    "T11": (0.2, (0, PI, 0), (0.8, PI, -0.11)),
    "T12": (0.5, (1, 1, 1), (-1, -1, 3.68)),
}
T_HOR, NH = 1.0, 2


def initial_guess(q0, qd, T, nh):
    """Straight line in (theta1, theta2) plus a joint loop (sin1 on s1, cos1 on s2)."""
    n1 = 2 * nh + 1
    lam = np.zeros(2 * n1)
    lam[0] = (qd[0] - q0[0]) / math.sqrt(T)
    lam[n1] = (qd[1] - q0[1]) / math.sqrt(T)
    lam[1] += 2.0
    lam[n1 + 2] += 2.0
    return lam


def self_test():
    """Model constants, reference trajectory and analytic derivatives."""
    assert abs(B_ - 0.726630095238095) < 1e-12 and abs(C_ - 0.113747666666667) < 1e-12
    assert abs(D_ - 0.213247833333333) < 1e-12
    a, b, c = coeffs(0.0, 1.0)[:3]
    assert max(abs(a - 0.678024283730), abs(b + 0.858970948984),
               abs(c + 0.221710889671)) < 1e-11
    lamA = [0.3, 0.2, -0.1, 0.05, 0, -0.4, 0, 0.25, 0.1, -0.2]
    for p3, ref in ((0.0, (0.3, 1.170796326794897, -0.187872662215814)),
                    (0.2, (0.3, 1.170796326794897, -0.009987921535891))):
        q = simulate_fourier(lamA, (0, PI / 2, 0), p3, 1.0, 2)
        assert np.max(np.abs(q - ref)) < 1e-10, (p3, q)
    h = 1e-6
    for th in (0.3, 1.2, 2.9, -2.0):
        an = coeffs(th, 0.7)[3:]
        fd = (np.array(coeffs(th + h, 0.7)[:3]) - coeffs(th - h, 0.7)[:3]) / (2 * h)
        assert np.max(np.abs(fd - an)) < 1e-8, (th, fd, an)


# ------------------------------------------------------- tool 2: scipy
def scipy_solve(p3, q0, qd, T=T_HOR, nh=NH, tol=1e-10, maxit=50):
    """Gauss-Newton with pinv; K and J from forward sensitivities (DOP853)."""
    n1 = 2 * nh + 1
    n = 2 * n1
    q0, qd = np.asarray(q0, float), np.asarray(qd, float)
    y0 = np.concatenate([q0, np.zeros(3 * n)])

    def K_J(lam):
        L = lam.reshape(2, n1)

        def rhs(t, y):
            ph = basis(t, T, nh)
            s1, s2 = L @ ph
            a, b, c, da, db, dc = coeffs(y[1], p3)
            S = y[3:].reshape(3, n)
            dy = np.empty_like(y)
            dy[:3] = (s1, s2, a + b * s1 + c * s2)
            dS = dy[3:].reshape(3, n)
            dS[0] = 0.0
            dS[1] = 0.0
            dS[0, :n1] = ph            # G(q) Phi(t), rows of theta1, theta2
            dS[1, n1:] = ph
            # A(t) S (only d/d theta2 is non-zero) + row phi of G(q) Phi(t)
            dS[2] = (da + db * s1 + dc * s2) * S[1]
            dS[2, :n1] += b * ph
            dS[2, n1:] += c * ph
            return dy
        y = solve_ivp(rhs, (0, T), y0, method="DOP853", rtol=1e-12, atol=1e-12).y[:, -1]
        return y[:3], y[3:].reshape(3, n)

    lam = initial_guess(q0, qd, T, nh)
    it = 0
    while True:
        K, J = K_J(lam)
        e = wrap(K - qd)
        if np.linalg.norm(e) <= tol or it >= maxit:
            break
        lam = lam - np.linalg.pinv(J) @ e
        it += 1
    return dict(lam=lam, it=it, conv=bool(np.linalg.norm(e) <= tol))


# ------------------------------------------------------ tool 3: casadi
def casadi_build(p3, q0, qd, T=T_HOR, N=50, integ="rk4", substeps=4):
    """Min-energy multiple-shooting NLP; returns (solver, args, N).

    Default integrator: RK4 with 4 substeps per interval (h = T/200), built as
    an SX graph, so IPOPT gets exact derivatives of the discrete map.  4 is the
    fewest substeps whose 1e-13 re-check error stays below 1e-9 on all tasks
    (measured max: 1 -> 1.7e-8, 2 -> 1.1e-9, 4 -> 6.6e-11, 10 -> 1.7e-12).
    'cvodes' (abstol = reltol = 1e-12) is available for reference: ~70x
    slower, more IPOPT iterations, re-check errors up to ~4e-10.
    """
    import casadi as ca
    dt = T / N
    SYM = ca.SX if integ == "rk4" else ca.MX
    x, u = SYM.sym("x", 3), SYM.sym("u", 2)
    cs = ca.cos(x[1])
    F_, G_, H_ = I + B_ + C_ + 2 * D_ * cs, B_ + C_ + 2 * D_ * cs, C_ + D_ * cs
    xdot = ca.vertcat(u[0], u[1], (p3 - G_ * u[0] - H_ * u[1]) / F_)
    if integ == "rk4":  # fixed-step RK4, `substeps` steps per interval
        f = ca.Function("f", [x, u], [xdot])
        h, xk = dt / substeps, x
        for _ in range(substeps):
            k1 = f(xk, u)
            k2 = f(xk + h / 2 * k1, u)
            k3 = f(xk + h / 2 * k2, u)
            k4 = f(xk + h * k3, u)
            xk = xk + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        step = ca.Function("step", [x, u], [xk])
    else:  # adaptive BDF with sensitivities (CVODES)
        itg = ca.integrator("F", "cvodes", {"x": x, "p": u, "ode": xdot}, 0, dt,
                            {"abstol": 1e-12, "reltol": 1e-12})
        step = ca.Function("step", [x, u], [itg(x0=x, p=u)["xf"]])
    X = SYM.sym("X", 3, N + 1)
    U = SYM.sym("U", 2, N)
    g = [X[:, k + 1] - step(X[:, k], U[:, k]) for k in range(N)]
    w = ca.vertcat(ca.vec(X), ca.vec(U))
    J = dt * ca.sumsqr(U)
    opts = {"ipopt.tol": 1e-10, "ipopt.print_level": 0, "print_time": False,
            "ipopt.sb": "yes"}
    solver = ca.nlpsol("S", "ipopt", {"x": w, "f": J, "g": ca.vertcat(*g)}, opts)
    # bounds: X_0 = q0, X_N = qd (literal), everything else free
    lbx = -np.inf * np.ones(w.shape[0])
    ubx = np.inf * np.ones(w.shape[0])
    lbx[:3] = ubx[:3] = q0
    lbx[3 * N:3 * N + 3] = ubx[3 * N:3 * N + 3] = qd
    # initial guess: Fourier straight line + loop sampled at interval midpoints
    lam = initial_guess(q0, qd, T, NH).reshape(2, -1)
    U0 = np.array([lam @ basis((k + 0.5) * dt, T, NH) for k in range(N)])  # N x 2
    X0 = [np.asarray(q0, float)]
    for k in range(N):
        X0.append(np.array(step(X0[-1], U0[k])).ravel())
    w0 = np.concatenate([np.array(X0).ravel(), U0.ravel()])
    args = dict(x0=w0, lbx=lbx, ubx=ubx, lbg=0, ubg=0)
    return solver, args, N


def casadi_result(solver, sol, N, T=T_HOR):
    w = np.array(sol["x"]).ravel()
    U = w[3 * (N + 1):].reshape(N, 2)
    st = solver.stats()
    return dict(U=U, it=st["iter_count"], conv=bool(st["success"]),
                E=float(np.sum(U**2) * T / N), status=st["return_status"])


# -------------------------------------------------------- tool 1: ours
def ours_run(bin_path, task, repeat=1, timeout=300):
    """One process: `plan --task TASK --json [--repeat N]`; (json, exit code, wall s)."""
    cmd = [bin_path, "plan", "--task", task, "--json"]
    if repeat > 1:
        cmd += ["--repeat", str(repeat)]
    t0 = time.perf_counter()
    p = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout)
    wall = time.perf_counter() - t0
    try:
        js = json.loads(p.stdout)
    except json.JSONDecodeError:
        raise RuntimeError(f"{task}: exit {p.returncode}, no JSON on stdout; "
                           f"stderr: {p.stderr.strip()[:300]}")
    return js, p.returncode, wall


# --------------------------------------------------------------- driver
def timed(fn, repeats):
    """Run fn() `repeats` times; return (last result, median seconds)."""
    ts, res = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        res = fn()
        ts.append(time.perf_counter() - t0)
    return res, statistics.median(ts)


def fms(sec):
    """Milliseconds with 3 significant digits (0.256, 4.80, 36.2, 108)."""
    x = sec * 1e3
    return f"{x:.0f}" if x >= 100 else f"{x:.1f}" if x >= 10 else \
        f"{x:.2f}" if x >= 1 else f"{x:.3f}"


def fmt(r):
    if r is None:
        return ["–"] * 4
    it = f"{r['it']}" + ("" if r["conv"] else " ✗")
    return [it, f"{r['err']:.1e}", f"{r['E']:.4f}", fms(r["t"])]


def machine_facts(bin_path):
    """nproc, CPU model, load, Python package versions, git commit (best effort)."""
    cpu = platform.processor() or "?"
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.lower().startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    vers = [f"Python {platform.python_version()}", f"numpy {np.__version__}"]
    import scipy
    vers.append(f"scipy {scipy.__version__}")
    try:
        import casadi
        vers.append(f"casadi {casadi.__version__}")
    except ImportError:
        vers.append("casadi not installed")
    try:
        load = ", ".join(f"{x:.2f}" for x in os.getloadavg())
    except OSError:
        load = "?"
    try:
        root = os.path.dirname(os.path.abspath(bin_path))
        rev = subprocess.run(["git", "-C", root, "describe", "--always", "--dirty"],
                             capture_output=True, text=True, timeout=10).stdout.strip()
    except Exception:
        rev = ""
    try:
        built = time.strftime("%Y-%m-%d %H:%M:%S %Z", time.localtime(os.path.getmtime(bin_path)))
    except OSError:
        built = "?"
    return [f"- machine: {os.cpu_count()} logical CPUs (nproc {len(os.sched_getaffinity(0))}), {cpu}",
            f"- OS: {platform.platform()}",
            f"- software: {', '.join(vers)}",
            f"- load average (1, 5, 15 min) at start: {load}",
            f"- repo at run time: {rev or '?'}; binary {bin_path}, built {built} "
            "(check it is not older than the sources)"]


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    ap.add_argument("--bin", default=os.path.join(root, "target/release/nonholonomic"),
                    help="Rust binary (default: <repo>/target/release/nonholonomic)")
    ap.add_argument("--tasks", default=",".join(TASKS))
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--skip-casadi", action="store_true")
    ap.add_argument("--skip-ours", action="store_true")
    ap.add_argument("--skip-scipy", action="store_true")
    ap.add_argument("--casadi-integrator", choices=("rk4", "cvodes"), default="rk4")
    ap.add_argument("--rk4-substeps", type=int, default=4)
    ap.add_argument("--out", default=os.path.join(os.path.dirname(os.path.abspath(__file__)),
                                                  "results.md"))
    ap.add_argument("--cpu", type=int, default=0,
                    help="pin this script and every solver it starts to one CPU (-1: no pinning); "
                         "on small VMs the CPUs differ in speed, which otherwise dominates the ratios")
    args = ap.parse_args()
    if args.cpu >= 0 and hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {args.cpu})
    tasks = [t.strip().upper() for t in args.tasks.split(",") if t.strip()]
    for t in tasks:
        if t not in TASKS:
            sys.exit(f"unknown task {t}; choose from {', '.join(TASKS)}")
    self_test()

    run_ours = not args.skip_ours
    if run_ours and not os.access(args.bin, os.X_OK):
        print(f"!! Rust binary '{args.bin}' not found: run `cargo build --release` "
              f"(from the repo root) or pass --bin PATH; continuing without it.")
        run_ours = False
    run_casadi = not args.skip_casadi
    if run_casadi:
        try:
            import casadi  # noqa: F401
        except ImportError:
            print("!! casadi not installed (`pip install casadi`); skipping it.")
            run_casadi = False

    facts = machine_facts(args.bin)
    ours_repeat = max(20, 10 * args.repeats)
    rows, res, notes = [], {"ours": {}, "scipy": {}, "casadi": {}}, []
    for t in tasks:
        p3, q0, qd = TASKS[t]
        if run_ours:
            try:
                # timing: one process, --repeat R, median in-process time (warm)
                js, rc, _ = ours_run(args.bin, t, repeat=ours_repeat)
                # for reference: one fresh process planning once (cold, incl. start-up)
                _, _, wall = ours_run(args.bin, t)
                c = js["control"]
                if c.get("basis", "fourier") != "fourier":
                    raise RuntimeError(f"basis {c.get('basis')!r}, expected fourier")
                lam = np.concatenate([np.asarray(v, float) for v in c["coefficients"]])
                qT = simulate_fourier(lam, q0, p3, float(c["horizon"]), int(c["harmonics"]))
                st = js.get("status", "?")
                r = dict(it=js["iterations"], conv=(rc == 0 and st == "converged"),
                         E=float(lam @ lam), err=err_norm(qT, qd),
                         self_err=float(js["endpoint_error"]),
                         t=float(js["wall_time_s"]), wall=wall)
                # the task definition the binary used must be ours
                same = (np.allclose(js.get("start", q0), q0, rtol=0, atol=1e-12)
                        and np.allclose(js.get("goal", qd), qd, rtol=0, atol=1e-12)
                        and abs(float(js.get("params", {}).get("p3", p3)) - p3) < 1e-12
                        and abs(float(c["horizon"]) - T_HOR) < 1e-12)
                if not same:
                    notes.append(f"{t}: binary's task differs: start {js.get('start')}, "
                                 f"goal {js.get('goal')}, params {js.get('params')}, "
                                 f"T {c['horizon']}")
                if not r["conv"]:
                    notes.append(f"{t}: ours status {st!r}, exit code {rc}")
                if r["err"] > 1e-9:
                    notes.append(f"{t}: ours re-checked error {r['err']:.1e} > 1e-9")
                if abs(r["err"] - r["self_err"]) > 1e-9:
                    notes.append(f"{t}: ours reports error {r['self_err']:.1e}, "
                                 f"re-check gives {r['err']:.1e}")
                if abs(r["E"] - float(js["control_energy"])) > 1e-8 * max(1, r["E"]):
                    notes.append(f"{t}: ours reports energy {js['control_energy']}, "
                                 f"|lambda|^2 = {r['E']}")
                res["ours"][t] = r
            except Exception as ex:  # keep going with the other tools
                notes.append(f"{t}: ours failed: {ex}")
        if not args.skip_scipy:
            s, ts = timed(lambda: scipy_solve(p3, q0, qd), args.repeats)
            s.update(t=ts, E=float(s["lam"] @ s["lam"]),
                     err=err_norm(simulate_fourier(s["lam"], q0, p3, T_HOR, NH), qd))
            res["scipy"][t] = s
        if run_casadi:
            solver, cargs, N = casadi_build(p3, q0, qd, integ=args.casadi_integrator,
                                          substeps=args.rk4_substeps)
            sol, tc = timed(lambda: solver(**cargs), args.repeats)
            c = casadi_result(solver, sol, N)
            c.update(t=tc, err=err_norm(simulate_pwc(c["U"], q0, p3, T_HOR), qd))
            if not c["conv"]:
                notes.append(f"{t}: IPOPT status {c['status']}")
            res["casadi"][t] = c
        rows.append([t] + fmt(res["ours"].get(t)) + fmt(res["scipy"].get(t))
                     + fmt(res["casadi"].get(t)))
        print("  done", t, file=sys.stderr)

    # medians over the tasks each tool ran
    med = {k: (statistics.median(r["t"] for r in v.values()) if v else None)
           for k, v in res.items()}
    med_row = ["median"]
    for k in ("ours", "scipy", "casadi"):
        v = res[k]
        if not v:
            med_row += ["–"] * 4
            continue
        med_row += [f"{statistics.median(r['it'] for r in v.values()):g}",
                    f"{statistics.median(r['err'] for r in v.values()):.1e}",
                    f"{statistics.median(r['E'] for r in v.values()):.4f}",
                    fms(med[k])]
    rows.append(med_row)

    head = ["task"] + [f"{k} {c}" for k in ("ours", "scipy", "casadi")
                       for c in ("it", "err", "E", "ms")]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    lines += ["| " + " | ".join(r) + " |" for r in rows]

    def ms(k):
        return f"{fms(med[k])} ms" if med[k] is not None else "n/a"

    def ratio(k):
        if med[k] is None or med["ours"] is None:
            return ""
        return f" ({med[k] / med['ours']:.3g}× ours)"
    summary = (f"median time: ours {ms('ours')}, scipy {ms('scipy')}{ratio('scipy')}, "
               f"casadi {ms('casadi')}{ratio('casadi')}")
    extra = []
    if res["ours"]:
        ov = res["ours"].values()
        extra.append("ours cold, one fresh process planning once (subprocess wall time "
                     "incl. start-up and JSON output), median over tasks: "
                     f"{fms(statistics.median(r['wall'] for r in ov))} ms")
        extra.append("ours: max |reported endpoint_error − re-check| = "
                     f"{max(abs(r['err'] - r['self_err']) for r in ov):.1e}; "
                     f"max re-checked error {max(r['err'] for r in ov):.1e}")
    integ = (f"rk4 x{args.rk4_substeps}" if args.casadi_integrator == "rk4"
             else "cvodes 1e-12")
    cfg = (f"T = {T_HOR}, nh = {NH}; ours: median of --repeat {ours_repeat} in-process runs; "
           f"scipy, casadi: median of {args.repeats} runs; errors re-checked "
           f"with DOP853 rtol=atol=1e-13, angles wrapped; ✗ = not converged; casadi: 50 "
           f"intervals, integrator {integ}, IPOPT tol 1e-10.")
    out = "\n".join(lines + ["", summary] + extra + ["", cfg] +
                    ([""] + ["- " + n for n in notes] if notes else []))
    print(out)
    with open(args.out, "w") as fh:
        fh.write("# Peer comparison results\n\n"
                 f"Generated by `compare.py {' '.join(sys.argv[1:])}` on "
                 f"{time.strftime('%Y-%m-%d %H:%M %Z')}.\n\n"
                 + "\n".join(facts) + "\n\n" + out + "\n")
    print(f"\n(written to {args.out})", file=sys.stderr)


if __name__ == "__main__":
    main()
