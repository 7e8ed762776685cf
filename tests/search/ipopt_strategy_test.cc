#include "search/ipopt_strategy.h"

#include <atomic>
#include <cmath>
#include <limits>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "formfind/evaluation.h"
#include "search/strategy_registry.h"
#include "search_test_util.h"

namespace tensegrity {
namespace {

using ::tensegrity::testing::BallProblem;

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

TEST(IpoptFormulation, ConvertsToAndFromStrings) {
  for (auto f : {IpoptFormulation::kNested, IpoptFormulation::kSimultaneous}) {
    EXPECT_EQ(IpoptFormulationFromString(ToString(f)), f);
  }
  EXPECT_STREQ(ToString(IpoptFormulation::kSimultaneous), "simultaneous");
  try {
    IpoptFormulationFromString("nested-ish");
    FAIL() << "an unknown formulation was accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_EQ(std::string(e.what()),
              "ipopt formulation 'nested-ish': unknown; must be nested or simultaneous");
  }
}

#ifdef TENSEGRITY_WITH_IPOPT

// The score of the regular icosahedron itself (the structure's start): what a search must beat.
double IcosahedronScore(const SearchProblem& problem) {
  return Evaluate(*problem.structure, problem.structure->initial_positions()).score;
}

// Checks what every answer must satisfy: valid, forces within the range, rods apart, and the
// reported score and face / edge those of a fresh evaluation of the reported forces.
void ExpectPhysicallyValidAnswer(const SearchProblem& problem, const SearchResult& result) {
  ASSERT_TRUE(result.found()) << result.BriefReport();
  const CandidateEvaluation& best = result.best;
  EXPECT_TRUE(best.valid) << best.invalid_reason;
  EXPECT_GE(best.forces.minCoeff(), problem.force_min);
  EXPECT_LE(best.forces.maxCoeff(), problem.force_max);
  const RodClearance clearance =
      MinimumRodClearance(*problem.structure, best.equilibrium.positions);
  EXPECT_GE(clearance.gap, problem.validity.min_rod_clearance)
      << "rods " << clearance.rod_a << " and " << clearance.rod_b;
  const CandidateEvaluation again = EvaluateCandidate(problem, best.forces);
  ASSERT_TRUE(again.valid) << again.invalid_reason;
  EXPECT_NEAR(again.evaluation.score, best.evaluation.score, 1e-12);
  EXPECT_EQ(again.evaluation.face, best.evaluation.face);
  EXPECT_EQ(again.evaluation.edge, best.evaluation.edge);
}

TEST(IpoptStrategyOptions, DefaultsAreValidAndNamedIpopt) {
  const IpoptStrategyOptions options;
  std::string why;
  EXPECT_TRUE(options.IsValid(&why)) << why;
  EXPECT_EQ(options.formulation, IpoptFormulation::kNested);
  EXPECT_TRUE(options.restart_until_budget);
  const IpoptStrategy strategy({.starts = 3});
  EXPECT_EQ(strategy.Name(), "ipopt");
  EXPECT_EQ(strategy.options().starts, 3);
}

TEST(IpoptStrategyOptions, RefusesBadValuesNamingFieldValueAndRule) {
  struct Case {
    IpoptStrategyOptions options;
    std::string message;
  };
  const std::vector<Case> cases = {
      {{.starts = 0}, "starts = 0; must be >= 1"},
      {{.pairs_per_start = -1}, "pairs_per_start = -1; must be >= 0 (0 = every pair the "
                                "objective considers)"},
      {{.max_iterations = 0}, "max_iterations = 0; must be >= 1"},
      {{.tolerance = 0.0}, "tolerance = 0; must be finite and > 0"},
      {{.tolerance = kNaN}, "tolerance = nan; must be finite and > 0"},
      {{.default_max_evaluations = 0}, "default_max_evaluations = 0; must be >= 1"},
      {{.constraint_margin = -1e-3}, "constraint_margin = -0.001 m; must be finite and >= 0"},
      {{.initial_step = 1.5}, "initial_step = 1.5; must be in (0, 1]"},
      {{.initial_step = 0.0}, "initial_step = 0; must be in (0, 1]"},
      {{.lbfgs_memory = 0}, "lbfgs_memory = 0; must be >= 1"},
      {{.verify_every = 0}, "verify_every = 0; must be >= 1"},
      {{.min_stiffness = -2.0}, "min_stiffness = -2 N/m; must be finite and >= 0"},
      {{.max_gradient_residual = 0.0}, "max_gradient_residual = 0 N; must be finite and > 0"},
  };
  for (const Case& c : cases) {
    std::string why;
    EXPECT_FALSE(c.options.IsValid(&why)) << c.message;
    EXPECT_EQ(why, c.message);
  }
  IpoptStrategyOptions bad_formulation;
  bad_formulation.formulation = static_cast<IpoptFormulation>(7);
  std::string why;
  EXPECT_FALSE(bad_formulation.IsValid(&why));
  EXPECT_EQ(why, "formulation = 7; must be nested or simultaneous");
}

TEST(IpoptStrategy, RefusesBadOptionsInTheConstructorAndTheRegistryBeforeAnyWork) {
  SearchProblem problem = BallProblem();
  auto recorder = std::make_shared<testing::RecordingRelaxation>();
  problem.solver = recorder;
  try {
    IpoptStrategy({.starts = 0}).Run(problem, {});
    FAIL() << "starts = 0 was accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_EQ(std::string(e.what()), "strategy 'ipopt' options: starts = 0; must be >= 1");
  }
  StrategyConfig config;
  config.ipopt.tolerance = -1.0;
  try {
    MakeStrategy("ipopt", config);
    FAIL() << "tolerance = -1 was accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_EQ(std::string(e.what()),
              "strategy 'ipopt' options: tolerance = -1; must be finite and > 0");
  }
  SearchProblem bad = problem;
  bad.force_min = 50.0;
  EXPECT_THROW(IpoptStrategy().Run(bad, {}), std::invalid_argument);
  EXPECT_THROW(IpoptStrategy().Run(problem, {.threads = 0}), std::invalid_argument);
  EXPECT_TRUE(recorder->actuations().empty());
}

