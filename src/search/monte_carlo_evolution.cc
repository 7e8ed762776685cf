#include "search/monte_carlo_evolution.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <limits>
#include <random>
#include <sstream>
#include <stdexcept>
#include <utility>
#include <vector>

namespace tensegrity {

const char* ToString(EvolutionCenter center) {
  switch (center) {
    case EvolutionCenter::kPreviousGenerationBest: return "previous_generation_best";
    case EvolutionCenter::kBestSoFar: return "best_so_far";
  }
  return "unknown";
}

EvolutionCenter EvolutionCenterFromString(const std::string& name) {
  for (auto c : {EvolutionCenter::kPreviousGenerationBest, EvolutionCenter::kBestSoFar}) {
    if (name == ToString(c)) return c;
  }
  throw std::invalid_argument("evolution centre '" + name +
                              "': unknown; must be previous_generation_best or best_so_far");
}

bool MonteCarloEvolutionOptions::IsValid(std::string* why) const {
  auto fail = [why](const std::string& message) {
    if (why != nullptr) *why = message;
    return false;
  };
  if (generations < 1) {
    return fail("generations = " + std::to_string(generations) + "; must be >= 1");
  }
  if (samples < 1) {
    return fail("samples = " + std::to_string(samples) + "; must be >= 1");
  }
  if (!std::isfinite(delta_force) || delta_force < 0) {
    std::ostringstream os;
    os << "delta_force = " << delta_force << " N; must be finite and >= 0";
    return fail(os.str());
  }
  if (center != EvolutionCenter::kPreviousGenerationBest &&
      center != EvolutionCenter::kBestSoFar) {
    return fail("center = " + std::to_string(static_cast<int>(center)) +
                "; must be previous_generation_best or best_so_far");
  }
  return true;
}

double UnitUniform(std::uint64_t bits) {
  return static_cast<double>(bits >> 11) * 0x1.0p-53;
}

MonteCarloEvolution::MonteCarloEvolution(MonteCarloEvolutionOptions options)
    : options_(std::move(options)) {}

void MonteCarloEvolution::DoRun(const SearchProblem& problem, const RunOptions& options,
                                SearchResult* result) const {
  const auto t0 = std::chrono::steady_clock::now();
  const int dimension = problem.dimension();
  const double f_min = problem.force_min;
  const double f_max = problem.force_max;
  const double delta = options_.delta_force;
  const bool elitism = options_.center == EvolutionCenter::kBestSoFar;
  const std::int64_t budget = options.max_evaluations > 0
                                  ? static_cast<std::int64_t>(options.max_evaluations)
                                  : std::numeric_limits<std::int64_t>::max();

  std::mt19937_64 rng(options.seed);
  Eigen::VectorXd center;  // empty: sample the whole actuator range (generation 1)
  bool budget_cut = false;
  int best_generation = 0;
  int first_negative_generation = 0;
  result->generations.reserve(options_.generations);

  for (int generation = 1; generation <= options_.generations; ++generation) {
    const std::int64_t remaining = budget - result->evaluations;
    if (remaining <= 0) {
      budget_cut = true;
      break;
    }
    const int count =
        static_cast<int>(std::min<std::int64_t>(options_.samples, remaining));

    // Draw every sample of the generation here, on the calling thread, in a fixed order.
    std::vector<Eigen::VectorXd> decisions;
    decisions.reserve(count);
    const bool carry_elite = elitism && center.size() > 0;
    for (int s = 0; s < count; ++s) {
      if (s == 0 && carry_elite) {
        decisions.push_back(center);
        continue;
      }
      Eigen::VectorXd x(dimension);
      for (int d = 0; d < dimension; ++d) {
        const double u = UnitUniform(rng());
        if (center.size() == 0) {
          x[d] = f_min + (f_max - f_min) * u;
        } else {
          // Uniform in [centre − δF, centre + δF], clipped to the actuator range (NOTES.md).
          x[d] = std::clamp(center[d] - delta + 2.0 * delta * u, f_min, f_max);
        }
      }
      decisions.push_back(std::move(x));
    }

    std::vector<CandidateEvaluation> candidates =
        EvaluateCandidates(problem, decisions, options.threads);

    GenerationLog log;
    log.center = center;
    log.scores.reserve(count);
    log.valid.reserve(count);
    double sum = 0.0;
    int num_valid = 0;
    for (int s = 0; s < count; ++s) {
      const CandidateEvaluation& c = candidates[s];
      log.scores.push_back(c.converged ? c.evaluation.score
                                       : std::numeric_limits<double>::quiet_NaN());
      log.valid.push_back(c.valid);
      if (!c.converged) {
        ++log.failures;
      } else if (!c.valid) {
        ++log.invalid;
      }
      if (c.valid) {
        ++num_valid;
        sum += c.evaluation.score;
        if (log.best_sample < 0 || c.evaluation.score < log.min) {
          log.min = c.evaluation.score;
          log.best_sample = s;
        }
      }
    }
    if (num_valid > 0) log.mean = sum / num_valid;
    if (log.best_sample >= 0 && log.min < 0 && first_negative_generation == 0) {
      first_negative_generation = generation;
    }

    Eigen::VectorXd generation_best;
    if (log.best_sample >= 0) generation_best = candidates[log.best_sample].forces;
    const double best_before = result->best.selectable_score();
    for (CandidateEvaluation& c : candidates) RecordCandidate(std::move(c), result);
    if (result->best.selectable_score() < best_before) best_generation = generation;
    result->generations.push_back(std::move(log));

    // Centre of the next generation. With no valid sample the previous centre is kept.
    if (elitism) {
      if (result->found()) center = result->best.forces;
    } else if (generation_best.size() > 0) {
      center = std::move(generation_best);
    }

    if (options.progress) {
      SearchProgress progress;
      progress.generation = generation;
      progress.total_generations = options_.generations;
      progress.evaluations = result->evaluations;
      progress.best_score = result->found() ? result->best.evaluation.score
                                            : std::numeric_limits<double>::quiet_NaN();
      progress.elapsed_s =
          std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      options.progress(progress);
    }
    if (count < options_.samples) {
      budget_cut = true;
      break;
    }
  }

  result->termination =
      budget_cut ? SearchTermination::kBudgetExhausted : SearchTermination::kCompleted;
  std::ostringstream os;
  os.precision(6);
  os << result->generations.size() << " of " << options_.generations << " generations x "
     << options_.samples << " samples (centre " << ToString(options_.center) << ", delta_force "
     << delta << " N)";
  if (budget_cut) os << ", stopped by the budget of " << options.max_evaluations << " solves";
  if (result->found()) {
    os << "; best score " << result->best.evaluation.score << " m at generation "
       << best_generation;
    if (first_negative_generation > 0) {
      os << ", first negative minimum at generation " << first_negative_generation;
    } else {
      os << ", no negative minimum";
    }
  }
  result->message = os.str();
}

}  // namespace tensegrity
