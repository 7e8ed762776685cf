// Statics on the ground: the equilibrium under self-weight with three support nodes on the ground
// plane, behind the EquilibriumSolver interface (docs/masses-and-gravity.md).
//
// Energy: E(x) = Σ_c [F^a_c l_c + k_c/2 max(l_c − l0_c, 0)²] − Σ_i m_i g·x_i, the node masses m_i
// of NodeMasses (formfind/structure.h), g the model's gravity (Structure::mass_model()). The ground
// is the plane perpendicular to g through the support nodes ("down" d = g/|g|; with g = 0, the
// support face's outward normal at the start). Constraints on the three support nodes s:
//   kSliding   d·x_s = 0 (frictionless, bilateral): the ground pushes along −d only; the gauge is
//              the motions that keep the energy and the heights: the two in-plane translations and
//              the spin about the vertical;
//   kSticking  x_s = x_s at the start, after it is placed on the ground (the feet held by
//              friction where the robot stood): 3-D reactions, no gauge left.
// The normal reactions N_s are reported; one that is negative (the ground would have to pull) means
// the robot has already tipped: with vertical loads only, N_s / weight are the barycentric
// coordinates of the centre of mass's ground projection in the support triangle, so some N_s < 0
// exactly when the score on that face (formfind/evaluation.h) is negative. The solve still
// converges (bilateral) and the result says so (GroundReactions::tipped).
//
// Both solvers place the start on the ground first (a rigid motion: the support face's outward
// normal onto d, the support nodes at height 0) and return positions in that ground frame (height
// = −d·x). Dense linear algebra only (null-space method, QR of the constraint Jacobian): meant for
// robots of tens of rods.
#pragma once

#include <array>
#include <limits>
#include <memory>
#include <string>

#include <Eigen/Core>

#include "formfind/equilibrium.h"
#include "formfind/structure.h"
#include "optim/implicit_gradient.h"
#include "optim/rod_coordinates.h"

namespace tensegrity {

// How the support nodes meet the ground.
enum class GroundContact {
  kSliding,   // frictionless: each support node stays on the plane, free to slide in it
  kSticking,  // each support node held where the placed start has it (enough friction)
};
const char* ToString(GroundContact contact);  // "sliding", "sticking"
// Throws std::invalid_argument for an unknown name.
GroundContact GroundContactFromString(const std::string& name);

// The node triple of closed face `face` (index into structure.closed_faces()). Throws
// std::invalid_argument when the index is out of range.
std::array<int, 3> ClosedFaceNodes(const Structure& structure, int face);

// The ground's forces on the support nodes at an equilibrium.
struct GroundReactions {
  std::array<int, 3> nodes{-1, -1, -1};  // the support nodes
  Eigen::Vector3d down = Eigen::Vector3d::Constant(std::numeric_limits<double>::quiet_NaN());  // unit
  Eigen::Matrix3d forces = Eigen::Matrix3d::Constant(std::numeric_limits<double>::quiet_NaN());  // N, column k on nodes[k]
  Eigen::Vector3d normal = Eigen::Vector3d::Constant(std::numeric_limits<double>::quiet_NaN());  // N, > 0 pushes up
  Eigen::Vector3d tangential = Eigen::Vector3d::Constant(std::numeric_limits<double>::quiet_NaN());  // N, |in-plane part|
  double weight = std::numeric_limits<double>::quiet_NaN();  // total mass × |g|, N
  // Largest |tangential| / normal over the nodes (0 for sliding contact; infinity where a node
  // needs tangential force with no normal force).
  double friction_needed = std::numeric_limits<double>::quiet_NaN();
  bool friction_holds = false;  // friction_needed <= the model's ground_friction
  bool tipped = false;          // some normal reaction < 0: the robot has already tipped
  int lifting_node = -1;        // the node with the smallest normal reaction
  double min_normal = std::numeric_limits<double>::quiet_NaN();  // N
  // Only the support nodes touch the ground in this model (no contact for the others): a
  // structure too soft to carry its weight can fold through the ground plane, hanging from its
  // support nodes. These say so: the CoM's height and the lowest other node's, m (< 0: below).
  double com_height = std::numeric_limits<double>::quiet_NaN();
  double min_node_height = std::numeric_limits<double>::quiet_NaN();
  bool below_ground = false;    // min_node_height < −1e-9 m or com_height <= 0: not standing
};

// Options of both grounded solvers.
struct GroundedStaticsOptions {
  // The three nodes on the ground (node indices, distinct; any triangle: a closed face, an open
  // one, a landing face). ClosedFaceNodes() gives a closed face's.
  std::array<int, 3> support_nodes{-1, -1, -1};
  GroundContact contact = GroundContact::kSliding;
  // Converged when the largest residual nodal force after the rods' and the ground's reactions
  // (least squares) is at most this, N; > 0.
  double residual_tolerance = 1e-9;
  // Newton steps / DR iterations before kMaxIterations; >= 1.
  int max_iterations = 200;
  // Newton: largest change per step of a rod direction (rad) or centre (rod lengths); > 0.
  double max_step = 0.5;
  // Newton: kStable when every LDLᵀ pivot of the null-space Hessian exceeds this × the largest; [0, 1).
  double stability_tolerance = 1e-10;
  // DR: λ of the stiffness-based fictitious masses (Gershgorin bound, as
  // DynamicRelaxationOptions::mass_safety_factor); >= 1.
  double mass_safety_factor = 2.0;

