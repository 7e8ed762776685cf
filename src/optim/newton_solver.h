// Exact statics by Newton's method on the rod manifold (R³ × S²)^#rods: each rod is a centre and a
// unit direction, so rod lengths hold exactly; the potential energy
// E(x) = Σ_c [F^a_c l_c + k_c/2 max(l_c − l0_c, 0)²] is minimised with its exact gradient and
// Riemannian Hessian (NOTES.md, "Statics"), the six rigid motions removed by a gauge.
#pragma once

#include <string>

#include "formfind/equilibrium.h"
#include "optim/rod_coordinates.h"

namespace tensegrity {

struct NewtonSolverOptions {
  // Converged when the largest residual nodal force after the rods' reactions (MaxResidualForce,
  // formfind/statics.h, the measure every solver uses) is at most this, N; > 0.
  double residual_tolerance = 1e-9;
  // Newton steps before giving up with kMaxIterations; >= 1.
  int max_iterations = 100;
  // Dense LDLᵀ / Cholesky, sparse CHOLMOD, or the automatic switch by size.
  LinearSolverType linear_solver = LinearSolverType::kAuto;
  // kAuto: dense up to this many free tangent coordinates (5 × #rods − 6), sparse above; >= 0.
  int dense_max_dimension = kDefaultDenseMaxDimension;
  // Armijo sufficient-decrease constant of the backtracking line search on E, in (0, 0.5).
  double armijo = 1e-4;
  // Halvings of the step before the line search gives up; >= 1.
  int max_line_search_steps = 40;
  // Largest change per step of a rod's direction (rad) and of its centre (in units of its
  // length); longer Newton steps are shortened before the line search; > 0.
  double max_step = 0.5;
  // Levenberg–Marquardt damping for a Hessian that is not positive definite: the first shift
  // tried, relative to the largest |diagonal entry|; grown tenfold until Cholesky succeeds; > 0.
  double initial_damping = 1e-10;
  // Relative damping beyond which the step fails (kFailed); > initial_damping.
  double max_damping = 1e10;
  // Stability: kStable when every LDLᵀ pivot of the reduced Hessian at the solution exceeds this
  // times the largest |pivot| (positive definite, rigid motions removed); in [0, 1).
  double stability_tolerance = 1e-10;
  // Whether to classify stability at the solution (one extra factorisation).
  bool compute_stability = true;

  bool IsValid(std::string* why) const;
};

// Newton's method with a backtracking line search and Levenberg–Marquardt damping (registry name
// "newton"). Each step solves (H + μ I) δ = −g in the free tangent coordinates, μ = 0 when the
// reduced Hessian H is positive definite, and retracts c ← c + δc, u ← normalise(u + B ξ). Slack
// cables contribute only their actuation term to H (E is C¹ there). Converges on the residual
// measure shared by every solver; reports stability from the reduced Hessian's inertia. Finds
// local minima of E (stable equilibria) from the given start. Const and thread-safe.
class NewtonSolver : public EquilibriumSolver {
 public:
  // Throws std::invalid_argument when the options are invalid.
  explicit NewtonSolver(const NewtonSolverOptions& options = {});

  std::string Name() const override { return "newton"; }
  const NewtonSolverOptions& options() const { return options_; }

 protected:
  EquilibriumResult DoSolve(const Structure& structure, const Eigen::VectorXd& actuation,
                            const Positions& start, const SolveControl& control) const override;

 private:
  NewtonSolverOptions options_;
};

// Stability of an equilibrium found by any solver: the inertia of the reduced Hessian (rigid
// motions removed) at `positions` (3 × #nodes; rod lengths taken from the structure), kStable when
// every LDLᵀ pivot exceeds `relative_tolerance` × the largest |pivot|. Meaningful only at an
// equilibrium. Throws std::invalid_argument for positions or actuation of the wrong shape.
Stability EquilibriumStability(const Structure& structure, const Eigen::VectorXd& actuation,
                               const Positions& positions, double relative_tolerance = 1e-10,
                               LinearSolverType linear_solver = LinearSolverType::kAuto,
                               int dense_max_dimension = kDefaultDenseMaxDimension);

}  // namespace tensegrity
