// Conformance: every strategy in StrategyNames() is run through the same checks (IPC Toolkit /
// manif style): the answer keeps the bounds and is physically valid, the budget is kept, the same
// seed gives the same result on one and two threads, bad input is refused before any work with a
// clear message, a solver's exception comes out of Run() unchanged, and a strategy whose library
// is absent says how to enable it. Budgets are small (tens of solves with the Newton solver) so
// that the whole suite stays fast.
#include <algorithm>
#include <cmath>
#include <limits>
#include <atomic>
#include <cctype>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "formfind/evaluation.h"
#include "common/param_name.h"
#include "formfind/structure.h"
#include "optim/newton_solver.h"
#include "search/strategy_registry.h"
#include "step/step_check.h"
#include "search_test_util.h"

namespace tensegrity {
namespace {

using ::tensegrity::testing::SameBits;

// Newton (fast, exact) that counts its solves (thread-safe).
class CountingNewton : public NewtonSolver {
 public:
  int solves() const { return solves_.load(); }

 protected:
  EquilibriumResult DoSolve(const Structure& structure, const Eigen::VectorXd& actuation,
                            const Positions& start, const SolveControl& control) const override {
    ++solves_;
    return NewtonSolver::DoSolve(structure, actuation, start, control);
  }

 private:
  mutable std::atomic<int> solves_{0};
};

// Newton that throws std::runtime_error("sabotaged solve N") from its `fail_at`-th solve on: a
// stand-in for a solver's internal error, raised wherever the strategy happens to be (inside an
// optimiser's callback for the local strategies).
class SabotagedNewton : public NewtonSolver {
 public:
  explicit SabotagedNewton(int fail_at) : fail_at_(fail_at) {}

 protected:
  EquilibriumResult DoSolve(const Structure& structure, const Eigen::VectorXd& actuation,
                            const Positions& start, const SolveControl& control) const override {
    const int n = ++solves_;
    if (n >= fail_at_) throw std::runtime_error("sabotaged solve " + std::to_string(n));
    return NewtonSolver::DoSolve(structure, actuation, start, control);
  }

 private:
  int fail_at_;
  mutable std::atomic<int> solves_{0};
};

// Newton that raises the problem's interrupt flag after its `after`-th solve (as the CLI's
// SIGINT handler would, from outside the search).
class InterruptingNewton : public NewtonSolver {
 public:
  InterruptingNewton(int after, std::atomic<bool>* flag) : after_(after), flag_(flag) {}

 protected:
  EquilibriumResult DoSolve(const Structure& structure, const Eigen::VectorXd& actuation,
                            const Positions& start, const SolveControl& control) const override {
    if (++solves_ >= after_) flag_->store(true);
    return NewtonSolver::DoSolve(structure, actuation, start, control);
  }

