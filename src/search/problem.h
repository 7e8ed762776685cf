// The force-search problem every strategy solves: which actuation forces (within the actuator
// range) give an equilibrium whose score is lowest, with the shape physically valid.
#pragma once

#include <atomic>
#include <chrono>
#include <cmath>
#include <functional>
#include <cstdint>
#include <limits>
#include <memory>
#include <stdexcept>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "formfind/equilibrium.h"
#include "formfind/evaluation.h"
#include "formfind/structure.h"
#include "step/step_check.h"

namespace tensegrity {

struct GroundedStaticsOptions;


// Physical validity of a shape offered as a step (docs/architecture.md, "When a shape is a step").
struct ValidityOptions {
  // Minimum rod surface-to-surface clearance, m: rods must not come closer than axis distance
  // 2 × rod radius plus this. Rod radii come from the structure (default 6.35 mm).
  double min_rod_clearance = 0.0;
  // Whether to check rod clearance at all (false reproduces the paper, which has no contact).
  bool check_rod_clearance = true;
  // Optional cable-length stroke of the actuators, m: NaN means unbounded.
  double min_cable_length = std::numeric_limits<double>::quiet_NaN();
  double max_cable_length = std::numeric_limits<double>::quiet_NaN();
};

// What the search minimises (docs: "Optimise what a robot needs"); lower is better for each.
enum class ObjectiveKind {
  // The nominal score: min over the pairs of the signed distance d_p(F), m (the paper's).
  kNominal,
  // The linearised worst case over the actuator-error box [−D, D] per cable (forces clipped at
  // force_min): min over pairs p of d_p(F) + Σ_c max over δ_c of (∂d_p/∂F_c) δ_c, m, from the
  // exact adjoint gradients at the candidate (the first-order robust bound of step/step_check.h
  // restricted to actuator error), or the scenario worst case (RobustForm): gradient strategies
  // need the scenario form.
  kRobust,
  // The tipping fraction λ* of the ramp from the state before the step (StepReport::
  // tipping_fraction; needs a step checker with reachability): lower tips earlier. A candidate
  // that never tips scores 1 + max(score, 0). Its exact gradient is the implicit function
  // theorem's dλ*/dF_c = −λ* ∂d/∂A_c / (∂d/∂A · (F − F_start)), d the crossing pair's distance and
  // A the ramp's actuation at λ* (none for a crossing by a snap).
  kTipping,
};
// "nominal", "robust", "tipping".
const char* ToString(ObjectiveKind kind);

// How ObjectiveKind::kRobust forms the worst case over the actuator-error box [−D, D] per cable
// (perturbed forces clipped at force_min).
enum class RobustForm {
  // The linearised worst case: d_p(F) + Σ_c max over δ_c of (∂d_p/∂F_c) δ_c, from the exact
  // adjoint gradients at the candidate (no extra solve). Its gradient needs the second-order
  // adjoint (not implemented): derivative-free strategies only.
  kLinearised,
  // The scenario worst case: max over k = 0..K of d_p(F + δ_k), δ_0 = 0 and δ_1..δ_K fixed
  // corners of the box (random signs, antithetic pairs δ_2j = −δ_2j−1, from the scenario seed),
  // each equilibrium solved by Newton from the candidate's. Exact gradient where one scenario is
  // the worst: the adjoint gradient of d_p at that scenario's equilibrium (zero for a force held
  // at force_min by the clipping). A scenario that is unstable, far from the candidate's shape or
  // brings rods together makes the candidate invalid (robust_scenario_max_jump). Every strategy,
  // gradient ones included.
  kScenario,
  // The sample-average tail: CVaR at level 1 − α of the distance over N fixed samples of the
  // box (uniform δ_s in [−D, D] per cable, common random numbers from the scenario seed:
  // RobustSamplePerturbation), each equilibrium solved by Newton from the candidate's with the
  // scenario form's validity requirements (stable, within robust_scenario_max_jump, rods clear):
  // for pair p the mean of the m = ceil(α N) largest d_p(F + δ_s), s = 1..N (the nominal forces
  // are not a sample). A smooth-ish surrogate of the sampled check's 95th percentile (α = 0.05)
  // that, unlike the box corners, sees the errors a robot meets. Exact gradient where the tail
  // set is unique: the mean of the adjoint gradients at the m tail samples. Every strategy.
  // With SearchProblem::objective_stiffness_error / objective_rest_length_error, each sample (and
  // each kScenario corner) also scales every cable's stiffness and rest length
  // (RobustFormStructureError) and is solved, scored and differentiated on that structure: the
  // sampled check's error box.
  kCvar,
};
// "linearised", "scenario", "cvar".
const char* ToString(RobustForm form);
// The inverse of ToString; throws std::invalid_argument naming the value and the choices.
RobustForm RobustFormFromString(const std::string& name);

// The perturbation δ_k (one per cable, N; values ±actuator_error) of scenario k >= 1 of
// RobustForm::kScenario: depends only on (seed, k, #cables). Throws std::invalid_argument for
// k < 1 or a negative cable count.
Eigen::VectorXd RobustScenarioPerturbation(int num_cables, double actuator_error,
                                           std::uint64_t seed, int k);
// The perturbation δ_s (one per cable, N; uniform in [−actuator_error, actuator_error)) of sample
// s >= 1 of RobustForm::kCvar: depends only on (seed, s, #cables), drawn from a stream of its own
// (not the step check's samples). Throws std::invalid_argument for s < 1 or a negative cable count.
Eigen::VectorXd RobustSamplePerturbation(int num_cables, double actuator_error,
                                         std::uint64_t seed, int s);
struct SearchProblem;
// The relative stiffness and rest-length errors (ε_c, η_c; the cable's k_c (1 + ε_c) and
// l0_c (1 + η_c), as the sampled check's RobustnessOptions) of scenario k >= 1 of the problem's
// robust form: kScenario: a corner (±stiffness_error, ±rest_length_error per cable, random signs,
// antithetic pairs as the force corners'); kCvar: uniform in [−error, error) per cable. Both from
// streams of their own (seeded by robust_scenario_seed), so the force perturbations are the same
// with and without them. Zero vectors when both errors are 0.
struct RobustStructureError {
  Eigen::VectorXd stiffness;  // ε_c, relative, one per cable
  Eigen::VectorXd rest;       // η_c, relative, one per cable
  bool Zero() const { return stiffness.isZero(0) && rest.isZero(0); }
};
RobustStructureError RobustFormStructureError(const SearchProblem& problem, int num_cables, int k);
// The structure with scenario k's stiffness and rest-length errors applied (the problem's own
// when the problem has none). Throws as RobustFormStructureError.
Structure RobustFormStructure(const SearchProblem& problem, int k);
// The unclipped perturbation of scenario k >= 1 of the problem's robust form (kScenario: a box
// corner; kCvar: a sample); the scenario's actuation is (actuation + δ_k) clipped at force_min.
// Throws std::invalid_argument for k < 1 or the linearised form (it has no scenarios).
struct CandidateEvaluation;
Eigen::VectorXd RobustFormPerturbation(const SearchProblem& problem, int num_cables, int k);
// The inverse of ToString; throws std::invalid_argument naming the value and the choices.
ObjectiveKind ObjectiveKindFromString(const std::string& name);

struct SearchProblem {
  std::shared_ptr<const Structure> structure;
  // The equilibrium solver used for every candidate.
  std::shared_ptr<const EquilibriumSolver> solver;
  // Cables the search controls, in order; the others get `fixed_force`. Empty means all cables.
  std::vector<int> actuated_cables;
  double fixed_force = 0.0;  // N, actuation of cables not in actuated_cables
  double force_min = 0.0;    // f_min, N (Table 1)
  double force_max = 45.0;   // f_max, N (Table 1)
  EvaluationOptions objective;  // all 24 (face, edge) pairs, or one support face / edge
  ValidityOptions validity;
  // The executable-step checks (step/step_check.h: standing, reachability along the ramp,
  // robustness bound) run on every candidate that is otherwise valid; one that fails is invalid
  // with the checks' reasons and never becomes the answer. Null: no step checks (the paper's
  // setting). Its structure and objective must be the problem's.
  std::shared_ptr<const StepChecker> step_checker;
  // What the strategies minimise (the candidate's selectable score and the per-pair objective).
  ObjectiveKind objective_kind = ObjectiveKind::kNominal;
  // kRobust: the actuator error D per cable, N; finite, >= 0 (0: the robust value is the nominal).
  double objective_actuator_error = 0.0;
  // kRobust: relative stiffness and rest-length errors per cable (box ±s, ±r: k_c (1 + ε_c),
  // l0_c (1 + η_c), the sampled check's RobustnessOptions), in [0, 1); 0: actuator error only.
  // Linearised form: their first-order force equivalents k_c (l_c − l0_c)₊ ε_c and −k_c l0_c η_c
  // on taut cables; scenario form: the corners' (RobustFormStructureError); cvar: the samples'.
  double objective_stiffness_error = 0.0;
  double objective_rest_length_error = 0.0;
  // kRobust: how the worst case is formed (linearised: derivative-free strategies only).
  RobustForm robust_form = RobustForm::kLinearised;
  // kRobust, kScenario: corners of the box besides the nominal forces, K in [1, 64]; each one
  // more equilibrium solve per valid candidate (CandidateEvaluation::scenario_solves).
  int robust_scenarios = 8;
  // kRobust, kScenario and kCvar: the seed of the corners (RobustScenarioPerturbation) or of the
  // samples (RobustSamplePerturbation).
  std::uint64_t robust_scenario_seed = 1;
  // kRobust, kCvar: fixed samples N of the box, in [1, 1024]; each one more equilibrium solve
  // per valid candidate (CandidateEvaluation::scenario_solves).
  int robust_cvar_samples = 64;
  // kRobust, kCvar: the tail fraction α in (0, 1] whose mean is the objective (the m = ceil(α N)
  // worst samples; 0.05: CVaR at 95 %, the surrogate of the 95th percentile).
  double robust_cvar_tail = 0.05;
  // kRobust, kScenario and kCvar: a scenario whose equilibrium is unstable, has rods too close
  // (validity), or lies further than this from the candidate's shape (largest node distance after
  // alignment, m; > 0) makes the candidate invalid: the error box holds a fold or a snap.
  double robust_scenario_max_jump = 0.05;
  // kRobust, kScenario and kCvar: measure that distance from the first-order prediction of the
  // scenario's shape, x + J (δF + δT) (J the adjoint position Jacobian at the candidate, δT the
  // stiffness and rest-length errors' force equivalents on taut cables) instead of from the
  // candidate's shape: a soft step that a small error moves far but smoothly stays near its
  // prediction, another branch does not. False: from the candidate's shape (the default).
  bool robust_jump_first_order = false;
  // When set, called with every candidate EvaluateCandidate returns (valid or not; after every
  // check), e.g. to count which check rejects how many candidates. A batch calls it from several
  // threads at once: it must be thread-safe. It must not change the search.
  std::function<void(const CandidateEvaluation&)> candidate_observer;
  // When set and true, the next candidate evaluation throws SearchInterrupted, which
  // Strategy::Run turns into SearchTermination::kInterrupted with the best so far kept (set by
  // the CLI's SIGINT/SIGTERM handler). Not owned.
  const std::atomic<bool>* interrupt = nullptr;
  // Wall-clock deadline of the search (Strategy::Run sets it from RunOptions::time_limit_s):
  // once passed, the next candidate evaluation throws SearchTimeLimitReached, and a candidate's
  // solve is itself limited to the time left. time_point::max() means none.
  std::chrono::steady_clock::time_point deadline = std::chrono::steady_clock::time_point::max();

