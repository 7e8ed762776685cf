// Internals of the Ipopt strategy shared by its two formulations (ipopt_strategy.cc,
// ipopt_simultaneous.cc). Not part of the public API (not installed); built only with
// TENSEGRITY_WITH_IPOPT.
//
// Both formulations run through the same bookkeeping: IpoptStrategy::DoRun draws the starts and
// shares the budget out; RunStart evaluates a start (one solve through the CandidateEvaluator),
// ranks the (face, edge) pairs by their distance there, and runs one sub-problem NLP per pair
// (SubproblemNlp: the nested or the simultaneous one, built by a SubproblemFactory) with a run
// limit of solves, appending one GenerationLog per sub-problem. Every equilibrium solve goes
// through the one CandidateEvaluator (search/candidate_evaluator.h): recorded, counted, logged,
// with its constraint values and exact gradients; the constraints are its ValidityConstraints.
#pragma once

#include <exception>
#include <functional>
#include <map>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <IpTNLP.hpp>

#include "search/candidate_evaluator.h"
#include "search/ipopt_strategy.h"
#include "search/problem.h"
#include "search/strategy.h"

namespace Ipopt {
class IpoptApplication;
}

namespace tensegrity::ipopt_internal {

// Ipopt reads bounds at or beyond ±1e19 as infinite (nlp_lower/upper_bound_inf).
inline constexpr double kIpoptInfinity = 2e19;

// A bound for Ipopt: ±infinity becomes ±kIpoptInfinity.
inline double IpoptBound(double bound) {
  return bound >= kIpoptInfinity ? kIpoptInfinity : bound <= -kIpoptInfinity ? -kIpoptInfinity : bound;
}

// Run-wide bookkeeping around the evaluator: exceptions caught inside Ipopt callbacks kept for
// rethrowing after Ipopt returns, gradient failures, and the iteration count / progress report.
class SearchContext {
 public:
  // `report(iterations)` calls RunOptions::progress (Strategy::ReportProgress); may throw.
  SearchContext(CandidateEvaluator* evaluator, std::function<void(int)> report);

  CandidateEvaluator& evaluator() const { return *evaluator_; }
  const SearchProblem& problem() const { return evaluator_->problem(); }
  SearchResult* result() const { return evaluator_->result(); }

  // True while the budget (and the current run limit) has room and no exception was caught.
  bool CanEvaluate() const;
  // The evaluator's point at `decision`; nullptr when the budget refuses a new solve or the
  // evaluation threw (the exception is kept; see failed()).
  const EvaluatedPoint* Evaluate(const Eigen::VectorXd& decision);
  // Keeps the first exception caught in a callback.
  void Capture(std::exception_ptr error);
  bool failed() const { return static_cast<bool>(error_); }
  void RethrowIfFailed() const;

  void NoteGradientFailure(const std::string& why);
  int gradient_failures() const { return gradient_failures_; }
  const std::string& first_gradient_failure() const { return first_gradient_failure_; }

  // Counts one Ipopt iteration and reports progress; false (stop) when an exception was caught
  // before, when problem.interrupt is set (kept as SearchInterrupted), when the deadline passed
  // (kept as SearchTimeLimitReached), or when the progress callback threw.
  bool ReportIteration();
  int iterations() const { return iterations_; }

 private:
  CandidateEvaluator* evaluator_;
  std::function<void(int)> report_;
  std::exception_ptr error_;
  int gradient_failures_ = 0;
  std::string first_gradient_failure_;
  int iterations_ = 0;
};

// What both formulations' NLPs share: the context, the sub-problem's pair, the counts read after
// Ipopt returns, and the guard that keeps exceptions from crossing Ipopt.
class SubproblemNlp : public Ipopt::TNLP {
 public:
  SubproblemNlp(SearchContext* context, int pair) : context_(context), pair_(pair) {}
  int iterations() const { return iterations_; }
  bool budget_stop() const { return budget_stop_; }

 protected:
  // Runs `body` with every exception caught and kept (never let one cross Ipopt).
  template <typename Body>
  bool Guard(Body&& body) {
    if (context_->failed()) return false;
    try {
      return body();
    } catch (...) {
      context_->Capture(std::current_exception());
      return false;
    }
  }
  // Counts one Ipopt iteration and reports progress; false to stop (an exception caught, an
  // interrupt, the deadline).
  bool CountIteration() {
    ++iterations_;
    return context_->ReportIteration() && !context_->failed();
  }
  // False to stop when an exception was caught, or (setting budget_stop()) when the budget or
  // the run limit is spent.
  bool BudgetLeft() {
    if (context_->failed()) return false;
    if (budget_stop_ || !context_->CanEvaluate()) {
      budget_stop_ = true;
      return false;
    }
    return true;
  }

  SearchContext* context_;
  int pair_;  // index into the evaluator's pairs()
  int iterations_ = 0;
  bool budget_stop_ = false;
};

// Outcome counts over sub-problems.
struct StartSummary {
  int subproblems = 0;
  int converged = 0;
  int budget_stops = 0;
  int failed_starts = 0;
  int total_iterations = 0;
  std::map<std::string, int> statuses;
  void Add(int status, int iterations, bool budget_stop);
  std::string Statuses() const;
};

std::string StatusName(int status);
bool IsConvergedStatus(int status);

void SetCommonIpoptOptions(Ipopt::IpoptApplication* app, const IpoptStrategyOptions& options);

// Builds the NLP of sub-problem `pair` (index into the evaluator's pairs()) from the evaluated,
// converged start `start`; nullptr when the start gives it no usable model (the start counts as
// failed and the start's remaining sub-problems are skipped).
using SubproblemFactory =
    std::function<Ipopt::SmartPtr<SubproblemNlp>(int pair, const EvaluatedPoint& start)>;

// One start: evaluates it (one solve), ranks the pairs by distance at it (lowest first, ties by
// lower index), and runs up to options.pairs_per_start sub-problems within `start_budget` solves,
// each under a run limit of an equal share of what is left, appending one GenerationLog per
// sub-problem (the first one also holds the start's solve) to the result.
void RunStart(SearchContext* context, Ipopt::IpoptApplication* app,
              const IpoptStrategyOptions& options, const Eigen::VectorXd& start, int start_budget,
              const SubproblemFactory& make, StartSummary* summary);

// The two formulations' factories.
SubproblemFactory NestedFactory(SearchContext* context, const IpoptStrategyOptions& options);
SubproblemFactory SimultaneousFactory(SearchContext* context, const IpoptStrategyOptions& options);

}  // namespace tensegrity::ipopt_internal
