#include "formfind/equilibrium.h"

#include <chrono>
#include <cmath>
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
  }
  return "unknown";
}

EquilibriumTermination EquilibriumTerminationFromString(const std::string& name) {
  for (auto t : {EquilibriumTermination::kConverged, EquilibriumTermination::kMaxIterations,
                 EquilibriumTermination::kDiverged, EquilibriumTermination::kFailed}) {
    if (name == ToString(t)) return t;
  }
  throw std::invalid_argument("termination '" + name +
                              "': unknown; must be converged, max_iterations, diverged or failed");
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
  ProjectOntoRodLengths(structure, &start);
  const auto t0 = std::chrono::steady_clock::now();
  EquilibriumResult result = DoSolve(structure, actuation, start, options.record_trace);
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
  const Positions forces = CableForces(structure, result.positions, actuation);
  result.rod_compressions = RodCompressions(structure, result.positions, forces);
  result.residual =
      ResidualForces(structure, result.positions, forces).colwise().norm().maxCoeff();
  result.max_rod_length_error = MaxRodLengthError(structure, result.positions);
  return result;
}

}  // namespace tensegrity
