#include "formfind/tower.h"

#include <stdexcept>

#include <gtest/gtest.h>

#include "formfind/dynamic_relaxation.h"
#include "formfind/statics.h"

namespace tensegrity {
namespace {

TEST(PrismTower, HasTwoNKNodesNKRodsAndThreeNKPlusTwoNKMinusOneCables) {
  for (int k : {1, 2, 5}) {
    for (int n : {3, 4, 6}) {
      const Structure tower = PrismTower({.num_stages = k, .num_struts = n});
      EXPECT_EQ(tower.num_nodes(), 2 * n * k);
      EXPECT_EQ(tower.num_rods(), n * k);
      EXPECT_EQ(tower.num_cables(), 3 * n * k + 2 * n * (k - 1));
      for (int node = 0; node < tower.num_nodes(); ++node) EXPECT_GE(tower.RodOfNode(node), 0);
    }
  }
}

TEST(PrismTower, OneStageIsTheRegularPrism) {
  const Structure tower = PrismTower({.num_stages = 1, .num_struts = 4});
  const Structure prism = RegularPrism({.num_struts = 4});
  ASSERT_EQ(tower.num_cables(), prism.num_cables());
  EXPECT_TRUE(tower.initial_positions().isApprox(prism.initial_positions(), 1e-12));
  for (int c = 0; c < tower.num_cables(); ++c) {
    EXPECT_EQ(tower.cable(c).node_a, prism.cable(c).node_a);
    EXPECT_EQ(tower.cable(c).node_b, prism.cable(c).node_b);
    EXPECT_NEAR(tower.cable(c).rest_length, prism.cable(c).rest_length, 1e-12);
  }
}

TEST(PrismTower, RejectsInvalidOptionsNamingTheField) {
  try {
    PrismTower({.num_stages = 2, .overlap = 1.5});
    FAIL() << "expected std::invalid_argument";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("overlap"), std::string::npos) << e.what();
  }
  EXPECT_THROW(PrismTower({.num_stages = 0}), std::invalid_argument);
  EXPECT_THROW(PrismTower({.num_struts = 2}), std::invalid_argument);
}

TEST(PrismTower, RelaxesUnderDynamicRelaxationWithRodsAtLength) {
  const Structure tower = PrismTower({.num_stages = 4, .num_struts = 3});
  const DynamicRelaxation dr({.time_step = 0.01, .residual_tolerance = 1e-6});
  const Eigen::VectorXd actuation = Eigen::VectorXd::Zero(tower.num_cables());
  const EquilibriumResult r = dr.Solve(tower, actuation);
  ASSERT_TRUE(r.converged()) << r.BriefReport();
  EXPECT_LT(MaxResidualForce(tower, r.positions, actuation), 1e-6);
  EXPECT_LT(MaxRodLengthError(tower, r.positions), 1e-12);
  // Prestressed: every cable of the relaxed tower is taut.
  EXPECT_GT(r.cable_tensions.minCoeff(), 0.0);
}

}  // namespace
}  // namespace tensegrity
