// Whether a basic step (an actuation and the equilibrium a solver found for it) is one a robot can
// execute (docs: "A score is not yet a step"): it stands on its support face, the equilibrium is
// the one a slow ramp of the actuation reaches from the robot's state before the step (no fold,
// no snap-through on the way), where along the ramp the robot starts to tip, and how much actuator,
// stiffness and rest-length error the step survives.
//
// The ramp: actuation(λ) = F_start + λ (F − F_start), λ from 0 (the state before the step) to 1
// (the commanded forces). Natural-parameter continuation in λ on the Newton system of the rod
// manifold (optim/rod_coordinates.h): tangent predictor dq/dλ = −H⁻¹ ∂g/∂λ from the reduced
// Hessian H, Newton corrector, step halving and doubling. A quasi-static ramp follows a stable
// branch in λ until that branch ends in a fold; what the robot does there (it snaps to another
// equilibrium) is what an energy-descending solve from the fold's last state finds.
//
// The snap test (FollowRamp) does not depend on the step sequence: (1) every accepted step must be
// consistent with one smooth branch: the shapes predicted from its two ends along their tangents
// to its middle λ agree within snap_distance / 2 (O(h³) on a smooth branch; about the jump when
// the corrector landed past a fold on another branch), and its end's tangent may not predict
// under a quarter of the motion its start's does when it moved more than snap_distance (the
// fold's approach, where the tangent blows up along the jump's direction); a step failing either
// is shortened, below min_step too (down to min_step / 4096), so no jump hides in an accepted
// step; cables' slack switches (kinks: E is only C¹) are approached along the predictor and
// crossed by a step with the kink in its middle; (2) at a branch end (the corrector fails at
// min_step) whose landing is farther than snap_distance, the landing is continuous when it passes
// the same tests with the branch end; else the end is located by bisection in λ (the steps'
// corrector and tests) until the path's predicted move to the bracket's end is under
// snap_distance / 2 (or down to min_step / 4096), and the robot lands again there: a fold's jump
// stays finite (D + c√h), a continuous path's landing is within snap_distance and followed on.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <limits>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "formfind/evaluation.h"
#include "formfind/landing.h"
#include "formfind/structure.h"
#include "optim/grounded_statics.h"

