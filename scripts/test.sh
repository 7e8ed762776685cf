#!/usr/bin/env bash
# The test command: installs what is missing, builds everything, runs every test through CTest,
# then the benchmark smoke runs (tiny budgets, so the benchmarks never rot).
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
build=${TENSEGRITY_BUILD_DIR:-$root/build}
"$root/scripts/install-deps.sh"
"$root/scripts/build.sh"
ctest --test-dir "$build" --output-on-failure -j "${TENSEGRITY_JOBS:-$(nproc)}"
