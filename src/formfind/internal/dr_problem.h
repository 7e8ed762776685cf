// The structure and actuation flattened into the arrays the dynamic-relaxation kernel reads
// (dr_kernel.h). Internal to formfind; not installed.
#pragma once

#include <vector>

#include <Eigen/Core>

#include "formfind/structure.h"

namespace tensegrity::dr_internal {

// The structure flattened for the inner loop, as structure-of-arrays in the kernel's own node
// order: rod r's node_a at position r and its node_b at #rods + r. Every node lies on exactly one
// rod (Structure guarantees it), so a loop over the rods visits every node exactly once: it
// gathers each node's cable forces, applies the rod's reaction and integrates both end nodes,
// without scattering into shared accumulators; and the ends of consecutive rods are consecutive
// in memory, so two rods go in one D2. All node indices below are kernel positions.
struct Problem {
  int num_nodes = 0, num_rods = 0, num_cables = 0;
  std::vector<int> node;  // kernel position -> the structure's node index
  std::vector<int> cable_a, cable_b;
  std::vector<double> rest_length, stiffness, actuation;  // per cable: m, N/m, N
  // The cable forces at each node: incidence[k · #nodes + j], k < max_degree, index the signed
  // cable force vectors of Scratch on node j (c: cable c's force on its node_a; #cables + c: on
  // its node_b) in cable order, padded to max_degree (the largest degree rounded up to even)
  // with the index 2·#cables of a slot that is always zero. The gather goes two at a time,
  // alike for every node: f = 0 + (g_0 + g_1) + (g_2 + g_3) + ... A padding pair adds
  // (0 + 0) = +0, which leaves f unchanged bit for bit (f starts at +0 and is never −0).
  int max_degree = 0;
  std::vector<int> incidence;
  std::vector<double> rod_inv_length, rod_half_length;
};

// Node positions and velocities, one array per coordinate (contiguous, #nodes each, in the
// kernel's node order), and for kProjection the rods' unit axes at these positions (#rods each,
// from node_a to node_b).
struct NodeState {
  double *x, *y, *z, *vx, *vy, *vz;
  double *ex, *ey, *ez;
};

// Per-cable force vectors, 2·#cables + 1 each: the force of cable c on its node_a at c and on
// its node_b at #cables + c, N; the last entry stays zero (the padding of Problem::incidence).
// For the stiffness-based masses, also each cable's stiffness k_c + T_c/l_c at both its slots
// (the padding slot likewise zero), N/m.
struct Scratch {
  double *gx, *gy, *gz;
  double* stiffness;
};

// The nodal masses of MassScheme::kStiffness / kAdaptiveTimeStep: per node the mass and its
// inverse (kg), per rod the share of each end in the rod's mass (weight_a = m_a/(m_a + m_b), the
// fraction of a correction node b takes; weight_b likewise).
struct Masses {
  double *mass, *inv_mass;
  double *weight_a, *weight_b;
};
// `structure` and `actuation` (N, one per cable, checked by the caller) as a Problem.
Problem Flatten(const Structure& structure, const Eigen::VectorXd& actuation);

}  // namespace tensegrity::dr_internal
