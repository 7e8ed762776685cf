// Does the step roll? One step of a tensegrity robot simulated with MuJoCo (mujoco_model.h): the
// robot at rest on its support face under gravity with the starting actuation, the actuation
// ramped linearly to the step's, then held until the robot is at rest or a time limit.
//
// The model: rods as capsules (formfind/structure.h: mass uniform along the rod, radius) with
// optional point masses at the nodes, each rod on three slide joints and a ball joint (MuJoCo 2.2's
// free joint has one damping value for translation and rotation), damped in proportion to its mass
// and moment of inertia (a fixed coefficient makes light rods unstable); rod–rod and rod–ground
// contact with a stiffer contact than MuJoCo's default (which lets rods pass ~11 mm into each
// other); ground friction; tension-only cables F^a_c + k_c max(l_c − l0_c, 0) (formfind/statics.h)
// applied as forces between the nodes. Cables do not collide with anything.
//
// The start: the weightless equilibrium of the starting actuation (dynamic relaxation, or given),
// turned so that the support face's plane is the ground with the rest of the robot above it, its
// three nodes at the height of their rods' radius (the capsules touch the ground), the centre of
// mass above the origin; then settled under gravity with the starting actuation held until at rest.
// Time 0 of every reported time is the start of the ramp.
//
// A node touches the ground when its height is at most its rod's radius + contact_height. The robot
// is at rest when every node is slower than rest_speed and the kinetic energy per kg is below
// rest_kinetic_energy_per_kg for rest_duration in a row (after the ramp). It has tipped when it
// comes to rest (or the time limit ends the run) without all three support-face nodes touching the
// ground; the tipping edge is the two support-face nodes lowest when a support-face node first rose
// lift_height above its contact height, and the tipping time is the last time before that the
// centre of mass's ground projection crossed that edge's line (outward).
#pragma once

#include <array>
#include <limits>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "formfind/structure.h"
#include "simulate/mujoco_model.h"

namespace tensegrity {

struct StepSimulationOptions {
  // Duration of the linear ramp from the starting actuation to the step's, s, >= 0.
  double ramp_time = 2.0;
  // Longest simulated time after the ramp starts before the run stops (kTimeLimit), s, > ramp_time.
  double time_limit = 30.0;
  // Longest settling under the starting actuation before the ramp, s, > 0.
  double settle_time_limit = 10.0;
  // Gravitational acceleration (−z), m/s², finite, >= 0.
  double gravity = 9.81;
  // Coulomb friction between rods and the ground, >= 0.
  double ground_friction = 1.0;
  // Coulomb friction between rods, >= 0 (MuJoCo's default).
  double rod_friction = 1.0;
  // Point masses at the nodes (end caps, lumped actuators), kg, one per node, finite, >= 0; empty:
  // none.
  std::vector<double> node_masses;
  // MuJoCo integrator and time step, s, > 0 (see BENCHMARKS.md for the speed/accuracy trade-off).
  MujocoIntegrator integrator = MujocoIntegrator::kEuler;
  double time_step = 0.002;
  // Contact softness (MuJoCo solref): time constant, s, > 0, and damping ratio, > 0.
  double contact_time_constant = 0.004;
  double contact_damping_ratio = 1.0;
  // Constraint solver iterations per step, >= 1.
  int solver_iterations = 50;
  // Viscous damping rates of each rod's translation and rotation (coefficient / mass and
  // coefficient / moment of inertia), 1/s, finite, >= 0.
  double translational_damping_rate = 1.0;
  double rotational_damping_rate = 1.0;
  // Damping inside the taut cables, fraction of critical (mujoco_model.h), finite, >= 0.
  double cable_damping_ratio = 1.0;
  // A node touches the ground when at most this above its rod's radius, m, > 0.
  double contact_height = 0.002;
  // A support-face node this far above its contact height has lifted off, m, > 0.
  double lift_height = 0.01;
  // At rest: every node slower than this, m/s, > 0 ...
  double rest_speed = 1e-3;
  // ... the kinetic energy per kg of the robot below this, J/kg, > 0 ...
  double rest_kinetic_energy_per_kg = 1e-6;
  // ... for this long in a row, s, > 0.
  double rest_duration = 0.5;
  // Interval of the recorded samples (centre-of-mass path, node positions), s, > 0.
  double sample_interval = 0.02;
  // The predicted landing face (three node indices, any order), compared with the face the robot
  // comes to rest on; none: not compared.
  std::optional<std::array<int, 3>> predicted_face;
  // The start shape (3 × #nodes, m, rods at their lengths): the weightless equilibrium of the
  // starting actuation; empty: computed by dynamic relaxation (formfind/dynamic_relaxation.h).
  Positions start_positions;
  // Returns false and says why (the field, its value and the rule) when an option is invalid.
  bool IsValid(std::string* why) const;
};

// Why the simulation stopped.
enum class StepSimulationTermination {
  kAtRest,          // at rest after the ramp
  kTimeLimit,       // time_limit reached before the robot came to rest
  kUnstable,        // MuJoCo warned (or the state became non-finite): the result is not valid
  kStartNotAtRest,  // the start shape could not be found or placed, or it did not settle on its
                    // support face under the starting actuation (see message)
};
const char* ToString(StepSimulationTermination termination);

struct StepSimulationResult {
  StepSimulationTermination termination = StepSimulationTermination::kStartNotAtRest;
  std::string message;  // one human-readable line
  // A MuJoCo warning or a non-finite state is a failure: nothing below is valid then.
  bool valid() const {
    return termination == StepSimulationTermination::kAtRest ||
           termination == StepSimulationTermination::kTimeLimit;
  }