TEST(IpoptStrategy, IsBuiltByTheRegistryWithItsOptions) {
  StrategyConfig config;
  config.ipopt.starts = 2;
  config.ipopt.formulation = IpoptFormulation::kSimultaneous;
  const std::unique_ptr<Strategy> strategy = MakeStrategy("ipopt", config);
  const auto* ipopt = dynamic_cast<const IpoptStrategy*>(strategy.get());
  ASSERT_NE(ipopt, nullptr);
  EXPECT_EQ(ipopt->options().starts, 2);
  EXPECT_EQ(ipopt->options().formulation, IpoptFormulation::kSimultaneous);
  EXPECT_FALSE(StrategyDescription("ipopt").empty());
}

TEST(IpoptStrategy, NestedFindsAValidShapeFarBelowTheIcosahedronsScoreInASmallBudget) {
  const SearchProblem problem = BallProblem();
  const double start_score = IcosahedronScore(problem);
  ASSERT_GT(start_score, 0.1);  // the regular icosahedron stands well inside every face
  const SearchResult result =
      IpoptStrategy({.formulation = IpoptFormulation::kNested, .starts = 1})
          .Run(problem, {.seed = 1, .max_evaluations = 120});
  ExpectPhysicallyValidAnswer(problem, result);
  // The paper's evolution reaches -0.0079 m in 2,000 solves.
  EXPECT_LT(result.best.evaluation.score, -0.05) << result.BriefReport();
  EXPECT_LT(result.best.evaluation.score, start_score - 0.15);
}

// Both formulations; the simultaneous one verifies every other iteration, so that a small
// budget of solves means few iterations and a quick test.
IpoptStrategyOptions Quick(IpoptFormulation formulation, int starts) {
  return {.formulation = formulation, .starts = starts, .max_iterations = 100, .verify_every = 2};
}

constexpr IpoptFormulation kFormulations[] = {IpoptFormulation::kNested,
                                              IpoptFormulation::kSimultaneous};