  // Number of decision variables: actuated cables.
  int dimension() const;
  // Checks the problem; false with a message naming the field, value and rule.
  bool IsValid(std::string* why) const;
  // Expands the decision vector (dimension()) to one actuation force per cable.
  Eigen::VectorXd FullActuation(const Eigen::VectorXd& decision) const;
};

// Thrown by EvaluateCandidate when SearchProblem::interrupt is set; Strategy::Run catches it.
class SearchInterrupted : public std::runtime_error {
 public:
  SearchInterrupted() : std::runtime_error("search interrupted") {}

 protected:
  explicit SearchInterrupted(const char* what) : std::runtime_error(what) {}
};

// Thrown by EvaluateCandidate once SearchProblem::deadline has passed (or when a candidate's
// solve hit it); Strategy::Run turns it into SearchTermination::kTimeLimit, best so far kept.
class SearchTimeLimitReached : public SearchInterrupted {
 public:
  SearchTimeLimitReached() : SearchInterrupted("search time limit reached") {}
};

// True when `problem` has a deadline and it has passed.
bool DeadlinePassed(const SearchProblem& problem);

// With gravity (the structure's mass model): the grounded statics the problem's candidates are
// solved with, its solver's options (support nodes, contact) when that is a grounded solver, else
// the support face's nodes with sliding contact. The robust objective's scenarios and first-order
// bound, and the gradients, use the same (optim/grounded_statics.h).
GroundedStaticsOptions GroundedOptionsOf(const SearchProblem& problem);

// The outcome of evaluating one candidate force vector.
struct CandidateEvaluation {
  Eigen::VectorXd forces;       // decision vector, N (dimension())
  EquilibriumResult equilibrium;
  Evaluation evaluation;        // NaN score when the solve did not converge
  RodClearance clearance;
  bool converged = false;
  bool valid = false;           // converged, within bounds and physically valid
  std::string invalid_reason;   // empty when valid
  // The step checks' report when SearchProblem::step_checker ran on this candidate.
  std::optional<StepReport> step;
  // The objective kind's value (SearchProblem::objective_kind), m for kRobust, λ for kTipping;
  // NaN for kNominal (the score is the objective) or when not computed.
  double objective_value = std::numeric_limits<double>::quiet_NaN();
  // kRobust: every (face, edge) pair's linearised worst distance, m, indexed as
  // evaluation.distances (+infinity for pairs outside the objective); kTipping: objective_value
  // for every pair. Empty for kNominal.
  Eigen::VectorXd objective_distances;
  // kRobust, kScenario: each scenario's actuation (one force per cable, N) and equilibrium
  // (3 × #nodes), scenario 0 the nominal; for every pair (indexed as objective_distances) the
  // scenario whose distance is its objective value (-1 outside the objective); and the equilibrium
  // solves they took (not counted in SearchResult::evaluations). Empty / 0 otherwise.
  std::vector<Eigen::VectorXd> scenario_actuations;
  std::vector<Positions> scenario_positions;
  Eigen::VectorXi objective_scenarios;
  // kRobust, kCvar: for every pair (rows indexed as objective_distances) the m tail samples
  // whose mean is its objective value, worst first (-1 outside the objective). Empty otherwise.
  Eigen::MatrixXi objective_tail_scenarios;
  int scenario_solves = 0;
  // The score a strategy may select: when valid, evaluation.score (kNominal) or objective_value;
  // else +infinity.
  double selectable_score() const {
    if (!valid) return std::numeric_limits<double>::infinity();
    return std::isnan(objective_value) ? evaluation.score : objective_value;
  }
};

// Solves the equilibrium for `decision` and scores it. Never throws for non-convergence or
// invalid shapes (they are flagged); throws std::invalid_argument for a decision vector of the
// wrong size or with non-finite entries, SearchInterrupted when problem.interrupt is set, and
// SearchTimeLimitReached when problem.deadline has passed (before or during the solve).
CandidateEvaluation EvaluateCandidate(const SearchProblem& problem, const Eigen::VectorXd& decision);

}  // namespace tensegrity
