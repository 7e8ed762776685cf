// The registry of equilibrium solvers: one name per solver, an explicit table from name to
// factory (no self-registration), and a fix-it message for a backend this build lacks.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "formfind/dynamic_relaxation.h"
#include "formfind/equilibrium.h"
#include "optim/ceres_solver.h"
#include "optim/newton_solver.h"

namespace tensegrity {

// Options of every registered solver; MakeEquilibriumSolver uses the one its name selects.
struct EquilibriumSolverOptions {
  DynamicRelaxationOptions dr;  // "dr": dynamic relaxation (formfind/dynamic_relaxation.h)
  NewtonSolverOptions newton;   // "newton": Newton on the rod manifold (optim/newton_solver.h)
  CeresSolverOptions ceres;     // "ceres": Ceres Solver (optim/ceres_solver.h); needs Ceres

  // Checks the options of solver `name` only (any name: the others are not used). False with a
  // message naming the field, value and rule.
  bool IsValid(const std::string& name, std::string* why) const;
};

// The names of the solvers this build provides, for --help: "dr", "newton" and, built with
// TENSEGRITY_WITH_CERES, "ceres".
std::vector<std::string> EquilibriumSolverNames();

// A new solver by name. Throws std::invalid_argument for an unknown name (listing the valid
// ones), for "ceres" in a build without Ceres ("solver 'ceres' needs Ceres; configure with
// -DTENSEGRITY_WITH_CERES=ON"), or for invalid options of the chosen solver.
std::unique_ptr<EquilibriumSolver> MakeEquilibriumSolver(
    const std::string& name, const EquilibriumSolverOptions& options = {});

}  // namespace tensegrity
