#include "step/step_check.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <limits>
#include <stdexcept>
#include <string>
#include <tuple>
#include <vector>

#include "formfind/dynamic_relaxation.h"
#include "formfind/evaluation.h"
#include "formfind/landing.h"
#include "formfind/statics.h"
#include "optim/newton_solver.h"
#include "step/ramp_stroke.h"
#include "step/step_forces.h"

namespace tensegrity {
namespace {

using step_test::ExpectStrokeIsTheLengthsAtTheRecordedPoints;
using step_test::FoldForces;
using step_test::PaperStyleForces;

const Structure& Ball() {
  static const Structure ball = SixStrutBall();
  return ball;
}

Positions Solve(const Eigen::VectorXd& forces) {
  const EquilibriumResult eq = NewtonSolver({.residual_tolerance = 1e-10}).Solve(Ball(), forces);
  EXPECT_TRUE(eq.converged()) << eq.message;
  return eq.positions;
}



// nlopt:LD_SLSQP, 2000 solves, seed 11 on main with the default dr solver: −0.333 m; Newton from
// the icosahedron (and the ramp) gives +0.014 m for the same forces.
Eigen::VectorXd TwoBranchForces() {
  Eigen::VectorXd f(24);
  f << 1.3672362819612164e-09, 44.99999949740481, 44.99999718448811, 42.19658656416091,
      44.999999078804166, 9.268797202940278e-08, 44.99999999872676, 1.326600322671852e-07,
      1.0497612197609715e-07, 4.779563463294396e-06, 1.74479422136308e-05, 2.3837682014772863,
      44.99999999801486, 5.909715456540237e-10, 2.9311890996654942e-06, 30.813916630602705,
      44.994980008336555, 0.014091017504278859, 0.00853388426659531, 2.942754964602387e-10,
      6.366717273805671e-09, 6.561988579303468, 24.038366905885493, 44.99998602551126;
  return f;
}

TEST(Standing, ExpandedOctahedronStandsOnEveryClosedFace) {
  const Positions octahedron = Solve(Eigen::VectorXd::Zero(24));
  for (int face = 0; face < 8; ++face) {
    const StandingResult s = CheckStanding(Ball(), octahedron, face, 0.00635);
    EXPECT_TRUE(s.standing) << "face " << face;
    EXPECT_GT(s.min_node_height, 0.1);
    EXPECT_GT(s.center_of_mass_height, 0.1);
  }
}

TEST(Standing, NodeUnderTheSupportPlaneIsRefusedAndNamed) {
  Positions shape = Solve(Eigen::VectorXd::Zero(24));
  const int face = 2;
  const Face& f = Ball().closed_faces()[face];
  const StandingResult before = CheckStanding(Ball(), shape, face, 0.00635);
  ASSERT_TRUE(before.standing);
  // Push the lowest node 16 mm through the plane (the nlopt:LD_SLSQP seed 3 answer).
  const Eigen::Vector3d a = shape.col(f.nodes[0]);
  Eigen::Vector3d normal =
      (shape.col(f.nodes[1]) - a).cross(shape.col(f.nodes[2]) - a).normalized();
  if (normal.dot(CenterOfMass(Ball(), shape) - a) < 0) normal = -normal;
  const int node = before.lowest_node;
  shape.col(node) -= (normal.dot(shape.col(node) - a) + 0.016) * normal;
  const StandingResult after = CheckStanding(Ball(), shape, face, 0.00635);
  EXPECT_FALSE(after.standing);
  EXPECT_EQ(after.lowest_node, node);
  EXPECT_NEAR(after.min_node_height, -0.016, 0.002);  // the CoM moved a little with the node
  // A node just above the plane but within the rod radius is refused too.
  shape.col(node) += 0.019 * normal;
  const StandingResult close = CheckStanding(Ball(), shape, face, 0.00635);
  EXPECT_GT(close.min_node_height, 0);
  EXPECT_LT(close.min_node_height, 0.00635);
  EXPECT_FALSE(close.standing);
}

TEST(Standing, RejectsFaceOutOfRange) {
  const Positions shape = Ball().initial_positions();
  EXPECT_THROW(CheckStanding(Ball(), shape, 8, 0.0), std::invalid_argument);
  EXPECT_THROW(CheckStanding(Ball(), shape, 0, std::nan("")), std::invalid_argument);
}

TEST(StabilityMargin, PositiveAtTheExpandedOctahedronAndIndependentOfPlacement) {
  const Eigen::VectorXd zero = Eigen::VectorXd::Zero(24);
  const Positions octahedron = Solve(zero);
  const double margin = StabilityMargin(Ball(), zero, octahedron);
  EXPECT_GT(margin, 1.0);
  // A rigid motion changes the gauge's pinned coordinates, not the margin.
  const Eigen::Matrix3d rotation =
      Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix();
  const Positions moved = (rotation * octahedron).colwise() + Eigen::Vector3d(0.3, -1.0, 2.0);
  EXPECT_NEAR(StabilityMargin(Ball(), zero, moved), margin, 1e-8 * margin);
}

TEST(FollowRamp, AgreesWithColdSolvesWhereThePathHasNoFold) {
  const Eigen::VectorXd zero = Eigen::VectorXd::Zero(24);
  const Positions octahedron = Solve(zero);
  const Eigen::VectorXd forces = PaperStyleForces();
  for (double fraction : {0.3, 0.6, 1.0}) {
    const RampResult path = FollowRamp(Ball(), zero, octahedron, fraction * forces);
    ASSERT_TRUE(path.smooth) << path.message;
    EXPECT_GE(path.steps, 2);
    const Positions cold = Solve(fraction * forces);
    EXPECT_LT(AlignedMaxDistance(path.end_positions, cold), 1e-7) << "fraction " << fraction;
  }
}

TEST(FollowRamp, PathResidualToleranceIsZeroOrBetweenTheResidualToleranceAndAMillinewton) {
  for (double fine : {0.0, 1e-8, 1e-5, 1e-3}) {
    RampOptions o;
    o.path_residual_tolerance = fine;
    std::string why;
    EXPECT_TRUE(o.IsValid(&why)) << fine << ": " << why;
  }
  for (double bad : {1e-9, -1e-5, 2e-3, std::nan(""), std::numeric_limits<double>::infinity()}) {
    RampOptions o;
    o.path_residual_tolerance = bad;
    std::string why;
    EXPECT_FALSE(o.IsValid(&why)) << bad;
    EXPECT_NE(why.find("path_residual_tolerance = "), std::string::npos) << why;
    EXPECT_NE(why.find("[residual_tolerance, 1e-3]"), std::string::npos) << why;
  }
}

// The path's points converged to a looser tolerance (the robustness samples' 1e-5 N) change
// neither the path's verdicts nor, beyond the end's own tolerance, where it ends and tips.
TEST(FollowRamp, LooserPathToleranceEndsAndTipsWhereTheTightOneDoes) {
  const Eigen::VectorXd zero = Eigen::VectorXd::Zero(24);
  const Positions octahedron = Solve(zero);
  for (const Eigen::VectorXd& forces : {PaperStyleForces(), TwoBranchForces()}) {
    const RampResult tight = FollowRamp(Ball(), zero, octahedron, forces);
    RampOptions loose_options;
    loose_options.path_residual_tolerance = 1e-5;
    const RampResult loose = FollowRamp(Ball(), zero, octahedron, forces, {}, loose_options);
    ASSERT_TRUE(tight.completed) << tight.message;
    ASSERT_TRUE(loose.completed) << loose.message;
    EXPECT_EQ(loose.smooth, tight.smooth);
    EXPECT_EQ(loose.snaps.size(), tight.snaps.size());
    // Both ends converged to 1e-8 N: within 1e-8 N over the softest stiffness (> 1 N/m).
    EXPECT_LT(AlignedMaxDistance(loose.end_positions, tight.end_positions), 1e-8);
    EXPECT_NEAR(loose.end_evaluation.score, tight.end_evaluation.score, 1e-8);
    EXPECT_EQ(std::isnan(loose.tipping_fraction), std::isnan(tight.tipping_fraction));
    if (!std::isnan(tight.tipping_fraction)) {
      EXPECT_NEAR(loose.tipping_fraction, tight.tipping_fraction, 1e-6);
    }
    EXPECT_NEAR(loose.min_rod_gap, tight.min_rod_gap, 1e-4);
  }
}

TEST(FollowRamp, TippingPointIsWhereAColdSolveScoresZeroWithItsSlope) {
  const Eigen::VectorXd zero = Eigen::VectorXd::Zero(24);
  const Eigen::VectorXd forces = PaperStyleForces();
  const RampResult path =
      FollowRamp(Ball(), zero, Solve(zero), forces, {}, {.record_points = true});
  ASSERT_TRUE(path.smooth) << path.message;
  ASSERT_TRUE(std::isfinite(path.tipping_fraction));
  EXPECT_GT(path.tipping_fraction, 0.5);
  EXPECT_LT(path.tipping_fraction, 1.0);
  EXPECT_FALSE(path.tipping_by_snap);
  const double at = path.tipping_fraction;
  EXPECT_NEAR(Evaluate(Ball(), Solve(at * forces)).score, 0.0, 1e-7);
  const double h = 1e-4;
  const double slope = (Evaluate(Ball(), Solve((at + h) * forces)).score -
                        Evaluate(Ball(), Solve((at - h) * forces)).score) /
                       (2 * h);
  EXPECT_LT(path.tipping_slope, 0);
  EXPECT_NEAR(path.tipping_slope, slope, 1e-3 * std::abs(slope));
  // The recorded points: λ increasing from 0 to 1, stable all along.
  ASSERT_GE(path.points.size(), 3u);
  EXPECT_EQ(path.points.front().fraction, 0.0);
  EXPECT_EQ(path.points.back().fraction, 1.0);
  for (const RampPoint& p : path.points) EXPECT_GT(p.stability_margin, 0);
}

TEST(FollowRamp, CableStrokeIsTheCableLengthsAtTheRecordedPointsThroughSnapsToo) {
  const Eigen::VectorXd zero = Eigen::VectorXd::Zero(24);
  for (const Eigen::VectorXd& forces : {PaperStyleForces(), FoldForces()}) {
    const RampResult path =
        FollowRamp(Ball(), zero, Solve(zero), forces, {}, {.record_points = true});
    ASSERT_TRUE(path.completed) << path.message;
    ExpectStrokeIsTheLengthsAtTheRecordedPoints(Ball(), path);
  }
  // The fold's ramp has a snap: its landed points are among the recorded ones.
  EXPECT_FALSE(FollowRamp(Ball(), zero, Solve(zero), FoldForces()).smooth);
}

TEST(StepCheck, PaperStyleStepPassesEveryCheck) {
  const Eigen::VectorXd forces = PaperStyleForces();
  const StepReport r = CheckStep(Ball(), forces, Solve(forces), {.robustness = {.samples = 0}});
  EXPECT_TRUE(r.passed) << r.Reason();
  EXPECT_TRUE(r.standing_checked && r.reachability_checked && r.robustness_checked);
  EXPECT_TRUE(r.standing);
  EXPECT_TRUE(r.reachable);
  EXPECT_LT(r.branch_distance, 1e-6);
  EXPECT_EQ(r.snaps, 0);
  EXPECT_GT(r.path_min_stability_margin, 0);
  EXPECT_GT(r.path_min_rod_gap, 0);
  EXPECT_NEAR(r.reachable_score, r.score, 1e-8);
  EXPECT_LT(r.min_length_over_rest, r.max_length_over_rest);
}

TEST(StepCheck, LandingIsPredictedFromTheTippingPointShapeNotFromZeroActuation) {
  const Eigen::VectorXd forces = PaperStyleForces();
  const StepReport r = CheckStep(Ball(), forces, Solve(forces), {.robustness = {.samples = 0}});
  ASSERT_TRUE(r.landing.has_value());
  // The same prediction from a cold solve at the tipping fraction (an independent shape).
  const Positions at_tipping = Solve(r.tipping_fraction * forces);
  const Evaluation ev = Evaluate(Ball(), at_tipping);
  EXPECT_NEAR(ev.score, 0.0, 1e-6);
  const LandingPrediction cold = PredictLanding(Ball(), at_tipping, ev.face, ev.edge);
  EXPECT_EQ(r.landing->landing_nodes, cold.landing_nodes);
  EXPECT_EQ(r.landing->landing_is_closed_face, cold.landing_is_closed_face);
  EXPECT_NEAR(r.landing->rotation_angle, cold.rotation_angle, 1e-6);
  EXPECT_NEAR((r.landing->com_ground_displacement - cold.com_ground_displacement).norm(), 0, 1e-6);
  // It rolls over the step's face and edge; the tipping shape is not the expanded octahedron, so
  // the roll differs from the zero-actuation hull's.
  const Face& face = Ball().closed_faces()[r.face];
  EXPECT_EQ(r.landing->tipping_edge[0], face.nodes[r.edge]);
  EXPECT_EQ(r.landing->tipping_edge[1], face.nodes[(r.edge + 1) % 3]);
  const LandingPrediction zero =
      PredictLanding(Ball(), Solve(Eigen::VectorXd::Zero(24)), r.face, r.edge);
  EXPECT_GT(std::abs(r.landing->rotation_angle - zero.rotation_angle), 1e-3);
  // No ramp, no landing.
  const StepReport off = CheckStep(Ball(), forces, Solve(forces),
                                   {.check_reachability = false, .check_robustness = false});
  EXPECT_FALSE(off.landing.has_value());
}

// A continuous path that moves more than snap_distance within min_step (here made so by a coarse
// min_step of 0.01 and a corrector that rejects every correction, so that every step ends at the
// branch-end test): the landing just past each end lies on the path (consistent with the branch
// end, or within snap_distance of the located end), so it is no snap-through, and the ramp ends on
// the cold solve's equilibrium. (The fixed-distance test called it a snap.)
TEST(FollowRamp, SteepButContinuousPathIsNotASnapThroughWhateverTheSmallestStep) {
  const Eigen::VectorXd zero = Eigen::VectorXd::Zero(24);
  const Eigen::VectorXd forces = PaperStyleForces();
  const RampOptions coarse{.initial_step = 0.01,
                           .max_step = 0.01,
                           .min_step = 0.01,
                           .max_correction_ratio = 1e-9,
                           .corrector_floor = 0,
                           .snap_distance = 1e-3};
  const RampResult path = FollowRamp(Ball(), zero, Solve(zero), forces, {}, coarse);
  EXPECT_TRUE(path.completed) << path.message;
  EXPECT_TRUE(path.smooth) << path.message;
  EXPECT_TRUE(path.snaps.empty());
  EXPECT_GT(path.continued_branch_ends, 10);  // the jumps over 2 min_step exceed snap_distance
  EXPECT_LT(AlignedMaxDistance(path.end_positions, Solve(forces)), 1e-7);
}

// A genuine fold (FoldForces' ramp) stays a snap-through, at the same fraction and with about the
// same jump (D + c√h: a finite jump as the step shrinks), for steps from one ramp-wide step down to
// min_step 1e-5: a first step over the whole ramp (whose corrector may land past the fold on the
// far branch) is caught by the consistency test. The steep-path allowance does not continue
// through it either.
TEST(FollowRamp, FoldIsASnapThroughAtTheSameFractionWhateverTheStepSequence) {
  const Eigen::VectorXd zero = Eigen::VectorXd::Zero(24);
  const Positions start = Solve(zero);
  const RampResult reference = FollowRamp(Ball(), zero, start, FoldForces());
  ASSERT_FALSE(reference.snaps.empty()) << reference.message;
  EXPECT_GT(reference.max_jump, 0.01);
  EXPECT_NEAR(reference.fold_fraction, 0.9985, 1e-4);
  for (double initial : {1.0, 0.5, 0.1}) {
    for (double min_step : {1e-3, 1e-4, 1e-5}) {
      const RampResult path =
          FollowRamp(Ball(), zero, start, FoldForces(), {},
                     {.initial_step = initial, .max_step = initial, .min_step = min_step});
      ASSERT_FALSE(path.snaps.empty()) << "initial " << initial << ", min_step " << min_step;
      EXPECT_FALSE(path.smooth);
      EXPECT_NEAR(path.fold_fraction, reference.fold_fraction, 2e-3);
      EXPECT_NEAR(path.snaps.front().jump, reference.snaps.front().jump,
                  0.25 * reference.snaps.front().jump);
    }
  }
  const RampResult coarse =
      FollowRamp(Ball(), zero, start, FoldForces(), {},
                 {.initial_step = 0.01, .max_step = 0.01, .min_step = 0.01,
                  .max_correction_ratio = 1e-9, .corrector_floor = 0});
  ASSERT_FALSE(coarse.snaps.empty()) << coarse.message;
  EXPECT_GT(coarse.max_jump, 0.01);
}

// The seed-4 robust search's candidate of rank 6 (45 N on cables 0, 7, 11, 19 and 20): its ramp
// folds near λ 0.910 and jumps about 54 mm. Main's ramp called it smooth: a long accepted step
// with a steep predictor let the corrector land past the fold on the other branch (within the
// allowed correction). Every step sequence (one step over the whole ramp included) finds it.
TEST(FollowRamp, LongStepAcrossAFoldIsASnapThroughWhateverTheStepSizes) {
  Eigen::VectorXd forces = Eigen::VectorXd::Zero(24);
  for (int c : {0, 7, 11, 19, 20}) forces[c] = 45.0;
  const Eigen::VectorXd zero = Eigen::VectorXd::Zero(24);
  const Positions start = Solve(zero);
  for (double initial : {1.0, 0.5, 0.25, 0.05}) {
    const RampResult path = FollowRamp(Ball(), zero, start, forces, {},
                                       {.initial_step = initial, .max_step = initial});
    ASSERT_FALSE(path.snaps.empty()) << "initial " << initial << ": " << path.message;
    EXPECT_FALSE(path.smooth);
    EXPECT_NEAR(path.fold_fraction, 0.9101, 1e-3) << initial;
    EXPECT_GT(path.snaps.front().jump, 0.04) << initial;
    EXPECT_LT(path.snaps.front().jump, 0.07) << initial;
  }
}

TEST(StepCheck, StepJustPastASnapThroughIsNotReachableWithTheRampFraction) {
  const Eigen::VectorXd forces = FoldForces();
  const Positions answer = Solve(forces);  // the project's solvers from the icosahedron
  const StepReport r = CheckStep(Ball(), forces, answer, {.robustness = {.samples = 0}});
  EXPECT_FALSE(r.passed);
  EXPECT_FALSE(r.reachable);
  EXPECT_GE(r.snaps, 1);
  EXPECT_GT(r.snap_jump, 0.01);
  EXPECT_GT(r.fold_fraction, 0.9);
  EXPECT_LT(r.fold_fraction, 1.0);
  EXPECT_NE(r.Reason().find("snap-through at fraction"), std::string::npos) << r.Reason();
}

// The checker corrects the ramp's start (and its exact margin) once and shares it with every
// ramp: the reachability check reports bit for bit what FollowRamp from the same start gives, on
// a smooth ramp and on one with a snap-through, for two steps checked by one checker.
TEST(StepCheck, ReachabilityFromTheSharedStartIsFollowRampBitForBit) {
  const StepChecker checker(Ball(), {.robustness = {.samples = 0}});
  for (const Eigen::VectorXd& forces : {PaperStyleForces(), FoldForces()}) {
    const Positions answer = Solve(forces);
    const StepReport r = checker.Check(forces, answer);
    RampOptions ramp = checker.options().ramp;
    ramp.standing_face = Evaluate(Ball(), answer).face;
    ramp.min_node_height = checker.min_node_height();
    const RampResult path = FollowRamp(Ball(), checker.start_actuation(),
                                       checker.start_positions(), forces, {}, ramp);
    EXPECT_EQ(r.path_steps, path.steps);
    EXPECT_EQ(r.path_rejected_steps, path.rejected_steps);
    EXPECT_EQ(r.path_corrector_iterations, path.corrector_iterations);
    EXPECT_EQ(r.path_min_stability_margin, path.min_stability_margin);
    EXPECT_EQ(r.path_min_margin_fraction, path.min_margin_fraction);
    EXPECT_EQ(r.path_min_rod_gap, path.min_rod_gap);
    // The stroke over every cable (no stroke_cables given): the ramp's per-cable extremes.
    Eigen::Index shortest = -1, longest = -1;
    EXPECT_EQ(r.path_min_cable_length, path.cable_min_length.minCoeff(&shortest));
    EXPECT_EQ(r.path_max_cable_length, path.cable_max_length.maxCoeff(&longest));
    EXPECT_EQ(r.path_min_cable, shortest);
    EXPECT_EQ(r.path_max_cable, longest);
    EXPECT_EQ(r.path_min_cable_fraction, path.cable_min_length_fraction[shortest]);
    EXPECT_EQ(r.path_max_cable_fraction, path.cable_max_length_fraction[longest]);
    // The ramp's end is the answer (to the corrector's tolerance).
    EXPECT_LE(r.path_min_cable_length, r.min_cable_length + 1e-8);
    EXPECT_GE(r.path_max_cable_length, r.max_cable_length - 1e-8);
    EXPECT_EQ(r.reachable_score, path.end_evaluation.score);
    EXPECT_EQ(r.snaps, static_cast<int>(path.snaps.size()));
    EXPECT_TRUE(r.snaps == 0 || r.fold_fraction == path.fold_fraction);
    EXPECT_TRUE(std::isnan(r.tipping_fraction) ? std::isnan(path.tipping_fraction)
                                               : r.tipping_fraction == path.tipping_fraction);
  }
}

// The paper-style ramp from rest: cable 7 is 0.4225 m at rest and 0.4262 m at the answer but
// 0.4211 m at λ = 0.25 (the first step): a stroke from 0.422 m holds at both ends, not on the way.
TEST(StepCheck, RampThatLeavesTheStrokeBetweenItsEndsIsFlaggedWithTheCableAndFraction) {
  const Eigen::VectorXd forces = PaperStyleForces();
  const Positions answer = Solve(forces);
  StepCheckOptions options{.robustness = {.samples = 0}};
  options.min_cable_length = 0.422;
  options.stroke_cables = {7};
  const StepReport r = CheckStep(Ball(), forces, answer, options);
  EXPECT_GE(r.min_cable_length, 0.422);  // the answer and the rest state are within the stroke
  const Positions rest = Solve(Eigen::VectorXd::Zero(24));
  EXPECT_GE((rest.col(Ball().cable(7).node_a) - rest.col(Ball().cable(7).node_b)).norm(), 0.422);
  EXPECT_FALSE(r.passed);
  EXPECT_FALSE(r.reachable);
  EXPECT_EQ(r.path_min_cable, 7);
  EXPECT_EQ(r.path_max_cable, 7);
  EXPECT_LT(r.path_min_cable_length, 0.422);
  EXPECT_EQ(r.path_min_cable_fraction, 0.25);
  ASSERT_EQ(r.failures.size(), 1u) << r.Reason();
  EXPECT_EQ(r.failures[0].rfind("reachability: " + Ball().CableLabel(7) + " is 0.421", 0), 0u)
      << r.failures[0];
  EXPECT_NE(r.failures[0].find("at fraction 0.25 of the ramp; the stroke is [0.422, -] m"),
            std::string::npos)
      << r.failures[0];
  // Every cable, within the stroke the answer and the rest state span: the path stays inside.
  options.stroke_cables.clear();
  options.min_cable_length = 0.34;
  options.max_cable_length = 0.48;
  const StepReport spanned = CheckStep(Ball(), forces, answer, options);
  EXPECT_TRUE(spanned.passed) << spanned.Reason();
  EXPECT_LT(spanned.path_min_cable_length, 0.35);  // cable 1 at the answer: 0.3487 m
  EXPECT_GT(spanned.path_max_cable_length, 0.47);  // cable 8 at the answer: 0.4770 m
  // Without bounds the extremes are reported and nothing is checked.
  const StepReport unbounded = CheckStep(Ball(), forces, answer, {.robustness = {.samples = 0}});
  EXPECT_TRUE(unbounded.passed) << unbounded.Reason();
  EXPECT_EQ(unbounded.path_min_cable_length, spanned.path_min_cable_length);
  EXPECT_EQ(unbounded.path_max_cable_fraction, 1.0);
}

// An answer outside the stroke fails at the answer, once: the ramp that ends there is not
// flagged again for the same bound.
TEST(StepCheck, AnswerOutsideTheStrokeFailsOnceNamingTheCable) {
  const Eigen::VectorXd forces = PaperStyleForces();
  StepCheckOptions options{.robustness = {.samples = 0}};
  options.max_cable_length = 0.47;  // cable 8 at the answer: 0.4770 m
  const StepReport r = CheckStep(Ball(), forces, Solve(forces), options);
  EXPECT_FALSE(r.passed);
  ASSERT_EQ(r.failures.size(), 1u) << r.Reason();
  EXPECT_EQ(r.failures[0], "stroke: " + Ball().CableLabel(8) +
                               " is 0.477 m long at the answer; the stroke is [-, 0.47] m");
  EXPECT_TRUE(r.reachable);  // the ramp itself is fine
}

TEST(StepCheck, StrokeBoundsAndCablesAreValidatedNamingTheField) {
  const double kNaN = std::numeric_limits<double>::quiet_NaN();
  for (const auto& [lo, hi, field] :
       {std::tuple<double, double, const char*>{-0.1, kNaN, "min_cable_length = -0.1"},
        {kNaN, 0.0, "max_cable_length = 0"},
        {std::numeric_limits<double>::infinity(), kNaN, "min_cable_length = inf"},
        {0.5, 0.4, "min_cable_length = 0.5 m > max_cable_length = 0.4 m"}}) {
    StepCheckOptions o;
    o.min_cable_length = lo;
    o.max_cable_length = hi;
    std::string why;
    EXPECT_FALSE(o.IsValid(&why)) << field;
    EXPECT_NE(why.find(field), std::string::npos) << why;
  }
  for (const auto& [cables, message] :
       {std::pair<std::vector<int>, const char*>{{3, 24}, "stroke_cables[1] = 24; must be a cable"},
        {{-1}, "stroke_cables[0] = -1; must be a cable"},
        {{5, 5}, "stroke_cables[1] = 5 is listed twice"}}) {
    StepCheckOptions o;
    o.stroke_cables = cables;
    try {
      StepChecker checker(Ball(), o);
      ADD_FAILURE() << message << ": no exception";
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find(message), std::string::npos) << e.what();
    }
  }
}

TEST(StepCheck, DynamicRelaxationAnswerOnAnotherBranchIsNotReachable) {
  const Eigen::VectorXd forces = TwoBranchForces();
  const EquilibriumResult dr = DynamicRelaxation().Solve(Ball(), forces);
  ASSERT_TRUE(dr.converged()) << dr.message;
  ASSERT_LT(Evaluate(Ball(), dr.positions).score, -0.3);  // the issue's −0.333 m
  const StepReport r = CheckStep(Ball(), forces, dr.positions, {.robustness = {.samples = 0}});
  EXPECT_FALSE(r.reachable);
  EXPECT_EQ(r.snaps, 0);  // the ramp itself is smooth: it just ends elsewhere
  EXPECT_GT(r.branch_distance, 0.05);
  EXPECT_NEAR(r.reachable_score, 0.014, 0.001);
  EXPECT_NE(r.Reason().find("not reachable: the solver's equilibrium is another branch"),
            std::string::npos)
      << r.Reason();
  // Newton's answer for the same forces is the reachable one.
  const StepReport newton =
      CheckStep(Ball(), forces, Solve(forces), {.robustness = {.samples = 0}});
  EXPECT_TRUE(newton.reachable) << newton.Reason();
}

TEST(FollowRamp, MarginsAlongThePathEqualExactOnesAtColdSolves) {
  const Eigen::VectorXd zero = Eigen::VectorXd::Zero(24);
  const Eigen::VectorXd forces = PaperStyleForces();
  const RampResult path =
      FollowRamp(Ball(), zero, Solve(zero), forces, {}, {.record_points = true});
  ASSERT_TRUE(path.smooth);
  double smallest = std::numeric_limits<double>::infinity();
  for (const RampPoint& p : path.points) {
    const Eigen::VectorXd f = p.fraction * forces;
    const double exact = StabilityMargin(Ball(), f, Solve(f));
    EXPECT_NEAR(p.stability_margin, exact, 2e-3 * exact) << "fraction " << p.fraction;
    smallest = std::min(smallest, p.stability_margin);
  }
  EXPECT_EQ(path.min_stability_margin, smallest);
}

TEST(StepCheck, RobustScoreEqualsNominalAtZeroError) {
  const Eigen::VectorXd forces = PaperStyleForces();
  const StepReport r = CheckStep(Ball(), forces, Solve(forces),
                                 {.robustness = {.actuator_error = 0.0, .samples = 4}});
  EXPECT_EQ(r.robust_samples, 4);
  EXPECT_NEAR(r.robust_bound, r.score, 1e-12);
  EXPECT_NEAR(r.robust_p95, r.score, 1e-8);
  EXPECT_NEAR(r.robust_median, r.score, 1e-8);
  EXPECT_EQ(r.robust_same_edge_fraction, 1.0);
  EXPECT_EQ(r.robust_valid_fraction, 1.0);
  EXPECT_EQ(r.robust_valid_p95, r.robust_p95);
}

TEST(StepCheck, ValidPercentileCountsSamplesThatSnapAsFailures) {
  // An answer of nlopt:LD_SLSQP on the scenario-robust objective before its scenarios had to be
  // stable (seed 5, 2,000 solves, score −0.067 m): it sits 1-3 % of the ramp before a fold, so
  // about a third of ±2 N errors snap at the end of the ramp to a shape with rods through each
  // other, whose score (−0.31 m) is "better" than the answer's.
  Eigen::VectorXd forces(24);
  forces << 45, 45, 42.479755906810034, 45, 45, 0, 1.4545420072011663, 0, 2.0700213989292306,
      44.999999999918096, 22.04933525381153, 0, 0.9040111571991378, 10.783433536086836, 45, 0, 0,
      0, 45, 0, 0, 45, 45, 0;
  const StepReport r = CheckStep(Ball(), forces, Solve(forces),
                                 {.check_standing = false,
                                  .check_reachability = false,
                                  .robustness = {.actuator_error = 2.0, .samples = 40}});
  ASSERT_EQ(r.robust_samples, 40);
  EXPECT_LT(r.robust_valid_fraction, 0.9);
  EXPECT_LT(r.robust_p95, 0.0);  // the plain percentile still looks like a robust step
  EXPECT_EQ(r.robust_valid_p95, std::numeric_limits<double>::infinity());
  // ... but the step fails, naming how many samples stayed valid.
  EXPECT_FALSE(r.passed);
  const int valid = static_cast<int>(std::lround(r.robust_valid_fraction * 40));
  const std::string expected = "robustness: " + std::to_string(valid) + " of 40 error samples";
  bool named = false;
  for (const std::string& f : r.failures) named = named || f.rfind(expected, 0) == 0;
  EXPECT_TRUE(named) << r.Reason();
  // With the rule at exactly the valid fraction it holds (and nothing else fails here).
  const StepReport at = CheckStep(Ball(), forces, Solve(forces),
                                  {.check_standing = false,
                                   .check_reachability = false,
                                   .robustness = {.actuator_error = 2.0,
                                                  .samples = 40,
                                                  .min_valid_fraction = valid / 40.0}});
  EXPECT_TRUE(at.passed) << at.Reason();
}

TEST(StepCheck, MinValidFractionOutsideTheUnitIntervalIsRefused) {
  for (double bad : {-0.1, 1.5, std::nan("")}) {
    StepCheckOptions o;
    o.robustness.min_valid_fraction = bad;
    std::string why;
    EXPECT_FALSE(o.IsValid(&why)) << bad;
    EXPECT_NE(why.find("min_valid_fraction"), std::string::npos) << why;
  }
}

TEST(StepCheck, NegativeOrInfiniteMinNodeHeightIsRefusedAndNaNMeansTheRodRadius) {
  for (double bad : {-0.01, -std::numeric_limits<double>::infinity(),
                     std::numeric_limits<double>::infinity()}) {
    StepCheckOptions o;
    o.min_node_height = bad;
    std::string why;
    EXPECT_FALSE(o.IsValid(&why)) << bad;
    EXPECT_NE(why.find("min_node_height"), std::string::npos) << why;
  }
  for (double fine : {std::nan(""), 0.0, 0.01}) {
    StepCheckOptions o;
    o.min_node_height = fine;
    std::string why;
    EXPECT_TRUE(o.IsValid(&why)) << fine << ": " << why;
  }
}

// Every warm-started sample (RobustnessOptions::warm_start) against the independent plain ramp of
// the same perturbation: the score within 1e-9 m and the same flags, for a smooth answer and for
// one whose ramp (and a share of the samples' ramps) has a fold.
void ExpectWarmSamplesEqualPlainRamps(const Eigen::VectorXd& forces, int samples, int* snapped,
                                      double stiffness_error = 0.02,
                                      double rest_length_error = 0.002, std::uint64_t seed = 5,
                                      int* warm_landed = nullptr) {
  StepCheckOptions options;
  options.robustness.actuator_error = 2.0;
  options.robustness.stiffness_error = stiffness_error;
  options.robustness.rest_length_error = rest_length_error;
  options.robustness.samples = samples;
  options.robustness.seed = seed;
  const StepChecker checker(Ball(), options);
  const Positions answer = Solve(forces);
  const std::vector<RobustSample> warm = checker.RobustSamples(forces, answer, true);
  const std::vector<RobustSample> plain = checker.RobustSamples(forces, answer, false);
  ASSERT_EQ(warm.size(), static_cast<std::size_t>(samples));
  ASSERT_EQ(plain.size(), warm.size());
  *snapped = 0;
  for (int i = 0; i < samples; ++i) {
    ASSERT_TRUE(std::isfinite(plain[i].score)) << "sample " << i;
    EXPECT_NEAR(warm[i].score, plain[i].score, 1e-9) << "sample " << i;
    EXPECT_EQ(warm[i].smooth, plain[i].smooth) << "sample " << i;
    EXPECT_EQ(warm[i].valid, plain[i].valid) << "sample " << i;
    EXPECT_EQ(warm[i].same_edge, plain[i].same_edge) << "sample " << i;
    *snapped += !plain[i].smooth;
    EXPECT_EQ(plain[i].warm_landings, 0) << "sample " << i;
    if (warm_landed) *warm_landed += warm[i].warm_landings > 0;
  }
}

// A stroke that the nominal ramp may meet but some error samples' ramps leave: those samples are
// not valid, with the same ramps (the same scores and cable extremes as without a stroke); the
// others keep their flags. The bounds are the samples' own lower and upper quartiles of their
// shortest and longest cable, so each side rules some samples out.
TEST(StepCheck, SamplesWhoseRampsLeaveTheStrokeAreNotValid) {
  const Eigen::VectorXd forces = PaperStyleForces();
  const Positions answer = Solve(forces);
  StepCheckOptions options;
  options.robustness.actuator_error = 2.0;
  options.robustness.stiffness_error = 0.02;
  options.robustness.rest_length_error = 0.002;
  options.robustness.samples = 16;
  options.robustness.seed = 5;
  const std::vector<RobustSample> free =
      StepChecker(Ball(), options).RobustSamples(forces, answer, true);
  std::vector<double> shortest, longest;
  for (const RobustSample& s : free) {
    ASSERT_TRUE(std::isfinite(s.score));
    ASSERT_TRUE(s.valid);
    // Every cable (no stroke_cables): the extremes bracket the ramp's end within its cables.
    ASSERT_TRUE(std::isfinite(s.min_cable_length) && std::isfinite(s.max_cable_length));
    EXPECT_GT(s.min_cable_length, 0.3);
    EXPECT_LT(s.max_cable_length, 0.5);
    shortest.push_back(s.min_cable_length);
    longest.push_back(s.max_cable_length);
  }
  std::sort(shortest.begin(), shortest.end());
  std::sort(longest.begin(), longest.end());
  options.min_cable_length = shortest[4];
  options.max_cable_length = longest[11];
  const StepChecker bounded(Ball(), options);
  const std::vector<RobustSample> checked = bounded.RobustSamples(forces, answer, true);
  ASSERT_EQ(checked.size(), free.size());
  int too_short = 0, too_long = 0, valid = 0;
  for (std::size_t i = 0; i < free.size(); ++i) {
    EXPECT_EQ(checked[i].score, free[i].score) << "sample " << i;
    EXPECT_EQ(checked[i].min_cable_length, free[i].min_cable_length) << "sample " << i;
    EXPECT_EQ(checked[i].max_cable_length, free[i].max_cable_length) << "sample " << i;
    const bool is_short = free[i].min_cable_length < shortest[4];
    const bool is_long = free[i].max_cable_length > longest[11];
    too_short += is_short;
    too_long += is_long;
    EXPECT_EQ(checked[i].valid, !is_short && !is_long) << "sample " << i;
    valid += checked[i].valid;
  }
  EXPECT_EQ(too_short, 4);
  EXPECT_EQ(too_long, 4);
  // The step check counts them: the valid fraction and the robustness failure.
  const StepReport r = bounded.Check(forces, answer);
  EXPECT_EQ(r.robust_valid_fraction, valid / 16.0);
  EXPECT_LT(valid, 15);
  EXPECT_NE(r.Reason().find("leave the stroke on their ramps"), std::string::npos) << r.Reason();
}

TEST(StepCheck, WarmStartedSamplesGiveThePlainRampsScoresAndFlagsOnASmoothAnswer) {
  int snapped = 0;
  ExpectWarmSamplesEqualPlainRamps(PaperStyleForces(), 16, &snapped);
  EXPECT_EQ(snapped, 0);
}

TEST(StepCheck, WarmStartedSamplesGiveThePlainRampsScoresAndFlagsOnASoftVertexAnswer) {
  // The soft, flattened step the robust search finds for seed 4 (five cables at 45 N, the rest
  // slack-free at 0; path margin 6.8 N/m): its samples' branches end where cables go slack, which
  // a warm start that aims at the predicted slack point got wrong on 15 of 200 samples.
  Eigen::VectorXd forces = Eigen::VectorXd::Zero(24);
  for (int c : {0, 7, 16, 19, 20}) forces[c] = 45.0;
  int snapped = 0;
  ExpectWarmSamplesEqualPlainRamps(forces, 200, &snapped, 0.0, 0.0, 1);
}

TEST(StepCheck, WarmStartedSamplesGiveThePlainRampsScoresAndFlagsOnACrawlingAnswer) {
  // The answer of `search --strategy nlopt:LD_SLSQP --solver newton --objective robust
  // --max-evaluations 2000 --seed 4` on main at 3cd3ce6 (eight cables at 45 N, the rest at 0):
  // after cables go slack its samples' ramps crawl through λ 0.91-0.98 in steps of about 1e-3,
  // where the warm-started samples approach the slack switches at which a step failed and grow
  // their steps at the cubic rate of the consistency test (RampShortcuts::
  // approach_terminal_switch, cubic_step_growth) instead of the plain ramps' halving and
  // doubling: the same equilibria and flags.
  Eigen::VectorXd forces = Eigen::VectorXd::Zero(24);
  for (int c : {0, 5, 7, 10, 11, 16, 19, 20}) forces[c] = 45.0;
  int snapped = 0;
  ExpectWarmSamplesEqualPlainRamps(forces, 24, &snapped, 0.0, 0.0, 1);
}

TEST(StepCheck, WarmStartedSamplesGiveThePlainRampsScoresAndFlagsOnAnAnswerWithAFold) {
  int snapped = 0;
  int warm_landed = 0;
  // 40 samples: the 16 pilot samples and 24 that also try the pilots' landings.
  ExpectWarmSamplesEqualPlainRamps(FoldForces(), 40, &snapped, 0.02, 0.002, 5, &warm_landed);
  EXPECT_GT(snapped, 0);  // the comparison covers samples that snap
  EXPECT_LT(snapped, 40);  // and samples that do not
  // and samples whose landing was corrected from the nominal ramp's landed state (RampShortcuts::
  // landings) instead of the energy-descending solve: it must find the same equilibrium.
  EXPECT_GT(warm_landed, 0);
}

// The samples of the bench's robustness checker (no standing, no reachability, ±2 N, seed 1).
StepChecker SampleChecker(int samples, double stiffness_error = 0.0,
                          double rest_length_error = 0.0) {
  return StepChecker(Ball(), {.check_standing = false,
                              .check_reachability = false,
                              .robustness = {.actuator_error = 2.0,
                                             .stiffness_error = stiffness_error,
                                             .rest_length_error = rest_length_error,
                                             .samples = samples}});
}

// The soft, flattened answer of the robust search (five cables at 45 N): its samples' ramps cross
// cables going slack near λ 0.92-0.96.
Eigen::VectorXd SoftVertexForces() {
  Eigen::VectorXd forces = Eigen::VectorXd::Zero(24);
  for (int c : {0, 7, 16, 19, 20}) forces[c] = 45.0;
  return forces;
}

TEST(StepCheck, FineSampleRampRefinedOnceIsTheSamplesPlainRampBitForBit) {
  const StepChecker checker = SampleChecker(12, 0.02, 0.002);
  const Eigen::VectorXd forces = SoftVertexForces();
  const Positions answer = Solve(forces);
  const RampOptions once = FineSampleRamp(checker.options().ramp, 1.0);
  EXPECT_EQ(once.initial_step, 0.5);
  EXPECT_EQ(once.max_step, 1.0);
  const std::vector<RobustSample> plain = checker.RobustSamples(forces, answer, false);
  const std::vector<RobustSample> given = checker.RobustSamples(forces, answer, once);
  ASSERT_EQ(given.size(), plain.size());
  for (std::size_t i = 0; i < plain.size(); ++i) {
    EXPECT_EQ(given[i].score, plain[i].score) << "sample " << i;
    EXPECT_EQ(given[i].smooth, plain[i].smooth) << "sample " << i;
    EXPECT_EQ(given[i].valid, plain[i].valid) << "sample " << i;
    EXPECT_EQ(given[i].same_edge, plain[i].same_edge) << "sample " << i;
    EXPECT_EQ(given[i].max_jump, plain[i].max_jump) << "sample " << i;
  }
}

TEST(StepCheck, FineSampleRampDividesTheStepsAndTheCorrectorFloorAndRefusesAFactorBelowOne) {
  const RampOptions base;
  const RampOptions fine = FineSampleRamp(base, 100.0);
  EXPECT_DOUBLE_EQ(fine.initial_step, 0.005);
  EXPECT_DOUBLE_EQ(fine.max_step, 0.01);
  EXPECT_DOUBLE_EQ(fine.min_step, 1e-6);
  EXPECT_DOUBLE_EQ(fine.corrector_floor, 1e-6);
  EXPECT_EQ(fine.residual_tolerance, base.residual_tolerance);
  EXPECT_EQ(fine.snap_distance, base.snap_distance);
  // The samples' path tolerance (1000 residual_tolerance) unless the ramp sets one.
  EXPECT_DOUBLE_EQ(fine.path_residual_tolerance, 1e-5);
  RampOptions given;
  given.path_residual_tolerance = 2e-7;
  EXPECT_EQ(FineSampleRamp(given, 10.0).path_residual_tolerance, 2e-7);
  // A residual tolerance looser than a millinewton is the path's too (still valid options).
  std::string why;
  RampOptions coarse;
  coarse.residual_tolerance = 2e-3;
  const RampOptions coarse_fine = FineSampleRamp(coarse, 10.0);
  EXPECT_EQ(coarse_fine.path_residual_tolerance, 0.0);
  EXPECT_TRUE(coarse_fine.IsValid(&why)) << why;
  coarse.residual_tolerance = 5e-6;  // 1000 x: capped at 1e-3 N
  EXPECT_DOUBLE_EQ(FineSampleRamp(coarse, 10.0).path_residual_tolerance, 1e-3);
  EXPECT_TRUE(fine.IsValid(&why)) << why;
  for (double bad : {0.5, 0.0, -2.0, std::nan(""), std::numeric_limits<double>::infinity()}) {
    try {
      FineSampleRamp(base, bad);
      ADD_FAILURE() << "factor " << bad << " accepted";
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find("factor"), std::string::npos) << e.what();
    }
  }
}