namespace tensegrity {

// ---- Standing -----------------------------------------------------------------------------------

// The heights of the nodes above the plane of one closed face, on the centre of mass's side.
struct StandingResult {
  // Whether every node off the face is at least the required height above its plane.
  bool standing = false;
  // The smallest height (m) of a node not on the face above the face's plane, positive on the
  // centre of mass's side (negative: the node is under the ground the face stands on).
  double min_node_height = std::numeric_limits<double>::quiet_NaN();
  int lowest_node = -1;  // the node with that height
  int face = -1;         // the closed face examined
  // Height of the centre of mass above the face's plane, m (> 0 by the choice of side).
  double center_of_mass_height = std::numeric_limits<double>::quiet_NaN();
};

// The support face is a face of the convex hull when every other node lies at least
// `min_node_height` (m, finite) above its plane on the centre of mass's side (an end cap of radius
// r touches the ground otherwise when min_node_height = r). positions: 3 × #nodes, m. Throws
// std::invalid_argument for a face index out of range, positions of the wrong shape or a
// non-finite height.
StandingResult CheckStanding(const Structure& structure, const Positions& positions, int face,
                             double min_node_height);

// ---- Stability margin -------------------------------------------------------------------------

// The stability margin of an equilibrium, N/m: the smallest eigenvalue of the reduced Hessian of
// the potential energy (rigid motions removed) measured against node displacements: the minimum
// over shape changes δ (not a rigid motion) of δᵀHδ / |P δx|², δx the node displacement (m) and P
// the projection that removes its rigid-motion part. Independent of the gauge; > 0 at a stable
// equilibrium, 0 at a fold, < 0 at a saddle. NaN when the structure has no shape coordinates.
// positions: 3 × #nodes (put back on the rod lengths first). Throws std::invalid_argument for
// shapes that do not fit the structure.
double StabilityMargin(const Structure& structure, const Eigen::VectorXd& actuation,
                       const Positions& positions);

// ---- The ramp -----------------------------------------------------------------------------------

struct RampOptions {
  // First continuation step in λ; in (0, 1].
  double initial_step = 0.25;
  // Largest step in λ; in [min_step, 1].
  double max_step = 0.5;
  // Below this step in λ the branch counts as ended (a fold, or a kink the corrector cannot
  // cross); in (0, initial_step].
  double min_step = 1e-4;
  // The corrector's convergence: largest residual nodal force (MaxResidualForce), N; > 0.
  double residual_tolerance = 1e-8;
  // The corrector's convergence at the path's points before its end (the steps and the branch
  // ends' bisection), N; 0: residual_tolerance; else in [residual_tolerance, 1e-3]. The start,
  // the end (λ = 1), the tipping point and the landings after a snap keep residual_tolerance. A
  // point converged to r sits about r / (stability margin) from the equilibrium (1e-5 N at the
  // softest built-in answer's 4.6 N/m: 2 µm, against the 100 µm of corrector_floor and the
  // 500 µm of the steps' consistency test); the weightless robustness samples' ramps use
  // 1000 residual_tolerance (at most 1e-3 N; residual_tolerance above that) when this is 0
  // (StepChecker, FineSampleRamp). The
  // grounded ramp (FollowGroundedRamp) takes residual_tolerance everywhere.
  double path_residual_tolerance = 0;
  // Newton corrector iterations before a step is rejected and halved; >= 1.
  int max_corrector_iterations = 8;
  // A step is rejected when the corrector moves a node further than this fraction of the
  // predictor's largest node move (plus corrector_floor): it landed far from the predicted
  // point, on another branch; in (0, 10].
  double max_correction_ratio = 1.0;
  // Absolute allowance for the corrector's move, m; >= 0.
  double corrector_floor = 1e-4;
  // A change of shape across a branch's end larger than this (largest node distance after
  // alignment, m) is a snap-through when it does not shrink with the distance in λ (see the file
  // comment); smaller ones (a cable going slack, which E only has C¹ across) are continued
  // through. An accepted step's Hermite inconsistency is at most half of it (FollowRamp); > 0.
  double snap_distance = 1e-3;
  // Tolerance in λ of the tipping point (where the score crosses zero); in (0, 0.01].
  double tipping_tolerance = 1e-7;
  // Record every accepted point in RampResult::points.
  bool record_points = false;
  // Compute the stability margin at every accepted point: exactly at the start and the end, by
  // inverse iteration warm-started from the previous point in between, each certified to 0.1 %
  // by Sylvester's law (else computed exactly).
  bool compute_margin = true;
  // Root-find the tipping point (where the score crosses zero) between path points.
  bool find_tipping = true;
  // The step checks along the path: the face whose standing is tracked (-1: the score's face at
  // the end of the ramp is not known in advance, so none is tracked) and the node height (m).
  int standing_face = -1;
  double min_node_height = 0.0;

