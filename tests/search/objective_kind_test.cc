// The search's objective kinds (SearchProblem::objective_kind): names, validation, the robust
// value (the linearised worst case over the actuator-error box) against the nominal score at
// D = 0, against the sampled robust check, and the tipping objective from the ramp.
#include <cmath>
#include <memory>
#include <stdexcept>
#include <string>

#include <gtest/gtest.h>

#include "formfind/structure.h"
#include "optim/newton_solver.h"
#include "search/candidate_evaluator.h"
#include "search/problem.h"
#include "step/step_check.h"
#include "search_test_util.h"

namespace tensegrity {
namespace {

SearchProblem BallProblem() {
  SearchProblem problem = testing::NewtonBallProblem();
  problem.force_min = 2.0;
  problem.force_max = 30.0;
  return problem;
}

// A smooth, valid step of the ball: a few cables pulled (a paper-style actuation).
Eigen::VectorXd SomeForces(const SearchProblem& problem) {
  Eigen::VectorXd forces = Eigen::VectorXd::Constant(problem.dimension(), 4.0);
  for (int c : {0, 5, 9, 14, 20}) forces[c] = 25.0;
  return forces;
}

TEST(ObjectiveKind, NamesRoundTripAndAnUnknownNameIsRefusedWithTheChoices) {
  for (ObjectiveKind kind :
       {ObjectiveKind::kNominal, ObjectiveKind::kRobust, ObjectiveKind::kTipping}) {
    EXPECT_EQ(ObjectiveKindFromString(ToString(kind)), kind);
  }
  try {
    ObjectiveKindFromString("worst");
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("'worst'"), std::string::npos);
    EXPECT_NE(std::string(e.what()).find("nominal, robust, tipping"), std::string::npos);
  }
}

TEST(ObjectiveKind, ProblemRefusesANegativeErrorAndTippingWithoutTheRamp) {
  SearchProblem problem = BallProblem();
  std::string why;
  problem.objective_kind = ObjectiveKind::kRobust;
  problem.objective_actuator_error = -1.0;
  EXPECT_FALSE(problem.IsValid(&why));
  EXPECT_NE(why.find("objective_actuator_error = -1"), std::string::npos) << why;
  problem.objective_actuator_error = 2.0;
  EXPECT_TRUE(problem.IsValid(&why)) << why;
  problem.objective_kind = ObjectiveKind::kTipping;
  EXPECT_FALSE(problem.IsValid(&why));
  EXPECT_NE(why.find("tipping"), std::string::npos) << why;
  problem.step_checker = std::make_shared<const StepChecker>(*problem.structure);
  EXPECT_TRUE(problem.IsValid(&why)) << why;
}

TEST(RobustObjective, EqualsTheNominalScoreAtZeroErrorAndNominalStaysUntouched) {
  SearchProblem problem = BallProblem();
  const Eigen::VectorXd forces = SomeForces(problem);
  const CandidateEvaluation nominal = EvaluateCandidate(problem, forces);
  ASSERT_TRUE(nominal.valid) << nominal.invalid_reason;
  EXPECT_TRUE(std::isnan(nominal.objective_value));
  EXPECT_EQ(nominal.selectable_score(), nominal.evaluation.score);
  problem.objective_kind = ObjectiveKind::kRobust;
  problem.objective_actuator_error = 0.0;
  const CandidateEvaluation robust = EvaluateCandidate(problem, forces);
  ASSERT_TRUE(robust.valid) << robust.invalid_reason;
  // The value is taken at the positions put back on the rod lengths: equal to rounding.
  EXPECT_NEAR(robust.objective_value, nominal.evaluation.score, 1e-10);
  for (int i = 0; i < nominal.evaluation.distances.size(); ++i) {
    EXPECT_NEAR(robust.objective_distances[i], nominal.evaluation.distances[i], 1e-10) << i;
  }
  EXPECT_EQ(robust.evaluation.score, nominal.evaluation.score);
}

TEST(RobustObjective, BoundsTheSampledWorstCaseAndAgreesWithItForSmallErrors) {
  // The linearised worst case is an estimate of the worst over the box: above every sample up
  // to the linearisation error (second order in D), and close to the sampled 95th percentile
  // when D is small.
  SearchProblem problem = BallProblem();
  const Eigen::VectorXd forces = SomeForces(problem);
  for (double d : {0.2, 1.0}) {
    SCOPED_TRACE(d);
    problem.objective_kind = ObjectiveKind::kRobust;
    problem.objective_actuator_error = d;
    const CandidateEvaluation robust = EvaluateCandidate(problem, forces);
    ASSERT_TRUE(robust.valid) << robust.invalid_reason;
    EXPECT_GT(robust.objective_value, robust.evaluation.score);
    const StepReport report = CheckStep(
        *problem.structure, problem.FullActuation(forces), robust.equilibrium.positions,
        StepCheckOptions{.robustness = {.actuator_error = d, .force_min = problem.force_min,
                                        .samples = 40, .seed = 3}});
    ASSERT_TRUE(std::isfinite(report.robust_p95)) << report.BriefReport();
    EXPECT_NEAR(robust.objective_value, report.robust_bound, 1e-9);
    EXPECT_GE(robust.objective_value, report.robust_worst - report.robust_linearisation_error);
    // The box's corner is worse than 95 % of uniform samples; the gap scales with D.
    EXPECT_LE(robust.objective_value - report.robust_p95,
              (robust.objective_value - robust.evaluation.score) + 1e-9);
  }
}

TEST(RobustObjective, EvaluatorGivesPerPairRobustValuesAndRefusesGradients) {
  SearchProblem problem = BallProblem();
  problem.objective_kind = ObjectiveKind::kRobust;
  problem.objective_actuator_error = 1.0;
  SearchResult result;
  CandidateEvaluator evaluator(problem, {}, &result, 5);
  const EvaluatedPoint* point = evaluator.Evaluate(SomeForces(problem));
  ASSERT_NE(point, nullptr);
  ASSERT_TRUE(point->valid) << point->message;
  double best = std::numeric_limits<double>::infinity();
  for (int p = 0; p < static_cast<int>(evaluator.pairs().size()); ++p) {
    EXPECT_GE(evaluator.Objective(*point, p),
              point->distances[evaluator.pairs()[p].index()] - 1e-10);
    best = std::min(best, evaluator.Objective(*point, p));
  }
  EXPECT_EQ(best, point->objective);
  EXPECT_EQ(best, result.best.objective_value);
  Eigen::VectorXd gradient;
  EXPECT_FALSE(evaluator.ObjectiveGradient(*point, 0, &gradient));
  EXPECT_NE(point->message.find("linearised robust objective has no exact gradient"),
            std::string::npos)
      << point->message;
}

TEST(TippingObjective, IsTheRampsTippingFractionOfTheCandidate) {
  SearchProblem problem = BallProblem();
  problem.objective_kind = ObjectiveKind::kTipping;
  problem.step_checker = std::make_shared<const StepChecker>(*problem.structure);
  const CandidateEvaluation candidate = EvaluateCandidate(problem, SomeForces(problem));
  ASSERT_TRUE(candidate.step.has_value());
  if (!candidate.valid) GTEST_SKIP() << candidate.invalid_reason;
  const double tipping = candidate.step->tipping_fraction;
  if (std::isfinite(tipping)) {
    EXPECT_EQ(candidate.objective_value, tipping);
    EXPECT_GT(tipping, 0.0);
    EXPECT_LE(tipping, 1.0);
  } else {
    EXPECT_EQ(candidate.objective_value, 1.0 + std::max(candidate.evaluation.score, 0.0));
  }
  EXPECT_EQ(candidate.selectable_score(), candidate.objective_value);
}

}  // namespace
}  // namespace tensegrity
