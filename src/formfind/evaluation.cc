#include "formfind/evaluation.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

#include <Eigen/LU>
#include <Eigen/SVD>

namespace tensegrity {

Eigen::Vector3d CenterOfMass(const Structure& structure, const Positions& positions) {
  Eigen::Vector3d weighted = Eigen::Vector3d::Zero();
  for (const Rod& rod : structure.rods()) {
    weighted += 0.5 * rod.mass * (positions.col(rod.node_a) + positions.col(rod.node_b));
  }
  // Point masses (end caps, actuators lumped onto the cable ends) only where present, so that a
  // model without them keeps the paper's bits.
  const MassModel& m = structure.mass_model();
  for (std::size_t i = 0; i < m.end_cap_masses.size(); ++i) {
    if (m.end_cap_masses[i] != 0) weighted += m.end_cap_masses[i] * positions.col(static_cast<int>(i));
  }
  for (std::size_t c = 0; c < m.actuator_masses.size(); ++c) {
    if (m.actuator_masses[c] == 0) continue;
    const Cable& cable = structure.cable(static_cast<int>(c));
    weighted += 0.5 * m.actuator_masses[c] * (positions.col(cable.node_a) + positions.col(cable.node_b));
  }
  return weighted / structure.total_mass();
}

double SignedEdgeDistance(const Structure& structure, const Positions& positions, int face,
                          int edge, const Eigen::Vector3d& point) {
  const Face& f = structure.closed_faces()[face];
  const Eigen::Vector3d a = positions.col(f.nodes[edge]);
  const Eigen::Vector3d b = positions.col(f.nodes[(edge + 1) % 3]);
  const Eigen::Vector3d c = positions.col(f.nodes[(edge + 2) % 3]);
  const Eigen::Vector3d e = b - a;
  // In-plane normal of edge ab pointing at c: the part of (c − a) perpendicular to e.
  const Eigen::Vector3d w = (c - a) - ((c - a).dot(e) / e.squaredNorm()) * e;
  return w.dot(point - a) / w.norm();
}

bool EvaluationOptions::IsValid(const Structure& structure, std::string* why) const {
  const int faces = static_cast<int>(structure.closed_faces().size());
  if (support_face && (*support_face < 0 || *support_face >= faces)) {
    if (why) {
      *why = "support face = " + std::to_string(*support_face) + "; must be in [0, " +
             std::to_string(faces - 1) + "] (the structure has " + std::to_string(faces) +
             " closed faces)";
    }
    return false;
  }
  if (target_edge && !support_face) {
    if (why) *why = "target edge given without a support face; name the face too";
    return false;
  }
  if (target_edge && (*target_edge < 0 || *target_edge > 2)) {
    if (why) *why = "target edge = " + std::to_string(*target_edge) + "; must be 0, 1 or 2";
    return false;
  }
  return true;
}

Evaluation Evaluate(const Structure& structure, const Positions& positions,
                    const EvaluationOptions& options) {
  const int faces = static_cast<int>(structure.closed_faces().size());
  if (faces == 0) {
    throw std::invalid_argument(
        "evaluation: the structure has no closed faces (3-cycles of cables); the score needs one");
  }
  if (positions.cols() != structure.num_nodes()) {
    throw std::invalid_argument("evaluation: " + std::to_string(positions.cols()) +
                                " node positions for " + std::to_string(structure.num_nodes()) +
                                " nodes; must match");
  }
  std::string why;
  if (!options.IsValid(structure, &why)) throw std::invalid_argument("evaluation: " + why);

  Evaluation result;
  result.center_of_mass = CenterOfMass(structure, positions);
  result.distances.resize(3 * faces);
  for (int f = 0; f < faces; ++f) {
    for (int e = 0; e < 3; ++e) {
      result.distances[3 * f + e] =
          SignedEdgeDistance(structure, positions, f, e, result.center_of_mass);
    }
  }
  const int f_begin = options.support_face ? *options.support_face : 0;
  const int f_end = options.support_face ? *options.support_face + 1 : faces;
  for (int f = f_begin; f < f_end; ++f) {
    for (int e = 0; e < 3; ++e) {
      if (options.target_edge && e != *options.target_edge) continue;
      const double d = result.distances[3 * f + e];
      if (result.face < 0 || d < result.score) {
        result.score = d;
        result.face = f;
        result.edge = e;
      }
    }
  }
  return result;
}

SegmentParameters SegmentClosestPoints(const Eigen::Vector3d& p0, const Eigen::Vector3d& p1,
                                       const Eigen::Vector3d& q0, const Eigen::Vector3d& q1) {
  const Eigen::Vector3d d1 = p1 - p0, d2 = q1 - q0, r = p0 - q0;
  const double a = d1.squaredNorm(), e = d2.squaredNorm(), f = d2.dot(r);
  constexpr double kEps = 1e-300;
  SegmentParameters out;
  double& s = out.s;
  double& t = out.t;
  if (a <= kEps && e <= kEps) return out;  // two points
  if (a <= kEps) {
    t = std::clamp(f / e, 0.0, 1.0);
  } else {
    const double c = d1.dot(r);
    if (e <= kEps) {
      s = std::clamp(-c / a, 0.0, 1.0);
    } else {
      const double b = d1.dot(d2);
      const double denom = a * e - b * b;
      s = denom > 1e-14 * a * e ? std::clamp((b * f - c * e) / denom, 0.0, 1.0) : 0.0;
      t = (b * s + f) / e;
      if (t < 0) {
        t = 0;
        s = std::clamp(-c / a, 0.0, 1.0);
      } else if (t > 1) {
        t = 1;
        s = std::clamp((b - c) / a, 0.0, 1.0);
      }
    }
  }
  return out;
}

double SegmentDistance(const Eigen::Vector3d& p0, const Eigen::Vector3d& p1,
                       const Eigen::Vector3d& q0, const Eigen::Vector3d& q1) {
  const SegmentParameters c = SegmentClosestPoints(p0, p1, q0, q1);
  return ((p0 + c.s * (p1 - p0)) - (q0 + c.t * (q1 - q0))).norm();
}

double AlignedMaxDistance(const Positions& a, const Positions& b) {
  if (a.cols() != b.cols()) {
    throw std::invalid_argument("AlignedMaxDistance: " + std::to_string(a.cols()) + " and " +
                                std::to_string(b.cols()) + " nodes; must be the same");
  }
  const Eigen::Vector3d ca = a.rowwise().mean(), cb = b.rowwise().mean();
  const Eigen::Matrix3Xd pa = a.colwise() - ca, pb = b.colwise() - cb;
  const Eigen::Matrix3d h = pb * pa.transpose();
  const Eigen::JacobiSVD<Eigen::Matrix3d> svd(h, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d d = Eigen::Matrix3d::Identity();
  d(2, 2) = (svd.matrixV() * svd.matrixU().transpose()).determinant() < 0 ? -1.0 : 1.0;
  const Eigen::Matrix3d rotation = svd.matrixV() * d * svd.matrixU().transpose();
  return ((rotation * pb) - pa).colwise().norm().maxCoeff();
}

double RodAxisDistance(const Structure& structure, const Positions& positions, int r, int s) {
  const Rod& a = structure.rod(r);
  const Rod& b = structure.rod(s);
  return SegmentDistance(positions.col(a.node_a), positions.col(a.node_b), positions.col(b.node_a),
                         positions.col(b.node_b));
}

RodClearance MinimumRodClearance(const Structure& structure, const Positions& positions) {
  RodClearance result;
  for (int r = 0; r < structure.num_rods(); ++r) {
    for (int s = r + 1; s < structure.num_rods(); ++s) {
      const double gap = RodAxisDistance(structure, positions, r, s) - structure.rod(r).radius -
                         structure.rod(s).radius;
      if (gap < result.gap) {
        result.gap = gap;
        result.rod_a = r;
        result.rod_b = s;
      }
    }
  }
  return result;
}

}  // namespace tensegrity