TEST(IpoptStrategy, NeverExceedsTheBudgetAndCountsEverySolve) {
  for (IpoptFormulation formulation : kFormulations) {
    SCOPED_TRACE(ToString(formulation));
    SearchProblem problem = BallProblem();
    auto recorder = std::make_shared<testing::RecordingRelaxation>();
    problem.solver = recorder;
    const SearchResult result =
        IpoptStrategy(Quick(formulation, 3)).Run(problem, {.seed = 4, .max_evaluations = 45});
    // Further starts are drawn until the budget is spent, and not one solve beyond it.
    const int n = result.evaluations;
    EXPECT_EQ(n, 45);
    EXPECT_EQ(recorder->actuations().size(), 45u);
    EXPECT_EQ(result.best_score_after_evaluation.size(), 45u);
    EXPECT_EQ(result.termination, SearchTermination::kBudgetExhausted) << result.BriefReport();
    // The best-so-far curve never rises and ends at the reported best.
    for (size_t i = 1; i < result.best_score_after_evaluation.size(); ++i) {
      EXPECT_LE(result.best_score_after_evaluation[i],
                result.best_score_after_evaluation[i - 1]);
    }
    ASSERT_TRUE(result.found());
    EXPECT_EQ(result.best_score_after_evaluation.back(), result.best.evaluation.score);
    // One log per sub-problem: every solve appears in exactly one, each starting at its start.
    size_t logged = 0;
    for (const GenerationLog& log : result.generations) {
      logged += log.scores.size();
      ASSERT_FALSE(log.forces.empty());
      EXPECT_EQ(log.forces.front(), log.center);
    }
    EXPECT_EQ(logged, static_cast<size_t>(n));
    EXPECT_GE(result.generations.size(), 3u);
    // Without a budget in RunOptions the strategy's own applies.
    const SearchResult own =
        IpoptStrategy({.formulation = formulation, .starts = 2, .default_max_evaluations = 12})
            .Run(BallProblem(), {.seed = 4});
    EXPECT_EQ(own.evaluations, 12);
  }
  // Without restarts, a simultaneous run stops with its starts even when budget is left.
  const SearchResult planned = IpoptStrategy({.formulation = IpoptFormulation::kSimultaneous,
                                              .starts = 1,
                                              .restart_until_budget = false,
                                              .max_iterations = 20})
                                   .Run(BallProblem(), {.seed = 4, .max_evaluations = 200});
  EXPECT_LT(planned.evaluations, 200);
  EXPECT_EQ(planned.generations.size(), 1u);
  EXPECT_NE(planned.termination, SearchTermination::kBudgetExhausted);
}

TEST(IpoptStrategy, SameSeedGivesTheSameResultWhateverTheThreadCount) {
  for (IpoptFormulation formulation : kFormulations) {
    SCOPED_TRACE(ToString(formulation));
    const SearchProblem problem = BallProblem();
    const IpoptStrategy strategy(Quick(formulation, 2));
    const SearchResult a =
        strategy.Run(problem, {.seed = 9, .threads = 1, .max_evaluations = 30});
    const SearchResult b =
        strategy.Run(problem, {.seed = 9, .threads = 3, .max_evaluations = 30});
    ASSERT_TRUE(a.found());
    ASSERT_TRUE(b.found());
    EXPECT_TRUE(testing::SameBits(a.best.forces, b.best.forces));
    EXPECT_TRUE(testing::SameBits(a.best.evaluation.score, b.best.evaluation.score));
    ASSERT_EQ(a.best_score_after_evaluation.size(), b.best_score_after_evaluation.size());
    for (size_t i = 0; i < a.best_score_after_evaluation.size(); ++i) {
      EXPECT_TRUE(testing::SameBits(a.best_score_after_evaluation[i],
                                    b.best_score_after_evaluation[i]));
    }
    EXPECT_EQ(a.message, b.message);
    const SearchResult c =
        strategy.Run(problem, {.seed = 10, .threads = 1, .max_evaluations = 30});
    ASSERT_FALSE(c.generations.empty());
    EXPECT_FALSE(c.generations.front().center == a.generations.front().center);
  }
}

