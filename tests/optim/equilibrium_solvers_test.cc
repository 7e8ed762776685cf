#include "optim/equilibrium_solvers.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include <gtest/gtest.h>

#include "common/solver_threads.h"
#include "formfind/closed_forms.h"
#include "formfind/statics.h"

namespace tensegrity {
namespace {

std::string ThrownMessage(const std::string& name, const EquilibriumSolverOptions& options = {}) {
  try {
    MakeEquilibriumSolver(name, options);
  } catch (const std::invalid_argument& error) {
    return error.what();
  }
  return "";
}

TEST(EquilibriumSolverRegistry, ListsTheSolversOfThisBuild) {
  const std::vector<std::string> names = EquilibriumSolverNames();
  EXPECT_NE(std::find(names.begin(), names.end(), "dr"), names.end());
  EXPECT_NE(std::find(names.begin(), names.end(), "newton"), names.end());
#ifdef TENSEGRITY_WITH_CERES
  EXPECT_NE(std::find(names.begin(), names.end(), "ceres"), names.end());
#else
  EXPECT_EQ(std::find(names.begin(), names.end(), "ceres"), names.end());
#endif
}

TEST(EquilibriumSolverRegistry, RefusesAnUnknownNameListingTheValidOnes) {
  const std::string message = ThrownMessage("nwton");
  ASSERT_FALSE(message.empty()) << "an unknown name must throw std::invalid_argument";
  EXPECT_NE(message.find("'nwton'"), std::string::npos) << message;
  for (const std::string& name : EquilibriumSolverNames()) {
    EXPECT_NE(message.find("'" + name + "'"), std::string::npos) << message;
  }
  std::string why;
  EXPECT_FALSE(EquilibriumSolverOptions{}.IsValid("nwton", &why));
  EXPECT_NE(why.find("unknown"), std::string::npos) << why;
}

TEST(EquilibriumSolverRegistry, ExplainsHowToGetCeresOrBuildsIt) {
#ifdef TENSEGRITY_WITH_CERES
  EXPECT_EQ(MakeEquilibriumSolver("ceres")->Name(), "ceres");
#else
  EXPECT_EQ(ThrownMessage("ceres"),
            "solver 'ceres' needs Ceres; configure with -DTENSEGRITY_WITH_CERES=ON");
#endif
}

TEST(EquilibriumSolverRegistry, PassesEachSolverItsOwnOptions) {
  EquilibriumSolverOptions options;
  options.newton.residual_tolerance = -1;
  EXPECT_NE(ThrownMessage("newton", options).find("residual_tolerance"), std::string::npos);
  EXPECT_NO_THROW(MakeEquilibriumSolver("dr", options));  // DR does not use Newton's options
  options = {};
  options.dr.time_step = -1;
  EXPECT_FALSE(ThrownMessage("dr", options).empty());
  std::string why;
  EXPECT_FALSE(options.IsValid("dr", &why));
  EXPECT_TRUE(options.IsValid("newton", &why));
}

// One conformance suite for every registered solver.
class EverySolver : public ::testing::TestWithParam<std::string> {};

TEST_P(EverySolver, RelaxesIcosahedronToExpandedOctahedronUnderZeroActuation) {
  EquilibriumSolverOptions options;
  options.dr.residual_tolerance = 1e-9;
  const auto solver = MakeEquilibriumSolver(GetParam(), options);
  EXPECT_EQ(solver->Name(), GetParam());
  const EquilibriumResult result = solver->Solve(SixStrutBall(), Eigen::VectorXd::Zero(24));
  ASSERT_TRUE(result.converged()) << result.BriefReport();
  EXPECT_LE(result.residual, 1e-9);
  EXPECT_NEAR(result.cable_lengths.minCoeff(), ExpandedOctahedronCableLength(0.69), 1e-8);
  EXPECT_NEAR(result.cable_lengths.maxCoeff(), ExpandedOctahedronCableLength(0.69), 1e-8);
  EXPECT_TRUE(std::isfinite(result.wall_time_s));
}

TEST_P(EverySolver, RejectsBadInputBeforeAnyWork) {
  const auto solver = MakeEquilibriumSolver(GetParam());
  const Structure ball = SixStrutBall();
  EXPECT_THROW(solver->Solve(ball, Eigen::VectorXd::Zero(23)), std::invalid_argument);
  Eigen::VectorXd forces = Eigen::VectorXd::Zero(24);
  forces[3] = std::nan("");
  EXPECT_THROW(solver->Solve(ball, forces), std::invalid_argument);
  EXPECT_THROW(solver->Solve(ball, Eigen::VectorXd::Zero(24), {.start = Positions::Zero(3, 11)}),
               std::invalid_argument);
}

TEST_P(EverySolver, GivesIdenticalResultsForIdenticalInput) {
  const auto solver = MakeEquilibriumSolver(GetParam());
  const Eigen::VectorXd forces = Eigen::VectorXd::LinSpaced(24, 0.0, 45.0);
  const EquilibriumResult a = solver->Solve(SixStrutBall(), forces);
  const EquilibriumResult b = solver->Solve(SixStrutBall(), forces);
  EXPECT_EQ(a.positions, b.positions);
  EXPECT_EQ(a.iterations, b.iterations);
}

TEST_P(EverySolver, GivesTheSameResultsWhenSharedBetweenThreads) {
  const auto solver = MakeEquilibriumSolver(GetParam());
  const Structure ball = SixStrutBall();
  std::vector<Eigen::VectorXd> forces;
  for (int i = 0; i < 8; ++i) forces.push_back(Eigen::VectorXd::LinSpaced(24, 5.0 * i, 45.0 - 2.0 * i));
  testing::ExpectSameResultsWhenSharedBetweenThreads(*solver, ball, forces, 4);
}

INSTANTIATE_TEST_SUITE_P(Registry, EverySolver, ::testing::ValuesIn(EquilibriumSolverNames()),
                         [](const auto& info) { return info.param; });

}  // namespace
}  // namespace tensegrity