  // Checks the fields that do not need the structure.
  bool IsValid(std::string* why) const;
  // Also the support nodes against the structure (in range). Collinear support nodes are refused
  // per solve (PlaceOnGround), since they depend on the start configuration.
  bool IsValid(const Structure& structure, std::string* why) const;
};

// The direction of gravity (unit) for a configuration: g/|g| when the model has gravity, else the
// outward normal (away from the centre of mass) of the support triangle at `positions`.
Eigen::Vector3d DownDirection(const Structure& structure, const Positions& positions,
                              const std::array<int, 3>& support_nodes);

// `positions` moved rigidly so that the support triangle lies on the ground (height 0, its
// outward normal along DownDirection) and the rest above it when it is a hull face. Throws
// std::invalid_argument when the support nodes are collinear.
Positions PlaceOnGround(const Structure& structure, const Positions& positions,
                        const std::array<int, 3>& support_nodes);

// The ground's reactions at `positions` (an equilibrium of a grounded solver, in its ground frame)
// under `actuation`: the least-squares constraint multipliers. Throws std::invalid_argument for
// wrong shapes or bad support nodes.
GroundReactions ComputeGroundReactions(const Structure& structure, const Eigen::VectorXd& actuation,
                                       const Positions& positions,
                                       const std::array<int, 3>& support_nodes,
                                       GroundContact contact);

// The stability margin of a grounded equilibrium, N/m: the smallest eigenvalue of the null-space
// Hessian Zᵀ H_L Z (the Lagrangian's, gravity and ground reactions included) measured against node
// displacements with their rigid-motion part removed, as StabilityMargin (step/step_check.h) for
// the weightless case: the minimum over shape changes δ that keep the support nodes on the ground
// (and are no gauge motion) of δᵀ H_L δ / |P δx|². Without gravity it equals the weightless
// margin; > 0 at a stable grounded equilibrium, 0 at a fold. `positions`: an equilibrium of a
// grounded solver with the same support nodes and contact (the ground frame). NaN when no shape
// coordinate is left. Throws std::invalid_argument for wrong shapes or bad support nodes.
double GroundedStabilityMargin(const Structure& structure, const Eigen::VectorXd& actuation,
                               const Positions& positions, const std::array<int, 3>& support_nodes,
                               GroundContact contact);

// Newton's method on the rod manifold with the ground constraints (null-space method): registry
// name "grounded-newton". Each step solves (Zᵀ H_L Z + μ I) δz = −Zᵀ g, H_L the Hessian of the
// Lagrangian, Z a basis of the constraints' (and gauge's) null space, retracts, and restores the
// constraints by Gauss–Newton; a backtracking line search on E. Const and thread-safe.
class GroundedNewtonSolver : public EquilibriumSolver {
 public:
  // Throws std::invalid_argument when the options are invalid.
  explicit GroundedNewtonSolver(const GroundedStaticsOptions& options);
  std::string Name() const override { return "grounded-newton"; }
  const GroundedStaticsOptions& options() const { return options_; }

 protected:
  EquilibriumResult DoSolve(const Structure& structure, const Eigen::VectorXd& actuation,
                            const Positions& start, const SolveControl& control) const override;

 private:
  GroundedStaticsOptions options_;
};

// Dynamic relaxation with kinetic damping in node coordinates: gravity as a nodal load, rods and
// ground held by projection of positions and velocities (alternating, to rounding level),
// fictitious masses from the stiffness (Barnes; recomputed at each restart). Registry name
// "grounded-dr". An independent check of GroundedNewtonSolver. Const and thread-safe.
class GroundedDynamicRelaxation : public EquilibriumSolver {
 public:
  // Throws std::invalid_argument when the options are invalid.
  explicit GroundedDynamicRelaxation(const GroundedStaticsOptions& options);
  std::string Name() const override { return "grounded-dr"; }
  const GroundedStaticsOptions& options() const { return options_; }

 protected:
  EquilibriumResult DoSolve(const Structure& structure, const Eigen::VectorXd& actuation,
                            const Positions& start, const SolveControl& control) const override;

