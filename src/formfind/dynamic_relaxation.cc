#include "formfind/dynamic_relaxation.h"

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <sstream>
#include <stdexcept>

#include "formfind/internal/dr_problem.h"
#include "formfind/internal/dr_relax.h"
#include "formfind/internal/format.h"
#include "formfind/statics.h"

namespace tensegrity {

const char* ToString(RodConstraint rod_constraint) {
  switch (rod_constraint) {
    case RodConstraint::kProjection:
      return "projection";
    case RodConstraint::kPaper:
      return "paper";
  }
  return "unknown";
}

RodConstraint RodConstraintFromString(const std::string& name) {
  for (auto r : {RodConstraint::kProjection, RodConstraint::kPaper}) {
    if (name == ToString(r)) return r;
  }
  throw std::invalid_argument("rod_constraint '" + name +
                              "': unknown; must be projection or paper");
}

const char* ToString(MassScheme mass_scheme) {
  switch (mass_scheme) {
    case MassScheme::kUniform:
      return "uniform";
    case MassScheme::kStiffness:
      return "stiffness";
    case MassScheme::kAdaptiveTimeStep:
      return "adaptive-time-step";
  }
  return "unknown";
}

MassScheme MassSchemeFromString(const std::string& name) {
  for (auto m : {MassScheme::kUniform, MassScheme::kStiffness, MassScheme::kAdaptiveTimeStep}) {
    if (name == ToString(m)) return m;
  }
  throw std::invalid_argument("mass_scheme '" + name +
                              "': unknown; must be uniform, stiffness or adaptive-time-step");
}

namespace {

std::string Fmt(double value) { return internal::FormatNumber(value, 6); }

}  // namespace

bool DynamicRelaxationOptions::IsValid(std::string* why) const {
  auto bad = [&](const std::string& message) {
    if (why) *why = message;
    return false;
  };
  if (!(std::isfinite(time_step) && time_step > 0)) {
    return bad("time_step = " + Fmt(time_step) + " s; must be finite and > 0");
  }
  if (!(std::isfinite(nodal_mass) && nodal_mass > 0)) {
    return bad("nodal_mass = " + Fmt(nodal_mass) + " kg; must be finite and > 0");
  }
  if (!(std::isfinite(residual_tolerance) && residual_tolerance > 0)) {
    return bad("residual_tolerance = " + Fmt(residual_tolerance) + " N; must be finite and > 0");
  }
  if (max_iterations < 1) {
    return bad("max_iterations = " + std::to_string(max_iterations) + "; must be >= 1");
  }
  if (rod_constraint != RodConstraint::kProjection && rod_constraint != RodConstraint::kPaper) {
    return bad("rod_constraint = " + std::to_string(static_cast<int>(rod_constraint)) +
               "; must be projection or paper");
  }
  if (mass_scheme != MassScheme::kUniform && mass_scheme != MassScheme::kStiffness &&
      mass_scheme != MassScheme::kAdaptiveTimeStep) {
    return bad("mass_scheme = " + std::to_string(static_cast<int>(mass_scheme)) +
               "; must be uniform, stiffness or adaptive-time-step");
  }
  if (!(std::isfinite(mass_safety_factor) && mass_safety_factor >= 1)) {
    return bad("mass_safety_factor = " + Fmt(mass_safety_factor) +
               "; must be finite and >= 1 (1: the leapfrog stability bound)");
  }
  if (mass_scheme != MassScheme::kUniform && rod_constraint == RodConstraint::kPaper) {
    return bad(std::string("mass_scheme = ") + ToString(mass_scheme) +
               " with rod_constraint = paper; the " + ToString(mass_scheme) +
               " masses need rod_constraint = projection (the paper's rod force holds the rod "
               "lengths at the acceleration level only, and with these longer steps they drift "
               "by up to 3 %)");
  }
  return true;
}

DynamicRelaxation::DynamicRelaxation(const DynamicRelaxationOptions& options) : options_(options) {
  std::string why;
  if (!options_.IsValid(&why)) {
    throw std::invalid_argument("dynamic relaxation options: " + why);
  }
}

EquilibriumResult DynamicRelaxation::DoSolve(const Structure& structure,
                                             const Eigen::VectorXd& actuation,
                                             const Positions& start,
                                             const SolveControl& control) const {
  const dr_internal::Problem problem = dr_internal::Flatten(structure, actuation);
  EquilibriumTrace trace;
  if (control.record_trace) {
    const std::size_t expected = std::min(options_.max_iterations, 1 << 16);
    trace.kinetic_energy.reserve(expected);
    trace.force_sum.reserve(expected);
  }
  EquilibriumResult result;
  const dr_internal::Outcome out =
      dr_internal::RelaxProblem(problem, options_, start, control, &trace, &result.positions);
  result.termination = out.termination;
  result.iterations = out.iterations;
  result.energy_peaks = out.energy_peaks;
  result.max_rod_length_error_during_run = out.max_rod_error;
  if (control.record_trace) result.trace = std::move(trace);

  std::ostringstream os;
  switch (out.termination) {
    case EquilibriumTermination::kConverged:
      os << "largest residual nodal force " << out.residual << " N < tolerance "
         << options_.residual_tolerance << " N";
      break;
    case EquilibriumTermination::kMaxIterations:
      os << "iteration cap " << options_.max_iterations
         << " reached with largest residual nodal force " << out.residual << " N >= tolerance "
         << options_.residual_tolerance << " N";
      break;
    case EquilibriumTermination::kDiverged:
      os << "a non-finite force or velocity at iteration " << out.iterations;
      if (options_.mass_scheme == MassScheme::kUniform) {
        os << " (time_step " << options_.time_step << " s too large for nodal_mass "
           << options_.nodal_mass << " kg and the cable stiffness?)";
      }
      os << "; positions are the start";
      break;
    case EquilibriumTermination::kFailed:
      os << "internal error";
      break;
    case EquilibriumTermination::kTimeLimit:
      os << "wall-clock limit reached after " << out.iterations
         << " iterations with largest residual nodal force " << out.residual << " N";
      break;
  }
  os << " (" << ToString(options_.rod_constraint) << " rod constraint"
     << (options_.back_step ? ", back-step" : "");
  if (options_.mass_scheme != MassScheme::kUniform) {
    os << ", " << ToString(options_.mass_scheme) << " masses, safety factor "
       << options_.mass_safety_factor;
    if (out.mass_raises > 0) {
      os << " raised to "
         << options_.mass_safety_factor * std::pow(dr_internal::kMassRaise, out.mass_raises)
         << " after " << out.mass_raises << " potential-energy rise"
         << (out.mass_raises > 1 ? "s" : "") << " between restarts";
    }
  }
  os << ")";
  result.message = os.str();
  return result;
}

Eigen::VectorXd FictitiousNodalMasses(const Structure& structure, const Positions& positions,
                                      const Eigen::VectorXd& actuation,
                                      const DynamicRelaxationOptions& options) {
  std::string why;
  if (!options.IsValid(&why)) {
    throw std::invalid_argument("dynamic relaxation options: " + why);
  }
  ValidateActuation(structure, actuation);
  const int n = structure.num_nodes();
  if (positions.cols() != n) {
    throw std::invalid_argument("positions: " + std::to_string(positions.cols()) +
                                " nodes for a structure of " + std::to_string(n) + "; must match");
  }
  if (!positions.allFinite()) {
    throw std::invalid_argument("positions: a coordinate is not finite; all must be");
  }
  if (options.mass_scheme == MassScheme::kUniform) {
    return Eigen::VectorXd::Constant(n, options.nodal_mass);
  }
  return dr_internal::StiffnessMasses(dr_internal::Flatten(structure, actuation), positions,
                                      options);
}

}  // namespace tensegrity