TEST(StepCheck, PlainSampleRampsAgreeWithAHundredfoldRefinedRampOnTheFirstSamplesOfASoftStep) {
  // Samples 0-19 of the soft answer: the plain ramps (steps 0.5 up to 1, halved down to 1e-4)
  // and ramps with 100 times smaller steps and corrector floor (steps of at most 0.01) end on the
  // same equilibria with the same flags. (Of all 200 samples, 10 get other smooth flags: small
  // jumps of 2-13 mm near cables going slack; step_benchmark --fine-reference.)
  const StepChecker checker = SampleChecker(20);
  const Eigen::VectorXd forces = SoftVertexForces();
  const Positions answer = Solve(forces);
  const std::vector<RobustSample> plain = checker.RobustSamples(forces, answer, false);
  const std::vector<RobustSample> fine =
      checker.RobustSamples(forces, answer, FineSampleRamp(checker.options().ramp, 100.0));
  ASSERT_EQ(fine.size(), plain.size());
  int same_edge = 0;
  for (std::size_t i = 0; i < plain.size(); ++i) {
    ASSERT_TRUE(std::isfinite(fine[i].score)) << "sample " << i;
    EXPECT_NEAR(plain[i].score, fine[i].score, 1e-6) << "sample " << i;
    EXPECT_EQ(plain[i].smooth, fine[i].smooth) << "sample " << i;
    EXPECT_EQ(plain[i].valid, fine[i].valid) << "sample " << i;
    EXPECT_EQ(plain[i].same_edge, fine[i].same_edge) << "sample " << i;
    same_edge += fine[i].same_edge;
  }
  EXPECT_GT(same_edge, 0);
}