 private:
  int after_;
  std::atomic<bool>* flag_;
  mutable std::atomic<int> solves_{0};
};

SearchProblem NewtonBallProblem(std::shared_ptr<const EquilibriumSolver> solver = nullptr) {
  SearchProblem problem;
  problem.structure = std::make_shared<const Structure>(SixStrutBall());
  problem.solver = solver ? std::move(solver) : std::make_shared<const NewtonSolver>();
  problem.force_min = 2.0;
  problem.force_max = 30.0;
  return problem;
}

// A configuration with one bad option for strategy `name`, and the field the message must name.
struct BadConfig {
  StrategyConfig config;
  std::string field;
};

BadConfig BadConfigFor(const std::string& name) {
  BadConfig bad;
  if (name == "evolution") {
    bad.config.evolution.generations = 0;
    bad.field = "generations = 0";
  } else if (name == "cmaes") {
    bad.config.cmaes.sigma0 = 0.0;
    bad.field = "sigma0 = 0";
  } else if (name.rfind("nlopt:", 0) == 0) {
    bad.config.nlopt.starts = -1;
    bad.field = "starts = -1";
  } else if (name == "ipopt") {
    bad.config.ipopt.starts = 0;
    bad.field = "starts = 0";
  }
  return bad;
}

using testing::Buildable;

class StrategyConformance : public ::testing::TestWithParam<std::string> {
 protected:
  void SetUp() override {
    if (!Buildable(GetParam())) {
      GTEST_SKIP() << GetParam() << " is not built here (see AbsentBackendSaysHowToEnableIt)";
    }
    strategy_ = MakeStrategy(GetParam(), {});
  }
  std::unique_ptr<Strategy> strategy_;
};

TEST_P(StrategyConformance, KeepsTheBoundsTheBudgetAndPhysicalValidity) {
  SearchProblem problem = NewtonBallProblem();
  problem.validity.min_rod_clearance = 0.01;  // 1 cm between rod surfaces
  const int budget = 40;
  const SearchResult r = strategy_->Run(problem, {.seed = 3, .max_evaluations = budget});
  EXPECT_EQ(r.strategy, GetParam());
  EXPECT_LE(r.evaluations, budget);
  EXPECT_GE(r.evaluations, 1);
  ASSERT_TRUE(r.found()) << r.BriefReport();
  EXPECT_TRUE(r.best.valid);
  EXPECT_GE(r.best.forces.minCoeff(), problem.force_min);
  EXPECT_LE(r.best.forces.maxCoeff(), problem.force_max);
  EXPECT_GE(r.best.clearance.gap, problem.validity.min_rod_clearance);
  // The answer re-solves, from scratch, to the same valid candidate.
  const CandidateEvaluation check = EvaluateCandidate(problem, r.best.forces);
  EXPECT_TRUE(check.valid) << check.invalid_reason;
  EXPECT_TRUE(SameBits(check.evaluation.score, r.best.evaluation.score));
  // The best-so-far curve: one entry per solve, never rising, ending at the answer.
  ASSERT_EQ(static_cast<int>(r.best_score_after_evaluation.size()), r.evaluations);
  for (size_t i = 1; i < r.best_score_after_evaluation.size(); ++i) {
    EXPECT_LE(r.best_score_after_evaluation[i], r.best_score_after_evaluation[i - 1]);
  }
  EXPECT_TRUE(SameBits(r.best_score_after_evaluation.back(), r.best.evaluation.score));
  EXPECT_FALSE(r.generations.empty());
  EXPECT_TRUE(std::isfinite(r.wall_time_s));
}

TEST_P(StrategyConformance, AnswersOnlyStepsThatPassTheStepChecks) {
  // Every check on (standing, reachability along the ramp, robustness bound), nominal and with a
  // 1 N actuator error box: the answer must pass them, and a candidate that fails is invalid with
  // the checks' reason.
  for (double actuator_error : {0.0, 1.0}) {
    SearchProblem problem = NewtonBallProblem();
    problem.step_checker = std::make_shared<const StepChecker>(
        *problem.structure,
        StepCheckOptions{.robustness = {.actuator_error = actuator_error, .samples = 0}});
    const SearchResult r = strategy_->Run(problem, {.seed = 5, .max_evaluations = 40});
    ASSERT_TRUE(r.found()) << r.BriefReport();
    ASSERT_TRUE(r.best.step.has_value());
    const StepReport& step = *r.best.step;
    EXPECT_TRUE(step.passed) << step.Reason();
    EXPECT_TRUE(step.standing_checked && step.reachability_checked && step.robustness_checked);
    EXPECT_TRUE(step.standing && step.reachable);
    EXPECT_GE(step.min_node_height, step.required_node_height);
    EXPECT_GT(step.path_min_stability_margin, 0);
    EXPECT_GE(step.robust_bound, step.score - 1e-12);
    if (actuator_error == 0.0) EXPECT_NEAR(step.robust_bound, step.score, 1e-10);
    // Re-checked from scratch: the same verdict.
    const CandidateEvaluation check = EvaluateCandidate(problem, r.best.forces);
    EXPECT_TRUE(check.valid) << check.invalid_reason;
  }
}

TEST_P(StrategyConformance, MinimisesTheRobustObjectiveOrRefusesItForGradients) {
  // The robust objective (linearised worst case over a 1 N actuator-error box) with every step
  // check on: derivative-free strategies answer a valid step whose selectable score is the robust
  // value, recomputed from scratch; gradient strategies refuse it before any work.
  SearchProblem problem = NewtonBallProblem();
  problem.objective_kind = ObjectiveKind::kRobust;
  problem.objective_actuator_error = 1.0;
  problem.step_checker = std::make_shared<const StepChecker>(
      *problem.structure,
      StepCheckOptions{.robustness = {.actuator_error = 1.0, .force_min = problem.force_min,
                                      .samples = 0}});
  const std::string name = GetParam();
  const bool gradients = name == "ipopt" || name.rfind("nlopt:LD_", 0) == 0;
  if (gradients) {
    try {
      strategy_->Run(problem, {.seed = 5, .max_evaluations = 30});
      FAIL() << name << " accepted the linearised robust objective";
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find("linearised robust objective"), std::string::npos)
          << e.what();
    }
    return;
  }
  const SearchResult r = strategy_->Run(problem, {.seed = 5, .max_evaluations = 30});
  ASSERT_TRUE(r.found()) << r.BriefReport();
  ASSERT_TRUE(r.best.step.has_value());
  EXPECT_TRUE(r.best.step->passed) << r.best.step->Reason();
  ASSERT_TRUE(std::isfinite(r.best.objective_value));
  EXPECT_TRUE(SameBits(r.best.selectable_score(), r.best.objective_value));
  EXPECT_GE(r.best.objective_value, r.best.evaluation.score - 1e-12);
  // Only actuator error in the box (clipped at the same f_min) and every pair considered: the
  // step check's first-order bound.
  EXPECT_NEAR(r.best.objective_value, r.best.step->robust_bound, 1e-9);
  const CandidateEvaluation check = EvaluateCandidate(problem, r.best.forces);
  EXPECT_TRUE(check.valid) << check.invalid_reason;
  EXPECT_TRUE(SameBits(check.objective_value, r.best.objective_value));
  EXPECT_TRUE(SameBits(r.best_score_after_evaluation.back(), r.best.objective_value));
}

TEST_P(StrategyConformance, MinimisesTheScenarioRobustObjectiveWithEveryCheckOn) {
  // The robust objective's scenario form (the worst of the nominal forces and 2 fixed corners of
  // a 1 N box, each re-solved), which every strategy accepts, gradient ones with its exact
  // gradient: a valid step whose selectable score is the scenario value, recomputed from scratch.
  SearchProblem problem = NewtonBallProblem();
  problem.objective_kind = ObjectiveKind::kRobust;
  problem.robust_form = RobustForm::kScenario;
  problem.robust_scenarios = 2;
  problem.objective_actuator_error = 1.0;
  problem.step_checker = std::make_shared<const StepChecker>(
      *problem.structure,
      StepCheckOptions{.robustness = {.actuator_error = 1.0, .force_min = problem.force_min,
                                      .samples = 0}});
  const SearchResult r = strategy_->Run(problem, {.seed = 5, .max_evaluations = 30});
  ASSERT_TRUE(r.found()) << r.BriefReport();
  ASSERT_TRUE(r.best.step.has_value());
  EXPECT_TRUE(r.best.step->passed) << r.best.step->Reason();
  ASSERT_TRUE(std::isfinite(r.best.objective_value));
  EXPECT_TRUE(SameBits(r.best.selectable_score(), r.best.objective_value));
  EXPECT_GE(r.best.objective_value, r.best.evaluation.score);
  EXPECT_EQ(r.best.scenario_solves, 2);
  EXPECT_GE(r.scenario_solves, 2);
  const CandidateEvaluation check = EvaluateCandidate(problem, r.best.forces);
  EXPECT_TRUE(check.valid) << check.invalid_reason;
  EXPECT_TRUE(SameBits(check.objective_value, r.best.objective_value));
}

TEST_P(StrategyConformance, KeepsTheCableStrokeWhenBounded) {
  SearchProblem problem = NewtonBallProblem();
  problem.validity.min_cable_length = 0.30;
  problem.validity.max_cable_length = 0.50;
  const SearchResult r = strategy_->Run(problem, {.seed = 4, .max_evaluations = 40});
  ASSERT_TRUE(r.found()) << r.BriefReport();
  EXPECT_GE(r.best.equilibrium.cable_lengths.minCoeff(), 0.30);
  EXPECT_LE(r.best.equilibrium.cable_lengths.maxCoeff(), 0.50);
}

TEST_P(StrategyConformance, GivesTheSameResultForTheSameSeedOnOneAndTwoThreads) {
  const SearchProblem problem = NewtonBallProblem();
  const SearchResult a = strategy_->Run(problem, {.seed = 17, .threads = 1, .max_evaluations = 30});
  const SearchResult b = strategy_->Run(problem, {.seed = 17, .threads = 2, .max_evaluations = 30});
  ASSERT_TRUE(a.found());
  EXPECT_TRUE(SameBits(a.best.forces, b.best.forces));
  EXPECT_TRUE(SameBits(a.best.evaluation.score, b.best.evaluation.score));
  EXPECT_EQ(a.evaluations, b.evaluations);
  EXPECT_EQ(a.generations.size(), b.generations.size());
  ASSERT_EQ(a.best_score_after_evaluation.size(), b.best_score_after_evaluation.size());
  for (size_t i = 0; i < a.best_score_after_evaluation.size(); ++i) {
    EXPECT_TRUE(SameBits(a.best_score_after_evaluation[i], b.best_score_after_evaluation[i])) << i;
  }
  EXPECT_EQ(a.termination, b.termination);
}

TEST_P(StrategyConformance, SearchesOnlyTheActuatedCables) {
  SearchProblem problem = NewtonBallProblem();
  problem.actuated_cables = {0, 3, 5, 8, 13, 21};
  problem.fixed_force = 10.0;
  const SearchResult r = strategy_->Run(problem, {.seed = 2, .max_evaluations = 30});
  ASSERT_TRUE(r.found()) << r.BriefReport();
  EXPECT_EQ(r.best.forces.size(), 6);
  EXPECT_GE(r.best.forces.minCoeff(), problem.force_min);
  EXPECT_LE(r.best.forces.maxCoeff(), problem.force_max);
}

TEST_P(StrategyConformance, RefusesAnInvalidProblemBeforeAnyWork) {
  auto solver = std::make_shared<const CountingNewton>();
  SearchProblem bad = NewtonBallProblem(solver);
  bad.force_max = 1.0;  // < force_min
  try {
    strategy_->Run(bad, {});
    FAIL() << "force_max < force_min was accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("force_min = 2 N > force_max = 1 N"), std::string::npos)
        << e.what();
  }
  // A decision vector that does not fit the structure (a cable index out of range).
  SearchProblem wrong_size = NewtonBallProblem(solver);
  wrong_size.actuated_cables = {0, 24};
  try {
    strategy_->Run(wrong_size, {});
    FAIL() << "an actuated cable out of range was accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("actuated_cables[1] = 24"), std::string::npos) << e.what();
  }
  EXPECT_EQ(solver->solves(), 0);
}

TEST_P(StrategyConformance, RefusesBadRunOptionsAndBadStrategyOptionsWithAClearMessage) {
  const SearchProblem problem = NewtonBallProblem();
  try {
    strategy_->Run(problem, {.threads = 0});
    FAIL() << "threads = 0 was accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_EQ(std::string(e.what()), "run options: threads = 0; must be >= 1");
  }
  EXPECT_THROW(strategy_->Run(problem, {.max_evaluations = -1}), std::invalid_argument);
  const BadConfig bad = BadConfigFor(GetParam());
  ASSERT_FALSE(bad.field.empty()) << "add a bad option for '" << GetParam()
                                  << "' to BadConfigFor";
  try {
    MakeStrategy(GetParam(), bad.config);
    FAIL() << bad.field << " was accepted";
  } catch (const std::invalid_argument& e) {
    const std::string what = e.what();
    EXPECT_EQ(what.rfind("strategy '" + GetParam() + "' options: ", 0), 0u) << what;
    EXPECT_NE(what.find(bad.field), std::string::npos) << what;
    EXPECT_NE(what.find("must"), std::string::npos) << what;
  }
}

TEST_P(StrategyConformance, LetsASolversExceptionOutOfRunUnchanged) {
  // The 6th solve throws: inside the optimiser's callbacks for the local strategies (their
  // first round screens 4 starts).
  const SearchProblem problem = NewtonBallProblem(std::make_shared<const SabotagedNewton>(6));
  try {
    strategy_->Run(problem, {.seed = 1, .max_evaluations = 30});
    FAIL() << "the solver's exception was swallowed";
  } catch (const std::runtime_error& e) {
    EXPECT_EQ(std::string(e.what()).rfind("sabotaged solve ", 0), 0u) << e.what();
  }
}

TEST_P(StrategyConformance, StopsWhenInterruptedKeepingTheBestSoFar) {
  // Raised during the 150th solve: after the evolution's first generation of 100 (a generation
  // interrupted part-way is dropped whole by EvaluateCandidates), inside an optimiser's callback
  // for the local strategies.
  std::atomic<bool> interrupt{false};
  SearchProblem problem =
      NewtonBallProblem(std::make_shared<const InterruptingNewton>(150, &interrupt));
  problem.interrupt = &interrupt;
  const SearchResult r = strategy_->Run(problem, {.seed = 1, .max_evaluations = 400});
  EXPECT_EQ(r.termination, SearchTermination::kInterrupted) << r.BriefReport();
  EXPECT_GE(r.evaluations, 100);
  EXPECT_LT(r.evaluations, 400);
  EXPECT_EQ(static_cast<int>(r.best_score_after_evaluation.size()), r.evaluations);
  if (r.found()) {
    EXPECT_TRUE(SameBits(r.best_score_after_evaluation.back(), r.best.evaluation.score));
  }
}

TEST_P(StrategyConformance, ResumesToTheUninterruptedResultOrRefusesToResume) {
  const SearchProblem problem = NewtonBallProblem();
  const RunOptions options{.seed = 2, .max_evaluations = 30};
  const SearchResult first = strategy_->Run(problem, options);
  RunOptions resume = options;
  resume.resume = &first;
  if (!strategy_->CanResume()) {
    try {
      strategy_->Run(problem, resume);
      FAIL() << GetParam() << " accepted a resume it cannot do";
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find("restart it with the same seed"), std::string::npos)
          << e.what();
    }
    // Restarting with the same seed gives the same answer.
    const SearchResult again = strategy_->Run(problem, options);
    ASSERT_EQ(again.found(), first.found());
    if (first.found()) EXPECT_TRUE(SameBits(again.best.forces, first.best.forces));
    return;
  }
  // Resuming a finished run changes nothing.
  const SearchResult resumed = strategy_->Run(problem, resume);
  ASSERT_EQ(resumed.found(), first.found());
  if (first.found()) EXPECT_TRUE(SameBits(resumed.best.forces, first.best.forces));
  EXPECT_EQ(resumed.evaluations, first.evaluations);
}

