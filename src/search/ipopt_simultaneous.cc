// The simultaneous formulation of the Ipopt strategy (see search/ipopt_strategy.h): positions,
// rod multipliers and forces are all variables, the equilibrium is a set of sparse equality
// constraints, and only candidates verified by a real equilibrium solve count.
//
// Variables z = [x (3 · #nodes, m), λ (#rods, N: each rod's compression),
//                F (n actuated forces, N)].
// Constraints, in order:
//   force balance, 3 per node:  ∂E/∂x_i − Σ_r λ_r ∂ℓ_r/∂x_i = 0 with ∂ℓ_r/∂x = ∓(x_b − x_a)/R0_r
//                               (the rod's reaction, exact when the rod has its length);
//   rod lengths, 1 per rod:     (|x_b − x_a|² − R0²) / (2 R0) = 0;
//   gauge, 6:                   Σ_i (x_i − X_i) / N = 0 and Σ_i X̃_i × (x_i − X_i) / (N R̄) = 0,
//                               X the start equilibrium, X̃ = X − its mean, R̄ the mean rod length
//                               (no translation, no infinitesimal rotation away from X);
//   the ValidityConstraints (rod gaps, cable strokes) as functions of x;
//   stability (when min_stiffness > 0): the soft minimum of the eigenvalues of Bᵀ K B >= the
//                               margin, K the Hessian of the Lagrangian in node coordinates (the
//                               force balance's x-block), B an orthonormal basis of the motions
//                               that keep the rod lengths and are orthogonal to the rigid ones.
// Objective: d_fe(x). Ipopt with an L-BFGS Hessian of the Lagrangian.
#include <algorithm>
#include <cmath>
#include <limits>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>
#include <Eigen/QR>
#include <IpIpoptApplication.hpp>
#include <IpTNLP.hpp>

#include "formfind/statics.h"
#include "optim/implicit_gradient.h"
#include "search/internal/ipopt_support.h"

namespace tensegrity::ipopt_internal {

namespace {

using Ipopt::Index;
using Ipopt::Number;

class SimultaneousNlp final : public SubproblemNlp {
 public:
  SimultaneousNlp(SearchContext* context, int pair, const EvaluatedPoint& start, int verify_every,
                  double min_stiffness)
      : SubproblemNlp(context, pair), problem_(context->problem()),
        structure_(*context->problem().structure),
        constraints_(&context->evaluator().validity_constraints()),
        objective_(context->evaluator().pairs().at(pair).face,
                   context->evaluator().pairs().at(pair).edge),
        verify_every_(verify_every), min_stiffness_(min_stiffness) {
    num_nodes_ = structure_.num_nodes();
    num_rods_ = structure_.num_rods();
    num_forces_ = problem_.dimension();
    num_vars_ = 3 * num_nodes_ + num_rods_ + num_forces_;
    num_rows_ = 3 * num_nodes_ + num_rods_ + 6 + constraints_->size();
    free_motions_ = 3 * num_nodes_ - num_rods_ - 6;
    if (min_stiffness_ > 0 && free_motions_ > 0) {
      stability_row_ = num_rows_++;
      // Soft minimum within min_stiffness / 2 of the true minimum.
      sharpness_ = 2.0 * std::log(static_cast<double>(free_motions_) + 1.0) / min_stiffness_;
    }
    force_var_.assign(structure_.num_cables(), -1);
    for (int i = 0; i < num_forces_; ++i) {
      const int c = problem_.actuated_cables.empty() ? i : problem_.actuated_cables[i];
      force_var_[c] = 3 * num_nodes_ + num_rods_ + i;
    }
    // The start: the start sample's equilibrium, its rods' compressions, its forces.
    reference_ = start.positions;
    const Eigen::Vector3d mean = reference_.rowwise().mean();
    centered_ = reference_.colwise() - mean;
    double rod_sum = 0;
    for (const Rod& rod : structure_.rods()) rod_sum += rod.length;
    length_scale_ = rod_sum / std::max(1, num_rods_);
    const Eigen::VectorXd actuation = problem_.FullActuation(start.decision);
    const Eigen::VectorXd compressions = RodCompressions(
        structure_, reference_, CableForces(structure_, reference_, actuation));
    z0_.resize(num_vars_);
    for (int i = 0; i < num_nodes_; ++i) z0_.segment<3>(3 * i) = reference_.col(i);
    z0_.segment(3 * num_nodes_, num_rods_) = compressions;
    z0_.tail(num_forces_) = start.decision;
    BuildPattern();
    verified_.push_back(start.decision);  // already evaluated by the caller
  }

