#!/usr/bin/env bash
# End-to-end cases of `tensegrity step-library` and `tensegrity plan`.
# Usage: locomotion_cli_test.sh <binary> <case> <plot script>
set -uo pipefail
bin=$1
case=$2
plot=$3
library=$(cd "$(dirname "$0")/../data/simulate" && pwd)/step_library_six_strut.json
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
  SimulatePlanLandsEveryStepAndDrawsTheFigure)
    expect_status 0 "$bin" plan --model six-strut --library "$library" --goal 0.44,0.07 \
      --out plan.json
    expect_status 0 "$bin" simulate --plan plan.json --rod-mass 0.3 --out sim.json
    python3 - <<'PY' || fail "sim.json is not as expected"
import json, math
d = json.load(open("sim.json"))
plan = json.load(open("plan.json"))
r = d["plan_simulation"]
assert r["termination"] == "completed", r
assert r["planned_steps"] == plan["num_steps"] == len(r["steps"]) > 0
assert r["landed_as_planned"] == r["planned_steps"] and r["landed_fraction"] == 1.0
for s, p in zip(r["steps"], plan["steps"]):
    assert s["landed_as_planned"] and sorted(s["rest_face_nodes"]) == sorted(p["landing_face_nodes"])
    assert s["planned_com"] == p["com_after"]
assert math.dist(r["final_com"], plan["goal"]) == r["final_error_m"]
assert r["within_one_step"]
# The contact limit (the rod radius, as --verify dynamics): every step within it.
assert r["max_penetration_m"] == 0.00635 and r["contacts_hold"] is True, r
assert r["steps_beyond_penetration"] == 0
assert r["max_ground_penetration_m"] == max(s["max_ground_penetration_m"] for s in r["steps"]) > 0
assert all(s["contacts_hold"] and s["max_rod_penetration_m"] <= 0.00635 for s in r["steps"])
PY
    expect_status 0 "$bin" simulate --plan plan.json --rod-mass 0.3 --replan --out replanned.json
    python3 - <<'PY' || fail "replanned.json is not as expected"
import json
d = json.load(open("replanned.json"))
r = d["plan_simulation"]
assert d["options"]["replan"] is True
assert r["termination"] == "completed" and r["landed_as_planned"] == r["planned_steps"] > 0, r
assert r["final_error_m"] <= d["plan"]["tolerance"] + 0.05, r["final_error_m"]
PY
    if /usr/bin/python3 -c "import matplotlib" 2>/dev/null; then
      /usr/bin/python3 "$plot" plan.json plan.png sim.json || fail "plot_plan.py failed"
      [ -s plan.png ] || fail "no figure"
    fi
    ;;
  SimulatePlanJudgesTheContactsByTheGivenPenetrationLimit)
    expect_status 0 "$bin" plan --model six-strut --library "$library" --goal 0.44,0.07 \
      --out plan.json
    # 0.3 kg rods sink under a millimetre: within 1 cm every step's contacts hold, within
    # 0.1 mm they do not (exit 3, though every step lands as planned).
    expect_status 0 "$bin" simulate --plan plan.json --rod-mass 0.3 --max-penetration 0.01 \
      --quiet --out loose.json
    expect_status 3 "$bin" simulate --plan plan.json --rod-mass 0.3 --max-penetration 1e-4 \
      --quiet --out tight.json
    python3 - <<'PY' || fail "the contact limit is not the one given"
import json
a = json.load(open("loose.json"))["plan_simulation"]
b = json.load(open("tight.json"))["plan_simulation"]
deepest = max(a["max_ground_penetration_m"], a["max_rod_penetration_m"])
assert 1e-4 < deepest < 0.01, deepest
assert a["max_penetration_m"] == 0.01 and a["contacts_hold"] is True, a
# The masses simulated: the given ones, said as for --verify dynamics.
assert abs(a["total_mass_kg"] - 1.8) < 1e-12
assert json.load(open("loose.json"))["mass_note"].startswith(
    "the model is weightless: simulated with the masses given (1.8 kg")
assert a["steps_beyond_penetration"] == 0
assert b["max_penetration_m"] == 1e-4 and b["contacts_hold"] is False, b
assert b["landed_as_planned"] == b["planned_steps"] > 0
assert b["steps_beyond_penetration"] == sum(
    max(s["max_ground_penetration_m"], s["max_rod_penetration_m"]) > 1e-4 for s in b["steps"]) > 0
assert all(s["contacts_hold"] == (max(s["max_ground_penetration_m"], s["max_rod_penetration_m"]) <= 1e-4)
           for s in b["steps"])
PY
    echo previous > sim.json
    for value in 0 -1 nan inf; do
      expect_status 2 "$bin" simulate --plan plan.json --max-penetration $value --out sim.json
      expect_err "max-penetration $value m: must be finite and > 0"
    done
    [ "$(cat sim.json)" = previous ] || fail "sim.json overwritten"
    ;;
  SimulateRefusesBadPlanWithoutOverwritingOutput)
    echo previous > sim.json
    echo '{"steps": 3}' > bad.json
    expect_status 2 "$bin" simulate --plan bad.json --out sim.json
    expect_err "not a plan"
    echo 'not json' > bad.json
    expect_status 2 "$bin" simulate --plan bad.json --out sim.json
    expect_err "not JSON"
    expect_status 0 "$bin" plan --model six-strut --library "$library" --goal 0.44,0.07 \
      --out plan.json
    python3 -c "
import json; d = json.load(open('plan.json')); d['steps'][0]['forces'] = None
json.dump(d, open('null.json', 'w'))
d = json.load(open('plan.json')); d['steps'][0]['forces'].pop()
json.dump(d, open('short.json', 'w'))
d = json.load(open('plan.json')); d['library'] = 'built by this run'
json.dump(d, open('nolibrary.json', 'w'))"
    expect_status 2 "$bin" simulate --plan nolibrary.json --replan --out sim.json
    expect_err "replan needs the plan's step library as a file"
    expect_status 2 "$bin" simulate --plan null.json --out sim.json
    expect_err "steps\[0\].forces must be an array"
    expect_status 2 "$bin" simulate --plan short.json --out sim.json
    expect_err "step 1: forces has 23 entries"
    expect_status 2 "$bin" simulate --plan plan.json --model prism:3 --out sim.json
    expect_err "planned for model 'six-strut'"
    expect_status 2 "$bin" simulate --plan plan.json --forces zero.json --out sim.json
    [ "$(cat sim.json)" = previous ] || fail "sim.json overwritten"
    ;;
  *) fail "unknown case" ;;
esac
echo "PASS [$case]"
