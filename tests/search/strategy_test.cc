#include "search/strategy.h"

#include <cmath>
#include <limits>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "search_test_util.h"

namespace tensegrity {
namespace {

using ::tensegrity::testing::BallProblem;
using ::tensegrity::testing::RecordingRelaxation;
using ::tensegrity::testing::SabotagedRelaxation;
using ::tensegrity::testing::SameBits;

constexpr double kInf = std::numeric_limits<double>::infinity();

// `n` force vectors spread over [0, 45] N, different from each other.
std::vector<Eigen::VectorXd> SpreadDecisions(int n) {
  std::vector<Eigen::VectorXd> decisions;
  for (int i = 0; i < n; ++i) {
    Eigen::VectorXd x(24);
    for (int d = 0; d < 24; ++d) x[d] = std::fmod(7.0 * i + 3.3 * d + 1.0, 45.0);
    decisions.push_back(x);
  }
  return decisions;
}

// A strategy that evaluates a fixed list of candidates: exercises Run() apart from any search.
class ListStrategy : public Strategy {
 public:
  explicit ListStrategy(std::vector<Eigen::VectorXd> decisions, bool valid_options = true)
      : decisions_(std::move(decisions)), valid_options_(valid_options) {}
  std::string Name() const override { return "list"; }
  bool IsValid(std::string* why) const override {
    if (!valid_options_ && why != nullptr) *why = "refused by the test";
    return valid_options_;
  }

 protected:
  void DoRun(const SearchProblem& problem, const RunOptions& options,
             SearchResult* result) const override {
    EXPECT_EQ(result->strategy, "list");
    EXPECT_EQ(result->seed, options.seed);
    EXPECT_EQ(result->threads, options.threads);
    EXPECT_EQ(result->termination, SearchTermination::kCompleted);
    for (CandidateEvaluation& c : EvaluateCandidates(problem, decisions_, options.threads)) {
      RecordCandidate(std::move(c), result);
    }
  }