 private:
  GroundedStaticsOptions options_;
};

// "newton" → GroundedNewtonSolver, "dr" → GroundedDynamicRelaxation (the weightless names, so that
// --gravity keeps the chosen --solver). Throws std::invalid_argument for another name or invalid
// options.
std::unique_ptr<EquilibriumSolver> MakeGroundedSolver(const std::string& name,
                                                      const GroundedStaticsOptions& options);

// Exact gradients of functions of a grounded equilibrium with respect to the actuation forces (the
// implicit function theorem on the null-space equations Zᵀ g = 0, c = 0): dφ/dF_c = −aᵀ Zᵀ ∇_q l_c
// with (Zᵀ H_L Z) a = Zᵀ ∇_q φ. φ must be invariant to rigid motions (the score, rod gaps).
class GroundedSensitivity {
 public:
  // `positions`: a converged result of a grounded solver with the same support nodes and contact
  // (the ground frame). Throws std::invalid_argument for wrong shapes, bad support nodes, or a
  // residual above max_residual, N.
  GroundedSensitivity(const Structure& structure, const Eigen::VectorXd& actuation,
                      const Positions& positions, const std::array<int, 3>& support_nodes,
                      GroundContact contact, double max_residual = 1e-3);
  ~GroundedSensitivity();
  GroundedSensitivity(const GroundedSensitivity&) = delete;
  GroundedSensitivity& operator=(const GroundedSensitivity&) = delete;

  bool nonsingular() const { return nonsingular_; }
  // By the null-space Hessian's eigenvalues, computed on the first call (thread-safe): the
  // gradients and the ramp's tangent do not need them.
  Stability stability() const;
  double residual() const { return residual_; }
  // dφ/dF, one entry per cable; NaN when !nonsingular().
  Eigen::VectorXd Gradient(const PositionFunction& function) const;
  // The equilibrium's node motion (3 × #nodes, ground frame) per unit of the actuation moving
  // along `direction` (one entry per cable, N): dx = J Z da, (Zᵀ H_L Z) da = −Σ_c direction_c
  // Zᵀ ∇_q l_c (J: the nodes' Jacobian of the rod coordinates). The ramp's tangent dx/dλ for
  // direction = F − F_start. NaN when !nonsingular(). Throws std::invalid_argument for a direction
  // of the wrong size.
  Positions PositionDerivative(const Eigen::VectorXd& direction) const;

 private:
  struct State;
  std::unique_ptr<State> state_;
  bool nonsingular_ = false;
  double residual_ = std::numeric_limits<double>::quiet_NaN();
};

// ---- Viability: does the robot stand after landing? ------------------------------------------------

struct ViabilityOptions {
  // Contact model of the statics on the landing face.
  GroundContact contact = GroundContact::kSliding;
  // Collapse: viable only when the CoM's height at the landing equilibrium is at least this
  // fraction of its height in the landed rigid shape (before it settles); in [0, 1].
  double min_height_ratio = 0.5;
  // No node may be lower than this below the ground (m, >= 0): a node under the ground means the
  // robot rests on another face.
  double ground_tolerance = 1e-9;
  // Convergence of the grounded Newton solve, N; > 0.
  double residual_tolerance = 1e-9;
  int max_iterations = 200;  // grounded Newton steps, >= 1
  bool IsValid(std::string* why) const;
};

struct ViabilityReport {
  bool viable = false;               // every condition below holds
  EquilibriumTermination termination = EquilibriumTermination::kFailed;  // of the landing statics
  std::string message;               // why not viable (the first failed condition), or "viable"
  Stability stability = Stability::kNotComputed;  // of the landing equilibrium
  GroundReactions reactions;         // on the landing nodes
  bool reactions_nonnegative = false;  // every normal reaction >= 0
  // Smallest signed distance (m) of the CoM's ground projection to the landing triangle's edges,
  // positive inside.
  double com_margin = std::numeric_limits<double>::quiet_NaN();
  double start_com_height = std::numeric_limits<double>::quiet_NaN();  // landed rigid shape, m
  double com_height = std::numeric_limits<double>::quiet_NaN();        // at the equilibrium, m
  double height_ratio = std::numeric_limits<double>::quiet_NaN();      // com_height / start_com_height
  double min_node_height = std::numeric_limits<double>::quiet_NaN();   // non-support nodes, m
  Positions positions;               // the landing equilibrium (ground frame), 3 × #nodes
};

// Whether a step ends standing: the gravity statics on `landing_nodes` (e.g.
// LandingPrediction::landing_nodes, formfind/landing.h) with `actuation` still applied, started
// from `landed_positions` (e.g. LandingPrediction::landed_positions). Viable when the solve
// converges to a stable equilibrium with every normal reaction >= 0, the CoM's ground projection
// inside the landing triangle, no node below the ground and the CoM height ratio at least
// options.min_height_ratio. Uses the structure's gravity (a weightless model gets the landing
// triangle's outward normal as "down" and zero weight: then only shape conditions count). Throws
// std::invalid_argument for invalid options, wrong shapes or bad node indices.
ViabilityReport CheckViability(const Structure& structure, const Eigen::VectorXd& actuation,
                               const Positions& landed_positions,
                               const std::array<int, 3>& landing_nodes,
                               const ViabilityOptions& options = {});

}  // namespace tensegrity