TEST(IpoptStrategy, HonoursATargetFaceAndEdge) {
  for (IpoptFormulation formulation : kFormulations) {
    SCOPED_TRACE(ToString(formulation));
    SearchProblem problem = BallProblem();
    problem.objective.support_face = 5;
    problem.objective.target_edge = 2;
    const double start_score = IcosahedronScore(problem);
    const SearchResult result =
        IpoptStrategy(Quick(formulation, 1)).Run(problem, {.seed = 2, .max_evaluations = 60});
    ExpectPhysicallyValidAnswer(problem, result);
    EXPECT_EQ(result.best.evaluation.face, 5);
    EXPECT_EQ(result.best.evaluation.edge, 2);
    EXPECT_LT(result.best.evaluation.score, start_score - 0.1) << result.BriefReport();
  }
  // With a support face only, every one of its edges is a sub-problem and the reported edge is
  // one of its three.
  SearchProblem problem = BallProblem();
  problem.objective.support_face = 5;
  IpoptStrategyOptions options = Quick(IpoptFormulation::kNested, 1);
  options.pairs_per_start = 0;
  const SearchResult face_only = IpoptStrategy(options).Run(problem, {.seed = 2,
                                                                      .max_evaluations = 60});
  ASSERT_TRUE(face_only.found());
  EXPECT_EQ(face_only.best.evaluation.face, 5);
  EXPECT_EQ(face_only.generations.size(), 3u);
}

TEST(IpoptStrategy, KeepsARequiredClearanceAndCableStrokeAndActuatesASubset) {
  for (IpoptFormulation formulation : kFormulations) {
    SCOPED_TRACE(ToString(formulation));
    SearchProblem problem = BallProblem();
    problem.validity.min_rod_clearance = 0.03;  // 3 cm between rod surfaces
    problem.validity.max_cable_length = 0.45;
    for (int c = 0; c < 24; c += 2) problem.actuated_cables.push_back(c);
    problem.fixed_force = 5.0;
    const SearchResult result =
        IpoptStrategy(Quick(formulation, 1)).Run(problem, {.seed = 3, .max_evaluations = 40});
    ExpectPhysicallyValidAnswer(problem, result);
    EXPECT_EQ(result.best.forces.size(), 12);
    EXPECT_GE(result.best.clearance.gap, 0.03);
    for (int c : problem.actuated_cables) {
      EXPECT_LE(result.best.equilibrium.cable_lengths[c], 0.45);
    }
    EXPECT_LT(result.best.evaluation.score, IcosahedronScore(problem)) << result.BriefReport();
  }
}

TEST(IpoptStrategy, ReportsEachIpoptIterationToTheProgressCallback) {
  for (IpoptFormulation formulation : kFormulations) {
    SCOPED_TRACE(ToString(formulation));
    std::vector<SearchProgress> seen;
    RunOptions options{.seed = 5, .max_evaluations = 20};
    options.progress = [&](const SearchProgress& p) { seen.push_back(p); };
    const SearchResult result = IpoptStrategy(Quick(formulation, 1)).Run(BallProblem(), options);
    ASSERT_FALSE(seen.empty());
    for (size_t i = 0; i < seen.size(); ++i) {
      EXPECT_EQ(seen[i].generation, static_cast<int>(i) + 1);
      EXPECT_LE(seen[i].evaluations, 20);
      if (i > 0) EXPECT_GE(seen[i].evaluations, seen[i - 1].evaluations);
    }
    EXPECT_LE(seen.back().evaluations, result.evaluations);
  }
}

// Dynamic relaxation that throws std::runtime_error("solve N failed") on its N-th solve
// (counting from 1) and counts every call.
class FailingOnSolve : public DynamicRelaxation {
 public:
  explicit FailingOnSolve(int failing) : failing_(failing) {}
  int calls() const { return calls_; }

 protected:
  EquilibriumResult DoSolve(const Structure& structure, const Eigen::VectorXd& actuation,
                            const Positions& start, const SolveControl& control) const override {
    if (++calls_ == failing_) {
      throw std::runtime_error("solve " + std::to_string(failing_) + " failed");
    }
    return DynamicRelaxation::DoSolve(structure, actuation, start, control);
  }

 private:
  int failing_;
  mutable int calls_ = 0;  // the test runs single-threaded
};

