// The paper's multi-step Monte Carlo evolution (Sects. 3 and 4): generation 1 samples every
// actuation force uniformly in [f_min, f_max]; generation j samples uniformly in the box
// [centre − δF, centre + δF] around the best force vector of generation j − 1, clipped to the
// actuator range; every sample is relaxed (an equilibrium solve from the structure's start) and
// scored.
#pragma once

#include <cstdint>
#include <string>

#include "search/strategy.h"

namespace tensegrity {

// Which force vector generation j samples around.
enum class EvolutionCenter {
  // The best valid sample of generation j − 1 (the paper, Sect. 4). If generation j − 1 had no
  // valid sample, the previous centre is kept; before any valid sample, the whole range is sampled.
  kPreviousGenerationBest,
  // The best valid sample so far (elitism). The centre itself is re-solved as the generation's
  // first sample, so a generation's minimum never rises above the best so far.
  kBestSoFar,
};
// "previous_generation_best", "best_so_far".
const char* ToString(EvolutionCenter center);
// Inverse of ToString; throws std::invalid_argument naming the valid values.
EvolutionCenter EvolutionCenterFromString(const std::string& name);

struct MonteCarloEvolutionOptions {
  // Number of generations, >= 1 (Sect. 5: 20).
  int generations = 20;
  // Samples (equilibrium solves) per generation, >= 1 (Sect. 5: 100).
  int samples = 100;
  // Half-width δF of the sampling box around the centre, N, the same for every component,
  // finite and >= 0 (Table 1: δF = [5, ..., 5]).
  double delta_force = 5.0;
  // Sampling centre of generations 2, 3, ... (the paper: the previous generation's best).
  EvolutionCenter center = EvolutionCenter::kPreviousGenerationBest;
  bool IsValid(std::string* why) const;
};

// Uniform double in [0, 1) from one 64-bit draw: (x >> 11) · 2^-53. Exact and identical with every
// standard library (std::uniform_real_distribution is not).
double UnitUniform(std::uint64_t bits);

// The paper's Monte Carlo evolution; registry name "evolution".
//
// Determinism: every random number is drawn on the calling thread from std::mt19937_64 seeded
// with RunOptions::seed, sample by sample and component by component, before a generation is
// evaluated; the result (best forces, every score of every generation) is bit-identical for any
// RunOptions::threads. With RunOptions::max_evaluations > 0 the run stops after that many solves
// (the last generation is then partial) and terminates kBudgetExhausted if that cut it short.
// Samples that did not converge or are physically invalid are logged (GenerationLog::failures,
// ::invalid, NaN scores for the non-converged) and never become a centre or the result.
class MonteCarloEvolution : public Strategy {
 public:
  // Throws std::invalid_argument for options that fail IsValid (naming the field).
  explicit MonteCarloEvolution(MonteCarloEvolutionOptions options = {});

  std::string Name() const override { return "evolution"; }
  // Resuming (RunOptions::resume): the recorded generations (their scores and validity; every
  // one complete, of `samples` samples) are replayed — the same random draws give the same
  // samples, which are not solved again — and the run continues after the last of them up to
  // `generations` (which may exceed the previous run's). The best recorded sample is solved
  // again and must score bit-identically, else std::invalid_argument (other settings). The
  // result equals that of a run never stopped, bit for bit.
  bool CanResume() const override { return true; }
  bool IsValid(std::string* why) const override { return options_.IsValid(why); }
  const MonteCarloEvolutionOptions& options() const { return options_; }

 protected:
  void DoRun(const SearchProblem& problem, const RunOptions& options,
             SearchResult* result) const override;

 private:
  MonteCarloEvolutionOptions options_;
};

}  // namespace tensegrity
