#include "cli/locomotion_commands.h"
#include "cli/commands.h"

#include <cmath>
#include <iostream>
#include <sstream>
#include <stdexcept>
#include <vector>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "formfind/atomic_file.h"
#include "formfind/model_spec.h"
#include "locomotion/face_graph.h"
#include "locomotion/json.h"
#include "locomotion/planner.h"
#include "locomotion/step_library.h"
#include "locomotion/symmetry.h"
#include "optim/equilibrium_solvers.h"

namespace tensegrity::cli {

using nlohmann::json;
namespace loco = tensegrity::locomotion;

struct LocomotionCommands {
  CLI::App* library_cmd = nullptr;
  CLI::App* plan_cmd = nullptr;
  // Shared by both.
  std::string model = "six-strut";
  std::string solver = "newton";
#ifdef TENSEGRITY_WITH_NLOPT
  std::string strategies = "evolution,cmaes,nlopt:LN_COBYLA";
#else
  std::string strategies = "evolution,cmaes";
#endif
  int max_evaluations = 2000;
  int generations = 20;
  int samples = 100;
  std::uint64_t seed = 1;
  int threads = 1;
  std::string out;
  // plan only.
  std::string library;
  std::string goal;
  std::optional<double> direction_deg;
  std::optional<double> distance;
  int start_face = -1;
  double heading_deg = 0.0;
  std::optional<double> tolerance;
  int max_expansions = 200000;
};

namespace {

void AddShared(CLI::App* cmd, LocomotionCommands* c) {
  cmd->add_option("--model", c->model, "six-strut, prism:N, an NTRT .yaml or a .json model")
      ->capture_default_str();
  cmd->add_option("--solver", c->solver, "equilibrium solver (dr, newton, ceres)")
      ->capture_default_str();
  cmd->add_option("--strategies", c->strategies,
                  "comma-separated search strategies tried on every transition class")
      ->capture_default_str();
  cmd->add_option("--max-evaluations", c->max_evaluations,
                  "equilibrium solves per strategy per transition class")
      ->capture_default_str();
  cmd->add_option("--generations", c->generations, "evolution: generations")->capture_default_str();
  cmd->add_option("--samples", c->samples, "evolution: samples per generation")->capture_default_str();
  cmd->add_option("--seed", c->seed, "every strategy's seed")
      ->check(SeedValidator())
      ->capture_default_str();
  cmd->add_option("--threads", c->threads, "worker threads (results do not depend on it)")
      ->capture_default_str();
  cmd->add_option("--out", c->out, "output JSON file (written atomically)")->required();
}

using Setup = LocomotionSetup;

Setup MakeSetup(const LocomotionCommands& c) { return MakeLocomotionSetup(c.model, c.solver); }

loco::StepLibraryOptions LibraryOptions(const LocomotionCommands& c) {
  loco::StepLibraryOptions options;
  options.strategies.clear();
  std::stringstream list(c.strategies);
  for (std::string name; std::getline(list, name, ',');) {
    if (!name.empty()) options.strategies.push_back(name);
  }
  options.max_evaluations = c.max_evaluations;
  options.config.evolution.generations = c.generations;
  options.config.evolution.samples = c.samples;
  options.seed = c.seed;
  options.threads = c.threads;
  return options;
}

loco::StepLibrary BuildLibrary(const LocomotionCommands& c, const Setup& s) {
  return loco::BuildStepLibrary(*s.structure, s.solver, c.solver, c.model, s.graph, s.classes,
                                LibraryOptions(c));
}

json Vec2(const Eigen::Vector2d& v) { return json::array({v.x(), v.y()}); }
json Number(double v) { return std::isfinite(v) ? json(v) : json(nullptr); }

json GraphJson(const Setup& s) {
  json faces = json::array();
  for (std::size_t f = 0; f < s.graph.faces.size(); ++f) {
    const auto& face = s.graph.faces[f];
    json rolls = json::array();
    for (int e = 0; e < 3; ++e) {
      const auto& r = s.graph.rolls[f][e];
      rolls.push_back({{"edge", e}, {"to", r.to}, {"class", loco::ClassOf(s.classes, (int)f, e)},
                       {"com_displacement", Vec2(r.motion.translation)},
                       {"heading_change_rad", r.motion.angle},
                       {"rotation_angle_rad", r.rotation_angle}});
    }
    faces.push_back({{"nodes", face.nodes}, {"closed", face.closed}, {"rolls", rolls}});
  }
  json classes = json::array();
  for (const auto& c : s.classes) {
    classes.push_back({{"face", c.face}, {"edge", c.edge},
                       {"from", c.from_closed ? "closed" : "open"},
                       {"to", c.to_closed ? "closed" : "open"}, {"members", c.members.size()}});
  }
  return {{"faces", faces}, {"symmetry_order", s.group.order()}, {"transition_classes", classes}};
}

int RunStepLibrary(const LocomotionCommands& c, bool quiet, const std::string& command_line) {
  const Setup s = MakeSetup(c);
  const loco::StepLibrary library = BuildLibrary(c, s);
  json doc = loco::ToJson(library);
  doc["command"] = command_line;
  doc["options"] = LibraryOptions(c);  // locomotion/json.h: every field
  doc["face_graph"] = GraphJson(s);
  WriteFileAtomically(c.out, doc.dump(2) + "\n");
  if (!quiet) {
    for (const auto& step : library.steps) {
      std::cerr << "class " << step.transition_class << " (" << (step.from_closed ? "closed" : "open")
                << " -> " << (step.to_closed ? "closed" : "open") << "): ";
      if (step.found) {
        std::cerr << "score " << step.score << " m by " << step.strategy
                  << (step.standing ? "" : " (does NOT stand on its face: lowest node ")
                  << (step.standing ? "" : std::to_string(step.min_node_height) + " m)") << "\n";
      } else {
        std::cerr << "no valid step found\n";
      }
    }
  }
  for (const auto& step : library.steps) {
    if (!step.found) return 3;
  }
  return 0;
}

Eigen::Vector2d ParseGoal(const std::string& text) {
  const auto comma = text.find(',');
  if (comma == std::string::npos) {
    throw std::invalid_argument("--goal = '" + text + "'; must be X,Y in metres");
  }
  Eigen::Vector2d goal;
  for (int k = 0; k < 2; ++k) {
    const std::string part = k == 0 ? text.substr(0, comma) : text.substr(comma + 1);
    try {
      std::size_t used = 0;
      goal(k) = std::stod(part, &used);
      if (used != part.size()) throw std::invalid_argument(part);
    } catch (const std::exception&) {
      throw std::invalid_argument("--goal = '" + text + "': '" + part + "' is not a number");
    }
  }
  return goal;
}

int RunPlan(const LocomotionCommands& c, bool quiet, const std::string& command_line) {
  const Setup s = MakeSetup(c);
  loco::PlanOptions options;
  options.start_face = c.start_face;
  options.start_heading = c.heading_deg * M_PI / 180.0;
  options.max_expansions = c.max_expansions;
  if (c.tolerance) options.tolerance = *c.tolerance;
  if (!c.goal.empty()) {
    if (c.direction_deg || c.distance) {
      throw std::invalid_argument("--goal and --direction/--distance exclude each other");
    }
    options.goal = ParseGoal(c.goal);
  } else if (c.direction_deg && c.distance) {
    options.goal = loco::GoalFromDirection(options.start_position, *c.direction_deg * M_PI / 180.0,
                                           *c.distance);
  } else {
    throw std::invalid_argument("plan: give --goal X,Y or both --direction DEG and --distance M");
  }
  std::string why;
  if (!options.IsValid(s.graph, &why)) throw std::invalid_argument(why);
  loco::StepLibrary library;
  std::string library_source;
  if (!c.library.empty()) {
    json document;
    try {
      document = json::parse(ReadFile(c.library));
    } catch (const json::exception& e) {
      throw std::invalid_argument("--library '" + c.library + "': not JSON: " + e.what());
    }
    library = loco::StepLibraryFromJson(document,
                                        s.structure->num_cables(),
                                        static_cast<int>(s.classes.size()));
    library_source = c.library;
  } else {
    if (!quiet) std::cerr << "plan: no --library; building one (" << c.strategies << ")\n";
    library = BuildLibrary(c, s);
    library_source = "built by this run";
  }
  const loco::Plan plan = loco::PlanSteps(s.graph, options);
  json steps = json::array();
  json com_path = json::array({Vec2(plan.start.pose.translation)});
  for (std::size_t k = 0; k < plan.steps.size(); ++k) {
    const auto& step = plan.steps[k];
    const int cls = loco::ClassOf(s.classes, step.face, step.edge);
    json forces = nullptr;
    if (cls >= 0 && library.steps[cls].found) {
      const Eigen::VectorXd f = loco::StepForces(library, s.group, s.classes, step.face, step.edge);
      forces = std::vector<double>(f.data(), f.data() + f.size());
    }
    const auto& face = s.graph.faces[step.face];
    steps.push_back(
        {{"index", k + 1}, {"face", step.face}, {"face_nodes", face.nodes},
         {"from", step.from_closed ? "closed" : "open"}, {"edge", step.edge},
         {"edge_nodes", {face.nodes[step.edge], face.nodes[(step.edge + 1) % 3]}},
         {"landing_face", step.landing_face},
         {"landing_face_nodes", s.graph.faces[step.landing_face].nodes},
         {"to", step.to_closed ? "closed" : "open"},
         {"transition_class", cls},
         {"library_score", cls >= 0 ? Number(library.steps[cls].score) : json(nullptr)},
         {"com_before", Vec2(step.before.pose.translation)},
         {"com_after", Vec2(step.after.pose.translation)},
         {"heading_before_rad", step.before.pose.angle},
         {"heading_after_rad", step.after.pose.angle},
         {"footprint", {Vec2(step.footprint[0]), Vec2(step.footprint[1]), Vec2(step.footprint[2])}},
         {"forces", forces}});
    com_path.push_back(Vec2(step.after.pose.translation));
  }
  json doc = {
      {"command", command_line},
      {"model", c.model},
      {"solver", c.solver},
      {"library", library_source},
      {"plan_options", options},  // locomotion/json.h: every field
      {"termination", loco::ToString(plan.termination)},
      {"start", {{"face", plan.start.face}, {"face_nodes", s.graph.faces[plan.start.face].nodes},
                 {"com", Vec2(plan.start.pose.translation)},
                 {"heading_rad", plan.start.pose.angle},
                 {"footprint", {Vec2(plan.start_footprint[0]), Vec2(plan.start_footprint[1]),
                                Vec2(plan.start_footprint[2])}}}},
      {"goal", Vec2(plan.goal)},
      {"tolerance", plan.tolerance},
      {"longest_roll", plan.longest_roll},
      {"expansions", plan.expansions},
      {"final_error", Number(plan.final_error)},
      {"num_steps", plan.steps.size()},
      {"steps", steps},
      {"com_path", com_path},
      {"step_start_state",
       "each step's forces are the library step mapped onto its (face, edge); its ramp starts "
       "from the previous step's forces and end state (the first from zero actuation)"}};
  WriteFileAtomically(c.out, doc.dump(2) + "\n");
  if (!quiet) {
    std::cerr << "plan: " << loco::ToString(plan.termination) << ", " << plan.steps.size()
              << " steps, final error " << plan.final_error << " m (tolerance " << plan.tolerance
              << " m), " << plan.expansions << " expansions\n";
  }
  return plan.termination == loco::PlanTermination::kReached ? 0 : 3;
}

}  // namespace

LocomotionSetup MakeLocomotionSetup(const std::string& model, const std::string& solver) {
  LocomotionSetup s;
  s.structure = std::make_shared<const Structure>(LoadModel(model));
  s.solver = MakeEquilibriumSolver(solver);
  s.graph = loco::BuildFaceGraph(*s.structure, loco::ZeroActuationShape(*s.structure, *s.solver));
  s.group = loco::ComputeSymmetryGroup(*s.structure, s.graph);
  s.classes = loco::TransitionClasses(s.graph, s.group);
  return s;
}

std::shared_ptr<LocomotionCommands> AddLocomotionCommands(CLI::App* app) {
  auto c = std::make_shared<LocomotionCommands>();
  c->library_cmd = app->add_subcommand(
      "step-library",
      "the best step for each transition class (orbit of (face, edge) under the symmetry group)");
  AddShared(c->library_cmd, c.get());
  c->plan_cmd = app->add_subcommand(
      "plan", "the shortest sequence of steps (rigid rolls) to a goal on flat ground (A*)");
  AddShared(c->plan_cmd, c.get());
  c->plan_cmd->add_option("--library", c->library, "a step library JSON (default: build one)");
  c->plan_cmd->add_option("--goal", c->goal, "goal X,Y of the CoM on the ground, m");
  c->plan_cmd->add_option("--direction", c->direction_deg, "goal direction, degrees from x");
  c->plan_cmd->add_option("--distance", c->distance, "goal distance along --direction, m");
  c->plan_cmd->add_option("--start-face", c->start_face, "hull face stood on (-1: first closed)")
      ->capture_default_str();
  c->plan_cmd->add_option("--heading", c->heading_deg, "start heading, degrees")
      ->capture_default_str();
  c->plan_cmd->add_option("--tolerance", c->tolerance, "stop this close to the goal, m "
                                                       "(default: half the longest step)");
  c->plan_cmd->add_option("--max-expansions", c->max_expansions, "A* expansions before giving up")
      ->capture_default_str();
  return c;
}

std::optional<int> RunLocomotionCommands(const LocomotionCommands& c, bool quiet,
                                         const std::string& command_line) {
  if (*c.library_cmd) return RunStepLibrary(c, quiet, command_line);
  if (*c.plan_cmd) return RunPlan(c, quiet, command_line);
  return std::nullopt;
}

}  // namespace tensegrity::cli
