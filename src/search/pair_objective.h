// Shared pieces of the local (gradient and derivative-free) search strategies: the (face, edge)
// pairs of the score, the smooth per-pair sub-problems with physical validity as constraints, a
// cache so that the objective and the constraints at one point share one equilibrium solve, and
// exact gradients by the implicit function theorem (optim/implicit_gradient.h).
//
// Why pairs (NOTES.md, "Score"): the score is min over pairs p of the signed distance d_p(F), a
// non-smooth function of the forces. Minimising a minimum is minimising each d_p and keeping the
// best, and each d_p is smooth where the equilibrium is. A local optimiser therefore works on
//   minimise d_p(F)  subject to  f_min <= F <= f_max,
//                                 r_a + r_b + min_rod_clearance + margin − dist_ab(F) <= 0
//                                   (every rod pair a < b, when validity.check_rod_clearance),
//                                 min_cable_length + margin − l_c(F) <= 0,
//                                 l_c(F) − max_cable_length + margin <= 0 (actuated cables, when
//                                   the stroke is bounded),
// and the answer of the search is the best *valid* candidate among every equilibrium solved
// (RecordCandidate), whose score is the true minimum over the pairs (<= d_p).
#pragma once

#include <cstdint>
#include <deque>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "formfind/evaluation.h"
#include "formfind/structure.h"
#include "search/problem.h"
#include "search/strategy.h"

namespace tensegrity {

class EquilibriumSensitivity;

// One (closed face, edge) pair of the score: entry 3 · face + edge of Evaluation::distances.
struct FaceEdge {
  int face = 0;
  int edge = 0;
  int index() const { return 3 * face + edge; }
};

// The pairs the score considers (formfind/evaluation.h): every edge of every closed face, the
// three edges of objective.support_face, or the one objective.target_edge of it. Throws
// std::invalid_argument when the objective does not fit the structure.
std::vector<FaceEdge> ObjectivePairs(const Structure& structure, const EvaluationOptions& objective);

// Options of the multi-start local strategies (the "nlopt:<ALG>" strategies; any other local
// optimiser may use them too).
//
// The plan (how the budget of equilibrium solves is shared between starts and pairs):
//  1. A round draws random starts, uniform in the force box, from RunOptions::seed (one
//     std::mt19937_64 stream, UnitUniform per component) and solves them as one parallel batch:
//     one solve per start gives all the pairs' distances at once (the screening).
//  2. Each pair at each start gets a predicted reachable distance: gradient strategies use the
//     linear model d_p + ∇d_p · ΔF minimised over the box of half-width screening_radius × range
//     around the start (the exact gradients of all pairs cost one factorisation, no extra solve);
//     derivative-free ones use d_p itself. Each start keeps its `pairs_per_start` most promising
//     pairs, and the round's local runs are sorted by prediction, best first (ties: start, pair).
//  3. The runs are done in that order, each starting from its start's forces, until the budget is
//     spent; a run may use `max_evaluations_per_run` solves, or (0) an equal share of what is left
//     among the round's runs still to do, but at least 10 solves for a gradient algorithm and
//     5 (n + 1) for a derivative-free one (which needs n + 1 or 2n + 1 solves to build its first
//     model), as far as the budget goes. A run that converges early leaves its unused share to
//     the runs after it; with starts == 0, rounds repeat with new starts while budget remains.
// For the symmetric six-strut ball all 24 pairs are equivalent by symmetry and the regular
// icosahedron start and the force box are symmetric too, so no pair is better in itself; what
// differs is how far a given random start is from each pair's optimum, which is what the
// screening ranks. The symmetry is not exploited (it does not hold for other structures).
struct LocalSearchOptions {
  // Random starts; 0 = rounds of `starts_per_round` new starts until the budget is spent; >= 0.
  int starts = 0;
  // Starts drawn and screened together (one parallel batch) per round when starts == 0; >= 1.
  int starts_per_round = 4;
  // Local runs per start, on the pairs the screening ranks most promising; >= 1 (capped at the
  // number of pairs).
  int pairs_per_start = 2;
  // Most equilibrium solves of one local run; 0 = the share described above; >= 0.
  int max_evaluations_per_run = 0;
  // Budget when RunOptions::max_evaluations is 0, equilibrium solves; >= 1 (the paper's
  // evolution: 20 generations × 100 samples).
  int default_max_evaluations = 2000;
  // Screening: half-width of the box of the linear prediction, as a fraction of the force range
  // (f_max − f_min); in (0, 1].
  double screening_radius = 0.25;
  // A local run stops when a step changes every normalised variable u = (F − f_min) /
  // (f_max − f_min) by less than this relative amount (NLopt xtol_rel); >= 0.
  double xtol_rel = 1e-6;
  // ... or changes the objective by less than this, m (NLopt ftol_abs); >= 0.
  double ftol_abs = 1e-9;
  // Derivative-free algorithms: initial step in the normalised variables; in (0, 0.5].
  double initial_step = 0.1;
  // The constraints are imposed this much tighter than the validity test, m, so that a point on
  // the constraint boundary (with the optimiser's own small violations) still passes; >= 0.
  double constraint_margin = 1e-5;
  // Algorithms without nonlinear constraints (LN_BOBYQA) minimise the exact penalty
  // d_p + penalty_weight × Σ_i max(0, g_i) instead (g_i the constraints above, m); > 0. The
  // answer is still the best valid candidate solved.
  double penalty_weight = 10.0;
  // What the optimiser sees for a point whose equilibrium did not converge or whose gradient is
  // undefined: this value (m) for the objective and for every constraint, zero gradients; > 0
  // (far above any score: the six-strut ball's scores are within ±0.3 m).
  double failure_value = 1.0;
  // Exact gradients need an equilibrium: above this residual force (N) the solver's positions are
  // first polished by a few Newton steps (same equilibrium; not counted as a solve); > 0.
  double sensitivity_max_residual = 1e-3;

