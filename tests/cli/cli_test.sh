#!/usr/bin/env bash
# One end-to-end case of the `tensegrity` program. Usage: cli_test.sh <binary> <case> <data dir>
set -uo pipefail
bin=$1
case=$2
data=$3
# shellcheck source=cli_preamble.sh
source "$(dirname "${BASH_SOURCE[0]}")/cli_preamble.sh"
json() { python3 -c "import json,sys; d=json.load(open('$1')); print($2)"; }

case $case in
  SolveWithGravityStandsOnItsFaceAndReportsReactions)
    for solver in newton dr; do
      expect_status 0 "$bin" solve --gravity 9.81 --rod-mass 0.5 --solver $solver --tolerance 1e-8 \
        --forces zero --out g_$solver.json
    done
    python3 - <<'PY' || fail "grounded solve does not stand on face 0 with equal reactions"
import json
for solver in ["newton", "dr"]:
    d = json.load(open(f"g_{solver}.json"))
    g = d["ground"]
    assert d["converged"] is True and g["support_face"] == 0 and g["tipped"] is False, g
    weight = 6 * 0.5 * 9.81
    assert abs(g["weight"] - weight) < 1e-9 and abs(sum(g["normal_reactions"]) - weight) < 1e-6, g
    assert all(abs(n - weight / 3) < 1e-5 for n in g["normal_reactions"]), g
    assert d["score"] > 0 and d["model"]["gravity"] == [0, 0, -9.81], d["score"]
PY
    # Gradient strategies get the grounded exact gradients; the step checks run on the ground.
    expect_status 0 "$bin" search --gravity 9.81 --rod-mass 0.3 --strategy nlopt:LD_SLSQP \
      --max-evaluations 40 --quiet --out s.json
    python3 - <<'PY' || fail "gradient search under gravity"
import json
d = json.load(open("s.json"))
assert d["found"] is True and d["best"]["face"] == 0, d["termination"]
r = d["step_report"]
assert r["checks"]["viability"] is True and r["viability"]["message"], r
# The grounded margins (null-space Hessian on the support face), at the answer and along the ramp.
assert r["stability_margin"] > 0, r["stability_margin"]
assert r["reachability"]["path_min_stability_margin"] > 0, r["reachability"]
PY
    expect_status 2 "$bin" search --gravity 9.81 --strategy ipopt --formulation simultaneous \
      --max-evaluations 20 --out s2.json
    expect_err "formulation 'simultaneous'"
    [ ! -e s2.json ] || fail "s2.json written on bad input"
    ;;
  SearchFromPreviousResultRampsFromItsForcesAndShape)
    expect_status 0 "$bin" search --solver newton --generations 2 --samples 5 --seed 3 --robust-samples 5 --quiet --out a.json
    expect_status 0 "$bin" search --solver newton --generations 2 --samples 5 --seed 3 --robust-samples 5 --quiet --from a.json --out b.json
    python3 - <<'PY' || fail "search --from does not start the step from the previous result"
import json
a, b = json.load(open("a.json")), json.load(open("b.json"))
assert a["problem"]["step_checks"]["from_state"] == "zero actuation", a["problem"]["step_checks"]
assert b["problem"]["step_checks"]["from_state"] == "given", b["problem"]["step_checks"]
# Same seed, same candidates: only the state before the step differs, so the answer's ramp does.
ra, rb = a["step_report"]["reachability"], b["step_report"]["reachability"]
key = lambda r: (r["path_steps"], r["reachable_score"], r["path_min_stability_margin"])
assert key(ra) != key(rb), (ra, rb)
PY
    # The previous result's forces without its shape, or a file that is not there: refused, and
    # the previous output is left alone.
    python3 -c "import json; d=json.load(open('a.json')); print(json.dumps({'forces': d['best']['forces']}))" > forces_only.json
    cp b.json b_before.json
    expect_status 2 "$bin" search --generations 2 --samples 5 --quiet --from forces_only.json --out b.json
    expect_err 'no "nodes" list of 12'
    expect_status 2 "$bin" search --generations 2 --samples 5 --quiet --from missing.json --out b.json
    expect_err "cannot be read"
    cmp -s b.json b_before.json || fail "a refused search overwrote the previous result"
    ;;
  SearchChecksTheStrokeAlongTheAnswersRampAndReportsItsExtremes)
    common=(search --solver newton --generations 2 --samples 5 --seed 3 --robust-samples 0 --quiet)
    expect_status 0 "$bin" "${common[@]}" --min-cable-length 0.3 --out a.json
    # From a's shape (its shortest cable 0.378 m) with a stroke from 0.39 m: the answer is within
    # it, its ramp starts outside. Checked on the answer only, it is flagged; checked on every
    # candidate, none is valid.
    expect_status 0 "$bin" "${common[@]}" --from a.json --min-cable-length 0.39 --no-step-checks --out b.json
    expect_status 3 "$bin" "${common[@]}" --from a.json --min-cable-length 0.39 --out c.json
    python3 - <<'PY' || fail "the cable stroke along the ramp is not reported or not checked"
import json
a, b, c = (json.load(open(x)) for x in ("a.json", "b.json", "c.json"))
assert a["problem"]["step_checks"]["min_cable_length"] == 0.3, a["problem"]["step_checks"]
assert a["problem"]["step_checks"]["max_cable_length"] is None, a["problem"]["step_checks"]
s = a["step_report"]["cable_stroke"]
p = s["path"]
assert a["step_report"]["passed"] is True, a["step_report"]["failures"]
assert p["min_length"] <= s["min_length"] + 1e-9 and p["max_length"] >= s["max_length"] - 1e-9, s
assert 0 <= p["min_cable"] < 24 and 0 <= p["max_fraction"] <= 1, p
r = b["step_report"]
assert r["cable_stroke"]["min_length"] >= 0.39, r["cable_stroke"]
assert r["cable_stroke"]["path"]["min_fraction"] == 0 and r["cable_stroke"]["path"]["min_length"] < 0.39
assert r["passed"] is False and r["reachability"]["reachable"] is False, r
assert r["failures"] == ["reachability: cable %d (n3-n7) is 0.3777 m long at fraction 0 of the ramp; "
                         "the stroke is [0.39, -] m" % r["cable_stroke"]["path"]["min_cable"]], r["failures"]
