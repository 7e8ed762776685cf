#include "cli/simulate_commands.h"

#include <cmath>
#include <iostream>
#include <limits>
#include <memory>
#include <sstream>
#include <stdexcept>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "cli/json_output.h"
#include "cli/locomotion_commands.h"
#include "formfind/atomic_file.h"
#include "formfind/dynamic_relaxation.h"
#include "formfind/evaluation.h"
#include "formfind/internal/format.h"
#include "formfind/internal/json_fields.h"
#include "formfind/json.h"
#include "formfind/model_json.h"
#include "formfind/robot_presets.h"
#include "formfind/statics.h"
#ifdef TENSEGRITY_WITH_MUJOCO
#include "locomotion/planner.h"
#include "locomotion/step_library.h"
#include "simulate/json.h"
#include "simulate/mjcf_export.h"
#include "simulate/plan_simulation.h"
#include "simulate/step_simulation.h"
#include "simulate/step_verification.h"
#endif

namespace tensegrity::cli {
namespace {

using internal::JsonNumber;
using internal::JsonPoints;
using internal::JsonVector;
using nlohmann::json;

Eigen::VectorXd ForcesArg(const std::string& value, const Structure& structure) {
  if (value == "zero") return Eigen::VectorXd::Zero(structure.num_cables());
  return LoadForcesJson(value, structure.num_cables());
}

// A simulated step is under gravity: the model's (--gravity, --robot), else Earth's.
[[maybe_unused]] double GravityOf(const Structure& structure) {
  const MassModel& m = structure.mass_model();
  return m.has_gravity() ? m.gravity.norm() : 9.81;
}

[[noreturn]] void NeedsMujoco(const std::string& what) {
  throw std::runtime_error(what +
                           " needs MuJoCo: apt-get install libmujoco-dev, then configure with "
                           "-DTENSEGRITY_WITH_MUJOCO=ON");
}


#ifdef TENSEGRITY_WITH_MUJOCO
// The physics options of a simulated step from the command line and the model.
StepSimulationOptions StepOptionsOf(const SimulateArgs& args, const Structure& structure) {
  StepSimulationOptions options;
  options.ramp_time = args.ramp_time;
  options.time_limit = args.time_limit;
  options.time_step = args.time_step;
  options.ground_friction = structure.mass_model().ground_friction;
  options.gravity = GravityOf(structure);
  options.node_masses = SimulationPointMasses(structure);
  options.sample_interval = args.sample_interval;
  return options;
}

json Point2(const Eigen::Vector2d& p) {
  return p.allFinite() ? json::array({p.x(), p.y()}) : json(nullptr);
}

// The plan file (an object with start, goal and steps) as the plan simulation's input. Throws std::invalid_argument naming the field.
PlanSimulationInput PlanInputFromJson(const json& plan, const std::string& path,
                                      const Structure& structure) {
  auto fail = [&](const std::string& what) -> PlanSimulationInput {
    throw std::invalid_argument("--plan " + path + ": " + what);
  };
  auto point = [&](const json& v, const std::string& name) {
    if (!v.is_array() || v.size() != 2 || !v[0].is_number() || !v[1].is_number()) {
      fail(name + " must be [x, y] in metres");
    }
    return Eigen::Vector2d(v[0].get<double>(), v[1].get<double>());
  };
  auto triangle = [&](const json& v, const std::string& name) {
    if (!v.is_array() || v.size() != 3) fail(name + " must be three node indices");
    std::array<int, 3> t{};
    for (int k = 0; k < 3; ++k) {
      if (!v[k].is_number_integer()) fail(name + " must be three node indices");
      t[k] = v[k].get<int>();
    }
    return t;
  };
  if (plan.value("termination", std::string()) != "reached") {
    fail("termination = '" + plan.value("termination", std::string()) +
         "'; only a plan that reached its goal can be simulated");
  }
  PlanSimulationInput input;
  const json& start = plan["start"];
  if (!start.is_object() || !start.contains("face_nodes") || !start.contains("footprint") ||
      !start["footprint"].is_array() || start["footprint"].size() != 3) {
    fail("start must have face_nodes and a footprint of three points");
  }
  input.start_nodes = triangle(start["face_nodes"], "start.face_nodes");
  for (int k = 0; k < 3; ++k) {
    input.start_footprint[k] = point(start["footprint"][k], "start.footprint[" + std::to_string(k) + "]");
  }
  input.goal = point(plan["goal"], "goal");
  for (std::size_t k = 0; k < plan["steps"].size(); ++k) {
    const json& s = plan["steps"][k];
    const std::string name = "steps[" + std::to_string(k) + "]";
    PlannedStepInput step;
    if (!s.is_object() || !s.contains("forces") || !s["forces"].is_array()) {
      fail(name + ".forces must be an array of " + std::to_string(structure.num_cables()) +
           " forces (null: the library had no step for its class)");
    }
    for (const json& f : s["forces"]) {
      if (!f.is_number()) fail(name + ".forces must hold numbers");
    }
    const std::vector<double> forces = s["forces"].get<std::vector<double>>();
    step.forces = Eigen::Map<const Eigen::VectorXd>(forces.data(),
                                                    static_cast<Eigen::Index>(forces.size()));
    if (!s.contains("face_nodes") || !s.contains("landing_face_nodes") ||
        !s.contains("edge_nodes") || !s.contains("com_after") ||
        !s.contains("heading_after_rad") || !s["heading_after_rad"].is_number()) {
      fail(name + " needs face_nodes, edge_nodes, landing_face_nodes, com_after and "
           "heading_after_rad");
    }
    step.support_nodes = triangle(s["face_nodes"], name + ".face_nodes");
    step.landing_nodes = triangle(s["landing_face_nodes"], name + ".landing_face_nodes");
    if (!s["edge_nodes"].is_array() || s["edge_nodes"].size() != 2 ||
        !s["edge_nodes"][0].is_number_integer() || !s["edge_nodes"][1].is_number_integer()) {
      fail(name + ".edge_nodes must be two node indices");
    }
    step.tipping_edge = {s["edge_nodes"][0].get<int>(), s["edge_nodes"][1].get<int>()};
    step.center_of_mass = point(s["com_after"], name + ".com_after");
    step.heading = s["heading_after_rad"].get<double>();
    input.steps.push_back(step);
  }
  std::string why;
  if (!input.IsValid(structure, &why)) fail(why);
  for (std::size_t k = 0; k < input.steps.size(); ++k) {
    try {
      ValidateActuation(structure, input.steps[k].forces);
    } catch (const std::invalid_argument& e) {
      fail("steps[" + std::to_string(k) + "].forces: " + e.what());
    }
  }
  return input;
}

int RunSimulatePlan(const SimulateArgs& args, bool quiet, const std::string& command_line) {
  if (args.forces != "zero" || args.from != "zero" || args.support_face || args.predicted_face) {
    throw std::invalid_argument(
        "--plan excludes --forces, --from, --support-face and --predicted-face (the plan gives "
        "them)");
  }
  json plan;
  try {
    plan = json::parse(ReadFile(args.plan));
  } catch (const json::parse_error& e) {
    throw std::invalid_argument("--plan " + args.plan + ": not JSON (" + e.what() + ")");
  }
  if (!plan.is_object() || !plan.contains("steps") || !plan["steps"].is_array() ||
      !plan.contains("start") || !plan.contains("goal")) {
    throw std::invalid_argument(
        "--plan " + args.plan +
        ": not a plan (needs 'start', 'goal' and 'steps'; written by tensegrity plan)");
  }
  const std::string plan_model = plan.value("model", std::string());
  if (plan_model != args.model.spec) {
    throw std::invalid_argument("--plan " + args.plan + ": planned for model '" + plan_model +
                                "'; --model is '" + args.model.spec + "' (must be the same)");
  }
  const double max_penetration = MaxPenetrationArg(args.max_penetration);
  const std::shared_ptr<const Structure> structure = LoadModelArgs(args.model);
  const PlanSimulationInput input = PlanInputFromJson(plan, args.plan, *structure);
  // The masses simulated: as for --verify dynamics (a weightless six-strut without masses is the
  // paper's robot), said before the simulation.
  std::string mass_note;
  const std::shared_ptr<const Structure> simulated =
      VerificationMasses(args.model, structure, &mass_note);
  if (!quiet && !mass_note.empty()) std::cerr << "simulate --plan: " << mass_note << "\n";
  PlanSimulationOptions options;
  options.max_penetration = max_penetration;
  options.step = StepOptionsOf(args, *simulated);
  options.relax_time = args.relax_time;
  options.hold_at_tipping = !args.no_hold;
  std::optional<LocomotionSetup> setup;
  locomotion::StepLibrary library;
  int replans = 0;
  if (args.replan) {
    const std::string library_file = plan.value("library", std::string());
    if (library_file.empty() || library_file == "built by this run") {
      throw std::invalid_argument("--replan needs the plan's step library as a file; plan with "
                                  "--library FILE (this plan's library: '" + library_file + "')");
    }
    setup = MakeLocomotionSetup(args.model.spec, plan.value("solver", std::string("newton")));
    library = locomotion::StepLibraryFromJson(json::parse(ReadFile(library_file)),
                                              setup->structure->num_cables(),
                                              static_cast<int>(setup->classes.size()));
    const int max_replans = 3 * static_cast<int>(input.steps.size()) + 3;
    const double tolerance = plan.value("tolerance", std::nan(""));
    options.replan = [&, max_replans, tolerance](const std::array<int, 3>& face,
                                                 const Eigen::Vector2d& center_of_mass,
                                                 double heading,
                                                 std::vector<PlannedStepInput>* steps) {
      if (++replans > max_replans) return false;
      const locomotion::Plan next =
          locomotion::PlanSteps(setup->graph, {.start_face = setup->graph.FindFace(face),
                                               .start_position = center_of_mass,
                                               .start_heading = heading,
                                               .goal = input.goal,
                                               .tolerance = tolerance});
      if (next.termination != locomotion::PlanTermination::kReached) return false;
      *steps = PlanSimulationInputOf(setup->graph, setup->group, setup->classes, library, next).steps;
      return true;
    };
  }
  const PlanSimulationResult r = SimulatePlan(*simulated, input, options);
  const double step_length = plan.value("longest_roll", std::nan(""));
  json steps = json::array();
  for (std::size_t k = 0; k < r.steps.size(); ++k) {
    const SimulatedStep& s = r.steps[k];
    const PlannedStepInput& p = r.plan[k];
    steps.push_back({{"index", k + 1},
                     {"termination", ToString(s.termination)},
                     {"planned_edge_nodes", p.tipping_edge},
                     {"tipping_edge", s.tipping_edge[0] >= 0 ? json(s.tipping_edge) : json(nullptr)},
                     {"tipped_over_planned_edge", s.tipped_over_planned_edge},
                     {"planned_landing_face_nodes", p.landing_nodes},
                     {"rest_face_nodes", s.rest_face_nodes[0] >= 0 ? json(s.rest_face_nodes) : json(nullptr)},
                     {"contacts", s.contacts},
                     {"landed_as_planned", s.landed_as_planned},
                     {"lift_time_s", JsonNumber(s.lift_time)},
                     {"rest_time_s", JsonNumber(s.rest_time)},
                     {"planned_com", Point2(p.center_of_mass)},
                     {"simulated_com", Point2(s.center_of_mass)},
                     {"com_error_m", JsonNumber(s.position_error)},
                     {"planned_heading_rad", p.heading},
                     {"simulated_heading_rad", JsonNumber(s.heading)},
                     {"heading_error_rad", JsonNumber(s.heading_error)},
                     {"max_rod_penetration_m", s.max_rod_penetration},
                     {"max_ground_penetration_m", s.max_ground_penetration},
                     {"contacts_hold", s.contacts_hold}});
  }
  json path = json::array();
  for (std::size_t k = 0; k < r.sample_times.size(); ++k) {
    path.push_back({{"t", r.sample_times[k]}, {"step", r.sample_step[k] + 1},
                    {"com", Point2(r.center_of_mass_path[k])}});
  }
  const double fraction =
      r.planned_steps > 0 ? static_cast<double>(r.landed_as_planned) / r.planned_steps : 1.0;
  json document = {{"version", TENSEGRITY_VERSION}, {"command", command_line}};
  document["model"] = ModelRecordJson(*structure, args.model.spec);
  document["mass_note"] = mass_note;
  document["plan_file"] = args.plan;
  document["plan"] = plan;
  document["options"] = options.step;  // simulate/json.h
  document["options"]["hold_at_tipping"] = options.hold_at_tipping;
  document["options"]["relax_time_s"] = options.relax_time;
  document["options"]["replan"] = args.replan;
  document["plan_simulation"] = {
      {"termination", ToString(r.termination)},
      {"message", r.message},
      {"planned_steps", r.planned_steps},
      {"simulated_steps", r.steps.size()},
      {"landed_as_planned", r.landed_as_planned},
      {"landed_fraction", fraction},
      {"alignment_residual_m", JsonNumber(r.alignment_residual)},
      {"goal", Point2(input.goal)},
      {"final_com", Point2(r.final_center_of_mass)},
      {"final_error_m", JsonNumber(r.final_error)},
      {"step_length_m", JsonNumber(step_length)},
      {"within_one_step", r.final_error <= step_length},
      // The contact limit (--max-penetration, else the thinnest rod's radius) and the deepest
      // contacts over the steps.
      {"max_penetration_m", JsonNumber(r.max_penetration)},
      {"max_rod_penetration_m", r.max_rod_penetration},
      {"max_ground_penetration_m", r.max_ground_penetration},
      {"contacts_hold", r.contacts_hold},
      {"steps_beyond_penetration", r.steps_beyond_penetration},
      {"simulated_time_s", r.simulated_time},
      {"total_mass_kg", simulated->total_mass()},
      {"wall_time_s", JsonNumber(r.wall_time_s)},
      {"steps", steps},
      {"com_path", path}};
  WriteFileAtomically(args.out, DumpJson(document));
  if (!quiet) std::cerr << "simulate --plan: " << r.BriefReport() << "; wrote " << args.out << "\n";
  // Every step landed as planned, on contacts the simulation is trusted with.
  const bool all = r.termination == PlanSimulationTermination::kCompleted &&
                   r.landed_as_planned == r.planned_steps && r.contacts_hold;
  return all ? 0 : 3;
}
#endif

}  // namespace

void AddSimulateCommands(CLI::App* app, SimulateCommands* commands,
                         void (*add_model_options)(CLI::App*, ModelArgs*)) {
  SimulateArgs& s = commands->simulate_args;
  CLI::App* sim = app->add_subcommand(
      "simulate",
      "simulate a step with MuJoCo: at rest on its face under gravity, actuation ramped, held "
      "until at rest; writes tipped/edge/rest face/CoM path as JSON");
  add_model_options(sim, &s.model);
  sim->add_option("--forces", s.forces, "the step's actuation: 'zero' or a forces/result JSON file")
      ->capture_default_str();
  sim->add_option("--from", s.from, "the starting actuation: 'zero' or a forces/result JSON file")
      ->capture_default_str();
  sim->add_option("--support-face", s.support_face,
                  "closed face it stands on (default: the face of the step's weightless score)");
  sim->add_option("--predicted-face", s.predicted_face,
                  "predicted landing face 'a,b,c' (node indices), compared with the rest face");
  sim->add_option("--ramp-time", s.ramp_time, "linear ramp of the actuation, s")->capture_default_str();
  sim->add_option("--time-limit", s.time_limit, "simulated time after the ramp starts, s")
      ->capture_default_str();
  sim->add_option("--time-step", s.time_step, "MuJoCo time step, s")->capture_default_str();
  sim->add_option("--sample-interval", s.sample_interval, "s between recorded samples")
      ->capture_default_str();
  sim->add_option("--plan", s.plan,
                  "a plan JSON (tensegrity plan): simulate its steps one after another, each "
                  "ramp from where the last ended; per step whether it landed as planned");
  sim->add_option("--relax-time", s.relax_time,
                  "--plan: after each lift-off the actuation goes back to the rest actuation in "
                  "this time, s (< 0: never)")
      ->capture_default_str();
  sim->add_flag("--replan", s.replan,
                "--plan: replan from the simulated face, CoM and heading after every step "
                "(closed loop; needs the plan's --library file)");
  sim->add_option("--max-penetration", s.max_penetration,
                  "--plan: the deepest MuJoCo contact (rod into ground or rod), m, a step's path "
                  "is trusted with; deeper fails the step's contacts_hold (default: the "
                  "thinnest rod's radius)");
  sim->add_flag("--no-hold", s.no_hold,
                "--plan: ramp on to each step's forces instead of holding them at the tipping point");
  sim->add_option("--out", s.out, "result JSON file (written atomically)")->required();
  commands->simulate = sim;

  ExportArgs& e = commands->export_args;
  CLI::App* exp = app->add_subcommand(
      "export", "write the robot for another program: --format mjcf (MuJoCo XML, cables as tendons)");
  add_model_options(exp, &e.model);
  exp->add_option("--format", e.format, "mjcf")->capture_default_str();
  exp->add_option("--forces", e.forces, "actuation: 'zero' or a forces/result JSON file")
      ->capture_default_str();
  exp->add_option("--support-face", e.support_face, "closed face it stands on")->capture_default_str();
  exp->add_option("--time-step", e.time_step, "MuJoCo time step, s")->capture_default_str();
  exp->add_option("--out", e.out, "output file")->required();
  commands->export_model = exp;
}

int RunSimulate([[maybe_unused]] const SimulateArgs& args, [[maybe_unused]] bool quiet,
                [[maybe_unused]] const std::string& command_line) {
#ifndef TENSEGRITY_WITH_MUJOCO
  NeedsMujoco("simulate");
#else
  if (!args.plan.empty()) return RunSimulatePlan(args, quiet, command_line);
  // The plan's settings mean nothing for one step: refused rather than ignored.
  const SimulateArgs defaults;
  if (args.replan || args.no_hold || args.max_penetration ||
      !(args.relax_time == defaults.relax_time)) {  // NaN included
    const std::string which =
        args.replan    ? "--replan"
        : args.no_hold ? "--no-hold"
        : args.max_penetration
            ? "--max-penetration " + internal::FormatNumber(*args.max_penetration, 6) + " m"
            : "--relax-time " + internal::FormatNumber(args.relax_time, 6);
    throw std::invalid_argument(which + ": applies only with --plan (a plan's steps); "
                                "without --plan simulate runs one step");
  }
  const std::shared_ptr<const Structure> structure = LoadModelArgs(args.model);
  const Eigen::VectorXd step = ForcesArg(args.forces, *structure);
  const Eigen::VectorXd start = ForcesArg(args.from, *structure);
  // The masses simulated: as for --verify dynamics (a weightless six-strut without masses is the
  // paper's robot), said before the simulation; the weightless prediction is the model's.
  std::string mass_note;
  const std::shared_ptr<const Structure> simulated =
      VerificationMasses(args.model, structure, &mass_note);
  if (!quiet && !mass_note.empty()) std::cerr << "simulate: " << mass_note << "\n";
  StepSimulationOptions options = StepOptionsOf(args, *simulated);
  if (args.predicted_face) {
    std::array<int, 3> nodes{};
    std::stringstream stream(*args.predicted_face);
    std::string item;
    int k = 0;
    bool numbers = true;  // std::stoi alone would throw "stoi" for "a" and read "1.5" as 1
    while (std::getline(stream, item, ',')) {
      numbers = numbers && !item.empty() && item.size() <= 9 &&
                item.find_first_not_of("0123456789") == std::string::npos;
      if (k < 3) nodes[k] = numbers ? std::stoi(item) : -1;
      ++k;
    }
    if (!numbers || k != 3) {
      throw std::invalid_argument("--predicted-face '" + *args.predicted_face +
                                  "': must be three node indices a,b,c");
    }
    options.predicted_face = nodes;
  }
  // The step's weightless score: its face is the default support face, its edge the prediction.
  const DynamicRelaxation dr({.time_step = 0.02});
  const EquilibriumResult equilibrium = dr.Solve(*structure, step);
  std::optional<Evaluation> evaluation;
  if (equilibrium.converged() && !structure->closed_faces().empty()) {
    evaluation = Evaluate(*structure, equilibrium.positions);
  }
  int face = 0;
  if (args.support_face) {
    face = *args.support_face;
  } else if (evaluation) {
    face = evaluation->face;
  }
  const StepSimulationResult result = SimulateStep(*simulated, start, step, face, options);
  json document = {{"version", TENSEGRITY_VERSION}, {"command", command_line}};
  document["model"] = ModelRecordJson(*structure, args.model.spec);
  document["mass_note"] = mass_note;
  document["forces"] = JsonVector(step);
  document["start_forces"] = JsonVector(start);
  document["options"] = options;  // simulate/json.h: every field of StepSimulationOptions
  if (evaluation) {
    const Face& f = structure->closed_faces()[evaluation->face];
    document["weightless_prediction"] = {
        {"score_m", evaluation->score},
        {"face", evaluation->face},
        {"edge", evaluation->edge},
        {"edge_nodes", {f.nodes[evaluation->edge], f.nodes[(evaluation->edge + 1) % 3]}},
        {"tips", evaluation->score < 0}};
  }
  document["simulation"] = StepSimulationRecordJson(*simulated, result);  // simulate/json.h
  document["simulation"]["total_mass_kg"] = simulated->total_mass();
  WriteFileAtomically(args.out, DumpJson(document));
  if (!quiet) std::cerr << "simulate: " << result.BriefReport() << "; wrote " << args.out << "\n";
  return result.termination == StepSimulationTermination::kAtRest ? 0 : 3;
#endif
}

double MaxPenetrationArg(const std::optional<double>& value) {
  if (!value) return std::numeric_limits<double>::quiet_NaN();
  if (!(std::isfinite(*value) && *value > 0)) {
    throw std::invalid_argument("--max-penetration " + internal::FormatNumber(*value, 6) +
                                " m: must be finite and > 0 (the deepest MuJoCo contact the "
                                "simulation is trusted with; default the thinnest rod's radius)");
  }
  return *value;
}

bool HasDynamicsVerification() {
#ifdef TENSEGRITY_WITH_MUJOCO
  return true;
#else
  return false;
#endif
}

namespace {
// The user gave the robot's masses (a preset or any of the mass flags).
bool MassesGiven(const ModelArgs& model) {
  return !model.robot.empty() || model.rod_mass || model.end_cap_mass || model.actuator_mass;
}
}  // namespace

std::shared_ptr<const Structure> VerificationMasses(const ModelArgs& model,
                                                    std::shared_ptr<const Structure> structure,
                                                    std::string* note) {
  note->clear();
  if (structure->mass_model().has_gravity()) return structure;
  const bool masses_given = MassesGiven(model);
  const std::string gravity = internal::FormatNumber(GravityOf(*structure), 4) + " m/s^2";
  const std::string where = " (docs/masses-and-gravity.md)";
  if (masses_given) {
    *note = "the model is weightless: simulated with the masses given (" +
            internal::FormatNumber(structure->total_mass(), 4) + " kg in all) under " + gravity;
    return structure;
  }
  if (model.spec == "six-strut") {
    const RobotPreset robot = GetRobotPreset("six-strut-berkeley");
    Structure physical = ApplyRobotPreset(*structure, robot.name);
    MassModel masses = physical.mass_model();
    masses.gravity = Eigen::Vector3d::Zero();  // weightless as searched: its masses only
    // The preset gives the masses; the ground friction stays the model's (--ground-friction).
    masses.ground_friction = structure->mass_model().ground_friction;
    physical = physical.WithMassModel(masses);
    *note = "the model is weightless and gives no masses: simulated as the paper's robot, " +
            robot.name + "'s estimated masses (rods " + internal::FormatNumber(robot.rod_mass, 4) +
            " kg, end caps " + internal::FormatNumber(robot.end_cap_mass, 4) + " kg, actuators " +
            internal::FormatNumber(robot.actuator_mass, 4) + " kg: " +
            internal::FormatNumber(physical.total_mass(), 4) + " kg in all) under " + gravity +
            ", not the model's " + internal::FormatNumber(structure->rod(0).mass, 4) +
            " kg rods (Table 1's nodal mass, a dynamic-relaxation parameter); --robot, "
            "--rod-mass, --end-cap-mass or --actuator-mass set the masses simulated" + where;
    return std::make_shared<const Structure>(std::move(physical));
  }
  *note = "the model is weightless and gives no masses: simulated with its own (" +
          internal::FormatNumber(structure->total_mass(), 4) + " kg in all) under " + gravity +
          "; a rod without a given mass weighs 1 kg, Table 1's nodal mass: a dynamic-relaxation "
          "parameter, not a robot's, under which a step often folds flat once it lands; "
          "--rod-mass, --end-cap-mass or --actuator-mass give a physical one" + where;
  return structure;
}

std::optional<LandingMasses> LandingCheckMasses(const ModelArgs& model,
                                                std::shared_ptr<const Structure> structure,
                                                std::string* note) {
  note->clear();
  if (structure->mass_model().has_gravity()) return std::nullopt;
  const bool masses_given = MassesGiven(model);
  if (!masses_given && model.spec != "six-strut") {
    *note = "the model is weightless and gives no masses (its rods' " +
            internal::FormatNumber(structure->rod(0).mass, 4) +
            " kg is a dynamic-relaxation parameter, no robot's); --robot, --rod-mass, "
            "--end-cap-mass or --actuator-mass give the masses to land with";
    return std::nullopt;
  }
  std::string unused;
  const std::shared_ptr<const Structure> robot = VerificationMasses(model, structure, &unused);
  const double gravity = GravityOf(*robot);
  const std::string description =
      (masses_given ? std::string("the masses given") : "six-strut-berkeley's estimated masses") +
      " under " + internal::FormatNumber(gravity, 4) + " m/s^2, as --verify dynamics simulates";
  return LandingMassesOf(*robot, gravity, description);
}

json VerifyDynamicsJson([[maybe_unused]] const Structure& structure,
                        [[maybe_unused]] const Eigen::VectorXd& start_forces,
                        [[maybe_unused]] const Eigen::VectorXd& forces,
                        [[maybe_unused]] int support_face,
                        [[maybe_unused]] const Positions& step_positions,
                        [[maybe_unused]] const Positions& start_positions,
                        [[maybe_unused]] const std::string& mass_note,
                        [[maybe_unused]] double max_penetration,
                        [[maybe_unused]] bool* passed, [[maybe_unused]] std::string* brief) {
#ifndef TENSEGRITY_WITH_MUJOCO
  NeedsMujoco("--verify dynamics");
#else
  DynamicsVerificationOptions options;
  options.simulation.gravity = GravityOf(structure);
  options.simulation.ground_friction = structure.mass_model().ground_friction;
  options.simulation.start_positions = start_positions;
  options.step_positions = step_positions;
  options.max_penetration = max_penetration;
  const DynamicsVerification v =
      VerifyStepDynamics(structure, start_forces, forces, support_face, options);
  const DynamicsPrediction& p = v.prediction;
  auto triangle = [](const std::array<int, 3>& t) { return t[0] < 0 ? json(nullptr) : json(t); };
  const StepSimulationResult& s = v.simulation;
  json landing = nullptr;
  if (p.landing) {
    landing = {{"tipping_edge", p.landing->tipping_edge},
               {"landing_nodes", p.landing->landing_nodes},
               {"landing_is_closed_face", p.landing->landing_is_closed_face},
               {"landing_closed_face", p.landing->landing_is_closed_face
                                           ? json(p.landing->landing_closed_face)
                                           : json(nullptr)},
               {"rotation_angle_rad", JsonNumber(p.landing->rotation_angle)}};
  }
  json momentum = nullptr;
  if (p.momentum_landing) {
    json touchdowns = json::array();
    for (const MomentumTouchdown& t : p.momentum_landing->touchdowns) {
      touchdowns.push_back({{"pivot_edge", t.pivot_edge},
                            {"landing_nodes", t.roll.landing_nodes},
                            {"omega_before_rad_per_s", JsonNumber(t.omega_before)},
                            {"kinetic_energy_before_j", JsonNumber(t.kinetic_energy_before)},
                            {"next_edge", t.next_edge},
                            {"omega_after_rad_per_s", JsonNumber(t.omega_after)},
                            {"kinetic_energy_after_j", JsonNumber(t.kinetic_energy_after)},
                            {"barrier_j", JsonNumber(t.barrier)},
                            {"energy_margin_j", JsonNumber(t.energy_margin)},
                            {"rolls_on", t.rolls_on}});
    }
    momentum = {{"rest_nodes", p.momentum_landing->rest_nodes},
                {"faces_passed", p.momentum_landing->faces_passed},
                {"capped", p.momentum_landing->capped},
                {"impact_energy_retention", options.momentum.impact_energy_retention},
                {"touchdowns", touchdowns}};
  }
  const ViabilityReport& viability = p.viability;
  *passed = v.passed;
  *brief = v.BriefReport();
  if (!mass_note.empty()) *brief += "\n  note: " + mass_note;
  return {
      {"passed", v.passed},
      {"mass_note", mass_note},
      {"failures", v.failures},
      {"support_face", v.support_face},
      {"prediction",
       {{"weightless_score_m", JsonNumber(p.weightless_score)},
        {"weightless_tips", p.weightless_tips},
        {"gravity_score_m", JsonNumber(p.gravity_score)},
        {"gravity_tips", p.gravity_computed ? json(p.gravity_tips) : json(nullptr)},
        {"gravity_message", p.gravity_message},
        {"gravity_folds", p.gravity_computed ? json(p.gravity_folds) : json(nullptr)},
        {"from_gravity_shape", p.from_gravity_shape},
        {"tipping_edge", p.edge[0] >= 0 ? json(p.edge) : json(nullptr)},
        {"landing", landing},
        {"rest_nodes", p.rest_nodes},
        {"quasi_static_rest_nodes", triangle(p.quasi_static_rest_nodes)},
        {"momentum_landing", momentum},
        {"momentum_rest_nodes", triangle(p.momentum_rest_nodes)},
        {"viable", viability.viable},
        {"viability_message", viability.message},
        {"viability_com_margin_m", JsonNumber(viability.com_margin)},
        {"viability_height_ratio", JsonNumber(viability.height_ratio)}}},
      {"simulation_valid", v.simulation_valid},
      {"standing_at_rest", v.standing_at_rest},
      {"weightless_holds", v.weightless_holds},
      {"gravity_holds", p.gravity_computed ? json(v.gravity_holds) : json(nullptr)},
      {"landing_holds", v.landing_holds},
      {"touchdown_holds", v.touchdown_holds},
      {"momentum_landing_holds", v.momentum_landing_holds},
      {"quasi_static_landing_holds", v.quasi_static_landing_holds},
      {"viability_holds", v.viability_holds},
      {"contacts_hold", v.contacts_hold},
      {"max_penetration_m", JsonNumber(v.max_penetration)},
      {"simulation",
       {{"termination", ToString(s.termination)},
        {"message", s.message},
        {"gravity_m_per_s2", options.simulation.gravity},
        {"total_mass_kg", structure.total_mass()},
        {"ramp_time_s", options.simulation.ramp_time},
        {"time_limit_s", options.simulation.time_limit},
        {"tipped", s.tipped},
        {"tipping_edge", s.tipped ? json(s.tipping_edge) : json(nullptr)},
        {"tipping_time_s", JsonNumber(s.tipping_time)},
        {"touchdown_face_nodes", triangle(s.touchdown_face_nodes)},
        {"rest_time_s", JsonNumber(s.rest_time)},
        {"rest_face_nodes", triangle(s.rest_face_nodes)},
        {"rest_face", s.rest_face >= 0 ? json(s.rest_face) : json(nullptr)},
        {"faces_on_ground", s.faces_on_ground},
        {"landed_on_predicted_face", s.landed_on_predicted_face ? json(*s.landed_on_predicted_face)
                                                                : json(nullptr)},
        {"rest_height_m", JsonNumber(s.rest_height)},
        {"rest_center_of_mass_height_m", JsonNumber(s.rest_center_of_mass_height)},
        {"max_rod_penetration_m", s.max_rod_penetration},
        {"max_ground_penetration_m", s.max_ground_penetration},
        {"simulated_time_s", s.simulated_time},
        {"wall_time_s", JsonNumber(s.wall_time_s)}}}};
#endif
}

int RunExport([[maybe_unused]] const ExportArgs& args, [[maybe_unused]] bool quiet) {
  if (args.format != "mjcf") {
    throw std::invalid_argument("--format '" + args.format + "': must be mjcf");
  }
#ifndef TENSEGRITY_WITH_MUJOCO
  NeedsMujoco("export --format mjcf");
#else
  const std::shared_ptr<const Structure> structure = LoadModelArgs(args.model);
  const Eigen::VectorXd forces = ForcesArg(args.forces, *structure);
  MjcfExportOptions options;
  options.support_face = args.support_face;
  options.physics.ground_friction = structure->mass_model().ground_friction;
  options.physics.gravity = GravityOf(*structure);
  options.physics.time_step = args.time_step;
  options.physics.node_masses = SimulationPointMasses(*structure);
  WriteFileAtomically(args.out, ExportMjcf(*structure, forces, options));
  if (!quiet) std::cerr << "export: wrote " << args.out << " (MuJoCo MJCF)\n";
  return 0;
#endif
}

}  // namespace tensegrity::cli
