#include "locomotion/face_graph.h"

#include <cmath>
#include <memory>
#include <stdexcept>

#include <Eigen/Geometry>
#include <gtest/gtest.h>

#include "formfind/evaluation.h"
#include "optim/equilibrium_solvers.h"

namespace tensegrity::locomotion {
namespace {

const Structure& Ball() {
  static const Structure ball = SixStrutBall();
  return ball;
}
const FaceGraph& BallGraph() {
  static const FaceGraph graph = [] {
    auto solver = MakeEquilibriumSolver("newton");
    return BuildFaceGraph(Ball(), ZeroActuationShape(Ball(), *solver));
  }();
  return graph;
}

TEST(FaceGraph, SixStrutHullHasEightClosedAndTwelveOpenFaces) {
  const FaceGraph& g = BallGraph();
  EXPECT_EQ(g.faces.size(), 20u);
  EXPECT_EQ(g.num_closed(), 8);
  EXPECT_EQ(g.num_open(), 12);
  // The closed hull faces are exactly the structure's closed cable triangles.
  for (const HullFace& f : g.faces) EXPECT_EQ(f.closed, f.closed_face >= 0);
}

// Every cable is on one closed and one open face; the edge between parallel rods (no member) is
// shared by two open faces. So a closed face borders three open faces, and an open face borders
// two closed faces (over its cables) and one open face (over its member-less edge).
TEST(FaceGraph, SixStrutNeighboursAreAsTheGeometrySays) {
  const FaceGraph& g = BallGraph();
  for (std::size_t f = 0; f < g.faces.size(); ++f) {
    const HullFace& face = g.faces[f];
    int closed_neighbours = 0;
    for (int e = 0; e < 3; ++e) {
      const int nb = face.neighbors[e];
      ASSERT_GE(nb, 0);
      EXPECT_NE(nb, static_cast<int>(f));
      // Adjacency is symmetric and over the same two nodes.
      EXPECT_EQ(g.faces[nb].neighbors[face.neighbor_edges[e]], static_cast<int>(f));
      if (g.faces[nb].closed) {
        ++closed_neighbours;
        EXPECT_GE(face.cables[e], 0);
      } else if (!face.closed) {
        EXPECT_EQ(face.cables[e], -1) << "open-open edges carry no cable";
      }
    }
    EXPECT_EQ(closed_neighbours, face.closed ? 0 : 2) << "face " << f;
  }
}

TEST(FaceGraph, HullSignedDistanceEqualsClosedFaceDistance) {
  const FaceGraph& g = BallGraph();
  const Eigen::Vector3d point = g.center_of_mass + Eigen::Vector3d(0.03, -0.02, 0.05);
  for (std::size_t f = 0; f < g.faces.size(); ++f) {
    const HullFace& face = g.faces[f];
    if (!face.closed) continue;
    const Face& closed = Ball().closed_faces()[face.closed_face];
    for (int e = 0; e < 3; ++e) {
      // The closed face's edge with the same two nodes.
      const int a = face.nodes[e], b = face.nodes[(e + 1) % 3];
      int k = 0;
      while (!((closed.nodes[k] == a && closed.nodes[(k + 1) % 3] == b) ||
               (closed.nodes[k] == b && closed.nodes[(k + 1) % 3] == a))) ++k;
      EXPECT_NEAR(HullSignedEdgeDistance(g, f, e, g.shape, point),
                  SignedEdgeDistance(Ball(), g.shape, face.closed_face, k, point), 1e-12);
    }
  }
}

// Open faces (no closed-face reference): positive at the centroid; across an edge, minus the
// distance from the edge; and the distance of the opposite vertex is the triangle's height there.
TEST(FaceGraph, HullSignedDistanceOnOpenFacesIsPositiveInsideAndNegativeBeyondTheEdge) {
  const FaceGraph& g = BallGraph();
  for (std::size_t f = 0; f < g.faces.size(); ++f) {
    const HullFace& face = g.faces[f];
    if (face.closed) continue;
    const Eigen::Vector3d a = g.shape.col(face.nodes[0]), b = g.shape.col(face.nodes[1]),
                          c = g.shape.col(face.nodes[2]);
    const Eigen::Vector3d centroid = (a + b + c) / 3;
    const double area2 = (b - a).cross(c - a).norm();
    for (int e = 0; e < 3; ++e) {
      const Eigen::Vector3d p = g.shape.col(face.nodes[e]), q = g.shape.col(face.nodes[(e + 1) % 3]);
      const double height = area2 / (q - p).norm();
      EXPECT_NEAR(HullSignedEdgeDistance(g, f, e, g.shape, centroid), height / 3, 1e-12);
      // Mirror the centroid through the edge's midpoint, off the plane along the normal too.
      const Eigen::Vector3d mirrored = p + q - centroid + 0.1 * face.outward_normal;
      EXPECT_NEAR(HullSignedEdgeDistance(g, f, e, g.shape, mirrored), -height / 3, 1e-12);
    }
  }
}

// The roll's planar motion against an independent construction: rotate the body placed on face A
// about the edge, by the angle that brings face B's third node down to the ground, and compare
// face B's nodes and the CoM with where the roll's planar motion puts them.
TEST(FaceGraph, RollMatchesRigidRotationAboutTheEdge) {
  const FaceGraph& g = BallGraph();
  for (std::size_t f = 0; f < g.faces.size(); ++f) {
    for (int e = 0; e < 3; ++e) {
      const Roll& roll = g.rolls[f][e];
      const HullFace& from = g.faces[f];
      const HullFace& to = g.faces[roll.to];
      const FaceFrame& frame = g.frames[f];
      const Eigen::Vector3d a = frame.ToGround(g.shape.col(from.nodes[e]));
      const Eigen::Vector3d b = frame.ToGround(g.shape.col(from.nodes[(e + 1) % 3]));
      EXPECT_NEAR(a.z(), 0.0, 1e-12);
      const Eigen::Vector3d axis = (b - a).normalized();
      // B's third node.
      int third = -1;
      for (int n : to.nodes) {
        if (n != from.nodes[e] && n != from.nodes[(e + 1) % 3]) third = n;
      }
      const Eigen::Vector3d c = frame.ToGround(g.shape.col(third));
      EXPECT_GT(c.z(), 0.0);
      // Try both senses; the one landing c on the ground with everything else above is the roll.
      bool matched = false;
      for (double sign : {1.0, -1.0}) {
        const Eigen::AngleAxisd rot(sign * roll.rotation_angle, axis);
        auto world = [&](int node) {
          return Eigen::Vector3d(rot * (frame.ToGround(g.shape.col(node)) - a) + a);
        };
        if (std::abs(world(third).z()) > 1e-9) continue;
        matched = true;
        for (int node = 0; node < g.shape.cols(); ++node) EXPECT_GT(world(node).z(), -1e-9);
        for (int node : to.nodes) {
          const Eigen::Vector2d predicted =
              roll.motion.Apply(g.frames[roll.to].ToGround(g.shape.col(node)).head<2>());
          EXPECT_NEAR((predicted - world(node).head<2>()).norm(), 0.0, 1e-9);
        }
        const Eigen::Vector3d com = rot * (frame.ToGround(g.center_of_mass) - a) + a;
        EXPECT_NEAR((com.head<2>() - roll.motion.translation).norm(), 0.0, 1e-9);
      }
      EXPECT_TRUE(matched) << "face " << f << " edge " << e;
      // Rolling back returns to the start.
      const Roll& back = g.rolls[roll.to][from.neighbor_edges[e]];
      const Pose2 loop = roll.motion.Compose(back.motion);
      EXPECT_NEAR(loop.translation.norm(), 0.0, 1e-9);
      EXPECT_NEAR(std::remainder(loop.angle, 2 * M_PI), 0.0, 1e-9);
    }
  }
}

TEST(FaceGraph, RefusesShapeOfWrongSizeOrNotFinite) {
  EXPECT_THROW(BuildFaceGraph(Ball(), Positions::Zero(3, 5)), std::invalid_argument);
  Positions bad = Ball().initial_positions();
  bad(1, 3) = std::nan("");
  EXPECT_THROW(BuildFaceGraph(Ball(), bad), std::invalid_argument);
}

}  // namespace
}  // namespace tensegrity::locomotion