  bool get_nlp_info(Index& n, Index& m, Index& nnz_jac_g, Index& nnz_h_lag,
                    IndexStyleEnum& index_style) override {
    n = num_vars_;
    m = num_rows_;
    nnz_jac_g = static_cast<Index>(pattern_.size());
    nnz_h_lag = 0;
    index_style = C_STYLE;
    return true;
  }

  bool get_bounds_info(Index n, Number* x_l, Number* x_u, Index m, Number* g_l,
                       Number* g_u) override {
    for (Index j = 0; j < n; ++j) {
      const bool force = j >= 3 * num_nodes_ + num_rods_;
      x_l[j] = force ? problem_.force_min : -kIpoptInfinity;
      x_u[j] = force ? problem_.force_max : kIpoptInfinity;
    }
    const int equalities = 3 * num_nodes_ + num_rods_ + 6;
    for (Index k = 0; k < m; ++k) {
      if (k == stability_row_) {
        g_l[k] = min_stiffness_;
        g_u[k] = kIpoptInfinity;
      } else if (k < equalities) {
        g_l[k] = g_u[k] = 0.0;
      } else {
        g_l[k] = IpoptBound(constraints_->constraints()[k - equalities].lower);
        g_u[k] = IpoptBound(constraints_->constraints()[k - equalities].upper);
      }
    }
    return true;
  }

  bool get_scaling_parameters(Number& obj_scaling, bool& use_x_scaling, Index n,
                              Number* x_scaling, bool& use_g_scaling, Index m,
                              Number* g_scaling) override {
    // Positions in units of the rod length, forces and multipliers in units of the actuator
    // range; balance rows in units of that range; lengths and distances in rod lengths, the
    // objective in millimetres-ish (its value matters to ~1e-5 m).
    const double force_scale = std::max(1.0, problem_.force_max - problem_.force_min);
    obj_scaling = 100.0;
    use_x_scaling = true;
    for (Index j = 0; j < n; ++j) {
      x_scaling[j] = j < 3 * num_nodes_ ? 1.0 / length_scale_ : 1.0 / force_scale;
    }
    use_g_scaling = true;
    for (Index k = 0; k < m; ++k) {
      g_scaling[k] = k < 3 * num_nodes_ ? 1.0 / force_scale : 1.0 / length_scale_;
    }
    if (stability_row_ >= 0) g_scaling[stability_row_] = 1.0 / min_stiffness_;
    return true;
  }

  bool get_starting_point(Index n, bool init_x, Number* x, bool init_z, Number* /*z_L*/,
                          Number* /*z_U*/, Index /*m*/, bool init_lambda,
                          Number* /*lambda*/) override {
    if (!init_x || init_z || init_lambda) return false;
    for (Index j = 0; j < n; ++j) x[j] = z0_[j];
    return true;
  }

  bool eval_f(Index n, const Number* x, bool /*new_x*/, Number& obj_value) override {
    return Guard([&] {
      obj_value = objective_.Evaluate(structure_, PositionsOf(n, x), nullptr);
      return std::isfinite(obj_value);
    });
  }

