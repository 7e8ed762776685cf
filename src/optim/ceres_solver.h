// Exact statics with Ceres Solver: rods as centre + unit direction on ceres::SphereManifold<3>.
// Two stages: (1) minimise the potential energy E(x) = Σ_c [F^a_c l_c + k_c/2 max(l_c − l0_c, 0)²]
// (docs/architecture.md, "Statics") as a ceres::GradientProblem with L-BFGS, which walks downhill to a local
// minimum (a stable equilibrium, like dynamic relaxation); (2) once the residual force is small,
// polish with Levenberg–Marquardt on the force-balance residuals (each node's residual force after
// its rod's reaction, automatic derivatives), which converges quadratically where the energy's
// rounding noise stalls a line search. Only in the build with TENSEGRITY_WITH_CERES.
#pragma once

#include <string>

#include "formfind/equilibrium.h"

namespace tensegrity {

struct CeresSolverOptions {
  // Converged when the largest residual nodal force after the rods' reactions (MaxResidualForce,
  // formfind/statics.h, the measure every solver uses) is at most this, N; > 0.
  double residual_tolerance = 1e-9;
  // Stage 1 hands over to the Levenberg–Marquardt polish once the residual is below this, N;
  // >= residual_tolerance. Within ~1e-3 N of the balance a six-strut ball is ~1e-5 m from its
  // equilibrium, well inside the polish's basin of quadratic convergence.
  double polish_residual = 1e-3;
  // L-BFGS iterations of stage 1 before handing over regardless; >= 0 (0: polish only, from the
  // start, which can converge to an unstable equilibrium).
  int max_energy_iterations = 2000;
  // Rank (memory) of the L-BFGS approximation; >= 1.
  int lbfgs_rank = 20;
  // Levenberg–Marquardt iterations of the polish; >= 1.
  int max_polish_iterations = 100;
  // The polish solves its normal equations with SuiteSparse (SPARSE_NORMAL_CHOLESKY) from this
  // many rods up, dense normal-equation Cholesky below; >= 1.
  int sparse_min_rods = 40;
  // Cap on the Ceres stages' wall time, s; > 0.
  double time_limit_s = 60.0;

  bool IsValid(std::string* why) const;
};

// Registry name "ceres". Const and thread-safe (every solve builds its own Ceres problems).
// Stability is classified from the reduced Hessian at the solution (as the Newton solver does).
// Each direction is stored as R_r u_r, R_r a fixed rotation taking the start direction to
// (1, 1, 1)/√3: Ceres 2.1's SphereManifold<3>::Plus snaps points within ~1e-8 rad of ±e_z onto
// the pole, which stalls the polish on rods along z; this keeps the parameters clear of it.
class CeresSolver : public EquilibriumSolver {
 public:
  // Throws std::invalid_argument when the options are invalid.
  explicit CeresSolver(const CeresSolverOptions& options = {});

  std::string Name() const override { return "ceres"; }
  const CeresSolverOptions& options() const { return options_; }

 protected:
  EquilibriumResult DoSolve(const Structure& structure, const Eigen::VectorXd& actuation,
                            const Positions& start, const SolveControl& control) const override;

 private:
  CeresSolverOptions options_;
};

}  // namespace tensegrity
