#!/usr/bin/env bash
# The main job: installs what is missing, builds, and reproduces the paper's experiment (Sect. 5)
# on the built-in six-strut ball. Prints one line per set-up stage (the full output of apt-get and
# the build goes to build/setup.log), then the per-generation table, and writes results/
# (result.json, samples.csv, figures). Extra arguments go to `tensegrity reproduce`.
# TENSEGRITY_VERBOSE=1 prints the set-up output as it happens.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
build=${TENSEGRITY_BUILD_DIR:-$root/build}
mkdir -p "$build"
log="$build/setup.log"
: > "$log"
source "$root/scripts/stage.sh"
stage "installing missing Debian packages (scripts/install-deps.sh)" "$log" "$root/scripts/install-deps.sh"
stage "configuring and building the 'tensegrity' program in $build" "$log" \
  "$root/scripts/build.sh" --target tensegrity
"$build/src/cli/tensegrity" reproduce --out "$root/results" "$@"
