// Only built with Ceres (the header has no Ceres dependency; the solver's source is skipped
// otherwise, so these tests are too).
#ifdef TENSEGRITY_WITH_CERES

#include "optim/ceres_solver.h"

#include <cmath>
#include <random>
#include <stdexcept>

#include <gtest/gtest.h>

#include "common/random_forces.h"
#include "formfind/closed_forms.h"
#include "formfind/evaluation.h"
#include "formfind/statics.h"
#include "optim/newton_solver.h"

namespace tensegrity {
namespace {

using testing::RandomForces;

TEST(CeresSolver, RelaxesIcosahedronToExpandedOctahedronUnderZeroActuation) {
  const Structure ball = SixStrutBall();
  const CeresSolver solver;
  const EquilibriumResult result = solver.Solve(ball, Eigen::VectorXd::Zero(24));
  ASSERT_TRUE(result.converged()) << result.BriefReport();
  EXPECT_LE(result.residual, 1e-9);
  EXPECT_LT(result.max_rod_length_error, 1e-12);
  for (int c = 0; c < 24; ++c) {
    EXPECT_NEAR(result.cable_lengths[c], ExpandedOctahedronCableLength(0.69), 1e-10) << ball.CableLabel(c);
  }
  for (int k = 0; k < 3; ++k) {
    EXPECT_NEAR(RodAxisDistance(ball, result.positions, 2 * k, 2 * k + 1), 0.69 / 2, 1e-10);
  }
  EXPECT_EQ(result.stability, Stability::kStable);
  EXPECT_EQ(solver.Name(), "ceres");
}

TEST(CeresSolver, ConvergesOnRandomForcesToTheResidualTolerance) {
  const Structure ball = SixStrutBall();
  const CeresSolver solver;
  std::mt19937 rng(5);
  for (int trial = 0; trial < 20; ++trial) {
    const Eigen::VectorXd forces = RandomForces(&rng, 24);
    const EquilibriumResult result = solver.Solve(ball, forces);
    ASSERT_TRUE(result.converged()) << "trial " << trial << ": " << result.BriefReport();
    EXPECT_LE(result.residual, 1e-9);
    EXPECT_LT(result.max_rod_length_error, 1e-12);
    EXPECT_NE(result.message.find("L-BFGS"), std::string::npos) << result.message;
  }
}

TEST(CeresSolver, SuiteSparsePolishAgreesWithDensePolish) {
  const Structure ball = SixStrutBall();
  const CeresSolver dense;
  const CeresSolver sparse({.sparse_min_rods = 1});
  std::mt19937 rng(9);
  for (int trial = 0; trial < 5; ++trial) {
    const Eigen::VectorXd forces = RandomForces(&rng, 24);
    const EquilibriumResult a = dense.Solve(ball, forces);
    const EquilibriumResult b = sparse.Solve(ball, forces);
    ASSERT_TRUE(a.converged() && b.converged()) << a.BriefReport() << " / " << b.BriefReport();
    EXPECT_LT((a.cable_lengths - b.cable_lengths).cwiseAbs().maxCoeff(), 1e-9);
  }
}

TEST(CeresSolver, PolishAloneConvergesFromACloseStart) {
  // Start from the Newton solution of nearby forces: Levenberg–Marquardt only.
  const Structure ball = SixStrutBall();
  std::mt19937 rng(13);
  const Eigen::VectorXd forces = RandomForces(&rng, 24);
  const EquilibriumResult near = NewtonSolver().Solve(ball, forces * 1.01);
  const CeresSolver polish_only({.max_energy_iterations = 0});
  const EquilibriumResult result = polish_only.Solve(ball, forces, {.start = near.positions});
  ASSERT_TRUE(result.converged()) << result.BriefReport();
  EXPECT_NE(result.message.find("0 L-BFGS"), std::string::npos) << result.message;
  const EquilibriumResult newton = NewtonSolver().Solve(ball, forces);
  EXPECT_LT((result.cable_lengths - newton.cable_lengths).cwiseAbs().maxCoeff(), 1e-9);
}

TEST(CeresSolver, ReportsNonConvergenceInTheResult) {
  const CeresSolver solver({.max_energy_iterations = 2, .max_polish_iterations = 1});
  const EquilibriumResult result = solver.Solve(SixStrutBall(), Eigen::VectorXd::Constant(24, 30.0));
  EXPECT_FALSE(result.converged());
  EXPECT_EQ(result.termination, EquilibriumTermination::kMaxIterations);
  EXPECT_GT(result.residual, 1e-9);
}

TEST(CeresSolver, RejectsInvalidOptionsNamingTheField) {
  std::string why;
  EXPECT_FALSE(CeresSolverOptions{.residual_tolerance = 0}.IsValid(&why));
  EXPECT_NE(why.find("residual_tolerance"), std::string::npos) << why;
  EXPECT_FALSE((CeresSolverOptions{.residual_tolerance = 1e-3, .polish_residual = 1e-4}.IsValid(&why)));
  EXPECT_NE(why.find("polish_residual"), std::string::npos) << why;
  EXPECT_FALSE(CeresSolverOptions{.lbfgs_rank = 0}.IsValid(&why));
  EXPECT_NE(why.find("lbfgs_rank"), std::string::npos) << why;
  EXPECT_TRUE(CeresSolverOptions{}.IsValid(&why));
  EXPECT_THROW(CeresSolver({.max_polish_iterations = 0}), std::invalid_argument);
}

}  // namespace
}  // namespace tensegrity

#endif  // TENSEGRITY_WITH_CERES
