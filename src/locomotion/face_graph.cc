#include "locomotion/face_graph.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <stdexcept>
#include <string>
#include <utility>

#include <Eigen/Geometry>

#include "formfind/evaluation.h"

namespace tensegrity::locomotion {

Eigen::Vector2d Pose2::Apply(const Eigen::Vector2d& p) const {
  const double c = std::cos(angle), s = std::sin(angle);
  return Eigen::Vector2d(c * p.x() - s * p.y(), s * p.x() + c * p.y()) + translation;
}

Pose2 Pose2::Compose(const Pose2& other) const {
  Pose2 out;
  out.translation = Apply(other.translation);
  out.angle = std::remainder(angle + other.angle, 2.0 * M_PI);
  return out;
}

int FaceGraph::num_closed() const {
  return static_cast<int>(std::count_if(faces.begin(), faces.end(),
                                        [](const HullFace& f) { return f.closed; }));
}
int FaceGraph::num_open() const { return static_cast<int>(faces.size()) - num_closed(); }

int FaceGraph::FindFace(std::array<int, 3> nodes) const {
  std::sort(nodes.begin(), nodes.end());
  for (std::size_t f = 0; f < faces.size(); ++f) {
    std::array<int, 3> n = faces[f].nodes;
    std::sort(n.begin(), n.end());
    if (n == nodes) return static_cast<int>(f);
  }
  return -1;
}

double FaceGraph::LongestRoll() const {
  double longest = 0.0;
  for (const auto& face_rolls : rolls) {
    for (const Roll& r : face_rolls) longest = std::max(longest, r.motion.translation.norm());
  }
  return longest;
}

namespace {

FaceFrame MakeFrame(const Positions& x, const HullFace& face, const Eigen::Vector3d& com) {
  const Eigen::Vector3d a = x.col(face.nodes[0]);
  const Eigen::Vector3d b = x.col(face.nodes[1]);
  const Eigen::Vector3d z = -face.outward_normal;  // up, into the body
  const Eigen::Vector3d ex = (b - a).normalized();
  const Eigen::Vector3d ey = z.cross(ex);
  FaceFrame frame;
  frame.rotation.row(0) = ex.transpose();
  frame.rotation.row(1) = ey.transpose();
  frame.rotation.row(2) = z.transpose();
  frame.origin = com - face.outward_normal.dot(com - a) * face.outward_normal;
  return frame;
}

}  // namespace

FaceGraph BuildFaceGraph(const Structure& structure, const Positions& shape,
                         double plane_tolerance) {
  const int n = structure.num_nodes();
  if (shape.cols() != n || !shape.allFinite()) {
    throw std::invalid_argument("face graph: shape must be 3 x " + std::to_string(n) +
                                " with finite entries; got 3 x " + std::to_string(shape.cols()));
  }
  if (!(plane_tolerance >= 0.0) || !std::isfinite(plane_tolerance)) {
    throw std::invalid_argument("face graph: plane_tolerance = " + std::to_string(plane_tolerance) +
                                " m; must be finite and >= 0");
  }
  FaceGraph graph;
  graph.shape = shape;
  graph.center_of_mass = CenterOfMass(structure, shape);
  const Eigen::Vector3d centroid = shape.rowwise().mean();
  for (int i = 0; i < n; ++i) {
    for (int j = i + 1; j < n; ++j) {
      for (int k = j + 1; k < n; ++k) {
        const Eigen::Vector3d a = shape.col(i), b = shape.col(j), c = shape.col(k);
        Eigen::Vector3d normal = (b - a).cross(c - a);
        if (normal.norm() < 1e-12) continue;
        normal.normalize();
        int above = 0, below = 0, on = 0;
        for (int m = 0; m < n; ++m) {
          if (m == i || m == j || m == k) continue;
          const double h = normal.dot(shape.col(m) - a);
          if (h > plane_tolerance) ++above;
          else if (h < -plane_tolerance) ++below;
          else ++on;
        }
        if (above > 0 && below > 0) continue;
        if (on > 0) {
          throw std::invalid_argument(
              "face graph: nodes " + structure.node_names()[i] + ", " + structure.node_names()[j] +
              ", " + structure.node_names()[k] + " and " + std::to_string(on) +
              " other(s) lie in one hull plane; the hull must be a triangulated polyhedron");
        }
        HullFace face;
        if (above > 0) normal = -normal;  // outward: all others below
        face.outward_normal = normal;
        // Counterclockwise seen from outside: (b - a) x (c - a) along the outward normal.
        face.nodes = {i, j, k};
        if ((b - a).cross(c - a).dot(normal) < 0) face.nodes = {i, k, j};
        graph.faces.push_back(face);
      }
    }
  }
  // Edges -> faces.
  std::map<std::pair<int, int>, std::vector<std::pair<int, int>>> edge_faces;
  for (std::size_t f = 0; f < graph.faces.size(); ++f) {
    HullFace& face = graph.faces[f];
    for (int e = 0; e < 3; ++e) {
      const int a = face.nodes[e], b = face.nodes[(e + 1) % 3];
      face.cables[e] = structure.FindCable(a, b);
      edge_faces[{std::min(a, b), std::max(a, b)}].push_back({static_cast<int>(f), e});
    }
    face.closed = face.cables[0] >= 0 && face.cables[1] >= 0 && face.cables[2] >= 0;
    if (face.closed) {
      std::array<int, 3> sorted = face.nodes;
      std::sort(sorted.begin(), sorted.end());
      const auto& closed = structure.closed_faces();
      for (std::size_t c = 0; c < closed.size(); ++c) {
        std::array<int, 3> other = closed[c].nodes;
        std::sort(other.begin(), other.end());
        if (other == sorted) face.closed_face = static_cast<int>(c);
      }
    }
  }
  for (const auto& [edge, list] : edge_faces) {
    if (list.size() != 2) {
      throw std::invalid_argument("face graph: hull edge " + structure.node_names()[edge.first] +
                                  "-" + structure.node_names()[edge.second] + " has " +
                                  std::to_string(list.size()) + " faces; must have 2");
    }
    for (int s = 0; s < 2; ++s) {
      graph.faces[list[s].first].neighbors[list[s].second] = list[1 - s].first;
      graph.faces[list[s].first].neighbor_edges[list[s].second] = list[1 - s].second;
    }
  }
  for (const HullFace& face : graph.faces) {
    const double depth = -face.outward_normal.dot(graph.center_of_mass - shape.col(face.nodes[0]));
    if (!(depth > 0.0)) {
      throw std::invalid_argument("face graph: the centre of mass is not strictly inside the hull");
    }
    graph.frames.push_back(MakeFrame(shape, face, graph.center_of_mass));
  }
  (void)centroid;
  // Rolls: face B's frame in face A's frame, matching the shared edge's two nodes on the ground.
  graph.rolls.resize(graph.faces.size());
  for (std::size_t f = 0; f < graph.faces.size(); ++f) {
    const HullFace& face = graph.faces[f];
    for (int e = 0; e < 3; ++e) {
      const int to = face.neighbors[e];
      const int a = face.nodes[e], b = face.nodes[(e + 1) % 3];
      const Eigen::Vector2d pa = graph.frames[f].ToGround(shape.col(a)).head<2>();
      const Eigen::Vector2d pb = graph.frames[f].ToGround(shape.col(b)).head<2>();
      const Eigen::Vector2d qa = graph.frames[to].ToGround(shape.col(a)).head<2>();
      const Eigen::Vector2d qb = graph.frames[to].ToGround(shape.col(b)).head<2>();
      Roll roll;
      roll.from = static_cast<int>(f);
      roll.edge = e;
      roll.to = to;
      const Eigen::Vector2d dp = pb - pa, dq = qb - qa;
      roll.motion.angle = std::remainder(std::atan2(dp.y(), dp.x()) - std::atan2(dq.y(), dq.x()),
                                         2.0 * M_PI);
      Pose2 rotation_only;
      rotation_only.angle = roll.motion.angle;
      roll.motion.translation = pa - rotation_only.Apply(qa);
      const double cos_dihedral = -face.outward_normal.dot(graph.faces[to].outward_normal);
      roll.rotation_angle = M_PI - std::acos(std::clamp(cos_dihedral, -1.0, 1.0));
      graph.rolls[f][e] = roll;
    }
  }
  return graph;
}

Positions ZeroActuationShape(const Structure& structure, const EquilibriumSolver& solver) {
  const EquilibriumResult result =
      solver.Solve(structure, Eigen::VectorXd::Zero(structure.num_cables()));
  if (!result.converged()) {
    throw std::runtime_error("face graph: the zero-actuation equilibrium did not converge (" +
                             result.message + ")");
  }
  return result.positions;
}

double HullSignedEdgeDistance(const FaceGraph& graph, int face, int edge,
                              const Positions& positions, const Eigen::Vector3d& point) {
  if (face < 0 || face >= static_cast<int>(graph.faces.size()) || edge < 0 || edge > 2) {
    throw std::invalid_argument("hull signed distance: face " + std::to_string(face) + ", edge " +
                                std::to_string(edge) + "; must be a hull face index (0.." +
                                std::to_string(graph.faces.size() - 1) + ") and an edge 0..2");
  }
  if (positions.cols() != graph.shape.cols()) {
    throw std::invalid_argument("hull signed distance: positions must have " +
                                std::to_string(graph.shape.cols()) + " columns");
  }
  const auto& nodes = graph.faces[face].nodes;
  const Eigen::Vector3d a = positions.col(nodes[edge]);
  const Eigen::Vector3d b = positions.col(nodes[(edge + 1) % 3]);
  const Eigen::Vector3d c = positions.col(nodes[(edge + 2) % 3]);
  const Eigen::Vector3d normal = (b - a).cross(c - a).normalized();
  Eigen::Vector3d u = normal.cross(b - a).normalized();  // in plane, perpendicular to the edge
  if (u.dot(c - a) < 0) u = -u;
  return u.dot(point - a);
}

}  // namespace tensegrity::locomotion
