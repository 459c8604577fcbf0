#!/usr/bin/env bash
# Instructions per minimum-energy plan on the integrator (valgrind's lackey,
# which does not move with the load of a shared machine): the Lagrangian
# Hessian by the forward second-order sensitivities (`--jacobian forward`)
# against the second-order discrete adjoint (`--jacobian auto`), SRC T01–T12
# at 2, 4 and 8 harmonics (issue 12; bench/curvature.md).
# Each figure is (count of 3 plans − count of 1 plan) / 2, so that start-up
# cancels.
#
#   apt-get install valgrind
#   cargo build --release -p nonholonomic-cli && bench/curvature-instructions.sh [BINARY]
set -euo pipefail
cd "$(dirname "$0")/.."
B=${1:-${NONHOLONOMIC_CLI:-target/release/nonholonomic}}
TASKS=${TASKS:-"T01 T02 T03 T04 T05 T06 T07 T08 T09 T10 T11 T12"}
HARMONICS=${HARMONICS:-"2 4 8"}
ir() { valgrind --tool=lackey --basic-counts=yes "$B" plan "$@" 2>&1 >/dev/null | grep "guest instrs:" | awk '{print $NF}' | tr -d ,; }
per_plan() { local a b; a=$(ir "$@" --repeat 1); b=$(ir "$@" --repeat 3); echo $(((b - a) / 2)); }
echo "| task | harmonics | forward [M instr] | adjoint [M instr] | ratio |"
echo "|---|---|---|---|---|"
for h in $HARMONICS; do
  for t in $TASKS; do
    common="--task $t --harmonics $h --endpoint integrator --refine-energy"
    # shellcheck disable=SC2086
    f=$(per_plan $common --jacobian forward)
    # shellcheck disable=SC2086
    a=$(per_plan $common --jacobian auto)
    python3 -c "import sys; t, h, f, a = sys.argv[1], sys.argv[2], int(sys.argv[3]), int(sys.argv[4]); print(f'| {t} | {h} | {f/1e6:.2f} | {a/1e6:.2f} | {a/f:.2f} |')" "$t" "$h" "$f" "$a"
  done
done