TEST(IpoptStrategy, RethrowsASolverExceptionAfterIpoptReturnsAndSolvesNothingMore) {
  for (IpoptFormulation formulation :
       {IpoptFormulation::kNested, IpoptFormulation::kSimultaneous}) {
    SCOPED_TRACE(ToString(formulation));
    // Solve 1 is the start point (outside Ipopt); solve 4 happens inside an Ipopt callback
    // (an evaluation in the nested formulation, a verification in the simultaneous one).
    for (int failing : {1, 4}) {
      SearchProblem problem = BallProblem();
      auto solver = std::make_shared<FailingOnSolve>(failing);
      problem.solver = solver;
      const IpoptStrategy strategy(
          {.formulation = formulation, .starts = 2, .max_iterations = 60, .verify_every = 1});
      try {
        strategy.Run(problem, {.seed = 1, .max_evaluations = 50});
        FAIL() << "the solver's exception was swallowed (solve " << failing << ")";
      } catch (const std::runtime_error& e) {
        EXPECT_EQ(std::string(e.what()), "solve " + std::to_string(failing) + " failed");
      }
      EXPECT_EQ(solver->calls(), failing);
    }
  }
}

TEST(IpoptStrategy, RethrowsAProgressCallbackExceptionAfterIpoptReturns) {
  RunOptions options{.seed = 1, .max_evaluations = 30};
  int calls = 0;
  options.progress = [&calls](const SearchProgress& p) {
    ++calls;
    if (p.generation == 3) throw std::runtime_error("progress callback failed");
  };
  try {
    IpoptStrategy({.starts = 2}).Run(BallProblem(), options);
    FAIL() << "the callback's exception was swallowed";
  } catch (const std::runtime_error& e) {
    EXPECT_EQ(std::string(e.what()), "progress callback failed");
  }
  EXPECT_EQ(calls, 3);
}

TEST(IpoptStrategy, StopsWhenInterruptedKeepingTheBestSoFar) {
  for (IpoptFormulation formulation :
       {IpoptFormulation::kNested, IpoptFormulation::kSimultaneous}) {
    SCOPED_TRACE(ToString(formulation));
    SearchProblem problem = BallProblem();
    std::atomic<bool> stop{false};
    problem.interrupt = &stop;
    RunOptions options{.seed = 1, .max_evaluations = 200};
    int last_generation = 0;
    options.progress = [&](const SearchProgress& p) {
      last_generation = p.generation;
      if (p.generation == 5) stop = true;
    };
    const SearchResult result =
        IpoptStrategy({.formulation = formulation, .starts = 2, .verify_every = 1})
            .Run(problem, options);
    EXPECT_EQ(result.termination, SearchTermination::kInterrupted) << result.BriefReport();
    EXPECT_TRUE(result.found());
    EXPECT_LT(result.evaluations, 200);
    EXPECT_EQ(last_generation, 5);  // no Ipopt iteration after the interruption
  }
}

TEST(IpoptStrategy, SimultaneousFormulationOffersOnlyAnswersVerifiedByARealSolve) {
  SearchProblem problem = BallProblem();
  auto recorder = std::make_shared<testing::RecordingRelaxation>();
  problem.solver = recorder;
  const double start_score = IcosahedronScore(problem);
  const IpoptStrategy strategy({.formulation = IpoptFormulation::kSimultaneous,
                                .starts = 1,
                                .max_iterations = 80});
  const SearchResult result = strategy.Run(problem, {.seed = 1, .max_evaluations = 60});
  // Every recorded candidate is a real equilibrium solve with the problem's solver.
  EXPECT_EQ(recorder->actuations().size(), static_cast<size_t>(result.evaluations));
  EXPECT_EQ(result.evaluations, 60);
  ExpectPhysicallyValidAnswer(problem, result);
  EXPECT_LT(result.best.evaluation.score, start_score - 0.1) << result.BriefReport();
  EXPECT_NE(result.message.find("simultaneous formulation"), std::string::npos);
}

#else  // !TENSEGRITY_WITH_IPOPT

TEST(IpoptStrategy, IsListedButRefusedWithAFixItMessageInABuildWithoutIpopt) {
  try {
    MakeStrategy("ipopt", {});
    FAIL() << "built without Ipopt";
  } catch (const std::invalid_argument& e) {
    EXPECT_EQ(std::string(e.what()),
              "strategy 'ipopt' needs Ipopt; configure with -DTENSEGRITY_WITH_IPOPT=ON");
  }
}

#endif  // TENSEGRITY_WITH_IPOPT

}  // namespace
}  // namespace tensegrity
