// Growth study: dynamic relaxation and Newton (line search with dense and sparse linear algebra,
// the sparse trust region, the trust region on the inertia-correcting LDLᵀ, the trust region
// after a DR warm start to 1 N and to 0.1 N, the latter also with the damping floor 1/10 and with
// the first damping at its floor ("_undamped"), the solver's defaults, "newton_default":
// the automatic globalisation and warm start, and those defaults with the corotational
// retraction's second-order term in the trust region's model and the damping floor 1/100,
// "newton_corotational_model", and the same model applied as an operator through preconditioned
// CG instead of assembled, "newton_corotational_cg", and the defaults with the DR warm start
// instead of the block Gauss-Seidel sweeps, "newton_dr_warm_start") on stacked prism towers (formfind/tower.h, 4 struts
// per stage, no actuation) of growing size, 40 to 10,000 members (rods + cables); each solver's
// largest size is set below. Every Newton row uses a fresh sparse workspace per solve
// (keep_symbolic_analysis off); BM_CandidateAnalysisReuse compares that with the kept one.
// Before any timing counts, each case is solved once and checked:
// converged, largest residual nodal force within the solver's tolerance, rods at their lengths
// (relative error < 1e-9); a failure stops the case with an error.
//
// Each benchmark iteration is one equilibrium from the tower's start positions. Counters:
//   members        rods + cables of the tower
//   solver_iterations  solver iterations per equilibrium (DR time steps, Newton steps)
//   us_per_equil   wall time of one equilibrium, µs (mean over the benchmark's iterations)
//   ns_per_iter    us_per_equil / iterations, ns
//   cpu_us_per_equil  CPU time of the solving thread per equilibrium, µs (the wall time less what
//                  other processes took from the core)
//   heap_peak_kb   the most heap bytes live at once during the checking solve, above what was
//                  live before it, kB (every allocation counted: bench/heap_counter.h; exact
//                  and repeatable, unlike the resident set size)
//   allocations    heap allocations made by that solve
//   warm_start_steps  newton_warm_start_*, newton_default and newton_dr_warm_start only: the DR
//                  steps (block Gauss-Seidel sweeps for newton_default) of its warm start,
//                  from the solver's message (not in solver_iterations, which counts Newton steps)
// After the run, growth exponents (least-squares slopes of log y against log members) are printed
// for each solver: ns_per_iter, us_per_equil and heap_peak_kb (1: linear in the structure's size).
//
// Usage: growth_benchmark [--benchmark_filter=...] [--benchmark_min_time=...] ...
#include <benchmark/benchmark.h>

#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <ctime>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "formfind/dynamic_relaxation.h"
#include "formfind/statics.h"
#include "formfind/tower.h"
#include "optim/newton_solver.h"
#include "heap_counter.h"

