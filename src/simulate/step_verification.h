// Which prediction holds? One step's predictions from the statics (the weightless score's, the
// gravity-aware score's, the landing face of a rigid roll, the viability on the landing face)
// against a MuJoCo simulation of the same step (step_simulation.h): `tensegrity search --verify
// dynamics` and the prediction study (bench/prediction_study.cc).
//
// The predictions, all on the support face the simulation starts on:
//   weightless  the score on that face of the weightless equilibrium of the step's actuation
//               (formfind/evaluation.h): it tips iff the score < 0, over the score's edge;
//   gravity     the same signed distance on the grounded equilibrium under the simulation's
//               gravity and masses (optim/grounded_statics.h, Newton, sliding contact);
//   touchdown   the quasi-static rigid roll about the predicted edge of the tipping shape
//               (formfind/landing.h, PredictLanding): the triangle it touches down on first;
//   landing     the momentum-aware roll (PredictMomentumLanding) from the same tipping shape over
//               the same edge, under the simulation's gravity: the rigid body falls to that
//               triangle, an inelastic impact there, and it rolls on over the next edge while its
//               kinetic energy clears the barrier: the triangle it rests on. A step predicted not
//               to tip rests on its support face. (The prediction study found the momentum-aware
//               rest triangle right on 17 of 43 steps predicted to tip, the quasi-static one on 1,
//               and never the quasi-static one alone: BENCHMARKS.md, prediction_study. The
//               quasi-static rest prediction stays reported: quasi_static_rest_nodes.)
//   viability   the grounded statics on the rest triangle with the step's actuation held
//               (CheckViability): the robot stands there;
// The predicted edge and the landing come from the gravity-aware shape when the grounded solve
// converged, else from the weightless one (or from a given tipping shape). The predictions are
// PredictStepDynamics (step/landing_prediction.h), which the weightless step check's viability
// (StepCheckOptions::landing) calls too.
//
// In the simulation the robot "stands at rest" when it came to rest with at most one closed face
// on the ground and its centre of mass at least min_rest_height_ratio × its height at the start
// of the ramp (a folded robot lies on several faces, low).
#pragma once

#include <array>
#include <limits>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "formfind/landing.h"
#include "formfind/structure.h"
#include "optim/grounded_statics.h"
#include "simulate/step_simulation.h"
#include "step/landing_prediction.h"

namespace tensegrity {

struct DynamicsVerificationOptions {
  // The simulation (its gravity, ground friction and node masses are also the gravity-aware
  // predictions'); predicted_face is set by the verification.
  StepSimulationOptions simulation;
  // The viability statics on the predicted landing face.
  ViabilityOptions viability;
  // Standing at rest in the simulation: CoM height at rest at least this fraction of the CoM
  // height at the ramp's start; in [0, 1].
  double min_rest_height_ratio = 0.5;
  // The step's weightless equilibrium (3 × #nodes, m), e.g. a search answer's; empty: dynamic
  // relaxation from the structure's initial positions (as `tensegrity simulate`).
  Positions step_positions;
  // The shape the robot has when it starts to tip (3 × #nodes, m; e.g. the tipping point of the
  // ramp); empty: the gravity-aware equilibrium (the weightless one when that did not converge).
  Positions tipping_positions;
  // The momentum-aware roll; its gravity is replaced by the simulation's.
  MomentumLandingOptions momentum;
  // The deepest MuJoCo contact (rod into ground or rod into rod, m) that the verdict trusts:
  // beyond it the contact model is too soft for the robot's weight and the simulated path is
  // not that of rigid rods on a hard floor. NaN: the thinnest rod's radius; else > 0.
  double max_penetration = std::numeric_limits<double>::quiet_NaN();
  bool IsValid(std::string* why) const;
};

// What the statics predict for the step: DynamicsPrediction (step/landing_prediction.h, the
// predictions the weightless step check's viability shares).

struct DynamicsVerification {
  int support_face = -1;
  DynamicsPrediction prediction;
  StepSimulationResult simulation;
  // The simulation is valid (no MuJoCo warning, finite state, the start settled).
  bool simulation_valid = false;
  // Simulated: stands at rest (see the file comment).
  bool standing_at_rest = false;
  // Each prediction against the simulation (false when the simulation is not valid): tips or not
  // as predicted, and over the predicted edge when both tip.
  bool weightless_holds = false;
  bool gravity_holds = false;  // false when !prediction.gravity_computed
  // Rests on prediction.rest_nodes (the momentum-aware prediction).
  bool landing_holds = false;
  // Rests on prediction.momentum_rest_nodes: landing_holds (kept under its own name).
  bool momentum_landing_holds = false;
  // Rests on prediction.quasi_static_rest_nodes (the rigid roll's first touchdown).
  bool quasi_static_landing_holds = false;
  // Touches down first on the quasi-static landing triangle (it may roll on from there); for a
  // step predicted not to tip, the same as landing_holds.
  bool touchdown_holds = false;
  // prediction.viability.viable == standing_at_rest.
  bool viability_holds = false;
  // The simulation's deepest ground and rod-rod contacts are within max_penetration (the limit
  // used, m, is reported beside).
  bool contacts_hold = false;
  double max_penetration = std::numeric_limits<double>::quiet_NaN();
  // The verdict: the simulation is valid, its contacts penetrate no deeper than max_penetration,
  // the prediction of the score kind given (gravity-aware when the structure has gravity, else
  // weightless) and the landing prediction hold, and the robot stands at rest. `failures`: one reason per failed condition.
  bool passed = false;
  std::vector<std::string> failures;
  std::string BriefReport() const;
};

// The node point masses (end caps and lumped actuators, MassModel) a simulation adds to the
// rods, kg per node: NodeMasses less each rod's halves; empty when there are none.
std::vector<double> SimulationPointMasses(const Structure& structure);

// Verifies the step `step_actuation` (N, one per cable) from `start_actuation` on closed face
// `support_face` (index into closed_faces()): the predictions, then SimulateStep with the
// predicted rest triangle as predicted_face. The structure's own gravity is not used: the
// simulation's (options.simulation.gravity, along −z) is. Throws std::invalid_argument for
// invalid options, actuation (ValidateActuation), a face out of range, or shapes that do not fit.
DynamicsVerification VerifyStepDynamics(const Structure& structure,
                                        const Eigen::VectorXd& start_actuation,
                                        const Eigen::VectorXd& step_actuation, int support_face,
                                        const DynamicsVerificationOptions& options = {});

}  // namespace tensegrity
