// CMA-ES (covariance matrix adaptation evolution strategy, Hansen's (μ/μ_w, λ) form as in
// "The CMA Evolution Strategy: A Tutorial", arXiv:1604.00772, with its default parameters) on
// the score itself; registry name "cmaes".
//
// This is the toolkit's own implementation rather than pagmo2's cmaes: pagmo 2.18's cmaes
// evaluates its samples one by one through pagmo::problem::fitness (it has no batch evaluator),
// so it could not solve a generation's equilibria in parallel; here each generation is one
// EvaluateCandidates batch, the budget is exact to the solve, and every generation is logged.
#pragma once

#include <string>

#include "search/strategy.h"

namespace tensegrity {

struct CmaesStrategyOptions {
  // Samples per generation λ; 0 = Hansen's default 4 + ⌊3 ln n⌋ (13 for 24 cables); 0 or >= 2.
  int population = 0;
  // Initial step size σ0 as a fraction of the force range (f_max − f_min); in (0, 1].
  double sigma0 = 0.3;
  // Generations before stopping; 0 = until the budget is spent; >= 0.
  int max_generations = 0;
  // Budget when RunOptions::max_evaluations is 0, equilibrium solves; >= 1 (the paper's
  // evolution: 20 generations × 100 samples).
  int default_max_evaluations = 2000;
  // Fitness = score + penalty_weight × Σ max(0, g_i), g_i the rod-clearance and stroke
  // violations in m (search/validity_constraints.h, without margin); > 0. The answer is the best valid
  // candidate solved, never a penalised one.
  double penalty_weight = 100.0;
  // A sample outside the force box is solved at its projection onto the box, and its fitness
  // gets bounds_penalty × |u − clamp(u)|², u the forces normalised to [0, 1] (m); >= 0.
  double bounds_penalty = 1.0;
  // Fitness of a sample whose equilibrium did not converge, or that is invalid for a reason the
  // penalties do not measure (it failed a step check), m; > 0 (above any score).
  double failure_value = 1.0;
  // Restart from a new random mean (same λ) when σ × the largest standard deviation, in
  // normalised units, falls below this, when the covariance's condition number exceeds 1e14, or
  // when the best fitness has not improved for 10 + ⌈30 n / λ⌉ generations; > 0.
  double tol_x = 1e-7;
  // Whether to restart at all (false: stop at the first of those tests).
  bool restarts = true;

  bool IsValid(std::string* why) const;
};

// CMA-ES in the normalised forces u = (F − f_min) / (f_max − f_min), starting from a mean drawn
// uniformly in the box. Determinism: every random number (the means, Box–Muller normals from
// std::mt19937_64 through UnitUniform) is drawn on the calling thread from RunOptions::seed; a
// generation is solved as one EvaluateCandidates batch, so the result is bit-identical for any
// RunOptions::threads. With the budget spent inside a generation, that generation is solved only
// in part (the solves count, and may be the answer) and the run ends kBudgetExhausted.
class CmaesStrategy : public Strategy {
 public:
  // Throws std::invalid_argument for options that fail IsValid (naming the field).
  explicit CmaesStrategy(CmaesStrategyOptions options = {});

  std::string Name() const override { return "cmaes"; }
  bool IsValid(std::string* why) const override { return options_.IsValid(why); }
  const CmaesStrategyOptions& options() const { return options_; }

 protected:
  void DoRun(const SearchProblem& problem, const RunOptions& options,
             SearchResult* result) const override;

 private:
  CmaesStrategyOptions options_;
};

}  // namespace tensegrity
