// Evaluation of a configuration (paper Sect. 3.1) against closed forms: the regular icosahedron
// (the six-strut ball's start) has its centre of mass at the centroid of every closed face, so
// each of the 24 signed distances is that equilateral triangle's inradius; hand-placed points and
// segments with known distances; invariance under rigid motions.
#include "formfind/evaluation.h"

#include <cmath>
#include <stdexcept>
#include <string>
#include <vector>

#include <Eigen/Geometry>
#include <gtest/gtest.h>

#include "formfind/structure.h"

namespace tensegrity {
namespace {

// The side length of closed face f at `positions`.
double Side(const Structure& s, const Positions& x, int f, int e) {
  const Face& face = s.closed_faces()[f];
  return (x.col(face.nodes[e]) - x.col(face.nodes[(e + 1) % 3])).norm();
}

TEST(Evaluation, RegularIcosahedronScoresTheInradiusOfEveryClosedFace) {
  const Structure ball = SixStrutBall();
  const Positions& x = ball.initial_positions();
  ASSERT_EQ(ball.closed_faces().size(), 8u);
  const Evaluation e = Evaluate(ball, x);
  EXPECT_LT(e.center_of_mass.norm(), 1e-15);  // symmetric about the origin
  ASSERT_EQ(e.distances.size(), 24);
  const double a = Side(ball, x, 0, 0);
  const double inradius = a / (2 * std::sqrt(3.0));
  for (int f = 0; f < 8; ++f) {
    for (int k = 0; k < 3; ++k) {
      EXPECT_NEAR(Side(ball, x, f, k), a, 1e-12);  // every closed face equilateral
      EXPECT_NEAR(e.distances[3 * f + k], inradius, 1e-12) << "face " << f << " edge " << k;
    }
  }
  EXPECT_NEAR(e.score, inradius, 1e-12);
  EXPECT_EQ(e.face, 0);  // ties go to the lowest index (up to rounding: the first minimum)
}

TEST(Evaluation, SignedDistanceIsHeightAtTheOppositeVertexZeroOnTheEdgeAndNegativeBeyond) {
  const Structure ball = SixStrutBall();
  const Positions& x = ball.initial_positions();
  const Face& face = ball.closed_faces()[2];
  const Eigen::Vector3d a = x.col(face.nodes[0]), b = x.col(face.nodes[1]),
                        c = x.col(face.nodes[2]);
  const double side = (a - b).norm();
  const double height = side * std::sqrt(3.0) / 2;
  const Eigen::Vector3d normal = (b - a).cross(c - a).normalized();
  // Edge 0 joins nodes[0] and nodes[1]; the opposite vertex is nodes[2].
  EXPECT_NEAR(SignedEdgeDistance(ball, x, 2, 0, c), height, 1e-12);
  EXPECT_NEAR(SignedEdgeDistance(ball, x, 2, 0, 0.5 * (a + b)), 0.0, 1e-12);
  // Mirrored across the edge: the same distance, negative.
  const Eigen::Vector3d mirrored = a + b - c;
  EXPECT_NEAR(SignedEdgeDistance(ball, x, 2, 0, mirrored), -height, 1e-12);
  // Projection on the face's plane: a component along the normal changes nothing.
  const Eigen::Vector3d inside = (a + b + c) / 3 + 0.1 * (c - a);
  EXPECT_NEAR(SignedEdgeDistance(ball, x, 2, 1, inside + 0.37 * normal),
              SignedEdgeDistance(ball, x, 2, 1, inside), 1e-12);
}

TEST(Evaluation, IsInvariantUnderRigidMotions) {
  const Structure ball = SixStrutBall();
  Positions x = ball.initial_positions();
  x.col(3) += Eigen::Vector3d(0.02, -0.01, 0.03);  // not symmetric any more
  const Evaluation before = Evaluate(ball, x);
  const Eigen::Matrix3d rotation =
      Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, 2, -0.5).normalized()).toRotationMatrix();
  const Positions moved = (rotation * x).colwise() + Eigen::Vector3d(3.0, -1.0, 0.5);
  const Evaluation after = Evaluate(ball, moved);
  EXPECT_LT((after.distances - before.distances).cwiseAbs().maxCoeff(), 1e-12);
  EXPECT_EQ(after.face, before.face);
  EXPECT_EQ(after.edge, before.edge);
  EXPECT_NEAR((after.center_of_mass - (rotation * before.center_of_mass +
                                       Eigen::Vector3d(3.0, -1.0, 0.5))).norm(), 0.0, 1e-12);
}

TEST(Evaluation, CenterOfMassWeighsRodMidpointsByMass) {
  const Structure ball = SixStrutBall();
  std::vector<Rod> rods = ball.rods();
  rods[0].mass = 3.0;  // one rod three times heavier: total mass 8
  const Structure heavy({}, ball.initial_positions(), rods, ball.cables());
  const Positions& x = heavy.initial_positions();
  const Eigen::Vector3d mid0 = 0.5 * (x.col(rods[0].node_a) + x.col(rods[0].node_b));
  Eigen::Vector3d expected = Eigen::Vector3d::Zero();
  for (const Rod& r : rods) expected += r.mass * 0.5 * (x.col(r.node_a) + x.col(r.node_b));
  expected /= 8.0;
  EXPECT_NEAR((CenterOfMass(heavy, x) - expected).norm(), 0.0, 1e-15);
  EXPECT_NEAR((CenterOfMass(heavy, x) - 2.0 / 8.0 * mid0).norm(), 0.0, 1e-15);  // others cancel
}

