// The one candidate evaluator of the search strategies (evolution aside, which needs no
// gradients and evaluates whole generations through EvaluateCandidates): every strategy that
// optimises per (face, edge) sub-problem (nlopt:*, cmaes, ipopt nested and simultaneous) asks it
// for points, objective values, constraint values and exact gradients.
//
// Data flow:
//
//   strategy ──decision F──▶ CandidateEvaluator::Evaluate ──(cache hit)──▶ EvaluatedPoint
//                               │ new F, within budget / run limit
//                               ▼
//                           EvaluateCandidate (one equilibrium solve, problem.cc)
//                               │
//                               ├─▶ RecordCandidate(result): counts, best-so-far, best
//                               ├─▶ the current GenerationLog (TakeLog → SummarizeLog)
//                               └─▶ EvaluatedPoint: score, every pair's distance d_p,
//                                   the ValidityConstraints' values φ_k and sides g_s
//   strategy ──point, pair──▶ Objective(point, p), ObjectiveGradient(s) ─┐
//                             ConstraintJacobian, SideJacobian           ├─▶ one
//                                                                        │  EquilibriumSensitivity
//                                                                        ┘  per point (cached)
//
// Why pairs (docs: "Score"): the score is min over pairs p of the signed distance d_p(F), a
// non-smooth function of the forces. Minimising a minimum is minimising each d_p and keeping the
// best, and each d_p is smooth where the equilibrium is. A local optimiser therefore works on
//   minimise objective_p(F)  subject to  f_min <= F <= f_max,  lower_k <= φ_k(x*(F)) <= upper_k
// (search/validity_constraints.h), and the answer of the search is the best *valid* candidate
// among every equilibrium solved (RecordCandidate), whose score is the true minimum over pairs.
//
// Extension points: the objective of a sub-problem is the one piece `Objective` /
// `ObjectiveGradient(s)` below (the nominal d_p, the scenario-robust worst d_p or the tipping
// point, with their exact gradients), and every strategy follows. A new validity constraint is
// one more entry of BuildValidityConstraints.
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
#include "search/validity_constraints.h"

namespace tensegrity {

class EquilibriumSensitivity;
class GroundedSensitivity;
class PositionFunction;

// One (closed face, edge) pair of the score: entry 3 · face + edge of Evaluation::distances.
struct FaceEdge {
  int face = 0;
  int edge = 0;
  int index() const { return 3 * face + edge; }
};

// The pairs the score considers (formfind/evaluation.h), face-major: every edge of every closed
// face, the three edges of objective.support_face, or the one objective.target_edge of it.
// Throws std::invalid_argument when the objective does not fit the structure.
std::vector<FaceEdge> ObjectivePairs(const Structure& structure, const EvaluationOptions& objective);

// How the evaluator builds constraints and gradients.
struct CandidateEvaluatorOptions {
  // The constraints are imposed this much tighter than the validity test, m; >= 0.
  double constraint_margin = 0.0;
  // Exact gradients need an equilibrium: residual force allowed at a point, N; > 0.
  double sensitivity_max_residual = 1e-3;
  // Above that residual, polish the solver's positions by a few Newton steps (same equilibrium;
  // not counted as a solve) instead of refusing the gradient.
  bool polish_for_gradients = true;
  // Points kept besides the pinned ones (the objective and the constraints at one point are
  // asked one after the other; a few more serve line searches that step back); >= 1.
  int cache_size = 64;
};

// A point's values for the per-pair sub-problems.
struct EvaluatedPoint {
  Eigen::VectorXd decision;  // forces, N (problem dimension)
  bool converged = false;    // the equilibrium solve converged (and every value is finite)
  bool valid = false;        // the candidate is valid (CandidateEvaluation::valid)
  double score = std::numeric_limits<double>::quiet_NaN();  // the candidate's score, m
  // What the strategy minimises at this point: the objective kind's value
  // (CandidateEvaluation::objective_value) where computed, else `score`.
  double objective = std::numeric_limits<double>::quiet_NaN();
  Positions positions;          // the equilibrium, 3 × #nodes (empty when not converged)
  Eigen::VectorXd distances;    // every (face, edge) distance, m (Evaluation::distances)
  // The objective kind's per-pair values (CandidateEvaluation::objective_distances); empty for
  // the nominal objective, whose per-pair values are `distances`.
  Eigen::VectorXd objective_distances;
  Eigen::VectorXd constraint_values;  // φ_k, m (ValidityConstraints::Values)
  Eigen::VectorXd constraints;        // g_s, m; <= 0 is feasible (ValidityConstraints::Violations)
  std::string message;          // why the point is not usable by an optimiser, when it is not
};

// Evaluates points, one equilibrium solve per new point (the fair unit), recorded into a
// SearchResult with RecordCandidate and into the current log, and caches the latest points so
// that the objective and constraints at the same forces, asked separately, share that solve.
// Gradients are computed on demand at a cached point from one factorisation
// (EquilibriumSensitivity), without a new solve. Not thread-safe: one evaluator per search;
// batches solve in parallel inside.
class CandidateEvaluator {
 public:
  // `budget` (>= 0) is the most equilibrium solves this evaluator may add to `result`. Throws
  // std::invalid_argument for a negative budget or invalid options.
  CandidateEvaluator(const SearchProblem& problem, const CandidateEvaluatorOptions& options,
                     SearchResult* result, int budget);
  ~CandidateEvaluator();
  CandidateEvaluator(const CandidateEvaluator&) = delete;
  CandidateEvaluator& operator=(const CandidateEvaluator&) = delete;

