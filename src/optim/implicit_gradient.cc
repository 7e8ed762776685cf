#include "optim/implicit_gradient.h"

#include <algorithm>
#include <cmath>
#include <sstream>
#include <stdexcept>

#include <Eigen/Geometry>
#include <Eigen/LU>

#include "formfind/internal/format.h"
#include "formfind/evaluation.h"
#include "formfind/statics.h"

namespace tensegrity {
namespace {

std::string Fmt(double value) { return internal::FormatNumber(value, 6); }

void CheckShape(const Structure& structure, const Positions& positions, const std::string& who) {
  if (positions.cols() != structure.num_nodes()) {
    throw std::invalid_argument(who + ": " + std::to_string(positions.cols()) +
                                " node positions for " + std::to_string(structure.num_nodes()) +
                                " nodes; must match");
  }
}

}  // namespace

// ---- Ready-made functions ------------------------------------------------------------------------

double EdgeDistanceFunction::Evaluate(const Structure& structure, const Positions& positions,
                                      Positions* gradient) const {
  const int faces = static_cast<int>(structure.closed_faces().size());
  if (face_ < 0 || face_ >= faces || edge_ < 0 || edge_ > 2) {
    throw std::invalid_argument(Name() + ": the structure has " + std::to_string(faces) +
                                " closed faces; face must be in [0, " + std::to_string(faces - 1) +
                                "] and edge in [0, 2]");
  }
  CheckShape(structure, positions, Name());
  const Face& face = structure.closed_faces()[face_];
  const int ia = face.nodes[edge_], ib = face.nodes[(edge_ + 1) % 3], ic = face.nodes[(edge_ + 2) % 3];
  const Eigen::Vector3d p = CenterOfMass(structure, positions);
  const Eigen::Vector3d xa = positions.col(ia);
  // φ = A / (B C): A = (e × f)·(e × q), B = |e × f|, C = |e| with e = b − a, f = c − a,
  // q = p − a; equal to u·(p − a), u the unit in-plane normal of edge ab towards c.
  const Eigen::Vector3d e = positions.col(ib) - xa, f = positions.col(ic) - xa, q = p - xa;
  const double ee = e.dot(e), ff = f.dot(f), ef = e.dot(f), eq = e.dot(q), fq = f.dot(q);
  const double A = ee * fq - ef * eq;
  const double B = std::sqrt(std::max(ee * ff - ef * ef, 0.0));
  const double C = std::sqrt(ee);
  const double value = A / (B * C);
  if (gradient != nullptr) {
    const Eigen::Vector3d dA_de = 2.0 * fq * e - eq * f - ef * q;
    const Eigen::Vector3d dA_df = ee * q - eq * e;
    const Eigen::Vector3d dA_dq = ee * f - ef * e;
    const Eigen::Vector3d dB_de = (ff * e - ef * f) / B;
    const Eigen::Vector3d dB_df = (ee * f - ef * e) / B;
    const Eigen::Vector3d d_de = dA_de / (B * C) - value * (dB_de / B + e / ee);
    const Eigen::Vector3d d_df = dA_df / (B * C) - value * dB_df / B;
    const Eigen::Vector3d d_dq = dA_dq / (B * C);
    gradient->setZero(3, structure.num_nodes());
    gradient->col(ia) -= d_de + d_df + d_dq;
    gradient->col(ib) += d_de;
    gradient->col(ic) += d_df;
    // p = Σ_r m_r (x_a + x_b) / (2 M) + Σ_i (point mass at i) x_i / M.
    const double total_mass = structure.total_mass();
    for (const Rod& rod : structure.rods()) {
      const Eigen::Vector3d share = (0.5 * rod.mass / total_mass) * d_dq;
      gradient->col(rod.node_a) += share;
      gradient->col(rod.node_b) += share;
    }
    if (structure.mass_model().has_point_masses()) {
      const Eigen::VectorXd masses = NodeMasses(structure);
      for (const Rod& rod : structure.rods()) {
        for (int node : {rod.node_a, rod.node_b}) {
          gradient->col(node) += ((masses[node] - 0.5 * rod.mass) / total_mass) * d_dq;
        }
      }
    }
  }
  return value;
}

std::string EdgeDistanceFunction::Name() const {
  return "edge distance (face " + std::to_string(face_) + ", edge " + std::to_string(edge_) + ")";
}

double RodAxisDistanceFunction::Evaluate(const Structure& structure, const Positions& positions,
                                         Positions* gradient) const {
  const int rods = structure.num_rods();
  if (rod_a_ < 0 || rod_a_ >= rods || rod_b_ < 0 || rod_b_ >= rods || rod_a_ == rod_b_) {
    throw std::invalid_argument(Name() + ": rods must be two different indices in [0, " +
                                std::to_string(rods - 1) + "]");
  }
  CheckShape(structure, positions, Name());
  const Rod& ra = structure.rod(rod_a_);
  const Rod& rb = structure.rod(rod_b_);
  const Eigen::Vector3d p0 = positions.col(ra.node_a), p1 = positions.col(ra.node_b);
  const Eigen::Vector3d q0 = positions.col(rb.node_a), q1 = positions.col(rb.node_b);
  const auto [s, t] = SegmentClosestPoints(p0, p1, q0, q1);
  const Eigen::Vector3d delta = (p0 + s * (p1 - p0)) - (q0 + t * (q1 - q0));
  const double value = delta.norm();
  if (gradient != nullptr) {
    // Envelope theorem: the closest-point parameters are stationary (or held at a bound).
    const Eigen::Vector3d n = value > 0 ? Eigen::Vector3d(delta / value) : Eigen::Vector3d::Zero();
    gradient->setZero(3, structure.num_nodes());
    gradient->col(ra.node_a) += (1 - s) * n;
    gradient->col(ra.node_b) += s * n;
    gradient->col(rb.node_a) -= (1 - t) * n;
    gradient->col(rb.node_b) -= t * n;
  }
  return value;
}

std::string RodAxisDistanceFunction::Name() const {
  return "rod axis distance (rods " + std::to_string(rod_a_) + ", " + std::to_string(rod_b_) + ")";
}

double CableLengthFunction::Evaluate(const Structure& structure, const Positions& positions,
                                     Positions* gradient) const {
  if (cable_ < 0 || cable_ >= structure.num_cables()) {
    throw std::invalid_argument(Name() + ": cable index must be in [0, " +
                                std::to_string(structure.num_cables() - 1) + "]");
  }
  CheckShape(structure, positions, Name());
  const Cable& cable = structure.cable(cable_);
  const Eigen::Vector3d delta = positions.col(cable.node_b) - positions.col(cable.node_a);
  const double value = delta.norm();
  if (gradient != nullptr) {
    const Eigen::Vector3d n = value > 0 ? Eigen::Vector3d(delta / value) : Eigen::Vector3d::Zero();
    gradient->setZero(3, structure.num_nodes());
    gradient->col(cable.node_b) += n;
    gradient->col(cable.node_a) -= n;
  }
  return value;
}

std::string CableLengthFunction::Name() const { return "cable length (cable " + std::to_string(cable_) + ")"; }

// ---- EquilibriumSensitivity ----------------------------------------------------------------------

bool SensitivityOptions::IsValid(std::string* why) const {
  auto bad = [&](const std::string& m) {
    if (why) *why = "sensitivity: " + m;
    return false;
  };
  if (!(std::isfinite(max_residual) && max_residual > 0)) {
    return bad("max_residual = " + Fmt(max_residual) + " N; must be finite and > 0");
  }
  if (dense_max_dimension < 0) {
    return bad("dense_max_dimension = " + std::to_string(dense_max_dimension) + "; must be >= 0");
  }
  if (!(singular_tolerance >= 0 && singular_tolerance < 1)) {
    return bad("singular_tolerance = " + Fmt(singular_tolerance) + "; must be in [0, 1)");
  }
  if (!(stability_tolerance >= 0 && stability_tolerance < 1)) {
    return bad("stability_tolerance = " + Fmt(stability_tolerance) + "; must be in [0, 1)");
  }
  if (!(invariance_tolerance > 0 && invariance_tolerance < 1)) {
    return bad("invariance_tolerance = " + Fmt(invariance_tolerance) + "; must be in (0, 1)");
  }
  return true;
}

EquilibriumSensitivity::EquilibriumSensitivity(const Structure& structure,
                                               const Eigen::VectorXd& actuation,
                                               const Positions& positions,
                                               const SensitivityOptions& options)
    : structure_(structure), actuation_(actuation), options_(options) {
  std::string why;
  if (!options_.IsValid(&why)) throw std::invalid_argument(why);
  ValidateActuation(structure_, actuation_);
  CheckShape(structure_, positions, "sensitivity");
  if (!positions.allFinite()) {
    throw std::invalid_argument("sensitivity: a node coordinate is not finite; all must be");
  }
  configuration_ = RodConfigurationFromPositions(structure_, positions);
  positions_ = NodePositions(structure_, configuration_);
  Positions node_gradient;
  EnergyAndNodeGradient(structure_, actuation_, positions_, &node_gradient);
  residual_ = MaxResidualFromNodeGradient(structure_, configuration_, node_gradient);
  if (!(residual_ <= options_.max_residual)) {
    throw std::invalid_argument("sensitivity: the positions are not an equilibrium: residual force " +
                                Fmt(residual_) + " N > max_residual " + Fmt(options_.max_residual) +
                                " N; solve to a tighter tolerance first");
  }
  tangent_ = std::make_unique<TangentSpace>(structure_, configuration_);
  hessian_ = std::make_unique<ReducedHessian>(UseSparse(
      options_.linear_solver, options_.dense_max_dimension, tangent_->reduced_dimension()));
  hessian_->Assemble(structure_, actuation_, positions_, node_gradient, configuration_, *tangent_);
  rigid_motions_ = tangent_->RigidMotions(structure_, configuration_);
  length_gradients_.resize(tangent_->reduced_dimension(), structure_.num_cables());
  for (int c = 0; c < structure_.num_cables(); ++c) {
    Positions g;
    CableLengthFunction(c).Evaluate(structure_, positions_, &g);
    length_gradients_.col(c) = tangent_->Reduce(tangent_->PullBack(structure_, g));
  }
  if (tangent_->reduced_dimension() == 0) {
    nonsingular_ = true;
    return;
  }
  if (hessian_->FactorizeLdlt()) {
    const Eigen::VectorXd pivots = hessian_->LdltPivots();
    const double scale = pivots.cwiseAbs().maxCoeff();
    nonsingular_ = scale > 0 && pivots.cwiseAbs().minCoeff() > options_.singular_tolerance * scale;
    stability_ = StabilityFromPivots(pivots, options_.stability_tolerance);
  }
}

EquilibriumSensitivity::~EquilibriumSensitivity() = default;
EquilibriumSensitivity::EquilibriumSensitivity(EquilibriumSensitivity&&) noexcept = default;
EquilibriumSensitivity& EquilibriumSensitivity::operator=(EquilibriumSensitivity&&) noexcept = default;

double EquilibriumSensitivity::Value(const PositionFunction& function) const {
  return function.Evaluate(structure_, positions_, nullptr);
}

Eigen::VectorXd EquilibriumSensitivity::ReducedGradient(const PositionFunction& function) const {
  Positions node_gradient;
  function.Evaluate(structure_, positions_, &node_gradient);
  const Eigen::VectorXd full = tangent_->PullBack(structure_, node_gradient);
  // Invariance: the derivative along each rigid motion must vanish (relative to the gradient's
  // size times the motion's size).
  const double size = full.norm();
  for (int k = 0; k < rigid_motions_.cols(); ++k) {
    const double along = full.dot(rigid_motions_.col(k));
    if (std::abs(along) > options_.invariance_tolerance * size * rigid_motions_.col(k).norm()) {
      throw std::invalid_argument(
          "sensitivity: " + function.Name() + " changes under a rigid motion (derivative " +
          Fmt(along) + " along motion " + std::to_string(k) +
          "); only functions invariant to rigid motions have a gauge-free gradient");
    }
  }
  return tangent_->Reduce(full);
}

Eigen::VectorXd EquilibriumSensitivity::Gradient(const PositionFunction& function) const {
  const Eigen::VectorXd gradient = ReducedGradient(function);
  if (!nonsingular_) {
    return Eigen::VectorXd::Constant(structure_.num_cables(), std::numeric_limits<double>::quiet_NaN());
  }
  if (gradient.size() == 0) return Eigen::VectorXd::Zero(structure_.num_cables());
  const Eigen::VectorXd adjoint = hessian_->Solve(gradient);
  return -(length_gradients_.transpose() * adjoint);
}

Eigen::MatrixXd EquilibriumSensitivity::Gradients(
    const std::vector<const PositionFunction*>& functions) const {
  Eigen::MatrixXd rhs(tangent_->reduced_dimension(), static_cast<int>(functions.size()));
  for (int k = 0; k < static_cast<int>(functions.size()); ++k) rhs.col(k) = ReducedGradient(*functions[k]);
  if (!nonsingular_) {
    return Eigen::MatrixXd::Constant(structure_.num_cables(), rhs.cols(),
                                     std::numeric_limits<double>::quiet_NaN());
  }
  if (rhs.rows() == 0) return Eigen::MatrixXd::Zero(structure_.num_cables(), rhs.cols());
  return -(length_gradients_.transpose() * hessian_->Solve(rhs));
}

Eigen::MatrixXd EquilibriumSensitivity::PositionJacobian() const {
  const int nodes = structure_.num_nodes(), cables = structure_.num_cables();
  if (!nonsingular_) {
    return Eigen::MatrixXd::Constant(3 * nodes, cables, std::numeric_limits<double>::quiet_NaN());
  }
  Eigen::MatrixXd reduced_step = Eigen::MatrixXd::Zero(tangent_->reduced_dimension(), cables);
  if (reduced_step.rows() > 0) reduced_step = -hessian_->Solve(length_gradients_);
  Eigen::MatrixXd jacobian(3 * nodes, cables);
  for (int c = 0; c < cables; ++c) {
    const Eigen::VectorXd step = tangent_->Expand(reduced_step.col(c));
    for (int i = 0; i < nodes; ++i) {
      const int r = structure_.RodOfNode(i);
      jacobian.block<3, 1>(3 * i, c) = tangent_->NodeJacobian(structure_, i) * step.segment<5>(5 * r);
    }
  }
  // Remove the rigid-motion component (mass-weighted least squares about the centre of mass).
  const Eigen::Vector3d com = CenterOfMass(structure_, positions_);
  Eigen::MatrixXd rigid(3 * nodes, 6);
  Eigen::VectorXd weight(3 * nodes);
  for (int i = 0; i < nodes; ++i) {
    const Eigen::Vector3d arm = positions_.col(i) - com;
    weight.segment<3>(3 * i).setConstant(0.5 * structure_.rod(structure_.RodOfNode(i)).mass);
    for (int k = 0; k < 3; ++k) {
      rigid.block<3, 1>(3 * i, k) = Eigen::Vector3d::Unit(k);
      rigid.block<3, 1>(3 * i, 3 + k) = Eigen::Vector3d::Unit(k).cross(arm);
    }
  }
  const Eigen::MatrixXd weighted = weight.asDiagonal() * rigid;
  const Eigen::MatrixXd normal = rigid.transpose() * weighted;
  const Eigen::MatrixXd coefficients =
      normal.fullPivLu().solve(weighted.transpose() * jacobian);
  jacobian -= rigid * coefficients;
  return jacobian;
}

Eigen::MatrixXd EquilibriumSensitivity::CableLengthJacobian() const {
  const int cables = structure_.num_cables();
  if (!nonsingular_) {
    return Eigen::MatrixXd::Constant(cables, cables, std::numeric_limits<double>::quiet_NaN());
  }
  if (tangent_->reduced_dimension() == 0) return Eigen::MatrixXd::Zero(cables, cables);
  return -(length_gradients_.transpose() * hessian_->Solve(length_gradients_));
}

}  // namespace tensegrity
