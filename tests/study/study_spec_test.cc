#include "study/study_spec.h"

#include <set>
#include <stdexcept>
#include <string>

#include <gtest/gtest.h>

namespace tensegrity::study {
namespace {

// The message of the std::invalid_argument that parsing `text` throws ("" if none).
std::string RefusalOf(const std::string& text) {
  try {
    ParseStudySpec(text, "spec.json");
  } catch (const std::invalid_argument& e) {
    return e.what();
  }
  return "";
}

TEST(StudySpec, GridHasTheProductOfItsAxesAndTheLastAxisVariesFastest) {
  const StudySpec spec = ParseStudySpec(
      R"({"grid": {"stiffness": [400, 450, 500], "rest_length": {"from": 0.3, "to": 0.36, "count": 4}}})",
      "spec.json");
  ASSERT_EQ(spec.NumTasks(), 12);
  ASSERT_EQ(spec.grid.size(), 2u);
  EXPECT_EQ(spec.grid[0].parameter, "stiffness");  // file order, not alphabetical
  EXPECT_EQ(spec.grid[1].values.front(), 0.3);
  EXPECT_EQ(spec.grid[1].values.back(), 0.36);     // both ends exact
  EXPECT_DOUBLE_EQ(spec.grid[1].values[1], 0.32);
  const TaskSpec t5 = ExpandTask(spec, 5, 24);     // (stiffness 1, rest_length 1)
  EXPECT_EQ(t5.parameters.at("stiffness"), 450);
  EXPECT_DOUBLE_EQ(t5.parameters.at("rest_length"), 0.32);
  const TaskSpec t11 = ExpandTask(spec, 11, 24);
  EXPECT_EQ(t11.parameters.at("stiffness"), 500);
  EXPECT_EQ(t11.parameters.at("rest_length"), 0.36);
  EXPECT_THROW(ExpandTask(spec, 12, 24), std::out_of_range);
}

TEST(StudySpec, WithoutGridOrMonteCarloAStudyIsOneTask) {
  EXPECT_EQ(ParseStudySpec("{}", "spec.json").NumTasks(), 1);
}

TEST(StudySpec, GridTimesMonteCarloSamplesGivesEveryPointItsOwnDraws) {
  const StudySpec spec = ParseStudySpec(
      R"({"grid": {"rod_mass": [1, 2]}, "monte_carlo": {"samples": 3, "uniform": {"stiffness": [400, 500]}}})",
      "spec.json");
  ASSERT_EQ(spec.NumTasks(), 6);
  std::set<double> stiffnesses;
  for (int i = 0; i < 6; ++i) {
    const TaskSpec task = ExpandTask(spec, i, 24);
    EXPECT_EQ(task.parameters.at("rod_mass"), i < 3 ? 1 : 2);
    stiffnesses.insert(task.parameters.at("stiffness"));
  }
  EXPECT_EQ(stiffnesses.size(), 6u);
}

TEST(StudySpec, MonteCarloDrawsDependOnlyOnStudySeedAndTaskIndex) {
  const std::string text =
      R"({"seed": 7, "monte_carlo": {"samples": 1000, "uniform": {"stiffness": [400, 500]}, "random_forces": [0, 45]}})";
  const StudySpec spec = ParseStudySpec(text, "spec.json");
  // Expanded in another order and from another parse: bit-identical.
  const StudySpec again = ParseStudySpec(text, "other.json");
  for (int i : {999, 0, 500, 1}) {
    const TaskSpec a = ExpandTask(spec, i, 24);
    const TaskSpec b = ExpandTask(again, i, 24);
    EXPECT_EQ(a.parameters.at("stiffness"), b.parameters.at("stiffness"));
    EXPECT_EQ(a.forces, b.forces);
    EXPECT_EQ(a.seed, b.seed);
    EXPECT_EQ(a.seed, DeriveTaskSeed(7, i));
  }
  double low = 1e9, high = -1e9, sum = 0;
  for (int i = 0; i < 1000; ++i) {
    const TaskSpec task = ExpandTask(spec, i, 24);
    const double k = task.parameters.at("stiffness");
    low = std::min(low, k);
    high = std::max(high, k);
    sum += k;
    ASSERT_EQ(task.forces.size(), 24);
    EXPECT_GE(task.forces.minCoeff(), 0.0);
    EXPECT_LT(task.forces.maxCoeff(), 45.0);
  }
  EXPECT_GE(low, 400.0);
  EXPECT_LT(high, 500.0);
  EXPECT_NEAR(sum / 1000, 450.0, 3.0);  // ~5 standard errors of a uniform mean
  const StudySpec other_seed = ParseStudySpec(
      R"({"seed": 8, "monte_carlo": {"samples": 1000, "uniform": {"stiffness": [400, 500]}}})",
      "spec.json");
  EXPECT_NE(ExpandTask(other_seed, 3, 24).parameters.at("stiffness"),
            ExpandTask(spec, 3, 24).parameters.at("stiffness"));
}

TEST(StudySpec, TaskSeedsAreDistinctAndAGridSeedAxisSetsThemDirectly) {
  std::set<std::uint64_t> seeds;
  for (int i = 0; i < 10000; ++i) seeds.insert(DeriveTaskSeed(1, i));
  EXPECT_EQ(seeds.size(), 10000u);
  const StudySpec spec = ParseStudySpec(R"({"task": "search", "grid": {"seed": [3, 4, 5]}})", "spec.json");
  EXPECT_EQ(ExpandTask(spec, 2, 24).seed, 5u);
}

TEST(StudySpec, CanonicalFormIgnoresLayoutAndTheHashSeesEveryValue) {
  const StudySpec a = ParseStudySpec(R"({"seed": 2, "grid": {"stiffness": [1, 2]}})", "a.json");
  const StudySpec b = ParseStudySpec("{\n  \"grid\" : {\"stiffness\": [1.0, 2.0]},\n  \"seed\": 2\n}", "b.json");
  const StudySpec c = ParseStudySpec(R"({"seed": 2, "grid": {"stiffness": [1, 3]}})", "c.json");
  EXPECT_EQ(a.Hash(), b.Hash());
  EXPECT_NE(a.Hash(), c.Hash());
  EXPECT_EQ(a.Hash().size(), 16u);
}

TEST(StudySpec, RefusesBadSpecsNamingTheItemTheValueAndTheRule) {
  EXPECT_EQ(RefusalOf(R"({"grid": {"stiffness": [400, -5]}})"),
            "spec.json: grid.stiffness[1] = -5.0; must be finite and >= 0 (N/m)");
  EXPECT_NE(RefusalOf(R"({"grdi": {}})").find("unknown key 'grdi'"), std::string::npos);
  EXPECT_NE(RefusalOf(R"({"grid": {"stifness": [1]}})").find("unknown parameter 'stifness'"),
            std::string::npos);
  EXPECT_NE(RefusalOf(R"({"grid": {"rest_length": []}})").find("grid.rest_length = []; must list"),
            std::string::npos);
  EXPECT_NE(RefusalOf(R"({"grid": {"rod_length": {"from": 0.5, "to": 1, "count": 0}}})")
                .find("grid.rod_length.count = 0; must be in [1,"),
            std::string::npos);
  EXPECT_NE(RefusalOf(R"({"task": "dance"})").find("task = \"dance\"; must be one of solve, search"),
            std::string::npos);
  EXPECT_NE(RefusalOf(R"({"solver": {"name": "magic"}})").find("solver.name = \"magic\""),
            std::string::npos);
  EXPECT_NE(RefusalOf(R"({"task": "search", "search": {"strategy": "nope"}})").find("search.strategy"),
            std::string::npos);
  EXPECT_NE(RefusalOf(R"({"search": {}})").find("only for task \"search\""), std::string::npos);
  EXPECT_NE(RefusalOf(R"({"task": "search", "monte_carlo": {"samples": 2, "random_forces": [0, 1]}})")
                .find("monte_carlo.random_forces"),
            std::string::npos);
  EXPECT_NE(RefusalOf(R"({"monte_carlo": {"samples": 2, "uniform": {"seed": [0, 9]}}})")
                .find("monte_carlo.uniform.seed"),
            std::string::npos);
  EXPECT_NE(RefusalOf(R"({"monte_carlo": {"samples": 2, "uniform": {"rod_mass": [2, 1]}}})")
                .find("low <= high"),
            std::string::npos);
  EXPECT_NE(RefusalOf(R"({"grid": {"seed": [1.5]}})").find("grid.seed[0] = 1.5; must be an integer"),
            std::string::npos);
  EXPECT_NE(RefusalOf(R"({"seed": -1})").find("seed = -1; must be an integer >= 0"), std::string::npos);
  EXPECT_NE(RefusalOf(R"({"forces": [1, -2]})").find("forces[1] = -2.0; must be >= 0"), std::string::npos);
  EXPECT_NE(RefusalOf(R"({"grid": {"stiffness": {"from": 0, "to": 1, "count": 100000},
                                   "rod_mass": {"from": 1, "to": 2, "count": 100000}}})")
                .find("the number of tasks"),
            std::string::npos);
  EXPECT_NE(RefusalOf(R"({"seed": 1,)").find("spec.json: not valid JSON"), std::string::npos);
  EXPECT_NE(RefusalOf("[1, 2]").find("must be a JSON object"), std::string::npos);
}

}  // namespace
}  // namespace tensegrity::study
