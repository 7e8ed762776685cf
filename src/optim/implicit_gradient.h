// Exact gradients of functions of an equilibrium with respect to the actuation forces, by the
// implicit function theorem (docs/architecture.md, "Statics"): at an equilibrium x*(F) the manifold gradient
// g(q, F) of the potential energy vanishes, ∂g/∂F_c = ∇_q l_c (since ∂E/∂F_c = l_c), so
//   dq/dF_c = −H⁻¹ ∇_q l_c   and   dφ/dF_c = −λᵀ ∇_q l_c  with  H λ = ∇_q φ  (adjoint),
// H the Riemannian Hessian of E in the tangent coordinates of optim/rod_coordinates.h. The six
// rigid motions are a null space of H; a gauge (pinned coordinates) removes them, which does not
// change dφ/dF for any φ invariant to rigid motions. One factorisation of H serves every function;
// each function then costs one solve.
#pragma once

#include <limits>
#include <memory>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "formfind/equilibrium.h"
#include "formfind/structure.h"
#include "optim/rod_coordinates.h"

namespace tensegrity {

// A scalar function of the node positions, with its gradient. Implementations must be invariant
// to rigid motions of the whole structure (distances, lengths, the CoM's position relative to
// the structure's own faces): an equilibrium is only defined up to one.
class PositionFunction {
 public:
  virtual ~PositionFunction() = default;
  // The value at `positions` (3 × #nodes, m). When `gradient` is not null, also ∂φ/∂x, resized to
  // 3 × #nodes. Throws std::invalid_argument when the function does not fit the structure (an
  // index out of range).
  virtual double Evaluate(const Structure& structure, const Positions& positions,
                          Positions* gradient) const = 0;
  // For messages: "edge distance (face 3, edge 1)".
  virtual std::string Name() const = 0;
};

// The signed distance from the centre of mass to edge `edge` of closed face `face`, positive
// inside (SignedEdgeDistance(…, CenterOfMass(…)) in formfind/evaluation.h; one term of the score).
class EdgeDistanceFunction final : public PositionFunction {
 public:
  EdgeDistanceFunction(int face, int edge) : face_(face), edge_(edge) {}
  double Evaluate(const Structure& structure, const Positions& positions,
                  Positions* gradient) const override;
  std::string Name() const override;

 private:
  int face_, edge_;
};

// The distance between the axes of rods `rod_a` and `rod_b` (RodAxisDistance in
// formfind/evaluation.h). Its gradient is that of |P − Q| at the closest points P, Q (envelope
// theorem); it is undefined where the axes touch or are exactly parallel with overlapping
// closest points.
class RodAxisDistanceFunction final : public PositionFunction {
 public:
  RodAxisDistanceFunction(int rod_a, int rod_b) : rod_a_(rod_a), rod_b_(rod_b) {}
  double Evaluate(const Structure& structure, const Positions& positions,
                  Positions* gradient) const override;
  std::string Name() const override;

 private:
  int rod_a_, rod_b_;
};

// The length of cable `cable`, m.
class CableLengthFunction final : public PositionFunction {
 public:
  explicit CableLengthFunction(int cable) : cable_(cable) {}
  double Evaluate(const Structure& structure, const Positions& positions,
                  Positions* gradient) const override;
  std::string Name() const override;

 private:
  int cable_;
};

struct SensitivityOptions {
  // Largest residual nodal force (MaxResidualForce) accepted at the given positions, N; > 0.
  // The implicit function theorem needs an equilibrium; the gradients' error grows with the
  // residual (roughly residual / stiffness in the positions).
  double max_residual = 1e-3;
  // Dense LDLᵀ, sparse (Eigen SimplicialLDLT), or the switch by size.
  LinearSolverType linear_solver = LinearSolverType::kAuto;
  // kAuto: dense up to this many free tangent coordinates (5 × #rods − 6); >= 0.
  int dense_max_dimension = kDefaultDenseMaxDimension;
  // The reduced Hessian counts as singular (a mechanism beyond the rigid motions: no gradient)
  // when an LDLᵀ pivot is below this times the largest |pivot| in magnitude; in [0, 1).
  double singular_tolerance = 1e-12;
  // Stability as in NewtonSolverOptions::stability_tolerance; in [0, 1).
  double stability_tolerance = 1e-10;
  // Gradient() refuses a function whose gradient has a rigid-motion component larger than this
  // relative to its size (it is not invariant, so dφ/dF would depend on the gauge); in (0, 1).
  double invariance_tolerance = 1e-6;

