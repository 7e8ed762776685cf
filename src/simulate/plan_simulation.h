// A whole plan in MuJoCo: the steps of a locomotion plan (locomotion/planner.h) simulated one
// after another in one MuJoCo model, each ramp starting from the state the engine has at the end
// of the previous step (no reset, no re-placement): the robot settles under gravity on the plan's
// start face with the starting actuation, then for every step the actuation is ramped linearly
// from the previous step's forces to this step's and held until the robot is at rest (or the
// step's time limit), and the face it rests on is compared with the planned landing face.
//
// The plan's world frame: after settling, the 2-D rigid motion that best maps the start face's
// three nodes (ground projections, least squares) onto the plan's start footprint maps the
// simulation's ground plane onto the plan's. Every reported position and heading is in that
// frame. A face's heading is the direction of its first edge (nodes[0] -> nodes[1]) on the ground,
// as the planner's face frames (locomotion/face_graph.h).
//
// The physics (contacts, damping, gravity, node masses, rest and contact thresholds) is the step
// simulation's (step_simulation.h, StepSimulationOptions); time_limit there bounds each step
// (from its ramp's start).
#pragma once

#include <array>
#include <functional>
#include <limits>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "formfind/structure.h"
#include "locomotion/face_graph.h"
#include "locomotion/planner.h"
#include "locomotion/step_library.h"
#include "locomotion/symmetry.h"
#include "simulate/step_simulation.h"

