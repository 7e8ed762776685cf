// Run a search strategy from C++ and read its result: the paper's Monte Carlo evolution (a short
// one: 5 generations × 40 samples) on the six-strut ball with Newton's method as the equilibrium
// solver, rods kept 2 × 6.35 mm apart, seed 1 on 2 threads (the same result on any thread count).
//
//   ./run_strategy [strategy]     (default "evolution"; `tensegrity list` names the others)
#include <iostream>
#include <memory>
#include <string>

#include "formfind/structure.h"
#include "optim/newton_solver.h"
#include "search/problem.h"
#include "search/strategy.h"
#include "search/strategy_registry.h"

int main(int argc, char** argv) {
  using namespace tensegrity;
  const std::string name = argc > 1 ? argv[1] : "evolution";

  SearchProblem problem;
  problem.structure = std::make_shared<const Structure>(SixStrutBall());
  problem.solver = std::make_shared<const NewtonSolver>();
  problem.force_min = 0.0;   // N (Table 1)
  problem.force_max = 45.0;  // N (Table 1)

  StrategyConfig config;
  config.evolution = {.generations = 5, .samples = 40};
  const std::unique_ptr<Strategy> strategy = MakeStrategy(name, config);

  RunOptions options;
  options.seed = 1;
  options.threads = 2;
  options.max_evaluations = 200;  // equilibrium solves, the budget every strategy honours
  options.progress = [](const SearchProgress& p) {
    std::cerr << "  generation " << p.generation << ": best " << p.best_score << " m after "
              << p.evaluations << " solves\n";
  };
  const SearchResult result = strategy->Run(problem, options);

  std::cout << result.BriefReport() << "\n";
  if (!result.found()) return 3;
  const CandidateEvaluation& best = result.best;
  std::cout << "best score " << best.evaluation.score << " m: tips over edge "
            << best.evaluation.edge << " of closed face " << best.evaluation.face << "\n";
  std::cout << "rod gap " << best.clearance.gap << " m, residual " << best.equilibrium.residual
            << " N, " << result.evaluations << " solves\n";
  std::cout << "actuation forces [N]:";
  for (int c = 0; c < best.forces.size(); ++c) std::cout << " " << best.forces[c];
  std::cout << "\n";
  return 0;
}
