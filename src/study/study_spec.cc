#include "study/study_spec.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <sstream>
#include <stdexcept>

#include "formfind/atomic_file.h"
#include "optim/equilibrium_solvers.h"
#include "search/monte_carlo_evolution.h"
#include "search/strategy_registry.h"
#include "study/task.h"

namespace tensegrity::study {
namespace {

using nlohmann::json;
// The spec as read: keys in file order (grid axes keep theirs).
using SpecJson = nlohmann::ordered_json;

std::uint64_t SplitMix64(std::uint64_t x) {
  x += 0x9E3779B97F4A7C15ull;
  x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ull;
  x = (x ^ (x >> 27)) * 0x94D049BB133111EBull;
  return x ^ (x >> 31);
}

std::string Join(const std::vector<std::string>& names) {
  std::string out;
  for (const std::string& name : names) out += (out.empty() ? "" : ", ") + name;
  return out;
}

std::string Show(const SpecJson& value) { return value.dump(); }

// Messages: "<source>: <item> = <value>; <rule>".
class Checker {
 public:
  explicit Checker(std::string source) : source_(std::move(source)) {}

  [[noreturn]] void Fail(const std::string& item, const SpecJson& value, const std::string& rule) const {
    throw std::invalid_argument(source_ + ": " + item + " = " + Show(value) + "; " + rule);
  }
  [[noreturn]] void Fail(const std::string& message) const {
    throw std::invalid_argument(source_ + ": " + message);
  }

  void Keys(const SpecJson& object, const std::string& item, const std::vector<std::string>& allowed) const {
    for (auto it = object.begin(); it != object.end(); ++it) {
      if (std::find(allowed.begin(), allowed.end(), it.key()) == allowed.end()) {
        Fail("unknown key '" + Prefix(item) + it.key() + "'; expected one of " + Join(allowed));
      }
    }
  }
  std::string String(const SpecJson& value, const std::string& item) const {
    if (!value.is_string()) Fail(item, value, "must be a string");
    return value.get<std::string>();
  }
  bool Bool(const SpecJson& value, const std::string& item) const {
    if (!value.is_boolean()) Fail(item, value, "must be true or false");
    return value.get<bool>();
  }
  double Number(const SpecJson& value, const std::string& item) const {
    if (!value.is_number()) Fail(item, value, "must be a number");
    const double v = value.get<double>();
    if (!std::isfinite(v)) Fail(item, value, "must be finite");
    return v;
  }
  int Int(const SpecJson& value, const std::string& item, int min, int max) const {
    if (!value.is_number_integer()) Fail(item, value, "must be an integer");
    const std::int64_t v = value.get<std::int64_t>();
    if (v < min || v > max) {
      Fail(item, value, "must be in [" + std::to_string(min) + ", " + std::to_string(max) + "]");
    }
    return static_cast<int>(v);
  }
  std::uint64_t Unsigned(const SpecJson& value, const std::string& item) const {
    if (!value.is_number_unsigned()) Fail(item, value, "must be an integer >= 0");
    return value.get<std::uint64_t>();
  }
  static std::string Prefix(const std::string& item) { return item.empty() ? "" : item + "."; }

