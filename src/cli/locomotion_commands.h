// The locomotion subcommands of `tensegrity`: step-library and plan (src/locomotion).
#pragma once

#include <memory>
#include <optional>
#include <string>

namespace CLI {
class App;
}

namespace tensegrity::cli {

struct LocomotionCommands;

// Adds `step-library` and `plan` to `app`; the returned object holds their flags.
std::shared_ptr<LocomotionCommands> AddLocomotionCommands(CLI::App* app);

// Runs whichever of them was parsed and returns its exit status; nullopt when neither was.
// Throws std::invalid_argument for bad input, std::runtime_error for I/O failures.
std::optional<int> RunLocomotionCommands(const LocomotionCommands& commands, bool quiet,
                                         const std::string& command_line);

}  // namespace tensegrity::cli
