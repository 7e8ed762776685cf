// Peer comparison with a physics engine: the equilibria of a tensegrity settled by MuJoCo (the
// tool a user would otherwise reach for: model the rods as rigid bodies, the cables as forces,
// add damping and simulate until the structure comes to rest) against this toolkit's equilibrium
// solvers (optim/equilibrium_solvers.h), on the same inputs.
//
// The MuJoCo model is the library's (simulate/mujoco_model.h, MujocoModelXml and
// MujocoCableModel, generated for any Structure of isolated rods): each rod a capsule body of the
// rod's mass and radius on a free joint with viscous damping (the same coefficient on all six of
// its degrees of freedom: N·s/m and N·m·s/rad, --damping per kg of rod mass), a site at each rod
// end; gravity 0 and contacts disabled, so the model has no rod-rod contact, like the toolkit's
// (docs/architecture.md, "When a shape is a step"). The cables are tension-only forces F^a_c + k_c max(l_c − l0_c,
// 0) (statics.h, CableTension) applied by a passive-force callback (mjcb_passive) between the two
// end sites at every force evaluation, so it works with every integrator, RK4's intermediate
// stages included.
//
// Convergence is tested on the current state: each step runs mj_step1 (kinematics and passive
// forces of the state about to be integrated; for RK4, which mj_step2 does not support,
// mj_kinematics before mj_step), reads the node positions back from the sites, and stops when the
// largest residual nodal force (statics.h, MaxResidualForce: the measure of every toolkit solver)
// is below --tolerance (1e-4 N, DR's default) and every node moves slower than --speed-tolerance.
// Warnings (bad qpos/qvel/qacc: after one, MuJoCo silently resets the simulation to the start) are
// caught by a handler and end the run as "unstable"; a MuJoCo error ends the program. Neither is
// printed by MuJoCo nor written to MUJOCO_LOG.TXT, and the program fails if that file appears in
// its working directory. A run that is unstable or reaches --max-steps is counted as such and is
// never scored.
//
// The benchmark: the zero-force case (closed form: on the ball the expanded octahedron, every
// cable √6/4·R0 long, docs/architecture.md; on a prism the twist) and --samples random force vectors uniform in
// [0, --force-max]^#cables (fixed --seed), each settled by MuJoCo and by every toolkit solver
// from the structure's start positions. Solvers: dynamic relaxation with the paper's parameters
// (Table 1: Δt 0.001 s, nodal mass 1 kg; the toolkit's defaults, rod projection), the baseline
// of the time ratios; DR at Δt 0.02 s (dynamic_relaxation.h); Newton, whose answers are the
// reference; Ceres where built; MuJoCo. Reported per solver over the random samples: converged
// count (and why the others stopped); median, 10th and 90th percentile of the wall time per
// equilibrium and the median's ratio to the baseline's, measured in the same run; median
// iterations (DR and MuJoCo: time steps; Newton, Ceres: their iterations) and time per
// iteration; agreement with the Newton answer: the largest node distance after the optimal rigid
// alignment (Kabsch) and |score difference| (formfind/evaluation.h, Evaluate), with answers more
// than 1e-3 m apart counted as a different equilibrium (dynamics and descent may split near a
// basin boundary) rather than folded into the agreement figures. MuJoCo's model compilation is
// timed once, apart from the per-equilibrium times (one model serves every force vector).
// Timings are single-threaded; --repeat R keeps the fastest of R runs of each solve.
//
// The program fails (exit 1) when a solver, MuJoCo included, does not converge under zero forces
// or misses the closed form there: the ball's nodes by more than 1e-5 m after alignment, a
// prism's twist (90° − 180°/n, formfind/structure.h) by more than 1e-3°. So the smoke tests
// cannot rot.
//
// Usage: mujoco_benchmark [--samples N] [--seed S] [--structure ball|prism:N] [--rod-radius R]
//          [--force-max F] [--integrator euler|implicit|rk4] [--timestep DT] [--damping C]
//          [--tolerance F] [--speed-tolerance V] [--max-steps N] [--repeat R] [--json FILE]
//          [--print-xml]
//          [--scan] [--scan-integrators a,b] [--scan-timesteps t1,t2] [--scan-dampings c1,c2]
//   --scan       instead of the benchmark, settles the zero-force case and the first --samples
//                random force vectors (default 10 in this mode) with MuJoCo for a grid of
//                integrators × time steps × dampings (the --scan-* lists; the other MuJoCo flags
//                apply) and prints converged/unstable counts and median steps and times (how the
//                defaults were chosen).
//   --print-xml  prints the generated MJCF model and exits.
// CI smoke runs: mujoco_benchmark --samples 3; mujoco_benchmark --structure prism:4 --samples 2
//
// Built without MuJoCo (configure found no libmujoco-dev, or -DTENSEGRITY_WITH_MUJOCO=OFF), this
// program only says how to enable it and exits with 77 (CTest: skipped).

#ifndef TENSEGRITY_WITH_MUJOCO

