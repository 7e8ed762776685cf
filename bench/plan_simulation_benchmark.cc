// Plans simulated in MuJoCo (simulate/plan_simulation.h): goals at one distance in evenly spread
// directions, each planned (A*, locomotion/planner.h) with the step library's forces and
// simulated step after step. Reports the fraction of planned steps that land on their planned
// face and the final CoM error against the goal (target: every step as planned, within one step
// length = the longest roll of the face graph), with the planning time beside the simulation
// time of the same plans (planning time for 3 m and 10 m goals and the library's build time are
// locomotion_benchmark's).
//
//   plan_simulation_benchmark                          # 10 goals at 3 m, 0.3 kg rods
//   plan_simulation_benchmark --goals 2 --distance 0.6 # the CTest smoke setting
//   plan_simulation_benchmark --rod-mass 0.1 --library lib.json --json out.json
//   plan_simulation_benchmark --replan                 # replan from the simulated state each step
//
// Exit status 1 when a plan is not reached or a simulation is invalid (unstable, start not at
// rest); the landing fraction and errors are measured, not asserted. Built without MuJoCo this
// program says how to enable it and exits with 77 (CTest: skipped).

#ifndef TENSEGRITY_WITH_MUJOCO

#include <cstdio>

int main() {
  std::fprintf(stderr,
               "plan_simulation_benchmark: MuJoCo not found at configure time: apt-get install "
               "libmujoco-dev, then reconfigure with -DTENSEGRITY_WITH_MUJOCO=ON\n");
  return 77;
}

#else  // TENSEGRITY_WITH_MUJOCO

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <stdexcept>
#include <string>

#include <nlohmann/json.hpp>

#include "formfind/atomic_file.h"
#include "optim/equilibrium_solvers.h"
#include "simulate/plan_simulation.h"