  bool eval_grad_f(Index n, const Number* x, bool /*new_x*/, Number* grad_f) override {
    return Guard([&] {
      Positions gradient;
      objective_.Evaluate(structure_, PositionsOf(n, x), &gradient);
      for (Index j = 0; j < n; ++j) grad_f[j] = 0.0;
      for (int i = 0; i < num_nodes_; ++i) {
        for (int d = 0; d < 3; ++d) grad_f[3 * i + d] = gradient(d, i);
      }
      last_iterate_ = Eigen::Map<const Eigen::VectorXd>(x, n);
      return gradient.allFinite();
    });
  }

  bool eval_g(Index n, const Number* x, bool /*new_x*/, Index m, Number* g) override {
    return Guard([&] {
      Eigen::VectorXd values;
      Evaluate(n, x, &values, nullptr);
      for (Index k = 0; k < m; ++k) g[k] = values[k];
      return values.allFinite();
    });
  }

  bool eval_jac_g(Index n, const Number* x, bool /*new_x*/, Index /*m*/, Index nele_jac,
                  Index* iRow, Index* jCol, Number* values) override {
    if (values == nullptr) {
      for (Index k = 0; k < nele_jac; ++k) {
        iRow[k] = pattern_[k].first;
        jCol[k] = pattern_[k].second;
      }
      return true;
    }
    return Guard([&] {
      Eigen::MatrixXd jacobian;
      Evaluate(n, x, nullptr, &jacobian);
      for (Index k = 0; k < nele_jac; ++k) {
        values[k] = jacobian(pattern_[k].first, pattern_[k].second);
      }
      return jacobian.allFinite();
    });
  }

  bool intermediate_callback(Ipopt::AlgorithmMode /*mode*/, Index iter, Number /*obj_value*/,
                             Number /*inf_pr*/, Number /*inf_du*/, Number /*mu*/,
                             Number /*d_norm*/, Number /*regularization_size*/,
                             Number /*alpha_du*/, Number /*alpha_pr*/, Index /*ls_trials*/,
                             const Ipopt::IpoptData* /*ip_data*/,
                             Ipopt::IpoptCalculatedQuantities* /*ip_cq*/) override {
    if (!CountIteration()) return false;
    // Gradients are evaluated at accepted iterates only: last_iterate_ is the current one.
    if (iter > 0 && iter % verify_every_ == 0 && last_iterate_.size() == num_vars_) {
      Guard([&] {
        Verify(last_iterate_.tail(num_forces_));
        return true;
      });
    }
    return BudgetLeft();
  }

  void finalize_solution(Ipopt::SolverReturn /*status*/, Index n, const Number* x,
                         const Number* /*z_L*/, const Number* /*z_U*/, Index /*m*/,
                         const Number* /*g*/, const Number* /*lambda*/, Number /*obj_value*/,
                         const Ipopt::IpoptData* /*ip_data*/,
                         Ipopt::IpoptCalculatedQuantities* /*ip_cq*/) override {
    // The optimiser's answer counts only through a real equilibrium solve.
    if (x != nullptr && n == num_vars_) {
      Guard([&] {
        Verify(Eigen::Map<const Eigen::VectorXd>(x, n).tail(num_forces_));
        return true;
      });
    }
  }

 private:

  Positions PositionsOf(Index /*n*/, const Number* z) const {
    Positions positions(3, num_nodes_);
    for (int i = 0; i < num_nodes_; ++i) {
      for (int d = 0; d < 3; ++d) positions(d, i) = z[3 * i + d];
    }
    return positions;
  }

  double Force(int cable, const Number* z) const {
    return force_var_[cable] >= 0 ? z[force_var_[cable]] : problem_.fixed_force;
  }

