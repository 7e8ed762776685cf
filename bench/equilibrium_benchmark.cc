// Time per equilibrium of every registered solver on the six-strut ball (12 nodes, 24 cables)
// from the regular icosahedron, on the same 100 random force vectors in [0, 45]^24. A solve
// counts only when it converged, its residual force is within the solver's tolerance and its
// rods keep their lengths; otherwise the benchmark stops with an error. Reported per solver:
// median_us (median wall time of one solve, over all solves of all iterations), mean_us, and
// x_newton (median relative to the Newton solver's, measured first in the same run).
//
// The same for the NTRT models of ../shared/models/ntrt/ (copies in tests/data/ntrt): the 3-prism
// (3 rods, 9 cables), the 12-strut ball (12BarCube: 12 rods, 36 cables) and the six-strut
// SuperBall and 6BarSphere, each from its own start, under 50 random force vectors uniform in
// [0, f_max], f_max = 1.2 × the median cable tension of the model's zero-force equilibrium (for
// the paper's ball that rule gives 44 N against Table 1's 45 N: the same relative level), with
// the tolerance scaled likewise: 2.2e-6 × f_max N (1e-4 N at the paper's 45 N). Before any
// timing every solve is run once and checked (converged, residual <= tolerance, rod-length error
// <= 1e-9); a failure stops the case with an error. Counters: median_us, iterations (median),
// us_per_iteration, heap_peak_kb (most heap bytes live above the start during one solve, the
// largest over the vectors; counted by bench/heap_counter.h, deterministic), allocations (per
// solve, median), x_dr_paper (median relative to DR with the paper's parameters on the same
// model, measured first in the same run).
//
// Also: the Newton solver's dense and sparse linear algebra on regular prisms of growing size
// (the crossover behind kDefaultDenseMaxDimension), and the implicit-gradient cost (building
// the sensitivity at an equilibrium, and one adjoint gradient).
//
//   ./equilibrium_benchmark --benchmark_min_time=0.5
#include <algorithm>
#include <chrono>
#include <cmath>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include <benchmark/benchmark.h>

#include "formfind/evaluation.h"
#include "formfind/model_spec.h"
#include "formfind/statics.h"
#include "optim/equilibrium_solvers.h"
#include "optim/implicit_gradient.h"
#include "optim/newton_solver.h"
#include "heap_counter.h"
#include "bench_util.h"

