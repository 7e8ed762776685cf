// A dense Cholesky factorisation (H = L Lᵀ) for the small reduced Hessians of the Newton solvers
// and the ramp's path following (24 coordinates for the six-strut), with exactly the bits of
// Eigen 3.4's Eigen::LLT<Eigen::MatrixXd> (Lower) on the SSE2 build, at a lower price per call:
// Eigen's dynamic-size LLT below 32 rows runs a column-by-column algorithm with one general
// matrix-vector kernel call per column, and its triangular solves call the kernel once per panel
// of 8; here the same sums are written as plain loops in the same order. Internal: not part of
// the installed interface.
//
// What "the same bits" rests on (Eigen 3.4.0, no FMA): LLT's unblocked factorisation for n < 32
// (llt_inplace::unblocked: the diagonal minus the row's squared norm summed left to right, the
// column below minus the sums Σ_j L(i,j) L(k,j) accumulated from zero left to right, then divided
// by the diagonal), and its solves (triangular_solve_vector, panels of 8: the lower solve with
// column-major kernels, the upper one with row-major kernels that sum in two interleaved lanes of
// an SSE2 packet, and Eigen's vectorised redux inside a panel). From 32 rows on, Eigen's blocked
// factorisation (matrix-matrix kernels) runs instead, in place, with the same result as
// Eigen::LLT; the solves stay the emulated ones (their kernels do not change with the size below
// 4,000 rows). dense_cholesky_test holds all of it to Eigen::LLT bit for bit.
#pragma once

#include <Eigen/Cholesky>
#include <Eigen/Core>

namespace tensegrity::internal {

class DenseCholesky {
 public:
  DenseCholesky() = default;
  explicit DenseCholesky(const Eigen::MatrixXd& a) { compute(a); }

  // Factorises the symmetric `a` (n × n; only its lower triangle is read). info() is
  // Eigen::NumericalIssue when a pivot is not positive (as Eigen::LLT: NaN pivots pass).
  DenseCholesky& compute(const Eigen::MatrixXd& a);
  Eigen::ComputationInfo info() const { return info_; }
  Eigen::Index rows() const { return factor_.rows(); }
  Eigen::Index cols() const { return factor_.cols(); }
  // L in the lower triangle (the upper one holds the input's), as Eigen::LLT::matrixLLT().
  const Eigen::MatrixXd& matrixLLT() const { return factor_; }

  // b ← H⁻¹ b (b: n-vector, contiguous).
  void solveInPlace(Eigen::VectorXd& b) const;
  Eigen::VectorXd solve(const Eigen::VectorXd& b) const {
    Eigen::VectorXd x = b;
    solveInPlace(x);
    return x;
  }
  // H⁻¹ B for an n × m matrix (Eigen's triangular matrix solves on the factor, as Eigen::LLT).
  Eigen::MatrixXd solve(const Eigen::MatrixXd& b) const;

 private:
  Eigen::MatrixXd factor_;
  Eigen::ComputationInfo info_ = Eigen::InvalidInput;
};

}  // namespace tensegrity::internal
