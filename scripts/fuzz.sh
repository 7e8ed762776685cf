#!/usr/bin/env bash
# Fuzzes the file loaders: builds the libFuzzer targets of tests/fuzz/ with clang, AddressSanitizer
# and UndefinedBehaviorSanitizer in build-fuzz/, then runs each target for a bounded time, one after
# the other. Prints, per target, the executions run and the findings (crashes, leaks, timeouts,
# out-of-memory), and exits non-zero if any target had a finding.
#
# Usage: scripts/fuzz.sh [seconds-per-target] [target ...]
#   seconds-per-target  default 60
#   target              fuzz_ntrt_yaml, fuzz_ntrt_fields, fuzz_model_json, fuzz_forces_json
#                       (default: all four)
# Environment: TENSEGRITY_FUZZ_BUILD_DIR (default build-fuzz), TENSEGRITY_FUZZ_CXX (default
# clang++-14, else clang++), TENSEGRITY_JOBS (build parallelism, default 2).
#
# Each target's working corpus, build-fuzz/fuzz/corpus/<target>/, persists between runs and grows;
# the checked-in seeds (tests/fuzz/corpus/, tests/data/ntrt/, tests/data/bad/) and every input that
# once crashed (tests/data/fuzz_regressions/) are read, never written. A finding's input is written
# to build-fuzz/fuzz/artifacts/<target>/; reproduce it with
#   build-fuzz/tests/fuzz/<target> <file>
# and add it to tests/data/fuzz_regressions/<loader>/ (tests/formfind/loader_regression_test.cc
# replays that directory in the ordinary test suite). fuzz_ntrt_fields reads fields, not YAML: store
# the YAML it builds, which TENSEGRITY_FUZZ_PRINT=1 build-fuzz/tests/fuzz/fuzz_ntrt_fields <file>
# prints.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
build=${TENSEGRITY_FUZZ_BUILD_DIR:-$root/build-fuzz}
seconds=${1:-60}
if [ $# -gt 0 ]; then shift; fi
targets=("$@")
if [ ${#targets[@]} -eq 0 ]; then targets=(fuzz_ntrt_yaml fuzz_ntrt_fields fuzz_model_json fuzz_forces_json); fi
if ! [[ "$seconds" =~ ^[0-9]+$ ]] || [ "$seconds" -lt 1 ]; then
  echo "fuzz.sh: seconds-per-target = '$seconds'; must be a positive integer" >&2
  exit 2
fi
cxx=${TENSEGRITY_FUZZ_CXX:-}
if [ -z "$cxx" ]; then
  if command -v clang++-14 > /dev/null; then cxx=clang++-14; else cxx=clang++; fi
fi
if ! command -v "$cxx" > /dev/null; then
  echo "fuzz.sh: no clang ('$cxx'); install clang and libclang-rt-dev (scripts/install-deps.sh)" >&2
  exit 2
fi

mkdir -p "$build"
cmake -S "$root" -B "$build" -DCMAKE_BUILD_TYPE=RelWithDebInfo -DCMAKE_CXX_COMPILER="$cxx" \
  -DTENSEGRITY_BUILD_FUZZERS=ON -DTENSEGRITY_SANITIZE="address;undefined" \
  -DTENSEGRITY_BUILD_TESTS=ON -DTENSEGRITY_BUILD_BENCHMARKS=OFF -DTENSEGRITY_BUILD_EXAMPLES=OFF \
  -DTENSEGRITY_BUILD_CLI=OFF > "$build/configure.log" 2>&1 ||
  { cat "$build/configure.log" >&2; exit 2; }
cmake --build "$build" -j "${TENSEGRITY_JOBS:-2}" --target "${targets[@]}"

# Seeds per target: checked-in corpora and the inputs of past findings.
seeds_for() {
  case "$1" in
    fuzz_ntrt_yaml) echo "$root/tests/data/ntrt $root/tests/fuzz/corpus/ntrt_yaml" \
                         "$root/tests/data/fuzz_regressions/ntrt_yaml" ;;
    fuzz_ntrt_fields) echo "$root/tests/fuzz/corpus/ntrt_fields" ;;
    fuzz_model_json) echo "$root/tests/fuzz/corpus/model_json $root/tests/data/fuzz_regressions/model_json" ;;
    fuzz_forces_json) echo "$root/tests/fuzz/corpus/forces_json $root/tests/data/fuzz_regressions/forces_json" ;;
    *) echo "fuzz.sh: unknown target '$1'" >&2; return 1 ;;
  esac
}
dict_for() {
  case "$1" in
    fuzz_ntrt_yaml | fuzz_ntrt_fields) echo "$root/tests/fuzz/ntrt_yaml.dict" ;;
    *) echo "$root/tests/fuzz/json.dict" ;;
  esac
}

