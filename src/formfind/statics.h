// Statics shared by every equilibrium solver: cable tensions, nodal forces, rod reactions and the
// residual that defines convergence, and the potential energy whose stationary points are the
// equilibria (docs/architecture.md, "Statics").
#pragma once

#include <Eigen/Core>

#include "formfind/structure.h"

namespace tensegrity {

// Tension of one cable at length `length` under actuation force `actuation` (paper eqs. (9), (10)):
// actuation + stiffness * max(length - rest_length, 0). An actuated cable keeps pulling when slack.
inline double CableTension(const Cable& cable, double length, double actuation) {
  const double stretch = length - cable.rest_length;
  return actuation + (stretch > 0 ? cable.stiffness * stretch : 0.0);
}

// Checks an actuation vector: size #cables and every entry finite. Throws std::invalid_argument
// naming the cable, value and rule ("forces: 23 values for 24 cables; must be one per cable").
void ValidateActuation(const Structure& structure, const Eigen::VectorXd& actuation);

// Cable lengths at `positions` (3 × #nodes), one per cable, m.
Eigen::VectorXd CableLengths(const Structure& structure, const Positions& positions);

// Cable tensions (N, >= 0 for non-negative actuation), one per cable.
Eigen::VectorXd CableTensions(const Structure& structure, const Positions& positions,
                              const Eigen::VectorXd& actuation);

// Sum of the spring and actuation forces (F^s + F^a, eqs. (8), (10)) on every node, 3 × #nodes, N.
Positions CableForces(const Structure& structure, const Positions& positions,
                      const Eigen::VectorXd& actuation);

// The rods' reactions to nodal forces F (3 × #nodes): for each rod, the axial force λ that best
// balances its two end nodes in the least-squares sense: the compression C = ((F_a − F_b)·d)/2
// with d the unit vector from node a to node b (N, > 0 when the cables squeeze the rod), one per
// rod. The residual force on the nodes is then F_a − C d and F_b + C d.
Eigen::VectorXd RodCompressions(const Structure& structure, const Positions& positions,
                                const Positions& forces);

// Residual nodal forces after the rods' reactions (3 × #nodes, N).
Positions ResidualForces(const Structure& structure, const Positions& positions,
                         const Positions& forces);

// The largest residual nodal force magnitude, N: the convergence measure of every solver.
double MaxResidualForce(const Structure& structure, const Positions& positions,
                        const Eigen::VectorXd& actuation);

// Worst relative rod-length error max_r | |x_b − x_a| / R0_r − 1 |.
double MaxRodLengthError(const Structure& structure, const Positions& positions);

// The potential energy E(x) = Σ_c [F^a_c l_c + k_c/2 max(l_c − l0_c, 0)²] (J), whose stationary
// points with rod lengths held fixed are the equilibria; dE/dF^a_c = l_c.
double PotentialEnergy(const Structure& structure, const Positions& positions,
                       const Eigen::VectorXd& actuation);

// Moves each rod's end nodes symmetrically about the rod's midpoint so that the rod has its
// length R0 (the two ends of a rod carry equal mass, so the midpoint is its centre of mass),
// along the direction from node_a to node_b, however close the ends are. Throws
// std::invalid_argument naming the rod when its ends are not more than 1e-12 × R0 apart (the
// rule Structure applies to its start configuration: there is no direction to put the rod
// along), or when the coordinates are so large that rounding leaves the projected rod's length
// off by more than 1e-6 × R0; `positions` is then partly projected.
void ProjectOntoRodLengths(const Structure& structure, Positions* positions);

}  // namespace tensegrity
