// Local optimisers of NLopt 2.7 on the per-pair sub-problems (search/pair_objective.h), with
// multi-start: registry names "nlopt:LD_SLSQP", "nlopt:LD_MMA", "nlopt:LD_CCSAQ" (gradient
// based, exact gradients by the implicit function theorem), "nlopt:LN_COBYLA" and
// "nlopt:LN_BOBYQA" (derivative-free). Built only with TENSEGRITY_WITH_NLOPT (the header needs
// no NLopt; the registry says how to enable a strategy that is absent).
#pragma once

#include <string>
#include <vector>

#include "search/pair_objective.h"
#include "search/strategy.h"

namespace tensegrity {

// The supported NLopt algorithms.
enum class NloptAlgorithm {
  kSlsqp,   // LD_SLSQP: sequential quadratic programming (Kraft), gradients, constraints
  kMma,     // LD_MMA: method of moving asymptotes (Svanberg), gradients, constraints
  kCcsaq,   // LD_CCSAQ: conservative convex separable quadratic approximations, likewise
  kCobyla,  // LN_COBYLA: linear approximations (Powell), no gradients, constraints
  kBobyqa,  // LN_BOBYQA: quadratic models (Powell), no gradients, bounds only: the constraints
            // enter as the exact penalty of LocalSearchOptions::penalty_weight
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

// One NLopt algorithm, multi-started as LocalSearchOptions describes.
//
// Each point NLopt asks for is clamped to the force box, solved (one equilibrium solve: the unit
// of RunOptions::max_evaluations; objective and constraints at the same point share it) and
// recorded, so the answer is the best valid candidate of all. NLopt works in the normalised
// variables u = (F − f_min) / (f_max − f_min) in [0, 1]. A point whose equilibrium did not
// converge, or has no exact gradient, is shown to NLopt as LocalSearchOptions::failure_value with
// zero gradient, and counted in the message. No exception crosses NLopt's C callbacks: one thrown
// inside (an equilibrium solver's error) is caught, NLopt is force-stopped, and the exception is
// rethrown from Run() after NLopt returns. NLopt's own failures (roundoff-limited, a failed
// sub-problem) end that local run and are counted in the message. Deterministic: the starts come
// from RunOptions::seed, the screening batch is solved in parallel in a fixed order, and the
// local runs are sequential, so the result is bit-identical for any RunOptions::threads.
class NloptStrategy : public Strategy {
 public:
  explicit NloptStrategy(NloptAlgorithm algorithm, LocalSearchOptions options = {});

  // "nlopt:LD_SLSQP", ...
  std::string Name() const override;
  bool IsValid(std::string* why) const override { return options_.IsValid(why); }
  NloptAlgorithm algorithm() const { return algorithm_; }
  const LocalSearchOptions& options() const { return options_; }

 protected:
  void DoRun(const SearchProblem& problem, const RunOptions& options,
             SearchResult* result) const override;

 private:
  NloptAlgorithm algorithm_;
  LocalSearchOptions options_;
};

}  // namespace tensegrity
