#include "optim/equilibrium_solvers.h"

#include <cmath>
#include <sstream>
#include <stdexcept>

#include "formfind/internal/format.h"

namespace tensegrity {
namespace {

std::string JoinNames() {
  std::string joined;
  for (const std::string& name : EquilibriumSolverNames()) {
    if (!joined.empty()) joined += ", ";
    joined += "'" + name + "'";
  }
  return joined;
}

constexpr char kNeedsCeres[] =
    "solver 'ceres' needs Ceres; configure with -DTENSEGRITY_WITH_CERES=ON";

std::string Fmt(double value) { return internal::FormatNumber(value, 6); }

}  // namespace

// Defined here rather than in ceres_solver.cc so that the options link in builds without Ceres.
bool CeresSolverOptions::IsValid(std::string* why) const {
  auto bad = [&](const std::string& m) {
    if (why) *why = "ceres: " + m;
    return false;
  };
  if (!(std::isfinite(residual_tolerance) && residual_tolerance > 0)) {
    return bad("residual_tolerance = " + Fmt(residual_tolerance) + " N; must be finite and > 0");
  }
  if (!(std::isfinite(polish_residual) && polish_residual >= residual_tolerance)) {
    return bad("polish_residual = " + Fmt(polish_residual) +
               " N; must be finite and >= residual_tolerance");
  }
  if (max_energy_iterations < 0) {
    return bad("max_energy_iterations = " + std::to_string(max_energy_iterations) + "; must be >= 0");
  }
  if (lbfgs_rank < 1) return bad("lbfgs_rank = " + std::to_string(lbfgs_rank) + "; must be >= 1");
  if (max_polish_iterations < 1) {
    return bad("max_polish_iterations = " + std::to_string(max_polish_iterations) + "; must be >= 1");
  }
  if (sparse_min_rods < 1) return bad("sparse_min_rods = " + std::to_string(sparse_min_rods) + "; must be >= 1");
  if (!(time_limit_s > 0)) return bad("time_limit_s = " + Fmt(time_limit_s) + " s; must be > 0");
  return true;
}

bool EquilibriumSolverOptions::IsValid(const std::string& name, std::string* why) const {
  if (name == "dr") return dr.IsValid(why);
  if (name == "newton") return newton.IsValid(why);
  if (name == "ceres") {
#ifdef TENSEGRITY_WITH_CERES
    return ceres.IsValid(why);
#else
    if (why) *why = kNeedsCeres;
    return false;
#endif
  }
  if (why) *why = "solver '" + name + "': unknown; must be one of " + JoinNames();
  return false;
}

std::vector<std::string> EquilibriumSolverNames() {
  std::vector<std::string> names = {"dr", "newton"};
#ifdef TENSEGRITY_WITH_CERES
  names.push_back("ceres");
#endif
  return names;
}

std::unique_ptr<EquilibriumSolver> MakeEquilibriumSolver(const std::string& name,
                                                         const EquilibriumSolverOptions& options) {
  if (name == "dr") return std::make_unique<DynamicRelaxation>(options.dr);
  if (name == "newton") return std::make_unique<NewtonSolver>(options.newton);
  if (name == "ceres") {
#ifdef TENSEGRITY_WITH_CERES
    return std::make_unique<CeresSolver>(options.ceres);
#else
    throw std::invalid_argument(kNeedsCeres);
#endif
  }
  throw std::invalid_argument("solver '" + name + "': unknown; must be one of " + JoinNames());
}

}  // namespace tensegrity
