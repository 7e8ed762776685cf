#include "search/pair_objective.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <sstream>
#include <stdexcept>
#include <utility>

#include "optim/implicit_gradient.h"
#include "optim/newton_solver.h"
#include "search/monte_carlo_evolution.h"

namespace tensegrity {
namespace {

// Points kept in the cache besides the pinned ones (the objective and the constraints at one
// point are asked one after the other; a few more serve line searches that step back).
constexpr size_t kCacheSize = 64;

std::string Num(double value) {
  std::ostringstream os;
  os.precision(6);
  os << value;
  return os.str();
}

bool Fail(std::string* why, const std::string& message) {
  if (why != nullptr) *why = message;
  return false;
}

bool SameBits(const Eigen::VectorXd& a, const Eigen::VectorXd& b) {
  return a.size() == b.size() &&
         std::memcmp(a.data(), b.data(), sizeof(double) * static_cast<size_t>(a.size())) == 0;
}

}  // namespace

std::vector<FaceEdge> ObjectivePairs(const Structure& structure,
                                     const EvaluationOptions& objective) {
  std::string why;
  if (!objective.IsValid(structure, &why)) throw std::invalid_argument("objective: " + why);
  const int faces = static_cast<int>(structure.closed_faces().size());
  std::vector<FaceEdge> pairs;
  for (int f = 0; f < faces; ++f) {
    if (objective.support_face && *objective.support_face != f) continue;
    for (int e = 0; e < 3; ++e) {
      if (objective.support_face && objective.target_edge && *objective.target_edge != e) continue;
      pairs.push_back({f, e});
    }
  }
  return pairs;
}

bool LocalSearchOptions::IsValid(std::string* why) const {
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

struct SubproblemEvaluator::Entry {
  SubproblemPoint point;
  Positions positions;       // the equilibrium (3 × #nodes)
  Eigen::VectorXd actuation;  // one force per cable, N
  bool pinned = false;
  bool sensitivity_tried = false;
  std::unique_ptr<EquilibriumSensitivity> sensitivity;
};

SubproblemEvaluator::SubproblemEvaluator(const SearchProblem& problem,
                                         const LocalSearchOptions& options, SearchResult* result,
                                         int budget)
    : problem_(problem), options_(options), result_(result) {
  if (budget < 0) throw std::invalid_argument("budget = " + std::to_string(budget) + "; must be >= 0");
  budget_end_ = result_->evaluations + budget;
  const Structure& structure = *problem.structure;
  pairs_ = ObjectivePairs(structure, problem.objective);
  const double margin = options_.constraint_margin;
  if (problem.validity.check_rod_clearance) {
    for (int a = 0; a < structure.num_rods(); ++a) {
      for (int b = a + 1; b < structure.num_rods(); ++b) {
        rod_pairs_.emplace_back(a, b);
        rod_limits_.push_back(structure.rod(a).radius + structure.rod(b).radius +
                              problem.validity.min_rod_clearance + margin);
        constraint_names_.push_back("rods " + std::to_string(a) + " and " + std::to_string(b) +
                                    " clearance");
      }
    }
  }
  const bool has_min = !std::isnan(problem.validity.min_cable_length);
  const bool has_max = !std::isnan(problem.validity.max_cable_length);
  for (int i = 0; i < problem.dimension(); ++i) {
    const int c = problem.actuated_cables.empty() ? i : problem.actuated_cables[i];
    if (has_min) {
      stroke_.emplace_back(c, false);
      constraint_names_.push_back(structure.CableLabel(c) + " min length");
    }
    if (has_max) {
      stroke_.emplace_back(c, true);
      constraint_names_.push_back(structure.CableLabel(c) + " max length");
    }
  }
}

SubproblemEvaluator::~SubproblemEvaluator() = default;

int SubproblemEvaluator::remaining() const {
  int end = budget_end_;
  if (run_end_ >= 0) end = std::min(end, run_end_);
  return std::max(0, end - result_->evaluations);
}

void SubproblemEvaluator::SetRunLimit(int solves) {
  run_end_ = solves < 0 ? -1 : result_->evaluations + solves;
}

SubproblemEvaluator::Entry* SubproblemEvaluator::Find(const Eigen::VectorXd& decision) {
  for (auto it = cache_.rbegin(); it != cache_.rend(); ++it) {
    if (SameBits((*it)->point.decision, decision)) return it->get();
  }
  return nullptr;
}

SubproblemEvaluator::Entry* SubproblemEvaluator::EntryOf(const SubproblemPoint& point) {
  for (auto& entry : cache_) {
    if (&entry->point == &point) return entry.get();
  }
  throw std::logic_error("SubproblemEvaluator: the point is no longer cached");
}

SubproblemEvaluator::Entry* SubproblemEvaluator::Insert(CandidateEvaluation candidate) {
  auto entry = std::make_unique<Entry>();
  SubproblemPoint& point = entry->point;
  point.decision = candidate.forces;
  point.converged = candidate.converged;
  point.valid = candidate.valid;
  if (candidate.converged) {
    const Structure& structure = *problem_.structure;
    const Positions& x = candidate.equilibrium.positions;
    point.score = candidate.evaluation.score;
    point.distances = candidate.evaluation.distances;
    point.constraints.resize(num_constraints());
    int k = 0;
    for (size_t i = 0; i < rod_pairs_.size(); ++i, ++k) {
      point.constraints[k] =
          rod_limits_[i] - RodAxisDistance(structure, x, rod_pairs_[i].first, rod_pairs_[i].second);
    }
    const double margin = options_.constraint_margin;
    for (const auto& [cable, is_max] : stroke_) {
      const double length = candidate.equilibrium.cable_lengths[cable];
      point.constraints[k++] = is_max ? length - (problem_.validity.max_cable_length - margin)
                                      : (problem_.validity.min_cable_length + margin) - length;
    }
    if (!point.distances.allFinite() || !point.constraints.allFinite()) {
      point.converged = false;
      point.message = "a distance or constraint is not finite at the equilibrium";
    }
    entry->positions = x;
    entry->actuation = problem_.FullActuation(candidate.forces);
  } else {
    point.message = candidate.invalid_reason;
  }
  // The log and the result see every solve, in the order solved.
  log_.scores.push_back(candidate.converged ? candidate.evaluation.score
                                            : std::numeric_limits<double>::quiet_NaN());
  log_.valid.push_back(candidate.valid);
  log_.forces.push_back(candidate.forces);
  RecordCandidate(std::move(candidate), result_);
  cache_.push_back(std::move(entry));
  return cache_.back().get();
}

void SubproblemEvaluator::Evict(size_t keep) {
  // Drops the oldest unpinned points until at most `keep` unpinned ones are left.
  size_t unpinned = 0;
  for (const auto& entry : cache_) unpinned += entry->pinned ? 0 : 1;
  for (auto it = cache_.begin(); it != cache_.end() && unpinned > keep;) {
    if (!(*it)->pinned) {
      it = cache_.erase(it);
      --unpinned;
    } else {
      ++it;
    }
  }
}

const SubproblemPoint* SubproblemEvaluator::Evaluate(const Eigen::VectorXd& decision) {
  if (Entry* hit = Find(decision)) return &hit->point;
  if (remaining() < 1) return nullptr;
  Evict(kCacheSize - 1);
  return &Insert(EvaluateCandidate(problem_, decision))->point;
}

std::vector<const SubproblemPoint*> SubproblemEvaluator::EvaluateBatch(
    const std::vector<Eigen::VectorXd>& decisions, int threads) {
  // The batch's points are pinned until the next batch, so that the local runs from them find
  // them cached.
  for (auto& entry : cache_) entry->pinned = false;
  std::vector<const SubproblemPoint*> points(decisions.size(), nullptr);
  std::vector<Eigen::VectorXd> to_solve;
  std::vector<size_t> slots;
  for (size_t i = 0; i < decisions.size(); ++i) {
    if (Entry* hit = Find(decisions[i])) {
      hit->pinned = true;
      points[i] = &hit->point;
    } else if (static_cast<int>(to_solve.size()) < remaining()) {
      to_solve.push_back(decisions[i]);
      slots.push_back(i);
    }
  }
  std::vector<CandidateEvaluation> candidates = EvaluateCandidates(problem_, to_solve, threads);
  Evict(kCacheSize > candidates.size() ? kCacheSize - candidates.size() : 0);
  for (size_t k = 0; k < candidates.size(); ++k) {
    Entry* entry = Insert(std::move(candidates[k]));
    entry->pinned = true;
    points[slots[k]] = &entry->point;
  }
  return points;
}

const EquilibriumSensitivity* SubproblemEvaluator::Sensitivity(Entry* entry) {
  if (entry->sensitivity_tried) return entry->sensitivity.get();
  entry->sensitivity_tried = true;
  SubproblemPoint& point = entry->point;
  if (!point.converged) return nullptr;
  const Structure& structure = *problem_.structure;
  SensitivityOptions sensitivity_options;
  sensitivity_options.max_residual = options_.sensitivity_max_residual;
  const Positions& positions = entry->positions;
  try {
    // First at the solver's positions put back on the rod lengths, whatever their residual.
    entry->sensitivity = std::make_unique<EquilibriumSensitivity>(
        structure, entry->actuation, positions,
        SensitivityOptions{.max_residual = std::numeric_limits<double>::max()});
    const double residual = entry->sensitivity->residual();
    if (!(residual <= options_.sensitivity_max_residual)) {
      // Polish the same equilibrium with Newton from the solver's positions (not a new solve:
      // the equilibrium is the one found; only its accuracy is improved).
      entry->sensitivity.reset();
      SolveOptions solve_options;
      solve_options.start = positions;
      const EquilibriumResult polished =
          NewtonSolver({.residual_tolerance = std::min(1e-9, options_.sensitivity_max_residual),
                        .max_iterations = 50,
                        .compute_stability = false})
              .Solve(structure, entry->actuation, solve_options);
      if (!polished.converged()) {
        point.message = "no exact gradient: residual " + Num(residual) +
                        " N at the solver's equilibrium and Newton polishing did not converge (" +
                        polished.message + ")";
        return nullptr;
      }
      entry->sensitivity = std::make_unique<EquilibriumSensitivity>(
          structure, entry->actuation, polished.positions, sensitivity_options);
    }
  } catch (const std::invalid_argument& e) {
    point.message = std::string("no exact gradient: ") + e.what();
    entry->sensitivity.reset();
    return nullptr;
  }
  if (!entry->sensitivity->nonsingular()) {
    point.message = "no exact gradient: the reduced Hessian is singular at the equilibrium";
    entry->sensitivity.reset();
    return nullptr;
  }
  return entry->sensitivity.get();
}

namespace {

// dφ/dF of `first` then `second` functions (one column each, per cable). False, with `message`
// set, when the sensitivity refuses a function (not invariant to rigid motions at this point).
template <typename A, typename B>
bool GuardedGradients(const EquilibriumSensitivity& sensitivity, const std::vector<A>& first,
                      const std::vector<B>& second, Eigen::MatrixXd* gradients,
                      std::string* message) {
  std::vector<const PositionFunction*> pointers;
  for (const auto& f : first) pointers.push_back(&f);
  for (const auto& f : second) pointers.push_back(&f);
  try {
    *gradients = sensitivity.Gradients(pointers);
  } catch (const std::invalid_argument& e) {
    *message = std::string("no exact gradient: ") + e.what();
    return false;
  }
  return true;
}

// Picks the decision components (actuated cables) out of a per-cable gradient matrix.
Eigen::MatrixXd ToDecision(const SearchProblem& problem, const Eigen::MatrixXd& per_cable) {
  if (problem.actuated_cables.empty()) return per_cable;
  Eigen::MatrixXd out(problem.dimension(), per_cable.cols());
  for (int i = 0; i < problem.dimension(); ++i) out.row(i) = per_cable.row(problem.actuated_cables[i]);
  return out;
}

}  // namespace

bool SubproblemEvaluator::DistanceGradient(const SubproblemPoint& point, int pair,
                                           Eigen::VectorXd* gradient) {
  Entry* entry = EntryOf(point);
  const EquilibriumSensitivity* sensitivity = Sensitivity(entry);
  if (sensitivity == nullptr) return false;
  const FaceEdge& p = pairs_.at(pair);
  Eigen::MatrixXd per_cable;
  const std::vector<EdgeDistanceFunction> function = {EdgeDistanceFunction(p.face, p.edge)};
  if (!GuardedGradients(*sensitivity, function, std::vector<CableLengthFunction>(), &per_cable,
                        &entry->point.message)) {
    return false;
  }
  *gradient = ToDecision(problem_, per_cable).col(0);
  if (!gradient->allFinite()) {
    entry->point.message = "no exact gradient: not finite for " +
                           EdgeDistanceFunction(p.face, p.edge).Name();
    return false;
  }
  return true;
}

bool SubproblemEvaluator::DistanceGradients(const SubproblemPoint& point,
                                            Eigen::MatrixXd* gradients) {
  Entry* entry = EntryOf(point);
  const EquilibriumSensitivity* sensitivity = Sensitivity(entry);
  if (sensitivity == nullptr) return false;
  std::vector<EdgeDistanceFunction> functions;
  functions.reserve(pairs_.size());
  for (const FaceEdge& p : pairs_) functions.emplace_back(p.face, p.edge);
  Eigen::MatrixXd per_cable;
  if (!GuardedGradients(*sensitivity, functions, std::vector<CableLengthFunction>(), &per_cable,
                        &entry->point.message)) {
    return false;
  }
  *gradients = ToDecision(problem_, per_cable);
  if (!gradients->allFinite()) {
    entry->point.message = "no exact gradient: an edge-distance gradient is not finite";
    return false;
  }
  return true;
}

bool SubproblemEvaluator::ConstraintJacobian(const SubproblemPoint& point,
                                             Eigen::MatrixXd* jacobian) {
  const int dimension = problem_.dimension();
  if (num_constraints() == 0) {
    jacobian->resize(0, dimension);
    return true;
  }
  Entry* entry = EntryOf(point);
  const EquilibriumSensitivity* sensitivity = Sensitivity(entry);
  if (sensitivity == nullptr) return false;
  std::vector<RodAxisDistanceFunction> rod_functions;
  std::vector<CableLengthFunction> cable_functions;
  rod_functions.reserve(rod_pairs_.size());
  cable_functions.reserve(stroke_.size());
  for (const auto& [a, b] : rod_pairs_) rod_functions.emplace_back(a, b);
  for (const auto& [cable, is_max] : stroke_) cable_functions.emplace_back(cable);
  Eigen::MatrixXd per_cable;
  if (!GuardedGradients(*sensitivity, rod_functions, cable_functions, &per_cable,
                        &entry->point.message)) {
    return false;
  }
  const Eigen::MatrixXd gradients = ToDecision(problem_, per_cable);
  jacobian->resize(num_constraints(), dimension);
  int k = 0;
  for (size_t i = 0; i < rod_pairs_.size(); ++i, ++k) {
    jacobian->row(k) = -gradients.col(k).transpose();  // g = limit − distance
  }
  for (const auto& [cable, is_max] : stroke_) {
    jacobian->row(k) = (is_max ? 1.0 : -1.0) * gradients.col(k).transpose();
    ++k;
  }
  if (!jacobian->allFinite()) {
    entry->point.message = "no exact gradient: a constraint gradient is not finite";
    return false;
  }
  return true;
}

void SummariseLog(GenerationLog* log) {
  log->min = log->mean = std::numeric_limits<double>::quiet_NaN();
  log->failures = log->invalid = 0;
  log->best_sample = -1;
  double sum = 0;
  int num_valid = 0;
  for (size_t s = 0; s < log->scores.size(); ++s) {
    const bool valid = log->valid[s];
    if (std::isnan(log->scores[s])) {
      ++log->failures;
    } else if (!valid) {
      ++log->invalid;
    }
    if (!valid) continue;
    ++num_valid;
    sum += log->scores[s];
    if (log->best_sample < 0 || log->scores[s] < log->min) {
      log->min = log->scores[s];
      log->best_sample = static_cast<int>(s);
    }
  }
  if (num_valid > 0) log->mean = sum / num_valid;
}

GenerationLog SubproblemEvaluator::TakeLog() {
  GenerationLog log = std::move(log_);
  log_ = GenerationLog();
  SummariseLog(&log);
  return log;
}

std::vector<Eigen::VectorXd> DrawStarts(const SearchProblem& problem, int count,
                                        std::mt19937_64* rng) {
  std::vector<Eigen::VectorXd> starts;
  starts.reserve(std::max(count, 0));
  const double lo = problem.force_min, width = problem.force_max - problem.force_min;
  for (int s = 0; s < count; ++s) {
    Eigen::VectorXd x(problem.dimension());
    for (Eigen::Index d = 0; d < x.size(); ++d) x[d] = lo + width * UnitUniform((*rng)());
    starts.push_back(std::move(x));
  }
  return starts;
}

}  // namespace tensegrity
