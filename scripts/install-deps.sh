#!/usr/bin/env bash
# Installs the Debian packages the toolkit needs (idempotent: only missing ones are fetched).
# Usage: scripts/install-deps.sh [--with-figures]   (figures need python3-matplotlib; installed by default)
set -euo pipefail
packages=(
  build-essential cmake pkg-config
  libeigen3-dev libceres-dev libnlopt-cxx-dev coinor-libipopt-dev libsuitesparse-dev
  libgtest-dev libgmock-dev libbenchmark-dev libcli11-dev nlohmann-json3-dev libyaml-cpp-dev
  python3-matplotlib python3-pil
  clang-14 libclang-rt-14-dev  # scripts/fuzz.sh (libFuzzer) and scripts/sanitizers.sh with clang
  libmujoco-dev                # bench/mujoco_benchmark.cc, the physics-engine peer comparison
  libopenmpi-dev openmpi-bin   # tensegrity sweep over MPI (src/study/mpi_transport.cc)
)
missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -eq 0 ]; then
  echo "install-deps: all ${#packages[@]} packages present"
  exit 0
fi
echo "install-deps: installing ${missing[*]}"
SUDO=""
if [ "$(id -u)" -ne 0 ]; then SUDO="sudo"; fi
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -qq
$SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
