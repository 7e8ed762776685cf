#include "simulate/mjcf_export.h"

#include <algorithm>
#include <cmath>
#include <sstream>
#include <stdexcept>

#include "formfind/dynamic_relaxation.h"
#include "formfind/statics.h"

namespace tensegrity {

bool MjcfExportOptions::IsValid(std::string* why) const {
  if (!physics.IsValid(why)) return false;
  if (!(std::isfinite(max_actuation) && max_actuation > 0)) {
    if (why != nullptr) *why = "max_actuation = " + MjcfNumber(max_actuation) + " N; must be finite and > 0";
    return false;
  }
  return true;
}

std::string ExportMjcf(const Structure& structure, const Eigen::VectorXd& actuation,
                       const MjcfExportOptions& options) {
  std::string why;
  if (!options.IsValid(&why)) throw std::invalid_argument("MJCF export: " + why);
  ValidateActuation(structure, actuation);
  Positions shape = options.physics.start_positions;
  if (shape.size() == 0) {
    const DynamicRelaxation dr({.time_step = 0.02});
    const EquilibriumResult equilibrium = dr.Solve(structure, actuation);
    if (!equilibrium.converged()) {
      throw std::runtime_error("MJCF export: the weightless equilibrium of the actuation was not found: " +
                               equilibrium.BriefReport());
    }
    shape = equilibrium.positions;
  }
  const Positions pose =
      PlaceOnFace(structure, shape, options.support_face, options.physics.node_masses);
  for (int i = 0; i < structure.num_nodes(); ++i) {
    const Rod& rod = structure.rod(structure.RodOfNode(i));
    const double radius = rod.radius > 0 ? rod.radius : 1e-3 * rod.length;
    if (pose(2, i) < radius - 1e-9) {
      throw std::invalid_argument("MJCF export: face " + std::to_string(options.support_face) +
                                  " is not a support face of the shape: node " + std::to_string(i) +
                                  " would be below the ground");
    }
  }
  std::string xml = MujocoModelXml(structure, pose, StepModelOptions(options.physics));

  const double ctrl_max = std::max(options.max_actuation, actuation.size() ? actuation.maxCoeff() : 0.0);
  const Eigen::VectorXd damping =
      CableDampingCoefficients(structure, StepModelOptions(options.physics));
  std::ostringstream cables;
  cables << "  <tendon>\n";
  for (int c = 0; c < structure.num_cables(); ++c) {
    const Cable& cable = structure.cable(c);
    cables << "    <spatial name=\"cable" << c << "\" width=\"0.002\" damping=\""
           << MjcfNumber(damping[c]) << "\">\n"
           << "      <site site=\"node" << cable.node_a << "\"/>\n"
           << "      <site site=\"node" << cable.node_b << "\"/>\n"
           << "    </spatial>\n";
  }
  cables << "  </tendon>\n  <actuator>\n";
  for (int c = 0; c < structure.num_cables(); ++c) {
    cables << "    <motor name=\"actuation" << c << "\" tendon=\"cable" << c
           << "\" gear=\"-1\" ctrllimited=\"true\" ctrlrange=\"0 " << MjcfNumber(ctrl_max)
           << "\"/>\n";
  }
  for (int c = 0; c < structure.num_cables(); ++c) {
    const Cable& cable = structure.cable(c);
    cables << "    <general name=\"elastic" << c << "\" tendon=\"cable" << c
           << "\" gaintype=\"fixed\" gainprm=\"0\" biastype=\"affine\" biasprm=\""
           << MjcfNumber(cable.stiffness * cable.rest_length) << " "
           << MjcfNumber(-cable.stiffness) << " 0\" forcelimited=\"true\" forcerange=\""
           << MjcfNumber(-kMaxElasticForce) << " 0\"/>\n";
  }
  cables << "  </actuator>\n  <keyframe>\n    <key name=\"step\" ctrl=\"";
  for (int c = 0; c < structure.num_cables(); ++c) cables << MjcfNumber(actuation[c]) << " ";
  for (int c = 0; c < structure.num_cables(); ++c) cables << (c + 1 < structure.num_cables() ? "0 " : "0");
  cables << "\"/>\n  </keyframe>\n";

  std::ostringstream header;
  header << "<mujoco model=\"tensegrity\">\n"
         << "  <!-- Written by `tensegrity export --format mjcf` (src/simulate/mjcf_export.h): "
         << structure.num_rods() << " rods as capsules, " << structure.num_cables()
         << " cables as tendons; each cable's tension is actuator actuation<c> (ctrl = actuation"
            " force, N) plus the tension-only elastic actuator elastic<c> (k max(l - l0, 0)). "
            "Load keyframe \"step\" (mj_resetDataKeyframe(m, d, 0)) for the exported actuation."
            " Standing on closed face "
         << options.support_face << ". -->\n";
  const std::string opening = "<mujoco model=\"tensegrity\">\n";
  xml.replace(0, opening.size(), header.str());
  const std::string closing = "</mujoco>\n";
  xml.insert(xml.size() - closing.size(), cables.str());
  return xml;
}

}  // namespace tensegrity
