// Sweeps random force vectors through every equilibrium solver on the six-strut ball (Table 1)
// and counts how each solve ended. Two sets of --vectors force vectors each, drawn once and shared
// by every solver:
//   uniform  every cable's actuation uniform in [0, f_max] (the paper's range, f_max = 45 N);
//   stress   every cable independently exactly 0 (probability 1/4), exactly f_max (1/4) or
//            uniform in [0, f_max] (1/2): the corners and faces of the actuator box.
// Every solve starts from the icosahedron (the structure's start) with the solver's registry
// defaults and a wall-clock limit (--time-limit, SolveOptions::time_limit_s), so none can hang.
// Per solver and set: how many converged / hit the iteration cap / diverged / failed / hit the
// time limit; how many results held a NaN (positions, cable lengths, tensions, rod compressions,
// residual) and how many claimed convergence with a residual above the solver's tolerance or a
// non-finite field (both must be 0: the program exits with 1 otherwise); median, 95th percentile
// and largest wall time and iteration count; and, on the vectors where both it and Newton
// converged, the largest |score − Newton's score| (paper Sect. 3.1) and the largest cable-length
// difference, with the count of pairs more than 1e-4 m apart in score (different equilibria).
//
// Solvers are registry names ("dr", "newton", "ceres") or "dr:<mass scheme>" for dynamic
// relaxation with MassScheme "stiffness" or "adaptive-time-step" and back-step, as those are
// tuned (formfind/dynamic_relaxation.h).
//
// Usage: solver_sweep_benchmark [--vectors N] [--solvers dr,newton,ceres,...] [--seed S]
//                               [--sets uniform,stress] [--time-limit SECONDS] [--json FILE]
// Defaults: 10,000 vectors; every solver of this build, and DR with both other mass schemes;
// seed 1; both sets; 10 s per solve.
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <fstream>
#include <limits>
#include <map>
#include <memory>
#include <random>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "formfind/dynamic_relaxation.h"
#include "formfind/evaluation.h"
#include "formfind/structure.h"
#include "optim/equilibrium_solvers.h"
#include "bench_util.h"

