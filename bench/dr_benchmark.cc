// Dynamic relaxation (formfind/dynamic_relaxation.h) on the six-strut ball from the regular
// icosahedron, Table 1's parameters, under a fixed set of random actuation forces uniform in
// [0, 45]^24 (the paper's first generation). Before any timing counts, every answer is solved once
// and checked: converged, residual below the tolerance, rods at their length (0.14 %, the
// paper's figure, for its rod force; rounding level for the projection); a failure stops the
// benchmark with an error.
//
// Each benchmark iteration is one equilibrium (the force vectors taken in turn). Counters:
//   median_us      median wall time of one equilibrium (one Solve() call), µs; a median, so
//                  robust to the preemptions of a shared machine (the Time column is a mean)
//   iterations     mean DR iterations per equilibrium; iterations_median likewise the median
//   ns_per_iter    median over the equilibria of wall time / iterations, ns
//   iterations_p95 95th percentile of the DR iterations per equilibrium
//   peaks          mean kinetic-energy peaks per equilibrium
//   vs_baseline    median_us / that of the baseline: Table 1's Δt = 0.001 s and m = 1 kg with
//                  uniform masses (projection, no back-step) at the same force tolerance,
//                  measured in the same process
//   iterations_vs_baseline  iterations_median / the baseline's: the iterations to reach the same
//                  residual (every run stops at the first configuration below the tolerance)
//
// The fictitious-mass schemes (DynamicRelaxationOptions::mass_scheme): BM_StiffnessMasses
// (Barnes' masses from the stiffness, with his back-step, λ = 1.3, the recommended setting),
// BM_AdaptiveTimeStep (one time step for all nodes from the same stability bound), each also
// without back-step (λ = 2, the better value there) and over λ (argument = 10 λ).
//
// Usage: dr_benchmark [--benchmark_filter=...] [--benchmark_repetitions=N] ...
#include <benchmark/benchmark.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <map>
#include <mutex>
#include <random>
#include <string>
#include <vector>

#include "formfind/dynamic_relaxation.h"
#include "formfind/statics.h"
#include "formfind/structure.h"
#include "bench_util.h"

