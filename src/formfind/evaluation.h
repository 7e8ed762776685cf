// Evaluation of an equilibrium (paper Sect. 3.1): centre of mass, its projection on the planes of
// the closed faces, the signed distances to their edges, and the score; plus the rods' clearance,
// which decides whether a shape is physically realisable (docs/architecture.md, "When a shape is a step").
#pragma once

#include <limits>
#include <optional>

#include <Eigen/Core>

#include "formfind/structure.h"

namespace tensegrity {

// Centre of mass: the mass-weighted mean of the rods' midpoints (rods uniform, cables massless)
// and of the mass model's point masses (end caps at the nodes, actuators lumped half onto each
// cable end; Structure::mass_model()). For equal rods and no point masses this is the mean of the
// nodes. positions: 3 × #nodes, m.
Eigen::Vector3d CenterOfMass(const Structure& structure, const Positions& positions);

// Signed distance (m) from `point`, projected on the plane of closed face `face`, to the face's
// edge `edge` (0, 1, 2: nodes[e]–nodes[(e+1)%3]); positive inside the triangle. The projection
// does not change the in-plane distance, so this is u·(point − x_a) with u the unit in-plane
// normal of the edge pointing at the opposite vertex.
double SignedEdgeDistance(const Structure& structure, const Positions& positions, int face,
                          int edge, const Eigen::Vector3d& point);

// Which faces and edges the score considers.
struct EvaluationOptions {
  std::optional<int> support_face;  // restrict to one closed face (index into closed_faces())
  std::optional<int> target_edge;   // with support_face: restrict to one of its edges (0..2)
  bool IsValid(const Structure& structure, std::string* why) const;
  bool operator==(const EvaluationOptions&) const = default;
};

struct Evaluation {
  Eigen::Vector3d center_of_mass = Eigen::Vector3d::Constant(std::numeric_limits<double>::quiet_NaN());
  // Signed distances, 3 per closed face: entry 3f + e is face f, edge e (all faces, always).
  Eigen::VectorXd distances;
  // The score: the minimum of the considered distances, m; lower is a more reliable step, and a
  // negative score means the CoM projects outside that face, so the robot tips over that edge.
  double score = std::numeric_limits<double>::quiet_NaN();
  int face = -1;  // the closed face of the minimum
  int edge = -1;  // its edge: the one the robot would tip over
};

// Evaluates a configuration (paper Sect. 3.1). Throws std::invalid_argument when the structure
// has no closed faces, the positions have the wrong shape, or the options name a face or edge that
// does not exist. Ties go to the lowest index.
Evaluation Evaluate(const Structure& structure, const Positions& positions,
                    const EvaluationOptions& options = {});

// Closest distance between the axes (segments) of rods r and s, m.
double RodAxisDistance(const Structure& structure, const Positions& positions, int r, int s);

// Distance between two segments [p0, p1] and [q0, q1] (robust for parallel and degenerate ones).
double SegmentDistance(const Eigen::Vector3d& p0, const Eigen::Vector3d& p1,
                       const Eigen::Vector3d& q0, const Eigen::Vector3d& q1);

// The closest points of segments [p0, p1] and [q0, q1] as parameters s, t in [0, 1]: the points
// p0 + s (p1 − p0) and q0 + t (q1 − q0) (Ericson, Real-Time Collision Detection, 5.1.9; parallel
// and degenerate segments included). SegmentDistance is the distance between these points; the
// rod-gap gradient (optim/implicit_gradient.h) differentiates through them.
struct SegmentParameters {
  double s = 0, t = 0;
};
SegmentParameters SegmentClosestPoints(const Eigen::Vector3d& p0, const Eigen::Vector3d& p1,
                                       const Eigen::Vector3d& q0, const Eigen::Vector3d& q1);

// Largest node distance (m) between configurations `a` and `b` (3 × n each) after the rigid motion
// (rotation with det +1, and translation; Kabsch) that best maps b onto a: how far two solvers'
// answers differ as shapes, whatever their placement. A mirror image is not a rigid motion.
// Throws std::invalid_argument when the shapes differ.
double AlignedMaxDistance(const Positions& a, const Positions& b);

struct RodClearance {
  double gap = std::numeric_limits<double>::infinity();  // min over rod pairs of axis distance − r_r − r_s, m
  int rod_a = -1, rod_b = -1;  // the closest pair
};
// Smallest surface-to-surface gap between any two rods (axis distance less both radii).
// A shape is physically valid only when gap >= 0.
RodClearance MinimumRodClearance(const Structure& structure, const Positions& positions);

}  // namespace tensegrity
