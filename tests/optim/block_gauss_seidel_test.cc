// Nonlinear block Gauss-Seidel (optim/block_gauss_seidel.h): its blocks, its descent, its
// equilibrium against dynamic relaxation, and the Newton warm start built on it.
#include "optim/block_gauss_seidel.h"

#include <algorithm>
#include <set>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include <gtest/gtest.h>

#include "formfind/dynamic_relaxation.h"
#include "formfind/evaluation.h"
#include "formfind/statics.h"
#include "formfind/structure.h"
#include "formfind/tower.h"
#include "optim/newton_solver.h"
#include "optim/rod_coordinates.h"

namespace tensegrity {
namespace {

double Energy(const Structure& structure, const Eigen::VectorXd& actuation, const Positions& x) {
  Positions gradient;
  return EnergyAndNodeGradient(structure, actuation, x, &gradient);
}

TEST(GaussSeidelBlocks, AreTheStagesOfAPrismTowerInChainOrder) {
  const int stages = 6, struts = 4;
  const Structure tower = PrismTower({.num_stages = stages, .num_struts = struts});
  const std::vector<std::vector<int>> blocks = GaussSeidelBlocks(tower);
  ASSERT_EQ(static_cast<int>(blocks.size()), stages);
  std::vector<int> stage_of_block;
  for (const std::vector<int>& block : blocks) {
    ASSERT_EQ(static_cast<int>(block.size()), struts);
    // PrismTower numbers stage s's rods s·n .. s·n + n − 1.
    const int stage = block[0] / struts;
    for (int r : block) EXPECT_EQ(r / struts, stage) << "rod " << r;
    stage_of_block.push_back(stage);
  }
  // Along the chain, from one end.
  for (std::size_t b = 1; b < blocks.size(); ++b) {
    EXPECT_EQ(std::abs(stage_of_block[b] - stage_of_block[b - 1]), 1) << "block " << b;
  }
}

TEST(GaussSeidelBlocks, CoverEveryRodOnceWithinTheSizeCap) {
  const Structure ball = SixStrutBall();
  for (int cap : {1, 2, 4, 8}) {
    const std::vector<std::vector<int>> blocks = GaussSeidelBlocks(ball, {.max_block_rods = cap});
    std::multiset<int> rods;
    for (const std::vector<int>& block : blocks) {
      EXPECT_GE(static_cast<int>(block.size()), 1);
      EXPECT_LE(static_cast<int>(block.size()), cap);
      rods.insert(block.begin(), block.end());
    }
    EXPECT_EQ(static_cast<int>(rods.size()), ball.num_rods()) << "cap " << cap;
    for (int r = 0; r < ball.num_rods(); ++r) EXPECT_EQ(rods.count(r), 1u) << "rod " << r;
  }
  // Every pair of neighbouring rods of the ball shares two cables: one block of all six.
  EXPECT_EQ(GaussSeidelBlocks(ball).size(), 1u);
}

TEST(BlockGaussSeidel, RejectsInvalidOptionsAndInputsNamingTheField) {
  const Structure tower = PrismTower({.num_stages = 2});
  const Eigen::VectorXd actuation = Eigen::VectorXd::Zero(tower.num_cables());
  try {
    RelaxByBlockGaussSeidel(tower, actuation, tower.initial_positions(), {.max_block_rods = 0});
    ADD_FAILURE() << "no exception";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("max_block_rods"), std::string::npos) << e.what();
  }
  EXPECT_THROW(RelaxByBlockGaussSeidel(tower, actuation, tower.initial_positions(),
                                       {.strong_coupling = 0}),
               std::invalid_argument);
  EXPECT_THROW(RelaxByBlockGaussSeidel(tower, Eigen::VectorXd::Zero(2), tower.initial_positions()),
               std::invalid_argument);
  EXPECT_THROW(NewtonSolver({.warm_start_max_sweeps = 0}), std::invalid_argument);
  EXPECT_EQ(NewtonWarmStartMethodFromString("block_gauss_seidel"),
            NewtonWarmStartMethod::kBlockGaussSeidel);
  EXPECT_THROW(NewtonWarmStartMethodFromString("gauss"), std::invalid_argument);
}

// Each sweep lowers E (the carried blocks move only where the block separates the visited rods
// from the rest); with actuation on every cable, run long, the sweeps reach DR's equilibrium:
// the residual force (measured independently of the blocks' own derivatives) goes to ~0.
TEST(BlockGaussSeidel, NeverRaisesTheEnergyAndReachesDynamicRelaxationsEquilibrium) {
  const Structure tower = PrismTower({.num_stages = 6, .num_struts = 3});
  const Eigen::VectorXd actuation = Eigen::VectorXd::Constant(tower.num_cables(), 2.0);
  Positions x = tower.initial_positions();
  double energy = Energy(tower, actuation, x);
  for (int sweep = 0; sweep < 40; ++sweep) {
    const BlockGaussSeidelResult r = RelaxByBlockGaussSeidel(tower, actuation, x, {.max_sweeps = 1});
    EXPECT_LE(r.energy, energy + 1e-12 * std::abs(energy)) << "sweep " << sweep;
    EXPECT_DOUBLE_EQ(r.energy, Energy(tower, actuation, r.positions));
    energy = r.energy;
    x = r.positions;
  }
  EXPECT_LT(MaxRodLengthError(tower, x), 1e-12);
  EXPECT_LT(MaxResidualForce(tower, x, actuation), 1e-5);
  const DynamicRelaxation dr({.time_step = 0.01, .residual_tolerance = 1e-8, .max_iterations = 200000});
  const EquilibriumResult a = dr.Solve(tower, actuation);
  ASSERT_TRUE(a.converged()) << a.BriefReport();
  EXPECT_LT(AlignedMaxDistance(a.positions, x), 1e-4);
}

// Where blocks do not separate the visited rods from the others (single rods of the ball, or
// pairs), the carry is withheld there, and E still never rises.
TEST(BlockGaussSeidel, NeverRaisesTheEnergyWhereBlocksDoNotSeparate) {
  const Structure ball = SixStrutBall();
  const Eigen::VectorXd actuation = Eigen::VectorXd::Zero(ball.num_cables());
  for (int cap : {1, 2, 3}) {
    Positions x = ball.initial_positions();
    double energy = Energy(ball, actuation, x);
    for (int sweep = 0; sweep < 10; ++sweep) {
      const BlockGaussSeidelResult r =
          RelaxByBlockGaussSeidel(ball, actuation, x, {.max_sweeps = 1, .max_block_rods = cap});
      EXPECT_LE(r.energy, energy + 1e-12 * std::abs(energy)) << "cap " << cap << ", sweep " << sweep;
      energy = r.energy;
      x = r.positions;
    }
  }
}

// Carrying the unvisited stages with each stage's rigid motion passes the twist and shortening
// a stage makes on along the tower in one sweep; plain block Gauss-Seidel lets it decay from
// stage to stage. 42 stages (1,000 members), 10 sweeps each.
TEST(BlockGaussSeidel, CarryingTheUnvisitedBlocksSettlesATallTowerThatPlainSweepsDoNot) {
  const Structure tower = PrismTower({.num_stages = 42, .num_struts = 4});
  const Eigen::VectorXd actuation = Eigen::VectorXd::Zero(tower.num_cables());
  const BlockGaussSeidelResult carried =
      RelaxByBlockGaussSeidel(tower, actuation, tower.initial_positions(), {.max_sweeps = 10});
  const BlockGaussSeidelResult plain = RelaxByBlockGaussSeidel(
      tower, actuation, tower.initial_positions(), {.max_sweeps = 10, .carry = false});
  EXPECT_LT(carried.residual, 0.05);
  EXPECT_GT(plain.residual, 10.0);
  EXPECT_LT(carried.energy, plain.energy);
}

// The Newton solver with the block Gauss-Seidel warm start: the same equilibrium as DR on towers
// (with and without actuation) and as the default Newton solve on the six-strut ball (the warm
// start forced on there), stable, rod lengths exact, and the same bits on two threads at once.
TEST(BlockGaussSeidel, WarmStartedNewtonMatchesDynamicRelaxationAndTheDefaultSolver) {
  const NewtonSolverOptions options{.max_iterations = 200,
                                    .warm_start_method = NewtonWarmStartMethod::kBlockGaussSeidel};
  for (int k : {5, 21}) {
    for (double f : {0.0, 1.0}) {
      const Structure tower = PrismTower({.num_stages = k, .num_struts = 4});
      const Eigen::VectorXd actuation = Eigen::VectorXd::Constant(tower.num_cables(), f);
      const DynamicRelaxation dr(
          {.time_step = 0.01, .residual_tolerance = 1e-8, .max_iterations = 200000});
      const EquilibriumResult a = dr.Solve(tower, actuation);
      ASSERT_TRUE(a.converged()) << a.BriefReport();
      const EquilibriumResult b = NewtonSolver(options).Solve(tower, actuation);
      ASSERT_TRUE(b.converged()) << "k = " << k << ": " << b.BriefReport();
      EXPECT_NE(b.message.find("block Gauss-Seidel warm-start sweeps"), std::string::npos)
          << b.message;
      EXPECT_EQ(b.stability, Stability::kStable);
      EXPECT_LT(MaxResidualForce(tower, b.positions, actuation), 1e-9);
      EXPECT_LT(b.max_rod_length_error, 1e-12);
      EXPECT_LT((a.cable_lengths - b.cable_lengths).cwiseAbs().maxCoeff(), 1e-6)
          << "k = " << k << ", actuation " << f;
      EXPECT_LT(AlignedMaxDistance(a.positions, b.positions), 1e-6) << "k = " << k;
    }
  }
  const Structure ball = SixStrutBall();
  const Eigen::VectorXd actuation = Eigen::VectorXd::Zero(ball.num_cables());
  const EquilibriumResult plain = NewtonSolver().Solve(ball, actuation);
  NewtonSolverOptions forced = options;
  forced.warm_start = NewtonWarmStart::kOn;
  const NewtonSolver warm(forced);
  const EquilibriumResult b = warm.Solve(ball, actuation);
  ASSERT_TRUE(plain.converged() && b.converged()) << b.BriefReport();
  EXPECT_LT((plain.cable_lengths - b.cable_lengths).cwiseAbs().maxCoeff(), 1e-8);
  EXPECT_LT(AlignedMaxDistance(plain.positions, b.positions), 1e-8);
  EXPECT_EQ(b.stability, Stability::kStable);
  // No shared state: two threads solving the same tower at once give the same bits.
  const Structure tower = PrismTower({.num_stages = 10, .num_struts = 4});
  const Eigen::VectorXd zero = Eigen::VectorXd::Zero(tower.num_cables());
  const NewtonSolver solver(options);
  EquilibriumResult x, y;
  std::thread tx([&] { x = solver.Solve(tower, zero); });
  std::thread ty([&] { y = solver.Solve(tower, zero); });
  tx.join();
  ty.join();
  EXPECT_TRUE(x.positions == y.positions);
  EXPECT_TRUE(x.positions == solver.Solve(tower, zero).positions);
}

}  // namespace
}  // namespace tensegrity