  int support_face = -1;                 // the closed face it started on (index)
  std::array<int, 3> support_nodes{-1, -1, -1};  // its nodes
  double settle_time = std::numeric_limits<double>::quiet_NaN();  // settling before the ramp, s

  bool tipped = false;                   // left the support face (see the file comment)
  std::array<int, 2> tipping_edge{-1, -1};  // the edge it tipped over (nodes); -1: not tipped
  double tipping_time = std::numeric_limits<double>::quiet_NaN();  // s from the ramp start
  double lift_time = std::numeric_limits<double>::quiet_NaN();     // first lift-off, s
  // The first node outside the support face to touch the ground after the lift-off (-1: none),
  // when, and the face it lands on first: the tipping edge's two nodes and it (sorted).
  int touchdown_node = -1;
  double touchdown_time = std::numeric_limits<double>::quiet_NaN();  // s from the ramp start
  std::array<int, 3> touchdown_face_nodes{-1, -1, -1};

  // At the end (at rest, or when the time limit stopped the run):
  double rest_time = std::numeric_limits<double>::quiet_NaN();  // s from the ramp start; NaN: not at rest
  std::vector<int> contact_nodes;        // nodes touching the ground, lowest first
  std::array<int, 3> rest_face_nodes{-1, -1, -1};  // the three lowest of them (the support triangle)
  int rest_face = -1;                    // the closed face with those nodes; -1: an open triangle
  std::vector<int> faces_on_ground;      // closed faces with all three nodes touching the ground
  // When options.predicted_face is given: whether the robot rests on it (its three nodes the only
  // ones touching the ground), and whether it touched down on it first.
  std::optional<bool> landed_on_predicted_face;
  std::optional<bool> touched_down_on_predicted_face;
  double rest_height = std::numeric_limits<double>::quiet_NaN();  // highest node's height, m
  double rest_center_of_mass_height = std::numeric_limits<double>::quiet_NaN();  // m
  Positions final_positions;             // 3 × #nodes, m

  double max_rod_penetration = 0.0;      // deepest rod–rod contact over the run, m
  double max_ground_penetration = 0.0;   // deepest rod–ground contact over the run, m
  double simulated_time = 0.0;           // s simulated, settling included
  int steps = 0;                         // MuJoCo steps, settling included
  double wall_time_s = std::numeric_limits<double>::quiet_NaN();

  // Samples every options.sample_interval from the ramp start (and the last state):
  std::vector<double> sample_times;                 // s
  std::vector<Eigen::Vector3d> center_of_mass_path;  // m
  std::vector<Positions> node_positions;            // 3 × #nodes each, m (heights: row 2)
  std::vector<double> sample_actuation_fraction;    // 0 at the start actuation, 1 at the step's

  std::string BriefReport() const;
};

// Whether a robot whose nodes `contact_nodes` touch the ground rests on the triangle `face`: its
// three nodes are those contacts, and they alone (a robot folded flat, or lying across an edge on
// four or more contacts, rests on no face).
bool RestsOnlyOn(const std::vector<int>& contact_nodes, const std::array<int, 3>& face);

// The deepest MuJoCo contact (m) a simulation of `structure` is trusted with: `max_penetration`,
// or where that is NaN the thinnest rod's radius (a rod sunk deeper than that is inside the
// ground or another rod). The limit of `--verify dynamics` and of the plan simulation.
double PenetrationLimit(const Structure& structure, double max_penetration);

// Simulates one step of `structure` standing on closed face `support_face` (index into
// structure.closed_faces()): actuation from `start_actuation` to `step_actuation` (N, one per
// cable each). Throws std::invalid_argument for invalid options, actuation (ValidateActuation),
// a face that does not exist, or node masses of the wrong length. Not thread-safe for one result,
// but calls on different threads are independent.
StepSimulationResult SimulateStep(const Structure& structure, const Eigen::VectorXd& start_actuation,
                                  const Eigen::VectorXd& step_actuation, int support_face,
                                  const StepSimulationOptions& options = {});

// The start shape turned and moved onto the ground on `support_face`, as SimulateStep places it
// (3 × #nodes, m). Throws std::invalid_argument for a bad face or shape.
Positions PlaceOnFace(const Structure& structure, const Positions& shape, int support_face,
                      const std::vector<double>& node_masses = {});

// The same for any triangle of nodes (an open hull face too; `nodes`: three node indices). Throws
// std::invalid_argument for a node out of range, a degenerate triangle or a bad shape.
Positions PlaceOnTriangle(const Structure& structure, const Positions& shape,
                          const std::array<int, 3>& nodes,
                          const std::vector<double>& node_masses = {});

// The MuJoCo model options SimulateStep uses for `options` (also what the MJCF export writes).
MujocoModelOptions StepModelOptions(const StepSimulationOptions& options);

}  // namespace tensegrity