namespace tensegrity {
namespace {

using bench::NearestRankPercentile;
using bench::Number;
using bench::Split;

constexpr double kForceMax = 45.0;  // f_max, N (Table 1)
// Score differences above this mean the two solvers found different equilibria (DR's default
// tolerance of 1e-4 N moves the score by ~3.5e-7 m; dynamic_relaxation.h).
constexpr double kDifferentEquilibrium = 1e-4;

// Uniform double in [0, 1) from one 64-bit draw (the same on every standard library).
double Unit(std::mt19937_64& rng) { return static_cast<double>(rng() >> 11) * 0x1.0p-53; }

std::vector<Eigen::VectorXd> DrawForces(const std::string& set, int count, int num_cables,
                                        std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::vector<Eigen::VectorXd> forces;
  forces.reserve(count);
  for (int v = 0; v < count; ++v) {
    Eigen::VectorXd f(num_cables);
    for (int c = 0; c < num_cables; ++c) {
      if (set == "uniform") {
        f[c] = kForceMax * Unit(rng);
      } else {
        const double kind = Unit(rng);
        f[c] = kind < 0.25 ? 0.0 : kind < 0.5 ? kForceMax : kForceMax * Unit(rng);
      }
    }
    forces.push_back(std::move(f));
  }
  return forces;
}

// The registry name of a --solvers entry, and its options (the registry defaults but for a DR
// mass scheme).
std::string RegistryName(const std::string& solver) {
  return solver.rfind("dr:", 0) == 0 ? "dr" : solver;
}

EquilibriumSolverOptions OptionsFor(const std::string& solver) {
  EquilibriumSolverOptions options;
  if (solver.rfind("dr:", 0) == 0) {
    options.dr.mass_scheme = MassSchemeFromString(solver.substr(3));
    options.dr.back_step = true;
  }
  return options;
}

double Tolerance(const std::string& solver, const EquilibriumSolverOptions& options) {
  if (RegistryName(solver) == "dr") return options.dr.residual_tolerance;
  if (solver == "newton") return options.newton.residual_tolerance;
  return options.ceres.residual_tolerance;
}

bool HasNan(const EquilibriumResult& r) {
  auto nan = [](const auto& m) { return m.size() > 0 && m.hasNaN(); };
  return nan(r.positions) || nan(r.cable_lengths) || nan(r.cable_tensions) ||
         nan(r.rod_compressions) || std::isnan(r.residual);
}

// A converged result must be below the tolerance with every field finite.
bool ViolatesConvergence(const Structure& ball, const EquilibriumResult& r, double tolerance) {
  if (!r.converged()) return false;
  return !(r.residual <= tolerance) || !r.positions.allFinite() ||
         r.cable_lengths.size() != ball.num_cables() || !r.cable_lengths.allFinite() ||
         !r.cable_tensions.allFinite() || !r.rod_compressions.allFinite();
}

struct Outcome {
  EquilibriumTermination termination;
  double wall_time_s;
  int iterations;
  double score;                 // NaN unless converged
  Eigen::VectorXd cable_lengths;  // empty unless converged
};

struct Summary {
  std::map<std::string, int> terminations;
  int nan_results = 0;
  int convergence_violations = 0;
  std::vector<double> wall_times, iterations;
  int compared = 0;                 // vectors where this solver and Newton both converged
  int different_equilibria = 0;     // of those, |Δscore| > kDifferentEquilibrium
  double max_score_difference = 0;  // over the pairs that found the same equilibrium
  double max_length_difference = 0;
  double max_score_difference_all = 0;  // over every compared pair
  std::string first_violation;      // description of the first NaN / violation seen
};

int Main(int argc, char** argv) {
  int vectors = 10000;
  std::vector<std::string> solvers = EquilibriumSolverNames();
  solvers.insert(solvers.begin() + 1, {"dr:stiffness", "dr:adaptive-time-step"});
  std::vector<std::string> sets = {"uniform", "stress"};
  std::uint64_t seed = 1;
  double time_limit_s = 10.0;
  std::string json_path;
  for (int i = 1; i < argc; ++i) {
    const std::string arg = argv[i];
    auto value = [&]() -> std::string {
      if (i + 1 >= argc) throw std::invalid_argument(arg + ": missing value");
      return argv[++i];
    };
    if (arg == "--vectors") {
      vectors = std::stoi(value());
      if (vectors < 1) throw std::invalid_argument("--vectors: must be >= 1");
    } else if (arg == "--solvers") {
      solvers = Split(value());
    } else if (arg == "--sets") {
      sets = Split(value());
      for (const std::string& set : sets) {
        if (set != "uniform" && set != "stress") {
          throw std::invalid_argument("--sets: '" + set + "' unknown; must be uniform or stress");
        }
      }
    } else if (arg == "--seed") {
      seed = std::stoull(value());
    } else if (arg == "--time-limit") {
      time_limit_s = std::stod(value());
      if (!(time_limit_s > 0)) throw std::invalid_argument("--time-limit: must be > 0 s");
    } else if (arg == "--json") {
      json_path = value();
    } else {
      throw std::invalid_argument("unknown argument '" + arg + "'");
    }
  }
  if (solvers.empty() || sets.empty()) throw std::invalid_argument("no solvers or no sets");
  const EquilibriumSolverOptions options;  // the registry defaults
  std::vector<std::unique_ptr<EquilibriumSolver>> instances;
  for (const std::string& name : solvers) {
    instances.push_back(MakeEquilibriumSolver(RegistryName(name), OptionsFor(name)));
  }
  // Newton is the reference of the agreement columns: solved even when not listed.
  const bool newton_listed = std::find(solvers.begin(), solvers.end(), "newton") != solvers.end();
  const auto newton = MakeEquilibriumSolver("newton", options);

  const Structure ball = SixStrutBall();
  SolveOptions solve_options;
  solve_options.time_limit_s = time_limit_s;
  std::printf("Solver sweep: six-strut ball (Table 1), %d force vectors per set, seed %llu, "
              "f_max %g N, time limit %g s per solve; registry defaults (tolerances: dr %g N, "
              "newton %g N, ceres %g N)\n",
              vectors, static_cast<unsigned long long>(seed), kForceMax, time_limit_s,
              options.dr.residual_tolerance, options.newton.residual_tolerance,
              options.ceres.residual_tolerance);

  nlohmann::json document;
  document["structure"] = "six-strut ball (Table 1)";
  document["vectors"] = vectors;
  document["seed"] = seed;
  document["force_max"] = kForceMax;
  document["time_limit_s"] = time_limit_s;
  document["sets"] = nlohmann::json::array();
  bool ok = true;
  for (size_t set_index = 0; set_index < sets.size(); ++set_index) {
    const std::string& set = sets[set_index];
    // Each set its own stream, so that --sets stress alone draws the same vectors.
    const std::vector<Eigen::VectorXd> forces =
        DrawForces(set, vectors, ball.num_cables(), seed + (set == "stress" ? 1000003 : 0));
    auto solve_all = [&](const EquilibriumSolver& solver, Summary* summary) {
      std::vector<Outcome> outcomes;
      outcomes.reserve(forces.size());
      const double tolerance = Tolerance(solver.Name(), options);  // DR's is the same for all
      for (size_t v = 0; v < forces.size(); ++v) {
        const EquilibriumResult r = solver.Solve(ball, forces[v], solve_options);
        Outcome o{r.termination, r.wall_time_s, r.iterations,
                  std::numeric_limits<double>::quiet_NaN(), Eigen::VectorXd()};
        if (summary != nullptr) {
          ++summary->terminations[ToString(r.termination)];
          const bool nan = HasNan(r);
          const bool violation = ViolatesConvergence(ball, r, tolerance);
          summary->nan_results += nan;
          summary->convergence_violations += violation;
          if ((nan || violation) && summary->first_violation.empty()) {
            summary->first_violation = "vector " + std::to_string(v) + ": " + r.BriefReport();
          }
          summary->wall_times.push_back(r.wall_time_s);
          summary->iterations.push_back(r.iterations);
        }
        if (r.converged() && r.positions.allFinite()) {
          o.score = Evaluate(ball, r.positions).score;
          o.cable_lengths = r.cable_lengths;
        }
        outcomes.push_back(std::move(o));
      }
      return outcomes;
    };
    std::vector<Outcome> reference;
    if (!newton_listed) reference = solve_all(*newton, nullptr);
    std::vector<Summary> summaries(solvers.size());
    std::vector<std::vector<Outcome>> outcomes(solvers.size());
    for (size_t s = 0; s < solvers.size(); ++s) {
      outcomes[s] = solve_all(*instances[s], &summaries[s]);
      if (solvers[s] == "newton") reference = outcomes[s];
    }
    for (size_t s = 0; s < solvers.size(); ++s) {
      Summary& summary = summaries[s];
      for (size_t v = 0; v < forces.size(); ++v) {
        const Outcome& mine = outcomes[s][v];
        const Outcome& ref = reference[v];
        if (std::isnan(mine.score) || std::isnan(ref.score)) continue;
        ++summary.compared;
        const double d = std::abs(mine.score - ref.score);
        summary.max_score_difference_all = std::max(summary.max_score_difference_all, d);
        if (d > kDifferentEquilibrium) {
          ++summary.different_equilibria;
          continue;
        }
        summary.max_score_difference = std::max(summary.max_score_difference, d);
        summary.max_length_difference =
            std::max(summary.max_length_difference,
                     (mine.cable_lengths - ref.cable_lengths).cwiseAbs().maxCoeff());
      }
    }

    std::printf("\nset %s (%s)\n", set.c_str(),
                set == "uniform" ? "every force uniform in [0, f_max]"
                                 : "each force 0, f_max or uniform with probability 1/4, 1/4, 1/2");
    std::printf("%-22s %9s %8s %8s %7s %7s %5s %6s | %9s %9s %9s | %7s %7s %7s | %7s %6s %10s "
                "%10s\n",
                "solver", "converged", "max_iter", "diverged", "failed", "t_limit", "NaN",
                "viol", "t_med_ms", "t_p95_ms", "t_max_ms", "it_med", "it_p95", "it_max",
                "vs_newt", "differ", "max_dscore", "max_dlen");
    nlohmann::json set_json;
    set_json["set"] = set;
    set_json["solvers"] = nlohmann::json::array();
    for (size_t s = 0; s < solvers.size(); ++s) {
      Summary& summary = summaries[s];
      auto count = [&](EquilibriumTermination t) { return summary.terminations[ToString(t)]; };
      const double t_med = NearestRankPercentile(summary.wall_times, 0.5);
      const double t_p95 = NearestRankPercentile(summary.wall_times, 0.95);
      const double t_max = NearestRankPercentile(summary.wall_times, 1.0);
      const double it_med = NearestRankPercentile(summary.iterations, 0.5);
      const double it_p95 = NearestRankPercentile(summary.iterations, 0.95);
      const double it_max = NearestRankPercentile(summary.iterations, 1.0);
      std::printf("%-22s %9d %8d %8d %7d %7d %5d %6d | %9.3f %9.3f %9.3f | %7.0f %7.0f %7.0f | "
                  "%7d %6d %10.2e %10.2e\n",
                  solvers[s].c_str(), count(EquilibriumTermination::kConverged),
                  count(EquilibriumTermination::kMaxIterations),
                  count(EquilibriumTermination::kDiverged), count(EquilibriumTermination::kFailed),
                  count(EquilibriumTermination::kTimeLimit), summary.nan_results,
                  summary.convergence_violations, 1e3 * t_med, 1e3 * t_p95, 1e3 * t_max, it_med,
                  it_p95, it_max, summary.compared, summary.different_equilibria,
                  summary.max_score_difference, summary.max_length_difference);
      if (!summary.first_violation.empty()) {
        std::printf("  FAILED: %s: %s\n", solvers[s].c_str(), summary.first_violation.c_str());
        ok = false;
      }
      nlohmann::json terminations;
      for (auto t : {EquilibriumTermination::kConverged, EquilibriumTermination::kMaxIterations,
                     EquilibriumTermination::kDiverged, EquilibriumTermination::kFailed,
                     EquilibriumTermination::kTimeLimit}) {
        terminations[ToString(t)] = count(t);
      }
      set_json["solvers"].push_back({
          {"solver", solvers[s]},
          {"tolerance_N", Tolerance(solvers[s], options)},
          {"terminations", terminations},
          {"nan_results", summary.nan_results},
          {"convergence_violations", summary.convergence_violations},
          {"first_violation", summary.first_violation},
          {"wall_time_s",
           {{"median", Number(t_med)}, {"p95", Number(t_p95)}, {"max", Number(t_max)}}},
          {"iterations",
           {{"median", Number(it_med)}, {"p95", Number(it_p95)}, {"max", Number(it_max)}}},
          {"vs_newton",
           {{"compared", summary.compared},
            {"different_equilibria", summary.different_equilibria},
            {"different_equilibrium_threshold_m", kDifferentEquilibrium},
            {"max_abs_score_difference_m", summary.max_score_difference},
            {"max_abs_score_difference_all_pairs_m", summary.max_score_difference_all},
            {"max_abs_cable_length_difference_m", summary.max_length_difference}}},
      });
    }
    document["sets"].push_back(set_json);
  }
  std::printf("\nvs_newt: vectors where the solver and Newton both converged; differ: of those, "
              "|score difference| > %g m (another equilibrium); max_dscore / max_dlen over the "
              "rest.\n",
              kDifferentEquilibrium);
  document["ok"] = ok;
  if (!json_path.empty()) {
    std::ofstream out(json_path);
    if (!out) throw std::runtime_error("cannot write '" + json_path + "'");
    out << document.dump(2) << "\n";
    std::printf("wrote %s\n", json_path.c_str());
  }
  if (!ok) {
    std::printf("FAILED: a result held a NaN or claimed convergence it did not reach\n");
    return 1;
  }
  std::printf("No NaN in any result; every converged result below its tolerance.\n");
  return 0;
}

}  // namespace
}  // namespace tensegrity

int main(int argc, char** argv) {
  return tensegrity::bench::RunMain("solver_sweep_benchmark", tensegrity::Main, argc, argv);
}