namespace tensegrity {
namespace {

using bench::Median;
using bench::NearestRankPercentile;

constexpr int kNumForceVectors = 64;

const Structure& Ball() {
  static const Structure ball = SixStrutBall();
  return ball;
}

const std::vector<Eigen::VectorXd>& Forces() {
  static const std::vector<Eigen::VectorXd> forces = [] {
    std::mt19937 rng(20190101);
    std::uniform_real_distribution<double> uniform(0.0, 45.0);
    std::vector<Eigen::VectorXd> all;
    for (int k = 0; k < kNumForceVectors; ++k) {
      Eigen::VectorXd f(Ball().num_cables());
      for (int c = 0; c < f.size(); ++c) f[c] = uniform(rng);
      all.push_back(f);
    }
    return all;
  }();
  return forces;
}

// Empty when every force vector converges to a valid equilibrium; else what went wrong.
std::string Check(const DynamicRelaxation& dr) {
  const double rod_limit = dr.options().rod_constraint == RodConstraint::kPaper ? 0.0014 : 1e-14;
  for (int k = 0; k < kNumForceVectors; ++k) {
    const EquilibriumResult r = dr.Solve(Ball(), Forces()[k]);
    const double residual = MaxResidualForce(Ball(), r.positions, Forces()[k]);
    if (!r.converged() || !(residual < dr.options().residual_tolerance) ||
        !(r.max_rod_length_error_during_run < rod_limit)) {
      return "force vector " + std::to_string(k) + ": " + r.BriefReport();
    }
  }
  return "";
}

// Solves one equilibrium; returns the wall time of the Solve() call, s.
double TimedSolve(const DynamicRelaxation& dr, const Eigen::VectorXd& forces,
                  EquilibriumResult* result) {
  const auto start = std::chrono::steady_clock::now();
  *result = dr.Solve(Ball(), forces);
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

struct Baseline {
  double median_us = 0;
  double median_iterations = 0;
};

// The baseline (Table 1's Δt and m, uniform masses) at a force tolerance: median wall time (µs)
// of one equilibrium over three passes of the forces, and median iterations.
const Baseline& BaselineAt(double residual_tolerance) {
  static std::map<double, Baseline> cache;
  static std::mutex mutex;
  std::lock_guard<std::mutex> lock(mutex);
  auto [it, inserted] = cache.try_emplace(residual_tolerance);
  if (inserted) {
    const DynamicRelaxation dr({.residual_tolerance = residual_tolerance});
    std::vector<double> times, iterations;
    EquilibriumResult r;
    for (int pass = 0; pass < 3; ++pass) {
      for (const Eigen::VectorXd& f : Forces()) {
        times.push_back(TimedSolve(dr, f, &r));
        if (pass == 0) iterations.push_back(r.iterations);
      }
    }
    it->second = {1e6 * Median(times), Median(iterations)};
  }
  return it->second;
}

void RunDynamicRelaxation(benchmark::State& state, const DynamicRelaxationOptions& options) {
  const DynamicRelaxation dr(options);
  if (const std::string failure = Check(dr); !failure.empty()) {
    state.SkipWithError(failure.c_str());
    return;
  }
  const Baseline& baseline = BaselineAt(options.residual_tolerance);
  std::vector<double> times, iterations, per_iteration;
  double peaks = 0;
  int k = 0;
  EquilibriumResult r;
  for (auto _ : state) {
    const double seconds = TimedSolve(dr, Forces()[k], &r);
    benchmark::DoNotOptimize(r.positions.data());
    times.push_back(seconds);
    iterations.push_back(r.iterations);
    per_iteration.push_back(seconds / std::max(r.iterations, 1));
    peaks += r.energy_peaks;
    k = (k + 1) % kNumForceVectors;
  }
  const double solves = static_cast<double>(times.size());
  double total_iterations = 0;
  for (double i : iterations) total_iterations += i;
  state.counters["median_us"] = 1e6 * Median(times);
  state.counters["iterations"] = total_iterations / solves;
  state.counters["iterations_median"] = Median(iterations);
  state.counters["iterations_p95"] = NearestRankPercentile(iterations, 0.95);
  state.counters["ns_per_iter"] = 1e9 * Median(per_iteration);
  state.counters["peaks"] = peaks / solves;
  state.counters["vs_baseline"] = 1e6 * Median(times) / baseline.median_us;
  state.counters["iterations_vs_baseline"] = Median(iterations) / baseline.median_iterations;
}

void BM_Projection(benchmark::State& state) { RunDynamicRelaxation(state, {}); }
void BM_ProjectionBackStep(benchmark::State& state) {
  RunDynamicRelaxation(state, {.back_step = true});
}
void BM_PaperRodForce(benchmark::State& state) {
  RunDynamicRelaxation(state, {.rod_constraint = RodConstraint::kPaper});
}
void BM_PaperRodForceBackStep(benchmark::State& state) {
  RunDynamicRelaxation(state, {.back_step = true, .rod_constraint = RodConstraint::kPaper});
}
// The force tolerance's cost: argument = −log10(tolerance in N).
void BM_ProjectionTolerance(benchmark::State& state) {
  RunDynamicRelaxation(
      state, {.residual_tolerance = std::pow(10.0, -static_cast<double>(state.range(0)))});
}
// Only Δt²/m shapes the path: a larger time step than Table 1's (argument = Δt in ms), picked by
// hand (20 ms is near the best for this structure; 30 ms already needs ~7× more iterations).
void BM_ProjectionTimeStep(benchmark::State& state) {
  RunDynamicRelaxation(state, {.time_step = 1e-3 * static_cast<double>(state.range(0))});
}

// Barnes' fictitious masses from the stiffness, with his back-step (the recommended setting).
void BM_StiffnessMasses(benchmark::State& state) {
  RunDynamicRelaxation(state, {.back_step = true, .mass_scheme = MassScheme::kStiffness});
}
void BM_StiffnessMassesNoBackStep(benchmark::State& state) {
  RunDynamicRelaxation(state, {.mass_scheme = MassScheme::kStiffness, .mass_safety_factor = 2.0});
}
// One adaptive time step for all nodes from the same bound.
void BM_AdaptiveTimeStep(benchmark::State& state) {
  RunDynamicRelaxation(state, {.back_step = true, .mass_scheme = MassScheme::kAdaptiveTimeStep});
}
void BM_AdaptiveTimeStepNoBackStep(benchmark::State& state) {
  RunDynamicRelaxation(
      state, {.mass_scheme = MassScheme::kAdaptiveTimeStep, .mass_safety_factor = 2.0});
}
// The safety factor λ (argument = 10 λ), with back-step.
void BM_StiffnessMassesSafety(benchmark::State& state) {
  RunDynamicRelaxation(state, {.back_step = true,
                               .mass_scheme = MassScheme::kStiffness,
                               .mass_safety_factor = 0.1 * static_cast<double>(state.range(0))});
}
// The force tolerance's cost (argument = −log10(tolerance in N)); vs_baseline and
// iterations_vs_baseline compare with the baseline at the same tolerance.
void BM_StiffnessMassesTolerance(benchmark::State& state) {
  RunDynamicRelaxation(state,
                       {.residual_tolerance = std::pow(10.0, -static_cast<double>(state.range(0))),
                        .back_step = true,
                        .mass_scheme = MassScheme::kStiffness});
}

BENCHMARK(BM_Projection)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_ProjectionBackStep)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_PaperRodForce)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_PaperRodForceBackStep)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_ProjectionTolerance)->Arg(3)->Arg(4)->Arg(6)->Arg(8)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_ProjectionTimeStep)->Arg(1)->Arg(5)->Arg(10)->Arg(20)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_StiffnessMasses)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_StiffnessMassesNoBackStep)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_AdaptiveTimeStep)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_AdaptiveTimeStepNoBackStep)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_StiffnessMassesSafety)->Arg(10)->Arg(12)->Arg(13)->Arg(15)->Arg(20)
    ->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_StiffnessMassesTolerance)->Arg(3)->Arg(4)->Arg(6)->Arg(8)
    ->Unit(benchmark::kMicrosecond);

}  // namespace
}  // namespace tensegrity

BENCHMARK_MAIN();
