#include "search/problem.h"

#include <cmath>
#include <limits>
#include <memory>
#include <stdexcept>
#include <string>

#include <gtest/gtest.h>

#include "formfind/closed_forms.h"
#include "formfind/dynamic_relaxation.h"
#include "formfind/evaluation.h"
#include "formfind/structure.h"
#include "search_test_util.h"

namespace tensegrity {
namespace {

using ::tensegrity::testing::BallProblem;

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

// Expects IsValid to refuse the problem with a message containing `needle`.
void ExpectRefused(const SearchProblem& problem, const std::string& needle) {
  std::string why;
  EXPECT_FALSE(problem.IsValid(&why));
  EXPECT_NE(why.find(needle), std::string::npos) << "message: " << why;
}

TEST(SearchProblem, DimensionIsTheCableCountUnlessCablesAreListed) {
  SearchProblem problem = BallProblem();
  EXPECT_EQ(problem.dimension(), 24);
  problem.actuated_cables = {3, 7, 11};
  EXPECT_EQ(problem.dimension(), 3);
  EXPECT_EQ(SearchProblem{}.dimension(), 0);
}

TEST(SearchProblem, DefaultsAreTheActuatorRangeOfTable1) {
  const SearchProblem problem;
  EXPECT_EQ(problem.force_min, 0.0);
  EXPECT_EQ(problem.force_max, 45.0);
  EXPECT_TRUE(problem.validity.check_rod_clearance);
}

TEST(SearchProblem, FullActuationPutsDecisionsOnListedCablesAndFixedForceElsewhere) {
  SearchProblem problem = BallProblem();
  problem.actuated_cables = {5, 2};
  problem.fixed_force = 7.5;
  const Eigen::VectorXd full = problem.FullActuation(Eigen::Vector2d(30.0, 20.0));
  ASSERT_EQ(full.size(), 24);
  EXPECT_EQ(full[5], 30.0);
  EXPECT_EQ(full[2], 20.0);
  for (int c = 0; c < 24; ++c) {
    if (c != 5 && c != 2) EXPECT_EQ(full[c], 7.5) << "cable " << c;
  }
  EXPECT_THROW(problem.FullActuation(Eigen::Vector3d(1, 2, 3)), std::invalid_argument);
}

TEST(SearchProblem, FullActuationOfAllCablesIsTheDecisionItself) {
  const SearchProblem problem = BallProblem();
  const Eigen::VectorXd decision = Eigen::VectorXd::LinSpaced(24, 1.0, 24.0);
  EXPECT_EQ(problem.FullActuation(decision), decision);
}

TEST(SearchProblem, AcceptsThePapersProblem) {
  std::string why;
  EXPECT_TRUE(BallProblem().IsValid(&why)) << why;
}

TEST(SearchProblem, RefusesMissingStructureOrSolver) {
  SearchProblem problem = BallProblem();
  problem.structure = nullptr;
  ExpectRefused(problem, "structure");
  problem = BallProblem();
  problem.solver = nullptr;
  ExpectRefused(problem, "solver");
}

TEST(SearchProblem, RefusesBadActuatedCables) {
  SearchProblem problem = BallProblem();
  problem.actuated_cables = {0, 24};
  ExpectRefused(problem, "actuated_cables[1] = 24");
  problem.actuated_cables = {-1};
  ExpectRefused(problem, "actuated_cables[0] = -1");
  problem.actuated_cables = {4, 9, 4};
  ExpectRefused(problem, "listed twice");
}

TEST(SearchProblem, RefusesBadForceRanges) {
  SearchProblem problem = BallProblem();
  problem.force_min = 30.0;
  problem.force_max = 20.0;
  ExpectRefused(problem, "force_min = 30 N > force_max = 20 N");
  problem = BallProblem();
  problem.force_max = kNaN;
  ExpectRefused(problem, "force_max = nan");
  problem = BallProblem();
  problem.force_min = -1.0;
  ExpectRefused(problem, "force_min = -1 N");
  problem = BallProblem();
  problem.fixed_force = std::numeric_limits<double>::infinity();
  ExpectRefused(problem, "fixed_force = inf");
}

TEST(SearchProblem, RefusesBadObjectiveAndValidityOptions) {
  SearchProblem problem = BallProblem();
  problem.objective.support_face = 8;  // the ball has closed faces 0..7
  ExpectRefused(problem, "objective");
  problem = BallProblem();
  problem.validity.min_rod_clearance = kNaN;
  ExpectRefused(problem, "min_rod_clearance");
  problem = BallProblem();
  problem.validity.min_rod_clearance = -0.001;  // would let rods pass through each other
  ExpectRefused(problem, "min_rod_clearance = -0.001 m; must be finite and >= 0");
  problem = BallProblem();
  problem.validity.min_cable_length = 0.5;
  problem.validity.max_cable_length = 0.4;
  ExpectRefused(problem, "must be min <= max");
  problem = BallProblem();
  problem.validity.max_cable_length = -0.4;
  ExpectRefused(problem, "max_cable_length = -0.4");
}

TEST(EvaluateCandidate, RefusesDecisionVectorsOfTheWrongLengthOrNotFinite) {
  const SearchProblem problem = BallProblem();
  try {
    EvaluateCandidate(problem, Eigen::VectorXd::Zero(23));
    FAIL() << "a 23-vector was accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("23 values for a problem of dimension 24"),
              std::string::npos)
        << e.what();
  }
  Eigen::VectorXd decision = Eigen::VectorXd::Constant(24, 10.0);
  decision[6] = kNaN;
  try {
    EvaluateCandidate(problem, decision);
    FAIL() << "a NaN force was accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("force 6 = nan N; must be finite"), std::string::npos)
        << e.what();
  }
}

TEST(EvaluateCandidate, ZeroForcesGiveTheExpandedOctahedronScoredByTheObjective) {
  const SearchProblem problem = BallProblem();
  const CandidateEvaluation c = EvaluateCandidate(problem, Eigen::VectorXd::Zero(24));
  ASSERT_TRUE(c.converged) << c.equilibrium.BriefReport();
  EXPECT_TRUE(c.valid) << c.invalid_reason;
  EXPECT_TRUE(c.invalid_reason.empty());
  // closed-form oracle (docs/architecture.md): every cable sqrt(6)/4 R0 long.
  const double expected = ExpandedOctahedronCableLength(0.69);
  for (int i = 0; i < 24; ++i) EXPECT_NEAR(c.equilibrium.cable_lengths[i], expected, 1e-5);
  const Evaluation direct = Evaluate(*problem.structure, c.equilibrium.positions);
  EXPECT_EQ(c.evaluation.score, direct.score);
  EXPECT_EQ(c.selectable_score(), c.evaluation.score);
  EXPECT_GT(c.clearance.gap, 0.0);
  EXPECT_EQ(c.forces, Eigen::VectorXd::Zero(24));
}

TEST(EvaluateCandidate, FlagsANonConvergedSolveWithoutScoringIt) {
  DynamicRelaxationOptions dr;
  dr.max_iterations = 10;
  const SearchProblem problem = BallProblem(dr);
  const CandidateEvaluation c = EvaluateCandidate(problem, Eigen::VectorXd::Constant(24, 20.0));
  EXPECT_FALSE(c.converged);
  EXPECT_FALSE(c.valid);
  EXPECT_TRUE(std::isnan(c.evaluation.score));
  EXPECT_EQ(c.selectable_score(), std::numeric_limits<double>::infinity());
  EXPECT_EQ(c.invalid_reason.rfind("not converged: max_iterations after 10 iterations, residual ",
                                   0),
            0u)
      << c.invalid_reason;
}

TEST(EvaluateCandidate, FlagsAForceOutsideTheActuatorRange) {
  const SearchProblem problem = BallProblem();
  Eigen::VectorXd decision = Eigen::VectorXd::Constant(24, 20.0);
  decision[3] = 46.0;
  const CandidateEvaluation c = EvaluateCandidate(problem, decision);
  EXPECT_TRUE(c.converged);
  EXPECT_FALSE(c.valid);
  EXPECT_TRUE(std::isfinite(c.evaluation.score));
  EXPECT_EQ(c.invalid_reason, "force 3 = 46 N outside [0, 45] N");
}

TEST(EvaluateCandidate, FlagsOverlappingRodsOnlyWhenClearanceIsChecked) {
  // Rods 0.2 m thick: parallel rods of the expanded octahedron (R0/2 = 0.345 m apart) overlap.
  SixStrutOptions fat;
  fat.rod_radius = 0.2;
  SearchProblem problem = BallProblem();
  problem.structure = std::make_shared<const Structure>(SixStrutBall(fat));
  const CandidateEvaluation c = EvaluateCandidate(problem, Eigen::VectorXd::Zero(24));
  ASSERT_TRUE(c.converged);
  EXPECT_FALSE(c.valid);
  EXPECT_LT(c.clearance.gap, -0.05);
  EXPECT_NE(c.invalid_reason.find("overlap: gap -"), std::string::npos) << c.invalid_reason;
  EXPECT_EQ(c.invalid_reason.rfind("rods " + std::to_string(c.clearance.rod_a) + " and " +
                                       std::to_string(c.clearance.rod_b),
                                   0),
            0u)
      << c.invalid_reason;
  EXPECT_NE(c.invalid_reason.find("< 0 m"), std::string::npos) << c.invalid_reason;

  problem.validity.check_rod_clearance = false;
  const CandidateEvaluation unchecked = EvaluateCandidate(problem, Eigen::VectorXd::Zero(24));
  EXPECT_TRUE(unchecked.valid) << unchecked.invalid_reason;
  EXPECT_EQ(unchecked.evaluation.score, c.evaluation.score);
}

TEST(EvaluateCandidate, FlagsRodsCloserThanTheRequiredClearance) {
  SearchProblem problem = BallProblem();
  problem.validity.min_rod_clearance = 1.0;  // more than any two rods of the ball are apart
  const CandidateEvaluation c = EvaluateCandidate(problem, Eigen::VectorXd::Zero(24));
  EXPECT_FALSE(c.valid);
  EXPECT_NE(c.invalid_reason.find("too close"), std::string::npos) << c.invalid_reason;
  EXPECT_NE(c.invalid_reason.find("< 1 m"), std::string::npos) << c.invalid_reason;
}

TEST(EvaluateCandidate, FlagsACableLengthOutsideTheStroke) {
  SearchProblem problem = BallProblem();
  problem.validity.max_cable_length = 0.4;  // the expanded octahedron's cables are 0.4225 m
  CandidateEvaluation c = EvaluateCandidate(problem, Eigen::VectorXd::Zero(24));
  EXPECT_FALSE(c.valid);
  EXPECT_NE(c.invalid_reason.find("outside the stroke [nan, 0.4] m"), std::string::npos)
      << c.invalid_reason;
  EXPECT_EQ(c.invalid_reason.rfind("cable 0", 0), 0u) << c.invalid_reason;

  problem.validity.max_cable_length = kNaN;
  problem.validity.min_cable_length = 0.43;
  c = EvaluateCandidate(problem, Eigen::VectorXd::Zero(24));
  EXPECT_FALSE(c.valid);
  EXPECT_NE(c.invalid_reason.find("outside the stroke [0.43, nan] m"), std::string::npos)
      << c.invalid_reason;

  problem.validity.min_cable_length = 0.40;
  problem.validity.max_cable_length = 0.45;
  c = EvaluateCandidate(problem, Eigen::VectorXd::Zero(24));
  EXPECT_TRUE(c.valid) << c.invalid_reason;
}

TEST(EvaluateCandidate, ChecksOnlyTheActuatedCablesAgainstTheStroke) {
  SearchProblem problem = BallProblem();
  problem.actuated_cables = {5, 9};
  problem.validity.max_cable_length = 0.4;
  // All cables are equally long at zero force, so checking every cable would name cable 0.
  CandidateEvaluation c = EvaluateCandidate(problem, Eigen::Vector2d::Zero());
  EXPECT_FALSE(c.valid);
  EXPECT_EQ(c.invalid_reason.rfind(problem.structure->CableLabel(5) + " length", 0), 0u)
      << c.invalid_reason;
}

}  // namespace
}  // namespace tensegrity