assert c["found"] is False and c["termination"] == "no_valid_candidate", c["termination"]
PY
    ;;
  AnswerFailingItsSampledCheckIsReplacedByTheBestCandidateThatPasses)
    # SLSQP's nominal best for seed 2 sits near a fold: 7 of 20 error samples snap, so it fails
    # the answer's check; a candidate further than a tenth of the force range from it passes.
    # (The landing check off: under six-strut-berkeley's masses these candidates all collapse once
    # they land, and this case is about the sampled check.)
    common=(search --strategy nlopt:LD_SLSQP --max-evaluations 300 --actuator-error 2
            --robust-samples 20 --no-landing-check --quiet)
    expect_status 0 "$bin" "${common[@]}" --answer-candidates 3 --seed 2 --out a.json
    expect_status 0 "$bin" "${common[@]}" --answer-candidates 3 --seed 2 --threads 2 --out a2.json
    expect_status 3 "$bin" "${common[@]}" --answer-candidates 0 --seed 2 --out flagged.json
    expect_err "the answer fails its step checks"
    expect_status 3 "$bin" "${common[@]}" --answer-candidates 3 --seed 1 --out none.json
    python3 - <<'PY' || fail "the answer is not the best candidate that passes its step check"
import json
a, a2, f, n = (json.load(open(x)) for x in ("a.json", "a2.json", "flagged.json", "none.json"))
s = a["answer_selection"]
assert s is not None and s["answer_rank"] is not None and s["checked"] <= 4, s
first = s["rejected"][0]
assert first["rank"] == 0 and first["failures"][0].startswith("robustness: "), first
assert a["step_report"]["passed"] is True and a["step_report"]["robustness"]["valid_fraction"] >= 0.95
# The answer is another candidate than the search's best, worse by objective, and its record says so.
assert a["best"]["score"] > first["score"], (a["best"]["score"], first["score"])
assert abs(a["step_report"]["score"] - a["best"]["score"]) < 1e-12
# Same seed, same answer, whatever the thread count.
assert a2["best"]["forces"] == a["best"]["forces"] and a2["answer_selection"] == s
# Without stand-ins the best stays, flagged with its reason.
assert f["answer_selection"] is None and f["step_report"]["passed"] is False
assert f["best"]["score"] == first["score"]
assert any(x.startswith("robustness: ") for x in f["step_report"]["failures"]), f["step_report"]["failures"]
# When none of the checked candidates passes, the search's best stays, flagged.
t = n["answer_selection"]
assert t is not None and t["answer_rank"] is None and len(t["rejected"]) == t["checked"], t
assert n["step_report"]["passed"] is False and n["best"]["score"] == t["rejected"][0]["score"]
PY
    ;;
  ResumedSearchChoosesTheSameStandInAnswerAsTheUninterruptedRun)
    # At ±20 N the evolution's best fails its sampled check (17 of 20 samples valid, 90 % needed);
    # the stand-in that passes was drawn in a generation the resumed run replays, not solves.
    common=(search --strategy evolution --samples 30 --actuator-error 20 --robust-samples 20
            --min-robust-valid-fraction 0.9 --seed 7 --quiet)
    expect_status 0 "$bin" "${common[@]}" --generations 10 --out full.json
    expect_status 0 "$bin" "${common[@]}" --generations 9 --out part.json
    expect_status 0 "$bin" "${common[@]}" --generations 10 --resume part.json --out resumed.json
    python3 - <<'PY' || fail "the resumed run chose another answer than the uninterrupted one"
import json
f, p, r = (json.load(open(x)) for x in ("full.json", "part.json", "resumed.json"))
s = f["answer_selection"]
assert s is not None and s["answer_rank"] is not None and f["step_report"]["passed"], s
replayed = [x for g in p["generations"] for x in g["forces"]]
assert f["best"]["forces"] in replayed  # else this case would not test the replay
assert r["answer_selection"] == s, (r["answer_selection"], s)
assert r["best"]["forces"] == f["best"]["forces"] and r["step_report"] == f["step_report"]
PY
    ;;
  GradientStrategyMinimisesRobustAndTippingObjectives)
    expect_status 0 "$bin" search --strategy nlopt:LD_SLSQP --solver newton --objective robust \
      --robust-form scenario --robust-scenarios 2 --max-evaluations 20 --robust-samples 5 --quiet --out r.json
    expect_status 0 "$bin" search --strategy nlopt:LD_SLSQP --solver newton --objective robust \
      --robust-form cvar --robust-cvar-samples 4 --robust-cvar-tail 0.5 --max-evaluations 20 \
      --no-vertex-starts --robust-samples 5 --quiet --out c.json
    # The defaults of a robust gradient search: the cvar form and vertex starts.
    expect_status 0 "$bin" search --strategy nlopt:LD_SLSQP --solver newton --objective robust \
      --robust-cvar-samples 4 --max-evaluations 30 --robust-samples 5 --quiet --out d.json
    expect_status 2 "$bin" search --strategy nlopt:LD_SLSQP --objective robust --vertex-starts \
      --no-vertex-starts --quiet --out x.json
    expect_err "give at most one"
    expect_status 0 "$bin" search --strategy nlopt:LD_SLSQP --solver newton --objective robust \
      --robust-form cvar --robust-cvar-samples 4 --stiffness-error 0.05 --rest-length-error 0.01 \
      --robust-max-jump 0.08 --vertex-starts --max-evaluations 30 --robust-samples 5 --quiet --out v.json
    expect_status 0 "$bin" search --strategy nlopt:LD_SLSQP --solver newton --objective tipping \
      --max-evaluations 20 --robust-samples 5 --quiet --out t.json
    # Under gravity the robust objective is the grounded one, with exact gradients; tipping is not.
    expect_status 0 "$bin" search --strategy nlopt:LD_SLSQP --solver newton --objective robust \
      --robot six-strut-berkeley --robust-cvar-samples 4 --max-evaluations 40 --robust-samples 5 \
      --quiet --out g.json
    expect_status 2 "$bin" search --strategy nlopt:LD_SLSQP --solver newton --objective tipping \
      --robot six-strut-berkeley --quiet --out gt.json
    expect_err "tipping objective has exact gradients for the weightless robot only"
    python3 - <<'PY' || fail "gradient strategy on the robust or tipping objective"
