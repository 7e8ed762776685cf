#include "step/landing_prediction.h"

#include <algorithm>
#include <stdexcept>
#include <string>

#include "formfind/evaluation.h"
#include "formfind/statics.h"

namespace tensegrity {
namespace {

std::array<int, 3> Sorted(std::array<int, 3> t) {
  std::sort(t.begin(), t.end());
  return t;
}

void CheckShape(const Structure& structure, const Positions& p, const char* what) {
  if (p.rows() != 3 || p.cols() != structure.num_nodes() || !p.allFinite()) {
    throw std::invalid_argument(std::string("landing prediction: ") + what + " must be 3 x " +
                                std::to_string(structure.num_nodes()) + " and finite (is " +
                                std::to_string(p.rows()) + " x " + std::to_string(p.cols()) + ")");
  }
}

void CheckFace(const Structure& structure, int support_face) {
  const int faces = static_cast<int>(structure.closed_faces().size());
  if (support_face < 0 || support_face >= faces) {
    throw std::invalid_argument("landing prediction: support_face = " + std::to_string(support_face) +
                                "; must be in [0, " + std::to_string(faces - 1) + "]");
  }
}

}  // namespace

RestPrediction RestViability(const Structure& structure, const Eigen::VectorXd& actuation,
                             const Positions& tipping_shape, int support_face, int tipping_edge,
                             const MomentumLandingOptions& momentum,
                             const ViabilityOptions& viability) {
  CheckFace(structure, support_face);
  CheckShape(structure, tipping_shape, "the tipping shape");
  if (tipping_edge < -1 || tipping_edge > 2) {
    throw std::invalid_argument("landing prediction: tipping_edge = " + std::to_string(tipping_edge) +
                                "; must be 0, 1 or 2 (an edge of the support face) or -1 (no tip)");
  }
  RestPrediction out;
  out.rest_positions = tipping_shape;
  if (tipping_edge >= 0) {
    out.landing = PredictLanding(structure, tipping_shape, support_face, tipping_edge);
    out.quasi_static_rest_nodes = Sorted(out.landing->landing_nodes);
    out.momentum_rest_nodes = out.quasi_static_rest_nodes;
    out.rest_positions = out.landing->landed_positions;
    const double gravity = structure.mass_model().gravity.norm();
    if (gravity > 0) {
      MomentumLandingOptions roll = momentum;
      roll.gravity = gravity;
      out.momentum_landing = PredictMomentumLanding(
          structure, tipping_shape, structure.closed_faces()[support_face].nodes, tipping_edge, roll);
      out.momentum_rest_nodes = out.momentum_landing->rest_nodes;
      out.rest_positions = out.momentum_landing->rest_positions;
    }
  } else {
    out.quasi_static_rest_nodes = Sorted(ClosedFaceNodes(structure, support_face));
    out.momentum_rest_nodes = out.quasi_static_rest_nodes;
  }
  out.viability =
      CheckViability(structure, actuation, out.rest_positions, out.momentum_rest_nodes, viability);
  return out;
}

DynamicsPrediction PredictStepDynamics(const Structure& structure, const Eigen::VectorXd& actuation,
                                       const Positions& weightless_shape, int support_face,
                                       const DynamicsPredictionOptions& options) {
  std::string why;
  if (!options.viability.IsValid(&why)) throw std::invalid_argument(why);
  ValidateActuation(structure, actuation);
  CheckFace(structure, support_face);
  CheckShape(structure, weightless_shape, "the weightless shape");
  if (options.tipping_positions.size() != 0) {
    CheckShape(structure, options.tipping_positions, "the tipping shape");
  }
  DynamicsPrediction p;
  const std::array<int, 3> support = ClosedFaceNodes(structure, support_face);
  EvaluationOptions on_face;
  on_face.support_face = support_face;
  MassModel weightless_masses = structure.mass_model();
  weightless_masses.gravity = Eigen::Vector3d::Zero();
  const Structure weightless = structure.WithMassModel(weightless_masses);

  // Weightless.
  const Evaluation weightless_evaluation = Evaluate(weightless, weightless_shape, on_face);
  p.weightless_score = weightless_evaluation.score;
  p.weightless_edge = weightless_evaluation.edge;
  p.weightless_tips = weightless_evaluation.score < 0;

  // Gravity-aware (only with gravity: with g = 0 the grounded statics is the weightless one).
  Positions grounded_shape;
  if (structure.mass_model().has_gravity()) {
    const GroundedNewtonSolver solver({.support_nodes = support,
                                       .residual_tolerance = options.viability.residual_tolerance,
                                       .max_iterations = options.viability.max_iterations});
    SolveOptions solve;
    solve.start = weightless_shape;
    const EquilibriumResult eq = solver.Solve(structure, actuation, solve);
    if (eq.converged()) {
      // A structure too soft for its weight can fold through the ground plane (the grounded
      // statics has contact at the support nodes only): flagged when its CoM sinks below half
      // its weightless height above the face. (A node under the plane beyond the tipping edge is
      // not that: it is where a tipping robot lands.)
      const Positions placed = PlaceOnGround(structure, weightless_shape, support);
      const double weightless_height =
          ComputeGroundReactions(structure, actuation, placed, support, GroundContact::kSliding).com_height;
      const double height =
          ComputeGroundReactions(structure, actuation, eq.positions, support, GroundContact::kSliding)
              .com_height;
      p.gravity_folds = !(height >= 0.5 * weightless_height);
      const Evaluation e = Evaluate(structure, eq.positions, on_face);
      p.gravity_computed = true;
      p.gravity_score = e.score;
      p.gravity_edge = e.edge;
      p.gravity_tips = e.score < 0;
      grounded_shape = eq.positions;
    } else {
      p.gravity_message = std::string(ToString(eq.termination)) + ": " + eq.message;
    }
  }

  // Edge, landing and viability from the tipping shape: the grounded one unless it did not
  // converge or folded through the ground (its nodes under the plane, its CoM below it: no shape
  // a robot has when it starts to tip), then the weightless one.
  const bool grounded = p.gravity_computed && !p.gravity_folds;
  const bool tips = grounded ? p.gravity_tips : p.weightless_tips;
  const int edge = grounded ? p.gravity_edge : p.weightless_edge;
  p.from_gravity_shape = grounded && options.tipping_positions.size() == 0;
  const Positions& tipping_shape = options.tipping_positions.size() != 0 ? options.tipping_positions
                                   : grounded                            ? grounded_shape
                                                                         : weightless_shape;
  if (tips) {
    const Face& f = structure.closed_faces()[support_face];
    const int a = f.nodes[edge], b = f.nodes[(edge + 1) % 3];
    p.edge = {std::min(a, b), std::max(a, b)};
  }
  RestPrediction rest = RestViability(structure, actuation, tipping_shape, support_face,
                                      tips ? edge : -1, options.momentum, options.viability);
  p.landing = std::move(rest.landing);
  p.quasi_static_rest_nodes = rest.quasi_static_rest_nodes;
  p.momentum_landing = std::move(rest.momentum_landing);
  p.momentum_rest_nodes = rest.momentum_rest_nodes;
  p.rest_nodes = p.momentum_rest_nodes;
  p.viability = std::move(rest.viability);
  return p;
}

}  // namespace tensegrity