namespace tensegrity {
namespace {

using bench::Median;

constexpr int kForceVectors = 100;

const std::vector<Eigen::VectorXd>& RandomForces() {
  static const std::vector<Eigen::VectorXd> forces = [] {
    std::mt19937 rng(20240611);
    std::uniform_real_distribution<double> uniform(0.0, 45.0);
    std::vector<Eigen::VectorXd> all;
    for (int k = 0; k < kForceVectors; ++k) {
      Eigen::VectorXd f(24);
      for (int c = 0; c < 24; ++c) f[c] = uniform(rng);
      all.push_back(f);
    }
    return all;
  }();
  return forces;
}

double newton_median_us = std::nan("");

// One iteration = one solve of every force vector; each solve is timed on its own.
void SolveSixStrut(benchmark::State& state, const std::string& name, double tolerance) {
  EquilibriumSolverOptions options;
  options.dr.residual_tolerance = tolerance;
  options.newton.residual_tolerance = tolerance;
  options.ceres.residual_tolerance = tolerance;
  options.ceres.polish_residual = std::max(options.ceres.polish_residual, tolerance);
  const auto solver = MakeEquilibriumSolver(name, options);
  const Structure ball = SixStrutBall();
  const auto& forces = RandomForces();
  std::vector<double> times_us;
  double iterations = 0;
  for (auto _ : state) {
    for (const Eigen::VectorXd& f : forces) {
      const auto t0 = std::chrono::steady_clock::now();
      const EquilibriumResult result = solver->Solve(ball, f);
      const auto t1 = std::chrono::steady_clock::now();
      if (!result.converged() || !(result.residual <= tolerance) ||
          !(result.max_rod_length_error <= 1e-9)) {
        state.SkipWithError((name + ": a solve did not converge: " + result.BriefReport()).c_str());
        return;
      }
      benchmark::DoNotOptimize(result.positions.data());
      times_us.push_back(std::chrono::duration<double, std::micro>(t1 - t0).count());
      iterations += result.iterations;
    }
  }
  const double median = Median(times_us);
  if (name == "newton" && tolerance == 1e-9) newton_median_us = median;
  state.counters["median_us"] = median;
  double sum = 0;
  for (double t : times_us) sum += t;
  state.counters["mean_us"] = sum / times_us.size();
  state.counters["iterations"] = iterations / times_us.size();
  state.counters["x_newton"] = median / newton_median_us;
  state.SetItemsProcessed(static_cast<int64_t>(times_us.size()));
}

void BM_Newton(benchmark::State& state) { SolveSixStrut(state, "newton", 1e-9); }
void BM_Ceres(benchmark::State& state) { SolveSixStrut(state, "ceres", 1e-9); }
void BM_DynamicRelaxationTight(benchmark::State& state) { SolveSixStrut(state, "dr", 1e-9); }
void BM_DynamicRelaxationDefault(benchmark::State& state) { SolveSixStrut(state, "dr", 1e-4); }

struct ModelCase {
  const char* file;  // under TENSEGRITY_SHARED_MODELS_DIR
  std::shared_ptr<const Structure> structure;
  std::vector<Eigen::VectorXd> forces;
  double f_max = 0;
  double tolerance = 0;
};

const std::vector<const char*> kModelFiles = {"3Prism.yaml", "12BarCube.yaml", "SuperBall.yaml",
                                              "6BarSphere.yaml"};

const ModelCase& Model(int index) {
  static std::vector<ModelCase> cases = [] {
    std::vector<ModelCase> all;
    for (const char* file : kModelFiles) {
      ModelCase c;
      c.file = file;
      c.structure = std::make_shared<const Structure>(
          LoadModel(std::string(TENSEGRITY_SHARED_MODELS_DIR) + "/" + file));
      const Eigen::VectorXd zero = Eigen::VectorXd::Zero(c.structure->num_cables());
      const EquilibriumResult rest = NewtonSolver().Solve(*c.structure, zero);
      std::vector<double> tensions(rest.cable_tensions.data(),
                                   rest.cable_tensions.data() + rest.cable_tensions.size());
      c.f_max = 1.2 * Median(tensions);
      c.tolerance = 2.2e-6 * c.f_max;
      std::mt19937 rng(20261214);
      std::uniform_real_distribution<double> uniform(0.0, c.f_max);
      for (int k = 0; k < 50; ++k) {
        Eigen::VectorXd f(c.structure->num_cables());
        for (Eigen::Index i = 0; i < f.size(); ++i) f[i] = uniform(rng);
        c.forces.push_back(f);
      }
      all.push_back(std::move(c));
    }
    return all;
  }();
  return cases.at(index);
}

std::vector<double> dr_paper_median_us(kModelFiles.size(), std::nan(""));

// Solver `name` on model `state.range(0)`; "dr" with the paper's parameters is the baseline.
void BM_Model(benchmark::State& state, const std::string& name) {
  const int index = static_cast<int>(state.range(0));
  const ModelCase& model = Model(index);
  EquilibriumSolverOptions options;
  options.dr.residual_tolerance = model.tolerance;
  options.newton.residual_tolerance = model.tolerance;
  options.ceres.residual_tolerance = model.tolerance;
  options.ceres.polish_residual = std::max(options.ceres.polish_residual, model.tolerance);
  const auto solver = MakeEquilibriumSolver(name, options);
  // Check every answer once, and measure its heap use, before any timing.
  std::vector<double> iterations, allocations;
  double heap_peak = 0;
  for (const Eigen::VectorXd& f : model.forces) {
    bench::HeapScope heap;
    const EquilibriumResult result = solver->Solve(*model.structure, f);
    heap_peak = std::max(heap_peak, static_cast<double>(heap.peak_bytes()));
    allocations.push_back(static_cast<double>(heap.allocations()));
    if (!result.converged() || !(result.residual <= model.tolerance) ||
        !(result.max_rod_length_error <= 1e-9)) {
      state.SkipWithError((std::string(model.file) + ", " + name + ": " + result.BriefReport()).c_str());
      return;
    }
    iterations.push_back(result.iterations);
  }
  std::vector<double> times_us;
  for (auto _ : state) {
    for (const Eigen::VectorXd& f : model.forces) {
      const auto t0 = std::chrono::steady_clock::now();
      const EquilibriumResult result = solver->Solve(*model.structure, f);
      const auto t1 = std::chrono::steady_clock::now();
      benchmark::DoNotOptimize(result.positions.data());
      times_us.push_back(std::chrono::duration<double, std::micro>(t1 - t0).count());
    }
  }
  const double median = Median(times_us);
  if (name == "dr") dr_paper_median_us[index] = median;
  state.SetLabel(std::string(model.file) + ", " + std::to_string(model.structure->num_rods()) +
                 " rods, " + std::to_string(model.structure->num_cables()) + " cables, f_max " +
                 std::to_string(model.f_max) + " N");
  state.counters["median_us"] = median;
  state.counters["iterations"] = Median(iterations);
  state.counters["us_per_iteration"] = median / std::max(1.0, Median(iterations));
  state.counters["heap_peak_kb"] = heap_peak / 1024.0;
  state.counters["allocations"] = Median(allocations);
  state.counters["x_dr_paper"] = median / dr_paper_median_us[index];
  state.SetItemsProcessed(static_cast<int64_t>(times_us.size()));
}

void BM_ModelDr(benchmark::State& state) { BM_Model(state, "dr"); }
void BM_ModelNewton(benchmark::State& state) { BM_Model(state, "newton"); }
void BM_ModelCeres(benchmark::State& state) { BM_Model(state, "ceres"); }

// Newton on a regular prism with n struts (5n − 6 free coordinates), dense or sparse.
void BM_NewtonPrism(benchmark::State& state) {
  const int n = static_cast<int>(state.range(0));
  const auto type = state.range(1) ? LinearSolverType::kSparse : LinearSolverType::kDense;
  const Structure prism = RegularPrism({.num_struts = n});
  const Eigen::VectorXd forces = Eigen::VectorXd::Zero(prism.num_cables());
  const NewtonSolver solver({.linear_solver = type});
  int iterations = 0;
  for (auto _ : state) {
    const EquilibriumResult result = solver.Solve(prism, forces);
    if (!result.converged()) {
      state.SkipWithError(("prism: " + result.BriefReport()).c_str());
      return;
    }
    iterations = result.iterations;
  }
  state.SetLabel(std::string(ToString(type)) + ", " + std::to_string(5 * n - 6) + " coordinates");
  state.counters["newton_steps"] = iterations;
}

// The implicit gradient at a six-strut equilibrium: building the sensitivity (assembly and
// LDLᵀ of the reduced Hessian) plus one adjoint gradient of the score's edge distance.
void BM_ImplicitGradient(benchmark::State& state) {
  const Structure ball = SixStrutBall();
  const Eigen::VectorXd& f = RandomForces()[0];
  const EquilibriumResult result = NewtonSolver().Solve(ball, f);
  if (!result.converged()) {
    state.SkipWithError("newton did not converge");
    return;
  }
  const Evaluation evaluation = Evaluate(ball, result.positions);
  const EdgeDistanceFunction edge(evaluation.face, evaluation.edge);
  for (auto _ : state) {
    const EquilibriumSensitivity sensitivity(ball, f, result.positions);
    benchmark::DoNotOptimize(sensitivity.Gradient(edge).data());
  }
}

BENCHMARK(BM_Newton)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_Ceres)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_DynamicRelaxationTight)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_DynamicRelaxationDefault)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_ModelDr)->DenseRange(0, 3)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_ModelNewton)->DenseRange(0, 3)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_ModelCeres)->DenseRange(0, 3)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_NewtonPrism)
    ->ArgsProduct({{4, 8, 12, 16, 24, 32, 64}, {0, 1}})
    ->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_ImplicitGradient)->Unit(benchmark::kMicrosecond);

}  // namespace
}  // namespace tensegrity

BENCHMARK_MAIN();
