// Write your own search strategy against the Strategy interface, register it, and run it through
// the registry like a built-in one. The strategy here is plain random search: rounds of uniform
// samples in the force box, each round solved in parallel (EvaluateCandidates keeps the order, so
// the result is the same on any thread count), every candidate recorded (RecordCandidate keeps
// the best valid one and the counts), one log per round, progress reported after each.
//
//   ./custom_strategy
#include <algorithm>
#include <chrono>
#include <iostream>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include "formfind/dynamic_relaxation.h"
#include "formfind/structure.h"
#include "search/monte_carlo_evolution.h"  // UnitUniform: the same uniform draws on every platform
#include "search/problem.h"
#include "search/strategy.h"
#include "search/strategy_registry.h"

namespace {

using namespace tensegrity;

struct RandomSearchOptions {
  int samples_per_round = 50;  // candidates solved together, >= 1
  bool IsValid(std::string* why) const {
    if (samples_per_round >= 1) return true;
    if (why) *why = "samples_per_round = " + std::to_string(samples_per_round) + "; must be >= 1";
    return false;
  }
};

class RandomSearch : public Strategy {
 public:
  explicit RandomSearch(RandomSearchOptions options = {}) : options_(options) {
    std::string why;
    if (!options_.IsValid(&why)) throw std::invalid_argument("strategy 'random' options: " + why);
  }
  std::string Name() const override { return "random"; }
  bool IsValid(std::string* why) const override { return options_.IsValid(why); }

 protected:
  void DoRun(const SearchProblem& problem, const RunOptions& options,
             SearchResult* result) const override {
    const auto start = std::chrono::steady_clock::now();
    const int budget = options.max_evaluations > 0 ? options.max_evaluations : 500;
    std::mt19937_64 rng(options.seed);
    int round = 0;
    while (result->evaluations < budget) {
      const int count = std::min(options_.samples_per_round, budget - result->evaluations);
      std::vector<Eigen::VectorXd> decisions(count, Eigen::VectorXd(problem.dimension()));
      for (Eigen::VectorXd& d : decisions) {  // drawn on this thread, in a fixed order
        for (int i = 0; i < d.size(); ++i) {
          d[i] = problem.force_min + (problem.force_max - problem.force_min) * UnitUniform(rng());
        }
      }
      GenerationLog log;
      for (CandidateEvaluation& candidate : EvaluateCandidates(problem, decisions, options.threads)) {
        log.scores.push_back(candidate.evaluation.score);
        log.valid.push_back(candidate.valid);
        log.forces.push_back(candidate.forces);
        RecordCandidate(std::move(candidate), result);
      }
      SummarizeLog(&log);
      result->generations.push_back(std::move(log));
      ReportProgress(options, *result, start, ++round, 0);
    }
    result->termination = SearchTermination::kBudgetExhausted;
  }

 private:
  RandomSearchOptions options_;
};

}  // namespace

int main() {
  // Register once, before use; from now on MakeStrategy("random") builds it.
  RegisterStrategy("random", "uniform random search in the force box (examples/custom_strategy.cc)",
                   [](const StrategyConfig&) { return std::make_unique<RandomSearch>(); });

  SearchProblem problem;
  problem.structure = std::make_shared<const Structure>(SixStrutBall());
  problem.solver = std::make_shared<const DynamicRelaxation>(
      DynamicRelaxationOptions{.time_step = 0.001, .nodal_mass = 1.0});

  RunOptions options;
  options.seed = 7;
  options.threads = 2;
  options.max_evaluations = 150;
  const SearchResult result = MakeStrategy("random")->Run(problem, options);
  std::cout << result.BriefReport() << "\n";

  // The same seed on one thread gives the same answer, bit for bit.
  options.threads = 1;
  const SearchResult again = MakeStrategy("random")->Run(problem, options);
  const bool same = result.found() && again.found() &&
                    result.best.evaluation.score == again.best.evaluation.score &&
                    result.evaluations == again.evaluations;
  std::cout << (same ? "same result on 1 and 2 threads" : "results DIFFER between thread counts")
            << "\n";
  return same ? 0 : 1;
}
