// Compares the search strategies on the paper's problem: the six-strut ball with Table 1's
// parameters, forces in [0, 45] N, rod radius 6.35 mm with the rods' clearance checked, all 24
// (face, edge) pairs. For each strategy and seed it runs one search with a budget of equilibrium
// solves (default 2,000, the paper's 20 × 100), and reports the best valid score, the wall time,
// the solves needed to reach each target score (default −0.03 m and −0.05 m), and the best score
// after 500 solves. Before reporting, every answer is checked: re-solved from scratch, it must be
// valid, with the same score (the program fails otherwise).
//
// Writes, under --out (default strategy_benchmark/):
//   curves.csv   strategy,seed,solves,time_s,best_score  (best valid score after each solve; time
//                since the run started when that solve finished; one thread: exact order)
//   summary.csv  one row per run; summary.json the same plus the per-strategy table.
// scripts/plot_strategies.py plots the curves.
//
// Usage: strategy_benchmark [--budget N] [--seeds K] [--first-seed S]
//          [--strategies a,b,...] [--solver newton|dr] [--threads T] [--rod-radius R]
//          [--targets -0.03,-0.05] [--checkpoint 500] [--out DIR]
//          [--min-cable-length L] [--max-cable-length L] [--min-rod-clearance G] [--step-checks]
//          [--objective nominal|robust|tipping] [--actuator-error D] [--robust-scenarios K]
//          [--robust-form scenario|cvar|linearised] [--robust-cvar-samples N]
//          [--robust-cvar-tail A] [--polish-solves P] [--stiffness-error S]
//          [--rest-length-error R] [--objective-actuator-error-only] [--vertex-starts]
//          [--starts-per-round K] [--robust-max-jump J] [--robust-jump-first-order]
// --step-checks: every candidate must pass the executable-step checks (standing, reachability
//   along the ramp from the expanded octahedron); each answer's robust score (95th percentile of
//   200 ramps with uniform actuator errors of +-1, 2, 3 N) is reported per strategy, and the same
//   percentile with every invalid sample (a snap, rods too close) counted as +inf ("valid p95"),
//   and whether the answer lands and stands: the landing's viability under the paper robot's
//   masses (six-strut-berkeley's estimates under 9.81 m/s^2, what `search --verify dynamics`
//   simulates and `search` checks by default; step/landing_prediction.h), per strategy the
//   number of answers predicted to fold after they land.
// --objective robust: every strategy minimises the scenario form of the robust score (the worst
//   of the nominal forces and K fixed corners of the +-D box, default D = 2 N, K = 8, exact
//   gradients); the curves and the solves to the targets are then of the robust value.
//   --robust-form cvar: the mean of the worst A (default 0.05) of N (default 64) fixed uniform
//   samples of the box instead (search/problem.h, RobustForm::kCvar).
// --stiffness-error S, --rest-length-error R (relative, default 0): the box of the robust
//   objective (search/problem.h) and of every sampled check gets these stiffness and rest-length
//   errors too; --objective-actuator-error-only keeps them in the sampled checks only.
// --vertex-starts: the nlopt:* strategies start at random vertices of the force box, each climbed
//   by single-cable flips (NloptStrategyOptions::vertex_starts); --starts-per-round K their
//   starts_per_round.
// --robust-max-jump J: a scenario or sample further than J (m, default 0.05) from the candidate's
//   shape makes it invalid (SearchProblem::robust_scenario_max_jump); --robust-jump-first-order
//   measures it from the sample's first-order prediction (robust_jump_first_order).
// --polish-solves P: the strategy gets budget − P solves, then its answer is polished by vertex
//   flips (each cable in turn set to the other end of [f_min, f_max], the first flip that lowers
//   the objective kept, sweeps until none does or P solves are spent); the robust checks and the
//   tables are of the polished answer.
// Every run also counts which check rejects how many of its candidates (one candidate can fail
// several): rejections.csv and the rejection table (fractions of all candidates solved).
// CI smoke run: strategy_benchmark --budget 40 --seeds 1 --out /tmp/strategy_smoke
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <iostream>
#include <limits>
#include <memory>
#include <mutex>
#include <optional>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "formfind/robot_presets.h"
#include "formfind/structure.h"
#include "optim/equilibrium_solvers.h"
#include "search/strategy_registry.h"
#include "bench_util.h"
#include "step/step_check.h"

