#include "simulate/step_verification.h"

#include <algorithm>
#include <limits>
#include <string>

#include <gtest/gtest.h>

#include "formfind/dynamic_relaxation.h"
#include "formfind/evaluation.h"
#include "formfind/model_json.h"
#include "formfind/robot_presets.h"
#include "formfind/structure.h"
#include "step/landing_answers.h"
#include "step/step_check.h"

namespace tensegrity {
namespace {

// The paper experiment's best step (−0.035 m weightless) on the ball with 0.3 kg rods, as in the
// prediction study (bench/prediction_study.cc): MuJoCo touches down on the rigid roll's triangle
// (2, 5, 7) and rolls on to (2, 5, 8). The momentum-aware roll predicts that; the verdict's
// landing is judged on it, the quasi-static one stays reported.
TEST(StepVerification, PaperStepRollsOnPastItsTouchdownAsTheMomentumAwareRollPredicts) {
  const Structure weightless = SixStrutBall();
  const Eigen::VectorXd forces = LoadForcesJson(
      std::string(TENSEGRITY_TEST_DATA_DIR) + "/simulate/paper_forces.json", weightless.num_cables());
  const EquilibriumResult eq = DynamicRelaxation({.time_step = 0.02}).Solve(weightless, forces);
  ASSERT_TRUE(eq.converged());
  const int face = Evaluate(weightless, eq.positions).face;
  const Structure ball = SixStrutBall({.rod_mass = 0.3});
  DynamicsVerificationOptions options;
  options.simulation.ramp_time = 2.0;
  options.simulation.time_limit = 30.0;
  options.step_positions = eq.positions;
  const DynamicsVerification v =
      VerifyStepDynamics(ball, Eigen::VectorXd::Zero(ball.num_cables()), forces, face, options);
  ASSERT_TRUE(v.simulation_valid) << v.simulation.message;
  const DynamicsPrediction& p = v.prediction;
  ASSERT_TRUE(p.landing.has_value());
  ASSERT_TRUE(p.momentum_landing.has_value());
  EXPECT_EQ(p.quasi_static_rest_nodes, (std::array<int, 3>{2, 5, 7}));
  EXPECT_EQ(p.momentum_landing->faces_passed, 1);
  EXPECT_EQ(p.rest_nodes, (std::array<int, 3>{2, 5, 8}));
  EXPECT_EQ(p.momentum_rest_nodes, p.rest_nodes);
  EXPECT_EQ(v.simulation.rest_face_nodes, (std::array<int, 3>{2, 5, 8}));
  EXPECT_TRUE(v.touchdown_holds);
  EXPECT_TRUE(v.landing_holds);
  EXPECT_TRUE(v.momentum_landing_holds);
  EXPECT_FALSE(v.quasi_static_landing_holds);
  // Its contacts stay within the rod radius (the default limit), so the simulated path counts.
  EXPECT_EQ(v.max_penetration, 0.00635);
  EXPECT_TRUE(v.contacts_hold);
  EXPECT_LE(v.simulation.max_ground_penetration, v.max_penetration);
  EXPECT_TRUE(v.passed) << v.BriefReport();

  // The same run judged with a limit below its deepest contact fails on that alone.
  options.max_penetration = 0.5 * std::max(v.simulation.max_ground_penetration,
                                           v.simulation.max_rod_penetration);
  ASSERT_GT(options.max_penetration, 0.0);
  const DynamicsVerification strict =
      VerifyStepDynamics(ball, Eigen::VectorXd::Zero(ball.num_cables()), forces, face, options);
  EXPECT_FALSE(strict.contacts_hold);
  EXPECT_FALSE(strict.passed);
  ASSERT_EQ(strict.failures.size(), 1u) << strict.BriefReport();
  EXPECT_EQ(strict.failures[0].rfind("MuJoCo contacts penetrate up to ", 0), 0u) << strict.failures[0];
}

TEST(StepVerification, RefusesAPenetrationLimitThatIsNotPositive) {
  for (double limit : {0.0, -1e-3, std::numeric_limits<double>::infinity()}) {
    DynamicsVerificationOptions options;
    options.max_penetration = limit;
    std::string why;
    EXPECT_FALSE(options.IsValid(&why)) << limit;
    EXPECT_NE(why.find("max_penetration"), std::string::npos) << why;
  }
  DynamicsVerificationOptions fine;
  std::string why;
  EXPECT_TRUE(fine.IsValid(&why)) << why;
}

// The same step on the weightless model, simulated with its 1 kg rods: the grounded statics folds
// through the ground (CoM under the plane) and says "no tip"; a shape under the ground predicts
// nothing, so the tip, its edge and the touchdown come from the weightless shape, as MuJoCo does
// them (it tips over (2, 7) and touches down on (2, 5, 7) before it folds flat).
TEST(StepVerification, GroundedShapeFoldedThroughTheGroundDoesNotPredictTheTip) {
  const Structure ball = SixStrutBall();
  const Eigen::VectorXd forces = LoadForcesJson(
      std::string(TENSEGRITY_TEST_DATA_DIR) + "/simulate/paper_forces.json", ball.num_cables());
  const EquilibriumResult eq = DynamicRelaxation({.time_step = 0.02}).Solve(ball, forces);
  ASSERT_TRUE(eq.converged());
  const int face = Evaluate(ball, eq.positions).face;
  DynamicsVerificationOptions options;
  options.step_positions = eq.positions;
  const DynamicsVerification v =
      VerifyStepDynamics(ball, Eigen::VectorXd::Zero(ball.num_cables()), forces, face, options);
  ASSERT_TRUE(v.simulation_valid) << v.simulation.message;
  const DynamicsPrediction& p = v.prediction;
  ASSERT_TRUE(p.gravity_computed);
  ASSERT_TRUE(p.gravity_folds);
  ASSERT_TRUE(p.weightless_tips);
  EXPECT_TRUE(v.simulation.tipped);
  EXPECT_EQ(p.edge, v.simulation.tipping_edge);
  EXPECT_EQ(p.quasi_static_rest_nodes, (std::array<int, 3>{2, 5, 7}));
  EXPECT_TRUE(v.touchdown_holds) << v.BriefReport();
  EXPECT_TRUE(v.weightless_holds);
  EXPECT_FALSE(v.passed);  // it folds flat after the landing (the 1 kg rods)
}

// Issue 10's weightless answers (tests/step/landing_answers.h), verified as `search --verify
// dynamics` does: the weightless ball simulated with six-strut-berkeley's masses. The weightless
// step check under the same masses (StepCheckOptions::landing) says what the verification's
// prediction says, and MuJoCo agrees: seed 3's answer folds after landing, seed 1's stands.
TEST(StepVerification, WeightlessStepCheckLandingAgreesWithThePredictionAndTheSimulation) {
  const Structure ball = SixStrutBall();
  Structure simulated = ApplyRobotPreset(ball, "six-strut-berkeley");
  MassModel masses = simulated.mass_model();
  masses.gravity.setZero();  // weightless as searched, its masses only (VerificationMasses)
  simulated = simulated.WithMassModel(masses);
  StepCheckOptions check;
  check.check_robustness = false;
  check.landing = LandingMassesOf(simulated, 9.81, "six-strut-berkeley's estimated masses");
  const StepChecker checker(ball, check);
  for (const bool folds : {true, false}) {
    const Eigen::VectorXd forces =
        folds ? step_test::FoldsOnLandingForces() : step_test::StandsOnLandingForces();
    const Positions positions =
        folds ? step_test::FoldsOnLandingPositions() : step_test::StandsOnLandingPositions();
    const StepReport report = checker.Check(forces, positions);
    DynamicsVerificationOptions options;
    options.simulation.gravity = 9.81;
    options.simulation.ground_friction = simulated.mass_model().ground_friction;
    options.simulation.start_positions = checker.start_positions();
    options.step_positions = positions;
    const DynamicsVerification v = VerifyStepDynamics(
        simulated, checker.start_actuation(), forces, Evaluate(ball, positions).face, options);
    ASSERT_TRUE(v.simulation_valid) << v.simulation.message;
    ASSERT_TRUE(report.viability_checked);
    EXPECT_EQ(report.viable, !folds) << report.viability_message;
    EXPECT_EQ(report.viable, v.prediction.viability.viable);
    EXPECT_EQ(report.viability_nodes, v.prediction.rest_nodes);
    EXPECT_EQ(v.standing_at_rest, !folds) << v.BriefReport();
    EXPECT_EQ(v.passed, !folds) << v.BriefReport();
  }
}

}  // namespace
}  // namespace tensegrity
