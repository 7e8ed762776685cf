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
// The baseline (issue 13): a plain scalar loop written for the six-strut ball alone (12 nodes,
// 6 rods, 24 cables in fixed-size arrays; Table 1's parameters, the exact rod projection,
// kinetic damping and the library's convergence test: the largest residual nodal force after the
// rods' axial reactions below the tolerance). The evolution of seed s is run once more on one
// thread with a solver that records every actuation vector it is asked for; the plain loop then
// solves the same vectors from the same start, its equilibria are checked against the
// library's (every node within 1e-6 m, residual below the tolerance by MaxResidualForce; the
// program fails otherwise), and the library's time for the whole experiment (search included)
// is reported over the plain loop's time for its equilibria, wall and process CPU time: R
// interleaved repetitions of each, the ratio of the medians. The library's experiment relaxes
// each generation as one batch (EvaluateCandidates, DynamicRelaxationBatch: several equilibria
// per SIMD register). Also the kernel alone on the same vectors, interleaved with the others:
// the batch kernel (dr_internal::RelaxBatch, one thread) and the single-equilibrium kernel
// (dr_internal::RelaxProblem, one call each), their outcomes checked to be the same bit for
// bit; the rest of the experiment's time (the search's scoring, Solve()'s statics, allocation)
// is its time less the batch kernel's. The kernel copy that ran is printed
// (TENSEGRITY_DR_KERNEL=baseline|avx2|avx512 caps it, formfind/internal/dr_relax.h).
// Only with --rod-constraint projection.
//
// Usage: paper_reproduction_benchmark [--seeds N] [--threads 1,2,...] [--repeat R]
//                                     [--rod-constraint NAME] [--generations G] [--samples S]
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <limits>
#include <map>
#include <memory>
#include <mutex>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include "formfind/dynamic_relaxation.h"
#include "formfind/internal/dr_problem.h"
#include "formfind/internal/dr_relax.h"  // the kernel alone, and which copy runs (printed)
#include "formfind/statics.h"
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

// ---- The baseline: plain scalar dynamic relaxation for the six-strut ball ------------------------
// The same algorithm as DynamicRelaxation at its defaults (RodConstraint::kProjection,
// MassScheme::kUniform, no back-step), written the direct way: per iteration the cable forces
// are accumulated into the nodes, each rod's axial reaction ((F_a − F_b)·e)/2 is applied and the
// largest residual compared with the tolerance; then the leapfrog update v += (Δt/m) F (half of
// it after a restart), the kinetic energy, the peak test (a peak discards the step and zeroes
// every velocity), x += Δt v, and the projection of each rod's ends about its midpoint onto its
// length with their relative axial velocity removed.
class PlainSixStrutRelaxation {
 public:
  static constexpr int kNodes = 12, kRods = 6, kCables = 24;

  struct Result {
    bool converged = false;
    int iterations = 0;
    double x[kNodes][3];  // final positions, the structure's node order, m
  };

  PlainSixStrutRelaxation(const Structure& ball, const DynamicRelaxationOptions& options)
      : dt_(options.time_step),
        mass_(options.nodal_mass),
        tolerance_(options.residual_tolerance),
        max_iterations_(options.max_iterations) {
    if (ball.num_nodes() != kNodes || ball.num_rods() != kRods || ball.num_cables() != kCables) {
      throw std::invalid_argument("plain baseline: written for the six-strut ball only");
    }
    for (int c = 0; c < kCables; ++c) {
      const Cable& cable = ball.cable(c);
      cable_a_[c] = cable.node_a, cable_b_[c] = cable.node_b;
      rest_length_[c] = cable.rest_length, stiffness_[c] = cable.stiffness;
    }
    for (int r = 0; r < kRods; ++r) {
      rod_a_[r] = ball.rod(r).node_a, rod_b_[r] = ball.rod(r).node_b;
      rod_length_[r] = ball.rod(r).length;
    }
    Positions start = ball.initial_positions();
    ProjectOntoRodLengths(ball, &start);  // what EquilibriumSolver::Solve does to the start
    for (int i = 0; i < kNodes; ++i) {
      for (int d = 0; d < 3; ++d) start_[i][d] = start(d, i);
    }
  }

