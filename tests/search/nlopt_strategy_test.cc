// The NLopt strategies and the per-pair sub-problems they share (search/candidate_evaluator.h).
#include "search/nlopt_strategy.h"

#include <atomic>
#include <cmath>
#include <memory>
#include <random>
#include <stdexcept>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "formfind/evaluation.h"
#include "formfind/structure.h"
#include "optim/grounded_statics.h"
#include "optim/newton_solver.h"
#include "search/candidate_evaluator.h"
#include "search/strategy_registry.h"
#include "search_test_util.h"

namespace tensegrity {
namespace {

using ::tensegrity::testing::SameBits;

SearchProblem BallProblem() {
  SearchProblem problem;
  problem.structure = std::make_shared<const Structure>(SixStrutBall());
  problem.solver = std::make_shared<const NewtonSolver>();
  return problem;
}

// Newton that reports "not converged" on every `period`-th solve (thread-safe count): failures
// scattered through the optimiser's points.
class FlakyNewton : public NewtonSolver {
 public:
  explicit FlakyNewton(int period) : period_(period) {}

 protected:
  EquilibriumResult DoSolve(const Structure& structure, const Eigen::VectorXd& actuation,
                            const Positions& start, const SolveControl& control) const override {
    EquilibriumResult result = NewtonSolver::DoSolve(structure, actuation, start, control);
    if (++solves_ % period_ == 0) {
      result.termination = EquilibriumTermination::kMaxIterations;
      result.message = "flaky";
    }
    return result;
  }

