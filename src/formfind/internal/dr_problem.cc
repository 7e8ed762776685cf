#include "formfind/internal/dr_problem.h"

#include <algorithm>
#include <cstddef>

namespace tensegrity::dr_internal {

Problem Flatten(const Structure& structure, const Eigen::VectorXd& actuation) {
  Problem p;
  const int n = p.num_nodes = structure.num_nodes();
  const int num_rods = p.num_rods = structure.num_rods();
  const int num_cables = p.num_cables = structure.num_cables();
  std::vector<int> position(n, 0);
  p.node.resize(n);
  p.rod_inv_length.resize(num_rods), p.rod_half_length.resize(num_rods);
  for (int r = 0; r < num_rods; ++r) {
    const Rod& rod = structure.rod(r);
    position[rod.node_a] = r, position[rod.node_b] = num_rods + r;
    p.node[r] = rod.node_a, p.node[num_rods + r] = rod.node_b;
    p.rod_inv_length[r] = 1.0 / rod.length;
    p.rod_half_length[r] = 0.5 * rod.length;
  }
  p.cable_a.resize(num_cables), p.cable_b.resize(num_cables);
  p.rest_length.resize(num_cables), p.stiffness.resize(num_cables);
  p.actuation.assign(actuation.data(), actuation.data() + num_cables);
  std::vector<int> degree(n, 0);
  for (int c = 0; c < num_cables; ++c) {
    const Cable& cable = structure.cable(c);
    p.cable_a[c] = position[cable.node_a], p.cable_b[c] = position[cable.node_b];
    p.rest_length[c] = cable.rest_length, p.stiffness[c] = cable.stiffness;
    ++degree[p.cable_a[c]], ++degree[p.cable_b[c]];
  }
  for (int d : degree) p.max_degree = std::max(p.max_degree, d + d % 2);
  p.incidence.assign(static_cast<std::size_t>(p.max_degree) * n, 2 * num_cables);
  std::fill(degree.begin(), degree.end(), 0);
  for (int c = 0; c < num_cables; ++c) {
    const int a = p.cable_a[c], b = p.cable_b[c];
    p.incidence[static_cast<std::size_t>(degree[a]++) * n + a] = c;
    p.incidence[static_cast<std::size_t>(degree[b]++) * n + b] = num_cables + c;
  }
  return p;
}

}  // namespace tensegrity::dr_internal
