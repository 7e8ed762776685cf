#include "search/strategy.h"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <exception>
#include <limits>
#include <memory>
#include <optional>
#include <sstream>
#include <stdexcept>
#include <system_error>
#include <thread>
#include <typeinfo>
#include <utility>

#include "formfind/dynamic_relaxation.h"

namespace tensegrity {

bool RunOptions::IsValid(std::string* why) const {
  auto fail = [why](const std::string& message) {
    if (why != nullptr) *why = message;
    return false;
  };
  if (threads < 1) {
    return fail("threads = " + std::to_string(threads) + "; must be >= 1");
  }
  if (threads > kMaxThreads) {
    return fail("threads = " + std::to_string(threads) + "; must be <= " +
                std::to_string(kMaxThreads));
  }
  if (!(time_limit_s > 0)) {
    return fail("time_limit_s = " + std::to_string(time_limit_s) +
                " s; must be > 0 (infinity for none)");
  }
  if (max_evaluations < 0) {
    return fail("max_evaluations = " + std::to_string(max_evaluations) +
                "; must be >= 0 (0 = the strategy's own budget)");
  }
  return true;
}

const char* ToString(SearchTermination termination) {
  switch (termination) {
    case SearchTermination::kCompleted: return "completed";
    case SearchTermination::kBudgetExhausted: return "budget_exhausted";
    case SearchTermination::kConverged: return "converged";
    case SearchTermination::kNoValidCandidate: return "no_valid_candidate";
    case SearchTermination::kFailed: return "failed";
    case SearchTermination::kInterrupted: return "interrupted";
    case SearchTermination::kTimeLimit: return "time_limit";
  }
  return "unknown";
}

SearchTermination SearchTerminationFromString(const std::string& name) {
  for (auto t : {SearchTermination::kCompleted, SearchTermination::kBudgetExhausted,
                 SearchTermination::kConverged, SearchTermination::kNoValidCandidate,
                 SearchTermination::kFailed, SearchTermination::kInterrupted,
                 SearchTermination::kTimeLimit}) {
    if (name == ToString(t)) return t;
  }
  throw std::invalid_argument("search termination '" + name +
                              "': unknown; must be completed, budget_exhausted, converged, "
                              "no_valid_candidate, failed, interrupted or time_limit");
}

std::string SearchResult::BriefReport() const {
  std::ostringstream os;
  os.precision(6);
  os << strategy << ": " << ToString(termination);
  if (found()) {
    os << ", best score " << best.evaluation.score << " m";
  } else {
    os << ", no valid candidate";
  }
  os << "; " << evaluations << " equilibrium solves (" << failures << " not converged, "
     << invalid << " invalid)";
  if (!generations.empty()) os << ", " << generations.size() << " generations";
  os << ", " << threads << (threads == 1 ? " thread" : " threads") << ", seed " << seed;
  if (std::isfinite(wall_time_s)) os << ", " << wall_time_s << " s";
  if (!message.empty()) os << ": " << message;
  return os.str();
}

SearchResult Strategy::Run(const SearchProblem& problem, const RunOptions& options) const {
  std::string why;
  if (!problem.IsValid(&why)) {
    throw std::invalid_argument("search problem: " + why);
  }
  if (!options.IsValid(&why)) {
    throw std::invalid_argument("run options: " + why);
  }
  if (!IsValid(&why)) {
    throw std::invalid_argument("strategy '" + Name() + "' options: " + why);
  }
  if (options.resume != nullptr) {
    const SearchResult& previous = *options.resume;
    if (!CanResume()) {
      throw std::invalid_argument("resume: strategy '" + Name() +
                                  "' cannot resume a previous run; restart it with the same seed "
                                  "instead (same seed, same result)");
    }
    if (previous.strategy != Name()) {
      throw std::invalid_argument("resume: the previous result is from strategy '" +
                                  previous.strategy + "', this run is '" + Name() +
                                  "'; must be the same");
    }
    if (previous.seed != options.seed) {
      throw std::invalid_argument("resume: the previous result has seed " +
                                  std::to_string(previous.seed) + ", this run " +
                                  std::to_string(options.seed) + "; must be the same");
    }
  }
  SearchResult result;
  result.strategy = Name();
  result.seed = options.seed;
  result.threads = options.threads;
  result.termination = SearchTermination::kCompleted;
  const auto t0 = std::chrono::steady_clock::now();
  SearchProblem limited = problem;
  if (options.time_limit_s < 1e9) {  // beyond ~30 years: no limit (and no clock overflow)
    limited.deadline = t0 + std::chrono::duration_cast<std::chrono::steady_clock::duration>(
                                std::chrono::duration<double>(options.time_limit_s));
  }
  try {
    DoRun(limited, options, &result);
  } catch (const SearchTimeLimitReached&) {
    result.termination = SearchTermination::kTimeLimit;
    result.message = "time limit of " + std::to_string(options.time_limit_s) + " s reached after " +
                     std::to_string(result.evaluations) +
                     " equilibrium solves; the best so far is kept";
  } catch (const SearchInterrupted&) {
    // The best so far and the log recorded up to here are the result.
    result.termination = SearchTermination::kInterrupted;
    result.message = "interrupted after " + std::to_string(result.evaluations) +
                     " equilibrium solves; the best so far is kept";
  }
  const auto t1 = std::chrono::steady_clock::now();
  result.wall_time_s = std::chrono::duration<double>(t1 - t0).count();
  if (!result.found() && (result.termination == SearchTermination::kCompleted ||
                          result.termination == SearchTermination::kBudgetExhausted ||
                          result.termination == SearchTermination::kConverged)) {
    const std::string previous = ToString(result.termination);
    result.termination = SearchTermination::kNoValidCandidate;
    std::string note = "no valid candidate among " + std::to_string(result.evaluations) +
                       " equilibrium solves (" + std::to_string(result.failures) +
                       " not converged, " + std::to_string(result.invalid) +
                       " invalid); the search itself " + previous;
    result.message = result.message.empty() ? note : note + "; " + result.message;
  }
  return result;
}

void Strategy::ReportProgress(const RunOptions& options, const SearchResult& result,
                              std::chrono::steady_clock::time_point start, int generation,
                              int total_generations) {
  if (!options.progress) return;
  SearchProgress progress;
  progress.generation = generation;
  progress.total_generations = total_generations;
  progress.evaluations = result.evaluations;
  progress.best_score =
      result.found() ? result.best.evaluation.score : std::numeric_limits<double>::quiet_NaN();
  progress.elapsed_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  options.progress(progress);
}

void SummarizeLog(GenerationLog* log) {
  log->min = log->mean = std::numeric_limits<double>::quiet_NaN();
  log->failures = log->invalid = 0;
  log->best_sample = -1;
  double sum = 0.0;
  int num_valid = 0;
  for (std::size_t s = 0; s < log->scores.size(); ++s) {
    const bool converged = !std::isnan(log->scores[s]);
    const bool valid = s < log->valid.size() && log->valid[s];
    if (!converged) {
      ++log->failures;
    } else if (!valid) {
      ++log->invalid;
    }
    if (valid) {
      ++num_valid;
      sum += log->scores[s];
      if (std::isnan(log->min) || log->scores[s] < log->min) log->min = log->scores[s];
      const std::vector<double>& by = log->objectives.empty() ? log->scores : log->objectives;
      if (log->best_sample < 0 || by[s] < by[log->best_sample]) {
        log->best_sample = static_cast<int>(s);
      }
    }
  }
  if (num_valid > 0) log->mean = sum / num_valid;
}

void RecordCandidate(CandidateEvaluation candidate, SearchResult* result) {
  ++result->evaluations;
  result->scenario_solves += candidate.scenario_solves;
  if (!candidate.converged) {
    ++result->failures;
  } else if (!candidate.valid) {
    ++result->invalid;
  }
  if (candidate.selectable_score() < result->best.selectable_score()) {
    result->best = std::move(candidate);
  }
  result->best_score_after_evaluation.push_back(result->best.selectable_score());
}

namespace {

// Where the candidates are dynamic-relaxation solves of the problem's structure from its
// initial positions (EvaluateCandidate: the solver is a DynamicRelaxation itself, not a class
// derived from it, which may solve otherwise), `problem` with a solver that has relaxed them all
// together (DynamicRelaxationBatch: several equilibria per SIMD register, over `threads`
// threads), which gives every candidate the same result bit for bit; else null. Not under a
// deadline (the batch ignores time limits) or an interrupt; decisions EvaluateCandidate refuses
// are left out (it still refuses them).
std::optional<SearchProblem> WithBatchSolver(const SearchProblem& problem,
                                             const std::vector<Eigen::VectorXd>& decisions,
                                             int threads) {
  const EquilibriumSolver* solver = problem.solver.get();
  if (solver == nullptr || typeid(*solver) != typeid(DynamicRelaxation) || decisions.size() < 2 ||
      problem.structure == nullptr ||
      problem.deadline != std::chrono::steady_clock::time_point::max() ||
      (problem.interrupt != nullptr && problem.interrupt->load(std::memory_order_relaxed))) {
    return std::nullopt;
  }
  std::vector<Eigen::VectorXd> actuations;
  actuations.reserve(decisions.size());
  for (const Eigen::VectorXd& decision : decisions) {
    if (decision.size() == problem.dimension() && decision.allFinite()) {
      actuations.push_back(problem.FullActuation(decision));
    }
  }
  SearchProblem batched = problem;
  try {
    batched.solver = std::make_shared<const DynamicRelaxationBatch>(
        static_cast<const DynamicRelaxation&>(*solver).options(), problem.structure, actuations,
        threads);
  } catch (const std::invalid_argument&) {
    return std::nullopt;  // EvaluateCandidate reports it, candidate by candidate
  }
  return batched;
}

}  // namespace

std::vector<CandidateEvaluation> EvaluateCandidates(const SearchProblem& given,
                                                    const std::vector<Eigen::VectorXd>& decisions,
                                                    int threads) {
  if (threads < 1) {
    throw std::invalid_argument("threads = " + std::to_string(threads) + "; must be >= 1");
  }
  const std::optional<SearchProblem> batched = WithBatchSolver(given, decisions, threads);
  const SearchProblem& problem = batched ? *batched : given;
  const int n = static_cast<int>(decisions.size());
  std::vector<CandidateEvaluation> results(n);
  const int workers = std::min(threads, n);
  if (workers <= 1) {
    for (int i = 0; i < n; ++i) results[i] = EvaluateCandidate(problem, decisions[i]);
    return results;
  }
  // Work is handed out one candidate at a time (solves differ in cost); each result goes to its
  // own slot, so the output does not depend on which thread computed it. An exception in a worker
  // is caught, the remaining candidates after it are skipped, and the exception of the lowest
  // failing index (the same one whatever the scheduling) is rethrown here after every thread
  // has joined.
  std::atomic<int> next{0};
  std::atomic<int> first_error{n};
  std::vector<std::exception_ptr> errors(n);
  auto work = [&]() {
    for (;;) {
      const int i = next.fetch_add(1, std::memory_order_relaxed);
      // Indices are handed out in increasing order, so every candidate before the first failing
      // one is still evaluated: the exception rethrown is the sequential loop's.
      if (i >= n || i > first_error.load(std::memory_order_relaxed)) return;
      try {
        results[i] = EvaluateCandidate(problem, decisions[i]);
      } catch (...) {
        errors[i] = std::current_exception();
        int current = first_error.load(std::memory_order_relaxed);
        while (i < current && !first_error.compare_exchange_weak(current, i)) {
        }
      }
    }
  };
  std::vector<std::thread> pool;
  pool.reserve(workers - 1);
  for (int t = 1; t < workers; ++t) {
    try {
      pool.emplace_back(work);
    } catch (const std::system_error&) {
      break;  // no more threads to be had: the ones started (and this one) do the work
    }
  }
  work();  // the calling thread is one of the workers
  for (std::thread& thread : pool) thread.join();
  for (const std::exception_ptr& error : errors) {
    if (error) std::rethrow_exception(error);
  }
  return results;
}

}  // namespace tensegrity