  // `actuation`: one force per cable, N.
  Result Solve(const double* actuation) const {
    Result result;
    double (&x)[kNodes][3] = result.x;
    double v[kNodes][3] = {}, f[kNodes][3];
    std::memcpy(x, start_, sizeof x);
    const double kick = dt_ / mass_, tolerance_sq = tolerance_ * tolerance_;
    bool restart = true;
    double ke_previous = 0;
    for (int iteration = 0;; ++iteration) {
      std::memset(f, 0, sizeof f);
      for (int c = 0; c < kCables; ++c) {
        const int a = cable_a_[c], b = cable_b_[c];
        const double dx = x[b][0] - x[a][0], dy = x[b][1] - x[a][1], dz = x[b][2] - x[a][2];
        const double length = std::sqrt(dx * dx + dy * dy + dz * dz);
        const double stretch = length - rest_length_[c];
        const double tension = actuation[c] + (stretch > 0 ? stiffness_[c] * stretch : 0.0);
        if (length > 0) {
          const double scale = tension / length;
          f[a][0] += scale * dx, f[a][1] += scale * dy, f[a][2] += scale * dz;
          f[b][0] -= scale * dx, f[b][1] -= scale * dy, f[b][2] -= scale * dz;
        }
      }
      double worst_sq = 0;
      for (int r = 0; r < kRods; ++r) {
        const int a = rod_a_[r], b = rod_b_[r];
        double e[3] = {x[b][0] - x[a][0], x[b][1] - x[a][1], x[b][2] - x[a][2]};
        const double inv = 1.0 / std::sqrt(e[0] * e[0] + e[1] * e[1] + e[2] * e[2]);
        double compression = 0;
        for (int d = 0; d < 3; ++d) e[d] *= inv, compression += (f[a][d] - f[b][d]) * e[d];
        compression *= 0.5;
        double sa = 0, sb = 0;
        for (int d = 0; d < 3; ++d) {
          f[a][d] -= compression * e[d], f[b][d] += compression * e[d];
          sa += f[a][d] * f[a][d], sb += f[b][d] * f[b][d];
        }
        worst_sq = std::max({worst_sq, sa, sb});
      }
      result.iterations = iteration;
      if (worst_sq < tolerance_sq) {
        result.converged = true;
        return result;
      }
      if (!std::isfinite(worst_sq) || iteration == max_iterations_) return result;
      const double h = restart ? 0.5 * kick : kick;
      double ke = 0;
      for (int i = 0; i < kNodes; ++i) {
        for (int d = 0; d < 3; ++d) v[i][d] += h * f[i][d], ke += v[i][d] * v[i][d];
      }
      ke *= 0.5 * mass_;
      if (!restart && ke < ke_previous) {  // kinetic-energy peak: discard the step, restart
        std::memset(v, 0, sizeof v);
        restart = true;
        ke_previous = 0;
        continue;
      }
      for (int i = 0; i < kNodes; ++i) {
        for (int d = 0; d < 3; ++d) x[i][d] += dt_ * v[i][d];
      }
      for (int r = 0; r < kRods; ++r) {
        const int a = rod_a_[r], b = rod_b_[r];
        double e[3], mid[3];
        for (int d = 0; d < 3; ++d) e[d] = x[b][d] - x[a][d], mid[d] = 0.5 * (x[a][d] + x[b][d]);
        const double inv = 1.0 / std::sqrt(e[0] * e[0] + e[1] * e[1] + e[2] * e[2]);
        const double half = 0.5 * rod_length_[r];
        double axial = 0;
        for (int d = 0; d < 3; ++d) {
          e[d] *= inv;
          x[a][d] = mid[d] - half * e[d], x[b][d] = mid[d] + half * e[d];
          axial += (v[b][d] - v[a][d]) * e[d];
        }
        axial *= 0.5;
        for (int d = 0; d < 3; ++d) v[a][d] += axial * e[d], v[b][d] -= axial * e[d];
      }
      restart = false;
      ke_previous = ke;
    }
  }

 private:
  double dt_, mass_, tolerance_;
  int max_iterations_;
  int cable_a_[kCables], cable_b_[kCables];
  double rest_length_[kCables], stiffness_[kCables];
  int rod_a_[kRods], rod_b_[kRods];
  double rod_length_[kRods];
  double start_[kNodes][3];
};

// Delegates to `inner` and records every actuation vector it is asked to solve for.
class RecordingSolver : public EquilibriumSolver {
 public:
  explicit RecordingSolver(std::shared_ptr<const EquilibriumSolver> inner)
      : inner_(std::move(inner)) {}
  std::string Name() const override { return inner_->Name(); }
  std::vector<Eigen::VectorXd> Recorded() const {
    std::lock_guard<std::mutex> lock(mutex_);
    return recorded_;
  }