#include <cstdio>

int main() {
  std::fprintf(stderr,
               "mujoco_benchmark: MuJoCo not found at configure time: apt-get install "
               "libmujoco-dev, then reconfigure with -DTENSEGRITY_WITH_MUJOCO=ON\n");
  return 77;
}

#else  // TENSEGRITY_WITH_MUJOCO

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <limits>
#include <map>
#include <memory>
#include <random>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <Eigen/LU>
#include <Eigen/SVD>
#include <mujoco/mujoco.h>
#include <nlohmann/json.hpp>

#include "formfind/closed_forms.h"
#include "formfind/evaluation.h"
#include "formfind/statics.h"
#include "formfind/structure.h"
#include "optim/equilibrium_solvers.h"
#include "bench_util.h"
#include "simulate/mujoco_model.h"

namespace tensegrity {
namespace {

using bench::Median;
using bench::Number;
using bench::Quantile;
using bench::Split;

using Clock = std::chrono::steady_clock;
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
// Two converged answers more than this apart (after alignment) are different equilibria, m.
constexpr double kDifferentEquilibrium = 1e-3;
// The zero-force answer must match the closed form within this: the ball's nodes, m; a prism's
// twist, degrees (1e-3° is ~1e-5 m at the default radius 0.5 m). At the 1e-4 N tolerance the
// measured errors are ~3e-7 m and up to ~7e-5° (6-prism).
constexpr double kClosedFormTolerance = 1e-5;
constexpr double kTwistTolerance = 1e-3;

// ---- The MuJoCo model ---------------------------------------------------------------------------

// The model is the library's (simulate/mujoco_model.h): free joints, no gravity, no contact.
using Integrator = MujocoIntegrator;

Integrator IntegratorFromString(const std::string& name) {
  try {
    return MujocoIntegratorFromString(name);
  } catch (const std::invalid_argument&) {
    throw std::invalid_argument("--integrator '" + name + "': must be euler, implicit or rk4");
  }
}

// Defaults chosen with --scan on the six-strut ball (Table 1, rods 1 kg, radius 6.35 mm) under
// zero forces and 50 random force vectors in [0, 45] N, tolerance 1e-4 N, MuJoCo 2.2.2:
// - Euler (semi-implicit, joint damping integrated implicitly): every run converges for time
//   steps up to 0.03 s at dampings 8-64; at 0.04 s dampings <= 16 go unstable or oscillate
//   without settling (24: 2 of 51 do not settle). Median steps to rest at 0.02 s: damping 8:
//   156, 12: 111, 16: 117, 24: 179, 32: 242, 64: 489 (under-damped below ~12, over-damped above);
//   at 0.01 s twice as many, at 0.03 s (damping 12-16) ~78. Chosen: 0.02 s, damping 12: the
//   fastest damping at half the time step where runs start to fail.
// - implicit: the same step counts as Euler (damping is the only velocity-dependent force here,
//   and Euler already treats it implicitly) at about 5 times the cost per step.
// - RK4: unstable in almost every run at any time step from 0.002 s and damping from 1 to 32:
//   RK4 treats damping explicitly, and a slender capsule's inertia about its own axis (m r²/2 =
//   2e-5 kg·m²) with the joint's damping c makes that degree of freedom stable only for
//   Δt < 2.8 I / c (5e-6 s at c = 12). Checked with 0.1 m thick rods (I = 0.005 kg·m², bound
//   1.2e-3 s at c = 12): RK4 then settles all 11 runs at Δt 0.0005 and 0.001 s and 1 of 11 at
//   0.002 s, in as many steps as Euler, each about 3.5 times as costly.
struct MujocoOptions {
  // MuJoCo's integrator.
  Integrator integrator = Integrator::kEuler;
  // Time step, s, > 0.
  double timestep = 0.02;
  // Viscous damping of every free-joint degree of freedom per kg of the rod's mass (N·s/m and
  // N·m·s/rad per kg: the coefficient is this × the mass; 1 kg rods here), >= 0.
  double damping = 12.0;
  // Converged when the largest residual nodal force is below this, N, > 0 (DR's default).
  double force_tolerance = 1e-4;
  // ... and every node moves slower than this, m/s, > 0.
  double speed_tolerance = 1e-4;
  // Steps before the run is reported as not converged, >= 1.
  int max_steps = 100000;
};

void Validate(const MujocoOptions& o) {
  auto fail = [](const std::string& what) { throw std::invalid_argument(what); };
  if (!(std::isfinite(o.timestep) && o.timestep > 0)) {
    fail("--timestep " + std::to_string(o.timestep) + " s: must be finite and > 0");
  }
  if (!(std::isfinite(o.damping) && o.damping >= 0)) {
    fail("--damping " + std::to_string(o.damping) + ": must be finite and >= 0");
  }
  if (!(std::isfinite(o.force_tolerance) && o.force_tolerance > 0)) {
    fail("--tolerance " + std::to_string(o.force_tolerance) + " N: must be finite and > 0");
  }
  if (!(std::isfinite(o.speed_tolerance) && o.speed_tolerance > 0)) {
    fail("--speed-tolerance " + std::to_string(o.speed_tolerance) + " m/s: must be finite and > 0");
  }
  if (o.max_steps < 1) fail("--max-steps " + std::to_string(o.max_steps) + ": must be >= 1");
}

MujocoModelOptions ModelOptions(const MujocoOptions& options) {
  return {.integrator = options.integrator,
          .time_step = options.timestep,
          .joint = RodJoint::kFree,
          .translational_damping_rate = options.damping};
}

// The structure's start positions, projected onto the rod lengths: the pose of the model.
Positions StartPose(const Structure& structure) {
  Positions start = structure.initial_positions();
  ProjectOntoRodLengths(structure, &start);
  return start;
}

enum class MujocoTermination { kConverged, kMaxSteps, kUnstable };

const char* ToString(MujocoTermination termination) {
  switch (termination) {
    case MujocoTermination::kConverged: return "converged";
    case MujocoTermination::kMaxSteps: return "max_steps";
    case MujocoTermination::kUnstable: return "unstable";
  }
  return "?";
}

struct MujocoResult {
  MujocoTermination termination = MujocoTermination::kMaxSteps;
  std::string message;
  Positions positions;        // node positions at the end, 3 × #nodes, m
  int steps = 0;              // time steps taken
  int first_force_step = -1;  // first step whose residual was below the tolerance (-1: none)
  double residual = kNaN;     // largest residual nodal force at the end, N
  double max_speed = kNaN;    // fastest node at the end, m/s
  bool converged() const { return termination == MujocoTermination::kConverged; }
};

// One structure compiled once into a MuJoCo model; Settle() runs one equilibrium.
class MujocoSettler {
 public:
  // Throws std::runtime_error with MuJoCo's message if the model does not compile, or if MuJoCo
  // warns while compiling.
  MujocoSettler(const Structure& structure, const MujocoOptions& options)
      : structure_(structure),
        options_(options),
        model_(structure, StartPose(structure), ModelOptions(options)) {
    Validate(options);
  }

