#!/usr/bin/env bash
# Plans with limits against the same plans without them (issue 13): medians of
# `--repeat N` pinned to one CPU, and the ratios. The free minimum-energy plan
# is timed with the automatic end-point map (the cascade quadrature where it
# applies) and with the integrator, which the constrained planner uses.
#
#   cargo build --release -p nonholonomic-cli && bench/constraints.sh [N]
set -euo pipefail
cd "$(dirname "$0")/.."
B=${NONHOLONOMIC_CLI:-target/release/nonholonomic}
N=${1:-21}
L="--bound theta2=0.3..2.8 --bound s1=-5.5..5.5 --bound s2=-5.5..5.5"
ms() { taskset -c 1 "$B" plan "$@" --repeat "$N" --json | python3 -c 'import json,sys; print(json.load(sys.stdin)["wall_time_s"] * 1e3)'; }
row() {
  local name=$1 free=$2 lim=$3
  local pf pl rf ri rl
  pf=$(ms $free); pl=$(ms $free $lim)
  rf=$(ms $free --refine-energy); ri=$(ms $free --refine-energy --endpoint integrator)
  rl=$(ms $free $lim --refine-energy)
  python3 - "$name" "$pf" "$pl" "$rf" "$ri" "$rl" <<'PY'
import sys
n, pf, pl, rf, ri, rl = sys.argv[1], *map(float, sys.argv[2:])
print(f"| {n} | {pf:.3f} | {pl:.3f} | {pl/pf:.1f} | {rf:.3f} | {ri:.3f} | {rl:.3f} | {rl/rf:.1f} / {rl/ri:.1f} |")
PY
}
echo "| task | pinv free [ms] | pinv limits | ratio | min energy free (auto) | free (integrator) | limits | ratio (auto / integrator) |"
echo "|---|---|---|---|---|---|---|---|"
row "SRC T02, 3 bounds" "--task T02" "$L"
row "unicycle around a disc" "--model unicycle --start 0,0,0 --goal 2,0,0 --harmonics 3" "--constraint (x-1)^2+(y-0.05)^2-0.3^2"
row "unicycle doorway (file)" "--model examples/models/unicycle.toml --start 0,0.6,0 --goal 2,0.6,0 --harmonics 3" "--constraint (x-1)^2+(y-1.2)^2-1 --constraint (x-1)^2+(y+1.2)^2-1 --bound v=-4..4"
# The Chaplygin sphere (exact planner, always the integrator): 3 repeats.
S="--model chaplygin-sphere --method jacobian --xf 0.02,0"
SL="--bound u1=-0.18..0.18 --bound u2=-0.18..0.18 --bound u3=-0.18..0.18 --constraint (x1+0.01)^2+(x2+0.09)^2-0.02^2"
N=3
pf=$(ms $S); pl=$(ms $S $SL); rf=$(ms $S --refine-energy); rl=$(ms $S $SL --refine-energy)
python3 - "$pf" "$pl" "$rf" "$rl" <<'PY'
import sys
pf, pl, rf, rl = map(float, sys.argv[1:])
print(f"| Chaplygin sphere, 3 torque bounds + disc | {pf:.1f} | {pl:.1f} | {pl/pf:.1f} | {rf:.1f} | — | {rl:.1f} | {rl/rf:.1f} |")
PY