  bool IsValid(std::string* why) const;
};

// One accepted point of the ramp.
struct RampPoint {
  double fraction = 0;                                                 // λ
  double score = std::numeric_limits<double>::quiet_NaN();             // m
  double stability_margin = std::numeric_limits<double>::quiet_NaN();  // N/m
  double rod_gap = std::numeric_limits<double>::quiet_NaN();           // m
  double min_node_height = std::numeric_limits<double>::quiet_NaN();   // m, standing_face
  // The shortest and longest cable there (m) and which cables (-1: the structure has none).
  double min_cable_length = std::numeric_limits<double>::quiet_NaN();
  double max_cable_length = std::numeric_limits<double>::quiet_NaN();
  int min_cable = -1, max_cable = -1;
  Positions positions;  // the equilibrium there, 3 × #nodes
};

// A place where the followed branch ended and the state jumped to another equilibrium.
struct RampSnap {
  double fraction = std::numeric_limits<double>::quiet_NaN();  // λ where the branch ended
  double jump = std::numeric_limits<double>::quiet_NaN();      // aligned largest node move, m
  double score_before = std::numeric_limits<double>::quiet_NaN();
  double score_after = std::numeric_limits<double>::quiet_NaN();
};

struct RampResult {
  // λ = 1 reached (possibly through snaps).
  bool completed = false;
  // No snap-through on the way (and completed).
  bool smooth = false;
  std::string message;      // why not completed or not smooth; empty otherwise
  Positions end_positions;  // the equilibrium reached at λ = 1 (or the last one), 3 × #nodes
  Evaluation end_evaluation;
  double end_fraction = 0;  // the last λ reached
  // Over the accepted points: the smallest stability margin (N/m) and its λ.
  double min_stability_margin = std::numeric_limits<double>::quiet_NaN();
  double min_margin_fraction = std::numeric_limits<double>::quiet_NaN();
  double min_rod_gap = std::numeric_limits<double>::quiet_NaN();  // m
  double min_rod_gap_fraction = std::numeric_limits<double>::quiet_NaN();
  double min_node_height = std::numeric_limits<double>::quiet_NaN();  // m, standing_face
  double min_node_height_fraction = std::numeric_limits<double>::quiet_NaN();
  // The stroke the ramp uses: per cable, its shortest and longest length over the accepted points
  // (m) and the λ of each (the first where it is attained); #cables entries each, empty when no
  // point was accepted.
  Eigen::VectorXd cable_min_length, cable_min_length_fraction;
  Eigen::VectorXd cable_max_length, cable_max_length_fraction;
  // The first λ at which the score crosses zero from above (NaN: it never does), the score's
  // slope dscore/dλ there (m; NaN when the crossing is a snap), and whether it crossed by a snap.
  double tipping_fraction = std::numeric_limits<double>::quiet_NaN();
  double tipping_slope = std::numeric_limits<double>::quiet_NaN();
  bool tipping_by_snap = false;
  // The equilibrium (3 × #nodes) at the last corrected point of the tipping root-find, its λ
  // (within tipping_tolerance of tipping_fraction) and the (face, edge) of the score there: what
  // the tipping point's gradient (implicit function theorem) is evaluated at. Empty / NaN / -1
  // when the crossing was not root-found (none, at λ = 0, or by a snap).
  Positions tipping_positions;
  double tipping_point_fraction = std::numeric_limits<double>::quiet_NaN();
  int tipping_face = -1, tipping_edge = -1;
  std::vector<RampSnap> snaps;
  // The first fold (the branch's end where a snap happened), NaN when none.
  double fold_fraction = std::numeric_limits<double>::quiet_NaN();
  double max_jump = 0;            // largest snap, m (0: none)
  int steps = 0;                  // accepted continuation steps
  int rejected_steps = 0;         // halved steps
  // Branch ends with a landing farther than snap_distance that turned out to be on the path (a
  // steep but continuous stretch, followed on; FollowRamp; not snaps).
  int continued_branch_ends = 0;
  int corrector_iterations = 0;   // Newton iterations, all steps
  // Branch ends where the landing was corrected from a nearby ramp's landed state instead of an
  // energy-descending solve (robustness samples only: their nominal ramp's landings).
  int warm_landings = 0;
  std::vector<RampPoint> points;  // when record_points
};

// Follows the ramp from (start_actuation, start_positions), an equilibrium, to `actuation`
// (one force per cable, N). The score is Evaluate(…, evaluation). Throws std::invalid_argument
// for invalid options, shapes that do not fit or non-finite values; a start that is not an
// equilibrium is first solved by Newton from it (when that fails: completed = false).
RampResult FollowRamp(const Structure& structure, const Eigen::VectorXd& start_actuation,
                      const Positions& start_positions, const Eigen::VectorXd& actuation,
                      const EvaluationOptions& evaluation = {}, const RampOptions& options = {});

// The same ramp under gravity, standing on `support_nodes` (optim/grounded_statics.h): natural
// continuation in λ with the grounded Newton solver as the corrector from the previous point, and
// FollowRamp's step-sequence-independent snap test with the grounded tangent dx/dλ (the implicit
// function theorem on the null-space equations: GroundedSensitivity::PositionDerivative along
// F − F_start): a step is accepted when it converges to a stable equilibrium whose shapes predicted
// from both ends to the middle λ agree within snap_distance / 2 and whose end's tangent predicts at
// least a quarter of its start's motion when it moved more than snap_distance, halved otherwise; a
// branch end (a failure at min_step) is located by bisection in λ until the predicted move to the
// bracket's end is under snap_distance / 2 (or it is min_step / 4096 wide), and the robot lands at
// the bracket's end: a snap when the landing is more than snap_distance away (a fold's jump stays
// finite as the bracket shrinks), else a continued branch end. States folded through the ground
// (GroundReactions::below_ground, outside the grounded model) are carried on to λ = 1 with main's
// older test (the last step's rate × max_correction_ratio + corrector_floor; landing 2 min_step past
// a branch end). The tipping point is found by the Illinois false position on λ. Positions are in
// the ground frame. Each accepted point is stable (the null-space Hessian's pivots are positive);
// its margin is GroundedStabilityMargin (optim/grounded_statics.h) when options.compute_margin.
// Throws as FollowRamp, and for bad support nodes.
RampResult FollowGroundedRamp(const Structure& structure, const Eigen::VectorXd& start_actuation,
                              const Positions& start_positions, const Eigen::VectorXd& actuation,
                              const std::array<int, 3>& support_nodes, GroundContact contact,
                              const EvaluationOptions& evaluation = {},
                              const RampOptions& options = {});

// ---- The step check -----------------------------------------------------------------------------

// The robot's state before the step.
struct StepStart {
  // Forces before the step, one per cable, N; empty: zero actuation.
  Eigen::VectorXd actuation;
  // Its equilibrium, 3 × #nodes; empty: solved by Newton from the structure's initial positions
  // (for the six-strut ball and zero forces: the expanded octahedron).
  Positions positions;
};

// Errors between the commanded step and the robot: a box around the nominal values.
struct RobustnessOptions {
  // Actuator error per cable, N: the force is F_c + δ_c, δ_c in [−D, D]; >= 0.
  double actuator_error = 0.0;
  // Relative stiffness error: k_c (1 + ε_c), ε_c in [−s, s]; in [0, 1).
  double stiffness_error = 0.0;
  // Relative rest-length error: l0_c (1 + η_c), η_c in [−r, r]; in [0, 1).
  double rest_length_error = 0.0;
  // Actuation never goes below this (cables only pull), N; perturbed forces are clipped.
  double force_min = 0.0;
  // Samples of the sampled check, each re-solved along the ramp; >= 0 (0: bound only).
  int samples = 200;
  // The step fails unless at least this fraction of the samples stays valid (no snap-through on
  // its ramp, rods clear, standing, within the stroke when one is set, completed): a step whose
  // error box holds a fold is not robust, whatever its p95 (which counts a snapped sample's end
  // score); in [0, 1].
  double min_valid_fraction = 0.95;
  // Seed of the samples; sample i depends only on (seed, i).
  std::uint64_t seed = 1;
  // Threads for the samples; >= 1. The result does not depend on it.
  int threads = 1;
  // Weightless: each sample's corrector first tries chord Newton from the nominal ramp's point at
  // the same fraction with its factor (the plain corrector from the sample's own predictor when
  // that does not contract or lands away from that predictor), and at a branch end whose
  // energy-descending landing does not converge within 6 Newton steps first tries to land by the
  // corrector from a landed state of the nominal ramp or of the first 16 samples (which run
  // first, one after the other): taken when it converges to a stable equilibrium beyond
  // snap_distance and lower in energy than the branch end, else the descent as on a plain ramp; false: each sample an independent plain ramp (FollowRamp). On the
  // tested steps both give every sample's score within 1e-9 m and the same flags (the same step
  // sequence; the equilibria differ at the corrector's tolerance).
  bool warm_start = true;

