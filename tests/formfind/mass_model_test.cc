// Masses and gravity in the model: point masses, the CoM with them, the JSON round trip, refusal of
// bad masses, the robot preset, and bit-identity of the weightless model.
#include <bit>
#include <cmath>
#include <functional>
#include <cstdint>
#include <limits>
#include <stdexcept>
#include <string>

#include <gtest/gtest.h>

#include "formfind/evaluation.h"
#include "formfind/model_json.h"
#include "formfind/ntrt_yaml.h"
#include "formfind/robot_presets.h"
#include "formfind/structure.h"

namespace tensegrity {
namespace {

bool SameBits(double a, double b) { return std::bit_cast<std::uint64_t>(a) == std::bit_cast<std::uint64_t>(b); }

MassModel SomeMasses(const Structure& s) {
  MassModel m;
  for (int i = 0; i < s.num_nodes(); ++i) m.end_cap_masses.push_back(0.01 * (i + 1));
  for (int c = 0; c < s.num_cables(); ++c) m.actuator_masses.push_back(0.003 * (c % 5));
  m.gravity = Eigen::Vector3d(0.1, -0.2, -9.81);
  m.ground_friction = 0.7;
  return m;
}

std::string ExpectThrowMessage(const std::function<void()>& f) {
  try {
    f();
  } catch (const std::invalid_argument& e) {
    return e.what();
  }
  ADD_FAILURE() << "no std::invalid_argument thrown";
  return "";
}

TEST(MassModel, NodeMassesSumToTotalMassAndSplitRodsAndActuators) {
  const Structure ball = SixStrutBall({.rod_mass = 0.5});
  MassModel m;
  m.end_cap_masses.assign(12, 0.02);
  m.actuator_masses.assign(24, 0.04);
  const Structure heavy = ball.WithMassModel(m);
  const Eigen::VectorXd masses = NodeMasses(heavy);
  // Each node: half a rod, its cap, half of each of its 4 cables' actuators.
  for (int i = 0; i < 12; ++i) EXPECT_NEAR(masses[i], 0.25 + 0.02 + 4 * 0.02, 1e-15) << i;
  EXPECT_NEAR(masses.sum(), heavy.total_mass(), 1e-13);
  EXPECT_NEAR(heavy.total_mass(), 6 * 0.5 + 12 * 0.02 + 24 * 0.04, 1e-13);
}

TEST(MassModel, WithMassesSetsEachRodsMassAndTheModelAndRefusesAWrongCount) {
  const Structure ball = SixStrutBall();
  MassModel m;
  m.end_cap_masses.assign(12, 0.02);
  const std::vector<double> rods = {0.1, 0.2, 0.3, 0.4, 0.5, 0.6};
  const Structure heavy = ball.WithMasses(rods, m);
  for (int r = 0; r < 6; ++r) {
    EXPECT_EQ(heavy.rod(r).mass, rods[r]) << r;
    EXPECT_EQ(heavy.rod(r).length, ball.rod(r).length) << r;
  }
  EXPECT_EQ(heavy.initial_positions(), ball.initial_positions());
  EXPECT_NEAR(heavy.total_mass(), 2.1 + 12 * 0.02, 1e-13);
  try {
    ball.WithMasses({0.1, 0.2}, m);
    FAIL() << "two rod masses for six rods accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("2 rod masses for 6 rods"), std::string::npos) << e.what();
  }
}

TEST(MassModel, CenterOfMassIncludesPointMasses) {
  const Structure ball = SixStrutBall();
  MassModel m;
  m.end_cap_masses.assign(12, 0.0);
  m.end_cap_masses[3] = 2.0;  // one heavy cap at node 3
  const Structure loaded = ball.WithMassModel(m);
  const Positions& x = ball.initial_positions();
  // Rods: 6 kg with their CoM at the mean of the nodes (the origin, by symmetry).
  const Eigen::Vector3d expected = (6.0 * x.rowwise().mean() + 2.0 * x.col(3)) / 8.0;
  EXPECT_NEAR((CenterOfMass(loaded, x) - expected).norm(), 0.0, 1e-15);
  // An actuator lumps half onto each cable end.
  MassModel a;
  a.actuator_masses.assign(24, 0.0);
  a.actuator_masses[5] = 1.0;
  const Structure with_actuator = ball.WithMassModel(a);
  const Cable& cable = ball.cable(5);
  const Eigen::Vector3d mid = 0.5 * (x.col(cable.node_a) + x.col(cable.node_b));
  EXPECT_NEAR((CenterOfMass(with_actuator, x) - (6.0 * x.rowwise().mean() + mid) / 7.0).norm(), 0.0, 1e-15);
}

TEST(MassModel, ZeroPointMassesKeepTheWeightlessBitsOfCenterOfMassAndScore) {
  const Structure ball = SixStrutBall();
  MassModel zeros;
  zeros.end_cap_masses.assign(12, 0.0);
  zeros.actuator_masses.assign(24, 0.0);
  zeros.gravity = Eigen::Vector3d(0, 0, -9.81);  // gravity alone moves no CoM
  const Structure same = ball.WithMassModel(zeros);
  Positions x = ball.initial_positions();
  x(0, 1) += 0.0123;  // break the symmetry so that the CoM is not a round number
  const Eigen::Vector3d a = CenterOfMass(ball, x), b = CenterOfMass(same, x);
  for (int d = 0; d < 3; ++d) EXPECT_TRUE(SameBits(a[d], b[d])) << d;
  EXPECT_TRUE(SameBits(ball.total_mass(), same.total_mass()));
  const Evaluation ea = Evaluate(ball, x), eb = Evaluate(same, x);
  EXPECT_TRUE(SameBits(ea.score, eb.score));
  for (int k = 0; k < ea.distances.size(); ++k) EXPECT_TRUE(SameBits(ea.distances[k], eb.distances[k]));
}

TEST(MassModel, ModelWithMassesRoundTripsThroughJsonBitForBit) {
  const Structure ball = SixStrutBall({.rod_mass = 0.1 + 0.2});
  const Structure heavy = ball.WithMassModel(SomeMasses(ball));
  const Structure back = ModelFromJson(ModelToJson(heavy));
  const MassModel& a = heavy.mass_model();
  const MassModel& b = back.mass_model();
  ASSERT_EQ(a.end_cap_masses.size(), b.end_cap_masses.size());
  ASSERT_EQ(a.actuator_masses.size(), b.actuator_masses.size());
  for (std::size_t i = 0; i < a.end_cap_masses.size(); ++i) EXPECT_TRUE(SameBits(a.end_cap_masses[i], b.end_cap_masses[i]));
  for (std::size_t c = 0; c < a.actuator_masses.size(); ++c) EXPECT_TRUE(SameBits(a.actuator_masses[c], b.actuator_masses[c]));
  for (int d = 0; d < 3; ++d) EXPECT_TRUE(SameBits(a.gravity[d], b.gravity[d]));
  EXPECT_TRUE(SameBits(a.ground_friction, b.ground_friction));
  for (int r = 0; r < 6; ++r) EXPECT_TRUE(SameBits(heavy.rod(r).mass, back.rod(r).mass));
  EXPECT_EQ(ModelToJson(back), ModelToJson(heavy));
}

TEST(MassModel, WeightlessModelJsonHasNoMassKeys) {
  const std::string text = ModelToJson(SixStrutBall());
  EXPECT_EQ(text.find("end_cap_masses"), std::string::npos);
  EXPECT_EQ(text.find("gravity"), std::string::npos);
  EXPECT_FALSE(ModelFromJson(text).mass_model().has_gravity());
}

TEST(MassModel, BadMassesAreRefusedNamingItemValueAndRule) {
  const Structure ball = SixStrutBall();
  MassModel m;
  m.end_cap_masses.assign(12, 0.0);
  m.end_cap_masses[4] = -0.5;
  std::string what = ExpectThrowMessage([&] { ball.WithMassModel(m); });
  EXPECT_NE(what.find("node 4"), std::string::npos) << what;
  EXPECT_NE(what.find("end_cap_mass = -0.5 kg"), std::string::npos) << what;
  EXPECT_NE(what.find(">= 0"), std::string::npos) << what;

  MassModel n;
  n.actuator_masses.assign(24, 0.0);
  n.actuator_masses[7] = std::numeric_limits<double>::quiet_NaN();
  what = ExpectThrowMessage([&] { ball.WithMassModel(n); });
  EXPECT_NE(what.find("cable 7"), std::string::npos) << what;
  EXPECT_NE(what.find("actuator_mass = nan"), std::string::npos) << what;

  MassModel wrong_count;
  wrong_count.end_cap_masses.assign(11, 0.0);
  what = ExpectThrowMessage([&] { ball.WithMassModel(wrong_count); });
  EXPECT_NE(what.find("11 end-cap masses for 12 nodes"), std::string::npos) << what;

  MassModel bad_gravity;
  bad_gravity.gravity.z() = std::numeric_limits<double>::infinity();
  what = ExpectThrowMessage([&] { ball.WithMassModel(bad_gravity); });
  EXPECT_NE(what.find("gravity z = inf"), std::string::npos) << what;

  MassModel bad_friction;
  bad_friction.ground_friction = -1;
  what = ExpectThrowMessage([&] { ball.WithMassModel(bad_friction); });
  EXPECT_NE(what.find("ground_friction = -1"), std::string::npos) << what;
  std::string why;
  EXPECT_FALSE(bad_friction.IsValid(12, 24, &why));
  EXPECT_TRUE(MassModel().IsValid(12, 24, &why));

  // The JSON loader refuses them too, naming the key and index.
  std::string text = ModelToJson(ball.WithMassModel(SomeMasses(ball)));
  const std::size_t at = text.find("\"end_cap_masses\": [") + std::string("\"end_cap_masses\": [").size();
  text.insert(at, "-");
  what = ExpectThrowMessage([&] { ModelFromJson(text, "m.json"); });
  EXPECT_NE(what.find("model file 'm.json'"), std::string::npos) << what;
  EXPECT_NE(what.find("end_cap_mass = -0.01 kg"), std::string::npos) << what;
}

TEST(MassModel, NtrtLoaderAddsEndCapAndActuatorMassesFromOptions) {
  const std::string yaml = R"(
nodes:
  a: [0, 0, 0]
  b: [0, 1, 0]
  c: [1, 0, 0]
  d: [1, 1, 0]
pair_groups:
  rod:
    - [a, b]
    - [c, d]
  string:
    - [a, c]
    - [b, d]
builders:
  rod:
    class: tgRodInfo
    parameters: {density: 2, radius: 0.1}
  string:
    class: tgBasicActuatorInfo
    parameters: {stiffness: 100, pretension: 1}
)";
  NtrtLoadOptions options;
  options.end_cap_mass = 0.05;
  options.actuator_mass = 0.2;
  const Structure s = LoadNtrtYamlString(yaml, options);
  const Eigen::VectorXd masses = NodeMasses(s);
  const double rod_mass = 2 * M_PI * 0.01 * 1.0;  // density × π r² L
  for (int i = 0; i < 4; ++i) EXPECT_NEAR(masses[i], 0.5 * rod_mass + 0.05 + 0.1, 1e-14) << i;
  options.actuator_mass = -1;
  EXPECT_THROW(LoadNtrtYamlString(yaml, options), std::invalid_argument);
  EXPECT_FALSE(LoadNtrtYamlString(yaml, {}).mass_model().has_point_masses());
}

TEST(RobotPreset, BerkeleySixStrutSetsDocumentedMassesAndEarthGravity) {
  const Structure robot = ApplyRobotPreset(SixStrutBall(), "six-strut-berkeley");
  const RobotPreset p = GetRobotPreset("six-strut-berkeley");
  EXPECT_NEAR(robot.total_mass(), 6 * p.rod_mass + 12 * p.end_cap_mass + 24 * p.actuator_mass, 1e-13);
  EXPECT_NEAR(robot.mass_model().gravity.z(), -9.81, 0);
  EXPECT_FALSE(p.sources.empty());
  const std::string what = ExpectThrowMessage([] { GetRobotPreset("superball"); });
  EXPECT_NE(what.find("six-strut-berkeley"), std::string::npos) << what;
}

}  // namespace
}  // namespace tensegrity
