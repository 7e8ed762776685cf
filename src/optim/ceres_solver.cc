#include "optim/ceres_solver.h"

#include <algorithm>
#include <cmath>
#include <memory>
#include <sstream>
#include <stdexcept>
#include <vector>

#include <Eigen/Geometry>
#include <ceres/ceres.h>
#include <ceres/sphere_manifold.h>

#include "formfind/internal/format.h"
#include "formfind/statics.h"
#include "optim/newton_solver.h"
#include "optim/rod_coordinates.h"

namespace tensegrity {
namespace {

std::string Fmt(double value) { return internal::FormatNumber(value, 6); }

// The parameter vector: per rod r, its centre c_r at 6r .. 6r+2 and a unit vector v_r at
// 6r+3 .. 6r+5 on ceres::SphereManifold<3>, with the rod direction u_r = R_rᵀ v_r for a fixed
// rotation R_r that takes the start direction to (1, 1, 1)/√3. Why the rotation: Ceres 2.1's
// SphereManifold<3>::Plus snaps a point within ~1e-8 rad of ±e_z onto the pole (its Householder
// vector treats the tiny off-axis part as zero), a jump that stalls Levenberg–Marquardt at
// ~1e-6 N on structures with rods along z (NTRT's 6BarSphere); starting every v_r 55° from both
// poles keeps it clear of them.
using DirectionFrames = std::vector<Eigen::Matrix3d>;

DirectionFrames StartFrames(const RodConfiguration& start) {
  const Eigen::Vector3d generic = Eigen::Vector3d::Ones().normalized();
  DirectionFrames frames(start.directions.cols());
  for (int r = 0; r < start.directions.cols(); ++r) {
    frames[r] = Eigen::Quaterniond::FromTwoVectors(start.directions.col(r), generic).toRotationMatrix();
  }
  return frames;
}

Positions PositionsFromParameters(const Structure& structure, const DirectionFrames& frames,
                                  const double* parameters) {
  Positions positions(3, structure.num_nodes());
  for (int r = 0; r < structure.num_rods(); ++r) {
    const Rod& rod = structure.rod(r);
    const Eigen::Map<const Eigen::Vector3d> c(parameters + 6 * r);
    const Eigen::Vector3d u = frames[r].transpose() * Eigen::Map<const Eigen::Vector3d>(parameters + 6 * r + 3);
    positions.col(rod.node_a) = c - (0.5 * rod.length) * u;
    positions.col(rod.node_b) = c + (0.5 * rod.length) * u;
  }
  return positions;
}

// ---- Stage 1: the energy as a ceres::GradientProblem ---------------------------------------------

class EnergyFunction final : public ceres::FirstOrderFunction {
 public:
  EnergyFunction(const Structure& structure, const Eigen::VectorXd& actuation,
                 const DirectionFrames& frames)
      : structure_(structure), actuation_(actuation), frames_(frames) {}

  bool Evaluate(const double* parameters, double* cost, double* gradient) const override {
    const Positions positions = PositionsFromParameters(structure_, frames_, parameters);
    Positions node_gradient;
    *cost = EnergyAndNodeGradient(structure_, actuation_, positions, &node_gradient);
    if (!std::isfinite(*cost)) return false;
    if (gradient != nullptr) {
      for (int r = 0; r < structure_.num_rods(); ++r) {
        const Rod& rod = structure_.rod(r);
        const Eigen::Vector3d ga = node_gradient.col(rod.node_a);
        const Eigen::Vector3d gb = node_gradient.col(rod.node_b);
        Eigen::Map<Eigen::Vector3d>(gradient + 6 * r) = ga + gb;
        // ∂E/∂v = R ∂E/∂u.
        Eigen::Map<Eigen::Vector3d>(gradient + 6 * r + 3) = frames_[r] * ((0.5 * rod.length) * (gb - ga));
      }
    }
    return true;
  }

  int NumParameters() const override { return 6 * structure_.num_rods(); }

