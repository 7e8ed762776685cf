// Dynamic relaxation and Newton reach the same equilibrium of stacked prism towers.
#include <vector>

#include <gtest/gtest.h>

#include "formfind/dynamic_relaxation.h"
#include "formfind/evaluation.h"
#include "formfind/statics.h"
#include "formfind/tower.h"
#include "optim/newton_solver.h"

namespace tensegrity {
namespace {

// DR and Newton may end translated or rotated: the shapes are compared after the best rigid
// motion (AlignedMaxDistance, which a mirror image, the other twist of a prism with the same
// member lengths, does not pass), and the cable lengths directly.
TEST(PrismTowerAgreement, DynamicRelaxationAndNewtonReachTheSameStableEquilibrium) {
  for (int k : {2, 5}) {
    const Structure tower = PrismTower({.num_stages = k, .num_struts = 4});
    const Eigen::VectorXd actuation = Eigen::VectorXd::Zero(tower.num_cables());
    const DynamicRelaxation dr({.time_step = 0.01, .residual_tolerance = 1e-8});
    const EquilibriumResult a = dr.Solve(tower, actuation);
    ASSERT_TRUE(a.converged()) << a.BriefReport();
    // The mirror image has every member length of the equilibrium but is another shape.
    Positions mirror = a.positions;
    mirror.row(0) *= -1.0;
    EXPECT_GT(AlignedMaxDistance(a.positions, mirror), 0.01) << "k = " << k;
    for (LinearSolverType type : {LinearSolverType::kDense, LinearSolverType::kSparse}) {
      for (NewtonGlobalization globalization :
           {NewtonGlobalization::kLineSearch, NewtonGlobalization::kTrustRegion}) {
        // From the start itself, and after the automatic warm start (on at 5 stages).
        for (NewtonWarmStart warm_start : {NewtonWarmStart::kOff, NewtonWarmStart::kAuto}) {
          const NewtonSolver newton(
              {.linear_solver = type, .globalization = globalization, .warm_start = warm_start});
          const EquilibriumResult b = newton.Solve(tower, actuation);
          ASSERT_TRUE(b.converged()) << b.BriefReport();
          EXPECT_EQ(b.stability, Stability::kStable);
          EXPECT_LT(MaxResidualForce(tower, b.positions, actuation), 1e-9);
          EXPECT_LT((a.cable_lengths - b.cable_lengths).cwiseAbs().maxCoeff(), 1e-6)
              << "k = " << k << ", " << ToString(type) << ", " << ToString(globalization) << ", "
              << ToString(warm_start);
          EXPECT_LT(AlignedMaxDistance(a.positions, b.positions), 1e-6) << "k = " << k;
        }
      }
    }
  }
}

// The DR warm start (to 1 N; to 0.1 N with the damping floor 1/10; to 0.03 N with the
// corotational model and the floor 1/100, and with that model by preconditioned CG and the
// floor 1/10) then the trust region, and the inertia-correcting
// trust region, on towers up to 1,000 members (42 stages; the
// inertia-correcting one to 232): the same equilibrium as DR to 1e-8 N, stable, rod lengths exact.
TEST(PrismTowerAgreement, WarmStartedAndInertiaCorrectedNewtonMatchDynamicRelaxation) {
  for (int k : {5, 10, 42}) {
    const Structure tower = PrismTower({.num_stages = k, .num_struts = 4});
    const Eigen::VectorXd actuation = Eigen::VectorXd::Zero(tower.num_cables());
    const DynamicRelaxation dr({.time_step = 0.01, .residual_tolerance = 1e-8, .max_iterations = 200000});
    const EquilibriumResult a = dr.Solve(tower, actuation);
    ASSERT_TRUE(a.converged()) << a.BriefReport();
    std::vector<NewtonSolverOptions> variants = {
        {.max_iterations = 1000, .globalization = NewtonGlobalization::kTrustRegion,
         .warm_start_residual = 1.0},
        {.max_iterations = 1000, .globalization = NewtonGlobalization::kTrustRegion,
         .trust_region_damping_floor = 0.1, .warm_start_residual = 0.1},
        {.max_iterations = 1000, .globalization = NewtonGlobalization::kTrustRegion,
         .trust_region_damping_floor = 0.01, .trust_region_corotational_model = true},
        {.max_iterations = 1000, .globalization = NewtonGlobalization::kTrustRegion,
         .trust_region_damping_floor = 0.1, .trust_region_cg_iterations = 4}};
    if (k <= 10) {
      variants.push_back({.max_iterations = 1000,
                          .globalization = NewtonGlobalization::kInertiaCorrected});
    }
    for (const NewtonSolverOptions& options : variants) {
      const EquilibriumResult b = NewtonSolver(options).Solve(tower, actuation);
      ASSERT_TRUE(b.converged()) << "k = " << k << ": " << b.BriefReport();
      EXPECT_EQ(b.stability, Stability::kStable);
      EXPECT_LT(MaxResidualForce(tower, b.positions, actuation), 1e-9);
      EXPECT_LT(b.max_rod_length_error, 1e-12);
      EXPECT_LT((a.cable_lengths - b.cable_lengths).cwiseAbs().maxCoeff(), 1e-6)
          << "k = " << k << ", " << ToString(options.globalization) << ": " << b.message;
      EXPECT_LT(AlignedMaxDistance(a.positions, b.positions), 1e-6) << "k = " << k;
    }
  }
}

// The default solver above 60 free coordinates (DR warm start to 0.03 N, then the trust region),
// and the same with the block Gauss-Seidel warm start, on taller towers, up to 2,008 members (84
// stages): the same equilibrium as DR, with rod lengths exact.
TEST(PrismTowerAgreement, TrustRegionNewtonMatchesDynamicRelaxationOnTallTowers) {
  for (int k : {10, 21, 42, 84}) {
    const Structure tower = PrismTower({.num_stages = k, .num_struts = 4});
    const Eigen::VectorXd actuation = Eigen::VectorXd::Zero(tower.num_cables());
    const DynamicRelaxation dr({.time_step = 0.01, .residual_tolerance = 1e-8, .max_iterations = 200000});
    const EquilibriumResult a = dr.Solve(tower, actuation);
    ASSERT_TRUE(a.converged()) << a.BriefReport();
    // The default warm start (DR) and the block Gauss-Seidel one.
    for (NewtonWarmStartMethod method :
         {NewtonWarmStartMethod::kDynamicRelaxation, NewtonWarmStartMethod::kBlockGaussSeidel}) {
      const NewtonSolver newton({.max_iterations = 1000, .warm_start_method = method});
      const EquilibriumResult b = newton.Solve(tower, actuation);
      ASSERT_TRUE(b.converged()) << "k = " << k << ": " << b.BriefReport();
      EXPECT_NE(b.message.find("trust region"), std::string::npos) << b.message;
      EXPECT_EQ(b.stability, Stability::kStable);
      EXPECT_LT(MaxResidualForce(tower, b.positions, actuation), 1e-9);
      EXPECT_LT(b.max_rod_length_error, 1e-12);
      EXPECT_LT((a.cable_lengths - b.cable_lengths).cwiseAbs().maxCoeff(), 1e-6)
          << "k = " << k << ", " << ToString(method);
      EXPECT_LT(AlignedMaxDistance(a.positions, b.positions), 1e-6)
          << "k = " << k << ", " << ToString(method);
    }
  }
}

}  // namespace
}  // namespace tensegrity
