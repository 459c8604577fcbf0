#!/usr/bin/env bash
# Median wall time of `plan` on T01–T12 per end-point method (bench/cascade.md).
# Usage: bench/cascade.sh [extra plan flags, e.g. --refine-energy]
set -euo pipefail
B=${B:-target/release/nonholonomic}
PIN=""; command -v taskset >/dev/null && PIN="taskset -c 0"
REPEAT=${REPEAT:-200}
printf "%-5s %14s %14s %8s\n" task integrator_us auto_us speedup
for t in T01 T02 T03 T04 T05 T06 T07 T08 T09 T10 T11 T12; do
  a=$($PIN $B plan --task $t --repeat $REPEAT --json --endpoint integrator "$@" | python3 -c "import json,sys; print(json.load(sys.stdin)['wall_time_s'])")
  b=$($PIN $B plan --task $t --repeat $REPEAT --json --endpoint auto "$@" | python3 -c "import json,sys; print(json.load(sys.stdin)['wall_time_s'])")
  python3 -c "print('%-5s %14.1f %14.1f %8.1f' % ('$t', $a*1e6, $b*1e6, $a/$b))"
done
