#!/usr/bin/env bash
# End-to-end cases of `tensegrity step-library` and `tensegrity plan`.
# Usage: locomotion_cli_test.sh <binary> <case> <plot script>
set -uo pipefail
bin=$1
case=$2
plot=$3
# shellcheck source=cli_preamble.sh
source "$(dirname "${BASH_SOURCE[0]}")/cli_preamble.sh"

case $case in
  StepLibraryThenPlanWritesStepsWithMappedForces)
    expect_status 0 "$bin" step-library --model six-strut --strategies evolution \
      --max-evaluations 20 --out steps.json
    expect_status 0 "$bin" plan --model six-strut --library steps.json --goal 3,0 --out plan.json
    python3 - <<'PY' || fail "plan.json is not as expected"
import json, math
lib = json.load(open("steps.json"))
assert len(lib["steps"]) == 3, len(lib["steps"])
assert lib["face_graph"]["symmetry_order"] == 24
assert all(s["provenance"]["strategy"] == "evolution" for s in lib["steps"])
plan = json.load(open("plan.json"))
assert plan["termination"] == "reached"
assert plan["num_steps"] == len(plan["steps"]) > 0
assert plan["final_error"] <= plan["tolerance"]
end = plan["com_path"][-1]
assert math.dist(end, plan["goal"]) <= plan["tolerance"] + 1e-12
for s in plan["steps"]:
    assert len(s["forces"]) == 24
    # The mapped forces are a permutation of the class's library forces.
    assert sorted(s["forces"]) == sorted(lib["steps"][s["transition_class"]]["forces"])
PY
    if /usr/bin/python3 -c "import matplotlib" 2>/dev/null; then
      /usr/bin/python3 "$plot" plan.json plan.png || fail "plot_plan.py failed"
      [ -s plan.png ] || fail "no figure"
    fi
    ;;
  PlanToGoalAtStartIsEmpty)
    expect_status 0 "$bin" plan --model six-strut --strategies evolution --max-evaluations 5 \
      --direction 30 --distance 0 --out plan.json
    python3 -c "import json; d=json.load(open('plan.json')); assert d['num_steps']==0 and d['steps']==[]" \
      || fail "not an empty plan"
    ;;
  PlanRefusesNonFiniteGoalWithoutWritingOutput)
    expect_status 2 "$bin" plan --model six-strut --goal inf,0 --out plan.json
    expect_err "goal x = inf m; must be finite"
    [ ! -e plan.json ] || fail "plan.json written"
    ;;
  *) fail "unknown case" ;;
esac
echo "PASS [$case]"
