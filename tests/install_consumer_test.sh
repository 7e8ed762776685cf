#!/usr/bin/env bash
# Installs the built toolkit into a temporary prefix and builds examples/ against it with
# find_package(Tensegrity): the exported CMake package works for a downstream project, and one
# component (formfind) works without the packages of the others.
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

# A consumer of one component gets that module and its packages only: with Ceres, NLopt, MPI and
# MuJoCo made unfindable, find_package(Tensegrity COMPONENTS formfind) still succeeds and links.
mkdir -p "$work/formfind_only"
cat > "$work/formfind_only/CMakeLists.txt" <<CMAKE
cmake_minimum_required(VERSION 3.22)
project(FormfindOnly LANGUAGES CXX)
find_package(Tensegrity REQUIRED COMPONENTS formfind)
if(TARGET Tensegrity::optim OR TARGET Tensegrity::search)
  message(FATAL_ERROR "COMPONENTS formfind loaded other modules")
endif()
add_executable(solve_one_equilibrium "$source/examples/solve_one_equilibrium.cc")
target_link_libraries(solve_one_equilibrium PRIVATE Tensegrity::formfind)
CMAKE
cmake -S "$work/formfind_only" -B "$work/formfind_only/build" -DCMAKE_PREFIX_PATH="$work/prefix" \
  -DCMAKE_BUILD_TYPE=Release -DCMAKE_DISABLE_FIND_PACKAGE_Ceres=ON \
  -DCMAKE_DISABLE_FIND_PACKAGE_NLopt=ON -DCMAKE_DISABLE_FIND_PACKAGE_MPI=ON \
  -DCMAKE_DISABLE_FIND_PACKAGE_mujoco=ON > "$work/formfind_only.log"
cmake --build "$work/formfind_only/build" > "$work/formfind_only_build.log"
"$work/formfind_only/build/solve_one_equilibrium" | grep -q "converged"
# An unknown component is refused.
mkdir -p "$work/unknown"
printf 'cmake_minimum_required(VERSION 3.22)\nproject(U LANGUAGES CXX)\nfind_package(Tensegrity REQUIRED COMPONENTS warpdrive)\n' \
  > "$work/unknown/CMakeLists.txt"
if cmake -S "$work/unknown" -B "$work/unknown/build" -DCMAKE_PREFIX_PATH="$work/prefix" \
     > "$work/unknown.log" 2>&1; then
  echo "find_package(Tensegrity COMPONENTS warpdrive) succeeded" >&2
  exit 1
fi
echo "installed package consumed by examples/ and by a formfind-only project: OK"
