// The `simulate` and `export` subcommands: the MuJoCo step simulation (simulate/step_simulation.h)
// and the MJCF export (simulate/mjcf_export.h). Without MuJoCo at configure time both refuse with
// how to enable it.
#pragma once

#include <optional>
#include <string>

#include <Eigen/Core>
#include <nlohmann/json.hpp>

#include "cli/commands.h"
#include "formfind/structure.h"
#include "step/step_check.h"

namespace CLI {
class App;
}

namespace tensegrity::cli {

struct SimulateArgs {
  ModelArgs model;
  std::string forces = "zero";       // the step's actuation: zero or a forces/result JSON file
  std::string from = "zero";         // the starting actuation
  std::optional<int> support_face;   // default: the face of the step's weightless score
  std::optional<std::string> predicted_face;  // "a,b,c" node indices
  double ramp_time = 2.0;            // s
  double time_limit = 30.0;          // s after the ramp starts
  double time_step = 0.002;          // s
  // Gravity, ground friction and point masses come from the model (--gravity, default 9.81 for
  // a simulation; --ground-friction; --robot, --end-cap-mass, --actuator-mass, --rod-mass).
  double sample_interval = 0.02;     // s
  // A plan JSON (tensegrity plan): simulate its steps one after another instead of one step.
  std::string plan;
  double relax_time = 0.2;  // s, --plan: PlanSimulationOptions::relax_time
  bool no_hold = false;     // --plan: PlanSimulationOptions::hold_at_tipping off
  bool replan = false;      // --plan: replan from the simulated state after every step
  // --plan: the deepest MuJoCo contact trusted, m (PlanSimulationOptions::max_penetration);
  // unset: the thinnest rod's radius.
  std::optional<double> max_penetration;
  std::string out;
};

struct ExportArgs {
  ModelArgs model;
  std::string format = "mjcf";
  std::string forces = "zero";
  int support_face = 0;
  double time_step = 0.002;
  std::string out;
};

// The two subcommands and their arguments, added to the program by AddSimulateCommands.
struct SimulateCommands {
  CLI::App* simulate = nullptr;
  CLI::App* export_model = nullptr;
  SimulateArgs simulate_args;
  ExportArgs export_args;
};

// Adds `simulate` and `export` to `app`; add_model_options adds the --model flags.
void AddSimulateCommands(CLI::App* app, SimulateCommands* commands,
                         void (*add_model_options)(CLI::App*, ModelArgs*));

// The masses simulated are VerificationMasses' (the note on stderr and as the result's
// `mass_note`). Exit status as RunSolve's: 0 at rest, 3 not at rest / unstable / start not at
// rest (the file says which), 2 bad input (std::invalid_argument), 1 other failures.
int RunSimulate(const SimulateArgs& args, bool quiet, const std::string& command_line);
int RunExport(const ExportArgs& args, bool quiet);

// Whether this build can verify dynamics (MuJoCo at configure time).
bool HasDynamicsVerification();

// The --max-penetration flag's value (m) as the simulations' max_penetration: NaN when unset (the
// thinnest rod's radius, simulate::PenetrationLimit). Throws std::invalid_argument naming the
// flag and the value unless it is finite and > 0.
double MaxPenetrationArg(const std::optional<double>& value);

// `search --verify dynamics`: the step `forces` from `start_forces` (N, one per cable) on closed
// face `support_face`, its predictions against a MuJoCo simulation (simulate/step_verification.h).
// `step_positions`: the weightless equilibrium of `forces` (3 × #nodes) or empty; `start_positions`
// the start's or empty. Returns the result's `verification.dynamics` object (docs/results.md);
// *passed says whether the verification passed, *brief is one line for stderr. `mass_note`
// (VerificationMasses' sentence; empty: none) is the result's `mass_note` and ends the brief.
// `max_penetration`: DynamicsVerificationOptions::max_penetration (m; NaN: the thinnest rod's
// radius); the result's `max_penetration_m` is the limit used. Throws std::runtime_error without
// MuJoCo.
nlohmann::json VerifyDynamicsJson(const Structure& structure, const Eigen::VectorXd& start_forces,
                                  const Eigen::VectorXd& forces, int support_face,
                                  const Positions& step_positions, const Positions& start_positions,
                                  const std::string& mass_note, double max_penetration,
                                  bool* passed, std::string* brief);

// The structure `search --verify dynamics` and `simulate` (one step or --plan) simulate for
// `structure` loaded from `model`, and in
// *note a sentence saying which masses (empty with gravity: the model's own, as searched). A
// weightless model is simulated under Earth's gravity with the masses the user gave (--robot,
// --rod-mass, --end-cap-mass, --actuator-mass); with none, the six-strut is simulated as the
// paper's robot, six-strut-berkeley's estimated masses (formfind/robot_presets.h), not its 1 kg
// rods (Table 1's nodal mass, a dynamic-relaxation parameter, under which a weightless answer
// folds flat once it lands), and another model with its own masses, the note warning of them.
// The returned structure stays weightless (the verdict judges the weightless prediction).
std::shared_ptr<const Structure> VerificationMasses(const ModelArgs& model,
                                                    std::shared_ptr<const Structure> structure,
                                                    std::string* note);

// The masses the step checks of a weightless `search` (and `reproduce`'s answer) check the
// landing's viability with (StepCheckOptions::landing): the ones `--verify dynamics` simulates
// (VerificationMasses) under the same gravity, where they are a robot's: the masses the user gave
// (--robot, --rod-mass, --end-cap-mass, --actuator-mass) or, for the six-strut with none, the
// paper's robot's (six-strut-berkeley's estimates). None for a model with gravity (its own are
// the landing's) and none for another weightless model without given masses (its rods' 1 kg is
// Table 1's nodal mass, no robot's): *note then says why the landing is not checked.
std::optional<LandingMasses> LandingCheckMasses(const ModelArgs& model,
                                                std::shared_ptr<const Structure> structure,
                                                std::string* note);

}  // namespace tensegrity::cli