  bool IsValid(std::string* why) const;
  // True when the box has zero width.
  bool Zero() const {
    return actuator_error == 0 && stiffness_error == 0 && rest_length_error == 0;
  }
};

// The masses a weightless structure's landing is checked with (StepCheckOptions::landing): a
// robot's, which the weightless model (the paper's) does not have; e.g. the ones `--verify
// dynamics` simulates.
struct LandingMasses {
  // One per rod, kg, finite and > 0.
  std::vector<double> rod_masses;
  // The robot's end caps, actuators, ground friction and gravity (not zero: the landing's).
  MassModel mass_model;
  // What the masses are, for the report ("six-strut-berkeley's estimated masses").
  std::string description;
  // The sizes fit a structure of `num_rods` rods, `num_nodes` nodes and `num_cables` cables and
  // the values the rules (a message naming the item, value and rule otherwise).
  bool IsValid(int num_rods, int num_nodes, int num_cables, std::string* why) const;
};

// The masses of `robot` (its rods' and its mass model) under `gravity` (m/s², along −z).
LandingMasses LandingMassesOf(const Structure& robot, double gravity, std::string description);

// `structure` with the rods' masses and the mass model of `masses`. Throws
// std::invalid_argument when they do not fit it (LandingMasses::IsValid).
Structure WithLandingMasses(const Structure& structure, const LandingMasses& masses);

struct StepCheckOptions {
  // The score's faces and edges (as the search's objective).
  EvaluationOptions evaluation;
  // Standing on the answer's support face.
  bool check_standing = true;
  // Required height of every node off the support face, m, >= 0; NaN: the largest rod radius.
  double min_node_height = std::numeric_limits<double>::quiet_NaN();
  // Reachability (the ramp) and, with it, the tipping point and the margins along the path.
  bool check_reachability = true;
  // Largest aligned node distance (m) between the ramp's end and the given equilibrium for them
  // to count as the same shape; > 0.
  double branch_tolerance = 1e-4;
  // Smallest acceptable stability margin along the path and at the answer, N/m; >= 0.
  double min_stability_margin = 0.0;
  // Smallest acceptable rod surface gap along the path, m (rods of the structure's radii);
  // -infinity switches the rod check along the path off.
  double min_rod_gap = 0.0;
  // The actuators' stroke, m: every cable of stroke_cables (empty: every cable) is at least
  // min_cable_length and at most max_cable_length long at the answer and, with the reachability
  // check, at every accepted point of the ramp; a robustness sample whose ramp leaves it is not
  // valid (RobustSample::valid). NaN: that side unbounded; else finite and > 0, min <= max.
  // stroke_cables also selects the cables of StepReport's cable stroke fields.
  double min_cable_length = std::numeric_limits<double>::quiet_NaN();
  double max_cable_length = std::numeric_limits<double>::quiet_NaN();
  std::vector<int> stroke_cables;
  RampOptions ramp;
  StepStart start;
  // Robustness: the first-order bound always when the box is not zero; samples when > 0.
  bool check_robustness = true;
  RobustnessOptions robustness;
  // With gravity (the structure's mass model): the ground contact of the grounded statics the
  // answers come from (evaluation.support_face is then required: the face the robot stands on),
  // and the viability check's options.
  GroundContact ground_contact = GroundContact::kSliding;
  ViabilityOptions viability;
  // Weightless structures: the landing's viability under these masses and their gravity, the
  // prediction of the dynamics verification (PredictStepDynamics, step/landing_prediction.h) for
  // the answer's equilibrium on its score's face: the rest triangle of the momentum-aware roll of
  // the gravity-aware shape there (the weightless one when its grounded solve does not converge
  // or folds through the ground), CheckViability on it with the step's actuation held
  // (`viability`'s options). Empty: not checked. Must be empty with gravity (the structure's own
  // masses are the landing's there).
  std::optional<LandingMasses> landing;
  // Weightless without `landing`: why the landing is not checked, for the report (empty: nothing
  // said).
  std::string landing_note;

