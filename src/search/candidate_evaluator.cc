#include "search/candidate_evaluator.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <optional>
#include <sstream>
#include <stdexcept>
#include <utility>

#include "formfind/internal/format.h"
#include "optim/grounded_statics.h"
#include "optim/implicit_gradient.h"
#include "optim/newton_solver.h"
#include "search/monte_carlo_evolution.h"

namespace tensegrity {
namespace {

using internal::Fail;
// Option values in messages: 6 significant digits.
std::string Num(double value) { return internal::FormatNumber(value, 6); }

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

struct CandidateEvaluator::Entry {
  EvaluatedPoint point;
  Eigen::VectorXd actuation;  // one force per cable, N
  bool pinned = false;
  bool sensitivity_tried = false;
  std::unique_ptr<EquilibriumSensitivity> sensitivity;
  std::unique_ptr<GroundedSensitivity> grounded_sensitivity;  // with gravity
  // kRobust, scenario form (CandidateEvaluation's fields), and each scenario k >= 1's sensitivity
  // (entry k − 1), built on demand.
  std::vector<Eigen::VectorXd> scenario_actuations;
  std::vector<Positions> scenario_positions;
  Eigen::VectorXi objective_scenarios;
  Eigen::MatrixXi objective_tail_scenarios;  // kCvar
  std::vector<std::unique_ptr<EquilibriumSensitivity>> scenario_sensitivities;
  std::vector<std::unique_ptr<GroundedSensitivity>> scenario_grounded;  // with gravity, instead
  std::vector<bool> scenario_tried;
  // kTipping: the ramp's tipping point (StepReport) and the pair of the nominal score.
  double tipping_fraction = std::numeric_limits<double>::quiet_NaN();
  bool tipping_by_snap = false;
  Positions tipping_positions;
  double tipping_point_fraction = std::numeric_limits<double>::quiet_NaN();
  int tipping_pair = -1;  // 3 · face + edge
  int score_pair = -1;    // 3 · face + edge
};

CandidateEvaluator::CandidateEvaluator(const SearchProblem& problem,
                                       const CandidateEvaluatorOptions& options,
                                       SearchResult* result, int budget)
    : problem_(problem), options_(options), result_(result) {
  if (budget < 0) {
    throw std::invalid_argument("budget = " + std::to_string(budget) + "; must be >= 0");
  }
  if (!(options_.sensitivity_max_residual > 0 && std::isfinite(options_.sensitivity_max_residual))) {
    throw std::invalid_argument("sensitivity_max_residual = " +
                                Num(options_.sensitivity_max_residual) +
                                " N; must be finite and > 0");
  }
  if (options_.cache_size < 1) {
    throw std::invalid_argument("cache_size = " + std::to_string(options_.cache_size) +
                                "; must be >= 1");
  }
  budget_end_ = result_->evaluations + budget;
  pairs_ = ObjectivePairs(*problem.structure, problem.objective);
  constraints_ = BuildValidityConstraints(problem, options_.constraint_margin);
}

CandidateEvaluator::~CandidateEvaluator() = default;

int CandidateEvaluator::remaining() const {
  int end = budget_end_;
  if (run_end_ >= 0) end = std::min(end, run_end_);
  return std::max(0, end - result_->evaluations);
}

void CandidateEvaluator::SetRunLimit(int solves) {
  run_end_ = solves < 0 ? -1 : result_->evaluations + solves;
}

CandidateEvaluator::Entry* CandidateEvaluator::Find(const Eigen::VectorXd& decision) {
  for (auto it = cache_.rbegin(); it != cache_.rend(); ++it) {
    if (SameBits((*it)->point.decision, decision)) return it->get();
  }
  return nullptr;
}

CandidateEvaluator::Entry* CandidateEvaluator::EntryOf(const EvaluatedPoint& point) {
  for (auto& entry : cache_) {
    if (&entry->point == &point) return entry.get();
  }
  throw std::logic_error("CandidateEvaluator: the point is no longer cached");
}

CandidateEvaluator::Entry* CandidateEvaluator::Insert(CandidateEvaluation candidate) {
  auto entry = std::make_unique<Entry>();
  EvaluatedPoint& point = entry->point;
  point.decision = candidate.forces;
  point.converged = candidate.converged;
  point.valid = candidate.valid;
  if (candidate.converged) {
    point.positions = candidate.equilibrium.positions;
    point.score = candidate.evaluation.score;
    point.distances = candidate.evaluation.distances;
    point.objective_distances = candidate.objective_distances;
    point.objective = std::isnan(candidate.objective_value) ? point.score
                                                            : candidate.objective_value;
    point.constraint_values = constraints_.Values(*problem_.structure, point.positions);
    point.constraints = constraints_.Violations(point.constraint_values);
    if (!point.distances.allFinite() || !point.constraints.allFinite()) {
      point.converged = false;
      point.message = "a distance or constraint is not finite at the equilibrium";
    }
    entry->actuation = problem_.FullActuation(candidate.forces);
    entry->scenario_actuations = candidate.scenario_actuations;
    entry->scenario_positions = candidate.scenario_positions;
    entry->objective_scenarios = candidate.objective_scenarios;
    entry->objective_tail_scenarios = candidate.objective_tail_scenarios;
    const size_t scenarios = entry->scenario_actuations.size();
    entry->scenario_sensitivities.resize(scenarios > 0 ? scenarios - 1 : 0);
    entry->scenario_grounded.resize(entry->scenario_sensitivities.size());
    entry->scenario_tried.assign(entry->scenario_sensitivities.size(), false);
    entry->score_pair = 3 * candidate.evaluation.face + candidate.evaluation.edge;
    if (candidate.step.has_value()) {
      const StepReport& step = *candidate.step;
      entry->tipping_fraction = step.tipping_fraction;
      entry->tipping_by_snap = step.tipping_by_snap;
      entry->tipping_positions = step.tipping_positions;
      entry->tipping_point_fraction = step.tipping_point_fraction;
      if (step.tipping_face >= 0) entry->tipping_pair = 3 * step.tipping_face + step.tipping_edge;
    }
  } else {
    point.message = candidate.invalid_reason;
  }
  // The log and the result see every solve, in the order solved.
  log_.scores.push_back(candidate.converged ? candidate.evaluation.score
                                            : std::numeric_limits<double>::quiet_NaN());
  log_.valid.push_back(candidate.valid);
  if (problem_.objective_kind != ObjectiveKind::kNominal) {
    log_.objectives.push_back(candidate.valid ? candidate.selectable_score()
                                              : std::numeric_limits<double>::quiet_NaN());
  }
  log_.forces.push_back(candidate.forces);
  RecordCandidate(std::move(candidate), result_);
  cache_.push_back(std::move(entry));
  return cache_.back().get();
}

void CandidateEvaluator::Evict(size_t keep) {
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

const EvaluatedPoint* CandidateEvaluator::Evaluate(const Eigen::VectorXd& decision) {
  if (Entry* hit = Find(decision)) return &hit->point;
  if (remaining() < 1) return nullptr;
  CandidateEvaluation candidate = EvaluateCandidate(problem_, decision);
  Evict(static_cast<size_t>(options_.cache_size) - 1);
  return &Insert(std::move(candidate))->point;
}

std::vector<const EvaluatedPoint*> CandidateEvaluator::EvaluateBatch(
    const std::vector<Eigen::VectorXd>& decisions, int threads) {
  // The batch's points are pinned until the next batch, so that the local runs from them find
  // them cached.
  for (auto& entry : cache_) entry->pinned = false;
  std::vector<const EvaluatedPoint*> points(decisions.size(), nullptr);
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
  const size_t cache_size = static_cast<size_t>(options_.cache_size);
  Evict(cache_size > candidates.size() ? cache_size - candidates.size() : 0);
  for (size_t k = 0; k < candidates.size(); ++k) {
    Entry* entry = Insert(std::move(candidates[k]));
    entry->pinned = true;
    points[slots[k]] = &entry->point;
  }
  return points;
}

void CandidateEvaluator::SetPinned(const EvaluatedPoint& point, bool pinned) {
  EntryOf(point)->pinned = pinned;
}

bool CandidateEvaluator::Sensitivity(Entry* entry) {
  if (entry->sensitivity_tried) return entry->sensitivity || entry->grounded_sensitivity;
  entry->sensitivity_tried = true;
  EvaluatedPoint& point = entry->point;
  if (!point.converged) return false;
  const Structure& structure = *problem_.structure;
  if (structure.mass_model().has_gravity()) {
    // The grounded statics' adjoint (optim/grounded_statics.h) at the solver's positions,
    // polished by grounded Newton when their residual is too large.
    const GroundedStaticsOptions grounded = GroundedOptionsOf(problem_);
    try {
      entry->grounded_sensitivity = std::make_unique<GroundedSensitivity>(
          structure, entry->actuation, point.positions, grounded.support_nodes, grounded.contact,
          std::numeric_limits<double>::max());
      const double residual = entry->grounded_sensitivity->residual();
      if (!(residual <= options_.sensitivity_max_residual)) {
        entry->grounded_sensitivity.reset();
        if (!options_.polish_for_gradients) {
          point.message = "no exact gradient: residual " + Num(residual) + " N > " +
                          Num(options_.sensitivity_max_residual) + " N at the solver's equilibrium";
          return false;
        }
        GroundedStaticsOptions polish = grounded;
        polish.residual_tolerance = std::min(1e-9, options_.sensitivity_max_residual);
        polish.max_iterations = 50;
        SolveOptions solve_options;
        solve_options.start = point.positions;
        const EquilibriumResult polished =
            GroundedNewtonSolver(polish).Solve(structure, entry->actuation, solve_options);
        if (!polished.converged()) {
          point.message = "no exact gradient: residual " + Num(residual) +
                          " N at the solver's equilibrium and grounded Newton polishing did not "
                          "converge (" + polished.message + ")";
          return false;
        }
        entry->grounded_sensitivity = std::make_unique<GroundedSensitivity>(
            structure, entry->actuation, polished.positions, grounded.support_nodes,
            grounded.contact, options_.sensitivity_max_residual);
      }
    } catch (const std::invalid_argument& e) {
      point.message = std::string("no exact gradient: ") + e.what();
      entry->grounded_sensitivity.reset();
      return false;
    }
    if (!entry->grounded_sensitivity->nonsingular()) {
      point.message = "no exact gradient: the grounded null-space Hessian is singular";
      entry->grounded_sensitivity.reset();
      return false;
    }
    return true;
  }
  SensitivityOptions sensitivity_options;
  sensitivity_options.max_residual = options_.sensitivity_max_residual;
  const Positions& positions = point.positions;
  try {
    // First at the solver's positions put back on the rod lengths, whatever their residual.
    entry->sensitivity = std::make_unique<EquilibriumSensitivity>(
        structure, entry->actuation, positions,
        SensitivityOptions{.max_residual = std::numeric_limits<double>::max()});
    const double residual = entry->sensitivity->residual();
    if (!(residual <= options_.sensitivity_max_residual)) {
      entry->sensitivity.reset();
      if (!options_.polish_for_gradients) {
        point.message = "no exact gradient: residual " + Num(residual) + " N > " +
                        Num(options_.sensitivity_max_residual) +
                        " N at the solver's equilibrium";
        return false;
      }
      // Polish the same equilibrium with Newton from the solver's positions (not a new solve:
      // the equilibrium is the one found; only its accuracy is improved).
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
        return false;
      }
      entry->sensitivity = std::make_unique<EquilibriumSensitivity>(
          structure, entry->actuation, polished.positions, sensitivity_options);
    }
  } catch (const std::invalid_argument& e) {
    point.message = std::string("no exact gradient: ") + e.what();
    entry->sensitivity.reset();
    return false;
  }
  if (!entry->sensitivity->nonsingular()) {
    point.message = "no exact gradient: the reduced Hessian is singular at the equilibrium";
    entry->sensitivity.reset();
    return false;
  }
  return true;
}

bool CandidateEvaluator::DecisionGradients(Entry* entry,
                                           const std::vector<const PositionFunction*>& functions,
                                           Eigen::MatrixXd* gradients) {
  if (!Sensitivity(entry)) return false;
  if (entry->grounded_sensitivity) {
    return GroundedDecisionGradientsAt(*entry->grounded_sensitivity, functions, nullptr,
                                       &entry->point, gradients);
  }
  return DecisionGradientsAt(*entry->sensitivity, functions, nullptr, &entry->point, gradients);
}

bool CandidateEvaluator::GroundedDecisionGradientsAt(
    const GroundedSensitivity& sensitivity, const std::vector<const PositionFunction*>& functions,
    const Eigen::VectorXd* chain, EvaluatedPoint* point, Eigen::MatrixXd* gradients) const {
  // With gravity: the grounded adjoint, one function at a time.
  Eigen::MatrixXd per_cable(problem_.structure->num_cables(), static_cast<int>(functions.size()));
  for (int k = 0; k < static_cast<int>(functions.size()); ++k) {
    per_cable.col(k) = sensitivity.Gradient(*functions[k]);
  }
  return DecisionRows(std::move(per_cable), chain, "singular grounded Hessian?", point, gradients);
}

bool CandidateEvaluator::DecisionRows(Eigen::MatrixXd per_cable, const Eigen::VectorXd* chain,
                                      const char* if_not_finite, EvaluatedPoint* point,
                                      Eigen::MatrixXd* gradients) const {
  if (chain != nullptr) per_cable = chain->asDiagonal() * per_cable;
  if (problem_.actuated_cables.empty()) {
    *gradients = std::move(per_cable);
  } else {
    gradients->resize(problem_.dimension(), per_cable.cols());
    for (int i = 0; i < problem_.dimension(); ++i) {
      gradients->row(i) = per_cable.row(problem_.actuated_cables[i]);
    }
  }
  if (!gradients->allFinite()) {
    point->message = std::string("no exact gradient: not finite (") + if_not_finite + ")";
    return false;
  }
  return true;
}

bool CandidateEvaluator::DecisionGradientsAt(const EquilibriumSensitivity& sensitivity,
                                             const std::vector<const PositionFunction*>& functions,
                                             const Eigen::VectorXd* chain, EvaluatedPoint* point,
                                             Eigen::MatrixXd* gradients) const {
  Eigen::MatrixXd per_cable;  // #cables × #functions
  try {
    per_cable = sensitivity.Gradients(functions);
  } catch (const std::invalid_argument& e) {
    // The sensitivity refuses a function (not invariant to rigid motions at this point).
    point->message = std::string("no exact gradient: ") + e.what();
    return false;
  }
  return DecisionRows(std::move(per_cable), chain, "rod axes touching or exactly parallel?", point,
                      gradients);
}

namespace {
// The sensitivity `make()` builds, or null with point->message naming `what` and why: the
// constructor's refusal, or `singular` when its Hessian is singular.
template <class Sensitivity, class Make>
std::unique_ptr<Sensitivity> SensitivityOrReason(const Make& make, const std::string& what,
                                                 const char* singular, EvaluatedPoint* point) {
  std::unique_ptr<Sensitivity> sensitivity;
  try {
    sensitivity = make();
  } catch (const std::invalid_argument& e) {
    point->message = "no exact gradient at " + what + ": " + e.what();
    return nullptr;
  }
  if (!sensitivity->nonsingular()) {
    point->message = "no exact gradient at " + what + ": " + singular;
    return nullptr;
  }
  return sensitivity;
}
}  // namespace

std::unique_ptr<GroundedSensitivity> CandidateEvaluator::GroundedSensitivityAt(
    const Structure& structure, const Eigen::VectorXd& actuation, const Positions& positions,
    const std::string& what, EvaluatedPoint* point) const {
  const GroundedStaticsOptions grounded = GroundedOptionsOf(problem_);
  return SensitivityOrReason<GroundedSensitivity>(
      [&] {
        return std::make_unique<GroundedSensitivity>(structure, actuation, positions,
                                                     grounded.support_nodes, grounded.contact,
                                                     options_.sensitivity_max_residual);
      },
      what, "the grounded null-space Hessian is singular", point);
}

std::unique_ptr<EquilibriumSensitivity> CandidateEvaluator::SensitivityAt(
    const Structure& structure, const Eigen::VectorXd& actuation, const Positions& positions,
    const std::string& what, EvaluatedPoint* point) const {
  return SensitivityOrReason<EquilibriumSensitivity>(
      [&] {
        return std::make_unique<EquilibriumSensitivity>(
            structure, actuation, positions,
            SensitivityOptions{.max_residual = options_.sensitivity_max_residual});
      },
      what, "the reduced Hessian is singular", point);
}

bool CandidateEvaluator::ObjectiveDecisionGradients(Entry* entry, const std::vector<int>& pairs,
                                                    Eigen::MatrixXd* gradients) {
  EvaluatedPoint& point = entry->point;
  const int columns = static_cast<int>(pairs.size());
  auto nominal = [&](const std::vector<int>& indices, Eigen::MatrixXd* out) {
    std::vector<EdgeDistanceFunction> owned;
    owned.reserve(indices.size());
    for (int index : indices) owned.emplace_back(index / 3, index % 3);
    std::vector<const PositionFunction*> functions;
    for (const auto& f : owned) functions.push_back(&f);
    return DecisionGradients(entry, functions, out);
  };
  std::vector<int> indices;
  for (int pair : pairs) indices.push_back(pairs_.at(pair).index());
  // The nominal objective, and points without objective values (invalid ones, whose objective is
  // the nominal distance: Objective()).
  if (problem_.objective_kind == ObjectiveKind::kNominal || point.objective_distances.size() == 0) {
    return nominal(indices, gradients);
  }
  if (problem_.objective_kind == ObjectiveKind::kRobust) {
    if (problem_.robust_form == RobustForm::kLinearised) {
      point.message = "the linearised robust objective has no exact gradient here (it needs the "
                      "second-order adjoint); use the scenario form";
      return false;
    }
    // The adjoint gradients of the distances `group` (3 · face + edge) at scenario k's
    // equilibrium, dimension() × #group.
    // With gravity each scenario is a grounded equilibrium on the same support face (the
    // scenario solves are the grounded solver's): its grounded adjoint.
    const bool gravity = problem_.structure->mass_model().has_gravity();
    auto scenario_block = [&](int k, const std::vector<int>& group, Eigen::MatrixXd* block) {
      if (k == 0) return nominal(group, block);
      const std::string what = "robust scenario " + std::to_string(k);
      if (!entry->scenario_tried[k - 1]) {
        entry->scenario_tried[k - 1] = true;
        // The scenario's own structure when it has stiffness or rest-length errors.
        const RobustStructureError structure_error = RobustFormStructureError(
            problem_, problem_.structure->num_cables(), k);
        std::optional<Structure> own;
        if (!structure_error.Zero()) own.emplace(RobustFormStructure(problem_, k));
        const Structure& structure = own ? *own : *problem_.structure;
        if (gravity) {
          entry->scenario_grounded[k - 1] = GroundedSensitivityAt(
              structure, entry->scenario_actuations[k], entry->scenario_positions[k], what, &point);
        } else {
          entry->scenario_sensitivities[k - 1] =
              SensitivityAt(structure, entry->scenario_actuations[k], entry->scenario_positions[k],
                            what, &point);
        }
      }
      if (entry->scenario_sensitivities[k - 1] == nullptr &&
          entry->scenario_grounded[k - 1] == nullptr) {
        if (point.message.empty()) point.message = "no exact gradient at " + what;
        return false;
      }
      // dA_c/dF_c: 1, or 0 where the clipping at force_min holds the force.
      const Eigen::VectorXd unclipped =
          entry->actuation +
          RobustFormPerturbation(problem_, static_cast<int>(entry->actuation.size()), k);
      Eigen::VectorXd chain(unclipped.size());
      for (int c = 0; c < chain.size(); ++c) {
        chain[c] = unclipped[c] >= problem_.force_min ? 1.0 : 0.0;
      }
      std::vector<EdgeDistanceFunction> owned;
      for (int index : group) owned.emplace_back(index / 3, index % 3);
      std::vector<const PositionFunction*> functions;
      for (const auto& f : owned) functions.push_back(&f);
      if (gravity) {
        return GroundedDecisionGradientsAt(*entry->scenario_grounded[k - 1], functions, &chain,
                                           &point, block);
      }
      return DecisionGradientsAt(*entry->scenario_sensitivities[k - 1], functions, &chain, &point,
                                 block);
    };
    const bool cvar = problem_.robust_form == RobustForm::kCvar;
    const int tail = cvar ? static_cast<int>(entry->objective_tail_scenarios.cols()) : 1;
    // Does scenario k form column j's objective (its worst scenario, or one of its tail)?
    auto uses = [&](int j, int k) {
      if (!cvar) return entry->objective_scenarios[indices[j]] == k;
      for (int t = 0; t < tail; ++t) {
        if (entry->objective_tail_scenarios(indices[j], t) == k) return true;
      }
      return false;
    };
    *gradients = Eigen::MatrixXd::Zero(problem_.dimension(), columns);
    // Pairs grouped by scenario: one sensitivity per scenario; a tail's gradient is the mean.
    const int scenarios = static_cast<int>(entry->scenario_actuations.size());
    for (int k = 0; k < scenarios; ++k) {
      std::vector<int> group, columns_of_group;
      for (int j = 0; j < columns; ++j) {
        if (uses(j, k)) {
          group.push_back(indices[j]);
          columns_of_group.push_back(j);
        }
      }
      if (group.empty()) continue;
      Eigen::MatrixXd block;
      if (!scenario_block(k, group, &block)) return false;
      for (size_t g = 0; g < columns_of_group.size(); ++g) {
        if (cvar) {
          gradients->col(columns_of_group[g]) += block.col(static_cast<int>(g)) / tail;
        } else {
          gradients->col(columns_of_group[g]) = block.col(static_cast<int>(g));
        }
      }
    }
    return true;
  }
  // kTipping: the same value for every pair, so the same gradient.
  Eigen::VectorXd gradient;
  if (std::isnan(entry->tipping_fraction)) {
    // Never tips: 1 + max(score, 0).
    if (entry->point.score > 0) {
      Eigen::MatrixXd g;
      if (!nominal({entry->score_pair}, &g)) return false;
      gradient = g.col(0);
    } else {
      gradient = Eigen::VectorXd::Zero(problem_.dimension());
    }
  } else if (entry->tipping_by_snap) {
    point.message = "no exact gradient: the robot tips by a snap-through (the tipping point jumps)";
    return false;
  } else if (entry->tipping_fraction == 0) {
    gradient = Eigen::VectorXd::Zero(problem_.dimension());  // tips at once, for nearby forces too
  } else {
    if (entry->tipping_positions.cols() == 0 || entry->tipping_pair < 0) {
      point.message = "no exact gradient: the tipping point was not root-found on the ramp";
      return false;
    }
    // s(λ, F) = d(x*(A)), A = F_start + λ (F − F_start): ∂s/∂F_c = λ ∂d/∂A_c,
    // ∂s/∂λ = ∂d/∂A · (F − F_start), dλ*/dF = −(∂s/∂F) / (∂s/∂λ).
    const Eigen::VectorXd& start = problem_.step_checker->start_actuation();
    const Eigen::VectorXd full_start =
        start.size() == 0 ? Eigen::VectorXd::Zero(entry->actuation.size()) : start;
    const double lambda = entry->tipping_point_fraction;
    const Eigen::VectorXd ramp_actuation = full_start + lambda * (entry->actuation - full_start);
    const auto sensitivity =
        SensitivityAt(*problem_.structure, ramp_actuation, entry->tipping_positions,
                      "the tipping point", &point);
    if (sensitivity == nullptr) return false;
    const EdgeDistanceFunction crossing(entry->tipping_pair / 3, entry->tipping_pair % 3);
    Eigen::VectorXd per_cable;
    try {
      per_cable = sensitivity->Gradient(crossing);
    } catch (const std::invalid_argument& e) {
      point.message = std::string("no exact gradient at the tipping point: ") + e.what();
      return false;
    }
    const double slope = per_cable.dot(entry->actuation - full_start);
    if (!(slope < 0) || !std::isfinite(slope)) {
      point.message = "no exact gradient: the score's slope at the tipping point is " + Num(slope) +
                      " m (must be < 0)";
      return false;
    }
    const Eigen::VectorXd full = (-lambda / slope) * per_cable;
    if (problem_.actuated_cables.empty()) {
      gradient = full;
    } else {
      gradient.resize(problem_.dimension());
      for (int i = 0; i < problem_.dimension(); ++i) gradient[i] = full[problem_.actuated_cables[i]];
    }
    if (!gradient.allFinite()) {
      point.message = "no exact gradient at the tipping point: not finite";
      return false;
    }
  }
  gradients->resize(problem_.dimension(), columns);
  for (int j = 0; j < columns; ++j) gradients->col(j) = gradient;
  return true;
}

std::vector<std::shared_ptr<const PositionFunction>> CandidateEvaluator::ObjectiveFunctions(
    int pair) const {
  const FaceEdge& p = pairs_.at(pair);
  return {std::make_shared<EdgeDistanceFunction>(p.face, p.edge)};
}

void RequireGradientObjective(const SearchProblem& problem, const std::string& strategy) {
  if (problem.objective_kind == ObjectiveKind::kTipping && problem.structure != nullptr &&
      problem.structure->mass_model().has_gravity()) {
    // The tipping point's sensitivity is the weightless ramp's; under gravity the nominal and the
    // robust scenario and cvar objectives have the grounded adjoint.
    throw std::invalid_argument(
        "strategy " + strategy + ": the tipping objective has exact gradients for the weightless "
        "robot only; with gravity use --objective nominal or robust, or a derivative-free "
        "strategy (cmaes, evolution, nlopt:LN_COBYLA, nlopt:LN_BOBYQA)");
  }
  if (problem.objective_kind != ObjectiveKind::kRobust ||
      problem.robust_form != RobustForm::kLinearised) {
    return;
  }
  throw std::invalid_argument(
      "strategy " + strategy + ": the linearised robust objective has no exact gradient here (it "
      "needs the second-order adjoint); use the scenario form (--robust-form scenario) or a "
      "derivative-free strategy (cmaes, evolution, nlopt:LN_COBYLA, nlopt:LN_BOBYQA)");
}

double CandidateEvaluator::Objective(const EvaluatedPoint& point, int pair) const {
  if (problem_.objective_kind != ObjectiveKind::kNominal) {
    // Invalid points carry no objective values: the nominal distance stands in (the point is
    // never selected; a derivative-free model only sees a value).
    if (point.objective_distances.size() == 0) return point.distances[pairs_.at(pair).index()];
    return point.objective_distances[pairs_.at(pair).index()];
  }
  return point.distances[pairs_.at(pair).index()];
}

bool CandidateEvaluator::ObjectiveGradient(const EvaluatedPoint& point, int pair,
                                           Eigen::VectorXd* gradient) {
  Eigen::MatrixXd gradients;
  if (!ObjectiveDecisionGradients(EntryOf(point), {pair}, &gradients)) return false;
  *gradient = gradients.col(0);
  return true;
}

bool CandidateEvaluator::ObjectiveGradients(const EvaluatedPoint& point,
                                            Eigen::MatrixXd* gradients) {
  std::vector<int> all(pairs_.size());
  for (size_t p = 0; p < all.size(); ++p) all[p] = static_cast<int>(p);
  return ObjectiveDecisionGradients(EntryOf(point), all, gradients);
}

bool CandidateEvaluator::ConstraintJacobian(const EvaluatedPoint& point,
                                            Eigen::MatrixXd* jacobian) {
  if (num_constraints() == 0) {
    jacobian->resize(0, problem_.dimension());
    return true;
  }
  // One column per side (a two-sided constraint's function twice).
  std::vector<const PositionFunction*> functions;
  for (const ValidityConstraints::Side& side : constraints_.sides()) {
    functions.push_back(constraints_.constraints()[side.constraint].function.get());
  }
  Eigen::MatrixXd gradients;  // dimension() × #sides
  if (!DecisionGradients(EntryOf(point), functions, &gradients)) return false;
  jacobian->resize(num_constraints(), problem_.dimension());
  for (int s = 0; s < num_constraints(); ++s) {
    jacobian->row(s) = (constraints_.sides()[s].upper ? 1.0 : -1.0) * gradients.col(s).transpose();
  }
  return true;
}

bool CandidateEvaluator::ObjectiveAndFunctionGradients(const EvaluatedPoint& point, int pair,
                                                       Eigen::VectorXd* objective_gradient,
                                                       Eigen::MatrixXd* function_jacobian) {
  Entry* entry = EntryOf(point);
  const bool nominal = problem_.objective_kind == ObjectiveKind::kNominal ||
                       point.objective_distances.size() == 0;
  const auto objective = ObjectiveFunctions(pair);
  std::vector<const PositionFunction*> functions;
  // The nominal objective shares the constraints' solve.
  if (nominal) functions.push_back(objective[0].get());
  for (const ValidityConstraint& c : constraints_.constraints()) functions.push_back(c.function.get());
  Eigen::MatrixXd gradients;  // dimension() × ([1] + #constraints)
  if (!DecisionGradients(entry, functions, &gradients)) return false;
  if (nominal) {
    *objective_gradient = gradients.col(0);
  } else {
    Eigen::MatrixXd objective_gradients;
    if (!ObjectiveDecisionGradients(entry, {pair}, &objective_gradients)) return false;
    *objective_gradient = objective_gradients.col(0);
  }
  *function_jacobian = gradients.rightCols(constraints_.size()).transpose();
  return true;
}

GenerationLog CandidateEvaluator::TakeLog() {
  GenerationLog log = std::move(log_);
  log_ = GenerationLog();
  SummarizeLog(&log);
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