TEST(StepCheck, SmallSnapIsFoundByThePlainSampleRampAsByRefinedOnes) {
  // Sample 41 of the fold answer (±2 N, seed 1): a fold near λ 0.99829 whose jump just past it is
  // about 1.5-4 mm (over snap_distance = 1 mm). Main's fixed-distance test let the plain ramp's
  // large step cross it (smooth, while ramps with 30 and 100 times smaller steps found it); with
  // every accepted step consistent with one smooth branch the plain ramp finds it at the same
  // place, and all three end on the same equilibrium.
  const StepChecker checker = SampleChecker(42);
  const Eigen::VectorXd forces = FoldForces();
  const Positions answer = Solve(forces);
  const RobustSample plain = checker.RobustSamples(forces, answer, false).back();
  EXPECT_FALSE(plain.smooth);
  EXPECT_GT(plain.max_jump, checker.options().ramp.snap_distance);
  EXPECT_NEAR(plain.fold_fraction, 0.99829, 1e-5);
  for (double factor : {30.0, 100.0}) {
    const RobustSample fine =
        checker.RobustSamples(forces, answer, FineSampleRamp(checker.options().ramp, factor))
            .back();
    EXPECT_FALSE(fine.smooth) << factor;
    EXPECT_GT(fine.max_jump, checker.options().ramp.snap_distance) << factor;
    EXPECT_LT(fine.max_jump, 5e-3) << factor;
    EXPECT_NEAR(fine.fold_fraction, plain.fold_fraction, 1e-5) << factor;
    EXPECT_NEAR(fine.score, plain.score, 1e-6) << factor;
  }
}

