#include "step/landing_prediction.h"

#include <gtest/gtest.h>

#include <stdexcept>
#include <string>

#include "formfind/evaluation.h"
#include "formfind/model_spec.h"
#include "formfind/robot_presets.h"
#include "step/landing_answers.h"
#include "step/step_check.h"

namespace tensegrity {
namespace {

using step_test::FoldsOnLandingForces;
using step_test::FoldsOnLandingPositions;
using step_test::StandsOnLandingForces;
using step_test::StandsOnLandingPositions;

const Structure& Ball() {
  static const Structure ball = SixStrutBall();
  return ball;
}

// The masses `--verify dynamics` simulates for the weightless ball: six-strut-berkeley's
// estimates (1.569 kg) under 9.81 m/s².
LandingMasses BerkeleyMasses() {
  return LandingMassesOf(ApplyRobotPreset(Ball(), "six-strut-berkeley"), 9.81,
                         "six-strut-berkeley's estimated masses");
}

// The weightless checks but the sampled robustness (not what these tests are about).
StepCheckOptions LandingOptions() {
  StepCheckOptions options;
  options.check_robustness = false;
  options.landing = BerkeleyMasses();
  return options;
}

TEST(LandingPrediction, TheAnswersAreTheSearchsEquilibria) {
  // The data are what the search wrote: the scores re-evaluated from the shapes.
  const Evaluation folds = Evaluate(Ball(), FoldsOnLandingPositions());
  EXPECT_NEAR(folds.score, step_test::kFoldsOnLandingScore, 1e-12);
  EXPECT_EQ(folds.face, step_test::kFoldsOnLandingFace);
  const Evaluation stands = Evaluate(Ball(), StandsOnLandingPositions());
  EXPECT_NEAR(stands.score, step_test::kStandsOnLandingScore, 1e-12);
  EXPECT_EQ(stands.face, step_test::kStandsOnLandingFace);
}

TEST(LandingPrediction, WeightlessAnswerThatFoldsAfterLandingFailsTheLandingCheck) {
  const StepReport r =
      CheckStep(Ball(), FoldsOnLandingForces(), FoldsOnLandingPositions(), LandingOptions());
  EXPECT_TRUE(r.standing) << r.Reason();
  EXPECT_TRUE(r.reachable) << r.Reason();
  EXPECT_TRUE(r.viability_checked);
  EXPECT_FALSE(r.viable);
  EXPECT_FALSE(r.passed);
  ASSERT_EQ(r.failures.size(), 1u) << r.Reason();
  EXPECT_EQ(r.failures[0].rfind("viability: ", 0), 0u) << r.failures[0];
  EXPECT_NE(r.failures[0].find("six-strut-berkeley's estimated masses"), std::string::npos);
  EXPECT_EQ(r.viability_masses, "six-strut-berkeley's estimated masses");
  EXPECT_NEAR(r.viability_total_mass, 1.569, 1e-9);
  EXPECT_DOUBLE_EQ(r.viability_gravity, 9.81);
  // Its grounded shape on the support face swings through the ground (contact at the support
  // nodes only): the roll is the weightless shape's, as the verification's.
  EXPECT_FALSE(r.viability_from_gravity_shape);
  EXPECT_NE(r.BriefReport().find("not viable on landing (six-strut-berkeley"), std::string::npos)
      << r.BriefReport();
}

TEST(LandingPrediction, StiffWeightlessAnswerLandsAndStandsAndPasses) {
  const StepReport r =
      CheckStep(Ball(), StandsOnLandingForces(), StandsOnLandingPositions(), LandingOptions());
  EXPECT_TRUE(r.viability_checked);
  EXPECT_TRUE(r.viable) << r.viability_message;
  EXPECT_TRUE(r.passed) << r.Reason();
  EXPECT_EQ(r.viability_message, "viable");
  // It tips (score < 0) and rests on another face than the one it stood on.
  const std::array<int, 3> support = ClosedFaceNodes(Ball(), step_test::kStandsOnLandingFace);
  EXPECT_FALSE(std::is_permutation(support.begin(), support.end(), r.viability_nodes.begin()));
}

TEST(LandingPrediction, WithoutLandingMassesTheLandingIsNotCheckedAndTheReportSaysWhy) {
  StepCheckOptions options = LandingOptions();
  options.landing.reset();
  options.landing_note = "off (--no-landing-check)";
  const StepReport r = CheckStep(Ball(), FoldsOnLandingForces(), FoldsOnLandingPositions(), options);
  EXPECT_FALSE(r.viability_checked);
  EXPECT_TRUE(r.passed) << r.Reason();  // the folding answer passes every other check
  EXPECT_EQ(r.viability_note, "off (--no-landing-check)");
  EXPECT_NE(r.BriefReport().find("landing not checked: off (--no-landing-check)"), std::string::npos)
      << r.BriefReport();
}

// The step check's viability is the prediction PredictStepDynamics makes for the answer's
// equilibrium on its score's face under the robot's masses (what --verify dynamics predicts; the
// simulation's own agreement is tests/simulate/step_verification_test.cc).
TEST(LandingPrediction, StepCheckViabilityIsThePredictionForTheAnswersEquilibrium) {
  const Structure robot = WithLandingMasses(Ball(), BerkeleyMasses());
  for (const auto& [forces, positions] :
       {std::pair{FoldsOnLandingForces(), FoldsOnLandingPositions()},
        std::pair{StandsOnLandingForces(), StandsOnLandingPositions()}}) {
    const int face = Evaluate(Ball(), positions).face;
    const DynamicsPrediction p = PredictStepDynamics(robot, forces, positions, face);
    const StepReport r = CheckStep(Ball(), forces, positions, LandingOptions());
    EXPECT_TRUE(p.weightless_tips);
    EXPECT_TRUE(p.gravity_computed && p.gravity_folds);  // so from the weightless shape
    EXPECT_EQ(r.viability_from_gravity_shape, p.from_gravity_shape);
    EXPECT_EQ(r.viable, p.viability.viable);
    EXPECT_EQ(r.viability_nodes, p.rest_nodes);
    EXPECT_EQ(r.viability_message, p.viability.message);
  }
}

TEST(LandingPrediction, RefusesLandingMassesThatDoNotFitOrAStructureWithGravity) {
  StepCheckOptions options = LandingOptions();
  options.landing->rod_masses.pop_back();
  EXPECT_THROW(StepChecker(Ball(), options), std::invalid_argument);
  options = LandingOptions();
  options.landing->rod_masses[2] = 0;
  try {
    StepChecker checker(Ball(), options);
    ADD_FAILURE() << "a rod mass of 0 kg was accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("landing.rod_masses[2] = 0 kg"), std::string::npos) << e.what();
  }
  options = LandingOptions();
  options.landing->mass_model.gravity.setZero();
  EXPECT_THROW(StepChecker(Ball(), options), std::invalid_argument);
  // With gravity the structure's own masses are the landing's.
  options = LandingOptions();
  options.evaluation.support_face = step_test::kStandsOnLandingFace;
  EXPECT_THROW(StepChecker(ApplyRobotPreset(Ball(), "six-strut-berkeley"), options),
               std::invalid_argument);
}

TEST(LandingPrediction, RestViabilityRefusesAnEdgeOrFaceOutOfRange) {
  const Structure robot = WithLandingMasses(Ball(), BerkeleyMasses());
  const Eigen::VectorXd forces = StandsOnLandingForces();
  const Positions shape = StandsOnLandingPositions();
  EXPECT_THROW(RestViability(robot, forces, shape, 0, 3), std::invalid_argument);
  EXPECT_THROW(RestViability(robot, forces, shape, -1, 0), std::invalid_argument);
  EXPECT_THROW(PredictStepDynamics(robot, forces, Positions(3, 2), 0), std::invalid_argument);
}

}  // namespace
}  // namespace tensegrity
