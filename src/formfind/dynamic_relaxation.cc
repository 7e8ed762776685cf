#include "formfind/dynamic_relaxation.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <sstream>
#include <stdexcept>
#include <utility>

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

namespace {

// DoSolve's result for the kernel's outcome `out` and final positions (moved from *positions).
EquilibriumResult ResultOf(const DynamicRelaxationOptions& options,
                           const dr_internal::Outcome& out, Positions* positions) {
  EquilibriumResult result;
  result.positions = std::move(*positions);
  result.termination = out.termination;
  result.iterations = out.iterations;
  result.energy_peaks = out.energy_peaks;
  result.max_rod_length_error_during_run = out.max_rod_error;

  std::ostringstream os;
  switch (out.termination) {
    case EquilibriumTermination::kConverged:
      os << "largest residual nodal force " << out.residual << " N < tolerance "
         << options.residual_tolerance << " N";
      break;
    case EquilibriumTermination::kMaxIterations:
      os << "iteration cap " << options.max_iterations
         << " reached with largest residual nodal force " << out.residual << " N >= tolerance "
         << options.residual_tolerance << " N";
      break;
    case EquilibriumTermination::kDiverged:
      os << "a non-finite force or velocity at iteration " << out.iterations;
      if (options.mass_scheme == MassScheme::kUniform) {
        os << " (time_step " << options.time_step << " s too large for nodal_mass "
           << options.nodal_mass << " kg and the cable stiffness?)";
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
  os << " (" << ToString(options.rod_constraint) << " rod constraint"
     << (options.back_step ? ", back-step" : "");
  if (options.mass_scheme != MassScheme::kUniform) {
    os << ", " << ToString(options.mass_scheme) << " masses, safety factor "
       << options.mass_safety_factor;
    if (out.mass_raises > 0) {
      os << " raised to "
         << options.mass_safety_factor * std::pow(dr_internal::kMassRaise, out.mass_raises)
         << " after " << out.mass_raises << " potential-energy rise"
         << (out.mass_raises > 1 ? "s" : "") << " between restarts";
    }
  }
  os << ")";
  result.message = os.str();
  return result;
}

bool SameBits(const Positions& a, const Positions& b) {
  return a.rows() == b.rows() && a.cols() == b.cols() &&
         (a.size() == 0 || std::memcmp(a.data(), b.data(), sizeof(double) * a.size()) == 0);
}

// FNV-1a over the bytes of the actuation vector.
std::size_t HashOf(const Eigen::VectorXd& actuation) {
  std::uint64_t hash = 14695981039346656037ull;
  const auto* bytes = reinterpret_cast<const unsigned char*>(actuation.data());
  for (std::size_t i = 0; i < sizeof(double) * actuation.size(); ++i) {
    hash = (hash ^ bytes[i]) * 1099511628211ull;
  }
  return static_cast<std::size_t>(hash);
}

}  // namespace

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
  Positions positions;
  const dr_internal::Outcome out =
      dr_internal::RelaxProblem(problem, options_, start, control, &trace, &positions);
  EquilibriumResult result = ResultOf(options_, out, &positions);
  if (control.record_trace) result.trace = std::move(trace);
  return result;
}

DynamicRelaxationBatch::DynamicRelaxationBatch(const DynamicRelaxationOptions& options,
                                               std::shared_ptr<const Structure> structure,
                                               const std::vector<Eigen::VectorXd>& actuations,
                                               int threads)
    : DynamicRelaxation(options), structure_(std::move(structure)) {
  if (structure_ == nullptr) {
    throw std::invalid_argument("dynamic relaxation batch: the structure is null");
  }
  if (threads < 1) {
    throw std::invalid_argument("dynamic relaxation batch: threads = " + std::to_string(threads) +
                                "; must be >= 1");
  }
  for (std::size_t k = 0; k < actuations.size(); ++k) {
    try {
      ValidateActuation(*structure_, actuations[k]);
    } catch (const std::invalid_argument& error) {
      throw std::invalid_argument("dynamic relaxation batch: actuation " + std::to_string(k) +
                                  ": " + error.what());
    }
  }
  // The start as Solve() hands it to DoSolve: the initial positions projected onto the rods.
  start_ = structure_->initial_positions();
  ProjectOntoRodLengths(*structure_, &start_);
  const auto t0 = std::chrono::steady_clock::now();
  actuations_ = actuations;
  std::vector<const double*> forces;
  forces.reserve(actuations_.size());
  for (std::size_t k = 0; k < actuations_.size(); ++k) {
    index_.emplace(HashOf(actuations_[k]), k);
    forces.push_back(actuations_[k].data());
  }
  const dr_internal::Problem problem =
      dr_internal::Flatten(*structure_, Eigen::VectorXd::Zero(structure_->num_cables()));
  std::vector<dr_internal::Outcome> outcomes;
  std::vector<Positions> positions;
  dr_internal::RelaxBatch(problem, this->options(), start_, forces, SolveControl{}, threads,
                          &outcomes, &positions);
  results_.reserve(outcomes.size());
  for (std::size_t k = 0; k < outcomes.size(); ++k) {
    results_.push_back(ResultOf(this->options(), outcomes[k], &positions[k]));
  }
  batch_wall_time_s_ =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

const EquilibriumResult* DynamicRelaxationBatch::Find(const Structure& structure,
                                                      const Eigen::VectorXd& actuation) const {
  if (&structure != structure_.get()) return nullptr;
  const auto [first, last] = index_.equal_range(HashOf(actuation));
  for (auto it = first; it != last; ++it) {
    const Eigen::VectorXd& candidate = actuations_[it->second];
    if (candidate.size() == actuation.size() &&
        std::memcmp(candidate.data(), actuation.data(), sizeof(double) * actuation.size()) == 0) {
      return &results_[it->second];
    }
  }
  return nullptr;
}

EquilibriumResult DynamicRelaxationBatch::DoSolve(const Structure& structure,
                                                  const Eigen::VectorXd& actuation,
                                                  const Positions& start,
                                                  const SolveControl& control) const {
  if (!control.record_trace && SameBits(start, start_)) {
    if (const EquilibriumResult* relaxed = Find(structure, actuation)) return *relaxed;
  }
  return DynamicRelaxation::DoSolve(structure, actuation, start, control);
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
