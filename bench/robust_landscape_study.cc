// How deep can the robust score of one step of the six-strut ball go inside the actuator range
// (issue 10's target: sampled 95th percentile <= -0.05 m at D = 2 N)? A wider search than the
// strategies' 2,000 solves, in two stages:
//
//  1. Screen (cheap: no robust samples): bang-bang patterns (every force f_min or f_max). Each
//     pattern is solved once (Newton from the regular icosahedron); when valid (converged, rods
//     clear, and the step checks: standing, reached by the ramp from the expanded octahedron
//     without a snap, rods clear and standing along it) every pair p gets the first-order
//     estimate of the 95th percentile of its distance under uniform +-D actuator errors clipped
//     at f_min: d_p + sum_c g_pc mu_c + 1.645 sqrt(sum_c g_pc^2 var_c), with g_p the exact adjoint
//     gradient and mu_c, var_c the mean and variance of the clipped error of cable c; the
//     pattern's estimate is the best pair's. Random patterns (each force f_max with probability
//     --p-max) are climbed by best-improvement single flips on the estimate until none improves.
//  2. Polish: the best distinct climbed patterns (and, with --random-starts K, K random
//     bang-bang patterns as a control) each start nlopt:LD_SLSQP on the cvar robust form with
//     every step check on (the problem of `tensegrity search --solver newton --objective robust
//     --robust-form cvar --actuator-error D`), --budget solves per start; the answer's sampled
//     check: 200 ramps from the expanded octahedron, uniform +-D errors, sample seed 1 (as
//     strategy_benchmark's robust table).
//
// Writes under --out (default robust_landscape/): screen.csv (every climbed local optimum:
// estimate, nominal score, pair, forces) and polish.csv (per start: the start's estimate, the
// answer's nominal score, CVaR objective, p95, valid p95, valid fraction, forces at the bounds,
// forces), and prints the best.
//
// Usage: robust_landscape_study [--climbs K] [--p-max P] [--seed S] [--polish T]
//          [--random-starts K] [--budget B] [--actuator-error D] [--stiffness-error S]
//          [--rest-length-error R] [--jump-first-order] [--threads T] [--out DIR]
//          [--starts-file FILE]   (polish the forces of FILE instead: one start per line, 24
//                                  comma-separated forces; no screening)
// CI smoke run: robust_landscape_study --climbs 1 --polish 1 --budget 12 --out /tmp/landscape
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <iostream>
#include <limits>
#include <memory>
#include <random>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include "bench_util.h"
#include "formfind/evaluation.h"
#include "formfind/structure.h"
#include "optim/equilibrium_solvers.h"
#include "optim/implicit_gradient.h"
#include "search/nlopt_strategy.h"
#include "search/problem.h"
#include "step/step_check.h"