  // The constraint values and / or the dense Jacobian (num_rows_ × num_vars_) at z.
  void Evaluate(Index n, const Number* z, Eigen::VectorXd* values,
                Eigen::MatrixXd* jacobian) const {
    const Positions x = PositionsOf(n, z);
    if (values != nullptr) values->setZero(num_rows_);
    if (jacobian != nullptr) jacobian->setZero(num_rows_, num_vars_);
    const Eigen::Matrix3d identity = Eigen::Matrix3d::Identity();
    // Cables: ∂E/∂x_a −= t n, ∂E/∂x_b += t n.
    for (int c = 0; c < structure_.num_cables(); ++c) {
      const Cable& cable = structure_.cable(c);
      const Eigen::Vector3d e = x.col(cable.node_b) - x.col(cable.node_a);
      const double l = e.norm();
      if (!(l > 0)) continue;  // coincident ends: energy, no force (rod_coordinates.h)
      const Eigen::Vector3d u = e / l;
      const double t = CableTension(cable, l, Force(c, z));
      const int ra = 3 * cable.node_a, rb = 3 * cable.node_b;
      if (values != nullptr) {
        values->segment<3>(ra) -= t * u;
        values->segment<3>(rb) += t * u;
      }
      if (jacobian != nullptr) {
        const double slope = l > cable.rest_length ? cable.stiffness : 0.0;
        const Eigen::Matrix3d k =
            slope * u * u.transpose() + (t / l) * (identity - u * u.transpose());
        jacobian->block<3, 3>(rb, rb) += k;
        jacobian->block<3, 3>(rb, ra) -= k;
        jacobian->block<3, 3>(ra, ra) += k;
        jacobian->block<3, 3>(ra, rb) -= k;
        if (force_var_[c] >= 0) {
          jacobian->block<3, 1>(rb, force_var_[c]) += u;
          jacobian->block<3, 1>(ra, force_var_[c]) -= u;
        }
      }
    }
    // Rods: the reaction −λ ∂ℓ/∂x, and the length.
    for (int r = 0; r < num_rods_; ++r) {
      const Rod& rod = structure_.rod(r);
      const double lambda = z[3 * num_nodes_ + r];
      const Eigen::Vector3d e = x.col(rod.node_b) - x.col(rod.node_a);
      const int ra = 3 * rod.node_a, rb = 3 * rod.node_b;
      const int row = 3 * num_nodes_ + r;
      const int var = 3 * num_nodes_ + r;
      if (values != nullptr) {
        values->segment<3>(ra) += lambda * e / rod.length;
        values->segment<3>(rb) -= lambda * e / rod.length;
        (*values)[row] = (e.squaredNorm() - rod.length * rod.length) / (2 * rod.length);
      }
      if (jacobian != nullptr) {
        const double s = lambda / rod.length;
        jacobian->block<3, 3>(ra, rb) += s * identity;
        jacobian->block<3, 3>(ra, ra) -= s * identity;
        jacobian->block<3, 3>(rb, ra) += s * identity;
        jacobian->block<3, 3>(rb, rb) -= s * identity;
        jacobian->block<3, 1>(ra, var) += e / rod.length;
        jacobian->block<3, 1>(rb, var) -= e / rod.length;
        jacobian->block<1, 3>(row, ra) -= e.transpose() / rod.length;
        jacobian->block<1, 3>(row, rb) += e.transpose() / rod.length;
      }
    }
    // Gauge.
    const int gauge = 3 * num_nodes_ + num_rods_;
    const double w = 1.0 / num_nodes_;
    const double wr = w / length_scale_;
    for (int i = 0; i < num_nodes_; ++i) {
      const Eigen::Vector3d dx = x.col(i) - reference_.col(i);
      const Eigen::Vector3d p = centered_.col(i);
      if (values != nullptr) {
        values->segment<3>(gauge) += w * dx;
        values->segment<3>(gauge + 3) += wr * p.cross(dx);
      }
      if (jacobian != nullptr) {
        jacobian->block<3, 3>(gauge, 3 * i) += w * identity;
        Eigen::Matrix3d skew;
        skew << 0, -p.z(), p.y(), p.z(), 0, -p.x(), -p.y(), p.x(), 0;
        jacobian->block<3, 3>(gauge + 3, 3 * i) += wr * skew;
      }
    }
    // Rod gaps and cable strokes.
    const int extra = gauge + 6;
    Positions gradient;
    for (int k = 0; k < constraints_->size(); ++k) {
      const ValidityConstraint& constraint = constraints_->constraints()[k];
      const double value =
          constraint.function->Evaluate(structure_, x, jacobian ? &gradient : nullptr);
      if (values != nullptr) (*values)[extra + k] = value;
      if (jacobian != nullptr) {
        for (int node : constraint.nodes) {
          jacobian->block<1, 3>(extra + k, 3 * node) = gradient.col(node).transpose();
        }
      }
    }
    // Stability with a margin.
    if (stability_row_ >= 0) {
      Eigen::VectorXd gradient_z;
      const double value = Stability(z, jacobian != nullptr ? &gradient_z : nullptr);
      if (values != nullptr) (*values)[stability_row_] = value;
      if (jacobian != nullptr) jacobian->row(stability_row_) = gradient_z.transpose();
    }
  }

