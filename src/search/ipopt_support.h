// Internals of the Ipopt strategy shared by its two formulations (ipopt_strategy.cc,
// ipopt_simultaneous.cc). Not part of the public API; built only with TENSEGRITY_WITH_IPOPT.
#pragma once

#include <chrono>
#include <exception>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "optim/implicit_gradient.h"
#include "search/ipopt_strategy.h"
#include "search/problem.h"
#include "search/strategy.h"

namespace Ipopt {
class IpoptApplication;
}

namespace tensegrity::ipopt_internal {

// Ipopt reads bounds at or beyond ±1e19 as infinite (nlp_lower/upper_bound_inf).
inline constexpr double kIpoptInfinity = 2e19;

// One (closed face, edge) pair: a smooth sub-problem.
struct EdgePair {
  int face = 0;
  int edge = 0;
};

// What a strategy keeps of one evaluated candidate.
struct Sample {
  Eigen::VectorXd decision;    // the force vector, N
  bool converged = false;
  bool valid = false;
  double score = 0.0;          // NaN when not converged
  Positions positions;         // the equilibrium (empty when not converged)
  Eigen::VectorXd distances;   // the 3 × #closed faces signed distances
  double residual = 0.0;       // the solver's residual, N
};

// Run-wide bookkeeping: the budget, every evaluation recorded into the SearchResult, exceptions
// caught inside Ipopt callbacks kept for rethrowing after Ipopt returns.
class SearchContext {
 public:
  SearchContext(const SearchProblem& problem, const RunOptions& options, SearchResult* result,
                int budget);

  const SearchProblem& problem() const { return problem_; }
  SearchResult* result() const { return result_; }
  int budget() const { return budget_; }

  // True while the budget has room and no exception was caught.
  bool CanEvaluate() const;
  // One equilibrium solve + EvaluateCandidate, recorded with RecordCandidate and appended to
  // `log` (when not null). nullopt when CanEvaluate() is false or the evaluation threw (the
  // exception is kept; see failed()).
  std::optional<Sample> Evaluate(const Eigen::VectorXd& decision, GenerationLog* log);
  // Keeps the first exception caught in a callback.
  void Capture(std::exception_ptr error);
  bool failed() const { return static_cast<bool>(error_); }
  void RethrowIfFailed() const;

  void NoteGradientFailure(const std::string& why);
  int gradient_failures() const { return gradient_failures_; }
  const std::string& first_gradient_failure() const { return first_gradient_failure_; }

  // Counts one Ipopt iteration and calls RunOptions::progress; false (stop) when an exception
  // was caught before, when problem.interrupt is set (kept as SearchInterrupted), or when the
  // progress callback threw.
  bool ReportIteration();
  int iterations() const { return iterations_; }

 private:
  const SearchProblem& problem_;
  const RunOptions& options_;
  SearchResult* result_;
  int budget_;
  std::chrono::steady_clock::time_point t0_;
  std::exception_ptr error_;
  int gradient_failures_ = 0;
  std::string first_gradient_failure_;
  int iterations_ = 0;
};

// The constraints of every sub-problem: functions of the node positions with bounds.
struct ConstraintSet {
  std::vector<std::unique_ptr<PositionFunction>> functions;
  std::vector<double> lower, upper;
  std::vector<std::vector<int>> nodes;  // per function: the nodes it depends on
  int size() const { return static_cast<int>(functions.size()); }
};

// Rod-pair axis distances >= r_a + r_b + min_rod_clearance + margin (when the problem checks
// clearance), then the actuated cables' lengths within [min + margin, max − margin] (when a
// stroke is given).
ConstraintSet BuildConstraints(const SearchProblem& problem, double margin);
Eigen::VectorXd ConstraintValues(const Structure& structure, const ConstraintSet& constraints,
                                 const Positions& positions);

// The (face, edge) pairs the objective considers, face-major.
std::vector<EdgePair> ConsideredPairs(const Structure& structure,
                                      const EvaluationOptions& objective);

// d φ_k / d F for the decision variables (rows: functions, columns: actuated cables) at the
// sample's equilibrium, by EquilibriumSensitivity. False with a reason when there is none
// (residual too large, singular Hessian, non-finite entries).
bool DecisionGradients(const SearchProblem& problem, const Sample& sample,
                       const std::vector<const PositionFunction*>& functions,
                       double max_residual, Eigen::MatrixXd* gradients, std::string* why);

// Mean over the valid samples.
void FinishLog(GenerationLog* log);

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

// One start of each formulation: evaluates the start (one solve), ranks the pairs, and runs up
// to options.pairs_per_start sub-problems within `start_budget` solves, appending one
// GenerationLog per sub-problem to the result.
void RunNestedStart(SearchContext* context, Ipopt::IpoptApplication* app,
                    const IpoptStrategyOptions& options, const ConstraintSet& constraints,
                    const std::vector<EdgePair>& pairs, const Eigen::VectorXd& start,
                    int start_budget, StartSummary* summary);
void RunSimultaneousStart(SearchContext* context, Ipopt::IpoptApplication* app,
                          const IpoptStrategyOptions& options, const ConstraintSet& constraints,
                          const std::vector<EdgePair>& pairs, const Eigen::VectorXd& start,
                          int start_budget, StartSummary* summary);

}  // namespace tensegrity::ipopt_internal
