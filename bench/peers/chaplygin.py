#!/usr/bin/env python3
"""Peer comparison for the Chaplygin sphere: one open-loop simulation of the
paper's sphere rotation maneuver (T = 4 pi) under fixed Fourier torques, by

  ours  -- `nonholonomic simulate --model chaplygin-sphere --control FILE`
           (final state) and the criterion bench
           `sim/endpoint_fourier_sphere_rotation` (in-process time),
  scipy -- the same model written here from the design note
           (shared/design/chaplygin.md sections 2-3.1) with numpy and
           integrated by scipy.integrate.solve_ivp (DOP853).

The torques are those of our exact plan
(`nonholonomic plan --model chaplygin-sphere --method jacobian --initial perturbative --x-tilde-3 0 --json`):
8 harmonics per rotor in the orthonormal Fourier basis on [0, T]. The script
checks that both final states agree and that they reach the plan's goal
z = (0.006, -0.006, 0.006), x = 0, rdot = 0, omega = 0. See README.md.
"""
import argparse
import json
import math
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time

import numpy as np
from scipy.integrate import solve_ivp

# ------------------------------------------------------- the paper's sphere
# Design note section 2 / Sec. 6.1 of the paper: a = 1, mT = 2, J = 5 I (about
# the centre C), three rotors with M12 = [[1, .1, .1], [.1, 1, .1], [.1, .1, 1]]
# (columns = rotor momenta per unit rate), M22 = I, rho_c = 0.
RADIUS, MASS, GRAVITY = 1.0, 2.0, 9.81
J_LOCKED = 5.0 * np.eye(3)
M12 = np.array([[1.0, 0.1, 0.1], [0.1, 1.0, 0.1], [0.1, 0.1, 1.0]])
M22 = np.eye(3)
RHO_C = np.zeros(3)
N_ROT = 3
# State layout (the same as ours): quaternion (w, x, y, z) body -> spatial,
# contact position x (2), body angular velocity omega (3), rotor angles r (3),
# rotor rates rdot (3).
QUAT, POS, OMEGA, SHAPE, RATE = 0, 4, 6, 9, 12
NX = 15
ZF = np.array([0.006, -0.006, 0.006])


def cross(a, b):
    """a x b for 3-vectors (np.cross costs ~15 us a call on small arrays)."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2],
                     a[0] * b[1] - a[1] * b[0]])


def hat(v):
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def quat_to_matrix(q):
    """R(q / |q|), body -> spatial."""
    w, x, y, z = q / math.sqrt(q @ q)
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])


def quat_log(q):
    """z with q = exp(z / 2) (rotation vector), for |angle| < pi."""
    q = q / math.sqrt(q @ q)
    if q[0] < 0:
        q = -q
    s = math.sqrt(q[1:] @ q[1:])
    if s < 1e-300:
        return 2.0 * q[1:]
    return 2.0 * math.atan2(s, q[0]) / s * q[1:]


def m11(gamma):
    """M11 = J - mT a^2 G^G^ - mT a (rc^ G^ + G^ rc^): inertia about the contact point."""
    gh, rh = hat(gamma), hat(RHO_C)
    return J_LOCKED - MASS * RADIUS**2 * gh @ gh - MASS * RADIUS * (rh @ gh + gh @ rh)


def m11_dot(gamma, gdot):
    """dM11/dt along Gamma' = gdot."""
    gh, dh, rh = hat(gamma), hat(gdot), hat(RHO_C)
    return -MASS * RADIUS**2 * (dh @ gh + gh @ dh) - MASS * RADIUS * (rh @ dh + dh @ rh)


def mass_matrix(gamma):
    m = np.empty((3 + N_ROT, 3 + N_ROT))
    m[:3, :3] = m11(gamma)
    m[:3, 3:] = M12
    m[3:, :3] = M12.T
    m[3:, 3:] = M22
    return m


def momentum_rhs(gamma, k, omega):
    """K' = K x omega + mT a ((rc x Gamma).omega) omega + mT g Gamma x rc (section 3.1)."""
    return (cross(k, omega) + MASS * RADIUS * (cross(RHO_C, gamma) @ omega) * omega
            + MASS * GRAVITY * cross(gamma, RHO_C))


