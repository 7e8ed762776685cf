// Locomotion timings (src/locomotion): A* planning for 3 m and 10 m goals and the step library's
// build, beside a baseline measured in the same run (one zero-actuation Newton solve and the face
// graph + symmetry group derivation), so ratios compare across machines.
//
//   locomotion_benchmark                       # all
//   locomotion_benchmark --benchmark_filter=Plan
#include <memory>

#include <benchmark/benchmark.h>

#include "locomotion/face_graph.h"
#include "locomotion/planner.h"
#include "locomotion/step_library.h"
#include "locomotion/symmetry.h"
#include "optim/equilibrium_solvers.h"

namespace {

using namespace tensegrity;
using namespace tensegrity::locomotion;

struct Setup {
  Structure ball = SixStrutBall();
  std::shared_ptr<const EquilibriumSolver> solver = MakeEquilibriumSolver("newton");
  FaceGraph graph = BuildFaceGraph(ball, ZeroActuationShape(ball, *solver));
  SymmetryGroup group = ComputeSymmetryGroup(ball, graph);
  std::vector<TransitionClass> classes = TransitionClasses(graph, group);
};
const Setup& S() {
  static const Setup s;
  return s;
}

// Baseline: one equilibrium solve (zero actuation, Newton).
void BM_BaselineZeroActuationSolve(benchmark::State& state) {
  for (auto _ : state) benchmark::DoNotOptimize(ZeroActuationShape(S().ball, *S().solver));
}
BENCHMARK(BM_BaselineZeroActuationSolve)->Unit(benchmark::kMillisecond);

void BM_FaceGraphAndSymmetry(benchmark::State& state) {
  for (auto _ : state) {
    const FaceGraph g = BuildFaceGraph(S().ball, S().graph.shape);
    benchmark::DoNotOptimize(TransitionClasses(g, ComputeSymmetryGroup(S().ball, g)));
  }
}
BENCHMARK(BM_FaceGraphAndSymmetry)->Unit(benchmark::kMillisecond);

// Planning to a goal `range(0)` m straight ahead (+x) or, with range(1) = 1, at 45 degrees.
void BM_Plan(benchmark::State& state) {
  const double distance = static_cast<double>(state.range(0));
  const double direction = state.range(1) ? M_PI / 4 : 0.0;
  PlanOptions options{.goal = GoalFromDirection(Eigen::Vector2d::Zero(), direction, distance)};
  Plan plan;
  for (auto _ : state) {
    plan = PlanSteps(S().graph, options);
    benchmark::DoNotOptimize(plan);
  }
  state.counters["steps"] = static_cast<double>(plan.steps.size());
  state.counters["expansions"] = plan.expansions;
  state.counters["reached"] = plan.termination == PlanTermination::kReached;
}
BENCHMARK(BM_Plan)->Args({3, 0})->Args({10, 0})->Args({3, 1})->Args({10, 1})
    ->Unit(benchmark::kMillisecond);

// The step library with the CLI's strategies and `range(0)` solves per strategy and class.
void BM_StepLibraryBuild(benchmark::State& state) {
  StepLibraryOptions options;
#ifdef TENSEGRITY_WITH_NLOPT
  options.strategies = {"evolution", "cmaes", "nlopt:LN_COBYLA"};
#endif
  options.max_evaluations = static_cast<int>(state.range(0));
  StepLibrary library;
  for (auto _ : state) {
    library = BuildStepLibrary(S().ball, S().solver, "newton", "six-strut", S().graph, S().classes,
                               options);
  }
  for (const StepEntry& s : library.steps) {
    state.counters["score_class" + std::to_string(s.transition_class)] = s.score;
  }
}
BENCHMARK(BM_StepLibraryBuild)->Arg(50)->Arg(2000)->Unit(benchmark::kMillisecond)->Iterations(1);

}  // namespace

BENCHMARK_MAIN();
