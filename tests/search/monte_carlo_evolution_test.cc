#include "search/monte_carlo_evolution.h"

#include <cmath>
#include <cstdint>
#include <limits>
#include <algorithm>
#include <memory>
#include <mutex>
#include <stdexcept>
#include <string>
#include <tuple>
#include <vector>

#include <gtest/gtest.h>

#include "search_test_util.h"

namespace tensegrity {
namespace {

using ::tensegrity::testing::BallProblem;
using ::tensegrity::testing::RecordingRelaxation;
using ::tensegrity::testing::SameBits;

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

// Expects Run to throw std::invalid_argument with a message containing `needle`.
void ExpectRunRefused(const MonteCarloEvolution& evolution, const SearchProblem& problem,
                      const std::string& needle) {
  try {
    evolution.Run(problem, {});
    FAIL() << "accepted; expected a refusal mentioning '" << needle << "'";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
  }
}

// Expects the constructor to throw std::invalid_argument with a message containing `needle`.
void ExpectOptionsRefused(const MonteCarloEvolutionOptions& options, const std::string& needle) {
  try {
    MonteCarloEvolution evolution(options);
    FAIL() << "accepted; expected a refusal mentioning '" << needle << "'";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
  }
}

// Every logged number of two runs, bit for bit.
void ExpectIdenticalRuns(const SearchResult& a, const SearchResult& b) {
  ASSERT_TRUE(a.found());
  ASSERT_TRUE(b.found());
  EXPECT_TRUE(SameBits(a.best.forces, b.best.forces));
  EXPECT_TRUE(SameBits(a.best.evaluation.score, b.best.evaluation.score));
  EXPECT_EQ(a.evaluations, b.evaluations);
  EXPECT_EQ(a.failures, b.failures);
  EXPECT_EQ(a.invalid, b.invalid);
  EXPECT_EQ(a.termination, b.termination);
  ASSERT_EQ(a.generations.size(), b.generations.size());
  for (size_t g = 0; g < a.generations.size(); ++g) {
    const GenerationLog& x = a.generations[g];
    const GenerationLog& y = b.generations[g];
    ASSERT_EQ(x.scores.size(), y.scores.size());
    for (size_t s = 0; s < x.scores.size(); ++s) {
      EXPECT_TRUE(SameBits(x.scores[s], y.scores[s])) << "generation " << g + 1 << " sample " << s;
    }
    EXPECT_EQ(x.valid, y.valid);
    EXPECT_TRUE(SameBits(x.min, y.min));
    EXPECT_TRUE(SameBits(x.mean, y.mean));
    EXPECT_TRUE(SameBits(x.center, y.center));
    EXPECT_EQ(x.best_sample, y.best_sample);
    ASSERT_EQ(x.objectives.size(), y.objectives.size());
    for (size_t s = 0; s < x.objectives.size(); ++s) {
      EXPECT_TRUE(SameBits(x.objectives[s], y.objectives[s]))
          << "generation " << g + 1 << " sample " << s;
    }
  }
  ASSERT_EQ(a.best_score_after_evaluation.size(), b.best_score_after_evaluation.size());
  for (size_t i = 0; i < a.best_score_after_evaluation.size(); ++i) {
    EXPECT_TRUE(SameBits(a.best_score_after_evaluation[i], b.best_score_after_evaluation[i]));
  }
}

TEST(MonteCarloEvolutionOptions, DefaultsAreThePapers) {
  const MonteCarloEvolutionOptions options;
  EXPECT_EQ(options.generations, 20);
  EXPECT_EQ(options.samples, 100);
  EXPECT_EQ(options.delta_force, 5.0);
  EXPECT_EQ(options.center, EvolutionCenter::kPreviousGenerationBest);
  std::string why;
  EXPECT_TRUE(options.IsValid(&why)) << why;
  const MonteCarloEvolution evolution({.generations = 3, .samples = 7});
  EXPECT_EQ(evolution.options().generations, 3);
  EXPECT_EQ(evolution.options().samples, 7);
  EXPECT_EQ(evolution.options().delta_force, 5.0);
  EXPECT_EQ(evolution.Name(), "evolution");
}

TEST(MonteCarloEvolutionOptions, RefusesBadValuesWithAClearMessage) {
  std::string why;
  EXPECT_FALSE((MonteCarloEvolutionOptions{.samples = 0}.IsValid(&why)));
  EXPECT_EQ(why, "samples = 0; must be >= 1");
  EXPECT_FALSE((MonteCarloEvolutionOptions{.generations = -2}.IsValid(&why)));
  EXPECT_EQ(why, "generations = -2; must be >= 1");
  EXPECT_FALSE((MonteCarloEvolutionOptions{.delta_force = -1.0}.IsValid(&why)));
  EXPECT_EQ(why, "delta_force = -1 N; must be finite and >= 0");
  EXPECT_FALSE((MonteCarloEvolutionOptions{.delta_force = kNaN}.IsValid(&why)));
  EXPECT_EQ(why, "delta_force = nan N; must be finite and >= 0");
}

TEST(EvolutionCenter, ConvertsToAndFromStrings) {
  for (auto c : {EvolutionCenter::kPreviousGenerationBest, EvolutionCenter::kBestSoFar}) {
    EXPECT_EQ(EvolutionCenterFromString(ToString(c)), c);
  }
  EXPECT_STREQ(ToString(EvolutionCenter::kBestSoFar), "best_so_far");
  try {
    EvolutionCenterFromString("elite");
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("previous_generation_best or best_so_far"),
              std::string::npos);
  }
}

TEST(UnitUniform, MapsSixtyFourBitsExactlyOntoTheHalfOpenUnitInterval) {
  EXPECT_EQ(UnitUniform(0), 0.0);
  EXPECT_EQ(UnitUniform(~std::uint64_t{0}), 1.0 - 0x1.0p-53);
  EXPECT_EQ(UnitUniform(std::uint64_t{1} << 63), 0.5);
  EXPECT_EQ(UnitUniform((std::uint64_t{1} << 11) - 1), 0.0);  // the low 11 bits are dropped
}

TEST(MonteCarloEvolution, RefusesBadOptionsAndProblemsBeforeAnyWork) {
  SearchProblem problem = BallProblem();
  auto recorder = std::make_shared<RecordingRelaxation>();
  problem.solver = recorder;
  ExpectOptionsRefused({.samples = 0}, "strategy 'evolution' options: samples = 0; must be >= 1");
  ExpectOptionsRefused({.delta_force = -5.0}, "delta_force = -5 N");
  SearchProblem swapped = problem;
  swapped.force_min = 45.0;
  swapped.force_max = 0.0;
  ExpectRunRefused(MonteCarloEvolution(), swapped, "force_min = 45 N > force_max = 0 N");
  SearchProblem nan_bound = problem;
  nan_bound.force_max = kNaN;
  ExpectRunRefused(MonteCarloEvolution(), nan_bound, "force_max = nan N; must be finite");
  EXPECT_TRUE(recorder->actuations().empty());
}

TEST(MonteCarloEvolution, GivesBitIdenticalResultsOnOneTwoAndThreeThreads) {
  const SearchProblem problem = BallProblem();
  const MonteCarloEvolution evolution({.generations = 4, .samples = 12});
  const SearchResult one = evolution.Run(problem, {.seed = 3, .threads = 1});
  const SearchResult two = evolution.Run(problem, {.seed = 3, .threads = 2});
  const SearchResult three = evolution.Run(problem, {.seed = 3, .threads = 3});
  EXPECT_EQ(one.evaluations, 48);
  ExpectIdenticalRuns(one, two);
  ExpectIdenticalRuns(one, three);
}

TEST(MonteCarloEvolution, GivesDifferentResultsForADifferentSeed) {
  const SearchProblem problem = BallProblem();
  const MonteCarloEvolution evolution({.generations = 2, .samples = 10});
  const SearchResult a = evolution.Run(problem, {.seed = 3});
  const SearchResult b = evolution.Run(problem, {.seed = 4});
  ASSERT_TRUE(a.found() && b.found());
  EXPECT_FALSE(SameBits(a.best.forces, b.best.forces));
  int same_scores = 0;
  for (int s = 0; s < 10; ++s) {
    same_scores += SameBits(a.generations[0].scores[s], b.generations[0].scores[s]) ? 1 : 0;
  }
  EXPECT_EQ(same_scores, 0);
}

TEST(MonteCarloEvolution, SamplesTheRangeFirstThenTheClippedBoxAroundThePreviousBest) {
  SearchProblem problem = BallProblem();
  auto recorder = std::make_shared<RecordingRelaxation>();
  problem.solver = recorder;
  problem.force_min = 5.0;
  problem.force_max = 40.0;
  const double delta = 8.0;
  const int samples = 15;
  const SearchResult result = MonteCarloEvolution({.generations = 4, .samples = samples,
                                                   .delta_force = delta})
                                  .Run(problem, {.seed = 11, .threads = 1});
  const std::vector<Eigen::VectorXd> solved = recorder->actuations();  // in order on 1 thread
  ASSERT_EQ(solved.size(), 4u * samples);
  ASSERT_EQ(result.generations.size(), 4u);
  EXPECT_EQ(result.generations[0].center.size(), 0);  // generation 1 has no centre

  double largest_offset = 0.0;
  int clipped = 0;
  for (int g = 0; g < 4; ++g) {
    const GenerationLog& log = result.generations[g];
    for (int s = 0; s < samples; ++s) {
      const Eigen::VectorXd& x = solved[g * samples + s];
      EXPECT_GE(x.minCoeff(), 5.0);
      EXPECT_LE(x.maxCoeff(), 40.0);
      if (g == 0) {
        EXPECT_LT(x.maxCoeff(), 40.0);
        continue;
      }
      for (int d = 0; d < 24; ++d) {
        const double offset = std::abs(x[d] - log.center[d]);
        EXPECT_LE(offset, delta * (1 + 1e-15)) << "generation " << g + 1 << " sample " << s;
        largest_offset = std::max(largest_offset, offset);
        clipped += (x[d] == 5.0 || x[d] == 40.0) ? 1 : 0;
      }
    }
    if (g > 0) {
      // The centre is the previous generation's best valid sample.
      const GenerationLog& previous = result.generations[g - 1];
      ASSERT_GE(previous.best_sample, 0);
      EXPECT_EQ(log.center, solved[(g - 1) * samples + previous.best_sample]);
    }
  }
  EXPECT_GT(largest_offset, 0.9 * delta);  // the box is really used
  EXPECT_GT(clipped, 0);                   // and clipped where it leaves the range
}

TEST(MonteCarloEvolution, ActuatesOnlyTheListedCablesAndHoldsTheOthersAtTheFixedForce) {
  SearchProblem problem = BallProblem();
  auto recorder = std::make_shared<RecordingRelaxation>();
  problem.solver = recorder;
  problem.actuated_cables = {0, 1, 2};
  problem.fixed_force = 12.0;
  const SearchResult result =
      MonteCarloEvolution({.generations = 2, .samples = 5}).Run(problem, {.seed = 2});
  EXPECT_EQ(result.best.forces.size(), 3);
  for (const Eigen::VectorXd& x : recorder->actuations()) {
    EXPECT_TRUE((x.tail(21).array() == 12.0).all());
    EXPECT_LE(x.head(3).maxCoeff(), 45.0);
  }
}

TEST(MonteCarloEvolution, CountsNonConvergedSamplesAndNeverSelectsThem) {
  // Random forces need 730-1100 dynamic-relaxation steps on the ball: a cap of 850 fails some.
  DynamicRelaxationOptions dr;
  dr.max_iterations = 850;
  const SearchProblem problem = BallProblem(dr);
  const SearchResult result =
      MonteCarloEvolution({.generations = 3, .samples = 20}).Run(problem, {.seed = 5});
  EXPECT_GT(result.failures, 0);
  EXPECT_LT(result.failures, result.evaluations);
  int failures = 0;
  for (const GenerationLog& log : result.generations) {
    failures += log.failures;
    int nan_scores = 0;
    for (size_t s = 0; s < log.scores.size(); ++s) {
      if (std::isnan(log.scores[s])) {
        ++nan_scores;
        EXPECT_FALSE(log.valid[s]);
      } else if (log.valid[s]) {
        EXPECT_GE(log.scores[s], log.min);
      }
    }
    EXPECT_EQ(nan_scores, log.failures);
    ASSERT_GE(log.best_sample, 0);
    EXPECT_TRUE(log.valid[log.best_sample]);
    EXPECT_EQ(log.scores[log.best_sample], log.min);
  }
  EXPECT_EQ(failures, result.failures);
  ASSERT_TRUE(result.found());
  EXPECT_TRUE(result.best.converged);
  EXPECT_EQ(result.termination, SearchTermination::kCompleted);
}

TEST(MonteCarloEvolution, ReportsNoValidCandidateWhenNothingConverges) {
  DynamicRelaxationOptions dr;
  dr.max_iterations = 10;
  const SearchResult result = MonteCarloEvolution({.generations = 3, .samples = 4})
                                  .Run(BallProblem(dr), {.seed = 1, .threads = 2});
  EXPECT_EQ(result.termination, SearchTermination::kNoValidCandidate);
  EXPECT_FALSE(result.found());
  EXPECT_EQ(result.failures, 12);
  for (const GenerationLog& log : result.generations) {
    EXPECT_EQ(log.failures, 4);
    EXPECT_TRUE(std::isnan(log.min));
    EXPECT_TRUE(std::isnan(log.mean));
    EXPECT_EQ(log.best_sample, -1);
    EXPECT_EQ(log.center.size(), 0);  // no centre yet: the whole range is sampled again
  }
}

TEST(MonteCarloEvolution, HonoursTheBudgetAndStopsOnAPrefixOfTheFullRun) {
  const SearchProblem problem = BallProblem();
  const MonteCarloEvolution evolution({.generations = 5, .samples = 10});
  const SearchResult full = evolution.Run(problem, {.seed = 9});
  const SearchResult cut = evolution.Run(problem, {.seed = 9, .max_evaluations = 25});
  EXPECT_EQ(full.termination, SearchTermination::kCompleted);
  EXPECT_EQ(full.evaluations, 50);
  EXPECT_EQ(cut.termination, SearchTermination::kBudgetExhausted);
  EXPECT_EQ(cut.evaluations, 25);
  ASSERT_EQ(cut.generations.size(), 3u);
  EXPECT_EQ(cut.generations[2].scores.size(), 5u);
  for (int i = 0; i < 25; ++i) {
    EXPECT_TRUE(SameBits(cut.generations[i / 10].scores[i % 10],
                         full.generations[i / 10].scores[i % 10]));
  }
  EXPECT_NE(cut.message.find("stopped by the budget of 25 solves"), std::string::npos)
      << cut.message;
  EXPECT_EQ(evolution.Run(problem, {.seed = 9, .max_evaluations = 50}).termination,
            SearchTermination::kCompleted);
  const SearchResult roomy = evolution.Run(problem, {.seed = 9, .max_evaluations = 500});
  EXPECT_EQ(roomy.termination, SearchTermination::kCompleted);
  EXPECT_EQ(roomy.evaluations, 50);
}

TEST(MonteCarloEvolution, NeverRaisesTheGenerationMinimumWithTheBestSoFarAsCentre) {
  const SearchResult result =
      MonteCarloEvolution({.generations = 6, .samples = 10, .center = EvolutionCenter::kBestSoFar})
          .Run(BallProblem(), {.seed = 4});
  ASSERT_EQ(result.generations.size(), 6u);
  double best = result.generations[0].min;
  for (size_t g = 1; g < result.generations.size(); ++g) {
    const GenerationLog& log = result.generations[g];
    EXPECT_LE(log.min, result.generations[g - 1].min) << "generation " << g + 1;
    EXPECT_EQ(log.scores[0], best) << "the best so far is carried as the first sample";
    best = std::min(best, log.min);
  }
  EXPECT_EQ(result.best.evaluation.score, best);
}

TEST(MonteCarloEvolution, ImprovesOnTheFirstGenerationsMinimumOnTheSixStrutBall) {
  const SearchResult result =
      MonteCarloEvolution({.generations = 5, .samples = 20}).Run(BallProblem(), {.seed = 1});
  ASSERT_EQ(result.termination, SearchTermination::kCompleted);
  ASSERT_EQ(result.generations.size(), 5u);
  const double first = result.generations.front().min;
  EXPECT_LT(result.generations.back().min, first);
  EXPECT_LT(result.best.evaluation.score, first);
  EXPECT_TRUE(result.best.valid);
  EXPECT_GE(result.best.forces.minCoeff(), 0.0);
  EXPECT_LE(result.best.forces.maxCoeff(), 45.0);
  EXPECT_NE(result.message.find("best score"), std::string::npos) << result.message;
}

TEST(MonteCarloEvolution, ReportsProgressAfterEveryGeneration) {
  std::vector<SearchProgress> reports;
  RunOptions options;
  options.progress = [&reports](const SearchProgress& p) { reports.push_back(p); };
  const SearchResult result =
      MonteCarloEvolution({.generations = 3, .samples = 4}).Run(BallProblem(), options);
  ASSERT_EQ(reports.size(), 3u);
  for (int g = 0; g < 3; ++g) {
    EXPECT_EQ(reports[g].generation, g + 1);
    EXPECT_EQ(reports[g].total_generations, 3);
    EXPECT_EQ(reports[g].evaluations, 4 * (g + 1));
    EXPECT_GE(reports[g].elapsed_s, 0.0);
  }
  EXPECT_EQ(reports.back().best_score, result.best.evaluation.score);
}

// Only what a result file keeps: strategy, seed and every generation's scores and validity.
SearchResult AsRecorded(const SearchResult& result) {
  SearchResult recorded;
  recorded.strategy = result.strategy;
  recorded.seed = result.seed;
  for (const GenerationLog& g : result.generations) {
    GenerationLog log;
    log.scores = g.scores;
    log.valid = g.valid;
    log.objectives = g.objectives;
    recorded.generations.push_back(std::move(log));
  }
  return recorded;
}

TEST(MonteCarloEvolutionResume, ContinuingAShorterRunEqualsTheUninterruptedRunBitForBit) {
  const SearchProblem problem = BallProblem();
  for (EvolutionCenter center : {EvolutionCenter::kPreviousGenerationBest,
                                 EvolutionCenter::kBestSoFar}) {
    SCOPED_TRACE(ToString(center));
    const MonteCarloEvolution full({.generations = 6, .samples = 12, .center = center});
    const MonteCarloEvolution part({.generations = 2, .samples = 12, .center = center});
    RunOptions options;
    options.seed = 11;
    const SearchResult reference = full.Run(problem, options);
    const SearchResult first = AsRecorded(part.Run(problem, options));
    RunOptions resume = options;
    resume.resume = &first;
    resume.threads = 2;  // the thread count may change between the runs
    const SearchResult resumed = full.Run(problem, resume);
    ExpectIdenticalRuns(reference, resumed);
    for (size_t g = 0; g < reference.generations.size(); ++g) {
      ASSERT_EQ(resumed.generations[g].forces.size(), reference.generations[g].forces.size());
      for (size_t s = 0; s < reference.generations[g].forces.size(); ++s) {
        EXPECT_TRUE(SameBits(resumed.generations[g].forces[s], reference.generations[g].forces[s]))
            << "generation " << g + 1 << " sample " << s;
      }
    }
    EXPECT_NE(resumed.message.find("resumed after generation 2"), std::string::npos)
        << resumed.message;
  }
}

TEST(MonteCarloEvolutionResume, ABudgetCutRunContinuedWithALargerBudgetEqualsTheLargerRun) {
  const SearchProblem problem = BallProblem();
  for (EvolutionCenter center : {EvolutionCenter::kPreviousGenerationBest,
                                 EvolutionCenter::kBestSoFar}) {
    SCOPED_TRACE(ToString(center));
    const MonteCarloEvolution evolution({.generations = 5, .samples = 10, .center = center});
    const SearchResult reference = evolution.Run(problem, {.seed = 4, .max_evaluations = 47});
    const SearchResult cut = evolution.Run(problem, {.seed = 4, .max_evaluations = 23});
    ASSERT_EQ(cut.termination, SearchTermination::kBudgetExhausted);
    ASSERT_EQ(cut.generations.back().scores.size(), 3u);  // generation 3 cut after 3 samples
    const SearchResult recorded = AsRecorded(cut);
    RunOptions resume{.seed = 4, .max_evaluations = 47};
    resume.resume = &recorded;
    ExpectIdenticalRuns(reference, evolution.Run(problem, resume));
  }
}

TEST(MonteCarloEvolutionResume, ResolvesOnlyTheRecordedBestNotTheReplayedSamples) {
  auto solver = std::make_shared<RecordingRelaxation>();
  SearchProblem problem = BallProblem();
  problem.solver = solver;
  RunOptions options;
  options.seed = 5;
  const SearchResult first =
      AsRecorded(MonteCarloEvolution({.generations = 3, .samples = 10}).Run(problem, options));
  const size_t before = solver->actuations().size();
  options.resume = &first;
  const SearchResult resumed =
      MonteCarloEvolution({.generations = 4, .samples = 10}).Run(problem, options);
  EXPECT_EQ(solver->actuations().size() - before, 1u + 10u);  // the best again + generation 4
  EXPECT_EQ(resumed.evaluations, 40);
}

TEST(MonteCarloEvolutionResume, RefusesAResultMadeWithOtherSettings) {
  const SearchProblem problem = BallProblem();
  RunOptions options;
  options.seed = 5;
  const SearchResult first =
      AsRecorded(MonteCarloEvolution({.generations = 2, .samples = 10}).Run(problem, options));
  auto expect_refused = [&](const MonteCarloEvolution& evolution, RunOptions run,
                            const std::string& needle) {
    run.resume = &first;
    try {
      evolution.Run(problem, run);
      FAIL() << "accepted; expected a refusal mentioning '" << needle << "'";
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
    }
  };
  // Another δF draws other samples: the re-solved best no longer scores as recorded.
  expect_refused(MonteCarloEvolution({.generations = 4, .samples = 10, .delta_force = 2.0}),
                 options, "other settings");
  expect_refused(MonteCarloEvolution({.generations = 4, .samples = 8}), options,
                 "only generations of the same size");
  RunOptions other_seed = options;
  other_seed.seed = 6;
  expect_refused(MonteCarloEvolution({.generations = 4, .samples = 10}), other_seed,
                 "seed 5, this run 6");
}

// The ball under the linearised robust objective (±2 N on every cable).
SearchProblem RobustBallProblem() {
  SearchProblem problem = BallProblem();
  problem.objective_kind = ObjectiveKind::kRobust;
  problem.objective_actuator_error = 2.0;
  return problem;
}

TEST(MonteCarloEvolution, UnderTheRobustObjectiveTheCentreIsTheGenerationsBestByThatObjective) {
  const SearchProblem problem = RobustBallProblem();
  const SearchResult result =
      MonteCarloEvolution({.generations = 3, .samples = 12}).Run(problem, {.seed = 4});
  ASSERT_TRUE(result.found());
  bool nominal_would_differ = false;
  for (size_t g = 0; g < result.generations.size(); ++g) {
    const GenerationLog& log = result.generations[g];
    ASSERT_EQ(log.objectives.size(), log.scores.size());
    int by_objective = -1, by_score = -1;
    for (int s = 0; s < static_cast<int>(log.scores.size()); ++s) {
      if (!log.valid[s]) {
        EXPECT_TRUE(std::isnan(log.objectives[s]));
        continue;
      }
      // The robust value is a worst case: never better than the nominal score.
      EXPECT_GE(log.objectives[s], log.scores[s] - 1e-12) << "generation " << g + 1 << " sample " << s;
      if (by_objective < 0 || log.objectives[s] < log.objectives[by_objective]) by_objective = s;
      if (by_score < 0 || log.scores[s] < log.scores[by_score]) by_score = s;
    }
    EXPECT_EQ(log.best_sample, by_objective) << "generation " << g + 1;
    nominal_would_differ = nominal_would_differ || by_objective != by_score;
    if (g + 1 < result.generations.size()) {
      EXPECT_TRUE(SameBits(result.generations[g + 1].center, log.forces[log.best_sample]));
    }
  }
  // Else this test could not tell the two rules apart.
  EXPECT_TRUE(nominal_would_differ);
  EXPECT_TRUE(SameBits(result.best.selectable_score(), result.best.objective_value));
}

TEST(MonteCarloEvolutionResume, UnderTheRobustObjectiveEqualsTheUninterruptedRunBitForBit) {
  const SearchProblem problem = RobustBallProblem();
  RunOptions options;
  options.seed = 8;
  const MonteCarloEvolution full({.generations = 4, .samples = 12});
  const SearchResult reference = full.Run(problem, options);
  const SearchResult first =
      AsRecorded(MonteCarloEvolution({.generations = 2, .samples = 12}).Run(problem, options));
  RunOptions resume = options;
  resume.resume = &first;
  const SearchResult resumed = full.Run(problem, resume);
  ExpectIdenticalRuns(reference, resumed);
  EXPECT_TRUE(SameBits(reference.best.objective_value, resumed.best.objective_value));
  // A record without the objective values cannot be continued under this objective.
  SearchResult without = first;
  for (GenerationLog& log : without.generations) log.objectives.clear();
  resume.resume = &without;
  try {
    full.Run(problem, resume);
    FAIL() << "accepted a record without objective values";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("0 objective values for 12 samples"), std::string::npos)
        << e.what();
  }
}