 private:
  const Structure& structure_;
  const Eigen::VectorXd& actuation_;
  const DirectionFrames& frames_;
};

// (R³ × S²)^#rods: Euclidean centres, ceres::SphereManifold<3> directions.
class RodsManifold final : public ceres::Manifold {
 public:
  explicit RodsManifold(int rods) : rods_(rods) {}

  int AmbientSize() const override { return 6 * rods_; }
  int TangentSize() const override { return 5 * rods_; }

  bool Plus(const double* x, const double* delta, double* x_plus_delta) const override {
    for (int r = 0; r < rods_; ++r) {
      for (int i = 0; i < 3; ++i) x_plus_delta[6 * r + i] = x[6 * r + i] + delta[5 * r + i];
      if (!sphere_.Plus(x + 6 * r + 3, delta + 5 * r + 3, x_plus_delta + 6 * r + 3)) return false;
    }
    return true;
  }

  bool PlusJacobian(const double* x, double* jacobian) const override {
    Eigen::Map<Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>> j(
        jacobian, AmbientSize(), TangentSize());
    j.setZero();
    for (int r = 0; r < rods_; ++r) {
      j.block<3, 3>(6 * r, 5 * r).setIdentity();
      Eigen::Matrix<double, 3, 2, Eigen::RowMajor> sphere;
      if (!sphere_.PlusJacobian(x + 6 * r + 3, sphere.data())) return false;
      j.block<3, 2>(6 * r + 3, 5 * r + 3) = sphere;
    }
    return true;
  }

  bool RightMultiplyByPlusJacobian(const double* x, const int num_rows, const double* ambient_matrix,
                                   double* tangent_matrix) const override {
    using RowMajor = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
    Eigen::Map<const RowMajor> ambient(ambient_matrix, num_rows, AmbientSize());
    Eigen::Map<RowMajor> tangent(tangent_matrix, num_rows, TangentSize());
    for (int r = 0; r < rods_; ++r) {
      Eigen::Matrix<double, 3, 2, Eigen::RowMajor> sphere;
      if (!sphere_.PlusJacobian(x + 6 * r + 3, sphere.data())) return false;
      tangent.middleCols<3>(5 * r) = ambient.middleCols<3>(6 * r);
      tangent.middleCols<2>(5 * r + 3) = ambient.middleCols<3>(6 * r + 3) * sphere;
    }
    return true;
  }

  bool Minus(const double* y, const double* x, double* y_minus_x) const override {
    for (int r = 0; r < rods_; ++r) {
      for (int i = 0; i < 3; ++i) y_minus_x[5 * r + i] = y[6 * r + i] - x[6 * r + i];
      if (!sphere_.Minus(y + 6 * r + 3, x + 6 * r + 3, y_minus_x + 5 * r + 3)) return false;
    }
    return true;
  }

  bool MinusJacobian(const double* x, double* jacobian) const override {
    Eigen::Map<Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>> j(
        jacobian, TangentSize(), AmbientSize());
    j.setZero();
    for (int r = 0; r < rods_; ++r) {
      j.block<3, 3>(5 * r, 6 * r).setIdentity();
      Eigen::Matrix<double, 2, 3, Eigen::RowMajor> sphere;
      if (!sphere_.MinusJacobian(x + 6 * r + 3, sphere.data())) return false;
      j.block<2, 3>(5 * r + 3, 6 * r + 3) = sphere;
    }
    return true;
  }

 private:
  int rods_;
  ceres::SphereManifold<3> sphere_;
};

// Stops a Ceres run as soon as the shared residual measure is below `target`; needs
// update_state_every_iteration so that `parameters` holds the current iterate.
class ResidualCallback final : public ceres::IterationCallback {
 public:
  ResidualCallback(const Structure& structure, const Eigen::VectorXd& actuation,
                   const DirectionFrames& frames, const double* parameters, double target)
      : structure_(structure),
        actuation_(actuation),
        frames_(frames),
        parameters_(parameters),
        target_(target) {}

