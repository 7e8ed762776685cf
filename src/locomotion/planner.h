// The step planner: the shortest sequence of rigid rolls that brings the robot's centre of mass
// from a start (face, ground position, heading) to within a tolerance of a goal point on flat
// ground.
//
// Choice: A* over (face, pose) with unit cost per step. Every roll from face f over edge e moves
// the face's ground frame by a fixed planar motion known in f's frame (FaceGraph::rolls), so a
// state's successors are exact; the states are continuous, and two states whose face agrees and
// whose pose agrees to within `position_resolution` and `heading_resolution` are taken as one
// (a map from state to the fewest steps found), which keeps the search finite; it is a pruning
// at that resolution, not an exact identity.
// Heuristic: the fewest steps that could cover d − tol (d: the CoM's distance to the goal, tol the
// tolerance), from reach[n], the farthest the CoM moves in any sequence of at most n <= 8 rolls
// from any face, chained in blocks of 8 (triangle inequality). It is admissible, and much tighter
// than the plain ceil((d − tol) / L) with L the longest single roll, because rolls zigzag: with
// the plain bound a 10 m plan did not finish in 200 000 expansions, with this one it takes about
// 5 000. It is not consistent, so a state reached in fewer steps is reopened; the first goal
// state taken off the queue is then a shortest plan (tests check it against breadth-first
// search). Ties go to the smaller distance, then to the earlier state: plans are deterministic.
// The default tolerance is half the longest roll (half a step: a robot that moves a step at a
// time cannot promise better); that some reachable CoM position lies within it of every goal is
// not guaranteed for every structure, so the search stops with kExpansionLimit when it gives up.
#pragma once

#include <array>
#include <limits>
#include <vector>

#include <Eigen/Core>

#include "locomotion/face_graph.h"

namespace tensegrity::locomotion {

struct PlanOptions {
  int start_face = -1;  // hull face the robot stands on; -1: the first closed face (else face 0)
  Eigen::Vector2d start_position = Eigen::Vector2d::Zero();  // CoM ground position, m
  double start_heading = 0.0;  // rad: the start face's frame x axis against the world x axis
  Eigen::Vector2d goal = Eigen::Vector2d::Zero();  // m, world ground coordinates, finite
  // Stop when the CoM is this close to the goal, m, > 0; NaN: half the longest roll.
  double tolerance = std::numeric_limits<double>::quiet_NaN();
  int max_expansions = 200000;         // A* states expanded before giving up, >= 1
  double position_resolution = 1e-4;   // m, > 0: poses closer than this are one state
  double heading_resolution = 1e-4;    // rad, > 0
  // Checks against `graph`; false with a message naming the field, value and rule.
  bool IsValid(const FaceGraph& graph, std::string* why) const;
};

// The goal `distance` m from `from` along `direction_rad` (world, counterclockwise from x).
// Throws std::invalid_argument for non-finite values or a negative distance.
Eigen::Vector2d GoalFromDirection(const Eigen::Vector2d& from, double direction_rad, double distance);

enum class PlanTermination {
  kReached,         // the CoM ends within the tolerance of the goal (also with no steps)
  kExpansionLimit,  // max_expansions reached first; the steps are empty
};
const char* ToString(PlanTermination termination);

// A robot state: standing on `face` with that face's ground frame at `pose` in the world.
struct RobotState {
  int face = -1;
  Pose2 pose;  // pose.translation is the CoM's ground position, m
};

struct PlannedStep {
  int face = -1, edge = -1;  // the face stood on and the edge tipped over
  int landing_face = -1;
  bool from_closed = false, to_closed = false;
  RobotState before, after;
  // The landing face's three nodes on the ground after the step, world m (its footprint).
  std::array<Eigen::Vector2d, 3> footprint;
};

struct Plan {
  PlanTermination termination = PlanTermination::kExpansionLimit;
  RobotState start;
  std::array<Eigen::Vector2d, 3> start_footprint;
  Eigen::Vector2d goal = Eigen::Vector2d::Zero();
  double tolerance = std::numeric_limits<double>::quiet_NaN();  // m, the one used
  double longest_roll = std::numeric_limits<double>::quiet_NaN();  // m
  std::vector<PlannedStep> steps;
  int expansions = 0;
  // Distance of the final CoM to the goal, m (NaN when not reached).
  double final_error = std::numeric_limits<double>::quiet_NaN();
};

// The ground footprint (world m) of `state`'s support face.
std::array<Eigen::Vector2d, 3> Footprint(const FaceGraph& graph, const RobotState& state);

// Plans (see the file comment). Throws std::invalid_argument when the options are invalid
// (a non-finite goal names the value and the rule).
Plan PlanSteps(const FaceGraph& graph, const PlanOptions& options);

}  // namespace tensegrity::locomotion