 private:
  std::vector<Eigen::VectorXd> decisions_;
  bool valid_options_;
};

CandidateEvaluation MakeCandidate(double score, bool converged, bool valid) {
  CandidateEvaluation c;
  c.forces = Eigen::VectorXd::Constant(1, score);
  c.converged = converged;
  c.valid = valid;
  c.evaluation.score = converged ? score : std::numeric_limits<double>::quiet_NaN();
  return c;
}

TEST(RunOptions, RefusesZeroThreadsAndANegativeBudget) {
  std::string why;
  EXPECT_TRUE(RunOptions{}.IsValid(&why)) << why;
  EXPECT_FALSE(RunOptions{.threads = 0}.IsValid(&why));
  EXPECT_NE(why.find("threads = 0; must be >= 1"), std::string::npos) << why;
  EXPECT_FALSE(RunOptions{.max_evaluations = -5}.IsValid(&why));
  EXPECT_NE(why.find("max_evaluations = -5"), std::string::npos) << why;
  EXPECT_FALSE(RunOptions{.threads = RunOptions::kMaxThreads + 1}.IsValid(&why));
}

TEST(SearchTermination, ConvertsToAndFromStrings) {
  for (auto t : {SearchTermination::kCompleted, SearchTermination::kBudgetExhausted,
                 SearchTermination::kConverged, SearchTermination::kNoValidCandidate,
                 SearchTermination::kFailed, SearchTermination::kInterrupted}) {
    EXPECT_EQ(SearchTerminationFromString(ToString(t)), t);
  }
  EXPECT_STREQ(ToString(SearchTermination::kBudgetExhausted), "budget_exhausted");
  EXPECT_THROW(SearchTerminationFromString("done"), std::invalid_argument);
}

TEST(RecordCandidate, CountsFailuresAndInvalidAndKeepsTheEarliestOfTheBest) {
  SearchResult result;
  RecordCandidate(MakeCandidate(0.0, false, false), &result);  // not converged
  RecordCandidate(MakeCandidate(0.02, true, true), &result);
  RecordCandidate(MakeCandidate(-1.0, true, false), &result);  // invalid: never selected
  RecordCandidate(MakeCandidate(0.01, true, true), &result);
  CandidateEvaluation tie = MakeCandidate(0.01, true, true);
  tie.forces[0] = 99.0;  // a tie with different forces
  RecordCandidate(tie, &result);
  EXPECT_EQ(result.evaluations, 5);
  EXPECT_EQ(result.failures, 1);
  EXPECT_EQ(result.invalid, 1);
  ASSERT_TRUE(result.found());
  EXPECT_EQ(result.best.evaluation.score, 0.01);
  EXPECT_EQ(result.best.forces[0], 0.01);  // the earlier of the two ties
  EXPECT_EQ(result.best_score_after_evaluation,
            (std::vector<double>{kInf, 0.02, 0.02, 0.01, 0.01}));
}

TEST(EvaluateCandidates, ReturnsResultsInInputOrderIdenticalForAnyThreadCount) {
  const SearchProblem problem = BallProblem();
  const std::vector<Eigen::VectorXd> decisions = SpreadDecisions(9);
  std::vector<CandidateEvaluation> sequential;
  for (const Eigen::VectorXd& x : decisions) sequential.push_back(EvaluateCandidate(problem, x));
  for (int threads : {1, 2, 3, 16}) {
    const std::vector<CandidateEvaluation> parallel =
        EvaluateCandidates(problem, decisions, threads);
    ASSERT_EQ(parallel.size(), decisions.size());
    for (size_t i = 0; i < decisions.size(); ++i) {
      EXPECT_EQ(parallel[i].forces, decisions[i]) << "threads " << threads << ", candidate " << i;
      EXPECT_TRUE(SameBits(parallel[i].evaluation.score, sequential[i].evaluation.score));
      EXPECT_EQ(parallel[i].equilibrium.positions, sequential[i].equilibrium.positions);
      EXPECT_EQ(parallel[i].valid, sequential[i].valid);
    }
  }
  EXPECT_TRUE(EvaluateCandidates(problem, {}, 4).empty());
  EXPECT_THROW(EvaluateCandidates(problem, decisions, 0), std::invalid_argument);
}

TEST(EvaluateCandidates, SolvesEveryCandidateExactlyOnce) {
  SearchProblem problem = BallProblem();
  auto recorder = std::make_shared<RecordingRelaxation>();
  problem.solver = recorder;
  const std::vector<Eigen::VectorXd> decisions = SpreadDecisions(7);
  EvaluateCandidates(problem, decisions, 3);
  const std::vector<Eigen::VectorXd> solved = recorder->actuations();
  ASSERT_EQ(solved.size(), decisions.size());
  for (const Eigen::VectorXd& x : decisions) {
    int times = 0;
    for (const Eigen::VectorXd& y : solved) times += (x == y) ? 1 : 0;
    EXPECT_EQ(times, 1);
  }
}

TEST(EvaluateCandidates, PropagatesAWorkersExceptionOfTheLowestFailingCandidate) {
  SearchProblem problem = BallProblem();
  problem.solver = std::make_shared<SabotagedRelaxation>(40.0);
  std::vector<Eigen::VectorXd> decisions = SpreadDecisions(12);
  for (Eigen::VectorXd& x : decisions) x[0] = 10.0;
  decisions[5][0] = 41.0;
  decisions[9][0] = 42.0;
  for (int threads : {1, 2, 4}) {
    try {
      EvaluateCandidates(problem, decisions, threads);
      FAIL() << "no exception on " << threads << " threads";
    } catch (const std::runtime_error& e) {
      EXPECT_EQ(std::string(e.what()), "sabotaged: cable 0 force 41.000000")
          << "threads " << threads;
    }
  }
  // A wrong-length decision in the middle is input error, thrown as such from a worker.
  decisions = SpreadDecisions(8);
  decisions[3] = Eigen::VectorXd::Zero(5);
  EXPECT_THROW(EvaluateCandidates(BallProblem(), decisions, 3), std::invalid_argument);
}

TEST(StrategyRun, RefusesAnInvalidProblemBeforeAnyWork) {
  SearchProblem problem = BallProblem();
  auto recorder = std::make_shared<RecordingRelaxation>();
  problem.solver = recorder;
  problem.force_min = 50.0;  // > force_max
  const ListStrategy strategy(SpreadDecisions(3));
  try {
    strategy.Run(problem, {});
    FAIL() << "an invalid problem was accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_EQ(std::string(e.what()).rfind("search problem: force_min = 50 N", 0), 0u) << e.what();
  }
  EXPECT_TRUE(recorder->actuations().empty());
}

TEST(StrategyRun, RefusesInvalidRunOptionsAndStrategyOptions) {
  const SearchProblem problem = BallProblem();
  try {
    ListStrategy(SpreadDecisions(3)).Run(problem, {.threads = 0});
    FAIL() << "threads = 0 was accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_EQ(std::string(e.what()), "run options: threads = 0; must be >= 1");
  }
  try {
    ListStrategy(SpreadDecisions(3), false).Run(problem, {});
    FAIL() << "invalid strategy options were accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_EQ(std::string(e.what()), "strategy 'list' options: refused by the test");
  }
}

TEST(StrategyRun, FillsTheResultsBookkeepingAndTimesTheRun) {
  const SearchResult result =
      ListStrategy(SpreadDecisions(4)).Run(BallProblem(), {.seed = 7, .threads = 2});
  EXPECT_EQ(result.strategy, "list");
  EXPECT_EQ(result.seed, 7u);
  EXPECT_EQ(result.threads, 2);
  EXPECT_EQ(result.termination, SearchTermination::kCompleted);
  EXPECT_EQ(result.evaluations, 4);
  EXPECT_TRUE(result.found());
  EXPECT_GT(result.wall_time_s, 0.0);
  const std::string report = result.BriefReport();
  EXPECT_NE(report.find("list: completed, best score "), std::string::npos) << report;
  EXPECT_NE(report.find("4 equilibrium solves"), std::string::npos) << report;
}

TEST(StrategyRun, ReportsNoValidCandidateWhenEverythingIsInvalid) {
  SearchProblem problem = BallProblem();
  problem.validity.min_rod_clearance = 1.0;  // no shape of the ball satisfies it
  const SearchResult result = ListStrategy(SpreadDecisions(3)).Run(problem, {});
  EXPECT_EQ(result.termination, SearchTermination::kNoValidCandidate);
  EXPECT_FALSE(result.found());
  EXPECT_EQ(result.invalid, 3);
  EXPECT_EQ(result.failures, 0);
  EXPECT_NE(result.message.find("no valid candidate among 3 equilibrium solves"),
            std::string::npos)
      << result.message;
  EXPECT_NE(result.BriefReport().find("no valid candidate"), std::string::npos);
}

}  // namespace
}  // namespace tensegrity
