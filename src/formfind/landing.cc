#include "formfind/landing.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

#include <Eigen/Geometry>

#include "formfind/evaluation.h"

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

}  // namespace tensegrity