namespace tensegrity {
namespace {

struct Args {
  int climbs = 40;
  double p_max = 0.5;
  std::uint64_t seed = 1;
  int polish = 10;
  int random_starts = 0;
  int budget = 400;
  double actuator_error = 2.0;
  double stiffness_error = 0.0;    // relative: the cvar objective's and the judge's box
  double rest_length_error = 0.0;  // relative: likewise
  bool jump_first_order = false;   // SearchProblem::robust_jump_first_order
  int threads = 1;
  std::string out = "robust_landscape";
  std::string starts_file;
};

Args ParseArgs(int argc, char** argv) {
  Args args;
  bench::ForEachFlag(argc, argv, "bench/robust_landscape_study.cc",
                     [&](const std::string& flag, const auto& value) {
    if (flag == "--climbs") {
      args.climbs = std::stoi(value());
    } else if (flag == "--p-max") {
      args.p_max = std::stod(value());
    } else if (flag == "--seed") {
      args.seed = std::stoull(value());
    } else if (flag == "--polish") {
      args.polish = std::stoi(value());
    } else if (flag == "--random-starts") {
      args.random_starts = std::stoi(value());
    } else if (flag == "--budget") {
      args.budget = std::stoi(value());
    } else if (flag == "--actuator-error") {
      args.actuator_error = std::stod(value());
    } else if (flag == "--stiffness-error") {
      args.stiffness_error = std::stod(value());
    } else if (flag == "--rest-length-error") {
      args.rest_length_error = std::stod(value());
    } else if (flag == "--jump-first-order") {
      args.jump_first_order = true;
    } else if (flag == "--threads") {
      args.threads = std::stoi(value());
    } else if (flag == "--out") {
      args.out = value();
    } else if (flag == "--starts-file") {
      args.starts_file = value();
    } else {
      return false;
    }
    return true;
  });
  return args;
}

// Mean and variance of max(delta, -f), delta uniform in [-d, d] (the clipped actuator error of a
// cable commanded f >= 0).
void ClippedErrorMoments(double f, double d, double* mean, double* variance) {
  if (d == 0) {
    *mean = *variance = 0;
    return;
  }
  const double a = std::min(f, d);  // the clip acts on [-d, -a]
  const double m1 = (-a * (d - a) + 0.5 * (d * d - a * a)) / (2 * d);
  const double m2 = (a * a * (d - a) + (d * d * d + a * a * a) / 3) / (2 * d);
  *mean = m1;
  *variance = std::max(0.0, m2 - m1 * m1);
}

struct Screened {
  bool valid = false;
  double estimate = std::numeric_limits<double>::infinity();  // first-order p95, m
  double nominal = std::numeric_limits<double>::quiet_NaN();
  int pair = -1;
};

// Stage 1's estimate of one force vector (all cables actuated).
Screened Screen(const SearchProblem& problem, const Eigen::VectorXd& forces, double d,
                double min_height) {
  Screened out;
  const CandidateEvaluation candidate = EvaluateCandidate(problem, forces);
  if (!candidate.valid) return out;
  const Structure& structure = *problem.structure;
  const Evaluation& e = candidate.evaluation;
  try {
    const EquilibriumSensitivity sensitivity(structure, forces, candidate.equilibrium.positions);
    if (!sensitivity.nonsingular() || sensitivity.stability() != Stability::kStable) return out;
    std::vector<EdgeDistanceFunction> functions;
    const int faces = static_cast<int>(structure.closed_faces().size());
    for (int f = 0; f < faces; ++f) {
      for (int k = 0; k < 3; ++k) functions.emplace_back(f, k);
    }
    std::vector<const PositionFunction*> pointers;
    for (const auto& f : functions) pointers.push_back(&f);
    const Eigen::MatrixXd g = sensitivity.Gradients(pointers);
    Eigen::VectorXd mean(forces.size()), variance(forces.size());
    for (int c = 0; c < forces.size(); ++c) ClippedErrorMoments(forces[c], d, &mean[c], &variance[c]);
    for (int p = 0; p < g.cols(); ++p) {
      const double value = e.distances[p] + g.col(p).dot(mean) +
                           1.645 * std::sqrt(g.col(p).cwiseAbs2().dot(variance));
      if (value < out.estimate) {
        out.estimate = value;
        out.pair = p;
      }
    }
  } catch (const std::invalid_argument&) {
    return out;
  }
  const StandingResult standing =
      CheckStanding(structure, candidate.equilibrium.positions, out.pair / 3, min_height);
  if (!standing.standing) {
    out.estimate = std::numeric_limits<double>::infinity();
    return out;
  }
  out.valid = true;
  out.nominal = e.score;
  return out;
}

std::string Forces(const Eigen::VectorXd& f) {
  std::ostringstream os;
  os.precision(10);
  for (int c = 0; c < f.size(); ++c) os << (c ? "," : "") << f[c];
  return os.str();
}

std::string Key(const Eigen::VectorXd& f) {
  std::string key;
  for (int c = 0; c < f.size(); ++c) key += f[c] > 0 ? '1' : '0';
  return key;
}

int Main(int argc, char** argv) {
  const Args args = ParseArgs(argc, argv);
  auto structure = std::make_shared<const Structure>(SixStrutBall());
  const int n = structure->num_cables();
  SearchProblem base;
  base.structure = structure;
  base.solver = MakeEquilibriumSolver("newton");
  base.force_min = 0.0;
  base.force_max = 45.0;
  base.validity.check_rod_clearance = true;
  // The screen's candidates pass the step checks too (standing, the ramp from the expanded
  // octahedron reaches them without a snap): Newton from the icosahedron finds equilibria far
  // deeper (nominal -0.35 m) that no ramp reaches.
  base.step_checker = std::make_shared<const StepChecker>(
      *structure, StepCheckOptions{.check_robustness = false});
  std::string why;
  if (!base.IsValid(&why)) throw std::invalid_argument(why);
  double min_height = 0;
  for (const Rod& rod : structure->rods()) min_height = std::max(min_height, rod.radius);
  std::filesystem::create_directories(args.out);

  // ---- Stage 1: screen and climb ---------------------------------------------------------------
  struct Optimum {
    Eigen::VectorXd forces;
    Screened screened;
  };
  std::vector<Optimum> optima;
  std::mt19937_64 rng(args.seed);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  long screens = 0;
  std::ofstream screen_csv(args.out + "/screen.csv");
  screen_csv << "climb,estimate_m,nominal_m,pair,flips,at_max,forces\n";
  screen_csv.precision(8);
  for (int k = 0; k < args.climbs; ++k) {
    Eigen::VectorXd x(n);
    for (int c = 0; c < n; ++c) x[c] = unit(rng) < args.p_max ? base.force_max : base.force_min;
    Screened current = Screen(base, x, args.actuator_error, min_height);
    ++screens;
    int flips = 0;
    for (;;) {
      Screened best_next = current;
      int best_c = -1;
      for (int c = 0; c < n; ++c) {
        Eigen::VectorXd y = x;
        y[c] = y[c] > base.force_min ? base.force_min : base.force_max;
        const Screened s = Screen(base, y, args.actuator_error, min_height);
        ++screens;
        if (s.estimate < best_next.estimate) {
          best_next = s;
          best_c = c;
        }
      }
      if (best_c < 0) break;
      x[best_c] = x[best_c] > base.force_min ? base.force_min : base.force_max;
      current = best_next;
      ++flips;
    }
    int at_max = 0;
    for (int c = 0; c < n; ++c) at_max += x[c] > base.force_min ? 1 : 0;
    screen_csv << k << "," << current.estimate << "," << current.nominal << "," << current.pair
               << "," << flips << "," << at_max << ",\"" << Forces(x) << "\"\n";
    std::cerr << "climb " << k << ": estimate " << current.estimate << " m, nominal "
              << current.nominal << " m, " << flips << " flips, " << at_max << " at f_max\n";
    if (current.valid) optima.push_back({x, current});
  }
  std::stable_sort(optima.begin(), optima.end(), [](const Optimum& a, const Optimum& b) {
    return a.screened.estimate < b.screened.estimate;
  });
  // Distinct patterns (a climb that ends where another did counts once).
  std::vector<Optimum> distinct;
  std::set<std::string> seen;
  for (const Optimum& o : optima) {
    if (seen.insert(Key(o.forces)).second) distinct.push_back(o);
  }
  std::cerr << screens << " screening solves, " << distinct.size() << " distinct local optima\n";

  // ---- Stage 2: SLSQP on the cvar form from the best starts -------------------------------------
  struct Start {
    std::string kind;
    Eigen::VectorXd forces;
    double estimate = std::numeric_limits<double>::quiet_NaN();
  };
  std::vector<Start> starts;
  if (!args.starts_file.empty()) {
    std::ifstream in(args.starts_file);
    if (!in) throw std::invalid_argument("--starts-file '" + args.starts_file + "': cannot read");
    std::string line;
    while (std::getline(in, line)) {
      std::vector<std::string> items = bench::Split(line);
      if (static_cast<int>(items.size()) != n) continue;
      Eigen::VectorXd f(n);
      for (int c = 0; c < n; ++c) f[c] = std::stod(items[c]);
      starts.push_back({"file", f});
    }
  }
  for (int i = 0; i < std::min<int>(args.polish, static_cast<int>(distinct.size())); ++i) {
    starts.push_back({"climbed", distinct[i].forces, distinct[i].screened.estimate});
  }
  for (int i = 0; i < args.random_starts; ++i) {
    Eigen::VectorXd x(n);
    for (int c = 0; c < n; ++c) x[c] = unit(rng) < args.p_max ? base.force_max : base.force_min;
    starts.push_back({"random", x});
  }

  SearchProblem problem = base;
  problem.step_checker = std::make_shared<const StepChecker>(
      *structure, StepCheckOptions{.robustness = {.samples = 0}});  // as the CLI's search
  problem.objective_kind = ObjectiveKind::kRobust;
  problem.objective_actuator_error = args.actuator_error;
  problem.objective_stiffness_error = args.stiffness_error;
  problem.objective_rest_length_error = args.rest_length_error;
  problem.robust_form = RobustForm::kCvar;
  problem.robust_jump_first_order = args.jump_first_order;
  if (!problem.IsValid(&why)) throw std::invalid_argument(why);
  const StepChecker judge(*structure,
                          StepCheckOptions{.check_standing = false,
                                           .check_reachability = false,
                                           .robustness = {.actuator_error = args.actuator_error,
                                                          .stiffness_error = args.stiffness_error,
                                                          .rest_length_error =
                                                              args.rest_length_error,
                                                          .samples = 200,
                                                          .threads = args.threads}});
  std::ofstream polish_csv(args.out + "/polish.csv");
  polish_csv << "start,kind,start_estimate_m,nominal_m,cvar_m,p95_m,valid_p95_m,valid_fraction,"
                "at_bounds,solves,forces\n";
  polish_csv.precision(8);
  double best_p95 = std::numeric_limits<double>::infinity();
  for (size_t i = 0; i < starts.size(); ++i) {
    {
      const CandidateEvaluation at_start = EvaluateCandidate(problem, starts[i].forces);
      std::cerr << "start " << i << ": nominal " << at_start.evaluation.score << " m, rod gap "
                << at_start.clearance.gap << " m, "
                << (at_start.valid ? "valid, cvar " + std::to_string(at_start.objective_value)
                                   : "invalid: " + at_start.invalid_reason)
                << "\n";
      const CandidateEvaluation screened = EvaluateCandidate(base, starts[i].forces);
      if (screened.valid && screened.step) {
        const StepReport& st = *screened.step;
        std::cerr << "start " << i << " step: standing height " << st.min_node_height
                  << " m, path margin " << st.path_min_stability_margin << " N/m, path rod gap "
                  << st.path_min_rod_gap << " m, path node height " << st.path_min_node_height
                  << " m, snaps " << st.snaps << ", tips at " << st.tipping_fraction
                  << ", margin at answer " << st.stability_margin << " N/m\n";
      }
      if (screened.valid) {
        const StepReport report =
            judge.Check(problem.FullActuation(starts[i].forces), screened.equilibrium.positions);
        std::cerr << "start " << i << " itself: p95 " << report.robust_p95 << " m, valid p95 "
                  << report.robust_valid_p95 << " m, valid fraction "
                  << report.robust_valid_fraction << ", median " << report.robust_median
                  << " m, same edge " << report.robust_same_edge_fraction << "\n";
      }
    }
    NloptStrategyOptions options;
    options.initial_starts = {starts[i].forces};
    options.starts = 1;
    const NloptStrategy slsqp(NloptAlgorithm::kSlsqp, options);
    const SearchResult r = slsqp.Run(
        problem, {.seed = args.seed + i, .threads = args.threads, .max_evaluations = args.budget});
    double p95 = std::numeric_limits<double>::infinity(), valid_p95 = p95, valid_fraction = 0;
    int at_bounds = 0;
    if (r.found()) {
      const StepReport report =
          judge.Check(problem.FullActuation(r.best.forces), r.best.equilibrium.positions);
      p95 = report.robust_p95;
      valid_p95 = report.robust_valid_p95;
      // Why samples are invalid: a snap (or an incomplete ramp) or rods too close on the way.
      const std::vector<RobustSample> samples = judge.RobustSamples(
          problem.FullActuation(r.best.forces), r.best.equilibrium.positions, true);
      int snapped = 0, rods = 0;
      for (const RobustSample& sample : samples) {
        if (!sample.smooth) {
          ++snapped;
        } else if (!sample.valid) {
          ++rods;
        }
      }
      if (snapped > 0) {
        // The snaps themselves: ramps with 20 uniform actuator errors of our own, the largest
        // jump and where the branch ended.
        std::mt19937_64 draws(7);
        std::uniform_real_distribution<double> error(-args.actuator_error, args.actuator_error);
        for (int k = 0; k < 20; ++k) {
          Eigen::VectorXd f = problem.FullActuation(r.best.forces);
          for (int c = 0; c < n; ++c) f[c] = std::max(base.force_min, f[c] + error(draws));
          const RampResult path = FollowRamp(*structure, judge.start_actuation(),
                                             judge.start_positions(), f);
          if (path.snaps.empty()) continue;
          std::cerr << "  ramp " << k << ": " << path.snaps.size() << " snaps, first at "
                    << path.snaps.front().fraction << " jump " << path.snaps.front().jump
                    << " m, score " << path.snaps.front().score_before << " -> "
                    << path.snaps.front().score_after << ", end score "
                    << path.end_evaluation.score << " m\n";
        }
      }
      std::cerr << "start " << i << " answer: " << snapped << " of " << samples.size()
                << " samples snap or do not complete, " << rods
                << " smooth but rods too close on the way; rod gap at the answer "
                << r.best.clearance.gap << " m\n";
      valid_fraction = report.robust_valid_fraction;
      for (int c = 0; c < n; ++c) {
        at_bounds += (r.best.forces[c] == base.force_min || r.best.forces[c] == base.force_max);
      }
      best_p95 = std::min(best_p95, p95);
    }
    polish_csv << i << "," << starts[i].kind << "," << starts[i].estimate << ","
               << (r.found() ? r.best.evaluation.score : NAN) << ","
               << (r.found() ? r.best.objective_value : NAN) << "," << p95 << "," << valid_p95
               << "," << valid_fraction << "," << at_bounds << "," << r.evaluations << ",\""
               << (r.found() ? Forces(r.best.forces) : "") << "\"\n";
    polish_csv.flush();
    std::cerr << "start " << i << " (" << starts[i].kind << ", estimate " << starts[i].estimate
              << "): nominal " << (r.found() ? r.best.evaluation.score : NAN) << " m, cvar "
              << (r.found() ? r.best.objective_value : NAN) << " m, p95 " << p95
              << " m, valid p95 " << valid_p95 << " m, " << at_bounds << " at bounds\n";
  }
  std::printf("%ld screening solves; %zu distinct climbed optima; best estimate %.4f m; "
              "%zu polished starts, best p95 %.4f m\n",
              screens, distinct.size(),
              distinct.empty() ? NAN : distinct.front().screened.estimate, starts.size(),
              best_p95);
  return 0;
}

}  // namespace
}  // namespace tensegrity

int main(int argc, char** argv) {
  return tensegrity::bench::RunMain("robust_landscape_study", tensegrity::Main, argc, argv);
}
