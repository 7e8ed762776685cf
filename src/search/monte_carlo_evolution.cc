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

#include "formfind/internal/format.h"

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
    : options_(std::move(options)) {
  std::string why;
  if (!options_.IsValid(&why)) throw std::invalid_argument("strategy 'evolution' options: " + why);
}

namespace {

// Draws one generation's decision vectors on the calling thread, in a fixed order: with an
// elite carried, the centre itself first; then sample by sample, component by component,
// uniform in [f_min, f_max] (no centre yet) or in [centre − δF, centre + δF] clipped to the
// actuator range (docs/architecture.md).
std::vector<Eigen::VectorXd> DrawGeneration(std::mt19937_64* rng, const Eigen::VectorXd& center,
                                            int count, bool carry_elite, int dimension,
                                            double f_min, double f_max, double delta) {
  std::vector<Eigen::VectorXd> decisions;
  decisions.reserve(count);
  for (int s = 0; s < count; ++s) {
    if (s == 0 && carry_elite) {
      decisions.push_back(center);
      continue;
    }
    Eigen::VectorXd x(dimension);
    for (int d = 0; d < dimension; ++d) {
      const double u = UnitUniform((*rng)());
      if (center.size() == 0) {
        x[d] = f_min + (f_max - f_min) * u;
      } else {
        x[d] = std::clamp(center[d] - delta + 2.0 * delta * u, f_min, f_max);
      }
    }
    decisions.push_back(std::move(x));
  }
  return decisions;
}

std::string Num(double value) { return internal::FormatNumber(value, 17); }

// Appends a solved sample to its generation's log: its score (NaN where not converged), its
// validity and, for an objective other than the nominal score, its objective value (NaN where
// not valid).
void LogSample(const SearchProblem& problem, const CandidateEvaluation& c, GenerationLog* log) {
  constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
  log->scores.push_back(c.converged ? c.evaluation.score : kNaN);
  log->valid.push_back(c.valid);
  if (problem.objective_kind != ObjectiveKind::kNominal) {
    log->objectives.push_back(c.valid ? c.selectable_score() : kNaN);
  }
}

// What a replayed sample tells SearchProblem::candidate_observer: its forces, score, validity
// and objective value, as recorded, without its equilibrium (it is not solved again; an observer
// that needs the shape solves the forces itself).
CandidateEvaluation ReplayedCandidate(const GenerationLog& log, int s) {
  CandidateEvaluation c;
  c.forces = log.forces[s];
  c.converged = !std::isnan(log.scores[s]);
  c.valid = log.valid[s];
  c.evaluation.score = log.scores[s];
  if (!log.objectives.empty()) c.objective_value = log.objectives[s];
  if (!c.valid) c.invalid_reason = "replayed: recorded as not valid";
  return c;
}

}  // namespace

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

  // Resume: replay the recorded generations' draws (the same random stream, so the same
  // samples) with their recorded scores, without solving them; only the best sample so far is
  // solved again, and must score exactly as recorded.
  int resumed_generations = 0;
  if (options.resume != nullptr) {
    int best_g = -1, best_s = -1;
    double best_score = std::numeric_limits<double>::infinity();
    Eigen::VectorXd best_decision;
    for (const GenerationLog& recorded : options.resume->generations) {
      const int generation = resumed_generations + 1;
      const int count = static_cast<int>(recorded.scores.size());
      const bool last = generation == static_cast<int>(options.resume->generations.size());
      const bool by_objective = problem.objective_kind != ObjectiveKind::kNominal;
      if (by_objective && recorded.objectives.size() != recorded.scores.size()) {
        throw std::invalid_argument(
            "resume: generation " + std::to_string(generation) + " of the previous result has " +
            std::to_string(recorded.objectives.size()) + " objective values for " +
            std::to_string(count) + " samples; a run with the objective '" +
            ToString(problem.objective_kind) +
            "' can only continue a result that records every sample's objective value");
      }
      // A generation cut short by a budget can only be the last one.
      if ((last ? count > options_.samples || count < 1 : count != options_.samples) ||
          recorded.valid.size() != recorded.scores.size()) {
        throw std::invalid_argument(
            "resume: generation " + std::to_string(generation) + " of the previous result has " +
            std::to_string(count) + " samples (" + std::to_string(recorded.valid.size()) +
            " validity flags), this run samples " + std::to_string(options_.samples) +
            " per generation; only generations of the same size (the last one possibly cut by a "
            "budget) can be resumed");
      }
      if (generation > options_.generations) break;
      GenerationLog log;
      log.center = center;
      log.forces = DrawGeneration(&rng, center, count, elitism && center.size() > 0, dimension,
                                  f_min, f_max, delta);
      log.scores = recorded.scores;
      log.valid = recorded.valid;
      if (by_objective) log.objectives = recorded.objectives;
      SummarizeLog(&log);
      for (int s = 0; s < count; ++s) {
        ++result->evaluations;
        if (std::isnan(log.scores[s])) {
          ++result->failures;
        } else if (!log.valid[s]) {
          ++result->invalid;
        }
        if (problem.candidate_observer) problem.candidate_observer(ReplayedCandidate(log, s));
        const double value = by_objective ? log.objectives[s] : log.scores[s];
        if (log.valid[s] && value < best_score) {
          best_score = value;
          best_g = generation, best_s = s;
          best_decision = log.forces[s];
          best_generation = generation;
        }
        result->best_score_after_evaluation.push_back(best_score);
      }
      if (log.best_sample >= 0 && log.min < 0 && first_negative_generation == 0) {
        first_negative_generation = generation;
      }
      if (elitism) {
        if (best_g > 0) center = best_decision;
      } else if (log.best_sample >= 0) {
        center = log.forces[log.best_sample];
      }
      result->generations.push_back(std::move(log));
      ++resumed_generations;
    }
    if (best_g > 0) {
      CandidateEvaluation best = EvaluateCandidate(problem, best_decision);
      if (!best.valid || best.selectable_score() != best_score) {
        throw std::invalid_argument(
            "resume: the recorded best sample (generation " + std::to_string(best_g) +
            ", sample " + std::to_string(best_s + 1) + ", objective value " + Num(best_score) +
            ") re-solved gives " +
            (best.valid ? "objective value " + Num(best.selectable_score())
                        : std::string("an invalid shape: ") + best.invalid_reason) +
            "; the previous run used other settings (model, solver, problem or seed) and "
            "cannot be resumed with these");
      }
      result->best = std::move(best);
    }
    if (result->evaluations > budget) {
      throw std::invalid_argument("resume: the previous result already holds " +
                                  std::to_string(result->evaluations) +
                                  " solves, more than the budget of " +
                                  std::to_string(options.max_evaluations));
    }
    // A last generation cut short by the previous budget: its remaining samples are the next
    // draws of the stream, as in a run that had the larger budget from the start.
    if (resumed_generations > 0 &&
        static_cast<int>(result->generations.back().scores.size()) < options_.samples) {
      GenerationLog& log = result->generations.back();
      const int have = static_cast<int>(log.scores.size());
      const int count = static_cast<int>(std::min<std::int64_t>(
          options_.samples - have, budget - result->evaluations));
      if (count > 0) {
        std::vector<Eigen::VectorXd> decisions = DrawGeneration(
            &rng, log.center, count, false, dimension, f_min, f_max, delta);
        std::vector<CandidateEvaluation> candidates =
            EvaluateCandidates(problem, decisions, options.threads);
        for (int s = 0; s < count; ++s) {
          LogSample(problem, candidates[s], &log);
          log.forces.push_back(std::move(decisions[s]));
        }
        SummarizeLog(&log);
        const double best_before = result->best.selectable_score();
        for (CandidateEvaluation& c : candidates) RecordCandidate(std::move(c), result);
        if (result->best.selectable_score() < best_before) best_generation = resumed_generations;
        if (log.best_sample >= 0 && log.min < 0 && first_negative_generation == 0) {
          first_negative_generation = resumed_generations;
        }
      }
      if (static_cast<int>(log.scores.size()) < options_.samples) {
        budget_cut = true;
      } else if (elitism) {
        if (result->found()) center = result->best.forces;
      } else if (log.best_sample >= 0) {
        center = log.forces[log.best_sample];
      }
    }
  }

  for (int generation = resumed_generations + 1;
       !budget_cut && generation <= options_.generations; ++generation) {
    const std::int64_t remaining = budget - result->evaluations;
    if (remaining <= 0) {
      budget_cut = true;
      break;
    }
    const int count =
        static_cast<int>(std::min<std::int64_t>(options_.samples, remaining));
    // Every sample of the generation is drawn here, on the calling thread, in a fixed order.
    std::vector<Eigen::VectorXd> decisions = DrawGeneration(
        &rng, center, count, elitism && center.size() > 0, dimension, f_min, f_max, delta);
    std::vector<CandidateEvaluation> candidates =
        EvaluateCandidates(problem, decisions, options.threads);

    GenerationLog log;
    log.center = center;
    log.scores.reserve(count);
    log.valid.reserve(count);
    for (int s = 0; s < count; ++s) LogSample(problem, candidates[s], &log);
    SummarizeLog(&log);
    log.forces = std::move(decisions);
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

    ReportProgress(options, *result, t0, generation, options_.generations);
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
  if (resumed_generations > 0) {
    os << ", resumed after generation " << resumed_generations << " of a previous run";
  }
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
