// Dynamic relaxation and Newton reach the same equilibrium of stacked prism towers.
#include <gtest/gtest.h>

#include "formfind/dynamic_relaxation.h"
#include "formfind/statics.h"
#include "formfind/tower.h"
#include "optim/newton_solver.h"

namespace tensegrity {
namespace {

// Positions compared up to the rigid motion: DR and Newton may end translated/rotated, so
// compare cable lengths (invariant) instead.
TEST(PrismTowerAgreement, DynamicRelaxationAndNewtonReachTheSameStableEquilibrium) {
  for (int k : {2, 5}) {
    const Structure tower = PrismTower({.num_stages = k, .num_struts = 4});
    const Eigen::VectorXd actuation = Eigen::VectorXd::Zero(tower.num_cables());
    const DynamicRelaxation dr({.time_step = 0.01, .residual_tolerance = 1e-8});
    const EquilibriumResult a = dr.Solve(tower, actuation);
    ASSERT_TRUE(a.converged()) << a.BriefReport();
    for (LinearSolverType type : {LinearSolverType::kDense, LinearSolverType::kSparse}) {
      const NewtonSolver newton({.linear_solver = type});
      const EquilibriumResult b = newton.Solve(tower, actuation);
      ASSERT_TRUE(b.converged()) << b.BriefReport();
      EXPECT_EQ(b.stability, Stability::kStable);
      EXPECT_LT(MaxResidualForce(tower, b.positions, actuation), 1e-9);
      EXPECT_LT((a.cable_lengths - b.cable_lengths).cwiseAbs().maxCoeff(), 1e-6)
          << "k = " << k;
    }
  }
}

}  // namespace
}  // namespace tensegrity