TEST(MonteCarloEvolutionResume, TheObserverSeesTheReplayedSamplesAsTheUninterruptedRunSawThem) {
  // What a run offers SearchProblem::candidate_observer (e.g. the CLI's pool of stand-ins for an
  // answer that fails its step check) must not depend on whether it was resumed.
  using Seen = std::vector<std::tuple<std::vector<double>, double, bool>>;
  auto run = [](const SearchResult* resume_from, int generations, Seen* seen) {
    SearchProblem problem = RobustBallProblem();
    auto mutex = std::make_shared<std::mutex>();
    problem.candidate_observer = [seen, mutex](const CandidateEvaluation& c) {
      std::lock_guard<std::mutex> lock(*mutex);
      seen->emplace_back(std::vector<double>(c.forces.data(), c.forces.data() + c.forces.size()),
                         c.selectable_score(), c.valid);
    };
    RunOptions options;
    options.seed = 8;
    options.resume = resume_from;
    return MonteCarloEvolution({.generations = generations, .samples = 12}).Run(problem, options);
  };
  Seen reference, ignored, resumed;
  run(nullptr, 4, &reference);
  const SearchResult first = AsRecorded(run(nullptr, 2, &ignored));
  run(&first, 4, &resumed);
  std::sort(reference.begin(), reference.end());
  std::sort(resumed.begin(), resumed.end());
  // The resumed run also re-solves its recorded best once: the same forces, seen twice.
  resumed.erase(std::unique(resumed.begin(), resumed.end()), resumed.end());
  reference.erase(std::unique(reference.begin(), reference.end()), reference.end());
  EXPECT_EQ(resumed, reference);
  EXPECT_EQ(reference.size(), 48u);
}

}  // namespace
}  // namespace tensegrity
