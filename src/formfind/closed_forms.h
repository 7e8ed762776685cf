// Closed-form equilibria the toolkit is checked against (the tests' and benchmarks' oracles), and
// the measure that compares a regular prism's shape with its closed form.
#pragma once

#include <vector>

#include "formfind/structure.h"

namespace tensegrity {

// The six-strut ball under zero actuation relaxes to the expanded octahedron, in which every
// cable is √6/4 · R0 long whatever the stiffness and rest lengths (rods of length R0; the
// classical result, e.g. Tibert & Pellegrino 2003). rod_length: R0, m.
double ExpandedOctahedronCableLength(double rod_length);

// The twist of a regular n-strut prism (RegularPrism, structure.h) at its symmetric equilibrium,
// degrees: top node t_i turned from bottom node b_i by 90° − 180°/n about the prism's axis,
// counterclockwise seen from the top, whatever the radius, height and stiffness (the pairing of
// RegularPrism: rods b_i–t_{i+1}, verticals b_i–t_i). num_struts: n >= 3.
double RegularPrismTwistDegrees(int num_struts);

// The measured twist of each vertical pair (bottom[i], top[i]) of a prism configuration `x`
// (3 × #nodes): the signed angle, degrees in (−180, 180], from bottom[i] to top[i] about the
// axis from the bottom nodes' centroid to the top nodes' centroid, both projected onto the plane
// normal to the axis; positive counterclockwise seen from the top. Compare with
// RegularPrismTwistDegrees. Throws std::invalid_argument when the lists differ in size, are
// empty or name a node outside x.
std::vector<double> PrismTwistAngles(const Positions& x, const std::vector<int>& bottom,
                                     const std::vector<int>& top);

// The same for RegularPrism's numbering: bottom nodes 0..n−1, top nodes n..2n−1.
std::vector<double> PrismTwistAngles(const Positions& x, int num_struts);

}  // namespace tensegrity