  bool IsValid(std::string* why) const;
};

// Everything the step check found. NaN: not computed.
struct StepReport {
  // Which checks were on.
  bool standing_checked = false;
  bool reachability_checked = false;
  bool robustness_checked = false;  // bound (and samples when robust_samples > 0)
  // With gravity, or weightless with StepCheckOptions::landing.
  bool viability_checked = false;

  // The verdict: every check that was on passed. `failures` holds one reason per failed check
  // ("standing: node 1 is 0.016 m under the plane of face 3 (needs 0.00635 m above)").
  bool passed = false;
  std::vector<std::string> failures;
  std::string Reason() const;  // failures joined by "; " (empty when passed)

  // The answer as given.
  double score = std::numeric_limits<double>::quiet_NaN();  // m
  int face = -1, edge = -1;
  // N/m, at the answer: StabilityMargin, or with gravity GroundedStabilityMargin on the support
  // face (optim/grounded_statics.h).
  double stability_margin = std::numeric_limits<double>::quiet_NaN();

  // Standing.
  bool standing = false;
  double min_node_height = std::numeric_limits<double>::quiet_NaN();  // m
  int lowest_node = -1;
  double required_node_height = std::numeric_limits<double>::quiet_NaN();  // m

  // Reachability.
  bool reachable = false;
  // Aligned largest node distance between the ramp's end and the given answer, m.
  double branch_distance = std::numeric_limits<double>::quiet_NaN();
  double reachable_score = std::numeric_limits<double>::quiet_NaN();  // the ramp's end, m
  int reachable_face = -1, reachable_edge = -1;
  double path_min_stability_margin = std::numeric_limits<double>::quiet_NaN();  // N/m
  double path_min_margin_fraction = std::numeric_limits<double>::quiet_NaN();   // λ
  double path_min_rod_gap = std::numeric_limits<double>::quiet_NaN();           // m
  double path_min_node_height = std::numeric_limits<double>::quiet_NaN();       // m
  double fold_fraction = std::numeric_limits<double>::quiet_NaN();              // first fold's λ
  double snap_jump = std::numeric_limits<double>::quiet_NaN();  // largest snap, m (0: none)
  int snaps = 0;
  int path_steps = 0;
  int path_corrector_iterations = 0;
  int path_rejected_steps = 0;

