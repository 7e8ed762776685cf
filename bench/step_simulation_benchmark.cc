// Speed and correctness of the MuJoCo step simulation (simulate/step_simulation.h): simulated
// seconds per wall-clock second for one step on one core, for the default settings (the fast
// model) and for a reference setting (time step 0.25 ms, 8× smaller, the same contact model unless
// --reference-contact-time-constant asks for another, e.g. 0.001 s, the stiff contact of issue
// 11's reference simulation, to see what the contact stiffness changes), on the
// same steps, with the agreement between the two shown beside the speed.
//
// Steps, on the six-strut ball (Table 1) with --rod-mass kg per rod, each from zero actuation on
// the face the weightless score names (formfind/evaluation.h, Evaluate: the face of the minimum):
//   zero     zero actuation (must not tip),
//   tipping  tests/data/simulate/tipping_forces.json (score about −0.09 m: must tip over the
//            score's edge),
//   standing tests/data/simulate/standing_forces.json (score about +0.04 m: must not tip at
//            light rods; with heavier rods it may tip, see the measurements).
// Reported per step and setting: the outcome (tipped, edge, rest face), the simulated time to
// rest, wall time, simulated/wall ratio, deepest rod–rod contact, and between the settings: same
// tipping edge and rest face, centre-of-mass end positions apart (m), tipping times apart (s).
// Also shown: whether the weightless score's prediction (tips over its edge when negative, stands
// when positive) holds; with heavy rods it need not (issue 11's measurements).
// The program fails (exit 1) when the fast setting is unstable, or disagrees with the reference
// on whether and over which edge the robot tips and on the face it rests on, or when zero
// actuation tips: so the smoke run cannot rot.
//
// Usage: step_simulation_benchmark [--rod-mass M] [--ramp-time T] [--time-step DT]
//          [--contact-time-constant TC] [--reference-time-step DT]
//          [--reference-contact-time-constant TC] [--cable-damping Z] [--damping-rate R]
//          [--integrator euler|implicit] [--iterations N] [--repeat R] [--steps a,b]
//          [--no-reference] [--json FILE]
// Smoke run (CTest): step_simulation_benchmark --steps zero,tipping --ramp-time 0.5
//
// Built without MuJoCo this program says how to enable it and exits with 77 (CTest: skipped).

#ifndef TENSEGRITY_WITH_MUJOCO

#include <cstdio>

int main() {
  std::fprintf(stderr,
               "step_simulation_benchmark: MuJoCo not found at configure time: apt-get install "
               "libmujoco-dev, then reconfigure with -DTENSEGRITY_WITH_MUJOCO=ON\n");
  return 77;
}

#else  // TENSEGRITY_WITH_MUJOCO

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <ctime>
#include <fstream>
#include <limits>
#include <sstream>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include <nlohmann/json.hpp>

#include "bench_util.h"
#include "formfind/dynamic_relaxation.h"
#include "formfind/evaluation.h"
#include "formfind/model_json.h"
#include "formfind/structure.h"
#include "simulate/step_simulation.h"

#ifndef TENSEGRITY_TEST_DATA_DIR
#define TENSEGRITY_TEST_DATA_DIR "tests/data"
#endif

