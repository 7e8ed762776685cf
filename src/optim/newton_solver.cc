#include "optim/newton_solver.h"

#include <algorithm>
#include <cmath>
#include <memory>
#include <sstream>
#include <vector>
#include <stdexcept>

#include "formfind/dynamic_relaxation.h"
#include "formfind/internal/format.h"
#include "formfind/statics.h"
#include "optim/block_gauss_seidel.h"

namespace tensegrity {
namespace {

std::string Fmt(double value) { return internal::FormatNumber(value, 6); }

// The stopping tests both globalisations share, checked before each step: sets the termination
// and message and returns true when the iteration must stop.
bool Stopped(const NewtonSolverOptions& o, const SolveControl& control, double energy,
             double residual, int iteration, EquilibriumResult* result) {
  if (!std::isfinite(energy) || !std::isfinite(residual)) {
    result->termination = EquilibriumTermination::kDiverged;
    result->message = "non-finite energy or force after " + std::to_string(iteration) + " steps";
    return true;
  }
  if (residual <= o.residual_tolerance) {
    result->termination = EquilibriumTermination::kConverged;
    return true;
  }
  if (iteration >= o.max_iterations) {
    result->message = "residual " + Fmt(residual) + " N after " + std::to_string(iteration) +
                      " Newton steps (tolerance " + Fmt(o.residual_tolerance) + " N)";
    return true;
  }
  if (control.TimeUp()) {
    result->termination = EquilibriumTermination::kTimeLimit;
    result->message = "wall-clock limit reached after " + std::to_string(iteration) +
                      " Newton steps at residual " + Fmt(residual) + " N";
    return true;
  }
  return false;
}

// Stability at a configuration, with an existing ReducedHessian.
Stability ClassifyStability(const Structure& structure, const Eigen::VectorXd& actuation,
                            const RodConfiguration& configuration, double tolerance,
                            ReducedHessian* hessian) {
  const Positions positions = NodePositions(structure, configuration);
  Positions node_gradient;
  EnergyAndNodeGradient(structure, actuation, positions, &node_gradient);
  const TangentSpace tangent(structure, configuration);
  if (tangent.reduced_dimension() == 0) return Stability::kNotComputed;
  hessian->Assemble(structure, actuation, positions, node_gradient, configuration, tangent);
  if (!hessian->FactorizeLdlt()) return Stability::kNotComputed;
  return StabilityFromPivots(hessian->LdltPivots(), tolerance);
}

}  // namespace

const char* ToString(NewtonGlobalization globalization) {
  switch (globalization) {
    case NewtonGlobalization::kAuto: return "auto";
    case NewtonGlobalization::kLineSearch: return "line_search";
    case NewtonGlobalization::kTrustRegion: return "trust_region";
    case NewtonGlobalization::kInertiaCorrected: return "inertia_corrected";
  }
  return "unknown";
}

const char* ToString(NewtonWarmStart warm_start) {
  switch (warm_start) {
    case NewtonWarmStart::kAuto: return "auto";
    case NewtonWarmStart::kOff: return "off";
    case NewtonWarmStart::kOn: return "on";
  }
  return "unknown";
}

NewtonWarmStart NewtonWarmStartFromString(const std::string& name) {
  for (auto w : {NewtonWarmStart::kAuto, NewtonWarmStart::kOff, NewtonWarmStart::kOn}) {
    if (name == ToString(w)) return w;
  }
  throw std::invalid_argument("newton warm start '" + name + "': unknown; must be auto, off or on");
}

const char* ToString(NewtonWarmStartMethod method) {
  switch (method) {
    case NewtonWarmStartMethod::kDynamicRelaxation: return "dynamic_relaxation";
    case NewtonWarmStartMethod::kBlockGaussSeidel: return "block_gauss_seidel";
  }
  return "unknown";
}

NewtonWarmStartMethod NewtonWarmStartMethodFromString(const std::string& name) {
  for (auto m : {NewtonWarmStartMethod::kDynamicRelaxation, NewtonWarmStartMethod::kBlockGaussSeidel}) {
    if (name == ToString(m)) return m;
  }
  throw std::invalid_argument("newton warm start method '" + name +
                              "': unknown; must be dynamic_relaxation or block_gauss_seidel");
}

NewtonGlobalization NewtonGlobalizationFromString(const std::string& name) {
  for (auto g : {NewtonGlobalization::kAuto, NewtonGlobalization::kLineSearch,
                 NewtonGlobalization::kTrustRegion, NewtonGlobalization::kInertiaCorrected}) {
    if (name == ToString(g)) return g;
  }
  throw std::invalid_argument("newton globalization '" + name +
                              "': unknown; must be auto, line_search, trust_region or inertia_corrected");
}

bool NewtonSolverOptions::IsValid(std::string* why) const {
  auto bad = [&](const std::string& m) {
    if (why) *why = "newton: " + m;
    return false;
  };
  if (!(std::isfinite(residual_tolerance) && residual_tolerance > 0)) {
    return bad("residual_tolerance = " + Fmt(residual_tolerance) + " N; must be finite and > 0");
  }
  if (max_iterations < 1) return bad("max_iterations = " + std::to_string(max_iterations) + "; must be >= 1");
  if (dense_max_dimension < 0) {
    return bad("dense_max_dimension = " + std::to_string(dense_max_dimension) + "; must be >= 0");
  }
  if (!(armijo > 0 && armijo < 0.5)) return bad("armijo = " + Fmt(armijo) + "; must be in (0, 0.5)");
  if (max_line_search_steps < 1) {
    return bad("max_line_search_steps = " + std::to_string(max_line_search_steps) + "; must be >= 1");
  }
  if (!(std::isfinite(max_step) && max_step > 0)) return bad("max_step = " + Fmt(max_step) + "; must be finite and > 0");
  if (!(std::isfinite(initial_damping) && initial_damping > 0)) {
    return bad("initial_damping = " + Fmt(initial_damping) + "; must be finite and > 0");
  }
  if (!(std::isfinite(max_damping) && max_damping > initial_damping)) {
    return bad("max_damping = " + Fmt(max_damping) + "; must be finite and > initial_damping");
  }
  if (!(std::isfinite(trust_region_initial_damping) && trust_region_initial_damping > 0)) {
    return bad("trust_region_initial_damping = " + Fmt(trust_region_initial_damping) +
               "; must be finite and > 0");
  }
  if (!(std::isfinite(trust_region_warm_start_damping) && trust_region_warm_start_damping > 0)) {
    return bad("trust_region_warm_start_damping = " + Fmt(trust_region_warm_start_damping) +
               "; must be finite and > 0");
  }
  if (!(trust_region_damping_floor > 0 && trust_region_damping_floor < 1)) {
    return bad("trust_region_damping_floor = " + Fmt(trust_region_damping_floor) +
               "; must be in (0, 1)");
  }
  if (trust_region_cg_iterations < 0) {
    return bad("trust_region_cg_iterations = " + std::to_string(trust_region_cg_iterations) +
               "; must be >= 0");
  }
  if (!(trust_region_cg_tolerance > 0 && trust_region_cg_tolerance < 1)) {
    return bad("trust_region_cg_tolerance = " + Fmt(trust_region_cg_tolerance) +
               "; must be in (0, 1)");
  }
  if (!(trust_region_min_gain_ratio >= 0 && trust_region_min_gain_ratio < 0.25)) {
    return bad("trust_region_min_gain_ratio = " + Fmt(trust_region_min_gain_ratio) +
               "; must be in [0, 0.25)");
  }
  if (!(std::isfinite(min_pivot) && min_pivot > 0 && min_pivot < 1)) {
    return bad("min_pivot = " + Fmt(min_pivot) + "; must be in (0, 1)");
  }
  if (!(std::isfinite(warm_start_residual) && warm_start_residual >= 0)) {
    return bad("warm_start_residual = " + Fmt(warm_start_residual) +
               " N; must be finite and >= 0");
  }
  if (warm_start_max_iterations < 1) {
    return bad("warm_start_max_iterations = " + std::to_string(warm_start_max_iterations) +
               "; must be >= 1");
  }
  if (warm_start_max_sweeps < 1) {
    return bad("warm_start_max_sweeps = " + std::to_string(warm_start_max_sweeps) +
               "; must be >= 1");
  }
  if (!(stability_tolerance >= 0 && stability_tolerance < 1)) {
    return bad("stability_tolerance = " + Fmt(stability_tolerance) + "; must be in [0, 1)");
  }
  return true;
}

NewtonSolver::NewtonSolver(const NewtonSolverOptions& options) : options_(options) {
  std::string why;
  if (!options_.IsValid(&why)) throw std::invalid_argument(why);
}

namespace {

// The reduced Hessian a solve works with. Sparse and keep_symbolic_analysis: the calling
// thread's workspace, whose pattern, assembly slots and CHOLMOD analysis (ReducedHessian keeps
// them while the gauge is the same) survive to the next solve of a structure with the same rods
// and cables; otherwise (dense, the option off, or the workspace busy: a solve inside a solve)
// a fresh one. Release() on destruction.
class HessianLease {
 public:
  HessianLease(const NewtonSolverOptions& o, const Structure& structure) {
    const int reduced_dimension = std::max(0, 5 * structure.num_rods() - 6);
    const bool sparse = UseSparse(o.linear_solver, o.dense_max_dimension, reduced_dimension);
    Workspace& workspace = ThreadWorkspace();
    if (sparse && o.keep_symbolic_analysis && !workspace.busy) {
      std::vector<int> members;
      members.reserve(2 * (structure.num_rods() + structure.num_cables()) + 1);
      members.push_back(structure.num_nodes());
      for (const Rod& rod : structure.rods()) members.insert(members.end(), {rod.node_a, rod.node_b});
      for (const Cable& cable : structure.cables()) {
        members.insert(members.end(), {cable.node_a, cable.node_b});
      }
      if (!workspace.hessian || workspace.members != members) {
        workspace.hessian = std::make_unique<ReducedHessian>(true);
        workspace.members = std::move(members);
      }
      workspace.busy = true;
      workspace_ = &workspace;
      hessian_ = workspace.hessian.get();
    } else {
      own_ = std::make_unique<ReducedHessian>(sparse);
      hessian_ = own_.get();
    }
  }
  ~HessianLease() {
    if (workspace_ != nullptr) workspace_->busy = false;
  }
  HessianLease(const HessianLease&) = delete;
  HessianLease& operator=(const HessianLease&) = delete;

