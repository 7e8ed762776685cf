#include "search/strategy_registry.h"

#include <algorithm>
#include <stdexcept>
#include <string>

#include <gtest/gtest.h>

#include "search_test_util.h"

namespace tensegrity {
namespace {

using ::tensegrity::testing::BallProblem;
using ::tensegrity::testing::SameBits;

TEST(StrategyRegistry, ListsTheEvolution) {
  const std::vector<std::string> names = StrategyNames();
  EXPECT_NE(std::find(names.begin(), names.end(), "evolution"), names.end());
  EXPECT_FALSE(StrategyDescription("evolution").empty());
}

TEST(StrategyRegistry, BuildsTheEvolutionWithItsOptions) {
  StrategyConfig config;
  config.evolution.samples = 7;
  config.evolution.center = EvolutionCenter::kBestSoFar;
  const std::unique_ptr<Strategy> strategy = MakeStrategy("evolution", config);
  ASSERT_NE(strategy, nullptr);
  EXPECT_EQ(strategy->Name(), "evolution");
  const auto* evolution = dynamic_cast<const MonteCarloEvolution*>(strategy.get());
  ASSERT_NE(evolution, nullptr);
  EXPECT_EQ(evolution->options().samples, 7);
  EXPECT_EQ(evolution->options().center, EvolutionCenter::kBestSoFar);
}

TEST(StrategyRegistry, RefusesAnUnknownNameListingTheValidOnes) {
  try {
    MakeStrategy("simulated-annealing", {});
    FAIL() << "an unknown strategy was built";
  } catch (const std::invalid_argument& e) {
    const std::string what = e.what();
    EXPECT_EQ(what.rfind("strategy 'simulated-annealing': unknown; must be one of: ", 0), 0u)
        << what;
    for (const std::string& name : StrategyNames()) {
      EXPECT_NE(what.find(name), std::string::npos) << what;
    }
  }
  EXPECT_THROW(StrategyDescription("nope"), std::invalid_argument);
}

TEST(StrategyRegistry, RefusesInvalidOptionsWhenBuilding) {
  StrategyConfig config;
  config.evolution.generations = 0;
  try {
    MakeStrategy("evolution", config);
    FAIL() << "generations = 0 was accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_EQ(std::string(e.what()),
              "strategy 'evolution' options: generations = 0; must be >= 1");
  }
}

// Conformance: every registered strategy, with default options, honours the budget and the
// bounds, gives the same result for the same seed whatever the thread count, and refuses bad
// input.
TEST(StrategyConformance, EveryStrategyHonoursBudgetBoundsAndSeed) {
  SearchProblem problem = BallProblem();
  problem.force_min = 2.0;
  problem.force_max = 30.0;
  for (const std::string& name : StrategyNames()) {
    SCOPED_TRACE(name);
    std::unique_ptr<Strategy> strategy;
    try {
      strategy = MakeStrategy(name, {});
    } catch (const std::invalid_argument& e) {
      // A backend not compiled in says how to enable it; nothing to run then.
      ASSERT_NE(std::string(e.what()).find("configure with"), std::string::npos) << e.what();
      continue;
    }
    const SearchResult a =
        strategy->Run(problem, {.seed = 17, .threads = 1, .max_evaluations = 30});
    const SearchResult b =
        strategy->Run(problem, {.seed = 17, .threads = 2, .max_evaluations = 30});
    EXPECT_LE(a.evaluations, 30);
    EXPECT_EQ(a.strategy, name);
    ASSERT_TRUE(a.found());
    EXPECT_GE(a.best.forces.minCoeff(), 2.0);
    EXPECT_LE(a.best.forces.maxCoeff(), 30.0);
    EXPECT_TRUE(SameBits(a.best.forces, b.best.forces));
    EXPECT_TRUE(SameBits(a.best.evaluation.score, b.best.evaluation.score));
    EXPECT_EQ(a.evaluations, b.evaluations);

    SearchProblem bad = problem;
    bad.force_max = 1.0;  // < force_min
    EXPECT_THROW(strategy->Run(bad, {}), std::invalid_argument);
    EXPECT_THROW(strategy->Run(problem, {.threads = 0}), std::invalid_argument);
  }
}

}  // namespace
}  // namespace tensegrity
