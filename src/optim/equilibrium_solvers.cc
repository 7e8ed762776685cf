#include "optim/equilibrium_solvers.h"

#include <stdexcept>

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

}  // namespace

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
