#!/usr/bin/env bash
# The main job: installs what is missing, builds, and reproduces the paper's experiment (Sect. 5)
# on the built-in six-strut ball. Prints the per-generation table and writes results/ (result.json,
# samples.csv, figures). Extra arguments go to `tensegrity reproduce`.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
build=${TENSEGRITY_BUILD_DIR:-$root/build}
"$root/scripts/install-deps.sh"
"$root/scripts/build.sh" --target tensegrity
"$build/src/cli/tensegrity" reproduce --out "$root/results" "$@"