import json
g = json.load(open("g.json"))
assert g["found"] and g["scenario_solves"] > 0 and g["best"]["objective_value"] >= g["best"]["score"], g["best"]
assert g["model"]["gravity"][2] < 0, g["model"]["gravity"]
r, t, c = json.load(open("r.json")), json.load(open("t.json")), json.load(open("c.json"))
q = c["problem"]
assert q["robust_form"] == "cvar" and q["robust_cvar_samples"] == 4 and q["robust_cvar_tail"] == 0.5, q
assert c["scenario_solves"] > 0 and c["best"]["objective_value"] >= c["best"]["score"], c["best"]
p = r["problem"]
assert p["objective_kind"] == "robust" and p["robust_form"] == "scenario" and p["robust_scenarios"] == 2, p
assert r["scenario_solves"] > 0 and r["best"]["objective_value"] >= r["best"]["score"], r["best"]
assert t["problem"]["objective_kind"] == "tipping" and t["best"]["objective_value"] > 0, t["best"]
v = json.load(open("v.json"))
q = v["problem"]
assert q["objective_stiffness_error"] == 0.05 and q["objective_rest_length_error"] == 0.01, q
assert q["robust_scenario_max_jump"] == 0.08 and v["strategy_options"]["vertex_starts"] is True, v
assert "climbed by" in v["message"], v["message"]
assert c["problem"]["objective_stiffness_error"] == 0 and c["strategy_options"]["vertex_starts"] is False
assert r["strategy_options"]["vertex_starts"] is True and t["strategy_options"]["vertex_starts"] is False
d = json.load(open("d.json"))
assert d["problem"]["robust_form"] == "cvar" and d["strategy_options"]["vertex_starts"] is True, d["problem"]
# Every solve's objective value is logged beside its score, the log's best is the best by it.
for run in (r, t, c):
    for g in run["generations"]:
        o = g.get("objectives", [])  # not written for an empty log
        assert len(o) == len(g["scores"]), (len(o), len(g["scores"]))
        ok = [i for i, x in enumerate(o) if x is not None]
        assert ok == [i for i, x in enumerate(g["valid"]) if x]
        if ok:
            assert g["best_sample"] == min(ok, key=lambda i: (o[i], i)), g["best_sample"]
            assert min(o[i] for i in ok) == run["best"]["objective_value"] or len(run["generations"]) > 1
PY
    expect_status 2 "$bin" search --strategy nlopt:LD_SLSQP --objective robust --robust-form linearised --quiet --out x.json
    expect_err "scenario form"
    [ ! -e x.json ] || fail "a refused search wrote a result"
    ;;
  SolveZeroForcesWritesExpandedOctahedron)
    expect_status 0 "$bin" solve --model six-strut --forces zero --out eq.json
    python3 - <<'PY' || fail "not the expanded octahedron"
import json, math
d = json.load(open("eq.json"))
assert d["converged"] is True
target = math.sqrt(6) / 4 * 0.69
assert all(abs(l - target) < 1e-5 for l in d["cable_lengths"]), d["cable_lengths"]
assert abs(d["score"] - target / (2 * math.sqrt(3))) < 1e-5, d["score"]
for key in ["model", "forces", "nodes", "distances", "iterations", "residual",
            "max_rod_length_error", "cable_tensions", "rest_lengths"]:
    assert key in d, key
assert len(d["model"]["cables"]) == 24 and len(d["model"]["rods"]) == 6
PY
    ;;
  SolveWithPaperRodConstraintConverges)
    expect_status 0 "$bin" solve --rod-constraint paper --forces zero --out eq.json
    [ "$(json eq.json 'd["max_rod_length_error"] < 0.005')" = True ] || fail "rod error too large"
    ;;
  SolveReadsForcesFileAndSearchResult)
    python3 -c "import json; json.dump({'forces': [10.0]*24}, open('f.json','w'))"
    expect_status 0 "$bin" solve --forces f.json --out eq.json
    expect_status 0 "$bin" search --generations 2 --samples 5 --seed 3 --quiet --out r.json
    expect_status 0 "$bin" solve --forces r.json --out eq2.json
    python3 - <<'PY' || fail "solve of the search's best forces does not reproduce its score"
import json
r = json.load(open("r.json")); e = json.load(open("eq2.json"))
assert abs(r["best"]["score"] - e["score"]) < 1e-9, (r["best"]["score"], e["score"])
PY
    ;;
  SearchWritesResultWithGenerations)
    expect_status 0 "$bin" search --model six-strut --strategy evolution --generations 3 --samples 10 --seed 5 --quiet --out r.json
    python3 - <<'PY' || fail "search result malformed"
import json
d = json.load(open("r.json"))
assert d["strategy"] == "evolution" and d["seed"] == 5
assert len(d["generations"]) == 3 and all(len(g["scores"]) == 10 for g in d["generations"])
assert d["evaluations"] == 30
assert len(d["best"]["forces"]) == 24 and all(0 <= f <= 45 for f in d["best"]["forces"])
assert d["best"]["score"] == min(g["min"] for g in d["generations"] if g["min"] is not None)
assert "wall_time_s" in d and "model" in d
PY
    ;;
  SearchIsIdenticalOnOneAndTwoThreads)
    expect_status 0 "$bin" search --generations 3 --samples 12 --seed 9 --threads 1 --quiet --out a.json
    expect_status 0 "$bin" search --generations 3 --samples 12 --seed 9 --threads 2 --quiet --out b.json
    python3 - <<'PY' || fail "results differ between thread counts"
