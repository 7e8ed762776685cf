#!/usr/bin/env bash
# Runs every benchmark binary (full settings unless REPS/QUICK say otherwise), captures their JSON
# and console outputs under OUT (default build-bench/bench_results), and regenerates BENCHMARKS.md.
#
# Usage: scripts/benchmarks.sh [BUILD_DIR]   (default build-bench; binaries in BUILD_DIR/bench)
# Environment: REPS (Google Benchmark repetitions, default 5), MIN_TIME (default 0.5 s),
#              SEEDS (paper reproduction seeds, default 3), OUT (output folder),
#              PAPER_ARGS / STRATEGY_ARGS / MUJOCO_ARGS / STEP_SIM_ARGS / SWEEP_ARGS / STUDY_ARGS (replace the drivers'
#              arguments, e.g. for a quick run).
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
build="$(cd "${1:-$root/build-bench}" && pwd)"
bin="$build/bench"
out="${OUT:-$build/bench_results}"
reps="${REPS:-5}"
min_time="${MIN_TIME:-0.5}"
seeds="${SEEDS:-3}"
mkdir -p "$out"
: > "$out/commands.txt"
cut -d' ' -f1-3 /proc/loadavg > "$out/loadavg.txt"

run() {  # name, args...
  local name="$1"; shift
  if [[ ! -x "$bin/$name" ]]; then echo "skipping $name (not built)" >&2; return; fi
  echo "$name $*" >> "$out/commands.txt"
  echo "== $name $*" >&2
  "$bin/$name" "$@" > "$out/$name.txt" 2>&1 || echo "$name failed (rc $?)" >&2
}

for name in dr_benchmark equilibrium_benchmark growth_benchmark; do
  run "$name" --benchmark_min_time="$min_time" --benchmark_repetitions="$reps" \
      --benchmark_out="$out/$name.json" --benchmark_out_format=json
done
# shellcheck disable=SC2086  # word splitting of the *_ARGS overrides is intended
run paper_reproduction_benchmark ${PAPER_ARGS:---seeds $seeds --threads 1,2 --repeat 1}
# shellcheck disable=SC2086
run strategy_benchmark ${STRATEGY_ARGS:-} --out "$out/strategy_benchmark"
if [[ -f "$out/strategy_benchmark/curves.csv" ]]; then
  /usr/bin/python3 "$root/scripts/plot_strategies.py" "$out/strategy_benchmark/curves.csv" \
    --out "$root/bench_plots" >&2 || echo "strategy plots failed" >&2
fi
# shellcheck disable=SC2086
run step_benchmark ${STEP_ARGS:---repeats 50 --samples 200}
# shellcheck disable=SC2086
(cd "$out" && run mujoco_benchmark ${MUJOCO_ARGS:---samples 200 --repeat 3} --json "$out/mujoco_benchmark.json")
# shellcheck disable=SC2086
run step_simulation_benchmark ${STEP_SIM_ARGS:---rod-mass 0.3 --repeat 3} --json "$out/step_simulation_benchmark.json"
# shellcheck disable=SC2086
run solver_sweep_benchmark ${SWEEP_ARGS:---vectors 10000} --json "$out/solver_sweep_benchmark.json"
# shellcheck disable=SC2086
run sweep_benchmark ${STUDY_ARGS:---tasks 10000 --folder /dev/shm} --json "$out/sweep_benchmark.json"

/usr/bin/python3 "$root/scripts/benchmark_report.py" "$out" "$build" "$root/BENCHMARKS.md"
echo "wrote $root/BENCHMARKS.md" >&2