 protected:
  EquilibriumResult DoSolve(const Structure& structure, const Eigen::VectorXd& actuation,
                            const Positions& start, const SolveControl& control) const override {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      recorded_.push_back(actuation);
    }
    return inner_->Solve(structure, actuation,
                         {.start = start, .record_trace = control.record_trace});
  }

 private:
  std::shared_ptr<const EquilibriumSolver> inner_;
  mutable std::mutex mutex_;
  mutable std::vector<Eigen::VectorXd> recorded_;
};

// Wall and CPU times of repeated runs, s.
struct Times {
  std::vector<double> wall, cpu;
};

// The library against the plain loop on seed `seed` (one thread, rod clearance checked): checks
// the equilibria, then times both `repeat` times, interleaved. False (with a message) when an
// equilibrium differs.
bool CompareWithPlainLoop(const SearchProblem& problem, const MonteCarloEvolution& strategy,
                          const DynamicRelaxation& dr, int seed, int repeat, Times* library_s,
                          Times* plain_s, Times* batch_kernel_s, Times* single_kernel_s,
                          double* worst_distance, int* same_iterations, int* equilibria) {
  SearchProblem recording = problem;
  auto recorder = std::make_shared<RecordingSolver>(problem.solver);
  recording.solver = recorder;
  const RunOptions run{.seed = static_cast<std::uint64_t>(seed), .threads = 1};
  strategy.Run(recording, run);
  const std::vector<Eigen::VectorXd> forces = recorder->Recorded();
  const Structure& ball = *problem.structure;
  const PlainSixStrutRelaxation plain(ball, dr.options());
  *equilibria = static_cast<int>(forces.size());
  for (const Eigen::VectorXd& f : forces) {
    const EquilibriumResult library = dr.Solve(ball, f);
    const PlainSixStrutRelaxation::Result baseline = plain.Solve(f.data());
    Positions x(3, PlainSixStrutRelaxation::kNodes);
    for (int i = 0; i < x.cols(); ++i) x.col(i) << baseline.x[i][0], baseline.x[i][1], baseline.x[i][2];
    const double distance = (x - library.positions).colwise().norm().maxCoeff();
    const double residual = MaxResidualForce(ball, x, f);
    if (library.converged() != baseline.converged ||
        (library.converged() && !(distance < 1e-6 && residual < dr.options().residual_tolerance))) {
      std::printf("FAILED: the plain loop's equilibrium differs from the library's (seed %d): "
                  "%s; plain loop %s after %d iterations, node distance %g m, residual %g N\n",
                  seed, library.BriefReport().c_str(),
                  baseline.converged ? "converged" : "did not converge", baseline.iterations,
                  distance, residual);
      return false;
    }
    *worst_distance = std::max(*worst_distance, distance);
    *same_iterations += baseline.iterations == library.iterations;
  }
  // The kernel alone: the batch kernel on all the vectors, and the single kernel on each.
  Positions start = ball.initial_positions();
  ProjectOntoRodLengths(ball, &start);
  std::vector<const double*> pointers;
  std::vector<dr_internal::Problem> problems;  // one per vector, flattened before the timing
  for (const Eigen::VectorXd& f : forces) {
    pointers.push_back(f.data());
    problems.push_back(dr_internal::Flatten(ball, f));
  }
  const SolveControl control;
  std::vector<dr_internal::Outcome> batch_outcomes, single_outcomes(forces.size());
  std::vector<Positions> batch_positions, single_positions(forces.size());
  auto run_batch = [&] {
    dr_internal::RelaxBatch(problems.front(), dr.options(), start, pointers, control, 1,
                            &batch_outcomes, &batch_positions);
  };
  auto run_single = [&] {
    for (std::size_t k = 0; k < forces.size(); ++k) {
      single_outcomes[k] = dr_internal::RelaxProblem(problems[k], dr.options(), start, control,
                                                     nullptr, &single_positions[k]);
    }
  };
  run_batch();
  run_single();
  for (std::size_t k = 0; k < forces.size(); ++k) {
    const dr_internal::Outcome& a = batch_outcomes[k];
    const dr_internal::Outcome& b = single_outcomes[k];
    if (a.termination != b.termination || a.iterations != b.iterations ||
        !SameBits(a.residual, b.residual) ||
        std::memcmp(batch_positions[k].data(), single_positions[k].data(),
                    sizeof(double) * single_positions[k].size()) != 0) {
      std::printf("FAILED: the batch kernel's equilibrium %zu differs from the single kernel's "
                  "(seed %d)\n", k, seed);
      return false;
    }
  }
  auto timed = [](Times* times, auto&& body) {
    const std::clock_t c0 = std::clock();
    const auto start_time = std::chrono::steady_clock::now();
    body();
    times->wall.push_back(
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start_time).count());
    times->cpu.push_back(static_cast<double>(std::clock() - c0) / CLOCKS_PER_SEC);
  };
  double checksum = 0;  // keeps the timed plain solves from being optimised away
  for (int r = 0; r < repeat; ++r) {
    timed(batch_kernel_s, run_batch);
    timed(single_kernel_s, run_single);
    std::clock_t c0 = std::clock();
    library_s->wall.push_back(strategy.Run(problem, run).wall_time_s);
    library_s->cpu.push_back(static_cast<double>(std::clock() - c0) / CLOCKS_PER_SEC);
    c0 = std::clock();
    const auto start = std::chrono::steady_clock::now();
    for (const Eigen::VectorXd& f : forces) checksum += plain.Solve(f.data()).x[0][0];
    plain_s->wall.push_back(
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count());
    plain_s->cpu.push_back(static_cast<double>(std::clock() - c0) / CLOCKS_PER_SEC);
  }
  return std::isfinite(checksum);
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

  if (dr.rod_constraint == RodConstraint::kProjection) {
    problem.validity.check_rod_clearance = true;
    const auto& library_dr = static_cast<const DynamicRelaxation&>(*problem.solver);
    std::printf("Against the plain scalar loop for the six-strut ball (one thread, clearance "
                "checked; median of %d interleaved run(s) each; CPU: process CPU time, robust to "
                "a shared machine's preemptions):\n", repeat);
    std::printf("%4s %10s %9s %9s %8s %9s %9s %8s %10s %10s %8s %8s %9s %13s %14s\n", "seed",
                "equilibria", "lib_wall", "plain_wall", "x_wall", "lib_cpu", "plain_cpu", "x_cpu",
                "batch_cpu", "single_cpu", "x_batch", "x_single", "us_plain", "same_iters",
                "max_distance_m");
    double library_wall = 0, plain_wall = 0, library_cpu = 0, plain_cpu = 0;
    double batch_cpu = 0, single_cpu = 0;
    for (int seed = 1; seed <= seeds; ++seed) {
      Times library_s, plain_s, batch_s, single_s;
      double worst_distance = 0;
      int same_iterations = 0, equilibria = 0;
      if (!CompareWithPlainLoop(problem, strategy, library_dr, seed, repeat, &library_s, &plain_s,
                                &batch_s, &single_s, &worst_distance, &same_iterations,
                                &equilibria)) {
        return 1;
      }
      const double lw = bench::Median(library_s.wall), pw = bench::Median(plain_s.wall);
      const double lc = bench::Median(library_s.cpu), pc = bench::Median(plain_s.cpu);
      const double bc = bench::Median(batch_s.cpu), sc = bench::Median(single_s.cpu);
      library_wall += lw, plain_wall += pw, library_cpu += lc, plain_cpu += pc;
      batch_cpu += bc, single_cpu += sc;
      std::printf("%4d %10d %9.4f %9.4f %8.3f %9.4f %9.4f %8.3f %10.4f %10.4f %8.3f %8.3f %9.1f "
                  "%6d/%-6d %14.2e\n",
                  seed, equilibria, lw, pw, lw / pw, lc, pc, lc / pc, bc, sc, bc / pc, sc / pc,
                  1e6 * pc / equilibria, same_iterations, equilibria, worst_distance);
    }
    const dr_internal::KernelIsa isa = dr_internal::BestKernelIsa();
    std::printf("  the paper's experiment on the library (kernel %s, batches of %d lanes): x%.3f "
                "the plain loop's CPU time (%.4f s against %.4f s), x%.3f its wall time, over %d "
                "seed(s)\n",
                dr_internal::ToString(isa), dr_internal::BatchLanes(isa), library_cpu / plain_cpu,
                library_cpu, plain_cpu, library_wall / plain_wall, seeds);
    std::printf("  the kernel alone: batch x%.3f the plain loop's CPU time (%.4f s), single "
                "x%.3f (%.4f s); the experiment less the batch kernel: %.4f s (x%.3f)\n\n",
                batch_cpu / plain_cpu, batch_cpu, single_cpu / plain_cpu, single_cpu,
                library_cpu - batch_cpu, (library_cpu - batch_cpu) / plain_cpu);
  }
  std::printf("All results bit-identical across thread counts.\n");
  return 0;
}

}  // namespace
}  // namespace tensegrity

int main(int argc, char** argv) {
  return tensegrity::bench::RunMain("paper_reproduction_benchmark", tensegrity::Main, argc, argv);
}