namespace tensegrity {
namespace {

namespace loco = tensegrity::locomotion;

struct Args {
  int goals = 10;
  double distance = 3.0;  // m
  double rod_mass = 0.3;  // kg
  std::string library = std::string(TENSEGRITY_TEST_DATA_DIR) + "/simulate/step_library_six_strut.json";
  bool replan = false;  // closed loop: replan from the simulated state after every step
  std::string json;
};

Args Parse(int argc, char** argv) {
  Args a;
  for (int i = 1; i < argc; ++i) {
    const std::string key = argv[i];
    auto value = [&]() -> std::string {
      if (i + 1 >= argc) throw std::invalid_argument(key + " needs a value");
      return argv[++i];
    };
    if (key == "--goals") a.goals = std::stoi(value());
    else if (key == "--distance") a.distance = std::stod(value());
    else if (key == "--rod-mass") a.rod_mass = std::stod(value());
    else if (key == "--library") a.library = value();
    else if (key == "--json") a.json = value();
    else if (key == "--replan") a.replan = true;
    else throw std::invalid_argument("unknown option " + key);
  }
  if (a.goals < 1) throw std::invalid_argument("--goals must be >= 1");
  if (!(a.distance >= 0) || !(a.rod_mass > 0)) {
    throw std::invalid_argument("--distance must be >= 0 and --rod-mass > 0");
  }
  return a;
}

int Main(int argc, char** argv) {
  const Args args = Parse(argc, argv);
  const Structure ball = SixStrutBall({.rod_mass = args.rod_mass});
  const auto solver = MakeEquilibriumSolver("newton");
  const loco::FaceGraph graph = loco::BuildFaceGraph(ball, loco::ZeroActuationShape(ball, *solver));
  const loco::SymmetryGroup group = loco::ComputeSymmetryGroup(ball, graph);
  const auto classes = loco::TransitionClasses(graph, group);
  const loco::StepLibrary library = loco::StepLibraryFromJson(
      nlohmann::json::parse(ReadFile(args.library)), ball.num_cables(),
      static_cast<int>(classes.size()));
  const double step_length = graph.LongestRoll();
  std::printf("Plan simulation (MuJoCo 2.2.2, one thread): six-strut ball, %.3g kg per rod, %d "
              "goals at %.3g m, library %s, %s; step length (longest roll) %.4f m\n",
              args.rod_mass, args.goals, args.distance, args.library.c_str(),
              args.replan ? "replanned after every step (closed loop)" : "open loop", step_length);
  std::printf("%8s %6s %7s %9s %10s %8s %9s %9s %8s\n", "dir_deg", "steps", "landed", "error_m",
              "one_step", "plan_ms", "sim_s", "wall_s", "x_real");
  nlohmann::json rows = nlohmann::json::array();
  int status = 0, planned = 0, landed = 0, within = 0, simulated = 0, beyond = 0;
  double worst_error = 0, deepest_ground = 0, deepest_rod = 0, limit = 0;
  for (int g = 0; g < args.goals; ++g) {
    const double direction = 2 * M_PI * g / args.goals;
    const auto plan_start = std::chrono::steady_clock::now();
    const loco::Plan plan = loco::PlanSteps(
        graph, {.goal = loco::GoalFromDirection(Eigen::Vector2d::Zero(), direction, args.distance)});
    const double plan_ms =
        1e3 * std::chrono::duration<double>(std::chrono::steady_clock::now() - plan_start).count();
    if (plan.termination != loco::PlanTermination::kReached) {
      std::printf("FAILED: goal %d not reached by the planner\n", g);
      status = 1;
      continue;
    }
    PlanSimulationOptions options;
    int replans = 0;
    if (args.replan) {
      const int max_replans = 3 * static_cast<int>(plan.steps.size()) + 3;
      options.replan = [&](const std::array<int, 3>& face, const Eigen::Vector2d& center_of_mass,
                           double heading, std::vector<PlannedStepInput>* steps) {
        if (++replans > max_replans) return false;
        const loco::Plan next = loco::PlanSteps(graph, {.start_face = graph.FindFace(face),
                                                        .start_position = center_of_mass,
                                                        .start_heading = heading,
                                                        .goal = plan.goal});
        if (next.termination != loco::PlanTermination::kReached) return false;
        *steps = PlanSimulationInputOf(graph, group, classes, library, next).steps;
        return true;
      };
    }
    const PlanSimulationResult r =
        SimulatePlan(ball, PlanSimulationInputOf(graph, group, classes, library, plan), options);
    if (r.termination == PlanSimulationTermination::kUnstable ||
        r.termination == PlanSimulationTermination::kStartNotAtRest) {
      std::printf("FAILED: goal %d: %s\n", g, r.BriefReport().c_str());
      status = 1;
    }
    planned += r.planned_steps;
    landed += r.landed_as_planned;
    simulated += static_cast<int>(r.steps.size());
    beyond += r.steps_beyond_penetration;
    deepest_ground = std::max(deepest_ground, r.max_ground_penetration);
    deepest_rod = std::max(deepest_rod, r.max_rod_penetration);
    limit = r.max_penetration;
    const bool one_step = r.final_error <= step_length;
    within += one_step ? 1 : 0;
    worst_error = std::max(worst_error, r.final_error);
    std::printf("%8.1f %6d %7d %9.4f %10s %8.2f %9.2f %9.3f %8.1f\n", direction * 180 / M_PI,
                r.planned_steps, r.landed_as_planned, r.final_error, one_step ? "yes" : "no",
                plan_ms, r.simulated_time, r.wall_time_s, r.simulated_time / r.wall_time_s);
    rows.push_back({{"direction_deg", direction * 180 / M_PI},
                    {"termination", ToString(r.termination)},
                    {"planned_steps", r.planned_steps},
                    {"landed_as_planned", r.landed_as_planned},
                    {"final_error_m", r.final_error},
                    {"within_one_step", one_step},
                    {"contacts_hold", r.contacts_hold},
                    {"steps_beyond_penetration", r.steps_beyond_penetration},
                    {"max_ground_penetration_m", r.max_ground_penetration},
                    {"max_rod_penetration_m", r.max_rod_penetration},
                    {"plan_ms", plan_ms},
                    {"simulated_time_s", r.simulated_time},
                    {"wall_time_s", r.wall_time_s}});
  }
  const double fraction = planned > 0 ? static_cast<double>(landed) / planned : 1.0;
  std::printf("landed as planned: %d of %d steps (%.1f %%); within one step length: %d of %d "
              "goals; worst final error %.4f m\n",
              landed, planned, 100 * fraction, within, args.goals, worst_error);
  std::printf("contacts within %.4g m (the thinnest rod's radius): %d of %d simulated steps; "
              "deepest %.4g m into the ground, %.4g m rod into rod\n",
              limit, simulated - beyond, simulated, deepest_ground, deepest_rod);
  if (!args.json.empty()) {
    const nlohmann::json document = {{"rod_mass_kg", args.rod_mass}, {"distance_m", args.distance},
                                     {"step_length_m", step_length}, {"library", args.library},
                                     {"replan", args.replan},
                                     {"landed_fraction", fraction}, {"within_one_step", within},
                                     {"max_penetration_m", limit},
                                     {"steps_within_penetration", simulated - beyond},
                                     {"simulated_steps", simulated},
                                     {"max_ground_penetration_m", deepest_ground},
                                     {"max_rod_penetration_m", deepest_rod},
                                     {"goals", rows}};
    std::ofstream(args.json) << document.dump(2) << "\n";
    std::printf("wrote %s\n", args.json.c_str());
  }
  return status;
}

}  // namespace
}  // namespace tensegrity

int main(int argc, char** argv) {
  try {
    return tensegrity::Main(argc, argv);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "plan_simulation_benchmark: %s\n", e.what());
    return 1;
  }
}

#endif  // TENSEGRITY_WITH_MUJOCO