  // Tipping point along the ramp: λ* where the score crosses zero, dscore/dλ there (m).
  double tipping_fraction = std::numeric_limits<double>::quiet_NaN();
  double tipping_slope = std::numeric_limits<double>::quiet_NaN();
  bool tipping_by_snap = false;
  // Where it lands: the tipping-point shape rolled rigidly about the tipping edge (the score's
  // face and edge there) until the next node touches the ground (formfind/landing.h: landing
  // nodes, closed or open, rotation angle, CoM ground displacement). With the reachability check,
  // when the ramp tips; empty otherwise.
  std::optional<LandingPrediction> landing;
  // The ramp's equilibrium at the tipping point, its λ and pair (RampResult::tipping_positions).
  Positions tipping_positions;
  double tipping_point_fraction = std::numeric_limits<double>::quiet_NaN();
  int tipping_face = -1, tipping_edge = -1;

  // Robustness over the error box.
  // First-order worst score over the box (lower is better, so the worst is the highest):
  // min over the considered (face, edge) pairs p of φ_p + Σ_c max over the box of g_pc δ_c, with
  // g_p the exact adjoint gradient; an estimate of the worst case (pessimistic against samples,
  // which rarely reach the box's corners), m.
  double robust_bound = std::numeric_limits<double>::quiet_NaN();
  // The score re-solved at the box corner that the first-order bound picks, m.
  double robust_corner_score = std::numeric_limits<double>::quiet_NaN();
  int robust_samples = 0;
  double robust_p95 = std::numeric_limits<double>::quiet_NaN();     // 95th percentile, m
  // The 95th percentile with every invalid sample (a snap on its ramp, rods too close, a node
  // under the support plane, a stroke cable outside the stroke, a ramp that did not complete)
  // counted as +infinity: a robot that
  // snaps or lands on its rods has not taken the step, m.
  double robust_valid_p95 = std::numeric_limits<double>::quiet_NaN();
  double robust_median = std::numeric_limits<double>::quiet_NaN();  // m
  double robust_worst = std::numeric_limits<double>::quiet_NaN();   // largest sampled score, m
  double robust_same_edge_fraction =
      std::numeric_limits<double>::quiet_NaN();  // tips over the same (face, edge)
  double robust_valid_fraction =
      std::numeric_limits<double>::quiet_NaN();  // smooth ramp, standing, rods clear
  // The largest difference between a sample's score and its first-order prediction, m.
  double robust_linearisation_error = std::numeric_limits<double>::quiet_NaN();

