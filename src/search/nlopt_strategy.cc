#include "search/nlopt_strategy.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <exception>
#include <limits>
#include <random>
#include <sstream>
#include <stdexcept>
#include <utility>

#include <nlopt.hpp>

#include "formfind/internal/format.h"

namespace tensegrity {
namespace {

using internal::Fail;
// Option values in messages: 6 significant digits.
std::string Num(double value) { return internal::FormatNumber(value, 6); }

constexpr NloptAlgorithm kAlgorithms[] = {NloptAlgorithm::kSlsqp, NloptAlgorithm::kMma,
                                          NloptAlgorithm::kCcsaq, NloptAlgorithm::kCobyla,
                                          NloptAlgorithm::kBobyqa};

nlopt::algorithm ToNlopt(NloptAlgorithm algorithm) {
  switch (algorithm) {
    case NloptAlgorithm::kSlsqp: return nlopt::LD_SLSQP;
    case NloptAlgorithm::kMma: return nlopt::LD_MMA;
    case NloptAlgorithm::kCcsaq: return nlopt::LD_CCSAQ;
    case NloptAlgorithm::kCobyla: return nlopt::LN_COBYLA;
    case NloptAlgorithm::kBobyqa: return nlopt::LN_BOBYQA;
  }
  throw std::invalid_argument("NLopt algorithm " + std::to_string(static_cast<int>(algorithm)) +
                              ": not supported");
}

// How one local run ended.
enum class RunEnd { kConverged, kBudget, kRoundoff, kNloptFailure, kFailures, kMaxCalls };

const char* ToString(RunEnd end) {
  switch (end) {
    case RunEnd::kConverged: return "converged";
    case RunEnd::kBudget: return "stopped by the budget";
    case RunEnd::kRoundoff: return "roundoff-limited";
    case RunEnd::kNloptFailure: return "NLopt failure";
    case RunEnd::kFailures: return "stopped after repeated failed points";
    case RunEnd::kMaxCalls: return "stopped by the callback cap";
  }
  return "unknown";
}

// Everything the C callbacks need; owned by the local run.
struct CallbackContext {
  CandidateEvaluator* evaluator = nullptr;
  nlopt::opt* opt = nullptr;
  const SearchProblem* problem = nullptr;
  const NloptStrategyOptions* options = nullptr;
  int pair = 0;          // index into evaluator->pairs()
  bool penalty = false;  // constraints as a penalty (algorithms without constraints)
  double lo = 0, width = 1;
  // Outcome, read after NLopt returns.
  bool budget_stop = false;
  int failed_points = 0;      // not converged (asked by NLopt, objective or constraint)
  int gradient_failures = 0;  // converged but no exact gradient
  int consecutive_failures = 0;
  bool failure_stop = false;
  std::string last_failure;
  std::exception_ptr error;