def fourier_torques(coeffs, horizon, harmonics):
    """u(t) = C phi(t), phi0 = 1/sqrt(T), phi_{2j-1} = sqrt(2/T) sin(2 pi j t/T),
    phi_{2j} = sqrt(2/T) cos(2 pi j t/T)."""
    c = np.asarray(coeffs, float)
    assert c.shape == (N_ROT, 2 * harmonics + 1), c.shape
    j = np.arange(1, harmonics + 1)
    c0, c1, w = 1.0 / math.sqrt(horizon), math.sqrt(2.0 / horizon), 2.0 * math.pi / horizon

    def u(t):
        phi = np.empty(2 * harmonics + 1)
        phi[0] = c0
        phi[1::2] = c1 * np.sin(w * j * t)
        phi[2::2] = c1 * np.cos(w * j * t)
        return c @ phi

    return u


def rhs_velocity(u):
    """The reduced equations in the state (quat, x, omega, r, rdot): solve
    M [omega'; r''] = [K' - M11' omega; u] (K = M11 omega + M12 rdot, M12 constant)."""
    def f(t, y):
        q = y[QUAT:QUAT + 4]
        omega = y[OMEGA:OMEGA + 3]
        rdot = y[RATE:RATE + N_ROT]
        rot = quat_to_matrix(q)
        gamma = rot[2]  # R^T e3
        gdot = cross(gamma, omega)
        k = m11(gamma) @ omega + M12 @ rdot
        top = momentum_rhs(gamma, k, omega) - m11_dot(gamma, gdot) @ omega
        acc = np.linalg.solve(mass_matrix(gamma), np.concatenate([top, u(t)]))
        dy = np.empty(NX)
        # q' = 1/2 q (x) (0, omega)
        w, v = q[0], q[1:]
        dy[0] = -0.5 * (v @ omega)
        dy[1:4] = 0.5 * (w * omega + cross(v, omega))
        rw = rot @ omega
        dy[POS] = RADIUS * rw[1]
        dy[POS + 1] = -RADIUS * rw[0]
        dy[OMEGA:OMEGA + 3] = acc[:3]
        dy[SHAPE:SHAPE + N_ROT] = rdot
        dy[RATE:RATE + N_ROT] = acc[3:]
        return dy

    return f


def rhs_momentum(u):
    """A second formulation, for the self-test: state (quat, x, K, r, p) with the
    rotor momenta p = M21 omega + M22 rdot, p' = u; (omega, rdot) = M^-1 (K, p)."""
    def f(t, y):
        q = y[QUAT:QUAT + 4]
        rot = quat_to_matrix(q)
        gamma = rot[2]
        k = y[OMEGA:OMEGA + 3]
        xi = np.linalg.solve(mass_matrix(gamma), np.concatenate([k, y[RATE:RATE + N_ROT]]))
        omega = xi[:3]
        dy = np.empty(NX)
        w, v = q[0], q[1:]
        dy[0] = -0.5 * (v @ omega)
        dy[1:4] = 0.5 * (w * omega + cross(v, omega))
        rw = rot @ omega
        dy[POS] = RADIUS * rw[1]
        dy[POS + 1] = -RADIUS * rw[0]
        dy[OMEGA:OMEGA + 3] = momentum_rhs(gamma, k, omega)
        dy[SHAPE:SHAPE + N_ROT] = xi[3:]
        dy[RATE:RATE + N_ROT] = u(t)
        return dy

    return f


def momentum_to_velocity(y):
    """(quat, x, K, r, p) -> (quat, x, omega, r, rdot)."""
    out = y.copy()
    gamma = quat_to_matrix(y[:4])[2]
    xi = np.linalg.solve(mass_matrix(gamma), np.concatenate([y[OMEGA:OMEGA + 3], y[RATE:]]))
    out[OMEGA:OMEGA + 3] = xi[:3]
    out[RATE:] = xi[3:]
    return out


def rest_start():
    y0 = np.zeros(NX)
    y0[0] = 1.0
    return y0


def integrate(f, horizon, rtol, atol):
    sol = solve_ivp(f, (0.0, horizon), rest_start(), method="DOP853", rtol=rtol, atol=atol,
                    dense_output=False)
    if not sol.success:
        raise RuntimeError(f"solve_ivp failed: {sol.message}")
    return sol.y[:, -1], sol.nfev


# --------------------------------------------------------------------- ours
def run_json(cmd):
    t0 = time.perf_counter()
    p = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    wall = time.perf_counter() - t0
    if p.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} exited with {p.returncode}: {p.stderr.strip()}")
    return json.loads(p.stdout), wall


def criterion_median_us(crit_dir, bench):
    """The median of a criterion bench (estimates.json) in microseconds, and its date."""
    path = os.path.join(crit_dir, "sim", bench, "new", "estimates.json")
    try:
        with open(path) as fh:
            est = json.load(fh)
    except OSError:
        return None, None, path
    when = time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime(os.path.getmtime(path)))
    return est["median"]["point_estimate"] / 1e3, when, path