TEST(StepCheck, FirstOrderBoundAgreesWithSolvedWorstCaseForSmallErrors) {
  const Eigen::VectorXd forces = PaperStyleForces();
  const Positions answer = Solve(forces);
  for (double d : {0.02, 0.1}) {
    const StepReport r = CheckStep(Ball(), forces, answer,
                                   {.check_standing = false,
                                    .check_reachability = false,
                                    .robustness = {.actuator_error = d,
                                                   .stiffness_error = 0.002,
                                                   .rest_length_error = 0.0005,
                                                   .samples = 40}});
    const double width = r.robust_bound - r.score;  // the first-order worst-case rise
    ASSERT_GT(width, 0);
    std::printf(
        "D = %g N: nominal %.6f m, bound %.6f m, corner re-solved %.6f m (%.2f %% of the "
        "rise), largest sample linearisation error %.3g m (%.2f %%), sampled worst %.6f m\n",
        d, r.score, r.robust_bound, r.robust_corner_score,
        100 * std::abs(r.robust_corner_score - r.robust_bound) / width,
        r.robust_linearisation_error, 100 * r.robust_linearisation_error / width, r.robust_worst);
    // The box corner the bound picks, re-solved along the ramp: within 1 % of the rise.
    EXPECT_NEAR(r.robust_corner_score, r.robust_bound, 0.01 * width) << "D = " << d;
    // Every sample: its score against its first-order prediction, within 1 % of the rise.
    EXPECT_LT(r.robust_linearisation_error, 0.01 * width) << "D = " << d;
    // Samples stay inside the first-order box (up to the linearisation error).
    EXPECT_LE(r.robust_worst, r.robust_bound + r.robust_linearisation_error);
    EXPECT_GT(r.robust_p95, r.score);
  }
}