  double compile_time_s() const { return model_.compile_time_s(); }

  // Settles the structure under `actuation` (N, one per cable) from the start positions.
  // Convergence is tested on the current state: each step runs mj_step1 (kinematics and passive
  // forces of the state about to be integrated; for RK4, which mj_step2 does not support,
  // mj_kinematics before mj_step).
  MujocoResult Settle(const Eigen::VectorXd& actuation) {
    model_.Reset();
    model_.SetActuation(actuation);
    MujocoResult result;
    const bool rk4 = options_.integrator == Integrator::kRk4;
    std::string warning;
    auto unstable = [&]() {
      if (!model_.Warned(&warning)) return false;
      result.termination = MujocoTermination::kUnstable;
      result.message = "MuJoCo warning: " + warning;
      return true;
    };
    for (int step = 0;; ++step) {
      if (rk4) {
        model_.Kinematics();
      } else {
        model_.Step1();
      }
      if (unstable()) break;
      model_.NodePositions(&result.positions);
      result.steps = step;
      result.residual = MaxResidualForce(structure_, result.positions, actuation);
      result.max_speed = model_.MaxNodeSpeed();
      if (!std::isfinite(result.residual) || !std::isfinite(result.max_speed)) {
        result.termination = MujocoTermination::kUnstable;
        result.message = "non-finite state at step " + std::to_string(step);
        break;
      }
      if (result.residual < options_.force_tolerance && result.first_force_step < 0) {
        result.first_force_step = step;
      }
      if (result.residual < options_.force_tolerance &&
          result.max_speed < options_.speed_tolerance) {
        result.termination = MujocoTermination::kConverged;
        result.message = "converged";
        break;
      }
      if (step == options_.max_steps) {
        result.termination = MujocoTermination::kMaxSteps;
        result.message = "not at rest after " + std::to_string(step) + " steps";
        break;
      }
      if (rk4) {
        model_.Step();
      } else {
        model_.Step2();
      }
      if (unstable()) break;
    }
    return result;
  }