import json
a = json.load(open("a.json")); b = json.load(open("b.json"))
assert a["generations"] == b["generations"]
assert a["best"]["forces"] == b["best"]["forces"] and a["best"]["nodes"] == b["best"]["nodes"]
PY
    ;;
  ReproduceWritesTableResultsAndFigures)
    expect_status 0 "$bin" reproduce --generations 3 --samples 10 --figure-generations 1,3 --quiet --out res
    grep -q "generation" out.txt || fail "no table printed"
    for f in result.json samples.csv fig2_dr_convergence.png fig5_generation_1.png fig6_generation_3.png fig9_min_score.png fig10_best_equilibrium.png; do
      [ -s "res/$f" ] || fail "missing res/$f"
    done
    [ "$(wc -l < res/samples.csv)" -eq 31 ] || fail "samples.csv should have 30 rows and a header"
    ;;
  RefusesForcesOfWrongLengthWithoutTouchingOutput)
    echo previous > eq.json
    python3 -c "import json; json.dump({'forces': [1.0]*23}, open('f.json','w'))"
    expect_status 2 "$bin" solve --forces f.json --out eq.json
    expect_err "23"; expect_err "24"
    [ "$(cat eq.json)" = previous ] || fail "previous result overwritten"
    ;;
  RefusesNonFiniteForceNamingTheCable)
    echo '{"forces": [1,1,1,1,1,1,1,1,1,1,1,1,1,1,1,1,1,1,1,1,1,1,1e999,1]}' > f.json
    expect_status 2 "$bin" solve --forces f.json --out eq.json
    [ ! -e eq.json ] || fail "wrote a result"
    ;;
  SearchRefusesAFromFileWithAMalformedNodeNamingTheKey)
    echo previous > r.json
    python3 -c "import json; json.dump({'forces': [1.0]*24, 'nodes': [[0, 0, 0]]*11 + [[0, 'x', 0]]}, open('from.json','w'))"
    expect_status 2 "$bin" search --generations 1 --samples 2 --from from.json --out r.json
    expect_err "from.json"; expect_err "key 'nodes\[11\]\[1\]'"; expect_err "must be a number"
    [ "$(cat r.json)" = previous ] || fail "previous result overwritten"
    python3 -c "import json; json.dump({'best': {'forces': [1.0]*24, 'nodes': [[0, 0, 0]]*3}}, open('from.json','w'))"
    expect_status 2 "$bin" search --generations 1 --samples 2 --from from.json --out r.json
    expect_err "key 'best.nodes' has 3 points; must be 12"
    [ "$(cat r.json)" = previous ] || fail "previous result overwritten"
    ;;
  RefusesUnknownStrategyListingValidOnes)
    echo previous > r.json
    expect_status 2 "$bin" search --strategy simulated-annealing --out r.json
    expect_err "simulated-annealing"; expect_err "evolution"
    [ "$(cat r.json)" = previous ] || fail "previous result overwritten"
    ;;
  RefusesUnknownSolver)
    expect_status 2 "$bin" solve --solver magic --out eq.json
    expect_err "magic"; expect_err "dr"
    ;;
  RefusesUnknownModelForm)
    expect_status 2 "$bin" solve --model cube --out eq.json
    expect_err "cube"; expect_err "six-strut"
    ;;
  RefusesUnknownSubcommand)
    "$bin" frobnicate > out.txt 2> err.txt && fail "accepted an unknown subcommand"
    ;;
  RefusesNegativeNumbersWhereTheyMustBePositive)
    expect_status 2 "$bin" search --samples 0 --out r.json
    expect_err "samples"
    expect_status 2 "$bin" solve --time-step -1 --out eq.json
    expect_err "time_step"
    expect_status 2 "$bin" search --force-min 50 --force-max 45 --out r.json
    expect_err "force"
    [ ! -e r.json ] && [ ! -e eq.json ] || fail "wrote a result"
    ;;
  RefusesHolesInTheStepChecksAndSeedsWithoutTouchingTheResult)
    # Each was accepted before (a NaN node height read as the default, a negative one or a
    # negative rod clearance letting a node under the ground or rods through each other pass,
    # -1 counts read as the default, --seed -1 as 2^64 - 1) or refused with CLI11's own status.
    echo '{"kept": true}' > r.json
    refuse() { local what=$1; shift; expect_status 2 "$bin" search --generations 1 --samples 2 --quiet "$@" --out r.json
               expect_err "$what"; }
    refuse "--min-node-height = nan m; must be finite and >= 0" --min-node-height nan
    refuse "--min-node-height = -0.01 m; must be finite and >= 0" --min-node-height -0.01
    refuse "min_rod_clearance = -0.001 m; must be finite and >= 0" --min-rod-clearance -0.001
    refuse "--starts = -1; must be >= 0" --strategy nlopt:LN_COBYLA --starts -1
    refuse "--pairs-per-start = -2; must be >= 0" --strategy ipopt --pairs-per-start -2
    refuse "--population = -3; must be >= 0" --strategy cmaes --population -3
    refuse "--seed: '-1' is not a whole number >= 0" --seed -1
    refuse "--end-cap-mass: 'nan' is not finite" --end-cap-mass nan
    refuse "--objective: foo not in" --objective foo
    refuse "robust_scenario_max_jump = 0 m; must be finite and > 0" --robust-max-jump 0  # was a 300-digit range
    [ "$(cat r.json)" = '{"kept": true}' ] || fail "a refused search overwrote the previous result"
    ;;
  RefusesTetrahedronModelSayingRodsShareANode)
    expect_status 2 "$bin" solve --model "$data/ntrt/Tetrahedron.yaml" --out eq.json
    expect_err "center"; expect_err "isolated"
    ;;
  RefusesMalformedYamlNamingTheLine)
    printf 'nodes:\n  a: [0, 0, 0\n  b: [1, 0, 0]\n' > bad.yaml
    expect_status 2 "$bin" solve --model bad.yaml --out eq.json
    expect_err "bad.yaml"; expect_err "line"
    ;;
  ReportsNonConvergenceInResultAndExitStatus)
    expect_status 3 "$bin" solve --forces zero --max-iterations 10 --out eq.json
    [ "$(json eq.json 'd["converged"]')" = False ] || fail "result does not say not converged"
    [ "$(json eq.json 'd["termination"]')" = max_iterations ] || fail "termination not reported"
    [ "$(json eq.json 'd["score"]')" = None ] || fail "a non-converged solve was scored"
    ;;
  ListsSolversAndStrategies)
    expect_status 0 "$bin" list
    grep -q "evolution" out.txt && grep -q "newton" out.txt || fail "list incomplete"
    ;;
  InterruptedSearchWritesBestSoFarMarkedInterrupted)
    # The interruption mechanics only: the step checks are off so that a slow (sanitized) build
    # still has a best-so-far after 2 s (with them on, nothing may have passed yet: exit 3).
    "$bin" search --generations 2000 --samples 100 --no-step-checks --quiet --out r.json > out.txt 2> err.txt &
    pid=$!
    sleep 2
    kill -INT $pid
    wait $pid
    status=$?
    [ "$status" -eq 130 ] || fail "exit status $status after SIGINT, expected 130"
    python3 - <<'PY' || fail "interrupted result malformed"
