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
#include "simulate/mjcf_export.h"
#include "simulate/step_simulation.h"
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

[[maybe_unused]] std::vector<double> NodeMasses(const Structure& structure, double node_mass) {
  if (!(std::isfinite(node_mass) && node_mass >= 0)) {
    std::ostringstream os;
    os << "--node-mass = " << node_mass << " kg; must be finite and >= 0";
    throw std::invalid_argument(os.str());
  }
  if (node_mass == 0) return {};
  return std::vector<double>(structure.num_nodes(), node_mass);
}

[[noreturn]] void NeedsMujoco(const std::string& what) {
  throw std::runtime_error(what +
                           " needs MuJoCo: apt-get install libmujoco-dev, then configure with "
                           "-DTENSEGRITY_WITH_MUJOCO=ON");
}

#ifdef TENSEGRITY_WITH_MUJOCO
json Triangle(const std::array<int, 3>& t) {
  if (t[0] < 0) return nullptr;
  return t;
}

json SimulationJson(const Structure& structure, const StepSimulationResult& r) {
  json samples = json::array();
  for (size_t k = 0; k < r.sample_times.size(); ++k) {
    samples.push_back({{"t", r.sample_times[k]},
                       {"actuation_fraction", r.sample_actuation_fraction[k]},
                       {"center_of_mass", {r.center_of_mass_path[k].x(), r.center_of_mass_path[k].y(),
                                           r.center_of_mass_path[k].z()}},
                       {"nodes", JsonPoints(r.node_positions[k])}});
  }
  json rods = json::array();
  for (const Rod& rod : structure.rods()) rods.push_back({rod.node_a, rod.node_b});
  json cables = json::array();
  for (const Cable& cable : structure.cables()) cables.push_back({cable.node_a, cable.node_b});
  return {{"termination", ToString(r.termination)},
          {"message", r.message},
          {"valid", r.valid()},
          {"support_face", r.support_face},
          {"support_nodes", r.support_nodes},
          {"settle_time_s", JsonNumber(r.settle_time)},
          {"tipped", r.tipped},
          {"tipping_edge", r.tipped ? json(r.tipping_edge) : json(nullptr)},
          {"tipping_time_s", JsonNumber(r.tipping_time)},
          {"lift_time_s", JsonNumber(r.lift_time)},
          {"touchdown_node", r.touchdown_node >= 0 ? json(r.touchdown_node) : json(nullptr)},
          {"touchdown_time_s", JsonNumber(r.touchdown_time)},
          {"touchdown_face_nodes", Triangle(r.touchdown_face_nodes)},
          {"touched_down_on_predicted_face",
           r.touched_down_on_predicted_face ? json(*r.touched_down_on_predicted_face) : json(nullptr)},
          {"rest_time_s", JsonNumber(r.rest_time)},
          {"contact_nodes", r.contact_nodes},
          {"rest_face_nodes", Triangle(r.rest_face_nodes)},
          {"rest_face", r.rest_face >= 0 ? json(r.rest_face) : json(nullptr)},
          {"faces_on_ground", r.faces_on_ground},
          {"landed_on_predicted_face",
           r.landed_on_predicted_face ? json(*r.landed_on_predicted_face) : json(nullptr)},
          {"rest_height_m", JsonNumber(r.rest_height)},
          {"rest_center_of_mass_height_m", JsonNumber(r.rest_center_of_mass_height)},
          {"final_nodes", JsonPoints(r.final_positions)},
          {"max_rod_penetration_m", r.max_rod_penetration},
          {"max_ground_penetration_m", r.max_ground_penetration},
          {"simulated_time_s", r.simulated_time},
          {"steps", r.steps},
          {"wall_time_s", JsonNumber(r.wall_time_s)},
          {"rods", rods},
          {"cables", cables},
          {"samples", samples}};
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
  sim->add_option("--ground-friction", s.ground_friction, "rod-ground Coulomb friction")
      ->capture_default_str();
  sim->add_option("--gravity", s.gravity, "m/s^2 (0: weightless)")->capture_default_str();
  sim->add_option("--node-mass", s.node_mass, "point mass at every node (end caps), kg")
      ->capture_default_str();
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
  exp->add_option("--ground-friction", e.ground_friction, "rod-ground Coulomb friction")
      ->capture_default_str();
  exp->add_option("--gravity", e.gravity, "m/s^2")->capture_default_str();
  exp->add_option("--node-mass", e.node_mass, "point mass at every node, kg")->capture_default_str();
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
  options.ground_friction = args.ground_friction;
  options.gravity = args.gravity;
  options.node_masses = NodeMasses(*structure, args.node_mass);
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
  document["options"] = {{"ramp_time_s", options.ramp_time},
                         {"time_limit_s", options.time_limit},
                         {"time_step_s", options.time_step},
                         {"integrator", ToString(options.integrator)},
                         {"contact_time_constant_s", options.contact_time_constant},
                         {"gravity_m_per_s2", options.gravity},
                         {"ground_friction", options.ground_friction},
                         {"rod_friction", options.rod_friction},
                         {"node_mass_kg", args.node_mass},
                         {"translational_damping_rate_per_s", options.translational_damping_rate},
                         {"rotational_damping_rate_per_s", options.rotational_damping_rate}};
  if (evaluation) {
    const Face& f = structure->closed_faces()[evaluation->face];
    document["weightless_prediction"] = {
        {"score_m", evaluation->score},
        {"face", evaluation->face},
        {"edge", evaluation->edge},
        {"edge_nodes", {f.nodes[evaluation->edge], f.nodes[(evaluation->edge + 1) % 3]}},
        {"tips", evaluation->score < 0}};
  }
  document["simulation"] = SimulationJson(*structure, result);
  WriteFileAtomically(args.out, DumpJson(document));
  if (!quiet) std::cerr << "simulate: " << result.BriefReport() << "; wrote " << args.out << "\n";
  return result.termination == StepSimulationTermination::kAtRest ? 0 : 3;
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
  options.physics.ground_friction = args.ground_friction;
  options.physics.gravity = args.gravity;
  options.physics.time_step = args.time_step;
  options.physics.node_masses = NodeMasses(*structure, args.node_mass);
  WriteFileAtomically(args.out, ExportMjcf(*structure, forces, options));
  if (!quiet) std::cerr << "export: wrote " << args.out << " (MuJoCo MJCF)\n";
  return 0;
#endif
}

}  // namespace tensegrity::cli
