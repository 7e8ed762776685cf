// The robot as a stand-alone MuJoCo XML (MJCF) file that loads in a user's own MuJoCo (2.2 or
// later) without this toolkit: the step simulation's model (step_simulation.h: capsule rods with
// their masses, point masses at the nodes, slide + ball joints, ground, contacts, gravity) with the
// cables as MuJoCo tendons between the node sites, each driven by two actuators that together give
// the toolkit's tension-only cable law T = F^a + k max(l − l0, 0) (formfind/statics.h):
//   "actuation<c>": a motor on tendon c with gear −1 (ctrl = F^a, N: a tension), ctrlrange
//                   [0, max_actuation];
//   "elastic<c>":   a general actuator with an affine bias k l0 − k l (force along the tendon, so
//                   negative is a tension) clamped to [−kMaxElasticForce, 0] (forcelimited): the
//                   elastic part, which pushes never.
// (A MuJoCo 2.2 tendon spring is two-sided: it would push when the cable is slack.) Each tendon
// carries the cable's damping (CableDampingCoefficients), which MuJoCo applies also while the
// cable is slack: the rest states agree, the motions differ slightly. A keyframe
// "step" sets ctrl to the exported actuation (mj_resetDataKeyframe(m, d, 0)); the pose in the file
// is the weightless equilibrium of that actuation, placed on the support face.
#pragma once

#include <string>

#include <Eigen/Core>

#include "formfind/structure.h"
#include "simulate/step_simulation.h"

namespace tensegrity {

// The largest elastic cable force the exported actuators can apply, N.
inline constexpr double kMaxElasticForce = 1e6;

struct MjcfExportOptions {
  // The physics: gravity, friction, masses, time step, contacts, damping (its ramp, rest and
  // sampling fields do not apply); start_positions, when given, is the shape written (else the
  // weightless equilibrium of the actuation by dynamic relaxation).
  StepSimulationOptions physics;
  // The closed face the robot stands on in the file (index into closed_faces()).
  int support_face = 0;
  // Upper end of each actuation motor's ctrlrange, N, > 0 (the search's default f_max).
  double max_actuation = 45.0;
  bool IsValid(std::string* why) const;
};

// The MJCF text of `structure` under `actuation` (N, one per cable). Throws std::invalid_argument
// for invalid options or actuation, or a face that is not a support face of the shape, and
// std::runtime_error when the weightless equilibrium is not found.
std::string ExportMjcf(const Structure& structure, const Eigen::VectorXd& actuation,
                       const MjcfExportOptions& options = {});

}  // namespace tensegrity
