// Time per equilibrium of the statics on the ground (optim/grounded_statics.h: grounded Newton and
// grounded DR) against the weightless Newton solver (optim/newton_solver.h), in the same run, on
// the same actuations: the six-strut ball (Table 1) with --rod-mass kg per rod under 9.81 m/s²,
// standing on the face of each actuation's weightless score; actuations: zero, the paper-style
// step (tests/data/simulate/paper_forces.json) and --samples uniform random ones in [0, 45] N
// (seed 1). Every solve starts from the weightless equilibrium of zero actuation (the expanded
// octahedron), residual tolerance 1e-9 N.
//
// Before timing, each result is checked: converged, and for the grounded ones the normal
// reactions sum to the weight (1e-6 relative); the program fails (exit 1) otherwise. Reported:
// median and fastest-of-repeats time per equilibrium, and the ratio to weightless Newton.
//
// Usage: grounded_statics_benchmark [--rod-mass M] [--samples N] [--repeats R]
// Smoke run (CTest): grounded_statics_benchmark --samples 3 --repeats 1
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <functional>
#include <random>
#include <stdexcept>
#include <string>
#include <vector>

#include "formfind/evaluation.h"
#include "formfind/model_json.h"
#include "formfind/structure.h"
#include "optim/grounded_statics.h"
#include "optim/newton_solver.h"

namespace tensegrity {
namespace {

struct Case {
  Eigen::VectorXd forces;
  int face = 0;
};

int Main(int argc, char** argv) {
  double rod_mass = 0.3;
  int samples = 20, repeats = 3;
  for (int i = 1; i < argc; ++i) {
    const std::string flag = argv[i];
    if (i + 1 >= argc) throw std::invalid_argument(flag + ": needs a value");
    const std::string value = argv[++i];
    if (flag == "--rod-mass") rod_mass = std::stod(value);
    else if (flag == "--samples") samples = std::stoi(value);
    else if (flag == "--repeats") repeats = std::stoi(value);
    else throw std::invalid_argument("unknown flag '" + flag + "'");
  }
  if (!(rod_mass > 0) || samples < 0 || repeats < 1) {
    throw std::invalid_argument("--rod-mass must be > 0, --samples >= 0, --repeats >= 1");
  }
  const Structure weightless = SixStrutBall({.rod_mass = rod_mass});
  MassModel masses;
  masses.gravity = Eigen::Vector3d(0, 0, -9.81);
  const Structure heavy = weightless.WithMassModel(masses);
  const NewtonSolver newton({.residual_tolerance = 1e-9});
  const Positions octahedron = newton.Solve(weightless, Eigen::VectorXd::Zero(24)).positions;

  std::vector<Case> cases;
  cases.push_back({Eigen::VectorXd::Zero(24), 0});
  cases.push_back({LoadForcesJson(std::string(TENSEGRITY_TEST_DATA_DIR) + "/simulate/paper_forces.json", 24), 0});
  std::mt19937_64 random(1);
  std::uniform_real_distribution<double> uniform(0.0, 45.0);
  for (int s = 0; s < samples; ++s) {
    Eigen::VectorXd f(24);
    for (int c = 0; c < 24; ++c) f[c] = uniform(random);
    cases.push_back({f, 0});
  }
  // The face each robot stands on: its weightless score's; keep the cases every solver solves.
  std::vector<Case> kept;
  for (Case& c : cases) {
    SolveOptions from;
    from.start = octahedron;
    const EquilibriumResult eq = newton.Solve(weightless, c.forces, from);
    if (!eq.converged()) continue;
    c.face = Evaluate(weightless, eq.positions).face;
    kept.push_back(c);
  }
  struct Solver {
    std::string name;
    std::function<EquilibriumResult(const Case&)> solve;
    bool grounded;
  };
  auto grounded_options = [&](const Case& c) {
    GroundedStaticsOptions o;
    o.support_nodes = ClosedFaceNodes(heavy, c.face);
    o.residual_tolerance = 1e-9;
    return o;
  };
  SolveOptions from;
  from.start = octahedron;
  std::vector<Solver> solvers = {
      {"newton (weightless)", [&](const Case& c) { return newton.Solve(weightless, c.forces, from); }, false},
      {"grounded-newton", [&](const Case& c) {
         return GroundedNewtonSolver(grounded_options(c)).Solve(heavy, c.forces, from);
       }, true},
      {"grounded-dr", [&](const Case& c) {
         GroundedStaticsOptions o = grounded_options(c);
         o.max_iterations = 200000;
         return GroundedDynamicRelaxation(o).Solve(heavy, c.forces, from);
       }, true}};
  // Which cases every solver converges on (checked once, before timing).
  std::vector<bool> usable(kept.size(), true);
  for (const Solver& solver : solvers) {
    for (size_t k = 0; k < kept.size(); ++k) {
      const EquilibriumResult r = solver.solve(kept[k]);
      if (!r.converged()) {
        usable[k] = false;
        continue;
      }
      if (solver.grounded) {
        const GroundReactions g = ComputeGroundReactions(heavy, kept[k].forces, r.positions,
                                                         ClosedFaceNodes(heavy, kept[k].face),
                                                         GroundContact::kSliding);
        if (!(std::abs(g.normal.sum() - g.weight) <= 1e-6 * g.weight)) {
          std::fprintf(stderr, "%s: case %zu: reactions %.9g N, weight %.9g N\n", solver.name.c_str(),
                       k, g.normal.sum(), g.weight);
          return 1;
        }
      }
    }
  }
  std::vector<Case> timed;
  for (size_t k = 0; k < kept.size(); ++k) {
    if (usable[k]) timed.push_back(kept[k]);
  }
  if (timed.empty()) {
    std::fprintf(stderr, "no case converged with every solver\n");
    return 1;
  }
  std::printf("Grounded statics: six-strut ball, %.2f kg per rod, 9.81 m/s^2; %zu actuations (of %zu) "
              "every solver converges on; fastest of %d repeat(s), one thread.\n",
              rod_mass, timed.size(), cases.size(), repeats);
  std::printf("%-22s %14s %14s %12s\n", "solver", "median_ms", "mean_ms", "x_newton");
  double baseline = NAN;
  for (const Solver& solver : solvers) {
    double best_mean = INFINITY, best_median = INFINITY;
    for (int r = 0; r < repeats; ++r) {
      std::vector<double> times;
      for (const Case& c : timed) {
        const auto t0 = std::chrono::steady_clock::now();
        const EquilibriumResult result = solver.solve(c);
        times.push_back(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
        if (!result.converged()) throw std::runtime_error(solver.name + ": did not converge when timed");
      }
      double mean = 0;
      for (double t : times) mean += t / times.size();
      std::sort(times.begin(), times.end());
      best_mean = std::min(best_mean, mean);
      best_median = std::min(best_median, times[times.size() / 2]);
    }
    if (std::isnan(baseline)) baseline = best_mean;
    std::printf("%-22s %14.4f %14.4f %12.2f\n", solver.name.c_str(), 1e3 * best_median, 1e3 * best_mean,
                best_mean / baseline);
  }
  return 0;
}

}  // namespace
}  // namespace tensegrity

int main(int argc, char** argv) {
  try {
    return tensegrity::Main(argc, argv);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "grounded_statics_benchmark: %s\n", e.what());
    return 2;
  }
}
