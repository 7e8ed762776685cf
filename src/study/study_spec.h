// A study: a grid or Monte Carlo over model parameters, forces or seeds, expanded into
// independent tasks (each a solve or a search). The spec file format is docs/sweep.md.
#pragma once

#include <cstdint>
#include <limits>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <nlohmann/json.hpp>

namespace tensegrity::study {

// The scalar parameters a study may vary (docs/sweep.md, "Parameters"). Each applies to every
// member of its kind in the model.
//   stiffness    k of every cable, N/m, finite and >= 0
//   rest_length  l0 of every cable, m, finite and > 0
//   rod_length   R0 of every rod, m, finite and > 0 (the start shape is scaled with it)
//   rod_mass     mass of every rod, kg, finite and > 0
//   rod_radius   radius of every rod, m, finite and >= 0
//   force        the same actuation force on every cable, N, finite and >= 0
//   seed         the task's seed (grid only; integers >= 0); otherwise derived (DeriveTaskSeed)
const std::vector<std::string>& ParameterNames();

// One axis of the grid: a parameter and its values, in order.
struct GridAxis {
  std::string parameter;       // one of ParameterNames()
  std::vector<double> values;  // at least one; unit of the parameter
};

// One Monte Carlo dimension: a parameter drawn uniformly in [low, high] per task.
struct UniformRange {
  std::string parameter;  // one of ParameterNames() except "seed"
  double low = 0.0;       // unit of the parameter; low <= high
  double high = 0.0;
};

// The settings of the equilibrium solver every task uses (a subset of the CLI's solver flags).
struct StudySolver {
  std::string name = "dr";                    // an EquilibriumSolverNames() entry
  std::string rod_constraint = "projection";  // DR: projection or paper
  std::string mass_scheme = "uniform";        // DR: uniform, stiffness or adaptive-time-step
  bool back_step = false;                     // DR: Barnes' back-step
  double time_step = 0.001;                   // DR time step, s (Table 1)
  double nodal_mass = 1.0;                    // DR fictitious nodal mass (Table 1)
  double mass_safety_factor = 1.3;            // DR: λ >= 1 of the stiffness-based masses
  std::optional<double> tolerance;            // residual force tolerance, N; solver's own if unset
  std::optional<int> max_iterations;          // iteration cap; solver's own if unset
};

// The settings of a search task (task = "search").
struct StudySearch {
  std::string strategy = "evolution";  // a StrategyNames() entry
  int max_evaluations = 0;   // budget in equilibrium solves per task; 0 = the strategy's own
  int generations = 20;      // evolution: generations (Sect. 5: 20)
  int samples = 100;         // evolution: samples per generation (Sect. 5: 100)
  double delta_force = 5.0;  // evolution: half-width of the sampling box, N (Table 1)
  double force_min = 0.0;    // f_min, N (Table 1)
  double force_max = 45.0;   // f_max, N (Table 1)
  bool check_rod_clearance = true;  // reject shapes whose rods pass through each other
};

// A parsed and validated study spec.
struct StudySpec {
  std::string name;                // free text, for the summary
  std::uint64_t seed = 1;          // the study seed: every task seed derives from it
  std::string model = "six-strut";  // LoadModel spec; a relative file path is resolved
                                    // against the spec file's folder
  double length_scale = 1.0;        // NTRT YAML files only
  std::string task = "solve";       // one of TaskKindNames() (study/task.h)
  StudySolver solver;
  StudySearch search;
  // Base actuation, N: one value for every cable (size 1) or one per cable; default 0.
  std::vector<double> forces{0.0};
  std::vector<GridAxis> grid;              // expanded as a Cartesian product, last axis fastest
  int monte_carlo_samples = 0;             // 0: no Monte Carlo
  std::vector<UniformRange> monte_carlo;   // drawn per task from its seed
  // Monte Carlo: when set, every cable's actuation is drawn uniformly in [low, high] N.
  std::optional<std::pair<double, double>> random_forces;

  // The canonical JSON of the spec (every field, defaults filled in, keys sorted): what a
  // resumed study compares with the one it continues.
  nlohmann::json Canonical() const;
  // A 64-bit FNV-1a hash of Canonical().dump(), as 16 hex digits.
  std::string Hash() const;
  // Number of tasks: the grid's size (1 without a grid) × monte_carlo_samples (1 without).
  std::int64_t NumTasks() const;
};

// Parses and validates a study spec given as JSON text. `source` names the file in messages and
// `base_dir` resolves a relative model path (empty: the working directory).
// Throws std::invalid_argument naming the source, the item, the value and the rule, e.g.
// "study.json: grid.stiffness[2] = -5; must be finite and >= 0 (N/m)", for malformed JSON, an
// unknown key, a wrong type, an out-of-range value, an unknown task kind, solver or strategy, a
// "seed" axis outside the grid, random forces in a search study, or more than kMaxTasks tasks.
StudySpec ParseStudySpec(const std::string& text, const std::string& source,
                         const std::string& base_dir = "");

// Reads the file at `path` and parses it (ParseStudySpec). Throws std::invalid_argument for a
// file that cannot be read or a bad spec.
StudySpec LoadStudySpec(const std::string& path);

inline constexpr std::int64_t kMaxTasks = 100'000'000;

// One task of a study: its index, seed and parameter values.
struct TaskSpec {
  std::int64_t index = 0;    // 0-based, in [0, NumTasks())
  std::uint64_t seed = 0;    // DeriveTaskSeed(study seed, index), or the grid's "seed" value
  std::map<std::string, double> parameters;  // every grid and Monte Carlo parameter's value
  Eigen::VectorXd forces;    // drawn actuation (random_forces), else empty (the spec's forces)
};

// The seed of task `index`: SplitMix64 of the study seed and the index. Depends on nothing else
// (not on the rank, process or thread that runs the task).
std::uint64_t DeriveTaskSeed(std::uint64_t study_seed, std::int64_t index);

// Task `index` of the study: the grid point index / monte_carlo_samples (last axis fastest) and
// the Monte Carlo draws from DeriveTaskSeed (a stream of its own, so the draws of one task do not
// depend on any other). `num_cables` sizes the random forces. Throws std::out_of_range for an
// index outside [0, NumTasks()).
TaskSpec ExpandTask(const StudySpec& spec, std::int64_t index, int num_cables);

}  // namespace tensegrity::study