  bool IsValid(std::string* why) const;
};

// A point's values for the per-pair sub-problems.
struct SubproblemPoint {
  Eigen::VectorXd decision;  // forces, N (problem dimension)
  bool converged = false;    // the equilibrium solve converged
  bool valid = false;        // the candidate is valid (CandidateEvaluation::valid)
  double score = std::numeric_limits<double>::quiet_NaN();  // the candidate's score, m
  Eigen::VectorXd distances;    // every (face, edge) distance, m (Evaluation::distances)
  Eigen::VectorXd constraints;  // g_i, m; <= 0 is feasible (see the file comment)
  std::string message;          // why the point is not usable by an optimiser, when it is not
};

// Evaluates the per-pair sub-problems at points, one equilibrium solve per new point (the fair
// unit), recorded into a SearchResult with RecordCandidate, and caches the latest points so that
// the objective and constraints at the same forces, asked separately, share that solve. Gradients
// are computed on demand at a cached point from one factorisation (EquilibriumSensitivity), without
// a new solve. Not thread-safe: one evaluator per search; batches solve in parallel inside.
class SubproblemEvaluator {
 public:
  // `budget` (>= 0) is the most equilibrium solves this evaluator may add to `result`.
  SubproblemEvaluator(const SearchProblem& problem, const LocalSearchOptions& options,
                      SearchResult* result, int budget);
  ~SubproblemEvaluator();
  SubproblemEvaluator(const SubproblemEvaluator&) = delete;
  SubproblemEvaluator& operator=(const SubproblemEvaluator&) = delete;

  const std::vector<FaceEdge>& pairs() const { return pairs_; }
  int num_constraints() const { return static_cast<int>(constraint_names_.size()); }
  // "rods 0 and 3 clearance", "cable 5 (n1-n7) min length", for messages.
  const std::string& constraint_name(int i) const { return constraint_names_[i]; }

  // Solves remaining in the whole budget and in the current run's (SetRunLimit).
  int remaining() const;
  // Limits the solves from now on to `solves` more (>= 0), within the budget; -1 lifts it.
  void SetRunLimit(int solves);

  // The point at `decision` (N): from the cache, or by one new equilibrium solve, recorded in the
  // result and the current log. Returns nullptr, solving nothing, when that solve would exceed the
  // budget or the run limit. Throws std::invalid_argument for a decision of the wrong size or
  // non-finite; an exception of the solver propagates.
  const SubproblemPoint* Evaluate(const Eigen::VectorXd& decision);
  // Solves the points not cached as one parallel batch over `threads` threads (results in input
  // order, so identical for any thread count), as far as the budget allows; returns one pointer
  // per decision, nullptr for those beyond the budget.
  std::vector<const SubproblemPoint*> EvaluateBatch(const std::vector<Eigen::VectorXd>& decisions,
                                                    int threads);

  // Gradients at a cached, converged point (one factorisation per point, then one solve per
  // function); each false, with `point->message` explaining, when the gradient is undefined
  // (singular Hessian, equilibrium that cannot be polished).
  // d d_p / dF for pair `pair` (index into pairs()), m/N, size dimension().
  bool DistanceGradient(const SubproblemPoint& point, int pair, Eigen::VectorXd* gradient);
  // Every pair's gradient at once: dimension() × #pairs.
  bool DistanceGradients(const SubproblemPoint& point, Eigen::MatrixXd* gradients);
  // The constraints' Jacobian, #constraints × dimension(), m/N.
  bool ConstraintJacobian(const SubproblemPoint& point, Eigen::MatrixXd* jacobian);

  // The candidates solved since the last call, as one GenerationLog (the strategies log one
  // entry per screening round and per local run).
  GenerationLog TakeLog();

 private:
  struct Entry;
  Entry* Find(const Eigen::VectorXd& decision);
  void Evict(size_t keep);
  Entry* Insert(CandidateEvaluation candidate);
  const EquilibriumSensitivity* Sensitivity(Entry* entry);
  Entry* EntryOf(const SubproblemPoint& point);

  const SearchProblem& problem_;
  LocalSearchOptions options_;
  SearchResult* result_;
  int budget_end_;      // result_->evaluations may not exceed this
  int run_end_ = -1;    // nor this, when >= 0
  std::vector<FaceEdge> pairs_;
  std::vector<std::pair<int, int>> rod_pairs_;  // constraints 0 .. #rod pairs − 1
  std::vector<std::pair<int, bool>> stroke_;    // then (cable, is_max) per stroke constraint
  std::vector<double> rod_limits_;              // r_a + r_b + clearance + margin, m
  std::vector<std::string> constraint_names_;
  std::deque<std::unique_ptr<Entry>> cache_;    // latest points, newest at the back
  GenerationLog log_;
};

// Random starts in the force box: each component f_min + (f_max − f_min) · UnitUniform(rng()),
// component by component, start by start.
std::vector<Eigen::VectorXd> DrawStarts(const SearchProblem& problem, int count,
                                        std::mt19937_64* rng);

// Summary statistics (min, mean, failures, invalid, best_sample) of a log from its scores and
// flags.
void SummariseLog(GenerationLog* log);

}  // namespace tensegrity
