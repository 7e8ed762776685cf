#include "search/json.h"

#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <limits>
#include <stdexcept>
#include <string>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "common/json_round_trip.h"
#include "formfind/atomic_file.h"
#include "search/monte_carlo_evolution.h"
#include "search_test_util.h"

namespace tensegrity {
namespace {

using nlohmann::json;
using testing::BallProblem;
using testing::ExpectCompleteRoundTrip;
using testing::FieldCount;

std::string TemporaryPath(const std::string& name) {
  return (std::filesystem::temp_directory_path() /
          ("tensegrity_search_json_" + std::to_string(::getpid()) + "_" + name))
      .string();
}

TEST(SearchJson, StrategyOptionsRoundTripWithEveryField) {
  ExpectCompleteRoundTrip(MonteCarloEvolutionOptions{.generations = 7, .samples = 13, .delta_force = 2.5,
                                                     .center = EvolutionCenter::kBestSoFar});
  ExpectCompleteRoundTrip(CmaesStrategyOptions{.population = 12, .sigma0 = 0.2, .max_generations = 30,
                                       .default_max_evaluations = 500, .penalty_weight = 50,
                                       .bounds_penalty = 2, .failure_value = 3, .tol_x = 1e-6,
                                       .restarts = false});
  ExpectCompleteRoundTrip(NloptStrategyOptions{.starts = 3,
                                               .initial_starts = {Eigen::VectorXd::Constant(3, 7.5),
                                                                  Eigen::VectorXd::Zero(3)},
                                               .vertex_starts = true, .max_climb_steps = 5,
                                               .starts_per_round = 2, .pairs_per_start = 4,
                                             .max_evaluations_per_run = 50, .default_max_evaluations = 900,
                                             .screening_radius = 0.5, .xtol_rel = 1e-5, .ftol_abs = 1e-8,
                                             .initial_step = 0.2, .constraint_margin = 1e-4,
                                             .penalty_weight = 20, .failure_value = 2,
                                             .sensitivity_max_residual = 1e-4});
  ExpectCompleteRoundTrip(IpoptStrategyOptions{.formulation = IpoptFormulation::kSimultaneous,
                                               .starts = 2, .restart_until_budget = false,
                                               .pairs_per_start = 3, .max_iterations = 200,
                                               .tolerance = 1e-6, .default_max_evaluations = 800,
                                               .constraint_margin = 1e-4, .initial_step = 0.2,
                                               .lbfgs_memory = 9, .verify_every = 3,
                                               .min_stiffness = 2, .max_gradient_residual = 1e-2});
  ExpectCompleteRoundTrip(CandidateEvaluatorOptions{.constraint_margin = 1e-4, .sensitivity_max_residual = 1e-2,
                                                    .polish_for_gradients = false, .cache_size = 8});
  StrategyConfig config;
  config.evolution.samples = 3;
  config.ipopt.starts = 9;
  config.cmaes.population = 5;
  config.nlopt.starts = 8;
  ExpectCompleteRoundTrip(config);
  EXPECT_EQ(StrategyOptionsJson("nlopt:LD_SLSQP", config), json(config.nlopt));
  EXPECT_EQ(StrategyOptionsJson("cmaes", config), json(config.cmaes));
}

TEST(SearchJson, RunValidityAndProblemRoundTripWithEveryField) {
  RunOptions run{.seed = 99, .threads = 3, .max_evaluations = 250, .time_limit_s = 12.5};
  ExpectCompleteRoundTrip(run, /*unserialised_fields=*/2);  // resume, progress
  EXPECT_EQ(json(RunOptions{}).get<RunOptions>().time_limit_s, std::numeric_limits<double>::infinity());
  ExpectCompleteRoundTrip(ValidityOptions{.min_rod_clearance = 0.002, .check_rod_clearance = false,
                                          .min_cable_length = 0.1, .max_cable_length = 0.5});
  SearchProblem problem;
  problem.actuated_cables = {0, 3, 5};
  problem.fixed_force = 2;
  problem.force_min = 1;
  problem.force_max = 30;
  problem.objective = {.support_face = 2, .target_edge = 1};
  problem.validity = {.min_rod_clearance = 0.001, .check_rod_clearance = false,
                      .min_cable_length = 0.05, .max_cable_length = 0.9};
  problem.objective_kind = ObjectiveKind::kRobust;
  problem.objective_actuator_error = 1.5;
  problem.robust_form = RobustForm::kScenario;
  problem.robust_scenarios = 5;
  problem.robust_scenario_seed = 9;
  problem.robust_scenario_max_jump = 0.02;
  problem.robust_jump_first_order = true;
  problem.robust_cvar_samples = 32;
  problem.robust_cvar_tail = 0.1;
  problem.objective_stiffness_error = 0.03;
  problem.objective_rest_length_error = 0.01;
  // structure, solver, step_checker, candidate_observer, interrupt and deadline are not
  // serialised; objective (2 keys) and validity (4 keys) are written flat.
  ExpectCompleteRoundTrip(problem, /*unserialised_fields=*/6 + 2, /*derived_keys=*/2 + 4);
}

TEST(SearchJson, ASearchResultRoundTripsWithEveryField) {
  const SearchProblem problem = BallProblem();
  SearchResult result =
      MonteCarloEvolution({.generations = 2, .samples = 6}).Run(problem, RunOptions{.seed = 5});
  ASSERT_TRUE(result.found());
  ASSERT_GT(result.generations.back().center.size(), 0);
  // Counts that this small run leaves at their defaults, set so that every key is checked.
  result.termination = SearchTermination::kInterrupted;  // so that "interrupted" is checked too
  result.threads = 3;
  result.failures = 1;
  result.invalid = 2;
  result.generations.back().failures = 1;
  result.generations.back().invalid = 2;
  // A robust run's per-sample objective values (NaN where not valid: written as null).
  result.generations.back().objectives = {0.5, std::numeric_limits<double>::quiet_NaN(), 0.25,
                                          0.0625, 0.125, 1.0};
  // The robust objective's values (a nominal run leaves them NaN and empty); +infinity marks a
  // pair outside the objective.
  result.best.objective_value = 0.125;
  result.best.objective_distances = Eigen::Vector3d(0.25, std::numeric_limits<double>::infinity(), 0.125);
  result.scenario_solves = 7;
  result.best.scenario_solves = 1;
  result.best.scenario_actuations = {result.best.forces, result.best.forces};
  result.best.scenario_positions = {result.best.equilibrium.positions,
                                    result.best.equilibrium.positions};
  result.best.objective_scenarios = Eigen::Vector3i(0, -1, 1);
  // found and interrupted are derived.
  ExpectCompleteRoundTrip(result, 0, /*derived_keys=*/2);
  ExpectCompleteRoundTrip(result.generations.back());
  const SearchResult read = json(result).get<SearchResult>();
  ASSERT_EQ(read.generations.size(), result.generations.size());
  EXPECT_EQ(read.generations[1].forces, result.generations[1].forces);
  ASSERT_EQ(read.generations[1].objectives.size(), 6u);
  EXPECT_TRUE(std::isnan(read.generations[1].objectives[1]));
  EXPECT_EQ(read.generations[1].objectives[3], 0.0625);
  EXPECT_TRUE(read.generations[0].objectives.empty());  // a nominal run writes none
  EXPECT_EQ(read.best.forces, result.best.forces);
  EXPECT_EQ(read.best.equilibrium.positions, result.best.equilibrium.positions);
  EXPECT_EQ(read.best.evaluation.score, result.best.evaluation.score);
  EXPECT_EQ(read.best.objective_value, result.best.objective_value);
  EXPECT_EQ(read.best.scenario_solves, 1);
  ASSERT_EQ(read.best.scenario_positions.size(), 2u);
  EXPECT_EQ(read.best.scenario_positions[1], result.best.equilibrium.positions);
  EXPECT_EQ(read.best.scenario_actuations[0], result.best.forces);
  EXPECT_EQ(read.best.objective_scenarios, result.best.objective_scenarios);
  EXPECT_EQ(read.best.objective_distances, result.best.objective_distances);
  EXPECT_EQ(read.best_score_after_evaluation, result.best_score_after_evaluation);
}

TEST(SearchJson, LoadSearchResultResumesARunFromItsFileBitForBit) {
  const SearchProblem problem = BallProblem();
  const RunOptions options{.seed = 21};
  const SearchResult reference = MonteCarloEvolution({.generations = 4, .samples = 6}).Run(problem, options);
  const SearchResult part = MonteCarloEvolution({.generations = 2, .samples = 6}).Run(problem, options);
  const std::string path = TemporaryPath("part.json");
  WriteFileAtomically(path, DumpJson(SearchResultRecordJson(*problem.structure, problem, part)));
  json document;
  const SearchResult loaded = LoadSearchResult(path, &document);
  std::filesystem::remove(path);
  EXPECT_EQ(document.at("best").at("forces").size(), 24u);  // the full actuation, for `solve`
  RunOptions resume = options;
  resume.resume = &loaded;
  const SearchResult resumed = MonteCarloEvolution({.generations = 4, .samples = 6}).Run(problem, resume);
  EXPECT_EQ(resumed.best.forces, reference.best.forces);
  EXPECT_EQ(resumed.best.evaluation.score, reference.best.evaluation.score);
  ASSERT_EQ(resumed.generations.size(), reference.generations.size());
  for (std::size_t g = 0; g < reference.generations.size(); ++g) {
    EXPECT_EQ(json(resumed.generations[g]), json(reference.generations[g])) << "generation " << g + 1;
  }
}

TEST(SearchJson, LoadSearchResultNamesTheFileAndTheFieldOfBadInput) {
  auto error_of = [](const std::string& text) {
    try {
      SearchResultFromJsonText(text, "r.json");
    } catch (const std::invalid_argument& e) {
      return std::string(e.what());
    }
    return std::string("(no exception)");
  };
  EXPECT_NE(error_of("{").find("result file 'r.json': not JSON"), std::string::npos);
  EXPECT_NE(error_of(R"({"seed": 1, "generations": []})").find("'strategy'"), std::string::npos);
  EXPECT_NE(error_of(R"({"strategy": "evolution", "seed": -1, "generations": []})").find("'seed'"),
            std::string::npos);
  const std::string bad_score =
      error_of(R"({"strategy": "evolution", "seed": 1, "generations": [{"scores": ["x"], "valid": [true]}]})");
  EXPECT_NE(bad_score.find("key 'generations[0].scores[0]'"), std::string::npos) << bad_score;
  const std::string unequal =
      error_of(R"({"strategy": "evolution", "seed": 1, "generations": [{"scores": [1, 2], "valid": [true]}]})");
  EXPECT_NE(unequal.find("generation 1: needs lists 'scores' and 'valid' of equal length"), std::string::npos)
      << unequal;
  EXPECT_THROW(LoadSearchResult(TemporaryPath("missing.json")), std::runtime_error);
}

}  // namespace
}  // namespace tensegrity
