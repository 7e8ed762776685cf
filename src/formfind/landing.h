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
#include <string>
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

// ---------------------------------------------------------------------------------------------
// Momentum-aware roll (docs/masses-and-gravity.md, "Landing with momentum").
//
// PredictLanding stops at the first touchdown. A falling robot carries kinetic energy there and
// may roll on. Here the robot is a rigid body with the structure's mass model: each rod a uniform
// thin rod (Rod::mass along its segment, radius ignored), a point mass at each node of its end
// cap plus half the actuator mass of each cable ending there (NodeMasses less the rods' halves).
// Gravity magnitude g (the argument: the mass model's gravity need not be set).
//
//  1. Roll about the tipping edge e1 from rest with the CoM over e1 (the tipping point), to the
//     touchdown of PredictLanding: ½ I_e1 ω1² = m g (r⊥ − h), r⊥ the CoM's distance from e1's line
//     and h its height at touchdown; I_e1 the inertia about e1's line.
//  2. At touchdown on the triangle (a, b, n) (e1 = (a, b), n touching): a perfectly inelastic
//     impact. The next pivot e2 is the edge through n, (a, n) or (b, n), that the CoM's ground
//     projection, moving along its horizontal velocity, crosses first (the continuing roll
//     direction). The impulses act at e2's nodes (the other e1 node lifts off), so the angular
//     momentum about e2's line is conserved: ω2 = ê2 · H_p / I_e2, p on e2, H_p the angular
//     momentum before the impact about p, ê2 oriented so that ω2 > 0 carries the CoM over e2.
//     The kinetic energy after is retention × ½ I_e2 ω2² (retention = 1: the rigid model).
//  3. It rests on (a, b, n) when ω2 <= 0 or that energy is below the barrier m g (r⊥2 − h2) (the
//     CoM's rise until it is above e2; zero when it is already beyond e2); else it rolls over e2
//     (PredictLanding about e2 from the landed shape) to the next touchdown with
//     T = T_after + m g (h_after − h_touchdown), and so on, at most max_faces touchdowns.
struct MomentumLandingOptions {
  double gravity = 9.81;                // m/s², finite and > 0
  double impact_energy_retention = 1.0;  // fraction of ½ I_e2 ω2² kept after each impact, in (0, 1]
  int max_faces = 6;                    // touchdowns followed at most, >= 1
  bool IsValid(std::string* why) const;
};

// One touchdown and its impact.
struct MomentumTouchdown {
  LandingPrediction roll;  // the roll that ends in this touchdown (its landing_nodes, landed shape)
  std::array<int, 2> pivot_edge{-1, -1};  // the first roll's edge, or the previous impact's e2
  double inertia_about_edge = std::numeric_limits<double>::quiet_NaN();      // I about pivot_edge, kg m²
  double omega_before = std::numeric_limits<double>::quiet_NaN();            // rad/s at touchdown (>= 0)
  double kinetic_energy_before = std::numeric_limits<double>::quiet_NaN();   // J, at touchdown
  std::array<int, 2> next_edge{-1, -1};  // e2: the touching node and one node of pivot_edge
  double inertia_about_next_edge = std::numeric_limits<double>::quiet_NaN();  // kg m²
  double omega_after = std::numeric_limits<double>::quiet_NaN();   // ω2 of the rigid impact, rad/s (signed)
  // retention × ½ I_e2 ω2² (0 if ω2 <= 0), J
  double kinetic_energy_after = std::numeric_limits<double>::quiet_NaN();
  double barrier = std::numeric_limits<double>::quiet_NaN();  // m g × the CoM's rise to above e2, J
  double energy_margin = std::numeric_limits<double>::quiet_NaN();  // kinetic_energy_after − barrier, J
  bool rolls_on = false;  // ω2 > 0 and energy_margin > 0 (or the CoM is already beyond e2)
};

struct MomentumLandingPrediction {
  std::vector<MomentumTouchdown> touchdowns;  // in order; the last one is where it rests
  // The triangle it rests on (sorted), the touchdowns passed before it, and whether it stopped
  // because max_faces was reached (still rolling: rest_nodes is then the last touchdown's).
  std::array<int, 3> rest_nodes{-1, -1, -1};
  int faces_passed = 0;
  bool capped = false;
  double total_mass = std::numeric_limits<double>::quiet_NaN();  // kg
  Positions rest_positions;  // the shape on rest_nodes (3 × #nodes, the first roll's ground)
};

// The inertia tensor of the rigid body (rods as uniform thin rods, point masses as above) about
// `point`, kg m², in the positions' coordinates. Throws for positions of the wrong shape.
Eigen::Matrix3d InertiaTensorAbout(const Structure& structure, const Positions& positions,
                                   const Eigen::Vector3d& point);

// The rigid inelastic impact of a body rotating about the line (p1, axis1) at `omega1` (rad/s,
// the sense of axis1 by the right hand) onto the line (p2, axis2): ω2 = ê2 · H_p2 / I_e2 (axes
// normalised here; the result's sense is that of axis2). Throws for non-finite input or a zero axis.
double RigidImpactAngularVelocity(const Structure& structure, const Positions& positions,
                                  const Eigen::Vector3d& p1, const Eigen::Vector3d& axis1,
                                  double omega1, const Eigen::Vector3d& p2,
                                  const Eigen::Vector3d& axis2);

// The momentum-aware roll from the tipping shape `positions` on `support_nodes` over
// `tipping_edge` (as PredictLanding). Throws std::invalid_argument as PredictLanding does, for
// invalid options, or when the structure has no mass.
MomentumLandingPrediction PredictMomentumLanding(const Structure& structure, const Positions& positions,
                                                 const std::array<int, 3>& support_nodes, int tipping_edge,
                                                 const MomentumLandingOptions& options = {});

}  // namespace tensegrity
