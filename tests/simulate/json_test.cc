#include "simulate/json.h"

#include <stdexcept>
#include <string>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "common/json_round_trip.h"

namespace tensegrity {
namespace {

using nlohmann::json;
using testing::ExpectCompleteRoundTrip;

StepSimulationOptions EveryFieldSet() {
  StepSimulationOptions o;
  o.ramp_time = 1.5;
  o.time_limit = 12;
  o.settle_time_limit = 4;
  o.gravity = 3.7;
  o.ground_friction = 0.6;
  o.rod_friction = 0.4;
  o.node_masses = {0.1, 0.2, 0.3};
  o.integrator = MujocoIntegrator::kRk4;
  o.time_step = 0.001;
  o.contact_time_constant = 0.01;
  o.contact_damping_ratio = 0.8;
  o.solver_iterations = 20;
  o.translational_damping_rate = 2;
  o.rotational_damping_rate = 3;
  o.cable_damping_ratio = 0.5;
  o.contact_height = 0.003;
  o.lift_height = 0.02;
  o.rest_speed = 2e-3;
  o.rest_kinetic_energy_per_kg = 2e-6;
  o.rest_duration = 0.25;
  o.sample_interval = 0.05;
  o.predicted_face = std::array<int, 3>{4, 1, 7};
  o.start_positions = Positions::Random(3, 4);
  return o;
}

TEST(SimulateJson, StepSimulationOptionsRoundTripWithEveryField) {
  const StepSimulationOptions options = EveryFieldSet();
  ExpectCompleteRoundTrip(options);
  const StepSimulationOptions read = json(options).get<StepSimulationOptions>();
  EXPECT_EQ(read.node_masses, options.node_masses);
  EXPECT_EQ(read.predicted_face, options.predicted_face);
  EXPECT_EQ(read.start_positions, options.start_positions);  // bit for bit (%.17g)
  EXPECT_EQ(read.integrator, options.integrator);
  EXPECT_TRUE(json(StepSimulationOptions{})["predicted_face"].is_null());
  EXPECT_FALSE(json(StepSimulationOptions{}).get<StepSimulationOptions>().predicted_face);
}

TEST(SimulateJson, MjcfExportOptionsRoundTripWithEveryField) {
  const MjcfExportOptions options{.physics = EveryFieldSet(), .support_face = 5, .max_actuation = 30};
  ExpectCompleteRoundTrip(options);
  EXPECT_EQ(json(json(options).get<MjcfExportOptions>().physics), json(options.physics));
}

TEST(SimulateJson, BadInputNamesTheKeyTheValueAndTheRule) {
  try {
    json{{"physics", {{"integrator", "leapfrog"}}}}.get<MjcfExportOptions>();
    FAIL() << "an unknown integrator was accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("key 'physics.integrator'"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("leapfrog"), std::string::npos) << e.what();
  }
  try {
    json{{"predicted_face", {1, 2}}}.get<StepSimulationOptions>();
    FAIL() << "a two-node face was accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("key 'predicted_face'"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("three node indices"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace tensegrity