TEST(StepCheck, SampledRobustnessIsTheSameForAnyThreadCount) {
  const Eigen::VectorXd forces = PaperStyleForces();
  const Positions answer = Solve(forces);
  StepCheckOptions options{.check_standing = false,
                           .check_reachability = false,
                           .robustness = {.actuator_error = 3.0, .samples = 12, .seed = 7}};
  const StepReport one = CheckStep(Ball(), forces, answer, options);
  options.robustness.threads = 3;
  const StepReport three = CheckStep(Ball(), forces, answer, options);
  EXPECT_EQ(one.robust_p95, three.robust_p95);
  EXPECT_EQ(one.robust_median, three.robust_median);
  EXPECT_EQ(one.robust_worst, three.robust_worst);
  EXPECT_EQ(one.robust_valid_fraction, three.robust_valid_fraction);
  options.robustness.seed = 8;
  EXPECT_NE(CheckStep(Ball(), forces, answer, options).robust_median, one.robust_median);
}

// On an answer whose samples snap: the warm landings from the nominal ramp's and the pilot
// samples' landings give every sample the same bits on one thread and on three.
TEST(StepCheck, SnappingSamplesAreTheSameForAnyThreadCount) {
  const Eigen::VectorXd forces = FoldForces();
  const Positions answer = Solve(forces);
  StepCheckOptions options{.check_standing = false,
                           .check_reachability = false,
                           .robustness = {.actuator_error = 2.0, .samples = 40, .seed = 3}};
  const std::vector<RobustSample> one =
      StepChecker(Ball(), options).RobustSamples(forces, answer, true);
  options.robustness.threads = 3;
  const std::vector<RobustSample> three =
      StepChecker(Ball(), options).RobustSamples(forces, answer, true);
  ASSERT_EQ(one.size(), three.size());
  int warm_landed = 0, snapped = 0;
  for (std::size_t i = 0; i < one.size(); ++i) {
    EXPECT_EQ(one[i].score, three[i].score) << "sample " << i;
    EXPECT_EQ(one[i].smooth, three[i].smooth) << "sample " << i;
    EXPECT_EQ(one[i].valid, three[i].valid) << "sample " << i;
    EXPECT_EQ(one[i].warm_landings, three[i].warm_landings) << "sample " << i;
    warm_landed += one[i].warm_landings > 0;
    snapped += !one[i].smooth;
  }
  EXPECT_GT(snapped, 0);
  EXPECT_GT(warm_landed, 0);
}

