// Where a step lands and whether the robot stands there: the statics' predictions that the step
// check's viability (step_check.h) and the dynamics verification (simulate/step_verification.h,
// `tensegrity search --verify dynamics`) share, so that the two cannot contradict each other.
//
// Two levels:
//   RestViability        from a tipping shape and an edge: the quasi-static rigid roll about the
//                        edge (formfind/landing.h, PredictLanding), under gravity the
//                        momentum-aware roll (PredictMomentumLanding) to the triangle it rests on,
//                        and CheckViability there with the step's actuation held; a step that
//                        does not tip rests on its support face. The step check under gravity
//                        calls it with the ramp's tipping-point shape.
//   PredictStepDynamics  from the step's weightless equilibrium: the weightless score on the
//                        support face, the gravity-aware one (grounded Newton on the support face
//                        under the structure's gravity and masses), the edge and tipping shape
//                        they give (the gravity-aware shape when its solve converged and did not
//                        fold through the ground, else the weightless one, or a given one), then
//                        RestViability. The dynamics verification's prediction; the weightless
//                        step check's viability with the masses of StepCheckOptions::landing.
#pragma once

#include <array>
#include <limits>
#include <optional>
#include <string>

#include <Eigen/Core>

#include "formfind/landing.h"
#include "formfind/structure.h"
#include "optim/grounded_statics.h"

namespace tensegrity {

// RestViability's result.
struct RestPrediction {
  // The quasi-static rigid roll about the tipping edge (set when it tips): the touchdown.
  std::optional<LandingPrediction> landing;
  // Its landing triangle as a rest prediction (sorted; the support face when it does not tip).
  std::array<int, 3> quasi_static_rest_nodes{-1, -1, -1};
  // The momentum-aware roll (set when it tips under a gravity > 0) and the triangle it rests on
  // (sorted; the quasi-static one without it).
  std::optional<MomentumLandingPrediction> momentum_landing;
  std::array<int, 3> momentum_rest_nodes{-1, -1, -1};
  // The shape on the rest triangle CheckViability starts from (3 × #nodes).
  Positions rest_positions;
  // On momentum_rest_nodes with the step's actuation held.
  ViabilityReport viability;
};

// Where the step `actuation` (N, one per cable) rests after tipping from `tipping_shape`
// (3 × #nodes, standing on closed face `support_face`) over edge `tipping_edge` (0..2 of that
// face; -1: it does not tip and rests on the support face), and whether it stands there, under
// the structure's gravity and masses (its norm is the momentum-aware roll's gravity; `momentum`'s
// is replaced). Throws std::invalid_argument for a face or an edge out of range, shapes that do
// not fit, invalid options, or a roll that PredictLanding / PredictMomentumLanding refuses.
RestPrediction RestViability(const Structure& structure, const Eigen::VectorXd& actuation,
                             const Positions& tipping_shape, int support_face, int tipping_edge,
                             const MomentumLandingOptions& momentum = {},
                             const ViabilityOptions& viability = {});

struct DynamicsPredictionOptions {
  // The viability statics on the rest triangle; its residual tolerance and iterations are also
  // the gravity-aware solve's.
  ViabilityOptions viability;
  // The momentum-aware roll; its gravity is replaced by the structure's.
  MomentumLandingOptions momentum;
  // The shape the robot has when it starts to tip (3 × #nodes, m; e.g. the tipping point of the
  // ramp); empty: the gravity-aware equilibrium (the weightless one when that did not converge
  // or folded through the ground).
  Positions tipping_positions;
};

// What the statics predict for the step (PredictStepDynamics), all on its support face.
struct DynamicsPrediction {
  double weightless_score = std::numeric_limits<double>::quiet_NaN();  // m, on the support face
  int weightless_edge = -1;                                            // 0..2 of the face
  bool weightless_tips = false;                                        // score < 0
  bool gravity_computed = false;  // the grounded solve converged (else the next four are unset)
  // Its CoM sank below half its weightless height above the face: the grounded shape folded
  // through the ground (contact at the support nodes only), and its score means little.
  bool gravity_folds = false;
  double gravity_score = std::numeric_limits<double>::quiet_NaN();  // m
  int gravity_edge = -1;
  bool gravity_tips = false;
  std::string gravity_message;  // the grounded solve's message when it did not converge
  // The tipping shape came from the gravity-aware solve (gravity_computed && !gravity_folds and
  // no tipping shape given); else the weightless equilibrium or the given one.
  bool from_gravity_shape = false;
  // The edge it tips over (two node indices, sorted; -1: predicted not to tip).
  std::array<int, 2> edge{-1, -1};
  // The quasi-static rigid roll about that edge (set when predicted to tip): the touchdown.
  std::optional<LandingPrediction> landing;
  // Its landing triangle as a rest prediction (sorted; the support face when it does not tip).
  std::array<int, 3> quasi_static_rest_nodes{-1, -1, -1};
  // The momentum-aware roll (set when predicted to tip under a gravity > 0) and the triangle it
  // rests on (sorted; the quasi-static one without it).
  std::optional<MomentumLandingPrediction> momentum_landing;
  std::array<int, 3> momentum_rest_nodes{-1, -1, -1};
  // The triangle it rests on: momentum_rest_nodes (sorted).
  std::array<int, 3> rest_nodes{-1, -1, -1};
  ViabilityReport viability;  // on rest_nodes (the momentum roll's shape there) with the step's actuation
};

// The predictions for the step `actuation` (N, one per cable) whose weightless equilibrium is
// `weightless_shape` (3 × #nodes), standing on closed face `support_face`, under the structure's
// gravity and masses (a structure without gravity: no gravity-aware prediction, the quasi-static
// roll). The weightless score is the structure's with its gravity set to zero (its masses place
// the centre of mass). Throws std::invalid_argument for invalid options, a face out of range,
// shapes that do not fit, or a roll that PredictLanding / PredictMomentumLanding refuses.
DynamicsPrediction PredictStepDynamics(const Structure& structure, const Eigen::VectorXd& actuation,
                                       const Positions& weightless_shape, int support_face,
                                       const DynamicsPredictionOptions& options = {});

}  // namespace tensegrity