  // The Hessian of the Lagrangian E − Σ_r λ_r (|x_b − x_a|² / (2 R0_r)) in node coordinates
  // (3N × 3N): the x-block of the force balance's Jacobian.
  Eigen::MatrixXd LagrangianHessian(const Positions& x, const Number* z) const {
    Eigen::MatrixXd k = Eigen::MatrixXd::Zero(3 * num_nodes_, 3 * num_nodes_);
    const Eigen::Matrix3d identity = Eigen::Matrix3d::Identity();
    for (int c = 0; c < structure_.num_cables(); ++c) {
      const Cable& cable = structure_.cable(c);
      const Eigen::Vector3d e = x.col(cable.node_b) - x.col(cable.node_a);
      const double l = e.norm();
      if (!(l > 0)) continue;
      const Eigen::Vector3d u = e / l;
      const double t = CableTension(cable, l, Force(c, z));
      const double slope = l > cable.rest_length ? cable.stiffness : 0.0;
      const Eigen::Matrix3d block =
          slope * u * u.transpose() + (t / l) * (identity - u * u.transpose());
      AddPair(&k, cable.node_a, cable.node_b, block);
    }
    for (int r = 0; r < num_rods_; ++r) {
      const Rod& rod = structure_.rod(r);
      AddPair(&k, rod.node_a, rod.node_b, (-z[3 * num_nodes_ + r] / rod.length) * identity);
    }
    return k;
  }

  // Adds the stiffness `block` of a two-node element: +block on (a, a), (b, b), −block across.
  static void AddPair(Eigen::MatrixXd* k, int a, int b, const Eigen::Matrix3d& block) {
    k->block<3, 3>(3 * a, 3 * a) += block;
    k->block<3, 3>(3 * b, 3 * b) += block;
    k->block<3, 3>(3 * a, 3 * b) -= block;
    k->block<3, 3>(3 * b, 3 * a) -= block;
  }

  // An orthonormal basis (3N × free_motions_) of the node motions that keep every rod's length
  // to first order and are orthogonal to the six rigid motions.
  Eigen::MatrixXd FreeMotions(const Positions& x) const {
    Eigen::MatrixXd c = Eigen::MatrixXd::Zero(3 * num_nodes_, num_rods_ + 6);
    for (int r = 0; r < num_rods_; ++r) {
      const Rod& rod = structure_.rod(r);
      const Eigen::Vector3d e = x.col(rod.node_b) - x.col(rod.node_a);
      c.block<3, 1>(3 * rod.node_a, r) = -e;
      c.block<3, 1>(3 * rod.node_b, r) = e;
    }
    const Eigen::Vector3d mean = x.rowwise().mean();
    for (int i = 0; i < num_nodes_; ++i) {
      const Eigen::Vector3d p = x.col(i) - mean;
      for (int d = 0; d < 3; ++d) {
        c(3 * i + d, num_rods_ + d) = 1.0;
        c.block<3, 1>(3 * i, num_rods_ + 3 + d) = Eigen::Vector3d::Unit(d).cross(p);
      }
    }
    const Eigen::HouseholderQR<Eigen::MatrixXd> qr(c);
    const Eigen::MatrixXd q = qr.householderQ();
    return q.rightCols(free_motions_);
  }

