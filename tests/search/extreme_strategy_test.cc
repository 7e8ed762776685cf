// Extreme inputs for every strategy in StrategyNames(), the registry list the conformance suite
// (strategy_conformance_test.cc) runs: a force range 1 mN wide, a range of one point (f_min =
// f_max = 0, which SearchProblem::IsValid accepts), a solver whose every solve fails, and
// wall-clock limits (RunOptions::time_limit_s) too short to finish. Each search returns with a
// termination that says what happened, never a NaN score as an answer, and any answer it keeps
// re-solves from scratch to the same valid candidate. Budgets are tens of Newton solves, so that
// the suite stays fast under ASan.
#include <algorithm>
#include <cctype>
#include <cmath>
#include <limits>
#include <memory>
#include <stdexcept>
#include <string>

#include <gtest/gtest.h>

#include "formfind/dynamic_relaxation.h"
#include "common/param_name.h"
#include "formfind/structure.h"
#include "optim/newton_solver.h"
#include "search/strategy_registry.h"
#include "search_test_util.h"

namespace tensegrity {
namespace {

using ::tensegrity::testing::SameBits;

SearchProblem NewtonBall(double force_min, double force_max) {
  SearchProblem problem;
  problem.structure = std::make_shared<const Structure>(SixStrutBall());
  problem.solver = std::make_shared<const NewtonSolver>();
  problem.force_min = force_min;
  problem.force_max = force_max;
  return problem;
}

using testing::Buildable;

// What every search result must satisfy: one best-so-far entry per solve, never NaN and never
// rising; an answer (if any) valid, in the range, with a finite score that re-solves to the
// same bits and ends the best-so-far curve; without one, every entry +infinity.
void ExpectConsistent(const SearchProblem& problem, const SearchResult& r) {
  EXPECT_STRNE(ToString(r.termination), "unknown");
  EXPECT_NE(r.termination, SearchTermination::kFailed) << r.BriefReport();
  EXPECT_FALSE(r.message.empty());
  EXPECT_TRUE(std::isfinite(r.wall_time_s));
  EXPECT_LE(r.failures + r.invalid, r.evaluations);
  ASSERT_EQ(static_cast<int>(r.best_score_after_evaluation.size()), r.evaluations);
  for (size_t i = 0; i < r.best_score_after_evaluation.size(); ++i) {
    EXPECT_FALSE(std::isnan(r.best_score_after_evaluation[i])) << i;
    if (i > 0) {
      EXPECT_LE(r.best_score_after_evaluation[i], r.best_score_after_evaluation[i - 1]) << i;
    }
  }
  if (!r.found()) {
    for (double score : r.best_score_after_evaluation) EXPECT_EQ(score, HUGE_VAL);
    return;
  }
  EXPECT_TRUE(std::isfinite(r.best.evaluation.score));
  EXPECT_TRUE(r.best.equilibrium.converged());
  EXPECT_GE(r.best.forces.minCoeff(), problem.force_min);
  EXPECT_LE(r.best.forces.maxCoeff(), problem.force_max);
  EXPECT_TRUE(SameBits(r.best_score_after_evaluation.back(), r.best.evaluation.score));
  // `problem` has no deadline (Run sets it on its own copy): the re-solve runs to the end.
  const CandidateEvaluation check = EvaluateCandidate(problem, r.best.forces);
  EXPECT_TRUE(check.valid) << check.invalid_reason;
  EXPECT_TRUE(SameBits(check.evaluation.score, r.best.evaluation.score));
}

class StrategyExtremes : public ::testing::TestWithParam<std::string> {
 protected:
  void SetUp() override {
    if (!Buildable(GetParam())) GTEST_SKIP() << GetParam() << " is not built here";
    strategy_ = MakeStrategy(GetParam(), {});
  }
  std::unique_ptr<Strategy> strategy_;
};

TEST_P(StrategyExtremes, FindsAValidAnswerInAForceRangeOneMillinewtonWide) {
  const SearchProblem problem = NewtonBall(45.0 - 1e-3, 45.0);
  const SearchResult r = strategy_->Run(problem, {.seed = 5, .max_evaluations = 20});
  SCOPED_TRACE(r.BriefReport());
  EXPECT_GE(r.evaluations, 1);
  EXPECT_LE(r.evaluations, 20);
  ASSERT_TRUE(r.found());  // near-uniform forces: near the expanded octahedron, valid
  ExpectConsistent(problem, r);
}

TEST_P(StrategyExtremes, SolvesTheOnePointOfAZeroWidthRangeAtZero) {
  std::string why;
  const SearchProblem problem = NewtonBall(0.0, 0.0);
  ASSERT_TRUE(problem.IsValid(&why)) << why;
  const SearchResult r = strategy_->Run(problem, {.seed = 5, .max_evaluations = 20});
  SCOPED_TRACE(r.BriefReport());
  ASSERT_TRUE(r.found());
  ExpectConsistent(problem, r);
  EXPECT_EQ(r.best.forces, Eigen::VectorXd::Zero(24));
  // The one candidate there is: the unactuated ball's equilibrium.
  const CandidateEvaluation zero = EvaluateCandidate(problem, Eigen::VectorXd::Zero(24));
  EXPECT_TRUE(SameBits(r.best.evaluation.score, zero.evaluation.score));
}

TEST_P(StrategyExtremes, ReportsNoValidCandidateWhenEverySolveFails) {
  // One DR iteration cannot reach an equilibrium from the icosahedron: every solve fails.
  SearchProblem problem = NewtonBall(2.0, 30.0);
  problem.solver = std::make_shared<const DynamicRelaxation>(
      DynamicRelaxationOptions{.max_iterations = 1});
  const SearchResult r = strategy_->Run(problem, {.seed = 5, .max_evaluations = 20});
  SCOPED_TRACE(r.BriefReport());
  EXPECT_EQ(r.termination, SearchTermination::kNoValidCandidate);
  EXPECT_FALSE(r.found());
  EXPECT_GE(r.evaluations, 1);
  EXPECT_LE(r.evaluations, 20);
  EXPECT_EQ(r.failures, r.evaluations);
  EXPECT_NE(r.message.find(std::to_string(r.failures) + " not converged"), std::string::npos)
      << r.message;
  ExpectConsistent(problem, r);
  for (const GenerationLog& log : r.generations) {
    EXPECT_TRUE(std::isnan(log.min));
    EXPECT_EQ(log.best_sample, -1);
    for (bool valid : log.valid) EXPECT_FALSE(valid);
  }
}

TEST_P(StrategyExtremes, StopsAtATinyTimeLimitWithTimeLimitOrAnOrdinaryEnd) {
  const SearchProblem problem = NewtonBall(2.0, 30.0);
  const SearchResult r =
      strategy_->Run(problem, {.seed = 5, .max_evaluations = 20, .time_limit_s = 1e-6});
  SCOPED_TRACE(r.BriefReport());
  ExpectConsistent(problem, r);
  if (r.termination == SearchTermination::kTimeLimit) {
    EXPECT_NE(r.message.find("time limit"), std::string::npos) << r.message;
  }
}

TEST_P(StrategyExtremes, StopsAtAShortTimeLimitKeepingAValidBestSoFar) {
  // A budget of 10^6 solves that 0.05 s cannot spend: the limit ends the search (or the
  // strategy's own end comes first); whatever was found so far is kept and re-solves.
  const SearchProblem problem = NewtonBall(2.0, 30.0);
  const SearchResult r =
      strategy_->Run(problem, {.seed = 5, .max_evaluations = 1000000, .time_limit_s = 0.05});
  SCOPED_TRACE(r.BriefReport());
  EXPECT_LT(r.evaluations, 1000000);
  ExpectConsistent(problem, r);
}

TEST_P(StrategyExtremes, RefusesATimeLimitThatIsNotPositiveNamingTheField) {
  const SearchProblem problem = NewtonBall(2.0, 30.0);
  for (double limit : {0.0, -1.0, std::numeric_limits<double>::quiet_NaN()}) {
    SCOPED_TRACE(limit);
    try {
      strategy_->Run(problem, {.time_limit_s = limit});
      FAIL() << "time_limit_s = " << limit << " was accepted";
    } catch (const std::invalid_argument& e) {
      const std::string what = e.what();
      EXPECT_EQ(what.rfind("run options: time_limit_s = ", 0), 0u) << what;
      EXPECT_NE(what.find("must be > 0"), std::string::npos) << what;
    }
  }
}

INSTANTIATE_TEST_SUITE_P(EveryRegisteredStrategy, StrategyExtremes,
                         ::testing::ValuesIn(StrategyNames()), testing::ParamName);

}  // namespace
}  // namespace tensegrity
