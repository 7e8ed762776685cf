#include "optim/rod_coordinates.h"

#include <cmath>
#include <random>

#include <Eigen/Geometry>
#include <gtest/gtest.h>

#include "formfind/statics.h"
#include "formfind/structure.h"
#include "formfind/tower.h"

namespace tensegrity {
namespace {

double MaxDifference(const RodConfiguration& a, const RodConfiguration& b) {
  return std::max((a.centers - b.centers).cwiseAbs().maxCoeff(),
                  (a.directions - b.directions).cwiseAbs().maxCoeff());
}

// A rigid rotation by 1.2 rad (far beyond the linear regime) of the whole six-strut ball, given as
// the tangent step of the infinitesimal rotation times the angle: the corotational retraction
// keeps every cable length and rod direction of the rotated ball, the linear one does not.
TEST(CorotationalRetraction, FollowsALargeRigidRotationExactly) {
  const Structure ball = SixStrutBall();
  const RodConfiguration configuration =
      RodConfigurationFromPositions(ball, ball.initial_positions());
  const Positions positions = NodePositions(ball, configuration);
  const TangentSpace tangent(ball, configuration);
  const Eigen::Vector3d axis = Eigen::Vector3d(1, 2, -0.5).normalized();
  const double angle = 1.2;
  const Eigen::VectorXd step = tangent.RigidMotions(ball, configuration).rightCols<3>() * (angle * axis);
  const CorotationalRetraction retraction(ball);
  const RodConfiguration moved = retraction.Retract(ball, tangent, configuration, positions, step);
  const Positions moved_positions = NodePositions(ball, moved);
  const Positions linear_positions = NodePositions(ball, tangent.Retract(configuration, step));
  const Eigen::VectorXd lengths = CableLengths(ball, positions);
  EXPECT_LT((CableLengths(ball, moved_positions) - lengths).cwiseAbs().maxCoeff(), 1e-10);
  EXPECT_GT((CableLengths(ball, linear_positions) - lengths).cwiseAbs().maxCoeff(), 1e-2);
  // The exact image: rotation about rod 0's centre.
  const Eigen::Matrix3d rotation = Eigen::AngleAxisd(angle, axis).toRotationMatrix();
  const Eigen::Vector3d c0 = configuration.centers.col(0);
  for (int i = 0; i < ball.num_nodes(); ++i) {
    const Eigen::Vector3d expected = c0 + rotation * (positions.col(i) - c0);
    EXPECT_LT((moved_positions.col(i) - expected).norm(), 1e-10) << ball.node_names()[i];
  }
}

// To first order the corotational retraction is the linear one: their difference along t·δ
// shrinks like t² (so Newton's local quadratic convergence is kept).
TEST(CorotationalRetraction, AgreesWithTheLinearRetractionToFirstOrder) {
  const Structure tower = PrismTower({.num_stages = 3, .num_struts = 4});
  const RodConfiguration configuration =
      RodConfigurationFromPositions(tower, tower.initial_positions());
  const Positions positions = NodePositions(tower, configuration);
  const TangentSpace tangent(tower, configuration);
  std::mt19937 rng(3);
  std::normal_distribution<double> normal;
  Eigen::VectorXd step(tangent.dimension());
  for (int i = 0; i < step.size(); ++i) step[i] = normal(rng);
  const CorotationalRetraction retraction(tower);
  double previous = 0;
  for (double t : {1e-1, 1e-2, 1e-3}) {
    const double difference =
        MaxDifference(retraction.Retract(tower, tangent, configuration, positions, t * step),
                      tangent.Retract(configuration, t * step));
    if (previous > 0) {
      EXPECT_LT(difference, 0.02 * previous) << "t = " << t;  // ~t²: 1/100 per decade
      EXPECT_GT(difference, 0.005 * previous) << "t = " << t;
    }
    previous = difference;
  }
  EXPECT_GT(previous, 0);
}

}  // namespace
}  // namespace tensegrity
