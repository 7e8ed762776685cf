// The `tensegrity` command-line program: flags -> options structs -> library calls -> JSON files.
// No physics lives here.
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <filesystem>
#include <iostream>
#include <stdexcept>
#include <string>

#include <CLI/CLI.hpp>

#include "cli/commands.h"
#include "cli/simulate_commands.h"
#include "cli/locomotion_commands.h"

namespace {

// CLI11 validator: a finite number (CLI11's own accepts "nan" and "inf").
const CLI::Validator kFinite = CLI::Validator(
    [](std::string& input) -> std::string {
      try {
        size_t used = 0;
        const double v = std::stod(input, &used);
        if (used != input.size()) return "'" + input + "' is not a number";
        if (!std::isfinite(v)) return "'" + input + "' is not finite; must be a finite number";
      } catch (const std::exception&) {
        return "'" + input + "' is not a number";
      }
      return {};
    },
    "FINITE");

void AddModelOptions(CLI::App* app, tensegrity::cli::ModelArgs* args) {
  app->add_option("--model", args->spec,
                  "six-strut (built-in, paper Table 1), prism:N, an NTRT .yaml or a native .json "
                  "model file")
      ->capture_default_str();
  app->add_option("--length-scale", args->length_scale,
                  "multiplies the coordinates and radii of NTRT YAML files (0.1 for decimetres)")
      ->check(kFinite)
      ->capture_default_str();
  app->add_option("--rod-radius", args->rod_radius,
                  "override every rod's radius, m (validity: rod axes >= 2 x radius apart)")
      ->check(kFinite);
  app->add_option("--robot", args->robot,
                  "masses and gravity of a named robot: six-strut-berkeley (estimates; "
                  "docs/masses-and-gravity.md)");
  app->add_option("--rod-mass", args->rod_mass, "every rod's mass, kg")->check(kFinite);
  app->add_option("--end-cap-mass", args->end_cap_mass, "a point mass at every node, kg")->check(kFinite);
  app->add_option("--actuator-mass", args->actuator_mass,
                  "an actuator mass on every cable, kg (half at each end)")->check(kFinite);
  app->add_option("--gravity", args->gravity,
                  "gravity along -z, m/s^2 (9.81: Earth): the robot stands on its support face "
                  "(--target-face, default 0) and the statics are solved on the ground")
      ->check(kFinite);
  app->add_option("--ground-friction", args->ground_friction, "Coulomb friction with the ground")
      ->check(kFinite);
  app->add_option("--ground-contact", args->ground_contact,
                  "with gravity: sliding (frictionless feet) or sticking (feet held)")
      ->capture_default_str();
}

void AddSolverOptions(CLI::App* app, tensegrity::cli::SolverArgs* args) {
  app->add_option("--solver", args->name, "equilibrium solver: " + tensegrity::cli::SolverNamesHelp())
      ->capture_default_str();
  app->add_option("--rod-constraint", args->rod_constraint,
                  "DR rod constraint: projection (exact) or paper (eqs. 11-12)")
      ->capture_default_str();
  app->add_option("--time-step", args->time_step, "DR time step, s (Table 1: 0.001)")
      ->check(kFinite)
      ->capture_default_str();
  app->add_option("--nodal-mass", args->nodal_mass, "DR fictitious nodal mass (Table 1: 1)")
      ->check(kFinite)
      ->capture_default_str();
  app->add_option("--tolerance", args->residual_tolerance,
                  "convergence: largest residual nodal force after the rods' reactions, N")
      ->check(kFinite);
  app->add_option("--max-iterations", args->max_iterations, "solver iteration cap");
  app->add_flag("--back-step", args->back_step, "DR: Barnes' back-step to the kinetic-energy peak");
  app->add_option("--mass-scheme", args->mass_scheme,
                  "DR fictitious masses: uniform (Table 1), stiffness (Barnes' masses from the "
                  "stiffness, ~17x fewer iterations with --back-step) or adaptive-time-step")
      ->capture_default_str();
  app->add_option("--mass-safety-factor", args->mass_safety_factor,
                  "DR: safety factor >= 1 of the stiffness-based masses (1.3 tuned for "
                  "--back-step; about 2 without)")
      ->check(kFinite)
      ->capture_default_str();
  app->add_option("--newton-warm-start", args->newton_warm_start,
                  "Newton: a warm start first (--newton-warm-start-method), to 0.03 N, then "
                  "Newton: auto (structures above 60 free coordinates, where it is faster), off, "
                  "on, or a residual force in N (on, to that residual)")
      ->capture_default_str();
  app->add_option("--newton-warm-start-method", args->newton_warm_start_method,
                  "Newton: what the warm start runs: block_gauss_seidel (sweeps over blocks of "
                  "rods that carry the rest along; their number does not grow with the "
                  "structure) or dynamic_relaxation (faster on towers of ~100-250 members, "
                  "far slower on tall ones)")
      ->capture_default_str();
}

}  // namespace

