#!/usr/bin/env bash
# Instructions per plan (valgrind's lackey counts the guest instructions),
# with limits and without, and their ratio: a cost figure that does not move
# with the load or the CPU steal of a shared virtual machine, which made the
# wall times of bench/constraints.sh vary by 2x between runs (issue 13).
# Each figure is (count of N + 1 plans − count of 1 plan) / N, so start-up
# and model loading cancel.
#
#   apt-get install valgrind
#   cargo build --release -p nonholonomic-cli && bench/constraints-instructions.sh [BINARY]
set -euo pipefail
cd "$(dirname "$0")/.."
B=${1:-${NONHOLONOMIC_CLI:-target/release/nonholonomic}}
L="--bound theta2=0.3..2.8 --bound s1=-5.5..5.5 --bound s2=-5.5..5.5"
ir() { valgrind --tool=lackey --basic-counts=yes "$B" plan "$@" 2>&1 >/dev/null | grep "guest instrs:" | awk '{print $NF}' | tr -d ,; }
per_plan() { local n=$1; shift; local a b; a=$(ir "$@" --repeat 1); b=$(ir "$@" --repeat $((n + 1))); echo $(((b - a) / n)); }
row() {
  local name=$1 free=$2 lim=$3 f l
  # shellcheck disable=SC2086
  f=$(per_plan 8 $free --refine-energy)
  # shellcheck disable=SC2086
  l=$(per_plan 4 $free $lim --refine-energy)
  python3 -c "import sys; n, f, l = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]); print(f'| {n} | {f/1e6:.2f} | {l/1e6:.2f} | {l/f:.1f} |')" "$name" "$f" "$l"
}
echo "| minimum energy (auto end-point map) | free [M instr] | limits [M instr] | ratio |"
echo "|---|---|---|---|"
row "SRC T02, 3 bounds" "--task T02" "$L"
row "unicycle around a disc" "--model unicycle --start 0,0,0 --goal 2,0,0 --harmonics 3" "--constraint (x-1)^2+(y-0.05)^2-0.3^2"
row "unicycle doorway (file)" "--model examples/models/unicycle.toml --start 0,0.6,0 --goal 2,0.6,0 --harmonics 3" "--constraint (x-1)^2+(y-1.2)^2-1 --constraint (x-1)^2+(y+1.2)^2-1 --bound v=-4..4"
