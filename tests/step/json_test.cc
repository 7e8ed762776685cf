#include "step/json.h"

#include <cmath>
#include <stdexcept>
#include <string>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "common/json_round_trip.h"

namespace tensegrity {
namespace {

using nlohmann::json;
using testing::ExpectCompleteRoundTrip;

RampOptions EveryRampField() {
  return {.initial_step = 0.2,
          .max_step = 0.4,
          .min_step = 2e-4,
          .residual_tolerance = 1e-7,
          .path_residual_tolerance = 3e-6,
          .max_corrector_iterations = 5,
          .max_correction_ratio = 0.8,
          .corrector_floor = 2e-4,
          .snap_distance = 2e-3,
          .tipping_tolerance = 1e-6,
          .record_points = true,
          .compute_margin = false,
          .find_tipping = false,
          .standing_face = 3,
          .min_node_height = 0.01};
}

RobustnessOptions EveryRobustnessField() {
  return {.actuator_error = 0.1,
          .stiffness_error = 0.05,
          .rest_length_error = 0.002,
          .force_min = 1.5,
          .samples = 17,
          .min_valid_fraction = 0.8,
          .seed = 99,
          .threads = 3,
          .warm_start = false};
}

StepStart EveryStartField() {
  StepStart start;
  start.actuation = Eigen::VectorXd::LinSpaced(4, 0.5, 2.0);
  start.positions = Positions::Random(3, 5);
  return start;
}

TEST(StepJson, RampAndRobustnessOptionsRoundTripWithEveryField) {
  ExpectCompleteRoundTrip(EveryRampField());
  ExpectCompleteRoundTrip(EveryRobustnessField());
  const RobustnessOptions read = json(EveryRobustnessField()).get<RobustnessOptions>();
  EXPECT_EQ(read.seed, 99u);
  EXPECT_EQ(read.threads, 3);
  EXPECT_FALSE(read.warm_start);
  EXPECT_EQ(read.min_valid_fraction, 0.8);
}

TEST(StepJson, StepStartRoundTripsBitForBit) {
  const StepStart start = EveryStartField();
  ExpectCompleteRoundTrip(start);
  const StepStart read = json(start).get<StepStart>();
  EXPECT_EQ(read.actuation, start.actuation);
  EXPECT_EQ(read.positions, start.positions);
}

TEST(StepJson, StepCheckOptionsRoundTripWithEveryField) {
  StepCheckOptions options;
  options.evaluation = {.support_face = 2, .target_edge = 1};
  options.check_standing = false;
  options.min_node_height = 0.004;
  options.check_reachability = false;
  options.branch_tolerance = 3e-4;
  options.min_stability_margin = 0.5;
  options.min_rod_gap = 0.001;
  options.min_cable_length = 0.3;
  options.max_cable_length = 0.5;
  options.stroke_cables = {1, 4, 7};
  options.ramp = EveryRampField();
  options.start = EveryStartField();
  options.check_robustness = false;
  options.robustness = EveryRobustnessField();
  options.ground_contact = GroundContact::kSticking;
  options.viability = {.contact = GroundContact::kSticking,
                       .min_height_ratio = 0.4,
                       .ground_tolerance = 1e-6,
                       .residual_tolerance = 1e-7,
                       .max_iterations = 33};
  LandingMasses landing;
  landing.rod_masses = {0.2, 0.3};
  landing.mass_model.end_cap_masses = {0.01, 0.02, 0.03, 0.04};
  landing.mass_model.gravity = Eigen::Vector3d(0, 0, -9.5);
  landing.description = "test masses";
  options.landing = landing;
  options.landing_note = "no masses";
  ExpectCompleteRoundTrip(options);
  const StepCheckOptions read = json(options).get<StepCheckOptions>();
  ASSERT_TRUE(read.landing.has_value());
  EXPECT_EQ(read.landing->rod_masses, landing.rod_masses);
  EXPECT_EQ(read.landing->mass_model.end_cap_masses, landing.mass_model.end_cap_masses);
  EXPECT_EQ(read.landing->mass_model.gravity, landing.mass_model.gravity);
  EXPECT_EQ(read.landing->description, "test masses");
  EXPECT_FALSE(json({{"landing", nullptr}}).get<StepCheckOptions>().landing.has_value());
  EXPECT_EQ(read.ramp.standing_face, 3);
  EXPECT_EQ(read.robustness.samples, 17);
  EXPECT_EQ(read.start.positions, options.start.positions);
  EXPECT_EQ(read.stroke_cables, options.stroke_cables);
  EXPECT_THROW(json({{"ramp", {{"max_step", "big"}}}}).get<StepCheckOptions>(), std::invalid_argument);
}

TEST(StepJson, StepReportRoundTripsWithEveryField) {
  StepReport r;
  r.standing_checked = r.reachability_checked = r.robustness_checked = true;
  r.passed = true;
  r.failures = {"standing: node 1 is under the plane", "robustness: p95 > 0"};
  r.score = -0.01;
  r.face = 4;
  r.edge = 2;
  r.stability_margin = 12.5;
  r.standing = true;
  r.min_node_height = 0.003;
  r.lowest_node = 7;
  r.required_node_height = 0.001;
  r.reachable = true;
  r.branch_distance = 1e-6;
  r.reachable_score = -0.011;
  r.reachable_face = 5;
  r.reachable_edge = 1;
  r.path_min_stability_margin = 3.5;
  r.path_min_margin_fraction = 0.4;
  r.path_min_rod_gap = 0.02;
  r.path_min_node_height = 0.002;
  r.fold_fraction = 0.7;
  r.snap_jump = 0.05;
  r.snaps = 2;
  r.path_steps = 11;
  r.path_corrector_iterations = 40;
  r.path_rejected_steps = 3;
  r.tipping_fraction = 0.6;
  r.tipping_slope = -0.2;
  r.tipping_by_snap = true;
  r.tipping_positions = Positions::Constant(3, 2, 0.25);
  r.tipping_point_fraction = 0.61;
  r.tipping_face = 3;
  r.tipping_edge = 2;
  r.robust_valid_p95 = 0.0005;
  r.robust_bound = 0.004;
  r.robust_corner_score = 0.003;
  r.robust_samples = 50;
  r.robust_p95 = -0.001;
  r.robust_median = -0.008;
  r.robust_worst = 0.002;
  r.robust_same_edge_fraction = 0.9;
  r.robust_valid_fraction = 0.95;
  r.robust_linearisation_error = 1e-4;
  r.min_cable_length = 0.1;
  r.max_cable_length = 0.3;
  r.min_length_over_rest = 1.01;
  r.max_length_over_rest = 1.4;
  r.path_min_cable_length = 0.09;
  r.path_min_cable = 5;
  r.path_min_cable_fraction = 0.25;
  r.path_max_cable_length = 0.32;
  r.path_max_cable = 11;
  r.path_max_cable_fraction = 0.75;
  r.path_min_length_over_rest = 1.005;
  r.path_max_length_over_rest = 1.45;
  r.viability_checked = true;
  r.viable = true;
  r.viability_nodes = {2, 7, 9};
  r.viability_message = "viable";
  r.viability_masses = "six-strut-berkeley's estimated masses";
  r.viability_total_mass = 1.569;
  r.viability_gravity = 9.81;
  r.viability_from_gravity_shape = true;
  r.viability_note = "not checked: no masses";
  r.wall_time_s = 0.25;
  // `landing` (the prediction from the tipping-point shape) is written by StepReportJson only.
  ExpectCompleteRoundTrip(r, /*unserialised_fields=*/1);
  const StepReport read = json(r).get<StepReport>();
  EXPECT_EQ(read.failures, r.failures);
  EXPECT_EQ(read.BriefReport(), r.BriefReport());
}

TEST(StepJson, NotComputedMarginsAreNullAndReadBackAsNaN) {
  const json written = StepReport{};
  EXPECT_TRUE(written.at("robust_p95").is_null());
  EXPECT_TRUE(std::isnan(written.get<StepReport>().robust_p95));
  EXPECT_TRUE(StepReportJson(StepReport{}).at("robustness").at("p95").is_null());
}

TEST(StepJson, CliFormOfTheOptionsGivesTheSeedOnlyWithSamples) {
  StepCheckOptions options;
  options.robustness.samples = 0;
  EXPECT_FALSE(StepCheckOptionsJson(options, 0.0).contains("robust_seed"));
  options.robustness.samples = 10;
  options.robustness.seed = 5;
  EXPECT_EQ(StepCheckOptionsJson(options, 0.0).at("robust_seed"), 5);
  EXPECT_EQ(StepCheckOptionsJson(options, 0.0).at("from_state"), "zero actuation");
}

}  // namespace
}  // namespace tensegrity