  ceres::CallbackReturnType operator()(const ceres::IterationSummary& /*summary*/) override {
    residual_ = MaxResidualForce(
        structure_, PositionsFromParameters(structure_, frames_, parameters_), actuation_);
    return residual_ <= target_ ? ceres::SOLVER_TERMINATE_SUCCESSFULLY : ceres::SOLVER_CONTINUE;
  }
  double residual() const { return residual_; }

 private:
  const Structure& structure_;
  const Eigen::VectorXd& actuation_;
  const DirectionFrames& frames_;
  const double* parameters_;
  double target_;
  double residual_ = std::numeric_limits<double>::quiet_NaN();
};

// ---- Stage 2: force balance as least squares --------------------------------------------------

// The residual forces on one rod's two nodes after its axial reaction (statics.h,
// ResidualForces): 6 residuals, N. Parameter blocks: 2 per rod involved (centre, direction); the
// rod itself is rod_blocks 0.
struct RodBalance {
  struct End {
    int block = 0;  // index into the rods involved (0: this rod)
    // The node is c + Rᵀ v · offset, offset = ±R0/2 of that rod: `axis` holds offset · Rᵀ.
    Eigen::Matrix3d axis = Eigen::Matrix3d::Zero();
  };
  struct Term {
    bool at_node_b = false;  // which of this rod's nodes the cable pulls
    End other;               // the cable's other end
    double actuation = 0, rest_length = 0, stiffness = 0;
  };
  std::vector<Term> terms;
  Eigen::Matrix3d half_axis = Eigen::Matrix3d::Zero();  // (R0 / 2) Rᵀ of this rod
  Eigen::Matrix3d frame_transpose = Eigen::Matrix3d::Identity();  // Rᵀ of this rod

