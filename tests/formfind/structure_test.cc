#include "formfind/structure.h"

#include <cmath>
#include <set>
#include <stdexcept>

#include <gtest/gtest.h>

#include "formfind/evaluation.h"
#include "formfind/statics.h"

namespace tensegrity {
namespace {

TEST(SixStrutBall, HasSixRodsTwentyFourCablesAndEightClosedFaces) {
  const Structure s = SixStrutBall();
  EXPECT_EQ(s.num_nodes(), 12);
  EXPECT_EQ(s.num_rods(), 6);
  EXPECT_EQ(s.num_cables(), 24);
  EXPECT_EQ(s.closed_faces().size(), 8u);
  for (int i = 0; i < 12; ++i) {
    int degree = 0;
    for (const Cable& c : s.cables()) degree += (c.node_a == i) + (c.node_b == i);
    EXPECT_EQ(degree, 4) << "node " << i;
  }
}

TEST(SixStrutBall, StartsFromRegularIcosahedronWithRodsOfLengthR0) {
  const Structure s = SixStrutBall();
  EXPECT_LT(MaxRodLengthError(s, s.initial_positions()), 1e-15);
  // Every cable is an icosahedron edge: R0 / φ long.
  const double phi = (1 + std::sqrt(5.0)) / 2;
  const Eigen::VectorXd lengths = CableLengths(s, s.initial_positions());
  for (int c = 0; c < 24; ++c) EXPECT_NEAR(lengths[c], 0.69 / phi, 1e-12);
  // All nodes on a sphere of the circumradius.
  for (int i = 0; i < 12; ++i) {
    EXPECT_NEAR(s.initial_positions().col(i).norm(),
                0.69 / (2 * phi) * std::sqrt(1 + phi * phi), 1e-12);
  }
}

TEST(SixStrutBall, ClosedFacesAreTrianglesOfThreeCables) {
  const Structure s = SixStrutBall();
  for (const Face& f : s.closed_faces()) {
    std::set<int> rods;
    for (int e = 0; e < 3; ++e) {
      const Cable& c = s.cable(f.cables[e]);
      const int a = f.nodes[e], b = f.nodes[(e + 1) % 3];
      EXPECT_TRUE((c.node_a == a && c.node_b == b) || (c.node_a == b && c.node_b == a));
      rods.insert(s.RodOfNode(f.nodes[e]));
    }
    EXPECT_EQ(rods.size(), 3u) << "a closed face touches three different rods";
  }
}

TEST(RegularPrism, HasTwoClosedFacesForThreeStruts) {
  const Structure s = RegularPrism({.num_struts = 3});
  EXPECT_EQ(s.num_rods(), 3);
  EXPECT_EQ(s.num_cables(), 9);
  EXPECT_EQ(s.closed_faces().size(), 2u);
  EXPECT_EQ(RegularPrism({.num_struts = 5}).closed_faces().size(), 0u);
}

TEST(Structure, RefusesRodsSharingANode) {
  Positions x(3, 3);
  x << 0, 1, 0, 0, 0, 1, 0, 0, 0;
  try {
    Structure({}, x, {{.node_a = 0, .node_b = 1, .length = 1}, {.node_a = 0, .node_b = 2, .length = 1}}, {});
    FAIL() << "expected std::invalid_argument";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("exactly one rod"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("node 0"), std::string::npos) << e.what();
  }
}

TEST(Structure, RefusesNegativeRestLengthNamingTheCable) {
  Positions x(3, 4);
  x << 0, 1, 0, 1, 0, 0, 1, 1, 0, 0, 0, 0;
  try {
    Structure({}, x, {{.node_a = 0, .node_b = 1, .length = 1}, {.node_a = 2, .node_b = 3, .length = 1}},
              {{.node_a = 0, .node_b = 2, .rest_length = -0.3, .stiffness = 1}});
    FAIL() << "expected std::invalid_argument";
  } catch (const std::invalid_argument& e) {
    EXPECT_EQ(std::string(e.what()), "cable 0 (n0-n2): rest_length = -0.3 m; must be finite and > 0");
  }
}

TEST(Structure, RefusesNonFiniteCoordinate) {
  Positions x = SixStrutBall().initial_positions();
  x(1, 5) = std::nan("");
  const Structure s = SixStrutBall();
  EXPECT_THROW(Structure({}, x, s.rods(), s.cables()), std::invalid_argument);
}

TEST(Structure, RefusesUnknownNodeName) {
  EXPECT_THROW(SixStrutBall().NodeIndex("n99"), std::invalid_argument);
  EXPECT_EQ(SixStrutBall().NodeIndex("n7"), 7);
}

TEST(SixStrutBall, RefusesInvalidOptions) {
  EXPECT_THROW(SixStrutBall({.stiffness = -1}), std::invalid_argument);
  EXPECT_THROW(SixStrutBall({.rod_length = std::nan("")}), std::invalid_argument);
}

}  // namespace
}  // namespace tensegrity
