#!/usr/bin/env python3
"""File model against compiled model (issue 12 item 3, issue 14 classes 7-8).

    python3 bench/file_models.py speed [BIN] [REPEAT]   # plan T01-T12, medians, pinned to CPU 1
    python3 bench/file_models.py memory [BIN]           # 40 000 chained expressions, an 800 KB expression

BIN defaults to target/release/nonholonomic (cargo build --release -p nonholonomic-cli).
"""
import json
import os
import statistics
import subprocess
import sys
import tempfile

MODEL = "examples/models/src-manipulator.toml"


def plan(bin_, repeat, args):
    out = subprocess.run(["taskset", "-c", "1", bin_, "plan", *args, "--repeat", str(repeat), "--json"],
                         capture_output=True, text=True)
    if not out.stdout:
        raise SystemExit(out.stderr)
    return json.loads(out.stdout)


def speed(bin_, repeat):
    ratios = []
    for i in range(1, 13):
        t = f"T{i:02d}"
        c = plan(bin_, repeat, ["--task", t])
        fmt = lambda v: ",".join(repr(x) for x in v)
        args = ["--model", MODEL, f"--start={fmt(c['start'])}", f"--goal={fmt(c['goal'])}",
                "--horizon", repr(c["horizon"])]
        for k, v in c["params"].items():
            args += ["-p", f"{k}={v!r}"]
        f = plan(bin_, repeat, args)
        r = f["wall_time_s"] / c["wall_time_s"]
        ratios.append(r)
        d = max(abs(a - b) for a, b in zip(sum(c["control"]["coefficients"], []),
                                           sum(f["control"]["coefficients"], [])))
        print(f"{t}: compiled {c['wall_time_s'] * 1e6:7.1f} us  file {f['wall_time_s'] * 1e6:7.1f} us  "
              f"ratio {r:.2f}  iterations {c['iterations']}/{f['iterations']}  max|dlambda| {d:.1e}")
    print(f"median ratio {statistics.median(ratios):.2f}, max {max(ratios):.2f}")


def memory(bin_):
    d = tempfile.mkdtemp()
    head = 'name = "m"\n[[state]]\nname = "x"\n[[state]]\nname = "y"\n[[input]]\nname = "u"\n'
    task = '[task]\nstart = [0, 0]\ngoal = [1, 1]\n'
    lines = [head, '[expressions]\ne0 = "x"\n']
    lines += [f'e{i} = "0.5*e{i - 1}+y"\n' for i in range(1, 40000)]
    lines += ['[fields]\ng = [["1"], ["e39999"]]\n', task]
    chain = os.path.join(d, "chain40k.toml")
    open(chain, "w").write("".join(lines))
    expr = " + ".join(f"sin(x*{i % 97 + 1})*y" for i in range(57000))
    single = os.path.join(d, "single800k.toml")
    open(single, "w").write(head + f'[fields]\ng = [["1"], ["{expr}"]]\n' + task)
    for path in (chain, single):
        for cmd in (["check-model", path], ["plan", "--model", path]):
            out = subprocess.run(["/usr/bin/time", "-v", bin_, *cmd], capture_output=True, text=True)
            rss = next(l for l in out.stderr.splitlines() if "Maximum resident" in l).split()[-1]
            wall = next(l for l in out.stderr.splitlines() if "Elapsed" in l).split()[-1]
            print(f"{cmd[0]:12s} {os.path.basename(path)} ({os.path.getsize(path) // 1000} KB): "
                  f"{int(rss) / 1024:7.1f} MB, {wall} s, exit {out.returncode}")


if __name__ == "__main__":
    what = sys.argv[1] if len(sys.argv) > 1 else "speed"
    bin_ = sys.argv[2] if len(sys.argv) > 2 else "target/release/nonholonomic"
    if what == "memory":
        memory(bin_)
    else:
        speed(bin_, int(sys.argv[3]) if len(sys.argv) > 3 else 200)