  template <typename T>
  bool operator()(T const* const* parameters, T* residual) const {
    using std::sqrt;
    using Vec = Eigen::Matrix<T, 3, 1>;
    const Eigen::Map<const Vec> c(parameters[0]);
    const Eigen::Map<const Vec> v(parameters[1]);
    const Vec half = half_axis * v;
    const Vec u = frame_transpose * v;
    const Vec xa = c - half, xb = c + half;
    Vec fa = Vec::Zero(), fb = Vec::Zero();
    for (const Term& term : terms) {
      Vec d = Eigen::Map<const Vec>(parameters[2 * term.other.block]) +
              term.other.axis * Eigen::Map<const Vec>(parameters[2 * term.other.block + 1]);
      d -= term.at_node_b ? xb : xa;
      const T length = sqrt(d.squaredNorm());
      if (!(length > T(0))) continue;
      const T stretch = length - T(term.rest_length);
      const T tension = stretch > T(0) ? T(term.actuation) + T(term.stiffness) * stretch
                                       : T(term.actuation);
      if (term.at_node_b) {
        fb += (tension / length) * d;
      } else {
        fa += (tension / length) * d;
      }
    }
    const T compression = T(-0.5) * (fb - fa).dot(u);
    Eigen::Map<Vec> residual_a(residual), residual_b(residual + 3);
    residual_a = fa - compression * u;
    residual_b = fb + compression * u;
    return true;
  }
};

}  // namespace

// CeresSolverOptions::IsValid is in equilibrium_solvers.cc, which every build compiles.

CeresSolver::CeresSolver(const CeresSolverOptions& options) : options_(options) {
  std::string why;
  if (!options_.IsValid(&why)) throw std::invalid_argument(why);
}

EquilibriumResult CeresSolver::DoSolve(const Structure& structure,
                                       const Eigen::VectorXd& actuation, const Positions& start,
                                       const SolveControl& control) const {
  const CeresSolverOptions& o = options_;
  // Each stage gets what is left of both its own limit and the caller's deadline.
  auto time_left = [&] { return std::max(1e-6, std::min(o.time_limit_s, control.SecondsLeft())); };
  const int rods = structure.num_rods();
  EquilibriumResult result;

  const RodConfiguration initial = RodConfigurationFromPositions(structure, start);
  const DirectionFrames frames = StartFrames(initial);
  std::vector<double> x(6 * rods);
  for (int r = 0; r < rods; ++r) {
    for (int i = 0; i < 3; ++i) {
      x[6 * r + i] = initial.centers(i, r);
    }
    Eigen::Map<Eigen::Vector3d> v(&x[6 * r + 3]);
    v = (frames[r] * initial.directions.col(r)).normalized();
  }
  auto residual_now = [&] {
    return MaxResidualForce(structure, PositionsFromParameters(structure, frames, x.data()),
                            actuation);
  };
  double residual = residual_now();
  int energy_iterations = 0, polish_iterations = 0;
  std::string stage_message;
  // Whether the polish stopped at its iteration (or own time) cap rather than stalling short of
  // the tolerance (trust region collapsed, no progress, numerical failure): kMaxIterations
  // versus kFailed.
  bool polish_capped = false;

  // Stage 1: L-BFGS on the energy until the residual is below polish_residual.
  if (residual > o.polish_residual && o.max_energy_iterations > 0) {
    ceres::GradientProblem problem(new EnergyFunction(structure, actuation, frames),
                                   new RodsManifold(rods));
    ceres::GradientProblemSolver::Options options;
    options.line_search_direction_type = ceres::LBFGS;
    options.line_search_type = ceres::WOLFE;
    options.max_lbfgs_rank = o.lbfgs_rank;
    options.use_approximate_eigenvalue_bfgs_scaling = true;
    options.max_num_iterations = o.max_energy_iterations;
    options.max_solver_time_in_seconds = time_left();
    options.function_tolerance = 1e-16;
    options.gradient_tolerance = 1e-16;
    options.parameter_tolerance = 1e-16;
    options.logging_type = ceres::SILENT;
    options.update_state_every_iteration = true;
    ResidualCallback callback(structure, actuation, frames, x.data(), o.polish_residual);
    options.callbacks.push_back(&callback);
    ceres::GradientProblemSolver::Summary summary;
    ceres::Solve(options, problem, x.data(), &summary);
    energy_iterations = static_cast<int>(summary.iterations.size()) - 1;
    residual = residual_now();
    if (residual > o.polish_residual) {
      stage_message = "L-BFGS stopped at residual " + Fmt(residual) + " N (" +
                      summary.message + "); ";
    }
  }

  // Stage 2: Levenberg–Marquardt on the force balance.
  if (std::isfinite(residual) && residual > o.residual_tolerance && !control.TimeUp()) {
    ceres::Problem problem;
    for (int r = 0; r < rods; ++r) {
      problem.AddParameterBlock(&x[6 * r], 3);
      problem.AddParameterBlock(&x[6 * r + 3], 3, new ceres::SphereManifold<3>());
    }
    // The cables at each rod, and the rods they reach.
    std::vector<std::vector<int>> cables_at_rod(rods);
    for (int c = 0; c < structure.num_cables(); ++c) {
      const int ra = structure.RodOfNode(structure.cable(c).node_a);
      const int rb = structure.RodOfNode(structure.cable(c).node_b);
      cables_at_rod[ra].push_back(c);
      if (rb != ra) cables_at_rod[rb].push_back(c);
    }
    for (int r = 0; r < rods; ++r) {
      if (cables_at_rod[r].empty()) continue;
      std::vector<int> involved = {r};
      auto block_of = [&](int rod) {
        const auto it = std::find(involved.begin(), involved.end(), rod);
        if (it != involved.end()) return static_cast<int>(it - involved.begin());
        involved.push_back(rod);
        return static_cast<int>(involved.size()) - 1;
      };
      auto end_of = [&](int node) {
        const int rod = structure.RodOfNode(node);
        const Rod& rr = structure.rod(rod);
        RodBalance::End end;
        end.block = block_of(rod);
        end.axis = ((node == rr.node_b ? 0.5 : -0.5) * rr.length) * frames[rod].transpose();
        return end;
      };
      auto* functor = new RodBalance;
      functor->half_axis = (0.5 * structure.rod(r).length) * frames[r].transpose();
      functor->frame_transpose = frames[r].transpose();
      for (int c : cables_at_rod[r]) {
        const Cable& cable = structure.cable(c);
        for (int side = 0; side < 2; ++side) {
          const int here = side == 0 ? cable.node_a : cable.node_b;
          const int there = side == 0 ? cable.node_b : cable.node_a;
          if (structure.RodOfNode(here) != r) continue;
          RodBalance::Term term;
          term.at_node_b = here == structure.rod(r).node_b;
          term.other = end_of(there);
          term.actuation = actuation[c];
          term.rest_length = cable.rest_length;
          term.stiffness = cable.stiffness;
          functor->terms.push_back(term);
        }
      }
      auto* cost = new ceres::DynamicAutoDiffCostFunction<RodBalance, 32>(functor);
      std::vector<double*> blocks;
      for (int rod : involved) {
        cost->AddParameterBlock(3);
        cost->AddParameterBlock(3);
        blocks.push_back(&x[6 * rod]);
        blocks.push_back(&x[6 * rod + 3]);
      }
      cost->SetNumResiduals(6);
      problem.AddResidualBlock(cost, nullptr, blocks);
    }
    ceres::Solver::Options options;
    options.minimizer_type = ceres::TRUST_REGION;
    options.trust_region_strategy_type = ceres::LEVENBERG_MARQUARDT;
    if (rods >= o.sparse_min_rods) {
      options.linear_solver_type = ceres::SPARSE_NORMAL_CHOLESKY;
      options.sparse_linear_algebra_library_type = ceres::SUITE_SPARSE;
    } else {
      options.linear_solver_type = ceres::DENSE_NORMAL_CHOLESKY;
    }
    options.max_num_iterations = o.max_polish_iterations;
    options.max_solver_time_in_seconds = time_left();
    options.function_tolerance = 1e-30;
    options.gradient_tolerance = 1e-30;
    options.parameter_tolerance = 1e-30;
    options.num_threads = 1;
    options.logging_type = ceres::SILENT;
    options.update_state_every_iteration = true;
    ResidualCallback callback(structure, actuation, frames, x.data(), o.residual_tolerance);
    options.callbacks.push_back(&callback);
    ceres::Solver::Summary summary;
    ceres::Solve(options, &problem, &summary);
    polish_iterations = static_cast<int>(summary.iterations.size()) - 1;
    polish_capped = summary.termination_type == ceres::NO_CONVERGENCE;
    residual = residual_now();
    if (residual > o.residual_tolerance) {
      stage_message += "Levenberg-Marquardt stopped (" + summary.message + ")";
    }
  }

  result.positions = PositionsFromParameters(structure, frames, x.data());
  result.iterations = energy_iterations + polish_iterations;
  if (!std::isfinite(residual)) {
    result.termination = EquilibriumTermination::kDiverged;
    result.message = "non-finite residual force";
  } else if (residual <= o.residual_tolerance) {
    result.termination = EquilibriumTermination::kConverged;
    result.message = "converged: " + std::to_string(energy_iterations) + " L-BFGS + " +
                     std::to_string(polish_iterations) + " Levenberg-Marquardt iterations";
    result.stability = EquilibriumStability(structure, actuation, result.positions);
  } else if (control.TimeUp()) {
    result.termination = EquilibriumTermination::kTimeLimit;
    result.message = "wall-clock limit reached at residual " + Fmt(residual) + " N after " +
                     std::to_string(result.iterations) + " iterations";
  } else {
    result.termination =
        polish_capped ? EquilibriumTermination::kMaxIterations : EquilibriumTermination::kFailed;
    result.message = "residual " + Fmt(residual) + " N (tolerance " + Fmt(o.residual_tolerance) +
                     " N): " + stage_message;
  }
  return result;
}

}  // namespace tensegrity
