#include "formfind/statics.h"

#include <cmath>
#include <sstream>
#include <stdexcept>
#include <string>

namespace tensegrity {
namespace {

// ProjectOntoRodLengths: rod ends closer than this × R0 have no direction (Structure's rule for
// its start configuration), and a projected rod whose length is off by more than this relative
// error was swallowed by the rounding of its coordinates.
constexpr double kMinRodEndSeparation = 1e-12;
constexpr double kMaxProjectedRodLengthError = 1e-6;

}  // namespace

void ValidateActuation(const Structure& structure, const Eigen::VectorXd& actuation) {
  if (actuation.size() != structure.num_cables()) {
    throw std::invalid_argument("forces: " + std::to_string(actuation.size()) + " values for " +
                                std::to_string(structure.num_cables()) +
                                " cables; must be one actuation force per cable, in cable order");
  }
  for (int c = 0; c < structure.num_cables(); ++c) {
    if (!std::isfinite(actuation[c])) {
      std::ostringstream os;
      os << "forces: " << structure.CableLabel(c) << ": actuation force = " << actuation[c]
         << " N; must be finite";
      throw std::invalid_argument(os.str());
    }
  }
}

Eigen::VectorXd CableLengths(const Structure& structure, const Positions& positions) {
  Eigen::VectorXd lengths(structure.num_cables());
  for (int c = 0; c < structure.num_cables(); ++c) {
    const Cable& cable = structure.cable(c);
    lengths[c] = (positions.col(cable.node_b) - positions.col(cable.node_a)).norm();
  }
  return lengths;
}

Eigen::VectorXd CableTensions(const Structure& structure, const Positions& positions,
                              const Eigen::VectorXd& actuation) {
  const Eigen::VectorXd lengths = CableLengths(structure, positions);
  Eigen::VectorXd tensions(structure.num_cables());
  for (int c = 0; c < structure.num_cables(); ++c) {
    tensions[c] = CableTension(structure.cable(c), lengths[c], actuation[c]);
  }
  return tensions;
}

Positions CableForces(const Structure& structure, const Positions& positions,
                      const Eigen::VectorXd& actuation) {
  Positions forces = Positions::Zero(3, structure.num_nodes());
  for (int c = 0; c < structure.num_cables(); ++c) {
    const Cable& cable = structure.cable(c);
    const Eigen::Vector3d delta = positions.col(cable.node_b) - positions.col(cable.node_a);
    const double length = delta.norm();
    if (!(length > 0)) continue;  // coincident ends: no direction, no force
    const Eigen::Vector3d f = (CableTension(cable, length, actuation[c]) / length) * delta;
    forces.col(cable.node_a) += f;
    forces.col(cable.node_b) -= f;
  }
  return forces;
}

Eigen::VectorXd RodCompressions(const Structure& structure, const Positions& positions,
                                const Positions& forces) {
  Eigen::VectorXd compressions(structure.num_rods());
  for (int r = 0; r < structure.num_rods(); ++r) {
    const Rod& rod = structure.rod(r);
    const Eigen::Vector3d d =
        (positions.col(rod.node_b) - positions.col(rod.node_a)).normalized();
    compressions[r] = 0.5 * (forces.col(rod.node_b) - forces.col(rod.node_a)).dot(d);
  }
  return -compressions;
}

Positions ResidualForces(const Structure& structure, const Positions& positions,
                         const Positions& forces) {
  Positions residual = forces;
  const Eigen::VectorXd compressions = RodCompressions(structure, positions, forces);
  for (int r = 0; r < structure.num_rods(); ++r) {
    const Rod& rod = structure.rod(r);
    const Eigen::Vector3d d =
        (positions.col(rod.node_b) - positions.col(rod.node_a)).normalized();
    // The rod pushes its ends apart with its compression C: −C d on a, +C d on b.
    residual.col(rod.node_a) -= compressions[r] * d;
    residual.col(rod.node_b) += compressions[r] * d;
  }
  return residual;
}

double MaxResidualForce(const Structure& structure, const Positions& positions,
                        const Eigen::VectorXd& actuation) {
  const Positions residual =
      ResidualForces(structure, positions, CableForces(structure, positions, actuation));
  return residual.colwise().norm().maxCoeff();
}

double MaxRodLengthError(const Structure& structure, const Positions& positions) {
  double worst = 0;
  for (const Rod& rod : structure.rods()) {
    const double length = (positions.col(rod.node_b) - positions.col(rod.node_a)).norm();
    worst = std::max(worst, std::abs(length / rod.length - 1.0));
  }
  return worst;
}

double PotentialEnergy(const Structure& structure, const Positions& positions,
                       const Eigen::VectorXd& actuation) {
  double energy = 0;
  for (int c = 0; c < structure.num_cables(); ++c) {
    const Cable& cable = structure.cable(c);
    const double length = (positions.col(cable.node_b) - positions.col(cable.node_a)).norm();
    const double stretch = std::max(length - cable.rest_length, 0.0);
    energy += actuation[c] * length + 0.5 * cable.stiffness * stretch * stretch;
  }
  return energy;
}

void ProjectOntoRodLengths(const Structure& structure, Positions* positions) {
  for (int r = 0; r < structure.num_rods(); ++r) {
    const Rod& rod = structure.rod(r);
    const Eigen::Vector3d a = positions->col(rod.node_a);
    const Eigen::Vector3d b = positions->col(rod.node_b);
    // stableNorm / stableNormalized: no underflow of the squared norm for tiny separations
    // (1e-170 m apart is still a direction) and none of the overflow for huge coordinates.
    const double separation = (b - a).stableNorm();
    if (!(separation > kMinRodEndSeparation * rod.length)) {
      std::ostringstream os;
      os << structure.RodLabel(r) << ": end nodes " << separation
         << " m apart; must be more than " << kMinRodEndSeparation << " x its length "
         << rod.length << " m apart, or the rod's direction is undefined";
      throw std::invalid_argument(os.str());
    }
    const Eigen::Vector3d mid = 0.5 * (a + b);
    const Eigen::Vector3d d = (b - a).stableNormalized();
    const Eigen::Vector3d new_a = mid - 0.5 * rod.length * d;
    const Eigen::Vector3d new_b = mid + 0.5 * rod.length * d;
    // Far from the origin the coordinates' rounding can swallow the rod itself (a rod of 0.69 m
    // at 1e17 m): its ends would coincide again.
    const double error = std::abs((new_b - new_a).stableNorm() / rod.length - 1.0);
    if (!(error <= kMaxProjectedRodLengthError)) {
      std::ostringstream os;
      os << structure.RodLabel(r) << ": cannot be put at its length " << rod.length
         << " m at coordinates as large as " << mid.cwiseAbs().maxCoeff()
         << " m (relative length error " << error << " after rounding; must be <= "
         << kMaxProjectedRodLengthError << "); move the configuration nearer the origin";
      throw std::invalid_argument(os.str());
    }
    positions->col(rod.node_a) = new_a;
    positions->col(rod.node_b) = new_b;
  }
}

}  // namespace tensegrity