namespace tensegrity {
namespace {

using bench::Median;
using bench::Number;
using bench::Split;

using Clock = std::chrono::steady_clock;

// Forwards to another solver and records when each solve finished (thread-safe).
class TimedSolver : public EquilibriumSolver {
 public:
  explicit TimedSolver(std::shared_ptr<const EquilibriumSolver> inner) : inner_(std::move(inner)) {}
  std::string Name() const override { return inner_->Name(); }
  void Reset() {
    std::lock_guard<std::mutex> lock(mutex_);
    t0_ = Clock::now();
    times_.clear();
  }
  std::vector<double> times() const {
    std::lock_guard<std::mutex> lock(mutex_);
    return times_;
  }

 protected:
  EquilibriumResult DoSolve(const Structure& structure, const Eigen::VectorXd& actuation,
                            const Positions& start, const SolveControl& control) const override {
    SolveOptions options;
    options.start = start;
    options.record_trace = control.record_trace;
    if (control.has_deadline()) options.time_limit_s = std::max(1e-9, control.SecondsLeft());
    EquilibriumResult result = inner_->Solve(structure, actuation, options);
    std::lock_guard<std::mutex> lock(mutex_);
    times_.push_back(std::chrono::duration<double>(Clock::now() - t0_).count());
    return result;
  }

