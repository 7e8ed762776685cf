// The CMA-ES strategy (search/cmaes_strategy.h).
#include "search/cmaes_strategy.h"

#include <cmath>
#include <memory>
#include <string>

#include <gtest/gtest.h>

#include "formfind/structure.h"
#include "optim/newton_solver.h"
#include "search/strategy_registry.h"
#include "search_test_util.h"

namespace tensegrity {
namespace {

using testing::NewtonBallProblem;

TEST(CmaesStrategyOptions, RefuseOutOfRangeValuesNamingTheField) {
  std::string why;
  EXPECT_TRUE(CmaesStrategyOptions{}.IsValid(&why)) << why;
  EXPECT_FALSE(CmaesStrategyOptions{.population = 1}.IsValid(&why));
  EXPECT_EQ(why, "population = 1; must be 0 (the default 4 + 3 ln n) or >= 2");
  EXPECT_FALSE(CmaesStrategyOptions{.sigma0 = 1.5}.IsValid(&why));
  EXPECT_EQ(why, "sigma0 = 1.5; must be in (0, 1] (a fraction of the force range)");
  EXPECT_FALSE(CmaesStrategyOptions{.max_generations = -2}.IsValid(&why));
  EXPECT_EQ(why, "max_generations = -2; must be >= 0 (0 = until the budget is spent)");
  EXPECT_FALSE(CmaesStrategyOptions{.penalty_weight = 0}.IsValid(&why));
  EXPECT_EQ(why, "penalty_weight = 0; must be finite and > 0");
}

TEST(CmaesStrategy, UsesHansensDefaultPopulationAndLogsEveryGeneration) {
  const SearchProblem problem = NewtonBallProblem();
  const SearchResult r = CmaesStrategy({.max_generations = 3}).Run(problem, {.seed = 1});
  ASSERT_EQ(r.generations.size(), 3u);
  for (const GenerationLog& log : r.generations) {
    EXPECT_EQ(log.scores.size(), 13u);  // 4 + floor(3 ln 24)
    ASSERT_EQ(log.center.size(), 24);
    EXPECT_EQ(log.forces.size(), 13u);
    for (const Eigen::VectorXd& f : log.forces) {
      EXPECT_GE(f.minCoeff(), 0.0);
      EXPECT_LE(f.maxCoeff(), 45.0);
    }
  }
  EXPECT_EQ(r.evaluations, 39);
  EXPECT_EQ(r.termination, SearchTermination::kCompleted);
}

TEST(CmaesStrategy, SolvesAPartialLastGenerationWithinTheBudget) {
  const SearchProblem problem = NewtonBallProblem();
  const SearchResult r = CmaesStrategy({.population = 8}).Run(problem, {.seed = 2, .max_evaluations = 20});
  EXPECT_EQ(r.evaluations, 20);
  ASSERT_EQ(r.generations.size(), 3u);
  EXPECT_EQ(r.generations[2].scores.size(), 4u);
  EXPECT_EQ(r.termination, SearchTermination::kBudgetExhausted);
}

TEST(CmaesStrategy, ImprovesOnItsFirstGenerationAndKeepsTheRodsApart) {
  SearchProblem problem = NewtonBallProblem();
  problem.validity.min_rod_clearance = 0.02;
  const SearchResult r = CmaesStrategy().Run(problem, {.seed = 3, .max_evaluations = 600});
  ASSERT_TRUE(r.found()) << r.BriefReport();
  ASSERT_FALSE(r.generations.empty());
  const double first = r.generations.front().min;
  EXPECT_LT(r.best.evaluation.score, first - 0.02) << r.BriefReport();
  EXPECT_GE(r.best.clearance.gap, 0.02);
}

TEST(CmaesStrategy, DiffersBetweenSeedsAndIsRegisteredWithItsOptions) {
  const SearchProblem problem = NewtonBallProblem();
  const SearchResult a = CmaesStrategy().Run(problem, {.seed = 1, .max_evaluations = 26});
  const SearchResult b = CmaesStrategy().Run(problem, {.seed = 2, .max_evaluations = 26});
  EXPECT_NE(a.best.forces, b.best.forces);
  StrategyConfig config;
  config.cmaes.population = 20;
  config.cmaes.sigma0 = 0.2;
  const auto strategy = MakeStrategy("cmaes", config);
  const auto* cmaes = dynamic_cast<const CmaesStrategy*>(strategy.get());
  ASSERT_NE(cmaes, nullptr);
  EXPECT_EQ(cmaes->options().population, 20);
  EXPECT_EQ(cmaes->options().sigma0, 0.2);
}

}  // namespace
}  // namespace tensegrity
