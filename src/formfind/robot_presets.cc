#include "formfind/robot_presets.h"

#include <stdexcept>
#include <utility>

namespace tensegrity {

std::vector<std::string> RobotPresetNames() { return {"six-strut-berkeley"}; }

RobotPreset GetRobotPreset(const std::string& name) {
  if (name == "six-strut-berkeley") {
    // The UC Berkeley rapidly prototyped six-strut robot of the paper (Fig. 1). The paper gives
    // no masses; all three masses are ESTIMATES (docs/masses-and-gravity.md):
    //  - rod: an aluminium tube of 12.7 mm outer diameter and 0.89 mm wall (a stock size; the
    //    12.7 mm diameter is the rods' of this family), 0.69 m long (Table 1), 2700 kg/m³:
    //    π (6.35² − 5.46²) mm² × 0.69 m × 2700 kg/m³ = 0.0615 kg;
    //  - end cap: a 3D-printed cap with its cable eyelets, about 20 g (estimate);
    //  - actuator: a micro linear actuator of the Actuonix L12 class, 40 g in its datasheet (which
    //    actuator the robot carries is not stated in the paper); batteries and electronics are
    //    not included.
    return {.name = name,
            .rod_mass = 0.0615,
            .end_cap_mass = 0.020,
            .actuator_mass = 0.040,
            .gravity = Eigen::Vector3d(0, 0, -9.81),
            .ground_friction = 1.0,
            .sources = "estimates: aluminium tube 12.7 mm x 0.89 mm x 0.69 m (rod 0.0615 kg), "
                       "3D-printed end cap 0.02 kg, Actuonix L12-class actuator 0.04 kg; "
                       "standard gravity 9.81 m/s^2; friction 1 (MuJoCo's default, not measured)"};
  }
  std::string names;
  for (const std::string& n : RobotPresetNames()) names += (names.empty() ? "'" : ", '") + n + "'";
  throw std::invalid_argument("robot '" + name + "': unknown; must be one of " + names);
}

Structure ApplyRobotPreset(const Structure& structure, const std::string& name) {
  const RobotPreset preset = GetRobotPreset(name);
  MassModel mass_model;
  mass_model.end_cap_masses.assign(structure.num_nodes(), preset.end_cap_mass);
  mass_model.actuator_masses.assign(structure.num_cables(), preset.actuator_mass);
  mass_model.gravity = preset.gravity;
  mass_model.ground_friction = preset.ground_friction;
  return structure.WithMasses(std::vector<double>(structure.num_rods(), preset.rod_mass),
                              std::move(mass_model));
}

}  // namespace tensegrity