 private:
  const Structure& structure_;
  MujocoOptions options_;
  MujocoCableModel model_;
};

// ---- Helpers ------------------------------------------------------------------------------------

double Max(const std::vector<double>& values) {
  return values.empty() ? kNaN : *std::max_element(values.begin(), values.end());
}

std::string Format(const char* format, double v) {
  if (std::isnan(v)) return "-";
  char buffer[64];
  std::snprintf(buffer, sizeof buffer, format, v);
  return buffer;
}

// The score where the structure has closed faces (NaN otherwise: a prism with n > 3).
double Score(const Structure& structure, const Positions& positions) {
  if (structure.closed_faces().empty()) return kNaN;
  return Evaluate(structure, positions).score;
}

// The closed-form zero-force equilibrium of the six-strut ball (docs/architecture.md): the expanded
// octahedron, reached from the icosahedron start by symmetry. The start's coordinates are 0, ±s
// and ±φs; at the equilibrium the rods keep their axes and signs, φs → R0/2 (the rod's half
// length) and s → R0/4 (parallel rods R0/2 apart). Checked before use: every cable √6/4·R0 long
// and every node in balance (throws std::logic_error otherwise).
Positions ExpandedOctahedron(const Structure& ball) {
  const double rod_length = ball.rod(0).length;
  const Positions& start = ball.initial_positions();
  const double large = start.cwiseAbs().maxCoeff();
  Positions octahedron(3, ball.num_nodes());
  for (int i = 0; i < ball.num_nodes(); ++i) {
    for (int j = 0; j < 3; ++j) {
      const double c = start(j, i);
      const double magnitude = std::abs(c) < 1e-9 * large   ? 0.0
                               : std::abs(c) > 0.99 * large ? rod_length / 2
                                                            : rod_length / 4;
      octahedron(j, i) = std::copysign(magnitude, c);
    }
  }
  const double cable = std::sqrt(6.0) / 4.0 * rod_length;
  const double cable_error = (CableLengths(ball, octahedron).array() - cable).abs().maxCoeff();
  const Eigen::VectorXd zero = Eigen::VectorXd::Zero(ball.num_cables());
  if (!(cable_error < 1e-12) || !(MaxRodLengthError(ball, octahedron) < 1e-12) ||
      !(MaxResidualForce(ball, octahedron, zero) < 1e-9)) {
    throw std::logic_error("the closed-form expanded octahedron is not an equilibrium");
  }
  return octahedron;
}

// The closed-form zero-force equilibrium of a regular n-prism (formfind/structure.h,
// RegularPrism): every top node t_i turned from its bottom node b_i by 90° − 180°/n about the
// axis through the two polygons' centres. Returns the largest deviation from that twist over i,
// degrees (the same measure as tests/formfind/dynamic_relaxation_test.cc's PrismTwist).
double PrismTwistError(const Structure& prism, const Positions& x) {
  const int n = prism.num_rods();
  std::vector<int> bottom(n), top(n);
  for (int i = 0; i < n; ++i) {
    bottom[i] = prism.NodeIndex("b" + std::to_string(i));
    top[i] = prism.NodeIndex("t" + std::to_string(i));
  }
  double worst = 0;
  for (double twist : PrismTwistAngles(x, bottom, top)) {
    worst = std::max(worst, std::abs(twist - RegularPrismTwistDegrees(n)));
  }
  return worst;
}

// ---- Arguments ----------------------------------------------------------------------------------

struct Args {
  int samples = 50;
  bool samples_given = false;
  unsigned seed = 20240907;
  std::string structure = "ball";
  double rod_radius = SixStrutOptions{}.rod_radius;  // of the ball, m
  double force_max = 45.0;
  MujocoOptions mujoco;
  int repeat = 1;
  std::string json;
  bool print_xml = false;
  bool scan = false;
  std::vector<Integrator> scan_integrators = {Integrator::kEuler, Integrator::kImplicit,
                                              Integrator::kRk4};
  std::vector<double> scan_timesteps = {0.002, 0.005, 0.01, 0.02, 0.03};
  std::vector<double> scan_dampings = {1, 2, 4, 8, 16, 32};
};

std::vector<double> ParseNumbers(const std::string& list) {
  std::vector<double> out;
  for (const std::string& item : Split(list)) out.push_back(std::stod(item));
  return out;
}

Args ParseArgs(int argc, char** argv) {
  Args args;
  bench::ForEachFlag(argc, argv, "bench/mujoco_benchmark.cc", [&](const std::string& flag, const auto& value) {
    if (flag == "--samples") {
      args.samples = std::stoi(value());
      args.samples_given = true;
    } else if (flag == "--seed") {
      args.seed = static_cast<unsigned>(std::stoul(value()));
    } else if (flag == "--structure") {
      args.structure = value();
    } else if (flag == "--rod-radius") {
      args.rod_radius = std::stod(value());
    } else if (flag == "--force-max") {
      args.force_max = std::stod(value());
    } else if (flag == "--integrator") {
      args.mujoco.integrator = IntegratorFromString(value());
    } else if (flag == "--timestep") {
      args.mujoco.timestep = std::stod(value());
    } else if (flag == "--damping") {
      args.mujoco.damping = std::stod(value());
    } else if (flag == "--tolerance") {
      args.mujoco.force_tolerance = std::stod(value());
    } else if (flag == "--speed-tolerance") {
      args.mujoco.speed_tolerance = std::stod(value());
    } else if (flag == "--max-steps") {
      args.mujoco.max_steps = std::stoi(value());
    } else if (flag == "--repeat") {
      args.repeat = std::stoi(value());
    } else if (flag == "--json") {
      args.json = value();
    } else if (flag == "--print-xml") {
      args.print_xml = true;
    } else if (flag == "--scan") {
      args.scan = true;
    } else if (flag == "--scan-integrators") {
      args.scan_integrators.clear();
      for (const std::string& name : Split(value())) {
        args.scan_integrators.push_back(IntegratorFromString(name));
      }
    } else if (flag == "--scan-timesteps") {
      args.scan_timesteps = ParseNumbers(value());
    } else if (flag == "--scan-dampings") {
      args.scan_dampings = ParseNumbers(value());
    } else {
      return false;
    }
    return true;
  });
  if (args.scan && !args.samples_given) args.samples = 10;
  if (args.samples < 0) {
    throw std::invalid_argument("--samples " + std::to_string(args.samples) + ": must be >= 0");
  }
  if (args.repeat < 1) {
    throw std::invalid_argument("--repeat " + std::to_string(args.repeat) + ": must be >= 1");
  }
  if (!(std::isfinite(args.force_max) && args.force_max >= 0)) {
    throw std::invalid_argument("--force-max " + std::to_string(args.force_max) +
                                " N: must be finite and >= 0");
  }
  Validate(args.mujoco);
  return args;
}

Structure MakeStructure(const std::string& name, double rod_radius) {
  if (name == "ball") return SixStrutBall({.rod_radius = rod_radius});
  if (name.rfind("prism:", 0) == 0) {
    const std::string count = name.substr(6);
    if (count.empty() || count.find_first_not_of("0123456789") != std::string::npos) {
      throw std::invalid_argument("--structure '" + name + "': N must be a whole number");
    }
    return RegularPrism({.num_struts = std::stoi(count), .rod_radius = rod_radius});
  }
  throw std::invalid_argument("--structure '" + name + "': must be ball or prism:N");
}

// Sample 0: zero forces; samples 1..n: uniform in [0, force_max]^#cables.
std::vector<Eigen::VectorXd> ForceVectors(int num_cables, int random, unsigned seed,
                                          double force_max) {
  std::vector<Eigen::VectorXd> forces = {Eigen::VectorXd::Zero(num_cables)};
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> uniform(0.0, force_max);
  for (int k = 0; k < random; ++k) {
    Eigen::VectorXd f(num_cables);
    for (int c = 0; c < num_cables; ++c) f[c] = uniform(rng);
    forces.push_back(f);
  }
  return forces;
}

// ---- One solve of one sample by one solver ---------------------------------------------------

struct Outcome {
  bool converged = false;
  std::string termination;  // the solver's own termination name
  std::string message;      // the solver's one-line message (MuJoCo: the warning, if any)
  double time_s = kNaN;     // fastest of --repeat runs
  int iterations = 0;
  Positions positions;
  double residual = kNaN;
  double score = kNaN;
  double deviation = kNaN;              // vs the Newton answer after alignment, m (both converged)
  double score_difference = kNaN;       // |score − Newton's score|, m
  double cable_error = kNaN;            // zero-force case: max |l_c − √6/4 R0|, m (ball only)
  // Zero-force case: the ball's nodes vs the expanded octahedron after alignment, m; a prism's
  // largest twist error, degrees.
  double closed_form_deviation = kNaN;
  int first_force_step = -1;            // MuJoCo only
};

struct SolverRow {
  std::string name;
  std::string label;  // for the table
  double tolerance = kNaN;
  std::unique_ptr<EquilibriumSolver> solver;  // null for MuJoCo
  std::vector<Outcome> outcomes;              // per sample
};

Outcome SolveToolkit(const EquilibriumSolver& solver, const Structure& structure,
                     const Eigen::VectorXd& forces, int repeat) {
  Outcome outcome;
  for (int r = 0; r < repeat; ++r) {
    const auto t0 = Clock::now();
    const EquilibriumResult result = solver.Solve(structure, forces);
    const double seconds = std::chrono::duration<double>(Clock::now() - t0).count();
    if (r == 0 || seconds < outcome.time_s) outcome.time_s = seconds;
    outcome.converged = result.converged();
    outcome.termination = ToString(result.termination);
    outcome.message = result.message;
    outcome.iterations = result.iterations;
    outcome.positions = result.positions;
  }
  return outcome;
}

Outcome SolveMujoco(MujocoSettler* model, const Eigen::VectorXd& forces, int repeat) {
  Outcome outcome;
  for (int r = 0; r < repeat; ++r) {
    const auto t0 = Clock::now();
    const MujocoResult result = model->Settle(forces);
    const double seconds = std::chrono::duration<double>(Clock::now() - t0).count();
    if (r == 0 || seconds < outcome.time_s) outcome.time_s = seconds;
    outcome.converged = result.converged();
    outcome.termination = ToString(result.termination);
    outcome.message = result.message;
    outcome.iterations = result.steps;
    outcome.positions = result.positions;
    outcome.first_force_step = result.first_force_step;
  }
  return outcome;
}

// ---- --scan -------------------------------------------------------------------------------------

int Scan(const Args& args, const Structure& structure, const std::vector<Eigen::VectorXd>& forces) {
  std::printf(
      "MuJoCo %s scan: %zu force vectors (zero forces and %d random in [0, %g] N), "
      "tolerance %g N, speed tolerance %g m/s, max %d steps\n",
      mj_versionString(), forces.size(), args.samples, args.force_max, args.mujoco.force_tolerance,
      args.mujoco.speed_tolerance, args.mujoco.max_steps);
  std::printf("%-9s %8s %8s %9s %8s %10s %12s %12s\n", "integr.", "dt_s", "damping", "converged",
              "unstable", "max_steps", "median_steps", "median_ms");
  for (Integrator integrator : args.scan_integrators) {
    for (double dt : args.scan_timesteps) {
      for (double damping : args.scan_dampings) {
        MujocoOptions options = args.mujoco;
        options.integrator = integrator;
        options.timestep = dt;
        options.damping = damping;
        MujocoSettler model(structure, options);
        int converged = 0, unstable = 0, capped = 0;
        std::vector<double> steps, times;
        for (const Eigen::VectorXd& f : forces) {
          const auto t0 = Clock::now();
          const MujocoResult r = model.Settle(f);
          const double ms = std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
          if (r.converged()) {
            ++converged;
            steps.push_back(r.steps);
            times.push_back(ms);
          } else if (r.termination == MujocoTermination::kUnstable) {
            ++unstable;
          } else {
            ++capped;
          }
        }
        std::printf("%-9s %8g %8g %9d %8d %10d %12s %12s\n", ToString(integrator), dt, damping,
                    converged, unstable, capped, Format("%.0f", Median(steps)).c_str(),
                    Format("%.2f", Median(times)).c_str());
        std::fflush(stdout);
      }
    }
  }
  return 0;
}

// ---- The benchmark ------------------------------------------------------------------------------

int Main(int argc, char** argv) {
  const Args args = ParseArgs(argc, argv);
  const bool had_log = std::filesystem::exists("MUJOCO_LOG.TXT");

  const Structure structure = MakeStructure(args.structure, args.rod_radius);
  const std::vector<Eigen::VectorXd> forces =
      ForceVectors(structure.num_cables(), args.samples, args.seed, args.force_max);
  if (args.print_xml) {
    std::cout << MujocoModelXml(structure, StartPose(structure), ModelOptions(args.mujoco));
    return 0;
  }
  int status = 0;
  if (args.scan) {
    status = Scan(args, structure, forces);
  } else {
    // Solvers: dynamic relaxation with the paper's parameters (the baseline of the ratios), DR
    // with a 20 times larger step (dynamic_relaxation.h: the same equilibria in ~14× fewer
    // iterations), Newton (the reference answers), Ceres where built, and MuJoCo.
    std::vector<SolverRow> rows;
    const std::vector<std::string> names = EquilibriumSolverNames();
    auto add = [&](const std::string& name, const std::string& label,
                   const EquilibriumSolverOptions& options, double tolerance) {
      SolverRow row;
      row.name = name;
      row.label = label;
      row.tolerance = tolerance;
      row.solver = MakeEquilibriumSolver(name, options);
      rows.push_back(std::move(row));
    };
    const EquilibriumSolverOptions defaults;
    add("dr", "dr (Table 1, dt 1e-3)", defaults, defaults.dr.residual_tolerance);
    EquilibriumSolverOptions fast_dr;
    fast_dr.dr.time_step = 0.02;
    add("dr", "dr (dt 0.02)", fast_dr, fast_dr.dr.residual_tolerance);
    const size_t newton_row = rows.size();  // the reference answers
    add("newton", "newton", defaults, defaults.newton.residual_tolerance);
    if (std::find(names.begin(), names.end(), "ceres") != names.end()) {
      add("ceres", "ceres", defaults, defaults.ceres.residual_tolerance);
    }
    MujocoSettler model(structure, args.mujoco);
    {
      SolverRow row;
      row.name = "mujoco";
      row.label = std::string("mujoco ") + ToString(args.mujoco.integrator);
      row.tolerance = args.mujoco.force_tolerance;
      rows.push_back(std::move(row));
    }

    // Solve everything, sample by sample (solvers interleaved, so a slow spell of a shared
    // machine hits them alike).
    for (size_t k = 0; k < forces.size(); ++k) {
      for (SolverRow& row : rows) {
        Outcome outcome = row.solver ? SolveToolkit(*row.solver, structure, forces[k], args.repeat)
                                     : SolveMujoco(&model, forces[k], args.repeat);
        if (outcome.positions.cols() == structure.num_nodes()) {
          outcome.residual = MaxResidualForce(structure, outcome.positions, forces[k]);
          if (outcome.converged) outcome.score = Score(structure, outcome.positions);
        }
        row.outcomes.push_back(std::move(outcome));
      }
    }

    // Agreement with Newton, and the zero-force closed form.
    const bool ball = args.structure == "ball";
    const bool prism = !ball;  // MakeStructure accepts nothing else
    const double octahedron_cable = std::sqrt(6.0) / 4.0 * structure.rod(0).length;
    const Positions octahedron = ball ? ExpandedOctahedron(structure) : Positions();
    for (SolverRow& row : rows) {
      for (size_t k = 0; k < forces.size(); ++k) {
        Outcome& o = row.outcomes[k];
        const Outcome& reference = rows[newton_row].outcomes[k];
        if (!o.converged) continue;
        if (reference.converged) {
          o.deviation = AlignedMaxDistance(reference.positions, o.positions);
          o.score_difference = std::abs(o.score - reference.score);
        }
        if (k == 0 && ball) {
          o.cable_error =
              (CableLengths(structure, o.positions).array() - octahedron_cable).abs().maxCoeff();
          o.closed_form_deviation = AlignedMaxDistance(octahedron, o.positions);
        } else if (k == 0 && prism) {
          o.closed_form_deviation = PrismTwistError(structure, o.positions);
        }
      }
    }

    std::printf(
        "Peer comparison: %s (%d rods, %d cables), %d random force vectors in [0, %g] N "
        "(seed %u) and the zero-force case; single thread, fastest of %d run(s) each.\n",
        args.structure.c_str(), structure.num_rods(), structure.num_cables(), args.samples,
        args.force_max, args.seed, args.repeat);
    std::printf(
        "MuJoCo %s: %s integrator, dt %g s, free-joint damping %g, gravity 0, contacts "
        "disabled (the model has no contact), cables as tension-only forces (mjcb_passive)"
        "; at rest: residual < %g N and node speeds < %g m/s; max %d steps; model compiled "
        "once in %.2f ms.\n",
        mj_versionString(), ToString(args.mujoco.integrator), args.mujoco.timestep,
        args.mujoco.damping, args.mujoco.force_tolerance, args.mujoco.speed_tolerance,
        args.mujoco.max_steps, 1e3 * model.compile_time_s());
    std::printf(
        "Agreement: vs the Newton answer, largest node distance after rigid alignment "
        "(Kabsch) and |score difference|, over the samples where both converged and the "
        "answers are within %g m (farther: counted as a different equilibrium).\n\n",
        kDifferentEquilibrium);

    // The table over the random samples (1..n).
    nlohmann::json document;
    document["config"] = {
        {"structure", args.structure},
        {"rods", structure.num_rods()},
        {"cables", structure.num_cables()},
        {"samples", args.samples},
        {"seed", args.seed},
        {"force_max_n", args.force_max},
        {"repeat", args.repeat},
        {"mujoco_version", mj_versionString()},
        {"mujoco_integrator", ToString(args.mujoco.integrator)},
        {"mujoco_timestep_s", args.mujoco.timestep},
        {"mujoco_damping", args.mujoco.damping},
        {"mujoco_force_tolerance_n", args.mujoco.force_tolerance},
        {"mujoco_speed_tolerance_m_per_s", args.mujoco.speed_tolerance},
        {"mujoco_max_steps", args.mujoco.max_steps},
        {"mujoco_compile_time_s", model.compile_time_s()},
        {"different_equilibrium_m", kDifferentEquilibrium},
    };
    std::printf("%-22s %8s %9s %10s %10s %10s %7s %8s %9s %10s %10s %6s\n", "solver", "tol_N",
                "converged", "median_us", "p10_us", "p90_us", "x_dr", "med_iter", "us/iter",
                "max_dev_m", "max_dscore", "diff");
    double dr_median_us = kNaN;
    document["solvers"] = nlohmann::json::array();
    for (SolverRow& row : rows) {
      std::vector<double> times_us, iterations, per_iteration, deviations, score_differences;
      int converged = 0, different = 0;
      std::map<std::string, int> terminations;
      for (size_t k = 1; k < forces.size(); ++k) {
        const Outcome& o = row.outcomes[k];
        ++terminations[o.termination];
        if (!o.converged) continue;
        ++converged;
        times_us.push_back(1e6 * o.time_s);
        iterations.push_back(o.iterations);
        if (o.iterations > 0) per_iteration.push_back(1e6 * o.time_s / o.iterations);
        if (std::isnan(o.deviation)) continue;
        if (o.deviation > kDifferentEquilibrium) {
          ++different;
          continue;
        }
        deviations.push_back(o.deviation);
        if (!std::isnan(o.score_difference)) score_differences.push_back(o.score_difference);
      }
      const double median_us = Median(times_us);
      if (&row == &rows.front()) dr_median_us = median_us;
      std::string termination_text;
      for (const auto& [name, count] : terminations) {
        if (name != "converged") termination_text += " " + name + " " + std::to_string(count);
      }
      std::printf(
          "%-22s %8.0e %5d/%-3d %10s %10s %10s %7s %8s %9s %10s %10s %6d%s\n", row.label.c_str(),
          row.tolerance, converged, args.samples, Format("%.1f", median_us).c_str(),
          Format("%.1f", Quantile(times_us, 0.1)).c_str(),
          Format("%.1f", Quantile(times_us, 0.9)).c_str(),
          Format("%.3f", median_us / dr_median_us).c_str(),
          Format("%.0f", Median(iterations)).c_str(), Format("%.2f", Median(per_iteration)).c_str(),
          Format("%.1e", Max(deviations)).c_str(), Format("%.1e", Max(score_differences)).c_str(),
          different, termination_text.c_str());
      nlohmann::json samples = nlohmann::json::array();
      for (size_t k = 0; k < forces.size(); ++k) {
        const Outcome& o = row.outcomes[k];
        samples.push_back({{"sample", k},
                           {"zero_forces", k == 0},
                           {"converged", o.converged},
                           {"termination", o.termination},
                           {"message", o.message},
                           {"time_s", o.time_s},
                           {"iterations", o.iterations},
                           {"residual_n", Number(o.residual)},
                           {"score_m", Number(o.score)},
                           {"deviation_vs_newton_m", Number(o.deviation)},
                           {"score_difference_vs_newton_m", Number(o.score_difference)},
                           {"zero_force_cable_error_m", Number(o.cable_error)},
                           {"zero_force_closed_form_deviation_m", Number(o.closed_form_deviation)},
                           {"mujoco_first_step_below_tolerance",
                            o.first_force_step >= 0 ? nlohmann::json(o.first_force_step)
                                                    : nlohmann::json(nullptr)}});
      }
      document["solvers"].push_back(
          {{"solver", row.name},
           {"label", row.label},
           {"tolerance_n", row.tolerance},
           {"converged", converged},
           {"terminations", terminations},
           {"median_time_s", Number(1e-6 * median_us)},
           {"p10_time_s", Number(1e-6 * Quantile(times_us, 0.1))},
           {"p90_time_s", Number(1e-6 * Quantile(times_us, 0.9))},
           {"time_ratio_vs_dr_paper", Number(median_us / dr_median_us)},
           {"median_iterations", Number(Median(iterations))},
           {"median_time_per_iteration_s", Number(1e-6 * Median(per_iteration))},
           {"max_deviation_vs_newton_m", Number(Max(deviations))},
           {"median_deviation_vs_newton_m", Number(Median(deviations))},
           {"max_score_difference_vs_newton_m", Number(Max(score_differences))},
           {"different_equilibria", different},
           {"samples", samples}});
    }

    // The first failure of each solver, so that none goes unexplained.
    for (const SolverRow& row : rows) {
      for (size_t k = 0; k < forces.size(); ++k) {
        const Outcome& o = row.outcomes[k];
        if (o.converged) continue;
        std::printf("%s: first failure at sample %zu%s after %d iterations: %s\n",
                    row.label.c_str(), k, k == 0 ? " (zero forces)" : "", o.iterations,
                    o.message.c_str());
        break;
      }
    }

    // The zero-force case.
    // The zero-force case against its closed form.
    const double closed_form_tolerance = ball ? kClosedFormTolerance : kTwistTolerance;
    if (ball) {
      std::printf("\nZero forces (closed form: the expanded octahedron, every cable sqrt(6)/4 R0 ="
                  " %.6f m long; closed_err: node distance to it after alignment, m; must be "
                  "<= %g):\n", octahedron_cable, closed_form_tolerance);
    } else {
      std::printf("\nZero forces (closed form: every top node turned from its bottom node by "
                  "90 - 180/n = %g degrees; closed_err: largest twist error, degrees; must be "
                  "<= %g):\n", 90.0 - 180.0 / structure.num_rods(), closed_form_tolerance);
    }
    std::printf("%-22s %10s %10s %8s %12s %11s %10s %10s\n", "solver", "result", "time_us", "iter",
                "cable_err_m", "closed_err", "dev_m", "dscore_m");
    for (const SolverRow& row : rows) {
      const Outcome& o = row.outcomes[0];
      std::printf("%-22s %10s %10.1f %8d %12s %11s %10s %10s\n", row.label.c_str(),
                  o.termination.c_str(), 1e6 * o.time_s, o.iterations,
                  Format("%.1e", o.cable_error).c_str(),
                  Format("%.1e", o.closed_form_deviation).c_str(),
                  Format("%.1e", o.deviation).c_str(), Format("%.1e", o.score_difference).c_str());
      if (!(o.closed_form_deviation <= closed_form_tolerance)) {  // NaN: not converged
        std::printf("FAILED: %s misses the closed-form zero-force equilibrium (%s)\n",
                    row.label.c_str(), o.termination.c_str());
        status = 1;
      }
    }

    if (!args.json.empty()) {
      bench::WriteJsonReport(args.json, document);
    }
  }

  if (!had_log && std::filesystem::exists("MUJOCO_LOG.TXT")) {
    std::printf("FAILED: MuJoCo wrote MUJOCO_LOG.TXT in the working directory\n");
    status = 1;
  }
  return status;
}

}  // namespace
}  // namespace tensegrity

int main(int argc, char** argv) {
  return tensegrity::bench::RunMain("mujoco_benchmark", tensegrity::Main, argc, argv);
}

#endif  // TENSEGRITY_WITH_MUJOCO
