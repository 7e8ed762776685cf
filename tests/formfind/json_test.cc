#include "formfind/json.h"

#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "common/json_round_trip.h"
#include "formfind/dynamic_relaxation.h"
#include "formfind/model_json.h"

namespace tensegrity {
namespace {

using nlohmann::json;
using testing::ExpectCompleteRoundTrip;
using testing::FieldCount;

std::string ErrorOf(const json& j, void (*read)(const json&)) {
  try {
    read(j);
  } catch (const std::invalid_argument& e) {
    return e.what();
  }
  return "(no exception)";
}

TEST(FieldCount, CountsTheDataMembersOfAPlainStruct) {
  struct Three {
    int a = 0;
    std::optional<double> b;
    Positions c;
    bool IsValid(std::string*) const { return true; }
  };
  EXPECT_EQ(FieldCount<Three>(), 3u);
  EXPECT_EQ(FieldCount<SixStrutOptions>(), 5u);
}

TEST(FormfindJson, DynamicRelaxationOptionsRoundTripWithEveryField) {
  ExpectCompleteRoundTrip(DynamicRelaxationOptions{.time_step = 0.02,
                                                   .nodal_mass = 2.5,
                                                   .residual_tolerance = 3e-7,
                                                   .max_iterations = 1234,
                                                   .back_step = true,
                                                   .rod_constraint = RodConstraint::kPaper,
                                                   .mass_scheme = MassScheme::kAdaptiveTimeStep,
                                                   .mass_safety_factor = 1.7});
}

TEST(FormfindJson, DefaultOptionsRoundTripToThemselves) {
  EXPECT_EQ(json(DynamicRelaxationOptions{}).get<DynamicRelaxationOptions>(), DynamicRelaxationOptions{});
  EXPECT_EQ(json(EvaluationOptions{}).get<EvaluationOptions>(), EvaluationOptions{});
  EXPECT_EQ(json(ModelLoadOptions{}).get<ModelLoadOptions>(), ModelLoadOptions{});
  const SolveOptions solve = json(SolveOptions{}).get<SolveOptions>();
  EXPECT_EQ(solve.start.cols(), 0);
  EXPECT_EQ(solve.time_limit_s, std::numeric_limits<double>::infinity());  // null: no limit
}

TEST(FormfindJson, SolveOptionsRoundTripWithEveryField) {
  Positions start(3, 2);
  start << 0.1, 0.2, -0.3, 0.4, 1.0 / 3.0, 5e-300;
  const SolveOptions options{.start = start, .record_trace = true, .time_limit_s = 2.5};
  ExpectCompleteRoundTrip(options);
  const SolveOptions read = json(options).get<SolveOptions>();
  EXPECT_EQ(read.start, start);  // bit for bit: shortest round-trip doubles
}

TEST(FormfindJson, EvaluationAndModelOptionsRoundTripWithEveryField) {
  ExpectCompleteRoundTrip(EvaluationOptions{.support_face = 3, .target_edge = 2});
  ExpectCompleteRoundTrip(SixStrutOptions{.rod_length = 0.7, .rest_length = 0.3, .stiffness = 400,
                                          .rod_mass = 2, .rod_radius = 0.01});
  ExpectCompleteRoundTrip(PrismOptions{.num_struts = 5, .radius = 0.4, .height = 1.2,
                                       .rest_length_ratio = 0.7, .stiffness = 900, .rod_mass = 1.5,
                                       .rod_radius = 0.002});
  ExpectCompleteRoundTrip(TowerOptions{.num_stages = 3, .num_struts = 4, .radius = 0.6, .height = 0.9,
                                       .overlap = 0.1, .rest_length_ratio = 0.75, .stiffness = 800,
                                       .rod_mass = 0.5, .rod_radius = 0.003});
  const NtrtLoadOptions ntrt{.length_scale = 0.1, .y_up_to_z_up = false, .stiffness = 1000,
                             .pretension = 5, .rest_length = 0.2, .rod_mass = 0.3, .rod_radius = 0.004,
                             .end_cap_mass = 0.05, .actuator_mass = 0.02};
  ExpectCompleteRoundTrip(ntrt);
  ExpectCompleteRoundTrip(ModelLoadOptions{.six_strut = {.rod_length = 0.8},
                                           .prism = {.num_struts = 6},
                                           .ntrt = ntrt});
}

TEST(FormfindJson, EquilibriumResultRoundTripsWithEveryField) {
  EquilibriumResult r;
  r.termination = EquilibriumTermination::kConverged;
  r.message = "done";
  r.positions = Positions::Random(3, 4);
  r.iterations = 812;
  r.energy_peaks = 7;
  r.residual = 9.5e-5;
  r.max_rod_length_error = 1e-16;
  r.max_rod_length_error_during_run = 2e-15;
  r.stability = Stability::kStable;
  r.cable_lengths = Eigen::VectorXd::Random(5);
  r.cable_tensions = Eigen::VectorXd::Random(5);
  r.rod_compressions = Eigen::VectorXd::Random(2);
  r.external_forces = Positions::Random(3, 4);
  r.wall_time_s = 0.0125;
  r.trace = EquilibriumTrace{.kinetic_energy = {1, 2, 0.5}, .force_sum = {3, 2, 1}, .peaks = {1}};
  ExpectCompleteRoundTrip(r, 0, /*derived_keys=*/1);  // "converged"
  const EquilibriumResult read = json(r).get<EquilibriumResult>();
  EXPECT_EQ(read.positions, r.positions);
  EXPECT_EQ(read.cable_tensions, r.cable_tensions);
  ASSERT_TRUE(read.trace.has_value());
  EXPECT_EQ(read.trace->force_sum, r.trace->force_sum);
  ExpectCompleteRoundTrip(EquilibriumTrace{.kinetic_energy = {1}, .force_sum = {2}, .peaks = {0}});
}

TEST(FormfindJson, EvaluationRoundTripsAndNotScoredIsNull) {
  Evaluation e;
  e.center_of_mass = Eigen::Vector3d(0.1, -0.2, 0.3);
  e.distances = Eigen::VectorXd::Random(6);
  e.score = -0.0079;
  e.face = 1;
  e.edge = 2;
  ExpectCompleteRoundTrip(e);
  const json not_scored = Evaluation{};
  for (const auto& [key, value] : not_scored.items()) EXPECT_TRUE(value.is_null()) << key;
  const Evaluation read = not_scored.get<Evaluation>();
  EXPECT_EQ(read.face, -1);
  EXPECT_TRUE(std::isnan(read.score));
}

TEST(FormfindJson, RodClearanceRoundTripsAndNoPairIsNull) {
  const RodClearance c{.gap = 0.012, .rod_a = 1, .rod_b = 4};
  const RodClearance read = json(c).get<RodClearance>();
  EXPECT_EQ(read.gap, c.gap);
  EXPECT_EQ(read.rod_a, 1);
  EXPECT_EQ(read.rod_b, 4);
  EXPECT_EQ(json(c).size(), FieldCount<RodClearance>() - 1);  // the pair is one key, "rods"
  EXPECT_TRUE(json(RodClearance{}).is_null());
  EXPECT_EQ(json(nullptr).get<RodClearance>().rod_a, -1);
}

TEST(FormfindJson, WrongTypesAreRefusedNamingTheKeyPathAndRule) {
  const std::string bad_step = ErrorOf(json{{"time_step", "fast"}}, [](const json& j) {
    (void)j.get<DynamicRelaxationOptions>();
  });
  EXPECT_NE(bad_step.find("key 'time_step'"), std::string::npos) << bad_step;
  EXPECT_NE(bad_step.find("must be a number"), std::string::npos) << bad_step;
  const std::string bad_scheme = ErrorOf(json{{"mass_scheme", "heavy"}}, [](const json& j) {
    (void)j.get<DynamicRelaxationOptions>();
  });
  EXPECT_NE(bad_scheme.find("key 'mass_scheme'"), std::string::npos) << bad_scheme;
  EXPECT_NE(bad_scheme.find("adaptive-time-step"), std::string::npos) << bad_scheme;  // lists the names
  const std::string nested = ErrorOf(json{{"prism", {{"num_struts", 4.5}}}}, [](const json& j) {
    (void)j.get<ModelLoadOptions>();
  });
  EXPECT_NE(nested.find("key 'prism.num_struts'"), std::string::npos) << nested;
  EXPECT_NE(nested.find("must be an integer"), std::string::npos) << nested;
}

TEST(FormfindJson, MissingAndUnknownKeysKeepDefaults) {
  const auto read = json{{"max_iterations", 7}, {"a_key_from_the_future", 1}}.get<DynamicRelaxationOptions>();
  EXPECT_EQ(read, (DynamicRelaxationOptions{.max_iterations = 7}));
}

TEST(FormfindJson, ModelRecordIsAModelFileThatLoadsBackBitForBit) {
  const Structure ball = SixStrutBall();
  const json record = ModelRecordJson(ball, "six-strut");
  EXPECT_EQ(record.at("name"), "six-strut");
  EXPECT_EQ(record.at("closed_faces").size(), ball.closed_faces().size());
  const Structure read = ModelFromJson(record.dump());
  EXPECT_EQ(ModelToJson(read), ModelToJson(ball));
  json wrong_faces = record;
  wrong_faces["closed_faces"][0] = {0, 1, 2};
  try {
    ModelFromJson(wrong_faces.dump());
    ADD_FAILURE() << "closed faces that are not the structure's were accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("key 'closed_faces'"), std::string::npos) << e.what();
  }
}

TEST(FormfindJson, MassModelRoundTripsWithEveryField) {
  MassModel m;
  m.end_cap_masses = {0.1, 0.2, 0.3};
  m.actuator_masses = {0.05};
  m.gravity = Eigen::Vector3d(0.5, -0.25, -9.81);
  m.ground_friction = 0.6;
  ExpectCompleteRoundTrip(m);
  const MassModel read = json(m).get<MassModel>();
  EXPECT_EQ(read.end_cap_masses, m.end_cap_masses);
  EXPECT_EQ(read.actuator_masses, m.actuator_masses);
  EXPECT_EQ(read.gravity, m.gravity);
  EXPECT_EQ(read.ground_friction, m.ground_friction);
}

TEST(FormfindJson, ModelWritesTheMassModelOnlyWhereNotDefaultAndReadsItBack) {
  const Structure ball = SixStrutBall();
  const json plain = ball;
  for (const char* key : {"end_cap_masses", "actuator_masses", "gravity", "ground_friction"}) {
    EXPECT_FALSE(plain.contains(key)) << key;
  }
  MassModel m;
  m.end_cap_masses.assign(ball.num_nodes(), 0.04);
  m.actuator_masses.assign(ball.num_cables(), 0.01);
  m.gravity = Eigen::Vector3d(0, 0, -9.81);
  m.ground_friction = 0.7;
  const Structure heavy = ball.WithMassModel(m);
  const Structure read = ModelFromJson(ModelToJson(heavy));
  EXPECT_EQ(read.mass_model().end_cap_masses, m.end_cap_masses);
  EXPECT_EQ(read.mass_model().actuator_masses, m.actuator_masses);
  EXPECT_EQ(read.mass_model().gravity, m.gravity);
  EXPECT_EQ(read.mass_model().ground_friction, m.ground_friction);
  EXPECT_EQ(ModelToJson(read), ModelToJson(heavy));
  EXPECT_EQ(ModelFromJson(ModelRecordJson(heavy, "heavy").dump()).mass_model().gravity, m.gravity);
}

}  // namespace
}  // namespace tensegrity