namespace tensegrity {

// One planned step as the simulation needs it.
struct PlannedStepInput {
  Eigen::VectorXd forces;              // the step's actuation, N, one per cable
  std::array<int, 3> support_nodes{};  // the face stood on (the plan's node order)
  std::array<int, 2> tipping_edge{};   // the edge it should tip over
  std::array<int, 3> landing_nodes{};  // the face it should land on (the plan's node order)
  // The plan's CoM ground position (m) and landing-face heading (rad) after the step, world.
  Eigen::Vector2d center_of_mass = Eigen::Vector2d::Zero();
  double heading = 0.0;
};

struct PlanSimulationInput {
  std::array<int, 3> start_nodes{};  // the start face (the plan's node order)
  // The start face's nodes on the ground in the plan's world, m (the plan's start footprint).
  std::array<Eigen::Vector2d, 3> start_footprint;
  Eigen::VectorXd start_actuation;  // N, one per cable; empty: zero actuation
  std::vector<PlannedStepInput> steps;
  Eigen::Vector2d goal = Eigen::Vector2d::Zero();  // world, m
  // Returns false and says why (the item, its value and the rule) when the input does not fit.
  bool IsValid(const Structure& structure, std::string* why) const;
};

// The input for `plan` (reached) on `graph` with each step's forces from `library` mapped onto
// its (face, edge) (locomotion::StepForces). Throws std::invalid_argument when a step's class has
// no step in the library.
PlanSimulationInput PlanSimulationInputOf(const locomotion::FaceGraph& graph,
                                          const locomotion::SymmetryGroup& group,
                                          const std::vector<locomotion::TransitionClass>& classes,
                                          const locomotion::StepLibrary& library,
                                          const locomotion::Plan& plan);

struct PlanSimulationOptions {
  // The physics and thresholds of every step (time_limit: per step from its ramp's start).
  StepSimulationOptions step;
  // Stop after the first step that does not land on its planned face (the next steps' forces are
  // for faces the robot is not on).
  bool stop_at_first_miss = true;
  // The controller stops the ramp at the tipping point: once the CoM's ground projection leaves
  // the support triangle (crosses one of its edges), the actuation is held at its value then
  // instead of going on to the step's forces, so the robot rolls and lands with (about) the
  // tipping-point shape, the shape the landing prediction rolls (step/step_check.h). Off: every
  // ramp goes to the step's forces.
  bool hold_at_tipping = true;
  // Closed loop (optional): after every step that landed as planned, called with the face it
  // stands on (the plan's node order), its simulated CoM ground position (world, m) and heading
  // (rad); it returns false when it finds no plan, else the steps from there to the goal (empty:
  // there), which replace the rest of the plan. Empty: the plan as given (open loop).
  std::function<bool(const std::array<int, 3>& face, const Eigen::Vector2d& center_of_mass,
                     double heading, std::vector<PlannedStepInput>* steps)>
      replan;
  // After the lift-off the actuation goes linearly back to the plan's starting actuation in this
  // time (s, finite), so that the robot lands and rests on the new face in its rest shape and the
  // next ramp starts from there; < 0: no relaxing (the actuation stays as the ramp leaves it).
  // Needed: a library step's tipping-point shape, rolled onto its landing face, can have its CoM
  // outside that face (the six-strut's closed -> open step by 1.8 cm), so holding it rolls on.
  double relax_time = 0.2;
  // The deepest MuJoCo contact (rod into ground or rod into rod, m) a step's simulated path is
  // trusted with, as DynamicsVerificationOptions::max_penetration (simulate/step_verification.h):
  // beyond it the contact model is too soft for the robot's weight. NaN: the thinnest rod's
  // radius; else finite and > 0.
  double max_penetration = std::numeric_limits<double>::quiet_NaN();
  bool IsValid(std::string* why) const;
};

struct SimulatedStep {
  StepSimulationTermination termination = StepSimulationTermination::kUnstable;
  std::array<int, 2> tipping_edge{-1, -1};   // support nodes still down at the first lift-off
  std::array<int, 3> rest_face_nodes{-1, -1, -1};  // the three lowest contact nodes, sorted
  bool tipped_over_planned_edge = false;
  int contacts = 0;  // nodes touching the ground at the end
  // Rests on exactly the planned landing face: its three nodes, and they alone, touch the ground.
  bool landed_as_planned = false;
  double lift_time = std::numeric_limits<double>::quiet_NaN();  // s from the step's ramp start
  // When the CoM's ground projection first left the support triangle (s from the step's ramp
  // start) and the ramp fraction then (0: the previous forces, 1: the step's).
  double tipping_time = std::numeric_limits<double>::quiet_NaN();
  double tipping_fraction = std::numeric_limits<double>::quiet_NaN();
  // The actuation at the end of the step (the next ramp's start), N, one per cable.
  Eigen::VectorXd end_actuation;
  double rest_time = std::numeric_limits<double>::quiet_NaN();  // s from the step's ramp start
  // At rest, in the plan's world: the CoM's ground position (m) and the landing face's heading
  // (rad; NaN when it did not land as planned), and their differences from the plan.
  Eigen::Vector2d center_of_mass = Eigen::Vector2d::Constant(std::numeric_limits<double>::quiet_NaN());
  double heading = std::numeric_limits<double>::quiet_NaN();
  double position_error = std::numeric_limits<double>::quiet_NaN();  // m
  double heading_error = std::numeric_limits<double>::quiet_NaN();   // rad, in (−π, π]
  double max_rod_penetration = 0.0;     // m, during the step (its ramp, hold and landing)
  double max_ground_penetration = 0.0;  // m, deepest rod-ground contact during the step
  // Both within the limit (PlanSimulationResult::max_penetration).
  bool contacts_hold = true;
};

enum class PlanSimulationTermination {
  kCompleted,       // every step simulated (landed as planned or not)
  kMissed,          // stopped after a step that did not land as planned (stop_at_first_miss)
  kStepNotAtRest,   // a step's time limit came before rest
  kUnstable,        // MuJoCo warned or the state became non-finite
  kStartNotAtRest,  // the start did not settle on its face
};
const char* ToString(PlanSimulationTermination termination);

struct PlanSimulationResult {
  PlanSimulationTermination termination = PlanSimulationTermination::kStartNotAtRest;
  std::string message;
  // 2-D alignment residual of the settled start face onto the start footprint, m (largest).
  double alignment_residual = std::numeric_limits<double>::quiet_NaN();
  std::vector<SimulatedStep> steps;  // the simulated ones, in plan order
  // The plan's steps (with replanning: the first ones as simulated, then the last replanning's).
  std::vector<PlannedStepInput> plan;
  int planned_steps = 0;       // the plan's steps (with replanning: as last replanned)
  int landed_as_planned = 0;  // steps that landed on their planned face
  // The CoM's ground position at the end (world, m) and its distance to the goal (m).
  Eigen::Vector2d final_center_of_mass = Eigen::Vector2d::Constant(std::numeric_limits<double>::quiet_NaN());
  double final_error = std::numeric_limits<double>::quiet_NaN();
  // The contact limit used (m: options.max_penetration, or the thinnest rod's radius), the
  // deepest rod-rod and rod-ground contacts over the simulated steps (m; settling not included,
  // as in the step simulation) and whether every simulated step's contacts are within the limit
  // (a step beyond it may still land as planned: its path is not trusted).
  double max_penetration = std::numeric_limits<double>::quiet_NaN();
  double max_rod_penetration = 0.0;
  double max_ground_penetration = 0.0;
  bool contacts_hold = true;
  int steps_beyond_penetration = 0;  // simulated steps whose contacts exceed the limit
  // Samples every options.step.sample_interval from the first ramp's start: time (s), the CoM's
  // ground position (world, m) and the index of the step under way.
  std::vector<double> sample_times;
  std::vector<Eigen::Vector2d> center_of_mass_path;
  std::vector<int> sample_step;
  double simulated_time = 0.0;  // s, settling included
  double wall_time_s = std::numeric_limits<double>::quiet_NaN();
  std::string BriefReport() const;
};

// Simulates `input` on `structure` (see the file comment). Throws std::invalid_argument for
// invalid options or input (forces of the wrong size or out of the actuator rules, node indices
// out of range, non-finite positions). Not at rest, a miss or instability are terminations.
PlanSimulationResult SimulatePlan(const Structure& structure, const PlanSimulationInput& input,
                                  const PlanSimulationOptions& options = {});

}  // namespace tensegrity
