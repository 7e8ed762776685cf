#!/usr/bin/env bash
# End-to-end tests of `tensegrity sweep`: sweep_test.sh <tensegrity binary> <case> <with_mpi ON|OFF>
#   SingleProcessResumesAndRefusesBadSpecs  one process: resume after lost / partial files and a
#                                           stop, a changed spec and bad specs refused (exit 2)
#   MpiTwoProcessesMatchOneProcess          mpirun -n 2 gives the same task files (less time_s)
#                                           and summary as one process; resumed under MPI too.
#                                           Exit 77 (skipped) without mpirun or an MPI build.
set -euo pipefail
bin=$(readlink -f "$1")
case_name=$2
with_mpi=${3:-OFF}
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
cd "$work"

fail() { echo "FAIL: $*" >&2; exit 1; }
# A task file without its wall time, the one field that may differ between runs.
strip_time() { sed -E 's/"time_s":[^,}]*//' "$1"; }
same_tasks() {  # <folder a> <folder b>
  local a=$1 b=$2 n=0
  for f in "$a"/tasks/task-*.json; do
    local g="$b/tasks/$(basename "$f")"
    [[ -f $g ]] || fail "$g missing"
    [[ "$(strip_time "$f")" == "$(strip_time "$g")" ]] || fail "$f and $g differ"
    n=$((n + 1))
  done
  [[ $n -eq $(ls "$b"/tasks | wc -l) ]] || fail "$a and $b hold different numbers of tasks"
  echo "  $n task files identical (less time_s): $a $b"
}
csv_less_time() { sed -E 's/,[^,]*$//' "$1"; }
same_summary() {
  [[ "$(csv_less_time "$1/summary.csv")" == "$(csv_less_time "$2/summary.csv")" ]] ||
    fail "summary.csv of $1 and $2 differ"
}

# Two small studies: Monte Carlo solves (random forces, stiffness) and searches over a grid.
cat > solve.json <<'JSON'
{"name": "solves", "seed": 11, "task": "solve",
 "solver": {"mass_scheme": "stiffness", "back_step": true},
 "grid": {"rest_length": [0.33, 0.341]},
 "monte_carlo": {"samples": 6, "uniform": {"stiffness": [400, 500]}, "random_forces": [0, 30]}}
JSON
cat > search.json <<'JSON'
{"name": "searches", "seed": 2, "task": "search",
 "solver": {"mass_scheme": "stiffness", "back_step": true},
 "search": {"strategy": "evolution", "generations": 2, "samples": 5},
 "grid": {"stiffness": [420, 480], "rod_mass": [1, 1.5]}}
JSON

case $case_name in
SingleProcessResumesAndRefusesBadSpecs)
  "$bin" --quiet sweep solve.json --out full --no-mpi > full.txt
  grep -q "12 of 12 tasks have a result" full.txt || fail "no summary line: $(cat full.txt)"
  [[ -f full/summary.json && -f full/study.json ]] || fail "summary.json or study.json missing"
  "$bin" --quiet sweep solve.json --out threads --no-mpi --threads 2 > /dev/null
  same_tasks full threads
  # Stopped after 5 tasks (exit 3: tasks remain), files lost and half-written, resumed.
  set +e; "$bin" --quiet sweep solve.json --out part --no-mpi --max-tasks 5 > part.txt; rc=$?; set -e
  [[ $rc -eq 3 ]] || fail "a partial run exited $rc; expected 3"
  [[ $(ls part/tasks | wc -l) -eq 5 ]] || fail "a partial run wrote $(ls part/tasks | wc -l) files"
  rm part/tasks/task-000002.json
  head -c 40 full/tasks/task-000003.json > part/tasks/task-000003.json
  "$bin" --quiet sweep solve.json --out part --no-mpi > resumed.txt
  grep -q "this run: 9 tasks run, 3 already done" resumed.txt || fail "resume: $(cat resumed.txt)"
  same_tasks full part
  same_summary full part
  # A changed spec is refused and nothing is overwritten.
  sed 's/"seed": 11/"seed": 12/' solve.json > changed.json
  cp full/study.json study.before
  set +e; "$bin" sweep changed.json --out full --no-mpi 2> changed.err; rc=$?; set -e
  [[ $rc -eq 2 ]] || fail "a changed spec exited $rc; expected 2"
  grep -q "study spec changed.*seed = 11.*12" changed.err || fail "message: $(cat changed.err)"
  cmp -s study.before full/study.json || fail "study.json was overwritten"
  # summary.json records what this run did.
  grep -q '"ran": 9' part/summary.json || fail "summary.json of the resumed run: $(grep ran part/summary.json)"
  # Bad specs: exit 2, the item, value and rule named, no output folder.
  echo '{"grid": {"stiffness": [400, -1]}}' > bad.json
  set +e; "$bin" sweep bad.json --out bad_out 2> bad.err; rc=$?; set -e
  [[ $rc -eq 2 ]] || fail "a bad spec exited $rc; expected 2"
  grep -q "grid.stiffness\[1\] = -1.0; must be finite and >= 0 (N/m)" bad.err || fail "message: $(cat bad.err)"
  [[ ! -e bad_out ]] || fail "a bad spec created its output folder"
  set +e; "$bin" sweep missing.json --out bad_out 2> missing.err; rc=$?; set -e
  [[ $rc -eq 2 ]] || fail "a missing spec exited $rc; expected 2"
  ;;
MpiTwoProcessesMatchOneProcess)
  if [[ $with_mpi != ON ]]; then echo "built without MPI: skipped"; exit 77; fi
  if ! command -v mpirun > /dev/null; then echo "mpirun not found: skipped"; exit 77; fi
  # Open MPI's own allocations are not ours to report under LeakSanitizer.
  export ASAN_OPTIONS=${ASAN_OPTIONS:+$ASAN_OPTIONS:}detect_leaks=0
  mpi=(mpirun --allow-run-as-root --oversubscribe -n 2)
  for study in solve search; do
    "$bin" --quiet sweep $study.json --out one_$study --no-mpi > /dev/null
    "${mpi[@]}" "$bin" --quiet sweep $study.json --out two_$study > two_$study.txt
    grep -q '"processes": 2' two_$study/summary.json || fail "mpirun -n 2 did not run 2 processes"
    same_tasks one_$study two_$study
    same_summary one_$study two_$study
  done
  # A study stopped after 4 tasks, a lost file, resumed under MPI with 2 threads per process.
  set +e; "$bin" --quiet sweep solve.json --out part --no-mpi --max-tasks 4 > /dev/null; rc=$?; set -e
  [[ $rc -eq 3 ]] || fail "a partial run exited $rc; expected 3"
  rm -f part/tasks/task-000001.json
  "${mpi[@]}" "$bin" --quiet sweep solve.json --out part --threads 2 > /dev/null
  same_tasks one_solve part
  same_summary one_solve part
  ;;
*)
  fail "unknown case $case_name"
  ;;
esac
echo "PASS $case_name"