  const SearchProblem& problem() const { return problem_; }
  SearchResult* result() const { return result_; }
  const std::vector<FaceEdge>& pairs() const { return pairs_; }
  const ValidityConstraints& validity_constraints() const { return constraints_; }
  // One-sided constraint rows g_s (what NLopt and the penalties see).
  int num_constraints() const { return constraints_.num_sides(); }
  // "rods 0 and 3 clearance", "cable 5 (n1-n7) min length", for messages.
  const std::string& constraint_name(int i) const { return constraints_.sides()[i].name; }

  // Solves remaining in the whole budget and in the current run's (SetRunLimit).
  int remaining() const;
  // Limits the solves from now on to `solves` more (>= 0), within the budget; -1 lifts it.
  void SetRunLimit(int solves);

  // The point at `decision` (N): from the cache, or by one new equilibrium solve, recorded in the
  // result and the current log. Returns nullptr, solving nothing, when that solve would exceed the
  // budget or the run limit. Throws std::invalid_argument for a decision of the wrong size or
  // non-finite; an exception of the solver propagates (nothing is recorded then).
  const EvaluatedPoint* Evaluate(const Eigen::VectorXd& decision);
  // Solves the points not cached as one parallel batch over `threads` threads (results in input
  // order, so identical for any thread count), as far as the budget allows; returns one pointer
  // per decision, nullptr for those beyond the budget. The batch's points stay cached until the
  // next batch.
  std::vector<const EvaluatedPoint*> EvaluateBatch(const std::vector<Eigen::VectorXd>& decisions,
                                                   int threads);
  // Keeps a cached point (and its gradients) cached until unpinned or the next batch, so that it
  // is never solved twice (a start that several sub-problems come back to).
  void SetPinned(const EvaluatedPoint& point, bool pinned);

  // ---- The objective of sub-problem `pair` (index into pairs()) -------------------------------
  // Its value at a converged point, m.
  double Objective(const EvaluatedPoint& point, int pair) const;
  // Gradients at a cached, converged point (one factorisation per point, then one solve per
  // function); each false, with `point.message` explaining, when the gradient is undefined
  // (singular Hessian, equilibrium that cannot be polished, not finite).
  // d objective_p / dF, m/N, size dimension().
  bool ObjectiveGradient(const EvaluatedPoint& point, int pair, Eigen::VectorXd* gradient);
  // Every pair's gradient at once: dimension() × #pairs.
  bool ObjectiveGradients(const EvaluatedPoint& point, Eigen::MatrixXd* gradients);

  // ---- The constraints -------------------------------------------------------------------------
  // The one-sided rows' Jacobian d g_s / dF, #sides × dimension(), m/N.
  bool ConstraintJacobian(const EvaluatedPoint& point, Eigen::MatrixXd* jacobian);
  // In one solve: d objective_p / dF (size dimension()) and the constraint functions' Jacobian
  // d φ_k / dF (#constraints × dimension()), for optimisers with two-sided rows (Ipopt).
  bool ObjectiveAndFunctionGradients(const EvaluatedPoint& point, int pair,
                                     Eigen::VectorXd* objective_gradient,
                                     Eigen::MatrixXd* function_jacobian);