import json
d = json.load(open("r.json"))
assert d["interrupted"] is True and d["termination"] == "interrupted", d["termination"]
assert d["found"] is True and d["best"]["score"] is not None
assert 0 < d["evaluations"] < 200000
PY
    ;;
  InterruptedSearchResumedEqualsUninterruptedRun)
    # The uninterrupted reference, then the same run stopped by SIGINT and resumed. (The landing
    # check off: seed 7's best and the candidates near it collapse once they land under
    # six-strut-berkeley's masses, exit 3; this case is about resuming.)
    expect_status 0 "$bin" search --generations 60 --samples 40 --seed 7 --no-landing-check --quiet --out full.json
    "$bin" search --generations 60 --samples 40 --seed 7 --no-landing-check --quiet --out r.json > out.txt 2> err.txt &
    pid=$!
    sleep 1
    kill -INT $pid
    wait $pid
    status=$?
    if [ "$status" -eq 130 ]; then
      [ "$(json r.json 'd["interrupted"]')" = True ] || fail "not marked interrupted"
    else
      [ "$status" -eq 0 ] || fail "exit status $status after SIGINT"
    fi
    expect_status 0 "$bin" search --generations 60 --samples 40 --seed 7 --no-landing-check --quiet --resume r.json --out resumed.json
    python3 - <<'PY' || fail "resumed run differs from the uninterrupted one"
import json
a = json.load(open("full.json")); b = json.load(open("resumed.json"))
for key in ["generations", "best_score_after_evaluation", "evaluations", "failures", "invalid",
            "termination"]:
    assert a[key] == b[key], key
for key in a["best"]:
    if key != "wall_time_s":
        assert a["best"][key] == b["best"][key], key
assert b["resumed_from"] == "r.json"
PY
    ;;
  ResumeRefusesOtherSettingsWithoutTouchingOutput)
    expect_status 0 "$bin" search --generations 2 --samples 5 --seed 3 --quiet --out r.json
    echo keep > out.json
    expect_status 2 "$bin" search --generations 4 --samples 5 --seed 3 --delta-force 2 --quiet --resume r.json --out out.json
    expect_err "only --generations may change"
    expect_status 2 "$bin" search --generations 4 --samples 5 --seed 9 --quiet --resume r.json --out out.json
    expect_err "seed 3, this run 9"
    expect_status 2 "$bin" search --strategy cmaes --seed 3 --quiet --resume r.json --out out.json
    expect_err "strategy 'evolution', this run is 'cmaes'"
    expect_status 2 "$bin" search --generations 4 --samples 5 --seed 3 --quiet --resume missing.json --out out.json
    expect_err "cannot open 'missing.json'"
    [ "$(cat out.json)" = keep ] || fail "out.json was overwritten"
    ;;
  TimeLimitStopsSearchKeepingTheBestSoFar)
    # As above, step checks off: under a sanitizer no candidate may pass them within 1 s.
    expect_status 0 "$bin" search --generations 100000 --samples 100 --time-limit 1 --no-step-checks --quiet --out r.json
    python3 - <<'PY' || fail "time-limited result malformed"
import json
d = json.load(open("r.json"))
assert d["termination"] == "time_limit", d["termination"]
assert d["found"] is True and d["run_options"]["time_limit_s"] == 1
assert 0 < d["evaluations"] < 10000000
assert d["wall_time_s"] < 30, d["wall_time_s"]
PY
    expect_status 2 "$bin" search --time-limit -1 --quiet --out r2.json
    expect_err "time_limit_s"
    ;;
  SolveNewtonWarmStartRunsDrFirstAndReachesTheSameEquilibrium)
    python3 -c "import json; json.dump({'forces': [5.0 + 1.5 * i for i in range(24)]}, open('f.json','w'))"
    expect_status 0 "$bin" solve --solver newton --forces f.json --out auto.json
    expect_status 0 "$bin" solve --solver newton --forces f.json --newton-warm-start 0.5 --newton-warm-start-method dynamic_relaxation --out warm.json
    expect_status 0 "$bin" solve --solver newton --forces f.json --newton-warm-start off --out off.json
    python3 - <<'PY' || fail "--newton-warm-start did not run DR first or changed the equilibrium"
import json
a = json.load(open("auto.json")); w = json.load(open("warm.json")); o = json.load(open("off.json"))
assert a["converged"] and w["converged"] and o["converged"]
# The six-strut ball is below the automatic warm start's size: auto is off there.
assert "warm-start" not in a["message"] and "warm-start" not in o["message"], a["message"]
assert a["cable_lengths"] == o["cable_lengths"] and a["iterations"] == o["iterations"]
assert " DR warm-start steps" in w["message"], w["message"]
assert w["solver"]["options"]["warm_start_method"] == "dynamic_relaxation"
assert w["solver"]["options"]["warm_start"] == "on" and w["solver"]["options"]["warm_start_residual"] == 0.5
assert a["solver"]["options"]["warm_start"] == "auto" and o["solver"]["options"]["warm_start"] == "off"
assert max(abs(x - y) for x, y in zip(a["cable_lengths"], w["cable_lengths"])) < 1e-8
PY
    expect_status 0 "$bin" solve --solver newton --forces f.json --newton-warm-start on --out gs.json
    python3 - <<'PY' || fail "the default warm start (block_gauss_seidel) did not sweep first or changed the equilibrium"
import json
a = json.load(open("auto.json")); g = json.load(open("gs.json"))
assert g["converged"] and " block Gauss-Seidel warm-start sweeps" in g["message"], g["message"]
assert g["solver"]["options"]["warm_start_method"] == "block_gauss_seidel"
assert a["solver"]["options"]["warm_start_method"] == "block_gauss_seidel"
assert max(abs(x - y) for x, y in zip(a["cable_lengths"], g["cable_lengths"])) < 1e-8
PY
    expect_status 2 "$bin" solve --solver newton --newton-warm-start-method gauss --out x.json
    expect_err "gauss"
    expect_status 2 "$bin" solve --solver newton --newton-warm-start -1 --out x.json
    expect_err "newton-warm-start"
    [ ! -e x.json ] || fail "a refused solve wrote its result file"
    ;;
  SolveWithStiffnessMassesMatchesUniformDrInFewerIterations)
    python3 -c "import json; json.dump({'forces': [5.0 + 1.5 * i for i in range(24)]}, open('f.json','w'))"
    expect_status 0 "$bin" solve --forces f.json --tolerance 1e-8 --out uniform.json
    expect_status 0 "$bin" solve --forces f.json --tolerance 1e-8 --mass-scheme stiffness --back-step --out fast.json
    python3 - <<'PY' || fail "stiffness masses changed the equilibrium or did not save iterations"
