// The pieces of a stability margin measured against node displacements, shared by the weightless
// margin (step/step_check.cc, StabilityMargin) and the grounded one (optim/grounded_statics.cc,
// GroundedStabilityMargin). Internal: not part of the installed interface.
#pragma once

#include <limits>

#include <Eigen/Cholesky>
#include <Eigen/Core>
#include <Eigen/Eigenvalues>
#include <Eigen/QR>

#include "formfind/structure.h"

namespace tensegrity::internal {

// An orthonormal basis (3 · #nodes × 6) of the rigid motions' node displacements at `positions`:
// the three translations, then the rotations about the nodes' centroid.
inline Eigen::MatrixXd RigidDisplacementBasis(const Positions& positions) {
  const int n = static_cast<int>(positions.cols());
  const Eigen::Vector3d centroid = positions.rowwise().mean();
  Eigen::MatrixXd motions(3 * n, 6);
  for (int i = 0; i < n; ++i) {
    const Eigen::Vector3d arm = positions.col(i) - centroid;
    for (int k = 0; k < 3; ++k) {
      motions.block<3, 1>(3 * i, k) = Eigen::Vector3d::Unit(k);
      motions.block<3, 1>(3 * i, 3 + k) = Eigen::Vector3d::Unit(k).cross(arm);
    }
  }
  const Eigen::HouseholderQR<Eigen::MatrixXd> qr(motions);
  return qr.householderQ() * Eigen::MatrixXd::Identity(3 * n, 6);
}

// The smallest eigenvalue μ of H v = μ M v (M symmetric positive definite: its lower triangle is
// read), by Cholesky whitening; `vector`, when not null, receives its eigenvector v. NaN when M
// is not positive definite or the eigensolver fails.
inline double SmallestGeneralizedEigenvalue(const Eigen::MatrixXd& h, const Eigen::MatrixXd& m,
                                            Eigen::VectorXd* vector = nullptr) {
  constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
  const Eigen::LLT<Eigen::MatrixXd> llt(m);
  if (llt.info() != Eigen::Success) return kNaN;
  const Eigen::MatrixXd left = llt.matrixL().solve(h);
  const Eigen::MatrixXd whitened = llt.matrixL().solve(left.transpose());
  const Eigen::MatrixXd symmetric = 0.5 * (whitened + whitened.transpose());
  const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eigen(
      symmetric, vector ? Eigen::ComputeEigenvectors : Eigen::EigenvaluesOnly);
  if (eigen.info() != Eigen::Success) return kNaN;
  if (vector) *vector = llt.matrixU().solve(eigen.eigenvectors().col(0));
  return eigen.eigenvalues()(0);
}

}  // namespace tensegrity::internal