  // The clamped forces of normalised point u.
  Eigen::VectorXd Decision(unsigned n, const double* u) const {
    Eigen::VectorXd x(n);
    for (unsigned j = 0; j < n; ++j) x[j] = lo + width * std::clamp(u[j], 0.0, 1.0);
    return x;
  }
  void Stop() { opt->force_stop(); }
  // A failed point: counted; a run that sees nothing but failures for a while is stopped.
  void Failed(const EvaluatedPoint& point, bool gradient) {
    ++(gradient ? gradient_failures : failed_points);
    last_failure = point.message;
    if (++consecutive_failures >= 20) {
      failure_stop = true;
      Stop();
    }
  }
};

double Penalty(const EvaluatedPoint& point, double weight) {
  return weight * point.constraints.cwiseMax(0.0).sum();
}

double ObjectiveCallback(unsigned n, const double* u, double* grad, void* data) {
  auto* c = static_cast<CallbackContext*>(data);
  try {
    const EvaluatedPoint* point = c->evaluator->Evaluate(c->Decision(n, u));
    if (point == nullptr) {
      c->budget_stop = true;
      c->Stop();
      return HUGE_VAL;
    }
    if (grad != nullptr) std::fill(grad, grad + n, 0.0);
    if (!point->converged) {
      c->Failed(*point, false);
      return c->options->failure_value;
    }
    double value = c->evaluator->Objective(*point, c->pair);
    if (c->penalty) value += Penalty(*point, c->options->penalty_weight);
    if (grad != nullptr) {
      Eigen::VectorXd gradient;
      if (!c->evaluator->ObjectiveGradient(*point, c->pair, &gradient)) {
        c->Failed(*point, true);
        return c->options->failure_value;
      }
      for (unsigned j = 0; j < n; ++j) grad[j] = gradient[j] * c->width;
    }
    c->consecutive_failures = 0;
    return value;
  } catch (...) {
    c->error = std::current_exception();
    c->Stop();
    return HUGE_VAL;
  }
}

void ConstraintCallback(unsigned m, double* values, unsigned n, const double* u, double* grad,
                        void* data) {
  auto* c = static_cast<CallbackContext*>(data);
  try {
    std::fill(values, values + m, c->options->failure_value);
    if (grad != nullptr) std::fill(grad, grad + static_cast<size_t>(m) * n, 0.0);
    const EvaluatedPoint* point = c->evaluator->Evaluate(c->Decision(n, u));
    if (point == nullptr) {
      c->budget_stop = true;
      c->Stop();
      return;
    }
    if (!point->converged) return;  // counted once, by the objective at the same point
    Eigen::MatrixXd jacobian;
    if (grad != nullptr && !c->evaluator->ConstraintJacobian(*point, &jacobian)) return;
    for (unsigned i = 0; i < m; ++i) values[i] = point->constraints[i];
    if (grad != nullptr) {
      for (unsigned i = 0; i < m; ++i) {
        for (unsigned j = 0; j < n; ++j) grad[i * n + j] = jacobian(i, j) * c->width;
      }
    }
  } catch (...) {
    c->error = std::current_exception();
    c->Stop();
  }
}

struct RunOutcome {
  RunEnd end = RunEnd::kConverged;
  std::string detail;
  int failed_points = 0;
  int gradient_failures = 0;
  std::string last_failure;
};

// One local run of `algorithm` on pair `pair` from `start` (N). Rethrows an exception raised in
// a callback after NLopt has returned.
RunOutcome LocalRun(NloptAlgorithm algorithm, const SearchProblem& problem,
                    const NloptStrategyOptions& options, CandidateEvaluator* evaluator, int pair,
                    const Eigen::VectorXd& start, int run_limit) {
  const unsigned n = static_cast<unsigned>(problem.dimension());
  nlopt::opt opt(ToNlopt(algorithm), n);
  CallbackContext context;
  context.evaluator = evaluator;
  context.opt = &opt;
  context.problem = &problem;
  context.options = &options;
  context.pair = pair;
  context.lo = problem.force_min;
  context.width = problem.force_max - problem.force_min;
  const bool constrained = evaluator->num_constraints() > 0;
  context.penalty = constrained && !TakesConstraints(algorithm);

  opt.set_lower_bounds(std::vector<double>(n, 0.0));
  opt.set_upper_bounds(std::vector<double>(n, 1.0));
  opt.set_min_objective(ObjectiveCallback, &context);
  if (constrained && TakesConstraints(algorithm)) {
    opt.add_inequality_mconstraint(ConstraintCallback, &context,
                                   std::vector<double>(evaluator->num_constraints(), 0.0));
  }
  opt.set_xtol_rel(options.xtol_rel);
  opt.set_ftol_abs(options.ftol_abs);
  // A safety cap on callbacks (cache hits cost no solve, so the budget alone might not end a
  // run that keeps asking for the same points).
  opt.set_maxeval(static_cast<int>(std::clamp<long long>(10LL * run_limit, 100, 1LL << 30)));
  if (!UsesGradients(algorithm)) opt.set_initial_step(options.initial_step);

  std::vector<double> u(n);
  for (unsigned j = 0; j < n; ++j) {
    u[j] = std::clamp((start[j] - context.lo) / context.width, 0.0, 1.0);
  }
  RunOutcome outcome;
  double value = 0;
  try {
    const nlopt::result r = opt.optimize(u, value);
    outcome.end = r == nlopt::MAXEVAL_REACHED ? RunEnd::kMaxCalls : RunEnd::kConverged;
    outcome.detail = r == nlopt::XTOL_REACHED   ? "xtol"
                     : r == nlopt::FTOL_REACHED ? "ftol"
                                                : "";
  } catch (const nlopt::forced_stop&) {
    outcome.end = context.budget_stop ? RunEnd::kBudget : RunEnd::kFailures;
  } catch (const nlopt::roundoff_limited&) {
    outcome.end = RunEnd::kRoundoff;
  } catch (const std::runtime_error& e) {
    if (context.error) std::rethrow_exception(context.error);
    outcome.end = RunEnd::kNloptFailure;
    outcome.detail = e.what();
  } catch (const std::invalid_argument& e) {
    if (context.error) std::rethrow_exception(context.error);
    throw std::logic_error(std::string("NLopt refused its arguments: ") + e.what());
  }
  if (context.error) std::rethrow_exception(context.error);
  if (context.budget_stop) outcome.end = RunEnd::kBudget;
  outcome.failed_points = context.failed_points;
  outcome.gradient_failures = context.gradient_failures;
  outcome.last_failure = context.last_failure;
  return outcome;
}

struct PlannedRun {
  double predicted = 0;  // predicted reachable distance, m
  int start = 0;
  int pair = 0;
};

}  // namespace

namespace {

// The rank of a point for the vertex climb (lower is better): a valid point's objective; a
// converged invalid one's score + failure_value (any valid point ranks first); else +infinity.
double ClimbRank(const EvaluatedPoint* point, double failure_value) {
  if (point == nullptr || !point->converged) return std::numeric_limits<double>::infinity();
  if (point->valid) return point->objective;
  return std::isfinite(point->score) ? point->score + failure_value
                                     : std::numeric_limits<double>::infinity();
}

// Climbs the vertex `x` of the force box: solves every single-cable flip (to the other end of
// [f_min, f_max]) as one batch and moves to the best while it lowers the rank (ties: the lowest
// cable), at most options.max_climb_steps flips or until the budget is spent. Returns the flips
// made; `x` is the vertex reached.
int ClimbVertex(CandidateEvaluator* evaluator, const NloptStrategyOptions& options, int threads,
                Eigen::VectorXd* x) {
  const SearchProblem& problem = evaluator->problem();
  const double f_min = problem.force_min, f_max = problem.force_max;
  const EvaluatedPoint* start = evaluator->Evaluate(*x);
  double rank = ClimbRank(start, options.failure_value);
  int flips = 0;
  while (flips < options.max_climb_steps && evaluator->remaining() > 0) {
    std::vector<Eigen::VectorXd> neighbours;
    for (Eigen::Index c = 0; c < x->size(); ++c) {
      Eigen::VectorXd y = *x;
      y[c] = y[c] == f_max ? f_min : f_max;
      neighbours.push_back(std::move(y));
    }
    const std::vector<const EvaluatedPoint*> points = evaluator->EvaluateBatch(neighbours, threads);
    int best = -1;
    for (size_t k = 0; k < points.size(); ++k) {
      const double r = ClimbRank(points[k], options.failure_value);
      if (r < rank) {
        rank = r;
        best = static_cast<int>(k);
      }
    }
    if (best < 0) break;
    *x = neighbours[best];
    ++flips;
  }
  return flips;
}

}  // namespace

bool NloptStrategyOptions::IsValid(std::string* why) const {
  if (starts < 0) {
    return Fail(why, "starts = " + std::to_string(starts) +
                         "; must be >= 0 (0 = new starts until the budget is spent)");
  }
  if (starts_per_round < 1) {
    return Fail(why, "starts_per_round = " + std::to_string(starts_per_round) + "; must be >= 1");
  }
  if (pairs_per_start < 1) {
    return Fail(why, "pairs_per_start = " + std::to_string(pairs_per_start) + "; must be >= 1");
  }
  if (max_evaluations_per_run < 0) {
    return Fail(why, "max_evaluations_per_run = " + std::to_string(max_evaluations_per_run) +
                         "; must be >= 0 (0 = a share of the budget)");
  }
  if (default_max_evaluations < 1) {
    return Fail(why, "default_max_evaluations = " + std::to_string(default_max_evaluations) +
                         "; must be >= 1");
  }
  if (max_climb_steps < 0) {
    return Fail(why, "max_climb_steps = " + std::to_string(max_climb_steps) + "; must be >= 0");
  }
  if (!(screening_radius > 0 && screening_radius <= 1)) {
    return Fail(why, "screening_radius = " + Num(screening_radius) + "; must be in (0, 1]");
  }
  if (!(xtol_rel >= 0 && std::isfinite(xtol_rel))) {
    return Fail(why, "xtol_rel = " + Num(xtol_rel) + "; must be finite and >= 0");
  }
  if (!(ftol_abs >= 0 && std::isfinite(ftol_abs))) {
    return Fail(why, "ftol_abs = " + Num(ftol_abs) + " m; must be finite and >= 0");
  }
  if (!(initial_step > 0 && initial_step <= 0.5)) {
    return Fail(why, "initial_step = " + Num(initial_step) + "; must be in (0, 0.5]");
  }
  if (!(constraint_margin >= 0 && std::isfinite(constraint_margin))) {
    return Fail(why, "constraint_margin = " + Num(constraint_margin) +
                         " m; must be finite and >= 0");
  }
  if (!(penalty_weight > 0 && std::isfinite(penalty_weight))) {
    return Fail(why, "penalty_weight = " + Num(penalty_weight) + "; must be finite and > 0");
  }
  if (!(failure_value > 0 && std::isfinite(failure_value))) {
    return Fail(why, "failure_value = " + Num(failure_value) + " m; must be finite and > 0");
  }
  if (!(sensitivity_max_residual > 0 && std::isfinite(sensitivity_max_residual))) {
    return Fail(why, "sensitivity_max_residual = " + Num(sensitivity_max_residual) +
                         " N; must be finite and > 0");
  }
  return true;
}

const char* ToString(NloptAlgorithm algorithm) {
  switch (algorithm) {
    case NloptAlgorithm::kSlsqp: return "LD_SLSQP";
    case NloptAlgorithm::kMma: return "LD_MMA";
    case NloptAlgorithm::kCcsaq: return "LD_CCSAQ";
    case NloptAlgorithm::kCobyla: return "LN_COBYLA";
    case NloptAlgorithm::kBobyqa: return "LN_BOBYQA";
  }
  return "unknown";
}

std::vector<std::string> NloptAlgorithmNames() {
  std::vector<std::string> names;
  for (NloptAlgorithm a : kAlgorithms) names.emplace_back(ToString(a));
  return names;
}

NloptAlgorithm NloptAlgorithmFromString(const std::string& name) {
  for (NloptAlgorithm a : kAlgorithms) {
    if (name == ToString(a)) return a;
  }
  std::string supported;
  for (const std::string& n : NloptAlgorithmNames()) supported += (supported.empty() ? "" : ", ") + n;
  throw std::invalid_argument("NLopt algorithm '" + name + "': not supported; must be one of: " +
                              supported);
}

bool UsesGradients(NloptAlgorithm algorithm) {
  return algorithm == NloptAlgorithm::kSlsqp || algorithm == NloptAlgorithm::kMma ||
         algorithm == NloptAlgorithm::kCcsaq;
}

bool TakesConstraints(NloptAlgorithm algorithm) { return algorithm != NloptAlgorithm::kBobyqa; }

NloptStrategy::NloptStrategy(NloptAlgorithm algorithm, NloptStrategyOptions options)
    : algorithm_(algorithm), options_(std::move(options)) {
  ToNlopt(algorithm_);  // throws for a value outside the enum
  std::string why;
  if (!options_.IsValid(&why)) throw std::invalid_argument("strategy '" + Name() + "' options: " + why);
}

std::string NloptStrategy::Name() const { return std::string("nlopt:") + ToString(algorithm_); }

void NloptStrategy::DoRun(const SearchProblem& problem, const RunOptions& options,
                          SearchResult* result) const {
  const auto t0 = std::chrono::steady_clock::now();
  const int budget =
      options.max_evaluations > 0 ? options.max_evaluations : options_.default_max_evaluations;
  CandidateEvaluator evaluator(problem,
                               {.constraint_margin = options_.constraint_margin,
                                .sensitivity_max_residual = options_.sensitivity_max_residual,
                                .polish_for_gradients = true},
                               result, budget);
  const int dimension = problem.dimension();
  const double f_min = problem.force_min, f_max = problem.force_max;
  const double width = f_max - f_min;
  const bool gradients = UsesGradients(algorithm_);
  if (gradients) RequireGradientObjective(problem, Name());
  const int num_pairs = static_cast<int>(evaluator.pairs().size());
  const int pairs_per_start = std::min(options_.pairs_per_start, num_pairs);
  // The smallest share a run gets (when the budget allows): a derivative-free run needs n + 1
  // (COBYLA) or 2n + 1 (BOBYQA) solves just to build its first model.
  const int min_share = gradients ? 10 : 5 * (dimension + 1);

  auto report = [&]() {
    ReportProgress(options, *result, t0, static_cast<int>(result->generations.size()), 0);
  };

  std::ostringstream os;
  os.precision(6);
  if (width == 0) {
    // A box of one point: nothing to optimise.
    evaluator.Evaluate(Eigen::VectorXd::Constant(dimension, f_min));
    result->generations.push_back(evaluator.TakeLog());
    report();
    result->termination = SearchTermination::kCompleted;
    result->message = "f_min = f_max: the one force vector of the box was solved";
    return;
  }

  for (size_t i = 0; i < options_.initial_starts.size(); ++i) {
    const Eigen::VectorXd& start = options_.initial_starts[i];
    if (start.size() != dimension) {
      throw std::invalid_argument(Name() + ": initial_starts[" + std::to_string(i) + "] has " +
                                  std::to_string(start.size()) + " forces; must be " +
                                  std::to_string(dimension) + " (one per actuated cable)");
    }
    for (Eigen::Index j = 0; j < start.size(); ++j) {
      if (!(start[j] >= f_min && start[j] <= f_max)) {
        throw std::invalid_argument(Name() + ": initial_starts[" + std::to_string(i) + "][" +
                                    std::to_string(j) + "] = " + Num(start[j]) +
                                    " N; must be in the force box [" + Num(f_min) + ", " +
                                    Num(f_max) + "] N");
      }
    }
  }
  std::mt19937_64 rng(options.seed);
  int total_starts = 0, rounds = 0, runs_done = 0, skipped_starts = 0;
  int climb_flips = 0, climb_solves = 0, climbed_rounds = 0;
  int runs_by_end[6] = {0, 0, 0, 0, 0, 0};
  int failed_points = 0, gradient_failures = 0;
  std::string last_failure, nlopt_failure;
  int best_run = 0;  // 1-based run whose solves held the best valid score, 0: the screening
  bool budget_out = false;
  for (;;) {
    if (options_.starts > 0 && rounds > 0) break;
    if (evaluator.remaining() < 1) {
      budget_out = true;
      break;
    }
    const int round_size = options_.starts > 0 ? options_.starts : options_.starts_per_round;
    std::vector<Eigen::VectorXd> starts;
    if (rounds == 0) starts = options_.initial_starts;
    const int given = static_cast<int>(starts.size());
    const int count = std::min(std::max(round_size, given), evaluator.remaining());
    starts.resize(std::min(given, count));
    const int given_in_round = static_cast<int>(starts.size());
    for (Eigen::VectorXd& random : DrawStarts(problem, count - static_cast<int>(starts.size()), &rng)) {
      if (options_.vertex_starts) {
        // The vertex on the same side of the box's centre as the uniform draw: each force f_min
        // or f_max with probability 1/2, from the same stream.
        for (Eigen::Index j = 0; j < random.size(); ++j) {
          random[j] = random[j] < 0.5 * (f_min + f_max) ? f_min : f_max;
        }
      }
      starts.push_back(std::move(random));
    }
    if (options_.vertex_starts) {
      // Climb every random vertex by single flips (given starts are kept as they are).
      for (int s = given_in_round; s < static_cast<int>(starts.size()); ++s) {
        if (evaluator.remaining() < 1) break;
        const int before = result->evaluations;
        climb_flips += ClimbVertex(&evaluator, options_, options.threads, &starts[s]);
        climb_solves += result->evaluations - before;
        GenerationLog log = evaluator.TakeLog();
        log.center = starts[s];  // the climbed vertex
        result->generations.push_back(std::move(log));
        report();
      }
      ++climbed_rounds;
    }
    ++rounds;
    total_starts += count;
    const double best_before_screening = result->best.selectable_score();
    const std::vector<const EvaluatedPoint*> points =
        evaluator.EvaluateBatch(starts, options.threads);
    result->generations.push_back(evaluator.TakeLog());
    if (result->best.selectable_score() < best_before_screening) best_run = 0;
    report();

    // Screening: predicted reachable distance of every pair from every start.
    std::vector<PlannedRun> plan;
    for (int s = 0; s < count; ++s) {
      const EvaluatedPoint* point = points[s];
      if (point == nullptr || !point->converged) {
        ++skipped_starts;
        continue;
      }
      std::vector<PlannedRun> candidates;
      Eigen::MatrixXd g;
      const bool have_gradients = gradients && evaluator.ObjectiveGradients(*point, &g);
      for (int p = 0; p < num_pairs; ++p) {
        double predicted = evaluator.Objective(*point, p);
        if (have_gradients) {
          for (int j = 0; j < dimension; ++j) {
            const double x = point->decision[j];
            const double lo = std::max(f_min, x - options_.screening_radius * width);
            const double hi = std::min(f_max, x + options_.screening_radius * width);
            predicted += std::min({0.0, g(j, p) * (lo - x), g(j, p) * (hi - x)});
          }
        }
        candidates.push_back({predicted, s, p});
      }
      std::stable_sort(candidates.begin(), candidates.end(),
                       [](const PlannedRun& a, const PlannedRun& b) { return a.predicted < b.predicted; });
      plan.insert(plan.end(), candidates.begin(), candidates.begin() + pairs_per_start);
    }
    std::stable_sort(plan.begin(), plan.end(), [](const PlannedRun& a, const PlannedRun& b) {
      return a.predicted < b.predicted;
    });

    for (size_t k = 0; k < plan.size(); ++k) {
      if (evaluator.remaining() < 1) {
        budget_out = true;
        break;
      }
      // An equal share of what is left among the round's runs still to do (or the fixed cap).
      int limit = evaluator.remaining();
      if (options_.max_evaluations_per_run > 0) {
        limit = std::min(limit, options_.max_evaluations_per_run);
      } else {
        limit = std::min(limit, std::max(min_share, limit / static_cast<int>(plan.size() - k)));
      }
      evaluator.SetRunLimit(limit);
      const double best_before = result->best.selectable_score();
      RunOutcome outcome;
      try {
        outcome = LocalRun(algorithm_, problem, options_, &evaluator, plan[k].pair,
                           points[plan[k].start]->decision, limit);
      } catch (...) {
        // An interruption or a solver's error: the run's solves so far stay logged.
        result->generations.push_back(evaluator.TakeLog());
        throw;
      }
      evaluator.SetRunLimit(-1);
      ++runs_done;
      ++runs_by_end[static_cast<int>(outcome.end)];
      failed_points += outcome.failed_points;
      gradient_failures += outcome.gradient_failures;
      if (!outcome.last_failure.empty()) last_failure = outcome.last_failure;
      if (outcome.end == RunEnd::kNloptFailure) nlopt_failure = outcome.detail;
      GenerationLog log = evaluator.TakeLog();
      log.center = points[plan[k].start]->decision;  // the run's start
      result->generations.push_back(std::move(log));
      if (result->best.selectable_score() < best_before) best_run = runs_done;
      report();
    }
    if (budget_out) break;
  }

  if (budget_out || evaluator.remaining() < 1) {
    result->termination = SearchTermination::kBudgetExhausted;
  } else if (runs_done > 0 && runs_by_end[static_cast<int>(RunEnd::kConverged)] == runs_done) {
    result->termination = SearchTermination::kConverged;
  } else {
    result->termination = SearchTermination::kCompleted;
  }
  os << ToString(algorithm_) << ": " << runs_done << " local runs from " << total_starts
     << (options_.initial_starts.empty() ? " random starts ("
                                         : " starts, " + std::to_string(std::min<int>(
                                                             total_starts,
                                                             options_.initial_starts.size())) +
                                               " given, the rest random (")
     << rounds << (rounds == 1 ? " round" : " rounds") << ", "
     << pairs_per_start << " of " << num_pairs << " (face, edge) pairs per start by "
     << (gradients ? "linearised screening" : "screening value") << ")";
  if (options_.vertex_starts) {
    os << "; random starts at box vertices, climbed by " << climb_flips << " single flips in "
       << climb_solves << " solves";
  }
  std::string ends;
  for (int e = 0; e < 6; ++e) {
    if (runs_by_end[e] == 0) continue;
    ends += (ends.empty() ? "" : ", ") + std::to_string(runs_by_end[e]) + " " +
            ToString(static_cast<RunEnd>(e));
  }
  if (!ends.empty()) os << "; runs " << ends;
  if (!nlopt_failure.empty()) os << " (last NLopt failure: " << nlopt_failure << ")";
  if (skipped_starts > 0) os << "; " << skipped_starts << " starts not converged, skipped";
  if (failed_points + gradient_failures > 0) {
    os << "; " << failed_points << " points not converged and " << gradient_failures
       << " without exact gradient inside the optimiser (shown to it as " << options_.failure_value
       << " m; last: " << last_failure << ")";
  }
  if (!TakesConstraints(algorithm_) && evaluator.num_constraints() > 0) {
    os << "; constraints as the penalty " << options_.penalty_weight << " x total violation";
  }
  if (result->found()) {
    os << "; best score " << result->best.evaluation.score << " m (face "
       << result->best.evaluation.face << ", edge " << result->best.evaluation.edge << ") "
       << (best_run == 0 ? std::string("at a screened start") : "in run " + std::to_string(best_run));
  }
  result->message = os.str();
}

}  // namespace tensegrity