  ReducedHessian& operator*() const { return *hessian_; }
  ReducedHessian* operator->() const { return hessian_; }

 private:
  struct Workspace {
    std::vector<int> members;  // #nodes, then the node pairs of the rods, then of the cables
    std::unique_ptr<ReducedHessian> hessian;
    bool busy = false;
  };
  static Workspace& ThreadWorkspace() {
    thread_local Workspace workspace;
    return workspace;
  }
  Workspace* workspace_ = nullptr;
  std::unique_ptr<ReducedHessian> own_;
  ReducedHessian* hessian_ = nullptr;
};

// The line-search path (NewtonGlobalization::kLineSearch).
EquilibriumResult SolveByLineSearch(const NewtonSolverOptions& o, const Structure& structure,
                                    const Eigen::VectorXd& actuation, const Positions& start,
                                    const SolveControl& control) {
  EquilibriumResult result;
  RodConfiguration configuration = RodConfigurationFromPositions(structure, start);
  Positions positions = NodePositions(structure, configuration);
  Positions node_gradient;
  double energy = EnergyAndNodeGradient(structure, actuation, positions, &node_gradient);
  double residual = MaxResidualFromNodeGradient(structure, configuration, node_gradient);

  HessianLease lease(o, structure);
  ReducedHessian& hessian = *lease;
  double mean_rod_length = 0;
  for (const Rod& rod : structure.rods()) mean_rod_length += rod.length / structure.num_rods();

  Positions trial_positions, trial_gradient;
  int iteration = 0;
  double last_damping = 0;  // relative damping of the previous step (warm start)
  result.termination = EquilibriumTermination::kMaxIterations;
  for (;; ++iteration) {
    if (Stopped(o, control, energy, residual, iteration, &result)) break;
    const TangentSpace tangent(structure, configuration);
    const Eigen::VectorXd gradient = tangent.Reduce(tangent.PullBack(structure, node_gradient));
    hessian.Assemble(structure, actuation, positions, node_gradient, configuration, tangent);
    const double scale = std::max(hessian.MaxAbsDiagonal(), 1e-300);

    // Damped Cholesky: undamped first; else from the last damping (or the initial one), ×10.
    double damping = 0;
    bool factored = hessian.FactorizeCholesky(0.0);
    if (!factored) {
      damping = std::max(o.initial_damping, 0.1 * last_damping);
      while (!(factored = hessian.FactorizeCholesky(damping * scale)) && damping <= o.max_damping) {
        damping *= 10;
      }
    }
    if (!factored) {
      result.termination = EquilibriumTermination::kFailed;
      result.message = "the damped Hessian stayed indefinite up to damping " + Fmt(o.max_damping);
      break;
    }
    last_damping = damping;
    const Eigen::VectorXd step = -hessian.Solve(gradient);
    const double slope = gradient.dot(step);  // < 0: a descent direction
    Eigen::VectorXd full_step = tangent.Expand(step);
    double largest = 0;
    for (int r = 0; r < structure.num_rods(); ++r) {
      largest = std::max(largest, full_step.segment<3>(5 * r).norm() / mean_rod_length);
      largest = std::max(largest, full_step.segment<2>(5 * r + 3).norm());
    }
    if (!std::isfinite(largest) || !(slope < 0)) {
      result.termination = EquilibriumTermination::kFailed;
      result.message = "the Newton step is not a descent direction (linear solve failed)";
      break;
    }
    double alpha = largest > o.max_step ? o.max_step / largest : 1.0;

    // Backtracking line search on E; near convergence E changes below its rounding noise, and
    // a step is then accepted when it lowers the residual force.
    const double noise = 1e-13 * (std::abs(energy) + 1e-12);
    bool accepted = false;
    RodConfiguration trial;
    double trial_energy = 0, trial_residual = 0;
    for (int k = 0; k < o.max_line_search_steps; ++k, alpha *= 0.5) {
      trial = tangent.Retract(configuration, alpha * full_step);
      NodePositions(structure, trial, &trial_positions);
      trial_energy = EnergyAndNodeGradient(structure, actuation, trial_positions, &trial_gradient);
      if (!std::isfinite(trial_energy)) continue;
      if (trial_energy <= energy + o.armijo * alpha * slope) {
        accepted = true;
      } else if (trial_energy <= energy + noise) {
        trial_residual = MaxResidualFromNodeGradient(structure, trial, trial_gradient);
        accepted = trial_residual < residual;
      }
      if (accepted) break;
    }
    if (!accepted) {
      result.termination = EquilibriumTermination::kFailed;
      result.message = "line search found no decrease at residual " + Fmt(residual) + " N";
      break;
    }
    configuration = std::move(trial);
    std::swap(positions, trial_positions);
    std::swap(node_gradient, trial_gradient);
    energy = trial_energy;
    residual = MaxResidualFromNodeGradient(structure, configuration, node_gradient);
  }

  result.iterations = iteration;
  result.positions = NodePositions(structure, configuration);
  if (result.converged() && o.compute_stability) {
    result.stability =
        ClassifyStability(structure, actuation, configuration, o.stability_tolerance, &hessian);
  }
  if (result.message.empty()) {
    result.message = std::string(ToString(result.termination)) + " in " +
                     std::to_string(iteration) + " Newton steps (" +
                     (hessian.sparse() ? "sparse" : "dense") + ")";
  }
  return result;
}

// The trust-region path (NewtonGlobalization::kTrustRegion): Levenberg–Marquardt steps
// (H + λ·scale I) δ = −g with the gain-ratio update of λ, on the corotational retraction.
EquilibriumResult SolveByTrustRegion(const NewtonSolverOptions& o, const Structure& structure,
                                     const Eigen::VectorXd& actuation, const Positions& start,
                                     const SolveControl& control, bool inertia_correcting,
                                     double initial_damping) {
  EquilibriumResult result;
  RodConfiguration configuration = RodConfigurationFromPositions(structure, start);
  Positions positions = NodePositions(structure, configuration);
  Positions node_gradient;
  double energy = EnergyAndNodeGradient(structure, actuation, positions, &node_gradient);
  double residual = MaxResidualFromNodeGradient(structure, configuration, node_gradient);

  HessianLease lease(o, structure);
  ReducedHessian& hessian = *lease;
  const CorotationalRetraction retraction(structure);

  Positions trial_positions, trial_gradient;
  std::unique_ptr<TangentSpace> tangent;
  Eigen::VectorXd gradient;
  double scale = 1;
  bool assembled = false;
  double damping = initial_damping, growth = 2;
  // The corotational model by preconditioned CG (trust_region_cg_iterations).
  const bool corrected = o.trust_region_cg_iterations > 0 && !o.trust_region_corotational_model &&
                         !inertia_correcting && hessian.sparse();
  CorotationalRetraction::SecondOrderOperator second_order;
  // H v, and the model's Hessian times v: H v, plus G v with the corrected model.
  auto hessian_product = [&](const Eigen::VectorXd& v) -> Eigen::VectorXd {
    return hessian.sparse() ? Eigen::VectorXd(hessian.sparse_matrix() * v)
                            : Eigen::VectorXd(hessian.dense_matrix() * v);
  };
  auto model_product = [&](const Eigen::VectorXd& v) -> Eigen::VectorXd {
    Eigen::VectorXd product = hessian_product(v);
    if (corrected) product += second_order.Apply(v);
    return product;
  };
  int iteration = 0;
  result.termination = EquilibriumTermination::kMaxIterations;
  for (;; ++iteration) {
    if (Stopped(o, control, energy, residual, iteration, &result)) break;
    if (!assembled) {
      // The gauge of the previous step kept where it still serves: the same reduced pattern,
      // so the sparse symbolic analysis is made once per solve.
      tangent = tangent ? std::make_unique<TangentSpace>(structure, configuration, *tangent)
                        : std::make_unique<TangentSpace>(structure, configuration);
      gradient = tangent->Reduce(tangent->PullBack(structure, node_gradient));
      hessian.Assemble(structure, actuation, positions, node_gradient, configuration, *tangent);
      if (o.trust_region_corotational_model) {
        hessian.AddMatrix(retraction.SecondOrderTerm(structure, *tangent, configuration, positions,
                                                     node_gradient));
      } else if (corrected) {
        second_order = retraction.SecondOrderOperatorAt(structure, *tangent, configuration,
                                                        positions, node_gradient);
      }
      scale = std::max(hessian.MaxAbsDiagonal(), 1e-300);
      assembled = true;
    }
    bool factored;
    if (inertia_correcting) {
      // One LDLᵀ of H + λ·scale I, its negative pivots flipped: a descent step at any λ.
      while (!(factored = hessian.FactorizeModifiedLdlt(damping * scale, o.min_pivot * scale)) &&
             damping <= o.max_damping) {
        damping = std::max(4 * damping, o.initial_damping);
      }
    } else {
      // The smallest damping of the schedule at which H + λ·scale I is positive definite.
      while (!(factored = hessian.FactorizeCholesky(damping * scale)) && damping <= o.max_damping) {
        damping = std::max(4 * damping, o.initial_damping);
      }
    }
    if (!factored) {
      result.termination = EquilibriumTermination::kFailed;
      result.message = "the damped Hessian stayed indefinite up to damping " + Fmt(o.max_damping);
      break;
    }
    Eigen::VectorXd step = -hessian.Solve(gradient);
    bool corrected_step = corrected;  // the step and its predicted decrease from H + G
    if (corrected) {
      // Preconditioned CG on m(δ) = gᵀδ + ½ δᵀ (H + G + λ·scale I) δ from δ = 0, preconditioner
      // (H + λ·scale I)⁻¹: the first direction is the plain step. At negative curvature the last
      // iterate is kept (the plain step when that is the first direction).
      const double shift = damping * scale;
      Eigen::VectorXd x = Eigen::VectorXd::Zero(step.size());
      Eigen::VectorXd r = -gradient;
      Eigen::VectorXd z = step;
      Eigen::VectorXd p = z;
      double rz = r.dot(z);
      const double stop = o.trust_region_cg_tolerance * o.trust_region_cg_tolerance * rz;
      for (int k = 0; k < o.trust_region_cg_iterations; ++k) {
        const Eigen::VectorXd ap = model_product(p) + shift * p;
        const double curvature = p.dot(ap);
        if (!(curvature > 0)) {
          if (k == 0) {
            x = step;
            corrected_step = false;  // along the plain step H + G is not convex: H's model
          }
          break;
        }
        const double alpha = rz / curvature;
        x += alpha * p;
        r -= alpha * ap;
        if (k + 1 == o.trust_region_cg_iterations) break;
        z = hessian.Solve(r);
        const double rz_next = r.dot(z);
        if (!(rz_next > stop)) break;
        p = z + (rz_next / rz) * p;
        rz = rz_next;
      }
      step = x;
    }
    double predicted;
    if (inertia_correcting) {
      // Decrease of the model the step minimises, m(δ) = E + gᵀδ + ½ δᵀMδ (M = L|D|Lᵀ): −½ gᵀδ.
      predicted = -0.5 * gradient.dot(step);
    } else {
      const Eigen::VectorXd curvature =
          corrected_step ? model_product(step) : hessian_product(step);
      // Decrease of the quadratic model m(δ) = E + gᵀδ + ½ δᵀHδ (H + G with the corrected one).
      predicted = -(gradient.dot(step) + 0.5 * step.dot(curvature));
    }
    if (!step.allFinite() || !(gradient.dot(step) < 0)) {
      result.termination = EquilibriumTermination::kFailed;
      result.message = "the Newton step is not a descent direction (linear solve failed)";
      break;
    }
    const RodConfiguration trial = retraction.Retract(structure, *tangent, configuration,
                                                      positions, tangent->Expand(step));
    NodePositions(structure, trial, &trial_positions);
    const double trial_energy =
        EnergyAndNodeGradient(structure, actuation, trial_positions, &trial_gradient);
    const double gain_ratio = (energy - trial_energy) / predicted;
    // Near convergence E changes below its rounding noise: a step is then accepted when it
    // lowers the residual force.
    const double noise = 1e-13 * (std::abs(energy) + 1e-12);
    bool accepted = std::isfinite(trial_energy) && gain_ratio > o.trust_region_min_gain_ratio;
    double trial_residual = 0;
    if (std::isfinite(trial_energy) && (accepted || trial_energy <= energy + noise)) {
      trial_residual = MaxResidualFromNodeGradient(structure, trial, trial_gradient);
      accepted = accepted || trial_residual < residual;
    }
    if (accepted) {
      // A change of E within its rounding noise says nothing about the model: a full step then.
      const double ratio = std::abs(energy - trial_energy) <= noise || !std::isfinite(gain_ratio)
                               ? 1.0
                               : std::clamp(gain_ratio, 0.0, 1.0);
      damping *= std::max(o.trust_region_damping_floor, 1.0 - std::pow(2.0 * ratio - 1.0, 3));
      if (damping < 1e-12) damping = 0;
      growth = 2;
      configuration = trial;
      std::swap(positions, trial_positions);
      std::swap(node_gradient, trial_gradient);
      energy = trial_energy;
      residual = trial_residual;
      assembled = false;
    } else {
      damping = std::max(damping * growth, o.initial_damping);
      growth *= 2;
      if (damping > o.max_damping) {
        result.termination = EquilibriumTermination::kFailed;
        result.message = "the trust region shrank to nothing at residual " + Fmt(residual) + " N";
        break;
      }
    }
  }

  result.iterations = iteration;
  result.positions = NodePositions(structure, configuration);
  if (result.converged() && o.compute_stability) {
    result.stability =
        ClassifyStability(structure, actuation, configuration, o.stability_tolerance, &hessian);
  }
  if (result.message.empty()) {
    result.message = std::string(ToString(result.termination)) + " in " +
                     std::to_string(iteration) + " Newton steps (" +
                     (hessian.sparse() ? "sparse" : "dense") + ", trust region)";
  }
  return result;
}

}  // namespace

EquilibriumResult NewtonSolver::DoSolve(const Structure& structure,
                                        const Eigen::VectorXd& actuation, const Positions& start,
                                        const SolveControl& control) const {
  NewtonGlobalization globalization = options_.globalization;
  const int reduced_dimension = std::max(0, 5 * structure.num_rods() - 6);
  if (globalization == NewtonGlobalization::kAuto) {
    globalization = reduced_dimension > options_.dense_max_dimension
                        ? NewtonGlobalization::kTrustRegion
                        : NewtonGlobalization::kLineSearch;
  }
  // The warm start: DR to a loose residual; Newton goes on from its positions (when finite).
  Positions warm_start;
  int warm_start_steps = 0;
  const bool warm = options_.warm_start_residual > 0 &&
                    (options_.warm_start == NewtonWarmStart::kOn ||
                     (options_.warm_start == NewtonWarmStart::kAuto &&
                      reduced_dimension > options_.dense_max_dimension));
  const bool gauss_seidel =
      options_.warm_start_method == NewtonWarmStartMethod::kBlockGaussSeidel;
  if (warm && gauss_seidel) {
    const BlockGaussSeidelResult relaxed = RelaxByBlockGaussSeidel(
        structure, actuation, start,
        {.max_sweeps = options_.warm_start_max_sweeps,
         .residual_tolerance = options_.warm_start_residual});
    warm_start_steps = relaxed.sweeps;
    if (relaxed.positions.allFinite()) warm_start = relaxed.positions;
  } else if (warm) {
    const DynamicRelaxation relaxation({.residual_tolerance = options_.warm_start_residual,
                                        .max_iterations = options_.warm_start_max_iterations,
                                        .back_step = true,
                                        .mass_scheme = MassScheme::kStiffness});
    SolveOptions warm_options{.start = start};
    if (control.has_deadline()) warm_options.time_limit_s = std::max(control.SecondsLeft(), 1e-9);
    const EquilibriumResult relaxed = relaxation.Solve(structure, actuation, warm_options);
    warm_start_steps = relaxed.iterations;
    if (relaxed.positions.allFinite()) warm_start = relaxed.positions;
  }
  const Positions& newton_start = warm_start.size() > 0 ? warm_start : start;
  const double trust_region_damping = warm_start.size() > 0
                                          ? options_.trust_region_warm_start_damping
                                          : options_.trust_region_initial_damping;
  EquilibriumResult result;
  switch (globalization) {
    case NewtonGlobalization::kTrustRegion:
      result = SolveByTrustRegion(options_, structure, actuation, newton_start, control, false,
                                  trust_region_damping);
      break;
    case NewtonGlobalization::kInertiaCorrected:
      result = SolveByTrustRegion(options_, structure, actuation, newton_start, control, true,
                                  trust_region_damping);
      break;
    default:
      result = SolveByLineSearch(options_, structure, actuation, newton_start, control);
      break;
  }
  if (warm) {
    result.message += " after " + std::to_string(warm_start_steps) +
                      (gauss_seidel ? " block Gauss-Seidel warm-start sweeps"
                                    : " DR warm-start steps");
  }
  return result;
}

Stability EquilibriumStability(const Structure& structure, const Eigen::VectorXd& actuation,
                               const Positions& positions, double relative_tolerance,
                               LinearSolverType linear_solver, int dense_max_dimension) {
  ValidateActuation(structure, actuation);
  if (positions.cols() != structure.num_nodes() || !positions.allFinite()) {
    throw std::invalid_argument("stability: positions must be 3 × " +
                                std::to_string(structure.num_nodes()) + " and finite");
  }
  const RodConfiguration configuration = RodConfigurationFromPositions(structure, positions);
  const int reduced_dimension = std::max(0, 5 * structure.num_rods() - 6);
  ReducedHessian hessian(UseSparse(linear_solver, dense_max_dimension, reduced_dimension));
  return ClassifyStability(structure, actuation, configuration, relative_tolerance, &hessian);
}

}  // namespace tensegrity