  // The soft minimum of the eigenvalues of Bᵀ K B (B = FreeMotions), N/m: positive means a
  // stable equilibrium (a strict local minimum of the energy on the rod lengths, rigid motions
  // aside). Gradient in z: exact in λ and F (B does not depend on them), central differences in
  // x (B does), by forward differences.
  double Stability(const Number* z, Eigen::VectorXd* gradient) const {
    const Positions x = PositionsOf(num_vars_, z);
    Eigen::MatrixXd modes;  // columns B v_i
    Eigen::VectorXd weights;
    const double value = SoftMinStiffness(x, z, &modes, &weights);
    if (gradient == nullptr) return value;
    gradient->setZero(num_vars_);
    // λ_r and F_c: ds = Σ_i w_i (B v_i)ᵀ ∂K (B v_i).
    const Eigen::Matrix3d identity = Eigen::Matrix3d::Identity();
    auto quadratic = [&](int a, int b, const Eigen::Matrix3d& block) {
      double sum = 0.0;
      for (int i = 0; i < modes.cols(); ++i) {
        const Eigen::Vector3d d = modes.block<3, 1>(3 * a, i) - modes.block<3, 1>(3 * b, i);
        sum += weights[i] * d.dot(block * d);
      }
      return sum;
    };
    for (int r = 0; r < num_rods_; ++r) {
      const Rod& rod = structure_.rod(r);
      (*gradient)[3 * num_nodes_ + r] =
          quadratic(rod.node_a, rod.node_b, (-1.0 / rod.length) * identity);
    }
    for (int c = 0; c < structure_.num_cables(); ++c) {
      if (force_var_[c] < 0) continue;
      const Cable& cable = structure_.cable(c);
      const Eigen::Vector3d e = x.col(cable.node_b) - x.col(cable.node_a);
      const double l = e.norm();
      if (!(l > 0)) continue;
      const Eigen::Vector3d u = e / l;
      (*gradient)[force_var_[c]] =
          quadratic(cable.node_a, cable.node_b, (identity - u * u.transpose()) / l);
    }
    // Positions: forward differences (the value at z is known).
    std::vector<Number> shifted(z, z + num_vars_);
    const double h = 1e-7 * length_scale_;
    for (int j = 0; j < 3 * num_nodes_; ++j) {
      shifted[j] = z[j] + h;
      const double plus = SoftMinStiffness(PositionsOf(num_vars_, shifted.data()),
                                           shifted.data(), nullptr, nullptr);
      shifted[j] = z[j];
      (*gradient)[j] = (plus - value) / h;
    }
    return value;
  }

  double SoftMinStiffness(const Positions& x, const Number* z, Eigen::MatrixXd* modes,
                          Eigen::VectorXd* weights) const {
    const Eigen::MatrixXd basis = FreeMotions(x);
    const Eigen::MatrixXd k = LagrangianHessian(x, z);
    Eigen::MatrixXd reduced = basis.transpose() * k * basis;
    reduced = 0.5 * (reduced + reduced.transpose()).eval();
    const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eigen(
        reduced, modes != nullptr ? Eigen::ComputeEigenvectors : Eigen::EigenvaluesOnly);
    const Eigen::VectorXd& lambda = eigen.eigenvalues();  // increasing
    const double low = lambda[0];
    Eigen::VectorXd w = (-sharpness_ * (lambda.array() - low)).exp();
    const double sum = w.sum();
    if (modes != nullptr) {
      *modes = basis * eigen.eigenvectors();
      *weights = w / sum;
    }
    return low - std::log(sum) / sharpness_;
  }