export ASAN_OPTIONS=${ASAN_OPTIONS:-detect_leaks=1:detect_stack_use_after_return=1:strict_string_checks=1}
export UBSAN_OPTIONS=${UBSAN_OPTIONS:-halt_on_error=1:print_stacktrace=1}
summary=()
failed=0
for target in "${targets[@]}"; do
  corpus="$build/fuzz/corpus/$target"
  artifacts="$build/fuzz/artifacts/$target"
  log="$build/fuzz/$target.log"
  mkdir -p "$corpus" "$artifacts"
  seed_dirs=()
  for d in $(seeds_for "$target"); do
    if [ -d "$d" ] && [ -n "$(ls -A "$d")" ]; then seed_dirs+=("$d"); fi
  done
  # Text-only seed directories: copy the bad-input examples of the matching kind into the corpus.
  case "$target" in
    fuzz_ntrt_yaml) cp -n "$root"/tests/data/bad/*.yaml "$corpus"/ 2> /dev/null || true ;;
    fuzz_ntrt_fields) ;;
    *) cp -n "$root"/tests/data/bad/*.json "$corpus"/ 2> /dev/null || true ;;
  esac
  before=$(find "$artifacts" -type f | wc -l)
  echo "fuzz.sh: $target for ${seconds}s (corpus $corpus, log $log)"
  status=0
  "$build/tests/fuzz/$target" -max_total_time="$seconds" -timeout=5 -rss_limit_mb=2048 \
    -max_len=8192 -dict="$(dict_for "$target")" -artifact_prefix="$artifacts/" \
    -print_final_stats=1 "$corpus" "${seed_dirs[@]}" > "$log" 2>&1 || status=$?
  runs=$(grep -o 'stat::number_of_executed_units: *[0-9]*' "$log" | grep -o '[0-9]*$' | tail -1) || true
  [ -n "$runs" ] || runs=$(grep -oE '^#[0-9]+' "$log" | tail -1 | tr -d '#') || true
  after=$(find "$artifacts" -type f | wc -l)
  findings=$((after - before))
  if [ "$status" -ne 0 ] && [ "$findings" -eq 0 ]; then findings=1; fi
  if [ "$findings" -gt 0 ]; then
    failed=1
    echo "fuzz.sh: $target: FINDING (exit status $status); the end of $log:" >&2
    grep -E 'ERROR|SUMMARY|FUZZ FINDING|runtime error|Test unit written|terminate|what\(\)' "$log" | head -20 >&2 || true
    tail -5 "$log" >&2
  fi
  summary+=("$(printf '%-18s %12s executions %6s corpus inputs %3s findings' "$target" "${runs:-?}" \
                 "$(find "$corpus" -type f | wc -l)" "$findings")")
done
echo "fuzz.sh: ${seconds}s per target"
printf '  %s\n' "${summary[@]}"
if [ "$failed" -ne 0 ]; then
  echo "fuzz.sh: findings; inputs under $build/fuzz/artifacts/" >&2
  exit 1
fi
