#include "study/task.h"

#include <chrono>
#include <cmath>
#include <sstream>
#include <stdexcept>

#include "formfind/evaluation.h"
#include "formfind/model_spec.h"
#include "optim/equilibrium_solvers.h"
#include "search/strategy_registry.h"

namespace tensegrity::study {
namespace {

using nlohmann::json;

EquilibriumSolverOptions SolverOptions(const StudySolver& s) {
  EquilibriumSolverOptions options;
  options.dr.time_step = s.time_step;
  options.dr.nodal_mass = s.nodal_mass;
  options.dr.back_step = s.back_step;
  options.dr.rod_constraint = RodConstraintFromString(s.rod_constraint);
  options.dr.mass_scheme = MassSchemeFromString(s.mass_scheme);
  options.dr.mass_safety_factor = s.mass_safety_factor;
  if (s.tolerance) {
    options.dr.residual_tolerance = *s.tolerance;
    options.newton.residual_tolerance = *s.tolerance;
    options.ceres.residual_tolerance = *s.tolerance;
    options.ceres.polish_residual = std::max(options.ceres.polish_residual, *s.tolerance);
  }
  if (s.max_iterations) {
    options.dr.max_iterations = *s.max_iterations;
    options.newton.max_iterations = *s.max_iterations;
    options.ceres.max_polish_iterations = *s.max_iterations;
  }
  return options;
}

bool Varies(const StudySpec& spec, const std::string& parameter) {
  for (const GridAxis& axis : spec.grid) {
    if (axis.parameter == parameter) return true;
  }
  for (const UniformRange& range : spec.monte_carlo) {
    if (range.parameter == parameter) return true;
  }
  return false;
}

json Points(const Positions& positions) {
  json out = json::array();
  for (int i = 0; i < positions.cols(); ++i) {
    out.push_back({positions(0, i), positions(1, i), positions(2, i)});
  }
  return out;
}

json VectorJson(const Eigen::VectorXd& v) {
  json out = json::array();
  for (int i = 0; i < v.size(); ++i) out.push_back(JsonNumber(v[i]));
  return out;
}

Eigen::VectorXd TaskForces(const StudyContext& context, const TaskSpec& task, int num_cables) {
  if (task.forces.size() > 0) return task.forces;
  const auto force = task.parameters.find("force");
  if (force != task.parameters.end()) return Eigen::VectorXd::Constant(num_cables, force->second);
  const std::vector<double>& base = context.spec.forces;
  if (base.size() == 1) return Eigen::VectorXd::Constant(num_cables, base[0]);
  return Eigen::Map<const Eigen::VectorXd>(base.data(), static_cast<Eigen::Index>(base.size()));
}

TaskResult RunSolveTask(const StudyContext& context, const TaskSpec& task, const std::atomic<bool>*) {
  TaskResult result;
  const Structure structure = TaskStructure(context, task);
  const EquilibriumSolver* solver = context.solver.get();
  const Eigen::VectorXd forces = TaskForces(context, task, structure.num_cables());
  const EquilibriumResult equilibrium = solver->Solve(structure, forces);
  result.iterations = equilibrium.iterations;
  result.evaluations = 1;
  result.message = equilibrium.BriefReport();
  json& d = result.details;
  d["termination"] = ToString(equilibrium.termination);
  d["residual"] = JsonNumber(equilibrium.residual);
  if (task.forces.size() > 0) d["forces"] = VectorJson(task.forces);
  if (!equilibrium.converged()) {
    result.status = "not_converged";
    return result;
  }
  const RodClearance clearance = MinimumRodClearance(structure, equilibrium.positions);
  d["rod_gap"] = JsonNumber(clearance.gap);
  if (!structure.closed_faces().empty()) {
    const Evaluation evaluation = Evaluate(structure, equilibrium.positions);
    result.score = evaluation.score;
    d["face"] = evaluation.face;
    d["edge"] = evaluation.edge;
    d["center_of_mass"] = {evaluation.center_of_mass.x(), evaluation.center_of_mass.y(),
                           evaluation.center_of_mass.z()};
  }
  d["positions"] = Points(equilibrium.positions);
  result.status = clearance.gap >= 0 ? "converged" : "invalid";
  return result;
}

TaskResult RunSearchTask(const StudyContext& context, const TaskSpec& task,
                         const std::atomic<bool>* interrupt) {
  TaskResult result;
  const StudySearch& s = context.spec.search;
  SearchProblem problem;
  problem.structure = std::make_shared<const Structure>(TaskStructure(context, task));
  problem.solver = context.solver;
  problem.force_min = s.force_min;
  problem.force_max = s.force_max;
  problem.validity.check_rod_clearance = s.check_rod_clearance;
  problem.interrupt = interrupt;
  StrategyConfig config;
  config.evolution.generations = s.generations;
  config.evolution.samples = s.samples;
  config.evolution.delta_force = s.delta_force;
  const auto strategy = MakeStrategy(s.strategy, config);
  RunOptions options;
  options.seed = task.seed;
  options.threads = 1;  // tasks are the unit of parallelism
  options.max_evaluations = s.max_evaluations;
  const SearchResult search = strategy->Run(problem, options);
  result.iterations = static_cast<int>(search.generations.size());
  result.evaluations = search.evaluations;
  {
    // Not SearchResult::BriefReport(): it holds the wall time, and a task's file must not.
    std::ostringstream message;
    message << search.strategy << ": " << ToString(search.termination);
    if (search.found()) message << ", best score " << search.best.evaluation.score << " m";
    message << "; " << search.evaluations << " equilibrium solves (" << search.failures
            << " not converged, " << search.invalid << " invalid), seed " << search.seed;
    result.message = message.str();
  }
  json& d = result.details;
  d["termination"] = ToString(search.termination);
  d["failures"] = search.failures;
  d["invalid"] = search.invalid;
  switch (search.termination) {
    case SearchTermination::kInterrupted:
    case SearchTermination::kTimeLimit:
      result.status = "interrupted";
      return result;
    case SearchTermination::kFailed:
      result.status = "failed";
      return result;
    default:
      break;
  }
  if (!search.found()) {
    result.status = "no_valid_candidate";
    return result;
  }
  result.status = "found";
  result.score = search.best.evaluation.score;
  d["face"] = search.best.evaluation.face;
  d["edge"] = search.best.evaluation.edge;
  d["best_forces"] = VectorJson(search.best.forces);
  d["positions"] = Points(search.best.equilibrium.positions);
  return result;
}

struct TaskKind {
  const char* name;
  TaskResult (*run)(const StudyContext&, const TaskSpec&, const std::atomic<bool>*);
};

// The table of task kinds (TaskKindNames()).
constexpr TaskKind kTaskKinds[] = {
    {"solve", &RunSolveTask},
    {"search", &RunSearchTask},
};

}  // namespace

json JsonNumber(double value) { return std::isfinite(value) ? json(value) : json(nullptr); }

std::vector<std::string> TaskKindNames() {
  std::vector<std::string> names;
  for (const TaskKind& kind : kTaskKinds) names.emplace_back(kind.name);
  return names;
}

StudyContext StudyContext::Make(const StudySpec& spec) {
  StudyContext context;
  context.spec = spec;
  ModelLoadOptions options;
  options.ntrt.length_scale = spec.length_scale;
  try {
    context.base = std::make_shared<const Structure>(LoadModel(spec.model, options));
  } catch (const std::runtime_error& e) {
    throw std::invalid_argument("model '" + spec.model + "': " + e.what());
  }
  const Structure& base = *context.base;
  if (spec.forces.size() != 1 && static_cast<int>(spec.forces.size()) != base.num_cables()) {
    throw std::invalid_argument("forces: " + std::to_string(spec.forces.size()) +
                                " values; must be 1 or one per cable (" +
                                std::to_string(base.num_cables()) + " in model '" + spec.model + "')");
  }
  if (Varies(spec, "rod_length")) {
    for (int r = 1; r < base.num_rods(); ++r) {
      if (base.rod(r).length != base.rod(0).length) {
        std::ostringstream os;
        os << "rod_length: " << base.RodLabel(r) << " is " << base.rod(r).length << " m and "
           << base.RodLabel(0) << " " << base.rod(0).length
           << " m; varying rod_length needs a model whose rods all have the same length";
        throw std::invalid_argument(os.str());
      }
    }
  }
  context.solver = MakeEquilibriumSolver(spec.solver.name, SolverOptions(spec.solver));
  return context;
}

Structure TaskStructure(const StudyContext& context, const TaskSpec& task) {
  const Structure& base = *context.base;
  std::vector<Rod> rods = base.rods();
  std::vector<Cable> cables = base.cables();
  Positions start = base.initial_positions();
  for (const auto& [name, value] : task.parameters) {
    if (name == "stiffness") {
      for (Cable& cable : cables) cable.stiffness = value;
    } else if (name == "rest_length") {
      for (Cable& cable : cables) cable.rest_length = value;
    } else if (name == "rod_mass") {
      for (Rod& rod : rods) rod.mass = value;
    } else if (name == "rod_radius") {
      for (Rod& rod : rods) rod.radius = value;
    } else if (name == "rod_length") {
      start *= value / base.rod(0).length;
      for (Rod& rod : rods) rod.length = value;
    }
  }
  return Structure(base.node_names(), start, rods, cables);
}

TaskResult ExecuteTask(const StudyContext& context, const TaskSpec& task,
                       const std::atomic<bool>* interrupt) {
  const auto start = std::chrono::steady_clock::now();
  TaskResult result;
  try {
    for (const TaskKind& kind : kTaskKinds) {
      if (context.spec.task == kind.name) result = kind.run(context, task, interrupt);
    }
  } catch (const std::exception& e) {
    result = TaskResult{};
    result.status = "error";
    result.message = e.what();
  }
  result.index = task.index;
  result.seed = task.seed;
  result.parameters = task.parameters;
  result.time_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return result;
}

json TaskResultJson(const TaskResult& result, const std::string& study_hash) {
  json out;
  out["study_hash"] = study_hash;
  out["index"] = result.index;
  out["seed"] = result.seed;
  json parameters = json::object();
  for (const auto& [name, value] : result.parameters) parameters[name] = value;
  out["parameters"] = parameters;
  out["status"] = result.status;
  out["score"] = JsonNumber(result.score);
  out["iterations"] = result.iterations;
  out["evaluations"] = result.evaluations;
  out["message"] = result.message;
  out["details"] = result.details;
  out["time_s"] = JsonNumber(result.time_s);
  out["complete"] = true;
  return out;
}

std::optional<TaskResult> TaskResultFromJson(const json& d, const std::string& study_hash,
                                             std::int64_t index) {
  try {
    if (!d.is_object() || d.value("complete", false) != true) return std::nullopt;
    if (d.at("study_hash").get<std::string>() != study_hash) return std::nullopt;
    if (d.at("index").get<std::int64_t>() != index) return std::nullopt;
    TaskResult result;
    result.index = index;
    result.seed = d.at("seed").get<std::uint64_t>();
    for (auto it = d.at("parameters").begin(); it != d.at("parameters").end(); ++it) {
      result.parameters[it.key()] = it.value().get<double>();
    }
    result.status = d.at("status").get<std::string>();
    const json& score = d.at("score");
    result.score = score.is_null() ? std::numeric_limits<double>::quiet_NaN() : score.get<double>();
    result.iterations = d.at("iterations").get<int>();
    result.evaluations = d.at("evaluations").get<int>();
    result.message = d.at("message").get<std::string>();
    result.details = d.at("details");
    const json& time = d.at("time_s");
    result.time_s = time.is_null() ? std::numeric_limits<double>::quiet_NaN() : time.get<double>();
    return result;
  } catch (const json::exception&) {
    return std::nullopt;
  }
}

}  // namespace tensegrity::study
