#!/usr/bin/env bash
# Configures and builds the toolkit in build/ (Release).
# Usage: scripts/build.sh [cmake --build arguments, e.g. --target tensegrity]
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
build=${TENSEGRITY_BUILD_DIR:-$root/build}
jobs=${TENSEGRITY_JOBS:-$(nproc)}
cmake -S "$root" -B "$build" -DCMAKE_BUILD_TYPE=Release ${TENSEGRITY_CMAKE_ARGS:-}
cmake --build "$build" -j "$jobs" "$@"
