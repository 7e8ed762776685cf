// The step checks under gravity (step/step_check.h with a structure that has gravity): the ramp on
// the ground against cold grounded solves, and the viability of the landing face.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <tuple>
#include <utility>
#include <vector>

#include "formfind/evaluation.h"
#include "formfind/landing.h"
#include "optim/grounded_statics.h"
#include "optim/newton_solver.h"
#include "step/step_check.h"
#include "step/ramp_stroke.h"
#include "step/step_forces.h"

namespace tensegrity {
namespace {

using step_test::FoldForces;
using step_test::ExpectStrokeIsTheLengthsAtTheRecordedPoints;
using step_test::PaperStyleForces;

constexpr int kFace = 5;

Structure HeavyBall(double rod_mass) {
  MassModel masses;
  masses.gravity = Eigen::Vector3d(0, 0, -9.81);
  return SixStrutBall({.rod_mass = rod_mass}).WithMassModel(masses);
}

// A cold grounded Newton solve on face kFace from `start` (the structure's start when empty).
Positions GroundedSolve(const Structure& ball, const Eigen::VectorXd& forces, const Positions& start = {}) {
  GroundedStaticsOptions options;
  options.support_nodes = ClosedFaceNodes(ball, kFace);
  options.residual_tolerance = 1e-10;
  SolveOptions solve;
  solve.start = start;
  const EquilibriumResult eq = GroundedNewtonSolver(options).Solve(ball, forces, solve);
  EXPECT_TRUE(eq.converged()) << eq.message;
  return eq.positions;
}

EvaluationOptions OnFace() {
  EvaluationOptions e;
  e.support_face = kFace;
  return e;
}

TEST(FollowGroundedRamp, EndsAtTheColdGroundedSolveAndTipsWhereItsScoreIsZeroEarlierThanWeightless) {
  const Structure ball = HeavyBall(0.3);
  const Eigen::VectorXd zero = Eigen::VectorXd::Zero(24), forces = PaperStyleForces();
  const Positions start = GroundedSolve(ball, zero);
  const RampResult path = FollowGroundedRamp(ball, zero, start, forces, ClosedFaceNodes(ball, kFace),
                                             GroundContact::kSliding, OnFace(), {.record_points = true});
  ASSERT_TRUE(path.smooth) << path.message;
  EXPECT_GE(path.steps, 2);
  EXPECT_LT(AlignedMaxDistance(path.end_positions, GroundedSolve(ball, forces, start)), 1e-6);
  ASSERT_TRUE(std::isfinite(path.tipping_fraction));
  EXPECT_GT(path.tipping_fraction, 0.0);
  EXPECT_LT(path.tipping_fraction, 1.0);
  // The grounded score at the tipping point is zero (cold solve at λ*, and the recorded shape).
  const double at = path.tipping_fraction;
  EXPECT_NEAR(Evaluate(ball, GroundedSolve(ball, at * forces, start), OnFace()).score, 0.0, 1e-6);
  ASSERT_EQ(path.tipping_positions.cols(), 12);
  EXPECT_NEAR(Evaluate(ball, path.tipping_positions, OnFace()).score, 0.0, 1e-6);
  EXPECT_LT(path.tipping_slope, 0);
  // Gravity pulls the loaded CoM towards the edge: the robot tips earlier on the ramp than the
  // weightless one.
  const Structure weightless = SixStrutBall({.rod_mass = 0.3});
  const Positions octahedron =
      NewtonSolver({.residual_tolerance = 1e-10}).Solve(weightless, zero).positions;
  const RampResult free = FollowRamp(weightless, zero, octahedron, forces, OnFace());
  ASSERT_TRUE(std::isfinite(free.tipping_fraction));
  EXPECT_LT(path.tipping_fraction, free.tipping_fraction);
  for (const RampPoint& p : path.points) EXPECT_GT(p.rod_gap, 0);
  // The stroke on the ground: each cable's extremes over the recorded points, by brute force.
  ExpectStrokeIsTheLengthsAtTheRecordedPoints(ball, path);
}

TEST(GroundedStepCheck, LightPaperStyleStepLandsOnThePredictedFaceAndIsViable) {
  const Structure ball = HeavyBall(0.1);
  const Eigen::VectorXd forces = PaperStyleForces();
  StepCheckOptions options;
  options.evaluation = OnFace();
  options.robustness.samples = 0;
  const StepChecker checker(ball, options);
  const Positions answer = GroundedSolve(ball, forces, checker.start_positions());
  const StepReport r = checker.Check(forces, answer);
  EXPECT_TRUE(r.passed) << r.Reason();
  EXPECT_TRUE(r.viability_checked);
  EXPECT_TRUE(r.viable) << r.viability_message;
  EXPECT_LT(r.branch_distance, 1e-6);
  // The grounded margins: at the answer and the smallest along the ramp, both stable.
  EXPECT_GT(r.stability_margin, 0);
  EXPECT_GT(r.path_min_stability_margin, 0);
  EXPECT_GE(r.stability_margin, (1 - 1e-6) * r.path_min_stability_margin);
  // The triangle checked is where the momentum-aware roll of the tipping-point shape rests: past
  // the quasi-static roll's touchdown triangle (2, 7, 5) the light robot rolls on to (2, 5, 8),
  // as MuJoCo does with this step on 0.3 kg rods (tests/simulate/step_verification_test.cc).
  ASSERT_LT(r.score, 0);
  const RampResult path = FollowGroundedRamp(ball, Eigen::VectorXd::Zero(24), checker.start_positions(),
                                             forces, ClosedFaceNodes(ball, kFace),
                                             GroundContact::kSliding, OnFace());
  const LandingPrediction landing = PredictLanding(ball, path.tipping_positions, r.face, r.edge);
  MomentumLandingOptions momentum;
  momentum.gravity = ball.mass_model().gravity.norm();
  const MomentumLandingPrediction rolled = PredictMomentumLanding(
      ball, path.tipping_positions, ball.closed_faces()[r.face].nodes, r.edge, momentum);
  EXPECT_EQ(r.viability_nodes, rolled.rest_nodes);
  EXPECT_GE(rolled.faces_passed, 1);
  EXPECT_NE(r.viability_nodes, landing.landing_nodes);
}

// Under gravity too, an error sample whose grounded ramp leaves the stroke is not valid: the
// same ramps (scores and cable extremes as without a stroke), the bounds the samples' own lower
// and upper quartiles of their shortest and longest cable.
TEST(GroundedStepCheck, SamplesWhoseGroundedRampsLeaveTheStrokeAreNotValid) {
  const Structure ball = HeavyBall(0.1);
  const Eigen::VectorXd forces = PaperStyleForces();
  StepCheckOptions options;
  options.evaluation = OnFace();
  options.robustness.actuator_error = 2.0;
  options.robustness.samples = 16;
  const StepChecker free_checker(ball, options);
  const Positions answer = GroundedSolve(ball, forces, free_checker.start_positions());
  const std::vector<RobustSample> free = free_checker.RobustSamples(forces, answer, false);
  std::vector<double> shortest, longest;
  for (const RobustSample& s : free) {
    ASSERT_TRUE(std::isfinite(s.min_cable_length) && std::isfinite(s.max_cable_length));
    shortest.push_back(s.min_cable_length);
    longest.push_back(s.max_cable_length);
  }
  std::sort(shortest.begin(), shortest.end());
  std::sort(longest.begin(), longest.end());
  options.min_cable_length = shortest[4];
  options.max_cable_length = longest[11];
  const std::vector<RobustSample> checked =
      StepChecker(ball, options).RobustSamples(forces, answer, false);
  ASSERT_EQ(checked.size(), free.size());
  int too_short = 0, too_long = 0;
  for (std::size_t i = 0; i < free.size(); ++i) {
    EXPECT_EQ(checked[i].score, free[i].score) << "sample " << i;
    const bool is_short = free[i].min_cable_length < shortest[4];
    const bool is_long = free[i].max_cable_length > longest[11];
    too_short += is_short;
    too_long += is_long;
    EXPECT_EQ(checked[i].valid, free[i].valid && !is_short && !is_long) << "sample " << i;
  }
  EXPECT_EQ(too_short, 4);
  EXPECT_EQ(too_long, 4);
}

// The MuJoCo finding: paper-style shapes stand on the face they land on only up to about
// 0.3-0.5 kg per rod. The statics on the landing face say so too.
TEST(GroundedStepCheck, PaperStyleStepWithHalfKilogramRodsCollapsesOnItsLandingFace) {
  const Structure ball = HeavyBall(0.5);
  const Eigen::VectorXd forces = PaperStyleForces();
  StepCheckOptions options;
  options.evaluation = OnFace();
  options.check_robustness = false;
  const StepChecker checker(ball, options);
  // The answer the ramp reaches (it tips: the landing is predicted from the tipping point).
  const RampResult path = FollowGroundedRamp(ball, Eigen::VectorXd::Zero(24), checker.start_positions(),
                                             forces, ClosedFaceNodes(ball, kFace),
                                             GroundContact::kSliding, OnFace());
  ASSERT_TRUE(path.completed) << path.message;
  const StepReport r = checker.Check(forces, path.end_positions);
  ASSERT_LT(r.score, 0);
  EXPECT_TRUE(r.viability_checked);
  EXPECT_FALSE(r.viable);
  EXPECT_NE(r.viability_message.find("collapses"), std::string::npos) << r.viability_message;
  EXPECT_FALSE(r.passed);
  bool named = false;
  for (const std::string& f : r.failures) named = named || f.rfind("viability: ", 0) == 0;
  EXPECT_TRUE(named) << r.Reason();
  // With 0.3 kg rods the same step lands standing.
  const Structure lighter = HeavyBall(0.3);
  const StepChecker light_checker(lighter, options);
  const RampResult light_path =
      FollowGroundedRamp(lighter, Eigen::VectorXd::Zero(24), light_checker.start_positions(), forces,
                         ClosedFaceNodes(lighter, kFace), GroundContact::kSliding, OnFace());
  const StepReport light = light_checker.Check(forces, light_path.end_positions);
  EXPECT_TRUE(light.viable) << light.viability_message;
  EXPECT_TRUE(light.passed) << light.Reason();
}

TEST(GroundedStabilityMargin, EqualsTheWeightlessMarginWithoutGravityWhenSliding) {
  // Without gravity the ground reacts with nothing and, sliding, a shape change that keeps the
  // support nodes on the ground is any shape change plus a rigid correction: the same margin as
  // the weightless one (an independent computation: reduced coordinates with a pinned gauge there,
  // the ground constraints' null space here).
  const Structure ball = SixStrutBall();
  const std::array<int, 3> nodes = ClosedFaceNodes(ball, kFace);
  for (double fraction : {0.0, 0.5, 1.0}) {
    const Eigen::VectorXd f = fraction * PaperStyleForces();
    const Positions x = NewtonSolver({.residual_tolerance = 1e-11}).Solve(ball, f).positions;
    const double weightless = StabilityMargin(ball, f, x);
    ASSERT_GT(weightless, 0) << fraction;
    const Positions placed = PlaceOnGround(ball, x, nodes);
    EXPECT_NEAR(GroundedStabilityMargin(ball, f, placed, nodes, GroundContact::kSliding),
                weightless, 1e-7 * weightless)
        << "fraction " << fraction;
    // Sticking also holds the support triangle's shape: a minimum over fewer shape changes.
    EXPECT_GT(GroundedStabilityMargin(ball, f, placed, nodes, GroundContact::kSticking),
              weightless * (1 + 1e-3))
        << "fraction " << fraction;
  }
}

TEST(GroundedStabilityMargin, AlongTheGroundedRampEqualsTheMarginAtColdGroundedSolves) {
  const Structure ball = HeavyBall(0.3);
  const Eigen::VectorXd zero = Eigen::VectorXd::Zero(24), forces = PaperStyleForces();
  const Positions start = GroundedSolve(ball, zero);
  const std::array<int, 3> nodes = ClosedFaceNodes(ball, kFace);
  const RampResult path = FollowGroundedRamp(ball, zero, start, forces, nodes,
                                             GroundContact::kSliding, OnFace(), {.record_points = true});
  ASSERT_TRUE(path.smooth) << path.message;
  double smallest = std::numeric_limits<double>::infinity();
  Positions from = start;
  for (const RampPoint& p : path.points) {
    const Eigen::VectorXd f = p.fraction * forces;
    from = GroundedSolve(ball, f, from);
    const double cold = GroundedStabilityMargin(ball, f, from, nodes, GroundContact::kSliding);
    EXPECT_GT(p.stability_margin, 0) << "fraction " << p.fraction;
    EXPECT_NEAR(p.stability_margin, cold, 1e-6 * cold) << "fraction " << p.fraction;
    smallest = std::min(smallest, p.stability_margin);
  }
  EXPECT_EQ(path.min_stability_margin, smallest);
  // Weight on the rods changes the margin: the same step without gravity is not the same number.
  const Structure weightless = SixStrutBall({.rod_mass = 0.3});
  const Positions octahedron =
      NewtonSolver({.residual_tolerance = 1e-10}).Solve(weightless, zero).positions;
  const RampResult free = FollowRamp(weightless, zero, octahedron, forces, OnFace());
  EXPECT_GT(std::abs(free.min_stability_margin - path.min_stability_margin),
            1e-3 * free.min_stability_margin);
}

// The ramp with several step settings (initial_step, max_step, min_step): ramp-wide steps, fine
// steps, a coarse min_step, a small first step.
std::vector<RampResult> RampsWithSeveralStepSettings(const Structure& ball,
                                                     const Eigen::VectorXd& forces) {
  const Eigen::VectorXd zero = Eigen::VectorXd::Zero(24);
  const Positions start = GroundedSolve(ball, zero);
  std::vector<RampResult> ramps;
  for (const auto& [first, largest, smallest] :
       {std::tuple{0.25, 0.5, 1e-4}, {1.0, 1.0, 1e-4}, {0.05, 0.05, 1e-5}, {0.5, 1.0, 1e-3},
        {0.01, 0.02, 1e-4}}) {
    RampOptions o;
    o.initial_step = first;
    o.max_step = largest;
    o.min_step = smallest;
    ramps.push_back(FollowGroundedRamp(ball, zero, start, forces, ClosedFaceNodes(ball, kFace),
                                       GroundContact::kSliding, OnFace(), o));
  }
  return ramps;
}

// Main's test (a step accepted within the last step's rate) called the 0.5 / 1 / 0.001 ramp a
// 2.2 mm snap at λ 0.9453; every setting now finds the 0.496 m fold at 0.9473.
TEST(FollowGroundedRamp, FoldIsOneSnapThroughAtTheSameFractionWhateverTheStepSizes) {
  for (const auto& [mass, forces, fold, jump] :
       {std::tuple{0.5, PaperStyleForces(), 0.94736, 0.4962}, {0.3, FoldForces(), 0.98698, 0.3316}}) {
    SCOPED_TRACE(mass);
    for (const RampResult& r : RampsWithSeveralStepSettings(HeavyBall(mass), forces)) {
      ASSERT_TRUE(r.completed) << r.message;
      ASSERT_EQ(r.snaps.size(), 1u) << r.message;
      EXPECT_NEAR(r.fold_fraction, fold, 2e-4);
      EXPECT_NEAR(r.max_jump, jump, 1e-3);
    }
  }
}

TEST(FollowGroundedRamp, PathWithoutAFoldIsSmoothWhateverTheStepSizes) {
  const Structure ball = HeavyBall(0.3);
  const std::vector<RampResult> ramps = RampsWithSeveralStepSettings(ball, PaperStyleForces());
  for (const RampResult& r : ramps) {
    ASSERT_TRUE(r.completed) << r.message;
    EXPECT_TRUE(r.smooth) << r.message;
    EXPECT_EQ(r.continued_branch_ends, 0);
    EXPECT_NEAR(r.tipping_fraction, ramps[0].tipping_fraction, 1e-6);
    EXPECT_LT(AlignedMaxDistance(r.end_positions, ramps[0].end_positions), 1e-6);
  }
}

// The ramp's tangent dx/dλ (GroundedSensitivity::PositionDerivative along the forces) against a
// central difference of two grounded solves 1e-6 apart in λ, on the way up to the folds of the two
// steps above (the robot still standing).
TEST(GroundedSensitivity, RampTangentIsTheCentralDifferenceOfTwoCorrectedPoints) {
  const Eigen::VectorXd zero = Eigen::VectorXd::Zero(24);
  for (const auto& [mass, forces] : {std::pair{0.05, FoldForces()}, {0.5, PaperStyleForces()}}) {
    const Structure ball = HeavyBall(mass);
    const std::array<int, 3> nodes = ClosedFaceNodes(ball, kFace);
    Positions at = GroundedSolve(ball, zero);
    for (double lambda : {0.3, 0.6, 0.9, 0.94}) {
      at = GroundedSolve(ball, lambda * forces, at);
      const GroundedSensitivity sensitivity(ball, lambda * forces, at, nodes, GroundContact::kSliding);
      ASSERT_TRUE(sensitivity.nonsingular());
      const Positions tangent = sensitivity.PositionDerivative(forces);
      const double e = 1e-6;
      const Positions difference = (GroundedSolve(ball, (lambda + e) * forces, at) -
                                    GroundedSolve(ball, (lambda - e) * forces, at)) / (2 * e);
      EXPECT_LT((tangent - difference).colwise().norm().maxCoeff(),
                1e-6 * difference.colwise().norm().maxCoeff())
          << "mass " << mass << " kg, λ " << lambda;
    }
  }
  const Structure ball = HeavyBall(0.3);
  const GroundedSensitivity s(ball, zero, GroundedSolve(ball, zero), ClosedFaceNodes(ball, kFace),
                              GroundContact::kSliding);
  EXPECT_THROW(s.PositionDerivative(Eigen::VectorXd::Zero(23)), std::invalid_argument);
}

TEST(GroundedStabilityMargin, BadSupportNodesAreRefused) {
  const Structure ball = HeavyBall(0.3);
  const Positions x = ball.initial_positions();
  EXPECT_THROW(GroundedStabilityMargin(ball, Eigen::VectorXd::Zero(24), x, {0, 0, 1},
                                       GroundContact::kSliding),
               std::invalid_argument);
  EXPECT_THROW(GroundedStabilityMargin(ball, Eigen::VectorXd::Zero(23), x, ClosedFaceNodes(ball, 0),
                                       GroundContact::kSliding),
               std::invalid_argument);
}

TEST(GroundedStepCheck, GravityWithoutASupportFaceIsRefused) {
  EXPECT_THROW(StepChecker(HeavyBall(0.1), {}), std::invalid_argument);
}

}  // namespace
}  // namespace tensegrity