import json
a = json.load(open("uniform.json")); b = json.load(open("fast.json"))
assert a["converged"] and b["converged"]
assert max(abs(x - y) for x, y in zip(a["cable_lengths"], b["cable_lengths"])) < 1e-6
assert abs(a["score"] - b["score"]) < 1e-6
assert 3 * b["iterations"] <= a["iterations"], (a["iterations"], b["iterations"])
assert b["solver"]["options"]["mass_scheme"] == "stiffness", b["solver"]
PY
    expect_status 2 "$bin" solve --mass-scheme heavy --out x.json
    expect_err "heavy"
    expect_status 2 "$bin" solve --mass-scheme stiffness --rod-constraint paper --out x.json
    [ ! -e x.json ] || fail "x.json written on bad input"
    ;;
  SimulateRefusesAPredictedFaceThatIsNotThreeNodeIndicesAndPlanSettingsWithoutAPlan)
    # "a" was refused as "error: stoi" and "1.5" read as node 1.
    for face in a,b,c 1.5,2,3 1x,2,3 1,2 1,2,3,4 1,2,99; do
      expect_status 2 "$bin" simulate --forces zero --predicted-face "$face" --out sim.json
      expect_err "predicted"
      grep -q "stoi" err.txt && fail "--predicted-face $face: the message does not name the rule"
    done
    [ ! -e sim.json ] || fail "wrote a result"
    # The plan's settings without a plan were ignored silently.
    for flag in "--relax-time nan" "--relax-time 1" "--replan" "--no-hold" "--max-penetration 0.01"; do
      # shellcheck disable=SC2086
      expect_status 2 "$bin" simulate --forces zero $flag --out sim.json
      expect_err "applies only with --plan"
    done
    [ ! -e sim.json ] || fail "wrote a result"
    ;;
  SimulateWithoutMassesSimulatesThePapersRobotAsVerifyDynamicsAndSaysWhichMasses)
    # The weightless six-strut without masses: six-strut-berkeley's estimated masses (1.569 kg),
    # said before the simulation, as `search --verify dynamics` does; the ground friction given
    # stays. Masses given (--rod-mass 1: the model's 1 kg rods) are simulated as given.
    expect_status 0 "$bin" simulate --model six-strut --forces zero --ramp-time 0.5 \
      --time-limit 3 --ground-friction 0.4 --out paper.json
    expect_err "simulate: the model is weightless and gives no masses: simulated as the paper's robot, six-strut-berkeley's estimated masses"
    expect_status 0 "$bin" simulate --model six-strut --forces zero --ramp-time 0.5 \
      --time-limit 3 --rod-mass 1 --out heavy.json
    expect_err "simulate: the model is weightless: simulated with the masses given (6 kg in all)"
    python3 - <<'PY' || fail "the simulated masses are not the paper's robot's or the given ones"
import json
p, h = json.load(open("paper.json")), json.load(open("heavy.json"))
assert abs(p["simulation"]["total_mass_kg"] - 1.569) < 1e-9, p["simulation"]["total_mass_kg"]
assert "six-strut-berkeley" in p["mass_note"] and "not the model's 1 kg rods" in p["mass_note"]
# End caps 0.02 kg and half of each node's two 0.04 kg actuators, at every node.
assert all(abs(m - 0.1) < 1e-12 for m in p["options"]["node_masses"]), p["options"]["node_masses"]
assert p["options"]["ground_friction"] == 0.4 and p["options"]["gravity"] == 9.81
assert p["model"]["rod_masses"] == [1.0] * 6, "the model record is the model as loaded"
assert h["simulation"]["total_mass_kg"] == 6 and h["options"]["node_masses"] == []
assert h["mass_note"].startswith("the model is weightless: simulated with the masses given (6 kg")
for d in (p, h):
    assert d["simulation"]["termination"] == "at_rest" and d["simulation"]["tipped"] is False
PY
    ;;
  SimulateTipsOverTheWeightlessScoresEdgeAndDrawsTheFigure)
    expect_status 0 "$bin" simulate --model six-strut --forces "$data/simulate/tipping_forces.json" \
      --ramp-time 0.5 --time-limit 15 --quiet --out sim.json
    python3 - <<'PY' || fail "simulation result malformed or not as predicted"
import json
d = json.load(open("sim.json"))
s, p = d["simulation"], d["weightless_prediction"]
assert s["termination"] == "at_rest" and s["valid"] is True, s["message"]
assert p["tips"] is True and s["support_face"] == p["face"]
assert s["tipped"] is True and s["tipping_edge"] == sorted(p["edge_nodes"]), (s["tipping_edge"], p)
assert 0 < s["tipping_time_s"] < s["rest_time_s"]
assert len(s["samples"]) > 10 and len(s["samples"][0]["nodes"]) == 12
assert s["max_rod_penetration_m"] < 3.5e-3
# No masses given: simulated as the paper's robot (as --verify dynamics).
assert abs(s["total_mass_kg"] - 1.569) < 1e-9 and "six-strut-berkeley" in d["mass_note"]
PY
    if /usr/bin/python3 -c "import matplotlib" 2>/dev/null; then
      /usr/bin/python3 "$data/../../scripts/simulation_figure.py" sim.json --out fig --no-gif \
        > /dev/null 2> err.txt || fail "figure script failed"
      [ -s fig.png ] || fail "no figure"
    fi
    ;;
  SearchChecksTheLandingOfEveryCandidateOnRequestAndThenFindsAStandingAnswer)
    # Evolution seed 4: its best and the candidates checked in its place are all predicted to
    # fold once they land (exit 3, flagged); with --landing-check-candidates such candidates are
    # invalid during the search, which then ends on one that lands and stands.
    expect_status 3 "$bin" search --seed 4 --quiet --out answer_only.json
    expect_status 0 "$bin" search --seed 4 --landing-check-candidates --quiet --out every.json
    python3 - <<'PY' || fail "per-candidate landing check records malformed or wrong"
