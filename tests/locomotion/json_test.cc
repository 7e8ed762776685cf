#include "locomotion/json.h"

#include <limits>
#include <stdexcept>
#include <string>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "common/json_round_trip.h"

namespace tensegrity::locomotion {
namespace {

using nlohmann::json;
using testing::ExpectCompleteRoundTrip;

TEST(LocomotionJson, StepLibraryOptionsRoundTripWithEveryField) {
  StepLibraryOptions options;
  options.strategies = {"cmaes", "nlopt:LN_COBYLA"};
  options.config.evolution.samples = 7;
  options.config.cmaes.population = 9;
  options.max_evaluations = 300;
  options.seed = 42;
  options.threads = 3;
  options.force_min = 1.5;
  options.force_max = 30;
  options.min_node_height = 0.004;
  options.check_steps = false;
  options.robustness.samples = 5;
  ExpectCompleteRoundTrip(options);
  const StepLibraryOptions read = json(options).get<StepLibraryOptions>();
  EXPECT_EQ(read.strategies, options.strategies);
  EXPECT_EQ(json(read.config), json(options.config));
  // NaN (the default: the largest rod radius) is written as null and read back as NaN.
  EXPECT_TRUE(json(StepLibraryOptions{})["min_node_height"].is_null());
  EXPECT_TRUE(std::isnan(json(StepLibraryOptions{}).get<StepLibraryOptions>().min_node_height));
}

TEST(LocomotionJson, PlanOptionsRoundTripWithEveryField) {
  PlanOptions options{.start_face = 3,
                      .start_position = Eigen::Vector2d(0.5, -0.25),
                      .start_heading = 0.75,
                      .goal = Eigen::Vector2d(2.0, 1.0),
                      .tolerance = 0.1,
                      .max_expansions = 5000,
                      .position_resolution = 1e-3,
                      .heading_resolution = 2e-3};
  ExpectCompleteRoundTrip(options);
  const PlanOptions read = json(options).get<PlanOptions>();
  EXPECT_EQ(read.start_position, options.start_position);
  EXPECT_EQ(read.goal, options.goal);
  EXPECT_EQ(read.tolerance, options.tolerance);
}

TEST(LocomotionJson, BadInputNamesTheKeyTheValueAndTheRule) {
  try {
    json{{"goal", {1.0, 2.0, 3.0}}}.get<PlanOptions>();
    FAIL() << "a 3-vector goal was accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("key 'goal'"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("must be [x, y]"), std::string::npos) << e.what();
  }
  try {
    json{{"strategies", {"cmaes", 7}}}.get<StepLibraryOptions>();
    FAIL() << "a number as a strategy name was accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("key 'strategies[1]': 7 (number)"), std::string::npos)
        << e.what();
  }
  try {
    json{{"config", {{"cmaes", {{"population", "many"}}}}}}.get<StepLibraryOptions>();
    FAIL() << "a string population was accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("key 'config.cmaes.population'"), std::string::npos)
        << e.what();
  }
}

}  // namespace
}  // namespace tensegrity::locomotion