 private:
  std::shared_ptr<const EquilibriumSolver> inner_;
  mutable std::mutex mutex_;
  mutable std::vector<double> times_;
  Clock::time_point t0_ = Clock::now();
};

struct Args {
  int budget = 2000;
  int seeds = 5;
  int first_seed = 1;
  std::vector<std::string> strategies = {"evolution",      "cmaes",         "nlopt:LD_SLSQP",
                                         "nlopt:LD_MMA",   "nlopt:LD_CCSAQ", "nlopt:LN_COBYLA",
                                         "nlopt:LN_BOBYQA", "ipopt"};
  bool strategies_given = false;
  std::string solver = "newton";
  int threads = 1;
  double rod_radius = 0.00635;
  std::vector<double> targets = {-0.03, -0.05};
  int checkpoint = 500;
  std::string out = "strategy_benchmark";
  // Optional validity limits beyond the rods' radii (NaN: unbounded stroke), m.
  double min_cable_length = std::numeric_limits<double>::quiet_NaN();
  double max_cable_length = std::numeric_limits<double>::quiet_NaN();
  double min_rod_clearance = 0.0;
  // Executable-step checks (step/step_check.h) on every candidate, and the answer's sampled
  // robust score (200 samples, 95th percentile) for each of these actuator errors, N.
  bool step_checks = false;
  std::vector<double> robust_errors = {1.0, 2.0, 3.0};
  // What the strategies minimise (search/problem.h) and, for robust, the box and its corners.
  std::string objective = "nominal";
  double actuator_error = 2.0;
  bool vertex_starts = false;      // nlopt:*: NloptStrategyOptions::vertex_starts
  bool objective_actuator_error_only = false;  // the objective without the structure errors
  int starts_per_round = 0;        // nlopt:*: 0 = the strategy's own
  double stiffness_error = 0.0;    // relative, objective and sampled checks
  double rest_length_error = 0.0;  // relative, objective and sampled checks
  int robust_scenarios = 8;
  std::string robust_form = "scenario";
  int robust_cvar_samples = 64;
  double robust_cvar_tail = 0.05;
  double robust_max_jump = 0.05;  // SearchProblem::robust_scenario_max_jump, m
  bool robust_jump_first_order = false;  // SearchProblem::robust_jump_first_order
  int polish_solves = 0;
};

Args ParseArgs(int argc, char** argv) {
  Args args;
  bench::ForEachFlag(argc, argv, "bench/strategy_benchmark.cc", [&](const std::string& flag, const auto& value) {
    if (flag == "--step-checks") {
      args.step_checks = true;
      return true;
    }
    if (flag == "--budget") {
      args.budget = std::stoi(value());
    } else if (flag == "--seeds") {
      args.seeds = std::stoi(value());
    } else if (flag == "--first-seed") {
      args.first_seed = std::stoi(value());
    } else if (flag == "--strategies") {
      args.strategies = Split(value());
      args.strategies_given = true;
    } else if (flag == "--solver") {
      args.solver = value();
    } else if (flag == "--threads") {
      args.threads = std::stoi(value());
    } else if (flag == "--rod-radius") {
      args.rod_radius = std::stod(value());
    } else if (flag == "--targets") {
      args.targets.clear();
      for (const std::string& t : Split(value())) args.targets.push_back(std::stod(t));
    } else if (flag == "--checkpoint") {
      args.checkpoint = std::stoi(value());
    } else if (flag == "--out") {
      args.out = value();
    } else if (flag == "--min-cable-length") {
      args.min_cable_length = std::stod(value());
    } else if (flag == "--max-cable-length") {
      args.max_cable_length = std::stod(value());
    } else if (flag == "--min-rod-clearance") {
      args.min_rod_clearance = std::stod(value());
    } else if (flag == "--objective") {
      args.objective = value();
    } else if (flag == "--actuator-error") {
      args.actuator_error = std::stod(value());
    } else if (flag == "--objective-actuator-error-only") {
      args.objective_actuator_error_only = true;
    } else if (flag == "--vertex-starts") {
      args.vertex_starts = true;
    } else if (flag == "--starts-per-round") {
      args.starts_per_round = std::stoi(value());
    } else if (flag == "--stiffness-error") {
      args.stiffness_error = std::stod(value());
    } else if (flag == "--rest-length-error") {
      args.rest_length_error = std::stod(value());
    } else if (flag == "--robust-scenarios") {
      args.robust_scenarios = std::stoi(value());
    } else if (flag == "--robust-form") {
      args.robust_form = value();
    } else if (flag == "--robust-cvar-samples") {
      args.robust_cvar_samples = std::stoi(value());
    } else if (flag == "--robust-cvar-tail") {
      args.robust_cvar_tail = std::stod(value());
    } else if (flag == "--robust-jump-first-order") {
      args.robust_jump_first_order = true;
    } else if (flag == "--robust-max-jump") {
      args.robust_max_jump = std::stod(value());
    } else if (flag == "--polish-solves") {
      args.polish_solves = std::stoi(value());
    } else {
      return false;
    }
    return true;
  });
  if (args.budget < 1) throw std::invalid_argument("--budget must be >= 1");
  if (args.polish_solves < 0 || args.polish_solves >= args.budget) {
    throw std::invalid_argument("--polish-solves must be in [0, budget)");
  }
  if (args.seeds < 1) throw std::invalid_argument("--seeds must be >= 1");
  return args;
}

// The checks a candidate can fail, as the rejection table's columns.
constexpr const char* kRejectionNames[] = {
    "not converged",     "rod gap at the answer", "cable stroke / force box",
    "standing",          "stability at the answer", "snap / incomplete ramp",
    "path stability",    "path rod gap",          "path standing",
    "other branch",      "robust scenario validity", "other"};
constexpr int kRejections = sizeof(kRejectionNames) / sizeof(kRejectionNames[0]);

// Which checks an invalid candidate failed (CandidateEvaluation::invalid_reason, "; "-joined
// reasons; step failures after "step: "), one flag per kRejectionNames entry.
std::vector<bool> Rejections(const CandidateEvaluation& candidate) {
  std::vector<bool> failed(kRejections, false);
  if (candidate.valid) return failed;
  std::string rest = candidate.invalid_reason;
  while (!rest.empty()) {
    const size_t end = rest.find("; ");
    std::string reason = rest.substr(0, end);
    rest = end == std::string::npos ? "" : rest.substr(end + 2);
    if (reason.rfind("step: ", 0) == 0) reason = reason.substr(6);
    auto starts = [&](const char* prefix) { return reason.rfind(prefix, 0) == 0; };
    int k = kRejections - 1;
    if (starts("not converged") || starts("score =")) k = 0;
    else if (starts("rods ")) k = 1;
    else if (starts("force ") || reason.find("outside the stroke") != std::string::npos) k = 2;
    else if (starts("standing")) k = 3;
    else if (starts("stability") || starts("equilibrium")) k = 4;
    else if (starts("reachability: stability margin")) k = 6;
    else if (starts("reachability: rods")) k = 7;
    else if (starts("reachability: face")) k = 8;
    else if (starts("reachability")) k = 5;
    else if (starts("not reachable")) k = 9;
    else if (starts("robust objective")) k = 10;
    failed[k] = true;
  }
  return failed;
}

struct Run {
  std::string strategy;
  int seed = 0;
  SearchResult result;
  std::vector<double> times;     // per solve, s
  std::vector<int> solves_to;    // per target; 0 = not reached
  std::vector<double> robust_p95;  // per Args::robust_errors (with --step-checks), m
  std::vector<double> robust_valid_p95;  // the same, invalid samples counted as +inf, m
  double best_at_checkpoint = std::numeric_limits<double>::infinity();
  // Candidates solved, invalid ones, and those each check rejected (kRejectionNames).
  int candidates = 0;
  int invalid = 0;
  std::vector<int> rejected = std::vector<int>(kRejections, 0);
  // The answer's sampled check at Args::actuator_error (with --step-checks): valid fraction.
  double robust_valid_fraction = std::numeric_limits<double>::quiet_NaN();
  // The answer's landing (with --step-checks): 1 predicted to land and stand, 0 to fold, -1 not
  // checked (no answer, or its step check could not predict one: landing_message says why).
  int lands = -1;
  std::string landing_message;
  // --polish-solves: the strategy's answer's objective before the polish.
  double polish_from = std::numeric_limits<double>::quiet_NaN();
};

// Vertex flips of result->best (see --polish-solves): at most `solves` more candidates, each
// recorded in the result (evaluations, best, curve); first improvement, sweep after sweep.
void PolishByVertexFlips(const SearchProblem& problem, int solves, SearchResult* result) {
  Eigen::VectorXd x = result->best.forces;
  double best = result->best.selectable_score();
  bool improved = true;
  int used = 0;
  while (improved && used < solves) {
    improved = false;
    for (int c = 0; c < x.size() && used < solves && !improved; ++c) {
      for (double end : {problem.force_min, problem.force_max}) {
        if (x[c] == end || used >= solves) continue;
        Eigen::VectorXd y = x;
        y[c] = end;
        CandidateEvaluation candidate = EvaluateCandidate(problem, y);
        ++used;
        const double value = candidate.selectable_score();
        RecordCandidate(std::move(candidate), result);
        if (value < best) {
          best = value;
          x = y;
          improved = true;
          break;
        }
      }
    }
  }
}

std::string Fixed(double v, int digits = 4) {
  if (!std::isfinite(v)) return v > 0 ? "none" : "nan";
  std::ostringstream os;
  os << std::fixed << std::setprecision(digits) << v;
  return os.str();
}

int Main(int argc, char** argv) {
  const Args args = ParseArgs(argc, argv);
  SixStrutOptions ball;
  ball.rod_radius = args.rod_radius;
  auto structure = std::make_shared<const Structure>(SixStrutBall(ball));
  auto solver = std::make_shared<TimedSolver>(MakeEquilibriumSolver(args.solver));
  SearchProblem problem;
  problem.structure = structure;
  problem.solver = solver;
  problem.force_min = 0.0;
  problem.force_max = 45.0;
  problem.validity.check_rod_clearance = true;
  problem.validity.min_rod_clearance = args.min_rod_clearance;
  problem.validity.min_cable_length = args.min_cable_length;
  problem.validity.max_cable_length = args.max_cable_length;
  if (args.step_checks) {
    problem.step_checker = std::make_shared<const StepChecker>(
        *structure, StepCheckOptions{.robustness = {.samples = 0}});
  }
  problem.objective_kind = ObjectiveKindFromString(args.objective);
  if (problem.objective_kind == ObjectiveKind::kRobust) {
    problem.objective_actuator_error = args.actuator_error;
    if (!args.objective_actuator_error_only) {
      problem.objective_stiffness_error = args.stiffness_error;
      problem.objective_rest_length_error = args.rest_length_error;
    }
    problem.robust_form = RobustFormFromString(args.robust_form);
    problem.robust_scenarios = args.robust_scenarios;
    problem.robust_cvar_samples = args.robust_cvar_samples;
    problem.robust_cvar_tail = args.robust_cvar_tail;
    problem.robust_scenario_max_jump = args.robust_max_jump;
    problem.robust_jump_first_order = args.robust_jump_first_order;
  }
  // Rejection counts of the current run (the observer is called from the batch's threads).
  std::mutex count_mutex;
  Run* counting = nullptr;
  problem.candidate_observer = [&](const CandidateEvaluation& candidate) {
    const std::vector<bool> failed = Rejections(candidate);
    std::lock_guard<std::mutex> lock(count_mutex);
    if (counting == nullptr) return;
    ++counting->candidates;
    counting->invalid += candidate.valid ? 0 : 1;
    for (int k = 0; k < kRejections; ++k) counting->rejected[k] += failed[k] ? 1 : 0;
  };
  std::vector<std::unique_ptr<StepChecker>> robust_checkers;
  for (double error : args.robust_errors) {
    robust_checkers.push_back(std::make_unique<StepChecker>(
        *structure, StepCheckOptions{.check_standing = false,
                                     .check_reachability = false,
                                     .robustness = {.actuator_error = error,
                                                    .stiffness_error = args.stiffness_error,
                                                    .rest_length_error = args.rest_length_error,
                                                    .samples = 200}}));
  }
  // With --step-checks: the answer's landing under the paper robot's masses (as `search` checks a
  // weightless answer).
  std::optional<StepChecker> landing_checker;
  if (args.step_checks) {
    landing_checker.emplace(
        *structure,
        StepCheckOptions{.check_robustness = false,
                         .landing = LandingMassesOf(ApplyRobotPreset(*structure, "six-strut-berkeley"),
                                                    9.81, "six-strut-berkeley's estimated masses")});
  }
  std::string why;
  if (!problem.IsValid(&why)) throw std::invalid_argument(why);

  const std::vector<std::string> registered = StrategyNames();
  std::vector<std::string> strategies;
  for (const std::string& name : args.strategies) {
    const bool known = std::find(registered.begin(), registered.end(), name) != registered.end();
    if (!known && args.strategies_given) throw std::invalid_argument("strategy '" + name + "': not registered");
    if (!known) continue;
    try {
      MakeStrategy(name, {});
    } catch (const std::invalid_argument& e) {
      if (args.strategies_given) throw;
      std::cerr << "skipping " << name << ": " << e.what() << "\n";
      continue;
    }
    strategies.push_back(name);
  }

  std::filesystem::create_directories(args.out);
  std::ofstream curves(args.out + "/curves.csv");
  curves << "strategy,seed,solves,time_s,best_score\n";
  curves.precision(10);
  std::vector<Run> runs;
  for (const std::string& name : strategies) {
    StrategyConfig config;
    config.nlopt.vertex_starts = args.vertex_starts;
    if (args.starts_per_round > 0) config.nlopt.starts_per_round = args.starts_per_round;
    const std::unique_ptr<Strategy> strategy = MakeStrategy(name, config);
    for (int k = 0; k < args.seeds; ++k) {
      Run run;
      run.strategy = name;
      run.seed = args.first_seed + k;
      solver->Reset();
      counting = &run;
      run.result = strategy->Run(problem, {.seed = static_cast<std::uint64_t>(run.seed),
                                           .threads = args.threads,
                                           .max_evaluations = args.budget - args.polish_solves});
      if (args.polish_solves > 0 && run.result.found()) {
        run.polish_from = run.result.best.selectable_score();
        PolishByVertexFlips(problem, args.polish_solves, &run.result);
      }
      counting = nullptr;
      run.times = solver->times();
      const SearchResult& r = run.result;
      // Checks before reporting: the budget, and the answer re-solved from scratch.
      if (r.evaluations > args.budget) {
        throw std::runtime_error(name + " seed " + std::to_string(run.seed) + ": " +
                                 std::to_string(r.evaluations) + " solves > budget");
      }
      if (r.found()) {
        const CandidateEvaluation check = EvaluateCandidate(problem, r.best.forces);
        if (!check.valid || check.evaluation.score != r.best.evaluation.score) {
          throw std::runtime_error(name + " seed " + std::to_string(run.seed) +
                                   ": the answer does not re-solve to a valid candidate of the "
                                   "same score (" + check.invalid_reason + ")");
        }
        if (r.best.forces.minCoeff() < problem.force_min ||
            r.best.forces.maxCoeff() > problem.force_max) {
          throw std::runtime_error(name + ": the answer leaves the force box");
        }
      }
      if (args.step_checks) {
        for (const auto& checker : robust_checkers) {
          if (!r.found()) {
            run.robust_p95.push_back(std::numeric_limits<double>::infinity());
            run.robust_valid_p95.push_back(std::numeric_limits<double>::infinity());
            continue;
          }
          const StepReport report =
              checker->Check(problem.FullActuation(r.best.forces), r.best.equilibrium.positions);
          run.robust_p95.push_back(report.robust_p95);
          run.robust_valid_p95.push_back(report.robust_valid_p95);
          if (checker->options().robustness.actuator_error == args.actuator_error) {
            run.robust_valid_fraction = report.robust_valid_fraction;
          }
        }
        if (r.found()) {
          const StepReport landing = landing_checker->Check(problem.FullActuation(r.best.forces),
                                                           r.best.equilibrium.positions);
          run.lands = landing.viability_checked ? (landing.viable ? 1 : 0) : -1;
          run.landing_message = landing.viability_checked ? landing.viability_message
                                                          : landing.viability_note;
        }
      }
      const std::vector<double>& curve = r.best_score_after_evaluation;
      for (double target : args.targets) {
        int reached = 0;
        for (size_t i = 0; i < curve.size(); ++i) {
          if (curve[i] <= target) {
            reached = static_cast<int>(i) + 1;
            break;
          }
        }
        run.solves_to.push_back(reached);
      }
      if (!curve.empty()) {
        run.best_at_checkpoint = curve[std::min<size_t>(curve.size(), args.checkpoint) - 1];
      }
      for (size_t i = 0; i < curve.size(); ++i) {
        if (!std::isfinite(curve[i])) continue;
        const double t = i < run.times.size() ? run.times[i] : r.wall_time_s;
        curves << name << "," << run.seed << "," << i + 1 << "," << t << "," << curve[i] << "\n";
      }
      std::cerr << name << " seed " << run.seed << ": " << r.BriefReport() << "\n";
      runs.push_back(std::move(run));
    }
  }

  // Per-run summary.
  std::ofstream summary(args.out + "/summary.csv");
  summary << "strategy,seed,best_score,wall_time_s,solves,termination,best_rod_gap_m,"
             "best_min_cable_length_m,best_max_cable_length_m,best_at_"
          << args.checkpoint;
  for (double t : args.targets) summary << ",solves_to_" << t;
  summary << "\n";
  summary.precision(10);
  nlohmann::json document;
  document["problem"] = {{"structure", "six-strut ball, Table 1"},
                         {"rod_radius_m", args.rod_radius},
                         {"force_min", problem.force_min},
                         {"force_max", problem.force_max},
                         {"solver", args.solver},
                         {"min_rod_clearance_m", args.min_rod_clearance},
                         {"min_cable_length_m", Number(args.min_cable_length)},
                         {"max_cable_length_m", Number(args.max_cable_length)},
                         {"budget", args.budget},
                         {"threads", args.threads},
                         {"targets", args.targets},
                         {"checkpoint", args.checkpoint}};
  document["runs"] = nlohmann::json::array();
  for (const Run& run : runs) {
    const SearchResult& r = run.result;
    const double best = r.found() ? r.best.evaluation.score : std::numeric_limits<double>::quiet_NaN();
    const double nan = std::numeric_limits<double>::quiet_NaN();
    const double gap = r.found() ? r.best.clearance.gap : nan;
    const double shortest = r.found() ? r.best.equilibrium.cable_lengths.minCoeff() : nan;
    const double longest = r.found() ? r.best.equilibrium.cable_lengths.maxCoeff() : nan;
    summary << run.strategy << "," << run.seed << "," << best << "," << r.wall_time_s << ","
            << r.evaluations << "," << ToString(r.termination) << "," << gap << "," << shortest
            << "," << longest << "," << run.best_at_checkpoint;
    for (int s : run.solves_to) summary << "," << s;
    summary << "\n";
    document["runs"].push_back({{"strategy", run.strategy},
                                {"seed", run.seed},
                                {"best_score", Number(best)},
                                {"wall_time_s", r.wall_time_s},
                                {"solves", r.evaluations},
                                {"termination", ToString(r.termination)},
                                {"best_rod_gap_m", Number(gap)},
                                {"best_min_cable_length_m", Number(shortest)},
                                {"best_max_cable_length_m", Number(longest)},
                                {"message", r.message},
                                {"best_at_checkpoint", Number(run.best_at_checkpoint)},
                                {"solves_to_targets", run.solves_to},
                                {"robust_p95", run.robust_p95},
                                {"robust_valid_p95", run.robust_valid_p95},
                                {"objective_value", Number(r.best.objective_value)},
                                {"scenario_solves", r.scenario_solves},
                                {"robust_valid_fraction_at_D", Number(run.robust_valid_fraction)},
                                {"lands_and_stands", run.lands < 0 ? nlohmann::json(nullptr)
                                                                   : nlohmann::json(run.lands == 1)},
                                {"landing_message", run.landing_message},
                                {"objective_before_polish", Number(run.polish_from)}});
  }

  // Per-strategy table.
  std::ostringstream table;
  table << "| strategy | best score, median [min, max] (m) | wall time median (s) | "
        << "best after " << args.checkpoint << " solves, median (m)";
  for (double t : args.targets) table << " | solves to " << t << " m, median (seeds reached)";
  table << " | seeds <= " << args.targets.back() << " m within " << args.checkpoint << " |\n|---|---|---|---";
  for (size_t t = 0; t < args.targets.size(); ++t) table << "|---";
  table << "|---|\n";
  document["table"] = nlohmann::json::array();
  std::ostringstream robust_table;
  robust_table << "\n| strategy | actuator error D (N) | robust score (95th percentile of 200 "
                  "ramps), median over seeds (m) | seeds <= -0.05 m | valid p95, median (m) | "
                  "seeds <= -0.05 m |\n|---|---|---|---|---|---|\n";
  for (const std::string& name : strategies) {
    std::vector<double> best, wall, checkpoint;
    std::vector<std::vector<double>> reached(args.targets.size());
    int within = 0, seeds = 0;
    for (const Run& run : runs) {
      if (run.strategy != name) continue;
      ++seeds;
      best.push_back(run.result.found() ? run.result.best.evaluation.score
                                        : std::numeric_limits<double>::infinity());
      wall.push_back(run.result.wall_time_s);
      checkpoint.push_back(run.best_at_checkpoint);
      for (size_t t = 0; t < args.targets.size(); ++t) {
        if (run.solves_to[t] > 0) reached[t].push_back(run.solves_to[t]);
      }
      if (run.solves_to.back() > 0 && run.solves_to.back() <= args.checkpoint) ++within;
    }
    table << "| " << name << " | " << Fixed(Median(best)) << " [" << Fixed(*std::min_element(best.begin(), best.end()))
          << ", " << Fixed(*std::max_element(best.begin(), best.end())) << "] | "
          << Fixed(Median(wall), 3) << " | " << Fixed(Median(checkpoint));
    nlohmann::json row = {{"strategy", name},
                          {"median_best_score", Number(Median(best))},
                          {"median_wall_time_s", Median(wall)},
                          {"median_best_at_checkpoint", Number(Median(checkpoint))},
                          {"seeds_reaching_last_target_within_checkpoint", within},
                          {"seeds", seeds}};
    for (size_t t = 0; t < args.targets.size(); ++t) {
      table << " | " << (reached[t].empty() ? std::string("-") : Fixed(Median(reached[t]), 0))
            << " (" << reached[t].size() << "/" << seeds << ")";
      row["median_solves_to_" + Fixed(args.targets[t], 2)] = Number(Median(reached[t]));
      row["seeds_reaching_" + Fixed(args.targets[t], 2)] = reached[t].size();
    }
    table << " | " << within << "/" << seeds << " |\n";
    if (args.step_checks) {
      for (size_t e = 0; e < args.robust_errors.size(); ++e) {
        std::vector<double> p95, valid_p95;
        int deep = 0, valid_deep = 0;
        for (const Run& run : runs) {
          if (run.strategy != name || run.robust_p95.size() <= e) continue;
          p95.push_back(run.robust_p95[e]);
          deep += run.robust_p95[e] <= -0.05;
          // +inf (more than 5 % invalid samples) ranks last; the median is a value of the sample.
          valid_p95.push_back(run.robust_valid_p95[e]);
          valid_deep += run.robust_valid_p95[e] <= -0.05;
        }
        robust_table << "| " << name << " | " << Fixed(args.robust_errors[e], 1) << " | "
                     << Fixed(Median(p95)) << " | " << deep << "/" << p95.size() << " | "
                     << Fixed(bench::NearestRankPercentile(valid_p95, 0.5)) << " | " << valid_deep
                     << "/" << valid_p95.size() << " |\n";
        row["median_robust_valid_p95_D" + Fixed(args.robust_errors[e], 1)] =
            Number(bench::NearestRankPercentile(valid_p95, 0.5));
        row["median_robust_p95_D" + Fixed(args.robust_errors[e], 1)] = Number(Median(p95));
      }
    }
    document["table"].push_back(row);
  }
  // Which check rejects how many candidates: per strategy, summed over seeds, as a fraction of
  // all candidates solved (the answer-side check: the answer's sampled robust check at D).
  std::ofstream rejections(args.out + "/rejections.csv");
  rejections << "strategy,seed,candidates,invalid";
  for (const char* name : kRejectionNames) rejections << "," << name;
  rejections << "\n";
  for (const Run& run : runs) {
    rejections << run.strategy << "," << run.seed << "," << run.candidates << "," << run.invalid;
    for (int k = 0; k < kRejections; ++k) rejections << "," << run.rejected[k];
    rejections << "\n";
  }
  std::ostringstream rejection_table;
  rejection_table << "\n| strategy | candidates | invalid";
  for (const char* name : kRejectionNames) rejection_table << " | " << name;
  rejection_table << " | answers with > 5 % invalid samples at D = "
                  << Fixed(args.actuator_error, 1) << " N";
  if (args.step_checks) rejection_table << " | answers predicted to fold on landing (1.569 kg)";
  rejection_table << " |\n|---|---|---";
  for (int k = 0; k <= kRejections; ++k) rejection_table << "|---";
  if (args.step_checks) rejection_table << "|---";
  rejection_table << "|\n";
  for (const std::string& name : strategies) {
    long candidates = 0, invalid = 0;
    std::vector<long> rejected(kRejections, 0);
    int answers = 0, fragile = 0, landed = 0, folds = 0;
    for (const Run& run : runs) {
      if (run.strategy != name) continue;
      candidates += run.candidates;
      invalid += run.invalid;
      for (int k = 0; k < kRejections; ++k) rejected[k] += run.rejected[k];
      if (!std::isnan(run.robust_valid_fraction)) {
        ++answers;
        fragile += run.robust_valid_fraction < 0.95 ? 1 : 0;
      }
      if (run.lands >= 0) {
        ++landed;
        folds += run.lands == 0 ? 1 : 0;
      }
    }
    const double total = std::max<long>(1, candidates);
    rejection_table << "| " << name << " | " << candidates << " | "
                    << Fixed(static_cast<double>(invalid) / total, 3);
    for (int k = 0; k < kRejections; ++k) {
      rejection_table << " | " << Fixed(static_cast<double>(rejected[k]) / total, 3);
    }
    const std::string fragile_text =
        answers > 0 ? std::to_string(fragile) + "/" + std::to_string(answers) : std::string("-");
    rejection_table << " | " << fragile_text;
    if (args.step_checks) {
      rejection_table << " | "
                      << (landed > 0 ? std::to_string(folds) + "/" + std::to_string(landed)
                                     : std::string("-"));
    }
    rejection_table << " |\n";
  }
  std::ofstream(args.out + "/summary.json") << document.dump(2) << "\n";
  std::cout << table.str();
  if (args.step_checks) std::cout << robust_table.str();
  std::cout << rejection_table.str();
  std::cout << "wrote " << args.out << "/{curves.csv,summary.csv,summary.json,rejections.csv}\n";
  return 0;
}

}  // namespace
}  // namespace tensegrity

int main(int argc, char** argv) {
  return tensegrity::bench::RunMain("strategy_benchmark", tensegrity::Main, argc, argv);
}
