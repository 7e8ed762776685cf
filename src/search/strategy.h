// The one Strategy interface (Drake's SolverInterface pattern): a non-virtual Run() validates the
// problem and options, resets and times the result, then calls the strategy's DoRun().
#pragma once

#include <chrono>
#include <cstdint>
#include <functional>
#include <limits>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "search/problem.h"

namespace tensegrity {

// Progress reported by a strategy after each generation / iteration.
struct SearchProgress {
  int generation = 0;         // 1-based generation or outer iteration
  int total_generations = 0;  // 0 when unknown
  int evaluations = 0;        // equilibrium solves so far
  double best_score = std::numeric_limits<double>::quiet_NaN();  // best valid score so far
  double elapsed_s = 0.0;
};

struct SearchResult;

// Options every strategy honours.
struct RunOptions {
  std::uint64_t seed = 1;   // same seed → same result, whatever the thread count
  int threads = 1;          // worker threads for candidate evaluation, >= 1
  // Budget in equilibrium solves (the fair unit between strategies); 0 = the strategy's own.
  int max_evaluations = 0;
  // Wall-clock limit of the whole search, s, > 0 (infinity: none). When reached the search stops
  // with kTimeLimit and keeps the best so far; a search that hits it depends on machine speed.
  double time_limit_s = std::numeric_limits<double>::infinity();
  // A previous result of the same strategy, seed and problem to continue (not owned; may be
  // null). Only strategies whose CanResume() is true accept it (the evolution: it replays the
  // recorded generations' random draws and continues after the last complete one, so the
  // resumed run is bit-identical to one that was never stopped); the others throw
  // std::invalid_argument, and are restarted with the same seed instead (same seed, same result).
  const SearchResult* resume = nullptr;
  // Called on the calling thread after each generation; may be empty.
  std::function<void(const SearchProgress&)> progress;
  static constexpr int kMaxThreads = 1024;  // upper bound on `threads`
  bool IsValid(std::string* why) const;
};

enum class SearchTermination {
  kCompleted,         // ran its generations / iterations to the end
  kBudgetExhausted,   // max_evaluations reached
  kConverged,         // the optimiser's own convergence test
  kNoValidCandidate,  // finished without any valid (converged, physically valid) candidate
  kFailed,            // the optimiser failed; see message
  kInterrupted,       // stopped by the caller
  kTimeLimit,         // RunOptions::time_limit_s reached (best so far kept)
};
const char* ToString(SearchTermination termination);
// Inverse of ToString ("completed", "budget_exhausted", ...); throws std::invalid_argument.
SearchTermination SearchTerminationFromString(const std::string& name);

// One generation (or outer iteration) of a search.
struct GenerationLog {
  std::vector<double> scores;   // every sample's score, NaN where not converged
  std::vector<bool> valid;      // per sample
  // Every sample's objective value (CandidateEvaluation::objective_value, NaN where not valid)
  // when the problem's objective is not the nominal score (kRobust, kTipping); empty for the
  // nominal objective, whose values are `scores`.
  std::vector<double> objectives;
  double min = std::numeric_limits<double>::quiet_NaN();   // over valid samples
  double mean = std::numeric_limits<double>::quiet_NaN();  // over valid samples
  int failures = 0;             // samples that did not converge
  int invalid = 0;              // converged but physically invalid
  Eigen::VectorXd center;       // sampling centre (evolution), empty otherwise
  // Index of the generation's best valid sample by the objective (`objectives` where recorded,
  // else `scores`), -1 if none. `min` and `mean` are of the nominal scores either way.
  int best_sample = -1;
  std::vector<Eigen::VectorXd> forces;  // every sample's decision vector, N (for samples.csv)
};

struct SearchResult {
  std::string strategy;
  SearchTermination termination = SearchTermination::kFailed;
  std::string message;

  bool found() const { return best.valid; }
  CandidateEvaluation best;  // best valid candidate (its forces, equilibrium and score)

  std::vector<GenerationLog> generations;
  // Best valid score after each equilibrium solve (+inf until the first valid one).
  std::vector<double> best_score_after_evaluation;
  int evaluations = 0;      // equilibrium solves
  int failures = 0;         // solves that did not converge
  int invalid = 0;          // converged but physically invalid candidates
  // Extra equilibrium solves of the robust objective's scenarios (RobustForm::kScenario), not
  // counted in `evaluations` (as the step checks' re-solves are not).
  int scenario_solves = 0;
  double wall_time_s = std::numeric_limits<double>::quiet_NaN();
  std::uint64_t seed = 0;
  int threads = 1;

  std::string BriefReport() const;
};

class Strategy {
 public:
  virtual ~Strategy() = default;

  // Runs the search. Throws std::invalid_argument for an invalid problem or run options (before
  // any work); a search that finds nothing valid returns kNoValidCandidate, never throws.
  SearchResult Run(const SearchProblem& problem, const RunOptions& options) const;

  virtual std::string Name() const = 0;
  // Whether Run() accepts RunOptions::resume.
  virtual bool CanResume() const { return false; }
  // Checks strategy-specific options; false with a message. Every strategy's constructor throws
  // std::invalid_argument for options that fail it, so a constructed strategy is valid.
  virtual bool IsValid(std::string* why) const = 0;

 protected:
  // Calls options.progress, when set, with the result's counts so far: `generation` (1-based
  // generation or outer iteration), `total_generations` (0 when unknown) and the seconds since
  // `start`. What the callback throws propagates.
  static void ReportProgress(const RunOptions& options, const SearchResult& result,
                             std::chrono::steady_clock::time_point start, int generation,
                             int total_generations);

  // Called with a validated problem; `result` has strategy, seed and threads set and termination
  // kCompleted (set another value to report otherwise). Run() then sets wall_time_s, and turns
  // kCompleted / kBudgetExhausted / kConverged into kNoValidCandidate when nothing valid was found.
  virtual void DoRun(const SearchProblem& problem, const RunOptions& options,
                     SearchResult* result) const = 0;
};

// Bookkeeping shared by strategies: records one evaluated candidate into the result (counts,
// best-so-far curve, best candidate). Selection is deterministic: the lower selectable score
// wins, ties keep the earlier candidate.
void RecordCandidate(CandidateEvaluation candidate, SearchResult* result);

// Fills a log's summary (min, mean, failures, invalid, best_sample) from its per-sample scores
// (NaN: not converged), validity flags and, where recorded, objective values (best_sample).
// Every strategy's logs go through it.
void SummarizeLog(GenerationLog* log);

// Evaluates candidates in parallel over `threads` threads; the output order matches `decisions`,
// so results are identical whatever the thread count.
std::vector<CandidateEvaluation> EvaluateCandidates(const SearchProblem& problem,
                                                    const std::vector<Eigen::VectorXd>& decisions,
                                                    int threads);

}  // namespace tensegrity
