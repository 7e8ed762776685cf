// The subcommands of the `tensegrity` program. Each takes a plain struct filled from the flags.
#pragma once

#include <cstdint>
#include <memory>
#include <optional>
#include <string>

namespace CLI {
class App;
class Validator;
}

namespace tensegrity {
class Structure;
}

namespace tensegrity::cli {

// CLI11 validator of a --seed: digits only (CLI11 reads "-1" into an unsigned as 2^64 - 1).
const CLI::Validator& SeedValidator();

struct ModelArgs {
  std::string spec = "six-strut";  // six-strut, prism:N, file.yaml, file.json
  double length_scale = 1.0;       // NTRT YAML only
  std::optional<double> rod_radius;  // override of every rod's radius, m
  // Masses and gravity (docs/masses-and-gravity.md): a named robot first, then the overrides.
  std::string robot;                     // a preset (formfind/robot_presets.h); empty: none
  std::optional<double> rod_mass;        // kg per rod
  std::optional<double> end_cap_mass;    // kg at every node
  std::optional<double> actuator_mass;   // kg per cable, half at each end
  std::optional<double> gravity;         // m/s² along −z; > 0 picks the grounded solvers
  std::optional<double> ground_friction; // Coulomb coefficient
  std::string ground_contact = "sliding";  // grounded solvers: sliding or sticking
};

struct SolverArgs {
  std::string name = "dr";
  std::string rod_constraint = "projection";
  double time_step = 0.001;
  double nodal_mass = 1.0;
  std::optional<double> residual_tolerance;  // N (--tolerance), every solver's one tolerance
  std::optional<int> max_iterations;
  bool back_step = false;
  std::string mass_scheme = "uniform";  // DR: uniform, stiffness or adaptive-time-step
  double mass_safety_factor = 1.3;      // DR: λ of the stiffness-based masses, >= 1
  // Newton: the DR warm start, "auto" (above the dense size), "off", "on", or a residual force
  // in N (> 0: on, DR to that residual; the default residual is 0.03 N)
  std::string newton_warm_start = "auto";
  // Newton: what the warm start runs, "dynamic_relaxation" or "block_gauss_seidel"
  std::string newton_warm_start_method = "block_gauss_seidel";
};

struct ObjectiveArgs {
  std::optional<int> support_face;
  std::optional<int> target_edge;
};

struct SolveArgs {
  ModelArgs model;
  SolverArgs solver;
  ObjectiveArgs objective;
  std::string forces = "zero";
  bool trace = false;
  std::string out;
};

struct SearchArgs {
  ModelArgs model;
  SolverArgs solver;
  ObjectiveArgs objective;
  std::string strategy = "evolution";
  int generations = 20;
  int samples = 100;
  double delta_force = 5.0;
  std::string center = "previous_generation_best";
  std::uint64_t seed = 1;
  int threads = 1;
  int max_evaluations = 0;
  std::optional<double> time_limit_s;  // s, wall clock of the whole search; none when unset
  int starts = 0;           // local optimisers' random starts; 0 = the strategy's own
  int pairs_per_start = 0;  // nlopt: (face, edge) sub-problems per start; 0 = the strategy's own
  bool vertex_starts = false;  // nlopt: random starts at box vertices, climbed by single flips
  bool no_vertex_starts = false;  // nlopt: uniform starts also with --objective robust
  std::string formulation;  // ipopt: nested or simultaneous; empty = the strategy's own
  int population = 0;       // cmaes: samples per generation; 0 = 4 + 3 ln n
  std::optional<double> sigma0;  // cmaes: initial step, fraction of the force range
  double force_min = 0.0;
  double force_max = 45.0;
  bool no_rod_check = false;
  double min_rod_clearance = 0.0;
  std::optional<double> min_cable_length;
  std::optional<double> max_cable_length;
  std::string resume;       // a previous result.json to continue (evolution); empty: none
  // Executable-step checks (step/step_check.h): on for `search`, reported only for `reproduce`.
  bool no_step_checks = false;         // all off
  bool no_standing_check = false;
  bool no_reachability_check = false;
  bool no_robustness_check = false;
  // A weightless model: no landing viability under the robot's masses (LandingCheckMasses).
  bool no_landing_check = false;
  bool landing_check_candidates = false;  // also on every candidate (default: the answer's only)
  std::optional<double> min_node_height;  // m; default the rod radius
  std::string from;                    // a previous result: the state before the step
  // N per cable; unset: 2 N with --objective robust, else 0.
  std::optional<double> actuator_error;
  std::string objective_kind = "nominal";  // what the search minimises: nominal, robust, tipping
  // --objective robust: linearised, scenario or cvar; empty = scenario for gradient strategies
  // (nlopt:LD_*, ipopt), linearised for the others.
  std::string robust_form;
  int robust_scenarios = 8;  // scenario form: box corners besides the nominal forces, [1, 64]
  int robust_cvar_samples = 64;     // cvar form: fixed samples of the box, [1, 1024]
  double robust_cvar_tail = 0.05;   // cvar form: tail fraction whose mean is minimised, (0, 1]
  double robust_max_jump = 0.05;    // scenario, cvar: a sample further from the shape is invalid, m
  bool robust_jump_first_order = false;  // ... measured from the sample's first-order prediction
  double stiffness_error = 0.0;        // relative
  double rest_length_error = 0.0;      // relative
  int robust_samples = 200;            // samples of the answer's sampled robustness check
  double min_robust_valid_fraction = 0.95;  // of those samples, the fraction that must stay valid
  // search: when the best candidate fails the answer's step check, the next of this many best
  // candidates that passes is the answer; 0: the best, flagged.
  int answer_candidates = 8;
  // "dynamics": simulate the answer in MuJoCo and compare with the statics' predictions
  // (simulate/step_verification.h); empty: no verification.
  std::string verify;
  // --verify dynamics: the deepest MuJoCo contact trusted, m (finite, > 0); unset: the thinnest
  // rod's radius (DynamicsVerificationOptions::max_penetration).
  std::optional<double> max_penetration;
  std::string out;
};

struct ReproduceArgs {
  SearchArgs search;
  std::string out = "results";
  std::string figure_generations = "1,5,10,19";
  bool no_figures = false;
};

struct SweepArgs {
  std::string spec;             // the study spec file, JSON (docs/sweep.md)
  std::string out;              // output folder: study.json, tasks/, summary.csv/json
  int threads = 1;              // worker threads per process
  std::int64_t max_tasks = 0;   // run at most this many pending tasks now; 0 = all
  bool no_mpi = false;          // run in this process even when started by mpirun
};

// Adds the search flags (strategy, generations, samples, seed, threads, bounds, validity...).
void AddSearchOptions(CLI::App* app, SearchArgs* args);
std::string SolverNamesHelp();
std::string CommandLine(int argc, char** argv);

// The structure named by the --model flags (LoadModel, with the --rod-radius override).
std::shared_ptr<const Structure> LoadModelArgs(const ModelArgs& args);

// Each returns the process exit status. Throws std::invalid_argument for bad input (the caller
// prints it and exits 2) and std::runtime_error for I/O failures.
int RunSolve(const SolveArgs& args, bool quiet);
int RunSearch(const SearchArgs& args, bool quiet, const std::string& command_line);
int RunReproduce(const ReproduceArgs& args, bool quiet, const std::string& command_line);
// `sweep`: a study over MPI processes (when started by mpirun) or in one process; see
// study/study_runner.h. 0: every task has a result; 3: tasks remain; 130: interrupted.
int RunSweep(const SweepArgs& args, bool quiet);
int RunList();

}  // namespace tensegrity::cli