int main(int argc, char** argv) {
  namespace cli = tensegrity::cli;
  CLI::App app{
      "tensegrity: form-finding and centre-of-mass control of ball-shaped tensegrity robots.\n"
      "Dynamic relaxation, equilibrium scoring and actuation-force search (Monte Carlo evolution "
      "and gradient methods)."};
  app.set_version_flag("--version", std::string(TENSEGRITY_VERSION));
  app.require_subcommand(1);
  app.fallthrough();  // global flags (--quiet) may follow the subcommand
  bool quiet = false;
  app.add_flag("--quiet,-q", quiet, "no progress on stderr");

  // ---- solve ----
  cli::SolveArgs solve;
  CLI::App* solve_cmd = app.add_subcommand("solve", "find one equilibrium for given actuation forces");
  AddModelOptions(solve_cmd, &solve.model);
  AddSolverOptions(solve_cmd, &solve.solver);
  solve_cmd->add_option("--forces", solve.forces,
                        "'zero', or a JSON file {\"forces\": [...]} in the model's cable order "
                        "(a search result file is accepted: its best forces are used)")
      ->capture_default_str();
  solve_cmd->add_option("--support-face", solve.objective.support_face,
                        "score only this closed face (index in model.closed_faces)");
  solve_cmd->add_option("--target-edge", solve.objective.target_edge,
                        "with --support-face: score only this edge (0..2)");
  solve_cmd->add_flag("--trace", solve.trace, "record the DR trace (kinetic energy, forces)");
  solve_cmd->add_option("--out", solve.out, "result JSON file (written atomically)")->required();

  // ---- search ----
  cli::SearchArgs search;
  CLI::App* search_cmd = app.add_subcommand("search", "search actuation forces for the best step");
  AddModelOptions(search_cmd, &search.model);
  AddSolverOptions(search_cmd, &search.solver);
  cli::AddSearchOptions(search_cmd, &search);
  search_cmd->add_option("--out", search.out, "result JSON file (written atomically)")->required();

  // ---- reproduce ----
  cli::ReproduceArgs reproduce;
  CLI::App* reproduce_cmd = app.add_subcommand(
      "reproduce",
      "the paper's experiment (Sect. 5): 20 generations x 100 samples on the six-strut ball; "
      "prints the table, writes result.json, samples.csv and the figures");
  AddSolverOptions(reproduce_cmd, &reproduce.search.solver);
  cli::AddSearchOptions(reproduce_cmd, &reproduce.search);
  reproduce_cmd->add_option("--out", reproduce.out, "output directory")->capture_default_str();
  reproduce_cmd->add_option("--figure-generations", reproduce.figure_generations,
                            "generations drawn as the paper's Figs. 5-8")
      ->capture_default_str();
  reproduce_cmd->add_flag("--no-figures", reproduce.no_figures, "skip the figures");

  // ---- sweep ----
  cli::SweepArgs sweep;
  CLI::App* sweep_cmd = app.add_subcommand(
      "sweep",
      "run a study (grid / Monte Carlo of solves or searches, docs/sweep.md) as independent "
      "tasks, over MPI when started by mpirun; resumable; writes one file per task and a summary");
  sweep_cmd->add_option("spec", sweep.spec, "study spec, JSON (docs/sweep.md)")->required();
  sweep_cmd->add_option("--out", sweep.out, "output folder (shared by every node)")->required();
  sweep_cmd->add_option("--threads", sweep.threads, "worker threads per process")->capture_default_str();
  sweep_cmd->add_option("--max-tasks", sweep.max_tasks,
                        "run at most this many pending tasks now (0: all); resume later")
      ->capture_default_str();
  sweep_cmd->add_flag("--no-mpi", sweep.no_mpi, "run in this process even under mpirun");
  // ---- simulate, export ----
  cli::SimulateCommands simulate;
  cli::AddSimulateCommands(&app, &simulate, &AddModelOptions);

  // ---- list ----
  CLI::App* list_cmd = app.add_subcommand("list", "list the equilibrium solvers and strategies");

  // ---- step-library, plan (src/cli/locomotion_commands.cc) ----
  const auto locomotion = cli::AddLocomotionCommands(&app);

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    // --help and --version exit 0; every refused flag or value is bad input: 2, as documented
    // (CLI11's own codes, 105 for a failed validator and so on, would say otherwise).
    return app.exit(e) == 0 ? 0 : 2;
  }
  try {
    if (*solve_cmd) return cli::RunSolve(solve, quiet);
    if (*search_cmd) return cli::RunSearch(search, quiet, cli::CommandLine(argc, argv));
    if (*reproduce_cmd) return cli::RunReproduce(reproduce, quiet, cli::CommandLine(argc, argv));
    if (*sweep_cmd) return cli::RunSweep(sweep, quiet);
    if (*list_cmd) return cli::RunList();
    if (*simulate.simulate) {
      return cli::RunSimulate(simulate.simulate_args, quiet, cli::CommandLine(argc, argv));
    }
    if (*simulate.export_model) return cli::RunExport(simulate.export_args, quiet);
    if (auto rc = cli::RunLocomotionCommands(*locomotion, quiet, cli::CommandLine(argc, argv))) {
      return *rc;
    }
  } catch (const std::invalid_argument& e) {
    std::cerr << "tensegrity: error: " << e.what() << "\n";
    return 2;
  } catch (const std::exception& e) {
    std::cerr << "tensegrity: error: " << e.what() << "\n";
    return 1;
  }
  return 0;
}