INSTANTIATE_TEST_SUITE_P(EveryRegisteredStrategy, StrategyConformance,
                         ::testing::ValuesIn(StrategyNames()), testing::ParamName);

TEST(StepChecksInTheSearch, CandidateJustPastASnapThroughIsInvalidWithTheReason) {
  // The nlopt:LN_COBYLA seed 9 answer (−0.165 m): reached only through a snap-through.
  Eigen::VectorXd forces(24);
  forces << 14.187018998507956, 43.3273090041974, 21.78295622452223, 0.13126756621748012, 0.31016238077822966, 22.64864391487792, 43.84132301884233, 1.1200834534601274, 0.04999484332263627, 43.624738342920026, 44.98662913042278, 44.50714647676789, 44.72372461609002, 0.2891845516159571, 3.473710006385125, 0.26243633835432095, 44.5015373510798, 0.5369876999777351, 0.4531942811141337, 0.4266494689681477, 44.48098405194136, 2.623910152837066, 0.9114584344136035, 42.96606339894648;
  SearchProblem problem = NewtonBallProblem();
  problem.force_min = 0.0;
  problem.force_max = 45.0;
  const CandidateEvaluation unchecked = EvaluateCandidate(problem, forces);
  ASSERT_TRUE(unchecked.valid) << unchecked.invalid_reason;
  EXPECT_FALSE(unchecked.step.has_value());
  problem.step_checker = std::make_shared<const StepChecker>(*problem.structure);
  const CandidateEvaluation checked = EvaluateCandidate(problem, forces);
  EXPECT_FALSE(checked.valid);
  ASSERT_TRUE(checked.step.has_value());
  EXPECT_FALSE(checked.step->reachable);
  EXPECT_NE(checked.invalid_reason.find("step: reachability: snap-through at fraction"),
            std::string::npos)
      << checked.invalid_reason;
  EXPECT_EQ(checked.selectable_score(), std::numeric_limits<double>::infinity());
}

