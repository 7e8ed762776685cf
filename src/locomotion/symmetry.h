// The symmetry group of a tensegrity shape: the node permutations that preserve the member graph
// with its labels (rods to rods, cables to cables) and are realised by an orthogonal map of the
// shape (rotations and reflections about the centre of mass). A step found for one (face, edge)
// maps to every equivalent one by permuting its cable forces.
#pragma once

#include <vector>

#include <Eigen/Core>
#include <Eigen/LU>

#include "formfind/structure.h"
#include "locomotion/face_graph.h"

namespace tensegrity::locomotion {

// One symmetry: where each node, cable, rod and hull face goes, and the orthogonal map.
struct Symmetry {
  std::vector<int> nodes;   // node i -> nodes[i]
  std::vector<int> cables;  // cable c -> cables[c]
  std::vector<int> rods;    // rod r -> rods[r]
  std::vector<int> faces;   // hull face f -> faces[f]
  // Hull face f's edge e goes to edge face_edges[f][e] of faces[f].
  std::vector<std::array<int, 3>> face_edges;
  Eigen::Matrix3d orthogonal = Eigen::Matrix3d::Identity();  // x - com -> Q (x - com)
  bool proper() const { return orthogonal.determinant() > 0; }
};

struct SymmetryGroup {
  std::vector<Symmetry> elements;  // the identity first
  int order() const { return static_cast<int>(elements.size()); }
};

// The symmetries of `graph.shape` (see the file comment), found by backtracking over node
// images that keep the Gram matrix of the centred nodes (so the map is orthogonal), the member
// labels and the rods' masses. `tolerance` (m²) bounds the Gram entries' mismatch.
// Throws std::invalid_argument when tolerance is not finite and > 0.
SymmetryGroup ComputeSymmetryGroup(const Structure& structure, const FaceGraph& graph,
                                   double tolerance = 1e-8);

// The forces (one per cable, N) that symmetry `g` makes of `forces`: cable g(c) gets forces[c].
// Throws std::invalid_argument for a vector of the wrong size.
Eigen::VectorXd MapForces(const Symmetry& g, const Eigen::VectorXd& forces);

// The classes of transitions: the orbits of (hull face, edge) pairs under the group.
struct TransitionClass {
  int face = -1, edge = -1;  // the representative: the lowest (face, edge) of the orbit
  bool from_closed = false;  // the face it stands on is closed
  bool to_closed = false;    // the face it lands on is closed
  // Every member (face, edge) and, for each, the index of a group element mapping the
  // representative onto it.
  std::vector<std::array<int, 2>> members;
  std::vector<int> element;
};
std::vector<TransitionClass> TransitionClasses(const FaceGraph& graph, const SymmetryGroup& group);

// The class index of (face, edge), or -1.
int ClassOf(const std::vector<TransitionClass>& classes, int face, int edge);

}  // namespace tensegrity::locomotion
