#include "optim/json.h"

#include <string>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "common/json_round_trip.h"

namespace tensegrity {
namespace {

using nlohmann::json;
using testing::ExpectCompleteRoundTrip;

NewtonSolverOptions EveryNewtonField() {
  return {.residual_tolerance = 1e-7,
          .max_iterations = 55,
          .linear_solver = LinearSolverType::kSparse,
          .dense_max_dimension = 77,
          .globalization = NewtonGlobalization::kTrustRegion,
          .armijo = 2e-4,
          .max_line_search_steps = 12,
          .max_step = 0.25,
          .initial_damping = 1e-8,
          .max_damping = 1e8,
          .trust_region_initial_damping = 2e-3,
          .trust_region_warm_start_damping = 3e-11,
          .min_pivot = 3e-7,
          .trust_region_damping_floor = 0.2,
          .trust_region_corotational_model = true,
          .trust_region_cg_iterations = 3,
          .trust_region_cg_tolerance = 0.05,
          .trust_region_min_gain_ratio = 2e-4,
          .warm_start = NewtonWarmStart::kOn,
          .warm_start_residual = 0.5,
          .warm_start_max_iterations = 1234,
          .warm_start_method = NewtonWarmStartMethod::kDynamicRelaxation,
          .warm_start_max_sweeps = 17,
          .stability_tolerance = 1e-9,
          .compute_stability = false,
          .keep_symbolic_analysis = false};
}

CeresSolverOptions EveryCeresField() {
  return {.residual_tolerance = 1e-8,
          .polish_residual = 1e-2,
          .max_energy_iterations = 300,
          .lbfgs_rank = 7,
          .max_polish_iterations = 33,
          .sparse_min_rods = 9,
          .time_limit_s = 4.5};
}

TEST(OptimJson, GroundedStaticsOptionsRoundTripWithEveryField) {
  const GroundedStaticsOptions options{.support_nodes = {4, 7, 9},
                                       .contact = GroundContact::kSticking,
                                       .residual_tolerance = 1e-7,
                                       .max_iterations = 33,
                                       .max_step = 0.25,
                                       .stability_tolerance = 1e-9,
                                       .mass_safety_factor = 3.0};
  ExpectCompleteRoundTrip(options);
  EXPECT_THROW(json({{"support_nodes", {1, 2}}}).get<GroundedStaticsOptions>(), std::invalid_argument);
}

TEST(OptimJson, NewtonSolverOptionsRoundTripWithEveryField) { ExpectCompleteRoundTrip(EveryNewtonField()); }

TEST(OptimJson, CeresSolverOptionsRoundTripWithEveryField) { ExpectCompleteRoundTrip(EveryCeresField()); }

TEST(OptimJson, SensitivityOptionsRoundTripWithEveryField) {
  ExpectCompleteRoundTrip(SensitivityOptions{.max_residual = 1e-4,
                                             .linear_solver = LinearSolverType::kDense,
                                             .dense_max_dimension = 10,
                                             .singular_tolerance = 1e-11,
                                             .stability_tolerance = 1e-8,
                                             .invariance_tolerance = 1e-5});
}

TEST(OptimJson, EquilibriumSolverOptionsRoundTripWithEverySolver) {
  EquilibriumSolverOptions options;
  options.dr.time_step = 0.02;
  options.newton = EveryNewtonField();
  options.ceres = EveryCeresField();
  ExpectCompleteRoundTrip(options);
}

TEST(OptimJson, SolverOptionsJsonRecordsTheChosenSolverOnly) {
  const EquilibriumSolverOptions options{.newton = EveryNewtonField()};
  EXPECT_EQ(SolverOptionsJson("newton", options), json(options.newton));
  EXPECT_EQ(SolverOptionsJson("dr", options), json(options.dr));
  EXPECT_EQ(SolverOptionsJson("ceres", options), json(options.ceres));
  EXPECT_EQ(SolverOptionsJson("nonsense", options), json::object());
}

TEST(OptimJson, AnUnknownLinearSolverIsRefusedNamingTheKey) {
  try {
    (void)json{{"newton", {{"linear_solver", "magic"}}}}.get<EquilibriumSolverOptions>();
    ADD_FAILURE() << "accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("key 'newton.linear_solver'"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace tensegrity
