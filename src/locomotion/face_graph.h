// The face graph of a tensegrity robot, derived from one of its shapes: the triangles it can
// stand on (the faces of the convex hull of the nodes), each closed (three cables) or open, and
// the rigid rolls between them (standing on face A and tipping over edge e, the body rotates
// rigidly about e until the hull face B across e reaches the ground).
#pragma once

#include <array>
#include <vector>

#include <Eigen/Core>

#include "formfind/equilibrium.h"
#include "formfind/structure.h"

namespace tensegrity::locomotion {

// A planar rigid motion: p -> R(angle) p + translation (m, rad).
struct Pose2 {
  Eigen::Vector2d translation = Eigen::Vector2d::Zero();  // m
  double angle = 0.0;                                     // rad, counterclockwise seen from above
  Eigen::Vector2d Apply(const Eigen::Vector2d& p) const;
  // this ∘ other: first `other`, then this.
  Pose2 Compose(const Pose2& other) const;
};

// A face of the convex hull. Nodes are ordered counterclockwise seen from outside the hull;
// edge e joins nodes[e] and nodes[(e + 1) % 3].
struct HullFace {
  std::array<int, 3> nodes{};
  bool closed = false;          // all three edges are cables
  int closed_face = -1;         // its index in Structure::closed_faces() when closed, else -1
  // Per edge: the cable on it (-1: none, e.g. the short edge between parallel rods), the hull
  // face across it and that face's edge index of the same two nodes.
  std::array<int, 3> cables{{-1, -1, -1}};
  std::array<int, 3> neighbors{{-1, -1, -1}};
  std::array<int, 3> neighbor_edges{{-1, -1, -1}};
  Eigen::Vector3d outward_normal = Eigen::Vector3d::Zero();  // unit, body frame
};

// The ground frame of a face: the body placed with the face on the ground (z = 0, the rest of the
// body above), the origin at the centre of mass's ground projection, the x axis along the face's
// first edge (nodes[0] -> nodes[1]) and z up (the outward normal pointing down).
struct FaceFrame {
  Eigen::Matrix3d rotation = Eigen::Matrix3d::Identity();  // body -> ground frame
  Eigen::Vector3d origin = Eigen::Vector3d::Zero();        // body point mapped to (0, 0, 0), m
  Eigen::Vector3d ToGround(const Eigen::Vector3d& body_point) const {
    return rotation * (body_point - origin);
  }
};

// A rigid roll from face `from` over its edge `edge` onto face `to`.
struct Roll {
  int from = -1, edge = -1, to = -1;
  // Face `to`'s ground frame expressed in face `from`'s ground frame: the CoM's ground
  // displacement (translation, m, in `from`'s frame) and the heading change (angle, rad).
  Pose2 motion;
  double rotation_angle = 0.0;  // the body's rotation about the edge, rad (π − dihedral angle)
};

struct FaceGraph {
  Positions shape;                    // the shape it was derived from, 3 × #nodes, m
  Eigen::Vector3d center_of_mass = Eigen::Vector3d::Zero();  // of `shape`, m
  std::vector<HullFace> faces;        // sorted by node triple (smallest node first)
  std::vector<FaceFrame> frames;      // one per face
  std::vector<std::array<Roll, 3>> rolls;  // rolls[f][e]
  int num_closed() const;
  int num_open() const;
  // The index of the hull face with these three nodes (any order), or -1.
  int FindFace(std::array<int, 3> nodes) const;
  // Longest CoM ground displacement of any roll, m.
  double LongestRoll() const;
};

// Derives the face graph of `structure` from `shape` (3 × #nodes, m): the convex hull of the
// nodes (every triple whose plane has all other nodes strictly on one side, by more than
// `plane_tolerance` m), its adjacency and the rigid rolls. Throws std::invalid_argument when the
// shape has the wrong size or non-finite entries, when four or more nodes are coplanar on a hull
// face (the hull is not a triangulated polyhedron), or when a hull edge does not have exactly two
// faces, or when the CoM is not strictly inside the hull.
FaceGraph BuildFaceGraph(const Structure& structure, const Positions& shape,
                         double plane_tolerance = 1e-9);

// The zero-actuation equilibrium (the expanded octahedron for the six-strut) by `solver` from the
// structure's start. Throws std::runtime_error when it does not converge.
Positions ZeroActuationShape(const Structure& structure, const EquilibriumSolver& solver);

// Signed distance (m) from `point`, projected on the plane of hull face `face` of the shape
// `positions`, to the face's edge `edge`; positive inside the triangle. The same definition as
// the closed faces' SignedEdgeDistance (formfind/evaluation.h), for any hull face (open ones too).
double HullSignedEdgeDistance(const FaceGraph& graph, int face, int edge,
                              const Positions& positions, const Eigen::Vector3d& point);

}  // namespace tensegrity::locomotion
