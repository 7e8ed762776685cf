// Nonlinear block Gauss-Seidel on the rod manifold: a start for Newton that costs O(#rods +
// #cables) per sweep and carries large accumulated rotations along chain-like structures.
//
// Blocks: rods joined by at least `strong_coupling` of the most cables that join either of them
// to another rod are aggregated (breadth-first over those strong pairs, at most max_block_rods
// rods per block); on a stacked prism tower the blocks are its stages. Each block in turn takes
// damped Newton steps on the energy of its cables (its rods' centres and directions: five
// coordinates per rod, as rod_coordinates.h) with the blocks already visited in the sweep held
// where they are. The blocks not yet visited are carried: they follow the block's best-fit rigid
// motion (its nodes' displacements fitted by a translation and a small rotation about their
// centroid), so a rotation or shortening that a block makes relative to the visited part is
// passed on to everything beyond it at once, instead of decaying from block to block as in
// plain Gauss-Seidel. That is exact bookkeeping only while the block separates the visited rods
// from the others (no cable joins the two sets except at the block): then E never increases.
// Where it does not, the block is solved with its unvisited neighbours held fixed (plain block
// Gauss-Seidel), so E still never increases. Blocks are visited in breadth-first order over the
// block graph from the block of a pseudo-peripheral rod (the last reached by a breadth-first
// search from rod 0), forward and then backward (a symmetric sweep). Sequential and
// deterministic: the same result whatever the thread count.
#pragma once

#include <string>
#include <vector>

#include <Eigen/Core>

#include "formfind/structure.h"

namespace tensegrity {

struct BlockGaussSeidelOptions {
  // Largest number of symmetric sweeps; >= 0.
  int max_sweeps = 20;
  // Stop after a sweep once the largest residual nodal force (MaxResidualForce's measure) is at
  // most this, N; 0: run all max_sweeps; >= 0 and finite.
  double residual_tolerance = 0;
  // Damped Newton steps per block per visit; >= 1.
  int local_steps = 1;
  // The most rods per block; >= 1 (1: every rod its own block).
  int max_block_rods = 8;
  // Two rods are strongly coupled when the cables joining them are at least this fraction of
  // the most cables that join either rod to any other rod; in (0, 1].
  double strong_coupling = 0.75;
  // Carry the unvisited blocks with each block's rigid motion (see above); false: plain block
  // Gauss-Seidel.
  bool carry = true;
  // Largest change per local step of a rod's direction (rad) and of its centre (in units of its
  // length); > 0.
  double max_step = 0.5;

  // True when every field is in range; otherwise false with a message naming the field, its
  // value and the rule.
  bool IsValid(std::string* why) const;
};

struct BlockGaussSeidelResult {
  Positions positions;   // 3 × #nodes, rods at their lengths
  int sweeps = 0;        // symmetric sweeps made
  int blocks = 0;        // number of blocks
  double energy = 0;     // E at the end, J
  double residual = 0;   // largest residual nodal force at the end, N
};

// The blocks of `structure` (rod indices; every rod in exactly one), in the forward sweep order.
std::vector<std::vector<int>> GaussSeidelBlocks(const Structure& structure,
                                                const BlockGaussSeidelOptions& options = {});

// The most cable hops from a pseudo-peripheral rod to any rod of its connected part (the
// breadth-first depth of the rod graph, over all parts); a stacked prism tower of k stages: k.
int RodGraphDepth(const Structure& structure);

// Runs the sweeps from `start` (3 × #nodes; rods are first put at their lengths about their
// midpoints). Throws std::invalid_argument for invalid options (IsValid's message) or inputs of
// the wrong shape.
BlockGaussSeidelResult RelaxByBlockGaussSeidel(const Structure& structure,
                                               const Eigen::VectorXd& actuation,
                                               const Positions& start,
                                               const BlockGaussSeidelOptions& options = {});

}  // namespace tensegrity
