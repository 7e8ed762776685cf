#include "search/problem.h"

#include "formfind/internal/format.h"
#include "optim/grounded_statics.h"
#include "optim/implicit_gradient.h"
#include "optim/newton_solver.h"
#include "search/candidate_evaluator.h"

#include <algorithm>
#include <chrono>

#include <cmath>
#include <memory>
#include <optional>
#include <random>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

namespace tensegrity {
namespace {

// kRobust: every objective pair's linearised worst distance over the actuator-error box, indexed
// as Evaluation::distances (+infinity outside the objective). False with `why` when the exact
// gradients are undefined at the candidate.
bool LinearisedWorstDistances(const SearchProblem& problem, const Eigen::VectorXd& actuation,
                              const Positions& positions, Eigen::VectorXd* worst,
                              std::string* why) {
  const Structure& structure = *problem.structure;
  const std::vector<FaceEdge> pairs = ObjectivePairs(structure, problem.objective);
  int size = 0;
  for (const FaceEdge& p : pairs) size = std::max(size, p.index() + 1);
  *worst = Eigen::VectorXd::Constant(size, std::numeric_limits<double>::infinity());
  try {
    std::vector<EdgeDistanceFunction> functions;
    for (const FaceEdge& p : pairs) functions.emplace_back(p.face, p.edge);
    std::vector<const PositionFunction*> pointers;
    for (const auto& f : functions) pointers.push_back(&f);
    // The adjoint gradients, #cables × #pairs: with gravity the grounded statics' on the
    // problem's support face, else the weightless ones.
    Eigen::MatrixXd gradients(actuation.size(), static_cast<int>(pairs.size()));
    Eigen::VectorXd values(static_cast<int>(pairs.size()));  // the pairs' distances
    if (structure.mass_model().has_gravity()) {
      const GroundedStaticsOptions grounded = GroundedOptionsOf(problem);
      const GroundedSensitivity sensitivity(structure, actuation, positions,
                                            grounded.support_nodes, grounded.contact);
      if (!sensitivity.nonsingular()) {
        *why = "robust objective: singular grounded null-space Hessian, no gradient";
        return false;
      }
      for (size_t k = 0; k < pairs.size(); ++k) {
        gradients.col(static_cast<int>(k)) = sensitivity.Gradient(functions[k]);
        values[static_cast<int>(k)] = functions[k].Evaluate(structure, positions, nullptr);
      }
    } else {
      const EquilibriumSensitivity sensitivity(structure, actuation, positions);
      if (!sensitivity.nonsingular()) {
        *why = "robust objective: singular reduced Hessian, no gradient";
        return false;
      }
      gradients = sensitivity.Gradients(pointers);
      for (size_t k = 0; k < pairs.size(); ++k) {
        values[static_cast<int>(k)] = sensitivity.Value(functions[k]);
      }
    }
    const double d = problem.objective_actuator_error;
    const double s = problem.objective_stiffness_error, r = problem.objective_rest_length_error;
    // The stiffness and rest-length errors as force errors on taut cables (step/step_check.h's
    // bound): k_c (l_c − l0_c)₊ ε_c and −k_c l0_c η_c, so |∂d/∂F_c| times their widths.
    Eigen::VectorXd structural = Eigen::VectorXd::Zero(actuation.size());
    if (s > 0 || r > 0) {
      for (int c = 0; c < actuation.size(); ++c) {
        const Cable& cable = structure.cable(c);
        const double length =
            (positions.col(cable.node_a) - positions.col(cable.node_b)).norm();
        const double stretch = length - cable.rest_length;
        if (stretch > 0) {
          structural[c] = cable.stiffness * (stretch * s + cable.rest_length * r);
        }
      }
    }
    for (size_t k = 0; k < pairs.size(); ++k) {
      double value = values[static_cast<int>(k)];
      if (d > 0 || s > 0 || r > 0) {
        for (int c = 0; c < actuation.size(); ++c) {
          const double g = gradients(c, static_cast<int>(k));
          const double low = std::max(-d, problem.force_min - actuation[c]);
          value += std::max(g * low, g * d);  // lower is better: the worst raises the distance
          value += std::abs(g) * structural[c];
        }
      }
      (*worst)[pairs[k].index()] = value;
    }
  } catch (const std::invalid_argument& e) {
    *why = std::string("robust objective: ") + e.what();
    return false;
  }
  if (!worst->allFinite() && worst->minCoeff() == std::numeric_limits<double>::infinity()) {
    *why = "robust objective: no finite pair value";
    return false;
  }
  for (int i = 0; i < worst->size(); ++i) {
    if (std::isnan((*worst)[i])) {
      *why = "robust objective: gradient not finite";
      return false;
    }
  }
  return true;
}

using internal::Fail;

// Formats a number for messages: up to 6 significant digits ("0.3", "-0.004", "1e-09").
std::string Num(double value) { return internal::FormatNumber(value, 6); }

void AppendReason(std::string* reasons, const std::string& reason) {
  if (!reasons->empty()) *reasons += "; ";
  *reasons += reason;
}

// kRobust, kScenario and kCvar: solves every scenario from the candidate's equilibrium and sets
// each objective pair's worst distance (kScenario) or tail mean (kCvar). False with `why` when a
// scenario does not converge or is not a valid step near the candidate's.
bool ScenarioWorstDistances(const SearchProblem& problem, const Eigen::VectorXd& actuation,
                            const Positions& positions, CandidateEvaluation* candidate,
                            std::string* why) {
  const Structure& structure = *problem.structure;
  const std::vector<FaceEdge> pairs = ObjectivePairs(structure, problem.objective);
  const int size = static_cast<int>(candidate->evaluation.distances.size());
  candidate->objective_distances =
      Eigen::VectorXd::Constant(size, std::numeric_limits<double>::infinity());
  candidate->objective_scenarios = Eigen::VectorXi::Constant(size, -1);
  candidate->scenario_actuations = {actuation};
  candidate->scenario_positions = {positions};
  for (const FaceEdge& p : pairs) {
    candidate->objective_distances[p.index()] = candidate->evaluation.distances[p.index()];
    candidate->objective_scenarios[p.index()] = 0;
  }
  if (problem.objective_actuator_error == 0 && problem.objective_stiffness_error == 0 &&
      problem.objective_rest_length_error == 0) {
    return true;
  }
  const bool cvar = problem.robust_form == RobustForm::kCvar;
  const int scenarios = cvar ? problem.robust_cvar_samples : problem.robust_scenarios;
  // kCvar: every sample's distance per pair (row s − 1), for the tail.
  Eigen::MatrixXd sample_distances;
  if (cvar) sample_distances.resize(scenarios, size);
  // The scenarios' solver: Newton from the candidate's equilibrium; with gravity the grounded
  // statics on the problem's support face, as the candidate's own solve.
  std::unique_ptr<EquilibriumSolver> scenario_solver;
  if (structure.mass_model().has_gravity()) {
    GroundedStaticsOptions grounded = GroundedOptionsOf(problem);
    grounded.residual_tolerance = 1e-9;
    grounded.max_iterations = 50;
    scenario_solver = std::make_unique<GroundedNewtonSolver>(grounded);
  } else {
    scenario_solver = std::make_unique<NewtonSolver>(
        NewtonSolverOptions{.residual_tolerance = 1e-9, .max_iterations = 50});
  }
  // robust_jump_first_order: the position Jacobian at the candidate and each taut cable's
  // tension change per unit stiffness error (k (l − l0)) and rest-length error (−k l0).
  Eigen::MatrixXd position_jacobian;  // (3 · #nodes) × #cables, empty: from the candidate
  Positions reference = positions;
  Eigen::VectorXd stiffness_scale = Eigen::VectorXd::Zero(actuation.size());
  Eigen::VectorXd rest_scale = Eigen::VectorXd::Zero(actuation.size());
  // (Weightless only: under gravity the jump is measured from the candidate's shape.)
  if (problem.robust_jump_first_order && !structure.mass_model().has_gravity()) {
    try {
      const EquilibriumSensitivity sensitivity(structure, actuation, positions);
      if (sensitivity.nonsingular()) {
        position_jacobian = sensitivity.PositionJacobian();
        reference = sensitivity.positions();
      }
    } catch (const std::invalid_argument&) {
      position_jacobian.resize(0, 0);  // no first-order reference: from the candidate's shape
    }
    for (int c = 0; c < actuation.size(); ++c) {
      const Cable& cable = structure.cable(c);
      const double stretch =
          (positions.col(cable.node_a) - positions.col(cable.node_b)).norm() - cable.rest_length;
      if (stretch > 0) {
        stiffness_scale[c] = cable.stiffness * stretch;
        rest_scale[c] = -cable.stiffness * cable.rest_length;
      }
    }
  }
  for (int k = 1; k <= scenarios; ++k) {
    const Eigen::VectorXd perturbed =
        (actuation + RobustFormPerturbation(problem, static_cast<int>(actuation.size()), k))
            .cwiseMax(problem.force_min);
    SolveOptions solve_options;
    solve_options.start = positions;
    // The scenario's stiffness and rest-length errors (the problem's structure when none).
    const RobustStructureError structure_error =
        RobustFormStructureError(problem, structure.num_cables(), k);
    std::optional<Structure> own;
    if (!structure_error.Zero()) own.emplace(RobustFormStructure(problem, k));
    const Structure& scenario = own ? *own : structure;
    const EquilibriumResult solved = scenario_solver->Solve(scenario, perturbed, solve_options);
    ++candidate->scenario_solves;
    if (!solved.converged()) {
      *why = "robust objective: scenario " + std::to_string(k) + " did not converge (" +
             ToString(solved.termination) + ", residual " + Num(solved.residual) + " N)";
      return false;
    }
    // The scenario must be the nominal equilibrium moved by the error, and a step in itself: a
    // stable equilibrium near the candidate's shape (not a saddle or another branch, which is
    // what Newton finds past a fold of the nominal branch) with its rods clear.
    if (solved.stability != Stability::kStable) {
      *why = "robust objective: scenario " + std::to_string(k) +
             " is not a stable equilibrium near the candidate's (a fold within the error box)";
      return false;
    }
    Positions predicted = positions;
    if (position_jacobian.size() > 0) {
      const Eigen::VectorXd change = (perturbed - actuation) +
                                     stiffness_scale.cwiseProduct(structure_error.stiffness) +
                                     rest_scale.cwiseProduct(structure_error.rest);
      const Eigen::VectorXd move = position_jacobian * change;
      predicted = reference + Eigen::Map<const Eigen::MatrixXd>(move.data(), 3, reference.cols());
    }
    const double jump = AlignedMaxDistance(solved.positions, predicted);
    if (!(jump <= problem.robust_scenario_max_jump)) {
      *why = "robust objective: scenario " + std::to_string(k) + " moved a node " + Num(jump) +
             " m > " + Num(problem.robust_scenario_max_jump) + " m from " +
             (position_jacobian.size() > 0 ? "its first-order prediction"
                                           : "the candidate's shape") +
             " (another branch: a snap within the error box)";
      return false;
    }
    if (problem.validity.check_rod_clearance) {
      const RodClearance clearance = MinimumRodClearance(scenario, solved.positions);
      if (!(clearance.gap >= problem.validity.min_rod_clearance)) {
        *why = "robust objective: scenario " + std::to_string(k) + ": rods " +
               std::to_string(clearance.rod_a) + " and " + std::to_string(clearance.rod_b) +
               " gap " + Num(clearance.gap) + " m < " + Num(problem.validity.min_rod_clearance) +
               " m";
        return false;
      }
    }
    const Evaluation evaluation = Evaluate(scenario, solved.positions, problem.objective);
    for (const FaceEdge& p : pairs) {
      const double value = evaluation.distances[p.index()];
      if (!std::isfinite(value)) {
        *why = "robust objective: scenario " + std::to_string(k) + " distance not finite";
        return false;
      }
      if (cvar) {
        sample_distances(k - 1, p.index()) = value;
        continue;
      }
      // Ties keep the earlier scenario, so the choice is the same on every run.
      if (value > candidate->objective_distances[p.index()]) {
        candidate->objective_distances[p.index()] = value;
        candidate->objective_scenarios[p.index()] = k;
      }
    }
    candidate->scenario_actuations.push_back(perturbed);
    candidate->scenario_positions.push_back(solved.positions);
  }
  if (cvar) {
    // Each pair's m worst samples (largest distance first; ties keep the earlier sample, so the
    // choice is the same on every run) and their mean.
    const int m = std::clamp(
        static_cast<int>(std::ceil(problem.robust_cvar_tail * scenarios - 1e-9)), 1, scenarios);
    candidate->objective_tail_scenarios = Eigen::MatrixXi::Constant(size, m, -1);
    std::vector<int> order(scenarios);
    for (const FaceEdge& p : pairs) {
      const int i = p.index();
      for (int s = 0; s < scenarios; ++s) order[s] = s;
      std::partial_sort(order.begin(), order.begin() + m, order.end(), [&](int a, int b) {
        const double va = sample_distances(a, i), vb = sample_distances(b, i);
        return va > vb || (va == vb && a < b);
      });
      double sum = 0;
      for (int j = 0; j < m; ++j) {
        sum += sample_distances(order[j], i);
        candidate->objective_tail_scenarios(i, j) = order[j] + 1;
      }
      candidate->objective_distances[i] = sum / m;
      candidate->objective_scenarios[i] = order[0] + 1;
    }
  }
  return true;
}

}  // namespace

int SearchProblem::dimension() const {
  if (!actuated_cables.empty()) return static_cast<int>(actuated_cables.size());
  return structure == nullptr ? 0 : structure->num_cables();
}

const char* ToString(ObjectiveKind kind) {
  switch (kind) {
    case ObjectiveKind::kNominal: return "nominal";
    case ObjectiveKind::kRobust: return "robust";
    case ObjectiveKind::kTipping: return "tipping";
  }
  return "unknown";
}

ObjectiveKind ObjectiveKindFromString(const std::string& name) {
  for (ObjectiveKind kind :
       {ObjectiveKind::kNominal, ObjectiveKind::kRobust, ObjectiveKind::kTipping}) {
    if (name == ToString(kind)) return kind;
  }
  throw std::invalid_argument("objective kind '" + name +
                              "': must be one of nominal, robust, tipping");
}

const char* ToString(RobustForm form) {
  switch (form) {
    case RobustForm::kLinearised: return "linearised";
    case RobustForm::kScenario: return "scenario";
    case RobustForm::kCvar: return "cvar";
  }
  return "unknown";
}

RobustForm RobustFormFromString(const std::string& name) {
  for (RobustForm form : {RobustForm::kLinearised, RobustForm::kScenario, RobustForm::kCvar}) {
    if (name == ToString(form)) return form;
  }
  throw std::invalid_argument("robust form '" + name +
                              "': must be one of linearised, scenario, cvar");
}

Eigen::VectorXd RobustSamplePerturbation(int num_cables, double actuator_error,
                                         std::uint64_t seed, int s) {
  if (s < 1) {
    throw std::invalid_argument("robust sample s = " + std::to_string(s) + "; must be >= 1");
  }
  if (num_cables < 0) {
    throw std::invalid_argument("robust sample: num_cables = " + std::to_string(num_cables) +
                                "; must be >= 0");
  }
  // A stream of its own: the multiplier differs from the corners' and from the step check's.
  std::mt19937_64 rng(seed * 0xBF58476D1CE4E5B9ULL + static_cast<std::uint64_t>(s));
  Eigen::VectorXd delta(num_cables);
  for (int c = 0; c < num_cables; ++c) {
    const double unit = static_cast<double>(rng() >> 11) * 0x1.0p-53;  // [0, 1)
    delta[c] = actuator_error * (2.0 * unit - 1.0);
  }
  return delta;
}

RobustStructureError RobustFormStructureError(const SearchProblem& problem, int num_cables, int k) {
  if (problem.robust_form == RobustForm::kLinearised) {
    throw std::invalid_argument("robust form linearised: has no scenarios");
  }
  if (k < 1) {
    throw std::invalid_argument("robust scenario k = " + std::to_string(k) + "; must be >= 1");
  }
  if (num_cables < 0) {
    throw std::invalid_argument("robust scenario: num_cables = " + std::to_string(num_cables) +
                                "; must be >= 0");
  }
  RobustStructureError error{Eigen::VectorXd::Zero(num_cables), Eigen::VectorXd::Zero(num_cables)};
  const double s = problem.objective_stiffness_error, r = problem.objective_rest_length_error;
  if (s == 0 && r == 0) return error;
  const std::uint64_t seed = problem.robust_scenario_seed;
  if (problem.robust_form == RobustForm::kScenario) {
    // Corners: scenarios 2j − 1 and 2j share the draw j and have opposite signs.
    const std::uint64_t draw = static_cast<std::uint64_t>((k + 1) / 2);
    std::mt19937_64 rng(seed * 0xD6E8FEB86659FD93ULL + draw);
    const double sign = (k % 2 == 1) ? 1.0 : -1.0;
    for (int c = 0; c < num_cables; ++c) {
      error.stiffness[c] = sign * ((rng() >> 63) != 0 ? s : -s);
      error.rest[c] = sign * ((rng() >> 63) != 0 ? r : -r);
    }
    return error;
  }
  // kCvar: uniform samples, a stream of its own (not the force samples', not the step check's).
  std::mt19937_64 rng(seed * 0x94D049BB133111EBULL + static_cast<std::uint64_t>(k));
  for (int c = 0; c < num_cables; ++c) {
    error.stiffness[c] = s * (2.0 * (static_cast<double>(rng() >> 11) * 0x1.0p-53) - 1.0);
    error.rest[c] = r * (2.0 * (static_cast<double>(rng() >> 11) * 0x1.0p-53) - 1.0);
  }
  return error;
}

Structure RobustFormStructure(const SearchProblem& problem, int k) {
  if (problem.structure == nullptr) {
    throw std::invalid_argument("search problem: structure is null; no robust scenario structure");
  }
  const Structure& structure = *problem.structure;
  const RobustStructureError error =
      RobustFormStructureError(problem, structure.num_cables(), k);
  if (error.Zero()) return structure;
  std::vector<Cable> cables = structure.cables();
  for (int c = 0; c < static_cast<int>(cables.size()); ++c) {
    cables[c].stiffness *= 1 + error.stiffness[c];
    cables[c].rest_length *= 1 + error.rest[c];
  }
  return Structure(structure.node_names(), structure.initial_positions(), structure.rods(),
                   std::move(cables), structure.mass_model());
}

Eigen::VectorXd RobustFormPerturbation(const SearchProblem& problem, int num_cables, int k) {
  switch (problem.robust_form) {
    case RobustForm::kScenario:
      return RobustScenarioPerturbation(num_cables, problem.objective_actuator_error,
                                        problem.robust_scenario_seed, k);
    case RobustForm::kCvar:
      return RobustSamplePerturbation(num_cables, problem.objective_actuator_error,
                                      problem.robust_scenario_seed, k);
    case RobustForm::kLinearised: break;
  }
  throw std::invalid_argument(std::string("robust form ") + ToString(problem.robust_form) +
                              ": has no scenarios");
}

Eigen::VectorXd RobustScenarioPerturbation(int num_cables, double actuator_error,
                                           std::uint64_t seed, int k) {
  if (k < 1) {
    throw std::invalid_argument("robust scenario k = " + std::to_string(k) + "; must be >= 1");
  }
  if (num_cables < 0) {
    throw std::invalid_argument("robust scenario: num_cables = " + std::to_string(num_cables) +
                                "; must be >= 0");
  }
  // Scenarios 2j − 1 and 2j share the draw j and have opposite signs.
  const std::uint64_t draw = static_cast<std::uint64_t>((k + 1) / 2);
  std::mt19937_64 rng(seed * 0x9E3779B97F4A7C15ULL + draw);
  const double sign = (k % 2 == 1) ? 1.0 : -1.0;
  Eigen::VectorXd delta(num_cables);
  for (int c = 0; c < num_cables; ++c) {
    delta[c] = sign * ((rng() >> 63) != 0 ? actuator_error : -actuator_error);
  }
  return delta;
}

bool SearchProblem::IsValid(std::string* why) const {
  if (structure == nullptr) return Fail(why, "structure: null; a search problem needs a structure");
  if (solver == nullptr) {
    return Fail(why, "solver: null; a search problem needs an equilibrium solver");
  }
  const int num_cables = structure->num_cables();
  if (num_cables == 0) return Fail(why, "structure: no cables; there is nothing to actuate");
  std::vector<bool> seen(num_cables, false);
  for (size_t i = 0; i < actuated_cables.size(); ++i) {
    const int c = actuated_cables[i];
    if (c < 0 || c >= num_cables) {
      return Fail(why, "actuated_cables[" + std::to_string(i) + "] = " + std::to_string(c) +
                           "; must be a cable index in [0, " + std::to_string(num_cables - 1) +
                           "]");
    }
    if (seen[c]) {
      return Fail(why, "actuated_cables[" + std::to_string(i) + "] = " + std::to_string(c) +
                           " (" + structure->CableLabel(c) + "); listed twice, must be unique");
    }
    seen[c] = true;
  }
  if (!std::isfinite(fixed_force) || fixed_force < 0) {
    return Fail(why, "fixed_force = " + Num(fixed_force) +
                         " N; must be finite and >= 0 (cables only pull)");
  }
  if (!std::isfinite(force_min) || force_min < 0) {
    return Fail(why, "force_min = " + Num(force_min) +
                         " N; must be finite and >= 0 (cables only pull)");
  }
  if (!std::isfinite(force_max)) {
    return Fail(why, "force_max = " + Num(force_max) + " N; must be finite");
  }
  if (force_min > force_max) {
    return Fail(why, "force_min = " + Num(force_min) + " N > force_max = " + Num(force_max) +
                         " N; must be force_min <= force_max");
  }
  std::string objective_why;
  if (!objective.IsValid(*structure, &objective_why)) {
    return Fail(why, "objective: " + objective_why);
  }
  if (!std::isfinite(objective_actuator_error) || objective_actuator_error < 0) {
    return Fail(why, "objective_actuator_error = " + Num(objective_actuator_error) +
                         " N; must be finite and >= 0");
  }
  if (!(objective_stiffness_error >= 0 && objective_stiffness_error < 1)) {
    return Fail(why, "objective_stiffness_error = " + Num(objective_stiffness_error) +
                         "; must be in [0, 1) (relative)");
  }
  if (!(objective_rest_length_error >= 0 && objective_rest_length_error < 1)) {
    return Fail(why, "objective_rest_length_error = " + Num(objective_rest_length_error) +
                         "; must be in [0, 1) (relative)");
  }
  if (!(robust_scenario_max_jump > 0) || !std::isfinite(robust_scenario_max_jump)) {
    return Fail(why, "robust_scenario_max_jump = " + Num(robust_scenario_max_jump) +
                         " m; must be finite and > 0");
  }
  if (robust_scenarios < 1 || robust_scenarios > 64) {
    return Fail(why, "robust_scenarios = " + std::to_string(robust_scenarios) +
                         "; must be in [1, 64]");
  }
  if (robust_cvar_samples < 1 || robust_cvar_samples > 1024) {
    return Fail(why, "robust_cvar_samples = " + std::to_string(robust_cvar_samples) +
                         "; must be in [1, 1024]");
  }
  if (!(robust_cvar_tail > 0 && robust_cvar_tail <= 1)) {
    return Fail(why, "robust_cvar_tail = " + Num(robust_cvar_tail) + "; must be in (0, 1]");
  }
  if (objective_kind == ObjectiveKind::kTipping &&
      (step_checker == nullptr || !step_checker->options().check_reachability)) {
    return Fail(why, "objective_kind = tipping: needs a step_checker with check_reachability "
                     "(the tipping point comes from the ramp)");
  }
  if (step_checker != nullptr) {
    const Structure& checked = step_checker->structure();
    if (checked.num_cables() != num_cables || checked.num_nodes() != structure->num_nodes()) {
      return Fail(why, "step_checker: built for a structure of " +
                           std::to_string(checked.num_nodes()) + " nodes and " +
                           std::to_string(checked.num_cables()) + " cables; must be the problem's");
    }
    const EvaluationOptions& e = step_checker->options().evaluation;
    if (e.support_face != objective.support_face || e.target_edge != objective.target_edge) {
      return Fail(why, "step_checker: its evaluation options differ from the objective; they must "
                       "be the same");
    }
  }
  if (!(std::isfinite(validity.min_rod_clearance) && validity.min_rod_clearance >= 0)) {
    // A negative gap lets rods pass through each other with the rod check on.
    return Fail(why, "validity.min_rod_clearance = " + Num(validity.min_rod_clearance) +
                         " m; must be finite and >= 0 (check_rod_clearance = false for none)");
  }
  const double lo = validity.min_cable_length;
  const double hi = validity.max_cable_length;
  if (!std::isnan(lo) && (!std::isfinite(lo) || lo < 0)) {
    return Fail(why, "validity.min_cable_length = " + Num(lo) +
                         " m; must be NaN (unbounded) or finite and >= 0");
  }
  if (!std::isnan(hi) && (!std::isfinite(hi) || hi <= 0)) {
    return Fail(why, "validity.max_cable_length = " + Num(hi) +
                         " m; must be NaN (unbounded) or finite and > 0");
  }
  if (!std::isnan(lo) && !std::isnan(hi) && lo > hi) {
    return Fail(why, "validity.min_cable_length = " + Num(lo) +
                         " m > validity.max_cable_length = " + Num(hi) + " m; must be min <= max");
  }
  return true;
}

Eigen::VectorXd SearchProblem::FullActuation(const Eigen::VectorXd& decision) const {
  if (structure == nullptr) {
    throw std::invalid_argument("search problem: structure is null; cannot expand forces");
  }
  if (decision.size() != dimension()) {
    throw std::invalid_argument("decision vector: " + std::to_string(decision.size()) +
                                " values for a problem of dimension " +
                                std::to_string(dimension()) + "; must be one per actuated cable");
  }
  if (actuated_cables.empty()) return decision;
  Eigen::VectorXd actuation = Eigen::VectorXd::Constant(structure->num_cables(), fixed_force);
  for (size_t i = 0; i < actuated_cables.size(); ++i) {
    actuation[actuated_cables[i]] = decision[static_cast<Eigen::Index>(i)];
  }
  return actuation;
}

GroundedStaticsOptions GroundedOptionsOf(const SearchProblem& problem) {
  if (const auto* newton = dynamic_cast<const GroundedNewtonSolver*>(problem.solver.get())) {
    return newton->options();
  }
  if (const auto* dr = dynamic_cast<const GroundedDynamicRelaxation*>(problem.solver.get())) {
    return dr->options();
  }
  GroundedStaticsOptions options;
  options.support_nodes =
      ClosedFaceNodes(*problem.structure, problem.objective.support_face.value_or(0));
  return options;
}

bool DeadlinePassed(const SearchProblem& problem) {
  return problem.deadline != std::chrono::steady_clock::time_point::max() &&
         std::chrono::steady_clock::now() >= problem.deadline;
}

CandidateEvaluation EvaluateCandidate(const SearchProblem& problem,
                                      const Eigen::VectorXd& decision) {
  if (problem.structure == nullptr || problem.solver == nullptr) {
    throw std::invalid_argument(
        "search problem: structure or solver is null; cannot evaluate a candidate");
  }
  if (decision.size() != problem.dimension()) {
    throw std::invalid_argument("decision vector: " + std::to_string(decision.size()) +
                                " values for a problem of dimension " +
                                std::to_string(problem.dimension()) +
                                "; must be one per actuated cable");
  }
  for (Eigen::Index i = 0; i < decision.size(); ++i) {
    if (!std::isfinite(decision[i])) {
      throw std::invalid_argument("decision vector: force " + std::to_string(i) + " = " +
                                  Num(decision[i]) + " N; must be finite");
    }
  }
  if (problem.interrupt != nullptr && problem.interrupt->load(std::memory_order_relaxed)) {
    throw SearchInterrupted();
  }
  if (DeadlinePassed(problem)) throw SearchTimeLimitReached();
  const Structure& structure = *problem.structure;

  CandidateEvaluation candidate;
  candidate.forces = decision;
  // The paper always starts dynamic relaxation from the regular icosahedron: the structure's
  // initial positions (SolveOptions' default start).
  SolveOptions solve_options;
  if (problem.deadline != std::chrono::steady_clock::time_point::max()) {
    solve_options.time_limit_s = std::max(
        1e-9, std::chrono::duration<double>(problem.deadline - std::chrono::steady_clock::now())
                  .count());
  }
  candidate.equilibrium =
      problem.solver->Solve(structure, problem.FullActuation(decision), solve_options);
  // A solve cut short by the search's deadline says nothing about the candidate: not recorded.
  if (candidate.equilibrium.termination == EquilibriumTermination::kTimeLimit) {
    throw SearchTimeLimitReached();
  }
  candidate.converged = candidate.equilibrium.converged();

  std::string reasons;
  if (!candidate.converged) {
    const EquilibriumResult& eq = candidate.equilibrium;
    std::string reason = std::string("not converged: ") + ToString(eq.termination) + " after " +
                         std::to_string(eq.iterations) + " iterations, residual " +
                         Num(eq.residual) + " N";
    if (!eq.message.empty()) reason += " (" + eq.message + ")";
    AppendReason(&reasons, reason);
  } else {
    candidate.evaluation = Evaluate(structure, candidate.equilibrium.positions, problem.objective);
    if (!std::isfinite(candidate.evaluation.score)) {
      AppendReason(&reasons, "score = " + Num(candidate.evaluation.score) + " m; not finite");
    }
    if (problem.validity.check_rod_clearance) {
      candidate.clearance = MinimumRodClearance(structure, candidate.equilibrium.positions);
      const double min_gap = problem.validity.min_rod_clearance;
      const RodClearance& c = candidate.clearance;
      if (!(c.gap >= min_gap)) {
        AppendReason(&reasons, "rods " + std::to_string(c.rod_a) + " and " +
                                   std::to_string(c.rod_b) +
                                   (c.gap < 0 ? " overlap" : " too close") + ": gap " +
                                   Num(c.gap) + " m < " + Num(min_gap) + " m");
      }
    }
    const double lo = problem.validity.min_cable_length;
    const double hi = problem.validity.max_cable_length;
    if (!std::isnan(lo) || !std::isnan(hi)) {
      const Eigen::VectorXd& lengths = candidate.equilibrium.cable_lengths;
      for (int i = 0; i < problem.dimension(); ++i) {
        const int c = problem.actuated_cables.empty() ? i : problem.actuated_cables[i];
        const double length = lengths[c];
        if ((!std::isnan(lo) && length < lo) || (!std::isnan(hi) && length > hi)) {
          AppendReason(&reasons, structure.CableLabel(c) + " length " + Num(length) +
                                     " m outside the stroke [" + Num(lo) + ", " + Num(hi) +
                                     "] m");
          break;  // one cable is enough to explain the rejection
        }
      }
    }
  }
  for (Eigen::Index i = 0; i < decision.size(); ++i) {
    if (decision[i] < problem.force_min || decision[i] > problem.force_max) {
      AppendReason(&reasons, "force " + std::to_string(i) + " = " + Num(decision[i]) +
                                 " N outside [" + Num(problem.force_min) + ", " +
                                 Num(problem.force_max) + "] N");
      break;
    }
  }
  // The executable-step checks, only for a candidate that is valid otherwise (they re-solve the
  // ramp, so a candidate already refused is not worth it). Not counted as solves.
  if (reasons.empty() && problem.step_checker != nullptr) {
    candidate.step = problem.step_checker->Check(problem.FullActuation(decision),
                                                 candidate.equilibrium.positions);
    if (!candidate.step->passed) AppendReason(&reasons, "step: " + candidate.step->Reason());
  }
  if (reasons.empty() && problem.objective_kind == ObjectiveKind::kRobust &&
      problem.robust_form != RobustForm::kLinearised) {
    std::string why;
    if (ScenarioWorstDistances(problem, problem.FullActuation(decision),
                               candidate.equilibrium.positions, &candidate, &why)) {
      candidate.objective_value = candidate.objective_distances.minCoeff();
    } else {
      AppendReason(&reasons, why);
    }
  } else if (reasons.empty() && problem.objective_kind == ObjectiveKind::kRobust) {
    std::string why;
    if (LinearisedWorstDistances(problem, problem.FullActuation(decision),
                                 candidate.equilibrium.positions, &candidate.objective_distances,
                                 &why)) {
      candidate.objective_value = candidate.objective_distances.minCoeff();
    } else {
      AppendReason(&reasons, why);
    }
  }
  if (reasons.empty() && problem.objective_kind == ObjectiveKind::kTipping) {
    const double tipping = candidate.step.has_value() ? candidate.step->tipping_fraction
                                                      : std::numeric_limits<double>::quiet_NaN();
    candidate.objective_value =
        std::isfinite(tipping) ? tipping : 1.0 + std::max(candidate.evaluation.score, 0.0);
    candidate.objective_distances = Eigen::VectorXd::Constant(
        candidate.evaluation.distances.size(), candidate.objective_value);
  }
  candidate.valid = reasons.empty();
  candidate.invalid_reason = std::move(reasons);
  if (problem.candidate_observer) problem.candidate_observer(candidate);
  return candidate;
}

}  // namespace tensegrity
