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

// The model's point masses (end caps and lumped actuators, formfind MassModel) per node, kg; empty
// when there are none.
[[maybe_unused]] std::vector<double> PointMasses(const Structure& structure) {
  // NodeMasses lumps half of each rod at its ends too; the simulation has the rods as bodies.
  Eigen::VectorXd masses = tensegrity::NodeMasses(structure);
  for (const Rod& rod : structure.rods()) {
    masses[rod.node_a] -= 0.5 * rod.mass;
    masses[rod.node_b] -= 0.5 * rod.mass;
  }
  masses = masses.cwiseMax(0.0);  // rounding of the subtraction
  if (masses.maxCoeff() <= 1e-12 * structure.total_mass()) return {};
  return std::vector<double>(masses.data(), masses.data() + masses.size());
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
  options.node_masses = PointMasses(*structure);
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
  options.physics.node_masses = PointMasses(*structure);
  WriteFileAtomically(args.out, ExportMjcf(*structure, forces, options));
  if (!quiet) std::cerr << "export: wrote " << args.out << " (MuJoCo MJCF)\n";
  return 0;
#endif
}

}  // namespace tensegrity::cli
