// The locomotion subcommands of `tensegrity`: step-library and plan (src/locomotion).
#pragma once

#include <memory>
#include <optional>
#include <string>
#include <vector>

namespace CLI {
class App;
}

#include "formfind/equilibrium.h"
#include "formfind/structure.h"
#include "locomotion/face_graph.h"
#include "locomotion/symmetry.h"

namespace tensegrity::cli {

struct LocomotionCommands;

// What step-library, plan and simulate --plan derive from a model: the structure (weightless,
// as loaded), the equilibrium solver, the face graph of its zero-actuation shape, the symmetry
// group and the transition classes.
struct LocomotionSetup {
  std::shared_ptr<const Structure> structure;
  std::shared_ptr<const EquilibriumSolver> solver;
  locomotion::FaceGraph graph;
  locomotion::SymmetryGroup group;
  std::vector<locomotion::TransitionClass> classes;
};
// Throws std::invalid_argument for an unknown model or solver, std::runtime_error when the
// zero-actuation equilibrium does not converge.
LocomotionSetup MakeLocomotionSetup(const std::string& model, const std::string& solver);

// Adds `step-library` and `plan` to `app`; the returned object holds their flags.
std::shared_ptr<LocomotionCommands> AddLocomotionCommands(CLI::App* app);

// Runs whichever of them was parsed and returns its exit status; nullopt when neither was.
// Throws std::invalid_argument for bad input, std::runtime_error for I/O failures.
std::optional<int> RunLocomotionCommands(const LocomotionCommands& commands, bool quiet,
                                         const std::string& command_line);

}  // namespace tensegrity::cli