  // The candidates solved since the last call, as one summarised GenerationLog (the strategies
  // log one entry per generation, screening round, local run or sub-problem).
  GenerationLog TakeLog();

 private:
  struct Entry;
  Entry* Find(const Eigen::VectorXd& decision);
  void Evict(size_t keep);
  Entry* Insert(CandidateEvaluation candidate);
  // The point's sensitivity (weightless, or grounded when the structure has gravity); false when
  // there is none (the point's message says why).
  bool Sensitivity(Entry* entry);
  Entry* EntryOf(const EvaluatedPoint& point);
  // dφ/dF (dimension() × #functions) of `functions` at the entry; false with the message set.
  bool DecisionGradients(Entry* entry, const std::vector<const PositionFunction*>& functions,
                         Eigen::MatrixXd* gradients);
  // The same at another equilibrium's sensitivity, each cable's row scaled by chain[c] (dA_c/dF_c;
  // null: 1); false with point->message set.
  bool DecisionGradientsAt(const EquilibriumSensitivity& sensitivity,
                           const std::vector<const PositionFunction*>& functions,
                           const Eigen::VectorXd* chain, EvaluatedPoint* point,
                           Eigen::MatrixXd* gradients) const;
  // Per-cable gradients (#cables × #functions) as decision gradients: each cable's row scaled by
  // chain[c] (null: 1), the actuated cables' rows; false with point->message ("no exact
  // gradient: not finite (if_not_finite)") when any entry is not finite.
  bool DecisionRows(Eigen::MatrixXd per_cable, const Eigen::VectorXd* chain,
                    const char* if_not_finite, EvaluatedPoint* point,
                    Eigen::MatrixXd* gradients) const;
  // The same with the grounded adjoint (gravity).
  bool GroundedDecisionGradientsAt(const GroundedSensitivity& sensitivity,
                                   const std::vector<const PositionFunction*>& functions,
                                   const Eigen::VectorXd* chain, EvaluatedPoint* point,
                                   Eigen::MatrixXd* gradients) const;
  // The sensitivity of `structure` at (actuation, positions), an equilibrium; null with
  // point->message naming `what` when it has no gradient.
  std::unique_ptr<EquilibriumSensitivity> SensitivityAt(const Structure& structure,
                                                        const Eigen::VectorXd& actuation,
                                                        const Positions& positions,
                                                        const std::string& what,
                                                        EvaluatedPoint* point) const;
  // The grounded one (gravity; the problem's support face and contact), likewise.
  std::unique_ptr<GroundedSensitivity> GroundedSensitivityAt(const Structure& structure,
                                                             const Eigen::VectorXd& actuation,
                                                             const Positions& positions,
                                                             const std::string& what,
                                                             EvaluatedPoint* point) const;
  // d objective_p / dF (dimension() × #pairs) of the objective kind for sub-problems `pairs`:
  // nominal, scenario-robust (the worst scenario's adjoint gradient) or tipping (the implicit
  // function theorem on the ramp); false with the point's message set.
  bool ObjectiveDecisionGradients(Entry* entry, const std::vector<int>& pairs,
                                  Eigen::MatrixXd* gradients);
  // The position functions of sub-problem `pair`'s objective.
  std::vector<std::shared_ptr<const PositionFunction>> ObjectiveFunctions(int pair) const;

  const SearchProblem& problem_;
  CandidateEvaluatorOptions options_;
  SearchResult* result_;
  int budget_end_;      // result_->evaluations may not exceed this
  int run_end_ = -1;    // nor this, when >= 0
  std::vector<FaceEdge> pairs_;
  ValidityConstraints constraints_;
  std::deque<std::unique_ptr<Entry>> cache_;    // latest points, newest at the back
  GenerationLog log_;
};

// Gradient strategies call this first: throws std::invalid_argument naming `strategy` when the
// problem's objective has no exact gradient here (the linearised robust form; any objective but
// the nominal one under gravity).
void RequireGradientObjective(const SearchProblem& problem, const std::string& strategy);

// Random starts in the force box: each component f_min + (f_max − f_min) · UnitUniform(rng()),
// component by component, start by start.
std::vector<Eigen::VectorXd> DrawStarts(const SearchProblem& problem, int count,
                                        std::mt19937_64* rng);

}  // namespace tensegrity
