#!/usr/bin/env bash
# Instructions per plan (valgrind lackey: (3 plans − 1 plan)/2, startup
# excluded) and iterations of `plan` per end-point method, on SRC T01–T12
# and the triangular file models (bench/collocation.md).
# Usage: bench/collocation.sh [extra plan flags, e.g. --refine-energy]
# Needs valgrind (Debian: apt-get install valgrind).
set -euo pipefail
B=${B:-target/release/nonholonomic}
ir() { valgrind --tool=lackey --basic-counts=yes "$B" plan "$@" 2>&1 >/dev/null | grep "guest instrs:" | awk '{print $NF}' | tr -d ,; }
per_plan() { local a b; a=$(ir "$@" --repeat 1); b=$(ir "$@" --repeat 3); python3 -c "print('%.3f' % (($b - $a) / 2e6))"; }
iters() { "$B" plan "$@" --json | python3 -c "import json,sys; d=json.load(sys.stdin); print(d['iterations'], d['endpoint_method'])"; }
printf "%-22s %14s %14s  %s\n" case integrator_M collocation_M "iterations, map used (collocation)"
cases=()
for t in T01 T02 T03 T04 T05 T06 T07 T08 T09 T10 T11 T12; do cases+=("--task $t"); done
cases+=("--model examples/models/chained-form.toml" "--model examples/models/kinematic-car.toml")
for c in "${cases[@]}"; do
  # shellcheck disable=SC2086
  a=$(per_plan $c "$@" --endpoint integrator); b=$(per_plan $c "$@" --endpoint collocation)
  # shellcheck disable=SC2086
  printf "%-22s %14s %14s  %s\n" "${c##*/}" "$a" "$b" "$(iters $c "$@" --endpoint collocation)"
done
