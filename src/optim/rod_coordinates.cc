#include "optim/rod_coordinates.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <utility>

#include <Eigen/Cholesky>
#include <Eigen/Geometry>
#include <Eigen/CholmodSupport>
#include <Eigen/SparseCholesky>

namespace tensegrity {
namespace {

using Matrix35 = Eigen::Matrix<double, 3, 5>;
using Matrix55 = Eigen::Matrix<double, 5, 5>;

// The sign of a node along its rod: −1 at node_a, +1 at node_b.
double NodeSign(const Rod& rod, int node) { return node == rod.node_b ? 1.0 : -1.0; }

// Stiffness of one cable with respect to its end-to-end vector d = x_b − x_a: the gradient
// t n and the Hessian K = t' n nᵀ + t/l (I − n nᵀ). Returns false when the ends coincide.
bool CableStiffness(const Cable& cable, const Eigen::Vector3d& delta, double actuation,
                    Eigen::Matrix3d* stiffness) {
  const double length = delta.norm();
  if (!(length > 0)) return false;
  const Eigen::Vector3d n = delta / length;
  const double stretch = length - cable.rest_length;
  const double tension = actuation + (stretch > 0 ? cable.stiffness * stretch : 0.0);
  const double slope = stretch > 0 ? cable.stiffness : 0.0;
  // slope n nᵀ + t/l (I − n nᵀ) entry by entry (the same operations as the matrix expression),
  // the upper triangle mirrored: n_i n_j = n_j n_i exactly.
  const double geometric = tension / length;
  for (int j = 0; j < 3; ++j) {
    for (int i = 0; i <= j; ++i) {
      const double nn = n[i] * n[j];
      const double value = slope * nn + geometric * ((i == j ? 1.0 : 0.0) - nn);
      (*stiffness)(i, j) = value;
      (*stiffness)(j, i) = value;
    }
  }
  return true;
}

// Adds the full Hessian (all 5 × #rods tangent coordinates) as 5 × 5 blocks through
// add_block(rod_i, rod_j, block). With `keep_zeros` every cable's blocks are visited even when its
// stiffness is zero or undefined (a fixed sparsity pattern).
template <typename AddBlock>
void AssembleHessianBlocks(const Structure& structure, const Eigen::VectorXd& actuation,
                           const Positions& positions, const Positions& node_gradient,
                           const RodConfiguration& configuration, const TangentSpace& tangent,
                           bool keep_zeros, AddBlock add_block) {
  // Scratch kept per thread: no allocation per call once it has grown.
  thread_local std::vector<Matrix35> jacobians;
  jacobians.resize(structure.num_nodes());
  for (int i = 0; i < structure.num_nodes(); ++i) jacobians[i] = tangent.NodeJacobian(structure, i);
  for (int c = 0; c < structure.num_cables(); ++c) {
    const Cable& cable = structure.cable(c);
    const int ra = structure.RodOfNode(cable.node_a);
    const int rb = structure.RodOfNode(cable.node_b);
    Eigen::Matrix3d k;
    const bool has_stiffness =
        CableStiffness(cable, positions.col(cable.node_b) - positions.col(cable.node_a),
                       actuation[c], &k);
    if (!has_stiffness) {
      if (!keep_zeros) continue;
      k.setZero();
    }
    const Matrix35& ja = jacobians[cable.node_a];
    const Matrix35& jb = jacobians[cable.node_b];
    const Matrix35 kja = k * ja;
    const Matrix35 kjb = k * jb;
    const Matrix55 cross = -(ja.transpose() * kjb);
    add_block(ra, ra, Matrix55(ja.transpose() * kja));
    add_block(rb, rb, Matrix55(jb.transpose() * kjb));
    add_block(ra, rb, cross);
    add_block(rb, ra, Matrix55(cross.transpose()));
  }
  // Curvature of the sphere constraint: −(u · ∂E/∂u) on each direction block.
  for (int r = 0; r < structure.num_rods(); ++r) {
    const Rod& rod = structure.rod(r);
    const double h = 0.5 * rod.length;
    const Eigen::Vector3d grad_u = h * (node_gradient.col(rod.node_b) - node_gradient.col(rod.node_a));
    Matrix55 curvature = Matrix55::Zero();
    curvature(3, 3) = curvature(4, 4) = -configuration.directions.col(r).dot(grad_u);
    add_block(r, r, curvature);
  }
}

}  // namespace

RodConfiguration RodConfigurationFromPositions(const Structure& structure,
                                               const Positions& positions) {
  RodConfiguration configuration;
  configuration.centers.resize(3, structure.num_rods());
  configuration.directions.resize(3, structure.num_rods());
  for (int r = 0; r < structure.num_rods(); ++r) {
    const Rod& rod = structure.rod(r);
    const Eigen::Vector3d a = positions.col(rod.node_a);
    const Eigen::Vector3d b = positions.col(rod.node_b);
    configuration.centers.col(r) = 0.5 * (a + b);
    configuration.directions.col(r) = (b - a).normalized();
  }
  return configuration;
}

void NodePositions(const Structure& structure, const RodConfiguration& configuration,
                   Positions* positions) {
  positions->resize(3, structure.num_nodes());
  for (int r = 0; r < structure.num_rods(); ++r) {
    const Rod& rod = structure.rod(r);
    const Eigen::Vector3d offset = (0.5 * rod.length) * configuration.directions.col(r);
    positions->col(rod.node_a) = configuration.centers.col(r) - offset;
    positions->col(rod.node_b) = configuration.centers.col(r) + offset;
  }
}

Positions NodePositions(const Structure& structure, const RodConfiguration& configuration) {
  Positions positions;
  NodePositions(structure, configuration, &positions);
  return positions;
}

Eigen::Matrix<double, 3, 2> TangentBasis(const Eigen::Vector3d& u) {
  // Cross with the coordinate axis least aligned with u.
  int axis = 0;
  u.cwiseAbs().minCoeff(&axis);
  const Eigen::Vector3d e1 = u.cross(Eigen::Vector3d::Unit(axis)).normalized();
  Eigen::Matrix<double, 3, 2> basis;
  basis.col(0) = e1;
  basis.col(1) = u.cross(e1);
  return basis;
}

TangentSpace::TangentSpace(const Structure& structure, const RodConfiguration& configuration) {
  Build(structure, configuration, nullptr);
}

TangentSpace::TangentSpace(const Structure& structure, const RodConfiguration& configuration,
                           const TangentSpace& previous) {
  Build(structure, configuration, &previous);
}

void TangentSpace::Build(const Structure& structure, const RodConfiguration& configuration,
                         const TangentSpace* previous) {
  const int rods = structure.num_rods();
  center_frames_.assign(rods, Eigen::Matrix3d::Identity());
  direction_bases_.resize(rods);
  for (int r = 0; r < rods; ++r) direction_bases_[r] = TangentBasis(configuration.directions.col(r));
  reduced_index_.assign(5 * rods, 0);
  if (rods == 0) return;
  // Pin rod 0's centre and direction.
  for (int a = 0; a < 5; ++a) reduced_index_[a] = -1;
  // The spin about rod 0's axis moves rod r's centre by u_0 × (c_r − c_0) and its direction by
  // u_0 × u_r; pin the coordinate that moves most (in metres: a direction change moves the
  // rod's ends by R0/2 per radian), aligning that rod's frame or basis with the motion.
  const Eigen::Vector3d c0 = configuration.centers.col(0);
  const Eigen::Vector3d u0 = configuration.directions.col(0);
  int gauge_rod = -1;
  bool pin_direction = false;
  double best = 0;
  for (int r = 1; r < rods; ++r) {
    const double lever = u0.cross(configuration.centers.col(r) - c0).norm();
    const double turn = 0.5 * structure.rod(r).length * u0.cross(configuration.directions.col(r)).norm();
    if (lever > best) {
      best = lever;
      gauge_rod = r;
      pin_direction = false;
    }
    if (turn > best) {
      best = turn;
      gauge_rod = r;
      pin_direction = true;
    }
  }
  if (previous != nullptr && previous->gauge_rod_ >= 0 && previous->gauge_rod_ < rods &&
      gauge_rod >= 0) {
    const int r = previous->gauge_rod_;
    const double kept =
        previous->pin_direction_
            ? 0.5 * structure.rod(r).length * u0.cross(configuration.directions.col(r)).norm()
            : u0.cross(configuration.centers.col(r) - c0).norm();
    if (kept >= 0.5 * best) {
      best = kept;
      gauge_rod = r;
      pin_direction = previous->pin_direction_;
    }
  }
  const double scale = structure.rod(0).length;
  if (gauge_rod >= 0 && best > 1e-9 * scale) {
    gauge_rod_ = gauge_rod;
    pin_direction_ = pin_direction;
    if (pin_direction) {
      const Eigen::Vector3d u = configuration.directions.col(gauge_rod);
      const Eigen::Vector3d w = u0.cross(u).normalized();
      direction_bases_[gauge_rod].col(0) = w;
      direction_bases_[gauge_rod].col(1) = u.cross(w);
      reduced_index_[5 * gauge_rod + 3] = -1;
    } else {
      const Eigen::Vector3d w = u0.cross(configuration.centers.col(gauge_rod) - c0).normalized();
      Eigen::Matrix3d frame;
      frame.col(0) = w;
      frame.rightCols<2>() = TangentBasis(w);
      center_frames_[gauge_rod] = frame;
      reduced_index_[5 * gauge_rod] = -1;
    }
  }
  int next = 0;
  for (int& i : reduced_index_) {
    if (i >= 0) i = next++;
  }
  reduced_dimension_ = next;
}

Eigen::Matrix<double, 3, 5> TangentSpace::NodeJacobian(const Structure& structure,
                                                       int node) const {
  const int r = structure.RodOfNode(node);
  const Rod& rod = structure.rod(r);
  Eigen::Matrix<double, 3, 5> jacobian;
  jacobian.leftCols<3>() = center_frames_[r];
  jacobian.rightCols<2>() = (NodeSign(rod, node) * 0.5 * rod.length) * direction_bases_[r];
  return jacobian;
}

RodConfiguration TangentSpace::Retract(const RodConfiguration& configuration,
                                       const Eigen::VectorXd& step) const {
  RodConfiguration moved = configuration;
  for (int r = 0; r < num_rods(); ++r) {
    moved.centers.col(r) += center_frames_[r] * step.segment<3>(5 * r);
    moved.directions.col(r) =
        (configuration.directions.col(r) + direction_bases_[r] * step.segment<2>(5 * r + 3))
            .normalized();
  }
  return moved;
}

Eigen::VectorXd TangentSpace::PullBack(const Structure& structure,
                                       const Positions& node_gradient) const {
  Eigen::VectorXd gradient(dimension());
  for (int r = 0; r < num_rods(); ++r) {
    const Rod& rod = structure.rod(r);
    const Eigen::Vector3d ga = node_gradient.col(rod.node_a);
    const Eigen::Vector3d gb = node_gradient.col(rod.node_b);
    gradient.segment<3>(5 * r) = center_frames_[r].transpose() * (ga + gb);
    gradient.segment<2>(5 * r + 3) = direction_bases_[r].transpose() * ((0.5 * rod.length) * (gb - ga));
  }
  return gradient;
}

void TangentSpace::PullBackReduced(const Structure& structure, const Positions& node_gradient,
                                   Eigen::VectorXd* reduced) const {
  reduced->resize(reduced_dimension_);
  for (int r = 0; r < num_rods(); ++r) {
    const Rod& rod = structure.rod(r);
    const Eigen::Vector3d ga = node_gradient.col(rod.node_a);
    const Eigen::Vector3d gb = node_gradient.col(rod.node_b);
    Eigen::Matrix<double, 5, 1> g;
    g.head<3>() = center_frames_[r].transpose() * (ga + gb);
    g.tail<2>() = direction_bases_[r].transpose() * ((0.5 * rod.length) * (gb - ga));
    for (int a = 0; a < 5; ++a) {
      const int i = reduced_index_[5 * r + a];
      if (i >= 0) (*reduced)[i] = g[a];
    }
  }
}

void TangentSpace::Rebuild(const Structure& structure, const RodConfiguration& configuration) {
  reduced_dimension_ = 0;
  gauge_rod_ = -1;
  pin_direction_ = false;
  Build(structure, configuration, nullptr);
}

Eigen::MatrixXd TangentSpace::RigidMotions(const Structure& structure,
                                           const RodConfiguration& configuration) const {
  (void)structure;
  Eigen::MatrixXd motions = Eigen::MatrixXd::Zero(dimension(), 6);
  if (num_rods() == 0) return motions;
  const Eigen::Vector3d c0 = configuration.centers.col(0);
  for (int k = 0; k < 3; ++k) {
    const Eigen::Vector3d axis = Eigen::Vector3d::Unit(k);
    for (int r = 0; r < num_rods(); ++r) {
      motions.block<3, 1>(5 * r, k) = center_frames_[r].transpose() * axis;
      const Eigen::Vector3d dc = axis.cross(configuration.centers.col(r) - c0);
      const Eigen::Vector3d du = axis.cross(configuration.directions.col(r));
      motions.block<3, 1>(5 * r, 3 + k) = center_frames_[r].transpose() * dc;
      motions.block<2, 1>(5 * r + 3, 3 + k) = direction_bases_[r].transpose() * du;
    }
  }
  return motions;
}

Eigen::VectorXd TangentSpace::Reduce(const Eigen::VectorXd& full) const {
  Eigen::VectorXd reduced(reduced_dimension_);
  for (int i = 0; i < dimension(); ++i) {
    if (reduced_index_[i] >= 0) reduced[reduced_index_[i]] = full[i];
  }
  return reduced;
}

Eigen::VectorXd TangentSpace::Expand(const Eigen::VectorXd& reduced) const {
  Eigen::VectorXd full = Eigen::VectorXd::Zero(dimension());
  for (int i = 0; i < dimension(); ++i) {
    if (reduced_index_[i] >= 0) full[i] = reduced[reduced_index_[i]];
  }
  return full;
}

void TangentSpace::Expand(const Eigen::VectorXd& reduced, Eigen::VectorXd* full) const {
  full->setZero(dimension());
  for (int i = 0; i < dimension(); ++i) {
    if (reduced_index_[i] >= 0) (*full)[i] = reduced[reduced_index_[i]];
  }
}

namespace {

// The rotation matrix of the rotation vector w (axis w / |w|, angle |w|).
Eigen::Matrix3d RotationOf(const Eigen::Vector3d& w) {
  const double angle = w.norm();
  if (!(angle > 0)) return Eigen::Matrix3d::Identity();
  return Eigen::AngleAxisd(angle, w / angle).toRotationMatrix();
}

}  // namespace

CorotationalRetraction::CorotationalRetraction(const Structure& structure)
    : parent_(structure.num_rods(), -2), fit_nodes_(structure.num_rods()) {
  const int num_rods = structure.num_rods();
  std::vector<std::vector<int>> rod_neighbours(num_rods);
  for (int r = 0; r < num_rods; ++r) {
    fit_nodes_[r] = {structure.rod(r).node_a, structure.rod(r).node_b};
  }
  for (int c = 0; c < structure.num_cables(); ++c) {
    const int a = structure.cable(c).node_a, b = structure.cable(c).node_b;
    const int ra = structure.RodOfNode(a), rb = structure.RodOfNode(b);
    fit_nodes_[ra].push_back(b);
    fit_nodes_[rb].push_back(a);
    if (ra != rb) {
      rod_neighbours[ra].push_back(rb);
      rod_neighbours[rb].push_back(ra);
    }
  }
  order_.reserve(num_rods);
  for (int root = 0; root < num_rods; ++root) {
    if (parent_[root] != -2) continue;
    parent_[root] = -1;
    std::size_t head = order_.size();
    order_.push_back(root);
    while (head < order_.size()) {
      const int p = order_[head++];
      for (int q : rod_neighbours[p]) {
        if (parent_[q] != -2) continue;
        parent_[q] = p;
        order_.push_back(q);
      }
    }
  }
}

RodConfiguration CorotationalRetraction::Retract(const Structure& structure,
                                                 const TangentSpace& tangent,
                                                 const RodConfiguration& configuration,
                                                 const Positions& positions,
                                                 const Eigen::VectorXd& step) const {
  const int num_rods = structure.num_rods();
  Eigen::Matrix3Xd center_steps(3, num_rods), rotations(3, num_rods);
  Positions node_steps(3, structure.num_nodes());
  for (int r = 0; r < num_rods; ++r) {
    const Rod& rod = structure.rod(r);
    const Eigen::Vector3d dc = tangent.center_frame(r) * step.segment<3>(5 * r);
    const Eigen::Vector3d du =
        (0.5 * rod.length) * (tangent.direction_basis(r) * step.segment<2>(5 * r + 3));
    center_steps.col(r) = dc;
    node_steps.col(rod.node_a) = dc - du;
    node_steps.col(rod.node_b) = dc + du;
  }
  for (int r = 0; r < num_rods; ++r) {
    // Least-squares rigid motion (t, ω) of the rod's neighbourhood: δx_i ≈ t + ω × (x_i − x̄).
    const std::vector<int>& nodes = fit_nodes_[r];
    Eigen::Vector3d mean_position = Eigen::Vector3d::Zero(), mean_step = Eigen::Vector3d::Zero();
    for (int i : nodes) {
      mean_position += positions.col(i);
      mean_step += node_steps.col(i);
    }
    mean_position /= static_cast<double>(nodes.size());
    mean_step /= static_cast<double>(nodes.size());
    Eigen::Matrix3d inertia = Eigen::Matrix3d::Zero();
    Eigen::Vector3d moment = Eigen::Vector3d::Zero();
    for (int i : nodes) {
      const Eigen::Vector3d p = positions.col(i) - mean_position;
      inertia += p.squaredNorm() * Eigen::Matrix3d::Identity() - p * p.transpose();
      moment += p.cross(node_steps.col(i) - mean_step);
    }
    // Collinear neighbourhoods leave the spin about their line free: a tiny ridge picks the
    // smallest rotation.
    inertia.diagonal().array() += 1e-12 * inertia.trace() + 1e-300;
    rotations.col(r) = inertia.ldlt().solve(moment);
  }
  RodConfiguration moved = configuration;
  for (int q : order_) {
    const int p = parent_[q];
    if (p < 0) {
      moved.centers.col(q) = configuration.centers.col(q) + center_steps.col(q);
    } else {
      const Eigen::Vector3d offset = configuration.centers.col(q) - configuration.centers.col(p);
      const Eigen::Vector3d offset_step = center_steps.col(q) - center_steps.col(p);
      const Eigen::Vector3d mean_rotation = 0.5 * (rotations.col(p) + rotations.col(q));
      moved.centers.col(q) = moved.centers.col(p) + RotationOf(mean_rotation) * offset +
                             (offset_step - mean_rotation.cross(offset));
    }
    const Eigen::Vector3d u = configuration.directions.col(q);
    const Eigen::Vector3d du = tangent.direction_basis(q) * step.segment<2>(5 * q + 3);
    const Eigen::Vector3d w = rotations.col(q);
    moved.directions.col(q) = (RotationOf(w) * u + (du - w.cross(u))).normalized();
  }
  return moved;
}

void CorotationalRetraction::RotationMaps(
    const Structure& structure, const TangentSpace& tangent, const Positions& positions,
    std::vector<std::vector<int>>* rods_out,
    std::vector<std::vector<Eigen::Matrix<double, 3, 5>>>* blocks_out) const {
  const int num_rods = structure.num_rods();
  std::vector<std::vector<int>>& rods = *rods_out;
  std::vector<std::vector<Eigen::Matrix<double, 3, 5>>>& blocks = *blocks_out;
  rods.assign(num_rods, {});
  blocks.assign(num_rods, {});
  for (int r = 0; r < num_rods; ++r) {
    const std::vector<int>& nodes = fit_nodes_[r];
    Eigen::Vector3d mean_position = Eigen::Vector3d::Zero();
    for (int i : nodes) mean_position += positions.col(i);
    mean_position /= static_cast<double>(nodes.size());
    Eigen::Matrix3d inertia = Eigen::Matrix3d::Zero();
    for (int i : nodes) {
      const Eigen::Vector3d p = positions.col(i) - mean_position;
      inertia += p.squaredNorm() * Eigen::Matrix3d::Identity() - p * p.transpose();
    }
    inertia.diagonal().array() += 1e-12 * inertia.trace() + 1e-300;
    const Eigen::Matrix3d inverse = inertia.inverse();
    for (int i : nodes) {
      const Eigen::Vector3d p = positions.col(i) - mean_position;
      Eigen::Matrix3d cross;
      cross << 0, -p.z(), p.y(), p.z(), 0, -p.x(), -p.y(), p.x(), 0;
      const int q = structure.RodOfNode(i);
      const Eigen::Matrix<double, 3, 5> block = inverse * cross * tangent.NodeJacobian(structure, i);
      auto it = std::find(rods[r].begin(), rods[r].end(), q);
      if (it == rods[r].end()) {
        rods[r].push_back(q);
        blocks[r].push_back(block);
      } else {
        blocks[r][it - rods[r].begin()] += block;
      }
    }
  }
}

Eigen::Matrix3Xd CorotationalRetraction::SubtreeForces(const Structure& structure,
                                                       const Positions& node_gradient) const {
  const int num_rods = structure.num_rods();
  Eigen::Matrix3Xd subtree(3, num_rods);
  for (int r = 0; r < num_rods; ++r) {
    const Rod& rod = structure.rod(r);
    subtree.col(r) = node_gradient.col(rod.node_a) + node_gradient.col(rod.node_b);
  }
  for (int k = num_rods - 1; k >= 0; --k) {
    const int q = order_[k];
    if (parent_[q] >= 0) subtree.col(parent_[q]) += subtree.col(q);
  }
  return subtree;
}

// The 3 × 3 form of tree edge p → q's term (offset d, subtree force sum S) and of rod q's
// direction term (SecondOrderTerm's comment).
namespace {
Eigen::Matrix3d EdgeForm(const Eigen::Vector3d& d, const Eigen::Vector3d& sum) {
  return 0.5 * (d * sum.transpose() + sum * d.transpose()) -
         d.dot(sum) * Eigen::Matrix3d::Identity();
}
Eigen::Matrix3d DirectionForm(const Rod& rod, const Eigen::Vector3d& u,
                              const Positions& node_gradient) {
  const Eigen::Vector3d gu =
      (0.5 * rod.length) * (node_gradient.col(rod.node_b) - node_gradient.col(rod.node_a));
  const Eigen::Vector3d w = gu - u.dot(gu) * u;
  return 0.5 * (u * w.transpose() + w * u.transpose());
}
}  // namespace

CorotationalRetraction::SecondOrderOperator CorotationalRetraction::SecondOrderOperatorAt(
    const Structure& structure, const TangentSpace& tangent, const RodConfiguration& configuration,
    const Positions& positions, const Positions& node_gradient) const {
  const int num_rods = structure.num_rods();
  std::vector<std::vector<int>> rods;
  std::vector<std::vector<Eigen::Matrix<double, 3, 5>>> blocks;
  RotationMaps(structure, tangent, positions, &rods, &blocks);
  const Eigen::Matrix3Xd subtree = SubtreeForces(structure, node_gradient);
  SecondOrderOperator g;
  g.reduced_index_ = tangent.reduced_index();
  g.parent_ = parent_;
  g.rod_begin_.reserve(num_rods + 1);
  g.rod_begin_.push_back(0);
  g.edge_.assign(num_rods, Eigen::Matrix3d::Zero());
  g.rod_.resize(num_rods);
  for (int r = 0; r < num_rods; ++r) {
    g.rods_.insert(g.rods_.end(), rods[r].begin(), rods[r].end());
    g.blocks_.insert(g.blocks_.end(), blocks[r].begin(), blocks[r].end());
    g.rod_begin_.push_back(static_cast<int>(g.rods_.size()));
    const int p = parent_[r];
    if (p >= 0) {
      g.edge_[r] = EdgeForm(configuration.centers.col(r) - configuration.centers.col(p),
                            subtree.col(r));
    }
    g.rod_[r] = DirectionForm(structure.rod(r), configuration.directions.col(r), node_gradient);
  }
  return g;
}

Eigen::VectorXd CorotationalRetraction::SecondOrderOperator::Apply(const Eigen::VectorXd& v) const {
  const int num_rods = static_cast<int>(parent_.size());
  const std::vector<int>& index = reduced_index_;
  Eigen::VectorXd full = Eigen::VectorXd::Zero(5 * num_rods);
  for (int k = 0; k < 5 * num_rods; ++k) {
    if (index[k] >= 0) full[k] = v[index[k]];
  }
  // ω_r = W_r δ, then the dual τ_r of each rod's rotation: ½ a_e ω̄_e to both ends of each
  // edge (ω̄_e = ½ (ω_p + ω_q)), b_r ω_r to the rod; G δ = Σ_r W_rᵀ τ_r.
  Eigen::Matrix3Xd omega(3, num_rods), tau(3, num_rods);
  for (int r = 0; r < num_rods; ++r) {
    Eigen::Vector3d w = Eigen::Vector3d::Zero();
    for (int k = rod_begin_[r]; k < rod_begin_[r + 1]; ++k) {
      w += blocks_[k] * full.segment<5>(5 * rods_[k]);
    }
    omega.col(r) = w;
  }
  for (int r = 0; r < num_rods; ++r) tau.col(r) = rod_[r] * omega.col(r);
  for (int q = 0; q < num_rods; ++q) {
    const int p = parent_[q];
    if (p < 0) continue;
    const Eigen::Vector3d t = 0.25 * (edge_[q] * (omega.col(p) + omega.col(q)));
    tau.col(p) += t;
    tau.col(q) += t;
  }
  Eigen::VectorXd out_full = Eigen::VectorXd::Zero(5 * num_rods);
  for (int r = 0; r < num_rods; ++r) {
    for (int k = rod_begin_[r]; k < rod_begin_[r + 1]; ++k) {
      out_full.segment<5>(5 * rods_[k]) += blocks_[k].transpose() * tau.col(r);
    }
  }
  Eigen::VectorXd out(v.size());
  for (int k = 0; k < 5 * num_rods; ++k) {
    if (index[k] >= 0) out[index[k]] = out_full[k];
  }
  return out;
}

Eigen::SparseMatrix<double> CorotationalRetraction::SecondOrderTerm(
    const Structure& structure, const TangentSpace& tangent, const RodConfiguration& configuration,
    const Positions& positions, const Positions& node_gradient) const {
  // The operator's rotation maps and 3 × 3 forms, assembled: Σ W_aᵀ A W_b over each term's rods.
  const SecondOrderOperator g =
      SecondOrderOperatorAt(structure, tangent, configuration, positions, node_gradient);
  const int num_rods = structure.num_rods();
  const std::vector<int>& index = g.reduced_index_;
  std::vector<Eigen::Triplet<double>> triplets;
  auto add = [&](const std::vector<int>& rs, const std::vector<Eigen::Matrix<double, 3, 5>>& ws,
                 const Eigen::Matrix3d& a) {
    for (std::size_t x = 0; x < rs.size(); ++x) {
      for (std::size_t y = 0; y < rs.size(); ++y) {
        const Eigen::Matrix<double, 5, 5> m = ws[x].transpose() * a * ws[y];
        for (int i = 0; i < 5; ++i) {
          const int ri = index[5 * rs[x] + i];
          if (ri < 0) continue;
          for (int j = 0; j < 5; ++j) {
            const int rj = index[5 * rs[y] + j];
            if (rj < 0) continue;
            triplets.emplace_back(ri, rj, m(i, j));
          }
        }
      }
    }
  };
  // Rod r's rotation map W_r: the rods it reads and their 3 × 5 blocks.
  auto rods_of = [&](int r) {
    return std::vector<int>(g.rods_.begin() + g.rod_begin_[r], g.rods_.begin() + g.rod_begin_[r + 1]);
  };
  auto blocks_of = [&](int r) {
    return std::vector<Eigen::Matrix<double, 3, 5>>(g.blocks_.begin() + g.rod_begin_[r],
                                                    g.blocks_.begin() + g.rod_begin_[r + 1]);
  };
  for (int q = 0; q < num_rods; ++q) {
    const int p = parent_[q];
    if (p >= 0) {
      // The edge's mean rotation ω̄ = ½ (W_p + W_q) δ.
      std::vector<int> rs = rods_of(p);
      std::vector<Eigen::Matrix<double, 3, 5>> ws;
      for (const auto& b : blocks_of(p)) ws.push_back(0.5 * b);
      for (int k = g.rod_begin_[q]; k < g.rod_begin_[q + 1]; ++k) {
        auto it = std::find(rs.begin(), rs.end(), g.rods_[k]);
        if (it == rs.end()) {
          rs.push_back(g.rods_[k]);
          ws.push_back(0.5 * g.blocks_[k]);
        } else {
          ws[it - rs.begin()] += 0.5 * g.blocks_[k];
        }
      }
      add(rs, ws, g.edge_[q]);
    }
    add(rods_of(q), blocks_of(q), g.rod_[q]);
  }
  Eigen::SparseMatrix<double> result(tangent.reduced_dimension(), tangent.reduced_dimension());
  result.setFromTriplets(triplets.begin(), triplets.end());
  return result;
}

double EnergyAndNodeGradient(const Structure& structure, const Eigen::VectorXd& actuation,
                             const Positions& positions, Positions* node_gradient) {
  node_gradient->setZero(3, structure.num_nodes());
  double energy = 0;
  for (int c = 0; c < structure.num_cables(); ++c) {
    const Cable& cable = structure.cable(c);
    const Eigen::Vector3d delta = positions.col(cable.node_b) - positions.col(cable.node_a);
    const double length = delta.norm();
    const double stretch = length - cable.rest_length;
    const double taut = stretch > 0 ? stretch : 0.0;
    energy += actuation[c] * length + 0.5 * cable.stiffness * taut * taut;
    if (!(length > 0)) continue;
    const Eigen::Vector3d g = ((actuation[c] + cable.stiffness * taut) / length) * delta;
    node_gradient->col(cable.node_b) += g;
    node_gradient->col(cable.node_a) -= g;
  }
  return energy;
}

double MaxResidualFromNodeGradient(const Structure& structure,
                                   const RodConfiguration& configuration,
                                   const Positions& node_gradient) {
  double worst_squared = 0;
  for (int r = 0; r < structure.num_rods(); ++r) {
    const Rod& rod = structure.rod(r);
    const Eigen::Vector3d d = configuration.directions.col(r);
    // Forces are minus the gradient; the compression C = −(F_b − F_a)·d / 2 (statics.cc).
    const Eigen::Vector3d fa = -node_gradient.col(rod.node_a);
    const Eigen::Vector3d fb = -node_gradient.col(rod.node_b);
    const double compression = -0.5 * (fb - fa).dot(d);
    worst_squared = std::max(worst_squared, (fa - compression * d).squaredNorm());
    worst_squared = std::max(worst_squared, (fb + compression * d).squaredNorm());
  }
  return std::sqrt(worst_squared);
}

Eigen::MatrixXd ReducedHessianDense(const Structure& structure, const Eigen::VectorXd& actuation,
                                    const Positions& positions, const Positions& node_gradient,
                                    const RodConfiguration& configuration,
                                    const TangentSpace& tangent) {
  Eigen::MatrixXd hessian;
  ReducedHessianDenseInto(structure, actuation, positions, node_gradient, configuration, tangent,
                          &hessian);
  return hessian;
}

namespace {

// k u for a 3 × 3 k and a 3-vector u, each entry summed in the order Eigen's fixed-size lazy
// product k * J (3 × 3 by 3 × 5, SSE2 packets of two rows) sums it: rows 0 and 1 as
// (k_i0 u_0 + k_i1 u_1) + k_i2 u_2, row 2 as k_20 u_0 + (k_21 u_1 + k_22 u_2). The bitwise test
// DenseAssemblyEqualsTheFullHessiansFreeBlockExactly holds this to the general products.
inline Eigen::Vector3d ProductAsEigen(const Eigen::Matrix3d& k, const Eigen::Vector3d& u) {
  Eigen::Vector3d out;
  out[0] = (k(0, 0) * u[0] + k(0, 1) * u[1]) + k(0, 2) * u[2];
  out[1] = (k(1, 0) * u[0] + k(1, 1) * u[1]) + k(1, 2) * u[2];
  out[2] = k(2, 0) * u[0] + (k(2, 1) * u[1] + k(2, 2) * u[2]);
  return out;
}

// vᵀ w summed as Eigen's Jᵀ (K J) (5 × 3 by 3 × 5) sums every entry: (v_0 w_0 + v_1 w_1) + v_2 w_2.
inline double DotAsEigen(const Eigen::Vector3d& v, const Eigen::Vector3d& w) {
  return (v[0] * w[0] + v[1] * w[1]) + v[2] * w[2];
}

// The blocks Jaᵀ K Ja, Jbᵀ K Jb and −Jaᵀ K Jb of one cable whose two rods have identity centre
// frames (every rod but the spin's gauge rod when it pins a centre coordinate): J = [I, V] with
// V = ±h B (3 × 2), so K J = [K, K V] and the centre rows of Jᵀ (K J) are K J itself, entry for
// entry the same sums as the general products (a product by 1 and additions of zeros are exact).
// Only the blocks a caller uses are computed: `need_a` / `need_b` say whether rod a / b has a
// free coordinate.
void IdentityFrameBlocks(const Eigen::Matrix3d& k, const Matrix35& ja, const Matrix35& jb,
                         bool need_a, bool need_b, Matrix55* aa, Matrix55* bb, Matrix55* ab) {
  Eigen::Matrix<double, 3, 2> kva, kvb;
  for (int m = 0; m < 2; ++m) {
    kva.col(m) = ProductAsEigen(k, ja.col(3 + m));
    kvb.col(m) = ProductAsEigen(k, jb.col(3 + m));
  }
  // Column b of K J: K's column or K V's.
  auto kj_col = [&](const Eigen::Matrix<double, 3, 2>& kv, int b) -> Eigen::Vector3d {
    return b < 3 ? Eigen::Vector3d(k.col(b)) : Eigen::Vector3d(kv.col(b - 3));
  };
  if (need_a) {
    for (int b = 0; b < 5; ++b) {
      const Eigen::Vector3d col = kj_col(kva, b);
      aa->block<3, 1>(0, b) = col;
      (*aa)(3, b) = DotAsEigen(ja.col(3), col);
      (*aa)(4, b) = DotAsEigen(ja.col(4), col);
    }
  }
  if (need_b) {
    for (int b = 0; b < 5; ++b) {
      const Eigen::Vector3d col = kj_col(kvb, b);
      bb->block<3, 1>(0, b) = col;
      (*bb)(3, b) = DotAsEigen(jb.col(3), col);
      (*bb)(4, b) = DotAsEigen(jb.col(4), col);
    }
  }
  if (need_a && need_b) {
    for (int b = 0; b < 5; ++b) {
      const Eigen::Vector3d col = kj_col(kvb, b);
      ab->block<3, 1>(0, b) = -col;
      (*ab)(3, b) = -DotAsEigen(ja.col(3), col);
      (*ab)(4, b) = -DotAsEigen(ja.col(4), col);
    }
  }
}

}  // namespace

void ReducedHessianDenseInto(const Structure& structure, const Eigen::VectorXd& actuation,
                             const Positions& positions, const Positions& node_gradient,
                             const RodConfiguration& configuration, const TangentSpace& tangent,
                             Eigen::MatrixXd* hessian_out) {
  // Straight into the free rows and columns: every entry receives the same additions in the same
  // order as the full matrix would (the same bits as gathering FullHessianDense's), but with the
  // blocks of identity centre frames computed by the reduced sums of IdentityFrameBlocks, and
  // none for a rod without free coordinates. Scratch is kept per thread.
  const std::vector<int>& index = tangent.reduced_index();
  const int rods = structure.num_rods();
  // A rod's first reduced coordinate when its five are free (and so consecutive), else −1;
  // whether it has any free coordinate; whether its centre frame is the identity.
  // A rod's free coordinates: how many, their local numbers (ascending) and reduced indices.
  struct FreeCoordinates {
    int count = 0;
    int local[5];
    int reduced[5];
  };
  thread_local std::vector<int> first;
  thread_local std::vector<char> any_free, identity;
  thread_local std::vector<FreeCoordinates> free;
  thread_local std::vector<Matrix35> jacobians;
  first.assign(rods, -1);
  any_free.assign(rods, 0);
  identity.assign(rods, 0);
  free.assign(rods, FreeCoordinates{});
  for (int r = 0; r < rods; ++r) {
    bool all_free = true;
    for (int a = 0; a < 5; ++a) {
      all_free = all_free && index[5 * r + a] >= 0;
      any_free[r] = any_free[r] || index[5 * r + a] >= 0;
      if (index[5 * r + a] >= 0) {
        free[r].local[free[r].count] = a;
        free[r].reduced[free[r].count] = index[5 * r + a];
        ++free[r].count;
      }
    }
    if (all_free) first[r] = index[5 * r];
    identity[r] = tangent.center_frame(r) == Eigen::Matrix3d::Identity();
  }
  jacobians.resize(structure.num_nodes());
  for (int i = 0; i < structure.num_nodes(); ++i) jacobians[i] = tangent.NodeJacobian(structure, i);
  const int n = tangent.reduced_dimension();
  hessian_out->setZero(n, n);
  Eigen::MatrixXd& hessian = *hessian_out;
  // (Each free entry gets one addition, the blocks in the cables' order: the same sums as the full
  // matrix's.)
  auto add_block = [&](int ri, int rj, const Matrix55& block) {
    if (first[ri] >= 0 && first[rj] >= 0) {
      hessian.block<5, 5>(first[ri], first[rj]) += block;
      return;
    }
    const FreeCoordinates& rows = free[ri];
    const FreeCoordinates& cols = free[rj];
    for (int q = 0; q < cols.count; ++q) {
      double* column = hessian.data() + static_cast<Eigen::Index>(cols.reduced[q]) * n;
      const double* source = block.data() + 5 * cols.local[q];
      for (int p = 0; p < rows.count; ++p) column[rows.reduced[p]] += source[rows.local[p]];
    }
  };
  for (int c = 0; c < structure.num_cables(); ++c) {
    const Cable& cable = structure.cable(c);
    const int ra = structure.RodOfNode(cable.node_a);
    const int rb = structure.RodOfNode(cable.node_b);
    const bool need_a = any_free[ra], need_b = any_free[rb];
    if (!need_a && !need_b) continue;
    Eigen::Matrix3d k;
    if (!CableStiffness(cable, positions.col(cable.node_b) - positions.col(cable.node_a),
                        actuation[c], &k)) {
      continue;
    }
    const Matrix35& ja = jacobians[cable.node_a];
    const Matrix35& jb = jacobians[cable.node_b];
    if (identity[ra] && identity[rb]) {
      Matrix55 aa, bb, ab;
      IdentityFrameBlocks(k, ja, jb, need_a, need_b, &aa, &bb, &ab);
      if (need_a) add_block(ra, ra, aa);
      if (need_b) add_block(rb, rb, bb);
      if (need_a && need_b) {
        add_block(ra, rb, ab);
        add_block(rb, ra, Matrix55(ab.transpose()));
      }
      continue;
    }
    // As AssembleHessianBlocks.
    const Matrix35 kja = k * ja;
    const Matrix35 kjb = k * jb;
    const Matrix55 cross = -(ja.transpose() * kjb);
    add_block(ra, ra, Matrix55(ja.transpose() * kja));
    add_block(rb, rb, Matrix55(jb.transpose() * kjb));
    add_block(ra, rb, cross);
    add_block(rb, ra, Matrix55(cross.transpose()));
  }
  // Curvature of the sphere constraint: −(u · ∂E/∂u) on each direction block.
  for (int r = 0; r < rods; ++r) {
    if (!any_free[r]) continue;
    const Rod& rod = structure.rod(r);
    const double h = 0.5 * rod.length;
    const Eigen::Vector3d grad_u = h * (node_gradient.col(rod.node_b) - node_gradient.col(rod.node_a));
    Matrix55 curvature = Matrix55::Zero();
    curvature(3, 3) = curvature(4, 4) = -configuration.directions.col(r).dot(grad_u);
    add_block(r, r, curvature);
  }
}

Eigen::MatrixXd FullHessianDense(const Structure& structure, const Eigen::VectorXd& actuation,
                                 const Positions& positions, const Positions& node_gradient,
                                 const RodConfiguration& configuration, const TangentSpace& tangent) {
  Eigen::MatrixXd full = Eigen::MatrixXd::Zero(tangent.dimension(), tangent.dimension());
  AssembleHessianBlocks(structure, actuation, positions, node_gradient, configuration, tangent,
                        /*keep_zeros=*/false, [&](int ri, int rj, const Matrix55& block) {
                          full.block<5, 5>(5 * ri, 5 * rj) += block;
                        });
  return full;
}

Eigen::SparseMatrix<double> ReducedHessianSparse(const Structure& structure,
                                                 const Eigen::VectorXd& actuation,
                                                 const Positions& positions,
                                                 const Positions& node_gradient,
                                                 const RodConfiguration& configuration,
                                                 const TangentSpace& tangent) {
  const std::vector<int>& index = tangent.reduced_index();
  std::vector<Eigen::Triplet<double>> triplets;
  triplets.reserve(100 * structure.num_cables() + 25 * structure.num_rods());
  AssembleHessianBlocks(structure, actuation, positions, node_gradient, configuration, tangent,
                        /*keep_zeros=*/true, [&](int ri, int rj, const Matrix55& block) {
                          for (int b = 0; b < 5; ++b) {
                            const int j = index[5 * rj + b];
                            if (j < 0) continue;
                            for (int a = 0; a < 5; ++a) {
                              const int i = index[5 * ri + a];
                              if (i >= 0) triplets.emplace_back(i, j, block(a, b));
                            }
                          }
                        });
  Eigen::SparseMatrix<double> hessian(tangent.reduced_dimension(), tangent.reduced_dimension());
  hessian.setFromTriplets(triplets.begin(), triplets.end());
  return hessian;
}

const char* ToString(LinearSolverType type) {
  switch (type) {
    case LinearSolverType::kAuto: return "auto";
    case LinearSolverType::kDense: return "dense";
    case LinearSolverType::kSparse: return "sparse";
  }
  return "unknown";
}

LinearSolverType LinearSolverTypeFromString(const std::string& name) {
  for (auto t : {LinearSolverType::kAuto, LinearSolverType::kDense, LinearSolverType::kSparse}) {
    if (name == ToString(t)) return t;
  }
  throw std::invalid_argument("linear solver '" + name + "': unknown; must be auto, dense or sparse");
}

bool UseSparse(LinearSolverType type, int dense_max_dimension, int dimension) {
  switch (type) {
    case LinearSolverType::kDense: return false;
    case LinearSolverType::kSparse: return true;
    case LinearSolverType::kAuto: return dimension > dense_max_dimension;
  }
  return false;
}

// ---- ReducedHessian ------------------------------------------------------------------------------

namespace {

// The pattern of the reduced Hessian (dimension × dimension, every entry an explicit zero): the
// 5 × 5 blocks of each rod with itself and of every pair of rods a cable joins, less the pinned
// coordinates (`index`: TangentSpace::reduced_index). The pattern of ReducedHessianSparse, built
// from the adjacency in O(entries) instead of from ~100 triplets per cable.
Eigen::SparseMatrix<double> BlockPattern(const Structure& structure, const std::vector<int>& index,
                                         int dimension) {
  const int rods = structure.num_rods();
  std::vector<std::vector<int>> neighbours(rods);
  for (int r = 0; r < rods; ++r) neighbours[r].push_back(r);
  for (const Cable& cable : structure.cables()) {
    const int ra = structure.RodOfNode(cable.node_a), rb = structure.RodOfNode(cable.node_b);
    if (ra == rb) continue;
    neighbours[ra].push_back(rb);
    neighbours[rb].push_back(ra);
  }
  std::vector<int> free_count(rods, 0);
  for (int r = 0; r < rods; ++r) {
    std::sort(neighbours[r].begin(), neighbours[r].end());
    neighbours[r].erase(std::unique(neighbours[r].begin(), neighbours[r].end()),
                        neighbours[r].end());
    for (int a = 0; a < 5; ++a) free_count[r] += index[5 * r + a] >= 0 ? 1 : 0;
  }
  Eigen::VectorXi column_sizes = Eigen::VectorXi::Zero(dimension);
  for (int r = 0; r < rods; ++r) {
    int rows = 0;
    for (int q : neighbours[r]) rows += free_count[q];
    for (int b = 0; b < 5; ++b) {
      if (index[5 * r + b] >= 0) column_sizes[index[5 * r + b]] = rows;
    }
  }
  Eigen::SparseMatrix<double> pattern(dimension, dimension);
  pattern.reserve(column_sizes);
  // Free coordinates are numbered in rod order, so the rows of a column come out sorted.
  for (int r = 0; r < rods; ++r) {
    for (int b = 0; b < 5; ++b) {
      const int j = index[5 * r + b];
      if (j < 0) continue;
      for (int q : neighbours[r]) {
        for (int a = 0; a < 5; ++a) {
          const int i = index[5 * q + a];
          if (i >= 0) pattern.insert(i, j) = 0.0;
        }
      }
    }
  }
  pattern.makeCompressed();
  return pattern;
}

// CHOLMOD and the sparse LDLᵀ, created only for the sparse path (cholmod_start is not free).
struct SparseFactors {
  SparseFactors() {
    // LLᵀ always: CHOLMOD's simplicial default is LDLᵀ, which factorises indefinite matrices
    // without complaint, and the damped Newton step needs a definiteness test.
    cholmod.setMode(Eigen::CholmodSimplicialLLt);
    cholmod.cholmod().print = 0;  // not-positive-definite is an expected answer here
  }
  Eigen::CholmodDecomposition<Eigen::SparseMatrix<double>, Eigen::Upper> cholmod;
  bool cholmod_analysed = false;
  // CHOLMOD factorises the matrix permuted once per analysis: left to its own fill-reducing
  // ordering it forms A(p, p) by two transposes into fresh memory at every factorisation (at
  // 10,000 members a fifth of a Newton solve's time, most of it page faults). The analysis takes
  // CHOLMOD's ordering p (AMD, postordered, as before), builds the upper triangle of A(p, p)
  // once, and analyses that with the natural ordering: the same factor, the same sums in the
  // same order, without the copies. order[k] = p[k]: the row of A that is row k of A(p, p).
  std::vector<int> order;
  Eigen::SparseMatrix<double> permuted;  // upper triangle of A(p, p)
  std::vector<int> permuted_source;      // per value of `permuted`: its index in A's values
  bool permuted_current = false;         // `permuted` holds the last assembly's values
  std::vector<int> analysed_index;  // the gauge (reduced_index) the CHOLMOD analysis was made for
  // Fixed-pattern assembly: for the gauge `slots_index`, the position in sparse_matrix_'s value
  // array of every entry AssembleHessianBlocks visits (in its order), −1 for pinned ones.
  std::vector<int> slots;
  std::vector<int> slots_index;
  Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>, Eigen::Lower> ldlt;
  // The inertia-correcting LDLᵀ (FactorizeModifiedLdlt), analysed once per gauge.
  Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>, Eigen::Lower> modified_ldlt;
  bool modified_analysed = false;
};

// The Cholesky analysis of `matrix` (symmetric, its upper triangle read): CHOLMOD's ordering p
// with the solver's settings, the upper triangle of A(p, p) with the value map into `matrix`,
// and CHOLMOD's analysis of that with the natural ordering (SparseFactors::order).
void AnalyseCholesky(const Eigen::SparseMatrix<double>& matrix, SparseFactors* sparse) {
  cholmod_common& common = sparse->cholmod.cholmod();
  const int n = static_cast<int>(matrix.rows());
  // The ordering CHOLMOD picks for the matrix itself (the same settings as the factorisation).
  common.nmethods = 0;
  common.postorder = 1;

  cholmod_sparse view = Eigen::viewAsCholmod(matrix.selfadjointView<Eigen::Upper>());
  cholmod_factor* symbolic = cholmod_analyze(&view, &common);
  if (symbolic == nullptr) throw std::runtime_error("reduced Hessian: CHOLMOD analysis failed");
  const int* perm = static_cast<const int*>(symbolic->Perm);
  sparse->order.assign(perm, perm + n);
  cholmod_free_factor(&symbolic, &common);
  std::vector<int> position(n);
  for (int k = 0; k < n; ++k) position[sparse->order[k]] = k;

  // Upper triangle of A(p, p): entry (i, j) of A's upper triangle goes to
  // (min(p⁻¹ i, p⁻¹ j), max(...)); rows sorted within each column.
  std::vector<int> counts(n + 1, 0);
  for (int j = 0; j < n; ++j) {
    for (Eigen::SparseMatrix<double>::InnerIterator it(matrix, j); it; ++it) {
      if (it.row() > j) continue;
      ++counts[std::max(position[it.row()], position[j]) + 1];
    }
  }
  for (int j = 0; j < n; ++j) counts[j + 1] += counts[j];
  const int entries = counts[n];
  std::vector<std::pair<int, int>> row_and_source(entries);
  std::vector<int> next(counts.begin(), counts.end() - 1);
  const int* outer = matrix.outerIndexPtr();
  const int* inner = matrix.innerIndexPtr();
  for (int j = 0; j < n; ++j) {
    for (int k = outer[j]; k < outer[j + 1]; ++k) {
      const int i = inner[k];
      if (i > j) continue;
      const int a = position[i], b = position[j];
      row_and_source[next[std::max(a, b)]++] = {std::min(a, b), k};
    }
  }
  sparse->permuted.resize(n, n);
  sparse->permuted.resizeNonZeros(entries);
  sparse->permuted_source.resize(entries);
  int* permuted_outer = sparse->permuted.outerIndexPtr();
  int* permuted_inner = sparse->permuted.innerIndexPtr();
  for (int j = 0; j < n; ++j) {
    permuted_outer[j] = counts[j];
    std::sort(row_and_source.begin() + counts[j], row_and_source.begin() + counts[j + 1]);
    for (int k = counts[j]; k < counts[j + 1]; ++k) {
      permuted_inner[k] = row_and_source[k].first;
      sparse->permuted_source[k] = row_and_source[k].second;
    }
  }
  permuted_outer[n] = entries;
  std::fill(sparse->permuted.valuePtr(), sparse->permuted.valuePtr() + entries, 0.0);

  // The factorisation on A(p, p) as it is.
  common.nmethods = 1;
  common.method[0].ordering = CHOLMOD_NATURAL;
  common.postorder = 0;
  sparse->cholmod.analyzePattern(sparse->permuted);
}

}  // namespace

struct ReducedHessian::Factors {
  enum class Kind { kNone, kCholesky, kLdlt, kModifiedLdlt } kind = Kind::kNone;
  Eigen::VectorXd modified_pivots;  // max(|d|, min_pivot) of FactorizeModifiedLdlt
  int negative_pivots = 0;
  Eigen::LLT<Eigen::MatrixXd> dense_llt;
  Eigen::LDLT<Eigen::MatrixXd> dense_ldlt;
  Eigen::MatrixXd shifted;  // dense H + shift I (kept to avoid reallocation)
  std::unique_ptr<SparseFactors> sparse;
};

ReducedHessian::ReducedHessian(bool sparse) : sparse_(sparse), factors_(std::make_unique<Factors>()) {
  if (sparse_) factors_->sparse = std::make_unique<SparseFactors>();
}

ReducedHessian::~ReducedHessian() = default;

int ReducedHessian::dimension() const {
  return sparse_ ? static_cast<int>(sparse_matrix_.rows()) : static_cast<int>(dense_.rows());
}

void ReducedHessian::Assemble(const Structure& structure, const Eigen::VectorXd& actuation,
                              const Positions& positions, const Positions& node_gradient,
                              const RodConfiguration& configuration, const TangentSpace& tangent) {
  factors_->kind = Factors::Kind::kNone;
  if (sparse_) {
    SparseFactors& sparse = *factors_->sparse;
    const std::vector<int>& index = tangent.reduced_index();
    if (sparse.slots.empty() || sparse.slots_index != index) {
      // First assembly for this gauge: the pattern from the rods' adjacency, then the value slot
      // of every visited entry, then the values added in place as by every later assembly (the
      // same sums in the same order as ReducedHessianSparse's triplets).
      sparse_matrix_ = BlockPattern(structure, index, tangent.reduced_dimension());
      sparse.slots.clear();
      AssembleHessianBlocks(structure, actuation, positions, node_gradient, configuration, tangent,
                            /*keep_zeros=*/true, [&](int ri, int rj, const Matrix55&) {
                              for (int b = 0; b < 5; ++b) {
                                const int j = index[5 * rj + b];
                                for (int a = 0; a < 5; ++a) {
                                  const int i = index[5 * ri + a];
                                  if (i < 0 || j < 0) {
                                    sparse.slots.push_back(-1);
                                    continue;
                                  }
                                  const int* begin = sparse_matrix_.innerIndexPtr() +
                                                     sparse_matrix_.outerIndexPtr()[j];
                                  const int* end = sparse_matrix_.innerIndexPtr() +
                                                   sparse_matrix_.outerIndexPtr()[j + 1];
                                  sparse.slots.push_back(static_cast<int>(
                                      std::lower_bound(begin, end, i) -
                                      sparse_matrix_.innerIndexPtr()));
                                }
                              }
                            });
      sparse.slots_index = index;
      // A new pattern (after AddMatrix's wider one, say): the analyses were of another matrix.
      sparse.cholmod_analysed = false;
      sparse.modified_analysed = false;
    }
    {
      std::fill(sparse_matrix_.valuePtr(), sparse_matrix_.valuePtr() + sparse_matrix_.nonZeros(),
                0.0);
      double* values = sparse_matrix_.valuePtr();
      std::size_t next = 0;
      AssembleHessianBlocks(structure, actuation, positions, node_gradient, configuration, tangent,
                            /*keep_zeros=*/true, [&](int, int, const Matrix55& block) {
                              for (int b = 0; b < 5; ++b) {
                                for (int a = 0; a < 5; ++a) {
                                  const int slot = sparse.slots[next++];
                                  if (slot >= 0) values[slot] += block(a, b);
                                }
                              }
                            });
    }
    // The pattern depends only on the structure and the gauge: re-analyse when the gauge moved.
    if (!sparse.cholmod_analysed || sparse.analysed_index != index) {
      sparse.cholmod_analysed = false;
      sparse.modified_analysed = false;
      sparse.analysed_index = index;
    }
    sparse.permuted_current = false;
  } else {
    ReducedHessianDenseInto(structure, actuation, positions, node_gradient, configuration, tangent,
                            &dense_);
  }
}

void ReducedHessian::AddMatrix(const Eigen::SparseMatrix<double>& matrix) {
  if (matrix.rows() != dimension() || matrix.cols() != dimension()) {
    throw std::invalid_argument("reduced Hessian: a " + std::to_string(matrix.rows()) + " × " +
                                std::to_string(matrix.cols()) + " matrix added to one of dimension " +
                                std::to_string(dimension()) + "; must be the same size");
  }
  factors_->kind = Factors::Kind::kNone;
  if (sparse_) {
    sparse_matrix_ = Eigen::SparseMatrix<double>(sparse_matrix_ + matrix);
    factors_->sparse->cholmod_analysed = false;
    factors_->sparse->modified_analysed = false;
    factors_->sparse->slots.clear();
  } else {
    dense_ += Eigen::MatrixXd(matrix);
  }
}

double ReducedHessian::MaxAbsDiagonal() const {
  if (dimension() == 0) return 0;
  return sparse_ ? sparse_matrix_.diagonal().cwiseAbs().maxCoeff()
                 : dense_.diagonal().cwiseAbs().maxCoeff();
}

bool ReducedHessian::FactorizeCholesky(double shift) {
  factors_->kind = Factors::Kind::kNone;
  bool ok = false;
  if (sparse_) {
    SparseFactors& sparse = *factors_->sparse;
    if (!sparse.cholmod_analysed) {
      AnalyseCholesky(sparse_matrix_, &sparse);
      sparse.cholmod_analysed = true;
      sparse.permuted_current = false;
    }
    if (!sparse.permuted_current) {
      const double* values = sparse_matrix_.valuePtr();
      double* permuted = sparse.permuted.valuePtr();
      for (std::size_t k = 0; k < sparse.permuted_source.size(); ++k) {
        permuted[k] = values[sparse.permuted_source[k]];
      }
      sparse.permuted_current = true;
    }
    sparse.cholmod.setShift(shift);
    sparse.cholmod.factorize(sparse.permuted);
    ok = sparse.cholmod.info() == Eigen::Success;
  } else {
    factors_->shifted = dense_;
    factors_->shifted.diagonal().array() += shift;
    factors_->dense_llt.compute(factors_->shifted);
    ok = factors_->dense_llt.info() == Eigen::Success;
  }
  if (ok) factors_->kind = Factors::Kind::kCholesky;
  return ok;
}

bool ReducedHessian::FactorizeLdlt() {
  factors_->kind = Factors::Kind::kNone;
  bool ok = false;
  if (sparse_) {
    factors_->sparse->ldlt.compute(sparse_matrix_);
    ok = factors_->sparse->ldlt.info() == Eigen::Success;
  } else {
    factors_->dense_ldlt.compute(dense_);
    ok = factors_->dense_ldlt.info() == Eigen::Success;
  }
  if (ok) factors_->kind = Factors::Kind::kLdlt;
  return ok;
}

bool ReducedHessian::FactorizeModifiedLdlt(double shift, double min_pivot) {
  factors_->kind = Factors::Kind::kNone;
  Eigen::VectorXd pivots;
  if (sparse_) {
    SparseFactors& sparse = *factors_->sparse;
    if (!sparse.modified_analysed) {
      sparse.modified_ldlt.analyzePattern(sparse_matrix_);
      sparse.modified_analysed = true;
    }
    sparse.modified_ldlt.setShift(shift);
    sparse.modified_ldlt.factorize(sparse_matrix_);
    if (sparse.modified_ldlt.info() != Eigen::Success) return false;
    pivots = sparse.modified_ldlt.vectorD();
  } else {
    factors_->shifted = dense_;
    factors_->shifted.diagonal().array() += shift;
    factors_->dense_ldlt.compute(factors_->shifted);
    if (factors_->dense_ldlt.info() != Eigen::Success) return false;
    pivots = factors_->dense_ldlt.vectorD();
  }
  if (!pivots.allFinite()) return false;
  factors_->negative_pivots = static_cast<int>((pivots.array() < 0).count());
  factors_->modified_pivots = pivots.cwiseAbs().cwiseMax(min_pivot);
  factors_->kind = Factors::Kind::kModifiedLdlt;
  return true;
}

int ReducedHessian::NegativePivots() const {
  return factors_->kind == Factors::Kind::kModifiedLdlt ? factors_->negative_pivots : 0;
}

Eigen::VectorXd ReducedHessian::LdltPivots() const {
  if (factors_->kind != Factors::Kind::kLdlt) return Eigen::VectorXd();
  return sparse_ ? Eigen::VectorXd(factors_->sparse->ldlt.vectorD())
                 : Eigen::VectorXd(factors_->dense_ldlt.vectorD());
}

Eigen::VectorXd ReducedHessian::Solve(const Eigen::VectorXd& rhs) const {
  switch (factors_->kind) {
    case Factors::Kind::kModifiedLdlt: {
      // P H Pᵀ = L D Lᵀ: y = Pᵀ L⁻ᵀ |D|⁻¹ L⁻¹ P rhs.
      Eigen::VectorXd y;
      if (sparse_) {
        const auto& ldlt = factors_->sparse->modified_ldlt;
        y = ldlt.permutationP().size() > 0 ? Eigen::VectorXd(ldlt.permutationP() * rhs) : rhs;
        ldlt.matrixL().solveInPlace(y);
        y.array() /= factors_->modified_pivots.array();
        ldlt.matrixU().solveInPlace(y);
        if (ldlt.permutationPinv().size() > 0) y = ldlt.permutationPinv() * y;
      } else {
        const auto& ldlt = factors_->dense_ldlt;
        y = ldlt.transpositionsP() * rhs;
        ldlt.matrixL().solveInPlace(y);
        y.array() /= factors_->modified_pivots.array();
        ldlt.matrixU().solveInPlace(y);
        y = ldlt.transpositionsP().transpose() * y;
      }
      return y;
    }
    case Factors::Kind::kCholesky: {
      if (!sparse_) return factors_->dense_llt.solve(rhs);
      // (A + shift I) y = rhs through the factor of A(p, p) + shift I.
      const SparseFactors& sparse = *factors_->sparse;
      const std::vector<int>& order = sparse.order;
      Eigen::VectorXd permuted(rhs.size());
      for (Eigen::Index k = 0; k < rhs.size(); ++k) permuted[k] = rhs[order[k]];
      const Eigen::VectorXd solved = sparse.cholmod.solve(permuted);
      Eigen::VectorXd y(rhs.size());
      for (Eigen::Index k = 0; k < rhs.size(); ++k) y[order[k]] = solved[k];
      return y;
    }
    case Factors::Kind::kLdlt:
      return sparse_ ? Eigen::VectorXd(factors_->sparse->ldlt.solve(rhs))
                     : Eigen::VectorXd(factors_->dense_ldlt.solve(rhs));
    case Factors::Kind::kNone: break;
  }
  return Eigen::VectorXd::Constant(rhs.size(), std::numeric_limits<double>::quiet_NaN());
}

Eigen::MatrixXd ReducedHessian::Solve(const Eigen::MatrixXd& rhs) const {
  switch (factors_->kind) {
    case Factors::Kind::kModifiedLdlt: {
      Eigen::MatrixXd y(rhs.rows(), rhs.cols());
      for (int j = 0; j < rhs.cols(); ++j) y.col(j) = Solve(Eigen::VectorXd(rhs.col(j)));
      return y;
    }
    case Factors::Kind::kCholesky: {
      if (!sparse_) return factors_->dense_llt.solve(rhs);
      const std::vector<int>& order = factors_->sparse->order;
      Eigen::MatrixXd permuted(rhs.rows(), rhs.cols());
      for (Eigen::Index k = 0; k < rhs.rows(); ++k) permuted.row(k) = rhs.row(order[k]);
      const Eigen::MatrixXd solved = factors_->sparse->cholmod.solve(permuted);
      Eigen::MatrixXd y(rhs.rows(), rhs.cols());
      for (Eigen::Index k = 0; k < rhs.rows(); ++k) y.row(order[k]) = solved.row(k);
      return y;
    }
    case Factors::Kind::kLdlt:
      return sparse_ ? Eigen::MatrixXd(factors_->sparse->ldlt.solve(rhs))
                     : Eigen::MatrixXd(factors_->dense_ldlt.solve(rhs));
    case Factors::Kind::kNone: break;
  }
  return Eigen::MatrixXd::Constant(rhs.rows(), rhs.cols(), std::numeric_limits<double>::quiet_NaN());
}

Stability StabilityFromPivots(const Eigen::VectorXd& pivots, double relative_tolerance) {
  if (pivots.size() == 0) return Stability::kNotComputed;
  const double scale = pivots.cwiseAbs().maxCoeff();
  if (!(scale > 0)) return Stability::kUnstable;
  return pivots.minCoeff() > relative_tolerance * scale ? Stability::kStable : Stability::kUnstable;
}

}  // namespace tensegrity
