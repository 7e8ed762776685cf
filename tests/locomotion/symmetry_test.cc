#include "locomotion/symmetry.h"

#include <set>

#include <gtest/gtest.h>

#include "formfind/evaluation.h"
#include "optim/equilibrium_solvers.h"

namespace tensegrity::locomotion {
namespace {

struct Fixture {
  Structure ball = SixStrutBall();
  std::unique_ptr<EquilibriumSolver> solver = MakeEquilibriumSolver("newton");
  FaceGraph graph = BuildFaceGraph(ball, ZeroActuationShape(ball, *solver));
  SymmetryGroup group = ComputeSymmetryGroup(ball, graph);
};
const Fixture& F() {
  static const Fixture f;
  return f;
}

// The expanded octahedron's symmetries that keep rods and cables: the pyritohedral group T_h
// (the tetrahedral rotations with the inversion), order 24, half of them proper.
TEST(Symmetry, SixStrutGroupIsPyritohedralOfOrder24) {
  const SymmetryGroup& group = F().group;
  EXPECT_EQ(group.order(), 24);
  int proper = 0;
  for (const Symmetry& g : group.elements) proper += g.proper() ? 1 : 0;
  EXPECT_EQ(proper, 12);
  for (int i = 0; i < F().ball.num_nodes(); ++i) EXPECT_EQ(group.elements[0].nodes[i], i);
}

TEST(Symmetry, MapsCablesToCablesRodsToRodsAndIsOrthogonal) {
  const Fixture& f = F();
  Positions centred = f.graph.shape;
  centred.colwise() -= f.graph.center_of_mass;
  for (const Symmetry& g : f.group.elements) {
    std::set<int> cables(g.cables.begin(), g.cables.end()), rods(g.rods.begin(), g.rods.end());
    EXPECT_EQ(cables.size(), 24u);
    EXPECT_FALSE(cables.count(-1));
    EXPECT_EQ(rods.size(), 6u);
    for (int r = 0; r < 6; ++r) {
      const int a = g.nodes[f.ball.rod(r).node_a], b = g.nodes[f.ball.rod(r).node_b];
      EXPECT_EQ(f.ball.RodOfNode(a), f.ball.RodOfNode(b));
    }
    EXPECT_NEAR((g.orthogonal.transpose() * g.orthogonal - Eigen::Matrix3d::Identity()).norm(), 0,
                1e-12);
    for (int i = 0; i < f.ball.num_nodes(); ++i) {
      EXPECT_NEAR((g.orthogonal * centred.col(i) - centred.col(g.nodes[i])).norm(), 0.0, 1e-9);
    }
    std::set<int> faces(g.faces.begin(), g.faces.end());
    EXPECT_EQ(faces.size(), 20u);
    for (std::size_t k = 0; k < g.faces.size(); ++k) {
      EXPECT_EQ(f.graph.faces[k].closed, f.graph.faces[g.faces[k]].closed);
    }
  }
}

// Orbits of (face, edge): closed -> open (24 pairs), open -> closed (24), open -> open (12).
TEST(Symmetry, SixStrutHasThreeTransitionClasses) {
  const auto classes = TransitionClasses(F().graph, F().group);
  ASSERT_EQ(classes.size(), 3u);
  int total = 0;
  for (const TransitionClass& c : classes) {
    total += static_cast<int>(c.members.size());
    if (c.from_closed) {
      EXPECT_FALSE(c.to_closed);
      EXPECT_EQ(c.members.size(), 24u);
    } else if (c.to_closed) {
      EXPECT_EQ(c.members.size(), 24u);
    } else {
      EXPECT_EQ(c.members.size(), 12u);
    }
  }
  EXPECT_EQ(total, 60);
}

// A step for one (face, edge) mapped by every symmetry re-solves to the mapped shape (pairwise
// node distances permuted) with the same signed distance on the mapped (face, edge).
TEST(Symmetry, MappedStepResolvesToMappedShapeWithTheSameScore) {
  const Fixture& f = F();
  Eigen::VectorXd forces(24);
  for (int c = 0; c < 24; ++c) forces(c) = 2.0 + 1.5 * ((c * 7) % 11);
  const EquilibriumResult base = f.solver->Solve(f.ball, forces);
  ASSERT_TRUE(base.converged());
  const Eigen::Vector3d com = CenterOfMass(f.ball, base.positions);
  const auto classes = TransitionClasses(f.graph, f.group);
  for (const TransitionClass& cls : classes) {
    const double score = HullSignedEdgeDistance(f.graph, cls.face, cls.edge, base.positions, com);
    for (std::size_t m = 0; m < cls.members.size(); ++m) {
      const Symmetry& g = f.group.elements[cls.element[m]];
      const EquilibriumResult mapped = f.solver->Solve(f.ball, MapForces(g, forces));
      ASSERT_TRUE(mapped.converged());
      for (int i = 0; i < 12; ++i) {
        for (int j = 0; j < 12; ++j) {
          EXPECT_NEAR((base.positions.col(i) - base.positions.col(j)).norm(),
                      (mapped.positions.col(g.nodes[i]) - mapped.positions.col(g.nodes[j])).norm(),
                      1e-6);
        }
      }
      const double mapped_score =
          HullSignedEdgeDistance(f.graph, cls.members[m][0], cls.members[m][1], mapped.positions,
                                 CenterOfMass(f.ball, mapped.positions));
      EXPECT_NEAR(mapped_score, score, 1e-6);
    }
  }
}

TEST(Symmetry, RefusesForcesOfWrongSize) {
  EXPECT_THROW(MapForces(F().group.elements[0], Eigen::VectorXd::Zero(5)), std::invalid_argument);
}

}  // namespace
}  // namespace tensegrity::locomotion