namespace tensegrity {
namespace {

constexpr int kStruts = 4;
// newton_warm_start_R: DR (stiffness masses, back-step) to the residual R N, then the trust
// region.
double WarmStartResidual(const std::string& name) {
  return std::stod(name.substr(std::string("newton_warm_start_").size()));
}

// CPU time of the calling thread, s: on a shared, loaded machine the wall time per equilibrium
// includes the time other processes held the core.
double ThreadCpuSeconds() {
  timespec t{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t);
  return static_cast<double>(t.tv_sec) + 1e-9 * static_cast<double>(t.tv_nsec);
}

// (quantity, solver name) -> (members -> value), filled by the cases for the final fits.
std::map<std::pair<std::string, std::string>, std::map<int, double>>& Samples() {
  static std::map<std::pair<std::string, std::string>, std::map<int, double>> samples;
  return samples;
}

std::unique_ptr<EquilibriumSolver> MakeSolver(const std::string& name, double* tolerance) {
  if (name == "dr") {
    // Δt = 0.01 s: stable for these 1,000 N/m cables with 1 kg nodes (Table 1's 0.001 s is ten
    // times slower on the same path).
    DynamicRelaxationOptions options{.time_step = 0.01, .residual_tolerance = 1e-4};
    *tolerance = options.residual_tolerance;
    return std::make_unique<DynamicRelaxation>(options);
  }
  if (name == "newton_corotational_model") {
    // The defaults with the corotational retraction's second-order term in the trust region's
    // model and the damping floor 1/100.
    NewtonSolverOptions options{.max_iterations = 2000,
                                .trust_region_damping_floor = 0.01,
                                .trust_region_corotational_model = true,
                                .compute_stability = false,
                                .keep_symbolic_analysis = false};
    *tolerance = options.residual_tolerance;
    return std::make_unique<NewtonSolver>(options);
  }
  if (name == "newton_corotational_cg") {
    // The defaults with the same corotational model applied as an operator: up to 4 CG
    // iterations per step preconditioned by the factor of H + λI (trust_region_cg_iterations),
    // and the damping floor 1/10.
    NewtonSolverOptions options{.max_iterations = 2000,
                                .trust_region_damping_floor = 0.1,
                                .trust_region_cg_iterations = 4,
                                .compute_stability = false,
                                .keep_symbolic_analysis = false};
    *tolerance = options.residual_tolerance;
    return std::make_unique<NewtonSolver>(options);
  }
  if (name == "newton_dr_warm_start") {
    // The defaults with the DR warm start (warm_start_method; the default before session 9)
    // instead of the block Gauss-Seidel sweeps, to 0.03 N.
    NewtonSolverOptions options{.max_iterations = 2000,
                                .warm_start_method = NewtonWarmStartMethod::kDynamicRelaxation,
                                .compute_stability = false,
                                .keep_symbolic_analysis = false};
    *tolerance = options.residual_tolerance;
    return std::make_unique<NewtonSolver>(options);
  }
  if (name == "newton_default") {
    // The solver's defaults (automatic globalisation and warm start), stability not classified,
    // a fresh workspace per solve.
    NewtonSolverOptions options{
        .max_iterations = 2000, .compute_stability = false, .keep_symbolic_analysis = false};
    *tolerance = options.residual_tolerance;
    return std::make_unique<NewtonSolver>(options);
  }
  // A fresh workspace per solve (keep_symbolic_analysis off): each row is one equilibrium from
  // scratch, as before that option (BM_CandidateAnalysisReuse measures the reuse).
  NewtonSolverOptions options{.linear_solver = name == "newton_dense" ? LinearSolverType::kDense
                                                                       : LinearSolverType::kSparse,
                              .warm_start = NewtonWarmStart::kOff,
                              .compute_stability = false,
                              .keep_symbolic_analysis = false};
  const bool warm = name.rfind("newton_warm_start", 0) == 0;
  if (name == "newton_trust_region" || warm) {
    options.globalization = NewtonGlobalization::kTrustRegion;
  } else if (name == "newton_inertia_corrected") {
    options.globalization = NewtonGlobalization::kInertiaCorrected;
  } else {
    options.globalization = NewtonGlobalization::kLineSearch;
  }
  if (warm) {
    // DR warm starts, as measured before the block Gauss-Seidel sweeps became the default.
    options.warm_start = NewtonWarmStart::kOn;
    options.warm_start_method = NewtonWarmStartMethod::kDynamicRelaxation;
    options.warm_start_residual = WarmStartResidual(name);
  }
  // "…_floor": the damping may fall tenfold after a very good step (instead of threefold).
  if (name.size() > 6 && name.substr(name.size() - 6) == "_floor") {
    options.trust_region_damping_floor = 0.1;
  }
  // The first damping after a warm start: the former default 1e-3 (trust_region_initial_damping),
  // except "…_undamped": the default trust_region_warm_start_damping (1e-12).
  if (!(name.size() > 9 && name.substr(name.size() - 9) == "_undamped")) {
    options.trust_region_warm_start_damping = options.trust_region_initial_damping;
  }
  // Large towers take more steps from the start positions than the default cap of 100: the line
  // search's steps are shortened to max_step (62 at 232 members).
  options.max_iterations = 2000;
  *tolerance = options.residual_tolerance;
  return std::make_unique<NewtonSolver>(options);
}

void BM_Tower(benchmark::State& state, const std::string& solver_name) {
  const int stages = static_cast<int>(state.range(0));
  const Structure tower = PrismTower({.num_stages = stages, .num_struts = kStruts});
  const int members = tower.num_rods() + tower.num_cables();
  const Eigen::VectorXd actuation = Eigen::VectorXd::Zero(tower.num_cables());
  double tolerance = 0;
  const std::unique_ptr<EquilibriumSolver> solver = MakeSolver(solver_name, &tolerance);

  bench::HeapScope heap;
  const EquilibriumResult check = solver->Solve(tower, actuation);
  const double heap_peak_kb = static_cast<double>(heap.peak_bytes()) / 1024.0;
  const double allocations = static_cast<double>(heap.allocations());
  const double residual = MaxResidualForce(tower, check.positions, actuation);
  const double rod_error = MaxRodLengthError(tower, check.positions);
  if (!check.converged() || !(residual <= tolerance) || !(rod_error < 1e-9)) {
    state.SkipWithError(("not an equilibrium: " + check.BriefReport()).c_str());
    return;
  }

  double seconds = 0, cpu_seconds = 0;
  long solves = 0, iterations = 0;
  for (auto _ : state) {
    const auto start = std::chrono::steady_clock::now();
    const double cpu_start = ThreadCpuSeconds();
    const EquilibriumResult r = solver->Solve(tower, actuation);
    cpu_seconds += ThreadCpuSeconds() - cpu_start;
    seconds += std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    iterations += r.iterations;
    ++solves;
    benchmark::DoNotOptimize(r.positions.data());
  }
  const double us_per_equil = 1e6 * seconds / solves;
  const double cpu_us_per_equil = 1e6 * cpu_seconds / solves;
  const double iters = static_cast<double>(iterations) / solves;
  const double ns_per_iter = 1e3 * us_per_equil / iters;
  state.counters["members"] = members;
  state.counters["solver_iterations"] = iters;
  state.counters["us_per_equil"] = us_per_equil;
  state.counters["ns_per_iter"] = ns_per_iter;
  state.counters["cpu_us_per_equil"] = cpu_us_per_equil;
  state.counters["heap_peak_kb"] = heap_peak_kb;
  state.counters["allocations"] = allocations;
  if (solver_name.rfind("newton_warm_start", 0) == 0 || solver_name == "newton_default" ||
      solver_name == "newton_dr_warm_start" ||
      solver_name == "newton_corotational_model" || solver_name == "newton_corotational_cg") {
    // The warm start's DR steps, as the solver's message reports them.
    const std::size_t at = check.message.find(" after ");
    state.counters["warm_start_steps"] =
        at == std::string::npos ? std::nan("") : std::stod(check.message.substr(at + 7));
  }
  Samples()[{"ns_per_iter", solver_name}][members] = ns_per_iter;
  Samples()[{"us_per_equil", solver_name}][members] = us_per_equil;
  Samples()[{"heap_peak_kb", solver_name}][members] = heap_peak_kb;
  Samples()[{"cpu_us_per_equil", solver_name}][members] = cpu_us_per_equil;
}

// Stages 2..417: 40, 112, 232, 496, 1,000, 2,008, 4,000, 10,000 members (24 k − 8).
void AllSizes(benchmark::internal::Benchmark* b) {
  for (int k : {2, 5, 10, 21, 42, 84, 167, 417}) b->Arg(k);
  b->Unit(benchmark::kMillisecond);
}
// DR stops at 4,000 members: its iterations grow with the tower's height (waves cross it), and
// at 10,000 one equilibrium would dominate the run.
void DrSizes(benchmark::internal::Benchmark* b) {
  for (int k : {2, 5, 10, 21, 42, 84, 167}) b->Arg(k);
  b->Unit(benchmark::kMillisecond);
}
// The line-search Newton stops at 1,000 members: its steps grow about linearly with the height
// (438 at 1,000), so 10,000 would take minutes per equilibrium.
void Sizes(benchmark::internal::Benchmark* b) {
  for (int k : {2, 5, 10, 21, 42}) b->Arg(k);
  b->Unit(benchmark::kMillisecond);
}
// Dense Newton stops at 496 members: at 1,000 (834 tangent coordinates, ~400 steps) one
// equilibrium takes about a minute on this machine, too long for a modest case.
void DenseSizes(benchmark::internal::Benchmark* b) {
  for (int k : {2, 5, 10, 21}) b->Arg(k);
  b->Unit(benchmark::kMillisecond);
}

BENCHMARK_CAPTURE(BM_Tower, dr, std::string("dr"))->Apply(DrSizes);
BENCHMARK_CAPTURE(BM_Tower, newton_dense, std::string("newton_dense"))->Apply(DenseSizes);
BENCHMARK_CAPTURE(BM_Tower, newton_sparse, std::string("newton_sparse"))->Apply(Sizes);
BENCHMARK_CAPTURE(BM_Tower, newton_trust_region, std::string("newton_trust_region"))
    ->Apply(AllSizes);
BENCHMARK_CAPTURE(BM_Tower, newton_inertia_corrected, std::string("newton_inertia_corrected"))
    ->Apply(Sizes);
BENCHMARK_CAPTURE(BM_Tower, newton_default, std::string("newton_default"))->Apply(AllSizes);
BENCHMARK_CAPTURE(BM_Tower, newton_dr_warm_start, std::string("newton_dr_warm_start"))
    ->Apply(AllSizes);
BENCHMARK_CAPTURE(BM_Tower, newton_corotational_model, std::string("newton_corotational_model"))
    ->Apply(AllSizes);
BENCHMARK_CAPTURE(BM_Tower, newton_corotational_cg, std::string("newton_corotational_cg"))
    ->Apply(AllSizes);
BENCHMARK_CAPTURE(BM_Tower, newton_warm_start_1, std::string("newton_warm_start_1"))
    ->Apply(AllSizes);
BENCHMARK_CAPTURE(BM_Tower, newton_warm_start_0.1, std::string("newton_warm_start_0.1"))
    ->Apply(AllSizes);
BENCHMARK_CAPTURE(BM_Tower, newton_warm_start_0.1_floor, std::string("newton_warm_start_0.1_floor"))
    ->Apply(AllSizes);
BENCHMARK_CAPTURE(BM_Tower, newton_warm_start_0.1_undamped,
                  std::string("newton_warm_start_0.1_undamped"))
    ->Apply(AllSizes);

// The candidates of a search on one structure: the tower solved for kCandidates actuations
// (uniform in [0, 2] N per cable, fixed seed) by the default Newton solver, once with the
// symbolic analysis kept in the thread's workspace between solves (keep_symbolic_analysis, the
// default) and once with a fresh workspace per solve, alternating in every benchmark iteration
// so that both see the same load. Every solve is checked (converged, the two settings give the
// same positions bit for bit). Counters: cpu_us_kept / cpu_us_fresh (CPU time per equilibrium,
// µs) and kept_over_fresh (their ratio, < 1: the reuse saves time).
constexpr int kCandidates = 8;

void BM_CandidateAnalysisReuse(benchmark::State& state) {
  const Structure tower =
      PrismTower({.num_stages = static_cast<int>(state.range(0)), .num_struts = kStruts});
  std::vector<Eigen::VectorXd> actuations;
  std::uint64_t seed = 12345;
  for (int i = 0; i < kCandidates; ++i) {
    Eigen::VectorXd a(tower.num_cables());
    for (int c = 0; c < a.size(); ++c) {
      seed = seed * 6364136223846793005ULL + 1442695040888963407ULL;
      a[c] = 2.0 * static_cast<double>(seed >> 11) * 0x1.0p-53;
    }
    actuations.push_back(a);
  }
  const NewtonSolver kept({.max_iterations = 2000, .compute_stability = false});
  const NewtonSolver fresh(
      {.max_iterations = 2000, .compute_stability = false, .keep_symbolic_analysis = false});
  for (const Eigen::VectorXd& a : actuations) {
    const EquilibriumResult x = kept.Solve(tower, a);
    const EquilibriumResult y = fresh.Solve(tower, a);
    if (!x.converged() || !y.converged() || x.positions != y.positions) {
      state.SkipWithError(("kept and fresh analyses differ or fail: " + x.BriefReport() + " / " +
                           y.BriefReport()).c_str());
      return;
    }
  }
  double cpu_kept = 0, cpu_fresh = 0;
  long solves = 0;
  for (auto _ : state) {
    for (const Eigen::VectorXd& a : actuations) {
      double t = ThreadCpuSeconds();
      benchmark::DoNotOptimize(kept.Solve(tower, a).positions.data());
      cpu_kept += ThreadCpuSeconds() - t;
      t = ThreadCpuSeconds();
      benchmark::DoNotOptimize(fresh.Solve(tower, a).positions.data());
      cpu_fresh += ThreadCpuSeconds() - t;
      ++solves;
    }
  }
  state.counters["members"] = tower.num_rods() + tower.num_cables();
  state.counters["cpu_us_kept"] = 1e6 * cpu_kept / solves;
  state.counters["cpu_us_fresh"] = 1e6 * cpu_fresh / solves;
  state.counters["kept_over_fresh"] = cpu_kept / cpu_fresh;
}
BENCHMARK(BM_CandidateAnalysisReuse)->Arg(10)->Arg(42)->Arg(167)->Unit(benchmark::kMillisecond);

// Least-squares slope of log(y) against log(x).
double LogLogSlope(const std::map<int, double>& points) {
  double sx = 0, sy = 0, sxx = 0, sxy = 0;
  const double n = static_cast<double>(points.size());
  for (const auto& [x, y] : points) {
    const double lx = std::log(x), ly = std::log(y);
    sx += lx; sy += ly; sxx += lx * lx; sxy += lx * ly;
  }
  return (n * sxy - sx * sy) / (n * sxx - sx * sx);
}

}  // namespace
}  // namespace tensegrity

int main(int argc, char** argv) {
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  for (const auto& [key, points] : tensegrity::Samples()) {
    if (points.size() < 2) continue;
    std::fprintf(stderr,
                 "growth exponent (%s ~ members^p) %s: p = %.2f over %zu sizes (%d..%d members)\n",
                 key.first.c_str(), key.second.c_str(), tensegrity::LogLogSlope(points),
                 points.size(), points.begin()->first, points.rbegin()->first);
  }
  return 0;
}