  // The Jacobian's structure from the structure alone (Ipopt needs it fixed): every entry that
  // can be non-zero, row-major.
  void BuildPattern() {
    std::vector<std::vector<bool>> mask(num_rows_, std::vector<bool>(num_vars_, false));
    auto block = [&](int row, int col, int rows, int cols) {
      for (int a = 0; a < rows; ++a) {
        for (int b = 0; b < cols; ++b) mask[row + a][col + b] = true;
      }
    };
    for (int c = 0; c < structure_.num_cables(); ++c) {
      const Cable& cable = structure_.cable(c);
      const int ra = 3 * cable.node_a, rb = 3 * cable.node_b;
      block(ra, ra, 3, 3);
      block(ra, rb, 3, 3);
      block(rb, ra, 3, 3);
      block(rb, rb, 3, 3);
      if (force_var_[c] >= 0) {
        block(ra, force_var_[c], 3, 1);
        block(rb, force_var_[c], 3, 1);
      }
    }
    for (int r = 0; r < num_rods_; ++r) {
      const Rod& rod = structure_.rod(r);
      const int ra = 3 * rod.node_a, rb = 3 * rod.node_b;
      const int row = 3 * num_nodes_ + r;
      block(ra, ra, 3, 3);
      block(ra, rb, 3, 3);
      block(rb, ra, 3, 3);
      block(rb, rb, 3, 3);
      block(ra, row, 3, 1);
      block(rb, row, 3, 1);
      block(row, ra, 1, 3);
      block(row, rb, 1, 3);
    }
    const int gauge = 3 * num_nodes_ + num_rods_;
    for (int i = 0; i < num_nodes_; ++i) block(gauge, 3 * i, 6, 3);
    const int extra = gauge + 6;
    for (int k = 0; k < constraints_->size(); ++k) {
      for (int node : constraints_->constraints()[k].nodes) block(extra + k, 3 * node, 1, 3);
    }
    if (stability_row_ >= 0) block(stability_row_, 0, 1, num_vars_);
    for (int row = 0; row < num_rows_; ++row) {
      for (int col = 0; col < num_vars_; ++col) {
        if (mask[row][col]) pattern_.emplace_back(row, col);
      }
    }
  }

  // A real equilibrium solve from the structure's start at forces F (clamped to the range),
  // recorded; skipped when already verified or the budget is spent.
  void Verify(const Eigen::VectorXd& forces) {
    Eigen::VectorXd decision = forces;
    for (Eigen::Index i = 0; i < decision.size(); ++i) {
      decision[i] = std::clamp(decision[i], problem_.force_min, problem_.force_max);
    }
    for (const Eigen::VectorXd& done : verified_) {
      if (done == decision) return;
    }
    if (!context_->CanEvaluate()) {
      budget_stop_ = true;
      return;
    }
    verified_.push_back(decision);
    context_->Evaluate(decision);
  }

  const SearchProblem& problem_;
  const Structure& structure_;
  const ValidityConstraints* constraints_;
  EdgeDistanceFunction objective_;
  int verify_every_;
  double min_stiffness_;
  int free_motions_ = 0;
  int stability_row_ = -1;   // the stability constraint's row, −1 without one
  double sharpness_ = 1.0;   // β of the soft minimum, m/N
  int num_nodes_ = 0, num_rods_ = 0, num_forces_ = 0, num_vars_ = 0, num_rows_ = 0;
  std::vector<int> force_var_;  // per cable: its variable index, or −1 when not actuated
  Positions reference_, centered_;
  double length_scale_ = 1.0;
  Eigen::VectorXd z0_;
  std::vector<std::pair<int, int>> pattern_;
  Eigen::VectorXd last_iterate_;
  std::vector<Eigen::VectorXd> verified_;
};

}  // namespace

SubproblemFactory SimultaneousFactory(SearchContext* context, const IpoptStrategyOptions& options) {
  return [context, &options](int pair, const EvaluatedPoint& start) {
    return Ipopt::SmartPtr<SubproblemNlp>(new SimultaneousNlp(
        context, pair, start, options.verify_every, options.min_stiffness));
  };
}

}  // namespace tensegrity::ipopt_internal
