#include "formfind/equilibrium.h"

#include <chrono>
#include <cmath>
#include <limits>
#include <sstream>
#include <stdexcept>

#include "formfind/statics.h"

namespace tensegrity {

const char* ToString(EquilibriumTermination termination) {
  switch (termination) {
    case EquilibriumTermination::kConverged: return "converged";
    case EquilibriumTermination::kMaxIterations: return "max_iterations";
    case EquilibriumTermination::kDiverged: return "diverged";
    case EquilibriumTermination::kFailed: return "failed";
    case EquilibriumTermination::kTimeLimit: return "time_limit";
  }
  return "unknown";
}

EquilibriumTermination EquilibriumTerminationFromString(const std::string& name) {
  for (auto t : {EquilibriumTermination::kConverged, EquilibriumTermination::kMaxIterations,
                 EquilibriumTermination::kDiverged, EquilibriumTermination::kFailed,
                 EquilibriumTermination::kTimeLimit}) {
    if (name == ToString(t)) return t;
  }
  throw std::invalid_argument("termination '" + name +
                              "': unknown; must be converged, max_iterations, diverged, failed or time_limit");
}

const char* ToString(Stability stability) {
  switch (stability) {
    case Stability::kNotComputed: return "not_computed";
    case Stability::kStable: return "stable";
    case Stability::kUnstable: return "unstable";
  }
  return "unknown";
}

std::string EquilibriumResult::BriefReport() const {
  std::ostringstream os;
  os << ToString(termination) << " after " << iterations << " iterations";
  if (energy_peaks > 0) os << " (" << energy_peaks << " kinetic-energy peaks)";
  os << ", residual " << residual << " N, rod-length error " << max_rod_length_error;
  if (!message.empty()) os << ": " << message;
  return os.str();
}

double SolveControl::SecondsLeft() const {
  if (!has_deadline()) return std::numeric_limits<double>::infinity();
  const double left =
      std::chrono::duration<double>(deadline - std::chrono::steady_clock::now()).count();
  return left > 0 ? left : 0.0;
}

EquilibriumResult EquilibriumSolver::Solve(const Structure& structure,
                                           const Eigen::VectorXd& actuation,
                                           const SolveOptions& options) const {
  ValidateActuation(structure, actuation);
  Positions start = options.start.size() == 0 ? structure.initial_positions() : options.start;
  if (start.cols() != structure.num_nodes()) {
    throw std::invalid_argument("start configuration: " + std::to_string(start.cols()) +
                                " nodes for a structure of " +
                                std::to_string(structure.num_nodes()) + "; must match");
  }
  if (!start.allFinite()) {
    throw std::invalid_argument("start configuration: a coordinate is not finite; all must be");
  }
  if (!(options.time_limit_s > 0)) {
    throw std::invalid_argument("time_limit_s = " + std::to_string(options.time_limit_s) +
                                " s; must be > 0 (infinity for none)");
  }
  try {
    ProjectOntoRodLengths(structure, &start);
  } catch (const std::invalid_argument& error) {
    throw std::invalid_argument(std::string("start configuration: ") + error.what());
  }
  const auto t0 = std::chrono::steady_clock::now();
  SolveControl control;
  control.record_trace = options.record_trace;
  // Limits beyond ~30 years are no limit (and would overflow the clock).
  if (options.time_limit_s < 1e9) {
    control.deadline = t0 + std::chrono::duration_cast<std::chrono::steady_clock::duration>(
                                std::chrono::duration<double>(options.time_limit_s));
  }
  EquilibriumResult result = DoSolve(structure, actuation, start, control);
  const auto t1 = std::chrono::steady_clock::now();
  result.wall_time_s = std::chrono::duration<double>(t1 - t0).count();
  if (result.positions.cols() != structure.num_nodes() || !result.positions.allFinite()) {
    result.termination = EquilibriumTermination::kDiverged;
    if (result.message.empty()) result.message = "non-finite node positions";
    result.positions = start;  // never hand out NaN coordinates
    return result;
  }
  result.cable_lengths = CableLengths(structure, result.positions);
  result.cable_tensions = CableTensions(structure, result.positions, actuation);
  Positions forces = CableForces(structure, result.positions, actuation);
  if (result.external_forces.cols() == forces.cols()) forces += result.external_forces;
  result.rod_compressions = RodCompressions(structure, result.positions, forces);
  result.residual =
      ResidualForces(structure, result.positions, forces).colwise().norm().maxCoeff();
  result.max_rod_length_error = MaxRodLengthError(structure, result.positions);
  // A cable whose ends coincide has no direction, and every solver leaves its force out
  // (CableForces); while it pulls, a balance without it is no equilibrium. Such a "solution"
  // is a collapse (e.g. a prism's rods folded onto one line, its polygon cables at zero length,
  // the residual exactly 0): reported as degenerated, not converged.
  if (result.converged()) {
    for (int c = 0; c < structure.num_cables(); ++c) {
      if (result.cable_lengths[c] > 0 || result.cable_tensions[c] == 0) continue;
      std::ostringstream os;
      os << "the geometry degenerated: " << structure.CableLabel(c)
         << " has coincident ends while it pulls with " << result.cable_tensions[c]
         << " N, so its force has no direction and the balance found is not an equilibrium ("
         << result.message << ")";
      result.termination = EquilibriumTermination::kDiverged;
      result.message = os.str();
      break;
    }
  }
  return result;
}

}  // namespace tensegrity
