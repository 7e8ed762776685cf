#include "cli/simulate_commands.h"

#include <iostream>
#include <sstream>
#include <stdexcept>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "cli/json_output.h"
#include "formfind/atomic_file.h"
#include "formfind/dynamic_relaxation.h"
#include "formfind/evaluation.h"
#include "formfind/internal/json_fields.h"
#include "formfind/json.h"
#include "formfind/model_json.h"
#ifdef TENSEGRITY_WITH_MUJOCO
#include "simulate/json.h"
#include "simulate/mjcf_export.h"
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
  const std::shared_ptr<const Structure> structure = LoadModelArgs(args.model);
  const Eigen::VectorXd step = ForcesArg(args.forces, *structure);
  const Eigen::VectorXd start = ForcesArg(args.from, *structure);
  StepSimulationOptions options;
  options.ramp_time = args.ramp_time;
  options.time_limit = args.time_limit;
  options.time_step = args.time_step;
  options.ground_friction = structure->mass_model().ground_friction;
  options.gravity = GravityOf(*structure);
  options.node_masses = SimulationPointMasses(*structure);
  options.sample_interval = args.sample_interval;
  if (args.predicted_face) {
    std::array<int, 3> nodes{};
    std::stringstream stream(*args.predicted_face);
    std::string item;
    int k = 0;
    while (std::getline(stream, item, ',')) {
      if (k == 3) break;
      nodes[k++] = std::stoi(item);
    }
    if (k != 3 || std::getline(stream, item, ',')) {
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
  const StepSimulationResult result = SimulateStep(*structure, start, step, face, options);
  json document = {{"version", TENSEGRITY_VERSION}, {"command", command_line}};
  document["model"] = ModelRecordJson(*structure, args.model.spec);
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
  document["simulation"] = StepSimulationRecordJson(*structure, result);  // simulate/json.h
  WriteFileAtomically(args.out, DumpJson(document));
  if (!quiet) std::cerr << "simulate: " << result.BriefReport() << "; wrote " << args.out << "\n";
  return result.termination == StepSimulationTermination::kAtRest ? 0 : 3;
#endif
}

bool HasDynamicsVerification() {
#ifdef TENSEGRITY_WITH_MUJOCO
  return true;
#else
  return false;
#endif
}

json VerifyDynamicsJson([[maybe_unused]] const Structure& structure,
                        [[maybe_unused]] const Eigen::VectorXd& start_forces,
                        [[maybe_unused]] const Eigen::VectorXd& forces,
                        [[maybe_unused]] int support_face,
                        [[maybe_unused]] const Positions& step_positions,
                        [[maybe_unused]] const Positions& start_positions,
                        [[maybe_unused]] bool* passed, [[maybe_unused]] std::string* brief) {
#ifndef TENSEGRITY_WITH_MUJOCO
  NeedsMujoco("--verify dynamics");
#else
  DynamicsVerificationOptions options;
  options.simulation.gravity = GravityOf(structure);
  options.simulation.ground_friction = structure.mass_model().ground_friction;
  options.simulation.start_positions = start_positions;
  options.step_positions = step_positions;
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
  const ViabilityReport& viability = p.viability;
  *passed = v.passed;
  *brief = v.BriefReport();
  return {
      {"passed", v.passed},
      {"failures", v.failures},
      {"support_face", v.support_face},
      {"prediction",
       {{"weightless_score_m", JsonNumber(p.weightless_score)},
        {"weightless_tips", p.weightless_tips},
        {"gravity_score_m", JsonNumber(p.gravity_score)},
        {"gravity_tips", p.gravity_computed ? json(p.gravity_tips) : json(nullptr)},
        {"gravity_message", p.gravity_message},
        {"gravity_folds", p.gravity_computed ? json(p.gravity_folds) : json(nullptr)},
        {"tipping_edge", p.edge[0] >= 0 ? json(p.edge) : json(nullptr)},
        {"landing", landing},
        {"rest_nodes", p.rest_nodes},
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
      {"viability_holds", v.viability_holds},
      {"simulation",
       {{"termination", ToString(s.termination)},
        {"message", s.message},
        {"gravity_m_per_s2", options.simulation.gravity},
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