 private:
  int period_;
  mutable std::atomic<int> solves_{0};
};

TEST(ObjectivePairs, AreEveryEdgeOfEveryClosedFaceOrTheTargetsOnly) {
  const Structure ball = SixStrutBall();
  EXPECT_EQ(ObjectivePairs(ball, {}).size(), 24u);
  const std::vector<FaceEdge> face = ObjectivePairs(ball, {.support_face = 5});
  ASSERT_EQ(face.size(), 3u);
  for (int e = 0; e < 3; ++e) {
    EXPECT_EQ(face[e].face, 5);
    EXPECT_EQ(face[e].edge, e);
    EXPECT_EQ(face[e].index(), 15 + e);
  }
  const std::vector<FaceEdge> one = ObjectivePairs(ball, {.support_face = 2, .target_edge = 1});
  ASSERT_EQ(one.size(), 1u);
  EXPECT_EQ(one[0].index(), 7);
  EXPECT_THROW(ObjectivePairs(ball, {.support_face = 8}), std::invalid_argument);
}

TEST(NloptStrategyOptions, RefuseOutOfRangeValuesNamingTheField) {
  std::string why;
  EXPECT_TRUE(NloptStrategyOptions{}.IsValid(&why)) << why;
  EXPECT_FALSE(NloptStrategyOptions{.starts = -1}.IsValid(&why));
  EXPECT_EQ(why, "starts = -1; must be >= 0 (0 = new starts until the budget is spent)");
  EXPECT_FALSE(NloptStrategyOptions{.pairs_per_start = 0}.IsValid(&why));
  EXPECT_EQ(why, "pairs_per_start = 0; must be >= 1");
  EXPECT_FALSE(NloptStrategyOptions{.initial_step = 0.7}.IsValid(&why));
  EXPECT_EQ(why, "initial_step = 0.7; must be in (0, 0.5]");
  NloptStrategyOptions nan_margin;
  nan_margin.constraint_margin = std::nan("");
  EXPECT_FALSE(nan_margin.IsValid(&why));
  EXPECT_EQ(why, "constraint_margin = nan m; must be finite and >= 0");
  EXPECT_FALSE(NloptStrategyOptions{.max_climb_steps = -1}.IsValid(&why));
  EXPECT_EQ(why, "max_climb_steps = -1; must be >= 0");
}

#ifdef TENSEGRITY_WITH_NLOPT
// (The strategy itself exists only in builds with NLopt.)
TEST(NloptAlgorithm, ConvertsToAndFromNloptNames) {
  for (const std::string& name : NloptAlgorithmNames()) {
    EXPECT_EQ(ToString(NloptAlgorithmFromString(name)), name);
  }
  try {
    NloptAlgorithmFromString("GN_DIRECT");
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_STREQ(e.what(),
                 "NLopt algorithm 'GN_DIRECT': not supported; must be one of: LD_SLSQP, LD_MMA, "
                 "LD_CCSAQ, LN_COBYLA, LN_BOBYQA");
  }
  EXPECT_TRUE(UsesGradients(NloptAlgorithm::kCcsaq));
  EXPECT_FALSE(UsesGradients(NloptAlgorithm::kCobyla));
  EXPECT_FALSE(TakesConstraints(NloptAlgorithm::kBobyqa));
}

#endif  // TENSEGRITY_WITH_NLOPT

TEST(CandidateEvaluator, SharesOneSolveBetweenObjectiveConstraintsAndGradients) {
  const SearchProblem problem = BallProblem();
  SearchResult result;
  CandidateEvaluator evaluator(problem, {}, &result, /*budget=*/2);
  const Eigen::VectorXd x = Eigen::VectorXd::Constant(24, 20.0);
  const EvaluatedPoint* a = evaluator.Evaluate(x);
  ASSERT_NE(a, nullptr);
  EXPECT_EQ(result.evaluations, 1);
  Eigen::VectorXd g;
  Eigen::MatrixXd jacobian;
  EXPECT_TRUE(evaluator.ObjectiveGradient(*a, 0, &g));
  EXPECT_TRUE(evaluator.ConstraintJacobian(*a, &jacobian));
  EXPECT_EQ(jacobian.rows(), 15);  // every pair of the 6 rods
  EXPECT_EQ(evaluator.Evaluate(x), a);  // the cached point: no new solve
  EXPECT_EQ(result.evaluations, 1);
  Eigen::VectorXd y = x;
  y[3] = 10.0;
  ASSERT_NE(evaluator.Evaluate(y), nullptr);
  EXPECT_EQ(result.evaluations, 2);
  y[4] = 10.0;
  EXPECT_EQ(evaluator.Evaluate(y), nullptr);  // beyond the budget: nothing solved
  EXPECT_EQ(result.evaluations, 2);
  EXPECT_EQ(result.best_score_after_evaluation.size(), 2u);
  const GenerationLog log = evaluator.TakeLog();
  EXPECT_EQ(log.scores.size(), 2u);
  EXPECT_EQ(log.forces.size(), 2u);
}

TEST(CandidateEvaluator, ExactGradientsEqualCentralDifferences) {
  SearchProblem problem;
  problem.structure = std::make_shared<const Structure>(SixStrutBall());
  problem.solver = std::make_shared<const NewtonSolver>(NewtonSolverOptions{.residual_tolerance = 1e-12});
  problem.validity.min_cable_length = 0.2;
  problem.validity.max_cable_length = 0.6;
  SearchResult result;
  CandidateEvaluator evaluator(problem, {}, &result, 1000);
  std::mt19937_64 rng(7);
  const Eigen::VectorXd x = DrawStarts(problem, 1, &rng)[0];
  const EvaluatedPoint* point = evaluator.Evaluate(x);
  ASSERT_TRUE(point != nullptr && point->converged);
  Eigen::MatrixXd distance_gradients, jacobian;
  ASSERT_TRUE(evaluator.ObjectiveGradients(*point, &distance_gradients));
  ASSERT_TRUE(evaluator.ConstraintJacobian(*point, &jacobian));
  ASSERT_EQ(jacobian.rows(), 15 + 2 * 24);
  const EvaluatedPoint saved = *point;
  const double h = 1e-4;  // N
  for (int j : {0, 7, 13, 23}) {
    Eigen::VectorXd plus = x, minus = x;
    plus[j] += h;
    minus[j] -= h;
    const EvaluatedPoint p = *evaluator.Evaluate(plus);
    const EvaluatedPoint m = *evaluator.Evaluate(minus);
    ASSERT_TRUE(p.converged && m.converged);
    const Eigen::VectorXd fd_distance = (p.distances - m.distances) / (2 * h);
    const Eigen::VectorXd fd_constraints = (p.constraints - m.constraints) / (2 * h);
    for (int pair = 0; pair < 24; ++pair) {
      EXPECT_NEAR(distance_gradients(j, pair), fd_distance[pair],
                  1e-6 + 1e-3 * std::abs(fd_distance[pair]))
          << "pair " << pair << ", force " << j;
    }
    for (int i = 0; i < jacobian.rows(); ++i) {
      EXPECT_NEAR(jacobian(i, j), fd_constraints[i], 1e-6 + 1e-3 * std::abs(fd_constraints[i]))
          << evaluator.constraint_name(i) << ", force " << j;
    }
  }
  EXPECT_TRUE(SameBits(saved.score, evaluator.Evaluate(x)->score));
}

// With gravity the gradients are the grounded statics' (GroundedSensitivity on the solver's
// support face): against central differences through the grounded Newton solver.
TEST(CandidateEvaluator, GroundedExactGradientsEqualCentralDifferences) {
  const SearchProblem problem = testing::OnTheGround(SearchProblem{});
  SearchResult result;
  CandidateEvaluator evaluator(problem, {}, &result, 1000);
  const Eigen::VectorXd x = Eigen::VectorXd::Constant(24, 10.0);
  const EvaluatedPoint* point = evaluator.Evaluate(x);
  ASSERT_TRUE(point != nullptr && point->converged);
  Eigen::MatrixXd distance_gradients;
  ASSERT_TRUE(evaluator.ObjectiveGradients(*point, &distance_gradients)) << point->message;
  ASSERT_EQ(distance_gradients.cols(), 3);  // the support face's three edges
  const double h = 1e-4;  // N
  for (int j : {0, 7, 13, 23}) {
    Eigen::VectorXd plus = x, minus = x;
    plus[j] += h;
    minus[j] -= h;
    const EvaluatedPoint p = *evaluator.Evaluate(plus);
    const EvaluatedPoint m = *evaluator.Evaluate(minus);
    ASSERT_TRUE(p.converged && m.converged);
    for (int edge = 0; edge < 3; ++edge) {
      const double fd = (p.distances[edge] - m.distances[edge]) / (2 * h);
      EXPECT_NEAR(distance_gradients(j, edge), fd, 1e-6 + 1e-3 * std::abs(fd))
          << "edge " << edge << ", force " << j;
    }
  }
}

#ifdef TENSEGRITY_WITH_NLOPT
TEST(NloptStrategy, ReachesTheTargetEdgesOptimumWithExactGradients) {
  // One (face, edge) pair: a smooth problem. SLSQP, MMA and CCSAQ all push the centre of mass
  // well beyond that edge while keeping the rods apart.
  SearchProblem problem = BallProblem();
  problem.objective = {.support_face = 0, .target_edge = 0};
  for (NloptAlgorithm algorithm :
       {NloptAlgorithm::kSlsqp, NloptAlgorithm::kMma, NloptAlgorithm::kCcsaq}) {
    SCOPED_TRACE(ToString(algorithm));
    const SearchResult r = NloptStrategy(algorithm, {.starts = 2, .pairs_per_start = 1})
                               .Run(problem, {.seed = 1, .max_evaluations = 500});
    ASSERT_TRUE(r.found()) << r.BriefReport();
    EXPECT_EQ(r.best.evaluation.face, 0);
    EXPECT_EQ(r.best.evaluation.edge, 0);
    EXPECT_LT(r.best.evaluation.score, -0.05) << r.BriefReport();
    EXPECT_GE(r.best.clearance.gap, 0.0);
    EXPECT_LE(r.evaluations, 500);
    // One screening log, then one per local run.
    EXPECT_EQ(r.generations.size(), 3u);
    EXPECT_EQ(r.generations[0].scores.size(), 2u);
  }
}

TEST(NloptStrategy, HoldsTheRodClearanceAsAConstraintWhichTheOptimumOtherwiseViolates) {
  // Unchecked (the paper's model), the optimisers push rods through each other (docs/architecture.md).
  SearchProblem unchecked = BallProblem();
  unchecked.validity.check_rod_clearance = false;
  SearchProblem checked = BallProblem();
  checked.validity.min_rod_clearance = 0.05;  // 5 cm between rod surfaces
  for (NloptAlgorithm algorithm : {NloptAlgorithm::kSlsqp, NloptAlgorithm::kCobyla}) {
    SCOPED_TRACE(ToString(algorithm));
    const NloptStrategy strategy(algorithm);
    const SearchResult free = strategy.Run(unchecked, {.seed = 2, .max_evaluations = 300});
    ASSERT_TRUE(free.found()) << free.BriefReport();
    EXPECT_LT(MinimumRodClearance(*unchecked.structure, free.best.equilibrium.positions).gap, 0.05);
    const SearchResult r = strategy.Run(checked, {.seed = 2, .max_evaluations = 300});
    ASSERT_TRUE(r.found()) << r.BriefReport();
    EXPECT_GE(r.best.clearance.gap, 0.05);
    EXPECT_GE(MinimumRodClearance(*checked.structure, r.best.equilibrium.positions).gap, 0.05);
  }
}

TEST(NloptStrategy, BobyqaKeepsTheAnswerValidWithConstraintsAsAPenalty) {
  SearchProblem problem = BallProblem();
  problem.validity.min_rod_clearance = 0.05;
  const SearchResult r = NloptStrategy(NloptAlgorithm::kBobyqa)
                             .Run(problem, {.seed = 3, .max_evaluations = 300});
  ASSERT_TRUE(r.found()) << r.BriefReport();
  EXPECT_GE(r.best.clearance.gap, 0.05);
  EXPECT_LT(r.best.evaluation.score, 0.0);
  EXPECT_NE(r.message.find("constraints as the penalty 10 x total violation"), std::string::npos)
      << r.message;
}

TEST(NloptStrategy, NeverScoresAnUnconvergedEquilibriumAndSaysHowManyThereWere) {
  for (NloptAlgorithm algorithm : {NloptAlgorithm::kSlsqp, NloptAlgorithm::kCobyla}) {
    SCOPED_TRACE(ToString(algorithm));
    SearchProblem problem = BallProblem();
    problem.solver = std::make_shared<const FlakyNewton>(5);  // the screening solves 4 starts
    const SearchResult r = NloptStrategy(algorithm).Run(problem, {.seed = 5, .max_evaluations = 300});
    ASSERT_TRUE(r.found()) << r.BriefReport();
    EXPECT_TRUE(r.best.converged);
    EXPECT_EQ(r.failures, 300 / 5);
    EXPECT_NE(r.message.find("points not converged"), std::string::npos) << r.message;
    int nan_scores = 0;
    for (const GenerationLog& log : r.generations) {
      for (size_t s = 0; s < log.scores.size(); ++s) {
        if (std::isnan(log.scores[s])) {
          ++nan_scores;
          EXPECT_FALSE(log.valid[s]);
        }
      }
    }
    EXPECT_EQ(nan_scores, r.failures);
  }
}

TEST(NloptStrategy, FixedStartsShareTheBudgetAndStopWhenTheirRunsConverge) {
  const SearchProblem problem = BallProblem();
  const SearchResult r = NloptStrategy(NloptAlgorithm::kSlsqp, {.starts = 1, .pairs_per_start = 2})
                             .Run(problem, {.seed = 9, .max_evaluations = 2000});
  ASSERT_TRUE(r.found());
  EXPECT_LE(r.generations.size(), 3u);  // screening + at most 2 runs
  EXPECT_LE(r.generations[1].scores.size(), 1000u);  // the first run's half of the budget
  int logged = 0;
  for (const GenerationLog& log : r.generations) logged += static_cast<int>(log.scores.size());
  EXPECT_EQ(logged, r.evaluations);
}

TEST(NloptStrategy, GivenStartsAreSolvedFirstAndMustFitTheForceBox) {
  const SearchProblem problem = BallProblem();
  Eigen::VectorXd given = Eigen::VectorXd::Constant(problem.dimension(), 10.0);
  given[4] = 40.0;
  const SearchResult r = NloptStrategy(NloptAlgorithm::kSlsqp,
                                       {.starts = 2, .initial_starts = {given}, .pairs_per_start = 1})
                             .Run(problem, {.seed = 3, .max_evaluations = 40});
  ASSERT_FALSE(r.generations.empty());
  ASSERT_EQ(r.generations[0].forces.size(), 2u);  // the given start, then one random
  EXPECT_EQ(r.generations[0].forces[0], given);
  EXPECT_NE(r.generations[0].forces[1], given);
  EXPECT_NE(r.message.find("1 given"), std::string::npos) << r.message;
  given[4] = 50.0;  // outside [0, 45] N
  try {
    NloptStrategy(NloptAlgorithm::kSlsqp, {.initial_starts = {given}})
        .Run(problem, {.max_evaluations = 10});
    ADD_FAILURE() << "a start outside the force box was accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("initial_starts[0][4] = 50 N"), std::string::npos)
        << e.what();
  }
  EXPECT_THROW(NloptStrategy(NloptAlgorithm::kSlsqp, {.initial_starts = {Eigen::VectorXd::Zero(3)}})
                   .Run(problem, {.max_evaluations = 10}),
               std::invalid_argument);
}

TEST(NloptStrategy, VertexStartsAreBoxVerticesClimbedBySingleFlipsThatLowerTheScore) {
  const SearchProblem problem = BallProblem();
  const NloptStrategy strategy(NloptAlgorithm::kSlsqp, {.starts = 1,
                                                        .vertex_starts = true,
                                                        .max_climb_steps = 2,
                                                        .pairs_per_start = 1});
  const SearchResult r = strategy.Run(problem, {.seed = 5, .max_evaluations = 80});
  ASSERT_TRUE(r.found());
  EXPECT_LE(r.evaluations, 80);
  // The climb's log: the vertex, then batches of its 24 single flips; at most 2 flips taken.
  ASSERT_GE(r.generations.size(), 2u);
  const GenerationLog& climb = r.generations[0];
  ASSERT_GE(climb.forces.size(), 25u);
  const Eigen::VectorXd& vertex = climb.forces[0];
  for (int c = 0; c < vertex.size(); ++c) {
    EXPECT_TRUE(vertex[c] == problem.force_min || vertex[c] == problem.force_max) << c;
  }
  for (int k = 1; k <= 24; ++k) {
    EXPECT_EQ((climb.forces[k] - vertex).cwiseAbs().sum(), problem.force_max - problem.force_min);
  }
  // The climbed vertex (the log's centre) is a vertex at most 2 flips away, no worse than the
  // first one, and it is where the local run started.
  const Eigen::VectorXd& climbed = climb.center;
  const double flipped = (climbed - vertex).cwiseAbs().sum() / (problem.force_max - problem.force_min);
  EXPECT_LE(flipped, 2.0);
  EXPECT_LE(EvaluateCandidate(problem, climbed).selectable_score(),
            EvaluateCandidate(problem, vertex).selectable_score());
  EXPECT_NE(r.message.find("random starts at box vertices, climbed by"), std::string::npos)
      << r.message;
  // The same seed, the same result; and on 2 threads (the flips are one parallel batch).
  const SearchResult again = strategy.Run(problem, {.seed = 5, .threads = 2, .max_evaluations = 80});
  EXPECT_EQ(again.best.forces, r.best.forces);
  EXPECT_EQ(again.evaluations, r.evaluations);
}

TEST(NloptStrategy, DerivesItsNameAndRegistryEntryFromTheAlgorithm) {
  for (const std::string& name : NloptAlgorithmNames()) {
    const std::unique_ptr<Strategy> strategy = MakeStrategy("nlopt:" + name);
    EXPECT_EQ(strategy->Name(), "nlopt:" + name);
    const auto* nlopt = dynamic_cast<const NloptStrategy*>(strategy.get());
    ASSERT_NE(nlopt, nullptr);
    EXPECT_EQ(ToString(nlopt->algorithm()), name);
  }
  StrategyConfig config;
  config.nlopt.starts = 3;
  config.nlopt.pairs_per_start = 5;
  const auto strategy = MakeStrategy("nlopt:LD_MMA", config);
  const auto* nlopt = dynamic_cast<const NloptStrategy*>(strategy.get());
  ASSERT_NE(nlopt, nullptr);
  EXPECT_EQ(nlopt->options().starts, 3);
  EXPECT_EQ(nlopt->options().pairs_per_start, 5);
}

#endif  // TENSEGRITY_WITH_NLOPT

}  // namespace
}  // namespace tensegrity
