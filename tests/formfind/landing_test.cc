#include "formfind/landing.h"

#include <cmath>
#include <stdexcept>

#include <gtest/gtest.h>

#include "formfind/evaluation.h"

namespace tensegrity {
namespace {

// The regular octahedron (vertices ±e_x, ±e_y, ±e_z) with its three diagonals as rods and its 12
// edges as cables: nodes 0 +x, 1 −x, 2 +y, 3 −y, 4 +z, 5 −z.
Structure Octahedron() {
  Positions x(3, 6);
  x << 1, -1, 0, 0, 0, 0,  //
      0, 0, 1, -1, 0, 0,   //
      0, 0, 0, 0, 1, -1;
  std::vector<Rod> rods = {{.node_a = 0, .node_b = 1, .length = 2},
                           {.node_a = 2, .node_b = 3, .length = 2},
                           {.node_a = 4, .node_b = 5, .length = 2}};
  std::vector<Cable> cables;
  for (int a = 0; a < 6; ++a) {
    for (int b = a + 1; b < 6; ++b) {
      if (a / 2 != b / 2) cables.push_back({.node_a = a, .node_b = b, .rest_length = 1, .stiffness = 1});
    }
  }
  return Structure({}, x, rods, cables);
}

// A regular tetrahedron with two opposite edges as rods (0-1, 2-3) and the other four as cables.
Structure Tetrahedron() {
  Positions x(3, 4);
  x << 1, 1, -1, -1,  //
      1, -1, 1, -1,   //
      1, -1, -1, 1;
  std::vector<Rod> rods = {{.node_a = 0, .node_b = 1, .length = std::sqrt(8.0)},
                           {.node_a = 2, .node_b = 3, .length = std::sqrt(8.0)}};
  std::vector<Cable> cables = {{.node_a = 0, .node_b = 2, .rest_length = 1, .stiffness = 1},
                               {.node_a = 0, .node_b = 3, .rest_length = 1, .stiffness = 1},
                               {.node_a = 1, .node_b = 2, .rest_length = 1, .stiffness = 1},
                               {.node_a = 1, .node_b = 3, .rest_length = 1, .stiffness = 1}};
  return Structure({}, x, rods, cables);
}

TEST(Landing, OctahedronRollsOverAnEdgeByPiMinusItsDihedralAngle) {
  const Structure octahedron = Octahedron();
  // Face (+x, +y, +z), rolled over edge +x → +y: it lands on (+x, +y, −z).
  const LandingPrediction p = PredictLanding(octahedron, octahedron.initial_positions(), {0, 2, 4}, 0);
  EXPECT_EQ(p.touching_node, 5);
  EXPECT_TRUE(p.other_touching_nodes.empty());
  EXPECT_EQ(p.landing_nodes, (std::array<int, 3>{0, 2, 5}));
  EXPECT_EQ(p.landing_cables, 3);
  EXPECT_TRUE(p.landing_is_closed_face);
  // Dihedral angle arccos(−1/3); the roll is its supplement, arccos(1/3).
  EXPECT_NEAR(p.rotation_angle, std::acos(1.0 / 3.0), 1e-12);
  // The CoM (the centre) goes from above one face's centroid to above the next one's: each is the
  // inradius of the face triangle, 1/√6 for edge √2, from the edge.
  EXPECT_NEAR(p.com_ground_displacement.x(), 0.0, 1e-12);
  EXPECT_NEAR(p.com_ground_displacement.y(), 2.0 / std::sqrt(6.0), 1e-12);
  EXPECT_NEAR(p.footprint_displacement.y(), 2.0 / std::sqrt(6.0), 1e-12);
  EXPECT_NEAR(p.heading_change, 0.0, 1e-12);
  EXPECT_FALSE(p.com_beyond_edge);  // the symmetric shape does not tip by itself
  EXPECT_NEAR(p.min_start_height, 2.0 / std::sqrt(3.0), 1e-12);  // the opposite face's nodes
  // After the roll the landing face lies on the old ground plane and everything else is above.
  const Eigen::Vector3d up = p.frame_z;
  for (int k = 0; k < 3; ++k) {
    EXPECT_NEAR((p.landed_positions.col(p.landing_nodes[k]) - p.frame_origin).dot(up), 0.0, 1e-12);
  }
  for (int i = 0; i < 6; ++i) EXPECT_GE((p.landed_positions.col(i) - p.frame_origin).dot(up), -1e-12);
}

TEST(Landing, TetrahedronRollsByPiMinusArccosOneThirdOntoAnOpenTriangle) {
  const Structure tetrahedron = Tetrahedron();
  // Face (0, 1, 2): edge 1 joins nodes 1 and 2 (a cable); node 3 touches down.
  const LandingPrediction p = PredictLanding(tetrahedron, tetrahedron.initial_positions(), {0, 1, 2}, 1);
  EXPECT_EQ(p.touching_node, 3);
  EXPECT_EQ(p.landing_nodes, (std::array<int, 3>{1, 2, 3}));
  EXPECT_EQ(p.landing_cables, 2);  // 1-2 and 3-1 are cables, 2-3 is a rod
  EXPECT_FALSE(p.landing_is_closed_face);
  EXPECT_NEAR(p.rotation_angle, M_PI - std::acos(1.0 / 3.0), 1e-12);
  // Centroid to centroid across the edge: twice the face's inradius (edge √8: √8 / (2√3)).
  EXPECT_NEAR(p.com_ground_displacement.norm(), std::sqrt(8.0) / std::sqrt(3.0), 1e-12);
  EXPECT_NEAR(p.heading_change, 0.0, 1e-12);
}

TEST(Landing, ShiftedCentreOfMassMovesTheGroundDisplacementNotTheLandingFace) {
  // A heavy end cap at +x shifts the CoM; the landing face and angle are geometry only.
  Structure octahedron = Octahedron();
  MassModel m;
  m.end_cap_masses = {3.0, 0, 0, 0, 0, 0};
  octahedron = octahedron.WithMassModel(m);
  const LandingPrediction p = PredictLanding(octahedron, octahedron.initial_positions(), {0, 2, 4}, 0);
  EXPECT_EQ(p.landing_nodes, (std::array<int, 3>{0, 2, 5}));
  EXPECT_NEAR(p.rotation_angle, std::acos(1.0 / 3.0), 1e-12);
  EXPECT_NEAR(p.com_ground_displacement.x(), 0.0, 1e-12);
  const Eigen::Vector3d com = CenterOfMass(octahedron, octahedron.initial_positions());
  // Rotating about the edge moves the CoM by 2 sin(θ/2) × its distance to the edge's line.
  const Eigen::Vector3d a(1, 0, 0), e = Eigen::Vector3d(-1, 1, 0).normalized();
  const double distance = ((com - a) - (com - a).dot(e) * e).norm();
  EXPECT_LE(std::abs(p.com_ground_displacement.y()), 2 * std::sin(p.rotation_angle / 2) * distance + 1e-12);
}

TEST(Landing, BadInputIsRefused) {
  const Structure octahedron = Octahedron();
  EXPECT_THROW(PredictLanding(octahedron, octahedron.initial_positions(), {0, 2, 2}, 0), std::invalid_argument);
  EXPECT_THROW(PredictLanding(octahedron, octahedron.initial_positions(), {0, 2, 4}, 3), std::invalid_argument);
  EXPECT_THROW(PredictLanding(octahedron, octahedron.initial_positions(), {0, 2, 9}, 0), std::invalid_argument);
  Positions collinear = octahedron.initial_positions();
  collinear.col(2).setZero();  // between +x and −x
  EXPECT_THROW(PredictLanding(octahedron, collinear, {0, 1, 2}, 0), std::invalid_argument);
  EXPECT_THROW(PredictLanding(octahedron, Positions(3, 5), {0, 2, 4}, 0), std::invalid_argument);
}

}  // namespace
}  // namespace tensegrity
