#!/usr/bin/env bash
# Fuzz the model-file loader for a bounded time (default 60 s), seeded with
# the shipped example models. Needs cargo-fuzz (`cargo install cargo-fuzz`)
# and a nightly compiler, or RUSTC_BOOTSTRAP=1 with a stable one:
#   bash fuzz/run.sh [SECONDS]
set -euo pipefail
cd "$(dirname "$0")"
mkdir -p corpus/model_file
cp ../examples/models/*.toml corpus/model_file/
RUSTC_BOOTSTRAP=1 cargo fuzz run model_file corpus/model_file -- -max_total_time="${1:-60}" -max_len=65536