  bool IsValid(std::string* why) const;
};

// Sensitivities of one equilibrium. Built once from (structure, actuation, positions): assembles
// and factorises the reduced Hessian at the positions; then each Gradient() is one solve.
// Immutable after construction: const member functions may be called from several threads.
class EquilibriumSensitivity {
 public:
  // `positions` (3 × #nodes) must be an equilibrium under `actuation` (one force per cable, N):
  // they are first put back on the rod lengths (each rod about its midpoint), and everything is
  // evaluated there. Throws std::invalid_argument for invalid options, wrong shapes, non-finite
  // values, or a residual force above options.max_residual.
  EquilibriumSensitivity(const Structure& structure, const Eigen::VectorXd& actuation,
                         const Positions& positions, const SensitivityOptions& options = {});
  ~EquilibriumSensitivity();
  EquilibriumSensitivity(const EquilibriumSensitivity&) = delete;
  EquilibriumSensitivity& operator=(const EquilibriumSensitivity&) = delete;
  EquilibriumSensitivity(EquilibriumSensitivity&&) noexcept;
  EquilibriumSensitivity& operator=(EquilibriumSensitivity&&) noexcept;

  // False when the reduced Hessian is singular beyond the rigid motions: the equilibrium does
  // not depend smoothly on the forces and every gradient is NaN.
  bool nonsingular() const { return nonsingular_; }
  // Stability of the equilibrium from the reduced Hessian's inertia.
  Stability stability() const { return stability_; }
  // Largest residual nodal force at the (projected) positions, N.
  double residual() const { return residual_; }
  // The positions everything is evaluated at (rods exactly R0 long), 3 × #nodes.
  const Positions& positions() const { return positions_; }

  // dφ/dF: one entry per cable (N⁻¹ × the function's unit), by one adjoint solve. NaN entries
  // when !nonsingular(). Throws std::invalid_argument when φ is not invariant to rigid motions
  // (see SensitivityOptions::invariance_tolerance) or does not fit the structure.
  Eigen::VectorXd Gradient(const PositionFunction& function) const;
  // The value of φ at positions().
  double Value(const PositionFunction& function) const;
  // Several functions at once: one column per function (#cables × #functions).
  Eigen::MatrixXd Gradients(const std::vector<const PositionFunction*>& functions) const;

  // d x / d F: (3 · #nodes) × #cables, rows node-major (x_0, y_0, z_0, x_1, …), m/N. Positions are
  // defined only up to a rigid motion: the gauge chosen here moves neither the centre of mass
  // nor the structure's mass-weighted orientation (the rigid-motion component of each column is
  // removed in the mass-weighted least-squares sense). #cables solves.
  Eigen::MatrixXd PositionJacobian() const;
  // d l / d F (#cables × #cables, m/N): symmetric (l = ∂E*/∂F, the Hessian of the minimum
  // energy E*(F)), and negative semi-definite at a stable equilibrium. #cables solves.
  Eigen::MatrixXd CableLengthJacobian() const;

 private:
  // Reduced tangent-coordinate gradient of φ, after the invariance check.
  Eigen::VectorXd ReducedGradient(const PositionFunction& function) const;

  Structure structure_;
  Eigen::VectorXd actuation_;
  SensitivityOptions options_;
  RodConfiguration configuration_;
  Positions positions_;
  std::unique_ptr<TangentSpace> tangent_;
  std::unique_ptr<ReducedHessian> hessian_;
  Eigen::MatrixXd rigid_motions_;    // dimension × 6, tangent coordinates
  Eigen::MatrixXd length_gradients_;  // reduced dimension × #cables: ∇_q l_c
  double residual_ = std::numeric_limits<double>::quiet_NaN();
  bool nonsingular_ = false;
  Stability stability_ = Stability::kNotComputed;
};

}  // namespace tensegrity
