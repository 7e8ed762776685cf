#!/usr/bin/env bash
# Installs the built toolkit into a temporary prefix and builds examples/ against it with
# find_package(Tensegrity): the exported CMake package works for a downstream project.
# Usage: install_consumer_test.sh <build dir> <source dir>
set -euo pipefail
build=$1
source=$2
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
cmake --install "$build" --prefix "$work/prefix" > "$work/install.log"
cmake -S "$source/examples" -B "$work/examples" -DCMAKE_PREFIX_PATH="$work/prefix" \
  -DCMAKE_BUILD_TYPE=Release > "$work/configure.log"
cmake --build "$work/examples" -j 2 > "$work/build.log"
"$work/examples/solve_one_equilibrium" | grep -q "converged"
"$work/examples/ntrt_gradients" | grep -q "gradients agree"
echo "installed package consumed by examples/: OK"