TEST(Evaluation, RestrictsTheScoreToASupportFaceAndEdgeAndRefusesUnknownOnes) {
  const Structure ball = SixStrutBall();
  Positions x = ball.initial_positions();
  x.col(0) += Eigen::Vector3d(0.03, 0.02, -0.01);
  const Evaluation all = Evaluate(ball, x);
  const Evaluation face5 = Evaluate(ball, x, {.support_face = 5});
  EXPECT_EQ(face5.face, 5);
  EXPECT_DOUBLE_EQ(face5.score, all.distances.segment<3>(15).minCoeff());
  const Evaluation edge = Evaluate(ball, x, {.support_face = 5, .target_edge = 2});
  EXPECT_EQ(edge.edge, 2);
  EXPECT_DOUBLE_EQ(edge.score, all.distances[17]);
  EXPECT_LE(all.score, face5.score);
  for (const EvaluationOptions bad :
       {EvaluationOptions{.support_face = 8}, EvaluationOptions{.support_face = -1},
        EvaluationOptions{.support_face = 0, .target_edge = 3},
        EvaluationOptions{.target_edge = 1}}) {
    EXPECT_THROW(Evaluate(ball, x, bad), std::invalid_argument);
  }
  EXPECT_THROW(Evaluate(ball, Positions::Zero(3, 5)), std::invalid_argument);
}

TEST(SegmentClosestPoints, CrossingPerpendicularSegmentsMeetAtTheirMidpoints) {
  const SegmentParameters c = SegmentClosestPoints({-1, 0, 0}, {1, 0, 0}, {0, -1, 0.3},
                                                   {0, 1, 0.3});
  EXPECT_NEAR(c.s, 0.5, 1e-15);
  EXPECT_NEAR(c.t, 0.5, 1e-15);
  EXPECT_NEAR(SegmentDistance({-1, 0, 0}, {1, 0, 0}, {0, -1, 0.3}, {0, 1, 0.3}), 0.3, 1e-15);
}

TEST(SegmentClosestPoints, ClampsToEndpointsAndHandlesParallelAndDegenerateSegments) {
  // Skew lines whose closest points lie beyond both segments: the end points are closest.
  EXPECT_NEAR(SegmentDistance({0, 0, 0}, {1, 0, 0}, {2, 1, 0}, {2, 2, 0}), std::sqrt(2.0), 1e-15);
  // Parallel, overlapping: the separation.
  EXPECT_NEAR(SegmentDistance({0, 0, 0}, {2, 0, 0}, {1, 0.5, 0}, {3, 0.5, 0}), 0.5, 1e-15);
  // Collinear, disjoint: the gap.
  EXPECT_NEAR(SegmentDistance({0, 0, 0}, {1, 0, 0}, {1.25, 0, 0}, {3, 0, 0}), 0.25, 1e-15);
  // A point against a segment, and two points.
  EXPECT_NEAR(SegmentDistance({0.5, 0.2, 0}, {0.5, 0.2, 0}, {0, 0, 0}, {1, 0, 0}), 0.2, 1e-15);
  EXPECT_NEAR(SegmentDistance({0, 0, 0}, {0, 0, 0}, {0, 3, 4}, {0, 3, 4}), 5.0, 1e-15);
  const SegmentParameters c = SegmentClosestPoints({0, 0, 0}, {1, 0, 0}, {-2, 1, 0}, {-1, 1, 0});
  EXPECT_EQ(c.s, 0.0);
  EXPECT_EQ(c.t, 1.0);
}

TEST(MinimumRodClearance, IsTheAxisDistanceLessBothRadiiAndNegativeWhenRodsOverlap) {
  // Two crossing rods 0.02 m apart (axes), radius 6.35 mm: gap 0.02 − 0.0127.
  Positions x(3, 4);
  x.col(0) << -0.5, 0, 0;
  x.col(1) << 0.5, 0, 0;
  x.col(2) << 0, -0.5, 0.02;
  x.col(3) << 0, 0.5, 0.02;
  const Structure pair({}, x, {{.node_a = 0, .node_b = 1, .length = 1.0},
                               {.node_a = 2, .node_b = 3, .length = 1.0}},
                       {{.node_a = 0, .node_b = 2, .rest_length = 0.5, .stiffness = 1.0}});
  RodClearance c = MinimumRodClearance(pair, x);
  EXPECT_NEAR(c.gap, 0.02 - 2 * 0.00635, 1e-15);
  EXPECT_EQ(c.rod_a, 0);
  EXPECT_EQ(c.rod_b, 1);
  x.col(2).z() = x.col(3).z() = 0.005;  // axes 5 mm apart: the rods interpenetrate
  c = MinimumRodClearance(pair, x);
  EXPECT_NEAR(c.gap, 0.005 - 0.0127, 1e-15);
  EXPECT_LT(c.gap, 0);
}

}  // namespace
}  // namespace tensegrity
