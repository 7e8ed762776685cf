#include "optim/grounded_statics.h"

#include <algorithm>
#include <cmath>
#include <mutex>
#include <set>
#include <sstream>
#include <stdexcept>
#include <utility>

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>
#include <Eigen/LU>
#include <Eigen/QR>

#include "formfind/internal/format.h"
#include "formfind/evaluation.h"
#include "formfind/statics.h"
#include "optim/internal/shape_metric.h"

namespace tensegrity {
namespace {

std::string Fmt(double value) { return internal::FormatNumber(value, 6); }

std::string SupportLabel(const std::array<int, 3>& nodes) {
  return "support nodes [" + std::to_string(nodes[0]) + ", " + std::to_string(nodes[1]) + ", " +
         std::to_string(nodes[2]) + "]";
}

void CheckSupport(const Structure& structure, const std::array<int, 3>& nodes) {
  for (int k = 0; k < 3; ++k) {
    if (nodes[k] < 0 || nodes[k] >= structure.num_nodes()) {
      throw std::invalid_argument(SupportLabel(nodes) + ": node " + std::to_string(nodes[k]) +
                                  " out of range; must be in [0, " +
                                  std::to_string(structure.num_nodes() - 1) + "]");
    }
  }
  if (nodes[0] == nodes[1] || nodes[1] == nodes[2] || nodes[0] == nodes[2]) {
    throw std::invalid_argument(SupportLabel(nodes) + ": must be three distinct nodes");
  }
}

// The outward unit normal of the support triangle (away from the centre of mass); zero vector when
// the triangle is degenerate.
Eigen::Vector3d OutwardNormal(const Structure& structure, const Positions& x,
                              const std::array<int, 3>& s) {
  const Eigen::Vector3d a = x.col(s[0]), b = x.col(s[1]), c = x.col(s[2]);
  Eigen::Vector3d n = (b - a).cross(c - a);
  const double norm = n.norm();
  const double scale = std::max((b - a).squaredNorm(), (c - a).squaredNorm());
  if (!(norm > 1e-12 * scale)) return Eigen::Vector3d::Zero();
  n /= norm;
  if (n.dot(CenterOfMass(structure, x) - a) > 0) n = -n;
  return n;
}

// The node loads of gravity, m_i g (3 × #nodes), N.
Positions GravityLoads(const Structure& structure) {
  const Eigen::VectorXd masses = NodeMasses(structure);
  Positions loads(3, structure.num_nodes());
  for (int i = 0; i < structure.num_nodes(); ++i) loads.col(i) = masses[i] * structure.mass_model().gravity;
  return loads;
}

// Everything the grounded solvers need at one configuration.
struct Frame {
  std::unique_ptr<TangentSpace> tangent;
  Positions positions;
  Positions node_gradient;        // ∂E/∂x, gravity included (= −(cable forces + gravity loads))
  double energy = 0;              // E, gravity included, J
  Eigen::VectorXd gradient;       // tangent-coordinate gradient of E, 5 × #rods
  Eigen::MatrixXd constraints;    // constraint Jacobian, (3 or 9) × 5 #rods
  Eigen::VectorXd violation;      // constraint values c(q)
  Eigen::VectorXd multipliers;    // least-squares λ: g + Aᵀ λ ≈ 0
  Positions reactions;            // the ground's forces on the nodes, 3 × #nodes, N
  double residual = 0;            // largest residual nodal force after rods and ground, N
};

struct Ground {
  std::array<int, 3> nodes;
  GroundContact contact;
  Eigen::Vector3d down;
  Eigen::Matrix3d anchors;  // sticking: column k = where nodes[k] is held
};

// Constraint directions at support node k: sliding d; sticking the three axes.
int ConstraintsPerNode(GroundContact contact) { return contact == GroundContact::kSliding ? 1 : 3; }

Eigen::Vector3d ConstraintDirection(const Ground& ground, int j) {
  return ground.contact == GroundContact::kSliding ? ground.down : Eigen::Vector3d::Unit(j);
}

Frame MakeFrame(const Structure& structure, const Eigen::VectorXd& actuation,
                const RodConfiguration& configuration, const Ground& ground,
                const Positions& gravity_loads) {
  Frame f;
  f.tangent = std::make_unique<TangentSpace>(structure, configuration);
  f.positions = NodePositions(structure, configuration);
  f.energy = EnergyAndNodeGradient(structure, actuation, f.positions, &f.node_gradient);
  for (int i = 0; i < structure.num_nodes(); ++i) {
    f.energy -= gravity_loads.col(i).dot(f.positions.col(i));
  }
  f.node_gradient -= gravity_loads;
  f.gradient = f.tangent->PullBack(structure, f.node_gradient);
  const int per = ConstraintsPerNode(ground.contact);
  const int dimension = f.tangent->dimension();
  f.constraints = Eigen::MatrixXd::Zero(3 * per, dimension);
  f.violation.resize(3 * per);
  for (int k = 0; k < 3; ++k) {
    const int node = ground.nodes[k];
    const int rod = structure.RodOfNode(node);
    const Eigen::Matrix<double, 3, 5> jacobian = f.tangent->NodeJacobian(structure, node);
    for (int j = 0; j < per; ++j) {
      const Eigen::Vector3d direction = ConstraintDirection(ground, j);
      f.constraints.block<1, 5>(per * k + j, 5 * rod) = direction.transpose() * jacobian;
      f.violation[per * k + j] =
          ground.contact == GroundContact::kSliding
              ? direction.dot(f.positions.col(node))
              : direction.dot(f.positions.col(node) - ground.anchors.col(k));
    }
  }
  const Eigen::MatrixXd normal = f.constraints * f.constraints.transpose();
  f.multipliers = -normal.ldlt().solve(f.constraints * f.gradient);
  f.reactions = Positions::Zero(3, structure.num_nodes());
  for (int k = 0; k < 3; ++k) {
    for (int j = 0; j < per; ++j) {
      f.reactions.col(ground.nodes[k]) -= f.multipliers[per * k + j] * ConstraintDirection(ground, j);
    }
  }
  const Positions loads = -f.node_gradient + f.reactions;
  f.residual = ResidualForces(structure, f.positions, loads).colwise().norm().maxCoeff();
  return f;
}

// A basis (dimension × free) of the tangent vectors that keep the constraints and are orthogonal
// to the gauge motions (sliding: the in-plane translations and the spin about the vertical).
Eigen::MatrixXd NullSpace(const Structure& structure, const RodConfiguration& configuration,
                          const Frame& f, const Ground& ground) {
  Eigen::MatrixXd rows = f.constraints;
  if (ground.contact == GroundContact::kSliding) {
    const Eigen::MatrixXd rigid = f.tangent->RigidMotions(structure, configuration);
    Eigen::Vector3d e1 = ground.down.unitOrthogonal();
    const Eigen::Vector3d e2 = ground.down.cross(e1);
    Eigen::MatrixXd gauge(rigid.rows(), 3);
    gauge.col(0) = rigid.leftCols(3) * e1;
    gauge.col(1) = rigid.leftCols(3) * e2;
    gauge.col(2) = rigid.rightCols(3) * ground.down;
    Eigen::MatrixXd stacked(rows.rows() + 3, rows.cols());
    stacked << rows, gauge.transpose();
    rows = std::move(stacked);
  }
  const Eigen::ColPivHouseholderQR<Eigen::MatrixXd> qr(rows.transpose());
  const int rank = static_cast<int>(qr.rank());
  const Eigen::MatrixXd q = qr.householderQ();
  return q.rightCols(rows.cols() - rank);
}

// The null-space Hessian Zᵀ H_L Z at a frame.
Eigen::MatrixXd NullSpaceHessian(const Structure& structure, const Eigen::VectorXd& actuation,
                                 const RodConfiguration& configuration, const Frame& f,
                                 const Eigen::MatrixXd& z) {
  const Positions lagrangian_gradient = f.node_gradient - f.reactions;
  const Eigen::MatrixXd h = FullHessianDense(structure, actuation, f.positions, lagrangian_gradient,
                                             configuration, *f.tangent);
  Eigen::MatrixXd reduced = z.transpose() * h * z;
  return 0.5 * (reduced + reduced.transpose());
}

Stability StabilityOf(const Eigen::MatrixXd& reduced, double tolerance) {
  if (reduced.rows() == 0) return Stability::kNotComputed;
  const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eigen(reduced, Eigen::EigenvaluesOnly);
  const Eigen::VectorXd values = eigen.eigenvalues();
  const double largest = values.cwiseAbs().maxCoeff();
  return values.minCoeff() > tolerance * largest ? Stability::kStable : Stability::kUnstable;
}

// Puts the support nodes back on the ground (Gauss–Newton, minimum-norm steps).
RodConfiguration RestoreConstraints(const Structure& structure, const Eigen::VectorXd& actuation,
                                    RodConfiguration configuration, const Ground& ground,
                                    const Positions& gravity_loads, double length_scale) {
  for (int k = 0; k < 8; ++k) {
    const Frame f = MakeFrame(structure, actuation, configuration, ground, gravity_loads);
    if (f.violation.cwiseAbs().maxCoeff() <= 1e-15 * length_scale) break;
    const Eigen::MatrixXd normal = f.constraints * f.constraints.transpose();
    const Eigen::VectorXd step = -f.constraints.transpose() * normal.ldlt().solve(f.violation);
    configuration = f.tangent->Retract(configuration, step);
  }
  return configuration;
}

Ground MakeGround(const Structure& structure, const Positions& placed,
                  const std::array<int, 3>& nodes, GroundContact contact) {
  Ground g{.nodes = nodes, .contact = contact, .down = DownDirection(structure, placed, nodes),
           .anchors = Eigen::Matrix3d::Zero()};
  for (int k = 0; k < 3; ++k) {
    g.anchors.col(k) = placed.col(nodes[k]);
    g.anchors.col(k) -= g.down.dot(g.anchors.col(k)) * g.down;  // exactly on the ground
  }
  return g;
}

double MeanRodLength(const Structure& structure) {
  double mean = 0;
  for (const Rod& rod : structure.rods()) mean += rod.length / structure.num_rods();
  return mean;
}

// Fills the result's reactions (as external forces) and stability from the final configuration.
void Finish(const Structure& structure, const Eigen::VectorXd& actuation,
            const RodConfiguration& configuration, const Ground& ground,
            const Positions& gravity_loads, double stability_tolerance, EquilibriumResult* result) {
  const Frame f = MakeFrame(structure, actuation, configuration, ground, gravity_loads);
  result->positions = f.positions;
  result->external_forces = gravity_loads + f.reactions;
  if (result->converged()) {
    const Eigen::MatrixXd z = NullSpace(structure, configuration, f, ground);
    result->stability =
        StabilityOf(NullSpaceHessian(structure, actuation, configuration, f, z), stability_tolerance);
  }
}

}  // namespace

const char* ToString(GroundContact contact) {
  switch (contact) {
    case GroundContact::kSliding: return "sliding";
    case GroundContact::kSticking: return "sticking";
  }
  return "unknown";
}

GroundContact GroundContactFromString(const std::string& name) {
  if (name == "sliding") return GroundContact::kSliding;
  if (name == "sticking") return GroundContact::kSticking;
  throw std::invalid_argument("ground contact '" + name + "': unknown; must be sliding or sticking");
}

std::array<int, 3> ClosedFaceNodes(const Structure& structure, int face) {
  const int faces = static_cast<int>(structure.closed_faces().size());
  if (face < 0 || face >= faces) {
    throw std::invalid_argument("support face = " + std::to_string(face) + "; must be in [0, " +
                                std::to_string(faces - 1) + "] (the structure has " +
                                std::to_string(faces) + " closed faces)");
  }
  return structure.closed_faces()[face].nodes;
}

bool GroundedStaticsOptions::IsValid(std::string* why) const {
  auto bad = [&](const std::string& m) {
    if (why) *why = "grounded statics: " + m;
    return false;
  };
  for (int k = 0; k < 3; ++k) {
    if (support_nodes[k] < 0) return bad(SupportLabel(support_nodes) + ": not set; name three nodes");
  }
  if (support_nodes[0] == support_nodes[1] || support_nodes[1] == support_nodes[2] ||
      support_nodes[0] == support_nodes[2]) {
    return bad(SupportLabel(support_nodes) + ": must be three distinct nodes");
  }
  if (!(std::isfinite(residual_tolerance) && residual_tolerance > 0)) {
    return bad("residual_tolerance = " + Fmt(residual_tolerance) + " N; must be finite and > 0");
  }
  if (max_iterations < 1) return bad("max_iterations = " + std::to_string(max_iterations) + "; must be >= 1");
  if (!(std::isfinite(max_step) && max_step > 0)) return bad("max_step = " + Fmt(max_step) + "; must be finite and > 0");
  if (!(stability_tolerance >= 0 && stability_tolerance < 1)) {
    return bad("stability_tolerance = " + Fmt(stability_tolerance) + "; must be in [0, 1)");
  }
  if (!(std::isfinite(mass_safety_factor) && mass_safety_factor >= 1)) {
    return bad("mass_safety_factor = " + Fmt(mass_safety_factor) + "; must be finite and >= 1");
  }
  return true;
}

bool GroundedStaticsOptions::IsValid(const Structure& structure, std::string* why) const {
  if (!IsValid(why)) return false;
  for (int k = 0; k < 3; ++k) {
    if (support_nodes[k] >= structure.num_nodes()) {
      if (why) {
        *why = "grounded statics: " + SupportLabel(support_nodes) + ": node " +
               std::to_string(support_nodes[k]) + " out of range; must be in [0, " +
               std::to_string(structure.num_nodes() - 1) + "]";
      }
      return false;
    }
  }
  return true;
}

Eigen::Vector3d DownDirection(const Structure& structure, const Positions& positions,
                              const std::array<int, 3>& support_nodes) {
  CheckSupport(structure, support_nodes);
  const Eigen::Vector3d& g = structure.mass_model().gravity;
  if (structure.mass_model().has_gravity()) return g.normalized();
  const Eigen::Vector3d n = OutwardNormal(structure, positions, support_nodes);
  if (n.squaredNorm() == 0) {
    throw std::invalid_argument(SupportLabel(support_nodes) +
                                ": collinear; a support triangle needs three nodes not on one line");
  }
  return n;
}

Positions PlaceOnGround(const Structure& structure, const Positions& positions,
                        const std::array<int, 3>& support_nodes) {
  CheckSupport(structure, support_nodes);
  const Eigen::Vector3d n = OutwardNormal(structure, positions, support_nodes);
  if (n.squaredNorm() == 0) {
    throw std::invalid_argument(SupportLabel(support_nodes) +
                                ": collinear; a support triangle needs three nodes not on one line");
  }
  const Eigen::Vector3d down = structure.mass_model().has_gravity()
                                   ? Eigen::Vector3d(structure.mass_model().gravity.normalized())
                                   : n;
  const Eigen::Matrix3d rotation = Eigen::Quaterniond::FromTwoVectors(n, down).toRotationMatrix();
  Positions placed = rotation * positions;
  double height = 0;
  for (int k = 0; k < 3; ++k) height += down.dot(placed.col(support_nodes[k])) / 3.0;
  placed.colwise() -= height * down;
  return placed;
}

namespace {

// The checked inputs of ComputeGroundReactions and GroundedSensitivity, and the state at the
// given positions: the rods' configuration, the ground through the support nodes, the frame.
// `who` names the caller in the message of the std::invalid_argument thrown for bad input.
struct GivenState {
  RodConfiguration configuration;
  Ground ground;
  Frame frame;
};

GivenState StateAtGivenPositions(const Structure& structure, const Eigen::VectorXd& actuation,
                                 const Positions& positions, const std::array<int, 3>& support_nodes,
                                 GroundContact contact, const std::string& who) {
  ValidateActuation(structure, actuation);
  CheckSupport(structure, support_nodes);
  if (positions.cols() != structure.num_nodes() || !positions.allFinite()) {
    throw std::invalid_argument(who + ": positions must be 3 × " +
                                std::to_string(structure.num_nodes()) + " and finite");
  }
  GivenState given;
  given.configuration = RodConfigurationFromPositions(structure, positions);
  const Positions on_rods = NodePositions(structure, given.configuration);
  given.ground = MakeGround(structure, on_rods, support_nodes, contact);
  given.frame = MakeFrame(structure, actuation, given.configuration, given.ground,
                          GravityLoads(structure));
  return given;
}

}  // namespace

double GroundedStabilityMargin(const Structure& structure, const Eigen::VectorXd& actuation,
                               const Positions& positions, const std::array<int, 3>& support_nodes,
                               GroundContact contact) {
  const GivenState given = StateAtGivenPositions(structure, actuation, positions, support_nodes,
                                                 contact, "grounded stability margin");
  const Frame& f = given.frame;
  const Eigen::MatrixXd z = NullSpace(structure, given.configuration, f, given.ground);
  if (z.cols() == 0) return std::numeric_limits<double>::quiet_NaN();
  const Eigen::MatrixXd hessian =
      NullSpaceHessian(structure, actuation, given.configuration, f, z);
  // Node displacements of the null-space coordinates, their rigid-motion part removed.
  const int n = structure.num_nodes();
  Eigen::MatrixXd node_map = Eigen::MatrixXd::Zero(3 * n, f.tangent->dimension());
  for (int i = 0; i < n; ++i) {
    node_map.block<3, 5>(3 * i, 5 * structure.RodOfNode(i)) = f.tangent->NodeJacobian(structure, i);
  }
  const Eigen::MatrixXd displacements = node_map * z;
  const Eigen::MatrixXd rigid_part =
      internal::RigidDisplacementBasis(f.positions).transpose() * displacements;
  const Eigen::MatrixXd metric =
      displacements.transpose() * displacements - rigid_part.transpose() * rigid_part;
  return internal::SmallestGeneralizedEigenvalue(hessian, metric);
}

GroundReactions ComputeGroundReactions(const Structure& structure, const Eigen::VectorXd& actuation,
                                       const Positions& positions,
                                       const std::array<int, 3>& support_nodes,
                                       GroundContact contact) {
  const GivenState given =
      StateAtGivenPositions(structure, actuation, positions, support_nodes, contact, "ground reactions");
  const Ground& ground = given.ground;
  const Frame& f = given.frame;
  GroundReactions r;
  r.nodes = support_nodes;
  r.down = ground.down;
  r.weight = structure.total_mass() * structure.mass_model().gravity.norm();
  r.friction_needed = 0;
  r.min_normal = std::numeric_limits<double>::infinity();
  for (int k = 0; k < 3; ++k) {
    const Eigen::Vector3d force = f.reactions.col(support_nodes[k]);
    r.forces.col(k) = force;
    r.normal[k] = -force.dot(ground.down);
    r.tangential[k] = (force + r.normal[k] * ground.down).norm();
    if (r.normal[k] < r.min_normal) {
      r.min_normal = r.normal[k];
      r.lifting_node = support_nodes[k];
    }
    if (r.tangential[k] > 0) {
      r.friction_needed = std::max(r.friction_needed, r.normal[k] > 0
                                                          ? r.tangential[k] / r.normal[k]
                                                          : std::numeric_limits<double>::infinity());
    }
  }
  r.tipped = r.min_normal < 0;
  r.com_height = -ground.down.dot(CenterOfMass(structure, f.positions) - ground.anchors.col(0));
  r.min_node_height = std::numeric_limits<double>::infinity();
  for (int i = 0; i < structure.num_nodes(); ++i) {
    if (i == support_nodes[0] || i == support_nodes[1] || i == support_nodes[2]) continue;
    r.min_node_height = std::min(r.min_node_height, -ground.down.dot(f.positions.col(i) - ground.anchors.col(0)));
  }
  r.below_ground = r.min_node_height < -1e-9 || !(r.com_height > 0);
  r.friction_holds = r.friction_needed <= structure.mass_model().ground_friction;
  return r;
}

// ---- Newton ---------------------------------------------------------------------------------------

GroundedNewtonSolver::GroundedNewtonSolver(const GroundedStaticsOptions& options) : options_(options) {
  std::string why;
  if (!options_.IsValid(&why)) throw std::invalid_argument(why);
}

EquilibriumResult GroundedNewtonSolver::DoSolve(const Structure& structure,
                                                const Eigen::VectorXd& actuation,
                                                const Positions& start,
                                                const SolveControl& control) const {
  const GroundedStaticsOptions& o = options_;
  std::string why;
  if (!o.IsValid(structure, &why)) throw std::invalid_argument(why);
  const Positions placed = PlaceOnGround(structure, start, o.support_nodes);
  const Ground ground = MakeGround(structure, placed, o.support_nodes, o.contact);
  const Positions gravity_loads = GravityLoads(structure);
  const double length_scale = MeanRodLength(structure);
  RodConfiguration configuration = RestoreConstraints(
      structure, actuation, RodConfigurationFromPositions(structure, placed), ground, gravity_loads,
      length_scale);

  EquilibriumResult result;
  result.termination = EquilibriumTermination::kMaxIterations;
  int iteration = 0;
  double last_damping = 0;
  for (;; ++iteration) {
    const Frame f = MakeFrame(structure, actuation, configuration, ground, gravity_loads);
    if (!std::isfinite(f.energy) || !std::isfinite(f.residual)) {
      result.termination = EquilibriumTermination::kDiverged;
      result.message = "non-finite energy or force after " + std::to_string(iteration) + " steps";
      break;
    }
    if (f.residual <= o.residual_tolerance) {
      result.termination = EquilibriumTermination::kConverged;
      break;
    }
    if (iteration >= o.max_iterations) {
      result.message = "residual " + Fmt(f.residual) + " N after " + std::to_string(iteration) +
                       " grounded Newton steps (tolerance " + Fmt(o.residual_tolerance) + " N)";
      break;
    }
    if (control.TimeUp()) {
      result.termination = EquilibriumTermination::kTimeLimit;
      result.message = "wall-clock limit reached after " + std::to_string(iteration) + " steps";
      break;
    }
    const Eigen::MatrixXd z = NullSpace(structure, configuration, f, ground);
    const Eigen::MatrixXd h = NullSpaceHessian(structure, actuation, configuration, f, z);
    const Eigen::VectorXd g = z.transpose() * f.gradient;
    const double scale = std::max(h.diagonal().cwiseAbs().maxCoeff(), 1e-300);
    double damping = 0;
    Eigen::LLT<Eigen::MatrixXd> llt(h);
    if (llt.info() != Eigen::Success) {
      damping = std::max(1e-10, 0.1 * last_damping);
      for (;;) {
        llt.compute(h + damping * scale * Eigen::MatrixXd::Identity(h.rows(), h.cols()));
        if (llt.info() == Eigen::Success || damping > 1e10) break;
        damping *= 10;
      }
    }
    if (llt.info() != Eigen::Success) {
      result.termination = EquilibriumTermination::kFailed;
      result.message = "the damped null-space Hessian stayed indefinite";
      break;
    }
    last_damping = damping;
    const Eigen::VectorXd reduced_step = -llt.solve(g);
    const double slope = g.dot(reduced_step);
    const Eigen::VectorXd full_step = z * reduced_step;
    double largest = 0;
    for (int r = 0; r < structure.num_rods(); ++r) {
      largest = std::max(largest, full_step.segment<3>(5 * r).norm() / length_scale);
      largest = std::max(largest, full_step.segment<2>(5 * r + 3).norm());
    }
    if (!std::isfinite(largest) || !(slope < 0)) {
      result.termination = EquilibriumTermination::kFailed;
      result.message = "the grounded Newton step is not a descent direction";
      break;
    }
    double alpha = largest > o.max_step ? o.max_step / largest : 1.0;
    const double noise = 1e-13 * (std::abs(f.energy) + 1e-12);
    bool accepted = false;
    RodConfiguration trial;
    for (int k = 0; k < 40; ++k, alpha *= 0.5) {
      trial = RestoreConstraints(structure, actuation, f.tangent->Retract(configuration, alpha * full_step),
                                 ground, gravity_loads, length_scale);
      const Frame t = MakeFrame(structure, actuation, trial, ground, gravity_loads);
      if (!std::isfinite(t.energy)) continue;
      if (t.energy <= f.energy + 1e-4 * alpha * slope) {
        accepted = true;
      } else if (t.energy <= f.energy + noise) {
        accepted = t.residual < f.residual;
      }
      if (accepted) break;
    }
    if (!accepted) {
      result.termination = EquilibriumTermination::kFailed;
      result.message = "line search found no decrease at residual " + Fmt(f.residual) + " N";
      break;
    }
    configuration = std::move(trial);
  }
  result.iterations = iteration;
  Finish(structure, actuation, configuration, ground, gravity_loads, o.stability_tolerance, &result);
  if (result.message.empty()) {
    result.message = std::string(ToString(result.termination)) + " in " + std::to_string(iteration) +
                     " grounded Newton steps (" + ToString(o.contact) + " on " +
                     SupportLabel(o.support_nodes) + ")";
  }
  return result;
}

// ---- Dynamic relaxation ---------------------------------------------------------------------------

GroundedDynamicRelaxation::GroundedDynamicRelaxation(const GroundedStaticsOptions& options)
    : options_(options) {
  std::string why;
  if (!options_.IsValid(&why)) throw std::invalid_argument(why);
}

namespace {

// Alternating projections onto the rod lengths (symmetric about each rod's midpoint) and the
// ground constraints, to rounding level.
void ProjectPositions(const Structure& structure, const Ground& ground, Positions* x) {
  for (int sweep = 0; sweep < 200; ++sweep) {
    double change = 0;
    for (const Rod& rod : structure.rods()) {
      const Eigen::Vector3d d = x->col(rod.node_b) - x->col(rod.node_a);
      const double length = d.norm();
      const Eigen::Vector3d correction = (0.5 * (length - rod.length) / length) * d;
      x->col(rod.node_a) += correction;
      x->col(rod.node_b) -= correction;
      change = std::max(change, std::abs(length - rod.length) / rod.length);
    }
    for (int k = 0; k < 3; ++k) {
      auto p = x->col(ground.nodes[k]);
      const Eigen::Vector3d target = ground.contact == GroundContact::kSliding
                                         ? Eigen::Vector3d(p - ground.down.dot(p) * ground.down)
                                         : Eigen::Vector3d(ground.anchors.col(k));
      change = std::max(change, (target - p).norm() / structure.rod(structure.RodOfNode(ground.nodes[k])).length);
      p = target;
    }
    if (change <= 1e-15) break;
  }
}

void ProjectVelocities(const Structure& structure, const Ground& ground, const Positions& x,
                       Positions* v) {
  for (int sweep = 0; sweep < 50; ++sweep) {
    double change = 0;
    for (const Rod& rod : structure.rods()) {
      const Eigen::Vector3d e = (x.col(rod.node_b) - x.col(rod.node_a)).normalized();
      const double w = 0.5 * (v->col(rod.node_b) - v->col(rod.node_a)).dot(e);
      v->col(rod.node_a) += w * e;
      v->col(rod.node_b) -= w * e;
      change = std::max(change, std::abs(w));
    }
    for (int k = 0; k < 3; ++k) {
      auto u = v->col(ground.nodes[k]);
      const Eigen::Vector3d removed = ground.contact == GroundContact::kSliding
                                          ? Eigen::Vector3d(ground.down.dot(u) * ground.down)
                                          : Eigen::Vector3d(u);
      change = std::max(change, removed.norm());
      u -= removed;
    }
    if (change <= 1e-14 * (v->norm() + 1e-300)) break;
  }
}

// Barnes' stiffness bound: the largest Σ (k + T/l) over a node's cables plus |C|/R0 of its rod.
double LargestNodeStiffness(const Structure& structure, const Eigen::VectorXd& actuation,
                            const Positions& x, const Positions& loads) {
  Eigen::VectorXd stiffness = Eigen::VectorXd::Zero(structure.num_nodes());
  const Eigen::VectorXd lengths = CableLengths(structure, x);
  const Eigen::VectorXd tensions = CableTensions(structure, x, actuation);
  for (int c = 0; c < structure.num_cables(); ++c) {
    const Cable& cable = structure.cable(c);
    const double s = cable.stiffness + (lengths[c] > 0 ? std::abs(tensions[c]) / lengths[c] : 0.0);
    stiffness[cable.node_a] += s;
    stiffness[cable.node_b] += s;
  }
  const Eigen::VectorXd compressions = RodCompressions(structure, x, loads);
  for (int r = 0; r < structure.num_rods(); ++r) {
    const Rod& rod = structure.rod(r);
    stiffness[rod.node_a] += std::abs(compressions[r]) / rod.length;
    stiffness[rod.node_b] += std::abs(compressions[r]) / rod.length;
  }
  return std::max(stiffness.maxCoeff(), 1e-300);
}

}  // namespace

EquilibriumResult GroundedDynamicRelaxation::DoSolve(const Structure& structure,
                                                     const Eigen::VectorXd& actuation,
                                                     const Positions& start,
                                                     const SolveControl& control) const {
  const GroundedStaticsOptions& o = options_;
  std::string why;
  if (!o.IsValid(structure, &why)) throw std::invalid_argument(why);
  Positions x = PlaceOnGround(structure, start, o.support_nodes);
  const Ground ground = MakeGround(structure, x, o.support_nodes, o.contact);
  const Positions gravity_loads = GravityLoads(structure);
  ProjectPositions(structure, ground, &x);
  Positions v = Positions::Zero(3, structure.num_nodes());
  // Δt = 1 with equal fictitious masses m = λ/2 · max_i S_i (the adaptive time step of
  // formfind/dynamic_relaxation.h: only Δt²/m enters the path).
  auto loads_at = [&](const Positions& p) {
    return Positions(CableForces(structure, p, actuation) + gravity_loads);
  };
  Positions loads = loads_at(x);
  double mass = 0.5 * o.mass_safety_factor * LargestNodeStiffness(structure, actuation, x, loads);
  double previous_kinetic = 0;
  EquilibriumResult result;
  result.termination = EquilibriumTermination::kMaxIterations;
  const int max_iterations = 1000 * o.max_iterations;
  int iteration = 0, peaks = 0;
  for (;; ++iteration) {
    if (iteration % 8 == 0) {
      const Frame f = MakeFrame(structure, actuation, RodConfigurationFromPositions(structure, x),
                                ground, gravity_loads);
      if (!std::isfinite(f.residual)) {
        result.termination = EquilibriumTermination::kDiverged;
        result.message = "non-finite force after " + std::to_string(iteration) + " iterations";
        break;
      }
      if (f.residual <= o.residual_tolerance) {
        result.termination = EquilibriumTermination::kConverged;
        break;
      }
      if (control.TimeUp()) {
        result.termination = EquilibriumTermination::kTimeLimit;
        result.message = "wall-clock limit reached after " + std::to_string(iteration) + " iterations";
        break;
      }
    }
    if (iteration >= max_iterations) {
      result.message = "not converged after " + std::to_string(iteration) + " grounded DR iterations";
      break;
    }
    Positions trial_v = v + loads / mass;
    ProjectVelocities(structure, ground, x, &trial_v);
    const double kinetic = 0.5 * mass * trial_v.squaredNorm();
    if (kinetic < previous_kinetic) {  // a kinetic-energy peak: restart at rest from here
      v.setZero();
      previous_kinetic = 0;
      ++peaks;
      mass = 0.5 * o.mass_safety_factor * LargestNodeStiffness(structure, actuation, x, loads);
      continue;
    }
    v = trial_v;
    previous_kinetic = kinetic;
    x += v;
    ProjectPositions(structure, ground, &x);
    loads = loads_at(x);
  }
  result.iterations = iteration;
  result.energy_peaks = peaks;
  const RodConfiguration configuration = RodConfigurationFromPositions(structure, x);
  Finish(structure, actuation, configuration, ground, gravity_loads, o.stability_tolerance, &result);
  if (result.message.empty()) {
    result.message = std::string(ToString(result.termination)) + " in " + std::to_string(iteration) +
                     " grounded DR iterations (" + ToString(o.contact) + " on " +
                     SupportLabel(o.support_nodes) + ")";
  }
  return result;
}

std::unique_ptr<EquilibriumSolver> MakeGroundedSolver(const std::string& name,
                                                      const GroundedStaticsOptions& options) {
  if (name == "newton") return std::make_unique<GroundedNewtonSolver>(options);
  if (name == "dr") return std::make_unique<GroundedDynamicRelaxation>(options);
  throw std::invalid_argument("solver '" + name +
                              "' has no grounded form; with gravity use 'newton' or 'dr'");
}

// ---- Sensitivities --------------------------------------------------------------------------------

struct GroundedSensitivity::State {
  explicit State(const Structure& s) : structure(s) {}
  Structure structure;
  Eigen::MatrixXd z;                 // null-space basis
  Eigen::MatrixXd length_gradients;  // Zᵀ ∇_q l_c, one column per cable
  Eigen::MatrixXd hessian;           // Zᵀ H_L Z
  Eigen::LDLT<Eigen::MatrixXd> ldlt;
  std::unique_ptr<TangentSpace> tangent;
  Positions positions;
  std::once_flag stability_once;     // stability: StabilityOf(hessian), on first use
  Stability stability = Stability::kNotComputed;
};

GroundedSensitivity::GroundedSensitivity(const Structure& structure, const Eigen::VectorXd& actuation,
                                         const Positions& positions,
                                         const std::array<int, 3>& support_nodes,
                                         GroundContact contact, double max_residual)
    : state_(std::make_unique<State>(structure)) {
  GivenState given = StateAtGivenPositions(structure, actuation, positions, support_nodes, contact,
                                           "grounded sensitivity");
  const RodConfiguration& configuration = given.configuration;
  const Ground& ground = given.ground;
  Frame& f = given.frame;
  residual_ = f.residual;
  if (!(f.residual <= max_residual)) {
    throw std::invalid_argument("grounded sensitivity: residual force " + Fmt(f.residual) +
                                " N at the given positions; must be <= " + Fmt(max_residual) +
                                " N (an equilibrium of a grounded solver on " +
                                SupportLabel(support_nodes) + ")");
  }
  state_->z = NullSpace(structure, configuration, f, ground);
  const Eigen::MatrixXd& h = state_->hessian =
      NullSpaceHessian(structure, actuation, configuration, f, state_->z);
  state_->ldlt.compute(h);
  const Eigen::VectorXd pivots = state_->ldlt.vectorD();
  nonsingular_ = state_->ldlt.info() == Eigen::Success && pivots.size() > 0 &&
                 pivots.cwiseAbs().minCoeff() > 1e-12 * pivots.cwiseAbs().maxCoeff();
  state_->length_gradients.resize(state_->z.cols(), structure.num_cables());
  for (int c = 0; c < structure.num_cables(); ++c) {
    Positions gradient;
    CableLengthFunction(c).Evaluate(structure, f.positions, &gradient);
    state_->length_gradients.col(c) = state_->z.transpose() * f.tangent->PullBack(structure, gradient);
  }
  state_->tangent = std::move(f.tangent);
  state_->positions = f.positions;
}

GroundedSensitivity::~GroundedSensitivity() = default;

Stability GroundedSensitivity::stability() const {
  std::call_once(state_->stability_once,
                 [this] { state_->stability = StabilityOf(state_->hessian, 1e-10); });
  return state_->stability;
}

Eigen::VectorXd GroundedSensitivity::Gradient(const PositionFunction& function) const {
  const int cables = state_->structure.num_cables();
  if (!nonsingular_) return Eigen::VectorXd::Constant(cables, std::numeric_limits<double>::quiet_NaN());
  Positions gradient;
  function.Evaluate(state_->structure, state_->positions, &gradient);
  const Eigen::VectorXd reduced =
      state_->z.transpose() * state_->tangent->PullBack(state_->structure, gradient);
  const Eigen::VectorXd adjoint = state_->ldlt.solve(reduced);
  return -(state_->length_gradients.transpose() * adjoint);
}

Positions GroundedSensitivity::PositionDerivative(const Eigen::VectorXd& direction) const {
  const Structure& structure = state_->structure;
  if (direction.size() != structure.num_cables()) {
    throw std::invalid_argument("grounded sensitivity: direction has " +
                                std::to_string(direction.size()) + " entries; must have " +
                                std::to_string(structure.num_cables()) + " (one per cable)");
  }
  if (!nonsingular_) {
    return Positions::Constant(3, structure.num_nodes(), std::numeric_limits<double>::quiet_NaN());
  }
  const Eigen::VectorXd reduced = -state_->ldlt.solve(state_->length_gradients * direction);
  const Eigen::VectorXd step = state_->z * reduced;
  Positions motion(3, structure.num_nodes());
  for (int i = 0; i < structure.num_nodes(); ++i) {
    motion.col(i) =
        state_->tangent->NodeJacobian(structure, i) * step.segment<5>(5 * structure.RodOfNode(i));
  }
  return motion;
}

// ---- Viability -------------------------------------------------------------------------------------

bool ViabilityOptions::IsValid(std::string* why) const {
  auto bad = [&](const std::string& m) {
    if (why) *why = "viability: " + m;
    return false;
  };
  if (!(min_height_ratio >= 0 && min_height_ratio <= 1)) {
    return bad("min_height_ratio = " + Fmt(min_height_ratio) + "; must be in [0, 1]");
  }
  if (!(std::isfinite(ground_tolerance) && ground_tolerance >= 0)) {
    return bad("ground_tolerance = " + Fmt(ground_tolerance) + " m; must be finite and >= 0");
  }
  if (!(std::isfinite(residual_tolerance) && residual_tolerance > 0)) {
    return bad("residual_tolerance = " + Fmt(residual_tolerance) + " N; must be finite and > 0");
  }
  if (max_iterations < 1) return bad("max_iterations = " + std::to_string(max_iterations) + "; must be >= 1");
  return true;
}

ViabilityReport CheckViability(const Structure& structure, const Eigen::VectorXd& actuation,
                               const Positions& landed_positions,
                               const std::array<int, 3>& landing_nodes,
                               const ViabilityOptions& options) {
  std::string why;
  if (!options.IsValid(&why)) throw std::invalid_argument(why);
  CheckSupport(structure, landing_nodes);
  ValidateActuation(structure, actuation);
  if (landed_positions.cols() != structure.num_nodes() || !landed_positions.allFinite()) {
    throw std::invalid_argument("viability: landed positions must be 3 × " +
                                std::to_string(structure.num_nodes()) + " and finite");
  }
  ViabilityReport report;
  const Positions placed = PlaceOnGround(structure, landed_positions, landing_nodes);
  const Eigen::Vector3d down = DownDirection(structure, placed, landing_nodes);
  report.start_com_height = -down.dot(CenterOfMass(structure, placed));
  const GroundedStaticsOptions solver_options{.support_nodes = landing_nodes,
                                              .contact = options.contact,
                                              .residual_tolerance = options.residual_tolerance,
                                              .max_iterations = options.max_iterations};
  SolveOptions solve;
  solve.start = placed;
  const EquilibriumResult r = GroundedNewtonSolver(solver_options).Solve(structure, actuation, solve);
  report.termination = r.termination;
  report.stability = r.stability;
  report.positions = r.positions;
  if (!r.converged()) {
    report.message = "the statics on the landing face did not converge: " + r.message;
    return report;
  }
  report.reactions = ComputeGroundReactions(structure, actuation, r.positions, landing_nodes, options.contact);
  report.reactions_nonnegative = !(report.reactions.min_normal < 0);
  const Eigen::Vector3d com = CenterOfMass(structure, r.positions);
  report.com_height = -down.dot(com);
  report.height_ratio = report.com_height / report.start_com_height;
  report.min_node_height = std::numeric_limits<double>::infinity();
  for (int i = 0; i < structure.num_nodes(); ++i) {
    if (i == landing_nodes[0] || i == landing_nodes[1] || i == landing_nodes[2]) continue;
    report.min_node_height = std::min(report.min_node_height, -down.dot(r.positions.col(i)));
  }
  // The CoM's ground projection against the triangle's edges (in-plane normals towards inside).
  report.com_margin = std::numeric_limits<double>::infinity();
  for (int e = 0; e < 3; ++e) {
    const Eigen::Vector3d a = r.positions.col(landing_nodes[e]);
    const Eigen::Vector3d b = r.positions.col(landing_nodes[(e + 1) % 3]);
    const Eigen::Vector3d c = r.positions.col(landing_nodes[(e + 2) % 3]);
    const Eigen::Vector3d edge = b - a;
    Eigen::Vector3d inward = (c - a) - (c - a).dot(edge) / edge.squaredNorm() * edge;
    inward -= inward.dot(down) * down;
    const Eigen::Vector3d q = com - a;
    report.com_margin = std::min(report.com_margin, (q - q.dot(down) * down).dot(inward.normalized()));
  }
  if (r.stability != Stability::kStable) {
    report.message = std::string("the landing equilibrium is not stable (") + ToString(r.stability) + ")";
  } else if (!report.reactions_nonnegative) {
    report.message = "node " + std::to_string(report.reactions.lifting_node) + " would need the ground to pull (" +
                     Fmt(report.reactions.min_normal) + " N): it tips on";
  } else if (!(report.com_margin > 0)) {
    report.message = "the CoM projects outside the landing triangle (margin " + Fmt(report.com_margin) + " m)";
  } else if (!(report.height_ratio >= options.min_height_ratio)) {
    // Below the ground included: with the landing nodes held on the plane, a structure that
    // cannot carry its weight folds through it (the statics has no contact for the other nodes).
    report.message = "it collapses: CoM height " + Fmt(report.com_height) + " m, " +
                     Fmt(report.height_ratio) + " of the landed " + Fmt(report.start_com_height) +
                     " m; lowest other node " + Fmt(report.min_node_height) + " m";
  } else if (report.min_node_height < -options.ground_tolerance) {
    report.message = "a node lies " + Fmt(-report.min_node_height) +
                     " m below the ground: it rests on another face";
  } else {
    report.viable = true;
    report.message = "viable";
  }
  return report;
}

}  // namespace tensegrity
