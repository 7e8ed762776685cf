#include "simulate/step_verification.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <set>
#include <sstream>
#include <stdexcept>

#include "formfind/dynamic_relaxation.h"
#include "formfind/evaluation.h"
#include "formfind/internal/format.h"
#include "formfind/statics.h"

namespace tensegrity {
namespace {

std::array<int, 3> Sorted(std::array<int, 3> t) {
  std::sort(t.begin(), t.end());
  return t;
}

std::array<int, 2> EdgeNodes(const Structure& structure, int face, int edge) {
  const Face& f = structure.closed_faces()[face];
  const int a = f.nodes[edge], b = f.nodes[(edge + 1) % 3];
  return {std::min(a, b), std::max(a, b)};
}

std::string TriangleText(const std::array<int, 3>& t) {
  std::ostringstream os;
  os << "(" << t[0] << ", " << t[1] << ", " << t[2] << ")";
  return os.str();
}

// Tips or not as predicted, over the predicted edge when both tip.
bool TippingHolds(const StepSimulationResult& simulation, bool tips, const std::array<int, 2>& edge) {
  if (simulation.tipped != tips) return false;
  return !tips || simulation.tipping_edge == edge;
}

}  // namespace

bool DynamicsVerificationOptions::IsValid(std::string* why) const {
  if (!simulation.IsValid(why)) return false;
  if (!viability.IsValid(why)) return false;
  MomentumLandingOptions roll = momentum;
  roll.gravity = 9.81;  // the simulation's replaces it (checked there)
  if (!roll.IsValid(why)) return false;
  if (!(min_rest_height_ratio >= 0 && min_rest_height_ratio <= 1)) {
    if (why) *why = "verification: min_rest_height_ratio = " + internal::FormatNumber(min_rest_height_ratio, 4) + "; must be in [0, 1]";
    return false;
  }
  if (!std::isnan(max_penetration) && !(std::isfinite(max_penetration) && max_penetration > 0)) {
    if (why) *why = "verification: max_penetration = " + internal::FormatNumber(max_penetration, 4) + " m; must be NaN (the thinnest rod's radius) or finite and > 0";
    return false;
  }
  return true;
}

std::string DynamicsVerification::BriefReport() const {
  std::ostringstream os;
  os << (passed ? "dynamics verified" : "dynamics not verified: ");
  for (size_t k = 0; k < failures.size(); ++k) os << (k ? "; " : "") << failures[k];
  os << " | simulated: " << (simulation.tipped ? "tipped" : "did not tip");
  if (simulation.tipped) {
    os << " over (" << simulation.tipping_edge[0] << ", " << simulation.tipping_edge[1] << ")";
  }
  os << ", rests on " << TriangleText(simulation.rest_face_nodes)
     << (standing_at_rest ? ", standing" : ", not standing") << " | predicted: "
     << (prediction.edge[0] >= 0 ? "tips" : "stays") << ", rests on "
     << TriangleText(prediction.rest_nodes) << (prediction.viability.viable ? ", viable" : ", not viable");
  if (prediction.momentum_landing) {
    os << " (momentum-aware: touches down on " << TriangleText(prediction.quasi_static_rest_nodes)
       << ", " << prediction.momentum_landing->faces_passed << " face(s) rolled over)";
  }
  return os.str();
}

std::vector<double> SimulationPointMasses(const Structure& structure) {
  Eigen::VectorXd masses = NodeMasses(structure);
  for (const Rod& rod : structure.rods()) {
    masses[rod.node_a] -= 0.5 * rod.mass;
    masses[rod.node_b] -= 0.5 * rod.mass;
  }
  masses = masses.cwiseMax(0.0);  // rounding of the subtraction
  if (masses.size() == 0 || masses.maxCoeff() <= 1e-12 * structure.total_mass()) return {};
  return std::vector<double>(masses.data(), masses.data() + masses.size());
}

DynamicsVerification VerifyStepDynamics(const Structure& structure,
                                        const Eigen::VectorXd& start_actuation,
                                        const Eigen::VectorXd& step_actuation, int support_face,
                                        const DynamicsVerificationOptions& options) {
  std::string why;
  if (!options.IsValid(&why)) throw std::invalid_argument(why);
  ValidateActuation(structure, start_actuation);
  ValidateActuation(structure, step_actuation);
  const int faces = static_cast<int>(structure.closed_faces().size());
  if (support_face < 0 || support_face >= faces) {
    throw std::invalid_argument("verification: support_face = " + std::to_string(support_face) +
                                "; must be in [0, " + std::to_string(faces - 1) + "]");
  }
  for (const Positions* p : {&options.step_positions, &options.tipping_positions}) {
    if (p->size() != 0 && (p->rows() != 3 || p->cols() != structure.num_nodes() || !p->allFinite())) {
      throw std::invalid_argument("verification: step/tipping positions must be 3 x " +
                                  std::to_string(structure.num_nodes()) + " and finite");
    }
  }
  DynamicsVerification out;
  out.support_face = support_face;
  DynamicsPrediction& p = out.prediction;

  // The simulation's physics as a mass model: the gravity-aware statics use the same.
  StepSimulationOptions simulation = options.simulation;
  if (simulation.node_masses.empty()) simulation.node_masses = SimulationPointMasses(structure);
  MassModel weightless_masses = structure.mass_model();
  weightless_masses.gravity = Eigen::Vector3d::Zero();
  const Structure weightless = structure.WithMassModel(weightless_masses);
  MassModel heavy_masses = structure.mass_model();
  heavy_masses.gravity = Eigen::Vector3d(0, 0, -simulation.gravity);
  heavy_masses.ground_friction = simulation.ground_friction;
  const Structure heavy = structure.WithMassModel(heavy_masses);

  // The predictions (step/landing_prediction.h), from the step's weightless equilibrium.
  Positions weightless_shape = options.step_positions;
  if (weightless_shape.size() == 0) {
    const EquilibriumResult eq = DynamicRelaxation({.time_step = 0.02}).Solve(weightless, step_actuation);
    weightless_shape = eq.positions;
  }
  DynamicsPredictionOptions predict;
  predict.viability = options.viability;
  predict.momentum = options.momentum;
  predict.tipping_positions = options.tipping_positions;
  out.prediction = PredictStepDynamics(heavy, step_actuation, weightless_shape, support_face, predict);

  // The simulation.
  simulation.predicted_face = p.rest_nodes;
  out.simulation = SimulateStep(structure, start_actuation, step_actuation, support_face, simulation);
  const StepSimulationResult& s = out.simulation;
  out.simulation_valid = s.valid();
  if (!out.simulation_valid) {
    out.failures.push_back("simulation " + std::string(ToString(s.termination)) + ": " + s.message);
    return out;
  }
  const double start_com_height =
      s.center_of_mass_path.empty() ? std::numeric_limits<double>::quiet_NaN()
                                    : s.center_of_mass_path.front().z();
  out.standing_at_rest = s.termination == StepSimulationTermination::kAtRest &&
                         s.faces_on_ground.size() <= 1 &&
                         s.rest_center_of_mass_height >= options.min_rest_height_ratio * start_com_height;
  out.weightless_holds = TippingHolds(s, p.weightless_tips,
                                      p.weightless_tips ? EdgeNodes(structure, support_face, p.weightless_edge)
                                                        : std::array<int, 2>{-1, -1});
  out.gravity_holds = p.gravity_computed &&
                      TippingHolds(s, p.gravity_tips,
                                   p.gravity_tips ? EdgeNodes(structure, support_face, p.gravity_edge)
                                                  : std::array<int, 2>{-1, -1});
  out.landing_holds = s.landed_on_predicted_face.value_or(false);
  out.momentum_landing_holds = out.landing_holds;
  out.quasi_static_landing_holds = RestsOnlyOn(s.contact_nodes, p.quasi_static_rest_nodes);
  out.touchdown_holds = p.edge[0] >= 0
                            ? s.tipped && Sorted(s.touchdown_face_nodes) == p.quasi_static_rest_nodes
                            : out.landing_holds;
  out.viability_holds = p.viability.viable == out.standing_at_rest;
  out.max_penetration = PenetrationLimit(structure, options.max_penetration);
  out.contacts_hold = s.max_ground_penetration <= out.max_penetration &&
                      s.max_rod_penetration <= out.max_penetration;

  const bool score_holds = structure.mass_model().has_gravity() ? out.gravity_holds : out.weightless_holds;
  if (!score_holds) {
    const bool predicted = structure.mass_model().has_gravity() ? p.gravity_tips : p.weightless_tips;
    out.failures.push_back(std::string(structure.mass_model().has_gravity() ? "gravity-aware" : "weightless") +
                           " score predicts " + (predicted ? "a tip" : "no tip") +
                           ", simulated: " + (s.tipped ? "tipped" : "did not tip") +
                           (s.tipped ? " over (" + std::to_string(s.tipping_edge[0]) + ", " +
                                           std::to_string(s.tipping_edge[1]) + ")"
                                     : std::string()));
  }
  if (!out.landing_holds) {
    const std::string contacts =
        s.contact_nodes.size() > 3
            ? " (" + std::to_string(s.contact_nodes.size()) + " nodes on the ground: on no single face)"
            : std::string();
    out.failures.push_back("rests on " + TriangleText(s.rest_face_nodes) + contacts + ", predicted " +
                           TriangleText(p.rest_nodes) +
                           (p.momentum_landing ? " (momentum-aware roll; first touchdown " +
                                                     TriangleText(p.quasi_static_rest_nodes) + ")"
                                               : std::string()));
  }
  if (!out.contacts_hold) {
    out.failures.push_back(
        "MuJoCo contacts penetrate up to " + internal::FormatNumber(s.max_ground_penetration, 3) +
        " m into the ground and " + internal::FormatNumber(s.max_rod_penetration, 3) +
        " m rod into rod, more than " + internal::FormatNumber(out.max_penetration, 3) +
        " m: the contact model is too soft for this weight, the simulated path is not trusted");
  }
  if (!out.standing_at_rest) {
    out.failures.push_back(
        s.termination != StepSimulationTermination::kAtRest
            ? "not at rest at the time limit"
            : "not standing at rest (" + std::to_string(s.faces_on_ground.size()) +
                  " faces on the ground, CoM height " + internal::FormatNumber(s.rest_center_of_mass_height, 4) + " m of " +
                  internal::FormatNumber(start_com_height, 4) + " m at the start)");
  }
  out.passed = out.failures.empty();
  return out;
}

}  // namespace tensegrity