def summary(y):
    """z, x, |omega|inf, |rdot|inf of a state (quat, x, omega, r, rdot)."""
    return (quat_log(y[:4]), y[POS:POS + 2], np.max(np.abs(y[OMEGA:OMEGA + 3])),
            np.max(np.abs(y[RATE:RATE + N_ROT])))


def goal_error(y):
    """|(z - zf, x, omega, rdot)(T)|: the plan's goal (the rotor angles are free)."""
    e = np.concatenate([quat_log(y[:4]) - ZF, y[POS:POS + 2], y[OMEGA:OMEGA + 3],
                        y[RATE:RATE + N_ROT]])
    return float(np.linalg.norm(e))


def machine_facts(bin_path):
    cpu = platform.processor() or "?"
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.lower().startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    import scipy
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
        built = time.strftime("%Y-%m-%d %H:%M:%S UTC", time.gmtime(os.path.getmtime(bin_path)))
    except OSError:
        built = "?"
    aff = sorted(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else "?"
    return [f"- machine: {os.cpu_count()} logical CPUs, {cpu}; this script pinned to CPU(s) {aff}",
            f"- OS: {platform.platform()}",
            f"- software: Python {platform.python_version()}, numpy {np.__version__}, "
            f"scipy {scipy.__version__}",
            f"- load average (1, 5, 15 min) at start: {load}",
            f"- repo at run time: {rev or '?'}; binary {bin_path}, built {built}"]


def main():
    here = os.path.dirname(os.path.abspath(__file__))
    root = os.path.dirname(os.path.dirname(here))
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--bin", default=os.path.join(root, "target/release/nonholonomic"),
                    help="Rust binary (default: <repo>/target/release/nonholonomic)")
    ap.add_argument("--criterion-dir", default=os.path.join(root, "target/criterion"),
                    help="where `cargo bench --bench chaplygin` left its estimates")
    ap.add_argument("--repeats", type=int, default=7, help="timed runs per tool (>= 5)")
    ap.add_argument("--rtol", type=float, default=1e-10)
    ap.add_argument("--atol", type=float, default=1e-12)
    ap.add_argument("--cpu", type=int, default=0,
                    help="pin this script and the binary to one CPU (-1: no pinning)")
    ap.add_argument("--agree", type=float, default=1e-8,
                    help="largest |state difference| accepted between the tools")
    ap.add_argument("--run-bench", action="store_true",
                    help="first run the criterion bench sim/ (cargo bench, pinned to --cpu), so "
                         "that both timings come from the same minutes")
    ap.add_argument("--out", default=os.path.join(here, "chaplygin_results.md"))
    args = ap.parse_args()
    if args.repeats < 5:
        sys.exit("--repeats must be at least 5")
    if args.cpu >= 0 and hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {args.cpu})
    if not os.access(args.bin, os.X_OK):
        sys.exit(f"Rust binary '{args.bin}' not found: run `cargo build --release` or pass --bin")
    facts = machine_facts(args.bin)
    if args.run_bench:
        cmd = ["cargo", "bench", "-p", "nonholonomic-models", "--bench", "chaplygin", "--",
               "--warm-up-time", "1", "--measurement-time", "3", "sim/"]
        print("running", " ".join(cmd), flush=True)
        subprocess.run(cmd, cwd=root, check=True)
    notes = []

    # 1. The torques: our exact plan of the paper's sphere rotation.
    plan_cmd = [args.bin, "plan", "--model", "chaplygin-sphere", "--method", "jacobian",
                "--initial", "perturbative", "--x-tilde-3", "0", "--json"]
    plan, _ = run_json(plan_cmd)
    ctrl = plan["control"]
    if ctrl.get("basis") != "fourier":
        sys.exit(f"the plan's basis is {ctrl.get('basis')!r}, expected fourier")
    horizon, nh = float(ctrl["horizon"]), int(ctrl["harmonics"])
    if abs(horizon - 4 * math.pi) > 1e-12:
        notes.append(f"horizon {horizon} is not 4 pi")
    if plan.get("status") != "converged":
        notes.append(f"our plan's status is {plan.get('status')!r}")
    if plan.get("params"):
        notes.append(f"the binary reports non-default parameters {plan['params']}: "
                     "this script models the paper's sphere")
    u = fourier_torques(ctrl["coefficients"], horizon, nh)

    with tempfile.TemporaryDirectory() as tmp:
        cfile = os.path.join(tmp, "control.json")
        with open(cfile, "w") as fh:
            json.dump(ctrl, fh)
        sim_cmd = [args.bin, "simulate", "--model", "chaplygin-sphere", "--control", cfile,
                   "--json", "--samples", "1"]
        # 2. Our final state, at our default tolerance (rtol = atol = 1e-12)
        #    and at rtol = atol = 1e-10 (the CLI has one tolerance for both).
        ours12, _ = run_json(sim_cmd)
        ours10, _ = run_json(sim_cmd + ["--rtol", "1e-10"])
        # cold process time (start-up + model + one simulation + JSON), rtol 1e-10
        cold = [run_json(sim_cmd + ["--rtol", "1e-10"])[1] for _ in range(args.repeats)]
    y_ours12 = np.asarray(ours12["final_state"], float)
    y_ours10 = np.asarray(ours10["final_state"], float)

    # 3. SciPy: a reference at tight tolerances (not timed), then the timed runs.
    f = rhs_velocity(u)
    y_ref, nfev_ref = integrate(f, horizon, 1e-13, 1e-15)
    y_mom, _ = integrate(rhs_momentum(u), horizon, 1e-13, 1e-15)
    y_mom = momentum_to_velocity(y_mom)
    def timed(rhs):
        times, y, nf = [], None, 0
        for _ in range(args.repeats):
            t0 = time.perf_counter()
            y, nf = integrate(rhs, horizon, args.rtol, args.atol)
            times.append(time.perf_counter() - t0)
        return y, nf, statistics.median(times) * 1e3

    y_sp, nfev, sp_ms = timed(f)
    y_spm, nfev_m, spm_ms = timed(rhs_momentum(u))
    y_spm = momentum_to_velocity(y_spm)
    cold_ms = statistics.median(cold) * 1e3

    # Self-tests of the SciPy model: the two formulations agree, and for the
    # sphere K = M11 omega + M12 rdot stays 0 from rest (design note 3.1).
    d_form = float(np.max(np.abs(y_ref - y_mom)))
    gam = quat_to_matrix(y_ref[:4])[2]
    k_end = float(np.max(np.abs(m11(gam) @ y_ref[OMEGA:OMEGA + 3] + M12 @ y_ref[RATE:])))
    if d_form > 1e-10:
        notes.append(f"scipy: velocity and momentum formulations differ by {d_form:.1e}")
    if k_end > 1e-10:
        notes.append(f"scipy: |K(T)| = {k_end:.1e}, expected ~0 for the sphere from rest")

    crit_us, crit_when, crit_path = criterion_median_us(args.criterion_dir,
                                                        "endpoint_fourier_sphere_rotation")
    plan_us, _, _ = criterion_median_us(args.criterion_dir, "simulate_plan_sphere_rotation")
    if crit_us is None:
        notes.append(f"no criterion estimate at {crit_path}: run "
                     "`taskset -c 0 cargo bench -p nonholonomic-models --bench chaplygin` first")

    dmax = lambda a, b: float(np.max(np.abs(a - b)))  # noqa: E731
    rows = [
        ("ours, criterion `sim/endpoint_fourier_sphere_rotation` (in-process, rtol 1e-10, "
         "atol 1e-12)", crit_us, "1.0" if crit_us else "–",
         "(state not returned by the bench: see the CLI rows)"),
        ("scipy solve_ivp DOP853 (rtol %g, atol %g), median of %d, nfev %d"
         % (args.rtol, args.atol, args.repeats, nfev), sp_ms * 1e3,
         f"{sp_ms * 1e3 / crit_us:.0f}" if crit_us else "–",
         f"max\\|Δq\\| vs ours (CLI, 1e-12) {dmax(y_sp, y_ours12):.1e}; "
         f"vs scipy 1e-13 {dmax(y_sp, y_ref):.1e}; goal error {goal_error(y_sp):.1e}"),
        ("scipy, momentum form (state quat, x, K, r, p = M21 ω + M22 ṙ; p' = u), same "
         "tolerances, median of %d, nfev %d" % (args.repeats, nfev_m), spm_ms * 1e3,
         f"{spm_ms * 1e3 / crit_us:.0f}" if crit_us else "–",
         f"max\\|Δq\\| vs ours (CLI, 1e-12) {dmax(y_spm, y_ours12):.1e}; "
         f"goal error {goal_error(y_spm):.1e}"),
        ("ours, cold CLI process `simulate --rtol 1e-10 --samples 1` (start-up + JSON), "
         f"median of {args.repeats}", cold_ms * 1e3,
         f"{cold_ms * 1e3 / crit_us:.0f}" if crit_us else "–",
         f"max\\|Δq\\| vs scipy 1e-13 {dmax(y_ours10, y_ref):.1e}; "
         f"goal error {goal_error(y_ours10):.1e}"),
        ("ours, CLI `simulate` at its default rtol = atol = 1e-12 (not timed)", None, "–",
         f"max\\|Δq\\| vs scipy 1e-13 {dmax(y_ours12, y_ref):.1e}; "
         f"goal error {goal_error(y_ours12):.1e}"),
        (f"scipy DOP853 rtol 1e-13, atol 1e-15 (reference, not timed), nfev {nfev_ref}", None,
         "–", f"goal error {goal_error(y_ref):.1e}; momentum form differs by {d_form:.1e}; "
              f"\\|K(T)\\|∞ = {k_end:.1e}"),
    ]
    worst = max(dmax(y_sp, y_ours12), dmax(y_spm, y_ours12), dmax(y_ours10, y_ref),
                dmax(y_ours12, y_ref))
    if worst > args.agree:
        notes.append(f"final states differ by {worst:.1e} > {args.agree:g}")

    def fus(v):
        return "–" if v is None else (f"{v / 1e3:.2f} ms" if v >= 1e3 else f"{v:.0f} µs")

    lines = ["# Chaplygin sphere: one simulation, ours vs SciPy", "",
             f"Generated by `bench/peers/chaplygin.py {' '.join(sys.argv[1:])}` on "
             f"{time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}.", ""] + facts + [
             f"- criterion estimates: {crit_path}"
             + (f" (written {crit_when})" if crit_when else " (missing)"), "",
             "The paper's sphere rotation maneuver (zf = (0.006, −0.006, 0.006), xf = 0, "
             f"T = 4π = {horizon:.6f}) under the fixed torques of our exact plan "
             f"(`{' '.join(['nonholonomic'] + plan_cmd[1:])}`: {plan.get('iterations')} iterations, "
             f"endpoint error {plan.get('endpoint_error', float('nan')):.1e}; Fourier, "
             f"{nh} harmonics per rotor), integrated open loop from rest. "
             "Δq: the whole 15-component final state (quaternion, x, ω, r, ṙ); goal error: "
             "\\|(z − zf, x, ω, ṙ)(T)\\|.", "",
             "| tool | median time | ratio to ours (criterion) | agreement of final states |",
             "|---|---|---|---|"]
    for name, t_us, ratio, agree in rows:
        lines.append(f"| {name} | {fus(t_us)} | {ratio} | {agree} |")
    lines.append("")
    if crit_us:
        lines.append(f"ours: {crit_us:.0f} µs per simulation = {crit_us / horizon:.1f} µs per "
                     f"simulated second; scipy: {sp_ms * 1e3 / horizon:.0f} µs per simulated second.")
    if plan_us:
        lines.append(f"ours, perturbative plan with the Δ(Γ) feedback (`sim/simulate_plan_sphere_"
                     f"rotation`, rtol 1e-10, atol 1e-12): {plan_us:.0f} µs = "
                     f"{plan_us / horizon:.1f} µs per simulated second.")
    z, x, wi, ri = summary(y_sp)
    lines += ["", f"scipy final z = ({z[0]:.12f}, {z[1]:.12f}, {z[2]:.12f}), "
                  f"x = ({x[0]:.3e}, {x[1]:.3e}), \\|ω\\|∞ = {wi:.1e}, \\|ṙ\\|∞ = {ri:.1e}"]
    z, x, wi, ri = summary(y_ours12)
    lines += [f"ours  final z = ({z[0]:.12f}, {z[1]:.12f}, {z[2]:.12f}), "
              f"x = ({x[0]:.3e}, {x[1]:.3e}), \\|ω\\|∞ = {wi:.1e}, \\|ṙ\\|∞ = {ri:.1e}", ""]
    try:
        lines.append("Load average (1, 5, 15 min) at the end: "
                     + ", ".join(f"{x:.2f}" for x in os.getloadavg()) + ".")
    except OSError:
        pass
    lines.append("Notes: " + ("; ".join(notes) if notes else "none (states agree within "
                                                              f"{args.agree:g})."))
    text = "\n".join(lines) + "\n"
    print(text)
    with open(args.out, "w") as fh:
        fh.write(text)
    return 1 if any("differ" in n for n in notes) else 0


if __name__ == "__main__":
    sys.exit(main())
