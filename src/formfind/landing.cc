#include "formfind/landing.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

#include <Eigen/Geometry>

#include "formfind/evaluation.h"
#include "formfind/internal/format.h"

namespace tensegrity {
namespace {

[[noreturn]] void Fail(const std::string& message) {
  throw std::invalid_argument("landing prediction: " + message);
}

}  // namespace

LandingPrediction PredictLanding(const Structure& structure, const Positions& positions,
                                 const std::array<int, 3>& support_nodes, int tipping_edge) {
  const int n = structure.num_nodes();
  if (positions.cols() != n || !positions.allFinite()) {
    Fail("positions must be 3 × " + std::to_string(n) + " and finite");
  }
  for (int node : support_nodes) {
    if (node < 0 || node >= n) Fail("support node " + std::to_string(node) + " out of range; must be in [0, " + std::to_string(n - 1) + "]");
  }
  if (support_nodes[0] == support_nodes[1] || support_nodes[1] == support_nodes[2] ||
      support_nodes[0] == support_nodes[2]) {
    Fail("support nodes must be three distinct nodes");
  }
  if (tipping_edge < 0 || tipping_edge > 2) {
    Fail("tipping edge = " + std::to_string(tipping_edge) + "; must be 0, 1 or 2");
  }
  LandingPrediction out;
  out.support_nodes = support_nodes;
  const int ia = support_nodes[tipping_edge], ib = support_nodes[(tipping_edge + 1) % 3],
            ic = support_nodes[(tipping_edge + 2) % 3];
  out.tipping_edge = {ia, ib};
  const Eigen::Vector3d a = positions.col(ia), b = positions.col(ib), c = positions.col(ic);
  const Eigen::Vector3d com = CenterOfMass(structure, positions);
  Eigen::Vector3d up = (b - a).cross(c - a);
  if (!(up.norm() > 1e-12 * std::max((b - a).squaredNorm(), (c - a).squaredNorm()))) {
    Fail("the support triangle is degenerate (its nodes are collinear)");
  }
  up.normalize();
  if (up.dot(com - a) < 0) up = -up;
  const Eigen::Vector3d x_axis = (b - a).normalized();
  Eigen::Vector3d y_axis = (a - c) - (a - c).dot(x_axis) * x_axis;  // outward, in the plane
  y_axis.normalize();
  out.frame_origin = a;
  out.frame_x = x_axis;
  out.frame_y = y_axis;
  out.frame_z = up;
  out.com_beyond_edge = (com - a).dot(y_axis) > 0;

  // Each node's angle in the (y, up) plane, measured from the outward ground direction: the roll
  // (outward and down) lowers it by the rotation angle; the node touches down at angle 0.
  double best = std::numeric_limits<double>::infinity();
  out.min_start_height = std::numeric_limits<double>::infinity();
  std::vector<double> angles(n, std::numeric_limits<double>::quiet_NaN());
  const double scale = std::max((b - a).norm(), (c - a).norm());
  for (int i = 0; i < n; ++i) {
    if (i == ia || i == ib) continue;
    const Eigen::Vector3d r = positions.col(i) - a;
    const double height = r.dot(up), outward = r.dot(y_axis);
    if (i != ic) out.min_start_height = std::min(out.min_start_height, height);
    if (std::hypot(height, outward) <= 1e-12 * scale) continue;  // on the edge's line
    double angle = std::atan2(height, outward);  // (−π, π]
    if (angle < 0) angle += 2 * M_PI;  // a node below the plane touches only after a long roll
    angles[i] = angle;
    if (angle > 1e-12 && angle < best) {
      best = angle;
      out.touching_node = i;
    }
  }
  if (out.touching_node < 0) Fail("no node off the tipping edge's line; nothing can touch down");
  out.rotation_angle = best;
  for (int i = 0; i < n; ++i) {
    if (i != out.touching_node && std::isfinite(angles[i]) && std::abs(angles[i] - best) <= 1e-9) {
      out.other_touching_nodes.push_back(i);
    }
  }
  out.landing_nodes = {ia, ib, out.touching_node};
  out.landing_cables = (structure.FindCable(ia, ib) >= 0) + (structure.FindCable(ib, out.touching_node) >= 0) +
                       (structure.FindCable(out.touching_node, ia) >= 0);
  std::array<int, 3> sorted = out.landing_nodes;
  std::sort(sorted.begin(), sorted.end());
  for (std::size_t f = 0; f < structure.closed_faces().size(); ++f) {
    if (structure.closed_faces()[f].nodes == sorted) {  // closed faces keep sorted node triples
      out.landing_is_closed_face = true;
      out.landing_closed_face = static_cast<int>(f);
    }
  }

  // The roll: a rotation by the angle about the edge's line, in the sense that carries up into
  // outward (y_axis = up rotated by −90° about this axis).
  const Eigen::Vector3d axis = up.cross(y_axis);  // ± x_axis: the sense that moves up → y
  const Eigen::Matrix3d rotation = Eigen::AngleAxisd(best, axis.normalized()).toRotationMatrix();
  out.landed_positions = (rotation * (positions.colwise() - a)).colwise() + a;
  auto ground = [&](const Eigen::Vector3d& p) {
    return Eigen::Vector2d((p - a).dot(x_axis), (p - a).dot(y_axis));
  };
  const Eigen::Vector3d landed_com = CenterOfMass(structure, out.landed_positions);
  out.com_ground_displacement = ground(landed_com) - ground(com);
  const Eigen::Vector3d old_centroid = (a + b + c) / 3.0;
  const Eigen::Vector3d new_centroid =
      (out.landed_positions.col(ia) + out.landed_positions.col(ib) + out.landed_positions.col(out.touching_node)) / 3.0;
  out.footprint_displacement = ground(new_centroid) - ground(old_centroid);
  out.heading_change = std::atan2(out.footprint_displacement.x(), out.footprint_displacement.y());
  return out;
}

LandingPrediction PredictLanding(const Structure& structure, const Positions& positions, int face,
                                 int edge) {
  const int faces = static_cast<int>(structure.closed_faces().size());
  if (face < 0 || face >= faces) {
    Fail("support face = " + std::to_string(face) + "; must be in [0, " + std::to_string(faces - 1) + "]");
  }
  return PredictLanding(structure, positions, structure.closed_faces()[face].nodes, edge);
}

bool MomentumLandingOptions::IsValid(std::string* why) const {
  auto fail = [&](const std::string& message) {
    if (why) *why = "momentum landing: " + message;
    return false;
  };
  if (!(std::isfinite(gravity) && gravity > 0)) {
    return fail("gravity = " + internal::FormatNumber(gravity) + " m/s^2; must be finite and > 0");
  }
  if (!(impact_energy_retention > 0 && impact_energy_retention <= 1)) {
    return fail("impact_energy_retention = " + internal::FormatNumber(impact_energy_retention) +
                "; must be in (0, 1]");
  }
  if (max_faces < 1) return fail("max_faces = " + std::to_string(max_faces) + "; must be >= 1");
  return true;
}

namespace {

// The node point masses: NodeMasses less each rod's halves (end caps, lumped actuators).
Eigen::VectorXd PointMasses(const Structure& structure) {
  Eigen::VectorXd masses = NodeMasses(structure);
  for (const Rod& rod : structure.rods()) {
    masses[rod.node_a] -= 0.5 * rod.mass;
    masses[rod.node_b] -= 0.5 * rod.mass;
  }
  return masses.cwiseMax(0.0);  // rounding of the subtraction
}

void CheckPositions(const Structure& structure, const Positions& positions) {
  const int n = structure.num_nodes();
  if (positions.cols() != n || !positions.allFinite()) {
    Fail("positions must be 3 × " + std::to_string(n) + " and finite");
  }
}

// The distance of `point` from the line through `origin` along unit `axis`.
double DistanceFromLine(const Eigen::Vector3d& point, const Eigen::Vector3d& origin,
                        const Eigen::Vector3d& axis) {
  const Eigen::Vector3d r = point - origin;
  return (r - r.dot(axis) * axis).norm();
}

}  // namespace

Eigen::Matrix3d InertiaTensorAbout(const Structure& structure, const Positions& positions,
                                   const Eigen::Vector3d& point) {
  CheckPositions(structure, positions);
  if (!point.allFinite()) Fail("inertia reference point must be finite");
  // Second moment S = ∫ r rᵀ dm; I = tr(S) 1 − S. A uniform rod from ra to rb (relative to the
  // point): S = m [(ra raᵀ + rb rbᵀ)/3 + (ra rbᵀ + rb raᵀ)/6].
  Eigen::Matrix3d second = Eigen::Matrix3d::Zero();
  for (const Rod& rod : structure.rods()) {
    const Eigen::Vector3d ra = positions.col(rod.node_a) - point, rb = positions.col(rod.node_b) - point;
    second += rod.mass * ((ra * ra.transpose() + rb * rb.transpose()) / 3.0 +
                          (ra * rb.transpose() + rb * ra.transpose()) / 6.0);
  }
  const Eigen::VectorXd point_masses = PointMasses(structure);
  for (int i = 0; i < structure.num_nodes(); ++i) {
    const Eigen::Vector3d r = positions.col(i) - point;
    second += point_masses[i] * r * r.transpose();
  }
  return second.trace() * Eigen::Matrix3d::Identity() - second;
}

double RigidImpactAngularVelocity(const Structure& structure, const Positions& positions,
                                  const Eigen::Vector3d& p1, const Eigen::Vector3d& axis1,
                                  double omega1, const Eigen::Vector3d& p2,
                                  const Eigen::Vector3d& axis2) {
  CheckPositions(structure, positions);
  if (!p1.allFinite() || !p2.allFinite() || !axis1.allFinite() || !axis2.allFinite() ||
      !std::isfinite(omega1)) {
    Fail("impact: pivot points, axes and angular velocity must be finite");
  }
  if (!(axis1.norm() > 0) || !(axis2.norm() > 0)) Fail("impact: pivot axes must be non-zero");
  const double mass = structure.total_mass();
  const Eigen::Vector3d e1 = axis1.normalized(), e2 = axis2.normalized();
  const Eigen::Vector3d com = CenterOfMass(structure, positions);
  const Eigen::Vector3d w = omega1 * e1;
  const Eigen::Vector3d v_com = w.cross(com - p1);
  // Angular momentum about p2 before the impact; the impulses at the new pivot's line leave its
  // component along that line unchanged.
  const Eigen::Vector3d h =
      InertiaTensorAbout(structure, positions, com) * w + mass * (com - p2).cross(v_com);
  const double inertia = e2.dot(InertiaTensorAbout(structure, positions, p2) * e2);
  if (!(inertia > 0)) Fail("impact: zero inertia about the new pivot (every mass on its line)");
  return e2.dot(h) / inertia;
}

MomentumLandingPrediction PredictMomentumLanding(const Structure& structure, const Positions& positions,
                                                 const std::array<int, 3>& support_nodes, int tipping_edge,
                                                 const MomentumLandingOptions& options) {
  std::string why;
  if (!options.IsValid(&why)) throw std::invalid_argument(why);
  const double mass = structure.total_mass();
  if (!(mass > 0)) Fail("the structure has no mass");
  const double g = options.gravity, retention = options.impact_energy_retention;

  MomentumLandingPrediction out;
  out.total_mass = mass;
  LandingPrediction roll = PredictLanding(structure, positions, support_nodes, tipping_edge);
  // The ground (fixed for every roll: each landed shape keeps it).
  const Eigen::Vector3d origin = roll.frame_origin, up = roll.frame_z;
  auto height = [&](const Eigen::Vector3d& x) { return (x - origin).dot(up); };
  const Eigen::Vector3d start_com = CenterOfMass(structure, positions);
  // From rest with the CoM over the tipping edge (the tipping point): its height there is its
  // distance from the edge's line.
  double com_height_before_roll = DistanceFromLine(start_com, roll.frame_origin, roll.frame_x);
  double kinetic_energy_before_roll = 0.0;
  std::array<int, 2> pivot = roll.tipping_edge;
  for (int face = 0; face < options.max_faces; ++face) {
    MomentumTouchdown t;
    t.pivot_edge = pivot;
    const Positions& landed = roll.landed_positions;
    const Eigen::Vector3d com = CenterOfMass(structure, landed);
    const Eigen::Vector3d e1 = up.cross(roll.frame_y).normalized();  // the roll's sense (PredictLanding)
    const Eigen::Vector3d p1 = roll.frame_origin;
    t.inertia_about_edge = e1.dot(InertiaTensorAbout(structure, landed, p1) * e1);
    t.kinetic_energy_before =
        std::max(0.0, kinetic_energy_before_roll + mass * g * (com_height_before_roll - height(com)));
    t.omega_before = std::sqrt(2 * t.kinetic_energy_before / t.inertia_about_edge);

    // The next pivot: the edge through the touching node that the CoM's ground projection,
    // moving with the CoM's horizontal velocity, crosses first.
    const int ia = roll.tipping_edge[0], ib = roll.tipping_edge[1], in = roll.touching_node;
    const Eigen::Vector3d ground_com = com - height(com) * up;
    Eigen::Vector3d velocity = (t.omega_before * e1).cross(com - p1);
    velocity -= velocity.dot(up) * up;
    struct Candidate {
      int node, opposite;
      double distance, time;
      Eigen::Vector3d inward;
    };
    std::array<Candidate, 2> candidates{};
    for (int k = 0; k < 2; ++k) {
      const int x = k == 0 ? ia : ib, q = k == 0 ? ib : ia;
      const Eigen::Vector3d px = landed.col(x), pn = landed.col(in), pq = landed.col(q);
      Eigen::Vector3d along = pn - px;
      along -= along.dot(up) * up;
      along.normalize();
      Eigen::Vector3d inward = (pq - px) - (pq - px).dot(along) * along;
      inward -= inward.dot(up) * up;
      inward.normalize();
      const double distance = inward.dot(ground_com - px), rate = inward.dot(velocity);
      const double time = distance <= 0  ? distance  // already beyond it
                          : rate < 0     ? distance / -rate
                                         : std::numeric_limits<double>::infinity();
      candidates[k] = {x, q, distance, time, inward};
    }
    const bool first = candidates[0].time < candidates[1].time ||
                       (candidates[0].time == candidates[1].time &&
                        candidates[0].distance <= candidates[1].distance);
    const Candidate& c = first ? candidates[0] : candidates[1];
    t.next_edge = {c.node, in};
    const Eigen::Vector3d p2 = landed.col(c.node);
    const Eigen::Vector3d e2 = up.cross(-c.inward).normalized();  // ω2 > 0: the CoM moves over e2
    t.omega_after = RigidImpactAngularVelocity(structure, landed, p1, e1, t.omega_before, p2, e2);
    t.inertia_about_next_edge = e2.dot(InertiaTensorAbout(structure, landed, p2) * e2);
    t.kinetic_energy_after =
        t.omega_after > 0 ? retention * 0.5 * t.inertia_about_next_edge * t.omega_after * t.omega_after : 0.0;
    const bool beyond = c.distance <= 0;  // the CoM's projection already lies beyond e2
    t.barrier = beyond ? 0.0 : mass * g * (DistanceFromLine(com, p2, e2) - height(com));
    t.energy_margin = t.kinetic_energy_after - t.barrier;
    // Beyond e2 it cannot rest on this triangle (it tips statically, from rest at worst).
    t.rolls_on = beyond || (t.omega_after > 0 && t.energy_margin > 0);
    out.rest_nodes = roll.landing_nodes;
    out.rest_positions = roll.landed_positions;
    t.roll = roll;
    out.touchdowns.push_back(std::move(t));
    if (!out.touchdowns.back().rolls_on) break;
    if (face + 1 == options.max_faces) {
      out.capped = true;
      break;
    }
    ++out.faces_passed;
    kinetic_energy_before_roll = out.touchdowns.back().kinetic_energy_after;
    com_height_before_roll = height(com);
    pivot = {c.node, in};
    const Positions from = roll.landed_positions;
    roll = PredictLanding(structure, from, {c.node, in, c.opposite}, 0);
  }
  std::sort(out.rest_nodes.begin(), out.rest_nodes.end());
  return out;
}

}  // namespace tensegrity