  // Cable stroke at the answer (over StepCheckOptions::stroke_cables): shortest and longest cable
  // (m) and the smallest and largest ratio of a cable's length to its rest length.
  double min_cable_length = std::numeric_limits<double>::quiet_NaN();
  double max_cable_length = std::numeric_limits<double>::quiet_NaN();
  double min_length_over_rest = std::numeric_limits<double>::quiet_NaN();
  double max_length_over_rest = std::numeric_limits<double>::quiet_NaN();
  // Cable stroke along the ramp (with the reachability check; the same cables), over its
  // accepted points: the shortest and longest cable length (m), which cable and at which λ, and
  // the smallest and largest length over rest length.
  double path_min_cable_length = std::numeric_limits<double>::quiet_NaN();
  int path_min_cable = -1;
  double path_min_cable_fraction = std::numeric_limits<double>::quiet_NaN();
  double path_max_cable_length = std::numeric_limits<double>::quiet_NaN();
  int path_max_cable = -1;
  double path_max_cable_fraction = std::numeric_limits<double>::quiet_NaN();
  double path_min_length_over_rest = std::numeric_limits<double>::quiet_NaN();
  double path_max_length_over_rest = std::numeric_limits<double>::quiet_NaN();

  // Viability (with gravity, or weightless with landing masses): after the step the robot stands
  // on the face it comes to rest on, under its weight with the step's actuation held
  // (CheckViability, optim/grounded_statics.h). The rest face: with gravity, the momentum-aware
  // roll (formfind/landing.h) of the tipping-point shape over the edge of the score at the
  // answer, when the answer's score is negative; weightless, PredictStepDynamics under the
  // landing masses (step/landing_prediction.h, as the dynamics verification); else the support
  // face.
  bool viable = false;
  std::array<int, 3> viability_nodes{-1, -1, -1};  // the triangle checked
  std::string viability_message;                   // CheckViability's ("viable" or why not)
  // The masses it was checked with: "the model's own" with gravity, else the landing masses'
  // description; their total (kg) and gravity (m/s²).
  std::string viability_masses;
  double viability_total_mass = std::numeric_limits<double>::quiet_NaN();
  double viability_gravity = std::numeric_limits<double>::quiet_NaN();
  // Weightless: the rolled shape was the gravity-aware equilibrium on the support face (else the
  // weightless one: its grounded solve did not converge or folded through the ground).
  bool viability_from_gravity_shape = false;
  // Weightless without landing masses: why the viability is not checked (the options'
  // landing_note; empty: nothing said).
  std::string viability_note;

  double wall_time_s = std::numeric_limits<double>::quiet_NaN();

  std::string BriefReport() const;
};

// One sample of the sampled robustness check: the end of its perturbed ramp.
struct RobustSample {
  // The score at the ramp's end, m; +infinity when the ramp did not complete.
  double score = std::numeric_limits<double>::infinity();
  bool smooth = false;     // no snap-through on the ramp (and completed)
  // Smooth, rods clear, standing and (when StepCheckOptions sets a stroke) every stroke cable
  // within the stroke at every accepted point along it.
  bool valid = false;
  bool same_edge = false;  // ends scored over the answer's (face, edge)
  double max_jump = 0;     // the ramp's largest snap, m (0: none; RampResult::max_jump)
  double fold_fraction = std::numeric_limits<double>::quiet_NaN();  // its first fold's λ
  int warm_landings = 0;   // RampResult::warm_landings of its ramp
  // The shortest and longest stroke cable (StepCheckOptions::stroke_cables, every cable when
  // empty) over the ramp's accepted points, m; NaN when the ramp did not complete or there are
  // no cables.
  double min_cable_length = std::numeric_limits<double>::quiet_NaN();
  double max_cable_length = std::numeric_limits<double>::quiet_NaN();
};

struct RampStartState;  // step_check.cc

// Checks steps of one structure against one set of options; resolves the state before the step
// once (weightless: with the ramp's corrected start and its stability margin, shared by every
// ramp of the checks). Immutable after construction: Check() may be called from several threads.
class StepChecker {
 public:
  // With gravity the checks run on the grounded statics on options.evaluation.support_face: the
  // start is the grounded equilibrium of the start actuation, the ramp FollowGroundedRamp, the
  // robustness gradients GroundedSensitivity, and the viability is checked. Weightless with
  // options.landing, the viability is checked under those masses.
  // Throws std::invalid_argument for invalid options, a start that does not fit the structure or
  // does not converge, gravity without options.evaluation.support_face, gravity with
  // options.landing, landing masses that do not fit the structure, or a stroke cable that is not
  // a cable of the structure (or is listed twice).
  StepChecker(const Structure& structure, const StepCheckOptions& options = {});