 private:
  std::string source_;
};

// Whether `value` is allowed for parameter `name`; the rule text otherwise.
std::string ParameterRule(const std::string& name, double value) {
  if (!std::isfinite(value)) return "must be finite";
  if (name == "stiffness") return value >= 0 ? "" : "must be finite and >= 0 (N/m)";
  if (name == "rest_length") return value > 0 ? "" : "must be finite and > 0 (m)";
  if (name == "rod_length") return value > 0 ? "" : "must be finite and > 0 (m)";
  if (name == "rod_mass") return value > 0 ? "" : "must be finite and > 0 (kg)";
  if (name == "rod_radius") return value >= 0 ? "" : "must be finite and >= 0 (m)";
  if (name == "force") return value >= 0 ? "" : "must be finite and >= 0 (N)";
  if (name == "seed") {
    return value >= 0 && value <= 9007199254740992.0 && value == std::floor(value)
               ? ""
               : "must be an integer in [0, 2^53]";
  }
  return "unknown parameter";
}

void CheckParameterName(const Checker& check, const std::string& item, const std::string& name) {
  const auto& names = ParameterNames();
  if (std::find(names.begin(), names.end(), name) == names.end()) {
    check.Fail("unknown parameter '" + name + "' in " + item + "; expected one of " + Join(names));
  }
}

std::vector<double> AxisValues(const Checker& check, const std::string& item, const SpecJson& value) {
  std::vector<double> values;
  if (value.is_array()) {
    if (value.empty()) check.Fail(item, value, "must list at least one value");
    for (std::size_t i = 0; i < value.size(); ++i) {
      values.push_back(check.Number(value[i], item + "[" + std::to_string(i) + "]"));
    }
    return values;
  }
  if (!value.is_object()) {
    check.Fail(item, value, "must be an array of numbers or {\"from\", \"to\", \"count\"}");
  }
  check.Keys(value, item, {"from", "to", "count"});
  for (const char* key : {"from", "to", "count"}) {
    if (!value.contains(key)) check.Fail(item, value, std::string("needs '") + key + "'");
  }
  const double from = check.Number(value["from"], item + ".from");
  const double to = check.Number(value["to"], item + ".to");
  const int count = check.Int(value["count"], item + ".count", 1, 100'000'000);
  for (int i = 0; i < count; ++i) {
    // Both ends exact: from + (to − from) · i / (count − 1), the last one set to `to`.
    values.push_back(count == 1 ? from
                     : i == count - 1 ? to
                                      : from + (to - from) * (static_cast<double>(i) / (count - 1)));
  }
  return values;
}

void ParseSolver(const Checker& check, const SpecJson& object, StudySolver* solver) {
  if (!object.is_object()) check.Fail("solver", object, "must be an object");
  check.Keys(object, "solver", {"name", "rod_constraint", "mass_scheme", "back_step", "time_step",
                                "nodal_mass", "mass_safety_factor", "tolerance", "max_iterations"});
  if (object.contains("name")) solver->name = check.String(object["name"], "solver.name");
  const std::vector<std::string> names = EquilibriumSolverNames();
  if (std::find(names.begin(), names.end(), solver->name) == names.end()) {
    check.Fail("solver.name", solver->name, "must be one of " + Join(names));
  }
  if (object.contains("rod_constraint")) {
    solver->rod_constraint = check.String(object["rod_constraint"], "solver.rod_constraint");
  }
  if (object.contains("mass_scheme")) {
    solver->mass_scheme = check.String(object["mass_scheme"], "solver.mass_scheme");
  }
  try {
    RodConstraintFromString(solver->rod_constraint);
  } catch (const std::invalid_argument& e) {
    check.Fail("solver.rod_constraint", solver->rod_constraint, e.what());
  }
  try {
    MassSchemeFromString(solver->mass_scheme);
  } catch (const std::invalid_argument& e) {
    check.Fail("solver.mass_scheme", solver->mass_scheme, e.what());
  }
  if (object.contains("back_step")) solver->back_step = check.Bool(object["back_step"], "solver.back_step");
  if (object.contains("time_step")) {
    solver->time_step = check.Number(object["time_step"], "solver.time_step");
    if (!(solver->time_step > 0)) check.Fail("solver.time_step", object["time_step"], "must be > 0 (s)");
  }
  if (object.contains("nodal_mass")) {
    solver->nodal_mass = check.Number(object["nodal_mass"], "solver.nodal_mass");
    if (!(solver->nodal_mass > 0)) check.Fail("solver.nodal_mass", object["nodal_mass"], "must be > 0");
  }
  if (object.contains("mass_safety_factor")) {
    solver->mass_safety_factor = check.Number(object["mass_safety_factor"], "solver.mass_safety_factor");
    if (!(solver->mass_safety_factor >= 1)) {
      check.Fail("solver.mass_safety_factor", object["mass_safety_factor"], "must be >= 1");
    }
  }
  if (object.contains("tolerance")) {
    solver->tolerance = check.Number(object["tolerance"], "solver.tolerance");
    if (!(*solver->tolerance > 0)) check.Fail("solver.tolerance", object["tolerance"], "must be > 0 (N)");
  }
  if (object.contains("max_iterations")) {
    solver->max_iterations =
        check.Int(object["max_iterations"], "solver.max_iterations", 1, 2'000'000'000);
  }
}

void ParseSearch(const Checker& check, const SpecJson& object, StudySearch* search) {
  if (!object.is_object()) check.Fail("search", object, "must be an object");
  check.Keys(object, "search", {"strategy", "max_evaluations", "generations", "samples",
                                "delta_force", "force_min", "force_max", "check_rod_clearance"});
  if (object.contains("strategy")) search->strategy = check.String(object["strategy"], "search.strategy");
  const std::vector<std::string> names = StrategyNames();
  if (std::find(names.begin(), names.end(), search->strategy) == names.end()) {
    check.Fail("search.strategy", search->strategy, "must be one of " + Join(names));
  }
  if (object.contains("max_evaluations")) {
    search->max_evaluations =
        check.Int(object["max_evaluations"], "search.max_evaluations", 0, 2'000'000'000);
  }
  if (object.contains("generations")) {
    search->generations = check.Int(object["generations"], "search.generations", 1, 1'000'000);
  }
  if (object.contains("samples")) {
    search->samples = check.Int(object["samples"], "search.samples", 1, 1'000'000);
  }
  if (object.contains("delta_force")) {
    search->delta_force = check.Number(object["delta_force"], "search.delta_force");
    if (search->delta_force < 0) check.Fail("search.delta_force", object["delta_force"], "must be >= 0 (N)");
  }
  if (object.contains("force_min")) search->force_min = check.Number(object["force_min"], "search.force_min");
  if (object.contains("force_max")) search->force_max = check.Number(object["force_max"], "search.force_max");
  if (!(search->force_min >= 0 && search->force_max > search->force_min)) {
    check.Fail("search.force_max", search->force_max,
               "must be > search.force_min = " + Show(search->force_min) + " >= 0 (N)");
  }
  if (object.contains("check_rod_clearance")) {
    search->check_rod_clearance = check.Bool(object["check_rod_clearance"], "search.check_rod_clearance");
  }
}

json ParametersJson(const std::vector<GridAxis>& grid) {
  json out = json::array();
  for (const GridAxis& axis : grid) out.push_back({{"parameter", axis.parameter}, {"values", axis.values}});
  return out;
}

}  // namespace

const std::vector<std::string>& ParameterNames() {
  static const std::vector<std::string> names = {"stiffness", "rest_length", "rod_length",
                                                 "rod_mass",  "rod_radius",  "force", "seed"};
  return names;
}

std::uint64_t DeriveTaskSeed(std::uint64_t study_seed, std::int64_t index) {
  return SplitMix64(SplitMix64(study_seed) ^ static_cast<std::uint64_t>(index));
}

json StudySpec::Canonical() const {
  json out;
  out["name"] = name;
  out["seed"] = seed;
  out["model"] = model;
  out["length_scale"] = length_scale;
  out["task"] = task;
  out["solver"] = {{"name", solver.name},
                   {"rod_constraint", solver.rod_constraint},
                   {"mass_scheme", solver.mass_scheme},
                   {"back_step", solver.back_step},
                   {"time_step", solver.time_step},
                   {"nodal_mass", solver.nodal_mass},
                   {"mass_safety_factor", solver.mass_safety_factor},
                   {"tolerance", solver.tolerance ? json(*solver.tolerance) : json(nullptr)},
                   {"max_iterations", solver.max_iterations ? json(*solver.max_iterations) : json(nullptr)}};
  out["search"] = {{"strategy", search.strategy},
                   {"max_evaluations", search.max_evaluations},
                   {"generations", search.generations},
                   {"samples", search.samples},
                   {"delta_force", search.delta_force},
                   {"force_min", search.force_min},
                   {"force_max", search.force_max},
                   {"check_rod_clearance", search.check_rod_clearance}};
  out["forces"] = forces;
  out["grid"] = ParametersJson(grid);
  json mc = {{"samples", monte_carlo_samples}, {"uniform", json::array()}};
  for (const UniformRange& range : monte_carlo) {
    mc["uniform"].push_back({{"parameter", range.parameter}, {"low", range.low}, {"high", range.high}});
  }
  mc["random_forces"] =
      random_forces ? json::array({random_forces->first, random_forces->second}) : json(nullptr);
  out["monte_carlo"] = mc;
  return out;
}

std::string StudySpec::Hash() const {
  std::uint64_t hash = 0xCBF29CE484222325ull;
  for (const unsigned char c : Canonical().dump()) {
    hash ^= c;
    hash *= 0x100000001B3ull;
  }
  char text[17];
  std::snprintf(text, sizeof text, "%016llx", static_cast<unsigned long long>(hash));
  return text;
}

std::int64_t StudySpec::NumTasks() const {
  std::int64_t count = 1;
  for (const GridAxis& axis : grid) count *= static_cast<std::int64_t>(axis.values.size());
  return count * std::max(monte_carlo_samples, 1);
}

StudySpec ParseStudySpec(const std::string& text, const std::string& source,
                         const std::string& base_dir) {
  const Checker check(source);
  SpecJson root;
  try {
    root = SpecJson::parse(text);
  } catch (const json::parse_error& e) {
    check.Fail(std::string("not valid JSON: ") + e.what());
  }
  if (!root.is_object()) check.Fail("the study", root.type_name(), "must be a JSON object");
  check.Keys(root, "", {"name", "seed", "model", "length_scale", "task", "solver", "search",
                        "forces", "grid", "monte_carlo"});
  StudySpec spec;
  if (root.contains("name")) spec.name = check.String(root["name"], "name");
  if (root.contains("seed")) spec.seed = check.Unsigned(root["seed"], "seed");
  if (root.contains("model")) spec.model = check.String(root["model"], "model");
  if (spec.model.empty()) check.Fail("model", spec.model, "must name a model");
  {
    // A file path relative to the spec's folder (built-in names have no extension).
    namespace fs = std::filesystem;
    const std::string ext = fs::path(spec.model).extension().string();
    if (!ext.empty() && !base_dir.empty() && fs::path(spec.model).is_relative()) {
      spec.model = (fs::path(base_dir) / spec.model).lexically_normal().string();
    }
  }
  if (root.contains("length_scale")) {
    spec.length_scale = check.Number(root["length_scale"], "length_scale");
    if (!(spec.length_scale > 0)) check.Fail("length_scale", root["length_scale"], "must be > 0");
  }
  if (root.contains("task")) spec.task = check.String(root["task"], "task");
  const std::vector<std::string> kinds = TaskKindNames();
  if (std::find(kinds.begin(), kinds.end(), spec.task) == kinds.end()) {
    check.Fail("task", spec.task, "must be one of " + Join(kinds));
  }
  if (root.contains("solver")) ParseSolver(check, root["solver"], &spec.solver);
  if (root.contains("search")) {
    if (spec.task != "search") check.Fail("search", root["search"], "only for task \"search\"");
    ParseSearch(check, root["search"], &spec.search);
  }
  if (root.contains("forces")) {
    const SpecJson& forces = root["forces"];
    spec.forces.clear();
    if (forces.is_number()) {
      spec.forces.push_back(check.Number(forces, "forces"));
    } else if (forces.is_array() && !forces.empty()) {
      for (std::size_t i = 0; i < forces.size(); ++i) {
        spec.forces.push_back(check.Number(forces[i], "forces[" + std::to_string(i) + "]"));
      }
    } else {
      check.Fail("forces", forces, "must be a number or a non-empty array of numbers (N)");
    }
    for (std::size_t i = 0; i < spec.forces.size(); ++i) {
      if (spec.forces[i] < 0) {
        check.Fail("forces[" + std::to_string(i) + "]", spec.forces[i], "must be >= 0 (N)");
      }
    }
  }

  if (root.contains("grid")) {
    const SpecJson& grid = root["grid"];
    if (!grid.is_object()) check.Fail("grid", grid, "must be an object {parameter: values}");
    for (auto it = grid.begin(); it != grid.end(); ++it) {
      CheckParameterName(check, "grid", it.key());
      const std::string item = "grid." + it.key();
      GridAxis axis{.parameter = it.key(), .values = AxisValues(check, item, it.value())};
      for (std::size_t i = 0; i < axis.values.size(); ++i) {
        const std::string rule = ParameterRule(axis.parameter, axis.values[i]);
        if (!rule.empty()) check.Fail(item + "[" + std::to_string(i) + "]", axis.values[i], rule);
      }
      spec.grid.push_back(std::move(axis));
    }
  }
  if (root.contains("monte_carlo")) {
    const SpecJson& mc = root["monte_carlo"];
    if (!mc.is_object()) check.Fail("monte_carlo", mc, "must be an object");
    check.Keys(mc, "monte_carlo", {"samples", "uniform", "random_forces"});
    if (!mc.contains("samples")) check.Fail("monte_carlo", mc, "needs 'samples' (>= 1)");
    spec.monte_carlo_samples = check.Int(mc["samples"], "monte_carlo.samples", 1, 100'000'000);
    if (mc.contains("uniform")) {
      const SpecJson& uniform = mc["uniform"];
      if (!uniform.is_object()) check.Fail("monte_carlo.uniform", uniform, "must be an object {parameter: [low, high]}");
      for (auto it = uniform.begin(); it != uniform.end(); ++it) {
        const std::string item = "monte_carlo.uniform." + it.key();
        CheckParameterName(check, "monte_carlo.uniform", it.key());
        if (it.key() == "seed") check.Fail(item, it.value(), "seeds are derived per task; vary them in the grid");
        for (const GridAxis& axis : spec.grid) {
          if (axis.parameter == it.key()) check.Fail(item, it.value(), "is already a grid axis");
        }
        const SpecJson& range = it.value();
        if (!range.is_array() || range.size() != 2) check.Fail(item, range, "must be [low, high]");
        UniformRange r{.parameter = it.key(), .low = check.Number(range[0], item + "[0]"),
                       .high = check.Number(range[1], item + "[1]")};
        if (!(r.low <= r.high)) check.Fail(item, range, "must have low <= high");
        for (const double v : {r.low, r.high}) {
          const std::string rule = ParameterRule(r.parameter, v);
          if (!rule.empty()) check.Fail(item, range, rule);
        }
        spec.monte_carlo.push_back(r);
      }
    }
    if (mc.contains("random_forces")) {
      const SpecJson& range = mc["random_forces"];
      const std::string item = "monte_carlo.random_forces";
      if (spec.task != "solve") check.Fail(item, range, "only for task \"solve\" (a search draws its own)");
      if (!range.is_array() || range.size() != 2) check.Fail(item, range, "must be [low, high] (N)");
      const double low = check.Number(range[0], item + "[0]");
      const double high = check.Number(range[1], item + "[1]");
      if (!(low >= 0 && low <= high)) check.Fail(item, range, "must have 0 <= low <= high (N)");
      for (const GridAxis& axis : spec.grid) {
        if (axis.parameter == "force") check.Fail(item, range, "conflicts with the grid axis 'force'");
      }
      spec.random_forces = std::make_pair(low, high);
    }
  }
  // Counting without overflow.
  double count = std::max(spec.monte_carlo_samples, 1);
  for (const GridAxis& axis : spec.grid) count *= static_cast<double>(axis.values.size());
  if (count > static_cast<double>(kMaxTasks)) {
    check.Fail("the number of tasks", count, "must be <= " + std::to_string(kMaxTasks));
  }
  return spec;
}

StudySpec LoadStudySpec(const std::string& path) {
  std::string text;
  try {
    text = ReadFile(path);
  } catch (const std::runtime_error& e) {
    throw std::invalid_argument(std::string("study spec: ") + e.what());
  }
  const std::string base = std::filesystem::path(path).parent_path().string();
  return ParseStudySpec(text, path, base);
}

TaskSpec ExpandTask(const StudySpec& spec, std::int64_t index, int num_cables) {
  if (index < 0 || index >= spec.NumTasks()) {
    throw std::out_of_range("task " + std::to_string(index) + " outside [0, " +
                            std::to_string(spec.NumTasks()) + ")");
  }
  TaskSpec task;
  task.index = index;
  task.seed = DeriveTaskSeed(spec.seed, index);
  const int samples = std::max(spec.monte_carlo_samples, 1);
  std::int64_t point = index / samples;
  for (auto axis = spec.grid.rbegin(); axis != spec.grid.rend(); ++axis) {
    const std::int64_t n = static_cast<std::int64_t>(axis->values.size());
    task.parameters[axis->parameter] = axis->values[point % n];
    point /= n;
  }
  if (task.parameters.count("seed")) task.seed = static_cast<std::uint64_t>(task.parameters["seed"]);
  if (spec.monte_carlo_samples > 0) {
    // The draws' own stream: the derived seed of this index, mixed once more.
    std::uint64_t state = DeriveTaskSeed(spec.seed, index) ^ 0xD1B54A32D192ED03ull;
    auto draw = [&state]() {
      state = SplitMix64(state);
      return UnitUniform(state);
    };
    for (const UniformRange& range : spec.monte_carlo) {
      task.parameters[range.parameter] = range.low + (range.high - range.low) * draw();
    }
    if (spec.random_forces) {
      task.forces.resize(num_cables);
      const auto [low, high] = *spec.random_forces;
      for (int c = 0; c < num_cables; ++c) task.forces[c] = low + (high - low) * draw();
    }
  }
  return task;
}

}  // namespace tensegrity::study