import json
a, e = (json.load(open(f)) for f in ("answer_only.json", "every.json"))
assert a["problem"]["step_checks"]["landing"] is False
assert a["step_report"]["passed"] is False
assert any(f.startswith("viability:") for f in a["step_report"]["failures"]), a["step_report"]["failures"]
assert e["problem"]["step_checks"]["landing"] is True, e["problem"]["step_checks"]
assert e["step_report"]["passed"] is True and e["step_report"]["viability"]["viable"] is True
assert e["step_report"]["score"] < 0  # a step: it tips
assert e["invalid"] > a["invalid"], (e["invalid"], a["invalid"])  # the folding candidates
PY
    ;;
  SearchChecksTheWeightlessLandingUnderTheRobotsMassesUnlessTurnedOff)
    # The weightless six-strut: the answer's landing under six-strut-berkeley's masses (those
    # --verify dynamics simulates), said before the search and in the report; not per candidate.
    expect_status 0 "$bin" search --generations 1 --samples 6 --seed 2 --out on.json
    expect_err "step checks: the landing's viability on six-strut-berkeley's estimated masses"
    expect_err "viable on landing (six-strut-berkeley's estimated masses"
    expect_status 0 "$bin" search --generations 1 --samples 6 --seed 2 --no-landing-check --out off.json
    expect_err "the landing's viability is not checked: off (--no-landing-check)"
    # Another weightless model without given masses: not checked, and the report says why.
    expect_status 0 "$bin" search --model prism:3 --generations 1 --samples 4 --seed 1 --out prism.json
    expect_err "the landing's viability is not checked: the model is weightless and gives no masses"
    # Given masses are the landing's.
    expect_status 0 "$bin" search --rod-mass 0.2 --generations 1 --samples 4 --seed 1 --quiet --out light.json
    python3 - <<'PY' || fail "landing check records malformed or wrong"
import json
on, off, prism, light = (json.load(open(f)) for f in ("on.json", "off.json", "prism.json", "light.json"))
r = on["step_report"]
assert r["checks"]["viability"] is True and r["viability"]["viable"] is True, r["viability"]
assert r["viability"]["masses"].startswith("six-strut-berkeley's estimated masses"), r["viability"]
assert abs(r["viability"]["total_mass"] - 1.569) < 1e-9 and r["viability"]["gravity"] == 9.81
assert r["options"]["landing"] is True and r["options"]["landing_masses"] == r["viability"]["masses"]
assert on["problem"]["step_checks"]["landing"] is False  # the candidates: not checked
assert on["problem"]["step_checks"]["landing_note"].startswith("the answer's check only")
assert off["best"]["forces"] == on["best"]["forces"]  # the same search: the answer passed both
r = off["step_report"]
assert r["checks"]["viability"] is False and r["viability"]["note"] == "off (--no-landing-check)"
assert r["options"]["landing"] is False and r["options"]["landing_note"] == "off (--no-landing-check)"
r = prism["step_report"]
assert r["checks"]["viability"] is False and "gives no masses" in r["viability"]["note"], r
r = light["step_report"]
assert r["checks"]["viability"] is True and r["viability"]["masses"].startswith("the masses given")
assert abs(r["viability"]["total_mass"] - 1.2) < 1e-9, r["viability"]
PY
    ;;
  SearchVerifyDynamicsJudgesTheContactsByTheGivenPenetrationLimitAndRefusesBadOnes)
    # The answer of seed 2 stands as the paper's robot (its deepest contact 0.17 mm): within
    # 5 cm it passes, within 0.01 mm its contacts are not trusted (exit 3); the limit is recorded.
    expect_status 0 "$bin" search --generations 1 --samples 6 --seed 2 --no-step-checks \
      --verify dynamics --max-penetration 0.05 --quiet --out loose.json
    expect_status 3 "$bin" search --generations 1 --samples 6 --seed 2 --no-step-checks \
      --verify dynamics --max-penetration 1e-5 --quiet --out tight.json
    python3 - <<'PY' || fail "the contact limit is not the one given"
import json
a = json.load(open("loose.json"))["verification"]["dynamics"]
b = json.load(open("tight.json"))["verification"]["dynamics"]
deepest = a["simulation"]["max_ground_penetration_m"]
assert 1e-5 < deepest < 0.05 and b["simulation"]["max_ground_penetration_m"] == deepest, deepest
assert a["max_penetration_m"] == 0.05 and a["contacts_hold"] is True and a["passed"] is True, a
assert b["max_penetration_m"] == 1e-5 and b["contacts_hold"] is False and b["passed"] is False, b
assert any("more than 1e-05 m" in f for f in b["failures"]), b["failures"]
PY
    echo previous > r.json
    for value in 0 -0.001 nan inf; do
      expect_status 2 "$bin" search --generations 1 --samples 6 --verify dynamics \
        --max-penetration $value --out r.json
      expect_err "max-penetration $value m: must be finite and > 0"
    done
    expect_status 2 "$bin" search --generations 1 --samples 6 --max-penetration 0.01 --out r.json
    expect_err "max-penetration 0.01 m: applies only with --verify dynamics"
    [ "$(cat r.json)" = previous ] || fail "r.json overwritten on bad input"
    ;;
  SearchVerifyDynamicsSimulatesTheAnswerAndSaysWhichPredictionsHold)
    # Light rods (0.2 kg): the weightless answer (+5 cm) stands, as every prediction says.
    expect_status 0 "$bin" search --rod-mass 0.2 --generations 3 --samples 10 --seed 1 \
      --verify dynamics --quiet --out light.json
    python3 - <<'PY' || fail "verification of a light robot's answer malformed or wrong"
