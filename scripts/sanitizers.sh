#!/usr/bin/env bash
# Builds the toolkit and its tests with AddressSanitizer (with LeakSanitizer) and
# UndefinedBehaviorSanitizer in build-asan/ and runs the whole CTest suite there. Any memory error,
# leak or undefined behaviour stops the test that hit it (-fno-sanitize-recover=all,
# halt_on_error=1), so the suite fails. Prints the wall time of the build and of the tests.
#
# Usage: scripts/sanitizers.sh [ctest arguments, e.g. -R NtrtYaml]
# Exits non-zero when a test fails or any process under test wrote a sanitizer report.
# Environment: TENSEGRITY_ASAN_BUILD_DIR (default build-asan), TENSEGRITY_ASAN_CXX (the compiler;
# default: CMake's choice, g++ on Debian), TENSEGRITY_JOBS (build and test parallelism, default 2).
#
# Left out: InstalledPackage.BuildsAndRunsExamplesWithFindPackage, which builds an unsanitized
# downstream project against the installed (here sanitized) libraries and so cannot link; it is a
# packaging check that the ordinary suite (scripts/test.sh) runs. Libraries from Debian (Ceres,
# NLopt, Ipopt, yaml-cpp, ...) are not instrumented: errors inside them are only caught where they
# touch memory our code owns or allocates.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
build=${TENSEGRITY_ASAN_BUILD_DIR:-$root/build-asan}
jobs=${TENSEGRITY_JOBS:-2}
compiler=()
if [ -n "${TENSEGRITY_ASAN_CXX:-}" ]; then compiler=(-DCMAKE_CXX_COMPILER="$TENSEGRITY_ASAN_CXX"); fi

# Reports go to files under $build/sanitizer-reports/ as well as failing the process: a test that
# expects a failing exit status (the CLI tests) would otherwise hide a report in its subprocess.
reports="$build/sanitizer-reports"
mkdir -p "$reports"
rm -f "$reports"/*
export ASAN_OPTIONS=${ASAN_OPTIONS:-detect_leaks=1:strict_string_checks=1:detect_stack_use_after_return=1:check_initialization_order=1:log_path=$reports/asan}
export UBSAN_OPTIONS=${UBSAN_OPTIONS:-halt_on_error=1:print_stacktrace=1:log_path=$reports/ubsan}

start=$(date +%s)
cmake -S "$root" -B "$build" -DCMAKE_BUILD_TYPE=RelWithDebInfo "${compiler[@]}" \
  -DTENSEGRITY_SANITIZE="address;undefined" -DTENSEGRITY_BUILD_TESTS=ON \
  -DTENSEGRITY_BUILD_BENCHMARKS=OFF -DTENSEGRITY_BUILD_EXAMPLES=OFF > "$build/configure.log" 2>&1 ||
  { cat "$build/configure.log" >&2; exit 2; }
cmake --build "$build" -j "$jobs"
built=$(date +%s)
status=0
ctest --test-dir "$build" --output-on-failure -j "$jobs" \
  -E '^InstalledPackage\.' "$@" || status=$?
end=$(date +%s)
echo "sanitizers.sh: build $((built - start)) s, tests $((end - built)) s (wall, -j $jobs)"
if [ -n "$(ls -A "$reports")" ]; then
  for report in "$reports"/*; do
    echo "---- $report" >&2
    head -60 "$report" >&2
  done
  echo "sanitizers.sh: FAILED: $(ls "$reports" | wc -l) sanitizer report(s) in $reports" >&2
  exit 1
fi
if [ "$status" -ne 0 ]; then
  echo "sanitizers.sh: FAILED: a test failed (see the output above)" >&2
  exit "$status"
fi
echo "sanitizers.sh: clean"
