// Reproduces the paper's experiment (Sect. 5): the Monte Carlo evolution, 20 generations x 100
// samples, on the six-strut ball with Table 1's parameters and dynamic relaxation at its defaults,
// for seeds 1..N, with the rods' clearance checked (rod radius 6.35 mm) and unchecked (the paper,
// which has no contact). Each run is repeated on every requested thread count; the results must
// be bit-identical across thread counts (the program fails otherwise). Prints one row per run:
// wall time, the generation where the minimum score first goes negative, the best score and the
// generation it came from; then mean wall times and speed-ups against one thread. With
// --repeat R each run is repeated R times and the fastest wall time is reported (a shared machine
// makes single timings noisy); the repeats must agree bit for bit too.
//
// Usage: paper_reproduction_benchmark [--seeds N] [--threads 1,2,...] [--repeat R]
//                                     [--rod-constraint NAME] [--generations G] [--samples S]
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <limits>
#include <map>
#include <memory>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include "formfind/dynamic_relaxation.h"
#include "formfind/structure.h"
#include "search/monte_carlo_evolution.h"
#include "bench_util.h"

namespace tensegrity {
namespace {

bool SameBits(double a, double b) { return std::memcmp(&a, &b, sizeof a) == 0; }

// Empty when the two runs agree bit for bit; else what differs.
std::string Difference(const SearchResult& a, const SearchResult& b) {
  if (a.found() != b.found()) return "found";
  if (a.evaluations != b.evaluations || a.failures != b.failures || a.invalid != b.invalid) {
    return "counts";
  }
  if (a.best.forces.size() != b.best.forces.size()) return "best forces";
  for (Eigen::Index i = 0; i < a.best.forces.size(); ++i) {
    if (!SameBits(a.best.forces[i], b.best.forces[i])) return "best forces";
  }
  if (a.generations.size() != b.generations.size()) return "generations";
  for (size_t g = 0; g < a.generations.size(); ++g) {
    const GenerationLog& x = a.generations[g];
    const GenerationLog& y = b.generations[g];
    if (x.scores.size() != y.scores.size() || x.valid != y.valid) {
      return "generation " + std::to_string(g + 1);
    }
    for (size_t s = 0; s < x.scores.size(); ++s) {
      if (!SameBits(x.scores[s], y.scores[s])) {
        return "generation " + std::to_string(g + 1) + " sample " + std::to_string(s);
      }
    }
  }
  return "";
}

int FirstNegativeGeneration(const SearchResult& result) {
  for (size_t g = 0; g < result.generations.size(); ++g) {
    if (result.generations[g].min < 0) return static_cast<int>(g) + 1;
  }
  return 0;
}

int BestGeneration(const SearchResult& result) {
  int best = 0;
  double score = std::numeric_limits<double>::infinity();
  for (size_t g = 0; g < result.generations.size(); ++g) {
    if (result.generations[g].min < score) {
      score = result.generations[g].min;
      best = static_cast<int>(g) + 1;
    }
  }
  return best;
}

std::vector<int> ParseList(const std::string& text) {
  std::vector<int> values;
  std::stringstream stream(text);
  std::string item;
  while (std::getline(stream, item, ',')) values.push_back(std::stoi(item));
  return values;
}

int Main(int argc, char** argv) {
  int seeds = 5;
  int repeat = 1;
  std::vector<int> thread_counts = {1, 2};
  MonteCarloEvolutionOptions evolution;  // the paper: 20 x 100, delta_force 5 N
  DynamicRelaxationOptions dr;           // Table 1 defaults, rod projection
  for (int i = 1; i < argc; ++i) {
    const std::string arg = argv[i];
    auto value = [&]() -> std::string {
      if (i + 1 >= argc) throw std::invalid_argument(arg + ": missing value");
      return argv[++i];
    };
    if (arg == "--seeds") {
      seeds = std::stoi(value());
    } else if (arg == "--repeat") {
      repeat = std::stoi(value());
      if (repeat < 1) throw std::invalid_argument("--repeat: must be >= 1");
    } else if (arg == "--threads") {
      thread_counts = ParseList(value());
    } else if (arg == "--rod-constraint") {
      dr.rod_constraint = RodConstraintFromString(value());
    } else if (arg == "--generations") {
      evolution.generations = std::stoi(value());
    } else if (arg == "--samples") {
      evolution.samples = std::stoi(value());
    } else {
      throw std::invalid_argument("unknown argument '" + arg + "'");
    }
  }
  if (thread_counts.empty() || thread_counts.front() != 1) {
    thread_counts.insert(thread_counts.begin(), 1);  // the baseline
  }

  SearchProblem problem;
  problem.structure = std::make_shared<const Structure>(SixStrutBall());  // rod radius 6.35 mm
  problem.solver = std::make_shared<const DynamicRelaxation>(dr);
  const MonteCarloEvolution strategy(evolution);

  std::printf("Paper reproduction: %d generations x %d samples, delta_force %g N,"
              " forces [%g, %g] N, DR dt %g, tolerance %g N, rod constraint %s\n",
              evolution.generations, evolution.samples, evolution.delta_force, problem.force_min,
              problem.force_max, dr.time_step, dr.residual_tolerance, ToString(dr.rod_constraint));
  std::printf("Wall and CPU time (process, all threads): fastest of %d run(s) each.\n", repeat);
  std::printf("Paper (Sect. 5): first negative minimum at generation 13, best -0.0079 m at "
              "generation 19.\n\n");
  std::printf("%-10s %4s %7s %9s %8s %10s %12s %9s %8s %8s %9s\n", "clearance", "seed",
              "threads", "wall_s", "cpu_s", "first_neg", "best_m", "best_gen", "failed", "invalid",
              "identical");

  bool all_identical = true;
  for (bool check : {true, false}) {
    problem.validity.check_rod_clearance = check;
    std::map<int, double> total_wall;
    std::map<int, double> total_cpu;  // process CPU time (all threads)
    std::vector<int> first_negative;
    std::vector<double> best_scores;
    for (int seed = 1; seed <= seeds; ++seed) {
      SearchResult baseline;
      for (int threads : thread_counts) {
        const RunOptions run{.seed = static_cast<std::uint64_t>(seed), .threads = threads};
        std::clock_t c0 = std::clock();
        SearchResult result = strategy.Run(problem, run);
        double cpu_s = static_cast<double>(std::clock() - c0) / CLOCKS_PER_SEC;
        for (int r = 1; r < repeat; ++r) {
          c0 = std::clock();
          const SearchResult again = strategy.Run(problem, run);
          cpu_s = std::min(cpu_s, static_cast<double>(std::clock() - c0) / CLOCKS_PER_SEC);
          if (!Difference(result, again).empty()) {
            std::printf("FAILED: seed %d on %d threads differs between repeats\n", seed, threads);
            return 1;
          }
          result.wall_time_s = std::min(result.wall_time_s, again.wall_time_s);
        }
        std::string identical = "baseline";
        if (threads == 1) {
          baseline = result;
          first_negative.push_back(FirstNegativeGeneration(result));
          best_scores.push_back(result.found() ? result.best.evaluation.score : NAN);
        } else {
          const std::string diff = Difference(baseline, result);
          identical = diff.empty() ? "yes" : "NO: " + diff;
          all_identical = all_identical && diff.empty();
        }
        total_wall[threads] += result.wall_time_s;
        total_cpu[threads] += cpu_s;
        std::printf("%-10s %4d %7d %9.3f %8.3f %10d %12.5f %9d %8d %8d %9s\n",
                    check ? "checked" : "unchecked", seed, threads, result.wall_time_s, cpu_s,
                    FirstNegativeGeneration(result),
                    result.found() ? result.best.evaluation.score : NAN, BestGeneration(result),
                    result.failures, result.invalid, identical.c_str());
      }
    }
    std::printf("  %s: mean wall time", check ? "checked" : "unchecked");
    for (int threads : thread_counts) {
      std::printf("  %d thr %.3f s (x%.2f)", threads, total_wall[threads] / seeds,
                  total_wall[1] / total_wall[threads]);
    }
    std::printf("\n  %s: mean CPU time  ", check ? "checked" : "unchecked");
    for (int threads : thread_counts) {
      std::printf("  %d thr %.3f s", threads, total_cpu[threads] / seeds);
    }
    std::printf("  (%.1f us per equilibrium solve on 1 thread)",
                1e6 * total_cpu[1] / seeds / (evolution.generations * evolution.samples));
    double mean_best = 0.0;
    for (double s : best_scores) mean_best += s / best_scores.size();
    std::printf("\n  %s: first negative generation per seed:", check ? "checked" : "unchecked");
    for (int g : first_negative) std::printf(" %d", g);
    std::printf("; mean best score %.5f m\n\n", mean_best);
  }
  if (!all_identical) {
    std::printf("FAILED: results differ across thread counts\n");
    return 1;
  }
  std::printf("All results bit-identical across thread counts.\n");
  return 0;
}

}  // namespace
}  // namespace tensegrity

int main(int argc, char** argv) {
  return tensegrity::bench::RunMain("paper_reproduction_benchmark", tensegrity::Main, argc, argv);
}
