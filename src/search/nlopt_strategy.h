// Local optimisers of NLopt 2.7 on the per-pair sub-problems (search/candidate_evaluator.h), with
// multi-start: registry names "nlopt:LD_SLSQP", "nlopt:LD_MMA", "nlopt:LD_CCSAQ" (gradient
// based, exact gradients by the implicit function theorem), "nlopt:LN_COBYLA" and
// "nlopt:LN_BOBYQA" (derivative-free). Built only with TENSEGRITY_WITH_NLOPT (the header needs
// no NLopt; the registry says how to enable a strategy that is absent).
#pragma once

#include <string>
#include <vector>

#include <Eigen/Core>

#include "search/candidate_evaluator.h"
#include "search/strategy.h"

namespace tensegrity {

// The supported NLopt algorithms.
// Options of the multi-start local strategies "nlopt:<ALG>".
//
// The plan (how the budget of equilibrium solves is shared between starts and pairs):
//  1. A round draws random starts, uniform in the force box, from RunOptions::seed (one
//     std::mt19937_64 stream, UnitUniform per component) and solves them as one parallel batch:
//     one solve per start gives all the pairs' distances at once (the screening). With
//     vertex_starts the starts are vertices of the box, each climbed by single flips first.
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
struct NloptStrategyOptions {
  // Random starts; 0 = rounds of `starts_per_round` new starts until the budget is spent; >= 0.
  int starts = 0;
  // Given starts (forces, N, one per decision variable, inside the force box: a previous answer,
  // a symmetric image of one, a pattern from an offline search): the first round is these,
  // followed by random draws up to the round's size (`starts` or `starts_per_round`, at least
  // these), screened and run as any other round's. Empty: random starts only (the default).
  std::vector<Eigen::VectorXd> initial_starts;
  // Random starts at the vertices of the force box (each force f_min or f_max, probability 1/2,
  // from the same stream), each climbed before its local runs: every single-cable flip of the
  // vertex (to the other end of the range) is solved as one parallel batch and the best one taken
  // while it lowers the vertex's rank (a valid point's objective; a converged invalid one's score
  // + failure_value, so any valid vertex ranks first; a failed one last), at most
  // `max_climb_steps` flips. For objectives whose optima are bang-bang (the robust ones: most
  // forces at a bound), the climb reaches basins that local runs from interior starts miss.
  // Given starts (initial_starts) are not climbed. False: uniform starts in the box (default).
  bool vertex_starts = false;
  // The most flips of one climb (each one batch of dimension() solves); >= 0.
  int max_climb_steps = 12;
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

enum class NloptAlgorithm {
  kSlsqp,   // LD_SLSQP: sequential quadratic programming (Kraft), gradients, constraints
  kMma,     // LD_MMA: method of moving asymptotes (Svanberg), gradients, constraints
  kCcsaq,   // LD_CCSAQ: conservative convex separable quadratic approximations, likewise
  kCobyla,  // LN_COBYLA: linear approximations (Powell), no gradients, constraints
  kBobyqa,  // LN_BOBYQA: quadratic models (Powell), no gradients, bounds only: the constraints
            // enter as the exact penalty of NloptStrategyOptions::penalty_weight
};
// NLopt's names: "LD_SLSQP", "LD_MMA", "LD_CCSAQ", "LN_COBYLA", "LN_BOBYQA".
const char* ToString(NloptAlgorithm algorithm);
// Inverse of ToString; throws std::invalid_argument naming the supported algorithms.
NloptAlgorithm NloptAlgorithmFromString(const std::string& name);
// Every supported algorithm's name, in enum order.
std::vector<std::string> NloptAlgorithmNames();
// Whether the algorithm uses gradients (LD_*) and whether it takes nonlinear constraints.
bool UsesGradients(NloptAlgorithm algorithm);
bool TakesConstraints(NloptAlgorithm algorithm);

// One NLopt algorithm, multi-started as NloptStrategyOptions describes.
//
// Each point NLopt asks for is clamped to the force box, solved (one equilibrium solve: the unit
// of RunOptions::max_evaluations; objective and constraints at the same point share it) and
// recorded, so the answer is the best valid candidate of all. NLopt works in the normalised
// variables u = (F − f_min) / (f_max − f_min) in [0, 1]. A point whose equilibrium did not
// converge, or has no exact gradient, is shown to NLopt as NloptStrategyOptions::failure_value with
// zero gradient, and counted in the message. No exception crosses NLopt's C callbacks: one thrown
// inside (an equilibrium solver's error) is caught, NLopt is force-stopped, and the exception is
// rethrown from Run() after NLopt returns. NLopt's own failures (roundoff-limited, a failed
// sub-problem) end that local run and are counted in the message. Deterministic: the starts come
// from RunOptions::seed, the screening batch is solved in parallel in a fixed order, and the
// local runs are sequential, so the result is bit-identical for any RunOptions::threads.
class NloptStrategy : public Strategy {
 public:
  // Throws std::invalid_argument for an algorithm outside the enum or options that fail IsValid.
  explicit NloptStrategy(NloptAlgorithm algorithm, NloptStrategyOptions options = {});

  // "nlopt:LD_SLSQP", ...
  std::string Name() const override;
  bool IsValid(std::string* why) const override { return options_.IsValid(why); }
  NloptAlgorithm algorithm() const { return algorithm_; }
  const NloptStrategyOptions& options() const { return options_; }

 protected:
  void DoRun(const SearchProblem& problem, const RunOptions& options,
             SearchResult* result) const override;

 private:
  NloptAlgorithm algorithm_;
  NloptStrategyOptions options_;
};

}  // namespace tensegrity
