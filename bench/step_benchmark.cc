// The cost of the step checks (src/step) on the six-strut ball: the reachability check (the ramp
// from the expanded octahedron by path following, with the tipping point and the margins along
// it) and the sampled robustness check (each sample re-solved along the ramp), against a baseline
// measured in the same run (thread CPU time): one Newton solve of the same forces from the
// icosahedron. Every timed check is first verified: the ramp must end on the solver's equilibrium
// for the smooth steps and the robust score at zero error must equal the nominal one.
//
// Usage: step_benchmark [--repeats N] [--samples S] [--actuator-error D] [--forces FILE ...]
//   --forces FILE: a forces or search-result file (several allowed); without it, the built-in
//   steps below. Prints one line per step and the timing table (one thread, CPU time).
// CI smoke run: step_benchmark --repeats 2 --samples 10
#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <ctime>
#include <iostream>
#include <string>
#include <vector>

#include "formfind/model_json.h"
#include "formfind/structure.h"
#include "optim/newton_solver.h"
#include "step/step_check.h"

namespace tensegrity {
namespace {

// CPU time of this thread: the machine may be shared, and every check here runs on one thread.
struct Clock {
  using time_point = double;
  static double now() {
    timespec t{};
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t);
    return static_cast<double>(t.tv_sec) + 1e-9 * static_cast<double>(t.tv_nsec);
  }
};

double Seconds(double t0) { return Clock::now() - t0; }

double Median(std::vector<double> v) {
  if (v.empty()) return std::numeric_limits<double>::quiet_NaN();
  std::sort(v.begin(), v.end());
  const std::size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

// Built-in steps: a paper-style answer (crosses zero smoothly) and a uniform actuation.
std::vector<std::pair<std::string, Eigen::VectorXd>> BuiltInSteps() {
  std::vector<std::pair<std::string, Eigen::VectorXd>> steps;
  steps.emplace_back("uniform 10 N", Eigen::VectorXd::Constant(24, 10.0));
  Eigen::VectorXd one_face = Eigen::VectorXd::Constant(24, 2.0);
  for (int c : {0, 1, 2, 3, 4, 5}) one_face[c] = 30.0;
  steps.emplace_back("six cables at 30 N", one_face);
  return steps;
}

int Main(int argc, char** argv) {
  int repeats = 20, samples = 200;
  double actuator_error = 2.0;
  std::vector<std::string> files;
  for (int i = 1; i < argc; ++i) {
    const std::string arg = argv[i];
    auto next = [&]() -> std::string {
      if (i + 1 >= argc) throw std::invalid_argument(arg + " needs a value");
      return argv[++i];
    };
    if (arg == "--repeats")
      repeats = std::stoi(next());
    else if (arg == "--samples")
      samples = std::stoi(next());
    else if (arg == "--actuator-error")
      actuator_error = std::stod(next());
    else if (arg == "--forces")
      files.push_back(next());
    else
      throw std::invalid_argument("unknown argument " + arg);
  }
  if (repeats < 1 || samples < 0) throw std::invalid_argument("--repeats >= 1, --samples >= 0");
  const Structure ball = SixStrutBall();
  std::vector<std::pair<std::string, Eigen::VectorXd>> steps;
  for (const std::string& file : files)
    steps.emplace_back(file, LoadForcesJson(file, ball.num_cables()));
  if (steps.empty()) steps = BuiltInSteps();

  const NewtonSolver newton;
  const StepChecker reach(ball, {.check_robustness = false});
  const StepChecker robust(ball,
                           {.check_standing = false,
                            .check_reachability = false,
                            .robustness = {.actuator_error = actuator_error, .samples = samples}});
  const StepChecker zero(ball, {.check_standing = false,
                                .check_reachability = false,
                                .robustness = {.actuator_error = 0.0, .samples = 3}});
  std::printf("%-28s %9s %9s %7s %9s %9s %9s %9s %9s %8s %9s %9s\n", "step", "score_m", "reach_m",
              "tip_at", "slope_m", "margin", "gap_m", "bound_m", "p95_m", "valid", "newton_ms",
              "reach_ms");
  std::vector<double> ratios_reach, ratios_robust, reach_ms_all, robust_ms_all;
  for (const auto& [name, forces] : steps) {
    const EquilibriumResult eq = newton.Solve(ball, forces);
    if (!eq.converged()) {
      std::printf("%-28s Newton did not converge: %s\n", name.c_str(), eq.message.c_str());
      continue;
    }
    std::vector<double> newton_s, reach_s, robust_s;
    StepReport r, rr;
    for (int k = 0; k < repeats; ++k) {
      double t0 = Clock::now();
      const EquilibriumResult again = newton.Solve(ball, forces);
      newton_s.push_back(Seconds(t0));
      if (!again.converged()) return 1;
      t0 = Clock::now();
      r = reach.Check(forces, eq.positions);
      reach_s.push_back(Seconds(t0));
    }
    const int robust_repeats = std::max(1, repeats / 10);
    for (int k = 0; k < robust_repeats && samples > 0; ++k) {
      const double t0 = Clock::now();
      rr = robust.Check(forces, eq.positions);
      robust_s.push_back(Seconds(t0));
    }
    // Verification before reporting: a smooth ramp ends on the solver's equilibrium; zero error
    // gives the nominal score.
    if (r.snaps == 0 && r.path_steps > 0 && !(r.branch_distance <= 1e-4)) {
      std::fprintf(stderr, "%s: smooth ramp ends %g m from Newton's answer\n", name.c_str(),
                   r.branch_distance);
      return 1;
    }
    const StepReport z = zero.Check(forces, eq.positions);
    if (r.snaps == 0 && std::abs(z.robust_p95 - z.score) > 1e-7) {
      std::fprintf(stderr, "%s: robust score at zero error %g != nominal %g\n", name.c_str(),
                   z.robust_p95, z.score);
      return 1;
    }
    const double newton_ms = 1e3 * Median(newton_s), reach_ms = 1e3 * Median(reach_s);
    const double robust_ms = 1e3 * Median(robust_s);
    std::printf("%-28s %9.4f %9.4f %7.4f %9.4f %9.1f %9.4f %9.4f %9.4f %8.2f %9.3f %9.3f\n",
                name.substr(std::max<int>(0, static_cast<int>(name.size()) - 28)).c_str(), r.score,
                r.reachable_score, r.tipping_fraction, r.tipping_slope, r.path_min_stability_margin,
                r.path_min_rod_gap, rr.robust_bound, rr.robust_p95, rr.robust_valid_fraction,
                newton_ms, reach_ms);
    if (!r.passed) std::printf("    fails: %s\n", r.Reason().c_str());
    std::printf(
        "    path: %d steps (%d rejected), %d corrector iterations, %d snaps (largest %.4f m, fold "
        "at %.4f)"
        "; robust: median %.4f m, worst %.4f m, corner %.4f m, same edge %.2f, "
        "linearisation error %.2g m, %.2f ms for %d samples\n",
        r.path_steps, r.path_rejected_steps, r.path_corrector_iterations, r.snaps, r.snap_jump,
        r.fold_fraction, rr.robust_median, rr.robust_worst, rr.robust_corner_score,
        rr.robust_same_edge_fraction, rr.robust_linearisation_error, robust_ms, samples);
    ratios_reach.push_back(reach_ms / newton_ms);
    if (samples > 0) ratios_robust.push_back(robust_ms / newton_ms);
    reach_ms_all.push_back(reach_ms);
    if (samples > 0) robust_ms_all.push_back(robust_ms);
  }
  std::printf(
      "\nmedian over steps (one thread, CPU time): reachability %.3f ms (%.1f x one Newton solve), "
      "robustness with %d samples %.2f ms (%.1f x)\n",
      Median(reach_ms_all), Median(ratios_reach), samples, Median(robust_ms_all),
      Median(ratios_robust));
  return 0;
}

}  // namespace
}  // namespace tensegrity

int main(int argc, char** argv) {
  try {
    return tensegrity::Main(argc, argv);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "step_benchmark: %s\n", e.what());
    return 2;
  }
}
