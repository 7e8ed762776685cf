#include "cli/commands.h"

#include <atomic>
#include <chrono>
#include <csignal>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <iostream>
#include <algorithm>
#include <memory>
#include <mutex>
#include <sstream>
#include <stdexcept>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "cli/json_output.h"
#include "cli/simulate_commands.h"
#include "formfind/atomic_file.h"
#include "formfind/dynamic_relaxation.h"
#include "formfind/evaluation.h"
#include "formfind/internal/format.h"
#include "formfind/internal/json_fields.h"
#include "formfind/json.h"
#include "formfind/model_json.h"
#include "formfind/model_spec.h"
#include "formfind/robot_presets.h"
#include "optim/equilibrium_solvers.h"
#include "optim/json.h"
#include "search/json.h"
#include "optim/grounded_statics.h"
#include "step/json.h"
#include "search/strategy_registry.h"
#include "study/study_runner.h"

namespace tensegrity::cli {

const CLI::Validator& SeedValidator() {
  static const CLI::Validator validator(
      [](std::string& input) -> std::string {
        if (input.empty() || input.find_first_not_of("0123456789") != std::string::npos) {
          return "'" + input + "' is not a whole number >= 0; a seed must be one";
        }
        return {};
      },
      "UINT");
  return validator;
}

namespace {

using nlohmann::json;

// Set by SIGINT/SIGTERM: the running search stops at its next equilibrium solve and the
// best-so-far result is written, marked "interrupted".
std::atomic<bool> g_interrupt{false};
extern "C" void OnSignal(int) { g_interrupt.store(true); }

void InstallSignalHandlers() {
  std::signal(SIGINT, OnSignal);
  std::signal(SIGTERM, OnSignal);
}

Structure WithRodRadius(const Structure& structure, double radius) {
  std::string why;
  if (!internal::FieldChecks().NonNegative("--rod-radius", radius, "m").Passed(&why)) {
    throw std::invalid_argument(why);
  }
  std::vector<Rod> rods = structure.rods();
  for (Rod& rod : rods) rod.radius = radius;
  return Structure(structure.node_names(), structure.initial_positions(), rods, structure.cables(),
                   structure.mass_model());
}

// --robot, then --rod-mass, --end-cap-mass, --actuator-mass, --gravity, --ground-friction.
Structure WithMasses(Structure structure, const ModelArgs& args) {
  if (!args.robot.empty()) structure = ApplyRobotPreset(structure, args.robot);
  if (args.rod_mass) {
    if (!(*args.rod_mass > 0)) {
      throw std::invalid_argument("--rod-mass = " + std::to_string(*args.rod_mass) + " kg; must be > 0");
    }
    structure = structure.WithMasses(std::vector<double>(structure.num_rods(), *args.rod_mass),
                                     structure.mass_model());
  }
  MassModel m = structure.mass_model();
  if (args.end_cap_mass) m.end_cap_masses.assign(structure.num_nodes(), *args.end_cap_mass);
  if (args.actuator_mass) m.actuator_masses.assign(structure.num_cables(), *args.actuator_mass);
  if (args.gravity) m.gravity = Eigen::Vector3d(0, 0, -*args.gravity);
  if (args.ground_friction) m.ground_friction = *args.ground_friction;
  try {
    return structure.WithMassModel(std::move(m));
  } catch (const std::invalid_argument& e) {
    throw std::invalid_argument(std::string("masses (--end-cap-mass, --actuator-mass, --gravity, "
                                            "--ground-friction): ") + e.what());
  }
}

ModelLoadOptions ModelOptions(const ModelArgs& args) {
  ModelLoadOptions options;
  options.ntrt.length_scale = args.length_scale;
  return options;
}

// The `model_options` object of a result file: the loader's options and the --rod-radius override
// (null when not given).
json ModelOptionsJson(const ModelArgs& args) {
  json out = ModelOptions(args);
  out["rod_radius_override"] = args.rod_radius ? json(*args.rod_radius) : json(nullptr);
  return out;
}

std::shared_ptr<const Structure> LoadStructure(const ModelArgs& args) {
  Structure structure = LoadModel(args.spec, ModelOptions(args));
  if (args.rod_radius) structure = WithRodRadius(structure, *args.rod_radius);
  structure = WithMasses(std::move(structure), args);
  return std::make_shared<const Structure>(std::move(structure));
}

// With gravity the robot stands on a closed face (--target-face, default 0) and the grounded form
// of --solver is used; without, the weightless solver.
std::shared_ptr<const EquilibriumSolver> MakeSolver(const SolverArgs& solver, const ModelArgs& model,
                                                    const Structure& structure,
                                                    const EquilibriumSolverOptions& options,
                                                    ObjectiveArgs* objective) {
  if (!structure.mass_model().has_gravity()) return MakeEquilibriumSolver(solver.name, options);
  if (!objective->support_face) objective->support_face = 0;
  GroundedStaticsOptions grounded;
  grounded.support_nodes = ClosedFaceNodes(structure, *objective->support_face);
  grounded.contact = GroundContactFromString(model.ground_contact);
  if (solver.residual_tolerance) grounded.residual_tolerance = *solver.residual_tolerance;
  if (solver.max_iterations) grounded.max_iterations = *solver.max_iterations;
  return MakeGroundedSolver(solver.name, grounded);
}

// --tolerance (the residual force, N) and --max-iterations apply to whichever solver is chosen.
void SetResidualTolerance(EquilibriumSolverOptions* options, double residual_tolerance) {
  options->dr.residual_tolerance = residual_tolerance;
  options->newton.residual_tolerance = residual_tolerance;
  options->ceres.residual_tolerance = residual_tolerance;
  options->ceres.polish_residual = std::max(options->ceres.polish_residual, residual_tolerance);
}

void SetMaxIterations(EquilibriumSolverOptions* options, int max_iterations) {
  options->dr.max_iterations = max_iterations;
  options->newton.max_iterations = max_iterations;
  options->ceres.max_polish_iterations = max_iterations;
}

// --newton-warm-start: auto, off, on, or a residual in N (on, DR to that residual).
void SetNewtonWarmStart(NewtonSolverOptions* options, const std::string& value) {
  if (value == "auto" || value == "off" || value == "on") {
    options->warm_start = NewtonWarmStartFromString(value);
    return;
  }
  std::size_t used = 0;
  double residual = std::nan("");
  try {
    residual = std::stod(value, &used);
  } catch (const std::exception&) {
    used = 0;
  }
  if (used != value.size() || !std::isfinite(residual) || !(residual > 0)) {
    throw std::invalid_argument("--newton-warm-start '" + value +
                                "': must be auto, off, on or a residual force > 0 in N");
  }
  options->warm_start = NewtonWarmStart::kOn;
  options->warm_start_residual = residual;
}

EquilibriumSolverOptions SolverOptions(const SolverArgs& args) {
  EquilibriumSolverOptions options;
  options.dr.time_step = args.time_step;
  options.dr.nodal_mass = args.nodal_mass;
  options.dr.back_step = args.back_step;
  options.dr.rod_constraint = RodConstraintFromString(args.rod_constraint);
  options.dr.mass_scheme = MassSchemeFromString(args.mass_scheme);
  options.dr.mass_safety_factor = args.mass_safety_factor;
  SetNewtonWarmStart(&options.newton, args.newton_warm_start);
  options.newton.warm_start_method = NewtonWarmStartMethodFromString(args.newton_warm_start_method);
  if (args.residual_tolerance) SetResidualTolerance(&options, *args.residual_tolerance);
  if (args.max_iterations) SetMaxIterations(&options, *args.max_iterations);
  return options;
}

// The `solver` object of a result file: the name and the options of that solver (every field).
json SolverJson(const SolverArgs& args, const EquilibriumSolverOptions& options) {
  return {{"name", args.name}, {"options", SolverOptionsJson(args.name, options)}};
}

EvaluationOptions Objective(const ObjectiveArgs& args) {
  EvaluationOptions objective;
  objective.support_face = args.support_face;
  objective.target_edge = args.target_edge;
  return objective;
}

// --actuator-error, or its default: 2 N for the robust objective, else 0.
double ActuatorError(const SearchArgs& args) {
  if (args.actuator_error) return *args.actuator_error;
  return args.objective_kind == "robust" ? 2.0 : 0.0;
}

SearchProblem BuildProblem(const SearchArgs& args, std::shared_ptr<const Structure> structure,
                           std::shared_ptr<const EquilibriumSolver> solver) {
  SearchProblem problem;
  problem.structure = std::move(structure);
  problem.solver = std::move(solver);
  problem.force_min = args.force_min;
  problem.force_max = args.force_max;
  problem.objective = Objective(args.objective);
  problem.interrupt = &g_interrupt;
  problem.validity.check_rod_clearance = !args.no_rod_check;
  problem.validity.min_rod_clearance = args.min_rod_clearance;
  if (args.min_cable_length) problem.validity.min_cable_length = *args.min_cable_length;
  if (args.max_cable_length) problem.validity.max_cable_length = *args.max_cable_length;
  try {
    problem.objective_kind = ObjectiveKindFromString(args.objective_kind);
  } catch (const std::invalid_argument& e) {
    throw std::invalid_argument(std::string("--objective: ") + e.what());
  }
  problem.objective_actuator_error =
      problem.objective_kind == ObjectiveKind::kRobust ? ActuatorError(args) : 0.0;
  const bool gradient_strategy =
      args.strategy.rfind("nlopt:LD_", 0) == 0 || args.strategy == "ipopt";
  try {
    problem.robust_form = !args.robust_form.empty() ? RobustFormFromString(args.robust_form)
                          : gradient_strategy       ? RobustForm::kCvar
                                                    : RobustForm::kLinearised;
  } catch (const std::invalid_argument& e) {
    throw std::invalid_argument(std::string("--robust-form: ") + e.what());
  }
  // The robust objective's error box is the sampled check's: stiffness and rest-length errors too.
  if (problem.objective_kind == ObjectiveKind::kRobust) {
    problem.objective_stiffness_error = args.stiffness_error;
    problem.objective_rest_length_error = args.rest_length_error;
  }
  problem.robust_scenarios = args.robust_scenarios;
  problem.robust_cvar_samples = args.robust_cvar_samples;
  problem.robust_cvar_tail = args.robust_cvar_tail;
  problem.robust_scenario_max_jump = args.robust_max_jump;
  problem.robust_jump_first_order = args.robust_jump_first_order;
  std::string why;
  // The tipping objective needs the step checker, which the caller attaches (and validates again).
  if (problem.objective_kind != ObjectiveKind::kTipping && !problem.IsValid(&why)) {
    throw std::invalid_argument(why);
  }
  return problem;
}

// The step-check options of a search: per candidate (`samples` = 0: the bound only) or for the
// answer's report (the sampled check too).
StepCheckOptions StepOptions(const SearchArgs& args, const Structure& structure, bool for_answer) {
  StepCheckOptions options;
  options.evaluation = Objective(args.objective);
  options.check_standing = !args.no_standing_check;
  options.check_reachability = !args.no_reachability_check;
  options.check_robustness = !args.no_robustness_check;
  options.ground_contact = GroundContactFromString(args.model.ground_contact);
  if (args.min_node_height) {
    // NaN would silently mean the default (the rod radius), a negative margin a node under the
    // support plane counted as standing.
    if (!(std::isfinite(*args.min_node_height) && *args.min_node_height >= 0)) {
      throw std::invalid_argument("--min-node-height = " + internal::FormatNumber(*args.min_node_height, 6) +
                                  " m; must be finite and >= 0 (a node below the support face's "
                                  "plane cannot stand)");
    }
    options.min_node_height = *args.min_node_height;
  }
  options.min_rod_gap = args.no_rod_check ? -std::numeric_limits<double>::infinity()
                                          : args.min_rod_clearance;
  // The actuators' stroke (every cable is actuated): at the answer and along the ramp.
  if (args.min_cable_length) options.min_cable_length = *args.min_cable_length;
  if (args.max_cable_length) options.max_cable_length = *args.max_cable_length;
  options.robustness.actuator_error = ActuatorError(args);
  options.robustness.stiffness_error = args.stiffness_error;
  options.robustness.rest_length_error = args.rest_length_error;
  options.robustness.force_min = args.force_min;
  options.robustness.samples = for_answer ? args.robust_samples : 0;
  options.robustness.min_valid_fraction = args.min_robust_valid_fraction;
  options.robustness.seed = args.seed;
  options.robustness.threads = std::max(1, args.threads);
  if (!args.from.empty()) {
    std::ifstream in(args.from);
    if (!in) throw std::invalid_argument("--from '" + args.from + "': cannot be read");
    std::stringstream text;
    text << in.rdbuf();
    options.start.actuation = ForcesFromJson(text.str(), structure.num_cables(), args.from);
    json document;
    try {
      document = json::parse(text.str());
    } catch (const json::exception& e) {
      throw std::invalid_argument("--from '" + args.from + "': " + e.what());
    }
    // A solve result has its shape in "nodes", a search result in "best.nodes".
    const bool in_best = document.is_object() && document.contains("best") &&
                         document["best"].is_object() && document["best"].contains("nodes");
    const json& holder = in_best ? document["best"] : document;
    const std::string key = in_best ? "best.nodes" : "nodes";
    if (!holder.is_object() || !holder.contains("nodes")) {
      throw std::invalid_argument("--from '" + args.from + "': no \"nodes\" list of " +
                                  std::to_string(structure.num_nodes()) +
                                  " [x, y, z] (a solve or search result has one)");
    }
    Positions positions;
    try {
      internal::ReadField(holder, "nodes", &positions);
    } catch (const internal::FieldError& e) {
      throw std::invalid_argument("--from '" + args.from + "': key '" +
                                  (in_best ? "best." : "") + e.path() + "': " + e.rule());
    }
    if (positions.cols() != structure.num_nodes() || !positions.allFinite()) {
      throw std::invalid_argument("--from '" + args.from + "': key '" + key + "' has " +
                                  std::to_string(positions.cols()) +
                                  " points; must be " + std::to_string(structure.num_nodes()) +
                                  " finite [x, y, z] (one per node of the model)");
    }
    options.start.positions = positions;
  }
  return options;
}

StrategyConfig StrategyConfigFromArgs(const SearchArgs& args) {
  // 0 asks for the strategy's own value; a negative count is refused, not read as 0.
  for (const auto& [flag, value] : {std::pair<const char*, int>{"--starts", args.starts},
                                    {"--pairs-per-start", args.pairs_per_start},
                                    {"--population", args.population}}) {
    if (value < 0) {
      throw std::invalid_argument(std::string(flag) + " = " + std::to_string(value) +
                                  "; must be >= 0 (0: the strategy's own)");
    }
  }
  StrategyConfig config;
  config.evolution.generations = args.generations;
  config.evolution.samples = args.samples;
  config.evolution.delta_force = args.delta_force;
  config.evolution.center = EvolutionCenterFromString(args.center);
  if (args.starts > 0) config.nlopt.starts = args.starts;
  if (args.pairs_per_start > 0) config.nlopt.pairs_per_start = args.pairs_per_start;
  // Vertex starts by default where they were measured better: the robust objective's optima are
  // bang-bang (BENCHMARKS.md, "Robust target reached").
  if (args.vertex_starts && args.no_vertex_starts) {
    throw std::invalid_argument("--vertex-starts and --no-vertex-starts: give at most one");
  }
  config.nlopt.vertex_starts =
      args.vertex_starts || (!args.no_vertex_starts && args.objective_kind == "robust");
  if (args.starts > 0) config.ipopt.starts = args.starts;
  if (args.pairs_per_start > 0) config.ipopt.pairs_per_start = args.pairs_per_start;
  if (!args.formulation.empty()) {
    config.ipopt.formulation = IpoptFormulationFromString(args.formulation);
  }
  if (args.population > 0) config.cmaes.population = args.population;
  if (args.sigma0) config.cmaes.sigma0 = *args.sigma0;
  return config;
}

RunOptions MakeRunOptions(const SearchArgs& args, bool quiet) {
  RunOptions options;
  options.seed = args.seed;
  options.threads = args.threads;
  options.max_evaluations = args.max_evaluations;
  if (args.time_limit_s) options.time_limit_s = *args.time_limit_s;
  if (!quiet) {
    options.progress = [](const SearchProgress& p) {
      std::ostringstream os;
      os << "\r  generation " << p.generation;
      if (p.total_generations > 0) os << " of " << p.total_generations;
      os << ": best so far ";
      if (std::isfinite(p.best_score)) {
        os << std::fixed << std::setprecision(5) << p.best_score << " m";
      } else {
        os << "(none valid)";
      }
      os << std::setprecision(0) << ", " << p.evaluations / std::max(p.elapsed_s, 1e-9)
         << " samples/s   ";
      std::cerr << os.str() << std::flush;
    };
  }
  std::string why;
  if (!options.IsValid(&why)) throw std::invalid_argument(why);
  return options;
}

json Header(const std::string& command_line) {
  return {{"version", TENSEGRITY_VERSION}, {"command", command_line}};
}

struct SearchRun {
  std::shared_ptr<const Structure> structure;
  std::shared_ptr<const EquilibriumSolver> solver;
  SearchProblem problem;
  SearchResult result;
  json document;
  // --verify: whether the answer's verification passed; none when not verified.
  std::optional<bool> verification_passed;
  double simulated_mass = std::numeric_limits<double>::quiet_NaN();  // kg, --verify dynamics
};

// Whether `now` differs from the recorded `before` in a setting that `before` records: keys
// that only `now` has are settings the file's toolkit did not record yet (it ran with their
// defaults then, or with a feature that did not exist), so an older result stays resumable.
bool RecordedSettingsDiffer(const json& before, const json& now) {
  if (!before.is_object() || !now.is_object()) return before != now;
  for (const auto& [key, value] : before.items()) {
    if (!now.contains(key) || RecordedSettingsDiffer(value, now[key])) return true;
  }
  return false;
}

// The settings a resumed run must share with the run it continues (the number of generations
// may grow): throws std::invalid_argument naming the first setting that differs.
void CheckResumeSettings(const std::string& path, const json& previous, const json& current,
                         const std::string& strategy) {
  const std::string before = previous.value("strategy", std::string());
  if (before != strategy) {
    throw std::invalid_argument("resume: '" + path + "' is a result of strategy '" + before +
                                "', this run is '" + strategy + "'; must be the same");
  }
  for (const char* key : {"model", "solver", "problem", "strategy_options"}) {
    json before = previous.contains(key) ? previous[key] : json(nullptr);
    json now = current[key];
    if (std::string(key) == "strategy_options" && before.is_object() && now.is_object()) {
      before.erase("generations");
      now.erase("generations");
    }
    if (RecordedSettingsDiffer(before, now)) {
      throw std::invalid_argument("resume: '" + path + "' was run with other " + key + " (" +
                                  before.dump() + "); this run has " + now.dump() +
                                  "; they must match (only --generations may change)");
    }
  }
}

// The `capacity` best distinct valid candidates a search evaluated, by selectable score (ties:
// forces, lexicographically), whatever order the threads offer them in: the pool of the answer's
// stand-ins when the search's best fails the answer's full step check (the sampled robustness,
// which candidates do not get). Thread-safe.
class CandidateKeeper {
 public:
  explicit CandidateKeeper(int capacity) : capacity_(capacity) {}
  void Offer(const CandidateEvaluation& candidate) {
    if (!candidate.valid || capacity_ <= 0) return;
    std::lock_guard<std::mutex> lock(mutex_);
    for (const CandidateEvaluation& k : kept_) {
      if (k.forces == candidate.forces) return;
    }
    if (static_cast<int>(kept_.size()) == capacity_ && !Less(candidate, kept_.back())) return;
    kept_.insert(std::upper_bound(kept_.begin(), kept_.end(), candidate, Less), candidate);
    if (static_cast<int>(kept_.size()) > capacity_) kept_.pop_back();
  }
  // Best first.
  const std::vector<CandidateEvaluation>& kept() const { return kept_; }