TEST(StrategyRegistryConformance, AbsentBackendSaysHowToEnableIt) {
  for (const std::string& name : StrategyNames()) {
    SCOPED_TRACE(name);
    try {
      MakeStrategy(name, {});
    } catch (const std::invalid_argument& e) {
      const std::string what = e.what();
      EXPECT_EQ(what.rfind("strategy '" + name + "' needs ", 0), 0u) << what;
      EXPECT_NE(what.find("; configure with -DTENSEGRITY_WITH_"), std::string::npos) << what;
    }
  }
#ifndef TENSEGRITY_WITH_NLOPT
  EXPECT_THROW(
      {
        try {
          MakeStrategy("nlopt:LD_SLSQP", {});
        } catch (const std::invalid_argument& e) {
          EXPECT_STREQ(e.what(),
                       "strategy 'nlopt:LD_SLSQP' needs NLopt; configure with "
                       "-DTENSEGRITY_WITH_NLOPT=ON");
          throw;
        }
      },
      std::invalid_argument);
#endif
}

TEST(StrategyRegistryConformance, ListsTheGradientAndCmaesStrategies) {
  const std::vector<std::string> names = StrategyNames();
  for (const char* expected : {"evolution", "cmaes", "nlopt:LD_SLSQP", "nlopt:LD_MMA",
                               "nlopt:LD_CCSAQ", "nlopt:LN_COBYLA", "nlopt:LN_BOBYQA"}) {
    EXPECT_NE(std::find(names.begin(), names.end(), expected), names.end()) << expected;
    EXPECT_FALSE(StrategyDescription(expected).empty());
  }
}

TEST(StrategyRegistryConformance, RefusesAnUnknownNloptAlgorithmListingTheSupportedOnes) {
  try {
    MakeStrategy("nlopt:LD_LBFGS", {});
    FAIL() << "an unsupported NLopt algorithm was built";
  } catch (const std::invalid_argument& e) {
    EXPECT_STREQ(e.what(),
                 "strategy 'nlopt:LD_LBFGS': unknown NLopt algorithm 'LD_LBFGS'; supported: "
                 "LD_SLSQP, LD_MMA, LD_CCSAQ, LN_COBYLA, LN_BOBYQA");
  }
}

}  // namespace
}  // namespace tensegrity
