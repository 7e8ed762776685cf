#include "locomotion/symmetry.h"

#include <algorithm>
#include <cmath>
#include <functional>
#include <stdexcept>
#include <string>

#include <Eigen/Dense>

namespace tensegrity::locomotion {

SymmetryGroup ComputeSymmetryGroup(const Structure& structure, const FaceGraph& graph,
                                   double tolerance) {
  if (!(tolerance > 0.0) || !std::isfinite(tolerance)) {
    throw std::invalid_argument("symmetry: tolerance = " + std::to_string(tolerance) +
                                " m^2; must be finite and > 0");
  }
  const int n = structure.num_nodes();
  Positions centred = graph.shape;
  centred.colwise() -= graph.center_of_mass;
  const Eigen::MatrixXd gram = centred.transpose() * centred;
  // Member label between two nodes: 0 none, 1 cable, 2 rod.
  Eigen::MatrixXi label = Eigen::MatrixXi::Zero(n, n);
  for (const Cable& c : structure.cables()) label(c.node_a, c.node_b) = label(c.node_b, c.node_a) = 1;
  for (const Rod& r : structure.rods()) label(r.node_a, r.node_b) = label(r.node_b, r.node_a) = 2;
  auto rod_mass = [&](int node) { return structure.rod(structure.RodOfNode(node)).mass; };

  SymmetryGroup group;
  std::vector<int> image(n, -1);
  std::vector<bool> used(n, false);
  std::function<void(int)> extend = [&](int i) {
    if (i == n) {
      Symmetry g;
      g.nodes = image;
      // Orthogonal map from the centred positions (least squares; exact when the Gram matches).
      Positions mapped(3, n);
      for (int k = 0; k < n; ++k) mapped.col(image[k]) = centred.col(k);
      // Q centred = mapped-back: Q x_k = x_{image[k]}.
      Eigen::MatrixXd target(3, n);
      for (int k = 0; k < n; ++k) target.col(k) = centred.col(image[k]);
      const Eigen::Matrix3d m = target * centred.transpose();
      Eigen::JacobiSVD<Eigen::Matrix3d> svd(m, Eigen::ComputeFullU | Eigen::ComputeFullV);
      g.orthogonal = svd.matrixU() * svd.matrixV().transpose();
      group.elements.push_back(std::move(g));
      return;
    }
    for (int j = 0; j < n; ++j) {
      if (used[j] || rod_mass(j) != rod_mass(i)) continue;
      if (std::abs(gram(j, j) - gram(i, i)) > tolerance) continue;
      bool ok = true;
      for (int k = 0; k < i && ok; ++k) {
        ok = label(i, k) == label(j, image[k]) &&
             std::abs(gram(i, k) - gram(j, image[k])) <= tolerance;
      }
      if (!ok) continue;
      image[i] = j;
      used[j] = true;
      extend(i + 1);
      used[j] = false;
      image[i] = -1;
    }
  };
  extend(0);
  // Identity first (it is found first: the backtracking tries j = i first at every level).
  for (Symmetry& g : group.elements) {
    g.cables.resize(structure.num_cables());
    for (int c = 0; c < structure.num_cables(); ++c) {
      g.cables[c] = structure.FindCable(g.nodes[structure.cable(c).node_a],
                                        g.nodes[structure.cable(c).node_b]);
    }
    g.rods.resize(structure.num_rods());
    for (int r = 0; r < structure.num_rods(); ++r) {
      g.rods[r] = structure.RodOfNode(g.nodes[structure.rod(r).node_a]);
    }
    g.faces.resize(graph.faces.size());
    g.face_edges.resize(graph.faces.size());
    for (std::size_t f = 0; f < graph.faces.size(); ++f) {
      const auto& nodes = graph.faces[f].nodes;
      const int image_face = graph.FindFace({g.nodes[nodes[0]], g.nodes[nodes[1]], g.nodes[nodes[2]]});
      g.faces[f] = image_face;
      const auto& image_nodes = graph.faces[image_face].nodes;
      for (int e = 0; e < 3; ++e) {
        const int a = g.nodes[nodes[e]], b = g.nodes[nodes[(e + 1) % 3]];
        for (int k = 0; k < 3; ++k) {
          const int p = image_nodes[k], q = image_nodes[(k + 1) % 3];
          if ((p == a && q == b) || (p == b && q == a)) g.face_edges[f][e] = k;
        }
      }
    }
  }
  return group;
}

Eigen::VectorXd MapForces(const Symmetry& g, const Eigen::VectorXd& forces) {
  if (forces.size() != static_cast<Eigen::Index>(g.cables.size())) {
    throw std::invalid_argument("map forces: " + std::to_string(forces.size()) +
                                " forces; must be one per cable (" +
                                std::to_string(g.cables.size()) + ")");
  }
  Eigen::VectorXd out(forces.size());
  for (Eigen::Index c = 0; c < forces.size(); ++c) out(g.cables[c]) = forces(c);
  return out;
}

std::vector<TransitionClass> TransitionClasses(const FaceGraph& graph, const SymmetryGroup& group) {
  const int num_faces = static_cast<int>(graph.faces.size());
  std::vector<int> assigned(3 * num_faces, -1);
  std::vector<TransitionClass> classes;
  for (int f = 0; f < num_faces; ++f) {
    for (int e = 0; e < 3; ++e) {
      if (assigned[3 * f + e] >= 0) continue;
      TransitionClass cls;
      cls.face = f;
      cls.edge = e;
      cls.from_closed = graph.faces[f].closed;
      cls.to_closed = graph.faces[graph.faces[f].neighbors[e]].closed;
      for (int k = 0; k < group.order(); ++k) {
        const Symmetry& g = group.elements[k];
        const int gf = g.faces[f], ge = g.face_edges[f][e];
        if (assigned[3 * gf + ge] >= 0) continue;
        assigned[3 * gf + ge] = static_cast<int>(classes.size());
        cls.members.push_back({gf, ge});
        cls.element.push_back(k);
      }
      classes.push_back(std::move(cls));
    }
  }
  return classes;
}

int ClassOf(const std::vector<TransitionClass>& classes, int face, int edge) {
  for (std::size_t c = 0; c < classes.size(); ++c) {
    for (const auto& m : classes[c].members) {
      if (m[0] == face && m[1] == edge) return static_cast<int>(c);
    }
  }
  return -1;
}

}  // namespace tensegrity::locomotion