  // Checks the step `actuation` (one force per cable, N) whose equilibrium a solver reported at
  // `positions` (3 × #nodes). Throws std::invalid_argument for shapes that do not fit or
  // non-finite values; an equilibrium that is not one (residual above 1e-3 N) fails the checks.
  StepReport Check(const Eigen::VectorXd& actuation, const Positions& positions) const;

  // The samples of the sampled robustness check of the step (one per options().robustness
  // sample, sample i drawn from (seed, i) as in Check, whose robust_* fields summarise them).
  // warm_start: as RobustnessOptions::warm_start. Throws as Check.
  std::vector<RobustSample> RobustSamples(const Eigen::VectorXd& actuation,
                                          const Positions& positions, bool warm_start) const;

  // The same samples, each an independent ramp (as warm_start = false) followed with `ramp`'s
  // step control and tolerances as given (its standing, margin, tipping and recording fields are
  // the samples' own) instead of the samples' plain ramp (options().ramp with initial_step
  // max(initial_step, 0.5) and max_step 1): a reference for the samples' discretisation
  // (FineSampleRamp). Throws as Check, and for invalid ramp options.
  std::vector<RobustSample> RobustSamples(const Eigen::VectorXd& actuation,
                                          const Positions& positions,
                                          const RampOptions& ramp) const;

  const Structure& structure() const { return structure_; }
  const StepCheckOptions& options() const { return options_; }
  const Eigen::VectorXd& start_actuation() const { return start_actuation_; }
  const Positions& start_positions() const { return start_positions_; }
  // The node height the standing checks require, m (options' value, or the largest rod radius).
  double min_node_height() const { return min_node_height_; }
  // The cables the stroke bounds apply to: options' stroke_cables, or every cable when empty.
  const std::vector<int>& stroke_cables() const { return stroke_cables_; }
  // The ramps' shared corrected start (opaque, step_check.cc); null with gravity or when it failed.
  const RampStartState* ramp_start() const { return ramp_start_.get(); }

 private:
  Structure structure_;
  StepCheckOptions options_;
  double min_node_height_;
  std::vector<int> stroke_cables_;  // options' stroke_cables, or every cable when empty
  Eigen::VectorXd start_actuation_;
  Positions start_positions_;
  bool gravity_ = false;                           // the structure has gravity
  std::array<int, 3> support_nodes_{-1, -1, -1};  // with gravity: the support face's nodes
  // Weightless: the ramp's start corrected at λ = 0 (null when that failed: each ramp then
  // reports it).
  std::shared_ptr<const RampStartState> ramp_start_;
  // Weightless with options.landing: the structure with those masses (null otherwise).
  std::shared_ptr<const Structure> landing_robot_;
};

// The robustness samples' plain ramp refined `factor` times, for StepChecker::RobustSamples: the
// initial step max(ramp.initial_step, 0.5), the largest step 1, ramp.min_step and
// ramp.corrector_floor (the acceptance's absolute allowance) each divided by factor; the
// tolerances, the correction ratio and the snap distance as in ramp (path_residual_tolerance, when
// 0, the samples': 1000 residual_tolerance, at most 1e-3 N). Throws
// std::invalid_argument unless factor is finite and >= 1.
RampOptions FineSampleRamp(const RampOptions& ramp, double factor);

// One-shot form of StepChecker(structure, options).Check(actuation, positions).
StepReport CheckStep(const Structure& structure, const Eigen::VectorXd& actuation,
                     const Positions& positions, const StepCheckOptions& options = {});

}  // namespace tensegrity
