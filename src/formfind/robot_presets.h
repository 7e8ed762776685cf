// Named robots: the masses, gravity and ground friction of a physical robot, applied to a
// structure (docs/masses-and-gravity.md says where every number comes from). The paper's own
// reproduction uses none of them: its model is weightless.
#pragma once

#include <string>
#include <vector>

#include <Eigen/Core>

#include "formfind/structure.h"

namespace tensegrity {

// The physical parameters of one robot. Every field is documented with its source; estimates say so.
struct RobotPreset {
  std::string name;               // registry name ("six-strut-berkeley")
  double rod_mass = 0;            // kg per rod (uniform along it), > 0
  double end_cap_mass = 0;        // kg at every node, >= 0
  double actuator_mass = 0;       // kg per cable (one actuator at its middle), >= 0
  Eigen::Vector3d gravity = Eigen::Vector3d::Zero();  // m/s²
  double ground_friction = 1.0;   // Coulomb coefficient, >= 0
  std::string sources;            // one line: where the numbers come from
};

// The names of the presets, for --help: "six-strut-berkeley".
std::vector<std::string> RobotPresetNames();

// The preset called `name`. Throws std::invalid_argument for an unknown name, listing the valid ones.
RobotPreset GetRobotPreset(const std::string& name);

// `structure` with the preset's rod mass on every rod and its end caps, actuators, gravity and
// friction as the mass model. Rod lengths, radii and cables are unchanged. Throws
// std::invalid_argument for an unknown name.
Structure ApplyRobotPreset(const Structure& structure, const std::string& name);

}  // namespace tensegrity
