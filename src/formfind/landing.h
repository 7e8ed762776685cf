// Landing prediction: where a tipping robot comes down (docs/masses-and-gravity.md).
//
// The robot stands on a support triangle and starts to tip over one of its edges (the shape at
// that moment is an input: the tipping point of a ramp, or any equilibrium). It is taken to roll
// as a rigid body about that edge until another node touches the ground; the new support triangle
// is the edge's two nodes and the touching node (the hull face through the edge that the ground
// meets first). Geometry only.
//
// Ground frame: origin at the tipping edge's first node a, x along the edge (a → b), y in the
// ground plane pointing away from the support triangle (the direction of the roll), z up. Every
// point moves in a plane perpendicular to the edge, so the CoM's ground displacement has x = 0
// and the step's direction on the ground is +y; `heading_change` is the angle from +y to the
// displacement of the support triangle's centroid (how far the footprint moves sideways to the
// roll: zero for a footprint symmetric about the roll direction).
#pragma once

#include <array>
#include <limits>
#include <vector>

#include <Eigen/Core>

#include "formfind/structure.h"

namespace tensegrity {

struct LandingPrediction {
  std::array<int, 3> support_nodes{-1, -1, -1};  // the triangle stood on (as given)
  std::array<int, 2> tipping_edge{-1, -1};       // the two nodes rolled over (a, b)
  // The new support triangle: the tipping edge's nodes and the touching node, in that order.
  std::array<int, 3> landing_nodes{-1, -1, -1};
  int touching_node = -1;                 // the node that touches down
  std::vector<int> other_touching_nodes;  // nodes touching at the same angle (within 1e-9 rad)
  // Cables among the landing triangle's three node pairs: 3 a closed face, 2 an open one.
  int landing_cables = -1;
  bool landing_is_closed_face = false;
  int landing_closed_face = -1;           // its index in closed_faces() when closed, else −1
  double rotation_angle = std::numeric_limits<double>::quiet_NaN();  // rad, in (0, π)
  // The CoM's displacement on the ground (ground frame x, y), m; x = 0 up to rounding.
  Eigen::Vector2d com_ground_displacement = Eigen::Vector2d::Constant(std::numeric_limits<double>::quiet_NaN());
  // The support triangle's centroid's displacement on the ground (old → new triangle), m.
  Eigen::Vector2d footprint_displacement = Eigen::Vector2d::Constant(std::numeric_limits<double>::quiet_NaN());
  double heading_change = std::numeric_limits<double>::quiet_NaN();  // rad, see the file comment
  // The ground frame in the input's coordinates: origin and unit axes (x, y, z = up).
  Eigen::Vector3d frame_origin, frame_x, frame_y, frame_z;
  // The node positions after the roll, in the input's coordinates (the ground stays where it was):
  // the landing triangle lies on the ground. 3 × #nodes.
  Positions landed_positions;
  // Lowest node height above the support plane in the input shape, the support nodes excluded (m;
  // < 0: the shape does not stand on that triangle, and the prediction is not meaningful).
  double min_start_height = std::numeric_limits<double>::quiet_NaN();
  // Whether the CoM lay beyond the tipping edge (outside the support triangle over that edge) in
  // the input shape: it tips over that edge only then.
  bool com_beyond_edge = false;
};

// Predicts the landing of a roll about edge `tipping_edge` (0, 1, 2: support_nodes[e] to
// support_nodes[(e + 1) % 3]) of the triangle `support_nodes`, for the shape `positions`
// (3 × #nodes, m; any placement: the ground is the support triangle's plane, down being its
// normal away from the CoM). Throws std::invalid_argument for positions of the wrong shape or
// non-finite, node indices out of range or repeated, an edge index outside 0..2, a degenerate
// (collinear) support triangle, or when no node can touch down (every other node on the edge's
// line).
LandingPrediction PredictLanding(const Structure& structure, const Positions& positions,
                                 const std::array<int, 3>& support_nodes, int tipping_edge);

// The same for closed face `face` (index into closed_faces()) and its edge `edge`.
LandingPrediction PredictLanding(const Structure& structure, const Positions& positions, int face,
                                 int edge);

}  // namespace tensegrity