namespace tensegrity {
namespace {

struct Args {
  double rod_mass = 1.0;
  double ramp_time = 2.0;
  StepSimulationOptions fast;
  double reference_time_step = 0.00025;
  double reference_contact_time_constant = std::numeric_limits<double>::quiet_NaN();  // NaN: fast's
  bool reference = true;
  int repeat = 1;
  std::vector<std::string> steps = {"zero", "tipping", "standing"};
  std::string json;
};

using bench::Split;

Args ParseArgs(int argc, char** argv) {
  Args args;
  bench::ForEachFlag(argc, argv, "bench/step_simulation_benchmark.cc", [&](const std::string& flag, const auto& value) {
    if (flag == "--rod-mass") {
      args.rod_mass = std::stod(value());
    } else if (flag == "--ramp-time") {
      args.ramp_time = std::stod(value());
    } else if (flag == "--time-step") {
      args.fast.time_step = std::stod(value());
    } else if (flag == "--contact-time-constant") {
      args.fast.contact_time_constant = std::stod(value());
    } else if (flag == "--cable-damping") {
      args.fast.cable_damping_ratio = std::stod(value());
    } else if (flag == "--damping-rate") {
      args.fast.translational_damping_rate = args.fast.rotational_damping_rate = std::stod(value());
    } else if (flag == "--iterations") {
      args.fast.solver_iterations = std::stoi(value());
    } else if (flag == "--integrator") {
      args.fast.integrator = MujocoIntegratorFromString(value());
    } else if (flag == "--reference-time-step") {
      args.reference_time_step = std::stod(value());
    } else if (flag == "--reference-contact-time-constant") {
      args.reference_contact_time_constant = std::stod(value());
    } else if (flag == "--no-reference") {
      args.reference = false;
    } else if (flag == "--repeat") {
      args.repeat = std::stoi(value());
    } else if (flag == "--steps") {
      args.steps = Split(value());
    } else if (flag == "--json") {
      args.json = value();
    } else {
      return false;
    }
    return true;
  });
  args.fast.ramp_time = args.ramp_time;
  if (args.repeat < 1) throw std::invalid_argument("--repeat: must be >= 1");
  std::string why;
  if (!args.fast.IsValid(&why)) throw std::invalid_argument(why);
  return args;
}

struct Run {
  StepSimulationResult result;
  double wall_s = 0;  // fastest of --repeat
  double cpu_s = 0;   // this thread's CPU time of that run
};

double ThreadCpuSeconds() {
  timespec t{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t);
  return t.tv_sec + 1e-9 * t.tv_nsec;
}

Run Simulate(const Structure& ball, const Eigen::VectorXd& forces, int face,
             const StepSimulationOptions& options, int repeat) {
  Run run;
  const Eigen::VectorXd zero = Eigen::VectorXd::Zero(ball.num_cables());
  for (int r = 0; r < repeat; ++r) {
    const auto t0 = std::chrono::steady_clock::now();
    const double cpu0 = ThreadCpuSeconds();
    StepSimulationResult result = SimulateStep(ball, zero, forces, face, options);
    const double cpu = ThreadCpuSeconds() - cpu0;
    const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    if (r == 0 || wall < run.wall_s) {
      run.wall_s = wall;
      run.cpu_s = cpu;
    }
    run.result = std::move(result);
  }
  return run;
}

std::string Edge(const StepSimulationResult& r) {
  if (!r.tipped) return "-";
  return "n" + std::to_string(r.tipping_edge[0]) + "-n" + std::to_string(r.tipping_edge[1]);
}
std::string Triangle(const std::array<int, 3>& t) {
  if (t[0] < 0) return "-";
  return "n" + std::to_string(t[0]) + "-n" + std::to_string(t[1]) + "-n" + std::to_string(t[2]);
}

int Main(int argc, char** argv) {
  const Args args = ParseArgs(argc, argv);
  const Structure ball = SixStrutBall({.rod_mass = args.rod_mass});
  const DynamicRelaxation dr({.time_step = 0.02});
  StepSimulationOptions reference = args.fast;
  reference.time_step = args.reference_time_step;
  if (!std::isnan(args.reference_contact_time_constant)) {
    reference.contact_time_constant = args.reference_contact_time_constant;
  }

  std::string load = "n/a";
  if (std::ifstream loadavg("/proc/loadavg"); loadavg) std::getline(loadavg, load);
  std::printf("Step simulation (MuJoCo %s, one thread): six-strut ball, %g kg per rod, ramp %g s. "
              "Machine: %u hardware threads, /proc/loadavg at start: %s. x_real: simulated / "
              "wall-clock seconds; x_cpu: simulated / this thread's CPU seconds (what one core "
              "gives on a machine shared with other work); settling included.\n",
              MujocoVersion().c_str(), args.rod_mass, args.ramp_time,
              std::thread::hardware_concurrency(), load.c_str());
  std::printf("fast: %s, dt %g s, contact time constant %g s, %d solver iterations; reference: dt "
              "%g s, contact time constant %g s. Fastest of %d run(s).\n\n",
              ToString(args.fast.integrator), args.fast.time_step, args.fast.contact_time_constant,
              args.fast.solver_iterations, reference.time_step, reference.contact_time_constant,
              args.repeat);
  std::printf("%-9s %8s %-9s %5s %-8s %-12s %8s %8s %8s %8s %8s %8s %7s\n", "step", "score_m",
              "setting", "tip", "edge", "rest_face", "t_tip_s", "t_rest_s", "sim_s", "wall_s",
              "x_real", "x_cpu", "pen_mm");
  int status = 0;
  nlohmann::json document = nlohmann::json::array();
  for (const std::string& name : args.steps) {
    Eigen::VectorXd forces;
    if (name == "zero") {
      forces = Eigen::VectorXd::Zero(ball.num_cables());
    } else if (name == "tipping" || name == "standing" || name == "paper") {
      forces = LoadForcesJson(std::string(TENSEGRITY_TEST_DATA_DIR) + "/simulate/" + name +
                                  "_forces.json",
                              ball.num_cables());
    } else {
      throw std::invalid_argument("--steps: unknown step '" + name +
                                  "'; must be zero, tipping or standing");
    }
    const EquilibriumResult equilibrium = dr.Solve(ball, forces);
    if (!equilibrium.converged()) throw std::runtime_error(name + ": no weightless equilibrium");
    const Evaluation evaluation = Evaluate(ball, equilibrium.positions);
    const Face& face = ball.closed_faces()[evaluation.face];
    const int a = face.nodes[evaluation.edge], b = face.nodes[(evaluation.edge + 1) % 3];

    std::vector<std::pair<std::string, Run>> runs;
    runs.emplace_back("fast", Simulate(ball, forces, evaluation.face, args.fast, args.repeat));
    if (args.reference) {
      runs.emplace_back("reference", Simulate(ball, forces, evaluation.face, reference, 1));
    }
    for (const auto& [setting, run] : runs) {
      const StepSimulationResult& r = run.result;
      std::printf("%-9s %8.4f %-9s %5s %-8s %-12s %8.3f %8.3f %8.3f %8.4f %8.1f %8.1f %7.2f  %s\n",
                  name.c_str(), evaluation.score, setting.c_str(), r.tipped ? "yes" : "no",
                  Edge(r).c_str(), Triangle(r.rest_face_nodes).c_str(), r.tipping_time,
                  r.rest_time, r.simulated_time, run.wall_s, r.simulated_time / run.wall_s,
                  r.simulated_time / run.cpu_s, 1e3 * r.max_rod_penetration,
                  r.valid() ? "" : r.message.c_str());
      if (std::getenv("SIMDEBUG")) {
        std::printf("   support %s contacts:", Triangle(r.support_nodes).c_str());
        for (int i : r.contact_nodes) std::printf(" n%d", i);
        std::printf("  faces on ground:");
        for (int f : r.faces_on_ground) std::printf(" %d", f);
        std::printf("  height %.3f lift %.3f touchdown n%d at %.3f\n", r.rest_height, r.lift_time,
                    r.touchdown_node, r.touchdown_time);
      }
      document.push_back({{"step", name},
                          {"setting", setting},
                          {"score_m", evaluation.score},
                          {"termination", ToString(r.termination)},
                          {"tipped", r.tipped},
                          {"tipping_edge", r.tipping_edge},
                          {"tipping_time_s", std::isnan(r.tipping_time) ? nlohmann::json(nullptr)
                                                                        : nlohmann::json(r.tipping_time)},
                          {"rest_face_nodes", r.rest_face_nodes},
                          {"simulated_s", r.simulated_time},
                          {"wall_s", run.wall_s},
                          {"cpu_s", run.cpu_s},
                          {"real_time_factor", r.simulated_time / run.wall_s},
                          {"real_time_factor_cpu", r.simulated_time / run.cpu_s},
                          {"max_rod_penetration_m", r.max_rod_penetration}});
    }
    const StepSimulationResult& fast = runs[0].second.result;
    if (!fast.valid()) {
      std::printf("FAILED: %s: the fast setting is not valid: %s\n", name.c_str(),
                  fast.message.c_str());
      status = 1;
    }
    if (name == "zero" && fast.tipped) {
      std::printf("FAILED: zero actuation tipped\n");
      status = 1;
    }
    const bool as_predicted = evaluation.score < 0
                                  ? fast.tipped && fast.tipping_edge[0] == std::min(a, b) &&
                                        fast.tipping_edge[1] == std::max(a, b)
                                  : !fast.tipped;
    std::printf("%-9s weightless prediction: %s (edge n%d-n%d): %s\n", name.c_str(),
                evaluation.score < 0 ? "tips" : "stands", std::min(a, b), std::max(a, b),
                as_predicted ? "as simulated" : "NOT as simulated");
    if (runs.size() == 2) {
      const StepSimulationResult& ref = runs[1].second.result;
      const bool same = fast.tipped == ref.tipped && fast.tipping_edge == ref.tipping_edge &&
                        fast.rest_face_nodes == ref.rest_face_nodes;
      const double com_apart =
          (fast.center_of_mass_path.back() - ref.center_of_mass_path.back()).norm();
      std::printf("%-9s agreement: same outcome %s, end centre of mass %.2e m apart, tipping "
                  "times %.3f s apart\n",
                  name.c_str(), same ? "yes" : "NO", com_apart,
                  std::abs(fast.tipping_time - ref.tipping_time));
      if (!same) {
        std::printf("FAILED: %s: the fast setting's outcome differs from the reference's\n",
                    name.c_str());
        status = 1;
      }
    }
  }
  if (!args.json.empty()) {
    bench::WriteJsonReport(args.json, document);
  }
  return status;
}

}  // namespace
}  // namespace tensegrity

int main(int argc, char** argv) {
  return tensegrity::bench::RunMain("step_simulation_benchmark", tensegrity::Main, argc, argv);
}

#endif  // TENSEGRITY_WITH_MUJOCO