 private:
  static bool Less(const CandidateEvaluation& a, const CandidateEvaluation& b) {
    const double x = a.selectable_score(), y = b.selectable_score();
    if (x != y) return x < y;
    return std::lexicographical_compare(a.forces.begin(), a.forces.end(), b.forces.begin(),
                                        b.forces.end());
  }
  int capacity_;
  std::mutex mutex_;
  std::vector<CandidateEvaluation> kept_;
};

// Validates everything, runs the search and builds the result document (no file written yet).
SearchRun RunSearchDocument(const SearchArgs& args, bool quiet, const std::string& command_line,
                            bool record_best_trace, bool check_candidates) {
  SearchRun run;
  if (!args.verify.empty() && args.verify != "dynamics") {
    throw std::invalid_argument("--verify '" + args.verify + "': must be dynamics");
  }
  if (args.max_penetration && args.verify.empty()) {
    throw std::invalid_argument("--max-penetration " +
                                internal::FormatNumber(*args.max_penetration, 6) +
                                " m: applies only with --verify dynamics");
  }
  const double max_penetration = MaxPenetrationArg(args.max_penetration);
  if (!args.verify.empty() && !HasDynamicsVerification()) {
    throw std::runtime_error("--verify dynamics needs MuJoCo: apt-get install libmujoco-dev, then "
                             "configure with -DTENSEGRITY_WITH_MUJOCO=ON");
  }
  run.structure = LoadStructure(args.model);
  const EquilibriumSolverOptions solver_options = SolverOptions(args.solver);
  SearchArgs grounded_args = args;  // with gravity: the support face the robot stands on
  run.solver = MakeSolver(args.solver, args.model, *run.structure, solver_options,
                          &grounded_args.objective);
  run.problem = BuildProblem(grounded_args, run.structure, run.solver);
  // The step checks: on every candidate for `search` (unless --no-step-checks), and for the
  // answer's report in both `search` and `reproduce` (which keeps the paper's setting).
  // A weightless model: the landing's viability under the masses `--verify dynamics` simulates
  // (when they are a robot's), in the answer's check (and so in the answer selection below).
  std::string landing_note;
  std::optional<LandingMasses> landing;
  if (!args.no_landing_check) {
    landing = LandingCheckMasses(args.model, run.structure, &landing_note);
  } else if (!run.structure->mass_model().has_gravity()) {
    landing_note = "off (--no-landing-check)";
  }
  if (!quiet && landing) {
    std::cerr << "step checks: the landing's viability on "
              << landing->description << " ("
              << internal::FormatNumber(WithLandingMasses(*run.structure, *landing).total_mass(), 4)
              << " kg in all) in the answer's check"
              << (args.landing_check_candidates ? " and every candidate's" : "")
              << " (--no-landing-check: off)\n";
  } else if (!quiet && !landing_note.empty()) {
    std::cerr << "step checks: the landing's viability is not checked: " << landing_note << "\n";
  }
  auto step_options = [&](bool for_answer) {
    StepCheckOptions options = StepOptions(grounded_args, *run.structure, for_answer);
    // Per candidate only on request: those checks make a failing candidate invalid, a wall the
    // gradient strategies run into (nlopt:LD_SLSQP robust seeds 1-5: 3 of 5 answers verified
    // against 5 of 5 with the answer's check alone; BENCHMARKS.md, landing check).
    const bool checked = for_answer || args.landing_check_candidates;
    options.landing = checked ? landing : std::nullopt;
    options.landing_note = checked || !landing ? landing_note
                                               : "the answer's check only (--landing-check-candidates: "
                                                 "every candidate's)";
    return options;
  };
  const StepChecker answer_checker(*run.structure, step_options(true));
  if (check_candidates && !args.no_step_checks) {
    run.problem.step_checker = std::make_shared<const StepChecker>(*run.structure, step_options(false));
  }
  {
    std::string why;
    if (!run.problem.IsValid(&why)) throw std::invalid_argument(why);
  }
  // --verify dynamics: the masses MuJoCo will simulate, said before the search.
  std::shared_ptr<const Structure> simulated;
  std::string mass_note;
  if (args.verify == "dynamics") {
    simulated = VerificationMasses(args.model, run.structure, &mass_note);
    if (!quiet && !mass_note.empty()) std::cerr << "--verify dynamics: " << mass_note << "\n";
  }
  const StrategyConfig config = StrategyConfigFromArgs(args);
  std::unique_ptr<Strategy> strategy = MakeStrategy(args.strategy, config);
  RunOptions run_options = MakeRunOptions(args, quiet);
  run.document = Header(command_line);
  run.document["model"] = ModelRecordJson(*run.structure, args.model.spec);
  run.document["model_options"] = ModelOptionsJson(args.model);
  run.document["solver"] = SolverJson(args.solver, solver_options);
  run.document["strategy_options"] = StrategyOptionsJson(args.strategy, config);
  run.document["problem"] = run.problem;
  run.document["problem"]["step_checks"] =
      run.problem.step_checker
          ? StepCheckOptionsJson(run.problem.step_checker->options(),
                                 run.problem.step_checker->min_node_height())
          : json(nullptr);
  SearchResult previous;
  if (!args.resume.empty()) {
    json previous_document;
    try {
      previous = LoadSearchResult(args.resume, &previous_document);
    } catch (const std::runtime_error& e) {  // the file cannot be read
      throw std::invalid_argument("resume: cannot open '" + args.resume + "' (" + e.what() + ")");
    } catch (const std::invalid_argument& e) {
      throw std::invalid_argument(std::string("resume: ") + e.what());
    }
    CheckResumeSettings(args.resume, previous_document, run.document, args.strategy);
    run_options.resume = &previous;
    run.document["resumed_from"] = args.resume;
  }
  // search: the best candidates, in case the best fails the answer's check.
  constexpr int kAnswerPool = 256;
  std::shared_ptr<CandidateKeeper> keeper;
  if (check_candidates && args.answer_candidates > 0) {
    keeper = std::make_shared<CandidateKeeper>(kAnswerPool);
    run.problem.candidate_observer = [keeper](const CandidateEvaluation& c) { keeper->Offer(c); };
  }
  InstallSignalHandlers();
  run.result = strategy->Run(run.problem, run_options);
  run.problem.candidate_observer = nullptr;  // the re-solves below are not the search's
  if (!quiet) std::cerr << "\n";
  if (record_best_trace && run.result.found() && !g_interrupt.load()) {
    // Re-solve the best forces with the trace on: the paper's Fig. 2 for the best sample.
    SolveOptions solve_options;
    solve_options.record_trace = true;
    run.result.best.equilibrium = run.solver->Solve(
        *run.structure, run.problem.FullActuation(run.result.best.forces), solve_options);
  }
  // The answer's step check. When the search's best fails it, up to --answer-candidates more of
  // the kept candidates are checked, best first, each at least a tenth of the force range (max
  // norm) from every one checked before (neighbours of a failed answer, e.g. a local run's last
  // iterates, share its fold); the first that passes is the answer (a failed check is flagged
  // with its reason, never the answer). When none does, the search's best stays, flagged.
  std::optional<StepReport> answer_report;
  json selection = nullptr;
  if (run.result.found()) {
    const CandidateEvaluation& best = run.result.best;
    answer_report = answer_checker.Check(run.problem.FullActuation(best.forces),
                                         best.equilibrium.positions);
    if (!answer_report->passed && keeper && !g_interrupt.load()) {
      json rejected = json::array();
      auto reject = [&rejected](int rank, const CandidateEvaluation& c, const StepReport& r) {
        rejected.push_back({{"rank", rank},
                            {"objective_value", internal::JsonNumber(c.selectable_score())},
                            {"score", internal::JsonNumber(c.evaluation.score)},
                            {"failures", r.failures}});
      };
      reject(0, best, *answer_report);
      const double niche = 0.1 * (run.problem.force_max - run.problem.force_min);
      std::vector<Eigen::VectorXd> checked{best.forces};
      int rank = 0, chosen = -1, checks = 0;
      for (const CandidateEvaluation& candidate : keeper->kept()) {
        ++rank;
        if (checks == args.answer_candidates) break;
        bool near = false;
        for (const Eigen::VectorXd& f : checked) {
          near = near || (candidate.forces - f).lpNorm<Eigen::Infinity>() < niche;
        }
        if (near) continue;
        checked.push_back(candidate.forces);
        ++checks;
        // A candidate a resumed run replayed has no shape: solved again, it is the one the
        // previous run had (the replay checks that for its best).
        const CandidateEvaluation solved = candidate.equilibrium.positions.size() > 0
                                               ? candidate
                                               : EvaluateCandidate(run.problem, candidate.forces);
        const StepReport report = answer_checker.Check(run.problem.FullActuation(solved.forces),
                                                       solved.equilibrium.positions);
        if (report.passed) {
          chosen = rank;
          answer_report = report;
          run.result.best = solved;
          break;
        }
        reject(rank, solved, report);
      }
      selection = {{"candidates_kept", static_cast<int>(keeper->kept().size())},
                   {"niche_n", niche},
                   {"checked", checks + 1},
                   {"answer_rank", chosen >= 0 ? json(chosen) : json(nullptr)},
                   {"rejected", rejected}};
      if (!quiet) {
        std::cerr << "step check: the search's best (score "
                  << internal::FormatNumber(rejected[0]["score"].get<double>(), 4)
                  << " m) fails it: " << rejected[0]["failures"][0].get<std::string>() << "\n";
        if (chosen >= 0) {
          std::cerr << "the answer is the search's candidate " << chosen << " by objective (0: "
                    << "its best), the best of " << checks << " others checked that passes\n";
        } else {
          std::cerr << "none of " << checks
                    << " other candidates checked passes: the search's best stays, flagged\n";
        }
      }
    }
  }
  run.document["run_options"] = run_options;
  run.document.update(SearchResultRecordJson(*run.structure, run.problem, run.result));
  if (run.result.found()) {
    const CandidateEvaluation& best = run.result.best;
    run.document["best"]["objective_kind"] = ToString(run.problem.objective_kind);
    const StepReport& report = *answer_report;
    run.document["step_report"] = StepReportJson(report);
    run.document["answer_selection"] = selection;
    run.document["step_report"]["options"] =
        StepCheckOptionsJson(answer_checker.options(), answer_checker.min_node_height());
    if (!quiet) std::cerr << "step check of the answer: " << report.BriefReport() << "\n";
    if (args.verify == "dynamics" && !g_interrupt.load()) {
      // The answer in MuJoCo from the state before the step, on the face of its score; its
      // equilibrium is the weightless prediction's shape when the search was weightless.
      const bool weightless = !run.structure->mass_model().has_gravity();
      bool passed = false;
      std::string brief;
      run.document["verification"]["dynamics"] = VerifyDynamicsJson(
          *simulated, answer_checker.start_actuation(), run.problem.FullActuation(best.forces),
          best.evaluation.face, weightless ? best.equilibrium.positions : Positions(),
          answer_checker.start_positions(), mass_note, max_penetration, &passed, &brief);
      run.simulated_mass = simulated->total_mass();
      run.verification_passed = passed;
      if (!quiet) std::cerr << "verification of the answer: " << brief << "\n";
    }
  }
  return run;
}

void PrintTable(const SearchResult& result, std::ostream& os) {
  os << "generation      min score [m]     mean score [m]   not converged   invalid\n";
  for (size_t k = 0; k < result.generations.size(); ++k) {
    const GenerationLog& g = result.generations[k];
    os << std::setw(10) << k + 1 << std::setw(19) << std::fixed << std::setprecision(5) << g.min
       << std::setw(19) << g.mean << std::setw(16) << g.failures << std::setw(10) << g.invalid
       << "\n";
  }
  os.unsetf(std::ios::floatfield);
}

}  // namespace

std::shared_ptr<const Structure> LoadModelArgs(const ModelArgs& args) { return LoadStructure(args); }

std::string SolverNamesHelp() {
  std::string names;
  for (const std::string& name : EquilibriumSolverNames()) names += (names.empty() ? "" : ", ") + name;
  return names;
}

std::string CommandLine(int argc, char** argv) {
  std::string line;
  for (int i = 0; i < argc; ++i) line += (i ? " " : "") + std::string(argv[i]);
  return line;
}

void AddSearchOptions(CLI::App* app, SearchArgs* args) {
  std::string strategies;
  for (const std::string& name : StrategyNames()) strategies += (strategies.empty() ? "" : ", ") + name;
  app->add_option("--strategy", args->strategy, "search strategy: " + strategies)->capture_default_str();
  app->add_option("--generations", args->generations, "evolution: generations (paper: 20)")->capture_default_str();
  app->add_option("--samples", args->samples, "evolution: samples per generation (paper: 100)")->capture_default_str();
  app->add_option("--delta-force", args->delta_force, "evolution: half-width of the sampling box, N (paper: 5)")->capture_default_str();
  app->add_option("--center", args->center,
                  "evolution: sample around previous_generation_best (paper) or best_so_far")
      ->capture_default_str();
  app->add_option("--seed", args->seed, "random seed (same seed, same result)")
      ->check(SeedValidator())
      ->capture_default_str();
  app->add_option("--threads", args->threads, "worker threads (results do not depend on it)")->capture_default_str();
  app->add_option("--max-evaluations", args->max_evaluations,
                  "budget in equilibrium solves (0: the strategy's own)")->capture_default_str();
  app->add_option("--time-limit", args->time_limit_s,
                  "wall-clock limit of the search, s: when reached the best so far is written, "
                  "marked time_limit (results then depend on machine speed)");
  app->add_option("--resume", args->resume,
                  "continue the search in this result.json (evolution: the recorded generations "
                  "are replayed, not solved, and the run goes on to --generations; same seed and "
                  "settings required)");
  app->add_option("--starts", args->starts,
                  "local optimisers: random starts (0: the strategy's own; nlopt: new starts "
                  "until the budget is spent)")->capture_default_str();
  app->add_flag("--vertex-starts", args->vertex_starts,
                "nlopt: random starts at vertices of the force box (every force f_min or f_max), "
                "each climbed by single-cable flips before its local runs (the default with "
                "--objective robust, whose optima are bang-bang)");
  app->add_flag("--no-vertex-starts", args->no_vertex_starts,
                "nlopt: uniform random starts in the force box even with --objective robust");
  app->add_option("--pairs-per-start", args->pairs_per_start,
                  "nlopt, ipopt: (face, edge) sub-problems per start, the most promising by "
                  "screening (0: the strategy's own: nlopt 2, ipopt 1)")->capture_default_str();
  app->add_option("--formulation", args->formulation,
                  "ipopt: nested (forces only, one solve per point) or simultaneous (positions, "
                  "rod forces and forces; equilibrium as constraints); empty: the strategy's own");
  app->add_option("--population", args->population,
                  "cmaes: samples per generation (0: 4 + 3 ln n)")->capture_default_str();
  app->add_option("--sigma0", args->sigma0,
                  "cmaes: initial step as a fraction of the force range (default 0.3)");
  app->add_option("--force-min", args->force_min, "f_min, N (Table 1: 0)")->capture_default_str();
  app->add_option("--force-max", args->force_max, "f_max, N (Table 1: 45)")->capture_default_str();
  app->add_option("--target-face", args->objective.support_face,
                  "step from this closed face only (index in model.closed_faces)");
  app->add_option("--target-edge", args->objective.target_edge,
                  "with --target-face: tip over this edge only (0..2)");
  app->add_flag("--no-rod-check", args->no_rod_check,
                "accept shapes whose rods pass through each other (the paper's model)");
  app->add_option("--min-rod-clearance", args->min_rod_clearance,
                  "required gap between rod surfaces, m")->capture_default_str();
  app->add_flag("--no-step-checks", args->no_step_checks,
                "search: no executable-step checks on the candidates (the paper's setting)");
  app->add_flag("--no-standing-check", args->no_standing_check,
                "do not require the support face to be a face of the convex hull");
  app->add_flag("--no-reachability-check", args->no_reachability_check,
                "do not require the equilibrium to be the one a slow ramp of the forces reaches");
  app->add_flag("--no-robustness-check", args->no_robustness_check,
                "no robustness bound or samples");
  app->add_flag("--no-landing-check", args->no_landing_check,
                "a weightless model: do not check that the answer lands and stands under the "
                "robot's masses (those --verify dynamics simulates; with gravity the model's own "
                "are always checked)");
  app->add_flag("--landing-check-candidates", args->landing_check_candidates,
                "a weightless model: check the landing on every candidate, not only on the answer "
                "and the candidates offered in its place");
  app->add_option("--min-node-height", args->min_node_height,
                  "standing: every node off the support face this far above its plane, m "
                  "(default: the rod radius)");
  app->add_option("--from", args->from,
                  "the state before the step: a previous result's forces and shape (default: "
                  "zero actuation, the expanded octahedron)");
  app->add_option("--objective", args->objective_kind,
                  "what the search minimises: nominal (the score), robust (the worst score over "
                  "the actuator-error box +-D, D = --actuator-error, default 2 N; see "
                  "--robust-form), or tipping (the ramp fraction at which the robot tips; needs "
                  "the reachability check). Every strategy; gradient ones get exact gradients "
                  "(robust: the scenario form)")
      ->check(CLI::IsMember({"nominal", "robust", "tipping"}))
      ->capture_default_str();
  app->add_option("--robust-form", args->robust_form,
                  "--objective robust: linearised (first order from the adjoint gradients; "
                  "derivative-free strategies only) or scenario (the worst of the nominal forces "
                  "and --robust-scenarios fixed corners of the box, each re-solved; exact "
                  "gradients) or cvar (the mean of the worst --robust-cvar-tail of "
                  "--robust-cvar-samples fixed uniform samples of the box, each re-solved; exact "
                  "gradients). Default: cvar for nlopt:LD_* and ipopt, else linearised")
      ->check(CLI::IsMember({"linearised", "scenario", "cvar"}));
  app->add_option("--robust-scenarios", args->robust_scenarios,
                  "--robust-form scenario: box corners besides the nominal forces, 1-64")
      ->check(CLI::Range(1, 64))
      ->capture_default_str();
  app->add_option("--robust-cvar-samples", args->robust_cvar_samples,
                  "--robust-form cvar: fixed uniform samples of the box, 1-1024")
      ->check(CLI::Range(1, 1024))
      ->capture_default_str();
  app->add_option("--robust-cvar-tail", args->robust_cvar_tail,
                  "--robust-form cvar: the fraction of worst samples whose mean is minimised, "
                  "(0, 1] (0.05: CVaR at 95 %)")
      ->check(CLI::Range(1e-6, 1.0))
      ->capture_default_str();
  app->add_option("--robust-max-jump", args->robust_max_jump,
                  "--robust-form scenario, cvar: a sample (or corner) whose equilibrium lies "
                  "further than this from the candidate's shape (largest node distance, m) makes "
                  "the candidate invalid (another branch within the box)")
      ->capture_default_str();  // refused by SearchProblem::IsValid unless finite and > 0
  app->add_flag("--robust-jump-first-order", args->robust_jump_first_order,
                "--robust-max-jump measured from each sample's first-order prediction (adjoint "
                "position Jacobian) instead of from the candidate's shape: soft steps that move "
                "far but smoothly stay valid");
  app->add_option("--actuator-error", args->actuator_error,
                  "robustness: actuator error per cable, N (box +-D; default 0, or 2 N with "
                  "--objective robust)");
  app->add_option("--stiffness-error", args->stiffness_error,
                  "robustness: relative stiffness error (box +-s)")->capture_default_str();
  app->add_option("--rest-length-error", args->rest_length_error,
                  "robustness: relative rest-length error (box +-r)")->capture_default_str();
  app->add_option("--robust-samples", args->robust_samples,
                  "robustness: samples of the answer's sampled check, each re-solved along the ramp")
      ->capture_default_str();
  app->add_option("--answer-candidates", args->answer_candidates,
                  "search: when the best candidate fails the answer's step check (the sampled "
                  "robustness included), the answer is the best of this many best candidates "
                  "that passes; 0: the best, flagged")
      ->check(CLI::Range(0, 1000))
      ->capture_default_str();
  app->add_option("--min-robust-valid-fraction", args->min_robust_valid_fraction,
                  "robustness: the answer's step fails unless at least this fraction of its "
                  "samples stays valid (no snap, rods clear, within the stroke on its ramp), in "
                  "[0, 1]")
      ->check(CLI::Range(0.0, 1.0))
      ->capture_default_str();
  app->add_option("--verify", args->verify,
                  "dynamics: simulate the answer in MuJoCo (gravity: the model's, else 9.81; "
                  "ground, rod contact) and report whether the statics' predictions hold (tips, "
                  "edge, landing face, standing at rest); exit 3 when they do not");
  app->add_option("--max-penetration", args->max_penetration,
                  "--verify dynamics: the deepest MuJoCo contact (rod into ground or rod), m, "
                  "the simulation is trusted with; deeper fails the verification (default: the "
                  "thinnest rod's radius)");
  app->add_option("--min-cable-length", args->min_cable_length,
                  "actuator stroke: shortest cable, m (at the answer and, with the step checks, "
                  "all along the ramp from the state before the step and the robustness "
                  "samples' ramps)");
  app->add_option("--max-cable-length", args->max_cable_length,
                  "actuator stroke: longest cable, m (at the answer and along the ramp)");
}

int RunSolve(const SolveArgs& args, bool quiet) {
  auto structure = LoadStructure(args.model);
  const EquilibriumSolverOptions solver_options = SolverOptions(args.solver);
  ObjectiveArgs objective_args = args.objective;
  auto solver = MakeSolver(args.solver, args.model, *structure, solver_options, &objective_args);
  Eigen::VectorXd forces;
  if (args.forces == "zero") {
    forces = Eigen::VectorXd::Zero(structure->num_cables());
  } else {
    forces = LoadForcesJson(args.forces, structure->num_cables());
  }
  const EvaluationOptions objective = Objective(objective_args);
  std::string why;
  if (!objective.IsValid(*structure, &why)) throw std::invalid_argument(why);
  SolveOptions options;
  options.record_trace = args.trace;
  const EquilibriumResult equilibrium = solver->Solve(*structure, forces, options);
  std::optional<Evaluation> evaluation;
  RodClearance clearance;
  if (equilibrium.converged() && !structure->closed_faces().empty()) {
    evaluation = Evaluate(*structure, equilibrium.positions, objective);
  }
  if (equilibrium.converged()) clearance = MinimumRodClearance(*structure, equilibrium.positions);
  json document = Header("tensegrity solve");
  document["model"] = ModelRecordJson(*structure, args.model.spec);
  document["model_options"] = ModelOptionsJson(args.model);
  document["solver"] = SolverJson(args.solver, solver_options);
  document["solve_options"] = options;
  document["objective"] = objective;
  document.update(EquilibriumRecordJson(*structure, forces, equilibrium,
                                        evaluation ? &*evaluation : nullptr, &clearance));
  if (structure->mass_model().has_gravity() && equilibrium.converged()) {
    const GroundReactions g = ComputeGroundReactions(
        *structure, forces, equilibrium.positions, ClosedFaceNodes(*structure, *objective_args.support_face),
        GroundContactFromString(args.model.ground_contact));
    document["ground"] = {{"support_face", *objective_args.support_face},
                          {"support_nodes", g.nodes},
                          {"contact", args.model.ground_contact},
                          {"normal_reactions", {g.normal[0], g.normal[1], g.normal[2]}},
                          {"tangential_reactions", {g.tangential[0], g.tangential[1], g.tangential[2]}},
                          {"weight", g.weight},
                          {"tipped", g.tipped},
                          {"friction_needed", internal::JsonNumber(g.friction_needed)},
                          {"friction_holds", g.friction_holds},
                          {"com_height", g.com_height},
                          {"min_node_height", internal::JsonNumber(g.min_node_height)},
                          {"below_ground", g.below_ground}};
  }
  WriteFileAtomically(args.out, DumpJson(document));
  if (!quiet) {
    std::cerr << args.solver.name << ": " << equilibrium.BriefReport() << "\n";
    if (evaluation) {
      std::cerr << "score " << evaluation->score << " m (face " << evaluation->face << ", edge "
                << evaluation->edge << "); wrote " << args.out << "\n";
    }
  }
  if (!equilibrium.converged()) {
    std::cerr << "tensegrity: the solve did not converge (" << ToString(equilibrium.termination)
              << "); the result in " << args.out << " says so\n";
    return 3;
  }
  return 0;
}

int RunSearch(const SearchArgs& args, bool quiet, const std::string& command_line) {
  SearchRun run = RunSearchDocument(args, quiet, command_line, /*record_best_trace=*/false,
                                    /*check_candidates=*/true);
  WriteFileAtomically(args.out, DumpJson(run.document));
  if (!quiet) std::cerr << run.result.BriefReport() << "\nwrote " << args.out << "\n";
  if (run.result.termination == SearchTermination::kInterrupted) return 130;
  if (run.verification_passed && !*run.verification_passed) {
    std::cerr << "tensegrity: --verify " << args.verify << ": the answer did not pass, simulated "
              << "with " << internal::FormatNumber(run.simulated_mass, 4) << " kg (the result in "
              << args.out << " says why)\n";
    return 3;
  }
  if (!run.result.found()) return 3;
  // The step checks were on and the answer fails them (no checked candidate passed, or
  // --answer-candidates 0): the result is written, flagged with its reasons, and it is no step.
  // (With --no-step-checks the answer's report is information only.)
  const auto report = run.document.find("step_report");
  if (!args.no_step_checks && report != run.document.end() && report->is_object() &&
      !report->value("passed", true)) {
    std::cerr << "tensegrity: the answer fails its step checks (no checked candidate passed; "
                 "step_report.failures in "
              << args.out << " says why)\n";
    return 3;
  }
  return 0;
}

int RunReproduce(const ReproduceArgs& args, bool quiet, const std::string& command_line) {
  SearchArgs search = args.search;
  search.model.spec = "six-strut";
  namespace fs = std::filesystem;
  if (!quiet) {
    std::cerr << "Reproducing Sect. 5: " << search.generations << " generations x " << search.samples
              << " samples on the six-strut ball (Table 1), strategy " << search.strategy
              << ", seed " << search.seed << ", " << search.threads << " thread(s)\n";
  }
  SearchRun run = RunSearchDocument(search, quiet, command_line, /*record_best_trace=*/true,
                                    /*check_candidates=*/false);
  PrintTable(run.result, std::cout);
  std::cout << run.result.BriefReport() << "\n";
  fs::create_directories(args.out);
  const std::string result_path = (fs::path(args.out) / "result.json").string();
  WriteFileAtomically(result_path, DumpJson(run.document));
  WriteFileAtomically((fs::path(args.out) / "samples.csv").string(), SamplesCsv(run.result));
  std::cout << "wrote " << result_path << " and samples.csv\n";
  if (run.result.termination == SearchTermination::kInterrupted) {
    std::cerr << "tensegrity: interrupted; the best-so-far result is in " << result_path << "\n";
    return 130;
  }
  if (!args.no_figures) {
    const char* env = std::getenv("TENSEGRITY_FIGURES_SCRIPT");
    const std::string script = env ? env : TENSEGRITY_FIGURES_SCRIPT;
    if (!fs::exists(script)) {
      std::cerr << "tensegrity: figures skipped: script " << script << " not found\n";
      return 4;
    }
    // Debian's python3 carries python3-matplotlib; a python3 earlier on PATH (pyenv) may not.
    const char* python_env = std::getenv("TENSEGRITY_PYTHON");
    const std::string python = python_env         ? python_env
                               : fs::exists("/usr/bin/python3") ? "/usr/bin/python3"
                                                               : "python3";
    const std::string command = python + " '" + script + "' '" + args.out +
                                "' --generations '" + args.figure_generations + "'";
    if (std::system(command.c_str()) != 0) {
      std::cerr << "tensegrity: the figure script failed (needs python3-matplotlib): " << command
                << "\n";
      return 4;
    }
  }
  return run.result.found() ? 0 : 3;
}

int RunSweep(const SweepArgs& args, bool quiet) {
  InstallSignalHandlers();
  study::StudyRunOptions options;
  options.spec_path = args.spec;
  options.out = args.out;
  options.threads = args.threads;
  if (args.max_tasks != 0) options.max_tasks = args.max_tasks;
  options.use_mpi = !args.no_mpi;
  options.quiet = quiet;
  options.interrupt = &g_interrupt;
  return study::RunStudy(options, std::cout).exit_status;
}

int RunList() {
  std::cout << "equilibrium solvers (--solver):\n";
  for (const std::string& name : EquilibriumSolverNames()) std::cout << "  " << name << "\n";
  std::cout << "search strategies (--strategy):\n";
  for (const std::string& name : StrategyNames()) {
    std::cout << "  " << std::left << std::setw(16) << name << StrategyDescription(name) << "\n";
  }
  return 0;
}

}  // namespace tensegrity::cli
