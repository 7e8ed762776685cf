#!/usr/bin/env bash
# The test command: installs what is missing, builds everything, runs every test through CTest,
# then the benchmark smoke runs (tiny budgets, so the benchmarks never rot). Set-up prints one line
# per stage (apt-get and build output go to build/setup.log); the tests print their own results.
# TENSEGRITY_VERBOSE=1 prints the set-up output as it happens.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
build=${TENSEGRITY_BUILD_DIR:-$root/build}
mkdir -p "$build"
log="$build/setup.log"
: > "$log"
source "$root/scripts/stage.sh"
stage "installing missing Debian packages (scripts/install-deps.sh)" "$log" "$root/scripts/install-deps.sh"
stage "configuring and building everything in $build" "$log" "$root/scripts/build.sh"
ctest --test-dir "$build" --output-on-failure -j "${TENSEGRITY_JOBS:-$(nproc)}"
