// Exact gradients of the robust (scenario form) and tipping objectives, against central finite
// differences of the objective values re-solved from scratch, and the gradient strategies that
// use them.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <memory>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "formfind/structure.h"
#include "optim/grounded_statics.h"
#include "optim/newton_solver.h"
#include "search/candidate_evaluator.h"
#include "search/nlopt_strategy.h"
#include "search/problem.h"
#include "search/strategy_registry.h"
#include "search_test_util.h"
#include "step/step_check.h"

namespace tensegrity {
namespace {

SearchProblem BallProblem() {
  SearchProblem problem;
  problem.structure = std::make_shared<const Structure>(SixStrutBall());
  problem.solver = std::make_shared<const NewtonSolver>();
  problem.force_min = 2.0;
  problem.force_max = 30.0;
  return problem;
}

// A smooth, valid step of the ball (a paper-style actuation); cable 3 sits near f_min so that
// the scenarios' clipping is exercised.
Eigen::VectorXd SomeForces(const SearchProblem& problem) {
  Eigen::VectorXd forces = Eigen::VectorXd::Constant(problem.dimension(), 4.0);
  for (int c : {0, 5, 9, 14, 20}) forces[c] = 25.0;
  forces[3] = 2.5;
  return forces;
}

SearchProblem ScenarioProblem(double error) {
  SearchProblem problem = BallProblem();
  problem.objective_kind = ObjectiveKind::kRobust;
  problem.robust_form = RobustForm::kScenario;
  problem.objective_actuator_error = error;
  problem.robust_scenarios = 4;
  return problem;
}

TEST(RobustScenarios, PerturbationsAreFixedCornersInAntitheticPairs) {
  const Eigen::VectorXd a = RobustScenarioPerturbation(24, 2.0, 7, 1);
  const Eigen::VectorXd b = RobustScenarioPerturbation(24, 2.0, 7, 2);
  EXPECT_EQ(a, RobustScenarioPerturbation(24, 2.0, 7, 1));
  EXPECT_EQ(b, -a);
  EXPECT_EQ(a.cwiseAbs(), Eigen::VectorXd::Constant(24, 2.0));
  EXPECT_NE(a, RobustScenarioPerturbation(24, 2.0, 7, 3));
  EXPECT_NE(a, RobustScenarioPerturbation(24, 2.0, 8, 1));
  EXPECT_THROW(RobustScenarioPerturbation(24, 2.0, 7, 0), std::invalid_argument);
  EXPECT_EQ(RobustFormFromString(ToString(RobustForm::kScenario)), RobustForm::kScenario);
  EXPECT_THROW(RobustFormFromString("corner"), std::invalid_argument);
  SearchProblem problem = ScenarioProblem(1.0);
  problem.robust_scenarios = 0;
  std::string why;
  EXPECT_FALSE(problem.IsValid(&why));
  EXPECT_NE(why.find("robust_scenarios = 0"), std::string::npos) << why;
}

TEST(RobustScenarios, EqualTheNominalScoreAtZeroErrorAndBoundItFromAboveOtherwise) {
  SearchProblem problem = ScenarioProblem(0.0);
  const Eigen::VectorXd forces = SomeForces(problem);
  const CandidateEvaluation zero = EvaluateCandidate(problem, forces);
  ASSERT_TRUE(zero.valid) << zero.invalid_reason;
  EXPECT_EQ(zero.objective_value, zero.evaluation.score);
  EXPECT_EQ(zero.scenario_solves, 0);
  problem.objective_actuator_error = 1.0;
  const CandidateEvaluation robust = EvaluateCandidate(problem, forces);
  ASSERT_TRUE(robust.valid) << robust.invalid_reason;
  EXPECT_EQ(robust.scenario_solves, 4);
  EXPECT_GT(robust.objective_value, robust.evaluation.score);
  for (int i = 0; i < robust.objective_distances.size(); ++i) {
    EXPECT_GE(robust.objective_distances[i], robust.evaluation.distances[i]) << i;
  }
}

// The objective of sub-problem `pair` at `forces`, solved from scratch.
double ObjectiveAt(const SearchProblem& problem, const Eigen::VectorXd& forces, int index) {
  const CandidateEvaluation candidate = EvaluateCandidate(problem, forces);
  EXPECT_TRUE(candidate.valid) << candidate.invalid_reason;
  return candidate.objective_distances[index];
}

// The sub-problem (face, edge pair) with the lowest objective at `point`.
int BestSubproblem(const CandidateEvaluator& evaluator, const EvaluatedPoint& point) {
  int best = 0;
  for (int p = 1; p < static_cast<int>(evaluator.pairs().size()); ++p) {
    if (evaluator.Objective(point, p) < evaluator.Objective(point, best)) best = p;
  }
  return best;
}

// The gradient of sub-problem `best` at `point` (of `forces`) against central differences of
// its re-solved objective on the clipped cable (3: 2.5 − 1 < f_min in the perturbations that
// lower it) and a few others, and against the column of every pair's gradients at once.
void ExpectGradientMatchesCentralDifferences(const SearchProblem& problem,
                                             const Eigen::VectorXd& forces,
                                             CandidateEvaluator& evaluator,
                                             const EvaluatedPoint& point, int best,
                                             const Eigen::VectorXd& gradient) {
  const int index = evaluator.pairs()[best].index();
  const double h = 1e-3;
  for (int c : {0, 3, 7, 14, 22}) {
    Eigen::VectorXd up = forces, down = forces;
    up[c] += h;
    down[c] -= h;
    const double fd = (ObjectiveAt(problem, up, index) - ObjectiveAt(problem, down, index)) / (2 * h);
    EXPECT_NEAR(gradient[c], fd, 1e-7 + 1e-4 * std::abs(fd)) << "cable " << c;
  }
  Eigen::MatrixXd all;
  ASSERT_TRUE(evaluator.ObjectiveGradients(point, &all)) << point.message;
  EXPECT_LE((all.col(best) - gradient).cwiseAbs().maxCoeff(), 1e-14);
}

TEST(RobustScenarios, GradientEqualsCentralFiniteDifferencesOfTheResolvedWorstCase) {
  const SearchProblem problem = ScenarioProblem(1.0);
  SearchResult result;
  CandidateEvaluator evaluator(problem, {}, &result, 10);
  const Eigen::VectorXd forces = SomeForces(problem);
  const EvaluatedPoint* point = evaluator.Evaluate(forces);
  ASSERT_NE(point, nullptr);
  ASSERT_TRUE(point->valid) << point->message;
  // The best sub-problem (its worst scenario is not the nominal one).
  const int best = BestSubproblem(evaluator, *point);
  Eigen::VectorXd gradient;
  ASSERT_TRUE(evaluator.ObjectiveGradient(*point, best, &gradient)) << point->message;
  const int index = evaluator.pairs()[best].index();
  EXPECT_GT(evaluator.Objective(*point, best), point->distances[index]);  // not the nominal
  EXPECT_GT(gradient.cwiseAbs().maxCoeff(), 1e-4);
  ExpectGradientMatchesCentralDifferences(problem, forces, evaluator, *point, best, gradient);
}

// The best sub-problem's objective gradient at SomeForces, checked against central differences
// (ExpectGradientMatchesCentralDifferences); the gradient through `gradient`.
void ExpectBestGradientMatchesCentralDifferences(const SearchProblem& problem,
                                                 Eigen::VectorXd* gradient) {
  SearchResult result;
  CandidateEvaluator evaluator(problem, {}, &result, 10);
  const Eigen::VectorXd forces = SomeForces(problem);
  const EvaluatedPoint* point = evaluator.Evaluate(forces);
  ASSERT_NE(point, nullptr);
  ASSERT_TRUE(point->valid) << point->message;
  const int best = BestSubproblem(evaluator, *point);
  ASSERT_TRUE(evaluator.ObjectiveGradient(*point, best, gradient)) << point->message;
  ExpectGradientMatchesCentralDifferences(problem, forces, evaluator, *point, best, *gradient);
}

SearchProblem CvarProblem(double error) {
  SearchProblem problem = BallProblem();
  problem.objective_kind = ObjectiveKind::kRobust;
  problem.robust_form = RobustForm::kCvar;
  problem.objective_actuator_error = error;
  problem.robust_cvar_samples = 8;
  problem.robust_cvar_tail = 0.25;  // the mean of the 2 worst of 8
  return problem;
}

TEST(RobustCvar, SamplesAreFixedUniformDrawsInsideTheBox) {
  const Eigen::VectorXd a = RobustSamplePerturbation(24, 2.0, 7, 1);
  EXPECT_EQ(a, RobustSamplePerturbation(24, 2.0, 7, 1));
  EXPECT_NE(a, RobustSamplePerturbation(24, 2.0, 7, 2));
  EXPECT_NE(a, RobustSamplePerturbation(24, 2.0, 8, 1));
  EXPECT_LE(a.cwiseAbs().maxCoeff(), 2.0);
  // Not corners: uniform values, of both signs.
  EXPECT_LT(a.cwiseAbs().minCoeff(), 1.9);
  EXPECT_LT(a.minCoeff(), 0.0);
  EXPECT_GT(a.maxCoeff(), 0.0);
  EXPECT_THROW(RobustSamplePerturbation(24, 2.0, 7, 0), std::invalid_argument);
  EXPECT_EQ(RobustFormFromString(ToString(RobustForm::kCvar)), RobustForm::kCvar);
  SearchProblem problem = CvarProblem(1.0);
  problem.robust_cvar_tail = 0.0;
  std::string why;
  EXPECT_FALSE(problem.IsValid(&why));
  EXPECT_NE(why.find("robust_cvar_tail = 0"), std::string::npos) << why;
  problem.robust_cvar_tail = 0.05;
  problem.robust_cvar_samples = 0;
  EXPECT_FALSE(problem.IsValid(&why));
  EXPECT_NE(why.find("robust_cvar_samples = 0"), std::string::npos) << why;
}

// Distance `index` of each of the 8 cvar samples (±1 N) of `forces`, re-solved here by `solver`
// from `start`, largest first.
std::vector<double> ResolvedSampleDistances(const SearchProblem& problem, const Eigen::VectorXd& forces,
                                            const Positions& start, const EquilibriumSolver& solver,
                                            int index) {
  std::vector<double> values;
  for (int s = 1; s <= 8; ++s) {
    const Eigen::VectorXd perturbed =
        (forces + RobustSamplePerturbation(24, 1.0, problem.robust_scenario_seed, s))
            .cwiseMax(problem.force_min);
    SolveOptions options;
    options.start = start;
    const EquilibriumResult solved = solver.Solve(*problem.structure, perturbed, options);
    EXPECT_TRUE(solved.converged()) << "sample " << s;
    values.push_back(
        Evaluate(*problem.structure, solved.positions, problem.objective).distances[index]);
  }
  std::sort(values.rbegin(), values.rend());
  return values;
}

TEST(RobustCvar, IsTheMeanOfTheWorstSamplesAndTheNominalScoreAtZeroError) {
  SearchProblem problem = CvarProblem(0.0);
  const Eigen::VectorXd forces = SomeForces(problem);
  const CandidateEvaluation zero = EvaluateCandidate(problem, forces);
  ASSERT_TRUE(zero.valid) << zero.invalid_reason;
  EXPECT_EQ(zero.objective_value, zero.evaluation.score);
  problem.objective_actuator_error = 1.0;
  const CandidateEvaluation robust = EvaluateCandidate(problem, forces);
  ASSERT_TRUE(robust.valid) << robust.invalid_reason;
  EXPECT_EQ(robust.scenario_solves, 8);
  ASSERT_EQ(robust.objective_tail_scenarios.cols(), 2);
  // Independently: re-solve every sample and average the two largest distances of one pair.
  const int index = robust.evaluation.face * 3 + robust.evaluation.edge;
  const std::vector<double> values = ResolvedSampleDistances(
      problem, forces, robust.equilibrium.positions, NewtonSolver(), index);
  EXPECT_NEAR(robust.objective_distances[index], 0.5 * (values[0] + values[1]), 1e-9);
  // The tail mean lies between the median sample and the worst one.
  EXPECT_LE(robust.objective_distances[index], values[0]);
  EXPECT_GE(robust.objective_distances[index], values[4]);
}

TEST(RobustCvar, GradientEqualsCentralFiniteDifferencesOfTheResolvedTailMean) {
  const SearchProblem problem = CvarProblem(1.0);
  Eigen::VectorXd gradient;
  ASSERT_NO_FATAL_FAILURE(ExpectBestGradientMatchesCentralDifferences(problem, &gradient));
  EXPECT_GT(gradient.cwiseAbs().maxCoeff(), 1e-4);
}

// The ball with cable c's stiffness and rest length scaled by (1 + ε_c) and (1 + η_c), built
// here independently of RobustFormStructure.
Structure PerturbedBall(const Structure& ball, const RobustStructureError& error) {
  std::vector<Cable> cables = ball.cables();
  for (int c = 0; c < static_cast<int>(cables.size()); ++c) {
    cables[c].stiffness = ball.cable(c).stiffness * (1 + error.stiffness[c]);
    cables[c].rest_length = ball.cable(c).rest_length * (1 + error.rest[c]);
  }
  return Structure(ball.node_names(), ball.initial_positions(), ball.rods(), cables);
}

TEST(RobustStructureErrors, AreFixedDrawsOfTheirOwnInsideTheBoxAndZeroByDefault) {
  SearchProblem problem = CvarProblem(2.0);
  // Zero by default: the problem's own structure, and the force samples of the pinned results.
  EXPECT_TRUE(RobustFormStructureError(problem, 24, 1).Zero());
  const Eigen::VectorXd forces_only = RobustFormPerturbation(problem, 24, 3);
  problem.objective_stiffness_error = 0.1;
  problem.objective_rest_length_error = 0.02;
  EXPECT_EQ(RobustFormPerturbation(problem, 24, 3), forces_only);
  const RobustStructureError a = RobustFormStructureError(problem, 24, 1);
  const RobustStructureError b = RobustFormStructureError(problem, 24, 1);
  EXPECT_EQ(a.stiffness, b.stiffness);
  EXPECT_EQ(a.rest, b.rest);
  EXPECT_NE(a.stiffness, RobustFormStructureError(problem, 24, 2).stiffness);
  EXPECT_LE(a.stiffness.cwiseAbs().maxCoeff(), 0.1);
  EXPECT_LE(a.rest.cwiseAbs().maxCoeff(), 0.02);
  EXPECT_LT(a.stiffness.minCoeff(), 0.0);  // uniform, of both signs
  EXPECT_GT(a.stiffness.maxCoeff(), 0.0);
  EXPECT_LT(a.rest.cwiseAbs().minCoeff(), 0.019);
  const Structure perturbed = RobustFormStructure(problem, 1);
  const Structure expected = PerturbedBall(*problem.structure, a);
  for (int c = 0; c < 24; ++c) {
    EXPECT_EQ(perturbed.cable(c).stiffness, expected.cable(c).stiffness) << c;
    EXPECT_EQ(perturbed.cable(c).rest_length, expected.cable(c).rest_length) << c;
  }
  // The scenario form's corners: ±s, ±r, antithetic pairs.
  problem.robust_form = RobustForm::kScenario;
  const RobustStructureError c1 = RobustFormStructureError(problem, 24, 1);
  EXPECT_EQ(c1.stiffness.cwiseAbs(), Eigen::VectorXd::Constant(24, 0.1));
  EXPECT_EQ(c1.rest.cwiseAbs(), Eigen::VectorXd::Constant(24, 0.02));
  EXPECT_EQ(RobustFormStructureError(problem, 24, 2).stiffness, -c1.stiffness);
  EXPECT_EQ(RobustFormStructureError(problem, 24, 2).rest, -c1.rest);
  EXPECT_THROW(RobustFormStructureError(problem, 24, 0), std::invalid_argument);
  problem.robust_form = RobustForm::kLinearised;
  EXPECT_THROW(RobustFormStructureError(problem, 24, 1), std::invalid_argument);
  problem.objective_stiffness_error = 1.0;
  std::string why;
  EXPECT_FALSE(problem.IsValid(&why));
  EXPECT_NE(why.find("objective_stiffness_error = 1"), std::string::npos) << why;
  problem.objective_stiffness_error = 0;
  problem.objective_rest_length_error = -0.1;
  EXPECT_FALSE(problem.IsValid(&why));
  EXPECT_NE(why.find("objective_rest_length_error = -0.1"), std::string::npos) << why;
}

// Every sample re-solved on its own perturbed structure, and one pair's mean of the two worst.
TEST(RobustCvar, WithStiffnessAndRestLengthErrorsIsTheTailMeanOverThePerturbedStructures) {
  SearchProblem problem = CvarProblem(1.0);
  problem.objective_stiffness_error = 0.1;
  problem.objective_rest_length_error = 0.03;
  const Eigen::VectorXd forces = SomeForces(problem);
  const CandidateEvaluation robust = EvaluateCandidate(problem, forces);
  ASSERT_TRUE(robust.valid) << robust.invalid_reason;
  EXPECT_EQ(robust.scenario_solves, 8);
  const NewtonSolver newton;
  const int index = robust.evaluation.face * 3 + robust.evaluation.edge;
  std::vector<double> values;
  for (int s = 1; s <= 8; ++s) {
    const Eigen::VectorXd perturbed =
        (forces + RobustSamplePerturbation(24, 1.0, problem.robust_scenario_seed, s))
            .cwiseMax(problem.force_min);
    const Structure ball = PerturbedBall(*problem.structure, RobustFormStructureError(problem, 24, s));
    SolveOptions start;
    start.start = robust.equilibrium.positions;
    const EquilibriumResult solved = newton.Solve(ball, perturbed, start);
    ASSERT_TRUE(solved.converged());
    values.push_back(Evaluate(ball, solved.positions, problem.objective).distances[index]);
  }
  std::sort(values.rbegin(), values.rend());
  EXPECT_NEAR(robust.objective_distances[index], 0.5 * (values[0] + values[1]), 1e-9);
  // The structural errors matter: the tail differs from the actuator-only one.
  problem.objective_stiffness_error = problem.objective_rest_length_error = 0;
  const CandidateEvaluation forces_only = EvaluateCandidate(problem, forces);
  ASSERT_TRUE(forces_only.valid) << forces_only.invalid_reason;
  EXPECT_GT(std::abs(robust.objective_distances[index] - forces_only.objective_distances[index]),
            1e-4);
  // Structural errors alone (D = 0) are a robust objective too.
  problem.objective_actuator_error = 0;
  problem.objective_rest_length_error = 0.03;
  const CandidateEvaluation rest_only = EvaluateCandidate(problem, forces);
  ASSERT_TRUE(rest_only.valid) << rest_only.invalid_reason;
  EXPECT_EQ(rest_only.scenario_solves, 8);
  EXPECT_GT(rest_only.objective_value, rest_only.evaluation.score);
}

TEST(RobustCvar, GradientWithStiffnessAndRestLengthErrorsEqualsCentralDifferences) {
  SearchProblem problem = CvarProblem(1.0);
  problem.objective_stiffness_error = 0.1;
  problem.objective_rest_length_error = 0.03;
  Eigen::VectorXd gradient;
  ASSERT_NO_FATAL_FAILURE(ExpectBestGradientMatchesCentralDifferences(problem, &gradient));
  EXPECT_GT(gradient.cwiseAbs().maxCoeff(), 1e-4);
}

TEST(RobustScenarios, GradientWithStiffnessAndRestLengthCornersEqualsCentralDifferences) {
  SearchProblem problem = ScenarioProblem(1.0);
  problem.objective_stiffness_error = 0.1;
  problem.objective_rest_length_error = 0.03;
  Eigen::VectorXd gradient;
  ASSERT_NO_FATAL_FAILURE(ExpectBestGradientMatchesCentralDifferences(problem, &gradient));
}

// The jump of a sample measured from its first-order prediction x + J (δF + δT): for tiny errors
// it is second order (far below what the sample moves from the candidate's shape), with the
// stiffness and rest-length errors' force equivalents too; and a soft step that a 2 N error moves
// a node more than 5 cm, smoothly, stays valid.
TEST(RobustCvar, JumpFromTheFirstOrderPredictionIsSecondOrderAndAdmitsSoftSteps) {
  SearchProblem problem = CvarProblem(1e-3);
  problem.objective_stiffness_error = 1e-4;
  problem.objective_rest_length_error = 1e-5;
  problem.robust_scenario_max_jump = 1e-6;
  const Eigen::VectorXd forces = SomeForces(problem);
  const CandidateEvaluation from_shape = EvaluateCandidate(problem, forces);
  EXPECT_FALSE(from_shape.valid);
  EXPECT_NE(from_shape.invalid_reason.find("from the candidate's shape"), std::string::npos)
      << from_shape.invalid_reason;
  problem.robust_jump_first_order = true;
  const CandidateEvaluation from_prediction = EvaluateCandidate(problem, forces);
  EXPECT_TRUE(from_prediction.valid) << from_prediction.invalid_reason;

  SearchProblem soft = CvarProblem(2.0);
  soft.force_min = 0;
  soft.force_max = 45;
  soft.robust_cvar_samples = 64;
  soft.robust_cvar_tail = 0.05;
  // A bang-bang step with four slack cables: nominal -0.165 m, p95 of 200 ramps -0.084 m, 99.5 %
  // of them valid (BENCHMARKS.md, robust-target2).
  Eigen::VectorXd vertex = Eigen::VectorXd::Zero(24);
  for (int c : {0, 3, 4, 7, 10, 13, 16, 19}) vertex[c] = 45;
  const CandidateEvaluation far = EvaluateCandidate(soft, vertex);
  EXPECT_FALSE(far.valid);
  EXPECT_NE(far.invalid_reason.find("from the candidate's shape"), std::string::npos)
      << far.invalid_reason;
  soft.robust_jump_first_order = true;
  const CandidateEvaluation near = EvaluateCandidate(soft, vertex);
  EXPECT_TRUE(near.valid) << near.invalid_reason;
  EXPECT_LT(near.objective_value, -0.05);
}

// The linearised form's structural terms are the step check's first-order bound (computed there
// independently, with the same box).
TEST(RobustLinearised, WithStiffnessAndRestLengthErrorsEqualsTheStepChecksFirstOrderBound) {
  SearchProblem problem = BallProblem();
  problem.objective_kind = ObjectiveKind::kRobust;
  problem.robust_form = RobustForm::kLinearised;
  problem.objective_actuator_error = 1.0;
  problem.objective_stiffness_error = 0.1;
  problem.objective_rest_length_error = 0.03;
  const Eigen::VectorXd forces = SomeForces(problem);
  const CandidateEvaluation candidate = EvaluateCandidate(problem, forces);
  ASSERT_TRUE(candidate.valid) << candidate.invalid_reason;
  const StepChecker checker(*problem.structure,
                            StepCheckOptions{.check_standing = false,
                                             .check_reachability = false,
                                             .robustness = {.actuator_error = 1.0,
                                                            .stiffness_error = 0.1,
                                                            .rest_length_error = 0.03,
                                                            .force_min = problem.force_min,
                                                            .samples = 0}});
  const StepReport report = checker.Check(forces, candidate.equilibrium.positions);
  EXPECT_NEAR(candidate.objective_value, report.robust_bound, 1e-9);
  problem.objective_stiffness_error = problem.objective_rest_length_error = 0;
  const CandidateEvaluation forces_only = EvaluateCandidate(problem, forces);
  EXPECT_GT(candidate.objective_value, forces_only.objective_value + 1e-4);
}

TEST(RobustScenarios, LinearisedFormStillRefusesGradientStrategies) {
  SearchProblem problem = ScenarioProblem(1.0);
  problem.robust_form = RobustForm::kLinearised;
  const auto strategy = MakeStrategy("nlopt:LD_SLSQP");
  try {
    strategy->Run(problem, {.seed = 1, .max_evaluations = 5});
    FAIL() << "the linearised robust objective has no gradient";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("scenario form"), std::string::npos) << e.what();
  }
}

// Under gravity the robust scenarios are grounded equilibria: their gradients are the grounded
// adjoint's (GroundedSensitivity at each scenario), against central differences of the
// re-solved grounded objective, with stiffness and rest-length errors too.
TEST(RobustCvar, GradientUnderGravityEqualsCentralDifferencesOfTheGroundedTailMean) {
  SearchProblem problem = testing::OnTheGround(CvarProblem(1.0));
  Eigen::VectorXd gradient;
  ASSERT_NO_FATAL_FAILURE(ExpectBestGradientMatchesCentralDifferences(problem, &gradient));
  EXPECT_GT(gradient.cwiseAbs().maxCoeff(), 1e-4);
  problem.objective_stiffness_error = 0.1;
  problem.objective_rest_length_error = 0.03;
  ASSERT_NO_FATAL_FAILURE(ExpectBestGradientMatchesCentralDifferences(problem, &gradient));
  // Not the weightless gradient: the robot's weight changes the shape's response.
  SearchProblem weightless = CvarProblem(1.0);
  weightless.objective = {.support_face = 0};
  weightless.objective_stiffness_error = 0.1;
  weightless.objective_rest_length_error = 0.03;
  Eigen::VectorXd weightless_gradient;
  ASSERT_NO_FATAL_FAILURE(
      ExpectBestGradientMatchesCentralDifferences(weightless, &weightless_gradient));
  EXPECT_GT((gradient - weightless_gradient).cwiseAbs().maxCoeff(), 1e-4);
}

TEST(RobustScenarios, GradientUnderGravityEqualsCentralDifferencesOfTheGroundedWorstCase) {
  const SearchProblem problem = testing::OnTheGround(ScenarioProblem(1.0));
  Eigen::VectorXd gradient;
  ASSERT_NO_FATAL_FAILURE(ExpectBestGradientMatchesCentralDifferences(problem, &gradient));
  EXPECT_GT(gradient.cwiseAbs().maxCoeff(), 1e-4);
}

// Under gravity every cvar sample is a grounded equilibrium on the support face: the tail mean
// equals the two worst of 8 samples re-solved here by a fresh grounded Newton solver.
TEST(RobustCvar, UnderGravityIsTheMeanOfTheWorstGroundedSamples) {
  const SearchProblem problem = testing::OnTheGround(CvarProblem(1.0));
  const Eigen::VectorXd forces = SomeForces(problem);
  const CandidateEvaluation robust = EvaluateCandidate(problem, forces);
  ASSERT_TRUE(robust.valid) << robust.invalid_reason;
  ASSERT_EQ(robust.scenario_solves, 8);
  GroundedStaticsOptions grounded;
  grounded.support_nodes = ClosedFaceNodes(*problem.structure, 0);
  const GroundedNewtonSolver newton(grounded);
  for (int index = 0; index < 3; ++index) {  // face 0's three edges
    const std::vector<double> values =
        ResolvedSampleDistances(problem, forces, robust.equilibrium.positions, newton, index);
    EXPECT_NEAR(robust.objective_distances[index], 0.5 * (values[0] + values[1]), 1e-9)
        << "edge " << index;
  }
}

// The linearised form under gravity (the grounded adjoint's first-order worst case) against the
// grounded solve at the worst corner it predicts, F_c + D sign(∂d/∂F_c): equal to second order
// in D (the error shrinks ~4x when D halves).
TEST(RobustLinearised, UnderGravityAgreesWithTheGroundedWorstCornerToSecondOrder) {
  SearchProblem problem = testing::OnTheGround(BallProblem());
  problem.objective_kind = ObjectiveKind::kRobust;
  problem.robust_form = RobustForm::kLinearised;
  const Eigen::VectorXd forces = SomeForces(problem);
  const GroundedNewtonSolver newton(GroundedOptionsOf(problem));
  const CandidateEvaluation nominal = EvaluateCandidate(testing::OnTheGround(BallProblem()), forces);
  ASSERT_TRUE(nominal.valid) << nominal.invalid_reason;
  const int index = nominal.evaluation.face * 3 + nominal.evaluation.edge;
  std::vector<double> errors;
  for (double d : {0.4, 0.2}) {
    problem.objective_actuator_error = d;
    const CandidateEvaluation robust = EvaluateCandidate(problem, forces);
    ASSERT_TRUE(robust.valid) << robust.invalid_reason;
    const double bound = robust.objective_distances[index];
    // The corner: each cable moved by ±D toward a larger distance, by the sign of the grounded
    // gradient (central differences of the re-solved distance here, not the adjoint).
    Eigen::VectorXd corner = forces;
    for (int c = 0; c < 24; ++c) {
      Eigen::VectorXd up = forces, down = forces;
      up[c] += 1e-4;
      down[c] -= 1e-4;
      SolveOptions start;
      start.start = nominal.equilibrium.positions;
      const double du = Evaluate(*problem.structure, newton.Solve(*problem.structure, up, start).positions,
                                 problem.objective).distances[index];
      const double dd = Evaluate(*problem.structure, newton.Solve(*problem.structure, down, start).positions,
                                 problem.objective).distances[index];
      corner[c] = std::max(problem.force_min, forces[c] + (du > dd ? d : -d));
    }
    SolveOptions start;
    start.start = nominal.equilibrium.positions;
    const EquilibriumResult solved = newton.Solve(*problem.structure, corner, start);
    ASSERT_TRUE(solved.converged());
    const double at_corner =
        Evaluate(*problem.structure, solved.positions, problem.objective).distances[index];
    EXPECT_GT(bound, nominal.evaluation.distances[index] + 1e-3) << "D = " << d;
    errors.push_back(std::abs(bound - at_corner));
  }
  EXPECT_LT(errors[0], 0.1 * std::abs(nominal.evaluation.distances[index]) + 1e-3);
  EXPECT_LT(errors[1], 0.35 * errors[0]) << errors[0] << " -> " << errors[1];
}

// The tipping point's sensitivity is the weightless ramp's: under gravity a gradient strategy on
// the tipping objective is refused, naming the rule, before any solve; nominal and robust pass.
TEST(TippingObjective, GradientStrategiesRefuseItUnderGravity) {
  SearchProblem problem = testing::OnTheGround(ScenarioProblem(1.0));
  EXPECT_NO_THROW(RequireGradientObjective(problem, "nlopt:LD_SLSQP"));
  problem.objective_kind = ObjectiveKind::kTipping;
  try {
    RequireGradientObjective(problem, "nlopt:LD_SLSQP");
    FAIL() << "a weightless gradient was offered for the tipping objective under gravity";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("weightless robot only"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("tipping"), std::string::npos) << e.what();
  }
  problem.objective_kind = ObjectiveKind::kNominal;
  EXPECT_NO_THROW(RequireGradientObjective(problem, "nlopt:LD_SLSQP"));
}

SearchProblem TippingProblem() {
  SearchProblem problem = BallProblem();
  problem.force_min = 0.0;
  problem.force_max = 45.0;
  problem.objective_kind = ObjectiveKind::kTipping;
  StepCheckOptions options;
  options.check_robustness = false;
  options.ramp.tipping_tolerance = 1e-11;
  problem.step_checker = std::make_shared<const StepChecker>(*problem.structure, options);
  return problem;
}

TEST(TippingObjective, GradientEqualsCentralFiniteDifferencesOfTheRampsTippingPoint) {
  const SearchProblem problem = TippingProblem();
  SearchResult result;
  CandidateEvaluator evaluator(problem, {}, &result, 10);
  // An answer of nlopt:LD_SLSQP (seed 1, 1,500 solves; score −0.12 m), rounded: it tips on its
  // ramp, smoothly, at about 78 % of the forces.
  Eigen::VectorXd forces(24);
  forces << 0, 0, 44, 0, 0, 44, 0, 0, 45, 0, 0, 40, 43.6, 38.7, 0, 45, 0, 45, 0, 45, 40, 0, 45, 0;
  const EvaluatedPoint* point = evaluator.Evaluate(forces);
  ASSERT_NE(point, nullptr);
  ASSERT_TRUE(point->valid) << point->message;
  ASSERT_GT(point->objective, 0.0);
  ASSERT_LT(point->objective, 1.0) << "the step must tip on its ramp";
  Eigen::VectorXd gradient;
  ASSERT_TRUE(evaluator.ObjectiveGradient(*point, 0, &gradient)) << point->message;
  EXPECT_GT(gradient.cwiseAbs().maxCoeff(), 1e-3);  // λ* moves by more than 0.1 % per newton
  const double h = 0.02;
  for (int c : {2, 5, 11, 12, 13, 20}) {
    Eigen::VectorXd up = forces, down = forces;
    up[c] += h;
    down[c] -= h;
    const CandidateEvaluation a = EvaluateCandidate(problem, up);
    const CandidateEvaluation b = EvaluateCandidate(problem, down);
    ASSERT_TRUE(a.valid && b.valid) << a.invalid_reason << b.invalid_reason;
    const double fd = (a.objective_value - b.objective_value) / (2 * h);
    EXPECT_NEAR(gradient[c], fd, 1e-6 + 1e-3 * std::abs(fd)) << "cable " << c;
  }
}

TEST(RobustScenarios, OptimisedScenarioValueAgreesWithTheSampledPercentile) {
  // The answer of `search --strategy nlopt:LD_SLSQP --solver newton --objective robust
  // --actuator-error 2 --max-evaluations 2000 --seed 1` (8 scenarios): its scenario value against
  // the 95th percentile of ramps with uniform ±2 N errors (BENCHMARKS.md: −0.0406 against
  // −0.0417 m with 200 samples; 60 here).
  SearchProblem problem = ScenarioProblem(2.0);
  problem.force_min = 0.0;
  problem.force_max = 45.0;
  problem.robust_scenarios = 8;
  Eigen::VectorXd forces(24);
  forces << 10.242385239654437, 0, 0, 45, 45, 0, 0, 45, 0, 45, 0, 0, 45, 45, 45, 45, 0, 45, 45,
      0.23350421595625032, 0, 45, 0.28249700168642283, 0.2282785675152322;
  const CandidateEvaluation candidate = EvaluateCandidate(problem, forces);
  ASSERT_TRUE(candidate.valid) << candidate.invalid_reason;
  const StepReport report = CheckStep(
      *problem.structure, forces, candidate.equilibrium.positions,
      {.robustness = {.actuator_error = 2.0, .force_min = 0.0, .samples = 60, .seed = 1}});
  ASSERT_TRUE(report.passed) << report.Reason();
  std::printf("scenario value %.4f m, sampled p95 %.4f m, valid p95 %.4f m, nominal %.4f m\n",
              candidate.objective_value, report.robust_p95, report.robust_valid_p95,
              candidate.evaluation.score);
  EXPECT_LT(candidate.objective_value, -0.035);
  EXPECT_NEAR(candidate.objective_value, report.robust_p95, 0.004);
  EXPECT_NEAR(candidate.objective_value, report.robust_valid_p95, 0.004);
  // Both well above the nominal score: the error box costs about 2 cm.
  EXPECT_GT(report.robust_p95, candidate.evaluation.score + 0.01);
}

// A gradient strategy on each objective: it runs, and its answer is valid and scored by the
// objective (the robust value at least the nominal score; the tipping point in (0, 1]).
TEST(GradientStrategies, MinimiseTheScenarioRobustAndTippingObjectives) {
  const std::vector<std::string> registered = StrategyNames();
  for (const std::string name : {"nlopt:LD_SLSQP", "ipopt"}) {
    if (std::find(registered.begin(), registered.end(), name) == registered.end()) continue;
    const auto strategy = MakeStrategy(name);
    SearchProblem robust = ScenarioProblem(1.0);
    robust.robust_scenarios = 2;
    const SearchResult a = strategy->Run(robust, {.seed = 2, .max_evaluations = 30});
    ASSERT_TRUE(a.found()) << name << ": " << a.message;
    EXPECT_GE(a.best.objective_value, a.best.evaluation.score) << name;
    EXPECT_EQ(a.best.selectable_score(), a.best.objective_value) << name;
    EXPECT_GT(a.scenario_solves, 0) << name;
    const SearchResult b = strategy->Run(TippingProblem(), {.seed = 2, .max_evaluations = 30});
    ASSERT_TRUE(b.found()) << name << ": " << b.message;
    EXPECT_GT(b.best.objective_value, 0.0) << name;
    EXPECT_EQ(b.best.selectable_score(), b.best.objective_value) << name;
  }
}

// The sample-tail form through both gradient strategies and a derivative-free one: the answer's
// objective is its tail mean, re-evaluated identically, and the candidate observer sees every
// solve.
TEST(GradientStrategies, MinimiseTheCvarRobustObjectiveAndReportEveryCandidate) {
  const std::vector<std::string> registered = StrategyNames();
  for (const std::string name : {"nlopt:LD_SLSQP", "ipopt", "nlopt:LN_COBYLA"}) {
    if (std::find(registered.begin(), registered.end(), name) == registered.end()) continue;
    SearchProblem problem = CvarProblem(1.0);
    problem.robust_cvar_samples = 4;
    int observed = 0, observed_valid = 0;
    problem.candidate_observer = [&](const CandidateEvaluation& candidate) {
      ++observed;  // one thread (RunOptions' default)
      observed_valid += candidate.valid ? 1 : 0;
    };
    const SearchResult result =
        MakeStrategy(name)->Run(problem, {.seed = 2, .max_evaluations = 30});
    ASSERT_TRUE(result.found()) << name << ": " << result.message;
    EXPECT_EQ(observed, result.evaluations) << name;
    EXPECT_EQ(observed_valid, result.evaluations - result.invalid - result.failures) << name;
    EXPECT_GE(result.best.objective_value, result.best.evaluation.score) << name;
    EXPECT_EQ(result.best.selectable_score(), result.best.objective_value) << name;
    problem.candidate_observer = nullptr;
    const CandidateEvaluation again = EvaluateCandidate(problem, result.best.forces);
    EXPECT_EQ(again.objective_value, result.best.objective_value) << name;
  }
}

}  // namespace
}  // namespace tensegrity