TEST(StepCheck, ChecksTurnedOffAreReportedOffAndNotComputed) {
  const Eigen::VectorXd forces = PaperStyleForces();
  const StepReport r =
      CheckStep(Ball(), forces, Solve(forces),
                {.check_standing = false, .check_reachability = false, .check_robustness = false});
  EXPECT_FALSE(r.standing_checked || r.reachability_checked || r.robustness_checked);
  EXPECT_TRUE(r.passed);
  EXPECT_TRUE(std::isnan(r.min_node_height));
  EXPECT_TRUE(std::isnan(r.tipping_fraction));
  EXPECT_TRUE(std::isnan(r.robust_bound));
  EXPECT_TRUE(std::isfinite(r.stability_margin));
}

TEST(StepCheck, RejectsInvalidOptionsNamingTheField) {
  try {
    StepChecker(Ball(), {.robustness = {.actuator_error = -1.0}});
    FAIL() << "no exception";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("actuator_error = -1"), std::string::npos) << e.what();
  }
  EXPECT_THROW(StepChecker(Ball(), {.ramp = {.min_step = 0.0}}), std::invalid_argument);
  EXPECT_THROW(StepChecker(Ball(), {.robustness = {.samples = -3}}), std::invalid_argument);
  const StepChecker checker(Ball());
  EXPECT_THROW(checker.Check(Eigen::VectorXd::Zero(23), Ball().initial_positions()),
               std::invalid_argument);
}

}  // namespace
}  // namespace tensegrity
