#include "optim/newton_solver.h"

#include <algorithm>
#include <cmath>
#include <random>
#include <stdexcept>
#include <thread>
#include <vector>

#include <Eigen/Geometry>
#include <gtest/gtest.h>

#include "common/random_forces.h"
#include "common/solver_threads.h"
#include "formfind/closed_forms.h"
#include "formfind/evaluation.h"
#include "formfind/statics.h"
#include "formfind/tower.h"

namespace tensegrity {
namespace {

using testing::RandomForces;

// Twist of the top polygon relative to the bottom one about the prism axis, degrees; the range
// over all vertical pairs (b_i, t_i) (formfind/closed_forms.h, PrismTwistAngles).
std::pair<double, double> PrismTwistRange(const Positions& x, int n) {
  const std::vector<double> angles = PrismTwistAngles(x, n);
  const auto [lo, hi] = std::minmax_element(angles.begin(), angles.end());
  return {*lo, *hi};
}

TEST(NewtonSolver, RelaxesIcosahedronToExpandedOctahedronUnderZeroActuation) {
  const Structure ball = SixStrutBall();
  const NewtonSolver solver;
  const EquilibriumResult result = solver.Solve(ball, Eigen::VectorXd::Zero(24));
  ASSERT_TRUE(result.converged()) << result.BriefReport();
  EXPECT_LE(result.residual, 1e-9);
  EXPECT_LT(result.max_rod_length_error, 1e-13);
  const double r0 = 0.69;
  for (int c = 0; c < 24; ++c) {
    EXPECT_NEAR(result.cable_lengths[c], ExpandedOctahedronCableLength(r0), 1e-10) << ball.CableLabel(c);
  }
  // Parallel rods (2k, 2k+1) are R0/2 apart.
  for (int k = 0; k < 3; ++k) {
    EXPECT_NEAR(RodAxisDistance(ball, result.positions, 2 * k, 2 * k + 1), r0 / 2, 1e-10);
  }
  EXPECT_EQ(result.stability, Stability::kStable);
  EXPECT_EQ(solver.Name(), "newton");
}

TEST(NewtonSolver, ConvergesOnRandomForcesWithRodLengthsExact) {
  const Structure ball = SixStrutBall();
  const NewtonSolver solver;
  std::mt19937 rng(7);
  for (int trial = 0; trial < 60; ++trial) {
    const Eigen::VectorXd forces = RandomForces(&rng, 24);
    const EquilibriumResult result = solver.Solve(ball, forces);
    ASSERT_TRUE(result.converged()) << "trial " << trial << ": " << result.BriefReport();
    EXPECT_LE(result.residual, 1e-9);
    EXPECT_EQ(result.residual, MaxResidualForce(ball, result.positions, forces));
    EXPECT_LT(result.max_rod_length_error, 1e-13);
    EXPECT_LE(result.iterations, 30);
    EXPECT_EQ(result.stability, Stability::kStable) << "trial " << trial;
  }
}

TEST(NewtonSolver, SparsePathMatchesDensePathOnTheSixStrutBall) {
  const Structure ball = SixStrutBall();
  const NewtonSolver dense({.linear_solver = LinearSolverType::kDense});
  const NewtonSolver sparse({.linear_solver = LinearSolverType::kSparse});
  std::mt19937 rng(11);
  for (int trial = 0; trial < 10; ++trial) {
    const Eigen::VectorXd forces = RandomForces(&rng, 24);
    const EquilibriumResult a = dense.Solve(ball, forces);
    const EquilibriumResult b = sparse.Solve(ball, forces);
    ASSERT_TRUE(a.converged() && b.converged());
    EXPECT_NE(a.message.find("dense"), std::string::npos) << a.message;
    EXPECT_NE(b.message.find("sparse"), std::string::npos) << b.message;
    // Same gauge (rod 0 pinned), so the same positions without any alignment.
    EXPECT_LT((a.positions - b.positions).cwiseAbs().maxCoeff(), 1e-9);
    EXPECT_EQ(a.stability, b.stability);
  }
}

TEST(NewtonSolver, TwistsRegularPrismsByNinetyMinus180OverNOnDenseAndSparsePaths) {
  for (int n : {3, 4, 5, 8, 12, 20}) {
    const Structure prism = RegularPrism({.num_struts = n});
    const Eigen::VectorXd forces = Eigen::VectorXd::Zero(prism.num_cables());
    for (LinearSolverType type :
         {LinearSolverType::kDense, LinearSolverType::kSparse, LinearSolverType::kAuto}) {
      const EquilibriumResult result = NewtonSolver({.linear_solver = type}).Solve(prism, forces);
      ASSERT_TRUE(result.converged()) << n << " " << ToString(type) << ": " << result.BriefReport();
      const auto [lo, hi] = PrismTwistRange(result.positions, n);
      EXPECT_NEAR(lo, RegularPrismTwistDegrees(n), 1e-6) << n << " struts, " << ToString(type);
      EXPECT_NEAR(hi, RegularPrismTwistDegrees(n), 1e-6) << n << " struts, " << ToString(type);
      EXPECT_EQ(result.stability, Stability::kStable);
    }
  }
  // 20 struts: 94 free coordinates, above the automatic switch.
  const EquilibriumResult automatic =
      NewtonSolver().Solve(RegularPrism({.num_struts = 20}), Eigen::VectorXd::Zero(60));
  EXPECT_NE(automatic.message.find("sparse"), std::string::npos) << automatic.message;
}

TEST(NewtonSolver, ReportsNonConvergenceInTheResultNotByException) {
  const NewtonSolver solver({.max_iterations = 1});
  const EquilibriumResult result = solver.Solve(SixStrutBall(), Eigen::VectorXd::Constant(24, 20.0));
  EXPECT_EQ(result.termination, EquilibriumTermination::kMaxIterations);
  EXPECT_FALSE(result.converged());
  EXPECT_GT(result.residual, 1e-9);
  EXPECT_NE(result.message.find("residual"), std::string::npos) << result.message;
  EXPECT_EQ(result.stability, Stability::kNotComputed);
}

TEST(NewtonSolver, RejectsInvalidOptionsNamingTheField) {
  std::string why;
  EXPECT_FALSE(NewtonSolverOptions{.residual_tolerance = 0}.IsValid(&why));
  EXPECT_NE(why.find("residual_tolerance"), std::string::npos) << why;
  EXPECT_FALSE(NewtonSolverOptions{.max_iterations = 0}.IsValid(&why));
  EXPECT_NE(why.find("max_iterations"), std::string::npos) << why;
  EXPECT_FALSE(NewtonSolverOptions{.armijo = 0.7}.IsValid(&why));
  EXPECT_NE(why.find("armijo"), std::string::npos) << why;
  EXPECT_FALSE(NewtonSolverOptions{.max_step = -1}.IsValid(&why));
  EXPECT_FALSE((NewtonSolverOptions{.initial_damping = 1, .max_damping = 0.5}.IsValid(&why)));
  EXPECT_NE(why.find("max_damping"), std::string::npos) << why;
  EXPECT_FALSE(NewtonSolverOptions{.trust_region_initial_damping = 0}.IsValid(&why));
  EXPECT_NE(why.find("trust_region_initial_damping"), std::string::npos) << why;
  EXPECT_FALSE(NewtonSolverOptions{.trust_region_min_gain_ratio = 0.5}.IsValid(&why));
  EXPECT_NE(why.find("trust_region_min_gain_ratio"), std::string::npos) << why;
  EXPECT_FALSE(NewtonSolverOptions{.trust_region_damping_floor = 1}.IsValid(&why));
  EXPECT_NE(why.find("trust_region_damping_floor"), std::string::npos) << why;
  EXPECT_FALSE(NewtonSolverOptions{.min_pivot = 0}.IsValid(&why));
  EXPECT_NE(why.find("min_pivot"), std::string::npos) << why;
  EXPECT_FALSE(NewtonSolverOptions{.trust_region_warm_start_damping = 0}.IsValid(&why));
  EXPECT_NE(why.find("trust_region_warm_start_damping"), std::string::npos) << why;
  EXPECT_FALSE(NewtonSolverOptions{.warm_start_residual = -1}.IsValid(&why));
  EXPECT_NE(why.find("warm_start_residual"), std::string::npos) << why;
  EXPECT_FALSE(NewtonSolverOptions{.warm_start_max_iterations = 0}.IsValid(&why));
  EXPECT_NE(why.find("warm_start_max_iterations"), std::string::npos) << why;
  EXPECT_FALSE(NewtonSolverOptions{.trust_region_cg_iterations = -1}.IsValid(&why));
  EXPECT_NE(why.find("trust_region_cg_iterations"), std::string::npos) << why;
  EXPECT_FALSE(NewtonSolverOptions{.trust_region_cg_tolerance = 1}.IsValid(&why));
  EXPECT_NE(why.find("trust_region_cg_tolerance"), std::string::npos) << why;
  EXPECT_TRUE(NewtonSolverOptions{}.IsValid(&why));
  EXPECT_THROW(NewtonSolver({.residual_tolerance = -1}), std::invalid_argument);
}

TEST(NewtonSolver, NamesItsGlobalizationsBothWays) {
  for (NewtonGlobalization g : {NewtonGlobalization::kAuto, NewtonGlobalization::kLineSearch,
                                NewtonGlobalization::kTrustRegion,
                                NewtonGlobalization::kInertiaCorrected}) {
    EXPECT_EQ(NewtonGlobalizationFromString(ToString(g)), g);
  }
  EXPECT_THROW(NewtonGlobalizationFromString("dogleg"), std::invalid_argument);
}

// The trust region and the line search reach the same equilibria of the six-strut ball (the
// trust region's corotational retraction lets the gauge drift at second order, so cable lengths
// are compared), both with rod lengths exact.
TEST(NewtonSolver, TrustRegionReachesTheLineSearchEquilibriaOnTheSixStrutBall) {
  const Structure ball = SixStrutBall();
  const NewtonSolver line_search({.globalization = NewtonGlobalization::kLineSearch});
  const NewtonSolver trust_region({.globalization = NewtonGlobalization::kTrustRegion});
  std::mt19937 rng(5);
  for (int trial = 0; trial < 30; ++trial) {
    const Eigen::VectorXd forces = RandomForces(&rng, 24);
    const EquilibriumResult a = line_search.Solve(ball, forces);
    const EquilibriumResult b = trust_region.Solve(ball, forces);
    ASSERT_TRUE(a.converged()) << a.BriefReport();
    ASSERT_TRUE(b.converged()) << "trial " << trial << ": " << b.BriefReport();
    EXPECT_LE(b.residual, 1e-9);
    EXPECT_LT(b.max_rod_length_error, 1e-13);
    EXPECT_EQ(b.stability, Stability::kStable);
    EXPECT_LT((a.cable_lengths - b.cable_lengths).cwiseAbs().maxCoeff(), 1e-9) << "trial " << trial;
  }
}

// The inertia-correcting trust region and a DR warm start (then the line search, the
// six-strut's default) reach the line search's equilibria of the six-strut ball.
TEST(NewtonSolver, InertiaCorrectedAndWarmStartedSolvesReachTheLineSearchEquilibria) {
  const Structure ball = SixStrutBall();
  const NewtonSolver line_search({.globalization = NewtonGlobalization::kLineSearch});
  const NewtonSolver corrected({.globalization = NewtonGlobalization::kInertiaCorrected});
  const NewtonSolver warm({.globalization = NewtonGlobalization::kLineSearch,
                           .warm_start = NewtonWarmStart::kOn, .warm_start_residual = 1.0,
                           .warm_start_method = NewtonWarmStartMethod::kDynamicRelaxation});
  std::mt19937 rng(11);
  for (int trial = 0; trial < 10; ++trial) {
    const Eigen::VectorXd forces = RandomForces(&rng, 24);
    const EquilibriumResult a = line_search.Solve(ball, forces);
    ASSERT_TRUE(a.converged()) << a.BriefReport();
    for (const NewtonSolver* solver : {&corrected, &warm}) {
      const EquilibriumResult b = solver->Solve(ball, forces);
      ASSERT_TRUE(b.converged()) << "trial " << trial << ": " << b.BriefReport();
      EXPECT_LE(b.residual, 1e-9);
      EXPECT_LT(b.max_rod_length_error, 1e-13);
      EXPECT_EQ(b.stability, Stability::kStable);
      EXPECT_LT((a.cable_lengths - b.cable_lengths).cwiseAbs().maxCoeff(), 1e-9)
          << "trial " << trial << ": " << b.message;
    }
    EXPECT_NE(warm.Solve(ball, forces).message.find("DR warm-start steps"), std::string::npos);
  }
}

// The automatic warm start (block Gauss-Seidel sweeps by default) runs first on structures above
// dense_max_dimension free coordinates only: a 5-stage tower (134), not the six-strut ball (24);
// off: never.
TEST(NewtonSolver, WarmStartsAutomaticallyAboveTheDenseSizeOnly) {
  const Structure tower = PrismTower({.num_stages = 5, .num_struts = 4});
  const Eigen::VectorXd zero = Eigen::VectorXd::Zero(tower.num_cables());
  const EquilibriumResult automatic = NewtonSolver().Solve(tower, zero);
  const EquilibriumResult off = NewtonSolver({.warm_start = NewtonWarmStart::kOff}).Solve(tower, zero);
  ASSERT_TRUE(automatic.converged()) << automatic.BriefReport();
  ASSERT_TRUE(off.converged()) << off.BriefReport();
  EXPECT_NE(automatic.message.find("block Gauss-Seidel warm-start sweeps"), std::string::npos)
      << automatic.message;
  EXPECT_EQ(off.message.find("warm-start"), std::string::npos) << off.message;
  EXPECT_LT(automatic.iterations, off.iterations);
  EXPECT_LT((automatic.cable_lengths - off.cable_lengths).cwiseAbs().maxCoeff(), 1e-8);
  const Structure ball = SixStrutBall();
  const EquilibriumResult small = NewtonSolver().Solve(ball, Eigen::VectorXd::Constant(24, 10.0));
  ASSERT_TRUE(small.converged()) << small.BriefReport();
  EXPECT_EQ(small.message.find("warm-start"), std::string::npos) << small.message;
  EXPECT_THROW(NewtonWarmStartFromString("sometimes"), std::invalid_argument);
}

// The sparse workspace kept between solves on one thread (keep_symbolic_analysis) gives the
// same numbers, bit for bit, as a fresh one: for new actuations of the same tower, for another
// tower, and for a copy of the first with its cables listed in reverse (same sizes, another
// pattern order: the workspace must not be reused for it).
TEST(NewtonSolver, KeptSymbolicAnalysisGivesTheSameNumbersAsAFreshOne) {
  const Structure tower = PrismTower({.num_stages = 10, .num_struts = 4});
  const Structure shorter = PrismTower({.num_stages = 5, .num_struts = 4});
  std::vector<Cable> reversed(tower.cables().rbegin(), tower.cables().rend());
  const Structure reordered(tower.node_names(), tower.initial_positions(), tower.rods(), reversed);
  const NewtonSolver kept;
  const NewtonSolver fresh({.keep_symbolic_analysis = false});
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> force(0.0, 2.0);
  const std::vector<const Structure*> sequence = {&tower, &tower, &shorter, &reordered, &tower};
  for (std::size_t i = 0; i < sequence.size(); ++i) {
    const Structure& s = *sequence[i];
    Eigen::VectorXd actuation(s.num_cables());
    for (int c = 0; c < actuation.size(); ++c) actuation[c] = force(rng);
    const EquilibriumResult a = kept.Solve(s, actuation);
    const EquilibriumResult b = fresh.Solve(s, actuation);
    ASSERT_TRUE(a.converged()) << "solve " << i << ": " << a.BriefReport();
    EXPECT_EQ(a.iterations, b.iterations) << "solve " << i;
    EXPECT_TRUE(a.positions == b.positions) << "solve " << i;
    EXPECT_EQ(a.stability, b.stability) << "solve " << i;
  }
}

TEST(NewtonSolver, RejectsActuationOfTheWrongSize) {
  EXPECT_THROW(NewtonSolver().Solve(SixStrutBall(), Eigen::VectorXd::Zero(23)),
               std::invalid_argument);
}

TEST(NewtonSolver, GivesTheSameResultsWhenSharedBetweenThreads) {
  const Structure ball = SixStrutBall();
  const NewtonSolver solver;
  std::mt19937 rng(3);
  std::vector<Eigen::VectorXd> forces;
  for (int i = 0; i < 16; ++i) forces.push_back(RandomForces(&rng, 24));
  testing::ExpectSameResultsWhenSharedBetweenThreads(solver, ball, forces, 4);
}

// The sparse path with its per-thread workspaces (a 5-stage tower: trust region, warm start):
// each thread's solves give the serial results, whichever candidates that thread solved before.
TEST(NewtonSolver, SparseSolvesWithKeptWorkspacesGiveTheSameResultsOnAnyThread) {
  const Structure tower = PrismTower({.num_stages = 5, .num_struts = 4});
  const NewtonSolver solver;
  std::mt19937 rng(9);
  std::uniform_real_distribution<double> force(0.0, 2.0);
  std::vector<Eigen::VectorXd> forces;
  for (int i = 0; i < 8; ++i) {
    Eigen::VectorXd f(tower.num_cables());
    for (int c = 0; c < f.size(); ++c) f[c] = force(rng);
    forces.push_back(f);
  }
  testing::ExpectSameResultsWhenSharedBetweenThreads(solver, tower, forces, 3);
}

// Two rods crossing at right angles at their midpoints, a square of four cables joining their
// ends. By symmetry an equilibrium for equal forces. Turning one rod in the plane by s changes
// the lengths to √2·√(1 ± s): their sum falls (Σ l ≈ 4√2 (1 − s²/8)), so with slack, actuated
// cables the cross is a saddle of E = Σ F l, while taut stiff cables (rest length 1) make it a
// minimum.
Structure CrossedRods(double rest_length) {
  Positions x(3, 4);
  x << -1, 1, 0, 0,  //
      0, 0, -1, 1,   //
      0, 0, 0, 0;
  std::vector<Rod> rods = {{.node_a = 0, .node_b = 1, .length = 2.0},
                           {.node_a = 2, .node_b = 3, .length = 2.0}};
  std::vector<Cable> cables;
  for (int a : {0, 1}) {
    for (int b : {2, 3}) {
      cables.push_back({.node_a = a, .node_b = b, .rest_length = rest_length, .stiffness = 450});
    }
  }
  return Structure({}, x, rods, cables);
}

TEST(EquilibriumStability, FlagsASaddleAsUnstableAndAMinimumAsStable) {
  const Eigen::VectorXd forces = Eigen::VectorXd::Constant(4, 10.0);
  const Structure slack = CrossedRods(2.0);
  const Structure taut = CrossedRods(1.0);
  for (const Structure* structure : {&slack, &taut}) {
    EXPECT_LE(MaxResidualForce(*structure, structure->initial_positions(), forces), 1e-12);
  }
  for (LinearSolverType type : {LinearSolverType::kDense, LinearSolverType::kSparse}) {
    EXPECT_EQ(EquilibriumStability(slack, forces, slack.initial_positions(), 1e-10, type),
              Stability::kUnstable);
    EXPECT_EQ(EquilibriumStability(taut, forces, taut.initial_positions(), 1e-10, type),
              Stability::kStable);
  }
  // Newton started on the saddle has nothing to do (zero residual) and says so.
  const EquilibriumResult held = NewtonSolver().Solve(slack, forces);
  ASSERT_TRUE(held.converged());
  EXPECT_EQ(held.iterations, 0);
  EXPECT_EQ(held.stability, Stability::kUnstable);
}

TEST(EquilibriumStability, FlagsAnAllSlackMechanismAsUnstable) {
  // Rest lengths longer than any cable and no actuation: every configuration is an equilibrium.
  const Structure ball = SixStrutBall({.rest_length = 2.0});
  const EquilibriumResult result = NewtonSolver().Solve(ball, Eigen::VectorXd::Zero(24));
  ASSERT_TRUE(result.converged());
  EXPECT_EQ(result.iterations, 0);
  EXPECT_EQ(result.stability, Stability::kUnstable);
}

}  // namespace
}  // namespace tensegrity