import json
d = json.load(open("light.json"))
v = d["verification"]["dynamics"]
p, s = v["prediction"], v["simulation"]
assert v["passed"] is True and v["failures"] == [], v["failures"]
assert v["simulation_valid"] is True and s["termination"] == "at_rest", s["message"]
assert v["support_face"] == d["best"]["face"]
assert abs(p["weightless_score_m"] - d["best"]["score"]) < 1e-9
assert p["weightless_tips"] is False and s["tipped"] is False and p["tipping_edge"] is None
# Gravity moves the loaded CoM towards the edge: a smaller margin, still positive.
assert 0 < p["gravity_score_m"] < p["weightless_score_m"], p
assert p["rest_nodes"] == sorted(s["rest_face_nodes"]) and s["landed_on_predicted_face"] is True
assert p["viable"] is True and v["standing_at_rest"] is True and v["viability_holds"] is True
assert v["weightless_holds"] and v["gravity_holds"] and v["landing_holds"]
# Not predicted to tip: the momentum-aware and the quasi-static landing are the support face.
assert p["momentum_landing"] is None and p["momentum_rest_nodes"] == p["rest_nodes"]
assert p["quasi_static_rest_nodes"] == p["rest_nodes"]
assert v["momentum_landing_holds"] is True and v["quasi_static_landing_holds"] is True
PY
    # 1 kg rods (given), the landing check off: a +4 cm weightless answer tips all the same, and
    # folds: exit 3, the file says why.
    expect_status 3 "$bin" search --rod-mass 1 --generations 1 --samples 6 --seed 2 --no-step-checks \
      --no-landing-check --verify dynamics --quiet --out heavy.json
    expect_err "did not pass, simulated with 6 kg"
    # The landing check on (the default): the answer's check predicts that (its landing statics
    # under the 6 kg find no standing equilibrium), a candidate that stands is offered instead,
    # and MuJoCo agrees.
    expect_status 0 "$bin" search --rod-mass 1 --generations 1 --samples 6 --seed 2 --no-step-checks \
      --verify dynamics --quiet --out heavy_checked.json
    python3 - <<'PY' || fail "the landing check did not replace the answer that folds"
import json
d, h = json.load(open("heavy_checked.json")), json.load(open("heavy.json"))
first = d["answer_selection"]["rejected"][0]
assert first["rank"] == 0 and first["score"] == h["best"]["score"], (first, h["best"]["score"])
assert first["failures"][0].startswith("viability: ") and "masses given" in first["failures"][0], first
assert d["step_report"]["passed"] is True and d["step_report"]["viability"]["viable"] is True
assert d["step_report"]["viability"]["total_mass"] == 6
assert d["verification"]["dynamics"]["passed"] is True
assert d["verification"]["dynamics"]["prediction"]["viable"] is True
# The check and the verification roll the same shape.
assert d["step_report"]["viability"]["from_gravity_shape"] == d["verification"]["dynamics"]["prediction"]["from_gravity_shape"]
PY
    # No masses given: the same answer simulated as the paper's robot (six-strut-berkeley's
    # estimated masses, 1.569 kg), said before the search: it stands, as predicted.
    expect_status 0 "$bin" search --generations 1 --samples 6 --seed 2 --no-step-checks \
      --verify dynamics --out default.json
    expect_err "verify dynamics: the model is weightless and gives no masses: simulated as the paper's robot, six-strut-berkeley's estimated masses"
    [ "$(grep -n 'gives no masses' err.txt | head -1 | cut -d: -f1)" -lt "$(grep -n 'generation 1 of 1' err.txt | head -1 | cut -d: -f1)" ] \
      || fail "the simulated masses are not said before the search"
    python3 - <<'PY' || fail "verification with the default masses malformed or wrong"
import json
d, h = json.load(open("default.json")), json.load(open("heavy.json"))
v = d["verification"]["dynamics"]
assert d["best"]["forces"] == h["best"]["forces"], "not the same answer"
assert abs(v["simulation"]["total_mass_kg"] - 1.569) < 1e-9, v["simulation"]["total_mass_kg"]
assert "six-strut-berkeley" in v["mass_note"] and "not the model's 1 kg rods" in v["mass_note"], v["mass_note"]
assert v["passed"] is True and v["failures"] == [], v["failures"]
assert v["prediction"]["weightless_tips"] is False and v["simulation"]["tipped"] is False
assert h["verification"]["dynamics"]["simulation"]["total_mass_kg"] == 6
assert h["verification"]["dynamics"]["mass_note"].startswith("the model is weightless: simulated with the masses given (6 kg")
PY
    python3 - <<'PY' || fail "verification of a heavy robot's answer malformed or wrong"
import json
d = json.load(open("heavy.json"))
v = d["verification"]["dynamics"]
assert d["best"]["score"] > 0.03 and v["prediction"]["weightless_tips"] is False
assert v["simulation_valid"] is True and v["simulation"]["tipped"] is True
assert v["passed"] is False and v["weightless_holds"] is False and len(v["failures"]) >= 1
assert any("predicts no tip" in f for f in v["failures"]), v["failures"]
p, s = v["prediction"], v["simulation"]
# The landing judged is the momentum-aware one; the quasi-static one is reported beside it.
assert p["rest_nodes"] == p["momentum_rest_nodes"]
assert v["landing_holds"] == v["momentum_landing_holds"] == (sorted(s["rest_face_nodes"]) == p["rest_nodes"])
assert v["quasi_static_landing_holds"] == (sorted(s["rest_face_nodes"]) == p["quasi_static_rest_nodes"])
if p["tipping_edge"] is not None:  # the momentum roll starts from the quasi-static landing
    m = p["momentum_landing"]
    assert m["rest_nodes"] == p["momentum_rest_nodes"] and m["faces_passed"] == len(m["touchdowns"]) - 1
    assert sorted(m["touchdowns"][0]["landing_nodes"]) == p["quasi_static_rest_nodes"]
    assert sorted(m["touchdowns"][0]["pivot_edge"]) == p["tipping_edge"]
PY
    expect_status 2 "$bin" search --generations 1 --samples 4 --verify statics --out bad.json
    [ ! -e bad.json ] || fail "bad.json written on bad input"
    ;;
  ExportMjcfWritesTendonsAndActuatorsAndRefusesOtherFormats)
    expect_status 0 "$bin" export --format mjcf --model six-strut --forces zero --quiet --out robot.xml
    [ "$(grep -c '<spatial name="cable' robot.xml)" = 24 ] || fail "not 24 cable tendons"
    [ "$(grep -c '<motor name="actuation' robot.xml)" = 24 ] || fail "not 24 actuation motors"
    grep -q '<key name="step"' robot.xml || fail "no keyframe"
    expect_status 2 "$bin" export --format urdf --model six-strut --out other.xml
    expect_err "must be mjcf"
    [ ! -e other.xml ] || fail "wrote a file for a refused format"
    ;;
  *) fail "unknown case" ;;
esac
echo "PASS [$case]"
