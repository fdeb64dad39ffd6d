#!/usr/bin/env bash
# A deeper look than CI's: the fuzz harness (tests/tests/fuzz.rs) with CASES generated inputs
# per file surface (show config, point files, meshes, recordings for report/export and for
# latency, model folders, PointFlow folders), optimised.
#
#   bash scripts/fuzz.sh [CASES]     # default 100000 per surface, about 5 minutes on 2 cores
#
# A failure prints the smallest input found and keeps its seed in
# tests/tests/fuzz.proptest-regressions (commit it: it runs first from then on); a refused
# huge allocation aborts the run and leaves its input in target/test-runs/fuzz-*/.
set -euo pipefail
cd "$(dirname "$0")/.."
seed="${FUZZ_SEED:-$(od -An -N4 -tu4 /dev/urandom | tr -d ' ')}"
echo "FUZZ_SEED=$seed (set it to run these cases again)" >&2
FUZZ_SEED="$seed" FUZZ_CASES="${1:-100000}" cargo test --release -p genswarms-tests --test fuzz -- --test-threads 2 --nocapture
